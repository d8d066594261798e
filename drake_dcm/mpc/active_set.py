"""A primal-dual active-set QP solve from a guess: how the MPC solves its warm ticks.

    min 1/2 z'Pz + q'z   s.t.   l <= Az <= u

From an iterate (z, y) guess the rows that hold at a bound: the equality rows, and,
by OSQP's polishing rule, a lower bound where z_i - l_i < -y_i and an upper one
where u_i - z_i < y_i (with z = Az). Solve the QP with those rows as equalities and
the others dropped, exactly: one LDL' factorisation of its KKT matrix. Then update
the guess by the primal-dual active-set rule (Hintermueller, Ito & Kunisch 2002,
SIAM J. Optim. 13(3)): a dropped row the solution violates enters at the violated
bound, a kept row whose multiplier has the wrong sign leaves. When neither happens
the KKT conditions hold and the solution is the QP's, to round-off (checked: the
stationarity and kept-row residuals too). The MPC's guess is the previous tick's
solution shifted in time, which is right on most ticks (see SparseDcmMpc).

The KKT matrix has one sparsity pattern for every guess,

    [P + sigma I    A' ]
    [A             -D  ],   D_i = delta on the kept rows, 1 / delta on the others,

so its fill-reducing ordering and symbolic analysis are done once, and an iteration
is a numeric refactorisation with qdldl (the factorisation OSQP itself uses) and two
solves: the dropped rows get multipliers of order delta * |a_i z|, set to zero, and a
step of iterative refinement against the exact system removes the regularisation.

Dropped rows still cost fill in that fixed pattern. Rows that are mostly dropped
together and couple many columns can be given as ``groups``: while no row of a group
is kept, the group is left out of the factorisation altogether (its multipliers are
zero either way), with the pattern, ordering and symbolic analysis of that reduced
matrix also done once (at most one per subset of groups left out).
"""
from __future__ import annotations

import time

import numpy as np
import qdldl
import scipy.sparse as sp

try:
    # scipy's own kernels behind ``M @ x`` (the same arithmetic, without the operator's
    # per-call dispatch, which costs as much as the product at these sizes)
    from scipy.sparse._sparsetools import csc_matvec as _csc_matvec
    from scipy.sparse._sparsetools import csr_matvec as _csr_matvec
except ImportError:                               # pragma: no cover - other scipy layouts
    _csc_matvec = _csr_matvec = None


def csc_times(M: sp.csc_matrix, x: np.ndarray) -> np.ndarray:
    """``M @ x`` of a CSC matrix (bit for bit: scipy's kernel, called directly)."""
    if _csc_matvec is None:
        return M @ x
    out = np.zeros(M.shape[0])
    _csc_matvec(M.shape[0], M.shape[1], M.indptr, M.indices, M.data, x, out)
    return out


def csr_times(M: sp.csr_matrix, x: np.ndarray) -> np.ndarray:
    """``M @ x`` of a CSR matrix (bit for bit, as :func:`csc_times`)."""
    if _csr_matvec is None:
        return M @ x
    out = np.zeros(M.shape[0])
    _csr_matvec(M.shape[0], M.shape[1], M.indptr, M.indices, M.data, x, out)
    return out


def _csc_from_entries(rows, cols, shape):
    """A CSC pattern from (row, col) entries and, per entry, its position in the data
    array (duplicates share one)."""
    K = sp.csc_matrix((np.ones(rows.size), (rows, cols)), shape=shape)
    K.sum_duplicates()
    K.sort_indices()
    nr = shape[0]
    key = cols.astype(np.int64) * nr + rows
    kkey = np.repeat(np.arange(shape[1]), np.diff(K.indptr)).astype(np.int64) * nr + K.indices
    return K, np.searchsorted(kkey, key)


