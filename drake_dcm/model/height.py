"""CoM height plan and the time-varying DCM frequency omega(t).

With a CoM height z(t) over a ground at z_g, the time-varying DCM (eq. 2)
xi = x + xdot / omega(t) keeps the form of eq. (4) when omega solves the
Riccati equation (Hopkins et al. 2015)

    omega_dot = omega^2 - (g + z_ddot) / (z - z_g),

integrated backward in time from the steady value omega(T) = sqrt(g / (z(T) - z_g))
(backward, because the equation is stable in reverse time). Then
omega^2 - omega_dot = (g + z_ddot)/(z - z_g) is exactly the LIPM stiffness.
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
                 ground: float = 0.0, t_end: float | None = None, g: float = G, dt: float = 1e-3):
        self.z0, self.change, self.t0, self.t1 = z0, change, t0, max(t1, t0 + 1e-3)
        self.ground, self.g = ground, g
        self.constant = change == 0.0
        if not self.constant:
            # Backward RK4 of the Riccati equation on a fine grid past the change.
            t_end = max(t_end or 0.0, self.t1) + 3.0
            self._t = np.arange(0.0, t_end + dt, dt)
            # omega_dot = omega^2 - k(t): k at the grid and at the midpoints, evaluated
            # once (vectorised); the steps themselves are plain float arithmetic.
            kg = self.stiffness(self._t).tolist()
            km = self.stiffness(self._t - 0.5 * dt).tolist()
            n = len(self._t)
            w = [0.0] * n
            wi = math.sqrt(g / (float(self.z(self._t[-1])) - ground))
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
        if h.change == 0.0:
            return cls(h.com_height + h.ground, 0.0, ground=h.ground)
        first, last = h.change_steps
        return cls(h.com_height + h.ground, h.change, t0=plan.liftoff[first - 1],
                   t1=plan.touchdown[last - 1], ground=h.ground,
                   t_end=plan.duration + s.sim.settle_time)

    def _riccati(self, t, w):
        return w * w - (self.g + self.zdd(t)) / (self.z(t) - self.ground)

    def _s(self, t):
        if isinstance(t, (float, int)):
            return (float(t) - self.t0) / (self.t1 - self.t0)
        return (np.asarray(t, dtype=float) - self.t0) / (self.t1 - self.t0)

    def z(self, t):
        if self.constant:
            return self.z0 + 0.0 * np.asarray(t, dtype=float)
        return self.z0 + self.change * smoothstep5(self._s(t))[0]

    def zd(self, t):
        if self.constant:
            return 0.0 * np.asarray(t, dtype=float)
        return self.change * smoothstep5(self._s(t))[1] / (self.t1 - self.t0)

    def zdd(self, t):
        if self.constant:
            return 0.0 * np.asarray(t, dtype=float)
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
        return (self.g + self.zdd(t)) / (self.z(t) - self.ground)
