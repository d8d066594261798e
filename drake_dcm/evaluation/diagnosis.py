"""Planned against realised: where a humanoid run departs from what the MPC planned.

:func:`diagnose_log` reads a humanoid log (``simulate --model humanoid --log``) and, with
the robot's model (the log names it), compares each planned quantity with the one the
robot realised, along the chain plan -> whole-body QP -> contact -> motion:

========================  ===========================================================
channel                   divergence
========================  ===========================================================
``dcm``                   measured DCM against the MPC's planned one (xy)
``cop``                   measured CoP against the MPC's planned CoP
``cmp``                   measured CMP (eq. 6 of the contact force) against the
                          DCM law's command (the CMP the whole-body QP is asked for)
``cmp_plan``              measured CMP against the MPC's planned CMP (eq. 7)
``h``                     measured centroidal angular momentum L (xy) against the MPC's
                          planned H
``hdot_task``             the QP's own Hdot (its corner forces about the CoM) against the
                          rate it was asked for, Hdot_des + k (H_des - L)
``hdot``                  the contact moment about the CoM (the measured moment without
                          the push's) against the planned Hdot
``contact_force``         measured total normal force against the QP's, per weight
``cop_qp``                measured CoP against the QP's CoP (the wrench realised)
``swing``                 swing sole against its target
``foothold``              the landed sole against the MPC's footstep at the touchdown
``slip``                  a stance foot's horizontal drift since it was loaded
``contact``               the plan's contact schedule against the measured contacts
``torque``                an actuator at its effort limit
``joint_limit``           a joint at its position limit
``tilt``                  torso or base tilt from vertical
``mpc`` / ``wbc``         a tick without a solution (MPC), a failed QP (WBC)
========================  ===========================================================

A channel diverges when its divergence stays above its threshold (``THRESHOLDS``,
relative ones scaled by the MPC's budget and the weight) for ``hold`` seconds; its event
is the first sample of that stretch. The events in time order are the diagnosis; the
first one at or after the push (or after ``settle`` s when nothing pushes) is named the
first divergence (the first ``settle`` s of the run are left out: the initial state
settling under the first solves). The log's centroidal angular momentum is also split into the legs',
the upper body's (the torso joints and what they carry) and the base's, so that a
momentum error can be traced to the bodies that made it, and the push's angular impulse
about the CoM, int (p_torso - c) x F dt, is reported beside it (the push acts on the
torso, above the CoM; the MPC's model takes it at the CoM).

``drake-dcm diagnose LOG`` prints :func:`format_diagnosis` and draws
:func:`drake_dcm.evaluation.plots.plot_diagnosis`.
"""
from __future__ import annotations

import numpy as np

from drake_dcm.errors import UserError

#: divergence thresholds: lengths [m], shares of the MPC's budget (h: of h_max, hdot: of
#: hdot_max), contact_force: of the weight, tilt [deg]
THRESHOLDS = dict(dcm=0.02, cop=0.02, cmp=0.02, cmp_plan=0.02, cop_qp=0.01, h=0.2,
                  hdot_task=0.2, hdot=0.2, contact_force=0.2, swing=0.02, foothold=0.02,
                  slip=0.01, tilt=20.0)
#: keys a humanoid log must hold for the diagnosis
REQUIRED = ("t", "q", "v", "tau", "com", "dcm", "cop", "cmp", "angular_momentum",
            "hdot_measured", "mpc_t", "mpc_desired_dcm", "mpc_desired_cop", "mpc_desired_cmp",
            "mpc_desired_hdot", "mpc_desired_h", "mpc_footsteps", "contact_schedule",
            "left_sole", "right_sole", "left_foot", "right_foot", "swing_foot_target")
_DESCRIPTIONS = dict(
    dcm="DCM off the plan", cop="CoP off the plan", cmp="CMP off the DCM law's command",
    cmp_plan="CMP off the plan", h="angular momentum off the plan",
    hdot_task="QP's Hdot off its momentum task", hdot="contact moment off the planned Hdot",
    contact_force="normal force off the QP's", cop_qp="CoP off the QP's",
    swing="swing sole off its target", foothold="landing off the MPC's footstep",
    slip="stance foot slipping", contact="contact off the schedule",
    torque="actuator at its effort limit", joint_limit="joint at its position limit",
    tilt="torso or base tilted", mpc="MPC tick without a solution", wbc="WBC solve failed",
    fall="fell")


