"""Property: from random feasible states (the CoM near the CoP reference, moderate speed, any
time of the plan, pushes between the ticks) the MPC tick commands finite values inside
their bounds: the CoP on the feet, |Hdot| <= hdot_max, |H| <= h_max, the footsteps within
their reach of the stance foot; and a state with a NaN is held, counted, never passed on."""
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from drake_dcm.model.gait import distance_outside
from drake_dcm.mpc.tick import BAD_STATE, FALLBACK, OK, MpcTick

import properties
from lipm_plans import quick_comparison

properties.load_profile()

# a plan's constraints hold to the active-set solve's round-off, or OSQP's tolerance
TOL = 1e-4      # m (and the same scaled by m g for Hdot and H)
finite = dict(allow_nan=False, allow_infinity=False)


@pytest.fixture(scope="module", params=["cop+steps+cmp", "cop+cmp"])
def tick(request):
    s = quick_comparison()
    s.mpc.mode = request.param
    s.mpc.horizon_samples = 30
    return MpcTick(s)


def _check(tick, state, out, t):
    s, plan = tick.s, tick.plan
    mg = tick.builder.mg
    assert out.status in (OK, FALLBACK)
    for name in ("dcm", "com", "cop", "cmp", "hdot", "h", "footsteps"):
        assert np.all(np.isfinite(getattr(out, name))), f"t={t}: non-finite {name}"
    if state.last is None:
        # no solve has succeeded yet: the initial output (the plan's start) is held
        assert out.status == FALLBACK
        np.testing.assert_array_equal(out.cop, tick.initial_state().output.cop)
        return
    pos = state.footholds
    dt = tick.period
    off = min(distance_outside(plan.support_polygon(x, pos), out.cop) for x in (t, t + dt))
    assert off <= TOL, f"t={t:.2f}: the commanded CoP {out.cop} is {off * 1e3:.2f} mm off the feet"
    assert np.all(np.abs(out.hdot) <= s.robot.hdot_max + TOL * mg), f"t={t}: Hdot {out.hdot}"
    assert np.all(np.abs(out.h) <= s.robot.h_max + TOL * mg), f"t={t}: H {out.h}"
    sl = s.mpc.step_limits
    feet = pos.copy()
    feet[2:] = out.footsteps[:, :2]
    for j in range(plan.n_steps):
        if plan.touchdown[j] <= t + 1e-9:
            continue
        d = feet[2 + j] - feet[plan.stance_foothold_before(j)]
        lateral = d[1] if plan.sides[2 + j] == "left" else -d[1]
        assert -sl.max_backward - TOL <= d[0] <= sl.max_forward + TOL, f"t={t}: step {j} {d}"
        assert sl.min_width - TOL <= lateral <= sl.max_width + TOL, f"t={t}: step {j} {d}"


@given(st.floats(0.0, 1.0, **finite),
       st.tuples(st.floats(-0.04, 0.04, **finite), st.floats(-0.04, 0.04, **finite)),
       st.tuples(st.floats(-0.3, 0.3, **finite), st.floats(-0.3, 0.3, **finite)),
       st.lists(st.tuples(st.floats(-0.2, 0.2, **finite), st.floats(-0.2, 0.2, **finite)),
                min_size=1, max_size=3))
def test_tick_commands_finite_values_inside_their_bounds(tick, f, offset, vel, pushes):
    plan = tick.plan
    t = round(f * plan.duration / tick.period) * tick.period
    ref = plan.cop_reference(t)
    z = float(tick.height.z(t))
    com = np.array([ref[0] + offset[0], ref[1] + offset[1], z, vel[0], vel[1], 0.0])
    state = tick.initial_state()
    for push in pushes:
        state, out = tick.step(state, t, com)
        _check(tick, state, out, t)
        # the next tick from where the command leads, the CoM velocity pushed
        w = float(tick.height.omega(t + tick.period))
        v = w * (out.dcm[:2] - out.com[:2]) + np.array(push)
        t = t + tick.period
        com = np.array([out.com[0], out.com[1], out.com[2], v[0], v[1], 0.0])


@given(st.integers(0, 5), st.sampled_from([math.nan, math.inf, -math.inf]),
       st.floats(0.0, 1.0, **finite))
def test_tick_holds_its_output_on_a_bad_state(tick, where, bad, f):
    plan = tick.plan
    t = round(f * plan.duration / tick.period) * tick.period
    ref = plan.cop_reference(t)
    good = np.array([ref[0], ref[1], 0.85, 0.0, 0.0, 0.0])
    state, out = tick.step(tick.initial_state(), t, good)
    com = good.copy()
    com[where] = bad
    state2, held = tick.step(state, t + tick.period, com)
    assert held.status == BAD_STATE and held.bad_states == state.bad_states + 1
    for name in ("dcm", "com", "cop", "cmp", "hdot", "h", "footsteps"):
        np.testing.assert_array_equal(getattr(held, name), getattr(out, name))
    assert state2.bad_states == 1
