import numpy as np
import pytest

from drake_dcm.model.gait import FootstepPlan, convex_hull, distance_outside, project_to_polygon


@pytest.fixture
def plan():
    steps = [("left", (0.3, 0.1)), ("right", (0.6, -0.1)), ("left", (0.6, 0.1))]
    return FootstepPlan((0, 0.1), (0, -0.1), steps, 1.0, 0.6, 0.2, 2.0, (0.11, 0.065))


def test_phase_timing(plan):
    kinds = [len(p.support) for p in plan.phases]
    assert kinds == [2, 1, 2, 1, 2, 1, 2]          # initial DSP, (SSP, DSP) x 3
    assert plan.phases[0].t1 == pytest.approx(1.0)
    assert np.allclose(plan.liftoff, [1.0, 1.8, 2.6])
    assert np.allclose(plan.touchdown, [1.6, 2.4, 3.2])
    assert plan.duration == pytest.approx(1.0 + 3 * 0.6 + 2 * 0.2 + 2.0)


def test_support_polygon_ssp_is_the_stance_foot(plan):
    poly = plan.support_polygon(1.3)      # left swings: stance is the right foot at (0, -0.1)
    assert len(poly) == 4
    assert np.allclose(poly.min(axis=0), [-0.11, -0.165])
    assert np.allclose(poly.max(axis=0), [0.11, -0.035])


def test_support_polygon_dsp_is_the_hull(plan):
    poly = plan.support_polygon(1.7)      # right (0,-0.1) and new left (0.3, 0.1)
    assert len(poly) == 6                 # hull of two offset rectangles
    assert distance_outside(poly, (0.15, 0.0)) == 0.0
    # A box corner that is not in the hull of the two feet.
    assert distance_outside(poly, (-0.1, 0.16)) > 0.01
    lo, hi = plan.support_box(1.7)
    assert np.allclose(lo, [-0.11, -0.165]) and np.allclose(hi, [0.41, 0.165])


def test_cop_reference_centre_in_ssp_and_ramp_in_dsp(plan):
    assert np.allclose(plan.cop_reference(1.3), [0.0, -0.1])
    assert np.allclose(plan.cop_reference(1.7), [0.15, 0.0])      # half-way across the DSP
    assert np.allclose(plan.cop_reference(0.0), [0.0, 0.0])       # between the feet at start
    assert np.allclose(plan.cop_reference(0.999), [0.0, -0.1], atol=1e-3)
    assert np.allclose(plan.cop_reference(10.0), [0.6, 0.0])      # final: between the feet


def test_feet_on_ground(plan):
    assert plan.feet_on_ground(0.5) == (0, 1)
    assert plan.feet_on_ground(1.3) == (None, 1)
    assert plan.feet_on_ground(1.7) == (2, 1)


def test_projection():
    sq = convex_hull(np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]]))
    assert len(sq) == 4
    assert np.allclose(project_to_polygon(sq, (0.3, 0.4)), (0.3, 0.4))
    assert np.allclose(project_to_polygon(sq, (2.0, 0.5)), (1.0, 0.5))
    assert np.allclose(project_to_polygon(sq, (-1.0, -1.0)), (0.0, 0.0))
