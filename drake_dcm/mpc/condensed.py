"""The naive reference: the paper's condensed QP (eqs. 9, 12, 13), rebuilt every tick.

Per axis the decision vector is Gamma = [u_0..u_{N-1} (2N, pre-stabilised: see the class), p_1..p_m, s_xi, s_x]
(inputs, footstep slots, two terminal slacks s = cop_N - xi_N, cop_N - x_N, which
:mod:`drake_dcm.mpc.sparse_qp` substitutes into its cost instead); the states are eliminated with the prediction matrices of eq. (9),

    psi_k = Phi_k psi_0 + Gamma_k U,   Phi_{k+1} = Ad_k Phi_k,  Gamma_{k+1} = Ad_k Gamma_k + Bd_k E_k,

built from the same :class:`~drake_dcm.mpc.problem.TickData` (Ad, Bd) as the sparse
form. Cost and constraints are those of :mod:`drake_dcm.mpc.sparse_qp` with the states
substituted (the tracking errors e_cop, e_xi and the step deviation d become
affine expressions of Gamma), so both forms have the same minimiser. The sparse
form keeps the states and slots as its only variables (inputs, tracking errors,
deviations and slacks substituted); the condensed one keeps the inputs and slacks:
two different eliminations of one QP. A NEW
MathematicalProgram is built each tick and solved with Drake's OsqpSolver — the
slow, simple baseline the fast path is checked and timed against.

The condensed Hessian is badly conditioned (the DCM is unstable: Gamma_k grows
like e^{omega t}), hence the tight tolerance and polishing.
"""
from __future__ import annotations

import time

import numpy as np
from pydrake.solvers import MathematicalProgram, OsqpSolver, SolverOptions

from drake_dcm.model.dynamics import COP, COPD, H, HD, HDD, NU, NX, XI, X
from drake_dcm.mpc.sparse_qp import MpcSolution
from drake_dcm.mpc.problem import TickData


