"""``drake-dcm controller | robot-sim | plot-log``: the walking controller and a simulated
robot as two processes talking LCM (the hardware row of ARCHITECTURE.md's data flow).

::

  drake-dcm robot-sim  SCENARIO [--lcm-url URL] [--duration T] [--drop F] [--latency S]
                       [--cut-start T --cut-duration D] [--log run.npz] [--sync]
                       [--realtime-rate R]
  drake-dcm controller SCENARIO [--lcm-url URL] [--duration T] [--watchdog-timeout S]
                       [--auto-rearm] [--realtime-rate R] [--log ctl.npz]
  drake-dcm plot-log   run.lcmlog --plot out.png [--scenario SCENARIO]

Start-up. ``robot-sim`` holds the robot (clock stopped, standing start) and re-sends
its initial state every 5 ms until the first valid command arrives; ``controller``
waits for the first valid robot state, loads it and only then starts its clock (so
the start-up order never trips the watchdog). Both then run with
``Simulator.set_target_realtime_rate(--realtime-rate)`` (default 1).

Clocks. The controller never runs more than 2 ms ahead of the newest robot state's
time (it waits for the robot, at most half the watchdog timeout of wall time, so a
dead stream still trips the watchdog): on a robot this never binds, with a
simulated robot slower than real time it keeps the plan in the robot's time.
``robot-sim --sync`` is the converse (no more than ``--max-lag`` ahead of the
controller's clock, the commands' utime): the pair then runs at the pace of the
slower process, for machines that cannot run the controller in real time.

Transport. Off ``memq://`` each process talks to the network through
:class:`LcmBridge`, drained each step (``udpm://``: :mod:`drake_dcm.lcm_io.udp`, LCM's
wire format on plain sockets; other URLs: python lcm), because
``DrakeLcm.HandleSubscriptions`` takes one datagram per call and loses messages at
1 kHz when the loop is busy. The bus taps only check the messages' wire layout and read their
header fields (:mod:`drake_dcm.lcm_io.wire`); the decoders validate and decode.

Faults (robot side, on the ROBOT_STATE stream): ``--drop`` a random fraction of the
messages, ``--latency`` a fixed delay, ``--cut-start/--cut-duration`` no messages at
all for a window. The controller's watchdog trips when no valid state arrived for
longer than ``--watchdog-timeout``: the commands switch to MODE_DAMPING, the status
says ``watchdog_state = 1``; it stays tripped until re-armed by any message on
``CONTROLLER_REARM`` (or automatically with ``--auto-rearm``, once fresh states flow
again).

Exit status: 0 done, 1 (robot-sim) the robot fell, 2 a user error (bad LCM URL,
joint names of the robot do not match the model, ...), 130 interrupted; both print
their counters on exit, also on Ctrl-C.
"""
from __future__ import annotations

import sys

from drake_dcm.apps.common import scenario_with_overrides
from drake_dcm.apps.controller_process import ControllerProcess
from drake_dcm.apps.process_common import (FIRST_STATE_TIMEOUT, MAX_LAG,
    MPC_TIME_LIMIT, _Interrupt)
from drake_dcm.apps.robot_sim_process import RobotSimProcess
from drake_dcm.errors import UserError
from drake_dcm.lcm_io.bridge import open_lcm
from drake_dcm.stations.hardware_station import (COMMAND_CHANNEL, COMMAND_TIMEOUT, DEFAULT_LCM_URL,
    REARM_CHANNEL, STATE_CHANNEL, STATUS_CHANNEL, WATCHDOG_TIMEOUT)


def cmd_controller(args) -> int:
    s = scenario_with_overrides(args)
    if not args.mpc_time_limit >= 0.0:
        raise UserError(f"--mpc-time-limit: must be >= 0, got {args.mpc_time_limit}")
    from drake_dcm.mpc.sparse_qp import SparseDcmMpc
    SparseDcmMpc.TIME_LIMIT = args.mpc_time_limit
    from drake_dcm.apps.plot_log import METADATA_CHANNEL
    lcm, bridge = open_lcm(args.lcm_url, inbound=(STATE_CHANNEL, REARM_CHANNEL),
                           outbound=(COMMAND_CHANNEL, STATUS_CHANNEL, METADATA_CHANNEL))
    proc = ControllerProcess(s, lcm, bridge=bridge, watchdog_timeout=args.watchdog_timeout,
                             auto_rearm=args.auto_rearm, realtime_rate=args.realtime_rate,
                             scenario_ref=args.scenario, log=bool(args.log))
    plan = proc.parts["plan"]
    duration = args.duration if args.duration is not None else \
        plan.duration + proc.parts["scenario"].sim.settle_time
    print(f"controller: {s.name} on {args.lcm_url}, waiting for {STATE_CHANNEL} ...",
          flush=True)
    with _Interrupt() as intr:
        try:
            proc.wait_first_state(args.first_state_timeout, intr)
        except KeyboardInterrupt:
            print("controller: interrupted before the first robot state", file=sys.stderr)
            return 130
        print(f"controller: first robot state received, running {duration:g} s", flush=True)
        done = proc.advance_to(duration, intr)
    proc.print_counters()
    if args.log:
        from drake_dcm.evaluation.results import save_log
        L = {k: lg.FindLog(proc.root) for k, lg in proc.parts["loggers"].items()}
        save_log(args.log, {f"{k}_{n}": v for k, lg in L.items()
                            for n, v in (("t", lg.sample_times()), ("data", lg.data().T))})
    return 0 if done else 130



