"""The whole-body controller's weights, gains and solver settings.

:class:`WbcParams`' defaults are the controller's own, neutral ones; a walking robot
uses the tuned set of its configuration (``humanoid.wbc``, :func:`walking_wbc_params`).
"""

import dataclasses as dc

from drake_dcm.config.fields import param


@dc.dataclass
class WbcParams:
    """Weights and gains of the whole-body QP (SI units)."""
    period: float = param(1e-3, "discrete update period of the QP", unit="s", gt=0.0, le=0.1)
    # centroidal tasks
    w_com: float = param(100.0, "weight of the CoM acceleration residual", unit="(m/s^2)^-2", ge=0.0)
    kp_com: float = param(60.0, "CoM position feedback", unit="1/s^2", ge=0.0)
    kd_com: float = param(15.0, "CoM velocity feedback", unit="1/s", ge=0.0)
    w_hdot: float = param(1e-3, "weight of the angular-momentum-rate residual", unit="(N.m)^-2",
                          ge=0.0)
    k_ang_momentum: float = param(2.0, "angular-momentum feedback: Hdot_cmd = Hdot_des + k (H_des - L)",
                                  unit="1/s", ge=0.0)
    # swing foot
    w_swing_pos: float = param(100.0, "weight of the swing-foot position task", ge=0.0)
    w_swing_rot: float = param(20.0, "weight of the swing-foot orientation task", ge=0.0)
    kp_swing: float = param(400.0, "swing-foot position stiffness", unit="1/s^2", ge=0.0)
    kd_swing: float = param(40.0, "swing-foot position damping", unit="1/s", ge=0.0)
    kp_swing_rot: float = param(300.0, "swing-foot orientation stiffness", unit="1/s^2", ge=0.0)
    kd_swing_rot: float = param(35.0, "swing-foot orientation damping", unit="1/s", ge=0.0)
    # upright pelvis and torso
    w_pelvis: float = param(20.0, "weight of the upright-pelvis task", ge=0.0)
    kp_pelvis: float = param(200.0, "pelvis orientation stiffness", unit="1/s^2", ge=0.0)
    kd_pelvis: float = param(28.0, "pelvis orientation damping", unit="1/s", ge=0.0)
    w_torso: float = param(10.0, "weight of the upright-torso task", ge=0.0)
    kp_torso: float = param(200.0, "torso orientation stiffness", unit="1/s^2", ge=0.0)
    kd_torso: float = param(28.0, "torso orientation damping", unit="1/s", ge=0.0)
    heading: float = param(0.0, "yaw of the desired pelvis, torso and swing-foot frames", unit="rad")
    # posture
    w_posture: float = param(1.0, "weight of the joint posture task", ge=0.0)
    kp_posture: float = param(40.0, "posture stiffness", unit="1/s^2", ge=0.0)
    kd_posture: float = param(12.0, "posture damping", unit="1/s", ge=0.0)
    nominal_com_height: float = param(0.80, "CoM height of the nominal standing posture", unit="m",
                                      gt=0.1)
    posture_follows_height: bool = param(True, "posture reference at the desired CoM height "
                                         "(a table of standing postures), else at the nominal one")
    posture_min_height: float = param(0.50, "lowest CoM height of the posture table", unit="m",
                                      gt=0.1)
    posture_max_height: float = param(0.84, "highest CoM height of the posture table (the "
                                      "table ends lower where the knees would straighten)",
                                      unit="m", gt=0.1)
    posture_height_step: float = param(0.01, "CoM height step of the posture table", unit="m",
                                       gt=1e-4, le=0.2)
    # contact
    contact_half_size: list[float] = param(doc="half size [x, y] of the usable contact patch "
                                           "under each sole; empty: the whole sole", unit="m",
                                           gt=0.0, max_length=2, factory=list)
    min_normal_force: float = param(1.0, "least normal force per stance contact point", unit="N",
                                    ge=0.0)
    max_normal_force: float = param(3000.0, "largest normal force per contact point", unit="N",
                                    gt=0.0)
    stance_damping: float = param(0.0, "foot-velocity damping in the stance constraint",
                                  unit="1/s", ge=0.0)
    joint_limit_horizon: float = param(0.05, "swing-leg joint limits as acceleration bounds that "
                                       "stop each joint within this time (0: off)", unit="s",
                                       ge=0.0)
    swing_knee_min: float = param(0.0, "least swing-knee bend while its foot target rises "
                                  "(0: off; needs joint_limit_horizon > 0)", unit="rad", ge=0.0)
    swing_knee_horizon: float = param(0.1, "time the swing-knee bound gives the knee to bend",
                                      unit="s", gt=0.0)
    all_joint_limits: bool = param(False, "every joint's position limits (as the swing leg's, "
                                   "joint_limit_horizon) at all times and every actuator's "
                                   "torque limit in the QP; false: the swing leg's positions and "
                                   "the legs' and torso's torques only (arms clipped)")
    # regularisation and fallback
    w_vdot: float = param(1e-4, "regularisation of the accelerations", ge=0.0)
    w_force: float = param(1e-6, "regularisation of the contact forces", ge=0.0)
    w_tau: float = param(1e-6, "regularisation of the joint torques", ge=0.0)
    fallback_damping: float = param(5.0, "joint damping of the fallback torques", unit="N.m.s/rad",
                                    ge=0.0)
    # solver (DAQP; OSQP's settings apply where it is used)
    eps: float = param(1e-5, "OSQP eps_abs = eps_rel", gt=0.0, le=1.0)
    max_iter: int = param(4000, "QP iteration cap per solve (DAQP's and OSQP's)", ge=1,
                          le=100000)
    polish: bool = param(True, "OSQP solution polishing")
    rho: float = param(0.1, "OSQP initial ADMM step", gt=0.0)
    adaptive_rho: bool = param(True, "OSQP rho adaptation")
    # a fixed interval: OSQP's default derives it from the measured setup time, which made
    # the humanoid's results depend on the machine's load
    adaptive_rho_interval: int = param(25, "OSQP iterations between rho adaptations", ge=1,
                                       le=100000)
    check_termination: int = param(0, "OSQP termination check every n iterations (0: OSQP's "
                                   "default)", ge=0, le=100000)
    scaling: int = param(10, "OSQP Ruiz scaling iterations", ge=0, le=100)
    backend: str = param("daqp", "daqp: each tick's QP solved exactly by DAQP (a dual "
                         "active-set method for dense QPs), OSQP where it fails; osqp: "
                         "persistent OSQP problems updated in place, warm-started; drake: "
                         "Drake's OsqpSolver on a MathematicalProgram (tests)",
                         choices=("daqp", "osqp", "drake"))


def walking_wbc_params() -> WbcParams:
    """The weights and gains the shipped humanoid walks with (``humanoid.wbc``'s default);
    docs/RESULTS.md has the measurements behind them."""
    return WbcParams(stance_damping=20.0, kp_swing=1600.0, kd_swing=80.0, polish=False,
                     w_com=1e4, w_torso=5.0, w_hdot=1.0, swing_knee_min=0.2,
                     eps=1e-4, check_termination=10, scaling=0)
