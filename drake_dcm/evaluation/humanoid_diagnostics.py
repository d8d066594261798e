"""Why a humanoid run went wrong: the numbers to read before changing a gain.

:func:`diagnose` reads a humanoid log (``simulate --model humanoid --log``, the keys of
:mod:`drake_dcm.evaluation.humanoid_log`) and the robot's model and returns, for the
whole run and up to its end or fall:

* ``events``: the first time each thing went wrong, in time order: an MPC tick without
  a solution, a WBC solve that failed, a joint at (within ``margin``) its position limit,
  an actuator at its torque limit, the measured CoP leaving the planned contact patch
  (``cop_tolerance``), a stance foot without load or a swing foot on the ground (the
  plan's contact schedule against the measured contacts), the fall;
* ``joint_limits`` / ``torque_limits``: per joint, the share of the run spent at the
  limit and when it first got there;
* ``tracking``: the largest DCM error against the MPC's plan, the angular-momentum
  tracking error (measured L against the planned H), the measured Hdot against the
  planned, the swing feet's error against their targets, the CoP outside the patches,
  the least total normal force (as a share of the weight) outside flight;
* ``pelvis``: the lowest base height and the largest base and torso tilt.

``drake-dcm simulate --model humanoid --diagnose`` prints it (:func:`format_diagnosis`).
"""
from __future__ import annotations

import numpy as np

from drake_dcm.evaluation.humanoid_metrics import measured_cop_outside


def _first(t, mask):
    idx = np.flatnonzero(mask)
    return float(t[idx[0]]) if len(idx) else None


