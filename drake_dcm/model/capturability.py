"""Analytic push-recovery limits of a linear-inverted-pendulum (LIPM) biped.

The physical yardstick for the controllers: the largest push a LIPM biped can
recover with a bounded CoP (ankle), bounded reach (stepping) and bounded
centroidal angular momentum (hip), after Pratt et al. 2006 (capture point) and
Koolen et al. 2012 (N-step capturability; reaction-mass model, bounded torque).

Model. One push direction at a time: the axes decouple because the feet, the
reach limits and the hip bounds are axis-aligned boxes. The push coordinate s
is the signed distance along the push direction, origin at the stance-foot
centre at push start (t = 0). With omega = sqrt(g / dz) the DCM obeys

    xi_dot = omega (xi - cmp) + F(t) / (m omega),
    cmp    = cop + hdot / (m g),   cop inside the current support interval,
    |hdot| <= hdot_max,  |H| <= h_max,  H(0) = 0.

Integrating, xi(t) e^{-omega t} = xi0 + int_0^t e^{-omega r} (F/(m omega) - omega cmp) dr,
so xi stays bounded iff the integral to infinity vanishes. A push F held for
dt_push is recoverable iff the farthest admissible CMP, cmp_max(t), can absorb it:

    xi0 + F (1 - e^{-omega dt_push}) / (m omega^2) <= I,
    I = int_0^inf omega e^{-omega t} cmp_max(t) dt,                          (1)
    F_max = max(0, m omega^2 (I - xi0) / (1 - e^{-omega dt_push})).         (2)

(The near CMP bound is assumed not to bind.) I = I_cop + I_hip: I_cop comes from
the piecewise-constant far edge of the support (closed form, capture_integral),
I_hip from the hip (hip_offset). H must return to zero later; doing so at time T
costs ~ omega h_max e^{-omega T} / (m g) of I, which is neglected.

Gait timeline: the push starts t_into_ssp into the current single support; the swing
foot touches down at t1, then double support (dsp, cmp_max = farther far edge of both
feet), then single support (ssp) on the newest foot, the next touchdown, and so on.
After the last allowed step the robot stays in double support on its last two feet
forever. With the plan's (fixed) timing t1 = ssp - t_into_ssp and every dsp and ssp are
the plan's; a :class:`Timeline` gives other durations, and :func:`max_push_timed`
chooses them within bounds (the first step's reach then follows t1, a later one's its
swing duration). "N-step capturable" means in N steps or fewer (Koolen), so I for N
steps is the max over k <= N steps taken. Steps are either free (each lands at the
most favourable reach limit relative to the foot it steps from) or fixed at planned
positions.

Uneven terrain: a free step may also be bounded by its footstep's region (it lands at
the most favourable point of its reach that is in the region; the positions increase
with the previous one, so step by step is optimal), and a foot on a surface smaller
than the foot supports only up to the surface's edge (its far CoP edge is capped).

Swing reach (the swing-reach rule of :mod:`drake_dcm.model.swing_reach`, the one the MPC
and both robots' swing feet obey): the first touchdown lies in ``first_step_reach``,
the interval along s the swing foot under way can still reach from its state at push
start with the swing time left, and each later footstep within ``swing_reach`` of its
foot's previous foothold (the reach of a whole swing from rest). A step lands at the
most favourable point of its reach limits within that interval (the interval's nearest
end where they do not meet: the foot cannot land elsewhere).
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields, replace
from typing import NamedTuple

import numpy as np

DIRECTIONS = ('fwd', 'back', 'left', 'right')
_SIDES = ('left', 'right')


@dataclass(kw_only=True)
class CapturabilityParams:
    """Robot and gait numbers for the analytic limits (SI units)."""
    mass: float               # total mass [kg]
    dz: float                 # CoM height above ground [m]
    g: float = 9.81
    foot_half_x: float        # foot half-length along x [m]
    foot_half_y: float        # foot half-width along y [m]
    max_step_forward: float   # reach ahead of the other foot [m]
    max_step_backward: float  # reach behind the other foot [m]
    min_width: float          # min lateral distance between feet [m] (> 0: no crossing)
    max_width: float          # max lateral distance between feet [m]
    ssp: float                # single-support duration [s]
    dsp: float                # double-support duration [s]
    t_into_ssp: float         # push start, measured from the start of the current ssp [s]
    push_duration: float      # push length [s]
    hdot_max: float           # centroidal angular-momentum rate bound [N m]
    h_max: float = math.inf   # centroidal angular-momentum bound [N m s]
    # the swing-reach rule: (lo, hi) along s of the first touchdown (None: unbounded), and
    # how far a later swing moves its foot [m]
    first_step_reach: tuple | None = None
    swing_reach: float = math.inf

    def __post_init__(self):
        for f in fields(self):
            if f.name == 'first_step_reach':
                r = self.first_step_reach
                if r is not None and not (len(r) == 2 and all(
                        isinstance(x, numbers.Real) and math.isfinite(x) for x in r)
                        and r[0] <= r[1]):
                    raise ValueError(f'first_step_reach must be (lo, hi) with lo <= hi, got {r!r}')
                continue
            v = getattr(self, f.name)
            if not isinstance(v, numbers.Real) or math.isnan(v):
                raise ValueError(f'{f.name} must be a number, got {v!r}')
            if f.name not in ('h_max', 'swing_reach') and not math.isfinite(v):
                raise ValueError(f'{f.name} must be finite, got {v!r}')
        for name in ('mass', 'dz', 'g', 'ssp', 'push_duration', 'min_width'):
            if not getattr(self, name) > 0:
                raise ValueError(f'{name} must be > 0, got {getattr(self, name)!r}')
        for name in ('foot_half_x', 'foot_half_y', 'max_step_forward',
                     'max_step_backward', 'dsp', 't_into_ssp', 'hdot_max', 'h_max',
                     'swing_reach'):
            if not getattr(self, name) >= 0:
                raise ValueError(f'{name} must be >= 0, got {getattr(self, name)!r}')
        if not self.max_width > self.min_width:
            raise ValueError(f'max_width ({self.max_width}) must be > min_width ({self.min_width})')
        if not self.t_into_ssp <= self.ssp:
            raise ValueError(f't_into_ssp ({self.t_into_ssp}) must be <= ssp ({self.ssp})')


def omega(p: CapturabilityParams) -> float:
    """LIPM natural frequency omega = sqrt(g / dz)."""
    return math.sqrt(p.g / p.dz)


def capture_integral(omega: float, breakpoints, values) -> float:
    """I = int_0^inf omega e^{-omega t} c(t) dt for piecewise-constant c.

    c = values[i] on [breakpoints[i], breakpoints[i+1]), values[-1] to infinity,
    breakpoints[0] = 0. Closed form: I = sum_i values[i] (e^{-omega b_i} - e^{-omega b_{i+1}}),
    b_{n} = inf.
    """
    b = np.asarray(breakpoints, dtype=float)
    v = np.asarray(values, dtype=float)
    if not omega > 0:
        raise ValueError(f'omega must be > 0, got {omega!r}')
    if b.ndim != 1 or b.shape != v.shape or b.size == 0:
        raise ValueError('breakpoints and values must be 1-D and of equal, non-zero length')
    if b[0] != 0.0 or np.any(np.diff(b) < 0):
        raise ValueError('breakpoints must start at 0 and be non-decreasing')
    ends = np.append(b[1:], np.inf)
    return float(np.sum(v * (np.exp(-omega * b) - np.exp(-omega * ends))))


def hip_offset(p: CapturabilityParams) -> float:
    """Hip part of (1): max of int_0^inf omega e^{-omega t} hdot/(m g) dt.

    The weight decreases in t, so the optimum is bang-bang: hdot = +hdot_max for
    t1 = h_max / hdot_max (until |H| = h_max), then 0, giving
    (hdot_max / (m g)) (1 - e^{-omega t1}); hdot_max / (m g) when h_max = inf.
    """
    if p.hdot_max == 0 or p.h_max == 0:
        return 0.0
    t1 = p.h_max / p.hdot_max
    return p.hdot_max / (p.mass * p.g) * (1.0 - math.exp(-omega(p) * t1))


def _half(p, direction):
    return p.foot_half_x if direction in ('fwd', 'back') else p.foot_half_y


def _best_offset(p, direction, stepping_side):
    """Most favourable landing offset along s, relative to the other foot."""
    if direction == 'fwd':
        return p.max_step_forward
    if direction == 'back':
        return p.max_step_backward
    # A left step lands at y_other + [min_w, max_w], a right one at y_other - [min_w, max_w]:
    # toward the stepping foot's side the best is +max_w, away from it only -min_w.
    return p.max_width if direction == stepping_side else -p.min_width


def _within_reach(p, k, positions, x) -> float:
    """Touchdown x of step k clipped to its swing reach (the module docstring):
    ``positions`` the touchdowns before it along s, the stance foot at 0."""
    if k == 0:
        if p.first_step_reach is None:
            return x
        lo, hi = p.first_step_reach
    else:
        same = positions[k - 2] if k >= 2 else 0.0     # the foot's previous foothold
        lo, hi = same - p.swing_reach, same + p.swing_reach
    return min(max(x, lo), hi)


@dataclass(frozen=True)
class Timeline:
    """The gait timeline after the push start (t = 0) [s]: the swing foot under way touches
    down at t1; after the touchdown of step k + 1 (k = 0, 1, ...) come a double support
    dsp[k] and a single support ssp[k] on the newest foot, then the next touchdown, at
    t1 + sum_{i <= k} (dsp[i] + ssp[i]). The last value of dsp and of ssp holds for every
    step beyond their lengths."""
    t1: float
    dsp: tuple
    ssp: tuple

    def __post_init__(self):
        if not (math.isfinite(self.t1) and self.t1 >= 0.0):
            raise ValueError(f't1 must be finite and >= 0, got {self.t1!r}')
        if not (self.dsp and self.ssp and all(math.isfinite(d) and d >= 0.0 for d in self.dsp)
                and all(math.isfinite(s) and s > 0.0 for s in self.ssp)):
            raise ValueError(f'dsp (>= 0) and ssp (> 0) must be non-empty and finite, '
                             f'got {self.dsp!r}, {self.ssp!r}')

    @classmethod
    def fixed(cls, p: CapturabilityParams) -> "Timeline":
        """The plan's timeline: t1 = ssp - t_into_ssp, then dsp and ssp for every step."""
        return cls(p.ssp - p.t_into_ssp, (p.dsp,), (p.ssp,))

    def phase(self, k: int) -> tuple:
        """(dsp, ssp) after the touchdown of step k + 1."""
        return self.dsp[min(k, len(self.dsp) - 1)], self.ssp[min(k, len(self.ssp) - 1)]

    def shortest_period(self) -> float:
        """The least dsp[k] + ssp[k] over all steps."""
        return min(sum(self.phase(k)) for k in range(max(len(self.dsp), len(self.ssp))))


