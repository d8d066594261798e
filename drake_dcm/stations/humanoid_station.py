"""The closed loop on the full humanoid: MPC -> swing feet + whole-body QP -> MultibodyPlant.

::

  plant_state ─▶ CentroidalStateEstimator ─com_state─▶ DcmMpcController
                        │ sole_positions               │ desired_dcm, desired_cmp, desired_hdot,
                        ▼                              │ desired_h, footsteps
                 SwingFootTrajectory ◀─footsteps───────┤
                        │ swing_foot_target,           ▼
                        │ contact_schedule       DcmTrackingLaw (Englsberger 2015)
                        ▼                              │ desired_com(_vel,_acc)
                 WholeBodyController ◀─────────────────┘ (+ desired_hdot, desired_h:
                        │ joint_torques                    Hdot_cmd = Hdot_des + k (H_des - H))
                        ▼
  PushDisturbance ─▶ PushToSpatialForce ─▶ MultibodyPlant (1 ms, SAP) ◀── ground

This module only builds the diagram: ``build_humanoid(scenario, meshcat=None)``
returns (diagram, parts); :mod:`drake_dcm.simulation.humanoid` runs it (fall
monitor, early capture) and :mod:`drake_dcm.evaluation.humanoid_log` /
:mod:`drake_dcm.evaluation.humanoid_metrics` make its log and verdict.

Rates: plant ``sim.plant_period`` (1 kHz), whole-body QP and swing-foot latch
``humanoid.wbc_period`` (125 Hz; the joint servo of ``humanoid.servo`` at every plant step
in between), MPC ``mpc.period``. A limited contact surface
(``gait.contact_size``) is respected by the WBC: its contact forces act at the
corners of the patch centred under each sole, so the measured CoP stays in the
patch (reported as ``measured_cop_outside_patch_m``) and the CMP offset the
MPC plans beyond it must come from the upper body (centroidal Hdot, eq. 7). The
posture reference follows the CoM height plan (deep knee bend in paper_fig2).

The robot is ``humanoid.robot``'s description (:func:`drake_dcm.robots.load_robot`);
the humanoid's settings are ``scenario.humanoid`` (:mod:`drake_dcm.config.humanoid`):
ground friction, the highest CoM height the model stands at with bent knees (the
shipped humanoid's legs are 0.88 m from hip to sole; a scenario asking for more is run
at ``humanoid.max_com_height``, and the summary says so), the controller, the log's
contact thresholds and the verdict. Only the 8 sole-corner spheres of the model
have collision geometry, so no other body can touch the ground: a fall is detected
from the base body's height and tilt (``humanoid.verdict``).
"""
from __future__ import annotations

from pydrake.multibody.plant import (AddMultibodyPlantSceneGraph, ContactModel,
                                     DiscreteContactApproximation)
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from drake_dcm.config.scenario import Scenario
from drake_dcm.model.gait import FootstepPlan
from drake_dcm.model.height import HeightPlan
from drake_dcm.lcm_io.joint_map import leg_upper_gains
from drake_dcm.model.terrain import Terrain
from drake_dcm.robots import add_ground, add_terrain, load_robot
from drake_dcm.systems.humanoid_probe import HumanoidProbe
from drake_dcm.systems.joint_servo import JointServo
from drake_dcm.systems.push_disturbance import PushDisturbance
from drake_dcm.systems.push_to_spatial_force import PushToSpatialForce
from drake_dcm.config.humanoid import humanoid_scenario
from drake_dcm.stations.walking_controller import add_walking_controller

# the viewer's frame period [s]: smooth playback at a small recording size; it does not
# change the simulation
_MESHCAT_PERIOD = 1 / 32


def add_humanoid_plant(b, s: Scenario):
    """The simulated robot (``humanoid.robot``) on a ground, discrete (the scenario's
    plant period) with SAP point contact. Returns (plant, scene_graph), finalized.

    With terrain (``terrain.boxes``) the boxes collide and are drawn, and where a foot is
    planned partly on its surface (a stone smaller than the sole) each sole gets a grid
    of contact spheres besides its corners, so that it rests on its part over the
    stone."""
    plant, scene_graph = AddMultibodyPlantSceneGraph(b, s.sim.plant_period)
    plant.set_discrete_contact_approximation(DiscreteContactApproximation.kSap)
    plant.set_contact_model(ContactModel.kPoint)
    robot = load_robot(s.humanoid.robot)
    robot.add_to(plant)
    add_ground(plant, mu=s.humanoid.ground_friction, scene_graph=scene_graph)
    if s.terrain.boxes:
        add_terrain(plant, Terrain.from_scenario(s), mu=s.humanoid.ground_friction)
        if FootstepPlan.from_scenario(s).partial:
            robot.add_sole_points(plant, spacing=s.terrain.support_margin)
    plant.Finalize()
    plant.set_name("plant")
    return plant, scene_graph


def add_push(b, s: Scenario, plant, robot):
    """The scenario's push on the robot's torso body (``push.point``: at the torso's CoM,
    or through the whole-body CoM), wired to the plant's applied spatial force; returns
    the PushDisturbance (its output is the force)."""
    push = b.AddNamedSystem("push", PushDisturbance(s.push.force, s.push.start, s.push.duration))
    at_com = s.push.point == "com"
    p2f = b.AddNamedSystem("push_wrench", PushToSpatialForce(plant, robot.torso_body(plant),
                                                             at_com=at_com))
    b.Connect(push.get_output_port(), p2f.GetInputPort("force"))
    if at_com:
        b.Connect(plant.get_state_output_port(), p2f.GetInputPort("plant_state"))
    b.Connect(p2f.get_output_port(), plant.get_applied_spatial_force_input_port())
    return push


