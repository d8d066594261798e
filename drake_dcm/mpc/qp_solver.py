"""How a tick's QP is solved: the active-set method from the shifted previous solution,
OSQP's ADMM where that cannot certify a solution.

A warm tick (every tick after the first good one) is solved first by the primal-dual
active-set method of :mod:`drake_dcm.mpc.active_set` from the previous solution
shifted in time (:mod:`drake_dcm.mpc.warm_start`): the rows that held at a bound there
are guessed to hold now, the equality-constrained QP on them is solved exactly by one
factorisation of the KKT matrix, and the guess is corrected until the KKT conditions
hold (usually at once; a few factorisations where ADMM would crawl after a near-limit
push). Its solutions are exact to round-off. A tick it cannot certify within
``mpc.solver.active_set_iters`` factorisations goes to OSQP:

* one persistent workspace of the ``osqp`` package, set up once per run; per tick a
  numeric update of its data (no symbolic analysis) and an explicit warm start from the
  same shifted solution (a cold tick: from zero);
* ADMM along ``mpc.solver.schedule``: a few under-relaxed iterations with one
  termination check, and only the ticks that need more continue;
* OSQP's own scaling off (it would be recomputed on every update): the QP is
  equilibrated by the run's fixed :class:`~drake_dcm.mpc.scaling.Scaling`, and each tick
  scales the inequality rows the warm start holds active by
  ``mpc.solver.active_row_scale`` (a larger rho where the support bounds and budgets
  bind, which OSQP's single rho cannot give);
* an iterate capped at ``max_iter`` is accepted when it is feasible to ``accept_prim``
  and near-stationary (``accept_dual``), else it gets a second active-set solve
  (``active_set_after``) before the tick fails.

Everything a tick leaves that changes later ticks is returned in the new
:class:`~drake_dcm.mpc.warm_start.SolverState`; :class:`TickQpSolver` itself holds
only caches of it (see its docstring).
"""
from __future__ import annotations

import dataclasses as dc
import math
import time

import numpy as np

import osqp as _osqp

from drake_dcm.config.scenario import Solver
from drake_dcm.mpc.active_set import ActiveSetQP
from drake_dcm.mpc.problem import TickData
from drake_dcm.mpc.qp_cost import FixedCost
from drake_dcm.mpc.qp_layout import FixedRows, Layout, project
from drake_dcm.mpc.scaling import Scaling
from drake_dcm.mpc.warm_start import SolverState, WarmStart, WarmStarter

# Infinite bounds are given to OSQP as +-LOOSE (m): OSQP refactorises its KKT matrix
# whenever a row changes type (loose <-> inequality <-> equality), which rows like the
# DSP hull edges and eq. (15) would do every few ticks; finite bounds keep the types.
LOOSE = 1e5
_S = _osqp.SolverStatus
_CAPPED = (_S.OSQP_SOLVED_INACCURATE, _S.OSQP_MAX_ITER_REACHED, _S.OSQP_TIME_LIMIT_REACHED)
_CONTINUE = (_S.OSQP_MAX_ITER_REACHED, _S.OSQP_SOLVED_INACCURATE)


@dc.dataclass
class QpResult:
    z: np.ndarray               # the tick's solution (slots projected exactly)
    ok: bool
    status: str                 # how the tick was solved
    iterations: int             # active-set factorisations + ADMM iterations
    state: SolverState          # the solver's state after the tick
    osqp_status: str | None     # OSQP's status, when ADMM ran


