"""DcmTrackingLaw alone: Englsberger 2015's cmp = cmp_des + k (xi - xi_des) and the CoM
acceleration it commands, for hand-checkable inputs."""
import numpy as np

from drake_dcm.model.height import HeightPlan
from drake_dcm.systems.dcm_tracking_law import DcmTrackingLaw, dcm_tracking_com_acc

G = 9.81


def test_dcm_tracking_com_acc():
    omega = np.sqrt(G / 0.8)
    com = np.array([0.01, -0.02, 0.79])
    com_vel = np.array([0.1, 0.05, 0.01])
    xi = com + com_vel / omega
    dcm_des = np.array([0.03, 0.0, 0.8])
    cmp_des = np.array([0.02, 0.01, 0.0])
    acc, cmp_cmd = dcm_tracking_com_acc(com, com_vel, omega, dcm_des, cmp_des, 2.0,
                                        com_z_des=0.8, kp_z=100.0, kd_z=20.0)
    r = cmp_des[:2] + 2.0 * (xi[:2] - dcm_des[:2])
    np.testing.assert_allclose(cmp_cmd[:2], r)
    np.testing.assert_allclose(acc[:2], omega ** 2 * (com[:2] - r))
    np.testing.assert_allclose(acc[2], 100.0 * 0.01 - 20.0 * 0.01)
    # at the desired DCM with CMP = desired CMP the DCM dynamics are nominal
    acc, cmp_cmd = dcm_tracking_com_acc(com, com_vel, omega, xi, cmp_des, 3.0)
    np.testing.assert_allclose(cmp_cmd[:2], cmp_des[:2])


def _law(k=3.0, T=0.02, change=0.0):
    height = HeightPlan(0.8, change, t0=0.0, t1=1.0, t_end=2.0)
    law = DcmTrackingLaw(height, T, k)
    return law, law.CreateDefaultContext(), height


def _ahead(xi_t, cmp, omega, dt):
    """The MPC's DCM for the end of its tick, dt after t, whose propagation back to t
    is xi_t (xi_dot = omega (xi - cmp))."""
    out = np.array(xi_t, dtype=float).copy()
    out[:2] = cmp + (out[:2] - cmp) * np.exp(omega * dt)
    return out


def _eval(law, ctx, t, c, cd, xi1, cmp):
    ctx.SetTime(t)
    law.GetInputPort("com_state").FixValue(ctx, np.concatenate([c, cd]))
    law.GetInputPort("desired_dcm").FixValue(ctx, xi1)
    law.GetInputPort("desired_cmp").FixValue(ctx, cmp)
    return {n: np.array(law.GetOutputPort(n).Eval(ctx)) for n in
            ("desired_com", "desired_com_vel", "desired_com_acc", "cmp_command")}


def test_known_dcm_error_gives_the_cmp_and_com_acceleration():
    """A DCM 2 cm ahead in x and 1 cm to the right of the plan moves the CMP by k
    times that, and the CoM accelerates at omega^2 (c - cmp_command)."""
    k = 3.0
    law, ctx, height = _law(k)
    omega = np.sqrt(G / 0.8)
    c = np.array([0.05, 0.01, 0.8])
    cd = np.array([0.2, -0.05, 0.0])
    xi = c + cd / omega
    xi_des = xi - np.array([0.02, -0.01, 0.0])
    cmp = np.array([0.03, 0.0])
    # t = 0.013: the tick ends at 0.02
    out = _eval(law, ctx, 0.013, c, cd, _ahead(xi_des, cmp, omega, 0.007), cmp)
    cmp_cmd = cmp + k * np.array([0.02, -0.01])
    np.testing.assert_allclose(out["cmp_command"][:2], cmp_cmd, atol=1e-9)
    assert out["cmp_command"][2] == 0.0
    np.testing.assert_allclose(out["desired_com_acc"][:2], omega ** 2 * (c[:2] - cmp_cmd),
                               rtol=1e-6)
    assert out["desired_com_acc"][0] < omega ** 2 * (c[0] - cmp[0])   # pushed back
    np.testing.assert_allclose(out["desired_com"], [c[0], c[1], 0.8])
    np.testing.assert_allclose(out["desired_com_vel"], [cd[0], cd[1], 0.0])
    assert out["desired_com_acc"][2] == 0.0


