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
:class:`LcmBridge`, drained each step (``udpm://``: :mod:`drake_dcm.lcm_udp`, LCM's
wire format on plain sockets; other URLs: python lcm), because
``DrakeLcm.HandleSubscriptions`` takes one datagram per call and loses messages at
1 kHz when the loop is busy. The bus taps only check the messages' wire layout and read their
header fields (:mod:`drake_dcm.systems.lcm_wire`); the decoders validate and decode.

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

import contextlib
import os
import signal
import sys
import time

import numpy as np

from .diagrams.hardware import (COMMAND_CHANNEL, COMMAND_TIMEOUT, DEFAULT_LCM_URL,
                                REARM_CHANNEL, STATE_CHANNEL, STATUS_CHANNEL,
                                WATCHDOG_TIMEOUT)
from .systems.lcm_robot_interface import MODE_NORMAL
from .systems.lcm_wire import COMMAND, STATE, WireError

FIRST_STATE_TIMEOUT = 30.0     # s wall, controller: wait this long for the first state
HOLD_RESEND_PERIOD = 0.005     # s wall, robot-sim: initial state re-sent while waiting
CHUNK = 0.01                   # s sim, the loop's AdvanceTo step (re-arm checks, Ctrl-C)
PACE_STEP = 0.001              # s sim, controller step when pacing to the robot's clock
START_GRACE = 2.0              # s wall, controller: wait for the robot's clock to start
MAX_LEAD = 0.002               # s, the controller's clock may lead the newest robot state
MAX_LAG = 0.005                # s, robot-sim --sync: max lead over the controller's clock
SYNC_TIMEOUT = 1.0             # s wall, robot-sim --sync: stop waiting for a silent controller
FALL_CHECK_PERIOD = 0.005      # s sim, robot-sim: how often the fall test runs
# s wall, controller: OSQP time limit of an MPC tick. A 10 ms period also holds five WBC
# solves, and a longer MPC tick delays the next command: measured on paper_fig2 at real
# time, 3 ms let the robot fall 1.4 s after the push in 3 of 3 runs; with 1.5 ms it
# recovered in 4 of 6 (README, LCM section).
MPC_TIME_LIMIT = 0.0015


def _user_error(msg):
    from .cli import UserError
    return UserError(msg)


@contextlib.contextmanager
def _quiet_stderr():
    """Silence C-level stderr (liblcm prints its own error line)."""
    sys.stderr.flush()
    fd = os.dup(2)
    try:
        with open(os.devnull, "w") as dn:
            os.dup2(dn.fileno(), 2)
            yield
    finally:
        os.dup2(fd, 2)
        os.close(fd)


class LcmBridge:
    """The network side of a process: the network bus (``udpm://``:
    :class:`drake_dcm.lcm_udp.UdpmBus`; another LCM URL: python ``lcm.LCM(url)``) <->
    an in-process ``DrakeLcm("memq://")`` (``local``) that the diagram uses.

    Why: ``DrakeLcm.HandleSubscriptions`` on ``udpm://`` hands over at most one
    datagram per call, so a 1 kHz loop that is busy (2 shared cores) loses about a
    quarter of the messages in the kernel (measured: 485 of 1770 received at one
    call per 4 ms); draining the socket at every pump receives them all, and without
    python lcm's receive thread, which woke for every datagram on the group (our own
    looped-back ones too). ``inbound`` channels are copied network -> local,
    ``outbound`` local -> network (never both: udpm loops our own messages back)."""

    def __init__(self, url: str, inbound, outbound):
        from pydrake.lcm import DrakeLcm
        try:
            with _quiet_stderr():
                if url.startswith("udpm://"):
                    from .lcm_udp import UdpmBus
                    self.net = UdpmBus(url)
                else:
                    import lcm as _lcm
                    self.net = _lcm.LCM(url)
        except Exception:  # noqa: BLE001
            raise _user_error(f"cannot open LCM URL {url!r} (bad scheme, address or port, "
                              "or no multicast route: ip route add 224.0.0.0/4 dev lo)")
        self.url = url
        self.local = DrakeLcm("memq://")
        self.received = {ch: 0 for ch in inbound}
        for ch in inbound:
            self.net.subscribe(ch, self._in)
        for ch in outbound:
            self.local.Subscribe(ch, lambda data, ch=ch: self.net.publish(ch, data))

    def _in(self, channel, data):
        self.received[channel] = self.received.get(channel, 0) + 1
        self.local.Publish(channel, data)

    def pump(self, timeout_ms: int = 0) -> int:
        """Deliver everything pending both ways; wait up to ``timeout_ms`` for the first
        network message. Returns the number of network messages received."""
        n = 0
        drain(self.local)
        if self.net.handle_timeout(int(timeout_ms)) > 0:
            n += 1
            while self.net.handle_timeout(0) > 0:
                n += 1
        drain(self.local)
        return n