class ActiveSetQP:
    """For one fixed pattern of P (upper triangle, CSC) and A (CSC).

    ``sigma``: the primal regularisation; ``delta``: the dual regularisation of the kept
    rows (its inverse on the dropped ones); ``refine``: iterative-refinement steps per
    factorisation. The object holds only the fixed pattern, its orderings and the last
    factorisation (a cache: rewritten by a solve whose matrix differs from it, kept by one
    whose matrix is the same): a solve depends on its arguments alone."""

    def __init__(self, P: sp.csc_matrix, A: sp.csc_matrix, groups=(), sigma: float = 1e-9,
                 delta: float = 1e-9, refine: int = 1):
        self.sigma, self.delta, self.refine = float(sigma), float(delta), int(refine)
        self._inv_delta = 1.0 / self.delta
        n, m = A.shape[1], A.shape[0]
        self.n, self.m = n, m
        P, A = sp.csc_matrix(P), sp.csc_matrix(A)
        pr, pc = P.indices, np.repeat(np.arange(n), np.diff(P.indptr))
        ar, ac = A.indices, np.repeat(np.arange(n), np.diff(A.indptr))
        nP, nA = pr.size, ar.size
        diag = np.arange(n + m)
        # The regularised KKT matrix, upper triangle (what is factorised): P, the sigma
        # diagonal, A' (column n + i holds row i of A), the -D diagonal.
        K, pos = _csc_from_entries(np.concatenate([pr, diag[:n], ac, diag[n:]]),
                                   np.concatenate([pc, diag[:n], n + ar, diag[n:]]), (n + m, n + m))
        self.K = K
        self._posP, self._posA = pos[:nP], pos[nP + n:nP + n + nA]
        self._posD = pos[nP + n + nA:]
        self._base = np.zeros(K.nnz)
        self._base[pos[nP:nP + n]] = self.sigma
        # Every entry of K is one of P's, A's or the D diagonal (P's diagonal holds the
        # sigma one) when P has its whole diagonal: then a factorisation writes them
        # all and needs no reset to the base first.
        self._baseP = self._base[self._posP].copy()
        self._covered = np.unique(np.concatenate([self._posP, self._posA, self._posD])).size \
            == K.nnz
        # K' in CSR shares K's arrays: K s + K' s + w s is then the exact KKT matrix's
        # product, [P z + A'y, A z], with w = [-diag(P) - 2 sigma, 2 d] taking out the
        # diagonal counted twice and the regularisation.
        self._KT = sp.csr_matrix((K.data, K.indices, K.indptr), shape=K.shape)
        self._posS = pos[nP:nP + n]                 # K's top diagonal: diag(P) + sigma
        self._w = np.empty(n + m)
        self._A = sp.csc_matrix((np.zeros(nA), A.indices, A.indptr), shape=(m, n))
        self._groups = [np.asarray(g, dtype=np.int64) for g in groups]
        # per subset of groups left out (a tuple of their indices): [the KKT rows and
        # columns kept, their entries' positions in K.data, the reduced matrix, its qdldl
        # solver]; () is K itself
        self._variants = {(): [None, None, K, None]}
        self._cur = None
        self._last = None           # cache: (out, d, Ax, Px) of the factorisation held

    def _variant(self, out: tuple) -> list:
        v = self._variants.get(out)
        if v is None:
            keep = np.ones(self.n + self.m, dtype=bool)
            for g in out:
                keep[self.n + self._groups[g]] = False
            nodes = np.flatnonzero(keep)
            # the reduced pattern, its entries tagged with their positions in K.data
            K = self.K
            tag = sp.csc_matrix((np.arange(1.0, K.nnz + 1.0), K.indices, K.indptr), shape=K.shape)
            sub = tag[nodes][:, nodes].tocsc()
            sub.sort_indices()
            pos = sub.data.astype(np.int64) - 1
            v = self._variants[out] = [nodes, pos, sp.csc_matrix(
                (K.data[pos], sub.indices, sub.indptr), shape=sub.shape), None]
        return v

    def _factor(self, Px, Ax, d, out: tuple = ()):
        """Factorise the KKT matrix for the diagonal d, without the groups ``out``. The
        same matrix as the last one's (the same values, bit for bit: common when the
        guess holds and the tick's data repeat, e.g. without step adjustment) is
        factorised already: K, the diagonal weights and the factorisation are kept."""
        last = self._last
        if last is not None and last[0] == out and np.array_equal(last[1], d) and \
                np.array_equal(last[2], Ax) and np.array_equal(last[3], Px):
            self._cur = self._variants[out]
            return
        self._last = None           # (until the factorisation below has succeeded)
        data = self.K.data          # (shared with the CSR transpose: written in place)
        if self._covered:
            data[self._posP] = self._baseP + Px
        else:
            data[:] = self._base
            data[self._posP] += Px
        data[self._posA] = Ax
        data[self._posD] = -d
        n, w = self.n, self._w
        np.subtract(-self.sigma, data[self._posS], out=w[:n])
        w[n:] = 2.0 * d
        v = self._cur = self._variant(out)
        if v[1] is not None:
            np.take(data, v[1], out=v[2].data)
        if v[3] is None:
            v[3] = qdldl.Solver(v[2], upper=True)
        else:
            v[3].update(v[2], upper=True)
        self._last = (out, d.copy(), np.array(Ax, dtype=float), np.array(Px, dtype=float))

    def _solve_kkt(self, rhs):
        """The last factorisation's solve, with zero multipliers on the rows left out."""
        nodes, _, _, solver = self._cur
        if nodes is None:
            return solver.solve(rhs)
        s = np.zeros(rhs.size)
        s[nodes] = solver.solve(rhs[nodes])
        return s

    def solve(self, Px, q, Ax, lo, hi, z, y, max_iter: int = 6, tol: float = 1e-7,
              deadline: float | None = None):
        """(z, y, iterations, ok): the solution from the iterate (z, y) (OSQP's sign
        convention: y > 0 at an upper bound). ``ok``: the KKT conditions hold to ``tol``
        (no violated row, no wrong-signed multiplier, stationarity, the kept rows at
        their bounds) within ``max_iter`` factorisations and, if given, before the
        ``time.perf_counter()`` ``deadline``."""
        n, K, KT, w = self.n, self.K, self._KT, self._w
        eq = lo == hi
        neq = ~eq
        A = self._A
        A.data = Ax
        Az = csc_times(A, z)
        low = (Az - lo < -y) & neq
        upp = (hi - Az < y) & neq & ~low
        rhs = np.empty(n + self.m)
        rhs[:n] = -q
        lo_tol, hi_tol = lo - tol, hi + tol
        zs, ys = z, y
        for it in range(1, max_iter + 1):
            if deadline is not None and time.perf_counter() >= deadline:
                return zs, ys, it - 1, False
            keep = eq | low | upp
            drop = ~keep
            b = np.where(upp, hi, lo)
            rhs[n:] = np.where(keep, b, 0.0)
            out = tuple(i for i, g in enumerate(self._groups) if not keep[g].any())
            self._factor(Px, Ax, np.where(keep, self.delta, self._inv_delta), out)
            s = self._solve_kkt(rhs)
            sy = s[n:]
            for k in range(self.refine + 1):
                sy[drop] = 0.0               # the dropped rows' multipliers are zero
                # [P z + A'y, A z]
                r = csc_times(K, s) + csr_times(KT, s) + w * s
                if k == self.refine:
                    break
                r = rhs - r
                r[n:][drop] = 0.0
                s += self._solve_kkt(r)
            zs, ys, Az = s[:n], sy, r[n:]
            enter_lo = drop & (Az < lo_tol)
            enter_hi = drop & (Az > hi_tol)
            leave = (low & (ys > tol)) | (upp & (ys < -tol))
            if not (enter_lo.any() or enter_hi.any() or leave.any()):
                stat = np.abs(r[:n] + q).max()
                gap = np.abs(np.where(keep, Az - b, 0.0)).max()
                return zs, ys, it, bool(stat <= tol and gap <= tol)
            low = (low & ~leave) | enter_lo
            upp = (upp & ~leave) | enter_hi
        return zs, ys, max_iter, False
