"""SwingFootTrajectory: swing-foot targets and the contact schedule from the plan timing.

For a foot in swing (single support of the footstep it is placed on, between
``plan.liftoff[j]`` and ``plan.touchdown[j]``) the target is

    p_xy(s) = p0_xy + (p1_xy - p0_xy) * q(s)
    p_z(s)  = p0_z  + (p1_z  - p0_z)  * q(s) + apex * C s^2 (1 - s)^3

with s = (t - liftoff) / ssp, q the quintic smoothstep (zero velocity and
acceleration at both ends), p0 the sole position latched at lift-off and p1
the CURRENT adjusted footstep from the MPC: when the MPC moves a footstep the
end point moves with it (re-targeted every evaluation, until the phase
``retarget_until``).

With the swing-reach rule (``limits``, :mod:`drake_dcm.model.swing_reach`) the
horizontal path is instead the quintic re-planned from the foot's target state (position,
velocity, acceleration, latched every ``period``) to the MPC's footstep, clipped to the
reach of that state: the same path as above while the footstep does not move, a smooth
one when it does, and one that never asks for more than the limits. The MPC bounds the
footstep by the same reach, so the clip only removes its solver's tolerance. The bump peaks at s = 0.4 (C = 1 / (0.4^2 0.6^3)), where it
equals ``apex``, and has zero velocity at both ends. It lifts first (at a quarter
of the swing the foot is at 0.76 apex, against 0.42 for the symmetric
64 s^3 (1 - s)^3): a trailing leg that is almost straight at lift-off lowers its
foot while the hip swings it forward, and a late lift keeps that foot at the
ground. A stance foot gets its measured sole position (or, without the optional
``feet_measured`` input, its foothold) and zero velocity.

Over uneven terrain the path clears the edges between surfaces of different height
(:func:`terrain_profile`): while the foot moves horizontally, its sole, widened by
``clearance``, stays ``clearance`` above every surface under it that is higher than
the lower of its two end surfaces. Where the path above does not, the horizontal
motion is confined to [sigma0, sigma1] of the swing and the height change to
[tau0, tau1], with the bump's height A raised to what the terrain needs:

    p_xy(s) = p0_xy + (p1_xy - p0_xy) * q((s - sigma0) / (sigma1 - sigma0))
    p_z(s)  = p0_z  + (p1_z  - p0_z)  * q((s - tau0) / (tau1 - tau0)) + A C s^2 (1 - s)^3

(lift first and move over a step up, move first and descend from a step down). The
profile is planned once per footstep from the plan (the end point still moves with the
MPC's footstep).

With a ``timing`` input (the MPC adapts the step timing) the phases come from the plan on
the timeline walked, [liftoff_j, touchdown_j] per footstep, kept in the state: each latch
takes the commanded timeline but for the times already passed (:func:`walked_timeline`),
so a foot lifted stays lifted and a landed one stays landed. A swing whose touchdown T
moves at t_c, at phase s_c, continues on the clock

    s(t) = s_c + (1 - s_c) (t - t_c) / (T - t_c)

(continuous in t, s = 1 at the new touchdown), and with the swing-reach rule its
horizontal path is re-planned from the latched swing state to land at T.
"""
from __future__ import annotations


import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem, ValueProducer

from drake_dcm.model.gait import FootstepPlan, walked_timeline
from drake_dcm.model.height import smoothstep5
from drake_dcm.model.swing_reach import (SwingState, clip_to_reach, evaluate, reach_interval,
                                         within_reach)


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


def _ramp(s, a, b):
    """q((s - a) / (b - a)) and its derivative in s (0 outside [a, b])."""
    q, qd, _ = smoothstep5(float((s - a) / (b - a)))
    inside = a < s < b
    return float(q), (float(qd) / (b - a) if inside else 0.0)


