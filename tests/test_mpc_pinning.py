"""Landed footsteps pinned to the measured soles (``MpcTick.pin_landings``): each foot's
step takes that foot's measurement, and the CoP memory is clamped into the support box
of the footholds as pinned (not as planned)."""
import dataclasses as dc

import numpy as np
import pytest

from drake_dcm.mpc.tick import CLAMP_MARGIN, MpcTick

from lipm_plans import quick_comparison


@pytest.fixture(scope="module")
def tick():
    return MpcTick(quick_comparison())


def test_each_step_is_pinned_to_its_own_foot(tick):
    plan = tick.plan
    assert plan.sides[2:4] == ["left", "right"]
    left = plan.nominal[2] + [0.01, 0.02]
    right = plan.nominal[3] + [-0.02, -0.03]
    feet = [*left, 0.0, *right, 0.0]
    state = tick.initial_state()
    s0 = tick.pin_landings(state, float(plan.touchdown[0]), feet)
    assert [p.step for p in s0.landings] == [0]
    np.testing.assert_array_equal(s0.footholds[2], left)
    s1 = tick.pin_landings(s0, float(plan.touchdown[1]), feet)
    assert [p.step for p in s1.landings] == [0, 1]
    np.testing.assert_array_equal(s1.footholds[3], right, err_msg=(
        "the right foot's step is not pinned to the right sole's measurement"))
    np.testing.assert_array_equal(s1.footholds[2], left)


@pytest.mark.parametrize("error", [[0.05, 0.04], [-0.06, -0.05]])
def test_cop_memory_clamped_into_the_pinned_support_box(tick, error):
    """A landing 5-8 cm off the plan moves the support box that far: the memory (far
    outside) ends at the nearest point of the box of the pinned footholds, at this tick
    and the next one."""
    plan = tick.plan
    td = float(plan.touchdown[0])
    memory = np.array([[0.0, 0.9, 0.0], [0.0, -0.7, 0.0]])
    memory.flags.writeable = False
    s0 = dc.replace(tick.initial_state(), memory=memory)
    feet = [*(plan.nominal[2] + error), 0.0, *plan.nominal[1], 0.0]
    s1 = tick.pin_landings(s0, td, feet)
    assert s1.cop_clamps == 1
    t1 = td + tick.period
    lo = np.maximum(plan.support_box(td, s1.footholds)[0], plan.support_box(t1, s1.footholds)[0])
    hi = np.minimum(plan.support_box(td, s1.footholds)[1], plan.support_box(t1, s1.footholds)[1])
    cop = s1.memory[:, 1]
    assert np.all(cop >= lo) and np.all(cop <= hi), \
        f"clamped CoP memory {cop} outside the pinned footholds' box {lo} .. {hi}"
    nearest = np.clip(memory[:, 1], lo, hi)
    assert np.all(np.abs(cop - nearest) <= CLAMP_MARGIN + 1e-12), \
        f"clamped CoP memory {cop}, the pinned box's nearest point is {nearest}"
