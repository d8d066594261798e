import numpy as np
import pytest

from drake_dcm.model.dynamics import (COP, HD, XI, X, cmp_rates_from_hdot, discretize, euler_matrices,
                                hdot_from_cmp_rates)


def test_sign_convention_of_eq7():
    # x uses Hdot_y, y uses -Hdot_x.
    assert np.allclose(cmp_rates_from_hdot([1.0, 2.0]), [2.0, -1.0])
    assert np.allclose(hdot_from_cmp_rates(cmp_rates_from_hdot([0.3, -0.7])), [0.3, -0.7])


@pytest.mark.parametrize("omega,omega_dot,zdd", [(3.4, 0.0, 0.0), (3.6, 0.8, -0.5)])
def test_exact_discretisation_tends_to_paper_euler(omega, omega_dot, zdd):
    errs = []
    for T in (1e-2, 1e-3, 1e-4):
        Ad, Bd = discretize([T], [omega], [omega_dot], [zdd])
        A, B = euler_matrices(T, omega, omega_dot, zdd)
        errs.append(max(np.abs(Ad[0] - A).max(), np.abs(Bd[0] - B).max()))
    # The difference is second order in T.
    assert errs[1] < errs[0] / 50 and errs[2] < errs[1] / 50


def test_exact_discretisation_matches_fine_integration():
    omega, omega_dot, zdd, T = 3.5, 0.6, 0.4, 0.05
    a = omega - omega_dot / omega
    c = 9.81 / (9.81 + zdd)
    psi = np.array([0.05, 0.01, 0.02, -0.03, 0.001])
    u = np.array([0.4, 0.7])
    Ad, Bd = discretize([T], [omega], [omega_dot], [zdd])
    exact = Ad[0] @ psi + Bd[0] @ u
    s = psi.copy()
    n = 20000
    h = T / n
    for _ in range(n):   # explicit midpoint on the continuous dynamics
        def f(s):
            cmp = s[COP] + c * s[HD]
            return np.array([a * (s[XI] - cmp), omega * (s[XI] - s[X]), u[0], u[1], s[HD]])
        s = s + h * f(s + 0.5 * h * f(s))
    assert np.allclose(exact, s, atol=1e-9)
