"""Run logs (the ``.npz`` keys), the recovered/fell verdict and the summary numbers.

Log keys (n plant samples, k footsteps, M MPC ticks):
    t (n), com (n,3), com_vel (n,3), dcm (n,3) measured xi = x + xdot/omega,
    cop (n,2), cmp (n,2), hdot (n,2) applied, angular_momentum (n,2) upper-body H,
    force (n,3) push, omega (n), left_foot, right_foot (n,3) foot centres (NaN in the air),
    foot_half_size (2) of the contact surface, sole_half_size (2), footsteps_planned, footsteps_final (k,3), mass,
    mpc_t (M), mpc_solve_s (M), mpc_status (M), mpc_iterations (M),
    mpc_desired_dcm (M,3), mpc_desired_cop (M,2), mpc_desired_cmp (M,2), mpc_desired_hdot (M,2)
"""
from __future__ import annotations

import json

import numpy as np

from drake_dcm.model.gait import distance_outside


def make_log(run: dict) -> dict:
    L = run["logs"]
    plan, height, s = run["plan"], run["height"], run["scenario"]
    com_log = L["com_state"]
    t = com_log.sample_times()
    cs = com_log.data().T
    omega = np.asarray(height.omega(t), dtype=float)
    dcm = cs[:, :3] + cs[:, 3:] / omega[:, None]
    feet = L["feet"].data().T
    mpc_t = L["mpc_status"].sample_times()
    status = L["mpc_status"].data().T
    final = L["mpc_footsteps"].data().T[-1].reshape(-1, 3) if plan.n_steps else np.zeros((0, 3))
    planned = np.zeros((plan.n_steps, 3))
    planned[:, :2] = plan.nominal[2:]
    planned[:, 2] = height.ground
    fallen = L["fallen"].data().T[-1]
    return dict(
        t=t, com=cs[:, :3], com_vel=cs[:, 3:], dcm=dcm,
        cop=L["cop"].data().T, cmp=L["cmp"].data().T, hdot=L["hdot"].data().T,
        angular_momentum=L["angular_momentum"].data().T, force=L["force"].data().T,
        omega=omega, left_foot=feet[:, :3], right_foot=feet[:, 3:],
        foot_half_size=plan.foot_half.copy(),
        sole_half_size=np.array([0.5 * s.robot.foot_length, 0.5 * s.robot.foot_width]),
        footsteps_planned=planned,
        footsteps_final=final, mass=np.array(s.robot.mass),
        mpc_t=mpc_t, mpc_solve_s=status[:, 1], mpc_status=status[:, 0],
        mpc_iterations=status[:, 2],
        mpc_desired_dcm=L["mpc_desired_dcm"].data().T, mpc_desired_cop=L["mpc_desired_cop"].data().T,
        mpc_desired_cmp=L["mpc_desired_cmp"].data().T,
        mpc_desired_hdot=L["mpc_desired_hdot"].data().T,
        fell=np.array(fallen[0] > 0.5), fell_at=np.array(fallen[1]),
        wall_time=np.array(run["wall_time"]), t_end=np.array(run["t_end"]),
        plan_end=np.array(plan.duration),
    )


def footholds_from_log(log: dict, plan) -> np.ndarray:
    pos = plan.nominal.copy()
    pos[2:] = log["footsteps_final"][:, :2]
    return pos


def summarize(log: dict, plan, s) -> dict:
    """The verdict and the summary numbers printed by ``simulate``."""
    fell = bool(log["fell"])
    t = log["t"]
    pos = footholds_from_log(log, plan)
    recovered = False
    if not fell and float(log["t_end"]) >= float(log["plan_end"]) + s.sim.settle_time - 1e-6:
        poly = plan.support_polygon(t[-1], pos)
        dcm_out = distance_outside(poly, log["dcm"][-1])
        speed = float(np.linalg.norm(log["com_vel"][-1, :2]))
        recovered = dcm_out <= s.sim.capture_tolerance and speed <= s.sim.capture_speed
    adj = log["footsteps_final"][:, :2] - log["footsteps_planned"][:, :2]
    viol = 0.0
    for tk, cop in zip(log["mpc_t"], log["mpc_desired_cop"]):
        viol = max(viol, distance_outside(plan.support_polygon(tk, pos), cop))
    solve_ms = 1e3 * np.asarray(log["mpc_solve_s"])
    solve_ms = solve_ms[solve_ms > 0] if np.any(solve_ms > 0) else np.zeros(1)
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
        "mpc_solve_ms": {"median": float(np.median(solve_ms)), "p95": float(np.percentile(solve_ms, 95)),
                         "max": float(np.max(solve_ms))},
        "mpc_failures": int(np.sum(np.asarray(log["mpc_status"]) == 1)),
        "mpc_bad_states": int(np.sum(np.asarray(log["mpc_status"]) == 2)),
        "footsteps_final": np.round(log["footsteps_final"], 4).tolist(),
        "sim_time_s": float(log["t_end"]), "wall_time_s": float(log["wall_time"]),
    }


def human_summary(summary: dict) -> str:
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


def save_log(path: str, log: dict) -> None:
    np.savez_compressed(path, **{k: np.asarray(v) for k, v in log.items()})


def dumps(summary: dict) -> str:
    return json.dumps(summary, separators=(",", ":"))
