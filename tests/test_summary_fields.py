"""Every number of ``simulate --json`` (both models), on logs where it is not zero: hand-built
logs whose every field is known, and reduced-model runs of the command itself (a push, an
MPC whose solves fail, an MPC whose inexact solves put the CoP off the feet)."""
import contextlib
import io
import json
import math

import numpy as np
import pytest

from drake_dcm.apps.cli import main
from drake_dcm.config.load import load_scenario
from drake_dcm.evaluation.humanoid_metrics import humanoid_summary
from drake_dcm.evaluation.metrics import summarize
from drake_dcm.model.gait import FootstepPlan

DT = 0.01


def _field(sm, key, want, **approx):
    """summary[key] is ``want`` (pytest.approx with ``approx``), or the test says which
    number of simulate --json is wrong."""
    got = sm
    for part in key.split("."):
        got = got[part]
    ok = got == pytest.approx(want, **approx) if isinstance(want, float) else got == want
    assert ok, f"simulate --json: {key} = {got!r}, the log says {want!r}"


@pytest.fixture(scope="module")
def case():
    s = load_scenario("paper_comparison")
    return s, FootstepPlan.from_scenario(s)


def _feet(plan, pos, t):
    """Left and right foot centres (x, y, 0) at t, NaN in the air, on footholds ``pos``."""
    out = np.full((2, 3), np.nan)
    for k, i in enumerate(plan.feet_on_ground(t)):
        if i is not None:
            out[k] = [pos[i][0], pos[i][1], 0.0]
    return out


def _base_log(plan, s):
    """A run that walked its plan and stood still at the end: every field zero or at rest.
    Step 0 landed 3 cm forward and 4 cm left of the plan (the MPC's final footstep)."""
    stop = plan.duration + s.sim.settle_time
    t = np.round(np.arange(0.0, stop + 1e-9, DT), 9)
    n = len(t)
    final = np.zeros((plan.n_steps, 3))
    final[:, :2] = plan.nominal[2:]
    final[0, :2] += [0.03, 0.04]
    pos = plan.nominal.copy()
    pos[2:] = final[:, :2]
    feet = np.array([_feet(plan, pos, x) for x in t])
    centre = plan.cop_reference(stop, pos)
    com = np.tile([centre[0], centre[1], 0.85], (n, 1))
    mt = t[::2]
    m = len(mt)
    planned = np.zeros_like(final)
    planned[:, :2] = plan.nominal[2:]
    return dict(
        t=t, com=com, com_vel=np.zeros((n, 3)), dcm=com.copy(),
        cop=np.array([plan.cop_reference(x, pos) for x in t]), cmp=np.zeros((n, 2)),
        hdot=np.zeros((n, 2)), angular_momentum=np.zeros((n, 2)), force=np.zeros((n, 3)),
        left_foot=feet[:, 0], right_foot=feet[:, 1],
        footsteps_planned=planned, footsteps_final=final,
        mpc_t=mt, mpc_solve_s=np.full(m, 1e-3), mpc_status=np.zeros(m),
        mpc_iterations=np.ones(m), mpc_desired_cop=np.array([plan.cop_reference(x, pos) for x in mt]),
        fell=np.array(False), fell_at=np.array(-1.0), wall_time=np.array(2.5),
        t_end=np.array(stop), plan_end=np.array(plan.duration)), pos


def _index(log, t):
    return int(np.argmin(np.abs(log["t"] - t)))


