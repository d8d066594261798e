"""CoM height plan and the time-varying DCM frequency omega(t).

With a CoM height z(t) over a ground at z_g, the time-varying DCM (eq. 2)
xi = x + xdot / omega(t) keeps the form of eq. (4) when omega solves the
Riccati equation (Hopkins et al. 2015)

    omega_dot = omega^2 - (g + z_ddot) / (z - z_g),

integrated backward in time from the steady value omega(T) = sqrt(g / (z(T) - z_g))
(backward, because the equation is stable in reverse time). Then
omega^2 - omega_dot = (g + z_ddot)/(z - z_g) is exactly the LIPM stiffness.

Over uneven terrain z_g(t) is the height of the CoP reference (the support's height,
linear across each double support, :meth:`FootstepPlan.support_height`), and the CoM
height follows the footholds: it is ``com_height`` above the support level, where the
level after footstep j is that footstep's height (the last one: the mean of the final
stance), and each change of level is a quintic transition. A step up is climbed while
standing on the upper foot (from its touchdown to the next touchdown: the lower leg
never has to reach higher than at the start); a step down is descended on the upper
foot before the lower one lands (from the double support before its lift-off to its
touchdown: the swing leg reaches the lower surface at the nominal height).
"""
from __future__ import annotations

import math

import numpy as np

from drake_dcm.model.gait import FootstepPlan
from drake_dcm.config.scenario import Scenario

G = 9.81


def smoothstep5(s):
    """Quintic 0 -> 1 with zero first and second derivatives at both ends, and its derivatives."""
    if isinstance(s, float):
        # the controller asks for single times a few thousand times a second: plain
        # float arithmetic (the same operations, so bit-identical to the array path)
        s = min(max(s, 0.0), 1.0)
    else:
        s = np.clip(s, 0.0, 1.0)
    return (10 * s**3 - 15 * s**4 + 6 * s**5,
            30 * s**2 - 60 * s**3 + 30 * s**4,
            60 * s - 180 * s**2 + 120 * s**3)


