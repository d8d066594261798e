"""The paper's MPC (eqs. 8-15) as one sparse QP, built once, updated every tick.

Decision variables, per horizontal axis: the states psi_1..psi_N of eq. (8) (states
as variables, so the dynamics are banded equality rows instead of the badly
conditioned condensed matrices of eq. 9) and the footstep slots p_1..p_m of eq. (11);
the inputs, tracking errors, step deviations and soft terminal residuals are
substituted (:mod:`drake_dcm.mpc.qp_layout`). Per axis 5N + m variables; m = 0 when step
adjustment is off (the fixed slots folded into the constants,
:func:`~drake_dcm.mpc.problem.fold_fixed_slots`), 3N states (no hd, H) when CMP
modulation is off.

Cost: eq. (10) (:mod:`drake_dcm.mpc.qp_cost`), each term weighted by T_k.
Constraints (:class:`~drake_dcm.mpc.qp_layout.FixedRows`):
    dynamics (8), the xi, x and H rows (cop and hd are the integrals of the inputs);
    terminal (14): hd_N = 0, H_N = 0 exactly; with ``mpc.terminal: hard`` also
    cop_N = xi_N and cop_N = x_N (rows kept with infinite bounds when soft);
    CoP inside the support polygon (14): per axis the box of the support feet, and
    in double support the hull's two slanted edges (rows that couple the axes);
    |p_i - x(t_touchdown)| <= l (15);
    documented extensions: |hd| <= hdot_max, |H| <= h_max (the upper body's torque
    and momentum budget), footstep reachability relative to the foot stepped from,
    and no lateral leg crossing (min_width > 0).
Rows and Hessian have fixed sparsity patterns; each tick only replaces the values,
the linear cost and the bounds, and is solved by :mod:`drake_dcm.mpc.qp_solver`.
"""
from __future__ import annotations

import dataclasses as dc
import time

import numpy as np

from drake_dcm.config.scenario import Solver, Weights
from drake_dcm.model.dynamics import COP, HD, HDD, COPD, NU
from drake_dcm.mpc.problem import TickData, fold_fixed_slots
from drake_dcm.mpc.qp_cost import FixedCost
from drake_dcm.mpc.qp_layout import FixedRows, Layout, extract
from drake_dcm.mpc.qp_solver import TickQpSolver
from drake_dcm.mpc.warm_start import SolverState

# QP data memoised per TickData.key (ticks whose data repeat but for the initial state:
# the sweep's cases of one mode without step adjustment meet the same ticks again), at
# most this many (~100 kB each at N = 100; a paper_comparison run has ~620 ticks).
STATIC_MEMO = 1024


@dc.dataclass(frozen=True)
class MpcSolution:
    ok: bool
    status: str
    solve_time: float          # s, wall time of the whole solve (values + QP + extraction)
    iterations: int
    times: np.ndarray          # (N+1,)
    psi: np.ndarray            # (2, N+1, 5), psi[:, 0] = initial state; hd and H scaled by m g
    slots: np.ndarray          # (m, 2) footstep slot positions
    slot_step: np.ndarray      # (m,) footstep index of each slot
    # The solver's state after this solve (None from a solver without one).
    solver_state: SolverState | None = None
    # Diagnostics: wall time per phase (s), OSQP's status when ADMM ran, and the QP
    # (Px, q, Ax, lo, hi), unscaled, in the patterns' CSC order.
    timing: dict = dc.field(default_factory=dict)
    osqp_status: str | None = None
    data: tuple | None = None
    # the value of eq. (10) at the solution (computed on request, ``objective=True``)
    objective: float = float("nan")

    def __deepcopy__(self, memo):
        return self                # never written after it is made

    @property
    def u(self) -> np.ndarray:
        """(2, N, 2) inputs of eq. (8), cop_dot and Hddot: the cop and hd rows of the
        exact discretisation integrate them, so they are the states' differences / T_k."""
        u = np.empty((2, self.times.size - 1, NU))
        Tk = np.diff(self.times)[None, :]
        u[:, :, COPD] = np.diff(self.psi[:, :, COP], axis=1) / Tk
        u[:, :, HDD] = np.diff(self.psi[:, :, HD], axis=1) / Tk
        return u


