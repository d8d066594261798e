"""The push-recovery sweep: bisection, gaps, resume, Dask and bad input."""
import json
import time

import pytest

import drake_dcm.apps.sweep as sw
from drake_dcm.apps.cli import main
from drake_dcm.config.load import load_scenario


def _stub(threshold, holes=()):
    calls = []

    def run_case(s, model, case):
        calls.append(case.force)
        ok = case.force <= threshold and case.force not in holes
        return dict(mode=case.mode, direction=case.direction, start=case.start, force=case.force,
                    recovered=ok, fell_at=None if ok else 2.0, wall_s=0.0)
    return run_case, calls


@pytest.fixture
def scenario():
    return load_scenario("paper_comparison")


def _sweep(s, out=None, done=None, modes=("cop+steps",), dirs=("fwd",)):
    return sw.Sweep(s, "lipm", list(modes), list(dirs), [s.push.start], 5.0, 600.0, out,
                    sw.SerialRunner(), done=done, progress=False)


def test_bisection_finds_known_threshold(monkeypatch, scenario):
    stub, calls = _stub(237.0)
    monkeypatch.setattr(sw, "run_case", stub)
    table = _sweep(scenario).search()
    r = table["cop+steps"]["fwd"][f"{scenario.push.start:.3f}"]
    assert r["max_force_N"] == 235.0 and r["gaps_N"] == []
    assert 240.0 in calls and 235.0 in calls       # the bracket of the threshold was simulated
    assert sorted(set(calls)) == sorted(calls)      # no case simulated twice
    assert all(f in calls for f in range(5, 235, 5))  # every grid force below was checked
    assert r["capturability_limit_N"] > 0 and r["ratio"] == pytest.approx(235.0 / r["capturability_limit_N"])


def test_non_monotone_recovery_is_reported_as_a_gap(monkeypatch, scenario):
    stub, _ = _stub(300.0, holes=(100.0, 150.0))
    monkeypatch.setattr(sw, "run_case", stub)
    r = _sweep(scenario).search()["cop+steps"]["fwd"][f"{scenario.push.start:.3f}"]
    assert r["max_force_N"] == 300.0 and r["gaps_N"] == [100.0, 150.0]


