"""The cost of the sparse MPC QP (eq. 10) in one fixed Hessian pattern.

Each term of eq. (10) is weighted by the interval length T_k:

    a1 |cop_dot|^2 + a2 |Hdot|^2 + a3 |Hddot|^2 + a4 |cop - cop_ref(p)|^2
    + a5 |xi - xi_ref(p)|^2 + a_step |p - p_planned|^2 + a_H |H|^2
    + a_term |cop_N - xi_N|^2 + a_term_com |cop_N - x_N|^2   (``mpc.terminal: soft``)

with the inputs, the tracking errors (cop_ref, xi_ref affine in the slots, eq. 11), the
step deviations and the soft terminal residuals (eq. 14) written in the states and
slots. The Hessian is not diagonal, but its pattern is fixed: tridiagonal bands
(cop_k, cop_{k+1}), (hd_k, hd_{k+1}) from the rate costs, dense (cop_k, p), (xi_k, p),
(p, p) blocks from the tracking terms (their values change every tick with the CoP
reference's slot weights), and (cop_N, xi_N), (cop_N, x_N) from the terminal penalty.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from drake_dcm.model.dynamics import COP, H, HD, NX, XI, X
from drake_dcm.mpc.problem import TickData
from drake_dcm.mpc.qp_layout import Layout, csc_pattern

REG = 2e-9    # tiny diagonal regularisation: keeps the KKT system well posed (not a tunable)


class FixedCost:
    """The Hessian (upper triangle, fixed CSC pattern) and linear cost of a tick.

    Least squares sum_j w_j (g_j . z - h_j)^2 with the inputs, tracking errors, step
    deviations and terminal residuals written in the states and slots (see the
    module docstring). Constant entries are stored once; ``values(d)`` writes the
    slot-coupling entries (cop_k, p), (xi_k, p), (p, p) and the linear cost (each
    tick writes them in full: the arrays are a workspace, not state)."""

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
                2.0 * diag[:, lay.comps] + REG)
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
        perm, self.indices, self.indptr = csc_pattern(rows, cols, (lay.n, lay.n))
        self._cols = np.repeat(np.arange(lay.n), np.diff(self.indptr))
        self._pair_w = np.where(self.indices == self._cols, 1.0, 2.0)
        inv = np.empty_like(perm)
        inv[perm] = np.arange(perm.size)
        self._v = self._v[perm]                  # CSC data order; pos: CSC positions
        self.pos = {name: np.stack([inv[self.var[(ax, name)]] for ax in range(2)])
                    for name in ("cp", "xp", "pp")}
        self._pp_diag = np.where(iu == ju, REG + 2.0 * self.w_step, 0.0)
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

    def objective(self, Px: np.ndarray, q: np.ndarray, z: np.ndarray, d: TickData) -> float:
        """The value of eq. (10) at ``z`` for the tick ``d`` (as solved: slots folded when
        they are not free): 1/2 z' P z + q' z plus the constant of the least squares, the
        weighted squares of the references, the planned footsteps and the initial rates
        (needed to compare ticks with different references, e.g. timelines)."""
        # z' P z from the upper triangle's entries: off-diagonal ones count twice
        zPz = float(np.dot(Px * self._pair_w, z[self.indices] * z[self._cols]))
        c = float((self.w_cop * (d.r0[1:] ** 2).sum(axis=1)).sum()
                  + (self.w_xi * (d.xr0 ** 2).sum(axis=1)).sum())
        if self.lay.m:
            c += self.w_step * float((d.slot_nominal[d.slot_step >= 0] ** 2).sum())
        c += self.wr_cop[0] * float(d.psi0[:, COP] @ d.psi0[:, COP])
        if self.lay.cmp:
            c += self.wr_hd[0] * float(d.psi0[:, HD] @ d.psi0[:, HD])
        # (every variable's diagonal carries REG, which is not part of eq. 10)
        return 0.5 * zPz + float(q @ z) + c - 0.5 * REG * float(z @ z)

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
