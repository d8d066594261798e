"""SwingFootTrajectory: swing-foot targets and the contact schedule from the plan timing.

For a foot in swing (single support of the footstep it is placed on, between
``plan.liftoff[j]`` and ``plan.touchdown[j]``) the target is

    p_xy(s) = p0_xy + (p1_xy - p0_xy) * q(s)
    p_z(s)  = p0_z  + (p1_z  - p0_z)  * q(s) + apex * C s^2 (1 - s)^3

with s = (t - liftoff) / ssp, q the quintic smoothstep (zero velocity and
acceleration at both ends), p0 the sole position latched at lift-off and p1
the CURRENT adjusted footstep from the MPC: when the MPC moves a footstep the
end point moves with it (re-targeted every evaluation, until the phase
``retarget_until``). The bump peaks at s = 0.4 (C = 1 / (0.4^2 0.6^3)), where it
equals ``apex``, and has zero velocity at both ends. It lifts first (at a quarter
of the swing the foot is at 0.76 apex, against 0.42 for the symmetric
64 s^3 (1 - s)^3): a trailing leg that is almost straight at lift-off lowers its
foot while the hip swings it forward, and a late lift keeps that foot at the
ground. A stance foot gets its measured sole position (or, without the optional
``feet_measured`` input, its foothold) and zero velocity.
"""
from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem, ValueProducer

from drake_dcm.model.gait import FootstepPlan
from drake_dcm.model.height import smoothstep5


# the swing phase of the apex: where s^2 (1 - s)^3 is largest (2/5), a property of the
# bump's polynomial, not a free parameter
BUMP_PEAK = 0.4
_C = 1.0 / (BUMP_PEAK**2 * (1.0 - BUMP_PEAK)**3)


def bump(s):
    """C s^2 (1-s)^3 (peak 1 at s = BUMP_PEAK) and its derivative in s."""
    s = float(np.clip(s, 0.0, 1.0))
    return _C * s**2 * (1 - s)**3, _C * (2 * s * (1 - s)**3 - 3 * s**2 * (1 - s)**2)


