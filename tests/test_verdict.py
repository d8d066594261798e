"""The recovered / fell verdict on hand-built logs: a run is recovered only when it lasted
to its end without falling, with the final DCM within ``capture_tolerance`` of the support
polygon and the CoM slower than ``capture_speed`` (both models' thresholds)."""
import numpy as np
import pytest

from drake_dcm.config.humanoid import HumanoidVerdict
from drake_dcm.config.load import load_scenario
from drake_dcm.evaluation.humanoid_metrics import captured
from drake_dcm.evaluation.metrics import summarize
from drake_dcm.model.gait import FootstepPlan


@pytest.fixture(scope="module")
def case():
    s = load_scenario("paper_comparison")
    return s, FootstepPlan.from_scenario(s)


def lipm_log(plan, s, dcm_end, vel_end, fell=False, t_end=None):
    """A run that stood on its plan: the DCM and CoM velocity of its last sample given."""
    stop = plan.duration + s.sim.settle_time
    t_end = stop if t_end is None else t_end
    t = np.linspace(0.0, t_end, 50)
    n = len(t)
    dcm = np.tile([0.3, 0.0, 0.85], (n, 1))
    dcm[-1, :2] = dcm_end
    vel = np.zeros((n, 3))
    vel[-1, :2] = vel_end
    steps = np.zeros((plan.n_steps, 3))
    steps[:, :2] = plan.nominal[2:]
    mt = np.arange(0.0, t_end, 0.5)
    return dict(
        t=t, com=dcm.copy(), com_vel=vel, dcm=dcm, cop=np.zeros((n, 2)), cmp=np.zeros((n, 2)),
        hdot=np.zeros((n, 2)), angular_momentum=np.zeros((n, 2)), force=np.zeros((n, 3)),
        footsteps_planned=steps, footsteps_final=steps.copy(),
        mpc_t=mt, mpc_solve_s=np.full(len(mt), 1e-3), mpc_status=np.zeros(len(mt)),
        mpc_iterations=np.ones(len(mt)),
        mpc_desired_cop=np.array([plan.cop_reference(x) for x in mt]),
        fell=np.array(fell), fell_at=np.array(t_end if fell else -1.0),
        wall_time=np.array(1.0), t_end=np.array(t_end), plan_end=np.array(plan.duration))


def _final_polygon_edge(plan):
    """x of the front edge of the final support polygon (the plan ends side by side)."""
    return plan.support_polygon(plan.duration + 1.0)[:, 0].max()


def test_inside_and_slow_is_recovered(case):
    s, plan = case
    centre = plan.cop_reference(plan.duration)
    sm = summarize(lipm_log(plan, s, centre, [0.01, -0.01]), plan, s)
    assert sm["recovered"] is True and sm["fell_at"] is None


@pytest.mark.parametrize("beyond,recovered", [(-0.005, True), (0.5, True), (1.5, False),
                                               (10.0, False)])
def test_final_dcm_outside_the_polygon_by_more_than_the_tolerance(case, beyond, recovered):
    """``beyond``: the DCM's distance in front of the final polygon, in tolerances."""
    s, plan = case
    tol = s.sim.capture_tolerance
    x = _final_polygon_edge(plan) + beyond * tol
    sm = summarize(lipm_log(plan, s, [x, 0.0], [0.0, 0.0]), plan, s)
    assert sm["recovered"] is recovered, (
        f"final DCM {beyond * tol * 1e3:.1f} mm outside the support polygon "
        f"(sim.capture_tolerance {tol * 1e3:.0f} mm): recovered must be {recovered}")


@pytest.mark.parametrize("factor,recovered", [(0.5, True), (0.99, True), (1.2, False),
                                               (20.0, False)])
def test_final_com_speed_above_capture_speed(case, factor, recovered):
    s, plan = case
    v = factor * s.sim.capture_speed
    centre = plan.cop_reference(plan.duration)
    # the speed is the horizontal norm: split over both axes
    sm = summarize(lipm_log(plan, s, centre, [v * 0.6, -v * 0.8]), plan, s)
    assert sm["recovered"] is recovered, (
        f"final CoM speed {v:.3f} m/s (sim.capture_speed {s.sim.capture_speed} m/s): "
        f"recovered must be {recovered}")


def test_a_fall_or_a_short_run_is_not_recovered(case):
    s, plan = case
    centre = plan.cop_reference(plan.duration)
    fell = summarize(lipm_log(plan, s, centre, [0, 0], fell=True, t_end=2.0), plan, s)
    assert fell["recovered"] is False and fell["fell_at"] == pytest.approx(2.0)
    stop = plan.duration + s.sim.settle_time
    short = summarize(lipm_log(plan, s, centre, [0, 0], t_end=stop - 0.1), plan, s)
    assert short["recovered"] is False, "a run that ended 0.1 s before its stop time recovered"


def test_thresholds_are_the_scenarios(case):
    """The same end state judged with other sim.capture_* values."""
    s, plan = case
    x = _final_polygon_edge(plan) + 0.05
    log = lipm_log(plan, s, [x, 0.0], [0.2, 0.0])
    assert summarize(log, plan, s)["recovered"] is False
    s2 = load_scenario("paper_comparison")
    s2.sim.capture_tolerance, s2.sim.capture_speed = 0.06, 0.3
    assert summarize(log, plan, s2)["recovered"] is True


@pytest.mark.parametrize("dcm_dy,speed,expected", [
    (0.0, 0.0, True),
    (1.5, 0.0, False),      # DCM beyond the tolerance (in tolerances past the edge)
    (0.5, 0.0, True),
    (0.0, 1.5, False),      # speed above capture_speed (in capture speeds)
    (0.0, 0.5, True),
])
def test_humanoid_capture_uses_its_own_verdict(case, dcm_dy, speed, expected):
    _, plan = case
    v = HumanoidVerdict()
    left, right = np.array([0.6, 0.1, 0.0]), np.array([0.6, -0.1, 0.0])
    edge = left[1] + plan.foot_half[1]
    dcm = [0.6, edge + dcm_dy * v.capture_tolerance if dcm_dy else 0.0, 0.8]
    vel = [speed * v.capture_speed, 0.0, 0.0]
    ok, outside, sp = captured(plan, left, right, dcm, vel, v)
    assert ok is expected, (f"humanoid: DCM {outside * 1e3:.1f} mm outside the feet, speed "
                            f"{sp:.3f} m/s: captured must be {expected}")
    assert outside == pytest.approx(max(0.0, dcm_dy * v.capture_tolerance), abs=1e-12)
    assert sp == pytest.approx(speed * v.capture_speed)
