"""Step timing as a decision of the MPC (modes ``...+timing``, drake_dcm.mpc.timing): the
timeline's arithmetic, the bounds every candidate keeps, the cost the candidates are
compared by, and closed loops on the reduced model where the timing decides the outcome."""
import dataclasses as dc

import numpy as np
import pytest

from drake_dcm.config.load import load_scenario
from drake_dcm.model.dynamics import COP, H, HD, XI, X
from drake_dcm.model.gait import FootstepPlan
from drake_dcm.model.height import HeightPlan
from drake_dcm.mpc.problem import ProblemBuilder
from drake_dcm.mpc.sparse_qp import SparseDcmMpc
from drake_dcm.mpc.timing import TimingSearch, candidates, moved, timing_cost, under_way
from drake_dcm.simulation.lipm import run_lipm, run_lipm_verdict


def _scenario(mode="cop+steps+cmp+timing", force=(0.0, 0.0), start=1.1):
    s = load_scenario("paper_comparison")
    s.mpc.mode = mode
    s.push.force = list(force)
    s.push.start = start
    return s


@pytest.fixture(scope="module")
def plan():
    return FootstepPlan.from_scenario(_scenario())


def test_with_timing_moves_the_phases(plan):
    n = plan.n_steps
    tau = moved(plan.timing, n, 1, 1.4)          # the first touchdown 0.2 s early
    p = plan.with_timing(tau[:n], tau[n:])
    assert p.touchdown[0] == pytest.approx(1.4) and plan.touchdown[0] == pytest.approx(1.6)
    # the left foot (footstep 0) swings over [1.0, 1.4] and stands from then on
    assert p.feet_on_ground(1.39)[0] is None and p.feet_on_ground(1.41)[0] == 2
    assert plan.feet_on_ground(1.41)[0] is None
    # the later phases keep their durations
    np.testing.assert_allclose(np.diff(p.touchdown), np.diff(plan.touchdown))
    assert p.duration == pytest.approx(plan.duration - 0.2)
    assert p.nominal is plan.nominal and p.ssp == plan.ssp      # same footholds, same nominal


def test_moved_shifts_every_later_boundary(plan):
    n = plan.n_steps
    tau = plan.timing
    # boundary 2 is the second liftoff (the end of the first middle DSP)
    out = moved(tau, n, 2, tau[1] + 0.05)
    delta = out - tau
    assert delta[0] == 0.0 and delta[n] == 0.0            # L0, T0 unchanged
    np.testing.assert_allclose(delta[[1, 2, n + 1, n + 2]], 0.05)


def _durations(tau, n):
    """The phases' durations: the initial DSP, then per step its SSP and the DSP after it
    (but the last)."""
    B = np.empty(2 * n)
    B[0::2], B[1::2] = tau[:n], tau[n:]
    return np.diff(np.concatenate([[0.0], B]))


def test_every_candidate_keeps_the_bounds(plan):
    s = _scenario()
    b = TimingSearch.from_scenario(s)
    n, period = plan.n_steps, s.mpc.period
    tau = moved(plan.timing, n, 1, 1.45)
    p = plan.with_timing(tau[:n], tau[n:])
    before = _durations(tau, n)
    checked = 0
    for t in np.arange(0.0, p.duration, period):
        k = under_way(p, t)
        for c in candidates(p, t, period, b, search=True):
            checked += 1
            changed = np.flatnonzero(np.abs(c - tau) > 1e-12)
            if k is None:
                assert changed.size == 0
                continue
            # nothing that has happened moves, and the phase under way ends after this tick
            assert np.all(tau[changed] > t + 1e-9)
            assert np.all(c[changed] >= t + period - 1e-9)
            dur = _durations(c, n)
            for i in np.flatnonzero(np.abs(dur - before) > 1e-12):
                assert i > 0
                lo, hi = (b.min_swing, b.max_swing) if i % 2 else (b.min_dsp, b.max_dsp)
                assert lo - 1e-9 <= dur[i] <= hi + 1e-9
    assert checked > 500


