"""ControllerProcess: the walking controller behind LCM and its loop (start-up, pacing, re-arm,
real-time accounting, counters). Its timeouts, leads and channels are the scenario's
``lcm`` section."""
from __future__ import annotations

import math
import sys
import time

import numpy as np

from drake_dcm.apps.process_common import CHUNK, UPDATE_LEAD, _cpu_per_sim_s, _ms
from drake_dcm.errors import UserError
from drake_dcm.lcm_io.bus import pump
from drake_dcm.lcm_io.validation import MODE_NORMAL, Rejected, parse
from drake_dcm.lcm_io.wire import COMMAND, STATE, WireError
from drake_dcm.systems.dcm_mpc_controller import STATUS_INDEX

MPC_OVERRUNS = STATUS_INDEX["overruns"]


def next_stop(now: float, period: float, offset: float, lead: float = UPDATE_LEAD) -> float:
    """The next stop after ``now`` of a controller loop paced to the robot: ``lead``
    before a state update (k ``period``), or a command's publication (k ``period`` +
    ``offset``). A Simulator step reads the bus when it starts, and a periodic update
    reads what the steps before it read; the loop paces to the robot's clock before each
    stop. The events in between (the MPC's ticks, the status) need no stop of their own:
    they read only what earlier updates decoded."""
    k = math.floor(now / period + 1e-9)
    return min(c for c in (k * period + offset, (k + 1) * period - lead,
                           (k + 1) * period + offset) if c > now + 1e-9)


def loop_timing(parts) -> tuple[float, float]:
    """(period, offset) of :func:`next_stop` for a
    :func:`~drake_dcm.stations.hardware_station.build_hardware` diagram's ``parts``: the
    state decoding's period and the command's publication after each decoding."""
    from drake_dcm.stations.lcm_interface import command_publish_offset
    return parts["decoder"].period, command_publish_offset(parts["encoder"].period)


