"""Tests of drake_dcm.model.capturability against hand computations, Koolen's closed
form and a brute-force LIPM simulation."""
import dataclasses
import math

import numpy as np
import pytest

from drake_dcm.model import capturability as cap

ROBOT = dict(mass=90.0, dz=0.85, foot_half_x=0.11, foot_half_y=0.065,
             max_step_forward=0.45, max_step_backward=0.25, min_width=0.16,
             max_width=0.40, ssp=0.6, dsp=0.2, t_into_ssp=0.1, push_duration=0.1,
             hdot_max=90.0, h_max=12.0)


@pytest.fixture
def prm():
    return cap.CapturabilityParams(**ROBOT)


def _w(prm):
    return math.sqrt(prm.g / prm.dz)


@pytest.mark.parametrize('direction, half_field', [('fwd', 'foot_half_x'), ('back', 'foot_half_x'),
                                                   ('left', 'foot_half_y'), ('right', 'foot_half_y')])
def test_zero_step_region_is_the_foot(prm, direction, half_field):
    half, eps = getattr(prm, half_field), 1e-6
    assert cap.max_push(prm, direction, 0, False, xi0=half - eps) > 0
    assert cap.max_push(prm, direction, 0, False, xi0=half + eps) == 0


def test_zero_step_closed_form(prm):
    w = math.sqrt(9.81 / 0.85)
    xi0 = 0.03
    expected = 90.0 * w ** 2 * (0.11 - xi0) / (1.0 - math.exp(-w * 0.1))
    assert cap.max_push(prm, 'fwd', 0, False, xi0=xi0) == pytest.approx(expected, rel=1e-12)
    # hip: bang-bang for 12/90 s at 90 N m
    hip = 90.0 / (90.0 * 9.81) * (1.0 - math.exp(-w * 12.0 / 90.0))
    expected_cmp = 90.0 * w ** 2 * (0.11 + hip - xi0) / (1.0 - math.exp(-w * 0.1))
    assert cap.max_push(prm, 'fwd', 0, True, xi0=xi0) == pytest.approx(expected_cmp, rel=1e-12)
    unbounded = dataclasses.replace(prm, h_max=math.inf)
    assert cap.hip_offset(unbounded) == pytest.approx(90.0 / (90.0 * 9.81), rel=1e-12)


def test_capture_integral_against_quadrature():
    w = 3.0
    b, v = [0.0, 0.3, 0.3, 1.1, 2.0], [0.1, -0.2, 0.5, 0.05, 0.3]
    dt = 1e-5  # midpoint rule; the breakpoints lie on the grid
    t = (np.arange(2_000_000) + 0.5) * dt
    c = np.array(v)[np.searchsorted(b, t, side='right') - 1]
    quad = float(np.sum(w * np.exp(-w * t) * c) * dt)
    assert cap.capture_integral(w, b, v) == pytest.approx(quad, abs=1e-6)
    with pytest.raises(ValueError):
        cap.capture_integral(w, [0.1, 0.5], [1.0, 2.0])


def test_infinite_step_point_foot_matches_koolen(prm):
    T, L = 0.5, 0.45
    p = dataclasses.replace(prm, foot_half_x=0.0, foot_half_y=0.0, dsp=0.0, t_into_ssp=0.0,
                            ssp=T, max_step_forward=L)
    w = _w(p)
    d_inf = cap.koolen_infinite_step_distance(w, T, L)
    gain = p.mass * w ** 2 / (1.0 - math.exp(-w * p.push_duration))
    assert cap.max_push(p, 'fwd', math.inf, False) == pytest.approx(gain * d_inf, rel=1e-9)
    # capturable-xi0 boundary at F = 0 is d_inf
    assert cap.max_push(p, 'fwd', math.inf, False, xi0=d_inf * (1 - 1e-6)) > 0
    assert cap.max_push(p, 'fwd', math.inf, False, xi0=d_inf * (1 + 1e-6)) == 0
    # N-step: Koolen's recursion d_N = (d_{N-1} + L) e^{-w T}, d_0 = 0
    d = 0.0
    for n in range(1, 6):
        d = (d + L) * math.exp(-w * T)
        assert cap.max_push(p, 'fwd', n, False) == pytest.approx(gain * d, rel=1e-9)


