"""Robot: a robot description with its model located (and prepared), ready to be added to
MultibodyPlants; the names, frames, contact points and standing posture the controller,
the estimator, the probe and the LCM interface read.

``load_robot(ref)`` returns the Robot of a shipped description's name or a YAML path
(one object per description file and modification time in a process: its standing
postures and budget are computed once). ``robot.add_to(plant)`` parses the model into
a plant (not yet finalized) and adds the sole frames the description defines; every
plant of a run (the simulated one, the controller's, the LCM interface's) is built this
way, so they all hold the same bodies, frames and joint order.
"""
from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw

from drake_dcm.config.robot_description import (DEFAULT_ROBOT, RobotDescription,
                                                load_description)
from drake_dcm.errors import ConfigError
from drake_dcm.robots import posture as _posture
from drake_dcm.robots.paths import model_path
from drake_dcm.robots.prepare import prepared_model


class Robot:
    """A described robot (see the module docstring). Immutable after construction except
    for caches derived from the description (the IK postures, the computed budget).

    Attributes: ``description`` (:class:`RobotDescription`), ``name``, ``source`` (the
    description file), ``model_file`` (the file parsed: the prepared copy or the model
    itself), ``joint_names`` (actuated joints, actuator order: left leg, right leg,
    torso, arms), ``leg_joints`` (left, right), ``knee_index``, ``n_leg``,
    ``upper_joints`` (torso + arms), ``limited_joints`` (legs + torso: the joints whose
    torque limits the WBC's QP holds), ``sole_frame_names``, ``base_body_name``,
    ``torso_body_name``.
    """

    def __init__(self, description: RobotDescription, source: Path):
        d = description
        self.description = d
        self.name = d.name
        self.source = Path(source)
        # (errors name the description's file, the one to edit)
        self.where = f"robot {self.source.stem}"
        path, self._roots = model_path(d, self.source, self.where)
        self.model_path = path
        self.model_file = prepared_model(d, path, self._roots, self.where) \
            if d.model.prepare else path
        legs = d.joints.legs
        self.joint_names = tuple(d.actuated_joints())
        self.num_joints = len(self.joint_names)
        self.leg_joints = (tuple(legs.left), tuple(legs.right))
        self.n_leg = len(legs.left)
        self.knee_index = legs.knee
        self.knee_flexion = legs.knee_flexion
        self.torso_joints = tuple(d.joints.torso)
        self.upper_joints = tuple(d.joints.torso) + tuple(d.joints.arms)
        self.limited_joints = self.leg_joints[0] + self.leg_joints[1] + self.torso_joints
        self._legs = frozenset(self.leg_joints[0] + self.leg_joints[1])
        self.sole_frame_names = (d.feet.left.frame, d.feet.right.frame)
        self.base_body_name = d.base_body
        self.torso_body_name = d.torso_body
        self._ik = None
        self._budget = None
        self._mass = None

    # ----------------------------------------------------------------- model
    def add_to(self, plant, name: str | None = None):
        """Parse the model into ``plant`` (before Finalize) and add the description's sole
        frames; returns the model instance. ``name``: rename the instance."""
        from pydrake.multibody.parsing import Parser
        from pydrake.multibody.tree import FixedOffsetFrame
        parser = Parser(plant)
        if name is not None:
            parser.SetAutoRenaming(False)
        for pkg, folder in self._roots.items():
            if not parser.package_map().Contains(pkg):
                parser.package_map().Add(pkg, str(folder))
        try:
            instances = parser.AddModels(str(self.model_file))
        except RuntimeError as e:
            raise ConfigError(f"{self.where}: model.file: {self.model_file} does not parse: "
                              f"{' '.join(str(e).split())[:300]}") from None
        if len(instances) != 1:
            raise ConfigError(f"{self.where}: model.file: {len(instances)} models in "
                              f"{self.model_file}, expected one robot")
        inst = instances[0]
        if name is not None:
            plant.RenameModelInstance(inst, name)
        for side in ("left", "right"):
            foot = getattr(self.description.feet, side)
            if not foot.body:
                continue
            if plant.HasFrameNamed(foot.frame, inst):
                raise ConfigError(f"{self.where}: feet.{side}.frame: the model already has "
                                  f"a frame {foot.frame!r} (drop body and offset to use it)")
            if not plant.HasBodyNamed(foot.body, inst):
                raise ConfigError(f"{self.where}: feet.{side}.body: no body {foot.body!r} "
                                  f"in the model")
            X = RigidTransform(RollPitchYaw(foot.rpy), np.asarray(foot.offset, float))
            plant.AddFrame(FixedOffsetFrame(foot.frame, plant.GetBodyByName(foot.body, inst)
                                            .body_frame(), X))
        return inst

    @staticmethod
    def _get(fn, name, model_instance):
        return fn(name) if model_instance is None else fn(name, model_instance)

    def sole_frames(self, plant, model_instance=None):
        """(left, right) sole frames in ``plant``."""
        return tuple(self._get(plant.GetFrameByName, n, model_instance)
                     for n in self.sole_frame_names)

    def foot_bodies(self, plant, model_instance=None):
        """(left, right) bodies the sole frames are fixed to (they carry the contacts)."""
        return tuple(f.body() for f in self.sole_frames(plant, model_instance))

    def base_body(self, plant, model_instance=None):
        return self._get(plant.GetBodyByName, self.base_body_name, model_instance)

    def torso_body(self, plant, model_instance=None):
        return self._get(plant.GetBodyByName, self.torso_body_name, model_instance)

    def is_leg_joint(self, name: str) -> bool:
        return name in self._legs

    def contact_points(self, half_size=None) -> np.ndarray:
        """3x4: the sole-corner contact points in a sole frame (same for both feet),
        columns (+x,+y), (+x,-y), (-x,+y), (-x,-y).

        ``half_size`` (hx, hy): corners of a smaller contact patch centred under the
        sole instead (each clipped to the sole), e.g. a limited contact surface."""
        hx, hy = self.description.sole.length / 2, self.description.sole.width / 2
        if half_size is not None:
            hx, hy = min(float(half_size[0]), hx), min(float(half_size[1]), hy)
        return np.array([[hx, hx, -hx, -hx],
                         [hy, -hy, hy, -hy],
                         [0.0, 0.0, 0.0, 0.0]])

    # --------------------------------------------------------------- posture
    def ik_postures(self):
        """The IK posture cache (built at first use)."""
        if self._ik is None:
            self._ik = _posture.IkPostures(self)
        return self._ik

    def standing_posture(self, plant, context, com_height: float = 0.80, model_instance=None,
                         feet_x: float = 0.0, feet_z: float = 0.0) -> np.ndarray:
        """Set ``context`` to the nominal stance (``standing``) and zero velocity: both
        soles flat on z = feet_z (a raised start: a landing, a block) at
        (feet_x, +-stance_width / 2), base upright, the CoM ``com_height`` above the feet
        centre. Returns the joint angles in :attr:`joint_names` order;
        :class:`~drake_dcm.robots.posture.PostureError` (a ValueError) if the robot
        cannot stand so."""
        plant.SetVelocities(context, np.zeros(plant.num_velocities()))
        if self.description.standing.method == "sagittal":
            _posture.sagittal_posture(self.description, plant, context, com_height,
                                      model_instance, feet_x)
        else:
            _posture.ik_posture(self, plant, context, com_height, model_instance, feet_x)
        if feet_z:
            base = self.base_body(plant, model_instance)
            X = base.EvalPoseInWorld(context)
            plant.SetFreeBodyPose(context, base, RigidTransform(
                X.rotation(), X.translation() + np.array([0.0, 0.0, float(feet_z)])))
        return self.joint_positions(plant, context, model_instance)

    def add_sole_points(self, plant, spacing: float = 0.02, model_instance=None) -> int:
        """Contact spheres (``sole.sphere_radius``, ``sole.friction``, their bottoms on the
        sole plane) on a grid at most ``spacing`` apart over each sole rectangle, besides
        its corners (before Finalize): a foot on a stone smaller than the sole rests on
        the points over the stone, within ``spacing`` of the stone's edges. Returns the
        number added per foot."""
        from pydrake.geometry import ProximityProperties, Sphere
        from pydrake.multibody.plant import CoulombFriction
        d = self.description
        r = float(d.sole.sphere_radius)
        props = ProximityProperties()
        mu = float(d.sole.friction)
        props.AddProperty("material", "coulomb_friction", CoulombFriction(mu, mu))
        props.AddProperty("material", "hunt_crossley_dissipation", 1.0)
        grid = [int(np.ceil(v / spacing - 1e-9)) + 1 for v in (d.sole.length, d.sole.width)]
        xs = np.linspace(-0.5 * d.sole.length, 0.5 * d.sole.length, grid[0])
        ys = np.linspace(-0.5 * d.sole.width, 0.5 * d.sole.width, grid[1])
        n = 0
        for side, frame in zip(("left", "right"), self.sole_frames(plant, model_instance)):
            X_BF = frame.GetFixedPoseInBodyFrame()
            n = 0
            for i, x in enumerate(xs):
                for j, y in enumerate(ys):
                    if i in (0, grid[0] - 1) and j in (0, grid[1] - 1):
                        continue          # (the corners: the model's own spheres)
                    X = X_BF @ RigidTransform(np.array([x, y, r]))
                    plant.RegisterCollisionGeometry(frame.body(), X, Sphere(r),
                                                    f"{side}_sole_point_{i}_{j}", props)
                    n += 1
        return n

    def joint_positions(self, plant, context, model_instance=None) -> np.ndarray:
        """Joint angles in :attr:`joint_names` order."""
        return np.array([self._get(plant.GetJointByName, n, model_instance).get_angle(context)
                         for n in self.joint_names])

    def set_pd_gains(self, plant, model_instance=None, gains=None):
        """Give every actuator implicit (SAP) PD gains (``pd_gains``, or ``gains`` of the
        same type); call before Finalize(). The plant's desired-state input port of the
        model instance is then active (2 * num_actuators: positions then velocities,
        actuator order)."""
        from pydrake.multibody.tree import PdControllerGains
        g = gains if gains is not None else self.description.pd_gains
        for n in self.joint_names:
            act = self._get(plant.GetJointActuatorByName, n, model_instance)
            leg = self.is_leg_joint(n)
            act.set_controller_gains(PdControllerGains(p=g.kp_leg if leg else g.kp_upper,
                                                       d=g.kd_leg if leg else g.kd_upper))

    # ---------------------------------------------------------------- budget
    def upper_body_budget(self) -> tuple[float, float]:
        """(hdot_max [N m], h_max [N m s]): ``upper_body``'s given values, each 0 one
        computed from the model (:mod:`drake_dcm.robots.budget`)."""
        ub = self.description.upper_body
        if ub.hdot_max > 0 and ub.h_max > 0:
            return float(ub.hdot_max), float(ub.h_max)
        c = self.computed_budget()
        return (float(ub.hdot_max) or c["hdot_max"], float(ub.h_max) or c["h_max"])

    def computed_budget(self) -> dict:
        """:func:`drake_dcm.robots.budget.upper_body_budget` (computed once)."""
        if self._budget is None:
            from drake_dcm.robots.budget import upper_body_budget
            try:
                self._budget = upper_body_budget(self)
            except ValueError as e:     # no standing posture to compute it at
                raise ConfigError(f"{self.where}: standing.max_com_height: the "
                                  f"{self.name} cannot stand with its CoM at "
                                  f"{self.description.standing.max_com_height:g} m ({e})") from None
        return self._budget

    def mass(self) -> float:
        """Total mass of the model [kg] (computed once)."""
        if self._mass is None:
            from pydrake.multibody.plant import MultibodyPlant
            plant = MultibodyPlant(0.0)
            self.add_to(plant)
            plant.Finalize()
            self._mass = float(plant.CalcTotalMass(plant.CreateDefaultContext()))
        return self._mass


