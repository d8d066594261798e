"""What a humanoid run checks about its robot before it builds anything: one
:class:`~drake_dcm.errors.ConfigError` naming the field, never a traceback mid-run.

:func:`check_robot` loads the description and its model (a model file that does not
parse, a mesh that cannot be converted: ``model.file``), checks every name the
description gives against the model (bodies, sole frames, joints, the actuators and
their order), that no joint of the model is left neither actuated nor locked, that
the standing posture puts both soles flat at the stance the scenario starts from, and
that the robot can stand at the run's CoM height.
"""
from __future__ import annotations

import numpy as np

from drake_dcm.errors import ConfigError
from drake_dcm.robots.robot import Robot, load_robot


def check_model(robot: Robot):
    """The description's names against its model; returns the finalized plant."""
    from pydrake.multibody.plant import MultibodyPlant
    d, where = robot.description, robot.where
    plant = MultibodyPlant(0.0)
    inst = robot.add_to(plant)
    plant.Finalize()
    for field in ("base_body", "torso_body"):
        name = getattr(d, field)
        if not plant.HasBodyNamed(name, inst):
            raise ConfigError(f"{where}: {field}: no body {name!r} in the model")
    if not plant.GetBodyByName(d.base_body, inst).is_floating_base_body():
        floating = [plant.get_body(b).name() for b in plant.GetFloatingBaseBodies()]
        raise ConfigError(f"{where}: base_body: {d.base_body!r} is not the model's floating "
                          f"base (floating: {floating})")
    for side in ("left", "right"):
        name = getattr(d.feet, side).frame
        if not plant.HasFrameNamed(name, inst):
            raise ConfigError(f"{where}: feet.{side}.frame: no frame {name!r} in the model")
    groups = (("joints.legs.left", d.joints.legs.left), ("joints.legs.right", d.joints.legs.right),
              ("joints.torso", d.joints.torso), ("joints.arms", d.joints.arms))
    for field, names in groups:
        for i, n in enumerate(names):
            if not plant.HasJointNamed(n, inst):
                raise ConfigError(f"{where}: {field}[{i}]: no joint {n!r} in the model")
            j = plant.GetJointByName(n, inst)
            if j.num_velocities() != 1:
                raise ConfigError(f"{where}: {field}[{i}]: {n!r} is not a 1-dof joint")
            if not plant.HasJointActuatorNamed(n, inst):
                raise ConfigError(f"{where}: {field}[{i}]: the model has no actuator named "
                                  f"{n!r} (model.prepare: true adds one per actuated joint)")
    order = [plant.get_joint_actuator(i).name() for i in plant.GetJointActuatorIndices(inst)]
    if order != list(robot.joint_names):
        extra = sorted(set(order) - set(robot.joint_names))
        raise ConfigError(
            f"{where}: joints: " + (f"the model's actuators {extra} are in no joint group"
                                    if extra else
                                    f"the model's actuator order {order} is not left leg, "
                                    f"right leg, torso, arms"))
    for i, jv in enumerate(d.standing.nominal):
        if jv.name not in robot.joint_names:
            raise ConfigError(f"{where}: standing.nominal[{i}]: {jv.name!r} is not an "
                              f"actuated joint")
    if d.joints.locked and not d.model.prepare:
        raise ConfigError(f"{where}: joints.locked: only prepared models (model.prepare: "
                          f"true) lock joints")
    free = [plant.get_joint(j).name() for j in plant.GetJointIndices(inst)
            if plant.get_joint(j).num_velocities() == 1
            and plant.get_joint(j).name() not in robot.joint_names]
    if free:
        raise ConfigError(f"{where}: joints.locked: the model's joints {free} are neither "
                          f"actuated nor locked")
    return plant


def check_standing(robot: Robot, plant, com_height: float, field: str) -> None:
    """The standing posture at ``com_height`` exists and puts both soles flat (every
    corner within ``standing.tolerance`` of the ground) at (0, +-stance_width / 2);
    ConfigError naming ``field`` (the height's) or ``standing`` otherwise."""
    from drake_dcm.robots.posture import PostureError
    d = robot.description
    ctx = plant.CreateDefaultContext()
    try:
        robot.standing_posture(plant, ctx, com_height=com_height)
    except PostureError as e:
        raise ConfigError(f"{field}: the {robot.name} cannot stand with its CoM at "
                          f"{com_height:g} m ({e})") from None
    y = 0.5 * d.standing.stance_width
    for frame, side, s in zip(robot.sole_frames(plant), ("left", "right"), (1.0, -1.0)):
        pts = plant.CalcPointsPositions(ctx, frame, robot.contact_points(), plant.world_frame())
        X = frame.CalcPoseInWorld(ctx)
        if np.abs(pts[2]).max() > d.standing.tolerance:
            raise ConfigError(f"{robot.where}: standing: the {side} sole is not flat on the "
                              f"ground (a corner {np.abs(pts[2]).max():.3g} m off): check "
                              f"feet.{side} and the standing posture")
        if abs(X.translation()[1] - s * y) > 1e-3 or abs(X.translation()[0]) > 1e-3:
            raise ConfigError(f"{robot.where}: standing.stance_width: the {side} sole stands "
                              f"at y = {X.translation()[1]:.4f} m, not {s * y:g} m")


def check_robot(s) -> Robot:
    """All checks of the module docstring for the scenario ``s`` (as run on the
    humanoid: :func:`~drake_dcm.config.humanoid.humanoid_scenario`); returns the Robot."""
    from drake_dcm.config.humanoid import humanoid_scenario
    robot = load_robot(s.humanoid.robot)
    plant = check_model(robot)
    check_standing(robot, plant, robot.description.standing.max_com_height,
                   f"{robot.where}: standing.max_com_height")
    run, _ = humanoid_scenario(s)
    g = run.gait
    width = g.left_foot[1] - g.right_foot[1]
    sw = robot.description.standing.stance_width
    if abs(width - sw) > 1e-3 or abs(g.left_foot[0] - g.right_foot[0]) > 1e-3 or \
            abs(g.left_foot[1] + g.right_foot[1]) > 1e-3:
        raise ConfigError(f"gait.left_foot: the {robot.name} starts standing with its soles at "
                          f"(x, +-{0.5 * sw:g}) m (its standing.stance_width {sw:g}); the "
                          f"scenario's initial feet are {g.left_foot} and {g.right_foot}")
    h = run.height.com_height
    field = "height.com_height" if h == s.height.com_height else "humanoid.max_com_height"
    check_standing(robot, plant, h, field)
    return robot
