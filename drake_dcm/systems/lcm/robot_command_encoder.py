"""RobotCommandEncoder: controller outputs -> robot_command_t (LCM), never NaN."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from drake_dcm.lcm_io.joint_map import JointMap, default_damping_gains
from drake_dcm.lcm_io.raw import RawLcmMessage, shared_deepcopy, to_utime
from drake_dcm.lcm_io.validation import MODE_DAMPING, MODE_NORMAL, ValidatingMixin, logger
from drake_dcm.lcm_io.wire import COMMAND
from drake_dcm.lcmtypes import robot_command_t
from drake_dcm.systems.whole_body_controller import STATUS_SIZE as WBC_STATUS_SIZE


@dataclass(frozen=True)
class _EncoderMemory:
    data: bytes                 # the encoded robot_command_t
    mode: int = MODE_DAMPING
    seq: int = 0
    nan_count: int = 0
    clip_count: int = 0
    late_count: int = 0
    __deepcopy__ = shared_deepcopy

    @property
    def msg(self) -> robot_command_t:
        """The message as an object (decoded on demand; not used on the wire path)."""
        return robot_command_t.decode(self.data)


class RobotCommandEncoder(ValidatingMixin, LeafSystem):
    """Controller outputs -> robot_command_t (LCM), never NaN, torques clipped.

    .. pydrake_system::

        name: RobotCommandEncoder
        input_ports: [joint_torques, desired_positions, desired_velocities, stiffness,
                      damping, watchdog_tripped, state_utime, wbc_status]
        output_ports: [lcm_message, raw_message, command_mode, nan_count, clip_count,
                       wbc_overruns]

    Input ports (vectors in actuator order, n = nu)
      ``joint_torques``       (n) feed-forward torques (the WholeBodyController output).
      ``desired_positions``   (n, optional, default 0) rad.
      ``desired_velocities``  (n, optional, default 0) rad/s.
      ``stiffness``           (n, optional, default 0: pure torque control) N.m/rad.
      ``damping``             (n, optional, default 0) N.m.s/rad.
      ``watchdog_tripped``    (1, optional, default 0) from the RobotStateDecoder.
      ``state_utime``         (1, optional, default 0) utime of the state answered.
      ``wbc_status``          (optional) the WholeBodyController's ``status`` (its
                              entry 1 is the solve's wall time, s).
    Output ports
      ``raw_message``   abstract :class:`RawLcmMessage`, the encoded robot_command_t,
                        rebuilt every ``period`` (seq increments, utime = context
                        time), for ``LcmPublisherSystem(channel, RawLcmSerializer(),
                        lcm, period)``.
      ``lcm_message``   the same as a robot_command_t object (decoded when evaluated,
                        for ``LcmPublisherSystem.Make(..., lcm_type=robot_command_t)``).
      ``command_mode``  (1) mode of the current message.
      ``nan_count``     (1) number of messages turned into DAMPING by a non-finite input.
      ``clip_count``    (1) number of messages in which a torque was clipped.
      ``wbc_overruns``  (1) number of messages whose torques took the WBC longer than
                        ``period`` to solve (they left late in a real-time loop).

    Mode NORMAL, or DAMPING (feed-forward 0, stiffness 0, desired velocity 0,
    damping = ``damping_gains``) while the watchdog is tripped or when any input is
    NaN/inf (counted in ``nan_count``; that message only). Feed-forward torques are
    clipped to the model's effort limits; negative gains are clipped to 0.

    Parameters: ``plant`` (for the index maps and effort limits), ``period`` and
    ``offset`` (s) of the periodic update, ``damping_gains`` (as for
    :class:`RobotCommandDecoder`). State: the encoded message, its mode and seq, and
    the three counters (one abstract value).
    """

    def __init__(self, plant, period: float = 0.001, damping_gains=None,
                 model_instance=None, joint_names=None, offset: float = 0.0):
        super().__init__()
        self.set_name("robot_command_encoder")
        self.jmap = jm = JointMap(plant, model_instance, joint_names)
        self.period, self.offset = float(period), float(offset)
        kd = default_damping_gains(joint_names=jm.names) if damping_gains is None else \
            np.broadcast_to(np.asarray(damping_gains, float), (jm.n,))
        self.damping_gains = jm.to_actuator_order(kd, np.arange(jm.n))  # actuator order
        n = jm.nu
        self._tau = self.DeclareVectorInputPort("joint_torques", n)
        self._qd = self.DeclareVectorInputPort("desired_positions", n)
        self._vd = self.DeclareVectorInputPort("desired_velocities", n)
        self._kp = self.DeclareVectorInputPort("stiffness", n)
        self._kd = self.DeclareVectorInputPort("damping", n)
        self._trip = self.DeclareVectorInputPort("watchdog_tripped", 1)
        self._utime = self.DeclareVectorInputPort("state_utime", 1)
        self._wbc = self.DeclareVectorInputPort("wbc_status", WBC_STATUS_SIZE)
        self._zero = np.zeros(n)
        self._nu = n
        self._gains = (self._qd, self._vd, self._kp, self._kd)
        # the stacked actuator-order arrays -> the wire's joint order, array by array
        self._wire = np.concatenate([k * n + jm.u_index for k in range(5)])
        init = self.build_bytes(*(self._zero,) * 5, MODE_DAMPING, 0, 0, 0)
        self.DeclareAbstractState(AbstractValue.Make(_EncoderMemory(init)))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self.period, self.offset, self._on_tick)
        st = {self.all_state_ticket()}
        self.DeclareAbstractOutputPort("lcm_message", lambda: AbstractValue.Make(
            robot_command_t()), lambda c, o: o.set_value(self._mem(c).msg), st)
        self.DeclareAbstractOutputPort(
            "raw_message", lambda: AbstractValue.Make(RawLcmMessage()),
            lambda c, o: o.set_value(RawLcmMessage(self._mem(c).seq, self._mem(c).data)), st)
        self.DeclareVectorOutputPort("command_mode", 1, lambda c, o: o.SetFromVector(
            [self._mem(c).mode]), st)
        self.DeclareVectorOutputPort("nan_count", 1, lambda c, o: o.SetFromVector(
            [self._mem(c).nan_count]), st)
        self.DeclareVectorOutputPort("clip_count", 1, lambda c, o: o.SetFromVector(
            [self._mem(c).clip_count]), st)
        self.DeclareVectorOutputPort("wbc_overruns", 1, lambda c, o: o.SetFromVector(
            [self._mem(c).late_count]), st)

    def build_bytes(self, tau, qd, vd, kp, kd, mode, utime, seq, state_utime) -> bytes:
        """The encoded robot_command_t of actuator-order arrays (DAMPING overrides the
        fields)."""
        if mode == MODE_DAMPING:
            tau, vd, kp, kd = self._zero, self._zero, self._zero, self.damping_gains
        return self._join(np.concatenate((tau, qd, vd, kp, kd)), mode, utime, seq,
                          state_utime)

    def _join(self, stacked, mode, utime, seq, state_utime) -> bytes:
        """The message of the five arrays stacked in actuator order (5 nu)."""
        jm = self.jmap
        return COMMAND.join((int(utime), int(seq), int(state_utime)), jm.n, jm.name_block,
                            np.asarray(stacked, float)[self._wire], int(mode))

    def build(self, *args) -> robot_command_t:
        """:meth:`build_bytes` as a robot_command_t object."""
        return robot_command_t.decode(self.build_bytes(*args))

    def _on_tick(self, context, state):
        t = context.get_time()
        mem = self._mem(context)
        zero = self._zero
        opt = [p.Eval(context) if p.HasValue(context) else zero for p in self._gains]
        tripped = float(self._trip.Eval(context)[0]) if self._trip.HasValue(context) else 0.0
        su = float(self._utime.Eval(context)[0]) if self._utime.HasValue(context) else 0.0
        state_utime = int(su) if math.isfinite(su) else 0
        stacked = np.concatenate([self._tau.Eval(context)] + opt)   # tau, qd, vd, kp, kd
        mode = MODE_NORMAL
        nan_count, clip_count = mem.nan_count, mem.clip_count
        if not (np.isfinite(stacked).all() and math.isfinite(tripped)):
            if nan_count == 0:
                logger.warning("%s: non-finite controller output at t=%.4f: command "
                               "sent in DAMPING mode (further occurrences only counted)",
                               self.get_name(), t)
            nan_count += 1
            mode = MODE_DAMPING
        elif tripped > 0.5:
            mode = MODE_DAMPING
        else:
            nu, lim = self._nu, self.jmap.limits
            tau = stacked[:nu]
            if (np.abs(tau) > lim).any():
                clip_count += 1
                np.clip(tau, -lim, lim, out=tau)
            np.maximum(stacked[3 * nu:], 0.0, out=stacked[3 * nu:])    # kp, kd >= 0
        if mode == MODE_DAMPING:
            # (the desired positions are kept for the record; a non-finite one is sent as
            # 0, so that the driver does not refuse the damping command itself)
            qd = stacked[self._nu:2 * self._nu]
            stacked = np.concatenate((zero, np.where(np.isfinite(qd), qd, 0.0), zero, zero,
                                      self.damping_gains))
        late = mem.late_count
        if self._wbc.HasValue(context) and self._wbc.Eval(context)[1] > self.period:
            late += 1           # (a NaN solve time is not counted as late)
        seq = mem.seq + 1
        data = self._join(stacked, mode, to_utime(t), seq, state_utime)
        state.get_mutable_abstract_state(0).set_value(
            _EncoderMemory(data, mode, seq, nan_count, clip_count, late))
