"""The LCM robot interface's builders: the hardware counterpart of the simulated MultibodyPlant.

:func:`add_robot_lcm_interface` adds the controller-side blocks, which export the
*same* port names the simulated plant side uses (``plant_state`` out, ``joint_torques``
in), plus ``watchdog_tripped``; :func:`add_robot_lcm_driver` adds the robot-driver side
(a simulated robot behind LCM). Both only wire systems; channels, timeouts, periods and
damping gains come from the scenario's ``lcm`` section (:class:`LcmConfig`).

Controller side
    ROBOT_STATE ─▶ LcmSubscriberSystem(RawLcmSerializer) ─▶ RobotStateDecoder ─▶ plant_state
    joint_torques ─▶ RobotCommandEncoder ─▶ LcmPublisherSystem ─▶ ROBOT_COMMAND
    ControllerStatusEncoder ─▶ LcmPublisherSystem ─▶ CONTROLLER_STATUS
        (watchdog, rejections, the MPC's, the WBC's and the loop's overruns)
Robot-driver side
    ROBOT_COMMAND ─▶ RobotCommandDecoder (joint PD) ─▶ actuation
    plant_state ─▶ RobotStateEncoder ─▶ LcmPublisherSystem or FaultyLcmPublisher ─▶ ROBOT_STATE

The subscribers use :class:`~drake_dcm.lcm_io.raw.RawLcmSerializer`: the decoders
receive the raw bytes and validate them (:mod:`drake_dcm.lcm_io.validation`). The
decoders poll their input every ``period``; Drake's LcmSubscriberSystem keeps only the
newest message. All timeouts are in context time (wall time when the loop runs in real
time). The DrakeLcm (the process's one, on the network URL: :mod:`drake_dcm.lcm_io.bus`)
must be pumped: ``LcmInterfaceSystem(lcm)`` in the diagram (added unless
``add_interface_system=False``) or ``lcm.HandleSubscriptions(0)``.

Frames. ``robot_state_t`` carries the floating base in Drake's QuaternionFloatingJoint
convention (pelvis position, quaternion [w x y z], linear velocity of the pelvis origin
and angular velocity, all in the world frame). Joint arrays are named, so any joint
order is accepted on the wire; inside the diagram ``plant_state`` = [q, v] in plant
order and torques are in actuator order (== the robot description's ``joint_names``;
a state or command naming other joints is rejected, and the controller process refuses
the robot's first state with one line).
"""
from __future__ import annotations

from pydrake.systems.lcm import LcmInterfaceSystem, LcmPublisherSystem
from pydrake.systems.primitives import PassThrough

from drake_dcm.config.lcm import LcmConfig
from drake_dcm.lcm_io.joint_map import default_damping_gains
from drake_dcm.lcm_io.raw import as_drake_lcm, make_raw_publisher, make_raw_subscriber
from drake_dcm.lcmtypes import controller_status_t
from drake_dcm.systems.lcm.controller_status_encoder import ControllerStatusEncoder
from drake_dcm.systems.lcm.faulty_lcm_publisher import FaultyLcmPublisher
from drake_dcm.systems.lcm.robot_command_decoder import RobotCommandDecoder
from drake_dcm.systems.lcm.robot_command_encoder import RobotCommandEncoder
from drake_dcm.systems.lcm.robot_state_decoder import RobotStateDecoder
from drake_dcm.systems.lcm.robot_state_encoder import RobotStateEncoder

# Phases (fractions of the period) of periodic events. The command encoder runs just
# after the controller's discrete update of the same instant (at one instant unrestricted
# updates precede discrete ones, so at phase 0 a command would carry the torques of one
# period earlier), and its publisher later (a publish event at the encoder's own instant
# runs before that update and would send the previous command, a period late): half a
# period after the update, at most 1 ms, a stop of the controller loop anyway
# (controller_process.next_stop); a longer wait would be latency. The faulty state
# publisher runs just after the state encoder's update, so a state goes out in the
# simulator step that computed it, as LcmPublisherSystem's publish event at the period's
# end does.
COMMAND_PHASE = 0.05
COMMAND_PUBLISH_PHASE = 0.5
COMMAND_PUBLISH_MAX_DELAY = 0.001       # s
STATE_PUBLISH_PHASE = 0.05


def command_publish_offset(period: float) -> float:
    """Time of a command's publication after its period's start, s."""
    return min(COMMAND_PUBLISH_PHASE * period, COMMAND_PUBLISH_MAX_DELAY)


