"""The paper's MPC (eqs. 8-15) as one sparse QP, built once, updated every tick.

Decision variables, per horizontal axis: the states psi_1..psi_N of eq. (8)
(states as variables, so the dynamics are banded equality rows instead of the
badly conditioned condensed Phi matrices of eq. 9) and the footstep slots
p_1..p_m (eq. 11). Nothing else: the inputs of eq. (8) are differences of the
states, u_k = (psi_{k+1} - psi_k) / T_k for the cop_dot and Hddot components
(the cop and hd rows of the exact discretisation are exactly that), so they are
substituted into the dynamics rows and the rate costs; the tracking errors
e_cop = cop - cop_ref(p), e_xi = xi - xi_ref(p), the step deviation d = p - p_planned
and the soft terminal residuals are substituted into the cost. The Hessian is
therefore not diagonal, but its sparsity pattern is fixed: tridiagonal bands
(cop_k, cop_{k+1}), (hd_k, hd_{k+1}) from the rate costs, dense (cop_k, p), (xi_k, p),
(p, p) blocks from the tracking terms (their values change every tick with the
CoP reference's slot weights), and (cop_N, xi_N), (cop_N, x_N) from the terminal
penalty. Per axis 5N + m variables (the former 9N + 2m + 2); m = 0 when step
adjustment is off, the fixed slots then being folded into the constants, and 3N
states (no hd, H) when CMP modulation is off (:class:`Layout`).

Cost (eq. 10, each term weighted by the interval length T_k):
    a1 |cop_dot|^2 + a2 |Hdot|^2 + a3 |Hddot|^2 + a4 |cop - cop_ref|^2
    + a5 |xi - xi_ref|^2 + a_step |p - p_planned|^2 + a_H |H|^2
    + a_term |cop_N - xi_N|^2 + a_term_com |cop_N - x_N|^2   (``mpc.terminal: soft``)
Constraints:
    dynamics (8), the xi, x and H rows (cop and hd are the integrals of the inputs);
    terminal (14): hd_N = 0, H_N = 0 exactly; with ``mpc.terminal: hard`` also
    cop_N = xi_N and cop_N = x_N (rows kept with infinite bounds when soft; an
    exact L1 penalty was measured to cost OSQP 10-50x more iterations);
    CoP inside the support polygon (14): per axis the box of the support feet, and
    in double support the hull's two slanted edges (rows that couple the axes);
    |p_i - x(t_touchdown)| <= l (15);
    documented extensions: |hd| <= hdot_max, |H| <= h_max (the upper body's
    torque and momentum budget), footstep reachability relative to the foot
    stepped from, and no lateral leg crossing (min_width > 0).
All rows live in one LinearConstraint with a FIXED sparsity pattern and row order
(:class:`FixedRows`): rows that a tick does not need (a fixed or unused slot's
reach row, eq. 15 before the touchdown enters the horizon, ...) stay in place with
zero coefficients or infinite bounds, and every coefficient that can be nonzero
(all slot columns on the support rows, all CoM samples on the eq. 15 rows, the
structural entries of the dynamics) is stored, zeros included. The Hessian has
its fixed pattern too (:class:`FixedCost`). Each tick only replaces the values,
the linear cost and the bounds.

Backends (``SparseDcmMpc(..., backend=)``):
    "osqp"   (default) a warm tick (every tick after the first good one) is solved
             first by the primal-dual active-set method of :mod:`drake_dcm.mpc.active_set`
             from the previous solution shifted in time (below): the rows that held
             at a bound there are guessed to hold now, the equality-constrained QP on
             them is solved exactly by one factorisation of the KKT matrix, and the
             guess is corrected until the KKT conditions hold (usually at once:
             ~0.4 ms at N = 100, against ~0.6 ms for OSQP's refactorisation and nine
             ADMM iterations, and a few factorisations where ADMM would crawl after
             a near-limit push). Its solutions are exact to round-off. Only a tick it
             cannot certify within ACTIVE_SET_ITERS factorisations goes to OSQP.
             OSQP: one persistent workspace (the ``osqp`` package): set up
             and factorised once; per tick ``update(q, l, u, Px, Ax)`` (a numeric
             refactorisation, no symbolic analysis) and an explicit warm start
             from the previous primal/dual solution, shifted in time by one tick
             and re-indexed when a footstep lands (the slots move by one). ADMM
             then runs along SCHEDULE: a few under-relaxed iterations with one
             termination check, and only the ticks that need more continue.
             OSQP's own Ruiz scaling is off: it would be recomputed on every
             matrix update (~40 % of the update's time); instead the variables and
             rows are equilibrated once, at setup, by a fixed diagonal scaling of
             the first tick's matrices (``_Scaling``), which keeps the iteration
             counts of OSQP's scaling at none of the per-tick cost. On top of it,
             each tick scales the inequality rows that the warm start holds
             active by ACTIVE_ROW_SCALE (3): a rho 9 times larger where the
             support bounds and budgets bind, which OSQP's single rho cannot give
             (measured after a 650 N push: capped ticks 52 -> 34, fallbacks 4 -> 0).
             An iterate ADMM leaves unacceptable at its cap gets a second
             active-set solve from there (ACTIVE_SET_AFTER) before the tick falls back.
    "drake"  the MathematicalProgram solved with Drake's OsqpSolver each tick (the
             original path; converts the program every call, dense Hessian: for
             tests only).
Both describe the same QP (``program_matrices`` reads the program back).
"""
from __future__ import annotations

import dataclasses as dc
import math
import time

import numpy as np
import scipy.sparse as sp
from pydrake.solvers import MathematicalProgram, OsqpSolver, SolverOptions

import osqp as _osqp

from drake_dcm.mpc.active_set import ActiveSetQP
from drake_dcm.model.dynamics import COP, H, HD, HDD, COPD, NU, NX, XI, X, discretize
from drake_dcm.mpc.problem import TickData, fold_fixed_slots, hull_samples

