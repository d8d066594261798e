"""RobotCommandDecoder: robot_command_t (LCM) -> actuation, the joint PD a driver runs."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from drake_dcm.lcm_io.joint_map import JointMap, default_damping_gains
from drake_dcm.lcm_io.raw import RawLcmMessage, evolve, shared_deepcopy
from drake_dcm.lcm_io.validation import (MODE_DAMPING, MODE_HOLD, MODES, N_KINDS, DecoderMixin, Rejected,
    check_finite, check_seq, parse)
from drake_dcm.lcm_io.wire import COMMAND
from drake_dcm.systems.joint_servo import servo_torque


@dataclass(frozen=True)
class _CommandMemory:
    ff: np.ndarray
    qd: np.ndarray
    vd: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    mode: int = MODE_DAMPING
    seq: int | None = None
    key: object = None
    has_command: bool = False
    last_valid_time: float = 0.0
    state_utime: int = 0
    accepted: int = 0
    counts: tuple = (0,) * N_KINDS
    __deepcopy__ = shared_deepcopy


class RobotCommandDecoder(DecoderMixin, LeafSystem):
    """robot_command_t (LCM) -> actuation: the joint-level PD a real driver runs.

    .. pydrake_system::

        name: RobotCommandDecoder
        input_ports: [lcm_message, plant_state]
        output_ports: [actuation, command_timed_out, command_mode, rejection_counts,
                       command_latency]

    ``tau = ff + kp (q_des - q) + kd (qd_des - qd)``, clipped to the effort limits,
    from the last valid command (held between messages) and the current measured
    joint state. MODE_DAMPING: ``tau = -kd qd`` with the message's damping gains;
    MODE_HOLD: the PD without feed-forward and with ``qd_des = 0``. Before the first
    valid command, or when none was accepted for longer than ``timeout``: damping
    ``tau = -damping_gains * qd`` (not latched: a new valid command resumes).
    Commands are validated like states (malformed / wrong type, joint count, unknown
    names, NaN/inf, out-of-order / duplicate seq; a mode outside {0, 1, 2} or a
    negative gain counts as malformed).

    Input ports
      ``lcm_message``  abstract, as for :class:`RobotStateDecoder`.
      ``plant_state``  (nq + nv) measured state of the robot, plant order.
    Output ports
      ``actuation``          (nu) actuator order (to the plant's actuation input).
      ``command_timed_out``  (1) 1 while the damping fallback is active.
      ``command_mode``       (1) mode being applied (MODE_DAMPING when timed out).
      ``rejection_counts``   (6) :data:`REJECT_KINDS` order.
      ``command_latency``    (1) s, round trip: time the last valid command was
                             accepted minus its ``state_utime`` (0 before the first).

    Parameters: ``plant`` (finalized MultibodyPlant, for the index maps and effort
    limits), ``timeout`` (s), ``period`` (s, polling period), ``damping_gains``
    (N.m.s/rad, one per joint of ``joint_names`` or a scalar; default
    :func:`~drake_dcm.lcm_io.joint_map.default_damping_gains`). State: the last valid
    command, its time and the rejection counts (one abstract value).
    """

    _what = "robot_command_t"

    def __init__(self, plant, timeout: float = 0.05, period: float = 0.001,
                 damping_gains=None, model_instance=None, joint_names=None):
        super().__init__()
        self.set_name("robot_command_decoder")
        self.jmap = jm = JointMap(plant, model_instance, joint_names)
        self.timeout, self.period = float(timeout), float(period)
        kd = default_damping_gains(joint_names=jm.names) if damping_gains is None else \
            np.broadcast_to(np.asarray(damping_gains, float), (jm.n,))
        self.damping_gains = jm.to_actuator_order(kd, np.arange(jm.n))
        self._lo = -jm.limits
        self._msg_port = self.DeclareAbstractInputPort("lcm_message",
                                                       AbstractValue.Make(RawLcmMessage()))
        self._x = self.DeclareVectorInputPort("plant_state", jm.nx)
        z = np.zeros(jm.nu)
        self.DeclareAbstractState(AbstractValue.Make(_CommandMemory(z, z, z, z, z)))
        self.DeclareInitializationUnrestrictedUpdateEvent(self._on_init)
        self.DeclarePeriodicUnrestrictedUpdateEvent(self.period, 0.0, self._on_tick)
        stt = {self.all_state_ticket(), self.time_ticket()}
        self.DeclareVectorOutputPort("actuation", jm.nu, self._calc_actuation,
                                     stt | {self._x.ticket()})
        self.DeclareVectorOutputPort("command_timed_out", 1, lambda c, o: o.SetFromVector(
            [float(self._timed_out(c))]), stt)
        self.DeclareVectorOutputPort("command_mode", 1, lambda c, o: o.SetFromVector(
            [MODE_DAMPING if self._timed_out(c) else self._mem(c).mode]), stt)
        self.DeclareVectorOutputPort(
            "rejection_counts", N_KINDS,
            lambda c, o: o.SetFromVector(np.array(self._mem(c).counts, float)),
            {self.all_state_ticket()})
        self.DeclareVectorOutputPort("command_latency", 1, self._calc_latency,
                                     stt)

    def _on_tick(self, context, state):
        mem = self._mem(context)
        new = self._receive(context, mem, context.get_time())
        if new is not mem:
            state.get_mutable_abstract_state(0).set_value(new)

    def _accept(self, mem, payload, t):
        jm = self.jmap
        (utime, seq, state_utime), n, block, val, mode = parse(COMMAND, payload)
        _, _, ui = jm.wire_order(n, block)
        check_finite(COMMAND, val, n)
        if mode not in MODES:
            raise Rejected("malformed", f"unknown mode {mode}")
        if n and val[3 * n:].min() < 0:
            raise Rejected("malformed", "negative gain")
        check_seq(seq, mem.seq)
        a = np.zeros((5, jm.nu))
        a[:, ui] = val.reshape(5, n)
        return evolve(
            mem, ff=a[0], qd=a[1], vd=a[2], kp=a[3], kd=a[4], mode=mode, seq=seq,
            has_command=True, last_valid_time=t, state_utime=state_utime,
            accepted=mem.accepted + 1)

    def _timed_out(self, context):
        mem = self._mem(context)
        return (not mem.has_command) or \
            context.get_time() - mem.last_valid_time > self.timeout + 1e-9

    def _calc_actuation(self, context, out):
        mem = self._mem(context)
        x = self._x.Eval(context)
        q, qd = x[self.jmap.q_of_u], x[self.jmap.v_of_u]
        timed_out = self._timed_out(context)
        lim = self.jmap.limits
        if timed_out or mem.mode == MODE_DAMPING:
            # (q unused: a non-finite joint position still leaves its damping)
            kd = self.damping_gains if timed_out else mem.kd
            tau = np.clip(-kd * np.where(np.isfinite(qd), qd, 0.0), self._lo, lim)
        elif mem.mode == MODE_HOLD:
            tau = servo_torque(0.0, mem.qd, 0.0, mem.kp, mem.kd, q, qd, lim)
        else:
            tau = servo_torque(mem.ff, mem.qd, mem.vd, mem.kp, mem.kd, q, qd, lim)
        out.SetFromVector(tau)

    def _calc_latency(self, context, out):
        mem = self._mem(context)
        lat = mem.last_valid_time - mem.state_utime * 1e-6 if mem.has_command else 0.0
        out.SetFromVector([max(0.0, lat)])


