"""The MPC's math and its four control authorities."""
import dataclasses as dc

import numpy as np
import pytest

from drake_dcm.simulation.lipm import run_lipm
from drake_dcm.model.dynamics import COP, HD, H, XI, X
from drake_dcm.mpc.sparse_qp import SparseDcmMpc
from drake_dcm.evaluation.results import make_log, summarize
from drake_dcm.mpc.tick import FALLBACK, OK, MpcTick


def test_terminal_equalities_hold(comparison):
    comparison.mpc.terminal = "hard"
    tick = MpcTick(comparison)
    com = np.array([0.02, -0.03, 0.85, 0.1, -0.05, 0.0])
    tick.step(1.2, com)
    sol = tick.last
    assert sol.ok
    end = sol.psi[:, -1]
    assert np.allclose(end[:, COP], end[:, XI], atol=1e-4)
    assert np.allclose(end[:, COP], end[:, X], atol=1e-4)
    assert np.allclose(end[:, HD], 0.0, atol=1e-6) and np.allclose(end[:, H], 0.0, atol=1e-6)


def test_soft_terminal_is_close_when_feasible(comparison):
    tick = MpcTick(comparison)
    tick.step(1.2, np.array([0.02, -0.03, 0.85, 0.1, -0.05, 0.0]))
    end = tick.last.psi[:, -1]
    assert np.allclose(end[:, COP], end[:, XI], atol=2e-3)


def test_planned_cop_inside_support_at_every_sample(comparison):
    tick = MpcTick(comparison)
    tick.step(1.3, np.array([0.05, -0.06, 0.85, 0.4, 0.1, 0.0]))
    sol = tick.last
    pos = tick.footholds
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
    """Fails on chosen calls, as an infeasible or diverged QP would."""
    fail_on = {5, 6}

    def __init__(self, *a, **k):
        super().__init__(*a, **k)
        self.calls = 0

    def solve(self, d):
        sol = super().solve(d)
        self.calls += 1
        if self.calls in self.fail_on:
            sol.ok = False
            sol.psi[:] = np.nan
        return sol


def test_failed_solve_uses_previous_plan_shifted(comparison):
    def factory():
        return _FailingMpc(tick.builder.N, tick.builder.m, tick.builder.Tk, comparison.mpc.weights,
                           tick.builder.mg, comparison.mpc.solver.eps)

    tick = MpcTick(comparison, mpc_factory=lambda: None)
    tick.mpc = factory()
    com = np.array([0.0, 0.0, 0.85, 0.0, 0.0, 0.0])
    outs = [tick.step(0.01 * k, com) for k in range(8)]
    assert [o.status for o in outs[:4]] == [OK] * 4
    assert outs[4].status == FALLBACK and outs[5].status == FALLBACK and outs[6].status == OK
    assert outs[5].failures == 2
    for o in outs:
        for v in (o.cop, o.cmp, o.hdot, o.dcm, o.footsteps):
            assert np.all(np.isfinite(v))
    # The fallback continues the last plan: its CoP is that plan's CoP one and two ticks later.
    assert np.linalg.norm(outs[4].cop - outs[3].cop) < 0.02


def test_time_limited_solves_never_leave_a_bad_command(monkeypatch):
    """The real-time controller's OSQP time limit: a limit too short to converge makes
    the ticks stop early; each is accepted or falls back, and the outputs stay finite."""
    from drake_dcm.apps.bench import configure, record_states
    from drake_dcm.mpc.sparse_qp import SparseDcmMpc
    from drake_dcm.config.load import load_scenario
    from drake_dcm.mpc.tick import FALLBACK, OK, MpcTick
    s = configure(load_scenario("paper_comparison"), 30, 3)
    s.sim.settle_time = 0.0
    times, states = record_states(s)
    monkeypatch.setattr(SparseDcmMpc, "TIME_LIMIT", 1e-6)   # as `controller` sets it
    tick = MpcTick(s)
    limited = 0
    for t, x in zip(times[:40], states[:40]):
        out = tick.step(float(t), x)
        assert out.status in (OK, FALLBACK)
        for v in (out.cop, out.cmp, out.hdot, out.dcm, out.footsteps):
            assert np.all(np.isfinite(v))
        limited += "time limit" in tick.mpc.last_info.status
    assert limited > 0


def _admm_only(monkeypatch):
    """The ADMM path alone: no active-set solves (the warm ticks' first solver)."""
    monkeypatch.setattr(SparseDcmMpc, "ACTIVE_SET_ITERS", 0)
    monkeypatch.setattr(SparseDcmMpc, "ACTIVE_SET_AFTER", 0)


def test_active_row_scaling_speeds_up_the_hard_ticks(comparison, monkeypatch):
    """After a near-limit push (650 N backward, cop+steps+cmp) the support bounds bind over
    many samples and ADMM crawls. Scaling the active inequality rows (a larger rho where
    constraints bind) must cut the iteration-capped ticks and leave no fallback, on the
    same recorded states. Iteration counts are deterministic: this is not a timing test."""
    from drake_dcm.apps.bench import record_states
    s = dc.replace(comparison, push=dc.replace(comparison.push, force=[-650.0, 0.0]),
                   mpc=dc.replace(comparison.mpc, horizon_samples=100))
    _admm_only(monkeypatch)
    monkeypatch.setattr(SparseDcmMpc, "ACTIVE_ROW_SCALE", 1.0)
    times, states = record_states(s)
    sel = (times >= 1.1) & (times < 2.1)
    stats = {}
    for scale in (1.0, 3.0):
        monkeypatch.setattr(SparseDcmMpc, "ACTIVE_ROW_SCALE", scale)
        tick = MpcTick(s)
        outs = [tick.step(float(t), x) for t, x in zip(times[sel], states[sel])]
        stats[scale] = (sum(o.iterations >= tick.mpc.max_iter for o in outs),
                        sum(o.status == FALLBACK for o in outs))
    assert stats[3.0][1] == 0, stats
    assert stats[3.0][0] < 0.8 * stats[1.0][0], stats


def test_admm_phases_continue_one_run(monkeypatch):
    """SCHEDULE's phases continue OSQP's iterate: a schedule split into two phases with
    the same relaxation and check interval gives, bit for bit, the decisions of a single
    phase (rho adaptation off: OSQP counts its interval per solve call), and the first
    phase's settings are back after every tick."""
    from drake_dcm.apps.bench import configure, record_states
    from drake_dcm.config.load import load_scenario
    s = configure(load_scenario("paper_comparison"), 30, 3)
    s.push.force = [0.0, 0.0]
    times, states = record_states(s)
    _admm_only(monkeypatch)
    monkeypatch.setattr(SparseDcmMpc, "OSQP_SETTINGS", {"adaptive_rho": False})
    outs = {}
    for name, schedule in (("one", ((150, 5, 1.6),)), ("split", ((5, 5, 1.6), (None, 5, 1.6)))):
        monkeypatch.setattr(SparseDcmMpc, "SCHEDULE", schedule)
        tick = MpcTick(s)
        outs[name] = []
        for t, x in zip(times[60:160], states[60:160]):
            o = tick.step(float(t), x)
            st = tick.mpc.workspace.settings
            assert (st.max_iter, st.check_termination, st.alpha) == schedule[0]
            outs[name].append((o.iterations, *o.cop, *o.hdot, *o.footsteps.ravel()))
    one, split = np.array(outs["one"]), np.array(outs["split"])
    assert np.any(one[:, 0] > 5)                                # some ticks use phase 2
    assert np.array_equal(one, split)