@functools.lru_cache(maxsize=16)
def _robot(path: str, mtime_ns: int) -> Robot:
    d, p = load_description(path)
    return Robot(d, p)


def load_robot(ref: str = DEFAULT_ROBOT, field: str = "humanoid.robot") -> Robot:
    """The :class:`Robot` of a shipped description's name or a description YAML path
    (one per file and modification time in a process). ConfigError naming ``field`` or
    the description's field on bad input."""
    _, path = load_description(ref, field)
    return _robot(str(path), path.stat().st_mtime_ns)


def add_terrain(plant, terrain, mu: float = 1.0) -> None:
    """Register each box of ``terrain`` (:class:`~drake_dcm.model.terrain.Terrain`) on the
    world body, from its floor to the box's top, for collision and drawing (before
    Finalize; the floor itself is :func:`add_ground`'s)."""
    from pydrake.geometry import Box, ProximityProperties
    from pydrake.multibody.plant import CoulombFriction

    props = ProximityProperties()
    props.AddProperty("material", "coulomb_friction", CoulombFriction(mu, mu))
    props.AddProperty("material", "hunt_crossley_dissipation", 1.0)
    for i, bx in enumerate(terrain.boxes):
        lx, ly = bx.hi[0] - bx.lo[0], bx.hi[1] - bx.lo[1]
        lz = bx.top - terrain.floor
        X = RigidTransform([0.5 * (bx.lo[0] + bx.hi[0]), 0.5 * (bx.lo[1] + bx.hi[1]),
                            terrain.floor + 0.5 * lz])
        plant.RegisterCollisionGeometry(plant.world_body(), X, Box(lx, ly, lz),
                                        f"terrain_box_{i}", props)
        shade = 0.45 + 0.35 * (i % 2)
        plant.RegisterVisualGeometry(plant.world_body(), X, Box(lx, ly, lz),
                                     f"terrain_box_{i}_visual",
                                     np.array([shade, shade * 0.9, 0.7 * shade, 1.0]))


def add_ground(plant, mu: float = 1.0, scene_graph=None):
    """Register a collision half-space z <= 0 (and a visual slab) on the world body.

    ``scene_graph``: the plant's SceneGraph, given when the plant uses point contact
    only (the humanoid's SAP point contact). Its default hydroelastic properties
    (modulus, resolution hint) are then cleared: SceneGraph would otherwise give them
    to every proximity geometry, which registers the ground for deformable contact,
    where a half space is not supported (Drake warns "Rigid (non-deformable) half
    spaces are not currently supported for deformable contact"). Point contact reads
    neither property."""
    from pydrake.geometry import Box, HalfSpace, ProximityProperties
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
