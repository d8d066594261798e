"""SwingFootTrajectory's end point: it follows the MPC's adjusted footstep until
``retarget_until`` of the swing, then stays where it was (``humanoid.swing.retarget_until``);
a footstep that is not finite never reaches the target (the latched feet are held)."""
import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_dcm.model.gait import FootstepPlan
from drake_dcm.systems.swing_foot_trajectory import SwingFootTrajectory

STEPS = [("left", [0.3, 0.1]), ("right", [0.6, -0.1]), ("left", [0.6, 0.1])]


@pytest.fixture
def plan():
    return FootstepPlan([0.0, 0.1], [0.0, -0.1], STEPS, 1.0, 0.6, 0.2, 2.0, (0.11, 0.065))


def _steps(plan, first=None):
    f = np.zeros((plan.n_steps, 3))
    f[:, :2] = plan.nominal[2:]
    if first is not None:
        f[0, :2] = first
    return f.ravel()


def _run(plan, retarget_until, moves):
    """Simulate the system alone; ``moves``: [(t, first footstep [x, y])] applied in order.
    Returns the left foot's target just before the touchdown of step 0."""
    sys = SwingFootTrajectory(plan, apex=0.06, retarget_until=retarget_until)
    sim = Simulator(sys)
    ctx = sim.get_mutable_context()
    sys.GetInputPort("footsteps").FixValue(ctx, _steps(plan))
    sim.Initialize()
    for t, first in moves:
        sim.AdvanceTo(t)
        sys.GetInputPort("footsteps").FixValue(ctx, _steps(plan, first))
    sim.AdvanceTo(plan.touchdown[0] - 1e-3)
    return sys.GetOutputPort("swing_foot_target").Eval(ctx)[0:3]


def test_end_point_frozen_after_retarget_until(plan):
    lo, td = plan.liftoff[0], plan.touchdown[0]
    early, late = lo + 0.3 * (td - lo), lo + 0.7 * (td - lo)
    a, b = [0.35, 0.12], [0.45, 0.2]
    # moved before the freeze (s = 0.3 < 0.5): the end point follows
    tgt = _run(plan, 0.5, [(early, a)])
    np.testing.assert_allclose(tgt[:2], a, atol=2e-3)
    # moved again after it (s = 0.7): the end point stays at the first move
    tgt = _run(plan, 0.5, [(early, a), (late, b)])
    np.testing.assert_allclose(tgt[:2], a, atol=2e-3, err_msg=(
        "the swing end point moved after retarget_until"))
    # without a freeze (retarget_until = 1) it follows to the end
    tgt = _run(plan, 1.0, [(early, a), (late, b)])
    np.testing.assert_allclose(tgt[:2], b, atol=2e-3)


def test_non_finite_footstep_holds_the_latched_feet(plan):
    sys = SwingFootTrajectory(plan, apex=0.06)
    ctx = sys.CreateDefaultContext()
    steps = _steps(plan)
    steps[0] = np.nan
    ctx.SetTime(0.5 * (plan.liftoff[0] + plan.touchdown[0]))
    sys.GetInputPort("footsteps").FixValue(ctx, steps)
    tgt = sys.GetOutputPort("swing_foot_target").Eval(ctx)
    assert np.all(np.isfinite(tgt)), "a NaN footstep reached the swing target"
    np.testing.assert_allclose(tgt[0:3], [0.0, 0.1, 0.0])       # the latched initial feet
    np.testing.assert_allclose(tgt[6:9], [0.0, -0.1, 0.0])
    np.testing.assert_array_equal(tgt[[3, 4, 5, 9, 10, 11]], 0.0)
