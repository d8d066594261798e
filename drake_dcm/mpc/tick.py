"""One MPC tick of the walking controller, free of Drake's systems framework.

:class:`MpcTick` owns what the controller remembers between ticks: the plan's
footholds (landed ones final, upcoming ones as last adjusted), the planned CoP,
Hdot and H at the current time (the MPC's own continuous states), and the last
valid solution. Each call to :meth:`MpcTick.step` reads the CoM state, forms the
initial DCM xi = x + xdot/omega(t) (eq. 2), updates and solves the QP, and
returns what the controller commands for the next tick. A bad state or a failed
solve never reaches the outputs: the previous plan, shifted in time, is used.
"""
from __future__ import annotations

import dataclasses as dc

import numpy as np

from drake_dcm.model.dynamics import COP, H, HD, XI, X, hdot_xy
from drake_dcm.model.gait import FootstepPlan
from drake_dcm.model.height import HeightPlan
from drake_dcm.mpc.sparse_qp import MpcSolution, SparseDcmMpc
from drake_dcm.mpc.problem import ProblemBuilder
from drake_dcm.config.scenario import Scenario

# Status codes on the controller's status port.
OK, FALLBACK, BAD_STATE = 0, 1, 2
_MEMORY = np.array([HD, COP, H])     # the components the MPC carries between ticks


@dc.dataclass
class TickOutput:
    dcm: np.ndarray        # (3,) planned DCM at t + dt
    com: np.ndarray        # (3,) planned CoM at t + dt
    cop: np.ndarray        # (2,) CoP commanded over [t, t + dt] (its average)
    cmp: np.ndarray        # (2,)
    hdot: np.ndarray       # (2,) world (Hdot_x, Hdot_y), N.m
    h: np.ndarray          # (2,) planned upper-body angular momentum, world, N.m.s
    footsteps: np.ndarray  # (n_steps, 3) adjusted plan
    status: int
    solve_time: float
    iterations: int
    failures: int
    bad_states: int