INF = np.inf
DYN = (XI, X, H)          # state components with a dynamics row (cop, hd: integrals of u)


@dc.dataclass
class MpcSolution:
    ok: bool
    status: str
    solve_time: float          # s, wall time of the whole tick's solve (update + OSQP)
    iterations: int
    times: np.ndarray          # (N+1,)
    psi: np.ndarray            # (2, N+1, 5), psi[:, 0] = initial state; hd and H scaled by m g
    slots: np.ndarray          # (m, 2) footstep slot positions
    slot_step: np.ndarray      # (m,) footstep index of each slot

    @property
    def u(self) -> np.ndarray:
        """(2, N, 2) inputs of eq. (8), cop_dot and Hddot: the cop and hd rows of the
        exact discretisation integrate them, so they are the states' differences / T_k."""
        u = np.empty((2, self.times.size - 1, NU))
        Tk = np.diff(self.times)[None, :]
        u[:, :, COPD] = np.diff(self.psi[:, :, COP], axis=1) / Tk
        u[:, :, HDD] = np.diff(self.psi[:, :, HD], axis=1) / Tk
        return u


class Layout:
    """Column indices of the decision vector: per axis [psi_1..psi_N, p_1..p_m].
    K: the number of leading samples with DSP hull rows (:func:`hull_samples`).
    ``cmp=False`` (modes without the hip strategy): hd and H are identically zero, so
    the states are [xi, x, cop] only, 3N instead of 5N per axis, and the H dynamics,
    terminal hd/H and budget rows go too (measured: 40 % cheaper ADMM iterations)."""

    def __init__(self, N: int, m: int, K: int | None = None, cmp: bool = True):
        self.N, self.m, self.cmp = N, m, bool(cmp)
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


def _structural_masks():
    """Entries of Ad, Bd that can be nonzero (the pattern of :func:`discretize`)."""
    Ad, Bd = discretize(np.array([0.013, 0.021]), np.array([3.1, 3.7]), np.array([0.3, -0.2]),
                        np.array([0.4, -0.5]))
    return np.any(Ad != 0.0, axis=0), np.any(Bd != 0.0, axis=0)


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
    Ad, Bd = discretize(np.array([0.013, 0.021]), np.array([3.1, 3.7]), np.array([0.3, -0.2]),
                        np.array([0.4, -0.5]))
    Mn, Mp = dynamics_rows(Ad, Bd, np.array([0.013, 0.021]))
    return np.any(Mn != 0.0, axis=0), np.any(Mp != 0.0, axis=0)


def _csc_pattern(rows, cols, shape):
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
            # at sample k (indicator coefficients): short rows, so the KKT system
            # keeps its band (one dense row per slot over all x_k was measured to cost
            # 40 % more refactorisation time).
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
        self.n_rows = r
        rows, cols = np.concatenate(rows), np.concatenate(cols)
        self.nnz = rows.size
        perm, self.indices, self.indptr = _csc_pattern(rows, cols, (r, lay.n))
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
        self._const_key = None
        self._keys = {}
        # Row indices of the per-axis blocks stacked over the axes, (2, n) each.
        empty = np.zeros((2, 0), dtype=int)
        self.stack = {name: np.stack([self.blocks[(ax, name)] for ax in range(2)])
                      if (0, name) in self.blocks else empty
                      for name in ("dyn", "lo", "hi", "term0", "term", "slot", "reach15", "hd", "h")}
        self._dyn0 = self.stack["dyn"][:, :nd]          # the rows of the first interval

    def matrix(self, Ax: np.ndarray) -> sp.csc_matrix:
        return sp.csc_matrix((Ax, self.indices, self.indptr), shape=(self.n_rows, self.lay.n))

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
            Mn, Mp = dynamics_rows(d.Ad, d.Bd, d.Tk)
            self._nMp0T = -Mp[0, self._rows_dyn].T      # (negating either factor is exact)
            v[pos["Mn"]] = Mn[:, self._ni, self._nj].ravel()[None, :]
            v[pos["Mp"]] = Mp[1:, self._pi, self._pj].ravel()[None, :]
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
        return v.copy(), lo.copy(), hi.copy(), self._nMp0T


