"""A limited contact surface (``gait.contact_size``, a rock under the foot): the support
polygon is the surface where it is smaller than the sole, and the MPC's CoP stays on it."""
import numpy as np
import pytest

from drake_dcm.evaluation.log import make_log
from drake_dcm.model.dynamics import COP
from drake_dcm.model.gait import FootstepPlan, convex_hull, depth_inside, foot_corners
from drake_dcm.simulation.lipm import run_lipm

from lipm_plans import planned_run, quick_comparison

ROCK = [0.10, 0.08]       # m, smaller than the 0.22 x 0.13 sole on both axes


def _scenario(contact):
    s = quick_comparison()
    s.gait.contact_size = list(contact)
    return s


@pytest.mark.parametrize("contact,half", [
    (ROCK, [0.05, 0.04]),                    # smaller than the sole: the surface
    ([0.40, 0.30], [0.11, 0.065]),           # larger: the sole
    ([0.0, 0.0], [0.11, 0.065]),             # 0: the whole sole
    ([0.10, 0.30], [0.05, 0.065]),           # per axis
    ([0.30, 0.08], [0.11, 0.04]),
])
def test_foot_half_is_the_smaller_of_the_surface_and_the_sole(contact, half):
    s = _scenario(contact)
    plan = FootstepPlan.from_scenario(s)
    np.testing.assert_allclose(plan.foot_half, half, atol=1e-12, err_msg=(
        f"gait.contact_size {contact} under a {s.robot.foot_length} x {s.robot.foot_width} m "
        f"sole: the support's half size must be {half}"))


def test_single_support_polygon_is_the_contact_surface():
    s = _scenario(ROCK)
    plan = FootstepPlan.from_scenario(s)
    t = plan.phases[1].t0 + 0.5 * s.gait.ssp            # first single support
    (stance,) = plan.support(t)
    poly = plan.support_polygon(t)
    centre = plan.nominal[stance]
    np.testing.assert_allclose(poly.min(axis=0), centre - np.array(ROCK) / 2, atol=1e-12)
    np.testing.assert_allclose(poly.max(axis=0), centre + np.array(ROCK) / 2, atol=1e-12)
    x, y = poly[:, 0], poly[:, 1]
    area = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    assert area == pytest.approx(ROCK[0] * ROCK[1], rel=1e-9), \
        f"single-support polygon of area {area} m^2, the rock is {ROCK[0] * ROCK[1]} m^2"


@pytest.fixture(scope="module")
def rock_run():
    """Ankle and hip strategies on rocks (the footsteps fixed), pushed sideways."""
    s = _scenario(ROCK)
    s.mpc.mode = "cop+cmp"
    s.push.force = [0.0, 200.0]
    return s, planned_run(s)


def test_planned_cop_stays_on_the_rock_at_every_sample(rock_run):
    """The MPC's own plan, every sample: the CoP inside the box of the rocks under the
    supporting feet (the box of eq. 14; the hull is tighter still)."""
    s, (plan, plans, fell, _) = rock_run
    assert not fell
    half = np.array(ROCK) / 2
    edge = np.inf
    for sol in plans:
        for k in range(1, len(sol.times)):
            feet = plan.nominal[list(plan.support(sol.times[k]))]
            lo, hi = feet.min(axis=0) - half, feet.max(axis=0) + half
            cop = sol.psi[:, k, COP]
            out = np.maximum(lo - cop, cop - hi).max()
            assert out <= 1e-6, (
                f"the plan at t={sol.times[0]:.2f} puts the CoP {out * 1e3:.1f} mm off the "
                f"{ROCK} m rocks at t={sol.times[k]:.2f} (CoP {cop}, box {lo} .. {hi})")
            if len(plan.support(sol.times[k])) == 1:
                edge = min(edge, -out)
    assert edge < 1e-4, f"the CoP never reaches a rock's edge in single support ({edge} m)"


def test_commanded_and_applied_cop_stay_on_the_rocks():
    s = _scenario(ROCK)
    s.mpc.mode = "cop+cmp"
    s.push.force = [0.0, 200.0]
    log = make_log(run_lipm(s))
    assert not bool(log["fell"])
    half = np.array(ROCK) / 2
    t = log["t"]
    depth = []
    for i in range(0, len(t), 5):
        feet = [f[:2] for f in (log["left_foot"][i], log["right_foot"][i]) if np.all(np.isfinite(f))]
        poly = convex_hull(np.concatenate([foot_corners(f, half) for f in feet]))
        d = depth_inside(poly, log["cop"][i])
        assert d >= -1e-9, f"the plant applied a CoP {-d * 1e3:.1f} mm off the rocks at t={t[i]:.3f}"
        depth.append(d)
    assert min(depth) < 1e-4, "the applied CoP never reaches a rock's edge"
    mt = log["mpc_t"]
    for k in range(1, len(mt)):
        i = int(np.searchsorted(t, mt[k] - 1e-9))
        feet = [f[:2] for f in (log["left_foot"][i], log["right_foot"][i]) if np.all(np.isfinite(f))]
        poly = convex_hull(np.concatenate([foot_corners(f, half) for f in feet]))
        d = depth_inside(poly, log["mpc_desired_cop"][k])
        assert d >= -1e-6, (f"the MPC commanded a CoP {-d * 1e3:.1f} mm off the rocks at "
                            f"t={mt[k]:.2f}")
