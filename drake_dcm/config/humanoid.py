"""The multibody humanoid's configuration: its walking controller and its verdict.

``humanoid:`` in a scenario. The defaults are the shipped humanoid's
(``drake_dcm/models/humanoid.sdf``) and what docs/RESULTS.md reports; a scenario on another
robot (``humanoid.robot``) takes the robot-specific ones from its description
(:func:`drake_dcm.config.robot_description.scenario_defaults`).
"""

import copy
import dataclasses as dc

from drake_dcm.config.fields import param
from drake_dcm.config.servo import JointServoGains
from drake_dcm.config.wbc import WbcParams, walking_wbc_params


@dc.dataclass
class Swing:
    """The swing-foot trajectory (:class:`~drake_dcm.systems.swing_foot_trajectory.SwingFootTrajectory`)."""
    apex: float = param(0.06, "apex of the swing above the line lift-off -> touchdown", unit="m",
                        ge=0.0, le=1.0)
    touchdown_depth: float = param(0.005, "the target ends this far below the footstep (firm "
                                   "contact)", unit="m", ge=0.0, le=0.1)
    # 1: the swing follows the MPC's footstep to the touchdown, within the foot's reach
    # (mpc.step_limits.swing_max_*, the swing-reach rule the MPC bounds the footstep by)
    retarget_until: float = param(1.0, "swing phase after which the end point is frozen",
                                  ge=0.0, le=1.0)
    edge_clearance: float = param(0.03, "uneven terrain: how far the sole stays from the edge "
                                  "between two surfaces of different height it passes over, "
                                  "above it and ahead of it", unit="m", ge=0.0, le=0.5)


@dc.dataclass
class Sensing:
    """What counts as a foot in contact, for the controller and for the log."""
    contact_height: float = param(0.005, "the estimator's kinematic contact: a foot whose "
                                  "lowest sole corner is below this height above the ground",
                                  unit="m", gt=0.0, le=0.1)
    log_contact_force: float = param(5.0, "the log's measured contact: a foot carrying more "
                                     "normal force than this", unit="N", ge=0.0)
    log_cop_force: float = param(1.0, "the log's measured CoP and CMP need this much total "
                                 "normal force (else they are the CoM's ground point)",
                                 unit="N", gt=0.0)


@dc.dataclass
class HumanoidVerdict:
    """When a humanoid run counts as fallen, and as recovered."""
    fall_pelvis_height: float = param(0.45, "a fall: the pelvis below this height", unit="m",
                                      gt=0.0)
    fall_tilt_deg: float = param(45.0, "a fall: the torso or pelvis tilted more than this from "
                                 "vertical", unit="deg", gt=0.0, le=180.0)
    capture_tolerance: float = param(0.03, "recovered: final DCM within this of the feet's "
                                     "support polygon", unit="m", ge=0.0)
    capture_speed: float = param(0.10, "recovered: final CoM speed below this", unit="m/s",
                                 ge=0.0)
    # the multibody touchdown transient (impact, weight transfer) outlasts the reduced
    # model's; the humanoid sweep's early stop was validated with 0.3 s
    capture_delay: float = param(0.3, "the sweep's early-stop check starts this long after the "
                                 "last touchdown", unit="s", ge=0.0)