def test_the_dcm_error_decays_at_rate_k_minus_1_omega():
    """Integrating xi_dot = omega (xi - cmp_command) for both the perturbed and the
    planned DCM, their difference shrinks by exp(-(k - 1) omega dt)."""
    k = 2.5
    law, ctx, _ = _law(k)
    omega = np.sqrt(G / 0.8)
    c = np.array([0.0, 0.0, 0.8])
    cmp = np.array([0.01, 0.0])
    xi_des = np.array([0.04, 0.0, 0.8])
    e0 = 0.01
    cd = (xi_des[:2] + [e0, 0.0] - c[:2]) * omega
    out = _eval(law, ctx, 0.005, c, np.r_[cd, 0.0], _ahead(xi_des, cmp, omega, 0.015), cmp)
    rate = omega * (e0 - (out["cmp_command"][0] - cmp[0]))   # d/dt of the DCM error
    np.testing.assert_allclose(rate / e0, -(k - 1.0) * omega, rtol=1e-6)


def test_desired_dcm_is_propagated_to_the_current_time():
    """Half a tick before its end, xi_des(t) = cmp + (xi_{k+1} - cmp) exp(-omega T/2):
    a measured DCM equal to that gives cmp_command = cmp_des."""
    T = 0.02
    law, ctx, _ = _law(3.0, T)
    omega = np.sqrt(G / 0.8)
    cmp = np.array([0.02, -0.01])
    xi1 = np.array([0.06, 0.02, 0.8])
    xi_t = cmp + (xi1[:2] - cmp) * np.exp(-omega * 0.5 * T)
    c = np.array([0.03, 0.0, 0.8])
    cd = np.r_[(xi_t - c[:2]) * omega, 0.0]
    out = _eval(law, ctx, 0.5 * T, c, cd, xi1, cmp)
    np.testing.assert_allclose(out["cmp_command"][:2], cmp, atol=1e-12)


def test_height_plan_feeds_z_and_lambda():
    """During a height change the vertical channel is the plan's (z, zd, zdd) and the
    horizontal gain is lambda^2 = (g + zdd) / z, not omega^2."""
    law, ctx, h = _law(3.0, change=-0.1)
    t = 0.4
    c = np.array([0.0, 0.0, float(h.z(t))])
    omega = float(h.omega(t))
    cd = np.zeros(3)
    cmp = np.array([0.02, 0.0])
    xi1 = np.array([0.0, 0.0, 0.0])
    out = _eval(law, ctx, t, c, cd, xi1, cmp)
    np.testing.assert_allclose(out["desired_com"][2], h.z(t))
    np.testing.assert_allclose(out["desired_com_vel"][2], h.zd(t))
    np.testing.assert_allclose(out["desired_com_acc"][2], h.zdd(t))
    lam2 = float(h.stiffness(t))
    assert abs(lam2 - omega ** 2) > 1e-3
    np.testing.assert_allclose(out["desired_com_acc"][0],
                               lam2 * (c[0] - out["cmp_command"][0]), rtol=1e-12)


def test_non_finite_inputs_give_zeros():
    law, ctx, _ = _law()
    out = _eval(law, ctx, 0.01, np.array([np.nan, 0.0, 0.8]), np.zeros(3),
                np.array([0.0, 0.0, 0.8]), np.array([0.0, 0.0]))
    for v in out.values():
        assert np.all(np.isfinite(v))
    np.testing.assert_array_equal(out["cmp_command"], 0.0)
    np.testing.assert_array_equal(out["desired_com_acc"], 0.0)
    np.testing.assert_array_equal(out["desired_com"], [0.0, 0.0, 0.8])