def cmp_max_profile(p: CapturabilityParams, direction: str, positions, edges=None,
                    timeline: Timeline | None = None):
    """(breakpoints, values) of the far CoP edge cmp_max(t) - hip excluded - for
    the stance foot at s = 0 and touchdowns at s = positions[0], positions[1], ...
    on ``timeline`` (None: the plan's, :meth:`Timeline.fixed`). ``edges``: per foot (the
    stance foot, then each touchdown) the far edge of its surface along s (inf: none),
    which caps that foot's far CoP edge."""
    tl = Timeline.fixed(p) if timeline is None else timeline
    half = _half(p, direction)
    feet = [0.0] + [float(x) for x in positions]
    caps = [math.inf] * len(feet) if edges is None else \
        [float(e) for e in edges] + [math.inf] * max(0, len(feet) - len(edges))
    far = [min(f + half, c) for f, c in zip(feet, caps)]
    bps, vals = [0.0], [far[0]]
    t = tl.t1
    for j in range(1, len(feet)):
        bps.append(t)
        vals.append(max(far[j - 1], far[j]))            # double support (forever after the last)
        if j < len(feet) - 1:
            dsp, ssp = tl.phase(j - 1)
            bps.append(t + dsp)
            vals.append(far[j])                          # single support on the newest foot
            t += dsp + ssp
    return bps, vals


