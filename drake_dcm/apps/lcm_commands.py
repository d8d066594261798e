"""``drake-dcm controller | robot-sim | plot-log``: the walking controller and a simulated
robot as two processes talking LCM: the same controller subdiagram as ``simulate``, with
the LCM interface in place of the plant.

::

  drake-dcm robot-sim  SCENARIO [--lcm-url URL] [--duration T] [--command-timeout S]
                       [--drop F] [--latency S] [--cut-start T --cut-duration D] [--seed N]
                       [--sync [--max-lag S]] [--wait S] [--realtime-rate R] [--log run.npz]
  drake-dcm controller SCENARIO [--lcm-url URL] [--duration T] [--watchdog-timeout S]
                       [--auto-rearm] [--first-state-timeout S] [--max-lead S]
                       [--mpc-time-limit S] [--realtime-rate R] [--log ctl.npz]
  drake-dcm plot-log   run.lcmlog --plot out.png [--scenario SCENARIO]

Both also take ``--robot NAME|PATH`` (the robot description, ``humanoid.robot``: the
joint names the messages carry), ``--mode``, ``--push/--push-start/--push-duration``
(robot-sim applies the push) and ``--set PATH=VALUE`` (any scenario field).

Configuration. The LCM URL, the channels, the timeouts, the periods and the pacing
leads are the scenario's ``lcm`` section (:class:`drake_dcm.config.lcm.LcmConfig`;
``drake-dcm config`` lists its fields); each option above that names one overrides
that field for the run, after ``--set``: ``--lcm-url`` sets ``lcm.url``,
``--watchdog-timeout`` ``lcm.watchdog_timeout``, ``--command-timeout``
``lcm.command_timeout``, ``--first-state-timeout`` ``lcm.first_state_timeout``,
``--max-lead`` ``lcm.max_lead``, ``--max-lag`` ``lcm.max_lag``, ``--mpc-time-limit``
``lcm.mpc_time_limit``, ``--mpc-search-time-limit`` ``lcm.mpc_search_time_limit``. The
controller runs the MPC with ``mpc.solver.time_limit =
lcm.mpc_time_limit`` (default 1.5 ms) and, in the modes with step timing,
``mpc.timing.time_limit = lcm.mpc_search_time_limit`` (4 ms): a hard tick must not stall the
real-time loop.

Start-up. ``robot-sim`` holds the robot (clock stopped, standing start) and re-sends
its initial state every ``lcm.hold_resend_period`` (5 ms) until the first valid
command arrives; ``controller`` waits (at most ``--first-state-timeout``) for the
first valid robot state, loads it and only then starts its clock, so the start-up
order never trips the watchdog. Both then run with
``Simulator.set_target_realtime_rate(--realtime-rate)`` (default 1).

Clocks. The controller never runs more than ``lcm.max_lead`` (2 ms) ahead of the
newest robot state's time: it waits for the robot, at most half the watchdog timeout
of wall time (``lcm.start_grace`` before the robot's clock starts), so a dead stream
still trips the watchdog. On a robot this never binds; with a simulated robot slower
than real time it keeps the plan in the robot's time. ``robot-sim --sync`` is the
converse (no more than ``--max-lag`` plus ``--latency`` ahead of the controller's
clock, the commands' utime; it stops waiting after ``lcm.sync_timeout`` of wall time
without progress): the pair then runs at the pace of the slower process, for machines
that cannot run the controller in real time.

Transport. Each process has one Drake ``DrakeLcm`` on the URL (``udpm://``: liblcm's UDP
multicast, which reassembles fragmented messages; ``memq://`` in one process), which
the diagram's ``LcmInterfaceSystem`` pumps at every simulator step
(:mod:`drake_dcm.lcm_io.bus`; ``drake-dcm bench --lcm`` measured it against python lcm
and a hand-written socket transport, :mod:`drake_dcm.apps.bench_lcm`). The bus taps only
read the messages' header fields (:mod:`drake_dcm.lcm_io.wire`); the decoders validate
and decode.

Real time. The controller counts, and sends on ``lcm.status_channel``
(``controller_status_t``): MPC ticks longer than ``mpc.solver.time_limit``
(``mpc_overruns``), commands whose whole-body QP took longer than the command period
(``wbc_overruns``), and loop steps that ended more than ``lcm.loop_lag_limit`` behind
real time (``loop_overruns``, with the current lag in ``loop_lag``); it keeps sending
commands and status while it is behind. The WBC's iteration cap is
``humanoid.wbc.max_iter``.

Faults (robot side, on the ROBOT_STATE stream): ``--drop`` a random fraction of the
messages (seeded by ``--seed``), ``--latency`` a fixed delay, ``--cut-start /
--cut-duration`` no messages at all for a window. The controller's watchdog trips
when no valid state arrived for longer than ``--watchdog-timeout``: the commands
switch to MODE_DAMPING, the status says ``watchdog_state = 1``; it stays tripped until
re-armed by any message on ``lcm.rearm_channel`` (CONTROLLER_REARM), or automatically
with ``--auto-rearm`` once fresh states flow again. The robot driver damps the joints
(``lcm.damping_leg`` / ``lcm.damping_upper``) when no valid command arrived for
``--command-timeout``.

Logs. ``--log`` writes each side's loggers (.npz; robot-sim's in the keys of the
``simulate`` plots); ``plot-log`` draws the ``simulate`` plots from an lcm-logger
recording of a run (:mod:`drake_dcm.apps.plot_log`).

Exit status: 0 done, 1 (robot-sim) the robot fell or no command came within
``--wait``, 2 a user error (bad option or LCM URL, joint names of the robot that do
not match the model, no robot state within ``--first-state-timeout``, ...), 130
interrupted; both print their counters on exit, also on Ctrl-C.
"""
from __future__ import annotations

