"""Helpers for the shipped humanoid (``drake_dcm/models/humanoid.sdf``).

* :func:`add_humanoid` parses the model into a (not yet finalized) MultibodyPlant.
* :data:`JOINT_NAMES` is the joint order, equal to the actuator order of the model.
* :func:`standing_posture` puts a plant context into a symmetric bent-knee stance
  with both soles flat on z = 0 at y = +-HIP_HALF_WIDTH and the CoM at a requested
  height above the feet centre.
* :func:`foot_frames` returns the two sole frames (``l_sole``, ``r_sole``: at the
  sole centre, under the ankle, world-aligned when the foot is flat);
  :func:`sole_corners` the 4 sole-corner contact points in such a frame.
"""
from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser

from drake_dcm.models import humanoid_sdf_path

MODEL_NAME = "humanoid"
LEG_JOINTS = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
JOINT_NAMES = (
    [f"l_{j}" for j in LEG_JOINTS]
    + [f"r_{j}" for j in LEG_JOINTS]
    + ["torso_yaw", "torso_pitch"]
    + [f"{s}_{j}" for s in "lr" for j in ("shoulder_pitch", "shoulder_roll", "elbow")]
)
NUM_JOINTS = len(JOINT_NAMES)

# Geometry of the model (must match humanoid.sdf).
THIGH_LENGTH = 0.40
SHANK_LENGTH = 0.40
ANKLE_HEIGHT = 0.08
HIP_HALF_WIDTH = 0.10
FOOT_LENGTH = 0.22
FOOT_WIDTH = 0.13
FOOT_HEIGHT = 0.04
CORNER_RADIUS = 0.005
PELVIS_BODY = "pelvis"
TORSO_BODY = "torso"
FOOT_BODIES = ("l_foot", "r_foot")
SOLE_FRAMES = ("l_sole", "r_sole")

# Non-leg joints of the nominal posture (arms slightly abducted).
NOMINAL_UPPER_BODY = {
    "torso_yaw": 0.0, "torso_pitch": 0.0,
    "l_shoulder_pitch": 0.0, "l_shoulder_roll": 0.1, "l_elbow": -0.3,
    "r_shoulder_pitch": 0.0, "r_shoulder_roll": -0.1, "r_elbow": -0.3,
}


def add_humanoid(plant, name: str | None = None):
    """Parse humanoid.sdf into ``plant``; returns the model instance."""
    parser = Parser(plant)
    if name is not None:
        parser.SetAutoRenaming(False)
    instances = parser.AddModels(humanoid_sdf_path())
    assert len(instances) == 1
    if name is not None:
        plant.RenameModelInstance(instances[0], name)
    return instances[0]


def foot_frames(plant, model_instance=None):
    """(left, right) sole frames of the humanoid."""
    if model_instance is None:
        return tuple(plant.GetFrameByName(n) for n in SOLE_FRAMES)
    return tuple(plant.GetFrameByName(n, model_instance) for n in SOLE_FRAMES)


def sole_corners(half_size=None) -> np.ndarray:
    """3x4 matrix: the sole-corner contact points (bottom of the corner spheres),
    expressed in a sole frame (same for both feet). Columns ordered like the
    collision spheres ``*_foot_corner_0..3``: (+x,+y), (+x,-y), (-x,+y), (-x,-y).

    ``half_size`` (hx, hy): corners of a smaller contact patch centred under the
    sole instead (each clipped to the sole), e.g. a limited contact surface."""
    hx, hy = FOOT_LENGTH / 2, FOOT_WIDTH / 2
    if half_size is not None:
        hx, hy = min(float(half_size[0]), hx), min(float(half_size[1]), hy)
    return np.array([[hx, hx, -hx, -hx],
                     [hy, -hy, hy, -hy],
                     [0.0, 0.0, 0.0, 0.0]])


def leg_ik_sagittal(dx: float, dz: float):
    """Hip-pitch, knee, ankle-pitch for a flat foot with an upright pelvis.

    (dx, dz) is the ankle position minus the hip position (dz < 0), in the
    sagittal plane. Positive pitch rotates about +y (a positive hip pitch swings
    the leg backwards, positive knee is flexion). Returns (q_hip, q_knee, q_ankle).
    """
    l1, l2 = THIGH_LENGTH, SHANK_LENGTH
    d2 = dx * dx + dz * dz
    c = np.clip((d2 - l1 * l1 - l2 * l2) / (2 * l1 * l2), -1.0, 1.0)
    q_knee = float(np.arccos(c))
    phi = np.arctan2(-dx, -dz)  # direction of the hip->ankle vector from -z
    beta = np.arctan2(l2 * np.sin(q_knee), l1 + l2 * np.cos(q_knee))
    q_hip = float(phi - beta)
    return q_hip, q_knee, -(q_hip + q_knee)


