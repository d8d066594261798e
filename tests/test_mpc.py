"""The MPC's math and its four control authorities."""
import dataclasses as dc

import numpy as np
import pytest

from drake_dcm.simulation.lipm import run_lipm
from drake_dcm.model.dynamics import COP, HD, H, XI, X
from drake_dcm.mpc.sparse_qp import SparseDcmMpc
from drake_dcm.evaluation.log import make_log
from drake_dcm.evaluation.metrics import summarize
from drake_dcm.mpc.tick import FALLBACK, OK, MpcTick


def _one_tick(s, t, com):
    tick = MpcTick(s)
    state, out = tick.step(tick.initial_state(), t, np.asarray(com, dtype=float))
    return tick, state, out


def test_terminal_equalities_hold(comparison):
    comparison.mpc.terminal = "hard"
    _, state, _ = _one_tick(comparison, 1.2, [0.02, -0.03, 0.85, 0.1, -0.05, 0.0])
    sol = state.last
    assert sol.ok
    end = sol.psi[:, -1]
    assert np.allclose(end[:, COP], end[:, XI], atol=1e-4)
    assert np.allclose(end[:, COP], end[:, X], atol=1e-4)
    assert np.allclose(end[:, HD], 0.0, atol=1e-6) and np.allclose(end[:, H], 0.0, atol=1e-6)


def test_soft_terminal_is_close_when_feasible(comparison):
    _, state, _ = _one_tick(comparison, 1.2, [0.02, -0.03, 0.85, 0.1, -0.05, 0.0])
    end = state.last.psi[:, -1]
    assert np.allclose(end[:, COP], end[:, XI], atol=2e-3)


def test_planned_cop_inside_support_at_every_sample(comparison):
    tick, state, _ = _one_tick(comparison, 1.3, [0.05, -0.06, 0.85, 0.4, 0.1, 0.0])
    sol = state.last
    pos = state.footholds
    plan = tick.plan
    for k in range(1, len(sol.times)):
        lo, hi = plan.support_box(sol.times[k], pos)
        cop = sol.psi[:, k, COP]
        assert np.all(cop >= lo - 1e-4) and np.all(cop <= hi + 1e-4), k


def _run(s, mode, force):
    s = dc.replace(s, mpc=dc.replace(s.mpc, mode=mode), push=dc.replace(s.push, force=force))
    run = run_lipm(s)
    log = make_log(run)
    return log, summarize(log, run["plan"], s), run["plan"]


@pytest.fixture(scope="module")
def four_modes():
    from drake_dcm.config.load import load_scenario
    s = load_scenario("paper_comparison")
    s.sim.settle_time = 0.8
    s.mpc.horizon_samples = 50
    return {m: _run(s, m, [0.0, 320.0]) for m in ("cop", "cop+steps", "cop+cmp", "cop+steps+cmp")}


def test_modes_use_their_authorities(four_modes):
    for mode, (log, summary, plan) in four_modes.items():
        steps_on, cmp_on = "steps" in mode, "cmp" in mode
        if steps_on:
            assert summary["max_step_adjustment_m"] > 0.02, mode
        else:
            assert summary["max_step_adjustment_m"] < 1e-6, mode
        if cmp_on:
            assert summary["peak_hdot_Nm"] > 30.0, mode
        else:
            assert summary["peak_hdot_Nm"] < 1e-6, mode


def test_closed_loop_cop_stays_in_the_real_support_polygon(four_modes):
    for mode in ("cop+steps", "cop+cmp", "cop+steps+cmp"):
        summary = four_modes[mode][1]
        assert summary["max_cop_violation_m"] < 1e-3, (mode, summary["max_cop_violation_m"])
        assert summary["mpc_failures"] <= 5, (mode, summary["mpc_failures"])


def test_full_controller_recovers_where_ankle_only_does_not(four_modes):
    assert not four_modes["cop"][1]["recovered"] and four_modes["cop"][1]["fell_at"] is not None
    for mode in ("cop+steps", "cop+cmp", "cop+steps+cmp"):
        assert four_modes[mode][1]["recovered"], mode


class _FailingMpc(SparseDcmMpc):
    """Fails on chosen calls (1-based), as an infeasible or diverged QP would."""

    def __init__(self, *a, fail_on=(), **k):
        super().__init__(*a, **k)
        self.calls, self.fail_on = 0, set(fail_on)

    def solve(self, d, state=None):
        sol = super().solve(d, state)
        self.calls += 1
        if self.calls in self.fail_on:
            sol = dc.replace(sol, ok=False, psi=np.full_like(sol.psi, np.nan))
        return sol


def _failing_tick(s, fail_on):
    return MpcTick(s, mpc_factory=lambda b: _FailingMpc.for_problem(
        b, s.mpc.weights, s.mpc.solver, fail_on=fail_on))