class CondensedDcmMpc:
    """``solve(d)`` as :meth:`drake_dcm.mpc.sparse_qp.SparseDcmMpc.solve`, stateless (every
    tick a new program; ``eps``, ``max_iter``: the oracle's tight OSQP tolerances).

    The inputs are parametrised as u_k = K psi_k + v_k (:meth:`gain`, a fixed
    pre-stabilising feedback) and Gamma holds v instead of u; this is only a change of
    variables (same QP, same minimiser) that keeps the prediction matrices bounded.
    """

    def __init__(self, N: int, m: int, Tk: np.ndarray, weights, mg: float, eps: float = 1e-7,
                 max_iter: int = 200000):
        self.N, self.m = N, m
        self.Tk = np.asarray(Tk, dtype=float)
        self.w, self.mg = weights, mg
        self.solver = OsqpSolver()
        self.options = SolverOptions()
        for name, value in (("eps_abs", eps), ("eps_rel", eps), ("max_iter", max_iter),
                            ("polishing", 1), ("verbose", 0)):
            self.options.SetOption(self.solver.solver_id(), name, value)

    def gain(self, d: TickData) -> np.ndarray:
        """Pre-stabilising feedback u = K psi + v: cop_dot = 2 a (xi - cop) makes the
        condensed predictions bounded (a = omega - omega_dot/omega, first interval)."""
        a = float(np.log(d.Ad[0, XI, XI]) / d.Tk[0])
        K = np.zeros((NU, NX))
        K[COPD, XI], K[COPD, COP] = 2.0 * a, -2.0 * a
        return K

    def prediction(self, d: TickData, ax: int, K: np.ndarray):
        """c (N+1, 5), M (N+1, 5, 2N) with psi_k = c_k + M_k V (eq. 9 for the pre-stabilised
        system), and cu (N, 2), Mu (N, 2, 2N) with u_k = cu_k + Mu_k V."""
        N = d.N
        c = np.zeros((N + 1, NX))
        M = np.zeros((N + 1, NX, NU * N))
        c[0] = d.psi0[ax]
        cu = np.zeros((N, NU))
        Mu = np.zeros((N, NU, NU * N))
        for k in range(N):
            cu[k] = K @ c[k]
            Mu[k] = K @ M[k]
            Mu[k][:, NU * k: NU * k + NU] += np.eye(NU)
            c[k + 1] = d.Ad[k] @ c[k] + d.Bd[k] @ cu[k]
            M[k + 1] = d.Ad[k] @ M[k] + d.Bd[k] @ Mu[k]
        return c, M, cu, Mu

    def solve(self, d: TickData) -> MpcSolution:
        t0 = time.perf_counter()
        N, m, w, mg, Tk = d.N, d.m, self.w, self.mg, d.Tk
        nU = NU * N
        nz = nU + m + 2
        prog = MathematicalProgram()
        zs = [prog.NewContinuousVariables(nz, f"gamma{ax}") for ax in range(2)]
        preds = []
        K = self.gain(d)
        for ax in range(2):
            z = zs[ax]
            c, M, cu, Mu = self.prediction(d, ax, K)
            preds.append((c, M, cu, Mu))

            def row(k, comp):
                r = np.zeros(nz)
                r[:nU] = M[k, comp]
                return r
            # ---- cost: sum_j wt_j (G_j z + h_j)^2
            G, h, wt = [], [], []

            def term(Gj, hj, wj):
                G.append(np.atleast_2d(Gj)); h.append(np.atleast_1d(hj)); wt.append(np.atleast_1d(wj))
            Z = np.zeros((N, nz - nU))
            term(np.hstack([Mu[:, COPD], Z]), cu[:, COPD], w.cop_rate * Tk)
            term(np.hstack([Mu[:, HDD], Z]), cu[:, HDD], w.hddot * mg**2 * Tk)
            term(np.hstack([M[1:, HD], Z]), c[1:, HD], w.hdot * mg**2 * Tk)
            term(np.hstack([M[1:, H], Z]), c[1:, H], w.angular_momentum * mg**2 * Tk)
            Gc = np.hstack([M[1:, COP], -d.Rw[1:], np.zeros((N, 2))])
            term(Gc, c[1:, COP] - d.r0[1:, ax], w.cop_tracking * Tk)
            Gx = np.hstack([M[1:, XI], -d.Xw, np.zeros((N, 2))])
            term(Gx, c[1:, XI] - d.xr0[:, ax], w.dcm_tracking * Tk)
            Gd = np.zeros((m, nz)); Gd[np.arange(m), nU + np.arange(m)] = 1.0
            term(Gd, -d.slot_nominal[:, ax], np.full(m, w.step_adjustment))
            Gs = np.zeros((2, nz)); Gs[[0, 1], [nU + m, nU + m + 1]] = 1.0
            term(Gs, np.zeros(2), np.array([w.terminal, w.terminal_com]))
            G, h, wt = np.vstack(G), np.concatenate(h), np.concatenate(wt)
            Q = 2.0 * G.T @ (wt[:, None] * G)
            b = 2.0 * G.T @ (wt * h)
            Q += 1e-9 * np.eye(nz)
            prog.AddQuadraticCost(Q, b, z, is_convex=True)
            # ---- constraints
            A, lo, hi = [], [], []

            def rows(Aj, loj, hij):
                A.append(np.atleast_2d(Aj)); lo.append(np.atleast_1d(loj)); hi.append(np.atleast_1d(hij))
            P = lambda i: nU + i
            # support polygon: lo_k <= cop_k - p_slot <= hi_k
            for bound, slot, is_lo in ((d.lo[:, ax], d.lo_slot[:, ax], True),
                                       (d.hi[:, ax], d.hi_slot[:, ax], False)):
                Aj = np.hstack([M[1:, COP], np.zeros((N, m + 2))])
                has = np.nonzero(slot >= 0)[0]
                Aj[has, P(slot[has])] = -1.0
                if is_lo:
                    rows(Aj, bound - c[1:, COP], np.full(N, np.inf))
                else:
                    rows(Aj, np.full(N, -np.inf), bound - c[1:, COP])
            # terminal (14)
            for comp in (HD, H):
                rows(row(N, comp), -c[N, comp], -c[N, comp])
            for j, other in enumerate((XI, X)):
                r = row(N, COP) - row(N, other)
                r[nU + m + j] = -1.0
                rows(r, -(c[N, COP] - c[N, other]), -(c[N, COP] - c[N, other]))
            # footstep slots
            for i in range(m):
                r = np.zeros(nz); r[P(i)] = 1.0
                fixed = d.slot_fixed[i, ax]
                if d.slot_step[i] < 0 or not np.isnan(fixed):
                    val = fixed if d.slot_step[i] >= 0 else 0.0
                    rows(r, val, val)
                    continue
                prev = d.reach_prev_slot[i]
                off = 0.0 if prev >= 0 else d.reach_prev[i, ax]
                rr = r.copy()
                if prev >= 0:
                    rr[P(prev)] -= 1.0
                rows(rr, d.reach_lo[i, ax] + off, d.reach_hi[i, ax] + off)
                k = d.touchdown_k[i]
                if k > 0:
                    rr = r - row(k, X)
                    rows(rr, -d.com_distance + c[k, X], d.com_distance + c[k, X])
            # |hd| <= hd_max, |H| <= h_max
            for comp, bnd in ((HD, d.hd_max), (H, d.h_max)):
                Aj = np.hstack([M[1:, comp], np.zeros((N, m + 2))])
                rows(Aj, -bnd - c[1:, comp], bnd - c[1:, comp])
            if d.hd_max == 0.0:
                rows(np.hstack([Mu[:, HDD], Z]), -cu[:, HDD], -cu[:, HDD])
            if d.hard_terminal:
                rows(Gs, np.zeros(2), np.zeros(2))
            prog.AddLinearConstraint(np.vstack(A), np.concatenate(lo), np.concatenate(hi), z)
        # DSP hull edges couple the axes: n . cop_k - hull_w_k . p in [hull_lo, hull_hi].
        rowsel = np.nonzero(np.isfinite(d.hull_lo))[0]
        if rowsel.size:
            blocks, off = [], np.zeros(rowsel.size)
            for ax in range(2):
                c, M = preds[ax][0], preds[ax][1]
                nk = d.hull_n[rowsel, ax][:, None]
                Aj = np.zeros((rowsel.size, nz))
                Aj[:, :nU] = nk * M[1:, COP][rowsel]
                Aj[:, nU:nU + m] = -d.hull_w[rowsel, :, ax]
                off += d.hull_n[rowsel, ax] * c[1:, COP][rowsel]
                blocks.append(Aj)
            prog.AddLinearConstraint(np.hstack(blocks), d.hull_lo[rowsel] - off,
                                     d.hull_hi[rowsel] - off, np.concatenate(zs))
        result = self.solver.Solve(prog, None, self.options)
        psi = np.zeros((2, N + 1, NX))
        slots = np.zeros((m, 2))
        finite = True
        for ax in range(2):
            g = result.GetSolution(zs[ax])
            finite &= bool(np.all(np.isfinite(g)))
            c, M = preds[ax][:2]
            psi[ax] = c + M @ g[:nU]
            slots[:, ax] = g[nU: nU + m]
        ok = bool(result.is_success()) and finite
        return MpcSolution(ok=ok, status=str(result.get_solution_result()).split(".")[-1],
                           solve_time=time.perf_counter() - t0,
                           iterations=int(result.get_solver_details().iter),
                           times=d.times, psi=psi, slots=slots, slot_step=d.slot_step)
