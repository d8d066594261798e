"""JointServo: the joint-level PD a robot's driver runs between whole-body commands."""
from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_dcm.lcm_io.joint_map import JointMap


def servo_torque(ff, q_des, v_des, kp, kd, q, v, limit) -> np.ndarray:
    """``tau = ff + kp (q_des - q) + kd (v_des - v)``, clipped to ``+-limit``: the law of
    ``robot_command_t``'s MODE_NORMAL (all vectors in one joint order). A joint whose
    torque is not finite (its measured q or v is not) gets 0: no NaN leaves."""
    tau = ff + kp * (q_des - q) + kd * (v_des - v)
    if not np.isfinite(tau).all():
        tau = np.where(np.isfinite(tau), tau, 0.0)
    return np.clip(tau, -limit, limit, out=tau)


class JointServo(LeafSystem):
    """The robot driver's joint PD around the whole-body controller's command, evaluated at
    every plant step while the command is held between controller ticks (what
    ``robot-sim``'s :class:`~drake_dcm.systems.lcm.robot_command_decoder.RobotCommandDecoder`
    does with a ``robot_command_t``, here without LCM).

    .. pydrake_system::

        name: JointServo
        input_ports: [joint_torques, desired_joint_state, plant_state]
        output_ports: [actuation]

    ``actuation = servo_torque(joint_torques, q_des, v_des, kp, kd, q, v, effort_limit)``
    (:func:`servo_torque`), actuator order; ``desired_joint_state`` = [q_des, v_des] (the
    WholeBodyController's output of that name), ``plant_state`` the measured q, v. No
    state: the output is a function of the inputs (direct feedthrough from the plant's
    state, which does not depend on its actuation within a step).

    Args:
      plant: the finalized MultibodyPlant (index maps and effort limits).
      kp, kd: (nu) stiffness [N.m/rad] and damping [N.m.s/rad], actuator order.
    """

    def __init__(self, plant, kp, kd):
        super().__init__()
        nu = plant.num_actuators()
        self._kp = np.broadcast_to(np.asarray(kp, float), (nu,)).copy()
        self._kd = np.broadcast_to(np.asarray(kd, float), (nu,)).copy()
        if (self._kp < 0).any() or (self._kd < 0).any() or not (
                np.isfinite(self._kp).all() and np.isfinite(self._kd).all()):
            raise ValueError("JointServo: gains must be finite and >= 0")
        # the decoder's index maps and effort limits (its MODE_NORMAL is this law)
        self._jmap = jm = JointMap(plant)
        self._nu = nu
        self._ff = self.DeclareVectorInputPort("joint_torques", nu)
        self._des = self.DeclareVectorInputPort("desired_joint_state", 2 * nu)
        self._x = self.DeclareVectorInputPort("plant_state", jm.nx)
        self.DeclareVectorOutputPort("actuation", nu, self._calc)

    def _calc(self, context, out):
        x = self._x.Eval(context)
        des = self._des.Eval(context)
        nu = self._nu
        jm = self._jmap
        out.SetFromVector(servo_torque(self._ff.Eval(context), des[:nu], des[nu:], self._kp,
                                       self._kd, x[jm.q_of_u], x[jm.v_of_u], jm.limits))