def terrain_swing_point(p0, p1, s, T, profile):
    """Position and velocity of the terrain path (module docstring) at phase s of a swing
    of duration T; ``profile`` = (sigma0, sigma1, tau0, tau1, A)."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    sg0, sg1, ta0, ta1, A = profile
    s = float(np.clip(s, 0.0, 1.0))
    u, ud = _ramp(s, sg0, sg1)
    w, wd = _ramp(s, ta0, ta1)
    b, bd = bump(s)
    pos = p0 + (p1 - p0) * u
    vel = (p1 - p0) * ud / T
    pos[2] = p0[2] + (p1[2] - p0[2]) * w + A * b
    vel[2] = ((p1[2] - p0[2]) * wd + A * bd) / T
    return pos, vel


# (sigma0, sigma1, tau0, tau1) tried by terrain_profile, the plain path first
_WINDOWS = tuple([(0.0, 1.0, 0.0, 1.0)] + [
    (sg0, sg1, ta0, ta1) for sg0 in (0.0, 0.15, 0.3) for sg1 in (1.0, 0.85, 0.7)
    for ta0 in (0.0, 0.2, 0.4) for ta1 in (1.0, 0.8, 0.6)
    if ta1 - ta0 >= 0.4 and (sg0, sg1, ta0, ta1) != (0.0, 1.0, 0.0, 1.0)])


def _within(xy, foot, surface) -> np.ndarray:
    """Whether each rectangle xy +- foot lies on the bounded ``surface``'s top."""
    if not surface.bounded:
        return np.zeros(len(xy), dtype=bool)
    return np.all((xy - foot >= np.asarray(surface.lo) - 1e-9)
                  & (xy + foot <= np.asarray(surface.hi) + 1e-9), axis=1)


