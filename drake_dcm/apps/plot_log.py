"""``drake-dcm plot-log run.lcmlog --plot out.png``: the ``simulate`` plots from an
lcm-logger file of a controller / robot run.

The log is read with ``lcm.EventLog``; ``ROBOT_STATE`` (robot_state_t) and
``CONTROLLER_STATUS`` (controller_status_t) are decoded with the package's types.
CoM, CoM velocity and the sole positions come from the robot states through the
robot's model (``--robot``, else the scenario's, or the shipped robot whose joints the
states name; a foot is drawn where its sole is within 1 cm of the ground); the
DCM is ``c + cdot / omega(t)`` with the scenario's height plan. CoP, CMP, Hdot,
the adjusted footsteps and the MPC solve times are the controller's (status at
100 Hz, interpolated onto the robot times): the robot stream carries no measured
CoP (the foot wrenches are zero in robot-sim). The push force is not on the wire
(zeros). The scenario comes from ``--scenario`` or, if absent, from the
scenario-name channel the controller publishes (its name or YAML path). The channel
names are the ``lcm`` section of ``--scenario``, or its defaults.
"""
from __future__ import annotations

import numpy as np

from drake_dcm.config.lcm import LcmConfig
from drake_dcm.errors import UserError


def read_lcm_log(path: str, channels: LcmConfig | None = None):
    """(states, statuses, scenario name or None) from an lcm-logger file; ``channels``:
    the ``lcm`` section naming the state, status and scenario channels (default: its
    defaults)."""
    import lcm
    from drake_dcm.lcmtypes import controller_status_t, robot_state_t
    try:
        log = lcm.EventLog(path, "r")
    except (IOError, OSError, ValueError) as e:
        raise UserError(f"cannot read LCM log {path!r}: {e}")
    c = channels if channels is not None else LcmConfig()
    states, statuses, scenario = [], [], None
    for ev in log:
        try:
            if ev.channel == c.state_channel:
                states.append(robot_state_t.decode(ev.data))
            elif ev.channel == c.status_channel:
                statuses.append(controller_status_t.decode(ev.data))
            elif ev.channel == c.scenario_channel:
                scenario = ev.data.decode("utf-8", "replace").strip() or scenario
        except Exception:  # noqa: BLE001 - skip what does not decode
            continue
    return states, statuses, scenario


def log_from_messages(states, statuses, scenario) -> tuple[dict, object]:
    """The plot_run log dict (and the FootstepPlan) from decoded messages."""
    from drake_dcm.config.humanoid import humanoid_scenario
    from drake_dcm.model.gait import FootstepPlan
    from drake_dcm.model.height import HeightPlan
    from drake_dcm.lcm_io.joint_map import JointMap
    from drake_dcm.robots import load_robot
    from drake_dcm.stations.hardware_station import controller_plant
    if not states:
        raise UserError(f"no {scenario.lcm.state_channel} messages in the log")
    s, _ = humanoid_scenario(scenario)
    plan = FootstepPlan.from_scenario(s)
    height = HeightPlan.from_scenario(s, plan)
    plant = controller_plant(s)
    ctx = plant.CreateDefaultContext()
    jm = JointMap(plant)
    feet = load_robot(s.humanoid.robot).sole_frames(plant)
    # one sample per robot utime (the hold re-sends t = 0), in seq order
    by_t = {}
    for m in sorted(states, key=lambda m: m.seq):
        by_t[m.utime] = m
    t_keys = sorted(by_t)
    n = len(t_keys)
    t = np.array(t_keys, float) * 1e-6
    com, com_vel = np.zeros((n, 3)), np.zeros((n, 3))
    soles = np.zeros((2, n, 3))
    for i, u in enumerate(t_keys):
        m = by_t[u]
        try:
            order = jm.order_of(m.joint_name)
        except KeyError as e:
            raise UserError(f"the log's joints do not match the model: unknown joint {e}")
        x = jm.default_x.copy()
        x[jm.q_index[order]] = m.joint_position
        x[jm.nq + jm.v_index[order]] = m.joint_velocity
        if jm.base_q is not None:
            qn = np.asarray(m.base_orientation, float)
            x[jm.base_q:jm.base_q + 4] = qn / max(np.linalg.norm(qn), 1e-12)
            x[jm.base_q + 4:jm.base_q + 7] = m.base_position
            x[jm.base_v:jm.base_v + 3] = m.base_angular_velocity
            x[jm.base_v + 3:jm.base_v + 6] = m.base_linear_velocity
        plant.SetPositionsAndVelocities(ctx, x)
        com[i] = plant.CalcCenterOfMassPositionInWorld(ctx)
        com_vel[i] = plant.CalcCenterOfMassTranslationalVelocityInWorld(ctx)
        for k, f in enumerate(feet):
            soles[k, i] = f.CalcPoseInWorld(ctx).translation()
    omega = np.asarray(height.omega(t), float) + 0.0 * t
    st = sorted(statuses, key=lambda m: m.seq)
    ts = np.array([m.utime for m in st], float) * 1e-6

    def status(field, width):
        if not st:
            return np.zeros((n, width))
        v = np.array([list(getattr(m, field)) for m in st], float).reshape(len(st), width)
        return np.stack([np.interp(t, ts, v[:, k]) for k in range(width)], axis=1)

    lf, rf = soles[0].copy(), soles[1].copy()
    lf[lf[:, 2] > height.ground + 0.01] = np.nan
    rf[rf[:, 2] > height.ground + 0.01] = np.nan
    planned = np.zeros((plan.n_steps, 3))
    planned[:, :2] = plan.nominal[2:]
    planned[:, 2] = height.ground
    final = np.array(st[-1].footsteps, float).reshape(-1, 3) if st and st[-1].num_footsteps \
        else planned.copy()
    log = dict(
        t=t, com=com, com_vel=com_vel, dcm=com + com_vel / omega[:, None],
        cop=status("cop", 2), cmp=status("cmp", 2), hdot=status("hdot", 2),
        force=np.zeros((n, 3)), omega=omega, left_foot=lf, right_foot=rf,
        left_sole=soles[0], right_sole=soles[1], foot_half_size=plan.foot_half.copy(),
        footsteps_planned=planned, footsteps_final=final, mpc_t=ts,
        mpc_solve_s=np.array([m.mpc_solve_time for m in st], float),
        watchdog_state=np.array([m.watchdog_state for m in st], float))
    if st and plan.n_steps:       # the MPC's timeline per status message (NaN: none in it)
        n2 = 2 * plan.n_steps
        rows = [list(m.liftoff) + list(m.touchdown) for m in st]
        log["mpc_timing"] = np.array([r if len(r) == n2 else [np.nan] * n2 for r in rows], float)
    return log, plan


