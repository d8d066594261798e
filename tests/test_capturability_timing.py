"""The capturability yardstick with the step timing chosen within bounds
(``capturability.max_push_timed`` and the sweep's ``capturability_limit`` of the timing
modes): pinned bounds give the fixed-timing limit, wider bounds never less, the forward
optimum steps early, and a one-step case against its closed form."""
import dataclasses as dc
import math

import pytest

from drake_dcm.config.load import load_scenario, validate
from drake_dcm.model import capturability as cap

ROBOT = dict(mass=90.0, dz=0.85, foot_half_x=0.11, foot_half_y=0.065,
             max_step_forward=0.45, max_step_backward=0.25, min_width=0.16,
             max_width=0.40, ssp=0.6, dsp=0.2, t_into_ssp=0.1, push_duration=0.1,
             hdot_max=90.0, h_max=12.0)
PINNED = cap.TimingBounds(0.6, 0.6, 0.2, 0.2)
# nested, every bound a multiple of the grid steps of FAST
NESTED = [PINNED, cap.TimingBounds(0.5, 0.7, 0.15, 0.25), cap.TimingBounds(0.35, 1.0, 0.05, 0.4)]
FAST = dict(t1_step=0.01, step=0.05)


def _first_reach(t1):
    """A first-step reach that grows with the time left, (-0.1, 0.35) at the plan's 0.5 s."""
    return -0.1 * t1 / 0.5, 0.35 * (t1 / 0.5) ** 2


def _swing_reach(ssp):
    return 0.5 * (ssp / 0.6) ** 2


@pytest.fixture
def reach_prm():
    return cap.CapturabilityParams(**ROBOT, first_step_reach=_first_reach(0.5),
                                   swing_reach=_swing_reach(0.6))


def _timed(p, direction, n, cmp, bounds, **kw):
    return cap.max_push_timed(p, direction, n, cmp, bounds, first_reach_of_t1=_first_reach,
                              swing_reach_of_ssp=_swing_reach, **kw)


@pytest.mark.parametrize('exact', [False, True])
@pytest.mark.parametrize('n', [0, 1, 2, 3, math.inf])
@pytest.mark.parametrize('direction', cap.DIRECTIONS)
def test_pinned_bounds_give_the_fixed_timing(reach_prm, direction, n, exact):
    for cmp in (False, True):
        fixed = cap.max_push(reach_prm, direction, n, cmp, exact=exact, xi0=0.02)
        timed = _timed(reach_prm, direction, n, cmp, PINNED, exact=exact, xi0=0.02)
        assert timed.f_max == pytest.approx(fixed, rel=1e-12, abs=1e-9)
        assert timed.timeline == cap.Timeline.fixed(reach_prm)


def test_pinned_bounds_in_the_sweep_give_the_fixed_timing():
    from drake_dcm.apps.sweep import Case, capturability_limit
    s = load_scenario('paper_comparison')
    pinned = validate(dc.replace(s, mpc=dc.replace(s.mpc, timing=dc.replace(
        s.mpc.timing, min_swing=0.6, max_swing=0.6, min_dsp=0.2, max_dsp=0.2))))
    for start in (1.1, 1.4):
        for d in cap.DIRECTIONS:
            for mode in ('cop+steps', 'cop+steps+cmp'):
                fixed = capturability_limit(s, Case(mode, d, start, 0.0))
                timed = capturability_limit(pinned, Case(mode + '+timing', d, start, 0.0))
                assert fixed > 0 and timed == pytest.approx(fixed, rel=1e-9), (start, d, mode)


@pytest.mark.parametrize('direction', cap.DIRECTIONS)
def test_wider_bounds_never_lower_the_limit(reach_prm, direction):
    values = [_timed(reach_prm, direction, 3, True, b, exact=True, **FAST).f_max
              for b in NESTED]
    assert all(b >= a * (1 - 1e-12) for a, b in zip(values, values[1:])), values
    assert values[-1] > values[0] * 1.001, values          # the timing is worth something


def test_widening_only_the_later_durations_never_lowers_it(reach_prm):
    base = cap.TimingBounds(0.6, 0.6, 0.2, 0.2)
    wide = cap.TimingBounds(0.6, 0.6, 0.05, 0.4)
    for d in cap.DIRECTIONS:
        a = _timed(reach_prm, d, 3, False, base, exact=True, **FAST)
        b = _timed(reach_prm, d, 3, False, wide, exact=True, **FAST)
        assert b.f_max >= a.f_max * (1 - 1e-12) and b.timeline.t1 == a.timeline.t1