def _held(t, mask, hold):
    """Index of the first sample that starts a run of ``mask`` lasting ``hold`` s, or None."""
    idx = np.flatnonzero(mask)
    if not len(idx):
        return None
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    need = max(1, int(round(hold / dt)))
    start = idx[0]
    run = 1
    for a, b in zip(idx[:-1], idx[1:]):
        if run >= need:
            return int(start)
        if b == a + 1:
            run += 1
        else:
            start, run = b, 1
    return int(start) if run >= need else None


def _smooth(x, n):
    """Moving average over n samples (per column), same length."""
    if n <= 1:
        return x
    k = np.ones(n) / n
    pad = np.pad(x, ((n // 2, n - 1 - n // 2), (0, 0)), mode="edge")
    return np.stack([np.convolve(pad[:, j], k, mode="valid") for j in range(x.shape[1])], axis=1)


class _Model:
    """The robot's model for the quantities the log does not hold: the push's moment,
    the QP's contact wrench, the momentum split, the limits."""

    def __init__(self, robot):
        from pydrake.multibody.plant import MultibodyPlant
        from pydrake.multibody.tree import JointIndex
        self.robot = robot
        p = MultibodyPlant(0.0)
        robot.add_to(p)
        p.Finalize()
        self.plant, self.ctx = p, p.CreateDefaultContext()
        self.torso = robot.torso_body(p)
        self.feet = robot.sole_frames(p)
        d = robot.description

        def moved(names):
            out = set()
            for n in names[:1]:
                out |= set(p.GetBodiesKinematicallyAffectedBy(
                    [JointIndex(p.GetJointByName(n).index())]))
            return out
        legs = moved(list(d.joints.legs.left)) | moved(list(d.joints.legs.right))
        upper = moved(list(d.joints.torso)) if d.joints.torso else set()
        if not d.joints.torso:          # arms straight on the base: each arm's chain
            for n in d.joints.arms:
                upper |= moved([n])
        everything = {b for b in p.GetBodyIndices(robot.base_body(p).model_instance())}
        self.groups = {"legs": legs, "upper body": upper - legs,
                       "base": everything - legs - upper}
        acts = [p.get_joint_actuator(i) for i in p.GetJointActuatorIndices()]
        self.joint_names = [a.joint().name() for a in acts]
        self.q_index = np.array([a.joint().position_start() for a in acts])
        self.q_lo = np.array([a.joint().position_lower_limits()[0] for a in acts])
        self.q_hi = np.array([a.joint().position_upper_limits()[0] for a in acts])
        self.effort = np.array([a.effort_limit() for a in acts])
        self.mass = p.CalcTotalMass(self.ctx)

    def set(self, q, v=None):
        self.plant.SetPositions(self.ctx, q)
        if v is not None:
            self.plant.SetVelocities(self.ctx, v)

    def torso_com(self):
        return self.torso.EvalPoseInWorld(self.ctx).multiply(self.torso.default_com())

    def corners(self, half):
        pts = self.robot.contact_points(list(half))
        return [self.plant.CalcPointsPositions(self.ctx, f, pts, self.plant.world_frame()).T
                for f in self.feet]

    def momentum_split(self):
        p, ctx = self.plant, self.ctx
        c = p.CalcCenterOfMassPositionInWorld(ctx)
        out = {}
        for name, bodies in self.groups.items():
            L = np.zeros(3)
            for b in bodies:
                body = p.get_body(b)
                if body.default_mass() == 0.0:
                    continue
                X = body.EvalPoseInWorld(ctx)
                M = body.CalcSpatialInertiaInBodyFrame(ctx).ReExpress(X.rotation())
                L += (M * body.EvalSpatialVelocityInWorld(ctx)).Shift(c - X.translation()) \
                    .rotational()
            out[name] = L
        return out


def _held_plan(log, t):
    """Per log sample: the index of the MPC tick in force (its outputs are held)."""
    mt = np.asarray(log["mpc_t"])
    return np.clip(np.searchsorted(mt, t, side="right") - 1, 0, len(mt) - 1)


def diagnose_log(log: dict, robot=None, hold: float = 0.02, settle: float = 0.1,
                 thresholds: dict | None = None) -> dict:
    """The diagnosis of the module docstring. ``robot``: a
    :class:`~drake_dcm.robots.robot.Robot` (None: the one the log names); ``thresholds``
    overrides :data:`THRESHOLDS`."""
    missing = [k for k in REQUIRED if k not in log]
    if missing:
        raise UserError(f"diagnose: the log has no {missing[0]!r} (a humanoid log of "
                        f"`drake-dcm simulate --model humanoid --log` is needed)")
    th = dict(THRESHOLDS, **(thresholds or {}))
    if robot is None:
        from drake_dcm.robots import load_robot
        robot = load_robot(str(log.get("robot", "humanoid")))
    model = _Model(robot)
    t = np.asarray(log["t"], dtype=float)
    n = len(t)
    k = _held_plan(log, t)
    mg = float(log.get("mass", model.mass)) * 9.81
    hmax = float(log.get("mpc_h_max", 12.0))
    hdmax = float(log.get("mpc_hdot_max", 90.0))
    kh = float(log.get("wbc_k_ang_momentum", 0.0))
    # (the first samples hold the initial state settling under the first QP solves)
    started = t > settle
    q, v = np.asarray(log["q"]), np.asarray(log["v"])
    force = np.asarray(log.get("force", np.zeros((n, 3))))
    sched = np.asarray(log["contact_schedule"]) > 0.5
    meas = np.stack([np.isfinite(log["left_foot"][:, 0]), np.isfinite(log["right_foot"][:, 0])],
                    axis=1)
    qp = np.asarray(log["qp_forces"]).reshape(n, 2, 4, 3) if "qp_forces" in log else None
    half = np.asarray(log["foot_half_size"], dtype=float)

    # what the model adds, per sample (the momentum split every 5th, interpolated)
    push_moment = np.zeros((n, 3))
    qp_fz = np.full(n, np.nan)
    qp_cop = np.full((n, 2), np.nan)
    split_idx = np.arange(0, n, 5)
    split = {name: np.zeros((len(split_idx), 3)) for name in model.groups}
    com = np.asarray(log["com"])
    # a push through the CoM (push.point com) has no moment about it
    at_torso = str(log.get("push_point", "torso")) != "com"
    for i in range(n):
        model.set(q[i], v[i] if i % 5 == 0 else None)
        if at_torso and np.any(force[i]):
            push_moment[i] = np.cross(model.torso_com() - com[i], force[i])
        if qp is not None:
            fz = qp[i, :, :, 2]
            tot = fz.sum()
            if tot > 1.0:
                pts = model.corners(half)
                qp_fz[i] = tot
                qp_cop[i] = sum((fz[f][:, None] * pts[f][:, :2]).sum(axis=0)
                                for f in range(2)) / tot
        if i % 5 == 0:
            for name, L in model.momentum_split().items():
                split[name][i // 5] = L
    split = {name: np.stack([np.interp(t, t[split_idx], a[:, j]) for j in range(3)], axis=1)
             for name, a in split.items()}

    series, events = {}, []

    def channel(name, value, limit, mask=None, detail=None):
        value = np.asarray(value, dtype=float)
        ok = np.isfinite(value) & started & (mask if mask is not None else True)
        above = ok & (value > limit)
        series[name] = dict(value=value, threshold=float(limit))
        i = _held(t, above, hold)
        if i is not None:
            events.append(dict(t=float(t[i]), channel=name, value=float(value[i]),
                               threshold=float(limit),
                               what=_DESCRIPTIONS[name] + (f": {detail(i)}" if detail else "")))

    xy = lambda a: np.asarray(a, dtype=float)[:, :2]  # noqa: E731
    dcm, dcm_p = xy(log["dcm"]), xy(np.asarray(log["mpc_desired_dcm"])[k])
    channel("dcm", np.linalg.norm(dcm - dcm_p, axis=1), th["dcm"],
            detail=lambda i: f"measured {_v(dcm[i])}, planned {_v(dcm_p[i])} m")
    on_ground = meas.any(axis=1)
    cop, cop_p = xy(log["cop"]), np.asarray(log["mpc_desired_cop"])[k]
    channel("cop", np.linalg.norm(cop - cop_p, axis=1), th["cop"], on_ground,
            detail=lambda i: f"measured {_v(cop[i])}, planned {_v(cop_p[i])} m")
    cmp = xy(log["cmp"])
    if "cmp_command" in log:
        cmd = xy(log["cmp_command"])
        channel("cmp", np.linalg.norm(cmp - cmd, axis=1), th["cmp"], on_ground,
                detail=lambda i: f"measured {_v(cmp[i])}, commanded {_v(cmd[i])} m")
    cmp_p = np.asarray(log["mpc_desired_cmp"])[k]
    channel("cmp_plan", np.linalg.norm(cmp - cmp_p, axis=1), th["cmp_plan"], on_ground,
            detail=lambda i: f"measured {_v(cmp[i])}, planned {_v(cmp_p[i])} m")
    L = xy(log["angular_momentum"])
    H = np.asarray(log["mpc_desired_h"])[k]
    up = split["upper body"][:, :2]
    # the push's angular impulse about the CoM so far (a push off the CoM turns the robot;
    # the MPC's model takes it at the CoM)
    push_h = np.concatenate([np.zeros((1, 2)), np.cumsum(
        0.5 * (push_moment[1:, :2] + push_moment[:-1, :2]) * np.diff(t)[:, None], axis=0)])
    channel("h", np.linalg.norm(L - H, axis=1), th["h"] * hmax,
            detail=lambda i: f"measured {_v(L[i], 1)}, planned {_v(H[i], 1)} N.m.s "
                             f"(upper body {_v(up[i], 1)}, legs "
                             f"{_v(split['legs'][i, :2], 1)}, the push's impulse "
                             f"{_v(push_h[i], 1)})")
    smooth = max(1, int(round(0.02 / max(float(np.median(np.diff(t))), 1e-6))))
    hd_p = np.asarray(log["mpc_desired_hdot"])[k]
    if "hdot3" in log:
        hq = _smooth(np.asarray(log["hdot3"])[:, :2], smooth)
        task = hd_p + kh * (H - L)
        channel("hdot_task", np.linalg.norm(hq - task, axis=1), th["hdot_task"] * hdmax,
                detail=lambda i: f"QP {_v(hq[i], 0)}, task {_v(task[i], 0)} N.m")
    hc = _smooth(np.asarray(log["hdot_measured"])[:, :2] - push_moment[:, :2], smooth)
    channel("hdot", np.linalg.norm(hc - hd_p, axis=1), th["hdot"] * hdmax, on_ground,
            detail=lambda i: f"contact {_v(hc[i], 0)}, planned {_v(hd_p[i], 0)} N.m")
    if qp is not None and "normal_force" in log:
        fz = np.asarray(log["normal_force"])
        channel("contact_force", np.abs(fz - qp_fz) / mg, th["contact_force"],
                detail=lambda i: f"measured {fz[i]:.0f}, QP {qp_fz[i]:.0f} N")
        channel("cop_qp", np.linalg.norm(cop - qp_cop, axis=1), th["cop_qp"], on_ground,
                detail=lambda i: f"measured {_v(cop[i])}, QP {_v(qp_cop[i])} m")
    # the swing feet and the landings
    tgt = np.asarray(log["swing_foot_target"])
    soles = [np.asarray(log["left_sole"]), np.asarray(log["right_sole"])]
    e_sw = np.full(n, np.nan)
    side_of = np.full(n, -1)
    for f in range(2):
        sw = ~sched[:, f]
        e = np.linalg.norm(soles[f] - tgt[:, 6 * f:6 * f + 3], axis=1)
        e_sw = np.where(sw, e, e_sw)
        side_of = np.where(sw, f, side_of)
    channel("swing", e_sw, th["swing"],
            detail=lambda i: f"{('left', 'right')[side_of[i]]} sole "
                             f"{_v(soles[side_of[i]][i], 3)}, target "
                             f"{_v(tgt[i, 6 * side_of[i]:6 * side_of[i] + 3], 3)} m")
    landings = _landings(log, t, soles, sched)
    for lg in landings:
        if lg["error"] > th["foothold"]:
            events.append(dict(t=lg["t"], channel="foothold", value=lg["error"],
                               threshold=th["foothold"],
                               what=_DESCRIPTIONS["foothold"] + f": step {lg['step']} landed "
                               f"{_v(lg['landed'])}, commanded {_v(lg['commanded'])} m"))
    # slipping: a loaded stance foot's drift since it was loaded
    drift = np.zeros(n)
    for f in range(2):
        loaded = meas[:, f] & sched[:, f]
        start = None
        for i in range(n):
            if loaded[i]:
                if start is None:
                    start = i
                drift[i] = max(drift[i], float(np.linalg.norm(soles[f][i, :2]
                                                              - soles[f][start, :2])))
            else:
                start = None
    channel("slip", drift, th["slip"])
    # contact schedule, limits, tilt, solver failures
    mism = started & np.any(sched != meas, axis=1)
    i = _held(t, mism, hold)
    series["contact"] = dict(value=mism.astype(float), threshold=0.5)
    if i is not None:
        f = int(np.argmax(sched[i] != meas[i]))
        events.append(dict(t=float(t[i]), channel="contact", value=1.0, threshold=0.5,
                           what=_DESCRIPTIONS["contact"] + f": {('left', 'right')[f]} foot "
                           + ("planned in stance, not loaded" if sched[i, f] else
                              "planned in swing, on the ground")))
    tau = np.asarray(log["tau"])
    share = np.abs(tau) / np.where(np.isfinite(model.effort), model.effort, np.inf)[None, :]
    worst = np.argmax(share, axis=1)
    channel("torque", share.max(axis=1), 0.98,
            detail=lambda i: f"{model.joint_names[worst[i]]} {tau[i, worst[i]]:.0f} N.m "
                             f"(limit {model.effort[worst[i]]:.0f})")
    qa = q[:, model.q_index]
    room = np.minimum(qa - model.q_lo[None, :], model.q_hi[None, :] - qa)
    near = np.argmin(room, axis=1)
    channel("joint_limit", -room.min(axis=1), -0.01,
            detail=lambda i: f"{model.joint_names[near[i]]} at {qa[i, near[i]]:.2f} rad "
                             f"(range {model.q_lo[near[i]]:.2f} .. {model.q_hi[near[i]]:.2f})")
    if "torso_tilt" in log:
        tilt = np.degrees(np.maximum(log["torso_tilt"], log["pelvis_tilt"]))
        channel("tilt", tilt, th["tilt"],
                detail=lambda i: f"torso {np.degrees(log['torso_tilt'][i]):.0f}, base "
                                 f"{np.degrees(log['pelvis_tilt'][i]):.0f} deg")
    ms = np.asarray(log["mpc_status"]) if "mpc_status" in log else np.zeros(0)
    if len(ms) and np.any(ms > 0.5):
        j = int(np.argmax(ms > 0.5))
        events.append(dict(t=float(log["mpc_t"][j]), channel="mpc", value=float(np.sum(ms > 0.5)),
                           threshold=0.0, what=_DESCRIPTIONS["mpc"] +
                           f" ({int(np.sum(ms > 0.5))} ticks)"))
    if "wbc_ok" in log:
        ok, wt = np.asarray(log["wbc_ok"]), np.asarray(log.get("wbc_t", t))
        bad = (ok < 0.5) & (wt > 0.0)
        if bad.any():
            events.append(dict(t=float(wt[np.argmax(bad)]), channel="wbc",
                               value=float(bad.sum()), threshold=0.0,
                               what=_DESCRIPTIONS["wbc"] + f" ({int(bad.sum())} ticks)"))
    if bool(log.get("fell", False)):
        events.append(dict(t=float(log["fell_at"]), channel="fall", value=1.0, threshold=0.0,
                           what=_DESCRIPTIONS["fall"]))
    events.sort(key=lambda e: e["t"])
    push_t = float(log["push_start"]) if "push_start" in log and np.any(force) else None
    t0 = push_t if push_t is not None else settle
    first = next((e for e in events if e["t"] >= t0 - 1e-9), None)
    e_h = series["h"]["value"]
    peak_planned = float(np.max(np.linalg.norm(H, axis=1)))
    summary = dict(
        h_error_rms=float(np.sqrt(np.mean(e_h ** 2))), h_error_max=float(np.max(e_h)),
        h_planned_peak=peak_planned, h_budget=hmax,
        h_error_rms_share=float(np.sqrt(np.mean(e_h ** 2)) / peak_planned)
        if peak_planned > 0 else None,
        momentum_rms_by_group={name: float(np.sqrt(np.mean(np.sum(a[:, :2] ** 2, axis=1))))
                               for name, a in split.items()},
        push_angular_impulse=float(np.max(np.linalg.norm(push_h, axis=1))),
        landings=landings, peak_tilt_deg=float(np.max(series["tilt"]["value"]))
        if "tilt" in series else None)
    return dict(robot=robot.name, scenario=str(log.get("scenario", "")), push_start=push_t,
                events=events, first=first, summary=summary, series=series,
                split=split, push_moment=push_moment, qp_cop=qp_cop, qp_fz=qp_fz, t=t)


def _landings(log, t, soles, sched) -> list[dict]:
    """Per touchdown in the log: the sole 20 ms after it against the MPC's footstep of
    its last tick before it."""
    out = []
    if "touchdown" not in log:
        return out
    mt, steps = np.asarray(log["mpc_t"]), np.asarray(log["mpc_footsteps"])
    sides = np.asarray(log.get("step_sides", []), dtype=int)
    for j, td in enumerate(np.asarray(log["touchdown"])):
        i = int(np.searchsorted(t, td + 0.02))
        if i >= len(t) or j >= len(sides):
            continue
        kk = max(int(np.searchsorted(mt, td - 1e-9)) - 1, 0)
        cmd = steps[kk].reshape(-1, 3)[j, :2]
        landed = soles[sides[j]][i, :2]
        out.append(dict(step=j, t=float(td), landed=landed, commanded=cmd,
                        error=float(np.linalg.norm(landed - cmd))))
    return out


def _v(a, digits=3) -> str:
    return "(" + ", ".join(f"{x:.{digits}f}" for x in np.asarray(a).ravel()) + ")"


def format_diagnosis(d: dict) -> str:
    """The diagnosis as text: the divergences in time order, the first one named."""
    out = [f"diagnosis of {d['scenario'] or 'the run'} ({d['robot']}): planned against realised"]
    if d["push_start"] is not None:
        out.append(f"  push at {d['push_start']:.3f} s")
    if d["events"]:
        out.append(f"  {'t [s]':>8s}  {'channel':14s} {'value':>9s} {'threshold':>9s}  what")
        for e in d["events"]:
            mark = "*" if e is d["first"] else " "
            out.append(f" {mark}{e['t']:8.3f}  {e['channel']:14s} {e['value']:9.3f} "
                       f"{e['threshold']:9.3f}  {e['what']}")
        if d["first"] is not None:
            f = d["first"]
            out.append(f"  first divergence (*): {f['what']} at {f['t']:.3f} s")
    else:
        out.append("  no divergence")
    s = d["summary"]
    share = s["h_error_rms_share"]
    out.append(f"  angular momentum: error rms {s['h_error_rms']:.2f}, max {s['h_error_max']:.2f} "
               f"N.m.s against a planned peak {s['h_planned_peak']:.2f}"
               + (f" (rms {100 * share:.0f} % of it)" if share is not None else ""))
    out.append("  momentum rms by bodies (xy): " + ", ".join(
        f"{k} {v:.2f}" for k, v in s["momentum_rms_by_group"].items()) + " N.m.s")
    if s["push_angular_impulse"] > 0.0:
        out.append(f"  the push's angular impulse about the CoM: {s['push_angular_impulse']:.2f} "
                   f"N.m.s (the MPC's budget: {s['h_budget']:.2f})")
    if s["landings"]:
        out.append("  landings (m off the MPC's footstep): " + ", ".join(
            f"{lg['error']:.3f}" for lg in s["landings"]))
    return "\n".join(out)
