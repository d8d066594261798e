"""The fixed diagonal equilibration of the MPC QP that OSQP is given.

OSQP's own Ruiz scaling is recomputed on every matrix update; the MPC instead scales
its variables, rows and cost once, from the first QP of a run (:class:`Scaling`), and
runs OSQP with its scaling off. Any positive diagonal scaling is a change of variables
of the same QP: it changes ADMM's iterates (how fast they converge), not the solution.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp


class Scaling:
    """A fixed Ruiz equilibration of the KKT data of one QP: z = D zs, rows scaled by E,
    cost by c. ``fP``, ``fA``: the per-entry factors of the CSC data arrays of P (upper
    triangle) and A. Immutable (part of the MPC's state: a copy is the object itself)."""

    def __init__(self, P: sp.csc_matrix, A: sp.csc_matrix, q: np.ndarray, iters: int):
        """``P`` (upper triangle), ``A``, ``q``: the QP; ``iters``: Ruiz passes (0: identity)."""
        n, mr = A.shape[1], A.shape[0]
        D, E, c = np.ones(n), np.ones(mr), 1.0
        Pf = (P + sp.triu(P, 1).T).tocsc()
        Ps, As = Pf.copy(), A.copy()
        for _ in range(iters):
            cn = np.maximum(abs(Ps).max(axis=0).toarray().ravel(), abs(As).max(axis=0).toarray().ravel())
            rn = abs(As).max(axis=1).toarray().ravel()
            cn[cn < 1e-4] = 1.0
            rn[rn < 1e-4] = 1.0
            dd = 1.0 / np.sqrt(np.minimum(cn, 1e4))
            ee = 1.0 / np.sqrt(np.minimum(rn, 1e4))
            D *= dd; E *= ee
            Ps = sp.diags(dd) @ Ps @ sp.diags(dd)
            As = sp.diags(ee) @ As @ sp.diags(dd)
            # cost scaling (as OSQP): mean column norm of P and |q|
            pn = np.mean(abs(Ps).max(axis=0).toarray().ravel())
            qn = np.abs(D * q * c).max()
            pq = max(pn, qn)
            g = 1.0 / (1.0 if pq < 1e-4 else min(pq, 1e4))
            Ps = Ps * g
            c *= g
        self.D, self.E, self.c = D, E, c
        self.Dc = D * c
        self.Dinv = 1.0 / D
        self.cE = c / E
        self.Ec = E / c
        rowsP = np.repeat(np.arange(P.shape[1]), np.diff(P.indptr))
        self.fP = self.c * self.D[P.indices] * self.D[rowsP]
        colsA = np.repeat(np.arange(A.shape[1]), np.diff(A.indptr))
        self.fA = self.E[A.indices] * self.D[colsA]
        for v in (self.D, self.E, self.Dc, self.Dinv, self.cE, self.Ec, self.fP, self.fA):
            v.flags.writeable = False

    def __deepcopy__(self, memo):
        return self

