"""The fast MPC path solves the same problem as the slow, simple ones.

* the vectorised ProblemBuilder.build equals the per-sample builder;
* the persistent-OSQP solve equals Drake's OsqpSolver on the same program (tests/oracles.py);
* the sparse QP (states and slots as variables) decisions equal the paper's condensed QP (eqs. 9, 12, 13) on a
  recorded closed-loop sequence that contains a push.
"""
import dataclasses as dc

import numpy as np
import pytest

from drake_dcm.apps.bench import configure, record_states, replay
from drake_dcm.model.dynamics import COP, HD
from drake_dcm.mpc.sparse_qp import SparseDcmMpc
from drake_dcm.mpc.reference import build_reference
from drake_dcm.config.load import load_scenario
from drake_dcm.mpc.tick import MpcTick
from oracles import DrakeQp, full_hessian, program, program_matrices

TOL = 1e-4


@pytest.fixture(scope="module")
def recorded():
    """~30 ticks around the 220 N push of paper_comparison, N = 30."""
    s = configure(load_scenario("paper_comparison"), 30, 3)
    s.sim.settle_time = 0.0
    times, states = record_states(s)
    sel = slice(int(round(1.05 / s.mpc.period)), int(round(1.35 / s.mpc.period)))
    return s, times[sel], states[sel]


def _same_tickdata(a, b, tol=1e-12):
    for f in dc.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(y, np.ndarray):
            assert x.shape == y.shape and x.dtype.kind == y.dtype.kind, f.name
            assert np.array_equal(np.isnan(x), np.isnan(y)), f.name
            fin = np.isfinite(y)
            assert np.array_equal(x[~fin], y[~fin], equal_nan=True), f.name
            assert np.allclose(x[fin], y[fin], rtol=0.0, atol=tol), f.name
        else:
            assert x == y, f.name


@pytest.mark.parametrize("name", ["paper_comparison", "paper_fig2"])
def test_vectorised_builder_equals_reference(name):
    s = load_scenario(name)
    tick = MpcTick(s, mpc_factory=lambda b: None)
    b, plan = tick.builder, tick.plan
    rng = np.random.default_rng(1)
    for t in np.arange(0.0, plan.duration + 0.5, 0.037):
        footholds = plan.nominal + rng.normal(0.0, 0.02, plan.nominal.shape)
        estimate = footholds + rng.normal(0.0, 0.01, footholds.shape)
        psi0 = rng.normal(size=(2, 5))
        for est in (None, estimate):
            _same_tickdata(b.build(t, psi0, footholds, est),
                           build_reference(b, t, psi0, footholds, est))


def test_fast_tick_matches_condensed_reference(recorded):
    s, times, states = recorded
    r = replay(s, times, states)
    dev = r["max_deviation"]
    assert r["fallbacks"] == 0
    assert r["ticks_over_tolerance"] == 0, dev
    assert dev["cop"] < TOL and dev["hdot"] < TOL and dev["footsteps"] < TOL, dev
    # ... and so do the whole planned CoP and Hdot (at this N; see mpc.solver.schedule)
    assert r["ticks_plan_over_tolerance"] == 0, dev
    assert dev["plan_cop"] < TOL and dev["plan_hdot"] < TOL, dev


def _tickdata_sequence(s, times, states):
    """(tick, the TickData of every tick, the final MpcState, the outputs) of a replay."""
    tick = MpcTick(s)
    seq = []
    build = tick.builder.build

    def spy(*a, **k):
        d = build(*a, **k)
        seq.append(d)
        return d
    tick.builder.build = spy
    state, outs = tick.initial_state(), []
    for t, x in zip(times, states):
        state, out = tick.step(state, float(t), x)
        outs.append(out)
    return tick, seq, state, outs


def _solve_all(mpc, seq):
    """The solutions of ``mpc`` for the ticks ``seq`` in order, the state carried over."""
    state, sols = None, []
    for d in seq:
        sol = mpc.solve(d, state)
        state = sol.solver_state
        sols.append(sol)
    return sols


