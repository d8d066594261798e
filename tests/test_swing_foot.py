"""SwingFootTrajectory alone: end points, apex, re-targeting, schedule."""
import numpy as np
import pytest

from drake_dcm.model.gait import FootstepPlan
from drake_dcm.systems.swing_foot_trajectory import BUMP_PEAK, SwingFootTrajectory, swing_point

STEPS = [("left", [0.3, 0.1]), ("right", [0.6, -0.1]), ("left", [0.6, 0.1])]


@pytest.fixture
def plan():
    return FootstepPlan([0.0, 0.1], [0.0, -0.1], STEPS, 1.0, 0.6, 0.2, 2.0, (0.11, 0.065))


def _steps(plan, moved=None):
    f = np.zeros((plan.n_steps, 3))
    f[:, :2] = plan.nominal[2:]
    if moved is not None:
        f[0, :2] = moved
    return f.ravel()


def _eval(sys, ctx, t, steps):
    ctx.SetTime(t)
    sys.GetInputPort("footsteps").FixValue(ctx, steps)
    return (sys.GetOutputPort("swing_foot_target").Eval(ctx),
            sys.GetOutputPort("contact_schedule").Eval(ctx))


def test_swing_path_end_points_apex():
    p0, p1 = np.array([0.0, 0.1, 0.0]), np.array([0.3, 0.12, 0.0])
    for s, expect in ((0.0, p0), (1.0, p1)):
        pos, vel = swing_point(p0, p1, s, 0.6, 0.06)
        np.testing.assert_allclose(pos, expect, atol=1e-12)
        np.testing.assert_allclose(vel, 0.0, atol=1e-12)
    pos, vel = swing_point(p0, p1, BUMP_PEAK, 0.6, 0.06)
    assert abs(pos[2] - 0.06) < 1e-12 and abs(vel[2]) < 1e-12
    pos, _ = swing_point(p0, p1, 0.5, 0.6, 0.06)
    np.testing.assert_allclose(pos[:2], 0.5 * (p0[:2] + p1[:2]))
    zs = [swing_point(p0, p1, s, 0.6, 0.06)[0][2] for s in np.linspace(0, 1, 101)]
    assert max(zs) == pytest.approx(0.06, abs=1e-9)
    # lift first: most of the apex within the first quarter of the swing
    assert swing_point(p0, p1, 0.25, 0.6, 0.06)[0][2] > 0.7 * 0.06
    # velocity is the derivative of position
    h = 1e-6
    a, _ = swing_point(p0, p1, 0.3 - h, 0.6, 0.06)
    b, _ = swing_point(p0, p1, 0.3 + h, 0.6, 0.06)
    _, v = swing_point(p0, p1, 0.3, 0.6, 0.06)
    np.testing.assert_allclose((b - a) / (2 * h * 0.6), v, rtol=1e-5)


def test_system_schedule_and_swing(plan):
    sys = SwingFootTrajectory(plan, apex=0.06)
    ctx = sys.CreateDefaultContext()
    steps = _steps(plan)
    # initial double support: both stance, at their footholds
    tgt, sched = _eval(sys, ctx, 0.5, steps)
    np.testing.assert_array_equal(sched, [1.0, 1.0])
    np.testing.assert_allclose(tgt[0:3], [0.0, 0.1, 0.0])
    np.testing.assert_allclose(tgt[6:9], [0.0, -0.1, 0.0])
    np.testing.assert_allclose(tgt[3:6], 0.0)
    # lift-off of the left foot (step 0) at t = 1.0
    lo, td = plan.liftoff[0], plan.touchdown[0]
    tgt, sched = _eval(sys, ctx, lo, steps)
    np.testing.assert_array_equal(sched, [0.0, 1.0])
    np.testing.assert_allclose(tgt[0:3], [0.0, 0.1, 0.0], atol=1e-12)
    tgt, _ = _eval(sys, ctx, lo + BUMP_PEAK * (td - lo), steps)
    assert tgt[2] == pytest.approx(0.06)
    tgt, _ = _eval(sys, ctx, 0.5 * (lo + td), steps)
    np.testing.assert_allclose(tgt[0:2], [0.15, 0.1])
    assert np.all(np.isfinite(tgt))
    assert tgt[3] > 0.0           # moving forward
    tgt, _ = _eval(sys, ctx, td - 1e-7, steps)
    np.testing.assert_allclose(tgt[0:3], [0.3, 0.1, 0.0], atol=1e-6)
    np.testing.assert_allclose(tgt[3:6], 0.0, atol=1e-4)
    tgt, sched = _eval(sys, ctx, td + 0.05, steps)
    np.testing.assert_array_equal(sched, [1.0, 1.0])
    np.testing.assert_allclose(tgt[0:3], [0.3, 0.1, 0.0])
    # right foot swings in step 1
    tgt, sched = _eval(sys, ctx, plan.liftoff[1] + BUMP_PEAK * 0.6, steps)
    np.testing.assert_array_equal(sched, [1.0, 0.0])
    assert tgt[8] == pytest.approx(0.06)
    np.testing.assert_allclose(tgt[0:3], [0.3, 0.1, 0.0])


def test_retarget(plan):
    sys = SwingFootTrajectory(plan, apex=0.06)
    ctx = sys.CreateDefaultContext()
    t = plan.liftoff[0] + 0.45
    a, _ = _eval(sys, ctx, t, _steps(plan))
    b, _ = _eval(sys, ctx, t, _steps(plan, moved=[0.4, 0.15]))
    assert b[0] > a[0] and b[1] > a[1]
    end, _ = _eval(sys, ctx, plan.touchdown[0] - 1e-7, _steps(plan, moved=[0.4, 0.15]))
    np.testing.assert_allclose(end[0:2], [0.4, 0.15], atol=1e-6)
    assert np.all(np.isfinite(b))


def test_liftoff_latch_uses_measured_feet(plan):
    """With feet_measured connected the swing starts at the measured sole position."""
    sys = SwingFootTrajectory(plan, apex=0.05)
    ctx = sys.CreateDefaultContext()
    meas = np.array([0.01, 0.11, 0.0, -0.01, -0.09, 0.0])
    sys.GetInputPort("feet_measured").FixValue(ctx, meas)
    sys.GetInputPort("footsteps").FixValue(ctx, _steps(plan))
    ctx.SetTime(plan.liftoff[0] - 1e-3)
    upd = sys.EvalUniquePeriodicDiscreteUpdate(ctx)
    ctx.SetDiscreteState(upd.get_vector(0).value())
    # the measurement moves during swing: the start point stays latched
    sys.GetInputPort("feet_measured").FixValue(ctx, meas + 0.05)
    ctx.SetTime(plan.liftoff[0])
    tgt = sys.GetOutputPort("swing_foot_target").Eval(ctx)
    np.testing.assert_allclose(tgt[0:3], meas[:3], atol=1e-12)
    # the stance (right) foot reports its measured position
    np.testing.assert_allclose(tgt[6:9], meas[3:] + 0.05)