def _robot_of(states, s):
    """The shipped robot whose joints the log's states name, when the scenario's robot is
    not it (None: the scenario's robot, or no shipped robot matches)."""
    from drake_dcm.config.robot_description import shipped_robots
    from drake_dcm.robots import load_robot
    names = set(states[0].joint_name)
    if set(load_robot(s.humanoid.robot).joint_names) == names:
        return None
    return next((n for n in shipped_robots() if set(load_robot(n).joint_names) == names), None)


def cmd_plot_log(args) -> int:
    from drake_dcm.apps.common import check_output_path, check_plot_path
    check_plot_path(args.plot, "--plot")
    check_output_path(args.npz, "--npz")
    from drake_dcm.evaluation.plots import plot_run
    from drake_dcm.config.load import load_scenario
    given = load_scenario(args.scenario) if args.scenario else None
    channels = given.lcm if given is not None else LcmConfig()
    states, statuses, meta = read_lcm_log(args.logfile, channels)
    if given is None and not meta:
        raise UserError(f"the log names no scenario (no {channels.scenario_channel} "
                        "message): pass --scenario")
    s = given if given is not None else load_scenario(meta)
    robot = args.robot or (_robot_of(states, s) if states else None)
    if robot is not None:
        s = load_scenario(args.scenario or meta, robot=robot)
    log, plan = log_from_messages(states, statuses, s)
    trips = int(np.sum(np.diff(np.concatenate([[0], log["watchdog_state"]])) > 0.5))
    print(f"plot-log: {args.logfile}: {len(states)} robot states over {log['t'][-1]:.3f} s, "
          f"{len(statuses)} controller status messages, watchdog trips {trips}; "
          f"final CoM {np.round(log['com'][-1], 3).tolist()} m")
    if args.plot:
        plot_run(log, plan, args.plot, title=args.title or f"{s.name} [LCM log] "
                 f"{args.logfile}")
    if args.npz:
        from drake_dcm.evaluation.log import save_log
        save_log(args.npz, log)
    return 0


def add_parser(sub):
    p = sub.add_parser("plot-log", help="plot an lcm-logger file of a controller run")
    p.add_argument("logfile", help="lcm-logger output (.lcmlog)")
    p.add_argument("--plot", help="write the plots (.png)")
    p.add_argument("--scenario", help="the scenario of the run (default: from the log's "
                                      f"{LcmConfig().scenario_channel} channel)")
    p.add_argument("--robot", help="the robot of the run (default: the scenario's, or the "
                                   "shipped robot whose joints the log's states name)")
    p.add_argument("--title", help="plot title")
    p.add_argument("--npz", help="also write the rebuilt log (.npz)")
    p.set_defaults(func=cmd_plot_log)
    return p