def test_a_swing_is_never_shorter_than_the_minimum(plan):
    s = _scenario()
    b = TimingSearch.from_scenario(s)
    n = plan.n_steps
    # in the first single support, asking for a touchdown right after liftoff
    t = plan.liftoff[0] + 0.05
    short = dc.replace(b, shifts=(-5.0,))
    cands = candidates(plan, t, s.mpc.period, short, search=True)
    assert min(c[n] - c[0] for c in cands) == pytest.approx(b.min_swing)


def test_timing_cost_is_zero_on_the_plan_only(plan):
    n = plan.n_steps
    assert timing_cost(plan, plan.timing, 1.0) == 0.0
    # moving a touchdown and the rest with it changes one swing and nothing else
    assert timing_cost(plan, moved(plan.timing, n, 1, 1.5), 1.0) == pytest.approx(0.01)
    # shifting the whole walk later lengthens only the initial DSP
    assert timing_cost(plan, plan.timing + 0.2, 2.0) == pytest.approx(2.0 * 0.04)


def _explicit_cost(d, sol, w, mg):
    """Eq. (10) term by term at the solution (psi, slots), independent of the QP's
    matrices."""
    Tk, psi, p = d.Tk, sol.psi, np.where((d.slot_step >= 0)[:, None], sol.slots, 0.0)
    cop, xi, x, hd, h = (psi[..., c] for c in (COP, XI, X, HD, H))     # (2, N+1)
    cop_ref = (d.r0 + d.Rw @ p).T                                       # (2, N+1)
    xi_ref = (d.xr0 + d.Xw @ p).T                                       # (2, N)
    used = d.slot_step >= 0
    J = np.sum(w.cop_rate / Tk * np.diff(cop) ** 2)
    J += np.sum(w.hddot * mg ** 2 / Tk * np.diff(hd) ** 2)
    J += np.sum(w.hdot * mg ** 2 * Tk * hd[:, 1:] ** 2)
    J += np.sum(w.angular_momentum * mg ** 2 * Tk * h[:, 1:] ** 2)
    J += np.sum(w.cop_tracking * Tk * (cop[:, 1:] - cop_ref[:, 1:]) ** 2)
    J += np.sum(w.dcm_tracking * Tk * (xi[:, 1:] - xi_ref) ** 2)
    J += w.step_adjustment * np.sum((p[used] - d.slot_nominal[used]) ** 2)
    J += w.terminal * np.sum((cop[:, -1] - xi[:, -1]) ** 2)
    J += w.terminal_com * np.sum((cop[:, -1] - x[:, -1]) ** 2)
    return J


@pytest.mark.parametrize("t, kick", [(1.15, (0.15, 0.0)), (1.9, (0.0, -0.12))])
def test_the_objective_is_eq_10_at_the_solution(t, kick):
    """The candidates are compared by MpcSolution.objective: it must be the value of the
    cost of eq. (10), references included (they differ between timelines)."""
    s = _scenario()
    plan = FootstepPlan.from_scenario(s)
    height = HeightPlan.from_scenario(s, plan)
    builder = ProblemBuilder(s, plan, height)
    mpc = SparseDcmMpc.for_problem(builder, s.mpc.weights, s.mpc.solver)
    tp = builder.time_part(t)
    ref = plan.cop_reference(t)
    psi0 = np.zeros((2, 5))
    psi0[:, X] = ref
    psi0[:, XI] = ref + np.array(kick)
    psi0[:, COP] = ref
    d = builder.build(t, psi0, plan.nominal, tp=tp)
    sol = mpc.solve(d, None, objective=True)
    assert sol.ok
    J = _explicit_cost(d, sol, s.mpc.weights, builder.mg)
    assert J > 1e-3
    assert sol.objective == pytest.approx(J, rel=1e-6, abs=1e-9)