def add_robot_lcm_interface(builder, plant, lcm, config: LcmConfig | None = None,
                            period: float | None = None, n_footsteps: int = 0,
                            model_instance=None, add_interface_system: bool = True,
                            robot=None) -> dict:
    """Add the controller-side LCM blocks to ``builder`` and return their ports under the
    names the simulated side uses.

    ``plant``: a finalized MultibodyPlant of the robot, used only for index maps and
    effort limits (it is *not* added to ``builder``); ``robot``: its
    :class:`~drake_dcm.robots.robot.Robot` (which joints are legs, for the damping
    gains; None: the shipped humanoid). ``lcm``: a DrakeLcm or its URL.
    ``config``: the scenario's ``lcm`` section (default: its defaults): channels (an
    empty ``status_channel`` adds no status blocks), ``watchdog_timeout``,
    ``quaternion_tolerance``, ``status_period``, damping gains. ``period``: the state
    polling and command period (default ``config.state_period``).

    Returns a dict of ports (of systems inside ``builder``):
      outputs ``plant_state``, ``state_utime``, ``fresh``, ``watchdog_tripped``,
              ``measured_joint_torques``, ``foot_wrenches``, ``rejection_counts``,
              ``command_mode``, ``wbc_overruns``;
      inputs  ``joint_torques``, ``desired_positions``, ``desired_velocities``,
              ``stiffness``, ``damping``, ``rearm``, ``command_wbc_status`` (the WBC's
              status, for the encoder's overrun count) and, with a status channel,
              ``status_dcm``, ``status_cop``, ``status_cmp``, ``status_hdot``,
              ``status_footsteps``, ``status_timing``, ``status_mpc_status``,
              ``status_wbc_status`` (the
              status encoder's ``loop_status`` input is left for the process to set);
    and under ``"systems"`` the added systems, under ``"lcm"`` the DrakeLcm.
    """
    c = config if config is not None else LcmConfig()
    period = c.state_period if period is None else float(period)
    lcm = as_drake_lcm(lcm)
    systems = {}
    if add_interface_system:
        systems["lcm_interface"] = builder.AddSystem(LcmInterfaceSystem(lcm))
    sub = builder.AddNamedSystem("robot_state_subscriber",
                                 make_raw_subscriber(c.state_channel, lcm))
    dec = builder.AddSystem(RobotStateDecoder(
        plant, timeout=c.watchdog_timeout, period=period,
        quaternion_tolerance=c.quaternion_tolerance, model_instance=model_instance))
    offset = COMMAND_PHASE * period
    enc = builder.AddSystem(RobotCommandEncoder(
        plant, period=period, damping_gains=default_damping_gains(c, robot=robot),
        model_instance=model_instance, offset=offset))
    pub = builder.AddNamedSystem("robot_command_publisher", make_raw_publisher(
        c.command_channel, lcm, period, command_publish_offset(period)))
    builder.Connect(sub.get_output_port(), dec.GetInputPort("lcm_message"))
    builder.Connect(dec.GetOutputPort("watchdog_tripped"), enc.GetInputPort("watchdog_tripped"))
    builder.Connect(dec.GetOutputPort("state_utime"), enc.GetInputPort("state_utime"))
    builder.Connect(enc.GetOutputPort("raw_message"), pub.get_input_port())
    systems.update(subscriber=sub, decoder=dec, command_encoder=enc, command_publisher=pub)
    ports = {name: dec.GetOutputPort(name) for name in (
        "plant_state", "state_utime", "fresh", "watchdog_tripped", "measured_joint_torques",
        "foot_wrenches", "rejection_counts")}
    ports["rearm"] = dec.GetInputPort("rearm")
    for name in ("joint_torques", "desired_positions", "desired_velocities", "stiffness",
                 "damping"):
        ports[name] = enc.GetInputPort(name)
    ports["command_mode"] = enc.GetOutputPort("command_mode")
    ports["command_wbc_status"] = enc.GetInputPort("wbc_status")
    ports["wbc_overruns"] = enc.GetOutputPort("wbc_overruns")
    if c.status_channel:
        st = builder.AddSystem(ControllerStatusEncoder(n_footsteps, period=c.status_period))
        spub = builder.AddNamedSystem("controller_status_publisher", LcmPublisherSystem.Make(
            channel=c.status_channel, lcm_type=controller_status_t, lcm=lcm,
            publish_period=c.status_period))
        builder.Connect(dec.GetOutputPort("watchdog_tripped"),
                        st.GetInputPort("watchdog_tripped"))
        builder.Connect(dec.GetOutputPort("rejection_counts"),
                        st.GetInputPort("rejection_counts"))
        builder.Connect(enc.GetOutputPort("wbc_overruns"), st.GetInputPort("wbc_overruns"))
        builder.Connect(st.get_output_port(), spub.get_input_port())
        for name in ("dcm", "cop", "cmp", "hdot", "footsteps", "timing", "mpc_status",
                     "wbc_status"):
            ports[f"status_{name}"] = st.GetInputPort(name)
        systems.update(status_encoder=st, status_publisher=spub)
    ports["systems"] = systems
    ports["lcm"] = lcm
    return ports