def _n_converged(p, w, tol=1e-12, timeline: Timeline | None = None):
    """Steps after which the remaining weight e^{-omega t} is below tol, on ``timeline``
    (None: the plan's)."""
    tl = Timeline.fixed(p) if timeline is None else timeline
    return 2 + math.ceil(max(0.0, (math.log(1.0 / tol) / w - tl.t1) / tl.shortest_period()))


def max_push(p: CapturabilityParams, direction: str, n_steps, cmp: bool, xi0: float = 0.0,
             swing_side: str = 'left', planned=None, exact: bool = False, regions=None,
             edges=None, timeline: Timeline | None = None) -> float:
    """Largest recoverable push F_max [N] from (2), >= 0.

    direction in DIRECTIONS; n_steps: 0, a positive int or math.inf (series cut
    when e^{-omega t} < 1e-12); cmp adds hip_offset to I; swing_side: the foot in
    the air at push start (it lands at t1); xi0: DCM along s at push start;
    planned: None for free steps, else the planned touchdown positions along s
    (n_steps is then capped at len(planned)). I = max over k <= n_steps steps
    (Koolen: the robot may stop stepping), or with ``exact`` the robot takes exactly
    n_steps steps, as a walking controller with a fixed step plan and timing must.
    Uneven terrain: ``regions`` (free steps) per step the (lo, hi) along s its landing
    is bounded to (None: only the reach); ``edges`` per foot (the stance foot, then each
    step) the far edge of its surface along s (see :func:`cmp_max_profile`).
    ``timeline``: the touchdown times (None: the plan's, :meth:`Timeline.fixed`).
    """
    _check_arguments(direction, swing_side, n_steps)
    w = omega(p)
    n = _step_count(p, w, n_steps, planned, timeline)
    positions = _positions(p, direction, n, swing_side, planned, regions)
    return _f_max(p, w, _best_integral(p, w, direction, positions, n, exact, edges, timeline),
                  cmp, xi0)


