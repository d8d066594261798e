import math

import numpy as np

from drake_dcm.model.height import HeightPlan


def test_constant_height_omega_is_exact():
    h = HeightPlan(0.85)
    t = np.linspace(0, 5, 11)
    assert np.all(h.omega(t) == math.sqrt(9.81 / 0.85))
    assert np.all(h.omega_dot(t) == 0.0)


def test_time_varying_omega_solves_riccati():
    h = HeightPlan(0.80, -0.15, t0=1.0, t1=3.0, t_end=5.0)
    t = np.linspace(0.2, 4.5, 200)
    w = h.omega(t)
    dt = 1e-4
    wd_num = (h.omega(t + dt) - h.omega(t - dt)) / (2 * dt)
    rhs = w**2 - (9.81 + h.zdd(t)) / h.z(t)
    assert np.max(np.abs(wd_num - rhs)) < 2e-2
    # Steady at the ends: sqrt(g / z).
    assert abs(h.omega(0.0) - math.sqrt(9.81 / 0.80)) < 1e-3
    assert abs(h.omega(6.0) - math.sqrt(9.81 / 0.65)) < 1e-6
    # omega^2 - omega_dot is the LIPM stiffness.
    assert np.allclose(w**2 - h.omega_dot(t), h.stiffness(t))


def test_height_profile_is_smooth():
    h = HeightPlan(0.80, -0.15, t0=1.0, t1=3.0)
    assert h.z(0.5) == 0.80 and abs(h.z(3.5) - 0.65) < 1e-12
    assert abs(h.zd(1.0)) < 1e-12 and abs(h.zd(3.0)) < 1e-12
    assert h.zd(2.0) < 0
