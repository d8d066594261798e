"""The LCM robot interface's builders: the hardware counterpart of the simulated MultibodyPlant.

The controller diagram is the same for simulation and hardware (ARCHITECTURE.md,
"Data flow"): :func:`add_robot_lcm_interface` adds blocks that export the *same* port
names the simulated plant side uses (``plant_state`` out, ``joint_torques`` in), plus
``watchdog_tripped``. The wire format is ``lcmtypes/*.lcm`` (Python bindings in
:mod:`drake_dcm.lcmtypes`).

Controller side
    ROBOT_STATE ─▶ LcmSubscriberSystem(RawLcmSerializer) ─▶ RobotStateDecoder ─▶ plant_state
    joint_torques ─▶ RobotCommandEncoder ─▶ LcmPublisherSystem ─▶ ROBOT_COMMAND
    ControllerStatusEncoder ─▶ LcmPublisherSystem ─▶ CONTROLLER_STATUS
Robot-driver side (:func:`add_robot_lcm_driver`, e.g. a simulated robot behind LCM)
    ROBOT_COMMAND ─▶ RobotCommandDecoder (joint PD) ─▶ actuation
    plant_state ─▶ RobotStateEncoder ─▶ LcmPublisherSystem (1 kHz) ─▶ ROBOT_STATE

Wire format. The encoders write, and the decoders read, the bytes of
robot_state_t / robot_command_t directly (:mod:`drake_dcm.lcm_io.wire`, identical
to the generated ``encode()``); the encoders' ``raw_message`` ports feed
:func:`make_raw_publisher`, their ``lcm_message`` ports give the message objects.

Validation. Subscribers use :class:`RawLcmSerializer`, so the decoders receive the
raw bytes and decode them themselves: a message of the wrong type on a channel
(fingerprint mismatch), a truncated one, a wrong joint count, an unknown or repeated
joint name, a NaN or inf anywhere, an invalid quaternion, or an out-of-order /
duplicate ``seq`` is *rejected*: not forwarded (the last valid value is held),
counted per kind (output ``rejection_counts``, order :data:`REJECT_KINDS`) and logged
once per kind (python ``logging``, logger ``drake_dcm.lcm``).
The decoders also accept a decoded message object (``LcmSubscriberSystem.Make(...,
lcm_type=robot_state_t)``) or plain ``bytes`` on their ``lcm_message`` input; then a
new message is recognised by its content changing, so an exact re-send is not seen
(and not counted as a duplicate): prefer the raw serializer.

Timing. The decoders poll their input in a periodic unrestricted update (``period``).
Drake's LcmSubscriberSystem keeps only the newest message, so ``period`` should not
exceed the message period. All timeouts use the *context time*; in real-time
operation (``Simulator.set_target_realtime_rate(1)`` or a hardware loop driven by
``LcmInterfaceSystem``) it equals wall time, in simulation it is simulated time. The
DrakeLcm must be pumped: add ``LcmInterfaceSystem(lcm)`` to the diagram
(:func:`add_robot_lcm_interface` does) or call ``lcm.HandleSubscriptions(0)``.

Frames. ``robot_state_t`` carries the floating base in Drake's QuaternionFloatingJoint
convention: pelvis position, quaternion [w x y z], linear velocity of the pelvis
origin and angular velocity, all in the world frame. Joint arrays are named, so any
joint order is accepted on the wire; inside the diagram the vectors follow the plant:
``plant_state`` = [q (nq), v (nv)] in plant order, torques in actuator order
(== ``robot.JOINT_NAMES``).
"""
from __future__ import annotations

from pydrake.systems.lcm import LcmInterfaceSystem, LcmPublisherSystem
from pydrake.systems.primitives import PassThrough