class HeightPlan:
    """z(t) = z0 + change * smoothstep((t - t0)/(t1 - t0)) and omega(t) from the Riccati equation."""

    def __init__(self, z0: float, change: float = 0.0, t0: float = 0.0, t1: float = 1.0,
                 ground: float = 0.0, t_end: float | None = None, g: float = G, dt: float = 1e-3,
                 steps=(), ground_knots=None):
        """``steps``: further transitions (t_start, t_end, dz) added to z (the terrain's
        levels); ``ground_knots``: (times, heights) of a support height z_g(t) that
        varies (linear between the knots, held outside); default: ``ground``."""
        self.z0, self.change, self.t0, self.t1 = z0, change, t0, max(t1, t0 + 1e-3)
        self.ground, self.g = ground, g
        self.steps = tuple((float(a), max(float(b), float(a) + 1e-3), float(dz))
                           for a, b, dz in steps if dz != 0.0)
        self._knots = None if ground_knots is None else \
            tuple(np.asarray(k, dtype=float) for k in ground_knots)
        self.constant = change == 0.0 and not self.steps and self._knots is None
        if not self.constant:
            # Backward RK4 of the Riccati equation on a fine grid past the change.
            last = max([self.t1 if change else 0.0] + [b for _, b, _ in self.steps]
                       + ([float(self._knots[0][-1])] if self._knots is not None else []))
            t_end = max(t_end or 0.0, last) + 3.0
            self._t = np.arange(0.0, t_end + dt, dt)
            # omega_dot = omega^2 - k(t): k at the grid and at the midpoints, evaluated
            # once (vectorised); the steps themselves are plain float arithmetic.
            kg = self.stiffness(self._t).tolist()
            km = self.stiffness(self._t - 0.5 * dt).tolist()
            n = len(self._t)
            w = [0.0] * n
            wi = math.sqrt(g / (float(self.z(self._t[-1])) - float(self.ground_at(self._t[-1]))))
            w[-1] = wi
            h = -dt
            for i in range(n - 1, 0, -1):
                a, b, c = kg[i], km[i], kg[i - 1]          # at t, t + h/2, t + h
                k1 = wi * wi - a
                w2 = wi + 0.5 * h * k1
                k2 = w2 * w2 - b
                w3 = wi + 0.5 * h * k2
                k3 = w3 * w3 - b
                w4 = wi + h * k3
                k4 = w4 * w4 - c
                wi = wi + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
                w[i - 1] = wi
            self._w = np.array(w)

    @classmethod
    def from_scenario(cls, s: Scenario, plan: FootstepPlan) -> "HeightPlan":
        h = s.height
        if plan.uneven:
            levels, steps = terrain_levels(plan, s.gait.final_dsp)
            first, last = h.change_steps
            change = dict(change=h.change, t0=plan.liftoff[first - 1],
                          t1=plan.touchdown[last - 1]) if h.change else {}
            return cls(h.com_height + levels[0], ground=h.ground,
                       t_end=plan.duration + s.sim.settle_time, steps=steps,
                       ground_knots=plan.support_height_knots(), **change)
        if h.change == 0.0:
            return cls(h.com_height + h.ground, 0.0, ground=h.ground)
        first, last = h.change_steps
        return cls(h.com_height + h.ground, h.change, t0=plan.liftoff[first - 1],
                   t1=plan.touchdown[last - 1], ground=h.ground,
                   t_end=plan.duration + s.sim.settle_time)

    def ground_at(self, t):
        """z_g(t): the support height the CoM height is measured from."""
        if self._knots is None:
            return self.ground + 0.0 * np.asarray(t, dtype=float)
        return np.interp(t, *self._knots)

    def _riccati(self, t, w):
        return w * w - (self.g + self.zdd(t)) / (self.z(t) - self.ground_at(t))

    def _terrain(self, t, order: int):
        """The sum of the terrain transitions' ``order``-th derivatives at t."""
        if isinstance(t, (float, int)):
            out = 0.0
            for a, b, dz in self.steps:
                out += dz * smoothstep5((float(t) - a) / (b - a))[order] / (b - a) ** order
            return out
        tt = np.asarray(t, dtype=float)
        out = np.zeros(tt.shape)
        for a, b, dz in self.steps:
            out += dz * smoothstep5((tt - a) / (b - a))[order] / (b - a) ** order
        return out

    def _s(self, t):
        if isinstance(t, (float, int)):
            return (float(t) - self.t0) / (self.t1 - self.t0)
        return (np.asarray(t, dtype=float) - self.t0) / (self.t1 - self.t0)

    def z(self, t):
        if self.constant:
            return self.z0 + 0.0 * np.asarray(t, dtype=float)
        if self.steps:
            return self.z0 + self.change * smoothstep5(self._s(t))[0] + self._terrain(t, 0)
        return self.z0 + self.change * smoothstep5(self._s(t))[0]

    def zd(self, t):
        if self.constant:
            return 0.0 * np.asarray(t, dtype=float)
        if self.steps:
            return self.change * smoothstep5(self._s(t))[1] / (self.t1 - self.t0) \
                + self._terrain(t, 1)
        return self.change * smoothstep5(self._s(t))[1] / (self.t1 - self.t0)

    def zdd(self, t):
        if self.constant:
            return 0.0 * np.asarray(t, dtype=float)
        if self.steps:
            return self.change * smoothstep5(self._s(t))[2] / (self.t1 - self.t0) ** 2 \
                + self._terrain(t, 2)
        return self.change * smoothstep5(self._s(t))[2] / (self.t1 - self.t0) ** 2

    def omega(self, t):
        """omega(t); exactly sqrt(g/dz) for a constant height."""
        if self.constant:
            return math.sqrt(self.g / (self.z0 - self.ground)) + 0.0 * np.asarray(t, dtype=float)
        return np.interp(t, self._t, self._w)

    def omega_dot(self, t):
        if self.constant:
            return 0.0 * np.asarray(t, dtype=float)
        return self._riccati(t, self.omega(t))

    def stiffness(self, t):
        """(g + z_ddot)/(z - z_g) = omega^2 - omega_dot: the LIPM's lambda^2."""
        if self._knots is None:
            return (self.g + self.zdd(t)) / (self.z(t) - self.ground)
        return (self.g + self.zdd(t)) / (self.z(t) - self.ground_at(t))


def terrain_levels(plan: FootstepPlan, final_dsp: float):
    """(levels, transitions) of the CoM's support level over a plan's footholds (see the
    module docstring): levels[0] the initial feet's mean height, levels[1 + j] the level
    after footstep j; transitions [(t_start, t_end, dz)], one per change of level."""
    n = plan.n_steps
    hts = plan.heights
    latest = {"left": 0, "right": 1}
    levels = [0.5 * (hts[0] + hts[1])]
    for j in range(n):
        side = plan.sides[2 + j]
        latest[side] = 2 + j
        if j == n - 1:
            levels.append(0.5 * (hts[latest["left"]] + hts[latest["right"]]))
        else:
            levels.append(float(hts[2 + j]))
    steps = []
    for j in range(n):
        dz = levels[j + 1] - levels[j]
        if dz > 0.0:
            start = plan.touchdown[j]
            end = plan.touchdown[j + 1] if j + 1 < n else \
                start + min(final_dsp, plan.middle_dsp + plan.ssp)
        elif dz < 0.0:
            start = max(0.0, plan.liftoff[j] - plan.middle_dsp)
            end = plan.touchdown[j]
        else:
            continue
        steps.append((start, end, dz))
    return levels, steps