class FixedCost:
    """The Hessian (upper triangle, fixed CSC pattern) and linear cost of a tick.

    Least squares sum_j w_j (g_j . z - h_j)^2 with the inputs, tracking errors, step
    deviations and terminal residuals written in the states and slots (see the
    module docstring). Constant entries are stored once; ``values(d)`` writes the
    slot-coupling entries (cop_k, p), (xi_k, p), (p, p) and the linear cost."""

    REG = 2e-9    # tiny diagonal regularisation: keeps the KKT system well posed

    def __init__(self, lay: Layout, Tk: np.ndarray, weights, mg: float):
        self.lay = lay
        N, m = lay.N, lay.m
        Tk = np.asarray(Tk, dtype=float)
        w = weights
        self.wr_cop = w.cop_rate / Tk                     # on (cop_{k+1} - cop_k)^2, k = 0..N-1
        self.wr_hd = w.hddot * mg**2 / Tk
        self.w_cop = w.cop_tracking * Tk                  # samples 1..N
        self.w_xi = w.dcm_tracking * Tk
        self.w_step = w.step_adjustment
        k1 = np.arange(1, N + 1)
        rows, cols, v0 = [], [], []
        self.var = {}
        pos = 0

        def add(rr, cc, val, name=None, ax=0):
            nonlocal pos
            rr, cc = np.broadcast_arrays(np.asarray(rr), np.asarray(cc))
            val = np.broadcast_to(np.asarray(val, dtype=float), rr.shape).ravel().copy()
            rr, cc = np.minimum(rr, cc).ravel(), np.maximum(rr, cc).ravel()
            rows.append(rr); cols.append(cc)
            v0.append(val)
            if name is not None:
                self.var[(ax, name)] = slice(pos, pos + rr.size)
            pos += rr.size
        iu, ju = np.triu_indices(m)
        self._iu, self._ju = iu, ju
        for ax in range(2):
            diag = np.zeros((N, NX))
            nxt = np.zeros(N)                           # rate weight of interval k (after sample k)
            nxt[:-1] = self.wr_cop[1:]
            diag[:, COP] = self.wr_cop + nxt + self.w_cop
            nxt[:-1] = self.wr_hd[1:]
            diag[:, HD] = self.wr_hd + nxt + w.hdot * mg**2 * Tk
            diag[:, H] = w.angular_momentum * mg**2 * Tk
            diag[:, XI] = self.w_xi
            diag[-1, COP] += w.terminal + w.terminal_com
            diag[-1, XI] += w.terminal
            diag[-1, X] += w.terminal_com
            comps = lay.comps[None, :]
            add(lay.S(ax, k1[:, None], comps), lay.S(ax, k1[:, None], comps),
                2.0 * diag[:, lay.comps] + self.REG)
            add(lay.S(ax, k1[:-1], COP), lay.S(ax, k1[1:], COP), -2.0 * self.wr_cop[1:])
            if lay.cmp:
                add(lay.S(ax, k1[:-1], HD), lay.S(ax, k1[1:], HD), -2.0 * self.wr_hd[1:])
            add(lay.S(ax, N, COP), lay.S(ax, N, np.array([XI, X])),
                -2.0 * np.array([w.terminal, w.terminal_com]))
            add(lay.S(ax, k1[:, None], COP), lay.P(ax, np.arange(m))[None, :], 0.0, name="cp", ax=ax)
            add(lay.S(ax, k1[:, None], XI), lay.P(ax, np.arange(m))[None, :], 0.0, name="xp", ax=ax)
            add(lay.P(ax, iu), lay.P(ax, ju), 0.0, name="pp", ax=ax)
        rows, cols = np.concatenate(rows), np.concatenate(cols)
        self._v = np.concatenate(v0)
        self.nnz = rows.size
        perm, self.indices, self.indptr = _csc_pattern(rows, cols, (lay.n, lay.n))
        inv = np.empty_like(perm)
        inv[perm] = np.arange(perm.size)
        self._v = self._v[perm]                  # CSC data order; pos: CSC positions
        self.pos = {name: np.stack([inv[self.var[(ax, name)]] for ax in range(2)])
                    for name in ("cp", "xp", "pp")}
        self._pp_diag = np.where(iu == ju, self.REG + 2.0 * self.w_step, 0.0)
        self._m2wc, self._m2wx = -2.0 * self.w_cop[:, None], -2.0 * self.w_xi[:, None]
        self._m2wr = (-2.0 * self.wr_cop[0], -2.0 * self.wr_hd[0])
        self._q = np.zeros(lay.n)
        self._cop1 = np.array([lay.S(ax, 1, COP) for ax in range(2)])
        self._hd1 = np.array([lay.S(ax, 1, HD) for ax in range(2)] if lay.cmp else [], dtype=int)
        self._cop = np.stack([lay.S(ax, k1, COP) for ax in range(2)])
        self._xi = np.stack([lay.S(ax, k1, XI) for ax in range(2)])
        self._p = np.stack([lay.P(ax, np.arange(m)) for ax in range(2)])

    def matrix(self, Px: np.ndarray) -> sp.csc_matrix:
        n = self.lay.n
        return sp.csc_matrix((Px, self.indices, self.indptr), shape=(n, n))

    def values(self, d: TickData):
        """(Px in CSC data order of the upper triangle, q)."""
        Px, q = self.static_values(d)
        return Px, self.with_initial(q, d.psi0)

    def with_initial(self, q, psi0):
        """q with the initial state's terms (the first CoP and hd rates), in place."""
        q[self._cop1] += self._m2wr[0] * psi0[:, COP]
        if self.lay.cmp:
            q[self._hd1] = self._m2wr[1] * psi0[:, HD]
        return q

    def static_values(self, d: TickData):
        """(Px, q) but for the initial state's terms (:meth:`with_initial`)."""
        Rw, Xw = d.Rw[1:], d.Xw                             # (N, m)
        wc, wx = self.w_cop, self.w_xi
        v, pos = self._v, self.pos
        v[pos["cp"]] = (self._m2wc * Rw).ravel()[None, :]
        v[pos["xp"]] = (self._m2wx * Xw).ravel()[None, :]
        pp = 2.0 * ((Rw.T * wc) @ Rw + (Xw.T * wx) @ Xw)
        v[pos["pp"]] = (pp[self._iu, self._ju] + self._pp_diag)[None, :]
        q = self._q
        rc = d.r0[1:].T * wc                                 # (2, N)
        rx = d.xr0.T * wx
        q[self._cop] = -2.0 * rc
        q[self._xi] = -2.0 * rx
        q[self._p] = 2.0 * (rc @ Rw + rx @ Xw) - 2.0 * self.w_step * d.slot_nominal.T
        return v.copy(), q.copy()


