"""The hardware row of the data flow: the controller behind LCM, and a simulated robot
behind LCM.

::

  build_hardware (controller process)
    ROBOT_STATE ─▶ add_robot_lcm_interface ─plant_state─▶ add_walking_controller
                                  ▲                              │ joint_torques
    ROBOT_COMMAND ◀───────────────┴──────────────────────────────┘
    CONTROLLER_STATUS ◀── ControllerStatusEncoder (MPC / WBC status, watchdog, rejections)

  build_robot_sim (robot process)
    ROBOT_COMMAND ─▶ add_robot_lcm_driver (joint PD, damping on timeout) ─▶ MultibodyPlant
    MultibodyPlant (SAP, ground, push) ─▶ RobotStateEncoder ─▶ ROBOT_STATE (optional
                                                                StreamFaults)

The controller subdiagram is the one :func:`drake_dcm.stations.humanoid_station.build_humanoid`
runs against the MultibodyPlant directly; the LCM interface exports the same port names
(``plant_state`` out, ``joint_torques`` in). Both builders read the scenario's ``lcm``
section and take the LCM as a URL or a ``pydrake.lcm.DrakeLcm`` (default: ``lcm.url``):
pass one ``memq://`` DrakeLcm to both to run the two diagrams in one process.
"""
from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, Demultiplexer, LogVectorOutput

from drake_dcm.config.humanoid import humanoid_scenario
from drake_dcm.lcm_io.raw import as_drake_lcm
from drake_dcm.model.gait import FootstepPlan
from drake_dcm.model.height import HeightPlan
from drake_dcm.robots import load_robot
from drake_dcm.stations.humanoid_station import add_humanoid_plant, add_push, servo_gains
from drake_dcm.stations.lcm_interface import add_robot_lcm_driver, add_robot_lcm_interface
from drake_dcm.stations.walking_controller import add_walking_controller
from drake_dcm.systems.humanoid_probe import HumanoidProbe


def controller_plant(s) -> MultibodyPlant:
    """The model of the robot (``humanoid.robot``) the controller computes with (not part
    of any diagram)."""
    plant = MultibodyPlant(s.sim.plant_period)
    load_robot(s.humanoid.robot).add_to(plant)
    plant.Finalize()
    return plant


def build_hardware(scenario, lcm=None, mpc_factory=None, add_interface_system: bool = True,
                   log_period: float | None = None, log: bool = True):
    """The controller subdiagram with the LCM interface in place of the plant. States are
    decoded and commands sent at the WBC's rate (``humanoid.wbc_period``): its torques
    change no faster. Returns (diagram, parts); ``parts["decoder"].rearm(root_context)``
    re-arms the watchdog. ``log_period`` None: ``humanoid.log_period``. ``log`` False:
    only the ``state_utime`` logger (the counters' state age)."""
    s, notes = humanoid_scenario(scenario)
    opt = s.humanoid
    plan = FootstepPlan.from_scenario(s)
    height = HeightPlan.from_scenario(s, plan)
    lcm = as_drake_lcm(s.lcm.url if lcm is None else lcm)
    plant = controller_plant(s)
    robot = load_robot(opt.robot)
    b = DiagramBuilder()
    io = add_robot_lcm_interface(b, plant, lcm, s.lcm, period=opt.wbc_period,
                                 n_footsteps=plan.n_steps,
                                 add_interface_system=add_interface_system, robot=robot)
    ctl, cparts = add_walking_controller(b, s, plant, plan, height, mpc_factory)
    b.Connect(io["plant_state"], ctl.GetInputPort("plant_state"))
    b.Connect(ctl.GetOutputPort("joint_torques"), io["joint_torques"])
    b.Connect(ctl.GetOutputPort("wbc_status"), io["command_wbc_status"])
    if opt.servo.active():      # the robot's driver servos around the WBC's joint motion
        nu = plant.num_actuators()
        des = b.AddSystem(Demultiplexer([nu, nu]))
        b.Connect(ctl.GetOutputPort("desired_joint_state"), des.get_input_port())
        b.Connect(des.get_output_port(0), io["desired_positions"])
        b.Connect(des.get_output_port(1), io["desired_velocities"])
        for name, g in zip(("stiffness", "damping"), servo_gains(opt.servo, robot)):
            b.Connect(b.AddSystem(ConstantVectorSource(g)).get_output_port(), io[name])
    if s.lcm.status_channel:
        for st, out in (("dcm", "desired_dcm"), ("cop", "desired_cop"),
                        ("cmp", "desired_cmp"), ("hdot", "desired_hdot"),
                        ("footsteps", "footsteps"), ("timing", "mpc_timing"),
                        ("mpc_status", "mpc_status"),
                        ("wbc_status", "wbc_status")):
            b.Connect(ctl.GetOutputPort(out), io[f"status_{st}"])
    systems = io["systems"]
    lp = opt.log_period if log_period is None else log_period
    loggers = {"state_utime": LogVectorOutput(io["state_utime"], b, lp)}
    if log:
        for name, port, period in (
                ("watchdog", io["watchdog_tripped"], lp),
                ("command_mode", io["command_mode"], lp),
                ("com_state", ctl.GetOutputPort("com_state"), lp),
                ("tau", ctl.GetOutputPort("joint_torques"), lp),
                ("wbc_status", ctl.GetOutputPort("wbc_status"), opt.wbc_period),
                ("mpc_status", ctl.GetOutputPort("mpc_status"), s.mpc.period),
                ("mpc_timing", ctl.GetOutputPort("mpc_timing"), s.mpc.period),
                *((f"mpc_{n}", ctl.GetOutputPort(n), s.mpc.period) for n in (
                    "desired_dcm", "desired_cop", "desired_cmp", "desired_hdot",
                    "footsteps"))):
            loggers[name] = LogVectorOutput(port, b, period)
    diagram = b.Build()
    diagram.set_name("hardware_controller")
    parts = dict(scenario=s, notes=notes, plan=plan, height=height, plant=plant, lcm=lcm,
                 robot=robot,
                 controller_diagram=ctl, io=io, decoder=systems["decoder"],
                 encoder=systems["command_encoder"], subscriber=systems["subscriber"],
                 loggers=loggers)
    parts.update(cparts)
    return diagram, parts