def test_an_undisturbed_walk_keeps_the_plan_and_the_fixed_modes_result():
    fixed = run_lipm(_scenario("cop+steps+cmp"))
    timed = run_lipm(_scenario("cop+steps+cmp+timing"))
    st = timed["mpc_state"]
    assert st.searches == 0
    np.testing.assert_array_equal(timed["logs"]["mpc_timing"].data()[:, -1], timed["plan"].timing)
    for key in ("com_state", "cop", "feet"):
        np.testing.assert_array_equal(timed["logs"][key].data(), fixed["logs"][key].data())


@pytest.fixture(scope="module")
def pushed():
    """800 N forward for 0.1 s, 0.1 s into the first single support: past what the
    fixed timing recovers (630 N) on the reduced model."""
    return run_lipm(_scenario(force=(800.0, 0.0)))


def test_timing_decides_the_outcome():
    """Fixed timing falls, adapted timing recovers, the same push."""
    assert not run_lipm_verdict(_scenario("cop+steps+cmp", force=(800.0, 0.0)))["recovered"]
    assert run_lipm_verdict(_scenario(force=(800.0, 0.0)))["recovered"]


def test_the_pushed_walk_adapts_within_its_bounds(pushed):
    s, plan = pushed["scenario"], pushed["plan"]
    b = TimingSearch.from_scenario(s)
    n = plan.n_steps
    log = pushed["logs"]["mpc_timing"]
    times, taus = log.sample_times(), log.data().T
    assert pushed["mpc_state"].searches > 0
    for t, tau, nxt in zip(times[:-1], taus[:-1], taus[1:]):
        ssp, dsp = tau[n:] - tau[:n], tau[1:n] - tau[n:2 * n - 1]
        assert np.all(ssp >= b.min_swing - 1e-9) and np.all(ssp <= b.max_swing + 1e-9)
        assert np.all(dsp >= b.min_dsp - 1e-9) and np.all(dsp <= b.max_dsp + 1e-9)
        # a time that has passed is never moved again
        past = tau <= t + 1e-9
        np.testing.assert_array_equal(nxt[past], tau[past])
    final = taus[-1]
    # forward: the swing under way lands earlier, and the later steps come earlier with it
    assert final[n] < plan.touchdown[0] - 0.1
    assert np.all(final[n:] < plan.touchdown)


def test_the_plant_lands_the_foot_at_the_adapted_time(pushed):
    n = pushed["plan"].n_steps
    final = pushed["logs"]["mpc_timing"].data()[:, -1]
    feet = pushed["logs"]["feet"]
    t, left = feet.sample_times(), feet.data()[0]
    lift = np.flatnonzero(np.isnan(left))[0]                 # footstep 0 lifts off
    landed = t[lift + np.flatnonzero(np.isfinite(left[lift:]))[0]]
    assert landed == pytest.approx(final[n], abs=2e-3)


@pytest.mark.parametrize("limit, searched", [(0.0, "all"), (1e-9, "none")])
def test_the_search_stops_at_its_time_limit(limit, searched):
    """``mpc.timing.time_limit``: candidates are started only within it (the controller
    sets it so that a searching tick does not stall its loop); the current timeline is
    solved either way, and the tick still commands a finite plan."""
    import math
    from drake_dcm.mpc.tick import MpcTick
    s = _scenario()
    s.mpc.timing.time_limit = limit
    tick = MpcTick(s)
    plan = FootstepPlan.from_scenario(s)
    t = float(np.floor((plan.liftoff[0] + 0.1) / s.mpc.period) * s.mpc.period)
    # a CoM running forward mid-swing: the DCM far from its reference, so the tick searches
    com = np.array([0.0, 0.0, s.height.com_height, 0.4, 0.0, 0.0])
    solves = []
    solve_on = tick._solve_on
    tick._solve_on = lambda *a: solves.append(1) or solve_on(*a)
    state = tick.initial_state()
    state, out = tick.step(state, t, com)
    assert state.searches == 1
    n_candidates = len(candidates(plan, t, s.mpc.period, TimingSearch.from_scenario(s),
                                  search=True))
    assert n_candidates > 3
    assert len(solves) == (n_candidates if searched == "all" else 1)
    assert all(math.isfinite(v) for v in out.cop)
