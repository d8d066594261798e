"""One MPC tick of the walking controller: a pure step, free of Drake's systems framework.

:class:`MpcState` is everything the controller remembers between ticks: the plan's
footholds (landed ones final, upcoming ones as last adjusted), the planned CoP, Hdot
and H at the current time (the MPC's own continuous states), the last valid solution,
the QP solver's state (warm start, failure streak, OSQP's rho, the run's scaling), the
counters (failed solves, bad states, solves over the time limit), the last output and
the footholds pinned to measured landings. It is immutable: :meth:`MpcTick.step` maps
(state, t, CoM state) to (new state, output). It reads the CoM state, forms the initial
DCM xi = x + xdot/omega(t) (eq. 2), builds and solves the QP of eqs. (8)-(15) and
returns what the controller commands for the next tick. A bad state or a failed solve
never reaches the outputs: the previous plan, shifted in time, is used.
"""
from __future__ import annotations

import dataclasses as dc
import math
import time

import numpy as np

from drake_dcm.model.dynamics import COP, H, HD, XI, X, hdot_xy
from drake_dcm.model.gait import FootstepPlan
from drake_dcm.model.height import HeightPlan
from drake_dcm.mpc.sparse_qp import MpcSolution, SparseDcmMpc
from drake_dcm.mpc.problem import ProblemBuilder, SwingReach
from drake_dcm.model.swing_reach import SwingLimits, SwingState, clip_to_reach
from drake_dcm.mpc.timing import (TimedPlans, TimingSearch, candidates, timing_cost,
                                   under_way)
from drake_dcm.mpc.warm_start import SolverState
from drake_dcm.config.scenario import Scenario

# Status codes on the controller's status port.
OK, FALLBACK, BAD_STATE = 0, 1, 2
_MEMORY = np.array([HD, COP, H])     # the components the MPC carries between ticks
# Ticks memoised at most when memoising (~50 kB each at N = 100).
STATIC_MEMO = 1024
# The MPC's CoP state is clamped this far inside the support box after a landing is
# pinned (a numerical margin, so that its first samples' bounds are not active).
CLAMP_MARGIN = 1e-3   # m


def _frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


def _evolve(state, **changes):
    """``dataclasses.replace`` of an MpcState (it has no ``__post_init__``), without
    ``__init__``'s pass over every field: a tick makes two or three."""
    out = object.__new__(type(state))
    out.__dict__.update(state.__dict__)
    out.__dict__.update(changes)
    return out


@dc.dataclass(frozen=True)
class TickOutput:
    dcm: np.ndarray        # (3,) planned DCM at t + dt
    com: np.ndarray        # (3,) planned CoM at t + dt
    cop: np.ndarray        # (2,) CoP commanded over [t, t + dt] (its average)
    cmp: np.ndarray        # (2,)
    hdot: np.ndarray       # (2,) world (Hdot_x, Hdot_y), N.m
    h: np.ndarray          # (2,) planned upper-body angular momentum, world, N.m.s
    footsteps: np.ndarray  # (n_steps, 3) adjusted plan
    timing: np.ndarray     # (2 n_steps,) the timeline [liftoff, touchdown] (mpc.timing)
    status: int
    solve_time: float
    iterations: int
    failures: int
    bad_states: int
    # Ticks whose solve took longer than mpc.solver.time_limit (0 without a limit).
    overruns: int = 0
    # The tick's solve, for diagnostics (timing, OSQP status, QP data); None when the
    # tick solved nothing (a bad state, or the initial output).
    solution: MpcSolution | None = None

    def __deepcopy__(self, memo):
        return self


@dc.dataclass(frozen=True)
class Landing:
    """A footstep pinned to where the foot landed: the MPC's foothold of it then
    (``planned``, what it commanded) and the measured one it uses from time ``t`` on."""
    step: int
    t: float
    planned: np.ndarray
    measured: np.ndarray