def build_robot_sim(scenario, lcm=None, faults=None, on_send=None,
                    add_interface_system: bool = True, log_period: float | None = None,
                    log: bool = True):
    """The simulated robot (as in build_humanoid: SAP at ``sim.plant_period``, ground,
    the scenario's push) behind the LCM robot driver. ``faults``:
    :class:`drake_dcm.lcm_io.faults.StreamFaults` on the ROBOT_STATE stream; ``on_send``:
    called with the utime of every state sent. ``log`` False: no probe and no
    plant-side loggers (:func:`drake_dcm.evaluation.robot_sim_log.robot_sim_log` needs
    them), only the driver's (command timeout, mode, latency), which the counters use.
    Returns (diagram, parts)."""
    s, notes = humanoid_scenario(scenario)
    opt = s.humanoid
    plan = FootstepPlan.from_scenario(s)
    height = HeightPlan.from_scenario(s, plan)
    lcm = as_drake_lcm(s.lcm.url if lcm is None else lcm)
    robot = load_robot(opt.robot)
    b = DiagramBuilder()
    plant, scene_graph = add_humanoid_plant(b, s)
    drv = add_robot_lcm_driver(b, plant, lcm, s.lcm, add_interface_system=add_interface_system,
                               state_faults=faults, on_send=on_send, robot=robot)
    state = plant.get_state_output_port()
    b.Connect(state, drv["plant_state"])
    b.Connect(drv["actuation"], plant.get_actuation_input_port())
    push = add_push(b, s, plant, robot)
    lp = opt.log_period if log_period is None else log_period
    cdec = drv["systems"]["command_decoder"]
    loggers = {name: LogVectorOutput(drv[name], b, lp)
               for name in ("command_timed_out", "command_mode", "command_latency")}
    probe = None
    if log:
        probe = b.AddNamedSystem("probe", HumanoidProbe(plant, robot=robot))
        b.Connect(state, probe.GetInputPort("plant_state"))
        b.Connect(plant.get_contact_results_output_port(),
                  probe.GetInputPort("contact_results"))
        b.Connect(push.get_output_port(), probe.GetInputPort("push_force"))
        zeros = b.AddSystem(ConstantVectorSource(np.zeros(24)))
        b.Connect(zeros.get_output_port(), probe.GetInputPort("qp_contact_forces"))
        loggers.update(probe=LogVectorOutput(probe.get_output_port(), b, lp),
                       state=LogVectorOutput(state, b, lp),
                       tau=LogVectorOutput(drv["actuation"], b, lp),
                       force=LogVectorOutput(push.get_output_port(), b, lp))
    diagram = b.Build()
    diagram.set_name("robot_sim")
    parts = dict(scenario=s, notes=notes, plan=plan, height=height, robot=robot, plant=plant,
                 scene_graph=scene_graph, lcm=lcm, driver=drv, command_decoder=cdec,
                 state_encoder=drv["systems"]["state_encoder"],
                 state_publisher=drv["systems"]["state_publisher"], push=push, probe=probe,
                 loggers=loggers)
    return diagram, parts