def test_persistent_osqp_equals_drake_osqp(recorded):
    s, times, states = recorded
    tick, seq, _, _ = _tickdata_sequence(s, times, states)
    b = tick.builder
    fast = SparseDcmMpc.for_problem(b, s.mpc.weights, s.mpc.solver)
    slow = DrakeQp(SparseDcmMpc.for_problem(b, s.mpc.weights, s.mpc.solver), eps=1e-7)
    active = 0
    for d, a in zip(seq, _solve_all(fast, seq)):
        c = slow.solve(d)
        assert a.ok and c.ok, (a.status, c.status)
        for comp in (COP, HD):
            assert np.abs(a.psi[:, :, comp] - c.psi[:, :, comp]).max() < TOL
        assert np.abs(a.slots - c.slots).max() < TOL
        # the push makes the support bounds bind somewhere
        cop = c.psi[:, 1:, COP].T
        lo = d.lo + np.where(d.lo_slot >= 0, c.slots[np.maximum(d.lo_slot, 0), [0, 1]], 0.0)
        hi = d.hi + np.where(d.hi_slot >= 0, c.slots[np.maximum(d.hi_slot, 0), [0, 1]], 0.0)
        active += int(np.any(np.minimum(cop - lo, hi - cop) < 1e-6))
    assert active > 0


def test_osqp_workspace_matches_the_program(recorded):
    s, times, states = recorded
    tick, seq, _, outs = _tickdata_sequence(s, times[:3], states[:3])
    mpc = tick.mpc
    P, q, A, lo, hi = program_matrices(program(mpc, outs[-1].solution.data)[0])
    Ax, lo0, hi0 = mpc.rows.values(seq[-1])
    Px, q0 = mpc.cost.values(seq[-1])
    assert np.allclose(P, full_hessian(mpc, Px)) and np.allclose(P, P.T)
    assert np.all(np.linalg.eigvalsh(P) > -1e-9)
    assert np.allclose(q, q0)
    assert np.allclose(A, mpc.rows.matrix(Ax).toarray())
    assert np.array_equal(lo, lo0) and np.array_equal(hi, hi0)
    # the reduced QP: states and slots only (no inputs, tracking errors, deviations, slacks)
    assert mpc.lay.n == 2 * (5 * s.mpc.horizon_samples + s.mpc.preview_steps)
    # the patterns are fixed: every tick's values fit them
    for d in seq:
        assert mpc.rows.values(d)[0].shape == (mpc.rows.nnz,)
        assert mpc.cost.values(d)[0].shape == (mpc.cost.nnz,)


def test_osqp_scaled_workspace_equals_the_program(recorded):
    """The fixed equilibration is only a change of variables: OSQP's (scaled) data,
    unscaled, is the program's."""
    s, times, states = recorded
    tick, seq, state, outs = _tickdata_sequence(s, times[:2], states[:2])
    mpc = tick.mpc
    sc = state.solver.scaling
    Px, q, Ax, lo, hi = outs[-1].solution.data
    Ps = mpc.cost.matrix(Px * sc.fP).toarray()
    As = mpc.rows.matrix(Ax * sc.fA).toarray()
    D, E = np.diag(sc.D), np.diag(sc.E)
    assert np.allclose(Ps, sc.c * D @ mpc.cost.matrix(Px).toarray() @ D)
    assert np.allclose(As, E @ mpc.rows.matrix(Ax).toarray() @ D)


