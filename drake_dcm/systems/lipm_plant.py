"""LipmPlant: the reduced-model robot the MPC is proven on.

A discrete system (default 1 kHz) that moves the CoM as a linear inverted
pendulum about the CMP, with the height given by the CoM height plan:

    x_ddot = lambda^2 (x - cmp) + F/m,   lambda^2 = (g + z_ddot)/(z - z_g)     (eqs. 1, 5)
    cmp = cop + [Hdot_y, -Hdot_x] / (m (g + z_ddot))                            (eq. 7)

integrated exactly (cosh/sinh) over each period for the held command. On uneven
terrain z_g is the height of the applied CoP: the stance foot's in single support, and
in double support the feet's heights interpolated along the line between them. What a
real robot would impose is imposed here, whatever the controller asks: the CoP
is projected onto the real support polygon (one foot rectangle in SSP, the
convex hull of both in DSP; each foot's part on its surface), |Hdot| per axis is clipped to hdot_max and the
upper body's momentum |H| per axis to h_max; each foot is placed at the
adjusted footstep read at its touchdown time, within the swing foot's reach: the plant
keeps the swing foot's state, advanced at each MPC tick along the path to the footstep
commanded then, and lands it no farther than that path can go in the time left (the
swing-reach rule of :mod:`drake_dcm.model.swing_reach`, the MPC's own bound).

Input ports:
    desired_cop (2), desired_hdot (2: Hdot_x, Hdot_y, N.m), footsteps (3 n),
    external_force (3, N, world; z ignored), and with ``timing`` (the MPC adapts the step
    timing) timing (2 n: the timeline [liftoff, touchdown] per footstep, s)
Output ports:
    com_state (6: x, y, z, xd, yd, zd), cop (2), cmp (2), hdot (2), angular_momentum (2),
    feet (6: left xyz, right xyz foot centres, NaN while in the air),
    fallen (2: flag, time of the fall or -1)
With ``timing`` the phases follow the timeline read at each step: a footstep lifts off
and lands at its time as last commanded; a time that has passed is never changed (the
plant keeps the timeline it walked in its state).
A fall is declared when the CoM leaves the support polygon by more than
``fall_com_margin``; the state then stops changing.

Block mode (``block=K``, the sweep's lean runs): one discrete event per controller
tick does the same K plant steps, bit for bit, for a fraction of the framework's
per-step cost. The controller ticks at T_k = k K dt, and a step at time T_k reads
the command of the tick before (both update at T_k, from the state before), so the
event sits one plant step later, at T_k + dt: it does the step at T_k with the
command it held from the last event and the K - 1 steps after it with the command
now on the ports, and leaves the state of T_{k+1}. The state is exact at the ticks
(where the controller and the monitor read it) and up to one tick ahead between
them. A port can only be read at the event, so the external force is the scenario's
push, a parameter of the plant (:meth:`set_force`); the external_force port is not
read.
"""
from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_dcm.model.dynamics import cmp_rates_xy, hdot_xy
from drake_dcm.model.gait import FootstepPlan, closest_point, polygon_edges, walked_timeline
from drake_dcm.model.height import HeightPlan
from drake_dcm.model.swing_reach import (SwingLimits, SwingState, clip_to_reach,
                                         previous_same_side, reach_interval)
from drake_dcm.config.scenario import Scenario
from drake_dcm.systems.push_disturbance import force3, push_active

COM, VEL, HM, COP_, CMP_, HD_, FELL = (slice(0, 2), slice(2, 4), slice(4, 6), slice(6, 8),
                                       slice(8, 10), slice(10, 12), slice(12, 14))
NFIX = 14
# the swing foot's state, at the end of the state vector: footstep (-1: none), time of
# the state (the MPC tick), position, velocity and acceleration (x, y each)
SWING = 8