def diagnose(log: dict, plan, robot, plant, margin: float = 0.01,
             torque_share: float = 0.98, cop_tolerance: float = 0.005) -> dict:
    """The diagnosis of the module docstring. ``plant``: a finalized plant of ``robot``
    (its limits); ``margin`` [rad], ``torque_share`` and ``cop_tolerance`` [m] say what
    counts as at a limit."""
    t = np.asarray(log["t"])
    q, tau = np.asarray(log["q"]), np.asarray(log["tau"])
    # (the samples at t = 0 hold the initial state: no WBC solve and no contact force yet)
    started = t > 0.0
    events = []
    joint_rows, torque_rows = [], []
    acts = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices()]
    for k, act in enumerate(acts):
        j = act.joint()
        qi = q[:, j.position_start()]
        lo, hi = j.position_lower_limits()[0], j.position_upper_limits()[0]
        at = (qi <= lo + margin) | (qi >= hi - margin)
        if at.any():
            first = _first(t, at)
            side = "lower" if qi[np.flatnonzero(at)[0]] <= lo + margin else "upper"
            joint_rows.append(dict(joint=j.name(), first=first, share=float(at.mean()),
                                   side=side, limit=float(lo if side == "lower" else hi)))
            events.append((first, f"joint {j.name()} at its {side} limit"))
        lim = act.effort_limit()
        if np.isfinite(lim) and k < tau.shape[1]:
            sat = np.abs(tau[:, k]) >= torque_share * lim
            if sat.any():
                first = _first(t, sat)
                torque_rows.append(dict(joint=j.name(), first=first, share=float(sat.mean()),
                                        limit=float(lim)))
                events.append((first, f"actuator {j.name()} at its torque limit {lim:g} N.m"))
    mt = np.asarray(log.get("mpc_t", []))
    ms = np.asarray(log.get("mpc_status", []))
    if len(ms) and np.any(ms > 0.5):
        events.append((_first(mt, ms > 0.5), f"MPC tick without a solution "
                                             f"({int(np.sum(ms > 0.5))} ticks)"))
    ok = np.asarray(log.get("wbc_ok", []))
    wt = np.asarray(log.get("wbc_t", t[:len(ok)]))
    failed = (ok < 0.5) & (wt > 0.0)
    if len(ok) and np.any(failed):
        events.append((_first(wt, failed), f"WBC solve failed ({int(np.sum(failed))} ticks)"))
    # (measured_cop_outside has a value per sample with a foot on the ground)
    cop_out = measured_cop_outside(log, plan)
    on_ground = np.isfinite(log["left_foot"]).all(axis=1) | \
        np.isfinite(log["right_foot"]).all(axis=1)
    if len(cop_out) and np.any(cop_out > cop_tolerance):
        events.append((_first(t[on_ground], cop_out > cop_tolerance),
                       f"measured CoP more than {1e3 * cop_tolerance:g} mm outside the patch"))
    sched = np.asarray(log["contact_schedule"])
    meas = np.stack([np.isfinite(log["left_foot"][:, 0]), np.isfinite(log["right_foot"][:, 0])],
                    axis=1)
    span = 1e3 * (t[-1] - t[0])        # [ms]
    for i, side in enumerate(("left", "right")):
        unloaded = (sched[:, i] > 0.5) & ~meas[:, i] & started
        dragging = (sched[:, i] < 0.5) & meas[:, i] & started
        if unloaded.any():
            events.append((_first(t, unloaded), f"{side} foot planned in stance carries no "
                                                f"load ({unloaded.mean() * span:.0f} ms)"))
        if dragging.any():
            events.append((_first(t, dragging), f"{side} foot planned in swing touches the "
                                                f"ground ({dragging.mean() * span:.0f} ms)"))
    if bool(log.get("fell", False)):
        events.append((float(log["fell_at"]), "fell"))
    events.sort(key=lambda e: e[0])

    tracking = {}
    if len(mt):
        k = np.clip(np.searchsorted(mt, t, side="right") - 1, 0, len(mt) - 1)
        e_dcm = np.linalg.norm(np.asarray(log["dcm"])[:, :2]
                               - np.asarray(log["mpc_desired_dcm"])[k, :2], axis=1)
        i = int(np.argmax(e_dcm))
        tracking["dcm_error_m"] = dict(max=float(e_dcm[i]), at=float(t[i]),
                                       rms=float(np.sqrt(np.mean(e_dcm ** 2))))
        if "mpc_desired_h" in log and len(log["mpc_desired_h"]):
            e_h = np.linalg.norm(np.asarray(log["angular_momentum"])[:, :2]
                                 - np.asarray(log["mpc_desired_h"])[k], axis=1)
            i = int(np.argmax(e_h))
            tracking["angular_momentum_error_Nms"] = dict(
                max=float(e_h[i]), at=float(t[i]), rms=float(np.sqrt(np.mean(e_h ** 2))),
                peak_planned=float(np.max(np.linalg.norm(log["mpc_desired_h"], axis=1))))
        if "mpc_desired_hdot" in log and len(log["mpc_desired_hdot"]):
            hm = np.asarray(log["hdot_measured"])[:, :2]
            hd = np.asarray(log["mpc_desired_hdot"])[k]
            e = np.linalg.norm(hm - hd, axis=1)
            tracking["hdot_error_Nm"] = dict(
                max=float(np.max(e)), rms=float(np.sqrt(np.mean(e ** 2))),
                peak_planned=float(np.max(np.linalg.norm(hd, axis=1))),
                peak_measured=float(np.max(np.linalg.norm(hm, axis=1))))
    tgt = np.asarray(log["swing_foot_target"])
    for i, side in enumerate(("left", "right")):
        swing = sched[:, i] < 0.5
        if swing.any():
            e = np.linalg.norm(np.asarray(log[f"{side}_sole"])[swing] - tgt[swing, 6 * i:6 * i + 3],
                               axis=1)
            j = int(np.argmax(e))
            tracking[f"{side}_swing_error_m"] = dict(max=float(e[j]), at=float(t[swing][j]))
    if len(cop_out):
        tracking["cop_outside_patch_m"] = dict(max=float(np.max(cop_out)),
                                               share=float(np.mean(cop_out > cop_tolerance)))
    mg = float(log["mass"]) * 9.81
    fz = np.asarray(log["normal_force"])
    stance = (sched.max(axis=1) > 0.5) & started
    if stance.any():
        j = int(np.argmin(np.where(stance, fz, np.inf)))
        tracking["least_normal_force_share"] = dict(min=float(fz[j] / mg), at=float(t[j]))
    pelvis = dict(lowest_m=float(np.min(log["pelvis_z"])),
                  max_pelvis_tilt_deg=float(np.degrees(np.max(log["pelvis_tilt"]))),
                  max_torso_tilt_deg=float(np.degrees(np.max(log["torso_tilt"]))))
    return dict(robot=robot.name, events=[dict(t=round(a, 4), what=b) for a, b in events],
                joint_limits=joint_rows, torque_limits=torque_rows, tracking=tracking,
                pelvis=pelvis)


def format_diagnosis(d: dict) -> str:
    """The diagnosis as lines of text."""
    out = [f"diagnosis ({d['robot']}):"]
    if d["events"]:
        out.append("  first occurrences:")
        out += [f"    {e['t']:7.3f} s  {e['what']}" for e in d["events"]]
    else:
        out.append("  nothing went wrong")
    for key, head in (("joint_limits", "joints at a position limit"),
                      ("torque_limits", "actuators at a torque limit")):
        if d[key]:
            out.append(f"  {head} (share of the run, first time):")
            out += [f"    {r['joint']:24s} {100 * r['share']:5.1f} %  from {r['first']:.3f} s"
                    + (f" ({r['side']} {r['limit']:.3f} rad)" if "side" in r else
                       f" ({r['limit']:g} N.m)") for r in d[key]]
    tr = d["tracking"]
    out.append("  tracking:")
    for k, v in tr.items():
        out.append(f"    {k}: " + ", ".join(f"{a} {b:.4g}" for a, b in v.items()))
    p = d["pelvis"]
    out.append(f"  base: lowest {p['lowest_m']:.3f} m, tilt up to "
               f"{p['max_pelvis_tilt_deg']:.1f} deg (torso {p['max_torso_tilt_deg']:.1f} deg)")
    return "\n".join(out)
