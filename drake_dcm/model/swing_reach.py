"""The swing foot's reach: where a swing under way can still land (the swing-reach rule).

Per horizontal axis the swing foot follows the quintic from its state now, position x0,
velocity v0 and acceleration a0, to the footstep p, where it arrives at rest (zero
velocity and acceleration) at the touchdown, T later. With s = tau / T in [0, 1]:

    x(s) = x0 + v0 T s + a0 T^2 s^2 / 2 + c3 s^3 + c4 s^4 + c5 s^5,
    c3 = 10 D - 4 E + F / 2,  c4 = -15 D + 7 E - F,  c5 = 6 D - 3 E + F / 2,
    D = p - x0 - v0 T - a0 T^2 / 2,  E = -(v0 T + a0 T^2),  F = -a0 T^2.

The path is re-planned from the foot's state whenever the footstep moves. While it does
not, the re-planned path is the same one (the rest of a quintic is the quintic of its
own end conditions), so a swing that starts at rest follows the plan's
p0 + (p1 - p0) q(s), q the quintic smoothstep.

The reach is the set of footsteps p whose re-planned path keeps ``|x'| <= v_max`` and
``|x''| <= a_max`` for the rest of the swing (:class:`SwingLimits`, per axis). Both are
affine in p at every phase s, so each sample of the path bounds p to an interval, and
the reach is their intersection: an interval per axis (:func:`reach_interval`). From
rest it is ``x0 +- min(a_max T^2 / 5.774, v_max T / 1.875)``, the peak acceleration and
speed of the quintic smoothstep. It shrinks to the landing point as T goes to 0.
A footstep held beyond the reach is followed a little farther than that by the paths
re-planned at each tick from the moving state (a quintic from a moving state reaches
beyond the rest reach of the same time left): 4.5 % farther over 0.1 s re-planned at
500 Hz, 3 % over 0.05 s at 100 Hz, never beyond a_max T^2 / 4, the farthest any path
within the acceleration bound goes from rest to rest.

Everything that moves a swing foot to a footstep uses this one rule: the MPC bounds the
footstep of the swing under way by it (:mod:`drake_dcm.mpc.tick`), the humanoid's swing
trajectory follows the path (:mod:`drake_dcm.systems.swing_foot_trajectory`), the reduced
model lands its foot within it (:mod:`drake_dcm.systems.lipm_plant`), and the
capturability yardstick limits its first step by it (:mod:`drake_dcm.model.capturability`).
"""
from __future__ import annotations

import dataclasses as dc
import math

import numpy as np

# Phases s at which the path's speed and acceleration are bounded (s = 0 is the state
# now, which the footstep cannot change). 64 samples: the quintic's acceleration is a
# cubic and its speed a quartic in s, so between samples a bound is exceeded by a small
# fraction of it at most.
_S = np.linspace(0.0, 1.0, 65)[1:]
# d^2x/ds^2 and dx/ds per unit of D, E, F (the module docstring's coefficients)
_ACC = np.stack([60 * _S - 180 * _S**2 + 120 * _S**3,
                 -24 * _S + 84 * _S**2 - 60 * _S**3,
                 3 * _S - 12 * _S**2 + 10 * _S**3])
_VEL = np.stack([30 * _S**2 - 60 * _S**3 + 30 * _S**4,
                 -12 * _S**2 + 28 * _S**3 - 15 * _S**4,
                 1.5 * _S**2 - 4 * _S**3 + 2.5 * _S**4])
#: peak |q''| and |q'| of the quintic smoothstep q: a swing from rest over T reaches
#: a_max T^2 / ACC_PEAK and v_max T / VEL_PEAK
ACC_PEAK = 10.0 / math.sqrt(3.0)
VEL_PEAK = 1.875
# a coefficient this small leaves p free at that phase (s = 0.5, 1 for the acceleration)
_TINY = 1e-9


@dc.dataclass(frozen=True)
class SwingLimits:
    """The swing foot's horizontal speed and acceleration bounds, per axis [m/s, m/s^2]
    (``mpc.step_limits.swing_max_speed`` / ``swing_max_acceleration``); 0: unbounded."""
    max_speed: float = 0.0
    max_acceleration: float = 0.0

    @property
    def active(self) -> bool:
        return self.max_speed > 0.0 or self.max_acceleration > 0.0

    @classmethod
    def from_scenario(cls, s) -> "SwingLimits":
        sl = s.mpc.step_limits
        return cls(float(sl.swing_max_speed), float(sl.swing_max_acceleration))


@dc.dataclass(frozen=True)
class SwingState:
    """The swing foot's horizontal state at time ``t``: position, velocity and
    acceleration per axis (each (2,)), of the swing of footstep ``step``."""
    step: int
    t: float
    x: np.ndarray
    v: np.ndarray
    a: np.ndarray

    def __post_init__(self):
        for z in (self.x, self.v, self.a):      # (held in the MPC's immutable state)
            z.flags.writeable = False

    @classmethod
    def at_rest(cls, step: int, t: float, x) -> "SwingState":
        x = np.array(x[:2], dtype=float)
        return cls(int(step), float(t), x, np.zeros(2), np.zeros(2))

    def advance(self, p, t_touchdown: float, t: float) -> "SwingState":
        """The state at ``t`` (>= self.t) along the path to ``p`` landing at ``t_touchdown``."""
        x, v, a = evaluate(self.x, self.v, self.a, p, t_touchdown - self.t, t - self.t)
        return SwingState(self.step, float(t), x, v, a)