class _Scaling:
    """A fixed Ruiz equilibration of the KKT data, computed once from the first tick:
    z = D zs, rows scaled by E, cost by c. OSQP then runs unscaled (scaling=0), so
    its matrix updates do not recompute the scaling."""

    def __init__(self, P: sp.csc_matrix, A: sp.csc_matrix, q: np.ndarray, iters: int = 10):
        n, mr = A.shape[1], A.shape[0]
        D, E, c = np.ones(n), np.ones(mr), 1.0
        Pf = (P + sp.triu(P, 1).T).tocsc()
        Ps, As = Pf.copy(), A.copy()
        for _ in range(iters):
            cn = np.maximum(abs(Ps).max(axis=0).toarray().ravel(), abs(As).max(axis=0).toarray().ravel())
            rn = abs(As).max(axis=1).toarray().ravel()
            cn[cn < 1e-4] = 1.0
            rn[rn < 1e-4] = 1.0
            dd = 1.0 / np.sqrt(np.minimum(cn, 1e4))
            ee = 1.0 / np.sqrt(np.minimum(rn, 1e4))
            D *= dd; E *= ee
            Ps = sp.diags(dd) @ Ps @ sp.diags(dd)
            As = sp.diags(ee) @ As @ sp.diags(dd)
            # cost scaling (as OSQP): mean column norm of P and |q|
            pn = np.mean(abs(Ps).max(axis=0).toarray().ravel())
            qn = np.abs(D * q * c).max()
            pq = max(pn, qn)
            g = 1.0 / (1.0 if pq < 1e-4 else min(pq, 1e4))
            Ps = Ps * g
            c *= g
        self.D, self.E, self.c = D, E, c
        self.Dc = D * c
        self.Dinv = 1.0 / D
        self.cE = c / E
        self.Ec = E / c

    def setup_perms(self, P: sp.csc_matrix, A: sp.csc_matrix):
        """Per-entry factors of the CSC data arrays of P (upper) and A."""
        rowsP = np.repeat(np.arange(P.shape[1]), np.diff(P.indptr))
        self.fP = self.c * self.D[P.indices] * self.D[rowsP]
        colsA = np.repeat(np.arange(A.shape[1]), np.diff(A.indptr))
        self.fA = self.E[A.indices] * self.D[colsA]


def _interpolate(v, a, b, f):
    va = v[a]
    return va + f * (v[b] - va)