@dc.dataclass
class Humanoid:
    """The multibody humanoid: plant contact, walking controller and verdict."""
    robot: str = param("humanoid", "the robot: a shipped description's name (drake-dcm robots) "
                       "or a description YAML path; its description gives the defaults of "
                       "wbc, max_com_height, swing.apex and touchdown_depth, servo, verdict's "
                       "fall thresholds and lcm's damping")
    max_com_height: float = param(0.80, "a scenario asking for a higher CoM runs at this height "
                                  "(bent knees)", unit="m", gt=0.1)
    ground_friction: float = param(0.8, "Coulomb friction of the ground", gt=0.0)
    wbc_friction: float = param(0.7, "friction coefficient of the WBC's friction pyramids (a "
                                "margin below the ground's)", gt=0.0)
    dcm_gain: float = param(3.0, "k of the DCM tracking law, cmp = cmp_des + k (xi - xi_des)",
                            ge=0.0)
    wbc_period: float = param(0.008, "whole-body QP period (the plant steps at sim.plant_period; "
                              "the robot's joint servo, servo, runs in between)",
                              unit="s", gt=0.0, le=0.1)
    use_hdot: bool = param(True, "feed the MPC's Hdot to the WBC (else 0)")
    use_desired_h: bool = param(True, "the WBC tracks the MPC's planned H (else damps H to 0)")
    pin_landed_feet: bool = param(True, "the MPC's landed footholds are the measured landings")
    respect_contact_size: bool = param(True, "the WBC's contact points at the corners of "
                                       "gait.contact_size")
    log_period: float = param(0.008, "period of the plant-side loggers", unit="s", gt=0.0, le=1.0)
    swing: Swing = param(doc="", factory=Swing)
    servo: JointServoGains = param(doc="", factory=JointServoGains)
    sensing: Sensing = param(doc="", factory=Sensing)
    wbc: WbcParams = param(doc="the whole-body QP (defaults: the tuned walking set)",
                           factory=walking_wbc_params)
    verdict: HumanoidVerdict = param(doc="", factory=HumanoidVerdict)


# the WBC period torque control (no servo gain) was tuned and measured at [s]
TORQUE_CONTROL_PERIOD = 0.002


def humanoid_scenario(s):
    """A copy of the scenario ``s`` the humanoid can run, and notes on what was changed:
    the CoM height capped at ``humanoid.max_com_height``; the MPC's sole (``robot.foot_*``)
    and upper-body budget (``robot.hdot_max``, ``robot.h_max``) capped at the robot's
    (its description's ``sole`` and ``upper_body``); a note when ``robot.mass`` is more
    than 5 % off the model's, and one for torque control at a WBC period longer than
    :data:`TORQUE_CONTROL_PERIOD`."""
    from drake_dcm.robots import load_robot
    s = copy.deepcopy(s)
    notes = []
    robot = load_robot(s.humanoid.robot)
    top = s.humanoid.max_com_height
    if s.height.com_height > top + 1e-9:
        notes.append(f"height.com_height {s.height.com_height} m is not reachable with bent "
                     f"knees by the {robot.name} model; run at {top} m")
        s.height.com_height = top
    sole = robot.description.sole
    hdot_max, h_max = robot.upper_body_budget()
    for field, cap, what in (("foot_length", sole.length, "its sole is"),
                             ("foot_width", sole.width, "its sole is"),
                             ("hdot_max", hdot_max, "its upper body's budget is"),
                             ("h_max", h_max, "its upper body's budget is")):
        value = getattr(s.robot, field)
        if value > cap + 1e-9:
            notes.append(f"robot.{field} {value:g} is more than the {robot.name} has ({what} "
                         f"{cap:g}); the MPC plans with {cap:g}")
            setattr(s.robot, field, float(cap))
    if not s.humanoid.servo.active() and s.humanoid.wbc_period > TORQUE_CONTROL_PERIOD + 1e-9:
        notes.append(f"torque control (humanoid.servo all 0) at humanoid.wbc_period "
                     f"{s.humanoid.wbc_period * 1e3:g} ms: the torques are held between the "
                     f"WBC's ticks; torque control was measured at "
                     f"{TORQUE_CONTROL_PERIOD * 1e3:g} ms (docs/RESULTS.md, section 11)")
    m = robot.mass()
    if abs(s.robot.mass - m) > 0.05 * m:
        notes.append(f"robot.mass {s.robot.mass:g} kg: the {robot.name} model weighs "
                     f"{m:.1f} kg (the MPC's eq. 7 CMP offset scales with 1 / mass)")
    return s, notes
