"""Test oracles of the MPC: its sparse QP as a Drake MathematicalProgram.

:func:`program` writes one tick's QP of a :class:`~drake_dcm.mpc.sparse_qp.SparseDcmMpc`
(its fixed rows and cost, eqs. 8-15) into a new MathematicalProgram (dense Hessian);
:class:`DrakeQp` solves it every tick from scratch with Drake's OsqpSolver, tight and
polished: slow, simple, stateless. (The condensed QP of :mod:`drake_dcm.mpc.condensed`
and the per-sample builder of :mod:`drake_dcm.mpc.reference` are the other oracles;
they stay in the package because ``drake-dcm bench`` times against them.)
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from pydrake.solvers import MathematicalProgram, OsqpSolver, SolverOptions

from drake_dcm.mpc.qp_layout import extract, project
from drake_dcm.mpc.sparse_qp import MpcSolution, SparseDcmMpc


def full_hessian(mpc: SparseDcmMpc, Px) -> np.ndarray:
    Pu = mpc.cost.matrix(Px)
    return (Pu + sp.triu(Pu, 1).T).toarray()


def program(mpc: SparseDcmMpc, data):
    """(prog, z): the QP ``data`` = (Px, q, Ax, lo, hi) of ``mpc`` as a program."""
    Px, q, Ax, lo, hi = data
    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(mpc.lay.n, "z")
    prog.AddLinearConstraint(mpc.rows.matrix(Ax), lo, hi, z)
    prog.AddQuadraticCost(full_hessian(mpc, Px), q, z, is_convex=True)
    return prog, z


def program_matrices(prog):
    """(P, q, A, lo, hi) as the program describes them (P = Hessian)."""
    n = prog.num_vars()
    P = np.zeros((n, n))
    qv = np.zeros(n)
    for b in prog.quadratic_costs():
        idx = np.array([prog.FindDecisionVariableIndex(v) for v in b.variables()])
        P[np.ix_(idx, idx)] += b.evaluator().Q()
        qv[idx] += b.evaluator().b()
    (c,) = prog.linear_constraints()
    ev = c.evaluator()
    idx = np.array([prog.FindDecisionVariableIndex(v) for v in c.variables()])
    A = np.zeros((ev.num_constraints(), n))
    A[:, idx] = ev.GetDenseA()
    return P, qv, A, ev.lower_bound(), ev.upper_bound()


class DrakeQp:
    """``solve(d)``: the tick's QP of ``mpc`` solved with Drake's OsqpSolver."""

    def __init__(self, mpc: SparseDcmMpc, eps: float = 1e-7):
        self.mpc = mpc
        self.solver = OsqpSolver()
        self.options = SolverOptions()
        for name, value in (("eps_abs", eps), ("eps_rel", eps), ("max_iter", 20000),
                            ("polishing", 1), ("verbose", 0)):
            self.options.SetOption(self.solver.solver_id(), name, value)

    def solve(self, d) -> MpcSolution:
        mpc = self.mpc
        dd, *data = mpc.data(d)
        prog, z = program(mpc, data)
        result = self.solver.Solve(prog, None, self.options)
        x = result.GetSolution(z)
        ok = bool(result.is_success()) and bool(np.all(np.isfinite(x)))
        psi, slots = extract(dd, mpc.lay, project(dd, mpc.lay, x))
        if not mpc.free_slots:
            slots = np.where((d.slot_step >= 0)[:, None], d.slot_fixed, 0.0)
        return MpcSolution(ok=ok, status=str(result.get_solution_result()).split(".")[-1],
                           solve_time=0.0, iterations=int(result.get_solver_details().iter),
                           times=dd.times, psi=psi, slots=slots, slot_step=d.slot_step)
