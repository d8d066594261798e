"""The humanoid's verdict and summary numbers, from its log."""
from __future__ import annotations

import numpy as np

from drake_dcm.config.scenario import Scenario
from drake_dcm.evaluation.stats import summary_stats
from drake_dcm.evaluation.verdict import capture, reached_end
from drake_dcm.model.gait import convex_hull, distance_outside, foot_corners


def soles_polygon(plan, left_sole, right_sole) -> np.ndarray:
    """The support polygon of both soles (foot_half of the plan), counter-clockwise."""
    return convex_hull(np.concatenate([foot_corners(np.asarray(f)[:2], plan.foot_half)
                                       for f in (left_sole, right_sole)]))


def captured(plan, left_sole, right_sole, dcm, com_vel, verdict) -> tuple[bool, float, float]:
    """The end-of-run verdict: (captured, DCM distance outside the two feet's support
    polygon (foot_half of the plan), horizontal CoM speed); ``verdict``:
    :class:`~drake_dcm.config.humanoid.HumanoidVerdict`."""
    c = capture(soles_polygon(plan, left_sole, right_sole), np.asarray(dcm)[:2], com_vel,
                verdict.capture_tolerance, verdict.capture_speed)
    return c.captured, c.dcm_outside, c.speed


def touchdown_errors(log: dict, plan, commit: float | None = None) -> np.ndarray:
    """Per footstep: horizontal distance between the measured sole centre in the middle
    of the following double support and the MPC's footstep at its last tick before
    the touchdown (``commit`` None) or before ``liftoff + commit * ssp`` (the swing
    end point is frozen at that phase); NaN if not reached. The touchdowns are the
    timeline walked (the log's ``liftoff``, ``touchdown``; else the plan's)."""
    t = log["t"]
    lo, td = log.get("liftoff", plan.liftoff), log.get("touchdown", plan.touchdown)
    out = np.full(plan.n_steps, np.nan)
    mt = log["mpc_t"]
    for j in range(plan.n_steps):
        tq = td[j] + 0.5 * plan.middle_dsp
        if tq > t[-1]:
            continue
        i = min(int(np.searchsorted(t, tq)), len(t) - 1)
        side = plan.sides[2 + j]
        sole = (log["left_sole"] if side == "left" else log["right_sole"])[i]
        t_ref = td[j] if commit is None else lo[j] + commit * (td[j] - lo[j])
        k = max(int(np.searchsorted(mt, t_ref - 1e-9)) - 1, 0)
        target = log["mpc_footsteps"][k].reshape(-1, 3)[j]
        out[j] = float(np.linalg.norm(sole[:2] - target[:2]))
    return out


def measured_cop_outside(log: dict, plan) -> np.ndarray:
    """Per log sample with a foot on the ground: distance of the measured CoP outside
    the hull of the contact patches (``plan.foot_half``: gait.contact_size, or the
    sole) centred under the feet in contact."""
    out = []
    for cop, lf, rf in zip(log["cop"], log["left_foot"], log["right_foot"]):
        feet = [f for f in (lf, rf) if np.all(np.isfinite(f))]
        if not feet:
            continue
        corners = np.concatenate([foot_corners(f[:2], plan.foot_half) for f in feet])
        out.append(distance_outside(convex_hull(corners), cop))
    return np.asarray(out)


def h_tracking_error(log: dict) -> dict | None:
    """|L_xy - H_des| over the run [N m s]: the measured centroidal angular momentum
    (x, y) against the MPC's planned ``desired_h`` (held between MPC ticks); None
    without the MPC's desired_h in the log."""
    if "mpc_desired_h" not in log or not len(log["mpc_desired_h"]):
        return None
    mt, hd = np.asarray(log["mpc_t"]), np.asarray(log["mpc_desired_h"])
    k = np.clip(np.searchsorted(mt, np.asarray(log["t"]), side="right") - 1, 0, len(mt) - 1)
    e = np.linalg.norm(np.asarray(log["angular_momentum"])[:, :2] - hd[k], axis=1)
    return {"rms": float(np.sqrt(np.mean(e ** 2))), "max": float(np.max(e)),
            "peak_desired": float(np.max(np.linalg.norm(hd, axis=1)))}


def humanoid_summary(log: dict, plan, s: Scenario, notes=()) -> dict:
    from drake_dcm.evaluation.metrics import summarize
    sm = summarize(log, plan, s)
    fell = bool(log["fell"])
    recovered = False
    dcm_out = speed = None
    if reached_end(fell, log["t_end"], log["t_stop"]):
        recovered, dcm_out, speed = captured(plan, log["left_sole"][-1], log["right_sole"][-1],
                                             log["dcm"][-1], log["com_vel"][-1],
                                             s.humanoid.verdict)
    cop_out = measured_cop_outside(log, plan)
    ok = np.asarray(log["wbc_ok"]) > 0.5
    iters = log.get("wbc_iterations")          # OSQP iterations per WBC tick
    td = touchdown_errors(log, plan, commit=float(log.get("retarget_until", 1.0)))
    td_last = touchdown_errors(log, plan)
    sm.update({
        "model": "humanoid", "recovered": bool(recovered),
        "fell_at": float(log["fell_at"]) if fell else None,
        "final_dcm_outside_m": dcm_out, "final_com_speed_mps": speed,
        "com_height_m": s.height.com_height,
        "peak_centroidal_angular_momentum": float(np.max(np.linalg.norm(
            log["angular_momentum"], axis=1))),
        "realtime_factor": float(log["realtime_factor"]),
        # on process CPU time (insensitive to other processes sharing the cores)
        "realtime_factor_cpu": float(log["t_end"]) / max(float(log.get("cpu_time", np.nan)), 1e-9),
        # the same with the MPC's solve time taken out (the MPC is tuned elsewhere)
        "realtime_factor_without_mpc_solve": float(log["t_end"]) / max(
            float(log["wall_time"]) - float(np.sum(log["mpc_solve_s"])), 1e-9),
        "wbc_solve_ms": summary_stats(np.asarray(log["wbc_solve_s"])[ok], "ms"),
        "wbc_solve_cpu_ms": summary_stats(log.get("wbc_cpu_s", np.zeros(0)), "ms"),
        "wbc_failures": int(log["wbc_failures"]),
        "wbc_iterations": None if iters is None else summary_stats(np.asarray(iters)[ok]),
        "touchdown_error_m": [None if not np.isfinite(e) else round(float(e), 4) for e in td],
        "touchdown_error_vs_last_mpc_step_m": [None if not np.isfinite(e) else round(float(e), 4)
                                               for e in td_last],
        "contact_patch_half_m": [float(v) for v in plan.foot_half],
        "measured_cop_outside_patch_m": summary_stats(cop_out),
        "peak_hdot_measured_Nm": float(np.max(np.linalg.norm(log["hdot_measured"][:, :2], axis=1))),
        "angular_momentum_tracking_error_Nms": h_tracking_error(log),
        "notes": list(notes),
    })
    return sm
