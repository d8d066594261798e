"""The robot's joint servo gains (``humanoid.servo``, and a robot description's ``servo``)."""

import dataclasses as dc

from drake_dcm.config.fields import param


@dc.dataclass
class JointServoGains:
    """The robot's joint servo between whole-body commands: the PD its driver runs at every
    plant step, ``tau = tau_wbc + kp (q_des - q) + kd (v_des - v)``, around the joints'
    motion the WBC solved for (its ``desired_joint_state``). Sent in every
    ``robot_command_t`` (stiffness, damping); in process a JointServo applies it. All zero:
    torque control, the WBC's torques held between its ticks (then run the WBC at 500 Hz,
    ``wbc_period: 0.002``). The defaults go with the 125 Hz WBC (docs/RESULTS.md, sections
    11 and 12: the same robustness score as 500 Hz torque control, and an in-process
    simulation 1.5 to 2 times faster)."""
    kp_leg: float = param(200.0, "stiffness on the leg joints", unit="N.m/rad", ge=0.0)
    kd_leg: float = param(20.0, "damping on the leg joints", unit="N.m.s/rad", ge=0.0)
    kp_upper: float = param(50.0, "stiffness on the torso and arm joints", unit="N.m/rad",
                            ge=0.0)
    kd_upper: float = param(5.0, "damping on the torso and arm joints", unit="N.m.s/rad",
                            ge=0.0)

    def active(self) -> bool:
        return any(g > 0.0 for g in (self.kp_leg, self.kd_leg, self.kp_upper, self.kd_upper))
