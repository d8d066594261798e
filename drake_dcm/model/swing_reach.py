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
within the acceleration bound goes from rest to rest. :func:`within_reach` tells, for
less than the interval costs, whether a footstep is surely inside it (then the clip to
it changes nothing).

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


def _rows(acc: bool, speed: bool):
    """The sample rows of :func:`reach_interval` (columns (n, 1)): the coefficient of d
    (alpha), of v0 T, a0 T^2, E and F, and which rows bound the acceleration and which the
    speed; the rows with a coefficient of d below _TINY leave d free and are left out."""
    one, zero = np.ones_like(_S), np.zeros_like(_S)
    blocks = ([(_ACC[0], zero, one, _ACC[1], _ACC[2], one, zero)] if acc else []) + \
        ([(_VEL[0], one, _S, _VEL[1], _VEL[2], zero, one)] if speed else [])
    cols = [np.concatenate(c) for c in zip(*blocks)]
    use = np.abs(cols[0]) > _TINY
    return tuple(c[use][:, None] for c in cols)


_ROWS = {(acc, speed): _rows(acc, speed) for acc in (False, True)
         for speed in (False, True) if acc or speed}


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
    if not T > tau:
        p = np.array(p, dtype=float)
        return p, np.zeros_like(p), np.zeros_like(p)
    # per axis in scalars (a few flops each: array calls would cost more than the math)
    T, tau = float(T), float(tau)
    s = tau / T
    s2, s3, s4, s5 = s**2, s**3, s**4, s**5
    TT = T * T
    x, v, a = [], [], []
    for x0i, v0i, a0i, pi in zip(x0, v0, a0, p):
        x0i, v0i, a0i, pi = float(x0i), float(v0i), float(a0i), float(pi)
        D = pi - x0i - v0i * T - 0.5 * a0i * T * T
        E = -(v0i * T + a0i * T * T)
        F = -a0i * T * T
        c3, c4, c5 = 10 * D - 4 * E + 0.5 * F, -15 * D + 7 * E - F, 6 * D - 3 * E + 0.5 * F
        x.append(x0i + v0i * tau + 0.5 * a0i * tau * tau + c3 * s3 + c4 * s4 + c5 * s5)
        v.append(v0i + a0i * tau + (3 * c3 * s2 + 4 * c4 * s3 + 5 * c5 * s4) / T)
        a.append(a0i + (6 * c3 * s + 12 * c4 * s2 + 20 * c5 * s3) / TT)
    return np.array(x), np.array(v), np.array(a)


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
    al, k_v, k_a, k_e, k_f, is_acc, is_vel = _ROWS[(limits.max_acceleration > 0.0,
                                                    limits.max_speed > 0.0)]
    # per sample row: |al d + b| <= L with T^2 x'' = a0 T^2 + D A_D + E A_E + F A_F
    # (acceleration rows) and T x' = v0 T + a0 T^2 s + D V_D + E V_E + F V_F (speed rows)
    b = v0 * T * k_v + a0 * T * T * k_a + D0 * al + E * k_e + F * k_f
    lim = is_acc * (limits.max_acceleration * T * T) + is_vel * (limits.max_speed * T)
    e1, e2 = (-lim - b) / al, (lim - b) / al
    lo, hi = np.minimum(e1, e2).max(axis=0), np.maximum(e1, e2).min(axis=0)
    empty = lo > hi
    if empty.any():
        mid = 0.5 * (lo + hi)
        lo, hi = np.where(empty, mid, lo), np.where(empty, mid, hi)
    return x0 + lo, x0 + hi


# phases (17) and their powers 1, s, ..., s^4 at which within_reach samples the speed
_SPEED_S = np.linspace(0.0, 1.0, 17)
_SPEED_POWERS = np.vander(_SPEED_S, 5, increasing=True)
# within_reach's margin to the limits, relative; and the least margin in p [m] it trusts
# against the round-off of reach_interval
_SLACK = 1e-6
_TRUSTED = 1e-12


