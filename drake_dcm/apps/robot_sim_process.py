"""RobotSimProcess: the simulated humanoid behind the LCM robot driver, and its loop
(hold until the first command, fall monitor, ``--sync`` pacing, counters). Its
timeouts, periods and channels are the scenario's ``lcm`` section."""
from __future__ import annotations

import collections
import sys
import time

import numpy as np

from drake_dcm.apps.process_common import FALL_CHECK_PERIOD, PACE_STEP, _cpu_per_sim_s, _ms
from drake_dcm.lcm_io.bus import pump
from drake_dcm.lcm_io.joint_map import state_bytes
from drake_dcm.lcm_io.raw import RawLcmMessage
from drake_dcm.lcm_io.wire import COMMAND, WireError

SEND_TIMES_KEPT = 20000     # states whose send time is kept for the latency measurement


def set_standing_start(parts, root_context):
    """The standing start of run_humanoid: the robot's nominal stance at the scenario's
    CoM height. Returns the plant's context."""
    plant, s = parts["plant"], parts["scenario"]
    pctx = plant.GetMyMutableContextFromRoot(root_context)
    parts["robot"].standing_posture(plant, pctx, com_height=s.height.com_height,
                                    feet_x=s.gait.left_foot[0])
    return pctx


class RobotSimProcess:
    """The simulated robot behind LCM (build_robot_sim + hold-until-first-command,
    fall monitor, counters). ``scenario.lcm`` gives the channels, the command timeout,
    ``hold_resend_period``, ``max_lag`` (plus the faults' latency) and
    ``sync_timeout``. ``log`` False (``robot-sim`` without ``--log``): no probe and
    no plant-side loggers, so no :meth:`log`. ``lcm``: the process's DrakeLcm
    (:func:`~drake_dcm.lcm_io.bus.open_lcm`), pumped by the diagram's LcmInterfaceSystem
    at every step. Bus taps and the states' wall-clock send times are process
    bookkeeping, not state of the diagram."""

    def __init__(self, scenario, lcm, faults=None, realtime_rate=None, log_period=None,
                 sync=False, log=True):
        from pydrake.systems.analysis import Simulator
        from pydrake.systems.framework import EventStatus
        from drake_dcm.stations.hardware_station import build_robot_sim
        from drake_dcm.simulation.humanoid import _fallen
        self.lcm = lcm
        self.send_wall = {}             # state utime -> wall time it was sent
        self._send_order = collections.deque()
        self.diagram, self.parts = build_robot_sim(scenario, lcm, faults=faults,
                                                   on_send=self._on_send,
                                                   log_period=log_period, log=log)
        self.config = c = self.parts["scenario"].lcm
        self.sim = Simulator(self.diagram)
        self.root = self.sim.get_mutable_context()
        self.pctx = set_standing_start(self.parts, self.root)
        plant = self.parts["plant"]
        pelvis = self.parts["robot"].base_body(plant)
        torso = self.parts["robot"].torso_body(plant)
        verdict = self.parts["scenario"].humanoid.verdict
        self.fell_at = None
        check = dict(next=0.0)

        def monitor(root):
            # every FALL_CHECK_PERIOD, not every plant step: the pose queries cost CPU
            t = root.get_time()
            if t < check["next"]:
                return EventStatus.Succeeded()
            check["next"] = t + FALL_CHECK_PERIOD - 1e-9
            if self.fell_at is None and _fallen(plant, self.pctx, pelvis, torso, verdict):
                self.fell_at = t
                return EventStatus.ReachedTermination(self.diagram, "fell")
            return EventStatus.Succeeded()

        self.sim.set_monitor(monitor)
        if realtime_rate:
            self.sim.set_target_realtime_rate(realtime_rate)
        self.commands_seen = 0
        self._first_command = False
        self.sync = sync
        # the added latency delays every answer by as much
        self.max_lag = c.max_lag + (faults.latency if faults is not None else 0.0)
        self.realtime_rate = realtime_rate or 0.0
        self.answered_time = 0.0     # newest state time a command answered [s]
        self.answered_wall = None
        self.synced_wall = 0.0
        self.latency_wall = []
        self.hold_sent = 0
        self._x0 = plant.GetPositionsAndVelocities(self.pctx)
        self.wall_start = self.cpu_start = None
        self.lcm.Subscribe(c.command_channel, self._on_command)
        self.publisher = self.parts["state_publisher"]

    def _on_send(self, utime):
        self.send_wall[utime] = time.monotonic()
        self._send_order.append(utime)
        if len(self._send_order) > SEND_TIMES_KEPT:
            self.send_wall.pop(self._send_order.popleft(), None)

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
        t_tx = self.send_wall.get(state_utime)
        if t_tx is not None:
            self.latency_wall.append(time.monotonic() - t_tx)

    def hold_step(self, wait_s: float | None = None) -> bool:
        """One step of the hold: send the initial state (t = 0, next seq), handle the
        bus for up to ``wait_s`` (default ``lcm.hold_resend_period``); True once a
        command was received."""
        wait_s = self.config.hold_resend_period if wait_s is None else wait_s
        if not self._first_command:
            self.hold_sent += 1
            self.lcm.Publish(self.config.state_channel, state_bytes(
                self._encoder().jmap, self._x0, 0, self.hold_sent))
            pump(self.lcm, int(round(1e3 * wait_s)))
        return self._first_command

    def _encoder(self):
        return self.parts["state_encoder"]

    def hold_until_command(self, timeout=None, interrupt=None):
        """Re-send the initial state every ``lcm.hold_resend_period`` (wall) until the
        first command."""
        t0 = time.monotonic()
        while not self.hold_step():
            if interrupt is not None and interrupt.hit:
                return False
            if timeout is not None and time.monotonic() - t0 > timeout:
                return False
        return True

    def start(self):
        """Start the clock (after the hold): the state stream continues the hold's seq
        (the encoder's state is the last held message, so its first update sends the
        next seq)."""
        if self.hold_sent:
            enc = self._encoder()
            ectx = enc.GetMyMutableContextFromRoot(self.root)
            ectx.get_mutable_abstract_state(0).set_value(RawLcmMessage(
                self.hold_sent, state_bytes(enc.jmap, self._x0, 0, self.hold_sent)))
        self.sim.Initialize()
        self.wall_start = time.monotonic()
        self.cpu_start = time.process_time()
        self.answered_wall = self.wall_start     # --sync waits from the start on

    def advance_to(self, t, interrupt=None):
        while self.root.get_time() < t - 1e-9 and self.fell_at is None:
            if interrupt is not None and interrupt.hit:
                return False
            if self.sync:
                self._sync()
            self.sim.AdvanceTo(min(t, self.root.get_time() + PACE_STEP))
        return True

    def _sync(self):
        """``--sync``: do not run more than ``max_lag`` ahead of the controller's clock
        (the newest command's utime), while it advances (wait at most
        ``lcm.sync_timeout`` s wall after its last advance: a dead controller does not
        stop the robot, the driver's timeout then damps it)."""
        limit = self.config.sync_timeout
        t0 = time.monotonic()
        while self.root.get_time() - self.answered_time > self.max_lag:
            if self.answered_wall is None or time.monotonic() - self.answered_wall > limit:
                break
            pump(self.lcm, 1)
        self.synced_wall += time.monotonic() - t0

    def log(self) -> dict:
        from drake_dcm.evaluation.robot_sim_log import robot_sim_log
        return robot_sim_log(self.parts, self.root, self.fell_at)

    def counters(self) -> dict:
        cdec = self.parts["command_decoder"]
        mem = cdec._mem(cdec.GetMyContextFromRoot(self.root))
        lg = self.parts["loggers"]
        to = lg["command_timed_out"].FindLog(self.root)
        lat = lg["command_latency"].FindLog(self.root).data()[0]
        dt = np.diff(to.sample_times()).mean() if to.num_samples() > 1 else 0.0
        wall = time.monotonic() - self.wall_start if self.wall_start is not None else 0.0
        return dict(t=self.root.get_time(), published=self.publisher.counters(self.root),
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

