"""LipmPlant: the reduced-model robot the MPC is proven on.

A discrete system (default 1 kHz) that moves the CoM as a linear inverted
pendulum about the CMP, with the height given by the CoM height plan:

    x_ddot = lambda^2 (x - cmp) + F/m,   lambda^2 = (g + z_ddot)/(z - z_g)     (eqs. 1, 5)
    cmp = cop + [Hdot_y, -Hdot_x] / (m (g + z_ddot))                            (eq. 7)

integrated exactly (cosh/sinh) over each period for the held command. What a
real robot would impose is imposed here, whatever the controller asks: the CoP
is projected onto the real support polygon (one foot rectangle in SSP, the
convex hull of both in DSP), |Hdot| per axis is clipped to hdot_max and the
upper body's momentum |H| per axis to h_max; each foot is placed at the
adjusted footstep read at its touchdown time.

Input ports:
    desired_cop (2), desired_hdot (2: Hdot_x, Hdot_y, N.m), footsteps (3 n),
    external_force (3, N, world; z ignored)
Output ports:
    com_state (6: x, y, z, xd, yd, zd), cop (2), cmp (2), hdot (2), angular_momentum (2),
    feet (6: left xyz, right xyz foot centres, NaN while in the air),
    fallen (2: flag, time of the fall or -1)
A fall is declared when the CoM leaves the support polygon by more than
``fall_com_margin``; the state then stops changing.
"""
from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import LeafSystem

from ..dynamics import cmp_rates_xy, hdot_xy
from ..gait import FootstepPlan, closest_point, polygon_edges
from ..height import HeightPlan
from ..scenario import Scenario

COM, VEL, HM, COP_, CMP_, HD_, FELL = (slice(0, 2), slice(2, 4), slice(4, 6), slice(6, 8),
                                       slice(8, 10), slice(10, 12), slice(12, 14))
NFIX = 14