def test_lipm_summary_numbers_of_a_known_log(case):
    s, plan = case
    log, pos = _base_log(plan, s)
    # a push of (120, 160) N (200 N) over 0.1 s; smaller ones elsewhere
    i = _index(log, 1.2)
    log["force"][i:i + 10] = [120.0, 160.0, 0.0]
    log["force"][i + 20] = [0.0, 150.0, 0.0]
    # Hdot (30, -40) N.m (50) once; H (6, 8) N.m.s (10) once
    log["hdot"][_index(log, 1.3)] = [30.0, -40.0]
    log["hdot"][_index(log, 1.4)] = [20.0, 20.0]
    log["angular_momentum"][_index(log, 1.35)] = [6.0, 8.0]
    # an MPC tick in the first single support commands a CoP 12 mm outside the stance
    # foot (the right one); another 5 mm
    k = int(np.argmin(np.abs(log["mpc_t"] - 1.3)))
    stance = pos[1]
    log["mpc_desired_cop"][k] = [stance[0], stance[1] - plan.foot_half[1] - 0.012]
    log["mpc_desired_cop"][k + 3] = [stance[0] + plan.foot_half[0] + 0.005, stance[1]]
    # solve times (ms): 1, 2, ... ; three failed solves, two bad states (no solve: 0 s)
    m = len(log["mpc_t"])
    log["mpc_solve_s"] = 1e-3 * (1.0 + np.arange(m) % 5)
    log["mpc_status"][[10, 11, 40]] = 1
    log["mpc_status"][[20, 21]] = 2
    log["mpc_solve_s"][[20, 21]] = 0.0
    sm = summarize(log, plan, s)

    assert sm["recovered"] is True and sm["fell_at"] is None
    _field(sm, "peak_push_N", 200.0)
    _field(sm, "max_step_adjustment_m", 0.05)
    _field(sm, "peak_hdot_Nm", 50.0)
    _field(sm, "peak_angular_momentum_Nms", 10.0)
    _field(sm, "max_cop_violation_m", 0.012)
    _field(sm, "mpc_failures", 3)
    _field(sm, "mpc_bad_states", 2)
    solved = np.delete(log["mpc_solve_s"], [20, 21]) * 1e3
    _field(sm, "mpc_solve_ms.median", np.median(solved))
    _field(sm, "mpc_solve_ms.max", 5.0)
    _field(sm, "mpc_solve_ms.p95", np.percentile(solved, 95))
    np.testing.assert_allclose(sm["footsteps_final"], np.round(log["footsteps_final"], 4))
    _field(sm, "sim_time_s", float(log["t_end"]))
    _field(sm, "wall_time_s", 2.5)
    assert sm["push_N"] == [float(v) for v in s.push.force]
    json.loads(json.dumps(sm))                  # what simulate --json prints
    assert set(sm) == LIPM_FIELDS, f"summary fields not checked here: {set(sm) - LIPM_FIELDS}"


# the fields checked above (a new one needs its check)
LIPM_FIELDS = {
    "scenario", "model", "mode", "push_N", "push_start_s", "push_duration_s", "peak_push_N",
    "recovered", "fell_at", "max_step_adjustment_m", "peak_hdot_Nm", "peak_angular_momentum_Nms",
    "max_cop_violation_m", "mpc_solve_ms", "mpc_failures", "mpc_bad_states", "footsteps_final",
    "sim_time_s", "wall_time_s"}
HUMANOID_FIELDS = LIPM_FIELDS | {
    "final_dcm_outside_m", "final_com_speed_mps", "com_height_m",
    "peak_centroidal_angular_momentum", "realtime_factor", "realtime_factor_cpu",
    "realtime_factor_without_mpc_solve", "wbc_solve_ms", "wbc_solve_cpu_ms", "wbc_failures",
    "wbc_iterations", "touchdown_error_m", "touchdown_error_vs_last_mpc_step_m",
    "contact_patch_half_m", "measured_cop_outside_patch_m", "peak_hdot_measured_Nm",
    "angular_momentum_tracking_error_Nms", "notes"}