@dc.dataclass(frozen=True)
class MpcState:
    """The MPC's state between ticks (see the module docstring). Never written in place
    (its arrays are read-only), so a copy is the object itself."""
    footholds: np.ndarray               # (n_footholds, 2)
    output: TickOutput                  # the last output (held on a bad state)
    memory: np.ndarray | None = None    # (2, 3): hd, cop, H per axis at the current time (scaled)
    last: MpcSolution | None = None     # the last good solution (the fallback's plan)
    solver: SolverState | None = None   # the QP solver's (None before the first solve)
    failures: int = 0                   # failed solves
    bad_states: int = 0                 # ticks with a non-finite CoM state
    landings: tuple[Landing, ...] = ()  # pinned footsteps, in landing order
    cop_clamps: int = 0                 # ticks whose CoP memory was clamped after a pin
    overruns: int = 0                   # solves longer than mpc.solver.time_limit
    # the MPC's model of the swing foot under way (the swing-reach rule; None in double
    # support, or without step adjustment)
    swing: SwingState | None = None
    # the adapted timeline [liftoff, touchdown] (modes with timing; None: the plan's)
    timing: np.ndarray | None = None
    searches: int = 0                   # ticks that solved candidate timelines

    def __deepcopy__(self, memo):
        return self


class MpcTick:
    """The step of the MPC (:meth:`step`) for one scenario's plan, height plan and mode.

    It holds no run-time state: the problem builder and the MPC (their patterns,
    workspaces and memos) and, with ``memoise``, the tick data of the ticks met before
    (a function of the tick's time and footholds) are caches. ``memoise``: for runs
    that meet the same tick times again (the sweep's cases of one mode); a single run
    never does. ``mpc_factory(builder)`` makes the QP solver (default
    :class:`SparseDcmMpc` for ``s.mpc``)."""

    def __init__(self, s: Scenario, plan: FootstepPlan | None = None,
                 height: HeightPlan | None = None, mpc_factory=None, memoise: bool = False):
        self.s = s
        self.plan = plan or FootstepPlan.from_scenario(s)
        self.height = height or HeightPlan.from_scenario(s, self.plan)
        self.period = s.mpc.period
        self.builder = ProblemBuilder(s, self.plan, self.height)
        self.builder.warm_up(self.plan.duration + s.sim.settle_time)
        factory = mpc_factory or (lambda b: SparseDcmMpc.for_problem(b, s.mpc.weights,
                                                                     s.mpc.solver))
        self.mpc = factory(self.builder)
        self._memoise = bool(memoise)
        self._time_limit = float(s.mpc.solver.time_limit or 0.0)
        self._static = {}           # (time, footholds) -> TickData, modes without steps
        # the swing-reach rule on the footstep of the swing under way (with step adjustment)
        limits = SwingLimits.from_scenario(s)
        self.reach = SwingReach(self.plan, limits) if (self.builder.steps_on and
                                                        limits.active) else None
        # step timing adaptation (mpc.timing): the timelines' plans, builders and rules
        self.timing_on = "timing" in s.mpc.mode
        self.bounds = TimingSearch.from_scenario(s)
        self.timed = TimedPlans(self.plan, self.builder, self.reach)

    # ------------------------------------------------------------ state
    def initial_state(self) -> MpcState:
        """The state before the first tick: the planned footholds, no memory yet, and
        the output held until a tick succeeds (the CoP reference at t = 0)."""
        footholds = _frozen(self.plan.nominal.copy())
        ref = self.plan.cop_reference(0.0, footholds)
        steps = np.zeros((self.plan.n_steps, 3))
        steps[:, :2] = footholds[2:]
        steps[:, 2] = self.plan.heights[2:]
        z = float(self.height.z(0.0))
        out = TickOutput(
            dcm=np.array([ref[0], ref[1], z]), com=np.array([ref[0], ref[1], z]), cop=ref.copy(),
            cmp=ref.copy(), hdot=np.zeros(2), h=np.zeros(2), footsteps=steps,
            timing=_frozen(self.plan.timing), status=OK,
            solve_time=0.0, iterations=0, failures=0, bad_states=0)
        return MpcState(footholds=footholds, output=out)

    def initial_memory(self, t, footholds, plan: FootstepPlan | None = None):
        ref = (plan or self.plan).cop_reference(t, footholds)
        return np.array([[0.0, ref[0], 0.0], [0.0, ref[1], 0.0]])

    # ------------------------------------------------------------ the step
    def step(self, state: MpcState, t: float, com_state, feet=None) -> tuple[MpcState, TickOutput]:
        """(new state, output) of the tick at ``t`` from ``state`` and the CoM state
        [x, y, z, xd, yd, zd]. ``feet``: the measured sole centres (6: left, right), to
        pin landed footsteps first (:meth:`pin_landings`)."""
        bundle = self.timed.get(state.timing)
        plan, builder = bundle[0], bundle[1]
        if feet is not None:
            state = self.pin_landings(state, t, feet)
        com_state = np.asarray(com_state, dtype=float)
        if com_state.shape != (6,) or not np.isfinite(com_state).all():
            return self._hold(_evolve(state, bad_states=state.bad_states + 1), BAD_STATE)
        memory = state.memory if state.memory is not None else \
            self.initial_memory(t, state.footholds, plan)
        tp = builder.time_part(t)
        hp = tp["height"]
        psi0 = np.empty((2, 5))
        psi0[:, XI] = com_state[:2] + com_state[3:5] / hp["omega"]
        psi0[:, X] = com_state[:2]
        psi0[:, _MEMORY] = memory
        footholds = state.footholds
        swing, box, tau = state.swing, None, state.timing
        if self.timing_on:
            d, sol, swing, box, tau, searched = self._choose_timing(state, bundle, t, psi0, tp)
            if searched:
                state = _evolve(state, searches=state.searches + 1)
        elif self.builder.steps_on or not self._memoise:
            d = self.builder.build(t, psi0, footholds, tp=tp)
            if self.reach is not None:
                swing = self.reach.state_at(state.swing, t, footholds)
                d, box = self.reach.bound(d, swing, footholds)
        else:
            # Without step adjustment the footholds stay the plan's (or the landings
            # measured): a tick's data are a function of its time and initial state, and
            # the ones of a time and footholds met before are reused (the MPC's too).
            key = (round(t * 1e9), footholds.tobytes())
            d = self._static.get(key)
            if d is None:
                d = self.builder.build(t, psi0, footholds, tp=tp)
                d.key = key
                if len(self._static) < STATIC_MEMO:
                    self._static[key] = d
            else:
                d = d.with_psi0(psi0)
        if not self.timing_on:
            sol = self.mpc.solve(d, state.solver)
        if 0.0 < self._time_limit < sol.solve_time:
            state = _evolve(state, overruns=state.overruns + 1)
        status, failures, last = OK, state.failures, state.last
        if sol.ok:
            last = sol
            used = sol.slot_step >= 0
            if used.any():
                footholds = footholds.copy()
                idx = 2 + sol.slot_step[used]
                footholds[idx] = sol.slots[used]
                if self.plan.has_regions:
                    # each footstep in its region exactly (the solver meets the bound
                    # to its tolerance)
                    footholds[idx] = np.clip(footholds[idx], self.plan.regions[idx, 0],
                                             self.plan.regions[idx, 1])
                _frozen(footholds)
            psi_now, psi_next = sol.psi[:, 0], sol.psi[:, 1]
        else:
            failures += 1
            status = FALLBACK
            if last is None:
                return self._hold(_evolve(state, memory=_frozen(memory),
                                             solver=sol.solver_state, failures=failures),
                                  FALLBACK, sol)
            # The previous plan, shifted to now: its samples interpolated at t and t + dt.
            psi_now = self._interp(last, t)
            psi_next = self._interp(last, t + self.builder.Tk[0])
            psi_now[:, [XI, X]] = psi0[:, [XI, X]]
        if box is not None:
            # the command meets the reach exactly (the solver meets its bound to its
            # tolerance, and a held command to the reach's sampling)
            j = 2 + int(d.slot_step[0])
            p = clip_to_reach(footholds[j], *box)
            if not np.array_equal(p, footholds[j]):
                footholds = footholds.copy()
                footholds[j] = p
                _frozen(footholds)
        out = self._outputs(hp, psi_now, psi_next, status, sol, footholds, failures,
                            state.bad_states, state.overruns, tau)
        return _evolve(state, footholds=footholds, output=out,
                       memory=_frozen(psi_next[:, _MEMORY]), last=last,
                       solver=sol.solver_state, failures=failures, swing=swing,
                       timing=tau), out

    def _choose_timing(self, state: MpcState, bundle, t: float, psi0, tp):
        """(tick data, solution, swing state, reach box, timeline, whether candidates were
        solved) of the tick with step timing (:mod:`drake_dcm.mpc.timing`): the QP on
        the current timeline, and while the search is on, on each candidate (with
        ``mpc.timing.time_limit``, each one started within it of the first solve's
        start); the least cost wins (the first that solved, where none did)."""
        t_start = time.perf_counter()
        plan, _, reach = bundle
        footholds = state.footholds
        # the swing foot moved along the path of the timeline it was commanded on
        swing = reach.state_at(state.swing, t, footholds) if reach is not None else None
        nominal = self.timed.nominal[0]
        taus = candidates(plan, t, self.period, self.bounds, search=False)
        first = self._solve_on(self.timed.get(taus[0]), state, t, psi0, swing,
                               tp if taus[0] is plan.timing else None)
        search = (bool(self.bounds.shifts) and under_way(plan, t) is not None
                  and (not first[1].ok or self._disturbed(first[0], psi0)
                       or self._off_plan(plan, nominal, t)))
        if search:
            taus = candidates(plan, t, self.period, self.bounds, search=True)

        best, best_cost, best_tau = first, math.inf, taus[0]
        if first[1].ok:
            best_cost = first[1].objective + timing_cost(nominal, taus[0], self.bounds.weight)
        limit = self.bounds.time_limit
        for tau in taus[1:]:
            # (the candidates come nearest first: the phase under way, then the next ones)
            if limit > 0.0 and time.perf_counter() - t_start >= limit:
                break
            r = self._solve_on(self.timed.get(tau), state, t, psi0, swing, None)
            if not r[1].ok:
                continue
            cost = r[1].objective + timing_cost(nominal, tau, self.bounds.weight)
            if cost < best_cost:
                best, best_cost, best_tau = r, cost, tau
        d, sol, box = best
        return d, sol, swing, box, best_tau, search

    def _solve_on(self, bundle, state: MpcState, t: float, psi0, swing, tp):
        """(tick data, solution, reach box) of the QP on one timeline's ``bundle``."""
        _, builder, reach = bundle
        d = builder.build(t, psi0, state.footholds, tp=tp or builder.time_part(t))
        box = None
        if reach is not None:
            d, box = reach.bound(d, swing, state.footholds)
        return d, self.mpc.solve(d, state.solver, objective=True), box

    def _disturbed(self, d, psi0) -> bool:
        """Whether the DCM is farther than ``mpc.timing.trigger`` from the reference of
        the planned footsteps (at the first sample)."""
        ref = d.xr0[0] + d.Xw[0] @ d.slot_nominal
        return bool(np.any(np.abs(psi0[:, XI] - ref) > self.bounds.trigger))

    def _off_plan(self, plan: FootstepPlan, nominal: FootstepPlan, t: float) -> bool:
        """Whether the phase under way lasts other than the plan's (so the search may
        bring it back)."""
        i = plan.phase_index(t)
        a, b = plan.phases[i], nominal.phases[i]
        return abs((a.t1 - a.t0) - (b.t1 - b.t0)) > 1e-9

    def pin_landings(self, state: MpcState, t: float, feet) -> MpcState:
        """Pin every footstep whose touchdown has come (and is not pinned yet) to the
        measured sole position of its foot (``feet``: left, right [x, y, z]), so the CoP
        plan uses the real foothold from then on; non-finite feet are not pinned. Then
        keep the MPC's CoP memory inside the support box of this tick and the next one:
        a pin moves the box by the landing error, and a CoP state left outside it makes
        the QP infeasible from then on (the memory is then propagated from the stale
        plan, which stays outside)."""
        plan = self.timed.get(state.timing)[0]
        feet = np.asarray(feet, dtype=float).reshape(2, 3)
        pinned = {p.step for p in state.landings}
        footholds, landings = state.footholds, state.landings
        for j in range(plan.n_steps):
            if j in pinned or t < plan.touchdown[j] - 1e-9:
                continue
            side = 0 if plan.sides[2 + j] == "left" else 1
            if np.all(np.isfinite(feet[side])):
                if footholds is state.footholds:
                    footholds = footholds.copy()
                landings += (Landing(j, t, _frozen(footholds[2 + j].copy()),
                                     _frozen(feet[side, :2].copy())),)
                footholds[2 + j] = feet[side, :2]
        if footholds is not state.footholds:
            state = _evolve(state, footholds=_frozen(footholds), landings=landings)
        mem = state.memory
        if mem is None:
            return state
        t1 = t + float(self.builder.Tk[0])
        lo0, hi0 = plan.support_box(t, state.footholds)
        lo1, hi1 = plan.support_box(t1, state.footholds)
        margin = CLAMP_MARGIN
        lo, hi = np.maximum(lo0, lo1) + margin, np.minimum(hi0, hi1) - margin
        bad = lo > hi
        lo[bad], hi[bad] = lo1[bad] + margin, hi1[bad] - margin
        cop = np.clip(mem[:, 1], lo, hi)
        if np.array_equal(cop, mem[:, 1]):
            return state
        new = mem.copy()
        new[:, 1] = cop
        clamped = bool(np.any(np.abs(cop - mem[:, 1]) > 1e-9))
        return _evolve(state, memory=_frozen(new), cop_clamps=state.cop_clamps + clamped)

    @staticmethod
    def _interp(sol: MpcSolution, t):
        out = np.zeros((2, 5))
        for ax in range(2):
            for c in range(5):
                out[ax, c] = np.interp(t, sol.times, sol.psi[ax, :, c])
        return out

    def _outputs(self, hp, psi_now, psi_next, status, sol, footholds, failures,
                 bad_states, overruns, tau=None) -> TickOutput:
        """``hp``: the height plan at the tick (:meth:`ProblemBuilder.time_part`).
        In plain floats: a dozen numbers (numpy calls on pairs cost more)."""
        mg, z1, c = self.builder.mg, hp["z1"], hp["c"]
        (n0, n1), (x0, x1) = psi_now.tolist(), psi_next.tolist()
        cop = (0.5 * (n0[COP] + x0[COP]), 0.5 * (n1[COP] + x1[COP]))
        hd = (0.5 * (n0[HD] + x0[HD]), 0.5 * (n1[HD] + x1[HD]))
        steps = np.empty((self.plan.n_steps, 3))
        steps[:, :2] = footholds[2:]
        steps[:, 2] = self.plan.heights[2:]
        return TickOutput(
            dcm=np.array([x0[XI], x1[XI], z1 + hp["zd1"] / hp["w1"]]),
            com=np.array([x0[X], x1[X], z1]),
            cop=np.array(cop), cmp=np.array([cop[0] + c * hd[0], cop[1] + c * hd[1]]),
            hdot=np.array(hdot_xy(hd[0] * mg, hd[1] * mg)),
            h=np.array(hdot_xy(x0[H] * mg, x1[H] * mg)), footsteps=steps,
            timing=self.plan.timing if tau is None else tau, status=status,
            solve_time=sol.solve_time, iterations=sol.iterations,
            failures=failures, bad_states=bad_states, overruns=overruns, solution=sol)

    @staticmethod
    def _hold(state: MpcState, status, sol: MpcSolution | None = None):
        """(state, output): the last output held, with this tick's status and counters."""
        out = _evolve(state.output, status=status, failures=state.failures,
                         bad_states=state.bad_states, overruns=state.overruns,
                         solve_time=sol.solve_time if sol else 0.0, solution=sol)
        return _evolve(state, output=out), out