def test_forward_push_steps_earlier_than_the_plan():
    """Reach not binding: every touchdown as early as the bounds allow is best."""
    p = cap.CapturabilityParams(**ROBOT)
    bounds = NESTED[-1]
    r = cap.max_push_timed(p, 'fwd', 3, True, bounds, exact=True)
    plan_t1 = p.ssp - p.t_into_ssp
    assert r.timeline.t1 == pytest.approx(bounds.min_swing - p.t_into_ssp)
    assert r.timeline.t1 < plan_t1 - 0.2
    assert r.timeline.dsp == (bounds.min_dsp,) and r.timeline.ssp == (bounds.min_swing,)
    assert r.f_max > 1.2 * cap.max_push(p, 'fwd', 3, True, exact=True)
    # the same with a first reach of the paper's scenario: its fastest swing still lands
    # the first step short of the plan's touchdown time
    from drake_dcm.apps.sweep import Case, capturability_timed, _yardstick_problem
    s = load_scenario('paper_comparison')
    case = Case('cop+steps+cmp+timing', 'fwd', 1.1, 0.0)
    q = _yardstick_problem(s, case)[0]
    assert capturability_timed(s, case).timeline.t1 < q.ssp - q.t_into_ssp - 0.1


@pytest.mark.parametrize('cmp', [False, True])
def test_one_step_closed_form(cmp):
    """One step forward, landing reach c t1^2 ahead of the stance foot's centre (< the step
    limit): I = h + c t1^2 e^{-omega t1}, largest at t1 = 2 / omega, so
    F_max = m omega^2 (h + hip + c (2 / omega)^2 e^{-2} - xi0) / (1 - e^{-omega dt})."""
    p = cap.CapturabilityParams(**ROBOT)
    c, xi0 = 0.5, 0.03
    w = cap.omega(p)
    bounds = cap.TimingBounds(0.35, 1.0, 0.05, 0.4)
    r = cap.max_push_timed(p, 'fwd', 1, cmp, bounds, xi0=xi0,
                           first_reach_of_t1=lambda t1: (-1.0, c * t1 * t1))
    hip = cap.hip_offset(p) if cmp else 0.0
    want = p.mass * w * w * (p.foot_half_x + hip + c * (2 / w) ** 2 * math.exp(-2) - xi0) / \
        (1 - math.exp(-w * p.push_duration))
    assert r.timeline.t1 == pytest.approx(2 / w, abs=0.0026)
    assert r.f_max == pytest.approx(want, rel=1e-4) and r.f_max <= want * (1 + 1e-12)
    # and against the plain closed form of capture_integral at that touchdown
    t1 = r.timeline.t1
    integral = cap.capture_integral(w, [0.0, t1], [p.foot_half_x, p.foot_half_x + c * t1 * t1])
    assert r.f_max == pytest.approx(p.mass * w * w * (integral + hip - xi0)
                                    / (1 - math.exp(-w * p.push_duration)), rel=1e-12)


def test_late_push_never_lands_before_it():
    p = cap.CapturabilityParams(**{**ROBOT, 't_into_ssp': 0.59})
    r = cap.max_push_timed(p, 'fwd', 2, False, cap.TimingBounds(0.35, 0.5, 0.05, 0.4))
    assert r.timeline.t1 == pytest.approx(1e-3)
    late = cap.max_push_timed(p, 'fwd', 2, False, cap.TimingBounds(0.35, 0.5, 0.05, 0.4),
                              min_t1=0.05)
    assert late.timeline.t1 == pytest.approx(0.05) and late.f_max < r.f_max


def test_profile_on_a_timeline(reach_prm):
    h = reach_prm.foot_half_x
    tl = cap.Timeline(0.3, (0.1, 0.2), (0.5, 0.4))
    b, v = cap.cmp_max_profile(reach_prm, 'fwd', [0.3, 0.6, 0.9, 1.2], timeline=tl)
    # the last dsp and ssp hold for the third step on
    assert b == pytest.approx([0.0, 0.3, 0.4, 0.9, 1.1, 1.5, 1.7, 2.1])
    assert v == pytest.approx([h, 0.3 + h, 0.3 + h, 0.6 + h, 0.6 + h, 0.9 + h, 0.9 + h,
                               1.2 + h])
    assert cap.cmp_max_profile(reach_prm, 'fwd', [0.3, 0.6], timeline=cap.Timeline.fixed(
        reach_prm)) == cap.cmp_max_profile(reach_prm, 'fwd', [0.3, 0.6])


def test_duration_grid_and_bad_bounds():
    assert cap.duration_grid(0.33, 0.41, 0.02) == pytest.approx([0.33, 0.34, 0.36, 0.38, 0.40,
                                                                 0.41])
    assert cap.duration_grid(0.2, 0.2, 0.02) == [0.2]
    for bad in ((0.0, 0.5, 0.1, 0.2), (0.6, 0.5, 0.1, 0.2), (0.3, 0.5, 0.3, 0.2),
                (0.3, 0.5, -0.1, 0.2)):
        with pytest.raises(ValueError):
            cap.TimingBounds(*bad)
    with pytest.raises(ValueError, match='t1'):
        cap.Timeline(-0.1, (0.2,), (0.6,))