def cmd_robot_sim(args) -> int:
    from drake_dcm.lcm_io.faults import StreamFaults
    s = scenario_with_overrides(args)
    if not 0.0 <= args.drop < 1.0:
        raise UserError(f"--drop: expected a fraction in [0, 1), got {args.drop}")
    if args.latency < 0 or args.cut_duration < 0:
        raise UserError("--latency and --cut-duration must be >= 0")
    lcm, bridge = open_lcm(args.lcm_url, inbound=(COMMAND_CHANNEL,),
                           outbound=(STATE_CHANNEL,))
    faults = StreamFaults(drop=args.drop, latency=args.latency, cut_start=args.cut_start,
                          cut_duration=args.cut_duration, seed=args.seed)
    proc = RobotSimProcess(s, lcm, bridge=bridge, faults=faults,
                           command_timeout=args.command_timeout,
                           realtime_rate=args.realtime_rate,
                           log_period=0.002 if args.log else 0.01, log=bool(args.log),
                           sync=args.sync,
                           max_lag=args.max_lag + args.latency)
    plan = proc.parts["plan"]
    duration = args.duration if args.duration is not None else \
        plan.duration + proc.parts["scenario"].sim.settle_time
    print(f"robot-sim: {s.name} on {args.lcm_url}, holding the robot until the first "
          f"{COMMAND_CHANNEL} ...", flush=True)
    with _Interrupt() as intr:
        if not proc.hold_until_command(args.wait, intr):
            print("robot-sim: no command received" if not intr.hit else
                  "robot-sim: interrupted", file=sys.stderr)
            return 130 if intr.hit else 1
        print(f"robot-sim: first command received, running {duration:g} s", flush=True)
        proc.start()
        done = proc.advance_to(duration, intr)
    proc.print_counters()
    if args.log:
        from drake_dcm.evaluation.results import save_log
        save_log(args.log, proc.log())
    if not done:
        return 130
    return 1 if proc.fell_at is not None else 0



def _common(p):
    p.add_argument("scenario", help="a shipped scenario name or a YAML path")
    p.add_argument("--lcm-url", default=DEFAULT_LCM_URL,
                   help=f"LCM URL (default {DEFAULT_LCM_URL}; memq:// is in-process only)")
    p.add_argument("--duration", type=float,
                   help="s of controller / robot time (default: plan + settle time)")
    p.add_argument("--realtime-rate", type=float, default=1.0,
                   help="target real-time rate of the loop (default 1)")
    p.add_argument("--mode", help="MPC mode override")
    p.add_argument("--push", help="push force FX,FY in N (robot-sim applies it)")
    p.add_argument("--push-start", type=float)
    p.add_argument("--push-duration", type=float)


def add_lcm_parsers(sub):
    """Register ``controller``, ``robot-sim`` and ``plot-log`` on the CLI's subparsers."""
    c = sub.add_parser("controller", help="run the walking controller against a robot on LCM")
    _common(c)
    c.add_argument("--watchdog-timeout", type=float, default=WATCHDOG_TIMEOUT,
                   help=f"s without a valid robot state before damping (default "
                        f"{WATCHDOG_TIMEOUT})")
    c.add_argument("--auto-rearm", action="store_true",
                   help="re-arm the watchdog by itself once states flow again (default: "
                        f"only a message on {REARM_CHANNEL})")
    c.add_argument("--first-state-timeout", type=float, default=FIRST_STATE_TIMEOUT,
                   help="s (wall) to wait for the first robot state")
    c.add_argument("--log", help="write the controller-side log (.npz)")
    c.add_argument("--mpc-time-limit", type=float, default=MPC_TIME_LIMIT,
                   help=f"s, wall-clock limit of one MPC solve (default {MPC_TIME_LIMIT:g}; 0: none)")
    c.set_defaults(func=cmd_controller)

    r = sub.add_parser("robot-sim", help="simulate the humanoid behind the LCM robot driver")
    _common(r)
    r.add_argument("--drop", type=float, default=0.0, help="fraction of state messages dropped")
    r.add_argument("--latency", type=float, default=0.0, help="s added to every state message")
    r.add_argument("--cut-start", type=float, help="s: start of a state-stream cut")
    r.add_argument("--cut-duration", type=float, default=0.0, help="s: length of the cut")
    r.add_argument("--seed", type=int, default=0, help="random seed of --drop")
    r.add_argument("--command-timeout", type=float, default=COMMAND_TIMEOUT,
                   help=f"s without a command before the driver damps (default "
                        f"{COMMAND_TIMEOUT})")
    r.add_argument("--wait", type=float, default=None,
                   help="s (wall) to wait for the first command (default: forever)")
    r.add_argument("--sync", action="store_true",
                   help="do not run ahead of the controller's clock (command utime) by "
                        "more than --max-lag: for machines too slow for real time "
                        "(default off)")
    r.add_argument("--max-lag", type=float, default=MAX_LAG,
                   help=f"s, --sync: lead over the controller's clock (default {MAX_LAG}; "
                        "--latency is added)")
    r.add_argument("--log", help="write the robot-side log (.npz, plot_run keys)")
    r.set_defaults(func=cmd_robot_sim)

    from drake_dcm.apps import plot_log
    plot_log.add_parser(sub)
    return c, r


__all__ = ["add_lcm_parsers", "cmd_controller", "cmd_robot_sim", "ControllerProcess",
           "RobotSimProcess", "open_lcm", "STATUS_CHANNEL"]