class TickQpSolver:
    """Solves the ticks' QPs of one :class:`FixedRows` / :class:`FixedCost` pattern.

    :meth:`solve` is a function of its arguments (the tick's QP and the
    :class:`SolverState` before it): it returns the state after it. What the object
    keeps between calls is a cache of that state or of the fixed patterns:

    * the OSQP workspace, set up for one :class:`Scaling` (set up again when a state of
      another scaling comes). Before each ADMM run its data are rewritten, rho is set
      from the state when it differs, the iterate is set explicitly (the shifted warm
      start, or zero on a cold tick) and the first phase's settings are checked; so
      nothing OSQP kept from another tick reaches the result;
    * the active-set solver (:class:`ActiveSetQP`): the fixed KKT pattern, its orderings
      and the last factorisation, rewritten by every solve;
    * the scaled rows of the last active-row pattern (a function of the pattern and the
      scaling), and the warm start's shift maps (a function of the time shift).
    """

    def __init__(self, lay: Layout, rows: FixedRows, cost: FixedCost, Tk: np.ndarray,
                 config: Solver):
        self.lay, self.rows, self.cost = lay, rows, cost
        c = config
        self.eps = float(c.eps)
        self.max_iter, self.streak_iter = int(c.max_iter), int(c.streak_iter)
        self.schedule = tuple((p.iterations or None, p.check_every, p.alpha) for p in c.schedule)
        self.time_limit = float(c.time_limit)
        self.active_set_iters, self.active_set_after = c.active_set_iters, c.active_set_after
        self.active_row_scale, self.active_dual = c.active_row_scale, c.active_dual
        self.cold_eps, self.accept_prim, self.accept_dual = c.cold_eps, c.accept_prim, c.accept_dual
        self.scaling_iters = c.scaling_iters
        self.adaptive_rho, self.adaptive_rho_interval = c.adaptive_rho, c.adaptive_rho_interval
        self.warm_starter = WarmStarter(lay, rows, Tk)
        self.workspace = None        # the OSQP workspace (cache), set up for _ws_scaling
        self._ws_scaling = None
        self._ws_rho = None          # rho in the workspace
        self._ws_fresh = False       # set up for this tick: its iterate is zero
        self._active = None          # the ActiveSetQP, made on first use
        self._row_key = None         # (scaling, active rows) of _row_scaled
        self._row_scaled = None

    # ------------------------------------------------------------ settings
    def _cap(self, streak: int) -> int:
        """ADMM's iteration cap of a tick: max_iter, or streak_iter after a failed tick."""
        return self.max_iter if streak == 0 else min(self.max_iter, self.streak_iter)

    def _phase(self, i: int, cap: int, done: int = 0):
        """(max_iter, check_termination, alpha) of the schedule's phase i, ``done``
        iterations into the tick."""
        n, check, alpha = self.schedule[i]
        rest = cap - done
        return (rest if n is None else min(n, rest)), check, alpha

    def settings(self, cap: int) -> dict:
        max_iter, check, alpha = self._phase(0, cap)
        return dict(eps_abs=self.eps, eps_rel=self.eps, max_iter=max_iter, polishing=False,
                    verbose=False, warm_starting=True, adaptive_rho=self.adaptive_rho,
                    adaptive_rho_interval=self.adaptive_rho_interval,
                    time_limit=float(self.time_limit or 1e10), check_termination=check,
                    scaling=0, alpha=alpha)

    # ------------------------------------------------------------ solve
    def solve(self, d: TickData, Px, q, Ax, lo, hi, state: SolverState | None,
              timing: dict) -> QpResult:
        """The QP of tick ``d`` (unscaled data in the patterns' CSC order) from ``state``
        (None: the first tick of a run). Writes the phases' wall times into ``timing``."""
        t0 = time.perf_counter()
        if state is None:
            P, A = self.cost.matrix(Px), self.rows.matrix(Ax)
            state = SolverState(Scaling(P, A, q, iters=self.scaling_iters))
        sc, prev, streak = state.scaling, state.warm, state.streak
        cap = self._cap(streak)
        warm = prev is not None
        if warm:
            x0, y0 = self.warm_starter.warm(prev, d)
        t1 = time.perf_counter()
        E = sc.E
        if warm and self.active_row_scale != 1.0:
            # The inequality rows the warm start holds active get their scaling times
            # active_row_scale: ADMM's penalty on a row goes with the square of its
            # scaling, so this is a larger rho where the support bounds and budgets
            # bind (OSQP has one rho for all inequality rows). The matrix is
            # refactorised every tick anyway, so the per-tick scaling costs no extra
            # factorisation.
            ay = np.abs(y0)
            act = (ay > self.active_dual * ay.max()) & (lo < hi)
            key = self._row_key
            if key is None or key[0] is not sc or not np.array_equal(act, key[1]):
                r = np.where(act, self.active_row_scale, 1.0)
                Ea = sc.E * r
                self._row_key = (sc, act)
                self._row_scaled = (Ea, sc.fA * r[self.rows.indices], sc.c / Ea, Ea / sc.c)
            E, fA, cE, Ec = self._row_scaled
        else:
            fA, cE, Ec = sc.fA, sc.cE, sc.Ec
        # this tick's QP as OSQP has it (scaled): P_x, q, A_x, l, u
        qp = (Px * sc.fP, q * sc.Dc, Ax * fA, np.maximum(lo, -LOOSE) * E,
              np.minimum(hi, LOOSE) * E)
        refined, iters, z, osqp_status, rho = None, 0, None, None, state.rho

        def unscale(xs, ys):
            """A scaled solution -> (z, y) of the tick's QP (z projected)."""
            return project(d, self.lay, np.asarray(xs) * sc.D), np.asarray(ys) * Ec
        if warm and self.active_set_iters:
            refined = self._active_set_solve(qp, x0 * sc.Dinv, y0 * cE, self.active_set_iters, t1)
        ta = t2 = time.perf_counter()
        if refined is None:
            ws = self._load(sc, qp, state.rho, cap)
            solver = ws._solver
            t2 = time.perf_counter()
            if warm:
                solver.warm_start(x0 * sc.Dinv, y0 * cE)
            else:
                # A cold start has no earlier solution to refine over the next ticks:
                # solve it tighter, so that it is as exact as the warm ones.
                if not self._ws_fresh:
                    solver.warm_start(np.zeros(self.lay.n), np.zeros(self.rows.n_rows))
                ws.update_settings(eps_abs=self.eps * self.cold_eps,
                                   eps_rel=self.eps * self.cold_eps)
            iters = self._run(ws, t1, cap)
            if not warm:
                ws.update_settings(eps_abs=self.eps, eps_rel=self.eps)
            rho = self._ws_rho = float(solver.get_settings().rho)
            self._ws_fresh = False
        t3 = time.perf_counter()
        if refined is not None:
            good, status = True, f"solved (active set, {refined[2]} iterations)"
        else:
            info = solver.info
            status = osqp_status = str(info.status)
            good = info.status_val == _S.OSQP_SOLVED
            if info.status_val in _CAPPED:
                # Real-time iteration cap: accept the iterate only when it is primal
                # feasible to accept_prim (m) and near-stationary (accept_dual); the warm
                # start lets the next ticks continue converging. Else the active-set
                # solve may finish from the iterate; otherwise the tick fails.
                z, y = unscale(solver.solution.x, solver.solution.y)
                prim, dual = self._residuals(z, y, Px, q, Ax, lo, hi)
                good = prim <= self.accept_prim and dual <= self.accept_dual
                if good:
                    status += " (accepted)"
                elif self.active_set_after:
                    refined = self._active_set_solve(
                        qp, np.asarray(solver.solution.x), np.asarray(solver.solution.y),
                        self.active_set_after, t1)
                    if refined is not None:
                        good, status = True, f"solved (active set after ADMM, {refined[2]} iterations)"
        if refined is not None:
            z, y = unscale(*refined[:2])
            iters += refined[2]
        elif z is None:
            z, y = unscale(solver.solution.x, solver.solution.y)
        # All finite, and none absurdly large, in one reduction (NaN and inf propagate).
        ok = bool(good) and math.isfinite(z @ z)
        # (after a failure the next tick starts from the last good solution, shifted
        # by the time since: what the fallback commands too)
        new = SolverState(sc, rho, WarmStart(d.t, z, y, d.slot_step) if ok else prev,
                          0 if ok else streak + 1)
        timing.update(warm=t1 - t0, active_set=ta - t1, update=t2 - ta, osqp_solve=t3 - t2,
                      project=time.perf_counter() - t3)
        return QpResult(z, ok, status, iters, new, osqp_status)

    def _load(self, sc: Scaling, qp, rho: float | None, cap: int):
        """The OSQP workspace holding the tick's scaled QP ``qp``, with the state's rho
        and the first phase's settings of ``cap``: set up when there is none for the
        scaling ``sc``, else updated (rho first, then the data)."""
        if self.workspace is None or self._ws_scaling is not sc:
            ws = _osqp.OSQP()
            Pxs, qs, Axs, ls, us = qp
            ws.setup(self.cost.matrix(Pxs), qs, self.rows.matrix(Axs), ls, us,
                     **self.settings(cap))
            self.workspace, self._ws_scaling, self._ws_fresh = ws, sc, True
            self._ws_rho = float(ws._solver.get_settings().rho)
            if rho is not None and rho != self._ws_rho:
                ws._solver.update_rho(rho)
                self._ws_rho = rho
            return ws
        ws = self.workspace
        solver = ws._solver
        if rho is not None and rho != self._ws_rho:
            solver.update_rho(rho)
            self._ws_rho = rho
        # The per-tick calls go to osqp's extension object directly: the Python
        # wrapper's argument clipping (ours are finite already), result namespaces and
        # derivative cache cost a noticeable part of a tick.
        Pxs, qs, Axs, ls, us = qp
        solver.update_data_vec(q=qs, l=ls, u=us)
        solver.update_data_mat(P_x=Pxs, P_i=None, A_x=Axs, A_i=None)
        st = ws.settings
        p0 = self._phase(0, cap)
        if (st.max_iter, st.check_termination, st.alpha) != p0:
            st.max_iter, st.check_termination, st.alpha = p0
            solver.update_settings(st)
        return ws

    def _active_set_solve(self, qp, z0, y0, max_iter: int, t_start: float):
        """The active-set solve of the scaled QP ``qp`` from (z0, y0): (z, y, iterations)
        when it meets the KKT conditions within ``max_iter`` factorisations (and, with a
        time limit, before it from ``t_start``), else None."""
        if self._active is None:
            # Left out of the factorisation while none of their rows binds: the DSP hull
            # edges (they couple the axes) and eq. (15) (it couples every sample's CoM with
            # every slot); on most ticks neither binds.
            R = self.rows
            self._active = ActiveSetQP(
                self.cost.matrix(self.cost._v), R.matrix(R._v),
                groups=[R.blocks["hull"], R.stack["reach15"].ravel()])
        deadline = t_start + self.time_limit if self.time_limit else None
        zs, ys, k, ok = self._active.solve(*qp, z0, y0, max_iter=max_iter, deadline=deadline)
        return (zs, ys, k) if ok and math.isfinite(zs @ zs) else None

    def _run(self, ws, t_start: float, cap: int) -> int:
        """OSQP's solve along the schedule; the total iteration count. ``t_start``: when
        the tick's solve began (the time limit covers all of it)."""
        solver, st = ws._solver, ws.settings
        limit0 = self.time_limit
        if limit0:
            # what the active-set solve before left of the tick's budget
            st.time_limit = max(limit0 - (time.perf_counter() - t_start), 1e-9)
            solver.update_settings(st)
        solver.solve()
        iters = int(solver.info.iter)
        for i in range(1, len(self.schedule)):
            limit = limit0 - (time.perf_counter() - t_start) if limit0 else 1e10
            if iters >= cap or limit <= 0 or solver.info.status_val not in _CONTINUE:
                break
            # OSQP starts every solve from its last iterate (warm_starting), so this
            # continues the same ADMM run.
            st.max_iter, st.check_termination, st.alpha = self._phase(i, cap, iters)
            st.time_limit = limit
            solver.update_settings(st)
            solver.solve()
            iters += int(solver.info.iter)
        if iters > self._phase(0, cap)[0] or limit0:   # back to the first phase
            st.max_iter, st.check_termination, st.alpha = self._phase(0, cap)
            st.time_limit = float(limit0 or 1e10)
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