def swing_point(p0, p1, s, T, apex):
    """Position and velocity of the swing path at phase s in [0, 1] of a swing of duration T."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    q, qd, _ = smoothstep5(s)
    b, bd = bump(s)
    pos = p0 + (p1 - p0) * float(q)
    vel = (p1 - p0) * float(qd) / T
    pos[2] += apex * b
    vel[2] += apex * bd / T
    return pos, vel


class SwingFootTrajectory(LeafSystem):
    """Swing-foot targets (the path of the module docstring) and the contact schedule
    of the footstep plan.

    .. pydrake_system::

        name: SwingFootTrajectory
        input_ports:
        - footsteps
        - feet_measured (optional)
        output_ports:
        - swing_foot_target
        - contact_schedule

    Input ports
      ``footsteps``       (3 n) adjusted footstep plan [x, y, z] per footstep (the MPC's).
      ``feet_measured``   (6) optional: left, right sole-centre positions, world. If
                          connected, a stance foot's (and so the lift-off) position is
                          the measured one; otherwise the foothold the foot stands on.
    Output ports
      ``swing_foot_target``  (12) left pos (3), vel (3), right pos (3), vel (3), world;
                             never NaN (a non-finite target holds the latched feet).
      ``contact_schedule``   (2) 1.0 when the left / right foot is a stance foot.

    Discrete state (updated every ``period``): the two lift-off positions (6),
    tracking each foot while it is in stance and frozen while it swings, and the
    swing end point (3), frozen after the phase ``retarget_until``.

    Args:
      plan: the :class:`~drake_dcm.model.gait.FootstepPlan` (timing and sides).
      ground: ground height [m] (z of the initial footholds).
      apex: swing apex height above the straight line start -> target [m].
      period: update period of the lift-off latch [s].
      touchdown_depth: the target z is this much below the footstep z at the
        end of the swing (a small positive value makes contact firm) [m].
      retarget_until: swing phase s after which the end point is frozen (a
        footstep moved in the last part of the swing cannot be reached by a
        foot that is already descending); 1.0 = re-target until touchdown.
    """

    def __init__(self, plan: FootstepPlan, ground: float = 0.0, apex: float = 0.06,
                 period: float = 1e-3, touchdown_depth: float = 0.0,
                 retarget_until: float = 1.0):
        super().__init__()
        self.plan, self.ground, self.apex = plan, float(ground), float(apex)
        self.depth = float(touchdown_depth)
        self.retarget_until = float(retarget_until)
        n = plan.n_steps
        self._steps_port = self.DeclareVectorInputPort("footsteps", 3 * n)
        self._feet_port = self.DeclareVectorInputPort("feet_measured", 6)
        init = np.array([plan.nominal[0][0], plan.nominal[0][1], self.ground,
                         plan.nominal[1][0], plan.nominal[1][1], self.ground,
                         0.0, 0.0, 0.0])
        self._xd = self.DeclareDiscreteState(init)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._latch)
        # the latch and the target output both need the stance positions at the same
        # time and state: computed once
        self._stance = self.DeclareCacheEntry(
            "stance positions", ValueProducer(
                allocate=lambda: AbstractValue.Make(()),
                calc=lambda c, v: v.set_value(self._calc_stance(c, c.get_time()))))
        self.DeclareVectorOutputPort("swing_foot_target", 12, self._calc_target,
                                     prerequisites_of_calc={self.all_sources_ticket()})
        self.DeclareVectorOutputPort("contact_schedule", 2, self._calc_schedule,
                                     prerequisites_of_calc={self.time_ticket()})
        # side index (0 left, 1 right) of each foothold
        self._side = [0 if s == "left" else 1 for s in plan.sides]
        self._initial_feet = init[:6].reshape(2, 3).copy()

    # ------------------------------------------------------------ helpers
    def _footholds(self, context) -> np.ndarray:
        """(2 + n, 3) foothold positions: initial feet then the adjusted footsteps."""
        if not self.plan.n_steps:
            return self._initial_feet.copy()
        return np.concatenate([self._initial_feet,
                               np.asarray(self._steps_port.Eval(context)).reshape(-1, 3)])

    def _stance_positions(self, context):
        """(stance positions (2, 3), feet on ground, footholds) at the context's time:
        read-only arrays."""
        return self._stance.Eval(context)

    def _calc_stance(self, context, t):
        """Per foot: the position a stance foot holds (measured if connected)."""
        fh = self._footholds(context)
        on = self.plan.feet_on_ground(t)
        out = np.array(context.get_discrete_state(self._xd).value()[:6]).reshape(2, 3)
        if self._feet_port.HasValue(context):
            meas = np.asarray(self._feet_port.Eval(context)).reshape(2, 3)
            finite = np.isfinite(meas).all(axis=1)
            for i in range(2):
                if on[i] is not None and finite[i]:
                    out[i] = meas[i]
        else:
            for i in range(2):
                if on[i] is not None:
                    out[i] = fh[on[i]]
        return out, on, fh

    def _latch(self, context, discrete_state):
        t = context.get_time()
        out, _, fh = self._stance_positions(context)
        tgt = np.array(context.get_discrete_state(self._xd).value()[6:9])
        ph = self.plan.phase(t)
        if ph.step >= 0 and len(ph.support) == 1:
            if self._phase_s(ph, t) <= self.retarget_until:
                tgt = fh[2 + ph.step]
        discrete_state.get_mutable_vector(self._xd).SetFromVector(
            np.concatenate([out.ravel(), tgt]))

    @staticmethod
    def _phase_s(ph, t):
        T = max(ph.t1 - ph.t0, 1e-6)
        return float(np.clip((t - ph.t0) / T, 0.0, 1.0))

    # ------------------------------------------------------------ outputs
    def targets(self, context) -> np.ndarray:
        t = context.get_time()
        stance, on, fh = self._stance_positions(context)
        out = np.zeros(12)
        ph = self.plan.phase(t)
        for i in range(2):
            if on[i] is not None or ph.step < 0 or len(ph.support) != 1:
                out[6 * i:6 * i + 3] = stance[i]
                continue
            j = ph.step
            T = max(ph.t1 - ph.t0, 1e-6)
            s = float(np.clip((t - ph.t0) / T, 0.0, 1.0))
            p1 = fh[2 + j].copy()
            if s > self.retarget_until:
                p1 = np.array(context.get_discrete_state(self._xd).value()[6:9])
            p1[2] -= self.depth
            pos, vel = swing_point(stance[i], p1, s, T, self.apex)
            out[6 * i:6 * i + 3], out[6 * i + 3:6 * i + 6] = pos, vel
        if not np.isfinite(out).all():     # never let a NaN out: hold the latched feet
            out = np.zeros(12)
            lat = np.array(context.get_discrete_state(self._xd).value()[:6]).reshape(2, 3)
            out[0:3], out[6:9] = lat[0], lat[1]
        return out

    def _calc_target(self, context, output):
        output.SetFromVector(self.targets(context))

    def _calc_schedule(self, context, output):
        on = self.plan.feet_on_ground(context.get_time())
        output.SetFromVector(np.array([0.0 if o is None else 1.0 for o in on]))
