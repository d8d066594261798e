"""Property: the CoM height plan's derivatives are those of z(t), and omega(t) solves the
Riccati equation omega_dot = omega^2 - (g + z_ddot) / (z - z_g) (the time-varying DCM of
eq. 2), for random height changes."""
import math

from hypothesis import given
from hypothesis import strategies as st

from drake_dcm.model.height import HeightPlan

import properties

properties.load_profile()

finite = dict(allow_nan=False, allow_infinity=False)
plans = st.builds(lambda z0, change, t0, span, ground: HeightPlan(
                      z0 + ground, change, t0=t0, t1=t0 + span, ground=ground, t_end=t0 + span + 1.0),
                  st.floats(0.6, 1.0, **finite), st.floats(-0.3, 0.15, **finite),
                  st.floats(0.0, 2.0, **finite), st.floats(0.5, 3.0, **finite),
                  st.floats(-0.2, 0.2, **finite))


@given(plans, st.floats(0.0, 1.0, **finite))
def test_height_derivatives_and_the_riccati_equation(h, f):
    t0 = max(h.t0 - 0.2, 0.01)            # (the plan starts at t = 0)
    t = t0 + f * (h.t1 + 0.2 - t0)
    e = 1e-5
    assert abs(float(h.zd(t)) - float((h.z(t + e) - h.z(t - e)) / (2 * e))) < 1e-6, \
        "zd is not dz/dt"
    assert abs(float(h.zdd(t)) - float((h.zd(t + e) - h.zd(t - e)) / (2 * e))) < 1e-4, \
        "zdd is not dzd/dt"
    # omega from its own integration: its slope is the Riccati right-hand side
    d = 2e-3
    slope = float((h.omega(t + d) - h.omega(t - d)) / (2 * d))
    rhs = float(h.omega(t)) ** 2 - (h.g + float(h.zdd(t))) / (float(h.z(t)) - h.ground)
    assert abs(slope - rhs) < 2e-3 * (1.0 + abs(rhs)), f"t={t}: omega' {slope} vs {rhs}"
    assert abs(float(h.omega_dot(t)) - rhs) < 1e-12
    # after the change the CoM stays at its new height: omega is the LIPM's
    end = h.t1 + 0.5
    assert abs(float(h.omega(end)) - math.sqrt(h.g / (h.z0 + h.change - h.ground))) < 1e-6
