"""The table of analytic push limits (``capturability.limits_table``) is ``max_push`` of
each direction, step count and authority, for the swing side and initial DCMs asked."""
import math

import pytest

from drake_dcm.model import capturability as cap

ROBOT = dict(mass=90.0, dz=0.85, foot_half_x=0.11, foot_half_y=0.065,
             max_step_forward=0.45, max_step_backward=0.25, min_width=0.16,
             max_width=0.40, ssp=0.6, dsp=0.2, t_into_ssp=0.1, push_duration=0.1,
             hdot_max=90.0, h_max=12.0)


@pytest.mark.parametrize("side", ["left", "right"])
def test_table_entries_are_max_push_of_the_swing_side(side):
    p = cap.CapturabilityParams(**ROBOT)
    xi0 = {"fwd": 0.02, "left": -0.01}
    table = cap.limits_table(p, xi0, swing_side=side, n_preview=2)
    for d in cap.DIRECTIONS:
        for label, n in (("0", 0), ("1", 1), ("2", 2), ("inf", math.inf)):
            for cmp in (False, True):
                key = f"{label}-step" + ("+cmp" if cmp else "")
                want = cap.max_push(p, d, n, cmp, xi0=xi0.get(d, 0.0), swing_side=side)
                assert table[d][key] == pytest.approx(want, rel=1e-12), (d, key, side)


def test_the_swing_side_matters_sideways():
    """A foot swinging on the push's side can step into it: more push is recoverable."""
    p = cap.CapturabilityParams(**ROBOT)
    left = cap.limits_table(p, swing_side="left")
    right = cap.limits_table(p, swing_side="right")
    assert left["left"]["1-step"] > right["left"]["1-step"] * 1.05
    assert right["right"]["1-step"] > left["right"]["1-step"] * 1.05


@pytest.mark.parametrize("hdot_max,h_max", [(0.0, 12.0), (90.0, 0.0), (0.0, 0.0)])
def test_no_hip_strategy_without_a_budget(hdot_max, h_max):
    """With no torque or no momentum for the upper body, CMP modulation adds nothing."""
    p = cap.CapturabilityParams(**dict(ROBOT, hdot_max=hdot_max, h_max=h_max))
    assert cap.hip_offset(p) == 0.0
    for d in cap.DIRECTIONS:
        assert cap.max_push(p, d, 1, True) == cap.max_push(p, d, 1, False)


def test_hip_offset_is_the_bang_bang_optimum():
    """hdot_max until |H| = h_max, weighted by omega e^{-omega t} (eq. 1's hip part)."""
    p = cap.CapturabilityParams(**ROBOT)
    w = math.sqrt(p.g / p.dz)
    t1 = p.h_max / p.hdot_max
    want = p.hdot_max / (p.mass * p.g) * (1.0 - math.exp(-w * t1))
    assert cap.hip_offset(p) == pytest.approx(want, rel=1e-12)
    assert cap.max_push(p, "fwd", 1, True) > cap.max_push(p, "fwd", 1, False)