def terrain_profile(terrain, p0, p1, sole_half, apex: float, clearance: float, n: int = 101):
    """The path over ``terrain`` from p0 to p1 (3-D) of the module docstring:
    (sigma0, sigma1, tau0, tau1, A), or None where the plain path (A = apex) already
    clears it. A sole wholly over its start or its end surface needs no clearance
    (it moves above the surface it stands on or lands on). Of the windows tried, each
    with the least A that clears the terrain, the one of the least peak acceleration
    (what the whole-body controller's swing task has to produce), or within 5 % of it
    the one that lifts the foot least."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    s = np.linspace(0.0, 1.0, n)
    low = min(p0[2], p1[2]) + 1e-6
    foot = np.asarray(sole_half, float) + clearance
    b = np.array([bump(v)[0] for v in s])
    ends = (terrain.surface_at(p0[0], p0[1]), terrain.surface_at(p1[0], p1[1]))
    best = []
    for k, (sg0, sg1, ta0, ta1) in enumerate(_WINDOWS):
        u = smoothstep5(np.clip((s - sg0) / (sg1 - sg0), 0.0, 1.0))[0]
        moving = (u > 0.0) & (u < 1.0)
        xy = p0[None, :2] + (p1 - p0)[None, :2] * u[:, None]
        env = terrain.footprint_max(xy, foot)
        need = moving & (env > low) & ~_within(xy, foot, ends[0]) & ~_within(xy, foot, ends[1])
        if not need.any():
            if k == 0:
                return None
            A = apex
        else:
            base = p0[2] + (p1[2] - p0[2]) * smoothstep5(
                np.clip((s - ta0) / (ta1 - ta0), 0.0, 1.0))[0]
            gap = env[need] + clearance - base[need]
            bn = b[need]
            if np.any((bn < 1e-6) & (gap > 0.0)):
                continue
            A = max(apex, float(np.max(gap / np.maximum(bn, 1e-6))))
            if k == 0 and A <= apex:
                return None
        prof = (sg0, sg1, ta0, ta1, A)
        pv = [terrain_swing_point(p0, p1, v, 1.0, prof) for v in s]
        acc = np.linalg.norm(np.diff([v for _, v in pv], axis=0), axis=1).max() * (n - 1)
        best.append((acc, max(x[2] for x, _ in pv), k, prof))
    if not best:
        return None
    least = min(b[0] for b in best)
    return min((b for b in best if b[0] <= 1.05 * least), key=lambda b: b[1:3])[3]


class SwingFootTrajectory(LeafSystem):
    """Swing-foot targets (the path of the module docstring) and the contact schedule
    of the footstep plan.

    .. pydrake_system::

        name: SwingFootTrajectory
        input_ports:
        - footsteps
        - feet_measured (optional)
        - timing (with ``timing``)
        output_ports:
        - swing_foot_target
        - contact_schedule
        - contact_patches

    Input ports
      ``footsteps``       (3 n) adjusted footstep plan [x, y, z] per footstep (the MPC's).
      ``feet_measured``   (6) optional: left, right sole-centre positions, world. If
                          connected, a stance foot's (and so the lift-off) position is
                          the measured one; otherwise the foothold the foot stands on.
      ``timing``          (2 n) only with ``timing``: the MPC's timeline [liftoff,
                          touchdown] per footstep, s (the module docstring).
    Output ports
      ``swing_foot_target``  (12) left pos (3), vel (3), right pos (3), vel (3), world;
                             never NaN (a non-finite target holds the latched feet).
      ``contact_schedule``   (2) 1.0 when the left / right foot is a stance foot.
      ``contact_patches``    (8) per foot [x_lo, y_lo, x_hi, y_hi] relative to its sole
                             centre: a stance foot's contact patch clipped to the surface
                             it stands on (a stepping stone), else the whole patch.

    Discrete state (updated every ``period``): the two lift-off positions (6),
    tracking each foot while it is in stance and frozen while it swings, the
    swing end point (3), frozen after the phase ``retarget_until``, and with ``limits``
    the swing target's horizontal state (8: footstep, time, position, velocity and
    acceleration in x, y; footstep -1 while no swing is under way); with ``timing`` the
    timeline walked (2 n) and the clock of a retimed swing (3: footstep or -1, t_c, s_c).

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
      clearance: over uneven terrain, how far the sole stays from an edge it passes
        (:func:`terrain_profile`) [m].
      limits: the swing-reach rule's :class:`~drake_dcm.model.swing_reach.SwingLimits`
        (None or inactive: the path of the phase alone). A footstep with a terrain path
        keeps that path.
      timing: declare the ``timing`` input and walk its timeline (False: the plan's).

    The terrain paths of the footsteps (:func:`terrain_profile`, from the plan) are a
    cache derived from the plan. The reach of the latched swing state and the path from
    it at the context's time are cache entries of the context, computed once for the
    target output and the latch at the same time. With ``timing`` the plan on the timeline
    walked is a cache entry of the state (:meth:`FootstepPlan.on_timeline`).
    """

    def __init__(self, plan: FootstepPlan, ground: float = 0.0, apex: float = 0.06,
                 period: float = 1e-3, touchdown_depth: float = 0.0,
                 retarget_until: float = 1.0, clearance: float = 0.03, limits=None,
                 timing: bool = False):
        super().__init__()
        self.limits = limits if limits is not None and limits.active else None
        self.plan, self.ground, self.apex = plan, float(ground), float(apex)
        self.clearance = float(clearance)
        self.depth = float(touchdown_depth)
        self.retarget_until = float(retarget_until)
        n = plan.n_steps
        self._steps_port = self.DeclareVectorInputPort("footsteps", 3 * n)
        self._feet_port = self.DeclareVectorInputPort("feet_measured", 6)
        self._timing_port = self.DeclareVectorInputPort("timing", 2 * n) if timing else None
        z0 = plan.heights[:2] if plan.uneven or not plan.terrain.flat else (self.ground,) * 2
        init = np.array([plan.nominal[0][0], plan.nominal[0][1], z0[0],
                         plan.nominal[1][0], plan.nominal[1][1], z0[1],
                         0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        self._tim = len(init)          # with timing: the timeline walked, then the clock
        if timing:
            init = np.concatenate([init, plan.timing, [-1.0, 0.0, 0.0]])
        self._profiles = self._terrain_profiles()
        self._xd = self.DeclareDiscreteState(init)
        self._walked = None if not timing else self.DeclareCacheEntry(
            "plan walked", ValueProducer(
                allocate=lambda: AbstractValue.Make(plan),
                calc=lambda c, v: v.set_value(self._walked_plan(c))),
            prerequisites_of_calc={self.discrete_state_ticket(self._xd)})
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._latch)
        # the latch and the target output both need the stance positions at the same
        # time and state: computed once
        self._stance = self.DeclareCacheEntry(
            "stance positions", ValueProducer(
                allocate=lambda: AbstractValue.Make(()),
                calc=lambda c, v: v.set_value(self._calc_stance(c, c.get_time()))))
        # the reach of the latched swing state: the same for the target output and the
        # next latch, which both clip the footstep to it
        self._reach = self.DeclareCacheEntry(
            "swing reach", ValueProducer(
                allocate=lambda: AbstractValue.Make(()),
                calc=lambda c, v: v.set_value(self._calc_reach(c))),
            prerequisites_of_calc={self.discrete_state_ticket(self._xd)})
        # the path from the latched swing state to the MPC's footstep at the context's
        # time: what the target output gives and the next latch keeps
        self._path = self.DeclareCacheEntry(
            "swing path", ValueProducer(
                allocate=lambda: AbstractValue.Make(()),
                calc=lambda c, v: v.set_value(self._calc_path(c))),
            prerequisites_of_calc={self.discrete_state_ticket(self._xd), self.time_ticket(),
                                   self.input_port_ticket(self._steps_port.get_index())})
        self.DeclareVectorOutputPort("swing_foot_target", 12, self._calc_target,
                                     prerequisites_of_calc={self.all_sources_ticket()})
        sched = {self.time_ticket()} | (
            {self.discrete_state_ticket(self._xd)} if timing else set())
        self.DeclareVectorOutputPort("contact_schedule", 2, self._calc_schedule,
                                     prerequisites_of_calc=sched)
        self.DeclareVectorOutputPort("contact_patches", 8, self._calc_patches,
                                     prerequisites_of_calc={self.all_sources_ticket()})
        # side index (0 left, 1 right) of each foothold
        self._side = [0 if s == "left" else 1 for s in plan.sides]
        self._initial_feet = init[:6].reshape(2, 3).copy()

    # ------------------------------------------------------------ helpers
    def _walked_plan(self, context) -> FootstepPlan:
        """The plan on the timeline walked in the context's state."""
        n = self.plan.n_steps
        z = context.get_discrete_state(self._xd).value()
        return self.plan.on_timeline(z[self._tim:self._tim + 2 * n])

    def plan_of(self, context) -> FootstepPlan:
        """The plan the context walks: with ``timing`` on its timeline walked."""
        return self.plan if self._walked is None else self._walked.Eval(context)

    def _touchdown(self, context, j) -> float:
        return float(self.plan_of(context).touchdown[j])

    def _retimed(self, context, t, ph) -> np.ndarray:
        """The timeline walked and the swing clock (2 n + 3) after the latch at t: the
        commanded timeline taken (:func:`walked_timeline`); a swing under way whose
        touchdown moves gets the clock (j, t, s(t)) of the module docstring."""
        n, b = self.plan.n_steps, self._tim
        z = context.get_discrete_state(self._xd).value()
        old = np.array(z[b:b + 2 * n])
        new = walked_timeline(old, self._timing_port.Eval(context), t)
        clock = np.array(z[b + 2 * n:b + 2 * n + 3])
        j = ph.step
        if j >= 0 and len(ph.support) == 1 and new[n + j] != old[n + j]:
            clock = np.array([float(j), t, self._swing_s(context, ph, t)[0]])
        return np.concatenate([new, clock])

    def _swing_s(self, context, ph, t):
        """(s, T) of the single support ``ph`` at t: the swing phase and the duration
        with ds/dt = 1 / T; s = (t - liftoff) / (touchdown - liftoff) but on a retimed
        swing's clock (the module docstring)."""
        T = max(ph.t1 - ph.t0, 1e-6)
        if self._walked is not None:
            c = context.get_discrete_state(self._xd).value()[self._tim + 2 * self.plan.n_steps:]
            if int(c[0]) == ph.step:
                tc, sc = float(c[1]), float(c[2])
                T = max((ph.t1 - tc) / max(1.0 - sc, 1e-6), 1e-6)
                return float(np.clip(sc + (t - tc) / T, 0.0, 1.0)), T
        return float(np.clip((t - ph.t0) / T, 0.0, 1.0)), T

    def _terrain_profiles(self) -> list:
        """Per footstep: its :func:`terrain_profile` (None: the plain path), planned from
        the foothold the foot leaves to the footstep, as planned."""
        plan = self.plan
        out = [None] * plan.n_steps
        if plan.terrain.flat:
            return out
        latest = {"left": 0, "right": 1}
        for j in range(plan.n_steps):
            side = plan.sides[2 + j]
            a, b = latest[side], 2 + j
            p0 = np.array([*plan.nominal[a], plan.heights[a]])
            p1 = np.array([*plan.nominal[b], plan.heights[b]])
            out[j] = terrain_profile(plan.terrain, p0, p1, plan.sole_half, self.apex,
                                     self.clearance)
            latest[side] = b
        return out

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
        on = self.plan_of(context).feet_on_ground(t)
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
        ph = self.plan_of(context).phase(t)
        if ph.step >= 0 and len(ph.support) == 1:
            if self._swing_s(context, ph, t)[0] <= self.retarget_until:
                tgt = fh[2 + ph.step]
        swing = np.array(context.get_discrete_state(self._xd).value()[9:17])
        if self.limits is not None:
            swing = self._swing_latch(context, t, ph, out)
        parts = [out.ravel(), tgt, swing]
        if self._walked is not None:
            parts.append(self._retimed(context, t, ph))
        discrete_state.get_mutable_vector(self._xd).SetFromVector(np.concatenate(parts))

    def _end_point(self, context, fh, j, s):
        """The swing end point at phase s: the MPC's footstep, or the one latched at
        ``retarget_until``."""
        if s > self.retarget_until:
            return np.array(context.get_discrete_state(self._xd).value()[6:9])
        return fh[2 + j].copy()

    def _swing_state(self, context):
        z = context.get_discrete_state(self._xd).value()
        return SwingState(int(z[9]), float(z[10]), np.array(z[11:13]), np.array(z[13:15]),
                          np.array(z[15:17]))

    def _calc_reach(self, context):
        """(lo, hi) of the latched swing state's reach; () while no swing is under way."""
        sw = self._swing_state(context)
        if sw.step < 0:
            return ()
        return reach_interval(sw.x, sw.v, sw.a, self._touchdown(context, sw.step) - sw.t,
                              self.limits)

    def _reached(self, context, sw, p):
        """p (2,) within the reach of the latched swing state sw (the context's, of the
        step under way); the reach itself only where p may be outside it."""
        if within_reach(sw.x, sw.v, sw.a, p, self._touchdown(context, sw.step) - sw.t,
                        self.limits):
            return np.array(p[:2], dtype=float)
        lo, hi = self._reach.Eval(context)
        return clip_to_reach(p, lo, hi)

    def _calc_path(self, context):
        """(the footstep (2,) of the step under way, position, velocity and acceleration
        at the context's time along the path to it from the latched swing state); ()
        without a swing under way since before that time."""
        sw = self._swing_state(context)
        t = context.get_time()
        if sw.step < 0 or not t > sw.t:
            return ()
        p = np.array(self._steps_port.Eval(context)[3 * sw.step:3 * sw.step + 2])
        if not np.all(np.isfinite(p)):
            return ()
        return (p, *evaluate(sw.x, sw.v, sw.a, self._reached(context, sw, p),
                             self._touchdown(context, sw.step) - sw.t, t - sw.t))

    def _path_to(self, context, sw, p, t):
        """Position, velocity and acceleration at t (the context's) along the path from
        the latched swing state sw to p (2,) clipped to its reach."""
        path = self._path.Eval(context)
        if path and np.array_equal(path[0], p):
            return path[1:]
        return evaluate(sw.x, sw.v, sw.a, self._reached(context, sw, p),
                        self._touchdown(context, sw.step) - sw.t, t - sw.t)

    def _swing_latch(self, context, t, ph, lift):
        """The swing target's horizontal state at t (8): at rest at the lift-off
        position ``lift`` when a swing starts, else advanced from the last latch along
        the path to the end point commanded since (the input now: this update reads the
        inputs of the interval it closes)."""
        j = ph.step
        if j < 0 or len(ph.support) != 1 or self._profiles[j] is not None:
            return np.array([-1.0, t, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        sw = self._swing_state(context)
        i = self._side[2 + j]
        if sw.step != j:
            sw = SwingState.at_rest(j, t, lift[i])
        elif t > sw.t:
            fh = self._footholds(context)
            p = self._end_point(context, fh, j, self._swing_s(context, ph, sw.t)[0])
            if np.all(np.isfinite(p[:2])):
                sw = SwingState(j, float(t), *self._path_to(context, sw, p[:2], t))
        return np.concatenate([[float(sw.step), sw.t], sw.x, sw.v, sw.a])

    # ------------------------------------------------------------ outputs
    def targets(self, context) -> np.ndarray:
        t = context.get_time()
        stance, on, fh = self._stance_positions(context)
        out = np.zeros(12)
        ph = self.plan_of(context).phase(t)
        for i in range(2):
            if on[i] is not None or ph.step < 0 or len(ph.support) != 1:
                out[6 * i:6 * i + 3] = stance[i]
                continue
            j = ph.step
            s, T = self._swing_s(context, ph, t)
            p1 = self._end_point(context, fh, j, s)
            p1[2] -= self.depth
            if self._profiles[j] is not None:
                pos, vel = terrain_swing_point(stance[i], p1, s, T, self._profiles[j])
            else:
                pos, vel = swing_point(stance[i], p1, s, T, self.apex)
                sw = self._swing_state(context) if self.limits is not None else None
                if sw is not None and sw.step == j and np.all(np.isfinite(p1[:2])):
                    # the horizontal path: re-planned from the latched state
                    x, v, _ = self._path_to(context, sw, p1[:2], t)
                    pos[:2], vel[:2] = x, v
            out[6 * i:6 * i + 3], out[6 * i + 3:6 * i + 6] = pos, vel
        if not np.isfinite(out).all():     # never let a NaN out: hold the latched feet
            out = np.zeros(12)
            lat = np.array(context.get_discrete_state(self._xd).value()[:6]).reshape(2, 3)
            out[0:3], out[6:9] = lat[0], lat[1]
        return out

    def _calc_target(self, context, output):
        output.SetFromVector(self.targets(context))

    def _calc_patches(self, context, output):
        stance, on, _ = self._stance_positions(context)
        h = np.asarray(self.plan.foot_half, dtype=float)
        out = np.tile(np.concatenate([-h, h]), 2)
        for i in range(2):
            if on[i] is not None and np.all(np.isfinite(stance[i])):
                lo, hi = self.plan.patch(on[i], stance[i][:2])
                out[4 * i:4 * i + 4] = np.concatenate([lo - stance[i][:2], hi - stance[i][:2]])
        output.SetFromVector(out)

    def _calc_schedule(self, context, output):
        on = self.plan_of(context).feet_on_ground(context.get_time())
        output.SetFromVector(np.array([0.0 if o is None else 1.0 for o in on]))