def _coefficients(x0, v0, a0, p, T):
    """(D, E, F) of the module docstring (arrays per axis)."""
    D = p - x0 - v0 * T - 0.5 * a0 * T * T
    E = -(v0 * T + a0 * T * T)
    F = -a0 * T * T
    return D, E, F


def evaluate(x0, v0, a0, p, T: float, tau: float):
    """Position, velocity and acceleration (each (2,)) at time ``tau`` along the path from
    (x0, v0, a0) to p landing ``T`` later; at rest at p from ``tau >= T`` on."""
    x0, v0, a0, p = (np.asarray(z, dtype=float) for z in (x0, v0, a0, p))
    if not T > tau:
        return p.copy(), np.zeros_like(p), np.zeros_like(p)
    D, E, F = _coefficients(x0, v0, a0, p, T)
    c3, c4, c5 = 10 * D - 4 * E + 0.5 * F, -15 * D + 7 * E - F, 6 * D - 3 * E + 0.5 * F
    s = tau / T
    x = x0 + v0 * tau + 0.5 * a0 * tau * tau + c3 * s**3 + c4 * s**4 + c5 * s**5
    v = v0 + a0 * tau + (3 * c3 * s**2 + 4 * c4 * s**3 + 5 * c5 * s**4) / T
    a = a0 + (6 * c3 * s + 12 * c4 * s**2 + 20 * c5 * s**3) / (T * T)
    return x, v, a


def _bounds(alpha, beta, limit):
    """The interval of d with |alpha_i d + beta_i| <= limit for every i (alpha (n,),
    beta (n, 2)); (lo, hi) per axis, lo > hi when empty."""
    use = np.abs(alpha) > _TINY
    al = alpha[use][:, None]
    b = beta[use]
    e1, e2 = (-limit - b) / al, (limit - b) / al
    return np.minimum(e1, e2).max(axis=0), np.maximum(e1, e2).min(axis=0)


def reach_interval(x0, v0, a0, T: float, limits: SwingLimits):
    """(lo, hi), each (2,): the footsteps within the swing foot's reach from the state
    (x0, v0, a0) with ``T`` left to the touchdown (the module docstring). Unbounded
    limits give +-inf; T <= 0 the point x0. When the state cannot come to rest within the
    limits at all (an interval empty by the sampling), the footstep the path would land
    on now without a new command is not known here, so the interval's middle (where the
    violated bounds meet) is returned as a point."""
    x0, v0, a0 = (np.asarray(z, dtype=float) for z in (x0, v0, a0))
    if not limits.active:
        return np.full(2, -np.inf), np.full(2, np.inf)
    if not T > 0.0:
        return x0.copy(), x0.copy()
    # p enters only through D = (p - x0) - v0 T - a0 T^2 / 2: the bounds are on d = p - x0
    D0, E, F = _coefficients(x0, v0, a0, x0, T)
    lo, hi = np.full(2, -np.inf), np.full(2, np.inf)
    if limits.max_acceleration > 0.0:
        # T^2 x'' = a0 T^2 + D A_D + E A_E + F A_F
        base = a0 * T * T + D0 * _ACC[0][:, None] + E * _ACC[1][:, None] + F * _ACC[2][:, None]
        l1, h1 = _bounds(_ACC[0], base, limits.max_acceleration * T * T)
        lo, hi = np.maximum(lo, l1), np.minimum(hi, h1)
    if limits.max_speed > 0.0:
        # T x' = v0 T + a0 T^2 s + D V_D + E V_E + F V_F
        base = (v0 * T + a0 * T * T * _S[:, None] + D0 * _VEL[0][:, None]
                + E * _VEL[1][:, None] + F * _VEL[2][:, None])
        l2, h2 = _bounds(_VEL[0], base, limits.max_speed * T)
        lo, hi = np.maximum(lo, l2), np.minimum(hi, h2)
    empty = lo > hi
    if empty.any():
        mid = 0.5 * (lo + hi)
        lo, hi = np.where(empty, mid, lo), np.where(empty, mid, hi)
    return x0 + lo, x0 + hi


def rest_reach(T: float, limits: SwingLimits) -> float:
    """How far a swing of duration ``T`` that starts at rest can move its foot, per axis."""
    out = math.inf
    if limits.max_acceleration > 0.0:
        out = min(out, limits.max_acceleration * T * T / ACC_PEAK)
    if limits.max_speed > 0.0:
        out = min(out, limits.max_speed * T / VEL_PEAK)
    return out


def clip_to_reach(p, lo, hi) -> np.ndarray:
    """p (2,) clipped into [lo, hi] per axis."""
    return np.minimum(np.maximum(np.asarray(p, dtype=float)[:2], lo), hi)


def previous_same_side(plan) -> np.ndarray:
    """Per footstep of ``plan``: the foothold its foot stands on before it swings."""
    last = {"left": 0, "right": 1}
    out = np.zeros(plan.n_steps, dtype=int)
    for j in range(plan.n_steps):
        side = plan.sides[2 + j]
        out[j] = last[side]
        last[side] = 2 + j
    return out