def _cubic_peak(g0: float, g1: float, g2: float, g3: float) -> float:
    """max |g(s)| over s in [0, 1] of g = g0 + g1 s + g2 s^2 + g3 s^3: at an end or where
    g' = g1 + 2 g2 s + 3 g3 s^2 vanishes (the quadratic's roots in the stable form)."""
    cands = [0.0, 1.0]
    a, b, c = 3.0 * g3, 2.0 * g2, g1
    disc = b * b - 4.0 * a * c
    if disc >= 0.0:
        q = -0.5 * (b + math.copysign(math.sqrt(disc), b))
        if a != 0.0:
            cands.append(q / a)
        if q != 0.0:
            cands.append(c / q)
    return max(abs(g0 + s * (g1 + s * (g2 + s * g3))) for s in cands if 0.0 <= s <= 1.0)


def within_reach(x0, v0, a0, p, T: float, limits: SwingLimits) -> bool:
    """Whether p (2,) is surely within :func:`reach_interval` of (x0, v0, a0) with ``T``
    left (so that clipping it there leaves it as it is), a sufficient test that costs
    less than the interval. Per axis, with the module docstring's D, E, F, the path to
    p has over the whole swing

        T^2 x''(s) = g0 + g1 s + g2 s^2 + g3 s^3,   g0 = a0 T^2,
        g1 = 60 D - 24 E + 3 F,  g2 = -180 D + 84 E - 12 F,  g3 = 120 D - 60 E + 10 F,
        T x'(s)   = v0 T + g0 s + g1 s^2 / 2 + g2 s^3 / 3 + g3 s^4 / 4,

    |T^2 x''| at most its largest value B at the ends and the cubic's turning points,
    and |T x'| at most its largest value at phases h apart plus B h / 2
    (d(T x')/ds = T^2 x''). Both within the limits by a relative margin that round-off
    cannot close: True; else, or where that margin is too small for the round-off of
    the interval itself (T near 0), False."""
    if not T > 0.0:
        return False
    T = float(T)
    TT = T * T
    amax = limits.max_acceleration * TT
    vmax = limits.max_speed * T
    # the margin in p the slack leaves (|A_D| <= ACC_PEAK, |V_D| <= VEL_PEAK)
    margin = min(amax / ACC_PEAK if amax > 0.0 else math.inf,
                 vmax / VEL_PEAK if vmax > 0.0 else math.inf) * _SLACK
    amax, vmax = amax * (1.0 - _SLACK), vmax * (1.0 - _SLACK)
    rows = []
    for x0i, v0i, a0i, pi in zip(x0, v0, a0, p):
        x0i, v0i, a0i, pi = float(x0i), float(v0i), float(a0i), float(pi)
        if not margin >= _TRUSTED * (1.0 + abs(x0i) + abs(pi)):
            return False
        D = pi - x0i - v0i * T - 0.5 * a0i * TT
        E = -(v0i * T + a0i * TT)
        F = -a0i * TT
        g = (a0i * TT, 60 * D - 24 * E + 3 * F, -180 * D + 84 * E - 12 * F,
             120 * D - 60 * E + 10 * F)
        B = _cubic_peak(*g) + 1e-12 * (abs(g[0]) + abs(g[1]) + abs(g[2]) + abs(g[3]))
        if amax > 0.0 and not B <= amax:
            return False
        if vmax > 0.0:
            rows.append((v0i * T, g[0], 0.5 * g[1], g[2] / 3.0, 0.25 * g[3], B))
    if not rows:
        return True
    c = np.array(rows)
    h = _SPEED_S[1] - _SPEED_S[0]
    peak = (np.abs(_SPEED_POWERS @ c[:, :5].T).max(axis=0) + 0.5 * h * c[:, 5]
            + 1e-12 * np.abs(c[:, :5]).sum(axis=1))
    return bool(np.all(peak <= vmax))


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