def _set_pose(plant, context, pelvis_xz, model_instance):
    x_p, z_p = pelvis_xz
    pelvis = plant.GetBodyByName(PELVIS_BODY, model_instance) if model_instance is not None \
        else plant.GetBodyByName(PELVIS_BODY)
    plant.SetFreeBodyPose(context, pelvis, RigidTransform([x_p, 0.0, z_p]))
    # the ankle is ANKLE_HEIGHT above the sole; feet at x = 0
    q_h, q_k, q_a = leg_ik_sagittal(0.0 - x_p, ANKLE_HEIGHT - z_p)
    values = dict(NOMINAL_UPPER_BODY)
    for s in "lr":
        values.update({f"{s}_hip_yaw": 0.0, f"{s}_hip_roll": 0.0, f"{s}_ankle_roll": 0.0,
                       f"{s}_hip_pitch": q_h, f"{s}_knee": q_k, f"{s}_ankle_pitch": q_a})
    for n, val in values.items():
        j = plant.GetJointByName(n, model_instance) if model_instance is not None \
            else plant.GetJointByName(n)
        j.set_angle(context, val)


def standing_posture(plant, context, com_height: float = 0.80, model_instance=None,
                     feet_x: float = 0.0):
    """Set ``context`` to the nominal stance and zero velocity.

    Both soles flat on z = 0 at (feet_x, +-HIP_HALF_WIDTH), pelvis and torso
    upright, knees bent. The pelvis height is chosen (Newton on the analytic
    leg IK) so that the CoM is ``com_height`` above the ground, and its x so
    that the CoM is above the feet centre. Returns the joint-angle vector in
    JOINT_NAMES order.
    """
    plant.SetVelocities(context, np.zeros(plant.num_velocities()))
    x_p, z_p = 0.0, com_height + 0.04
    z_max = THIGH_LENGTH + SHANK_LENGTH + ANKLE_HEIGHT - 1e-6
    for _ in range(30):
        _set_pose(plant, context, (x_p, min(z_p, z_max)), model_instance)
        com = plant.CalcCenterOfMassPositionInWorld(context)
        err_x, err_z = com[0] - 0.0, com[2] - com_height
        if abs(err_x) < 1e-9 and abs(err_z) < 1e-9:
            break
        # the CoM moves almost rigidly with the pelvis: unit-gain fixed point
        x_p -= err_x
        z_p -= err_z
    if z_p > z_max:
        raise ValueError(f"com_height {com_height} not reachable with bent knees")
    _set_pose(plant, context, (x_p + feet_x, z_p), model_instance)
    return joint_positions(plant, context, model_instance)


def joint_positions(plant, context, model_instance=None) -> np.ndarray:
    """Joint angles in JOINT_NAMES order."""
    out = np.zeros(NUM_JOINTS)
    for i, n in enumerate(JOINT_NAMES):
        j = plant.GetJointByName(n, model_instance) if model_instance is not None \
            else plant.GetJointByName(n)
        out[i] = j.get_angle(context)
    return out


def add_ground(plant, mu: float = 1.0, scene_graph=None):
    """Register a collision half-space z <= 0 (and a visual slab) on the world body.

    ``scene_graph``: the plant's SceneGraph, given when the plant uses point contact
    only (the humanoid's SAP point contact). Its default hydroelastic properties
    (modulus, resolution hint) are then cleared: SceneGraph would otherwise give them
    to every proximity geometry, which registers the ground for deformable contact,
    where a half space is not supported (Drake warns "Rigid (non-deformable) half
    spaces are not currently supported for deformable contact"). Point contact reads
    neither property."""
    from pydrake.geometry import HalfSpace, ProximityProperties, Box
    from pydrake.multibody.plant import CoulombFriction

    if scene_graph is not None:
        config = scene_graph.get_config()
        config.default_proximity_properties.hydroelastic_modulus = None
        config.default_proximity_properties.resolution_hint = None
        scene_graph.set_config(config)
    props = ProximityProperties()
    props.AddProperty("material", "coulomb_friction", CoulombFriction(mu, mu))
    props.AddProperty("material", "hunt_crossley_dissipation", 1.0)
    plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform(), HalfSpace(),
                                    "ground", props)
    plant.RegisterVisualGeometry(plant.world_body(), RigidTransform([0, 0, -0.05]),
                                 Box(4.0, 4.0, 0.1), "ground_visual",
                                 np.array([0.55, 0.6, 0.55, 1.0]))


def set_pd_gains(plant, kp_leg=2000.0, kd_leg=60.0, kp_upper=400.0, kd_upper=15.0,
                 model_instance=None):
    """Give every actuator implicit (SAP) PD gains; call before Finalize().

    Afterwards the plant's desired-state input port of the model instance is
    active (2 * num_actuators: positions then velocities, actuator order)."""
    from pydrake.multibody.tree import PdControllerGains

    for n in JOINT_NAMES:
        act = plant.GetJointActuatorByName(n, model_instance) if model_instance is not None \
            else plant.GetJointActuatorByName(n)
        leg = n[2:] in LEG_JOINTS
        act.set_controller_gains(PdControllerGains(p=kp_leg if leg else kp_upper,
                                                   d=kd_leg if leg else kd_upper))
