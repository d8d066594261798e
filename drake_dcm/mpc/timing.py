"""Step timing as a decision of the MPC (modes ``cop+steps+timing``, ``cop+steps+cmp+timing``).

The plan's timeline is the vector tau = [liftoff_j, touchdown_j] of its footsteps
(:attr:`FootstepPlan.timing`). The MPC adapts the time under way: in the single support
of footstep j its touchdown T_j, in the double support before footstep j its liftoff
L_j, within the bounds of ``mpc.timing``:

    min_swing <= T_j - L_j <= max_swing,     min_dsp <= L_{j+1} - T_j <= max_dsp,

never earlier than the next tick (a phase cannot end in the past), and every later
liftoff and touchdown moves with it (the later phases keep their durations).

The QP of eqs. (8)-(15) is convex for a given timeline, not in the timeline: the
discretisation, the CoP reference of eq. (11), the support bounds and the swing reach
all change with it. The MPC therefore solves the QP for a few candidate timelines, the
current one and the current one with the end of the phase under way, or of one of the
next ``mpc.timing.phases_ahead`` phases, moved by each of ``mpc.timing.shifts``, and keeps
the timeline of least cost, the QP's objective (eq. 10, its references' constant
included) plus

    J_tau = w_tau sum_phases (duration - planned duration)^2 .

A tick moves one phase boundary by one shift at most, so a timeline walks to the best one
over a few ticks (a local search carried in the MPC state). Candidates are solved while
the DCM is more than ``mpc.timing.trigger`` from the reference of the planned footsteps,
the phase under way lasts other than planned, or the current timeline has no solution;
otherwise the current timeline is the only candidate.
"""
from __future__ import annotations

import dataclasses as dc

import numpy as np

from drake_dcm.model.capturability import TimingBounds
from drake_dcm.model.gait import FootstepPlan

# Timelines kept with their problem builders (one per distinct timeline a run meets).
PLAN_MEMO = 64


@dc.dataclass(frozen=True)
class TimingSearch(TimingBounds):
    """``mpc.timing``: the bounds (the yardstick's, :class:`TimingBounds`) and the search
    (see the module docstring)."""
    shifts: tuple[float, ...]
    phases_ahead: int
    weight: float
    trigger: float
    time_limit: float = 0.0

    @classmethod
    def from_scenario(cls, s) -> "TimingSearch":
        t = s.mpc.timing
        return cls(*dc.astuple(TimingBounds.from_scenario(s)),
                   tuple(float(v) for v in t.shifts), int(t.phases_ahead), float(t.weight),
                   float(t.trigger), float(t.time_limit))


def _on_grid(t: float, period: float) -> float:
    """t on the controller's tick grid (phases end at ticks)."""
    return round(t / period) * period


def _entry(k: int, n: int) -> int:
    """The index into tau of the k-th phase boundary (L_0, T_0, L_1, T_1, ...)."""
    return k // 2 if k % 2 == 0 else n + k // 2


def moved(tau: np.ndarray, n: int, k: int, new: float) -> np.ndarray:
    """The timeline ``tau`` with its k-th phase boundary (L_0, T_0, L_1, ...) at ``new``
    and every later one moved by as much (the later phases keep their durations)."""
    out = np.array(tau)
    delta = new - out[_entry(k, n)]
    for i in range(k, 2 * n):
        out[_entry(i, n)] += delta
    return out


def under_way(plan: FootstepPlan, t: float) -> int | None:
    """The phase boundary (L_0, T_0, L_1, ...) that ends the phase under way at ``t``,
    the first the MPC may move: the touchdown in single support, the next liftoff in a
    double support between steps; None in the initial and final DSP."""
    ph = plan.phase(t)
    n, j = plan.n_steps, ph.step
    if j < 0:
        return None
    if len(ph.support) == 1:
        return 2 * j + 1
    return 2 * j + 2 if j + 1 < n else None


def candidates(plan: FootstepPlan, t: float, period: float, b: TimingSearch,
               search: bool) -> list[np.ndarray]:
    """The timelines of the tick at ``t`` from ``plan``'s: its own first (moved into the
    bounds if needed), then, with ``search``, the end of the phase under way and of the
    ``b.phases_ahead`` phases after it, one at a time, moved by each shift (each phase's
    duration within its bounds, the phase under way ending after this tick), on the tick
    grid."""
    tau = plan.timing
    k0 = under_way(plan, t)
    if k0 is None:
        return [tau]
    n = plan.n_steps

    def boundary(x, k):
        return float(x[_entry(k, n)])

    def clipped(x, k, v):
        """v within phase k's bounds (phase k ends at boundary k), on the grid."""
        start = boundary(x, k - 1) if k > 0 else 0.0
        lo, hi = (b.min_dsp, b.max_dsp) if k % 2 == 0 else (b.min_swing, b.max_swing)
        lo, hi = start + lo, start + hi
        if k == k0:
            lo = max(lo, t + period)
        hi = max(hi, lo)
        v = _on_grid(min(max(v, lo), hi), period)
        return v + period if v < lo - 1e-9 else v

    now = boundary(tau, k0)
    first = clipped(tau, k0, now)
    base = tau if abs(first - now) < 1e-12 else moved(tau, n, k0, first)
    out = [base]
    if search:
        seen = {base.tobytes()}
        for k, sh in ((k, sh) for k in range(k0, min(k0 + 1 + b.phases_ahead, 2 * n))
                      for sh in b.shifts):
            c = moved(base, n, k, clipped(base, k, boundary(base, k) + sh))
            if c.tobytes() not in seen:
                seen.add(c.tobytes())
                out.append(c)
    for o in out:
        o.flags.writeable = False
    return out


def timing_cost(plan: FootstepPlan, tau: np.ndarray, weight: float) -> float:
    """J_tau of the module docstring: the phases' durations of ``tau`` against ``plan``'s
    (the nominal timeline)."""
    if weight == 0.0 or plan.n_steps == 0:
        return 0.0
    n = plan.n_steps
    nom = plan.timing
    ssp = (tau[n:] - tau[:n]) - (nom[n:] - nom[:n])
    dsp = (tau[1:n] - tau[n:2 * n - 1]) - (nom[1:n] - nom[n:2 * n - 1])
    first = tau[0] - nom[0]
    return weight * float(ssp @ ssp + dsp @ dsp + first * first)


class TimedPlans:
    """The plan, problem builder and swing-reach rule of each timeline met (a cache:
    functions of the nominal ones and the timeline), the least recently used dropped
    beyond PLAN_MEMO."""

    def __init__(self, plan: FootstepPlan, builder, reach):
        self.nominal = (plan, builder, reach)
        self._memo: dict[bytes, tuple] = {plan.timing.tobytes(): self.nominal}

    def get(self, tau: np.ndarray | None):
        if tau is None:
            return self.nominal
        key = tau.tobytes()
        hit = self._memo.pop(key, None)
        if hit is None:
            plan0, builder0, reach0 = self.nominal
            plan = plan0.on_timeline(tau)
            hit = (plan, builder0.retimed(plan), reach0.retimed(plan) if reach0 else None)
            if len(self._memo) >= PLAN_MEMO:
                del self._memo[next(iter(self._memo))]
        self._memo[key] = hit
        return hit