import math
import sys

from drake_dcm.apps.common import (add_robot_argument, add_set_argument,
                                   check_humanoid_height, check_output_path,
                                   scenario_with_overrides)
from drake_dcm.apps.controller_process import ControllerProcess
from drake_dcm.apps.process_common import COUNTER_LOG_PERIOD, _Interrupt
from drake_dcm.apps.robot_sim_process import RobotSimProcess
from drake_dcm.config.fields import check_bounds
from drake_dcm.config.lcm import LcmConfig
from drake_dcm.errors import ConfigError, UserError
from drake_dcm.lcm_io.bus import open_lcm

_DEFAULT = LcmConfig()

# option (argparse dest) -> field of the scenario's lcm section
CONTROLLER_OPTIONS = {"lcm_url": "url", "watchdog_timeout": "watchdog_timeout",
                      "first_state_timeout": "first_state_timeout", "max_lead": "max_lead",
                      "mpc_time_limit": "mpc_time_limit",
                      "mpc_search_time_limit": "mpc_search_time_limit"}
ROBOT_SIM_OPTIONS = {"lcm_url": "url", "command_timeout": "command_timeout",
                     "max_lag": "max_lag"}


def lcm_scenario(args, options: dict):
    """The scenario of ``args`` (with the common overrides) whose ``lcm`` fields are set
    from the given options; a value outside a field's bounds is a UserError naming the
    option and the field."""
    s = scenario_with_overrides(args)
    for dest, field in options.items():
        value = getattr(args, dest, None)
        if value is None:
            continue
        setattr(s.lcm, field, value)
        try:
            check_bounds(s.lcm, "lcm")
        except ConfigError as e:
            raise UserError(f"--{dest.replace('_', '-')}: {e}") from None
    return s


def controller_scenario(args):
    """The controller's scenario: :func:`lcm_scenario` with the controller's options, and
    ``mpc.solver.time_limit = lcm.mpc_time_limit`` and ``mpc.timing.time_limit =
    lcm.mpc_search_time_limit`` (this run's copy: in real time a hard tick must not stall
    the loop; simulations keep the scenario's limits)."""
    s = lcm_scenario(args, CONTROLLER_OPTIONS)
    s.mpc.solver.time_limit = s.lcm.mpc_time_limit
    s.mpc.timing.time_limit = s.lcm.mpc_search_time_limit
    return s


def _duration(args, proc) -> float:
    s = proc.parts["scenario"]
    return args.duration if args.duration is not None else \
        proc.parts["plan"].duration + s.sim.settle_time


def cmd_controller(args) -> int:
    check_output_path(args.log, "--log")
    s = controller_scenario(args)
    check_humanoid_height(s)
    c = s.lcm
    lcm = open_lcm(c.url)
    proc = ControllerProcess(s, lcm, auto_rearm=args.auto_rearm,
                             realtime_rate=args.realtime_rate, scenario_ref=args.scenario,
                             log=bool(args.log))
    duration = _duration(args, proc)
    print(f"controller: {s.name} on {c.url}, waiting for {c.state_channel} ...", flush=True)
    for n in proc.parts["notes"]:
        print("controller: note: " + n, flush=True)
    with _Interrupt() as intr:
        try:
            proc.wait_first_state(interrupt=intr)
        except KeyboardInterrupt:
            print("controller: interrupted before the first robot state", file=sys.stderr)
            return 130
        print(f"controller: first robot state received, running {duration:g} s", flush=True)
        done = proc.advance_to(duration, intr)
    proc.print_counters()
    if args.log:
        from drake_dcm.evaluation.log import save_log
        L = {k: lg.FindLog(proc.root) for k, lg in proc.parts["loggers"].items()}
        save_log(args.log, {f"{k}_{n}": v for k, lg in L.items()
                            for n, v in (("t", lg.sample_times()), ("data", lg.data().T))})
    return 0 if done else 130


