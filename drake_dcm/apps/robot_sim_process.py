"""RobotSimProcess: the simulated humanoid behind the LCM robot driver, and its loop."""
from __future__ import annotations

import sys
import time

import numpy as np

from drake_dcm.apps.process_common import (FALL_CHECK_PERIOD, HOLD_RESEND_PERIOD, MAX_LAG, PACE_STEP,
                                           SYNC_TIMEOUT, _cpu_per_sim_s, _ms)
from drake_dcm.lcm_io.bridge import pump
from drake_dcm.lcm_io.wire import COMMAND, WireError
from drake_dcm.stations.hardware_station import (COMMAND_CHANNEL, COMMAND_TIMEOUT, STATE_CHANNEL)


class RobotSimProcess:
    """The simulated robot behind LCM (build_robot_sim + hold-until-first-command,
    fall monitor, counters). ``log`` False (``robot-sim`` without ``--log``): no probe
    and no plant-side loggers, so no :meth:`log`."""

    def __init__(self, scenario, lcm, faults=None, command_timeout=COMMAND_TIMEOUT,
                 realtime_rate=None, log_period=None, bridge=None,
                 sync=False, max_lag=MAX_LAG, log=True):
        from pydrake.systems.analysis import Simulator
        from pydrake.systems.framework import EventStatus
        from drake_dcm.stations.hardware_station import build_robot_sim, set_standing_start
        from drake_dcm.simulation.humanoid import _fallen
        from drake_dcm import robot
        self.lcm, self.bridge = lcm, bridge
        self.diagram, self.parts = build_robot_sim(scenario, lcm,
                                                   command_timeout=command_timeout,
                                                   faults=faults, log_period=log_period,
                                                   log=log)
        self.sim = Simulator(self.diagram)
        self.root = self.sim.get_mutable_context()
        self.pctx = set_standing_start(self.parts, self.root)
        plant = self.parts["plant"]
        pelvis = plant.GetBodyByName(robot.PELVIS_BODY)
        torso = plant.GetBodyByName(robot.TORSO_BODY)
        verdict = self.parts["scenario"].humanoid.verdict
        self.fell_at = None
        check = dict(next=0.0)

        def monitor(root):
            # every FALL_CHECK_PERIOD, not every plant step: at 1 kHz the pose queries
            # cost about 0.1 s of CPU per simulated second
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
        from drake_dcm.lcm_io.joint_map import JointMap, state_bytes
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
        from drake_dcm.lcm_io.raw import RawLcmMessage
        from drake_dcm.lcm_io.joint_map import state_bytes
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
        from drake_dcm.stations.hardware_station import robot_sim_log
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