def add_robot_lcm_driver(builder, plant, lcm, config: LcmConfig | None = None,
                         model_instance=None, add_interface_system: bool = True,
                         state_faults=None, on_send=None, robot=None) -> dict:
    """Add the robot-driver side: commands -> :class:`RobotCommandDecoder` ->
    ``actuation``; ``plant_state`` -> :class:`RobotStateEncoder` -> ROBOT_STATE every
    ``config.state_period``. The applied actuation is reported as the measured joint
    torque. ``config``: the scenario's ``lcm`` section (channels, ``command_timeout``,
    ``state_period``, damping gains; ``robot`` as for :func:`add_robot_lcm_interface`).
    With ``state_faults``
    (:class:`~drake_dcm.lcm_io.faults.StreamFaults`) or ``on_send`` (called with each
    sent state's utime) the state publisher is a :class:`FaultyLcmPublisher`.

    Returns ports: inputs ``plant_state``, ``left_foot_wrench``, ``right_foot_wrench``;
    outputs ``actuation``, ``command_timed_out``, ``command_mode``, ``rejection_counts``,
    ``command_latency`` and, with the faulty publisher, ``publisher_counters``; and
    ``"systems"``, ``"lcm"``.
    """
    c = config if config is not None else LcmConfig()
    period = c.state_period
    lcm = as_drake_lcm(lcm)
    systems = {}
    if add_interface_system:
        systems["lcm_interface"] = builder.AddSystem(LcmInterfaceSystem(lcm))
    sub = builder.AddNamedSystem("robot_command_subscriber",
                                 make_raw_subscriber(c.command_channel, lcm))
    dec = builder.AddSystem(RobotCommandDecoder(
        plant, timeout=c.command_timeout, period=period,
        damping_gains=default_damping_gains(c, robot=robot),
        model_instance=model_instance))
    enc = builder.AddSystem(RobotStateEncoder(plant, period=period, model_instance=model_instance))
    ports = {}
    if state_faults is not None or on_send is not None:
        pub = builder.AddNamedSystem("robot_state_publisher", FaultyLcmPublisher(
            c.state_channel, lcm, period, state_faults, offset=STATE_PUBLISH_PHASE * period,
            on_send=on_send))
        ports["publisher_counters"] = pub.GetOutputPort("counters")
    else:
        pub = builder.AddNamedSystem("robot_state_publisher", make_raw_publisher(
            c.state_channel, lcm, period))
    x_in = builder.AddNamedSystem("robot_driver_plant_state", PassThrough(dec.jmap.nx))
    builder.Connect(x_in.get_output_port(), dec.GetInputPort("plant_state"))
    builder.Connect(x_in.get_output_port(), enc.GetInputPort("plant_state"))
    builder.Connect(sub.get_output_port(), dec.GetInputPort("lcm_message"))
    builder.Connect(dec.GetOutputPort("actuation"), enc.GetInputPort("measured_joint_torques"))
    builder.Connect(enc.GetOutputPort("raw_message"), pub.get_input_port())
    systems.update(subscriber=sub, command_decoder=dec, state_encoder=enc,
                   state_publisher=pub)
    ports.update({"plant_state": x_in.get_input_port(),
                  "left_foot_wrench": enc.GetInputPort("left_foot_wrench"),
                  "right_foot_wrench": enc.GetInputPort("right_foot_wrench"),
                  "systems": systems, "lcm": lcm})
    for name in ("actuation", "command_timed_out", "command_mode", "rejection_counts",
                 "command_latency"):
        ports[name] = dec.GetOutputPort(name)
    return ports
