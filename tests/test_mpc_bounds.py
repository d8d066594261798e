"""The MPC's own plans keep the bounds of eq. (15) and the upper body's budgets
(|Hdot| <= hdot_max, |H| <= h_max) on pushed runs where they bind.

The plant clips Hdot and H and places the feet where it is told, so the closed loop alone
cannot show these rows: the tests read every plan the MPC made along the run."""
import numpy as np
import pytest

from drake_dcm.model.dynamics import H, HD, X

from lipm_plans import planned_run, quick_comparison, touchdown_sample


@pytest.fixture(scope="module")
def reach_run():
    """A lateral push with a small eq. (15) bound l: the MPC adjusts the steps."""
    s = quick_comparison()
    s.push.force = [0.0, 300.0]
    s.mpc.step_limits.com_distance = 0.15
    return s, planned_run(s)


def test_eq15_footstep_within_l_of_the_com_at_its_touchdown(reach_run):
    s, (plan, plans, fell, _) = reach_run
    l = s.mpc.step_limits.com_distance
    assert not fell and len(plans) > 100
    worst = np.zeros(2)
    checked = 0
    for sol in plans:
        for i, j in enumerate(sol.slot_step):
            if j < 0:
                continue
            k = touchdown_sample(sol.times, plan.touchdown[j])
            if k < 0:
                continue
            d = np.abs(sol.slots[i] - sol.psi[:, max(k, 1), X])
            checked += 1
            assert np.all(d <= l + 1e-6), (
                f"eq. (15) broken in the plan at t={sol.times[0]:.2f}: footstep {j} at "
                f"{sol.slots[i]} is {d} from the planned CoM at its touchdown "
                f"(t={plan.touchdown[j]:.2f}), more than l = {l} per axis")
            worst = np.maximum(worst, d)
    assert checked > 100
    # the bound binds on both axes (the test would pass without eq. 15 otherwise)
    assert np.all(worst > l - 1e-4), f"eq. (15) never binds: largest distance {worst}"


def test_eq15_bound_moves_the_footsteps(reach_run):
    """The same run without a binding eq. (15) plans other footsteps: l is what moves them."""
    s, (plan, plans, _, state) = reach_run
    loose = quick_comparison()
    loose.push.force = list(s.push.force)
    _, _, _, free_state = planned_run(loose)
    moved = np.abs(state.footholds[2:] - free_state.footholds[2:]).max()
    assert moved > 0.01, f"eq. (15) with l = {s.mpc.step_limits.com_distance} m changed the " \
                         f"footsteps by only {moved} m"
    adjusted = np.abs(state.footholds[2:] - plan.nominal[2:]).max()
    assert adjusted > 0.02, f"the push did not make the MPC adjust a step ({adjusted} m)"


@pytest.fixture(scope="module")
def budget_run():
    """A lateral push, ankle and hip strategies only (the CMP must help), and small
    budgets of the upper body's torque and angular momentum."""
    s = quick_comparison()
    s.mpc.mode = "cop+cmp"
    s.push.force = [0.0, 260.0]
    s.robot.h_max = 6.0
    s.robot.hdot_max = 60.0
    return s, planned_run(s)


def test_planned_angular_momentum_within_its_budget(budget_run):
    s, (_, plans, fell, _) = budget_run
    assert not fell and len(plans) > 100
    mg = s.robot.mass * 9.81
    h_max = s.robot.h_max
    peak = 0.0
    binding = 0
    for sol in plans:
        h = np.abs(sol.psi[:, :, H]).max() * mg
        assert h <= h_max * (1 + 1e-3), (
            f"the plan at t={sol.times[0]:.2f} has |H| = {h:.3f} N.m.s, over the budget "
            f"robot.h_max = {h_max} N.m.s")
        peak = max(peak, h)
        binding += h > h_max * (1 - 1e-3)
    assert binding >= 5, f"the |H| budget binds in {binding} plans only (peak {peak:.3f})"


def test_planned_hdot_within_its_budget(budget_run):
    s, (_, plans, _, _) = budget_run
    mg = s.robot.mass * 9.81
    hd_max = s.robot.hdot_max
    binding = 0
    for sol in plans:
        hd = np.abs(sol.psi[:, :, HD]).max() * mg
        assert hd <= hd_max * (1 + 1e-3), (
            f"the plan at t={sol.times[0]:.2f} has |Hdot| = {hd:.2f} N.m, over the budget "
            f"robot.hdot_max = {hd_max} N.m")
        binding += hd > hd_max * (1 - 1e-3)
    assert binding >= 5, f"the |Hdot| budget binds in {binding} plans only"
