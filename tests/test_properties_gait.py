"""Properties of the support polygon, the CoP reference and the MPC's CoP bounds (eq. 14)
for random footholds, timings and contact sizes (``model.gait``, ``mpc.problem``)."""
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from drake_dcm.config.load import load_scenario
from drake_dcm.config.scenario import Footstep
from drake_dcm.model.gait import (FootstepPlan, depth_inside, distance_outside, foot_corners,
                                  project_to_polygon)
from drake_dcm.model.height import HeightPlan
from drake_dcm.mpc.problem import ProblemBuilder

import properties

properties.load_profile()

finite = dict(allow_nan=False, allow_infinity=False)
coord = st.floats(-0.5, 0.5, **finite)


@st.composite
def plans(draw):
    """A walk: initial feet, up to 5 alternating steps (each foot left of / right of the
    other), random timings and foot half sizes."""
    half = (draw(st.floats(0.02, 0.15, **finite)), draw(st.floats(0.02, 0.1, **finite)))
    yl = draw(st.floats(0.02, 0.3, **finite))
    yr = -draw(st.floats(0.02, 0.3, **finite))
    feet = {"left": [0.0, yl], "right": [0.0, yr]}
    side = draw(st.sampled_from(["left", "right"]))
    steps = []
    for _ in range(draw(st.integers(0, 5))):
        other = feet["right" if side == "left" else "left"]
        x = other[0] + draw(st.floats(-0.3, 0.5, **finite))
        dy = draw(st.floats(0.05, 0.4, **finite))
        y = other[1] + (dy if side == "left" else -dy)
        feet[side] = [x, y]
        steps.append((side, (x, y)))
        side = "right" if side == "left" else "left"
    times = [draw(st.floats(0.05, 1.5, **finite)) for _ in range(4)]
    return FootstepPlan((0.0, yl), (0.0, yr), steps, *times, half)


def _times(plan, fracs):
    return [f * (plan.duration + 0.5) for f in fracs]


def _area(poly):
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * (np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _corners(plan, t):
    return np.concatenate([foot_corners(plan.nominal[i], plan.foot_half) for i in plan.support(t)])


fracs = st.lists(st.floats(0.0, 1.0, **finite), min_size=1, max_size=8)


@given(plans(), fracs)
def test_support_polygon_is_the_convex_hull_of_the_supporting_feet(plan, fr):
    for t in _times(plan, fr):
        poly = plan.support_polygon(t)
        corners = _corners(plan, t)
        n = len(poly)
        # convex and counter-clockwise: every turn is to the left
        for i in range(n):
            a, b, c = poly[i], poly[(i + 1) % n], poly[(i + 2) % n]
            cross = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])
            assert cross > 0, f"t={t}: the support polygon turns right at vertex {i + 1}"
        # every corner of a supporting foot inside it, every vertex a corner
        for c in corners:
            assert distance_outside(poly, c) < 1e-9, f"t={t}: foot corner {c} outside"
        for v in poly:
            assert np.min(np.linalg.norm(corners - v, axis=1)) < 1e-9, f"t={t}: vertex {v}"
        if len(plan.support(t)) == 1:
            hx, hy = plan.foot_half
            assert n == 4 and _area(poly) == pytest.approx(4 * hx * hy)


@given(plans(), fracs)
def test_support_box_bounds_the_polygon_and_holds_the_cop_reference(plan, fr):
    for t in _times(plan, fr):
        poly = plan.support_polygon(t)
        lo, hi = plan.support_box(t)
        np.testing.assert_allclose(lo, poly.min(axis=0), atol=1e-12)
        np.testing.assert_allclose(hi, poly.max(axis=0), atol=1e-12)
        ref = plan.cop_reference(t)
        assert distance_outside(poly, ref) < 1e-9, f"t={t}: the CoP reference {ref} is off the feet"
        w = plan.cop_reference_weights(t)
        assert sum(w.values()) == pytest.approx(1.0)
        assert all(x >= -1e-12 for x in w.values())


@given(plans(), st.floats(0, 1, **finite), st.lists(st.tuples(coord, coord), min_size=1,
                                                     max_size=10))
def test_projection_and_distances_agree(plan, f, points):
    poly = plan.support_polygon(f * plan.duration)
    for p in points:
        q = project_to_polygon(poly, p)
        d = distance_outside(poly, p)
        assert d == pytest.approx(math.dist(p, q), abs=1e-12)
        assert distance_outside(poly, q) < 1e-9
        depth = depth_inside(poly, p)
        if depth > 1e-12:
            assert d == 0.0 and np.allclose(q, p)
        if d > 1e-12:
            assert depth <= 1e-12


@pytest.fixture(scope="module")
def base():
    s = load_scenario("paper_comparison")
    s.mpc.horizon_samples = 30
    return s


@given(plans(), st.lists(st.floats(0.0, 1.0, **finite), min_size=1, max_size=3),
       st.lists(st.tuples(st.floats(-0.05, 0.05, **finite), st.floats(-0.05, 0.05, **finite)),
                min_size=5, max_size=5))
def test_mpc_cop_bounds_are_the_support_polygon(base, plan, fr, moves):
    """The MPC's per-sample CoP bounds (eq. 14) are the support box of the footholds it is
    given (the slots' positions added), and the double-support hull rows hold every corner
    of the hull, two of them at the bound."""
    import copy
    s = copy.deepcopy(base)
    s.gait.left_foot, s.gait.right_foot = list(plan.nominal[0]), list(plan.nominal[1])
    s.gait.footsteps = [Footstep(side, list(p)) for side, p in
                        zip(plan.sides[2:], plan.nominal[2:].tolist())]
    s.gait.initial_dsp, s.gait.ssp = plan.phases[0].t1, plan.ssp
    s.gait.middle_dsp = plan.middle_dsp
    s.robot.foot_length, s.robot.foot_width = 2 * plan.foot_half
    plan = FootstepPlan.from_scenario(s)
    pb = ProblemBuilder(s, plan, HeightPlan.from_scenario(s, plan))
    footholds = plan.nominal.copy()
    footholds[2:] += np.array(moves[:plan.n_steps]).reshape(-1, 2)
    for f in fr:
        t = round(f * plan.duration / s.mpc.period) * s.mpc.period
        d = pb.build(t, np.zeros((2, 5)), footholds)
        p = np.where(np.isnan(d.slot_fixed), 0.0, d.slot_fixed)
        free = d.slot_step >= 0
        p[free] = footholds[2 + d.slot_step[free]]
        for k in range(d.N):
            tk = d.times[k + 1]
            lo, hi = plan.support_box(tk, footholds)
            for bound, slot, want in ((d.lo, d.lo_slot, lo), (d.hi, d.hi_slot, hi)):
                got = bound[k] + np.where(slot[k] >= 0, p[np.maximum(slot[k], 0), [0, 1]], 0.0)
                np.testing.assert_allclose(got, want, atol=1e-12, err_msg=(
                    f"t={t}: sample {k + 1} (t={tk:.3f}): the MPC's CoP bounds are not the "
                    f"support box of the footholds"))
            if k < len(d.hull_lo) and np.any(d.hull_n[k] != 0):
                poly = plan.support_polygon(tk, footholds)
                row = poly @ d.hull_n[k] - np.einsum("ia,ia->", d.hull_w[k], p)
                assert np.all(row >= d.hull_lo[k] - 1e-9) and np.all(row <= d.hull_hi[k] + 1e-9)
                assert min(row) == pytest.approx(d.hull_lo[k], abs=1e-9)
                assert max(row) == pytest.approx(d.hull_hi[k], abs=1e-9)