class SparseDcmMpc:
    """The sparse formulation, solved each tick (see the module docstring).

    :meth:`solve` maps (tick data, solver state before) to a solution carrying the
    solver state after: the MPC's memory lives in that state (the caller keeps it,
    :class:`drake_dcm.mpc.tick.MpcState`). The object holds the fixed patterns, their
    value workspaces (rewritten from each tick's data; entries that cannot change are
    written once per distinct input, tracked by keys), the memoised QP data of
    repeating ticks and the solver's caches (:class:`~drake_dcm.mpc.qp_solver.TickQpSolver`):
    caches only, so any state can be solved from at any time.
    """

    def __init__(self, Tk: np.ndarray, m: int, mg: float, weights: Weights, solver: Solver,
                 hull_samples: int | None = None, free_slots: bool = True, cmp: bool = True,
                 terrain: bool = False):
        """``Tk`` (N,): the intervals; ``m``: footstep slots; ``mg``: the weight that
        scales hd and H; ``weights``, ``solver``: ``mpc.weights`` and ``mpc.solver``;
        ``hull_samples``: leading samples with DSP hull rows (default all).
        ``free_slots=False`` (step adjustment off): the slots are folded into the
        constants and the QP has no slot columns. ``cmp=False`` (CMP modulation off):
        no hd and H states. ``terrain``: the rows of uneven terrain (the CoP on a slot's
        surface, the slots' regions)."""
        Tk = np.asarray(Tk, dtype=float)
        self.free_slots = free_slots
        self.lay = Layout(Tk.size, m if free_slots else 0, hull_samples, cmp=cmp,
                          terrain=terrain and free_slots)
        self.rows = FixedRows(self.lay)
        self.cost = FixedCost(self.lay, Tk, weights, mg)
        self.qp = TickQpSolver(self.lay, self.rows, self.cost, Tk, solver)
        self._static = {}            # TickData.key -> its QP data (see solve)

    @classmethod
    def for_problem(cls, builder, weights: Weights, solver: Solver, **kw) -> "SparseDcmMpc":
        """The MPC of a :class:`~drake_dcm.mpc.problem.ProblemBuilder`'s problem (its
        intervals, slots, hull samples and mode; ``kw`` overrides)."""
        kw = dict(dict(hull_samples=builder.K, free_slots=builder.steps_on, cmp=builder.cmp_on,
                       terrain=builder.terrain_rows), **kw)
        mpc = cls(builder.Tk, builder.m, builder.mg, weights, solver, **kw)
        if not builder.height.constant:
            # a discretisation per tick: their dynamics rows are computed now, not per tick
            mpc.rows.warm_dynamics(builder.discretisations(), builder.Tk)
        return mpc

    def data(self, d: TickData):
        """(d as solved (slots folded when they are not free), Px, q, Ax, lo, hi): the
        tick's QP, unscaled."""
        if not self.free_slots:
            d = fold_fixed_slots(d)
        Ax, lo, hi = self.rows.values(d)
        Px, q = self.cost.values(d)
        return d, Px, q, Ax, lo, hi

    def solve(self, d: TickData, state: SolverState | None = None,
              objective: bool = False) -> MpcSolution:
        """Solve tick ``d`` from the solver state ``state`` (None: the first tick);
        ``objective``: also the cost's value at the solution."""
        t0 = time.perf_counter()
        given = d
        hit = self._static.get(d.key) if d.key is not None else None
        if hit is None:
            if not self.free_slots:
                d = fold_fixed_slots(d)
            Ax, lo, hi, init = self.rows.static_values(d)
            Px, q = self.cost.static_values(d)
            if given.key is not None and len(self._static) < STATIC_MEMO:
                self._static[given.key] = hit = (d, Px, q, Ax, lo, hi, init)
        if hit is not None:            # (the memoised arrays are not written)
            dd, Px, q, Ax, lo, hi, init = hit
            d = dd if dd.psi0 is given.psi0 else dd.with_psi0(given.psi0)
            lo, hi, q = lo.copy(), hi.copy(), q.copy()
        lo, hi = self.rows.with_initial(lo, hi, d.psi0, init)
        q = self.cost.with_initial(q, d.psi0)
        t1 = time.perf_counter()
        timing = dict(values=t1 - t0)
        r = self.qp.solve(d, Px, q, Ax, lo, hi, state, timing)
        t2 = time.perf_counter()
        psi, slots = extract(d, self.lay, r.z)
        if not self.free_slots:
            slots = np.where((given.slot_step >= 0)[:, None], given.slot_fixed, 0.0)
        cost = self.cost.objective(Px, q, r.z, d) if objective and r.ok else float("nan")
        t3 = time.perf_counter()
        timing["extract"] = t3 - t2
        return MpcSolution(objective=cost, ok=r.ok, status=r.status, solve_time=t3 - t0, iterations=r.iterations,
                           times=d.times, psi=psi, slots=slots, slot_step=given.slot_step,
                           solver_state=r.state, timing=timing, osqp_status=r.osqp_status,
                           data=(Px, q, Ax, lo, hi))