def _check_arguments(direction, swing_side, n_steps):
    if direction not in DIRECTIONS:
        raise ValueError(f'direction must be one of {DIRECTIONS}, got {direction!r}')
    if swing_side not in _SIDES:
        raise ValueError(f'swing_side must be one of {_SIDES}, got {swing_side!r}')
    if not (n_steps == math.inf or (n_steps >= 0 and float(n_steps).is_integer())):
        raise ValueError(f'n_steps must be a non-negative integer or math.inf, got {n_steps!r}')


def _step_count(p, w, n_steps, planned, timeline):
    """The steps :func:`max_push` considers: n_steps, capped at the planned ones; for
    n_steps = inf those after which the weight left is negligible."""
    if planned is not None:
        return len(planned) if n_steps == math.inf else min(int(n_steps), len(planned))
    return _n_converged(p, w, timeline=timeline) if n_steps == math.inf else int(n_steps)


def _positions(p, direction, n, swing_side, planned, regions):
    """The n touchdowns along s: the planned ones, or free steps each at the most
    favourable point of its reach limits, swing reach and region."""
    if planned is not None:
        return [float(x) for x in planned][:n]
    other = 'right' if swing_side == 'left' else 'left'
    sides = [swing_side if k % 2 == 0 else other for k in range(n)]
    if regions is None and p.first_step_reach is None and p.swing_reach == math.inf:
        return list(np.cumsum([_best_offset(p, direction, s) for s in sides]))
    positions, prev = [], 0.0
    for k, s in enumerate(sides):
        x = _within_reach(p, k, positions, prev + _best_offset(p, direction, s))
        if regions is not None and k < len(regions) and regions[k] is not None:
            lo, hi = regions[k]
            x = min(max(x, lo), hi)
        positions.append(x)
        prev = x
    return positions


def _best_integral(p, w, direction, positions, n, exact, edges, timeline,
                   integral=capture_integral):
    """I of (1) without the hip: the max over the step counts allowed (exactly n, or
    k <= n)."""
    counts = [n] if exact else range(n + 1)
    return max(integral(w, *cmp_max_profile(p, direction, positions[:k], edges, timeline))
               for k in counts)