from drake_dcm.lcm_io.raw import as_drake_lcm, make_raw_publisher, make_raw_subscriber
from drake_dcm.lcmtypes import controller_status_t
from drake_dcm.systems.lcm.controller_status_encoder import ControllerStatusEncoder
from drake_dcm.systems.lcm.robot_command_decoder import RobotCommandDecoder
from drake_dcm.systems.lcm.robot_command_encoder import RobotCommandEncoder
from drake_dcm.systems.lcm.robot_state_decoder import RobotStateDecoder
from drake_dcm.systems.lcm.robot_state_encoder import RobotStateEncoder


COMMAND_PHASE = 0.05   # the command encoder's offset, as a fraction of its period


def add_robot_lcm_interface(builder, plant, lcm, state_channel: str = "ROBOT_STATE",
                            command_channel: str = "ROBOT_COMMAND",
                            status_channel: str | None = "CONTROLLER_STATUS",
                            timeout: float = 0.02, publish_period: float = 0.001,
                            status_period: float = 0.01, n_footsteps: int = 0,
                            damping_gains=None, model_instance=None,
                            add_interface_system: bool = True) -> dict:
    """Add the controller-side LCM blocks to ``builder`` (the hardware row of the data
    flow) and return their ports under the names the simulated side uses.

    ``plant`` is a finalized MultibodyPlant of the humanoid used only for index maps
    and effort limits (it is *not* added to ``builder``). ``lcm`` is a
    ``pydrake.lcm.DrakeLcm`` or its URL (``"memq://"`` in-process, ``"udpm://..."``
    on the network). With ``add_interface_system`` an ``LcmInterfaceSystem(lcm)`` is
    added so the Simulator pumps the subscriptions; pass False if the diagram has one.

    Returns a dict of ports (of systems inside ``builder``; connect them or
    ``builder.ExportInput/ExportOutput`` them):
      outputs ``plant_state``, ``state_utime``, ``fresh``, ``watchdog_tripped``,
              ``measured_joint_torques``, ``foot_wrenches``, ``rejection_counts``,
              ``command_mode``;
      inputs  ``joint_torques``, ``desired_positions``, ``desired_velocities``,
              ``stiffness``, ``damping``, ``rearm`` and, with a status channel,
              ``status_dcm``, ``status_cop``, ``status_cmp``, ``status_hdot``,
              ``status_footsteps``, ``status_mpc_status``, ``status_wbc_status``;
    and under ``"systems"`` a dict of the added systems (``decoder`` has
    :meth:`RobotStateDecoder.rearm`), ``"lcm"`` the DrakeLcm.
    """
    lcm = as_drake_lcm(lcm)
    systems = {}
    if add_interface_system:
        systems["lcm_interface"] = builder.AddSystem(LcmInterfaceSystem(lcm))
    sub = builder.AddNamedSystem("robot_state_subscriber", make_raw_subscriber(state_channel,
                                                                               lcm))
    dec = builder.AddSystem(RobotStateDecoder(plant, timeout=timeout, period=publish_period,
                                              model_instance=model_instance))
    # The encoder runs just after the controller's own update at the same period: at
    # the same instant, unrestricted updates (the encoder) precede discrete ones (the
    # WBC), so at offset 0 each command carried the torques of one period earlier.
    offset = COMMAND_PHASE * publish_period
    enc = builder.AddSystem(RobotCommandEncoder(plant, period=publish_period,
                                                damping_gains=damping_gains,
                                                model_instance=model_instance, offset=offset))
    pub = builder.AddNamedSystem("robot_command_publisher", make_raw_publisher(
        command_channel, lcm, publish_period, offset))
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
    if status_channel:
        st = builder.AddSystem(ControllerStatusEncoder(n_footsteps, period=status_period))
        spub = builder.AddNamedSystem("controller_status_publisher", LcmPublisherSystem.Make(
            channel=status_channel, lcm_type=controller_status_t, lcm=lcm,
            publish_period=status_period))
        builder.Connect(dec.GetOutputPort("watchdog_tripped"),
                        st.GetInputPort("watchdog_tripped"))
        builder.Connect(dec.GetOutputPort("rejection_counts"),
                        st.GetInputPort("rejection_counts"))
        builder.Connect(st.get_output_port(), spub.get_input_port())
        for name in ("dcm", "cop", "cmp", "hdot", "footsteps", "mpc_status", "wbc_status"):
            ports[f"status_{name}"] = st.GetInputPort(name)
        systems.update(status_encoder=st, status_publisher=spub)
    ports["systems"] = systems
    ports["lcm"] = lcm
    return ports


