"""RobotStateEncoder: plant state -> robot_state_t (LCM), the robot driver's side."""
from __future__ import annotations


from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from drake_dcm.lcm_io.joint_map import JointMap, state_bytes
from drake_dcm.lcm_io.raw import RawLcmMessage, to_utime
from drake_dcm.lcm_io.validation import ValidatingMixin
from drake_dcm.lcmtypes import robot_state_t


class RobotStateEncoder(ValidatingMixin, LeafSystem):
    """Plant state (+ measured torques, foot wrenches) -> robot_state_t (LCM).

    .. pydrake_system::

        name: RobotStateEncoder
        input_ports: [plant_state, measured_joint_torques, left_foot_wrench,
                      right_foot_wrench]
        output_ports: [lcm_message, raw_message]

    Input ports
      ``plant_state``             (nq + nv) plant order.
      ``measured_joint_torques``  (nu, optional, default 0) actuator order.
      ``left_foot_wrench``, ``right_foot_wrench`` (6 each, optional, default 0).
    Output ports
      ``raw_message``  abstract :class:`RawLcmMessage` (count = seq), the encoded
                       robot_state_t, rebuilt every ``period`` (default 0.001 s = 1 kHz;
                       seq increments, utime = context time), for
                       ``LcmPublisherSystem(channel, RawLcmSerializer(), lcm, period)``.
      ``lcm_message``  the same as a robot_state_t object (decoded when evaluated,
                       for ``LcmPublisherSystem.Make(..., lcm_type=robot_state_t)``).
    State: the RawLcmMessage itself (abstract; set it in a Context to continue another
    stream's seq).
    """

    def __init__(self, plant, period: float = 0.001, model_instance=None, joint_names=None):
        super().__init__()
        self.set_name("robot_state_encoder")
        self.jmap = jm = JointMap(plant, model_instance, joint_names)
        self.period = float(period)
        self._x = self.DeclareVectorInputPort("plant_state", jm.nx)
        self._tau = self.DeclareVectorInputPort("measured_joint_torques", jm.nu)
        self._lw = self.DeclareVectorInputPort("left_foot_wrench", 6)
        self._rw = self.DeclareVectorInputPort("right_foot_wrench", 6)
        self.DeclareAbstractState(AbstractValue.Make(
            RawLcmMessage(0, state_bytes(jm, jm.default_x, 0, 0))))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self.period, 0.0, self._on_tick)
        st = {self.all_state_ticket()}
        self.DeclareAbstractOutputPort(
            "lcm_message", lambda: AbstractValue.Make(robot_state_t()),
            lambda c, o: o.set_value(robot_state_t.decode(self._mem(c).data)), st)
        self.DeclareAbstractOutputPort(
            "raw_message", lambda: AbstractValue.Make(RawLcmMessage()),
            lambda c, o: o.set_value(self._mem(c)), st)

    def _on_tick(self, context, state):
        seq = self._mem(context).count + 1
        data = state_bytes(self.jmap, self._x.Eval(context), to_utime(context.get_time()),
                           seq, self._optional(self._tau, context, None),
                           self._optional(self._lw, context, None),
                           self._optional(self._rw, context, None))
        state.get_mutable_abstract_state(0).set_value(RawLcmMessage(seq, data))