def _far_cop(prm, half, feet, t):
    """Far support edge at time t, stance foot at 0, touchdowns at feet."""
    t1, period = prm.ssp - prm.t_into_ssp, prm.ssp + prm.dsp
    if not feet or t < t1:
        return half
    j = min(int((t - t1) // period), len(feet) - 1)
    prev = feet[j - 1] if j > 0 else 0.0
    if j == len(feet) - 1 or (t - t1) - j * period < prm.dsp:
        return max(prev, feet[j]) + half
    return feet[j] + half


def _bounded(prm, half, feet, use_hip, force, dt=1e-4, horizon=4.0):
    """Simulate x'' = w^2 (x - cmp) + F/m from rest at the stance foot with the
    extreme policy; True if the DCM ends at or behind the final far CMP."""
    w2 = prm.g / prm.dz
    n = int(round(horizon / dt))
    cmp, H = [], 0.0
    for i in range(n):
        hdot = prm.hdot_max if (use_hip and H < prm.h_max) else 0.0
        H = min(H + hdot * dt, prm.h_max)
        cmp.append(_far_cop(prm, half, feet, (i + 0.5) * dt) + hdot / (prm.mass * prm.g))
    n_push, acc = int(round(prm.push_duration / dt)), force / prm.mass
    x = v = 0.0
    for i in range(n):
        a = w2 * (x - cmp[i]) + (acc if i < n_push else 0.0)
        v += a * dt
        x += v * dt
    return x + v / math.sqrt(w2) <= _far_cop(prm, half, feet, horizon)


def _brute_force_max_push(prm, half, feet, use_hip):
    """Capturable in <= len(feet) steps: best over stopping after k steps."""
    best = 0.0
    for k in range(len(feet) + 1):
        lo, hi = 0.0, 5000.0
        for _ in range(20):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if _bounded(prm, half, feet[:k], use_hip, mid) else (lo, mid)
        best = max(best, lo)
    return best


@pytest.mark.parametrize('use_hip', [False, True])
@pytest.mark.parametrize('n', [1, 2])
@pytest.mark.parametrize('direction', ['fwd', 'right', 'left'])
def test_brute_force_simulation(prm, direction, n, use_hip):
    if direction == 'fwd':
        half, feet = prm.foot_half_x, [prm.max_step_forward, 2 * prm.max_step_forward]
    elif direction == 'right':  # toward the stance side: the left swing foot cannot cross
        half, feet = prm.foot_half_y, [-prm.min_width, -prm.min_width + prm.max_width]
    else:  # toward the swing side: out with the left foot, the right foot follows inward
        half, feet = prm.foot_half_y, [prm.max_width, prm.max_width - prm.min_width]
    analytic = cap.max_push(prm, direction, n, use_hip, swing_side='left')
    brute = _brute_force_max_push(prm, half, feet[:n], use_hip)
    assert analytic > 0
    assert brute == pytest.approx(analytic, rel=0.01)


def test_profile_timeline_and_double_support_hull(prm):
    h, t1 = prm.foot_half_x, prm.ssp - prm.t_into_ssp   # first touchdown at 0.5 s
    b, v = cap.cmp_max_profile(prm, 'fwd', [0.3, 0.2, 0.5])
    assert b == pytest.approx([0.0, t1, t1 + 0.2, t1 + 0.8, t1 + 1.0, t1 + 1.6])
    # stance, DSP(0, .3), SSP(.3), DSP(.3, .2) -> the farther foot .3, SSP(.2), DSP(.2, .5) forever
    assert v == pytest.approx([h, 0.3 + h, 0.3 + h, 0.3 + h, 0.2 + h, 0.5 + h])
    b, v = cap.cmp_max_profile(prm, 'left', [])
    assert (b, v) == ([0.0], [prm.foot_half_y])


def test_planned_steps(prm):
    free = [0.45, 0.90, 1.35]
    assert cap.max_push(prm, 'fwd', 3, False, planned=free) == pytest.approx(
        cap.max_push(prm, 'fwd', 3, False), rel=1e-12)
    short = cap.max_push(prm, 'fwd', math.inf, False, planned=[0.2, 0.4, 0.6])
    assert 0 < short < cap.max_push(prm, 'fwd', 3, False)
    assert cap.max_push(prm, 'fwd', 1, False, planned=[0.2, 0.4]) == pytest.approx(
        cap.max_push(prm, 'fwd', 5, False, planned=[0.2]), rel=1e-12)


def test_sides_and_swapping(prm):
    for n in (1, 2, 3, math.inf):
        to_stance = cap.max_push(prm, 'right', n, False, swing_side='left')
        to_swing = cap.max_push(prm, 'left', n, False, swing_side='left')
        assert to_stance < to_swing
        assert cap.max_push(prm, 'left', n, False, swing_side='right') == pytest.approx(to_stance)
        assert cap.max_push(prm, 'right', n, False, swing_side='right') == pytest.approx(to_swing)
    assert cap.max_push(prm, 'right', 0, False) == pytest.approx(cap.max_push(prm, 'left', 0, False))


def test_table_cmp_and_monotone(prm):
    table = cap.limits_table(prm, n_preview=3)
    assert set(table) == set(cap.DIRECTIONS)
    for row in table.values():
        assert len(row) == 8
        for base in ('0-step', '1-step', '3-step', 'inf-step'):
            assert row[base + '+cmp'] > row[base] > 0
        seq = [row['0-step'], row['1-step'], row['3-step'], row['inf-step']]
        assert all(a <= b + 1e-9 for a, b in zip(seq, seq[1:]))
    for side in ('left', 'right'):
        for d in cap.DIRECTIONS:
            vals = [cap.max_push(prm, d, n, False, swing_side=side) for n in range(8)]
            vals.append(cap.max_push(prm, d, math.inf, False, swing_side=side))
            assert all(a <= b + 1e-9 for a, b in zip(vals, vals[1:])), (side, d, vals)
    shifted = cap.limits_table(prm, xi0_by_direction={'fwd': 0.05})
    assert shifted['fwd']['0-step'] < table['fwd']['0-step']
    assert shifted['back']['0-step'] == table['back']['0-step']


@pytest.mark.parametrize('field, value', [('mass', 0.0), ('dz', -1.0), ('min_width', 0.0),
                                          ('max_width', 0.1), ('ssp', 0.0), ('push_duration', 0.0),
                                          ('foot_half_x', -0.1), ('t_into_ssp', 0.7),
                                          ('hdot_max', -1.0), ('h_max', float('nan'))])
def test_bad_params_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        cap.CapturabilityParams(**{**ROBOT, field: value})


def test_bad_arguments(prm):
    with pytest.raises(ValueError, match='direction'):
        cap.max_push(prm, 'up', 1, False)
    with pytest.raises(ValueError, match='swing_side'):
        cap.max_push(prm, 'fwd', 1, False, swing_side='middle')
    with pytest.raises(ValueError, match='n_steps'):
        cap.max_push(prm, 'fwd', 1.5, False)


def test_exact_step_count_is_never_above_n_or_fewer():
    """A fixed plan takes every step: toward the stance side that costs capture."""
    import math as _m
    from drake_dcm.model.capturability import CapturabilityParams as _P, max_push as _mp
    p = _P(mass=90, dz=0.85, foot_half_x=0.11, foot_half_y=0.065, max_step_forward=0.45,
           max_step_backward=0.25, min_width=0.16, max_width=0.40, ssp=0.6, dsp=0.2,
           t_into_ssp=0.1, push_duration=0.1, hdot_max=90, h_max=12)
    planned = [-0.2, 0.0, -0.2]          # left, right, left foot along the push (rightward)
    loose = _mp(p, 'right', 3, False, planned=planned)
    exact = _mp(p, 'right', 3, False, planned=planned, exact=True)
    assert exact < loose
    # exactly 0 steps is the 0-step case
    assert _mp(p, 'right', 0, False, exact=True) == _mp(p, 'right', 0, False)
    assert _m.isfinite(exact) and exact > 0