def add_robot_lcm_driver(builder, plant, lcm, state_channel: str = "ROBOT_STATE",
                         command_channel: str = "ROBOT_COMMAND", timeout: float = 0.05,
                         publish_period: float = 0.001, damping_gains=None,
                         model_instance=None, add_interface_system: bool = True,
                         state_faults=None) -> dict:
    """Add the robot-driver side (e.g. a simulated robot behind LCM): commands ->
    :class:`RobotCommandDecoder` -> ``actuation``; ``plant_state`` ->
    :class:`RobotStateEncoder` -> ROBOT_STATE at 1/``publish_period``. The applied
    actuation is reported as the measured joint torque. ``state_faults``
    (:class:`drake_dcm.lcm_io.faults.StreamFaults`, default None) replaces the
    state publisher by a :class:`~drake_dcm.systems.lcm.faulty_lcm_publisher.FaultyLcmPublisher`
    that drops, delays or cuts the state stream (fault drills).

    Returns ports: input ``plant_state``, ``left_foot_wrench``, ``right_foot_wrench``;
    outputs ``actuation``, ``command_timed_out``, ``command_mode``,
    ``rejection_counts``; and ``"systems"``, ``"lcm"``.
    """
    lcm = as_drake_lcm(lcm)
    systems = {}
    if add_interface_system:
        systems["lcm_interface"] = builder.AddSystem(LcmInterfaceSystem(lcm))
    sub = builder.AddNamedSystem("robot_command_subscriber",
                                 make_raw_subscriber(command_channel, lcm))
    dec = builder.AddSystem(RobotCommandDecoder(plant, timeout=timeout, period=publish_period,
                                                damping_gains=damping_gains,
                                                model_instance=model_instance))
    enc = builder.AddSystem(RobotStateEncoder(plant, period=publish_period,
                                              model_instance=model_instance))
    if state_faults is not None:
        from drake_dcm.systems.lcm.faulty_lcm_publisher import FaultyLcmPublisher
        pub = builder.AddNamedSystem("robot_state_publisher", FaultyLcmPublisher(
            state_channel, lcm, publish_period, state_faults))
    else:
        pub = builder.AddNamedSystem("robot_state_publisher", make_raw_publisher(
            state_channel, lcm, publish_period))
    x_in = builder.AddNamedSystem("robot_driver_plant_state", PassThrough(dec.jmap.nx))
    builder.Connect(x_in.get_output_port(), dec.GetInputPort("plant_state"))
    builder.Connect(x_in.get_output_port(), enc.GetInputPort("plant_state"))
    builder.Connect(sub.get_output_port(), dec.GetInputPort("lcm_message"))
    builder.Connect(dec.GetOutputPort("actuation"), enc.GetInputPort("measured_joint_torques"))
    builder.Connect(enc.GetOutputPort("raw_message"), pub.get_input_port())
    systems.update(subscriber=sub, command_decoder=dec, state_encoder=enc,
                   state_publisher=pub)
    return {"plant_state": x_in.get_input_port(),
            "left_foot_wrench": enc.GetInputPort("left_foot_wrench"),
            "right_foot_wrench": enc.GetInputPort("right_foot_wrench"),
            "actuation": dec.GetOutputPort("actuation"),
            "command_timed_out": dec.GetOutputPort("command_timed_out"),
            "command_mode": dec.GetOutputPort("command_mode"),
            "rejection_counts": dec.GetOutputPort("rejection_counts"),
            "systems": systems, "lcm": lcm}
