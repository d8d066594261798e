"""The humanoid's log keys, from its loggers."""
from __future__ import annotations

import numpy as np


def probe_log(plan, height, plant, L) -> dict:
    """The plant-side log keys shared by the in-process and the LCM robot-sim runs,
    decoded from the probe, state, torque and push loggers."""
    pr = L["probe"].data().T
    t = L["probe"].sample_times()
    omega = np.asarray(height.omega(t), dtype=float) + 0.0 * t
    com, com_vel = pr[:, 0:3], pr[:, 3:6]
    lf, rf = pr[:, 16:19].copy(), pr[:, 19:22].copy()
    lf[pr[:, 22] < 0.5] = np.nan
    rf[pr[:, 23] < 0.5] = np.nan
    planned = np.zeros((plan.n_steps, 3))
    planned[:, :2] = plan.nominal[2:]
    planned[:, 2] = height.ground
    x = L["state"].data().T
    nq = plant.num_positions()
    return dict(
        t=t, com=com, com_vel=com_vel, dcm=com + com_vel / omega[:, None],
        cop=pr[:, 9:11], cmp=pr[:, 11:13], hdot_measured=pr[:, 13:16],
        angular_momentum=pr[:, 6:9], force=L["force"].data().T, omega=omega,
        left_foot=lf, right_foot=rf, left_sole=pr[:, 16:19], right_sole=pr[:, 19:22],
        foot_half_size=plan.foot_half.copy(), footsteps_planned=planned,
        q=x[:, :nq], v=x[:, nq:], tau=L["tau"].data().T,
        pelvis_z=pr[:, 25], torso_tilt=pr[:, 26], pelvis_tilt=pr[:, 27], normal_force=pr[:, 24])


def make_humanoid_log(parts, L, wall, t_end, fell_at, t_stop) -> dict:
    plan, height, plant = parts["plan"], parts["height"], parts["plant"]
    pr = L["probe"].data().T
    st = L["mpc_status"].data().T
    wst = L["wbc_status"].data().T
    final = (L["mpc_footsteps"].data().T[-1].reshape(-1, 3) if plan.n_steps
             else np.zeros((0, 3)))
    ok = wst[:, 0] > 0.5
    return dict(
        **probe_log(plan, height, plant, L),
        hdot=pr[:, 28:30], hdot3=pr[:, 28:31], swing_foot_target=L["swing_target"].data().T,
        footsteps_final=final,
        mass=np.array(plant.CalcTotalMass(plant.CreateDefaultContext())),
        mpc_t=L["mpc_status"].sample_times(), mpc_solve_s=st[:, 1], mpc_status=st[:, 0],
        mpc_iterations=st[:, 2],
        mpc_desired_dcm=L["mpc_desired_dcm"].data().T, mpc_desired_cop=L["mpc_desired_cop"].data().T,
        mpc_desired_cmp=L["mpc_desired_cmp"].data().T, mpc_desired_hdot=L["mpc_desired_hdot"].data().T,
        mpc_desired_h=L["mpc_desired_h"].data().T,
        mpc_footsteps=L["mpc_footsteps"].data().T,
        **_timing_keys(plan, L),
        wbc_t=L["wbc_status"].sample_times(), wbc_solve_s=wst[:, 1], wbc_ok=ok.astype(float),
        wbc_failures=np.array(wst[-1, 2] if len(wst) else 0.0),
        wbc_iterations=wst[:, 4],
        cmp_command=L["cmp_command"].data().T, contact_schedule=L["schedule"].data().T,
        fell=np.array(fell_at is not None), fell_at=np.array(np.nan if fell_at is None else fell_at),
        wall_time=np.array(wall), t_end=np.array(t_end), t_stop=np.array(t_stop),
        plan_end=np.array(plan.duration), realtime_factor=np.array(t_end / max(wall, 1e-9)),
        cpu_time=np.array(parts.get("cpu_time", np.nan)),
        wbc_cpu_s=wst[ok, 3],
        retarget_until=np.array(parts["scenario"].humanoid.swing.retarget_until),
        **_diagnosis_keys(parts, L),
    )


def _timing_keys(plan, L) -> dict:
    """The MPC's timeline per tick (``mpc_timing``, [liftoff, touchdown] per footstep),
    the timeline walked (``liftoff``, ``touchdown``: the MPC's last; the plan's in the
    fixed-timing modes) and the plan's (``timing_planned``, as in the reduced model's log)."""
    n = plan.n_steps
    tim = L["mpc_timing"].data().T if "mpc_timing" in L else np.zeros((0, 2 * n))
    last = tim[-1] if len(tim) else plan.timing
    return dict(mpc_timing=tim, liftoff=np.array(last[:n]), touchdown=np.array(last[n:]),
                timing_planned=plan.timing.copy())


def _diagnosis_keys(parts, L) -> dict:
    """What :mod:`drake_dcm.evaluation.diagnosis` needs besides the signals: the robot,
    the plan's timing, the push, the MPC's budget and the QP's corner forces."""
    s, plan = parts["scenario"], parts["plan"]
    return dict(
        robot=np.array(s.humanoid.robot), scenario=np.array(s.name),
        push_start=np.array(s.push.start), push_duration=np.array(s.push.duration),
        push_point=np.array(s.push.point),
        step_sides=np.array([0 if side == "left" else 1 for side in plan.sides[2:]]),
        mpc_hdot_max=np.array(s.robot.hdot_max), mpc_h_max=np.array(s.robot.h_max),
        wbc_k_ang_momentum=np.array(s.humanoid.wbc.k_ang_momentum),
        qp_forces=L["qp_forces"].data().T if "qp_forces" in L else np.zeros((0, 24)))