def _humanoid_log(plan, s):
    """:func:`_base_log` with the humanoid's keys: soles, WBC timing, the MPC's footsteps
    and planned momentum, each set to a known value."""
    log, pos = _base_log(plan, s)
    t, mt = log["t"], log["mpc_t"]
    n, m = len(t), len(mt)
    # the soles: where the feet are on the ground; in the air where they last stood
    soles = np.where(np.isfinite(np.stack([log["left_foot"], log["right_foot"]], 1)), np.stack(
        [log["left_foot"], log["right_foot"]], 1), np.nan)
    for k in range(2):
        for i in range(1, n):
            if not np.all(np.isfinite(soles[i, k])):
                soles[i, k] = soles[i - 1, k]
    # step 1 (right) lands 1 cm behind and 2 cm right of the MPC's footstep
    j = 1
    td = plan.touchdown[j]
    after = t >= td - 1e-9
    soles[after, 1, :2] = soles[after, 1, :2] + [-0.01, -0.02]
    log["right_foot"][after & np.isfinite(log["right_foot"][:, 0])] = soles[
        after & np.isfinite(log["right_foot"][:, 0]), 1]
    # the MPC's footsteps: the final ones, but step 1 moved 5 cm forward at its last tick
    # before the touchdown, after the swing's end point was frozen (retarget_until)
    steps = np.tile(log["footsteps_final"].ravel(), (m, 1))
    last = int(np.searchsorted(mt, td - 1e-9)) - 1
    steps[last, 3 * j] += 0.05
    # WBC: 100 solves of 1..4 ms, 10 of them failed (20 ms, not counted); iterations 10..
    nw = 100
    ok = np.ones(nw)
    ok[::10] = 0.0
    wbc_s = 1e-3 * (1.0 + np.arange(nw) % 4)
    wbc_s[ok < 0.5] = 0.02
    iters = 10.0 + np.arange(nw) % 7
    # the measured momentum and the MPC's planned H: an error of 5 N.m.s over 30 samples
    L = np.zeros((n, 3))
    L[:, 2] = 0.5
    hdes = np.zeros((m, 2))
    k0 = int(np.searchsorted(mt, 2.0))
    hdes[k0:k0 + 15] = [3.0, 4.0]                 # held 2 log samples per tick
    L[_index(log, 4.0)] = [2.0, 3.0, 6.0]          # peak |L| = 7
    hm = np.zeros((n, 3))
    hm[_index(log, 3.0)] = [3.0, 4.0, 100.0]       # measured Hdot, xy norm 5
    # the measured CoP 2 cm outside the feet once
    i = _index(log, 1.3)
    log["cop"][i] = [pos[1][0], pos[1][1] - plan.foot_half[1] - 0.02]
    # the end: DCM 1 cm outside the feet, CoM at 0.05 m/s
    edge = max(soles[-1, 0, 1], soles[-1, 1, 1]) + plan.foot_half[1]
    log["dcm"][-1, 1] = edge + 0.01
    log["com_vel"][-1] = [0.03, 0.04, 0.0]
    log.update(
        left_sole=soles[:, 0], right_sole=soles[:, 1], mpc_footsteps=steps,
        angular_momentum=L, mpc_desired_h=hdes, hdot_measured=hm,
        wbc_solve_s=wbc_s, wbc_ok=ok, wbc_iterations=iters, wbc_cpu_s=0.5 * wbc_s[ok > 0.5],
        wbc_failures=np.array(10.0), realtime_factor=np.array(0.4), cpu_time=np.array(8.0),
        wall_time=np.array(10.0), t_stop=log["t_end"].copy(),
        retarget_until=np.array(0.8))
    log["mpc_solve_s"] = np.full(m, 2e-3)
    return log, pos, dict(hdes=hdes, L=L, k0=k0)


def test_humanoid_summary_numbers_of_a_known_log(case):
    s, plan = case
    log, pos, known = _humanoid_log(plan, s)
    sm = humanoid_summary(log, plan, s, notes=["a note"])
    v = s.humanoid.verdict
    assert sm["model"] == "humanoid"
    _field(sm, "final_dcm_outside_m", 0.01)
    _field(sm, "final_com_speed_mps", 0.05)
    assert sm["recovered"] is (0.01 <= v.capture_tolerance and 0.05 <= v.capture_speed)
    assert sm["com_height_m"] == s.height.com_height
    _field(sm, "peak_centroidal_angular_momentum", 7.0)
    _field(sm, "realtime_factor", 0.4)
    t_end = float(log["t_end"])
    _field(sm, "realtime_factor_cpu", t_end / 8.0)
    _field(sm, "realtime_factor_without_mpc_solve",
           t_end / (10.0 - float(np.sum(log["mpc_solve_s"]))))
    good = log["wbc_ok"] > 0.5
    w = sm["wbc_solve_ms"]
    assert w["max"] == pytest.approx(4.0), "a failed WBC solve is counted in wbc_solve_ms"
    _field(sm, "wbc_solve_ms.median", float(np.median(1e3 * log["wbc_solve_s"][good])))
    _field(sm, "wbc_solve_cpu_ms.max", 2.0)
    _field(sm, "wbc_failures", 10)
    _field(sm, "wbc_iterations.max", log["wbc_iterations"][good].max())
    _field(sm, "wbc_iterations.median", np.median(log["wbc_iterations"][good]))
    # step 1 landed (-1, -2) cm off the MPC's footstep of its commit time, and 5 cm more
    # behind the one of its last tick
    td = sm["touchdown_error_m"]
    assert td[1] == pytest.approx(round(math.hypot(0.01, 0.02), 4))
    assert td[0] == pytest.approx(0.0, abs=1e-9) and td[2] == pytest.approx(0.0, abs=1e-9)
    last = sm["touchdown_error_vs_last_mpc_step_m"]
    assert last[1] == pytest.approx(round(math.hypot(0.06, 0.02), 4))
    # re-targeted until the touchdown (the default), the commit is the last tick
    assert s.humanoid.swing.retarget_until == 1.0
    full = humanoid_summary(dict(log, retarget_until=np.array(1.0)), plan, s)
    assert full["touchdown_error_m"][1] == pytest.approx(last[1])
    assert sm["contact_patch_half_m"] == [float(x) for x in plan.foot_half]
    _field(sm, "measured_cop_outside_patch_m.max", 0.02)
    _field(sm, "peak_hdot_measured_Nm", 5.0)
    h = sm["angular_momentum_tracking_error_Nms"]
    k = np.clip(np.searchsorted(log["mpc_t"], log["t"], side="right") - 1, 0, None)
    e = np.linalg.norm(known["L"][:, :2] - known["hdes"][k], axis=1)
    assert h["max"] == pytest.approx(5.0) and h["peak_desired"] == pytest.approx(5.0)
    assert h["rms"] == pytest.approx(float(np.sqrt(np.mean(e ** 2))))
    assert 0.0 < h["rms"] < 5.0
    assert sm["notes"] == ["a note"]
    # and the reduced-model numbers the humanoid summary shares
    _field(sm, "max_step_adjustment_m", 0.05)
    json.loads(json.dumps(sm))
    assert set(sm) == HUMANOID_FIELDS, f"fields not checked here: {set(sm) - HUMANOID_FIELDS}"


