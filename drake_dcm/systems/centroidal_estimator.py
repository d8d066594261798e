"""CentroidalStateEstimator: CoM, centroidal momentum and kinematic contact state.

A stateless LeafSystem computing, from the full multibody state, the quantities
the DCM controller and the whole-body controller reason about.

Input ports
  ``plant_state``  (nq + nv)  q, v of the MultibodyPlant (floating base first).

Output ports
  ``com_state``                    (6) CoM position and velocity, world frame.
  ``centroidal_angular_momentum``  (3) angular momentum about the CoM, world frame.
  ``dcm``                          (3) xi = c + cdot / omega, omega = sqrt(g / z_c)
                                       (z_c: CoM height above the ground z = 0).
  ``contact_state``                (2) 1.0 / 0.0: left / right foot in contact; a
                                       foot is in contact when its lowest sole corner
                                       is below ``contact_height_threshold``.
  ``pelvis_pose``                  (7) pelvis position (3) and quaternion wxyz (4).
  ``sole_positions``               (6) left, right sole-centre positions, world.
"""
from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_dcm import robot

GRAVITY = 9.81


class CentroidalStateEstimator(LeafSystem):
    """See the module docstring for ports.

    Args:
      plant: a finalized MultibodyPlant holding the humanoid (an internal
        context is used; the plant is not modified).
      contact_height_threshold: sole-corner height [m] below which a foot
        counts as in contact (default 5 mm).
      ground_height: z of the ground plane [m].
    """

    def __init__(self, plant, contact_height_threshold: float = 0.005,
                 ground_height: float = 0.0):
        super().__init__()
        self._plant = plant
        self._ctx = plant.CreateDefaultContext()
        self._threshold = float(contact_height_threshold)
        self._ground = float(ground_height)
        self._feet = robot.foot_frames(plant)
        self._corners = robot.sole_corners()
        self._pelvis = plant.GetBodyByName(robot.PELVIS_BODY)
        self._g = float(np.linalg.norm(plant.gravity_field().gravity_vector())) or GRAVITY
        nx = plant.num_positions() + plant.num_velocities()
        self._state_port = self.DeclareVectorInputPort("plant_state", nx)
        # functions of the plant state only: not recomputed when just the time changes
        x_only = {self._state_port.ticket()}
        for name, size, calc in (("com_state", 6, self._calc_com),
                                 ("centroidal_angular_momentum", 3, self._calc_h),
                                 ("dcm", 3, self._calc_dcm),
                                 ("contact_state", 2, self._calc_contact),
                                 ("pelvis_pose", 7, self._calc_pelvis),
                                 ("sole_positions", 6, self._calc_soles)):
            self.DeclareVectorOutputPort(name, size, calc, prerequisites_of_calc=x_only)
        self._cached_x = None

    # -- helpers -------------------------------------------------------------
    def _update(self, context):
        # the six outputs share one plant context, set when the state changes
        x = self._state_port.Eval(context)
        key = x.tobytes()
        if key != self._cached_x:
            self._plant.SetPositionsAndVelocities(self._ctx, x)
            self._cached_x = key
        return self._ctx

    def com(self, ctx):
        p = self._plant
        return (p.CalcCenterOfMassPositionInWorld(ctx),
                p.CalcCenterOfMassTranslationalVelocityInWorld(ctx))

    # -- outputs -------------------------------------------------------------
    def _calc_com(self, context, output: BasicVector):
        c, cd = self.com(self._update(context))
        output.SetFromVector(np.concatenate([c, cd]))

    def _calc_h(self, context, output):
        ctx = self._update(context)
        c = self._plant.CalcCenterOfMassPositionInWorld(ctx)
        L = self._plant.CalcSpatialMomentumInWorldAboutPoint(ctx, c).rotational()
        output.SetFromVector(np.asarray(L))

    def _calc_dcm(self, context, output):
        c, cd = self.com(self._update(context))
        omega = np.sqrt(self._g / max(c[2] - self._ground, 1e-3))
        output.SetFromVector(c + cd / omega)

    def _calc_contact(self, context, output):
        ctx = self._update(context)
        out = np.zeros(2)
        for i, frame in enumerate(self._feet):
            p = self._plant.CalcPointsPositions(ctx, frame, self._corners,
                                                self._plant.world_frame())
            out[i] = 1.0 if np.min(p[2]) - self._ground < self._threshold else 0.0
        output.SetFromVector(out)

    def _calc_pelvis(self, context, output):
        ctx = self._update(context)
        X = self._plant.EvalBodyPoseInWorld(ctx, self._pelvis)
        output.SetFromVector(np.concatenate([X.translation(),
                                             X.rotation().ToQuaternion().wxyz()]))

    def _calc_soles(self, context, output):
        ctx = self._update(context)
        output.SetFromVector(np.concatenate(
            [f.CalcPoseInWorld(ctx).translation() for f in self._feet]))