class ControllerProcess:
    """The controller side: build_hardware + its loop (first-state wait, re-arm,
    counters). Usable in-process (``memq://``) by tests: ``wait_first_state``,
    ``advance_to``, ``rearm``, ``counters``. ``scenario.lcm`` gives the channels, the
    watchdog timeout, ``first_state_timeout``, ``max_lead``, ``start_grace``,
    ``loop_lag_limit`` and the scenario-name period. ``lcm``: the process's DrakeLcm
    (:func:`~drake_dcm.lcm_io.bus.open_lcm`); the diagram's ``LcmInterfaceSystem`` pumps it
    at every step. ``log`` False (``controller`` without ``--log``): only the logger the
    counters need. Bus taps (states seen, commands sent, wall-clock latencies) and the
    real-time accounting are process bookkeeping, not state of the diagram.

    Real time. With a ``realtime_rate``, the loop compares its clock with the wall clock
    after every step: the lag is how far the controller's time is behind the real-time
    schedule, not counting the wall time it spent waiting for the robot's clock (a
    robot slower than real time is not the controller's overrun). A step that ends more
    than ``lcm.loop_lag_limit`` behind is a loop overrun. The count and the lag go out
    on the status channel (the status encoder's ``loop_status`` input, set by the loop
    at every poll), with the MPC's and the WBC's own overrun counts."""

    def __init__(self, scenario, lcm, auto_rearm=False, realtime_rate=None, scenario_ref=None,
                 pace_to_robot=None, log=True):
        from pydrake.systems.analysis import Simulator
        from drake_dcm.stations.hardware_station import build_hardware
        self.lcm = lcm
        self.scenario_ref = scenario_ref or scenario.name
        self.diagram, self.parts = build_hardware(scenario, lcm, log=log)
        self.config = c = self.parts["scenario"].lcm
        self.decoder = self.parts["decoder"]
        self.auto_rearm = auto_rearm
        self.sim = Simulator(self.diagram)
        self.realtime_rate = realtime_rate or 0.0
        self.pace_to_robot = bool(realtime_rate) if pace_to_robot is None else pace_to_robot
        if realtime_rate and not self.pace_to_robot:
            # (paced to the robot, the loop keeps the real-time schedule itself, handling
            # the bus while it waits: see _wait_wall)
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
        self.lcm.Subscribe(c.state_channel, self._on_state)
        self.lcm.Subscribe(c.rearm_channel, self._on_rearm)
        self.lcm.Subscribe(c.command_channel, self._on_command)
        self.command_latency_wall = []  # publish (wall) - receipt of the state answered
        self._utime0 = None
        self.robot_time = 0.0          # newest robot utime seen, from the first one [s]
        self.last_state_wall = None
        self.paced_wall = 0.0          # wall time spent waiting for the robot's clock
        self._meta_t = None            # controller time of the last scenario-name message
        self.wall_start = self.cpu_start = None
        self.loop_overruns = 0         # loop steps that ended > loop_lag_limit behind
        self.loop_lag = 0.0            # s, the last step's lag behind real time
        self.loop_lag_max = 0.0
        st = self.parts["io"]["systems"].get("status_encoder")
        self._status = (st, st.GetMyMutableContextFromRoot(self.root)) if st else None

    # -- bus taps ---------------------------------------------------------------
    def _on_state(self, data):
        # the header only: the decoder validates and decodes the newest state
        try:
            utime, seq = STATE.header(data)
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
    def wait_first_state(self, timeout=None, interrupt=None):
        """Block until a valid robot state arrived (UserError on a joint-name mismatch
        or after ``timeout`` s wall, default ``lcm.first_state_timeout``), load it into
        the decoder and start the clock."""
        jm = self.decoder.jmap
        timeout = self.config.first_state_timeout if timeout is None else timeout
        t0 = time.monotonic()
        while True:
            while self._first is None:
                if time.monotonic() - t0 > timeout:
                    raise UserError(f"no robot state on {self.config.state_channel} within "
                                    f"{timeout:g} s (is robot-sim running on the same LCM URL?)")
                if interrupt is not None and interrupt.hit:
                    raise KeyboardInterrupt
                pump(self.lcm, 10)
            data, self._first = self._first, None
            try:
                (utime, _), n, block, _, _ = parse(STATE, data)
                jm.wire_order(n, block)
            except Rejected as rej:
                if rej.kind in ("joint_count", "unknown_joint"):
                    raise UserError(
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
        self._t_start = self.root.get_time()

    # -- running ----------------------------------------------------------------
    def first_command_time(self) -> float:
        """Controller time at which the first command has been published."""
        return loop_timing(self.parts)[1]

    def tripped(self) -> bool:
        return self.decoder.is_tripped(self.root)

    def rearm(self):
        self.decoder.rearm(self.root)
        self.rearms += 1

    def _publish_scenario_name(self):
        self.lcm.Publish(self.config.scenario_channel, str(self.scenario_ref).encode())
        self._meta_t = self.root.get_time()

    def _poll_trips(self, mem):
        while mem.trips > len(self.trips):
            self.trips.append(mem.last_trip_time)

    def _poll(self):
        if self._status is not None:
            st, ctx = self._status
            st.GetInputPort("loop_status").FixValue(
                ctx, [float(self.loop_overruns), self.loop_lag])
        if self._meta_t is None or \
                self.root.get_time() - self._meta_t >= self.config.scenario_period:
            self._publish_scenario_name()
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
        hold re-sends t = 0) the wait is up to ``lcm.start_grace``: the robot's
        start-up does not trip the watchdog."""
        limit = 0.5 * self.decoder.timeout / max(self.realtime_rate, 1e-3)
        if self.robot_time <= 0.0:      # the robot's clock has not started yet (hold)
            limit = self.config.start_grace
        t0 = time.monotonic()
        while self.root.get_time() - self.robot_time > self.config.max_lead:
            last = self.last_state_wall if self.last_state_wall is not None else t0
            if time.monotonic() - last > limit:
                break
            pump(self.lcm, 1)
        self.paced_wall += time.monotonic() - t0

    def _wait_wall(self):
        """Wait until the wall clock reaches the context's time on the real-time schedule
        (from the start, at ``realtime_rate``), handling the bus as each message arrives: a
        DrakeLcm subscription holds the first message since it was last handled and drops
        the later ones, so a state read after a longer wait would be the oldest of them."""
        if not self.realtime_rate or self.wall_start is None:
            return
        target = self.wall_start + (self.root.get_time() - self._t_start) / self.realtime_rate
        while True:
            rest = target - time.monotonic()
            if rest <= 0.0:
                return
            if rest >= 1e-3:
                pump(self.lcm, int(rest * 1e3))     # returns at the first message
            else:
                time.sleep(rest)
                pump(self.lcm, 0)

    def _account(self):
        """The lag behind real time after a step, and the loop-overrun count."""
        if not self.realtime_rate or self.wall_start is None:
            return
        wall = time.monotonic() - self.wall_start - self.paced_wall
        lag = wall * self.realtime_rate - (self.root.get_time() - self._t_start)
        self.loop_lag = max(lag, 0.0)
        if lag > self.config.loop_lag_limit:
            self.loop_overruns += 1
            self.loop_lag_max = max(self.loop_lag_max, lag)

    def advance_to(self, t, interrupt=None):
        """Run the controller's clock to ``t`` (the diagram's LcmInterfaceSystem handles
        the bus at every step). Paced to the robot, the loop stops only where the bus must
        be read or the robot waited for (:func:`next_stop`), pacing before each stop;
        otherwise in CHUNK steps."""
        period, offset = loop_timing(self.parts)
        next_poll = self.root.get_time()
        while self.root.get_time() < t - 1e-9:
            if interrupt is not None and interrupt.hit:
                return False
            now = self.root.get_time()
            if self.pace_to_robot:
                self._wait_wall()
                self._pace()
                stop = next_stop(now, period, offset)
            else:
                stop = now + CHUNK
            self.sim.AdvanceTo(min(t, stop))
            self._account()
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
        # The controller time at which a state was used minus its robot time; both clocks
        # count from the first state (the one the controller started from, _utime0). A
        # logger's sample at t precedes the updates at t (a publish event ends the step that
        # reaches t), so it holds what the decoder took at its last update before t, the
        # state the WBC used at that update.
        ok = su > 0
        period = d.period
        t_use = period * (np.ceil(t[ok] / period - 1e-9) - 1.0)
        age = (t_use - (su[ok] - self._utime0) * 1e-6 if np.any(ok) and self._utime0 is not None
               else np.zeros(0))
        wall = time.monotonic() - self.wall_start if self.wall_start is not None else 0.0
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
                    paced_wall_s=self.paced_wall, loop_overruns=self.loop_overruns,
                    loop_lag_max_s=self.loop_lag_max, **self.overruns())

    def overruns(self) -> dict:
        """The MPC's and the WBC's overrun counts (their status, in the Context)."""
        ctl = self.parts["controller_diagram"]
        cctx = ctl.GetMyContextFromRoot(self.root)
        mpc = ctl.GetOutputPort("mpc_status").Eval(cctx)
        enc = self.parts["encoder"]
        return dict(mpc_overruns=int(mpc[MPC_OVERRUNS]),
                    wbc_overruns=int(enc._mem(enc.GetMyContextFromRoot(self.root)).late_count))

    def print_counters(self, file=sys.stdout):
        c = self.counters()
        rej = {k: v for k, v in c["rejected"].items() if v}
        print(f"controller: t = {c['t']:.3f} s (real-time factor {c['realtime_factor']:.2f}, "
              f"CPU {c['cpu_per_sim_s']:.2f} s per s); "
              f"states seen {c['states_seen']}, accepted {c['states_accepted']} (the rest "
              f"superseded by a newer one before use), dropped {c['dropped']} (never seen: "
              f"lost, or dropped by the subscription while the loop was busy), rejected "
              f"{sum(rej.values())} {rej}; watchdog trips "
              f"{c['watchdog_trips']} at {c['trip_times']} s, re-arms {c['rearms']}, "
              f"tripped now {int(c['tripped_now'])}; commands sent {c['commands_sent']} "
              f"(damping {c['commands_damping']}, non-finite {c['nan_commands']}, clipped "
              f"{c['clipped_commands']}); overruns: MPC {c['mpc_overruns']}, WBC "
              f"{c['wbc_overruns']}, loop {c['loop_overruns']} (largest lag "
              f"{1e3 * c['loop_lag_max_s']:.1f} ms)", file=file)
        print(f"controller: state receipt -> command sent (wall): {_ms(c['latency_wall'])}; "
              f"age of the state used (controller time): {_ms(c['state_age'])}; waited "
              f"{c['paced_wall_s']:.2f} s (wall) for the robot's clock", file=file)
        file.flush()

