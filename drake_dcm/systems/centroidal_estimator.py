"""CentroidalStateEstimator: CoM, centroidal momentum and kinematic contact state."""
from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem, ValueProducer

from drake_dcm.robots import load_robot

# the DCM's omega needs a gravity: a plant built without one still gets Earth's
GRAVITY = 9.81
# the CoM height omega is computed with is at least this [m] (omega stays finite for a
# CoM at or below the ground)
_MIN_COM_HEIGHT = 1e-3

_OUTPUTS = (("com_state", 6), ("centroidal_angular_momentum", 3), ("dcm", 3),
            ("contact_state", 2), ("pelvis_pose", 7), ("sole_positions", 6))


class CentroidalStateEstimator(LeafSystem):
    """The quantities the DCM controller and the whole-body controller reason about,
    from the full multibody state; stateless.

    .. pydrake_system::

        name: CentroidalStateEstimator
        input_ports:
        - plant_state
        output_ports:
        - com_state
        - centroidal_angular_momentum
        - dcm
        - contact_state
        - pelvis_pose
        - sole_positions

    Input ``plant_state`` (nq + nv): q, v of the MultibodyPlant (floating base first).
    Outputs (world frame)
      ``com_state`` (6): CoM position c and velocity cdot.
      ``centroidal_angular_momentum`` (3): L about the CoM.
      ``dcm`` (3): the paper's eq. 2, ``xi = c + cdot / omega`` with the LIPM's
      ``omega = sqrt(g / (z_c - ground_height))`` at the current CoM height.
      ``contact_state`` (2): 1.0 / 0.0, the left / right foot in contact, i.e. its
      lowest sole corner below ``contact_height_threshold`` above the ground.
      ``pelvis_pose`` (7): position (3) and quaternion wxyz (4).
      ``sole_positions`` (6): left, right sole-centre positions.

    The six outputs come from one cache entry (one kinematics evaluation per state);
    the plant context it sets is a scratch workspace, written from the input at each
    evaluation.

    Args:
      plant: a finalized MultibodyPlant holding the robot (the plant is not
        modified).
      contact_height_threshold: sole-corner height [m] below which a foot
        counts as in contact (``humanoid.sensing.contact_height``).
      ground_height: z of the ground plane [m].
      robot: the :class:`~drake_dcm.robots.robot.Robot` in ``plant`` (sole frames and
        contact points, base body); None: the shipped humanoid.
    """

    def __init__(self, plant, contact_height_threshold: float = 0.005,
                 ground_height: float = 0.0, robot=None):
        super().__init__()
        self._plant = plant
        self._ctx = plant.CreateDefaultContext()
        self._threshold = float(contact_height_threshold)
        self._ground = float(ground_height)
        robot = robot if robot is not None else load_robot()
        self._feet = robot.sole_frames(plant)
        self._corners = robot.contact_points()
        self._pelvis = robot.base_body(plant)
        self._g = float(np.linalg.norm(plant.gravity_field().gravity_vector())) or GRAVITY
        nx = plant.num_positions() + plant.num_velocities()
        self._state_port = self.DeclareVectorInputPort("plant_state", nx)
        # functions of the plant state only: not recomputed when just the time changes
        self._entry = self.DeclareCacheEntry(
            "centroidal quantities", ValueProducer(
                allocate=lambda: AbstractValue.Make(()),
                calc=lambda c, v: v.set_value(self.quantities(self._state_port.Eval(c)))),
            prerequisites_of_calc={self._state_port.ticket()})
        for i, (name, size) in enumerate(_OUTPUTS):
            self.DeclareVectorOutputPort(
                name, size, lambda c, o, i=i: o.SetFromVector(self._entry.Eval(c)[i]),
                prerequisites_of_calc={self._entry.ticket()})

    def quantities(self, x) -> tuple:
        """The six outputs (in port order) for the plant state ``x``."""
        p, ctx = self._plant, self._ctx
        p.SetPositionsAndVelocities(ctx, x)
        c = p.CalcCenterOfMassPositionInWorld(ctx)
        cd = p.CalcCenterOfMassTranslationalVelocityInWorld(ctx)
        L = np.asarray(p.CalcSpatialMomentumInWorldAboutPoint(ctx, c).rotational())
        omega = np.sqrt(self._g / max(c[2] - self._ground, _MIN_COM_HEIGHT))
        contact = np.zeros(2)
        for i, frame in enumerate(self._feet):
            pts = p.CalcPointsPositions(ctx, frame, self._corners, p.world_frame())
            contact[i] = 1.0 if np.min(pts[2]) - self._ground < self._threshold else 0.0
        X = p.EvalBodyPoseInWorld(ctx, self._pelvis)
        pelvis = np.concatenate([X.translation(), X.rotation().ToQuaternion().wxyz()])
        soles = np.concatenate([f.CalcPoseInWorld(ctx).translation() for f in self._feet])
        return (np.concatenate([c, cd]), L, c + cd / omega, contact, pelvis, soles)