def test_folded_slots_solve_the_same_problem(recorded):
    """Step adjustment off: folding the fixed slots into the constants changes no decision
    (condensed oracle on both forms), and the fast folded tick matches the oracle."""
    from drake_dcm.mpc.condensed import CondensedDcmMpc
    from drake_dcm.mpc.problem import fold_fixed_slots
    s, times, states = recorded
    s = dc.replace(s, mpc=dc.replace(s.mpc, mode="cop+cmp"))
    tick, seq, _, _ = _tickdata_sequence(s, times[:12], states[:12])
    b = tick.builder
    assert tick.mpc.lay.m == 0 and not tick.mpc.free_slots
    oracle = CondensedDcmMpc(b.N, b.m, b.Tk, s.mpc.weights, b.mg)
    for d in seq[::4]:
        a, c = oracle.solve(d), oracle.solve(fold_fixed_slots(d))
        assert a.ok and c.ok
        assert np.abs(a.psi[:, :, COP] - c.psi[:, :, COP]).max() < 1e-7
        assert np.abs(a.psi[:, :, HD] - c.psi[:, :, HD]).max() < 1e-7
    with pytest.raises(ValueError, match="free"):
        fold_fixed_slots(_tickdata_sequence(load_scenario("paper_comparison"), times[:1],
                                            states[:1])[1][0])
    r = replay(s, times, states)
    assert r["fallbacks"] == 0 and r["ticks_over_tolerance"] == 0, r["max_deviation"]


@pytest.mark.parametrize("mode", ["cop+steps", "cop"])
def test_layout_without_cmp_solves_the_same_problem(recorded, mode):
    """CMP modulation off: the QP without hd and H states gives the decisions of the
    full layout (where those states are bounded to zero), and the fast tick still
    matches the condensed oracle with step adjustment. (In mode cop, OSQP at eps 1e-5
    ends 1.4e-4 m from the tight solution on three ticks after this push, with either
    layout: that mode is compared at eps 1e-8 only.)"""
    s, times, states = recorded
    s = dc.replace(s, mpc=dc.replace(s.mpc, mode=mode))
    tick, seq, _, _ = _tickdata_sequence(s, times, states)
    b = tick.builder
    assert not tick.mpc.lay.cmp and tick.mpc.lay.n == 2 * (3 * b.N + tick.mpc.lay.m)
    tight = dc.replace(s.mpc.solver, eps=1e-8)
    full = SparseDcmMpc.for_problem(b, s.mpc.weights, tight, cmp=True)
    reduced = SparseDcmMpc.for_problem(b, s.mpc.weights, tight, cmp=False)
    assert full.lay.cmp and reduced.rows.n_rows < full.rows.n_rows
    for d, a, c in zip(seq[::3], _solve_all(full, seq[::3]), _solve_all(reduced, seq[::3])):
        assert a.ok and c.ok, (a.status, c.status)
        assert np.abs(a.psi[:, :, COP] - c.psi[:, :, COP]).max() < TOL
        assert np.abs(a.slots - c.slots).max() < TOL
        assert np.all(c.psi[:, :, HD] == 0.0)
    if mode == "cop+steps":
        r = replay(s, times, states)
        assert r["fallbacks"] == 0 and r["ticks_over_tolerance"] == 0, r["max_deviation"]


@pytest.mark.parametrize("mode", ["cop", "cop+cmp"])
def test_memoised_tick_data_give_the_same_commands(recorded, mode):
    """Without step adjustment a tick's data are memoised per (time, footholds): a tick
    that reuses another tick's memos (the same times, other states) commands exactly
    what one that builds everything commands."""
    s, times, states = recorded
    s = dc.replace(s, mpc=dc.replace(s.mpc, mode=mode))
    first = MpcTick(s, memoise=True)
    state = first.initial_state()
    for t, x in zip(times, states):
        state, _ = first.step(state, t, x)                 # fills its memos
    other = states + np.array([0.01, -0.005, 0.0, 0.05, 0.02, 0.0])
    fresh, reuse = MpcTick(s), MpcTick(s, memoise=True)
    reuse._static, reuse.mpc._static = first._static, first.mpc._static
    sa, sb = fresh.initial_state(), reuse.initial_state()
    for t, x in zip(times, other):
        (sa, a), (sb, b) = fresh.step(sa, t, x), reuse.step(sb, t, x)
        for f in ("cop", "cmp", "hdot", "h", "dcm", "com", "footsteps"):
            assert np.array_equal(getattr(a, f), getattr(b, f)), (t, f)
    # every tick of the second run came from the memos (none added)
    assert len(first._static) == len(first.mpc._static) == len(times)