class LipmPlant(LeafSystem):
    def __init__(self, s: Scenario, plan: FootstepPlan, height: HeightPlan, com0=None):
        super().__init__()
        self.s, self.plan, self.height = s, plan, height
        self.dt = s.sim.plant_period
        self.mass = s.robot.mass
        self.nf = len(plan.sides)
        self._cop_in = self.DeclareVectorInputPort("desired_cop", 2)
        self._hdot_in = self.DeclareVectorInputPort("desired_hdot", 2)
        self._steps_in = self.DeclareVectorInputPort("footsteps", 3 * plan.n_steps)
        self._force_in = self.DeclareVectorInputPort("external_force", 3)
        x0 = np.zeros(NFIX + 3 * self.nf)
        ref0 = plan.cop_reference(0.0)
        x0[COM] = ref0 if com0 is None else com0
        x0[COP_] = x0[CMP_] = ref0
        x0[FELL] = [0.0, -1.0]
        x0[NFIX:NFIX + 2 * self.nf] = plan.nominal.ravel()
        x0[NFIX + 2 * self.nf:NFIX + 2 + 2 * self.nf] = 1.0      # initial feet are placed
        self._x = self.DeclareDiscreteState(x0)
        self.DeclarePeriodicDiscreteUpdateEvent(self.dt, 0.0, self._update)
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
        self._touchdown = plan.touchdown.tolist()

    def _xv(self, ctx):
        return ctx.get_discrete_state(self._x).value()

    def footholds(self, x):
        return np.asarray(x[NFIX:NFIX + 2 * self.nf]).reshape(self.nf, 2)

    def fallen(self, ctx) -> bool:
        return self._xv(ctx)[12] > 0.5

    def support_polygon(self, ctx) -> np.ndarray:
        """The real support polygon now: the plan's phase with the footholds as placed."""
        return self._support(ctx.get_time(), self._xv(ctx).tolist())[0]

    def _support(self, t, x):
        """(polygon, its :func:`polygon_edges`) at t. It changes only with the phase and
        the footholds, so it is rebuilt only when they change."""
        key = (self.plan.phase_index(t), tuple(x[NFIX:NFIX + 2 * self.nf]))
        if key != self._poly_key:
            poly = self.plan.support_polygon(t, self.footholds(x))
            self._poly_key, self._poly = key, (poly, polygon_edges(poly))
        return self._poly

    def _pendulum(self, tm):
        """(fz, lambda, cosh(lambda dt), sinh(lambda dt)) at the step midpoint tm:
        fz = m (g + z_ddot) and lambda^2 the LIPM stiffness; constant for a flat height."""
        if self._pendulum_const is not None:
            return self._pendulum_const
        h = self.height
        fz = self.mass * (h.g + float(h.zdd(tm)))
        lam = math.sqrt(float(h.stiffness(tm)))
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
        for k, idx in enumerate(self.plan.feet_on_ground(t)):
            if idx is not None:
                feet[3 * k:3 * k + 2] = pos[idx]
                feet[3 * k + 2] = self.height.ground
        out.SetFromVector(feet)

    def _land_feet(self, ctx, t, x) -> bool:
        """Latch every footstep whose touchdown time has come at the adjusted footstep
        (the nominal one if that is not finite). The footsteps input is read only then."""
        nf, plan = self.nf, self.plan
        steps = None
        for j, td in enumerate(self._touchdown):
            if not x[NFIX + 2 * nf + 2 + j] and td <= t + 1e-9:
                if steps is None:
                    steps = self._steps_in.Eval(ctx).tolist()
                px, py = steps[3 * j], steps[3 * j + 1]
                if not (math.isfinite(px) and math.isfinite(py)):
                    px, py = plan.nominal[2 + j].tolist()
                x[NFIX + 2 * (2 + j)], x[NFIX + 2 * (2 + j) + 1] = px, py
                x[NFIX + 2 * nf + 2 + j] = 1.0
        return steps is not None

    def _update(self, ctx, dstate):
        """One exact LIPM step of the held command about the pivot c = cmp - F/(m lambda^2):

            x+ = c + (x - c) cosh(lambda dt) + xd sinh(lambda dt) / lambda
            xd+ = (x - c) lambda sinh(lambda dt) + xd cosh(lambda dt)

        in plain floats (the state is ~26 numbers; per-element numpy calls cost more
        than the arithmetic)."""
        x = self._xv(ctx).tolist()
        if x[12] > 0.5:
            return
        t, dt, r = ctx.get_time(), self.dt, self.s.robot
        landed = self._land_feet(ctx, t, x)
        cx, cy = self._cop_in.Eval(ctx).tolist()
        if math.isfinite(cx) and math.isfinite(cy):
            cx, cy = closest_point(self._support(t, x)[1], cx, cy)
        else:
            cx, cy = x[6], x[7]
        # Per-axis CMP rates (eq. 7), clipped to hdot_max, then to what keeps the
        # momentum within h_max over the step.
        hx, hy = self._hdot_in.Eval(ctx).tolist()
        hm, hmax = r.hdot_max, r.h_max
        if math.isfinite(hx) and math.isfinite(hy):
            rx, ry = cmp_rates_xy(hx, hy)
            rx, ry = min(max(rx, -hm), hm), min(max(ry, -hm), hm)
        else:
            rx = ry = 0.0
        ax, ay = cmp_rates_xy(x[4], x[5])
        nx = min(max(ax + rx * dt, -hmax), hmax)
        ny = min(max(ay + ry * dt, -hmax), hmax)
        rx, ry = (nx - ax) / dt, (ny - ay) / dt
        fz, lam, ch, sh = self._pendulum(t + 0.5 * dt)
        mx, my = cx + rx / fz, cy + ry / fz
        fx, fy, _ = self._force_in.Eval(ctx).tolist()
        fx, fy = (fx if math.isfinite(fx) else 0.0), (fy if math.isfinite(fy) else 0.0)
        k = self.mass * lam * lam
        ex, ey = mx - fx / k, my - fy / k            # effective pivot: the CMP shifted by F
        px, py, vx, vy = x[0] - ex, x[1] - ey, x[2], x[3]
        x[:12] = [ex + px * ch + vx * sh / lam, ey + py * ch + vy * sh / lam,
                  px * lam * sh + vx * ch, py * lam * sh + vy * ch,
                  *hdot_xy(nx, ny), cx, cy, mx, my, *hdot_xy(rx, ry)]
        qx, qy = closest_point(self._support(t + dt, x)[1], x[0], x[1])
        if math.hypot(x[0] - qx, x[1] - qy) > self.s.sim.fall_com_margin:
            x[12], x[13] = 1.0, t + dt
        out = dstate.get_mutable_value(self._x)
        if landed:
            out[:] = x
        else:
            out[:NFIX] = x[:NFIX]