def open_lcm(url: str, inbound=(), outbound=()):
    """(DrakeLcm for the diagram, LcmBridge or None) for ``url``: ``memq://`` is used
    directly, anything else through an :class:`LcmBridge`; UserError (exit 2) if the
    URL cannot be opened."""
    from pydrake.lcm import DrakeLcm
    if url.startswith("memq://"):
        return DrakeLcm(url), None
    bridge = LcmBridge(url, inbound, outbound)
    return bridge.local, bridge


def pump(lcm, bridge=None, timeout_ms: int = 0) -> int:
    if bridge is not None:
        return bridge.pump(timeout_ms)
    n = lcm.HandleSubscriptions(int(timeout_ms))
    return n + drain(lcm)


def drain(lcm, limit: int = 10000) -> int:
    """Handle every pending message of a DrakeLcm (the subscriber systems keep the
    newest)."""
    n = 0
    while n < limit and lcm.HandleSubscriptions(0) > 0:
        n += 1
    return n


def _scenario(args):
    from .cli import scenario_with_overrides
    return scenario_with_overrides(args)


def _pct(values, q):
    v = np.asarray(values, float)
    return float(np.percentile(v, q)) if len(v) else float("nan")


def _ms(values):
    v = np.asarray(values, float)
    if not len(v):
        return "n/a"
    return f"median {1e3 * _pct(v, 50):.2f} ms, p99 {1e3 * _pct(v, 99):.2f} ms, " \
           f"max {1e3 * v.max():.2f} ms (n={len(v)})"


def _cpu_per_sim_s(proc) -> float:
    """Process CPU time (user + sys, both threads) since the clock started, per
    simulated second: what a real-time run needs of one core (wall time is noisy on
    shared cores)."""
    t = proc.root.get_time()
    if not hasattr(proc, "cpu_start") or t <= 0:
        return float("nan")
    return (time.process_time() - proc.cpu_start) / t


