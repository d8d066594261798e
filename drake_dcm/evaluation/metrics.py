"""The summary of a reduced-model run printed by ``simulate``: the verdict
(:mod:`drake_dcm.evaluation.verdict`) and the numbers of the paper's comparison (step
adjustment, peak Hdot of eq. 7's CMP offset, CoP outside the support polygon, MPC solve
times), as JSON or as lines of text.
"""
from __future__ import annotations

import json

import numpy as np

from drake_dcm.evaluation.log import footholds_from_log
from drake_dcm.evaluation.stats import summary_stats
from drake_dcm.evaluation.verdict import capture, reached_end
from drake_dcm.model.gait import distance_outside


def summarize(log: dict, plan, s) -> dict:
    """The verdict and the summary numbers printed by ``simulate`` (``s``: the run's
    scenario, ``plan`` its FootstepPlan): recovered by :func:`reached_end` at
    ``plan_end + sim.settle_time`` and :func:`capture` in the support polygon of the
    footholds taken at the last sample."""
    fell = bool(log["fell"])
    t = log["t"]
    pos = footholds_from_log(log, plan)
    recovered = False
    if reached_end(fell, log["t_end"], float(log["plan_end"]) + s.sim.settle_time):
        recovered = capture(plan.support_polygon(t[-1], pos), log["dcm"][-1], log["com_vel"][-1],
                            s.sim.capture_tolerance, s.sim.capture_speed).captured
    adj = log["footsteps_final"][:, :2] - log["footsteps_planned"][:, :2]
    viol = 0.0
    for tk, cop in zip(log["mpc_t"], log["mpc_desired_cop"]):
        viol = max(viol, distance_outside(plan.support_polygon(tk, pos), cop))
    # (a tick that holds the last output without a solve logs a zero solve time)
    solve_s = np.asarray(log["mpc_solve_s"], dtype=float)
    solve_s = solve_s[solve_s > 0]
    peak_force = log["force"][:, :2]
    return {
        "scenario": s.name, "model": "lipm", "mode": s.mpc.mode,
        "push_N": [float(v) for v in s.push.force], "push_start_s": s.push.start,
        "push_duration_s": s.push.duration,
        "peak_push_N": float(np.max(np.linalg.norm(peak_force, axis=1))) if len(peak_force) else 0.0,
        "recovered": bool(recovered),
        "fell_at": float(log["fell_at"]) if fell else None,
        "max_step_adjustment_m": float(np.max(np.linalg.norm(adj, axis=1))) if len(adj) else 0.0,
        "peak_hdot_Nm": float(np.max(np.linalg.norm(log["hdot"], axis=1))),
        "peak_angular_momentum_Nms": float(np.max(np.linalg.norm(log["angular_momentum"], axis=1))),
        "max_cop_violation_m": float(viol),
        "mpc_solve_ms": summary_stats(solve_s, "ms"),
        "mpc_failures": int(np.sum(np.asarray(log["mpc_status"]) == 1)),
        "mpc_bad_states": int(np.sum(np.asarray(log["mpc_status"]) == 2)),
        "footsteps_final": np.round(log["footsteps_final"], 4).tolist(),
        "sim_time_s": float(log["t_end"]), "wall_time_s": float(log["wall_time"]),
    }


def human_summary(summary: dict) -> str:
    """The summary as four lines of text."""
    v = "RECOVERED" if summary["recovered"] else (
        f"FELL at t = {summary['fell_at']:.3f} s" if summary["fell_at"] is not None else "NOT CAPTURED at the end")
    ms = summary["mpc_solve_ms"]
    lines = [
        f"{summary['scenario']} [{summary['model']}, mode {summary['mode']}] push {summary['push_N']} N "
        f"at {summary['push_start_s']} s for {summary['push_duration_s']} s: {v}",
        f"  max step adjustment {100 * summary['max_step_adjustment_m']:.1f} cm, "
        f"peak Hdot {summary['peak_hdot_Nm']:.1f} N.m, max CoP violation "
        f"{1000 * summary['max_cop_violation_m']:.1f} mm",
        f"  MPC solve median {ms['median']:.2f} ms, p95 {ms['p95']:.2f} ms, max {ms['max']:.2f} ms, "
        f"failures {summary['mpc_failures']}",
        f"  simulated {summary['sim_time_s']:.2f} s in {summary['wall_time_s']:.2f} s wall",
    ]
    return "\n".join(lines)


def dumps(summary: dict) -> str:
    """The summary as one line of JSON."""
    return json.dumps(summary, separators=(",", ":"))
