"""Property: the exact discretisation of eq. (8) (``model.dynamics.discretize``) is the
flow of the continuous DCM dynamics (eqs. 3, 4, 7) for random omega profiles, intervals,
states and inputs, checked against a fine Runge-Kutta integration."""
import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from drake_dcm.model.dynamics import COP, COPD, H, HD, HDD, XI, X, discretize

import properties

properties.load_profile()

G = 9.81
finite = dict(allow_nan=False, allow_infinity=False)


def _rate(psi, u, w, wd, zdd):
    """d psi / dt with omega frozen: xi' = a (xi - cmp), cmp = cop + c hd, x' = w (xi - x)."""
    a = w - wd / w
    c = G / (G + zdd)
    d = np.zeros(5)
    d[XI] = a * (psi[XI] - psi[COP] - c * psi[HD])
    d[X] = w * (psi[XI] - psi[X])
    d[HD] = u[HDD]
    d[COP] = u[COPD]
    d[H] = psi[HD]
    return d


def _rk4(psi, u, T, w, wd, zdd, n=400):
    h = T / n
    for _ in range(n):
        k1 = _rate(psi, u, w, wd, zdd)
        k2 = _rate(psi + 0.5 * h * k1, u, w, wd, zdd)
        k3 = _rate(psi + 0.5 * h * k2, u, w, wd, zdd)
        k4 = _rate(psi + h * k3, u, w, wd, zdd)
        psi = psi + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return psi


# one interval: length, omega (a CoM 0.3-1.5 m high), omega_dot, z_ddot
interval = st.tuples(st.floats(1e-3, 0.1, **finite), st.floats(2.5, 5.7, **finite),
                     st.floats(-1.5, 1.5, **finite), st.floats(-4.0, 4.0, **finite))
state = st.lists(st.floats(-1.0, 1.0, **finite), min_size=5, max_size=5)
inputs = st.lists(st.floats(-2.0, 2.0, **finite), min_size=2, max_size=2)


@given(st.lists(st.tuples(interval, inputs), min_size=1, max_size=6), state)
def test_discretisation_is_the_flow_of_the_continuous_dynamics(profile, psi0):
    T, w, wd, zdd = (np.array(v) for v in zip(*[p for p, _ in profile]))
    Ad, Bd = discretize(T, w, wd, zdd, G)
    psi = exact = np.array(psi0)
    for k, (_, u) in enumerate(profile):
        u = np.array(u)
        exact = Ad[k] @ exact + Bd[k] @ u
        psi = _rk4(psi, u, T[k], w[k], wd[k], zdd[k])
        scale = 1.0 + np.abs(psi).max()
        np.testing.assert_allclose(exact, psi, rtol=0, atol=1e-9 * scale, err_msg=(
            f"interval {k}: T={T[k]:.4g}, omega={w[k]:.4g}, omega_dot={wd[k]:.4g}, "
            f"zdd={zdd[k]:.4g}: discretize does not integrate eq. (8)"))


@given(interval, st.floats(0.1, 0.9, **finite), state, inputs)
def test_two_half_intervals_make_the_whole(iv, split, psi0, u):
    """With omega frozen and the inputs held, one interval of length T is two of lengths
    s T and (1 - s) T (the flow's semigroup property)."""
    T, w, wd, zdd = iv
    psi0, u = np.array(psi0), np.array(u)
    A, B = discretize([T, split * T, (1 - split) * T], [w] * 3, [wd] * 3, [zdd] * 3, G)
    whole = A[0] @ psi0 + B[0] @ u
    halves = A[2] @ (A[1] @ psi0 + B[1] @ u) + B[2] @ u
    np.testing.assert_allclose(whole, halves, rtol=1e-10, atol=1e-12)


@given(interval)
def test_constant_states_where_the_dynamics_say_so(iv):
    """The DCM, CoM, CoP and CMP at one point with no input is an equilibrium; H grows by
    hd T and the CoP by cop_dot T."""
    T, w, wd, zdd = iv
    A, B = discretize([T], [w], [wd], [zdd], G)
    p = np.array([0.3, 0.3, 0.0, 0.3, 0.0])
    np.testing.assert_allclose(A[0] @ p, p, atol=1e-12)
    q = np.array([0.0, 0.0, 0.2, 0.0, 0.0])
    assert abs((A[0] @ q)[H] - 0.2 * T) < 1e-15
    u = np.array([0.0, 0.5])
    assert abs((B[0] @ u)[COP] - 0.5 * T) < 1e-15