def test_failed_solve_uses_previous_plan_shifted(comparison):
    tick = _failing_tick(comparison, {5, 6})
    com = np.array([0.0, 0.0, 0.85, 0.0, 0.0, 0.0])
    state, outs = tick.initial_state(), []
    for k in range(8):
        state, out = tick.step(state, 0.01 * k, com)
        outs.append(out)
    assert [o.status for o in outs[:4]] == [OK] * 4
    assert outs[4].status == FALLBACK and outs[5].status == FALLBACK and outs[6].status == OK
    assert outs[5].failures == 2
    for o in outs:
        for v in (o.cop, o.cmp, o.hdot, o.dcm, o.footsteps):
            assert np.all(np.isfinite(v))
    # The fallback continues the last plan: its CoP is that plan's CoP one and two ticks later.
    assert np.linalg.norm(outs[4].cop - outs[3].cop) < 0.02


def test_time_limited_solves_never_leave_a_bad_command():
    """The real-time controller's OSQP time limit: a limit too short to converge makes
    the ticks stop early; each is accepted or falls back, and the outputs stay finite."""
    from drake_dcm.apps.bench import configure, record_states
    from drake_dcm.config.load import load_scenario
    s = configure(load_scenario("paper_comparison"), 30, 3)
    s.sim.settle_time = 0.0
    times, states = record_states(s)
    s.mpc.solver.time_limit = 1e-6          # as `controller` sets it (lcm.mpc_time_limit)
    tick = MpcTick(s)
    state, limited = tick.initial_state(), 0
    for t, x in zip(times[:40], states[:40]):
        state, out = tick.step(state, float(t), x)
        assert out.status in (OK, FALLBACK)
        for v in (out.cop, out.cmp, out.hdot, out.dcm, out.footsteps):
            assert np.all(np.isfinite(v))
        limited += "time limit" in (out.solution.osqp_status or "")
    assert limited > 0


def _admm_only(s):
    """The ADMM path alone: no active-set solves (the warm ticks' first solver)."""
    s.mpc.solver.active_set_iters = 0
    s.mpc.solver.active_set_after = 0


def _replay(tick, times, states):
    state, outs = tick.initial_state(), []
    for t, x in zip(times, states):
        state, out = tick.step(state, float(t), x)
        outs.append(out)
    return outs


def test_active_row_scaling_speeds_up_the_hard_ticks(comparison):
    """After a near-limit push (650 N backward, cop+steps+cmp) the support bounds bind over
    many samples and ADMM crawls. Scaling the active inequality rows (a larger rho where
    constraints bind) must cut the iteration-capped ticks and leave no fallback, on the
    same recorded states. Iteration counts are deterministic: this is not a timing test."""
    from drake_dcm.apps.bench import record_states
    s = dc.replace(comparison, push=dc.replace(comparison.push, force=[-650.0, 0.0]),
                   mpc=dc.replace(comparison.mpc, horizon_samples=100))
    _admm_only(s)
    s.mpc.solver.active_row_scale = 1.0
    times, states = record_states(s)
    sel = (times >= 1.1) & (times < 2.1)
    stats = {}
    for scale in (1.0, 3.0):
        s.mpc.solver.active_row_scale = scale
        outs = _replay(MpcTick(s), times[sel], states[sel])
        stats[scale] = (sum(o.iterations >= s.mpc.solver.max_iter for o in outs),
                        sum(o.status == FALLBACK for o in outs))
    assert stats[3.0][1] == 0, stats
    assert stats[3.0][0] < 0.8 * stats[1.0][0], stats


def test_admm_phases_continue_one_run():
    """The schedule's phases continue OSQP's iterate: a schedule split into two phases
    with the same relaxation and check interval gives, bit for bit, the decisions of a
    single phase (rho adaptation off: OSQP counts its interval per solve call), and the
    first phase's settings are back after every tick."""
    from drake_dcm.apps.bench import configure, record_states
    from drake_dcm.config.load import load_scenario
    from drake_dcm.config.scenario import AdmmPhase
    s = configure(load_scenario("paper_comparison"), 30, 3)
    s.push.force = [0.0, 0.0]
    times, states = record_states(s)
    _admm_only(s)
    s.mpc.solver.adaptive_rho = False
    outs = {}
    for name, schedule in (("one", [AdmmPhase(150, 5, 1.6)]),
                           ("split", [AdmmPhase(5, 5, 1.6), AdmmPhase(0, 5, 1.6)])):
        s.mpc.solver.schedule = schedule
        tick = MpcTick(s)
        state, outs[name] = tick.initial_state(), []
        for t, x in zip(times[60:160], states[60:160]):
            state, o = tick.step(state, float(t), x)
            st = tick.mpc.qp.workspace.settings
            first = schedule[0]
            assert (st.max_iter, st.check_termination, st.alpha) == (
                first.iterations, first.check_every, first.alpha)
            outs[name].append((o.iterations, *o.cop, *o.hdot, *o.footsteps.ravel()))
    one, split = np.array(outs["one"]), np.array(outs["split"])
    assert np.any(one[:, 0] > 5)                                # some ticks use phase 2
    assert np.array_equal(one, split)