def servo_gains(servo, robot):
    """(kp, kd), actuator order (``robot.joint_names``), of the scenario's
    ``humanoid.servo``: its leg gains on ``robot``'s leg joints, its upper-body gains on
    the others."""
    names = robot.joint_names
    return (leg_upper_gains(robot, names, servo.kp_leg, servo.kp_upper),
            leg_upper_gains(robot, names, servo.kd_leg, servo.kd_upper))


def add_actuation(b, servo, plant, robot, ctl, state):
    """The controller's torques into the plant: directly (torque control), or through the
    robot's joint servo at every plant step when ``humanoid.servo`` has a gain."""
    if not servo.active():
        b.Connect(ctl.GetOutputPort("joint_torques"), plant.get_actuation_input_port())
        return None
    js = b.AddNamedSystem("joint_servo", JointServo(plant, *servo_gains(servo, robot)))
    b.Connect(ctl.GetOutputPort("joint_torques"), js.GetInputPort("joint_torques"))
    b.Connect(ctl.GetOutputPort("desired_joint_state"), js.GetInputPort("desired_joint_state"))
    b.Connect(state, js.GetInputPort("plant_state"))
    b.Connect(js.get_output_port(), plant.get_actuation_input_port())
    return js


def build_humanoid(s: Scenario, meshcat=None, mpc_factory=None, lean: bool = False):
    """Wire the humanoid closed loop. Returns (diagram, parts). ``lean``: no probe and no
    loggers (verdict-only runs)."""
    s, notes = humanoid_scenario(s)
    opt = s.humanoid
    plan = FootstepPlan.from_scenario(s)
    height = HeightPlan.from_scenario(s, plan)
    robot = load_robot(s.humanoid.robot)
    b = DiagramBuilder()
    plant, scene_graph = add_humanoid_plant(b, s)

    # The controller subdiagram: the same one build_hardware puts behind LCM.
    ctl, cparts = add_walking_controller(b, s, plant, plan, height, mpc_factory)
    wbc = cparts["wbc"]
    push = add_push(b, s, plant, robot)
    sensing = opt.sensing
    probe = None if lean else b.AddNamedSystem(
        "probe", HumanoidProbe(plant, wbc.contact_points(), contact_force=sensing.log_contact_force,
                               cop_force=sensing.log_cop_force, robot=robot))

    state = plant.get_state_output_port()
    b.Connect(state, ctl.GetInputPort("plant_state"))
    add_actuation(b, opt.servo, plant, robot, ctl, state)
    if probe is not None:
        b.Connect(state, probe.GetInputPort("plant_state"))
        b.Connect(plant.get_contact_results_output_port(), probe.GetInputPort("contact_results"))
        b.Connect(push.get_output_port(), probe.GetInputPort("push_force"))
        b.Connect(ctl.GetOutputPort("contact_forces"), probe.GetInputPort("qp_contact_forces"))

    visualizer = None
    if meshcat is not None:
        from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams
        visualizer = MeshcatVisualizer.AddToBuilder(
            b, scene_graph, meshcat, MeshcatVisualizerParams(publish_period=_MESHCAT_PERIOD))

    loggers = {} if lean else _add_loggers(b, opt, s, state, probe, ctl, push)
    diagram = b.Build()
    return diagram, dict(scenario=s, notes=notes, plan=plan, height=height, robot=robot,
                         plant=plant,
                         scene_graph=scene_graph, estimator=cparts["estimator"],
                         controller=cparts["controller"], tick=cparts["tick"],
                         swing=cparts["swing"], law=cparts["law"], wbc=wbc,
                         controller_diagram=ctl, push=push, probe=probe,
                         loggers=loggers, visualizer=visualizer)


def _add_loggers(b, opt, s, state, probe, ctl, push) -> dict:
    """Loggers on the plant side and on the controller subdiagram's exported ports."""
    lp, period = opt.log_period, s.mpc.period
    loggers = {
        "probe": LogVectorOutput(probe.get_output_port(), b, lp),
        "state": LogVectorOutput(state, b, lp),
        "tau": LogVectorOutput(ctl.GetOutputPort("joint_torques"), b, lp),
        "wbc_status": LogVectorOutput(ctl.GetOutputPort("wbc_status"), b, opt.wbc_period),
        "force": LogVectorOutput(push.get_output_port(), b, lp),
        "cmp_command": LogVectorOutput(ctl.GetOutputPort("cmp_command"), b, lp),
        "schedule": LogVectorOutput(ctl.GetOutputPort("contact_schedule"), b, lp),
        "swing_target": LogVectorOutput(ctl.GetOutputPort("swing_foot_target"), b, lp),
        "qp_forces": LogVectorOutput(ctl.GetOutputPort("contact_forces"), b, lp),
    }
    for name in ("desired_dcm", "desired_cop", "desired_cmp", "desired_hdot", "desired_h",
                 "footsteps"):
        loggers["mpc_" + name] = LogVectorOutput(ctl.GetOutputPort(name), b, period)
    for name in ("mpc_status", "mpc_timing"):
        loggers[name] = LogVectorOutput(ctl.GetOutputPort(name), b, period)
    return loggers
