"""The active-set QP solve (drake_dcm.mpc.active_set) on QPs whose solution is known."""
import time

import numpy as np
import scipy.sparse as sp

from drake_dcm.mpc.active_set import ActiveSetQP


def _known_qp(seed=0, n=40, m=70, n_eq=8, n_act=12):
    """A strictly convex QP built around a chosen solution: x*, and multipliers y* that
    are nonzero (with the right sign) exactly on the equality rows and on n_act
    inequality rows held at a bound; q makes x*, y* stationary. The other rows have
    slack. Returns (P upper CSC, q, A CSC, lo, hi, x*, y*)."""
    rng = np.random.default_rng(seed)
    M = sp.random(n, n, density=0.1, random_state=rng) + sp.eye(n)
    P = (M @ M.T + sp.eye(n)).tocsc()
    A = sp.random(m, n, density=0.15, random_state=rng, format="csc") + sp.eye(m, n, format="csc")
    x = rng.standard_normal(n)
    Ax = A @ x
    lo, hi, y = Ax - 1.0 - rng.random(m), Ax + 1.0 + rng.random(m), np.zeros(m)
    eq = np.arange(n_eq)
    lo[eq] = hi[eq] = Ax[eq]
    y[eq] = rng.standard_normal(n_eq)
    act = n_eq + np.arange(n_act)
    upper = rng.random(n_act) < 0.5
    hi[act[upper]] = Ax[act[upper]]
    lo[act[~upper]] = Ax[act[~upper]]
    y[act] = np.where(upper, 1.0, -1.0) * (0.5 + rng.random(n_act))
    q = -(P @ x) - A.T @ y
    return sp.triu(P).tocsc(), q, A, lo, hi, x, y


def test_finds_the_known_solution_from_a_wrong_active_set():
    Pu, q, A, lo, hi, x, y = _known_qp()
    qp = ActiveSetQP(Pu, A)
    # A guess that gets rows wrong both ways: the true multipliers of the first half of
    # the active rows dropped, and a few slack rows marked active.
    y0 = y.copy()
    y0[8:14] = 0.0
    y0[40:44] = 1.0
    z, yz, iters, ok = qp.solve(Pu.data, q, A.data, lo, hi, x + 0.1, y0, max_iter=10)
    assert ok and iters >= 2
    assert np.abs(z - x).max() < 1e-8 and np.abs(yz - y).max() < 1e-7


def test_reports_failure_it_cannot_certify():
    """Too few factorisations for a bad start, or a deadline already passed: not ok."""
    Pu, q, A, lo, hi, x, y = _known_qp(seed=1)
    qp = ActiveSetQP(Pu, A)
    z0, y0 = np.zeros_like(x), -np.sign(y)          # every multiplier's sign wrong
    assert not qp.solve(Pu.data, q, A.data, lo, hi, z0, y0, max_iter=1)[3]
    z, _, iters, ok = qp.solve(Pu.data, q, A.data, lo, hi, z0, y0, deadline=time.perf_counter())
    assert not ok and iters == 0 and np.array_equal(z, z0)
    # with enough factorisations the same start converges
    assert qp.solve(Pu.data, q, A.data, lo, hi, z0, y0, max_iter=20)[3]


def test_one_pattern_many_qps():
    """The pattern is fixed at construction; other values on it are other QPs."""
    Pu, q, A, lo, hi, x, y = _known_qp(seed=2)
    qp = ActiveSetQP(Pu, A)
    for seed in (3, 4):
        rng = np.random.default_rng(seed)
        Pu2 = Pu.copy()
        Pu2.data = Pu.data * (1.0 + 0.1 * rng.random(Pu.nnz))
        Pu2.data[Pu2.indices == np.repeat(np.arange(Pu.shape[1]), np.diff(Pu.indptr))] += 1.0
        A2 = A.copy()
        A2.data = A.data * (1.0 + 0.1 * rng.random(A.nnz))
        x2 = rng.standard_normal(x.size)
        Ax2 = A2 @ x2
        lo2, hi2 = Ax2 - 1.0, Ax2 + 1.0
        lo2[:8] = hi2[:8] = Ax2[:8]
        hi2[8:12] = Ax2[8:12]
        y2 = np.zeros_like(y)
        y2[:12] = 1.0
        Pf = Pu2 + sp.triu(Pu2, 1).T
        q2 = -(Pf @ x2) - A2.T @ y2
        z, yz, _, ok = qp.solve(Pu2.data, q2, A2.data, lo2, hi2, x2 * 0.0, y2 * 0.0, max_iter=10)
        assert ok and np.abs(z - x2).max() < 1e-8 and np.abs(yz - y2).max() < 1e-7


def test_certificate_catches_an_inaccurate_solve():
    """The KKT certificate checks stationarity and the kept rows, not only the active-set
    rule: a solve made inaccurate (large regularisation, no refinement) is not ok."""
    Pu, q, A, lo, hi, x, y = _known_qp(seed=5)
    qp = ActiveSetQP(Pu, A, delta=1e-2, refine=0)
    z, _, _, ok = qp.solve(Pu.data, q, A.data, lo, hi, x, y, max_iter=5)
    assert np.abs(z - x).max() > 1e-6          # the regularised solve is off ...
    assert not ok                              # ... and says so
    # with the default regularisation and refinement the same start is certified
    assert ActiveSetQP(Pu, A).solve(Pu.data, q, A.data, lo, hi, x, y, max_iter=5)[3]


def test_groups_left_out_while_dropped_give_the_same_solution():
    """Row groups are left out of the factorisation only while none of their rows is
    kept: a group of slack rows stays out, a group holding active rows that the guess
    drops comes back in when they enter, and the solution is the QP's."""
    Pu, q, A, lo, hi, x, y = _known_qp(seed=6)
    slack, with_active = np.arange(40, 60), np.arange(15, 26)    # active rows: 8..19
    y0 = y.copy()
    y0[15:20] = 0.0                        # the guess drops the group's active rows
    plain = ActiveSetQP(Pu, A).solve(Pu.data, q, A.data, lo, hi, x, y0, max_iter=10)
    qp = ActiveSetQP(Pu, A, groups=[slack, with_active])
    z, yz, iters, ok = qp.solve(Pu.data, q, A.data, lo, hi, x, y0, max_iter=10)
    assert ok and iters >= 2 and plain[3]
    assert np.abs(z - x).max() < 1e-8 and np.abs(yz - y).max() < 1e-7
    assert np.abs(z - plain[0]).max() < 1e-10
    # first both groups out, then the one whose rows entered back in
    assert {(0, 1), (0,)} <= set(qp._variants)
