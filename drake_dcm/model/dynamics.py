"""The per-axis DCM dynamics of the MPC (eqs. 3, 4, 7, 8) and their discretisation.

State psi = [xi, x, hd, cop, H] and input u = [hd_dot, cop_dot] per horizontal
axis. ``hd`` is the angular-momentum rate that moves this axis' CMP, scaled to
metres by m g:

    cmp = cop + c * hd,    c = g / (g + z_ddot),    hd = Hdot_cross / (m g)   (eq. 7)

where Hdot_cross is Hdot_y for the x axis and -Hdot_x for the y axis
(:func:`cmp_rates_from_hdot`). ``H`` is the same-scaled upper-body angular
momentum (the integral of hd), added to the paper's state so that its budget can
be bounded. Continuous dynamics with omega frozen over an interval (eqs. 3, 4):

    xi_dot = a (xi - cmp),   a = omega - omega_dot / omega
    x_dot  = omega (xi - x),  hd_dot, cop_dot = u,  H_dot = hd

:func:`discretize` integrates them exactly for inputs held over the interval
(cop and hd ramp linearly); as T -> 0 it tends to the paper's Euler matrices
A_k, B_k of eq. (8) (:func:`euler_matrices`).
"""
from __future__ import annotations

import numpy as np

XI, X, HD, COP, H = range(5)
NX, NU = 5, 2
HDD, COPD = range(2)


def cmp_rates_xy(hx, hy):
    """Eq. (7) sign convention: (Hdot_x, Hdot_y) -> per-axis CMP rates (Hdot_y, -Hdot_x)."""
    return hy, -hx


def hdot_xy(rx, ry):
    """Inverse of :func:`cmp_rates_xy`: (r_x, r_y) -> (Hdot_x, Hdot_y) = (-r_y, r_x)."""
    return -ry, rx


def cmp_rates_from_hdot(hdot_xy):
    """:func:`cmp_rates_xy` of a pair, as an array."""
    return np.array(cmp_rates_xy(hdot_xy[0], hdot_xy[1]))


def hdot_from_cmp_rates(rates):
    """:func:`hdot_xy` of a pair, as an array."""
    return np.array(hdot_xy(rates[0], rates[1]))


def discretize(T, omega, omega_dot, zdd, g=9.81):
    """Exact zero-order-hold-on-rates discretisation, vectorised over intervals.

    Arguments are arrays of length n (one per interval). Returns Ad (n, 5, 5) and
    Bd (n, 5, 2) with psi_{k+1} = Ad_k psi_k + Bd_k u_k (eq. 8, exact form).
    """
    T, w, wd, zdd = (np.atleast_1d(np.asarray(v, dtype=float)) for v in (T, omega, omega_dot, zdd))
    n = T.size
    a = w - wd / w
    c = g / (g + zdd)
    E = np.exp(a * T)
    F = E - 1.0 - a * T                       # a^2 * int_0^T e^{a(T-s)} s ds
    e = np.exp(-w * T)
    Ie = (E - e) / (a + w)
    I1 = (1.0 - e) / w
    Is = T / w - (1.0 - e) / w**2
    Ad = np.zeros((n, NX, NX))
    Bd = np.zeros((n, NX, NU))
    Ad[:, XI, XI] = E
    Ad[:, XI, COP] = -(E - 1.0)
    Ad[:, XI, HD] = -c * (E - 1.0)
    Bd[:, XI, COPD] = -F / a
    Bd[:, XI, HDD] = -c * F / a
    Ad[:, X, X] = e
    Ad[:, X, XI] = w * Ie
    Ad[:, X, COP] = w * (I1 - Ie)
    Ad[:, X, HD] = c * w * (I1 - Ie)
    kx = w * ((I1 - Ie) / a + Is)
    Bd[:, X, COPD] = kx
    Bd[:, X, HDD] = c * kx
    Ad[:, HD, HD] = 1.0
    Bd[:, HD, HDD] = T
    Ad[:, COP, COP] = 1.0
    Bd[:, COP, COPD] = T
    Ad[:, H, H] = 1.0
    Ad[:, H, HD] = T
    Bd[:, H, HDD] = 0.5 * T**2
    return Ad, Bd


def euler_matrices(T, omega, omega_dot, zdd, g=9.81):
    """The paper's eq. (8) matrices (forward Euler), in this module's scaled state."""
    a = omega - omega_dot / omega
    c = g / (g + zdd)
    A = np.eye(NX)
    A[XI, XI] = 1.0 + T * a
    A[XI, HD] = -T * a * c
    A[XI, COP] = -T * a
    A[X, XI] = omega * T
    A[X, X] = 1.0 - omega * T
    A[H, HD] = T
    B = np.zeros((NX, NU))
    B[HD, HDD] = T
    B[COP, COPD] = T
    return A, B
