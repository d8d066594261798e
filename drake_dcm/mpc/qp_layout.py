"""The decision vector and the constraint rows of the sparse MPC QP (eqs. 8, 11, 14, 15).

Per horizontal axis the variables are the states psi_1..psi_N of eq. (8) and the
footstep slots p_1..p_m of eq. (11) (:class:`Layout`). The inputs of eq. (8) are not
variables: cop_dot and Hddot are the states' differences over T_k (the cop and hd rows
of the exact discretisation integrate them), so they are substituted into the
dynamics rows (:func:`dynamics_rows`) and into the rate costs (:mod:`drake_dcm.mpc.qp_cost`).

:class:`FixedRows` holds every constraint row of every tick in one sparsity pattern
and row order: rows a tick does not need (a fixed or unused slot's reach row, eq. 15
before the touchdown enters the horizon, ...) stay in place with zero coefficients or
infinite bounds, and every coefficient that can be nonzero is stored, zeros included,
so that each tick only rewrites values and bounds.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from drake_dcm.model.dynamics import COP, H, HD, HDD, COPD, NX, XI, X, discretize
from drake_dcm.mpc.problem import TickData

INF = np.inf
DYN = (XI, X, H)          # state components with a dynamics row (cop, hd: integrals of u)
# Discretisations whose dynamics rows are memoised (one per tick of a run whose height
# changes, ~15 kB each at N = 100: the ProblemBuilder's own memo of such ticks holds 1024).
DYNAMICS_MEMO = 1024


class Layout:
    """Column indices of the decision vector: per axis [psi_1..psi_N, p_1..p_m].
    K: the number of leading samples with DSP hull rows
    (:func:`~drake_dcm.mpc.problem.hull_samples`). ``cmp=False`` (modes without the hip
    strategy): hd and H are identically zero, so the states are [xi, x, cop] only, 3N
    instead of 5N per axis, and the H dynamics, terminal hd/H and budget rows go too
    (a smaller KKT system)."""

    def __init__(self, N: int, m: int, K: int | None = None, cmp: bool = True,
                 terrain: bool = False):
        self.N, self.m, self.cmp = N, m, bool(cmp)
        # uneven terrain: rows bounding the CoP on a slot's surface and the slots' regions
        self.terrain = bool(terrain)
        self.K = N if K is None else int(min(max(K, 1), N))
        self.comps = np.array((XI, X, HD, COP, H) if cmp else (XI, X, COP))
        self.dyn = (XI, X, H) if cmp else (XI, X)   # components with a dynamics row
        self.nx = len(self.comps)
        self.col = np.full(NX, -1)
        self.col[self.comps] = np.arange(self.nx)
        self.per_axis = self.nx * N + m
        self.n = 2 * self.per_axis

    def S(self, ax, k, c):            # state psi_k (k = 1..N), component c (kept ones)
        return ax * self.per_axis + (np.asarray(k) - 1) * self.nx + self.col[c]

    def P(self, ax, i):
        return ax * self.per_axis + self.nx * self.N + np.asarray(i)


def extract(d: TickData, lay: Layout, z: np.ndarray):
    """(psi (2, N+1, 5) with psi[:, 0] = d.psi0, slots (m, 2)) of a decision vector."""
    N, nx = lay.N, lay.nx
    zz = z.reshape(2, lay.per_axis)
    psi = np.zeros((2, N + 1, NX))
    psi[:, 0] = d.psi0
    if lay.nx == NX:         # all components, in order (Layout keeps the order of NX)
        psi[:, 1:] = zz[:, :nx * N].reshape(2, N, nx)
    else:
        psi[:, 1:, lay.comps] = zz[:, :nx * N].reshape(2, N, nx)
    slots = zz[:, nx * N:].T.copy()
    return psi, slots


def project(d: TickData, lay: Layout, z: np.ndarray) -> np.ndarray:
    """Make the single-variable equalities of ``z`` exact, in place (ADMM meets them to
    its tolerance only): fixed / unused slots, and hd = H = 0 when the CMP is off in a
    layout that keeps those states."""
    N, nx = lay.N, lay.nx
    zz = z.reshape(2, lay.per_axis)
    fixed = ~d.slot_free                                         # (2, m)
    if fixed.any():
        p = zz[:, nx * N:]
        p[fixed] = d.slot_value[fixed]
    if d.hd_max == 0.0 and lay.cmp:
        for c in lay.col[[HD, H]]:
            zz[:, c:nx * N:nx] = 0.0
    return z


def dynamics_rows(Ad, Bd, Tk):
    """Coefficients of the dynamics rows with the inputs substituted, per interval k:
    Mn_k psi_{k+1} + Mp_k psi_k = 0 for the components DYN (each (N, 3, 5))."""
    rows = list(DYN)
    Ad, Bd = Ad[:, rows], Bd[:, rows]
    gc = Bd[:, :, COPD] / Tk[:, None]
    gh = Bd[:, :, HDD] / Tk[:, None]
    n = Tk.size
    Mn = np.zeros((n, len(rows), NX))
    Mn[:, np.arange(len(rows)), rows] = 1.0
    Mn[:, :, COP] -= gc
    Mn[:, :, HD] -= gh
    Mp = -Ad.copy()
    Mp[:, :, COP] += gc
    Mp[:, :, HD] += gh
    return Mn, Mp


def _dynamics_masks():
    """Entries of the dynamics rows that can be nonzero (any T_k, omega, omega_dot)."""
    Ad, Bd = discretize(np.array([0.013, 0.021]), np.array([3.1, 3.7]), np.array([0.3, -0.2]),
                        np.array([0.4, -0.5]))
    Mn, Mp = dynamics_rows(Ad, Bd, np.array([0.013, 0.021]))
    return np.any(Mn != 0.0, axis=0), np.any(Mp != 0.0, axis=0)


def csc_pattern(rows, cols, shape):
    """CSC index arrays of a COO pattern and the permutation COO order -> CSC data order."""
    nnz = rows.size
    tag = sp.csc_matrix((np.arange(1, nnz + 1, dtype=float), (rows, cols)), shape=shape)
    tag.sort_indices()
    if tag.nnz != nnz:
        raise AssertionError("duplicate entries in a fixed pattern")
    return tag.data.astype(np.int64) - 1, tag.indices.copy(), tag.indptr.copy()


class FixedRows:
    """The constraint rows of every tick with one fixed sparsity pattern and row order.

    ``values(d)`` returns the coefficient values in CSC data order of the pattern,
    and the bounds. Block order per axis (each block's row count does not depend on
    the tick): dynamics 3N (xi, x, H per interval), support lo N, support hi N,
    terminal hd/H 2, terminal cop-xi / cop-x 2 (bounded only when hard), slot (fixed
    value / reach) m, eq. (15) N (one row per sample), |hd| N, |H| N; then the DSP
    hull edges K (both axes; K = Layout.K leading samples). Without the CMP
    (``Layout.cmp`` False) the H dynamics, terminal hd/H, |hd| and |H| rows are
    absent. Constant coefficients are stored once; a tick writes only the ones that
    change (dynamics when Ad/Bd change, the slot indicators, the hull normals).
    """

    def __init__(self, lay: Layout):
        self.lay = lay
        N, m = lay.N, lay.m
        # Dynamics entries over the kept rows (DYN order) and kept columns.
        keep_r = np.isin(np.array(DYN), lay.dyn)[:, None]
        keep_c = np.isin(np.arange(NX), lay.comps)[None, :]
        self.mask_n, self.mask_p = (mk & keep_r & keep_c for mk in _dynamics_masks())
        ni, nj = np.nonzero(self.mask_n)
        pi, pj = np.nonzero(self.mask_p)
        self._ni, self._nj, self._pi, self._pj = ni, nj, pi, pj
        self._rows_dyn = np.flatnonzero(keep_r[:, 0])     # kept rows of dynamics_rows()
        local = np.cumsum(keep_r[:, 0]) - 1               # DYN row -> row within a block
        ni_l, pi_l = local[ni], local[pi]
        rows, cols, v0 = [], [], []
        self.var = {}                 # (ax, name) -> slice of the COO value vector
        pos = 0
        r = 0
        k1 = np.arange(1, N + 1)
        self.blocks = {}
        nd = len(lay.dyn)

        def add(rr, cc, val=None, name=None, ax=0):
            nonlocal pos
            rr, cc = np.broadcast_arrays(np.asarray(rr), np.asarray(cc))
            rows.append(rr.ravel()); cols.append(cc.ravel())
            n = rr.size
            v0.append(np.broadcast_to(np.asarray(0.0 if val is None else val, dtype=float),
                                      rr.shape).ravel())
            if name is not None:
                self.var[(ax, name)] = slice(pos, pos + n)
            pos += n

        def block(name, n, ax):
            nonlocal r
            self.blocks[(ax, name)] = np.arange(r, r + n)
            r += n
            return self.blocks[(ax, name)]
        self._off = np.array([[j for j in range(m) if j != i] for i in range(m)],
                             dtype=int).reshape(m, max(m - 1, 0))
        for ax in range(2):
            dyn = block("dyn", nd * N, ax).reshape(N, nd)
            add(dyn[:, ni_l], lay.S(ax, k1[:, None], nj[None, :]), name="Mn", ax=ax)
            add(dyn[1:, pi_l], lay.S(ax, k1[:-1, None], pj[None, :]), name="Mp", ax=ax)
            for name in ("lo", "hi"):
                rw = block(name, N, ax)
                add(rw, lay.S(ax, k1, COP), 1.0)
                add(rw[:, None], lay.P(ax, np.arange(m))[None, :], name=name, ax=ax)
            if lay.cmp:
                rw = block("term0", 2, ax)
                add(rw, lay.S(ax, N, np.array([HD, H])), 1.0)
            rw = block("term", 2, ax)
            add(rw, lay.S(ax, N, COP), 1.0); add(rw, lay.S(ax, N, np.array([XI, X])), -1.0)
            rw = block("slot", m, ax)
            add(rw, lay.P(ax, np.arange(m)), 1.0)
            add(rw[:, None], lay.P(ax, self._off), name="slot", ax=ax)
            # eq. (15) as one row per sample, p_s - x_k, with s the slot touching down
            # at sample k (indicator coefficients): short rows, so the KKT system keeps
            # its band (one dense row per slot over all x_k would fill it).
            rw = block("reach15", N, ax)
            add(rw, lay.S(ax, k1, X), -1.0)
            add(rw[:, None], lay.P(ax, np.arange(m))[None, :], name="reach15", ax=ax)
            for name, comp in (("hd", HD), ("h", H)) if lay.cmp else ():
                rw = block(name, N, ax)
                add(rw, lay.S(ax, k1, comp), 1.0)
        # DSP hull edges, coupling the axes: n . cop_k - hull_w_k . p, samples 1..K.
        K = lay.K
        self.blocks["hull"] = hull = np.arange(r, r + K)
        r += K
        for ax in range(2):
            add(hull, lay.S(ax, k1[:K], COP), name="hull_n", ax=ax)
            add(hull[:, None], lay.P(ax, np.arange(m))[None, :], name="hull_w", ax=ax)
        # Uneven terrain, per axis: cop_k on its slot's surface (N), p_i in its region (m).
        for ax in range(2) if lay.terrain else ():
            add(block("cop_abs", N, ax), lay.S(ax, k1, COP), 1.0)
            add(block("region", m, ax), lay.P(ax, np.arange(m)), 1.0)
        self.n_rows = r
        rows, cols = np.concatenate(rows), np.concatenate(cols)
        self.nnz = rows.size
        perm, self.indices, self.indptr = csc_pattern(rows, cols, (r, lay.n))
        # The values live in CSC data order; ``pos[name]`` are the CSC positions of a
        # named block's entries (stacked over the axes), so a tick writes only those.
        inv = np.empty_like(perm)
        inv[perm] = np.arange(perm.size)
        self._v = np.concatenate(v0)[perm]
        self.pos = {name: np.stack([inv[self.var[(ax, name)]] for ax in range(2)])
                    for name in ("Mn", "Mp", "lo", "hi", "slot", "reach15", "hull_n", "hull_w")}
        self._neg_eye = np.vstack([-np.eye(m), np.zeros((1, m))])
        self._ar_k = np.arange(1, N + 1)
        self._lo = np.zeros(r); self._hi = np.zeros(r)
        self._dyn_key = None
        self._dyn_memo = {}
        self._const_key = None
        self._keys = {}
        # Row indices of the per-axis blocks stacked over the axes, (2, n) each.
        empty = np.zeros((2, 0), dtype=int)
        self.stack = {name: np.stack([self.blocks[(ax, name)] for ax in range(2)])
                      if (0, name) in self.blocks else empty
                      for name in ("dyn", "lo", "hi", "term0", "term", "slot", "reach15", "hd", "h",
                                   "cop_abs", "region")}
        self._dyn0 = self.stack["dyn"][:, :nd]          # the rows of the first interval

    def matrix(self, Ax: np.ndarray) -> sp.csc_matrix:
        return sp.csc_matrix((Ax, self.indices, self.indptr), shape=(self.n_rows, self.lay.n))

    def _dynamics_values(self, Ad, Bd, Tk):
        """(Mn values, Mp values, -Mp_0' of the kept rows) of one discretisation, memoised
        by the arrays' identity (:meth:`warm_dynamics`; the memo holds the arrays, so an
        identity is never reused while its entry lives)."""
        key = (id(Ad), id(Bd))
        hit = self._dyn_memo.get(key)
        if hit is None:
            Mn, Mp = dynamics_rows(Ad, Bd, Tk)
            hit = (Mn[:, self._ni, self._nj].ravel()[None, :],
                   Mp[1:, self._pi, self._pj].ravel()[None, :],
                   -Mp[0, self._rows_dyn].T, Ad, Bd)   # (negating either factor is exact)
            if len(self._dyn_memo) < DYNAMICS_MEMO:
                self._dyn_memo[key] = hit
        return hit[:3]

    def warm_dynamics(self, discretisations, Tk) -> None:
        """Compute the dynamics rows of the given (Ad, Bd) pairs ahead (a run whose CoM
        height changes has one per tick: done at start, not in the loop)."""
        for Ad, Bd in discretisations:
            self._dynamics_values(Ad, Bd, Tk)

    def _changed(self, name: str, key) -> bool:
        """Whether the inputs of the block ``name`` differ from the last tick's."""
        if self._keys.get(name) == key:
            return False
        self._keys[name] = key
        return True

    def values(self, d: TickData):
        """(Ax in CSC data order, lo, hi). Entries and bounds that cannot change between
        ticks of one problem (structural coefficients, the zero rows of the dynamics,
        the terminal and budget bounds) are written only when their inputs change."""
        Ax, lo, hi, init = self.static_values(d)
        return (Ax, *self.with_initial(lo, hi, d.psi0, init))

    def with_initial(self, lo, hi, psi0, init):
        """The bounds of the initial-state rows, Mn_0 psi_1 = -Mp_0 psi_0 (``init`` =
        -Mp_0' from :meth:`static_values`), written into lo, hi."""
        lo[self._dyn0] = hi[self._dyn0] = psi0 @ init
        return lo, hi

    def static_values(self, d: TickData):
        """(Ax, lo, hi, init): :meth:`values` but for the initial-state rows, which
        :meth:`with_initial` writes (everything else is the same for every initial state)."""
        v, lo, hi, S, pos = self._v, self._lo, self._hi, self.stack, self.pos
        key = (id(d.Ad), id(d.Bd))
        if self._dyn_key != key:
            vn, vp, self._nMp0T = self._dynamics_values(d.Ad, d.Bd, d.Tk)
            v[pos["Mn"]] = vn
            v[pos["Mp"]] = vp
            self._dyn_key = key
            self._dyn_ref = (d.Ad, d.Bd)          # keep them alive so the ids stay unique
        const = (d.hard_terminal, d.hd_max, d.h_max)
        if self._const_key != const:
            lo[S["dyn"]] = hi[S["dyn"]] = 0.0
            lo[S["term0"]] = hi[S["term0"]] = 0.0
            lo[S["term"]] = 0.0 if d.hard_terminal else -INF
            hi[S["term"]] = 0.0 if d.hard_terminal else INF
            hi[S["lo"]] = INF
            lo[S["hi"]] = -INF
            lo[S["hd"]] = -d.hd_max; hi[S["hd"]] = d.hd_max
            lo[S["h"]] = -d.h_max; hi[S["h"]] = d.h_max
            self._const_key = const
        # The indicator coefficients below change only when a sample crosses a phase
        # boundary or a footstep lands (every few ticks): they are written only then.
        # support: -indicator of the slot on each sample's lo / hi row, (2, N, m); a row
        # of _neg_eye per sample (its last row, index -1 = no slot, is zero)
        if self._changed("support", d.lo_slot.tobytes() + d.hi_slot.tobytes()):
            v[pos["lo"]] = self._neg_eye[d.lo_slot.T].reshape(2, -1)
            v[pos["hi"]] = self._neg_eye[d.hi_slot.T].reshape(2, -1)
        lo[S["lo"]] = d.lo.T
        hi[S["hi"]] = d.hi.T
        # slots: fixed value, unused (0), or reach from the foot stepped from; (2, m)
        free = d.slot_free
        prev = np.where(free, d.reach_prev_slot[None, :], -1)
        if self._changed("slot", prev.tobytes()):
            v[pos["slot"]] = (self._off[None] == prev[:, :, None]).reshape(2, -1) * -1.0
        off = np.where(d.reach_prev_slot[None, :] >= 0, 0.0, d.reach_prev.T)
        lo[S["slot"]] = np.where(free, d.reach_lo.T + off, d.slot_value)
        hi[S["slot"]] = np.where(free, d.reach_hi.T + off, d.slot_value)
        # eq. (15) on the row of the touchdown sample
        tk = np.where(free & (d.touchdown_k[None, :] > 0), d.touchdown_k[None, :], -1)
        if self._changed("reach15", (tk.tobytes(), d.com_distance)):
            ind = self._ar_k[None, :, None] == tk[:, None, :]              # (2, N, m)
            v[pos["reach15"]] = ind.reshape(2, -1)
            act = np.zeros((2, self.lay.N), dtype=bool)
            ax, j = np.nonzero(tk > 0)
            act[ax, tk[ax, j] - 1] = True
            lo[S["reach15"]] = np.where(act, -d.com_distance, -INF)
            hi[S["reach15"]] = np.where(act, d.com_distance, INF)
        v[pos["hull_n"]] = d.hull_n.T
        v[pos["hull_w"]] = -d.hull_w.transpose(2, 0, 1).reshape(2, -1)
        hb = self.blocks["hull"]
        lo[hb], hi[hb] = d.hull_lo, d.hull_hi
        if self.lay.terrain:
            if d.cop_lo is not None:
                lo[S["cop_abs"]], hi[S["cop_abs"]] = d.cop_lo.T, d.cop_hi.T
            else:
                lo[S["cop_abs"]], hi[S["cop_abs"]] = -INF, INF
            if d.region_lo is not None and self.lay.m:
                lo[S["region"]] = np.where(free, d.region_lo.T, -INF)
                hi[S["region"]] = np.where(free, d.region_hi.T, INF)
            else:
                lo[S["region"]], hi[S["region"]] = -INF, INF
        return v.copy(), lo.copy(), hi.copy(), self._nMp0T