class _Interrupt:
    """SIGINT/SIGTERM -> a flag checked by the loops (counters still printed)."""

    def __init__(self):
        self.hit = False
        self._old = {}

    def __enter__(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self._old[sig] = signal.signal(sig, self._on)
            except ValueError:      # not the main thread
                pass
        return self

    def _on(self, *_):
        self.hit = True

    def __exit__(self, *exc):
        for sig, h in self._old.items():
            signal.signal(sig, h)


# ---------------------------------------------------------------------------------
# the controller process
# ---------------------------------------------------------------------------------
class ControllerProcess:
    """The controller side: build_hardware + its loop (first-state wait, re-arm,
    counters). Usable in-process (``memq://``) by tests: ``wait_first_state``,
    ``start``, ``advance_to``, ``rearm``, ``counters``. ``log`` False (``controller``
    without ``--log``): only the logger the counters need."""

    def __init__(self, scenario, lcm, watchdog_timeout=WATCHDOG_TIMEOUT, auto_rearm=False,
                 realtime_rate=None, options=None, scenario_ref=None, pace_to_robot=None,
                 max_lead=MAX_LEAD, bridge=None, log=True):
        from pydrake.systems.analysis import Simulator
        from .diagrams.hardware import build_hardware
        self.lcm, self.bridge = lcm, bridge
        self.scenario_ref = scenario_ref or scenario.name
        self.diagram, self.parts = build_hardware(scenario, lcm, options=options,
                                                  watchdog_timeout=watchdog_timeout, log=log)
        self.decoder = self.parts["decoder"]
        self.auto_rearm = auto_rearm
        self.sim = Simulator(self.diagram)
        if realtime_rate:
            self.sim.set_target_realtime_rate(realtime_rate)
        self.root = self.sim.get_mutable_context()
        self.started = False
        self._first = None
        self._rearm_requests = 0
        self.rearms = 0
        self.trips = []                # controller times of watchdog trips
        self.state_seqs = []           # seq of every state message seen on the bus
        self.state_rx_wall = {}        # utime -> wall time of receipt
        self.commands = 0
        self.damping_commands = 0
        self.lcm.Subscribe(STATE_CHANNEL, self._on_state)
        self.lcm.Subscribe(REARM_CHANNEL, self._on_rearm)
        self.lcm.Subscribe(COMMAND_CHANNEL, self._on_command)
        self.command_latency_wall = []  # publish (wall) - receipt of the state answered
        self.realtime_rate = realtime_rate or 0.0
        self.pace_to_robot = bool(realtime_rate) if pace_to_robot is None else pace_to_robot
        self.max_lead = float(max_lead)
        self._utime0 = None
        self.robot_time = 0.0          # newest robot utime seen, from the first one [s]
        self.last_state_wall = None
        self.paced_wall = 0.0          # wall time spent waiting for the robot's clock

    # -- bus taps ---------------------------------------------------------------
    def _on_state(self, data):
        # the wire layout only: the decoder validates and decodes the newest state
        try:
            (utime, seq), *_ = STATE.parse(data)
        except WireError:       # counted by the decoder
            return
        self.state_seqs.append(seq)
        now = time.monotonic()
        self.state_rx_wall[utime] = now
        if self.started:
            if self._utime0 is None:
                self._utime0 = utime
            self.robot_time = max(self.robot_time, (utime - self._utime0) * 1e-6)
            self.last_state_wall = now
        if len(self.state_rx_wall) > 50000:
            self.state_rx_wall.pop(next(iter(self.state_rx_wall)))
        if self._first is None:
            self._first = data

    def _on_rearm(self, data):
        self._rearm_requests += 1

    def _on_command(self, data):
        # our own commands (udpm loops back; memq delivers to every subscriber)
        try:
            _, _, state_utime = COMMAND.header(data)
        except WireError:
            return
        self.commands += 1
        if data[-1] != MODE_NORMAL:     # the mode is the last byte
            self.damping_commands += 1
        t_rx = self.state_rx_wall.get(state_utime)
        if t_rx is not None and self.started and state_utime > 0:
            self.command_latency_wall.append(time.monotonic() - t_rx)

    # -- start-up ---------------------------------------------------------------
    def wait_first_state(self, timeout=FIRST_STATE_TIMEOUT, interrupt=None):
        """Block until a valid robot state arrived (UserError on a joint-name mismatch
        or after ``timeout`` s wall), load it into the decoder and start the clock."""
        from .systems.lcm_robot_interface import JointMap, _parse, _Rejected
        jm = JointMap(self.parts["plant"])
        t0 = time.monotonic()
        while True:
            while self._first is None:
                if time.monotonic() - t0 > timeout:
                    raise _user_error(f"no robot state on {STATE_CHANNEL} within {timeout:g} s "
                                      f"(is robot-sim running on the same LCM URL?)")
                if interrupt is not None and interrupt.hit:
                    raise KeyboardInterrupt
                pump(self.lcm, self.bridge, 10)
            data, self._first = self._first, None
            try:
                (utime, _), n, block, _, _ = _parse(STATE, data)
                jm.wire_order(n, block)
            except _Rejected as rej:
                if rej.kind in ("joint_count", "unknown_joint"):
                    raise _user_error(
                        f"the robot's joints do not match the model: {rej} (robot sends "
                        f"{n} joints, the model has {jm.n})")
                continue
            if self.decoder.preload(self.root, data):
                self._utime0 = utime
                break
        self.sim.Initialize()
        self.started = True
        self.wall_start = time.monotonic()
        self.cpu_start = time.process_time()

    # -- running ----------------------------------------------------------------
    def tripped(self) -> bool:
        return self.decoder.is_tripped(self.root)

    def rearm(self):
        self.decoder.rearm(self.root)
        self.rearms += 1

    def _publish_metadata(self):
        from .plot_log import METADATA_CHANNEL
        self.lcm.Publish(METADATA_CHANNEL, str(self.scenario_ref).encode())
        self._meta_t = self.root.get_time()

    def _poll_trips(self, mem):
        while mem.trips > len(self.trips):
            self.trips.append(mem.last_trip_time)

    def _poll(self):
        if self.root.get_time() - getattr(self, "_meta_t", -1e9) >= 1.0:
            self._publish_metadata()
        mem = self.decoder._mem(self.decoder.GetMyContextFromRoot(self.root))
        self._poll_trips(mem)
        tripped = bool(mem.tripped)
        if tripped and self._rearm_requests:
            self.rearm()
        elif tripped and self.auto_rearm:
            if self.root.get_time() - mem.last_valid_time <= self.decoder.timeout and \
                    mem.accepted > 0:
                self.rearm()
        self._rearm_requests = 0

    def _pace(self):
        """Do not run ahead of the robot's clock (newest state time + ``max_lead``):
        wait for fresh states, but at most half the watchdog timeout (wall, scaled by
        the real-time rate) after the last one, so a dead stream still trips the
        watchdog in (controller) time. Before the robot's clock starts (robot-sim's
        hold re-sends t = 0) the wait is up to :data:`START_GRACE`: the robot's
        start-up does not trip the watchdog."""
        limit = 0.5 * self.decoder.timeout / max(self.realtime_rate, 1e-3)
        if self.robot_time <= 0.0:      # the robot's clock has not started yet (hold)
            limit = START_GRACE
        t0 = time.monotonic()
        while self.root.get_time() - self.robot_time > self.max_lead:
            last = self.last_state_wall if self.last_state_wall is not None else t0
            if time.monotonic() - last > limit:
                break
            pump(self.lcm, self.bridge, 1)
        self.paced_wall += time.monotonic() - t0

    def advance_to(self, t, interrupt=None):
        step = PACE_STEP if self.pace_to_robot else CHUNK
        next_poll = self.root.get_time()
        while self.root.get_time() < t - 1e-9:
            if interrupt is not None and interrupt.hit:
                return False
            if self.pace_to_robot:
                self._pace()
            pump(self.lcm, self.bridge)
            self.sim.AdvanceTo(min(t, self.root.get_time() + step))
            if self.root.get_time() >= next_poll - 1e-9:
                self._poll()
                next_poll = self.root.get_time() + CHUNK
        return True

    def counters(self) -> dict:
        d = self.decoder
        ctx = d.GetMyContextFromRoot(self.root)
        mem = d._mem(ctx)
        seqs = np.unique(np.asarray(self.state_seqs, int))
        dropped = int(seqs[-1] - seqs[0] + 1 - len(seqs)) if len(seqs) else 0
        enc = self.parts["encoder"]
        emem = enc._mem(enc.GetMyContextFromRoot(self.root))
        lg = self.parts["loggers"]["state_utime"].FindLog(self.root)
        t, su = lg.sample_times(), lg.data()[0]
        # Controller time minus the robot time of the state in use; both clocks count from
        # the first state (the one the controller started from, _utime0).
        ok = su > 0
        age = (t[ok] - (su[ok] - self._utime0) * 1e-6 if np.any(ok) and self._utime0 is not None
               else np.zeros(0))
        wall = time.monotonic() - getattr(self, "wall_start", time.monotonic())
        self._poll_trips(mem)
        return dict(t=self.root.get_time(), states_seen=len(self.state_seqs),
                    states_accepted=int(mem.accepted), dropped=dropped,
                    rejected=d.rejection_counts(self.root), watchdog_trips=len(self.trips),
                    trip_times=[round(x, 4) for x in self.trips], rearms=self.rearms,
                    tripped_now=bool(mem.tripped), commands_sent=int(emem.seq),
                    commands_damping=self.damping_commands,
                    nan_commands=int(emem.nan_count), clipped_commands=int(emem.clip_count),
                    latency_wall=np.asarray(self.command_latency_wall),
                    state_age=age,
                    realtime_factor=self.root.get_time() / max(wall, 1e-9),
                    cpu_per_sim_s=_cpu_per_sim_s(self),
                    paced_wall_s=self.paced_wall)

    def print_counters(self, file=sys.stdout):
        c = self.counters()
        rej = {k: v for k, v in c["rejected"].items() if v}
        print(f"controller: t = {c['t']:.3f} s (real-time factor {c['realtime_factor']:.2f}, "
              f"CPU {c['cpu_per_sim_s']:.2f} s per s); "
              f"states seen {c['states_seen']}, accepted {c['states_accepted']} (the rest "
              f"superseded by a newer one before use), dropped {c['dropped']}, rejected "
              f"{sum(rej.values())} {rej}; watchdog trips "
              f"{c['watchdog_trips']} at {c['trip_times']} s, re-arms {c['rearms']}, "
              f"tripped now {int(c['tripped_now'])}; commands sent {c['commands_sent']} "
              f"(damping {c['commands_damping']}, non-finite {c['nan_commands']}, clipped "
              f"{c['clipped_commands']})", file=file)
        print(f"controller: state receipt -> command sent (wall): {_ms(c['latency_wall'])}; "
              f"age of the state used (controller time): {_ms(c['state_age'])}; waited "
              f"{c['paced_wall_s']:.2f} s (wall) for the robot's clock", file=file)
        file.flush()


def cmd_controller(args) -> int:
    s = _scenario(args)
    if not args.mpc_time_limit >= 0.0:
        raise _user_error(f"--mpc-time-limit: must be >= 0, got {args.mpc_time_limit}")
    from .mpc import SparseDcmMpc
    SparseDcmMpc.TIME_LIMIT = args.mpc_time_limit
    from .plot_log import METADATA_CHANNEL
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
        from .results import save_log
        L = {k: lg.FindLog(proc.root) for k, lg in proc.parts["loggers"].items()}
        save_log(args.log, {f"{k}_{n}": v for k, lg in L.items()
                            for n, v in (("t", lg.sample_times()), ("data", lg.data().T))})
    return 0 if done else 130


# ---------------------------------------------------------------------------------
# the robot-sim process
# ---------------------------------------------------------------------------------
class RobotSimProcess:
    """The simulated robot behind LCM (build_robot_sim + hold-until-first-command,
    fall monitor, counters). ``log`` False (``robot-sim`` without ``--log``): no probe
    and no plant-side loggers, so no :meth:`log`."""

    def __init__(self, scenario, lcm, faults=None, command_timeout=COMMAND_TIMEOUT,
                 realtime_rate=None, options=None, log_period=None, bridge=None,
                 sync=False, max_lag=MAX_LAG, log=True):
        from pydrake.systems.analysis import Simulator
        from pydrake.systems.framework import EventStatus
        from .diagrams.hardware import build_robot_sim, set_standing_start
        from .diagrams.humanoid_sim import _fallen
        from . import robot
        self.lcm, self.bridge = lcm, bridge
        self.diagram, self.parts = build_robot_sim(scenario, lcm, options=options,
                                                   command_timeout=command_timeout,
                                                   faults=faults, log_period=log_period,
                                                   log=log)
        self.sim = Simulator(self.diagram)
        self.root = self.sim.get_mutable_context()
        self.pctx = set_standing_start(self.parts, self.root)
        plant = self.parts["plant"]
        pelvis = plant.GetBodyByName(robot.PELVIS_BODY)
        torso = plant.GetBodyByName(robot.TORSO_BODY)
        self.fell_at = None
        check = dict(next=0.0)

        def monitor(root):
            # every FALL_CHECK_PERIOD, not every plant step: at 1 kHz the pose queries
            # cost about 0.1 s of CPU per simulated second
            t = root.get_time()
            if t < check["next"]:
                return EventStatus.Succeeded()
            check["next"] = t + FALL_CHECK_PERIOD - 1e-9
            if self.fell_at is None and _fallen(plant, self.pctx, pelvis, torso):
                self.fell_at = t
                return EventStatus.ReachedTermination(self.diagram, "fell")
            return EventStatus.Succeeded()

        self.sim.set_monitor(monitor)
        if realtime_rate:
            self.sim.set_target_realtime_rate(realtime_rate)
        self.commands_seen = 0
        self._first_command = False
        self.sync = sync
        self.max_lag = float(max_lag)
        self.realtime_rate = realtime_rate or 0.0
        self.command_timeout = command_timeout
        self.answered_time = 0.0     # newest state time a command answered [s]
        self.answered_wall = None
        self.synced_wall = 0.0
        self.latency_wall = []
        self.lcm.Subscribe(COMMAND_CHANNEL, self._on_command)
        self.publisher = self.parts["state_publisher"]

    def _on_command(self, data):
        self.commands_seen += 1
        try:
            (utime, _, state_utime), *_ = COMMAND.parse(data)
        except WireError:       # counted by the decoder
            return
        self._first_command = True
        su = utime * 1e-6      # the controller's clock
        if su > self.answered_time:
            self.answered_time = su
            self.answered_wall = time.monotonic()
        t_tx = self.publisher.send_wall.get(state_utime)
        if t_tx is not None:
            self.latency_wall.append(time.monotonic() - t_tx)

    def hold_step(self, wait_s: float = HOLD_RESEND_PERIOD) -> bool:
        """One step of the hold: send the initial state (t = 0, next seq), handle the
        bus for up to ``wait_s``; True once a command was received."""
        from .systems.lcm_robot_interface import JointMap, state_bytes
        if not hasattr(self, "_jm"):
            self._jm = JointMap(self.parts["plant"])
            self._x0 = self.parts["plant"].GetPositionsAndVelocities(self.pctx)
            self.hold_sent = 0
        if not self._first_command:
            self.hold_sent += 1
            self.lcm.Publish(STATE_CHANNEL, state_bytes(self._jm, self._x0, 0, self.hold_sent))
            pump(self.lcm, self.bridge, int(round(1e3 * wait_s)))
        return self._first_command

    def hold_until_command(self, timeout=None, interrupt=None):
        """Re-send the initial state every 5 ms (wall) until the first command."""
        t0 = time.monotonic()
        while not self.hold_step():
            if interrupt is not None and interrupt.hit:
                return False
            if timeout is not None and time.monotonic() - t0 > timeout:
                return False
        return True

    def start(self):
        """Start the clock (after the hold): the state stream continues the hold's seq."""
        from .systems.lcm_robot_interface import RawLcmMessage, state_bytes
        if getattr(self, "hold_sent", 0):
            enc = self.parts["driver"]["systems"]["state_encoder"]
            ectx = enc.GetMyMutableContextFromRoot(self.root)
            seq = self.hold_sent + 1
            ectx.get_mutable_abstract_state(0).set_value(
                RawLcmMessage(seq, state_bytes(self._jm, self._x0, 0, seq)))
        self.sim.Initialize()
        self.wall_start = time.monotonic()
        self.cpu_start = time.process_time()
        self.answered_wall = self.wall_start     # --sync waits from the start on

    def advance_to(self, t, interrupt=None):
        while self.root.get_time() < t - 1e-9 and self.fell_at is None:
            if interrupt is not None and interrupt.hit:
                return False
            pump(self.lcm, self.bridge)
            if self.sync:
                self._sync()
            self.sim.AdvanceTo(min(t, self.root.get_time() + PACE_STEP))
        return True

    def _sync(self):
        """``--sync``: do not run more than ``max_lag`` ahead of the controller's clock
        (the newest command's utime), while it advances (wait at most
        :data:`SYNC_TIMEOUT` s wall after its last advance: a dead controller does not
        stop the robot, the driver's timeout then damps it)."""
        limit = SYNC_TIMEOUT
        t0 = time.monotonic()
        while self.root.get_time() - self.answered_time > self.max_lag:
            if self.answered_wall is None or time.monotonic() - self.answered_wall > limit:
                break
            pump(self.lcm, self.bridge, 1)
        self.synced_wall += time.monotonic() - t0

    def log(self) -> dict:
        from .diagrams.hardware import robot_sim_log
        return robot_sim_log(self.parts, self.root, self.fell_at)

    def counters(self) -> dict:
        cdec = self.parts["command_decoder"]
        mem = cdec._mem(cdec.GetMyContextFromRoot(self.root))
        lg = self.parts["loggers"]
        to = lg["command_timed_out"].FindLog(self.root)
        lat = lg["command_latency"].FindLog(self.root).data()[0]
        dt = np.diff(to.sample_times()).mean() if to.num_samples() > 1 else 0.0
        wall = time.monotonic() - getattr(self, "wall_start", time.monotonic())
        return dict(t=self.root.get_time(), published=self.publisher.counters(),
                    commands_seen=self.commands_seen, commands_accepted=int(mem.accepted),
                    rejected=cdec.rejection_counts(self.root),
                    command_timeout_s=float(to.data()[0].sum() * dt),
                    fell_at=self.fell_at, latency_wall=np.asarray(self.latency_wall),
                    latency_sim=lat[lat > 0],
                    realtime_factor=self.root.get_time() / max(wall, 1e-9),
                    cpu_per_sim_s=_cpu_per_sim_s(self),
                    synced_wall_s=self.synced_wall)

    def print_counters(self, file=sys.stdout):
        c = self.counters()
        rej = {k: v for k, v in c["rejected"].items() if v}
        p = c["published"]
        print(f"robot-sim: t = {c['t']:.3f} s (real-time factor {c['realtime_factor']:.2f}, "
              f"CPU {c['cpu_per_sim_s']:.2f} s per s); "
              f"states sent {p['sent']}, dropped {p['dropped']}, cut {p['cut']}, delayed "
              f"{p['delayed']}; commands received {c['commands_seen']}, accepted "
              f"{c['commands_accepted']}, rejected {sum(rej.values())} {rej}; in damping "
              f"fallback (no fresh command) {c['command_timeout_s']:.3f} s; fell: "
              f"{'no' if c['fell_at'] is None else 'at %.3f s' % c['fell_at']}", file=file)
        print(f"robot-sim: state sent -> command received (wall): {_ms(c['latency_wall'])}; "
              f"sim time: {_ms(c['latency_sim'])}"
              + (f"; waited {c['synced_wall_s']:.2f} s (wall) for the controller"
                 if self.sync else ""), file=file)
        file.flush()


def cmd_robot_sim(args) -> int:
    from .systems.lcm_faults import StreamFaults
    s = _scenario(args)
    if not 0.0 <= args.drop < 1.0:
        raise _user_error(f"--drop: expected a fraction in [0, 1), got {args.drop}")
    if args.latency < 0 or args.cut_duration < 0:
        raise _user_error("--latency and --cut-duration must be >= 0")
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
        from .results import save_log
        save_log(args.log, proc.log())
    if not done:
        return 130
    return 1 if proc.fell_at is not None else 0


# ---------------------------------------------------------------------------------
# both in one process, in lock-step (tests)
# ---------------------------------------------------------------------------------
def run_lockstep(scenario, t_end: float, faults=None, watchdog_timeout=WATCHDOG_TIMEOUT,
                 options=None, step: float = 0.001, on_step=None, lcm=None):
    """robot-sim and controller on one ``memq://`` DrakeLcm, two Simulators stepped
    alternately by ``step`` (robot first), not in real time. The same start-up as
    the two processes: the robot holds, the controller starts on the first state,
    the robot starts on the first command. ``on_step(t, rob, ctl)`` is called after
    each step. Returns (rob, ctl): :class:`RobotSimProcess`, :class:`ControllerProcess`."""
    from pydrake.lcm import DrakeLcm
    lcm = lcm or DrakeLcm("memq://")
    rob = RobotSimProcess(scenario, lcm, faults=faults, options=options)
    ctl = ControllerProcess(scenario, lcm, watchdog_timeout=watchdog_timeout,
                            options=options)
    rob.hold_step(0.0)
    ctl.wait_first_state(timeout=1.0)
    ctl.advance_to(ctl.parts["encoder"].offset)    # the first command goes out at its phase
    for _ in range(100):
        if rob.hold_step(0.0):
            break
    else:
        raise RuntimeError("lock-step: the controller sent no command")
    rob.start()
    n = int(round(t_end / step))
    for k in range(1, n + 1):
        t = k * step
        rob.advance_to(t)
        if rob.fell_at is not None:
            break
        ctl.advance_to(t)
        if on_step is not None:
            on_step(t, rob, ctl)
    return rob, ctl


# ---------------------------------------------------------------------------------
# CLI
# ---------------------------------------------------------------------------------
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

    from . import plot_log
    plot_log.add_parser(sub)
    return c, r


__all__ = ["add_lcm_parsers", "cmd_controller", "cmd_robot_sim", "ControllerProcess",
           "RobotSimProcess", "open_lcm", "STATUS_CHANNEL"]