def test_results_written_as_cases_finish_and_resume_skips_them(monkeypatch, scenario, tmp_path):
    out = tmp_path / "results.json"
    stub, calls = _stub(237.0)
    monkeypatch.setattr(sw, "run_case", stub)
    first = _sweep(scenario, out).search()
    doc = json.loads(out.read_text())
    assert len(doc["cases"]) == len(calls) and "table" not in doc   # table only at the end
    done = sw.load_resume(str(out), scenario, "lipm")
    stub2, calls2 = _stub(237.0)
    monkeypatch.setattr(sw, "run_case", stub2)
    again = _sweep(scenario, out, done=done).search()
    assert calls2 == [] and again == first
    # An interrupted sweep keeps its cases: drop half, resume, only those are re-run.
    doc["cases"] = doc["cases"][: len(doc["cases"]) // 2]
    out.write_text(json.dumps(doc))
    stub3, calls3 = _stub(237.0)
    monkeypatch.setattr(sw, "run_case", stub3)
    assert _sweep(scenario, out, done=sw.load_resume(str(out), scenario, "lipm")).search() == first
    assert 0 < len(calls3) < len(calls)


def test_jobs_hold_one_mode_and_start_and_every_case_once():
    cases = [sw.Case(m, d, st, f) for m in ("cop", "cop+cmp") for d in ("fwd", "left")
             for st in (1.1, 1.3) for f in range(5, 105, 5)]
    jobs = sw.make_jobs(cases, 8)
    assert sorted(c.key for j in jobs for c in j) == sorted(c.key for c in cases)
    assert all(len({(c.mode, c.start) for c in j}) == 1 and len(j) <= 8 for j in jobs)


@pytest.mark.parametrize("argv,message", [
    (["--modes", "cop,hip"], "--modes: unknown value 'hip'"),
    (["--directions", "up"], "--directions: unknown value 'up'"),
    (["--tol", "0"], "--tol: must be > 0"),
    (["--tol", "-5"], "--tol: must be > 0"),
])
def test_bad_sweep_options(capsys, argv, message):
    assert main(["sweep", "paper_comparison"] + argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err


def test_corrupt_resume_file(capsys, tmp_path):
    bad = tmp_path / "r.json"
    bad.write_text('{"cases": [ {"mode": "cop"')
    before = bad.read_text()
    assert main(["sweep", "paper_comparison", "--resume", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--resume" in err[0]
    assert bad.read_text() == before                 # nothing overwritten


def test_unreachable_dask_fails_fast_and_writes_nothing(capsys, tmp_path):
    out = tmp_path / "out.json"
    t0 = time.monotonic()
    code = main(["sweep", "paper_comparison", "--dask", "tcp://127.0.0.1:9", "--out", str(out)])
    assert code == 2 and time.monotonic() - t0 < 15
    assert "--dask" in capsys.readouterr().err and not out.exists()


def test_dask_local_cluster_gives_the_local_table(scenario):
    from distributed import LocalCluster
    s = scenario
    s.sim.settle_time = 0.5
    s.mpc.horizon_samples = 30
    kw = dict(modes=("cop+steps+cmp",), dirs=("left",))

    def sweep(runner):
        x = sw.Sweep(s, "lipm", list(kw["modes"]), list(kw["dirs"]), [s.push.start], 150.0, 900.0,
                     None, runner, progress=False)
        return x.search()
    local = sweep(sw.SerialRunner())
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as c:
        remote = sweep(sw.DaskRunner(c.scheduler_address))
    assert remote == local
    assert local["cop+steps+cmp"]["left"][f"{s.push.start:.3f}"]["max_force_N"] >= 300.0


def test_early_capture_stop_gives_the_full_run_verdict(scenario):
    """The sweep's lean run stops once the DCM is inside the final support polygon; on
    cases at the edge of recovery it must give the verdict of the run to the end."""
    from drake_dcm.simulation.lipm import run_lipm_verdict
    # cop+steps+cmp 380 N toward the stance side falls at 3.55 s, after the first capture
    # check (at the last touchdown, 3.2 s): the rule must not call it captured. (Such
    # edge cases change with any change of the MPC's numerics: pick another from a sweep.)
    cases = [("cop+steps+cmp", "fwd", 600.0), ("cop+steps+cmp", "fwd", 700.0),
             ("cop", "left", 240.0), ("cop+cmp", "right", 350.0), ("cop+steps+cmp", "right", 380.0)]
    early_stops, falls = 0, 0
    for mode, d, f in cases:
        sc = sw.case_scenario(scenario, sw.Case(mode, d, scenario.push.start, f))
        a, b = run_lipm_verdict(sc, early_stop=True), run_lipm_verdict(sc, early_stop=False)
        assert (a["recovered"], a["fell_at"]) == (b["recovered"], b["fell_at"]), (mode, d, f, a, b)
        early_stops += a["stopped_early"]
        falls += a["fell_at"] is not None
        if a["stopped_early"]:
            assert a["t_end"] < b["t_end"] - 1.0
    assert early_stops >= 2 and falls >= 2


def _restored_and_full(s, cases):
    """Each case through one SharedPrefix (continued from a copy of the pre-push state)
    and as a full run; and the MPC failures of the restored runs."""
    from drake_dcm.simulation.lipm import SharedPrefix, run_lipm_verdict
    prefix = SharedPrefix()
    pairs, failures = [], 0
    for c in cases:
        sc = sw.case_scenario(s, c)
        pairs.append((prefix.verdict(sc), run_lipm_verdict(sc)))
        run = next(reversed(prefix.prefixes.values()))[0]
        ctx = run.controller.GetMyContextFromRoot(run.sim.get_context())
        failures += run.controller.mpc_state(ctx).failures
    for c, (restored, full) in zip(cases, pairs):
        assert restored == full, (c, restored, full)
    return pairs, failures


def test_prefix_restored_verdicts_equal_full_runs(scenario):
    """Cases around the recovery threshold of a cell (and one that falls late, and one
    of another mode) give, continued from a shared pre-push simulation, exactly the
    verdict of their full run: recovered, fell_at, t_end. Then again with the active-set
    solves off and capped ADMM iterates refused, so that ticks fall back and the next
    ones restart ADMM from the last good solution with the failure streak's cap (state a
    restored context must carry too)."""
    st = scenario.push.start
    cases = [sw.Case("cop+steps+cmp", "fwd", st, f) for f in (620.0, 630.0, 635.0, 645.0)]
    cases += [sw.Case("cop+steps+cmp", "back", st, 0.0), sw.Case("cop+steps+cmp", "fwd", st, 0.0),
              sw.Case("cop+steps", "fwd", st, 525.0)]
    pairs, _ = _restored_and_full(scenario, cases)
    edge = [full for _, full in pairs[:4]]
    assert any(v["recovered"] for v in edge) and any(v["fell_at"] for v in edge)
    solver = scenario.mpc.solver
    solver.active_set_iters, solver.active_set_after, solver.accept_prim = 0, 0, 1e-5
    _, failures = _restored_and_full(scenario, [sw.Case("cop+steps+cmp", "back", st, f)
                                                for f in (600.0, 500.0, 650.0)])
    assert failures > 0