class LipmPlant(LeafSystem):
    """The reduced-model robot (see the module docstring), its state in the Context.

    .. pydrake_system::

        name: LipmPlant
        input_ports:
        - desired_cop
        - desired_hdot
        - footsteps
        - external_force
        output_ports:
        - com_state
        - cop
        - cmp
        - hdot
        - angular_momentum
        - feet
        - fallen

    Discrete state: the CoM position and velocity, the upper-body momentum, the CoP,
    CMP and Hdot applied over the last step, the fall flag and time, the footholds and
    which of them are placed, the swing foot's state; in block mode also the command of
    the last event, and the push force as a numeric parameter. The support polygon of a phase and footholds,
    and the pendulum's constants, are caches (functions of the state and the plan)."""

    def __init__(self, s: Scenario, plan: FootstepPlan, height: HeightPlan, com0=None,
                 block: int = 1, timing: bool = False):
        super().__init__()
        if block < 1 or (block > 1 and abs(s.mpc.period - block * s.sim.plant_period) > 1e-12):
            raise ValueError(f"block: must be 1 or mpc.period / plant_period, got {block}")
        self.block = block
        self.s, self.plan, self.height = s, plan, height
        self.dt = s.sim.plant_period
        self.mass = s.robot.mass
        self.nf = len(plan.sides)
        self._cop_in = self.DeclareVectorInputPort("desired_cop", 2)
        self._hdot_in = self.DeclareVectorInputPort("desired_hdot", 2)
        self._steps_in = self.DeclareVectorInputPort("footsteps", 3 * plan.n_steps)
        self._force_in = self.DeclareVectorInputPort("external_force", 3)
        self._timing_in = self.DeclareVectorInputPort("timing", 2 * plan.n_steps) \
            if timing else None
        x0 = np.zeros(NFIX + 3 * self.nf + SWING + 2 * plan.n_steps)
        self._sw = NFIX + 3 * self.nf
        self._tim = self._sw + SWING          # the timeline walked [liftoff, touchdown]
        x0[self._tim:] = plan.timing
        x0[self._sw] = -1.0
        ref0 = plan.cop_reference(0.0)
        x0[COM] = ref0 if com0 is None else com0
        x0[COP_] = x0[CMP_] = ref0
        x0[FELL] = [0.0, -1.0]
        x0[NFIX:NFIX + 2 * self.nf] = plan.nominal.ravel()
        x0[NFIX + 2 * self.nf:NFIX + 2 + 2 * self.nf] = 1.0      # initial feet are placed
        self._x = self.DeclareDiscreteState(x0)
        if block == 1:
            self.DeclarePeriodicDiscreteUpdateEvent(self.dt, 0.0, self._update)
        else:
            # the command of the last event: cop (2), hdot (2), footsteps (3 n), timing (2 n)
            self._held = self.DeclareDiscreteState(4 + (5 if timing else 3) * plan.n_steps)
            self._push = self.DeclareNumericParameter(BasicVector(force3(s.push.force)))
            self.DeclareInitializationDiscreteUpdateEvent(self._hold_command)
            self.DeclarePeriodicDiscreteUpdateEvent(block * self.dt, self.dt, self._update_block)
        deps = {self.xd_ticket()}
        self.DeclareVectorOutputPort("com_state", 6, self._calc_com, prerequisites_of_calc=deps)
        for name, sl in (("cop", COP_), ("cmp", CMP_), ("hdot", HD_), ("angular_momentum", HM),
                         ("fallen", FELL)):
            self.DeclareVectorOutputPort(
                name, 2, lambda ctx, out, sl=sl: out.SetFromVector(self._xv(ctx)[sl]),
                prerequisites_of_calc=deps)
        self.DeclareVectorOutputPort("feet", 6, self._calc_feet, prerequisites_of_calc=deps)
        self._poly_key, self._poly = None, None
        self._pendulum_const = None
        r = s.robot
        self._hdot_max, self._h_max, self._fall_margin = r.hdot_max, r.h_max, s.sim.fall_com_margin
        self._uneven = plan.uneven
        limits = SwingLimits.from_scenario(s)
        self._limits = limits if limits.active else None
        self._prev_same = previous_same_side(plan).tolist()
        self._tick = float(s.mpc.period)

    def _xv(self, ctx):
        return ctx.get_discrete_state(self._x).value()

    def _plan(self, x) -> FootstepPlan:
        """The plan on the timeline walked (in the state ``x``)."""
        return self.plan if self._timing_in is None else self.plan.on_timeline(x[self._tim:])

    def _take_timing(self, t, x, tau) -> bool:
        """The commanded timeline ``tau`` into the state ``x`` (in place), but for the
        times already passed at t (and non-finite entries); whether it changed."""
        b = self._tim
        new = walked_timeline(x[b:], tau, t).tolist()
        if new == x[b:]:
            return False
        x[b:] = new
        return True

    def _touchdown_of(self, x, j) -> float:
        return x[self._tim + self.plan.n_steps + j]

    def footholds(self, x):
        return np.asarray(x[NFIX:NFIX + 2 * self.nf]).reshape(self.nf, 2)

    def placed(self, x) -> np.ndarray:
        """Per foothold, whether it is placed (1.0; the two initial feet are)."""
        return np.asarray(x[NFIX + 2 * self.nf:NFIX + 3 * self.nf])

    def all_landed(self, ctx) -> bool:
        """Whether every footstep is placed."""
        return bool(np.all(self.placed(self._xv(ctx))[2:]))

    def fallen(self, ctx) -> bool:
        return self._xv(ctx)[12] > 0.5

    def support_polygon(self, ctx) -> np.ndarray:
        """The real support polygon now: the plan's phase with the footholds as placed."""
        return self._support(ctx.get_time(), self._xv(ctx).tolist())[0]

    def _support(self, t, x):
        """(polygon, its :func:`polygon_edges`) at t. It changes only with the phase and
        the footholds, so it is rebuilt only when they change."""
        plan = self._plan(x)
        key = (plan.phase_index(t), tuple(x[NFIX:NFIX + 2 * self.nf]), plan)
        if key != self._poly_key:
            poly = plan.support_polygon(t, self.footholds(x))
            self._poly_key, self._poly = key, (poly, polygon_edges(poly))
        return self._poly

    def _pendulum(self, tm, zc=None):
        """(fz, lambda, cosh(lambda dt), sinh(lambda dt)) at the step midpoint tm:
        fz = m (g + z_ddot) and lambda^2 the LIPM stiffness; constant for a flat height.
        ``zc``: the CoP's height (uneven terrain; None: the height plan's ground)."""
        if self._pendulum_const is not None:
            return self._pendulum_const
        h = self.height
        fz = self.mass * (h.g + float(h.zdd(tm)))
        if zc is None:
            lam = math.sqrt(float(h.stiffness(tm)))
        else:
            lam = math.sqrt(max(h.g + float(h.zdd(tm)), 0.0)
                            / max(float(h.z(tm)) - zc, 1e-3))
        out = fz, lam, math.cosh(lam * self.dt), math.sinh(lam * self.dt)
        if h.constant:
            self._pendulum_const = out
        return out

    def _calc_com(self, ctx, out):
        x, t = self._xv(ctx), ctx.get_time()
        out.SetFromVector([x[0], x[1], float(self.height.z(t)), x[2], x[3], float(self.height.zd(t))])

    def _calc_feet(self, ctx, out):
        x, t = self._xv(ctx), ctx.get_time()
        feet = np.full(6, np.nan)
        pos = self.footholds(x)
        for k, idx in enumerate(self._plan(x).feet_on_ground(t)):
            if idx is not None:
                feet[3 * k:3 * k + 2] = pos[idx]
                feet[3 * k + 2] = self.plan.heights[idx]
        out.SetFromVector(feet)

    def _land_feet(self, read_steps, t, x) -> bool:
        """Latch every footstep whose touchdown time has come at the adjusted footstep
        (the nominal one if that is not finite). The footsteps (``read_steps()``, a list)
        are read only then."""
        nf, plan = self.nf, self.plan
        steps = None
        for j in range(plan.n_steps):
            if not x[NFIX + 2 * nf + 2 + j] and self._touchdown_of(x, j) <= t + 1e-9:
                if steps is None:
                    steps = read_steps()
                px, py = steps[3 * j], steps[3 * j + 1]
                if not (math.isfinite(px) and math.isfinite(py)):
                    px, py = plan.nominal[2 + j].tolist()
                if self._limits is not None and int(x[self._sw]) == j:
                    px, py = self._reach_clip(x, j, px, py)
                x[NFIX + 2 * (2 + j)], x[NFIX + 2 * (2 + j) + 1] = px, py
                x[NFIX + 2 * nf + 2 + j] = 1.0
        return steps is not None

    def _update(self, ctx, dstate):
        x = self._xv(ctx).tolist()
        if x[12] > 0.5:
            return
        t = ctx.get_time()
        retimed = self._timing_in is not None and \
            self._take_timing(t, x, self._timing_in.Eval(ctx).tolist())
        landed = self._land_feet(lambda: self._steps_in.Eval(ctx).tolist(), t, x) or retimed
        if self._limits is not None:
            tick = round(t / self._tick) * self._tick
            if abs(t - tick) < 1e-9:
                landed |= self._swing_tick(tick, x, lambda: self._steps_in.Eval(ctx).tolist())
        self._step(t, x, self._cop_in.Eval(ctx).tolist(), self._hdot_in.Eval(ctx).tolist(),
                   self._force_in.Eval(ctx).tolist(), lambda tt: self._support(tt, x)[1])
        out = dstate.get_mutable_value(self._x)
        if landed:
            out[:] = x
        else:
            out[:NFIX] = x[:NFIX]

    def _command(self, ctx) -> list:
        cmd = (self._cop_in.Eval(ctx).tolist() + self._hdot_in.Eval(ctx).tolist()
               + self._steps_in.Eval(ctx).tolist())
        return cmd if self._timing_in is None else cmd + self._timing_in.Eval(ctx).tolist()

    def _hold_command(self, ctx, dstate):
        dstate.get_mutable_value(self._held)[:] = self._command(ctx)

    def set_force(self, ctx, force) -> None:
        """Block mode: the push force (N, [fx, fy]) over the scenario's push window."""
        ctx.get_mutable_numeric_parameter(self._push).SetFromVector(force3(force))

    def _update_block(self, ctx, dstate):
        """The K plant steps from the tick T_k = now - dt (see the module docstring)."""
        x = self._xv(ctx).tolist()
        held = ctx.get_discrete_state(self._held).value().tolist()
        now = self._command(ctx)
        dstate.get_mutable_value(self._held)[:] = now
        if x[12] > 0.5:
            return
        K, dt, push = self.block, self.dt, self.s.push
        first = round(ctx.get_time() / dt) - 1          # index of the step at T_k
        force = ctx.get_numeric_parameter(self._push).value().tolist()
        zero = [0.0, 0.0, 0.0]
        # The support polygon changes with the phase and at a touchdown only: per phase
        # index, until a foot lands.
        edges = {}

        def support(tt):
            i = self._plan(x).phase_index(tt)
            e = edges.get(i)
            if e is None:
                e = edges[i] = self._support(tt, x)[1]
            return e
        due = self._next_touchdown(x)
        timed = 4 + 3 * self.plan.n_steps
        for j in range(K):
            # the step times as the framework computes periodic event times (i * dt)
            t = float(first + j) * dt
            cmd = held if j == 0 else now
            if self._timing_in is not None and self._take_timing(t, x, cmd[timed:]):
                edges.clear()
                due = self._next_touchdown(x)
            if due <= t + 1e-9:           # (_land_feet's test, for the next foot only)
                self._land_feet(lambda c=cmd: c[4:], t, x)
                edges.clear()
                due = self._next_touchdown(x)
            if j == 0 and self._limits is not None:     # (the step at the tick T_k)
                self._swing_tick(round(t / self._tick) * self._tick, x, lambda c=cmd: c[4:])
            self._step(t, x, cmd[0:2], cmd[2:4],
                       force if push_active(t, push.start, push.duration) else zero, support)
            if x[12] > 0.5:
                break
        dstate.get_mutable_value(self._x)[:] = x

    def _cop_height(self, t, x, cx, cy) -> float:
        """The height of the CoP (cx, cy) on the support at t (uneven terrain)."""
        sup = self._plan(x).support(t)
        hts = self.plan.heights
        if len(sup) == 1 or hts[sup[0]] == hts[sup[-1]]:
            return float(hts[sup[0]])
        a, b = sup[0], sup[-1]
        ax, ay = x[NFIX + 2 * a], x[NFIX + 2 * a + 1]
        dx, dy = x[NFIX + 2 * b] - ax, x[NFIX + 2 * b + 1] - ay
        dd = dx * dx + dy * dy
        f = 0.0 if dd < 1e-12 else min(max(((cx - ax) * dx + (cy - ay) * dy) / dd, 0.0), 1.0)
        return float(hts[a] + f * (hts[b] - hts[a]))

    def _swing_state(self, x) -> SwingState:
        b = self._sw
        return SwingState(int(x[b]), x[b + 1], np.array(x[b + 2:b + 4]),
                          np.array(x[b + 4:b + 6]), np.array(x[b + 6:b + 8]))

    def _reach_clip(self, x, j, px, py) -> tuple[float, float]:
        """(px, py) within the reach of the swing foot's state (x) of footstep j."""
        sw = self._swing_state(x)
        lo, hi = reach_interval(sw.x, sw.v, sw.a, self._touchdown_of(x, j) - sw.t,
                                self._limits)
        if lo[0] <= px <= hi[0] and lo[1] <= py <= hi[1]:
            return px, py
        return tuple(clip_to_reach([px, py], lo, hi).tolist())

    def _swing_tick(self, t, x, read_steps) -> bool:
        """At the MPC tick t: the swing foot's state (x, in place) advanced from the last
        tick along the path to the footstep commanded over that tick (``read_steps()``),
        clipped to its reach; at rest on its foothold at lift-off; none once landed.
        Returns whether the state changed."""
        b, plan = self._sw, self._plan(x)
        j = int(x[b])
        changed = False
        if j >= 0 and x[NFIX + 2 * self.nf + 2 + j]:
            x[b] = -1.0                       # landed
            j, changed = -1, True
        elif j >= 0 and t > x[b + 1] + 1e-12:
            steps = read_steps()
            px, py = self._reach_clip(x, j, steps[3 * j], steps[3 * j + 1])
            if math.isfinite(px) and math.isfinite(py):
                sw = self._swing_state(x).advance(np.array([px, py]),
                                                  self._touchdown_of(x, j), t)
                x[b + 1:b + 8] = [sw.t, *sw.x.tolist(), *sw.v.tolist(), *sw.a.tolist()]
                changed = True
        if j < 0:
            ph = plan.phase(t)
            k = ph.step
            if len(ph.support) == 1 and k >= 0 and not x[NFIX + 2 * self.nf + 2 + k]:
                f = self._prev_same[k]
                x[b:b + 8] = [float(k), float(plan.liftoff[k]), x[NFIX + 2 * f],
                              x[NFIX + 2 * f + 1], 0.0, 0.0, 0.0, 0.0]
                changed = True
        return changed

    def _next_touchdown(self, x) -> float:
        """The touchdown time of the first footstep not latched yet (inf: none left)."""
        base = NFIX + 2 * self.nf + 2
        for j in range(self.plan.n_steps):
            if not x[base + j]:
                return self._touchdown_of(x, j)
        return math.inf

    def _step(self, t, x, cop, hdot, force, support) -> None:
        """One exact LIPM step from time t of the held command about the pivot
        c = cmp - F/(m lambda^2), on the state list x in place:

            x+ = c + (x - c) cosh(lambda dt) + xd sinh(lambda dt) / lambda
            xd+ = (x - c) lambda sinh(lambda dt) + xd cosh(lambda dt)

        in plain floats (the state is ~26 numbers; per-element numpy calls cost more
        than the arithmetic). ``support(t)``: the support polygon's edges at t (with the
        footsteps due by t latched, :meth:`_land_feet`)."""
        dt = self.dt
        cx, cy = cop
        if math.isfinite(cx) and math.isfinite(cy):
            cx, cy = closest_point(support(t), cx, cy)
        else:
            cx, cy = x[6], x[7]
        # Per-axis CMP rates (eq. 7), clipped to hdot_max, then to what keeps the
        # momentum within h_max over the step.
        hx, hy = hdot
        hm, hmax = self._hdot_max, self._h_max
        if math.isfinite(hx) and math.isfinite(hy):
            rx, ry = cmp_rates_xy(hx, hy)
            rx, ry = min(max(rx, -hm), hm), min(max(ry, -hm), hm)
        else:
            rx = ry = 0.0
        ax, ay = cmp_rates_xy(x[4], x[5])
        nx = min(max(ax + rx * dt, -hmax), hmax)
        ny = min(max(ay + ry * dt, -hmax), hmax)
        rx, ry = (nx - ax) / dt, (ny - ay) / dt
        if self._uneven:
            fz, lam, ch, sh = self._pendulum(t + 0.5 * dt, self._cop_height(t, x, cx, cy))
        else:
            fz, lam, ch, sh = self._pendulum_const or self._pendulum(t + 0.5 * dt)
        mx, my = cx + rx / fz, cy + ry / fz
        fx, fy = force[0], force[1]
        fx, fy = (fx if math.isfinite(fx) else 0.0), (fy if math.isfinite(fy) else 0.0)
        k = self.mass * lam * lam
        ex, ey = mx - fx / k, my - fy / k            # effective pivot: the CMP shifted by F
        px, py, vx, vy = x[0] - ex, x[1] - ey, x[2], x[3]
        x[:12] = [ex + px * ch + vx * sh / lam, ey + py * ch + vy * sh / lam,
                  px * lam * sh + vx * ch, py * lam * sh + vy * ch,
                  *hdot_xy(nx, ny), cx, cy, mx, my, *hdot_xy(rx, ry)]
        qx, qy = closest_point(support(t + dt), x[0], x[1])
        if math.hypot(x[0] - qx, x[1] - qy) > self._fall_margin:
            x[12], x[13] = 1.0, t + dt