def _profile_integral(w, breakpoints, values) -> float:
    """:func:`capture_integral` in scalars, for a profile of :func:`cmp_max_profile`
    (valid by construction): a few times faster on a few breakpoints, which the timing
    search evaluates ~10^5 times."""
    e = [math.exp(-w * b) for b in breakpoints] + [0.0]
    return sum(v * (e[i] - e[i + 1]) for i, v in enumerate(values))


def _f_max(p, w, integral, cmp, xi0):
    """F_max of (2) from I without the hip (cmp adds it)."""
    if cmp:
        integral += hip_offset(p)
    f_max = p.mass * w * w * (integral - xi0) / (1.0 - math.exp(-w * p.push_duration))
    return max(0.0, f_max)


@dataclass(frozen=True)
class TimingBounds:
    """The step timing the robot may choose [s]: every single support (the swing under way
    included, from its lift-off) lasts within [min_swing, max_swing], every double support
    between steps within [min_dsp, max_dsp]."""
    min_swing: float
    max_swing: float
    min_dsp: float
    max_dsp: float

    @classmethod
    def from_scenario(cls, s) -> "TimingBounds":
        """The bounds of ``mpc.timing``."""
        t = s.mpc.timing
        return cls(float(t.min_swing), float(t.max_swing), float(t.min_dsp), float(t.max_dsp))

    def __post_init__(self):
        if not 0.0 < self.min_swing <= self.max_swing < math.inf:
            raise ValueError(f'need 0 < min_swing <= max_swing < inf, got '
                             f'{self.min_swing!r}, {self.max_swing!r}')
        if not 0.0 <= self.min_dsp <= self.max_dsp < math.inf:
            raise ValueError(f'need 0 <= min_dsp <= max_dsp < inf, got '
                             f'{self.min_dsp!r}, {self.max_dsp!r}')


class TimedPush(NamedTuple):
    """:func:`max_push_timed`'s answer: F_max [N] and the timeline that achieves it."""
    f_max: float
    timeline: Timeline


def duration_grid(lo: float, hi: float, step: float) -> list:
    """lo, hi and the multiples of ``step`` strictly between them, increasing: bounds that
    are multiples of the step give nested grids when widened."""
    inner = [k * step for k in range(math.floor(lo / step), math.ceil(hi / step) + 1)
             if lo < k * step < hi]
    return [lo] + inner + ([hi] if hi > lo else [])