def _simulate(tmp_path, *settings, push="0,300"):
    """``drake-dcm simulate paper_comparison --json --log`` (a short settle time and horizon):
    the JSON summary and the log it wrote."""
    argv = ["simulate", "paper_comparison", "--json", "--push", push,
            "--log", str(tmp_path / "run.npz"), "--set", "mpc.horizon_samples=50",
            "--set", "sim.settle_time=0.8"]
    for x in settings:
        argv += ["--set", x]
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(argv) == 0
    return json.loads(out.getvalue()), dict(np.load(tmp_path / "run.npz"))


def test_simulate_json_of_a_pushed_run(tmp_path):
    sm, log = _simulate(tmp_path)
    assert sm["model"] == "lipm" and sm["recovered"] is True
    _field(sm, "peak_push_N", 300.0)
    assert sm["max_step_adjustment_m"] > 0.005
    adj = np.linalg.norm(log["footsteps_final"][:, :2] - log["footsteps_planned"][:, :2], axis=1)
    _field(sm, "max_step_adjustment_m", adj.max())
    assert sm["peak_hdot_Nm"] > 30.0
    assert sm["peak_hdot_Nm"] <= math.hypot(90.0, 90.0)
    assert sm["peak_angular_momentum_Nms"] > 1.0
    assert sm["peak_angular_momentum_Nms"] <= math.hypot(12.0, 12.0) + 1e-9
    ms = sm["mpc_solve_ms"]
    assert 0.0 < ms["median"] <= ms["p95"] <= ms["p99"] <= ms["max"]
    assert sm["mpc_failures"] == 0 and sm["mpc_bad_states"] == 0
    assert sm["max_cop_violation_m"] < 1e-6
    _field(sm, "sim_time_s", float(log["plan_end"]) + 0.8)


def test_simulate_json_counts_failed_solves(tmp_path):
    """ADMM alone with 5 iterations and a strict acceptance: most ticks fail (the previous
    plan is used); the summary counts them as the log's statuses do."""
    sm, log = _simulate(tmp_path, "mpc.solver.active_set_iters=0",
                        "mpc.solver.active_set_after=0", "mpc.solver.max_iter=5",
                        "mpc.solver.streak_iter=5", "mpc.solver.accept_prim=1e-9")
    failed = int(np.sum(log["mpc_status"] == 1))
    assert failed > 10 and sm["mpc_failures"] == failed
    _field(sm, "mpc_bad_states", 0)


def test_simulate_json_reports_the_cop_off_the_feet(tmp_path):
    """Three ADMM iterations accepted whatever their residuals: the commanded CoP leaves
    the support polygon, and max_cop_violation_m says by how much."""
    from drake_dcm.model.gait import distance_outside
    sm, log = _simulate(tmp_path, "mpc.solver.active_set_iters=0",
                        "mpc.solver.active_set_after=0", "mpc.solver.max_iter=3",
                        "mpc.solver.streak_iter=3", "mpc.solver.accept_prim=100",
                        "mpc.solver.accept_dual=1e9",
                        "mpc.solver.schedule=[{iterations: 3, check_every: 3, alpha: 1.6}]")
    s = load_scenario("paper_comparison")
    plan = FootstepPlan.from_scenario(s)
    pos = plan.nominal.copy()
    pos[2:] = log["footsteps_final"][:, :2]
    viol = max(distance_outside(plan.support_polygon(t, pos), c)
               for t, c in zip(log["mpc_t"], log["mpc_desired_cop"]))
    assert viol > 1e-3
    _field(sm, "max_cop_violation_m", viol)