def cmd_robot_sim(args) -> int:
    from drake_dcm.lcm_io.faults import StreamFaults
    check_output_path(args.log, "--log")
    s = lcm_scenario(args, ROBOT_SIM_OPTIONS)
    check_humanoid_height(s)
    c = s.lcm
    if not 0.0 <= args.drop < 1.0:
        raise UserError(f"--drop: expected a fraction in [0, 1), got {args.drop}")
    for flag, value in (("--latency", args.latency), ("--cut-duration", args.cut_duration),
                        ("--cut-start", args.cut_start)):
        # (a NaN passes every comparison: asked for finiteness first)
        if value is not None and not (math.isfinite(value) and value >= 0.0):
            raise UserError(f"{flag}: expected a finite time >= 0 s, got {value}")
    lcm = open_lcm(c.url)
    faults = StreamFaults(drop=args.drop, latency=args.latency, cut_start=args.cut_start,
                          cut_duration=args.cut_duration, seed=args.seed)
    proc = RobotSimProcess(s, lcm, faults=faults,
                           realtime_rate=args.realtime_rate,
                           log_period=None if args.log else COUNTER_LOG_PERIOD,
                           log=bool(args.log), sync=args.sync)
    duration = _duration(args, proc)
    print(f"robot-sim: {s.name} on {c.url}, holding the robot until the first "
          f"{c.command_channel} ...", flush=True)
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
        from drake_dcm.evaluation.log import save_log
        save_log(args.log, proc.log())
    if not done:
        return 130
    return 1 if proc.fell_at is not None else 0


def _common(p):
    p.add_argument("scenario", help="a shipped scenario name or a YAML path")
    add_robot_argument(p)
    p.add_argument("--lcm-url", help=f"LCM URL (default: the scenario's lcm.url, "
                                     f"{_DEFAULT.url} unless it sets one; memq:// is "
                                     "in-process only)")
    p.add_argument("--duration", type=float,
                   help="s of controller / robot time (default: plan + settle time)")
    p.add_argument("--realtime-rate", type=float, default=1.0,
                   help="target real-time rate of the loop (default 1)")
    p.add_argument("--mode", help="MPC mode override")
    p.add_argument("--push", help="push force FX,FY in N (robot-sim applies it)")
    p.add_argument("--push-start", type=float)
    p.add_argument("--push-duration", type=float)
    add_set_argument(p)


def _field_option(p, dest: str, what: str):
    """An option overriding the field lcm.<dest> (float seconds)."""
    p.add_argument(f"--{dest.replace('_', '-')}", type=float,
                   help=f"s, {what} (default: lcm.{dest} of the scenario, "
                        f"{getattr(_DEFAULT, dest):g} unless it sets one)")


def add_lcm_parsers(sub):
    """Register ``controller``, ``robot-sim`` and ``plot-log`` on the CLI's subparsers."""
    c = sub.add_parser("controller", help="run the walking controller against a robot on LCM")
    _common(c)
    _field_option(c, "watchdog_timeout", "no valid robot state for this long trips the "
                  "watchdog (damping)")
    c.add_argument("--auto-rearm", action="store_true",
                   help="re-arm the watchdog by itself once states flow again (default: "
                        "only a message on lcm.rearm_channel)")
    _field_option(c, "first_state_timeout", "wall time to wait for the first robot state")
    _field_option(c, "max_lead", "lead of the controller's clock over the newest robot state")
    _field_option(c, "mpc_time_limit", "wall-clock limit of one MPC solve (0: none)")
    _field_option(c, "mpc_search_time_limit", "wall-clock budget of a tick's timeline search "
                  "in the +timing modes (0: none)")
    c.add_argument("--log", help="write the controller-side log (.npz)")
    c.set_defaults(func=cmd_controller)

    r = sub.add_parser("robot-sim", help="simulate the humanoid behind the LCM robot driver")
    _common(r)
    r.add_argument("--drop", type=float, default=0.0, help="fraction of state messages dropped")
    r.add_argument("--latency", type=float, default=0.0, help="s added to every state message")
    r.add_argument("--cut-start", type=float, help="s: start of a state-stream cut")
    r.add_argument("--cut-duration", type=float, default=0.0, help="s: length of the cut")
    r.add_argument("--seed", type=int, default=0, help="random seed of --drop")
    _field_option(r, "command_timeout", "no valid command for this long: the driver damps")
    r.add_argument("--wait", type=float, default=None,
                   help="s (wall) to wait for the first command (default: forever)")
    r.add_argument("--sync", action="store_true",
                   help="do not run ahead of the controller's clock (command utime) by "
                        "more than --max-lag: for machines too slow for real time "
                        "(default off)")
    _field_option(r, "max_lag", "--sync: lead over the controller's clock (--latency is added)")
    r.add_argument("--log", help="write the robot-side log (.npz, plot_run keys)")
    r.set_defaults(func=cmd_robot_sim)

    from drake_dcm.apps import plot_log
    plot_log.add_parser(sub)
    return c, r


__all__ = ["add_lcm_parsers", "cmd_controller", "cmd_robot_sim", "controller_scenario",
           "lcm_scenario",
           "ControllerProcess", "RobotSimProcess", "open_lcm"]