def max_push_timed(p: CapturabilityParams, direction: str, n_steps, cmp: bool,
                   bounds: TimingBounds, *, xi0: float = 0.0, swing_side: str = 'left',
                   planned=None, exact: bool = False, regions=None, edges=None,
                   first_reach_of_t1=None, swing_reach_of_ssp=None, t1_step: float = 0.005,
                   step: float = 0.02, min_t1: float = 1e-3) -> TimedPush:
    """F_max of (2) with the step timing chosen within ``bounds`` (Koolen 2012: the earliest
    touchdown the swing can make), the arguments otherwise those of :func:`max_push`:

        F_max = max over t1, dsp, ssp of F_max(I(Timeline(t1, (dsp,), (ssp,)))),

    t1 the first touchdown after the push start: the swing under way lasts t_into_ssp + t1
    in [min_swing, max_swing] and t1 >= min_t1 (it cannot land before the push), on the
    grid :func:`duration_grid` of that duration with ``t1_step``; dsp in [min_dsp, max_dsp]
    and ssp in [min_swing, max_swing] on the grids with ``step``, the same for every later
    step (they matter from the second touchdown on). The reach follows the timing: the
    first step lands within ``first_reach_of_t1(t1)`` ((lo, hi) along s, or None:
    unbounded), each later one within ``swing_reach_of_ssp(ssp)`` of its foot's previous
    foothold (None for either: p's ``first_step_reach`` / ``swing_reach``).

    One dsp and one ssp for all later steps restrict the per-step choice, so this F_max is
    a lower bound of the per-step optimum. It is exact for sagittal pushes where neither
    the reach nor the terrain binds: the far edges then rise with every touchdown, so
    every touchdown as early as possible is best, the shortest durations for every step.
    Elsewhere it is still the yardstick of a controller that adapts its timing: the later
    durations act on I only after the first touchdown, under weights e^{-omega t} that
    fall by e^{-omega (dsp + ssp)} from one step to the next, so what one duration per
    step could add over the best common one is a small part of I, while t1, which acts on
    all of I, is searched in full; and the plan's timeline is among the uniform ones, so
    within bounds that hold it the result is never below the fixed-timing limit (up to
    the grids). With fewer than two touchdowns dsp and ssp do not matter and the
    timeline holds the least ones.
    """
    _check_arguments(direction, swing_side, n_steps)
    w = omega(p)
    lo = max(bounds.min_swing, p.t_into_ssp + min_t1)
    t1s = [T - p.t_into_ssp for T in duration_grid(
        lo, max(bounds.max_swing, lo), t1_step)]
    # the shortest timeline needs the most steps before the weight left is negligible
    n = _step_count(p, w, n_steps, planned,
                    Timeline(t1s[0], (bounds.min_dsp,), (bounds.min_swing,)))
    later = n >= 2
    dsps = duration_grid(bounds.min_dsp, bounds.max_dsp, step) if later else [bounds.min_dsp]
    ssps = duration_grid(bounds.min_swing, bounds.max_swing, step) if later else \
        [bounds.min_swing]
    best, best_tl = -math.inf, None
    for t1 in t1s:
        first = p.first_step_reach if first_reach_of_t1 is None else first_reach_of_t1(t1)
        for ssp in ssps:
            reach = p.swing_reach if swing_reach_of_ssp is None else swing_reach_of_ssp(ssp)
            pk = replace(p, first_step_reach=first, swing_reach=reach)
            positions = _positions(pk, direction, n, swing_side, planned, regions)
            for dsp in dsps:
                tl = Timeline(t1, (dsp,), (ssp,))
                integral = _best_integral(pk, w, direction, positions, n, exact, edges, tl,
                                          _profile_integral)
                if integral > best:
                    best, best_tl = integral, tl
    return TimedPush(_f_max(p, w, best, cmp, xi0), best_tl)


def limits_table(p: CapturabilityParams, xi0_by_direction=None, swing_side: str = 'left',
                 n_preview: int = 3) -> dict:
    """{direction: {'0-step', '0-step+cmp', '1-step', '1-step+cmp', f'{n_preview}-step',
    f'{n_preview}-step+cmp', 'inf-step', 'inf-step+cmp'}: F_max [N]} for free steps."""
    xi0s = dict(xi0_by_direction or {})
    unknown = set(xi0s) - set(DIRECTIONS)
    if unknown:
        raise ValueError(f'xi0_by_direction has unknown directions {sorted(unknown)}')
    table = {}
    for d in DIRECTIONS:
        row = {}
        for label, n in (('0', 0), ('1', 1), (str(n_preview), n_preview), ('inf', math.inf)):
            for cmp in (False, True):
                row[f'{label}-step' + ('+cmp' if cmp else '')] = max_push(
                    p, d, n, cmp, xi0=xi0s.get(d, 0.0), swing_side=swing_side)
        table[d] = row
    return table


def koolen_infinite_step_distance(omega: float, step_time: float, max_step: float) -> float:
    """Infinite-step capture-region radius, point foot, instantaneous steps with
    minimum step time dt_s (cf. Koolen et al. 2012, point-foot LIPM; derived here).

    With a point foot at r the capture point diverges as xi(t) - r = (xi0 - r) e^{omega t}.
    If d_{N-1} is the (N-1)-step capturable distance, after dt_s the step can land at
    most l_max closer, so d_N e^{omega dt_s} - l_max = d_{N-1}, i.e.
    d_N = (d_{N-1} + l_max) q with q = e^{-omega dt_s}, d_0 = 0. Hence
    d_N = l_max sum_{i=1}^N q^i and d_inf = l_max q / (1 - q).
    """
    q = math.exp(-omega * step_time)
    return max_step * q / (1.0 - q)