class SparseDcmMpc:
    """The sparse formulation, solved each tick (see the module docstring).

    ``backend="osqp"`` (default) keeps one OSQP workspace across ticks (see the module
    docstring); ``backend="drake"`` solves the program with Drake's OsqpSolver.
    """

    ACCEPT_PRIM = 1e-3     # m: constraint violation tolerated in an iteration-capped solve (1 mm)
    ACCEPT_DUAL = 1e-2     # cost-gradient residual tolerated in an iteration-capped solve
    SCALING_ITERS = 2      # fixed Ruiz equilibration at setup (0: none); 10 was measured to
                           # slow paper_fig2 to 60 iterations and 1e-3 m errors, 2 gives 20 and 7e-5
    OSQP_SCALING = 0       # OSQP's own (per-update) scaling iterations
    # Infinite bounds are given to OSQP as +-LOOSE (m): OSQP refactorises its KKT matrix
    # whenever a row changes type (loose <-> inequality <-> equality), which rows like the
    # DSP hull edges and eq. (15) would do every few ticks; finite bounds keep the types.
    LOOSE = 1e5
    # The ADMM schedule of a tick: phases (iterations, termination-check interval,
    # relaxation alpha), each continuing from the last one's iterate; None: up to
    # max_iter. Measured on bench's sequence:
    #   - from the shifted warm start a tick meets eps in fewer iterations
    #     under-relaxed than with OSQP's default alpha 1.6 (N = 100, median with a
    #     check every iteration: 13 with 1.6, 10 with 1.5, 9 with 1.4, 6 with 1.2);
    #   - it stops less accurately: the largest deviation of the planned CoP from a
    #     1e-9 solution, N = 100 / 200, was 5.9e-5 / 8.8e-5 with 1.6 and 8.4e-5 / 3.4e-4
    #     with 1.4 (at N = 200 mostly in the horizon's last samples, 2.3 s ahead, which
    #     each tick re-plans; during the push 2.6e-4 at 0.1 s ahead), while the commanded
    #     CoP stayed within 6.2e-5 of the condensed reference (bench); with 1.2 even
    #     N = 100 was 2.2e-4 off;
    #   - a termination check costs about as much as an iteration, and with 1.4 88 % of
    #     the ticks converge within 9 iterations, none within 4: one check at 9, then
    #     every 3 to 15;
    #   - the near-limit ticks that run on to 100 and more iterations do better with
    #     the default alpha and sparser checks: on three recorded near-limit pushes,
    #     28, 39 and 26 ticks at the iteration cap, against 35, 44 and 39 with one
    #     phase of alpha 1.6 and a check every 5 (the schedule before).
    SCHEDULE = ((9, 9, 1.4), (6, 3, 1.4), (None, 10, 1.6))
    # Wall-clock limit of one OSQP solve (s; 0 = none, given to OSQP as its default 1e10).
    # Off in simulation, where it would make the results depend on the machine's load;
    # ``drake-dcm controller`` sets it (``--mpc-time-limit``) so that a hard tick cannot
    # stall the real-time loop.
    TIME_LIMIT = 0.0
    # Per-tick scaling of the active inequality rows (see _solve_osqp); 1: off.
    ACTIVE_ROW_SCALE = 3.0
    ACTIVE_DUAL = 1e-6     # |y| above this fraction of max |y|: the row is active
    COLD_EPS = 0.1         # tolerance factor of cold-started solves
    # A warm tick is first solved by the active-set method (drake_dcm.mpc.active_set) from
    # the shifted warm start, with at most ACTIVE_SET_ITERS factorisations; only when it
    # does not meet the KKT conditions does ADMM (SCHEDULE) solve the tick, from the same
    # warm start, and an iterate ADMM leaves unacceptable at its cap gets a second
    # active-set solve (at most ACTIVE_SET_AFTER). 0: off. Measured on six cases of the
    # sweep (sweep-case MPC time 1.80 -> 1.11 s): from the warm start the active set
    # is right, or one or two rows off, on most ticks, and one factorisation with a
    # refinement step (~0.3 ms at N = 100) is less than OSQP's refactorisation and nine
    # ADMM iterations (~0.6 ms); after near-limit pushes, where ADMM ran to its cap on
    # up to 38 ticks of a run with mm-level errors, the method converges in a few
    # (10 rather than 6 factorisations: no ADMM tick left on a 700 N backward run).
    ACTIVE_SET_ITERS = 10
    ACTIVE_SET_AFTER = 12
    # ADMM's cap on the ticks after a failed one. A run of failures is mostly a fall,
    # where the QPs are typically infeasible and every part of a tick runs to its limit
    # (~11 ms a tick); the active-set solves keep their limits, because on near-limit
    # backward pushes they are what ends such runs (measured: with 6 factorisations
    # after ADMM instead of 12, 800-810 N backward in cop+steps+cmp fell). 50 gave the
    # same verdicts on those edge cases, 8 % less time on six falling ones.
    STREAK_ITER = 50

    def __init__(self, N: int, m: int, Tk: np.ndarray, weights, mg: float, eps: float = 1e-5,
                 backend: str = "osqp", max_iter: int = 150, shift_warm_start: bool = True,
                 free_slots: bool = True, cmp: bool = True):
        """``free_slots=False`` (step adjustment off): the slots are folded into the
        constants (:func:`fold_fixed_slots`) and the QP has no slot columns.
        ``cmp=False`` (CMP modulation off): no hd and H states (:class:`Layout`).

        ``max_iter``: the real-time iteration cap (~30 us an iteration at N = 100, ~26 us
        a termination check). After pushes near the recoverable limit the support
        bounds (and with the CMP the |H| budget) stay active over many samples and ADMM
        converges slowly, in every mode (a cold OSQP needed thousands of iterations on
        such ticks, an interior-point solver 8-10); the cap bounds the
        tick near 5 ms, the iterate is used when it passes ACCEPT_PRIM / ACCEPT_DUAL and
        the next ticks continue from it. Measured on the sweep's bisection (3 cells):
        400 -> 150 moved one max recovered force by one 5 N step and cut the time 40 %;
        100 gave more fallback ticks (8 on a 320 N lateral push, against <= 5)."""
        if backend not in ("osqp", "drake"):
            raise ValueError(f"backend: must be osqp or drake, got {backend!r}")
        self.backend = backend
        self.free_slots = free_slots
        self.lay = Layout(N, m if free_slots else 0, hull_samples(Tk), cmp=cmp)
        self.rows = FixedRows(self.lay)
        self.cost = FixedCost(self.lay, Tk, weights, mg)
        self.eps, self.max_iter = eps, max_iter
        self.shift_warm_start = shift_warm_start
        self.prog = MathematicalProgram()
        self.z = self.prog.NewContinuousVariables(self.lay.n, "z")
        self.constraint = None
        self.quadratic = None
        self.solver = OsqpSolver()
        self.options = SolverOptions()
        for name, value in (("eps_abs", eps), ("eps_rel", eps), ("max_iter", 20000),
                            ("polishing", 1), ("verbose", 0)):
            self.options.SetOption(self.solver.solver_id(), name, value)
        self.guess = np.zeros(self.lay.n)
        self.workspace = None
        self.scaling = None
        self.last_data = None        # (Px, q, Ax, lo, hi) of the last tick
        self._prev = None            # (t, x, y, slot_step) of the last good solution
        self._offsets = np.concatenate([[0.0], np.cumsum(Tk)])
        self._shift_cache = {}
        self.timing = {}             # s, per phase of the last solve
        self._active = None          # the ActiveSetQP, made on first use
        self._streak = 0             # ticks failed in a row
        self.last_status = None      # how the last tick was solved
        self.last_info = None        # OSQP's info of the last tick that ran ADMM
        self._static = {}            # TickData.key -> its QP data (see solve)

    # ------------------------------------------------------------ description
    def program_matrices(self):
        """(P, q, A, lo, hi) as the MathematicalProgram describes them (P = Hessian)."""
        if self.last_data is not None:
            self._update_program(*self.last_data)
        n = self.lay.n
        P = np.zeros((n, n)); qv = np.zeros(n)
        for b in self.prog.quadratic_costs():
            idx = np.array([self.prog.FindDecisionVariableIndex(v) for v in b.variables()])
            P[np.ix_(idx, idx)] += b.evaluator().Q()
            qv[idx] += b.evaluator().b()
        ev = self.constraint.evaluator()
        idx = np.array([self.prog.FindDecisionVariableIndex(v) for v in self.constraint.variables()])
        A = np.zeros((ev.num_constraints(), n))
        A[:, idx] = ev.GetDenseA()
        return P, qv, A, ev.lower_bound(), ev.upper_bound()

    def full_hessian(self, Px):
        Pu = self.cost.matrix(Px)
        return (Pu + sp.triu(Pu, 1).T).toarray()

    def _update_program(self, Px, q, Ax, lo, hi):
        A = self.rows.matrix(Ax)
        Q = self.full_hessian(Px)
        if self.constraint is None:
            self.constraint = self.prog.AddLinearConstraint(A, lo, hi, self.z)
            self.quadratic = self.prog.AddQuadraticCost(Q, q, self.z, is_convex=True)
        else:
            self.constraint.evaluator().UpdateCoefficients(A, lo, hi)
            self.quadratic.evaluator().UpdateCoefficients(Q, q, 0.0, is_convex=True)

    # ------------------------------------------------------------ solve
    # QP data memoised per TickData.key (ticks whose data repeat but for the initial
    # state; the sweep's cases of one mode without step adjustment meet the same ticks
    # again), at most this many (~100 kB each at N = 100; a paper_comparison run has 620).
    STATIC_MEMO = 1024

    def solve(self, d: TickData) -> MpcSolution:
        t0 = time.perf_counter()
        given = d
        hit = self._static.get(d.key) if d.key is not None else None
        if hit is None:
            if not self.free_slots:
                d = fold_fixed_slots(d)
            Ax, lo, hi, init = self.rows.static_values(d)
            Px, q = self.cost.static_values(d)
            if given.key is not None and len(self._static) < self.STATIC_MEMO:
                self._static[given.key] = hit = (d, Px, q, Ax, lo, hi, init)
        if hit is not None:            # (the memoised arrays are not written)
            dd, Px, q, Ax, lo, hi, init = hit
            d = dd if dd.psi0 is given.psi0 else dd.with_psi0(given.psi0)
            lo, hi, q = lo.copy(), hi.copy(), q.copy()
        lo, hi = self.rows.with_initial(lo, hi, d.psi0, init)
        q = self.cost.with_initial(q, d.psi0)
        self.last_data = (Px, q, Ax, lo, hi)
        t1 = time.perf_counter()
        self.timing = dict(values=t1 - t0)
        if self.backend == "drake":
            self._update_program(Px, q, Ax, lo, hi)
            result = self.solver.Solve(self.prog, self.guess, self.options)
            z = result.GetSolution(self.z)
            ok = bool(result.is_success()) and bool(np.all(np.isfinite(z)))
            if ok:
                self.guess = z
            status = str(result.get_solution_result()).split(".")[-1]
            iters = int(result.get_solver_details().iter)
            z = self._project(d, z)
        else:
            z, ok, status, iters = self._solve_osqp(d, Px, q, Ax, lo, hi)
        t2 = time.perf_counter()
        psi, slots = extract(d, self.lay, z)
        if not self.free_slots:
            slots = np.where((given.slot_step >= 0)[:, None], given.slot_fixed, 0.0)
        t3 = time.perf_counter()
        self.timing["extract"] = t3 - t2
        return MpcSolution(ok=ok, status=status, solve_time=t3 - t0,
                           iterations=iters, times=d.times, psi=psi, slots=slots,
                           slot_step=given.slot_step)

    OSQP_SETTINGS = {}     # extra OSQP settings (tuning experiments)

    def settings(self):
        # A fixed rho-adaptation interval: OSQP's default (0) derives it from the measured
        # setup time, which would make the iterates, and a sweep's verdicts at the edge,
        # depend on the machine's load.
        max_iter, check, alpha = self._phase(0)
        out = dict(eps_abs=self.eps, eps_rel=self.eps, max_iter=max_iter, polishing=False,
                   verbose=False, warm_starting=True, adaptive_rho=True,
                   adaptive_rho_interval=25, time_limit=float(self.TIME_LIMIT or 1e10),
                   check_termination=check, scaling=self.OSQP_SCALING, alpha=alpha)
        out.update(self.OSQP_SETTINGS)
        return out

    def solver_handles(self) -> list:
        """The objects a copy of this MPC's state shares instead of copying: the solver
        workspaces (OSQP's, the active-set factorisation), the program and the memoised
        QP data. Everything else they hold is rewritten before each use, except OSQP's
        rho (its adaptation persists across ticks): see :meth:`solver_state` /
        :meth:`set_solver_state`. (And OSQP's iterate on a cold tick: only while no tick
        has been solved yet.)"""
        return [self.workspace, self.last_info, self._active, self.prog,
                self.z, self.solver, self.options, self.constraint, self.quadratic,
                self.scaling, self._shift_cache, self._static]

    def solver_state(self):
        return None if self.workspace is None else float(self.workspace._solver.get_settings().rho)

    def set_solver_state(self, rho) -> None:
        if rho is not None and self.solver_state() != rho:
            self.workspace._solver.update_rho(rho)

    def _active_set_solve(self, qp, z0, y0, max_iter: int, t_start: float):
        """The active-set solve of the scaled QP ``qp`` from (z0, y0): (z, y, iterations)
        when it meets the KKT conditions within ``max_iter`` factorisations (and, in real
        time, before TIME_LIMIT from ``t_start``), else None."""
        if self._active is None:
            # Left out of the factorisation while none of their rows binds: the DSP hull
            # edges (they couple the axes) and eq. (15) (it couples every sample's CoM with
            # every slot). Measured at N = 100, cop+steps+cmp: refactorisation 170 ->
            # 99 us; on the sweep's runs neither binds on most ticks.
            R = self.rows
            self._active = ActiveSetQP(
                self.cost.matrix(self.cost._v), R.matrix(R._v),
                groups=[R.blocks["hull"], R.stack["reach15"].ravel()])
        deadline = t_start + self.TIME_LIMIT if self.TIME_LIMIT else None
        zs, ys, k, ok = self._active.solve(*qp, z0, y0, max_iter=max_iter,
                                           deadline=deadline)
        return (zs, ys, k) if ok and math.isfinite(zs @ zs) else None

    def _setup(self, Px, q, Ax, lo, hi):
        P, A = self.cost.matrix(Px), self.rows.matrix(Ax)
        sc = _Scaling(P, A, q, iters=self.SCALING_ITERS)
        sc.setup_perms(P, A)
        self.scaling = sc
        ws = _osqp.OSQP()
        ws.setup(self.cost.matrix(Px * sc.fP), q * sc.Dc, self.rows.matrix(Ax * sc.fA),
                 np.maximum(lo, -self.LOOSE) * sc.E, np.minimum(hi, self.LOOSE) * sc.E,
                 **self.settings())
        self.workspace = ws
        self._act = None             # the rows scaled by ACTIVE_ROW_SCALE, and their data

    def _solve_osqp(self, d, Px, q, Ax, lo, hi):
        tm = self.timing
        t0 = time.perf_counter()
        # The per-tick calls go to osqp's extension object directly: the Python
        # wrapper's argument clipping (ours are finite already), result namespaces and
        # derivative cache were measured at ~50 us a tick (4 % of it).
        fresh = self.workspace is None
        if fresh:
            self._setup(Px, q, Ax, lo, hi)
        sc = self.scaling
        solver = self.workspace._solver
        warm = self._prev is not None
        if warm:
            x0, y0 = self._warm(d)
        t1 = time.perf_counter()
        E = sc.E
        if warm and self.ACTIVE_ROW_SCALE != 1.0:
            # The inequality rows the warm start holds active get their scaling times
            # ACTIVE_ROW_SCALE: ADMM's penalty on a row goes with the square of its
            # scaling, so this is a larger rho where the support bounds and budgets
            # bind (OSQP has one rho for all inequality rows). The matrix is
            # refactorised every tick anyway, so the per-tick scaling costs no extra
            # factorisation.
            ay = np.abs(y0)
            act = (ay > self.ACTIVE_DUAL * ay.max()) & (lo < hi)
            if self._act is None or not np.array_equal(act, self._act):
                r = np.where(act, self.ACTIVE_ROW_SCALE, 1.0)
                Ea = sc.E * r
                self._act = act
                self._row_scaled = (Ea, sc.fA * r[self.rows.indices], sc.c / Ea, Ea / sc.c)
            E, fA, cE, Ec = self._row_scaled
        else:
            fA, cE, Ec = sc.fA, sc.cE, sc.Ec
        # this tick's QP as OSQP has it (scaled): P_x, q, A_x, l, u
        qp = (Px * sc.fP, q * sc.Dc, Ax * fA, np.maximum(lo, -self.LOOSE) * E,
              np.minimum(hi, self.LOOSE) * E)
        refined, iters, z = None, 0, None

        def unscale(xs, ys):
            """A scaled solution -> (z, y) of the tick's QP (z projected)."""
            return self._project(d, np.asarray(xs) * sc.D), np.asarray(ys) * Ec
        if warm and self.ACTIVE_SET_ITERS:
            refined = self._active_set_solve(qp, x0 * sc.Dinv, y0 * cE, self.ACTIVE_SET_ITERS, t1)
        ta = t2 = time.perf_counter()
        if refined is None:
            ws = self.workspace
            if not fresh:            # (the set-up has this tick's data, unscaled rows)
                Pxs, qs, Axs, ls, us = qp
                solver.update_data_vec(q=qs, l=ls, u=us)
                solver.update_data_mat(P_x=Pxs, P_i=None, A_x=Axs, A_i=None)
            t2 = time.perf_counter()
            if warm:
                solver.warm_start(x0 * sc.Dinv, y0 * cE)
            else:
                # A cold start (the first tick) has no earlier solution to refine over the
                # next ticks: solve it tighter, so that it is as exact as the warm ones.
                ws.update_settings(eps_abs=self.eps * self.COLD_EPS, eps_rel=self.eps * self.COLD_EPS)
            iters = self._run(ws, t1)
            if not warm:
                ws.update_settings(eps_abs=self.eps, eps_rel=self.eps)
        t3 = time.perf_counter()
        S = _osqp.SolverStatus
        if refined is not None:
            good, status = True, f"solved (active set, {refined[2]} iterations)"
        else:
            info = solver.info
            self.last_info = info
            status = str(info.status)
            good = info.status_val == S.OSQP_SOLVED
            if info.status_val in (S.OSQP_SOLVED_INACCURATE, S.OSQP_MAX_ITER_REACHED,
                                   S.OSQP_TIME_LIMIT_REACHED):
                # Real-time iteration cap: accept the iterate only when it is primal
                # feasible to ACCEPT_PRIM (m) and near-stationary (ACCEPT_DUAL); the warm
                # start lets the next ticks continue converging. Else the active-set
                # solve may finish from the iterate; otherwise the tick falls back.
                z, y = unscale(solver.solution.x, solver.solution.y)
                prim, dual = self._residuals(z, y, Px, q, Ax, lo, hi)
                good = prim <= self.ACCEPT_PRIM and dual <= self.ACCEPT_DUAL
                if good:
                    status += " (accepted)"
                elif self.ACTIVE_SET_AFTER:
                    refined = self._active_set_solve(
                        qp, np.asarray(solver.solution.x), np.asarray(solver.solution.y),
                        self.ACTIVE_SET_AFTER, t1)
                    if refined is not None:
                        good, status = True, f"solved (active set after ADMM, {refined[2]} iterations)"
        if refined is not None:
            z, y = unscale(*refined[:2])
            iters += refined[2]
        elif z is None:
            z, y = unscale(solver.solution.x, solver.solution.y)
        self.last_status = status
        # All finite, and none absurdly large, in one reduction (NaN and inf propagate).
        ok = bool(good) and math.isfinite(z @ z)
        self._streak = 0 if ok else self._streak + 1
        if ok:
            # (after a failure the next tick starts from the last good solution, shifted
            # by the time since: what the fallback commands too)
            self._prev = (d.t, z, y, d.slot_step)    # (the builder's array, never written)
        tm.update(warm=t1 - t0, active_set=ta - t1, update=t2 - ta, osqp_solve=t3 - t2,
                  project=time.perf_counter() - t3)
        return z, ok, status, iters

    def _cap(self) -> int:
        """ADMM's iteration cap this tick: max_iter, or STREAK_ITER after a failed tick."""
        return self.max_iter if self._streak == 0 else min(self.max_iter, self.STREAK_ITER)

    def _phase(self, i: int, done: int = 0):
        """(max_iter, check_termination, alpha) of SCHEDULE's phase i, ``done``
        iterations into the tick."""
        n, check, alpha = self.SCHEDULE[i]
        rest = self._cap() - done
        return (rest if n is None else min(n, rest)), check, alpha

    def _run(self, ws, t_start: float) -> int:
        """OSQP's solve along SCHEDULE; the total iteration count. ``t_start``: when the
        tick's OSQP work began (TIME_LIMIT covers all the phases)."""
        solver, st = ws._solver, ws.settings
        S = _osqp.SolverStatus
        if self.TIME_LIMIT:
            # what the active-set solve before left of the tick's budget
            st.time_limit = max(self.TIME_LIMIT - (time.perf_counter() - t_start), 1e-9)
            solver.update_settings(st)
        solver.solve()
        iters = int(solver.info.iter)
        for i in range(1, len(self.SCHEDULE)):
            limit = self.TIME_LIMIT - (time.perf_counter() - t_start) if self.TIME_LIMIT else 1e10
            if (iters >= self._cap() or limit <= 0 or solver.info.status_val not in
                    (S.OSQP_MAX_ITER_REACHED, S.OSQP_SOLVED_INACCURATE)):
                break
            # OSQP starts every solve from its last iterate (warm_starting), so this
            # continues the same ADMM run.
            st.max_iter, st.check_termination, st.alpha = self._phase(i, iters)
            st.time_limit = limit
            solver.update_settings(st)
            solver.solve()
            iters += int(solver.info.iter)
        if iters > self._phase(0)[0] or self.TIME_LIMIT:   # back to the first phase
            st.max_iter, st.check_termination, st.alpha = self._phase(0)
            st.time_limit = float(self.TIME_LIMIT or 1e10)
            solver.update_settings(st)
        return iters

    def _residuals(self, z, y, Px, q, Ax, lo, hi):
        """Unscaled primal (max constraint violation) and dual (max |Pz + q + A'y|) residuals."""
        A = self.rows.matrix(Ax)
        Pu = self.cost.matrix(Px)
        Az = A @ z
        prim = float(np.max(np.maximum(lo - Az, 0.0) + np.maximum(Az - hi, 0.0)))
        Pz = Pu @ z + Pu.T @ z - Pu.diagonal() * z
        dual = float(np.max(np.abs(Pz + q + A.T @ y)))
        return prim, dual

    def _project(self, d, z):
        """Make the single-variable equalities exact (ADMM meets them to eps only):
        fixed / unused slots, and hd = H = 0 when the CMP is off in a layout that keeps
        those states."""
        lay, N, nx = self.lay, self.lay.N, self.lay.nx
        zz = z.reshape(2, lay.per_axis)
        fixed = ~d.slot_free                                         # (2, m)
        if fixed.any():
            p = zz[:, nx * N:]
            p[fixed] = d.slot_value[fixed]
        if d.hd_max == 0.0 and lay.cmp:
            for c in lay.col[[HD, H]]:
                zz[:, c:nx * N:nx] = 0.0
        return z

    # ------------------------------------------------------------ warm start
    def _shift_maps(self, dt):
        """Index maps (primal, dual) that move a solution dt later on the sample grid:
        each new sample k is the linear interpolation of the old solution at
        t_k + dt (the last sample is held); slots and non-sample rows are kept.
        A map (a, b, f) gives new = old[a] + f (old[b] - old[a])."""
        key = round(dt * 1e12)          # (round without digits: an int, 20 times faster)
        w = self._shift_cache.get(key)
        if w is None:
            lay, R, N = self.lay, self.rows, self.lay.N
            off = self._offsets
            tq = off[1:] + dt                                 # new samples 1..N, old time axis
            s = np.clip(np.searchsorted(off[1:], tq, side="right") - 1, 0, N - 1)
            s1 = np.minimum(s + 1, N - 1)
            span = np.where(s1 > s, off[1:][s1] - off[1:][s], 1.0)
            frac = np.where(s1 > s, np.clip((tq - off[1:][s]) / span, 0.0, 1.0), 0.0)

            def shift_map(n, blocks):
                """blocks: index arrays (N or K samples, c components) of the entries
                that move with the samples; every other entry is kept as it is."""
                a, b, f = np.arange(n), np.arange(n), np.zeros(n)
                for rw in blocks:
                    K = rw.shape[0]
                    a[rw] = rw[np.minimum(s[:K], K - 1)]
                    b[rw] = rw[np.minimum(s1[:K], K - 1)]
                    f[rw] = frac[:K, None]
                return a, b, f
            k1 = np.arange(1, N + 1)
            xb = [lay.S(ax, k1[:, None], lay.comps[None, :]) for ax in range(2)]
            S = R.stack
            yb = [S["dyn"][ax].reshape(N, len(lay.dyn)) for ax in range(2)]
            yb += [S[name][ax][:, None] for name in ("lo", "hi", "hd", "h", "reach15") for ax in range(2)]
            yb.append(R.blocks["hull"][:, None])
            w = (shift_map(lay.n, xb), shift_map(R.n_rows, yb))
            if len(self._shift_cache) < 8:
                self._shift_cache[key] = w
        return w

    def _warm(self, d):
        """The previous solution, moved to this tick's samples and slots."""
        t_prev, x, y, slot_prev = self._prev
        lay, R, N, m = self.lay, self.rows, self.lay.N, self.lay.m
        if self.shift_warm_start and d.t > t_prev:
            mx, my = self._shift_maps(d.t - t_prev)
            x, y = _interpolate(x, *mx), _interpolate(y, *my)
        else:
            x, y = x.copy(), y.copy()
        xx = x.reshape(2, lay.per_axis)
        if slot_prev is not d.slot_step and not np.array_equal(slot_prev, d.slot_step):
            # A footstep landed: slot i now holds the step old slot i+1 held.
            src = np.full(m, -1)
            for i, j in enumerate(d.slot_step):
                hit = np.nonzero((slot_prev == j) & (j >= 0))[0]
                if hit.size:
                    src[i] = hit[0]
            has = src >= 0
            srcc = np.maximum(src, 0)
            p = xx[:, lay.nx * N:]
            fill = np.where(d.slot_free, d.slot_nominal.T, d.slot_value)
            p[:] = np.where(has[None, :], p[:, srcc], fill)
            rw = R.stack["slot"]
            y[rw] = np.where(has[None, :], y[rw[:, srcc]], 0.0)
        return x, y