class MpcTick:
    def __init__(self, s: Scenario, plan: FootstepPlan | None = None,
                 height: HeightPlan | None = None, mpc_factory=None):
        self.s = s
        self.plan = plan or FootstepPlan.from_scenario(s)
        self.height = height or HeightPlan.from_scenario(s, self.plan)
        self.builder = ProblemBuilder(s, self.plan, self.height)
        self.builder.warm_up(self.plan.duration + s.sim.settle_time)
        b = self.builder
        factory = mpc_factory or (lambda: SparseDcmMpc(b.N, b.m, b.Tk, s.mpc.weights, b.mg,
                                                       s.mpc.solver.eps, free_slots=b.steps_on,
                                                       cmp=b.cmp_on))
        self.mpc = factory()
        self.footholds = self.plan.nominal.copy()
        self.memory = None          # (2, 3): hd, cop, H per axis at the current time (scaled)
        self.last: MpcSolution | None = None
        self.failures = 0
        self.bad_states = 0
        self.output: TickOutput | None = None
        self._static = {}           # (time, footholds) -> TickData, modes without steps
        # Memoise the tick data (see step): for runs that meet the same tick times again
        # (the sweep's cases of one mode; set by its lean runs). A single run never does.
        self.memoise = False

    STATIC_MEMO = 1024              # ticks memoised at most (~50 kB each at N = 100)

    def shared(self) -> list:
        """What a copy of this tick may share instead of copying: the scenario, the plans,
        the problem builder, the memoised tick data and the MPC's solver handles."""
        return [self.s, self.plan, self.height, self.builder, self._static] + self.mpc.solver_handles()

    def set_landed_footstep(self, step: int, xy) -> None:
        """Pin footstep ``step`` to where the foot actually landed (measured), so the
        CoP plan uses the real foothold from then on. Non-finite input is ignored."""
        xy = np.asarray(xy, dtype=float)[:2]
        if np.all(np.isfinite(xy)):
            self.footholds[2 + step] = xy

    def initial_memory(self, t):
        ref = self.plan.cop_reference(t, self.footholds)
        return np.array([[0.0, ref[0], 0.0], [0.0, ref[1], 0.0]])

    def step(self, t: float, com_state) -> TickOutput:
        com_state = np.asarray(com_state, dtype=float)
        if com_state.shape != (6,) or not np.isfinite(com_state).all():
            self.bad_states += 1
            return self._hold(BAD_STATE)
        if self.memory is None:
            self.memory = self.initial_memory(t)
        tp = self.builder.time_part(t)
        hp = tp["height"]
        psi0 = np.empty((2, 5))
        psi0[:, XI] = com_state[:2] + com_state[3:5] / hp["omega"]
        psi0[:, X] = com_state[:2]
        psi0[:, _MEMORY] = self.memory
        if self.builder.steps_on or not self.memoise:
            d = self.builder.build(t, psi0, self.footholds, tp=tp)
        else:
            # Without step adjustment the footholds stay the plan's (or the landings
            # measured): a tick's data are a function of its time and initial state, and
            # the ones of a time and footholds met before are reused (the MPC's too).
            key = (round(t * 1e9), self.footholds.tobytes())
            d = self._static.get(key)
            if d is None:
                d = self.builder.build(t, psi0, self.footholds, tp=tp)
                d.key = key
                if len(self._static) < self.STATIC_MEMO:
                    self._static[key] = d
            else:
                d = d.with_psi0(psi0)
        sol = self.mpc.solve(d)
        status = OK
        if sol.ok:
            self.last = sol
            used = sol.slot_step >= 0
            self.footholds[2 + sol.slot_step[used]] = sol.slots[used]
            psi_now, psi_next = sol.psi[:, 0], sol.psi[:, 1]
        else:
            self.failures += 1
            status = FALLBACK
            if self.last is None:
                return self._hold(FALLBACK, sol)
            # The previous plan, shifted to now: its samples interpolated at t and t + dt.
            psi_now = self._interp(self.last, t)
            psi_next = self._interp(self.last, t + self.builder.Tk[0])
            psi_now[:, [XI, X]] = psi0[:, [XI, X]]
        self.memory = psi_next[:, _MEMORY]
        self.output = self._outputs(hp, psi_now, psi_next, status, sol)
        return self.output

    @staticmethod
    def _interp(sol: MpcSolution, t):
        out = np.zeros((2, 5))
        for ax in range(2):
            for c in range(5):
                out[ax, c] = np.interp(t, sol.times, sol.psi[ax, :, c])
        return out

    def _outputs(self, hp, psi_now, psi_next, status, sol) -> TickOutput:
        """``hp``: the height plan at the tick (:meth:`ProblemBuilder.time_part`).
        In plain floats: a dozen numbers (numpy calls on pairs cost more)."""
        mg, z1, c = self.builder.mg, hp["z1"], hp["c"]
        (n0, n1), (x0, x1) = psi_now.tolist(), psi_next.tolist()
        cop = (0.5 * (n0[COP] + x0[COP]), 0.5 * (n1[COP] + x1[COP]))
        hd = (0.5 * (n0[HD] + x0[HD]), 0.5 * (n1[HD] + x1[HD]))
        steps = np.empty((self.plan.n_steps, 3))
        steps[:, :2] = self.footholds[2:]
        steps[:, 2] = self.height.ground
        return TickOutput(
            dcm=np.array([x0[XI], x1[XI], z1 + hp["zd1"] / hp["w1"]]),
            com=np.array([x0[X], x1[X], z1]),
            cop=np.array(cop), cmp=np.array([cop[0] + c * hd[0], cop[1] + c * hd[1]]),
            hdot=np.array(hdot_xy(hd[0] * mg, hd[1] * mg)),
            h=np.array(hdot_xy(x0[H] * mg, x1[H] * mg)), footsteps=steps, status=status,
            solve_time=sol.solve_time, iterations=sol.iterations,
            failures=self.failures, bad_states=self.bad_states)

    def _hold(self, status, sol: MpcSolution | None = None) -> TickOutput:
        if self.output is None:
            t = 0.0
            ref = self.plan.cop_reference(t, self.footholds)
            steps = np.zeros((self.plan.n_steps, 3))
            steps[:, :2] = self.footholds[2:]
            z = float(self.height.z(t))
            self.output = TickOutput(
                dcm=np.array([ref[0], ref[1], z]), com=np.array([ref[0], ref[1], z]), cop=ref.copy(),
                cmp=ref.copy(), hdot=np.zeros(2), h=np.zeros(2), footsteps=steps, status=status,
                solve_time=0.0, iterations=0, failures=self.failures, bad_states=self.bad_states)
        out = dc.replace(self.output, status=status, failures=self.failures,
                         bad_states=self.bad_states,
                         solve_time=sol.solve_time if sol else 0.0)
        self.output = out
        return out
