"""HumanoidProbe: what the plant measures, for the humanoid's log."""
from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from drake_dcm.robots import load_robot

#: size of the ``probe`` output (layout: :class:`HumanoidProbe`)
PROBE_SIZE = 31


class HumanoidProbe(LeafSystem):
    """Measured quantities for the log, from the plant state and contact results.

    .. pydrake_system::

        name: HumanoidProbe
        input_ports:
        - plant_state
        - contact_results
        - push_force
        - qp_contact_forces
        output_ports:
        - probe

    Inputs ``plant_state`` (nq + nv), ``contact_results`` (abstract ContactResults of
    the plant's point contacts), ``push_force`` (3, world, applied at the torso's
    CoM), ``qp_contact_forces`` (24, the WholeBodyController's corner forces).
    Output ``probe`` (:data:`PROBE_SIZE`):

    ====== ===================================================================
    0:3    CoM c
    3:6    CoM velocity
    6:9    centroidal angular momentum L (about the CoM)
    9:11   CoP: ``sum f_z p_xy / sum f_z`` of the contact forces
    11:13  CMP: where the line through the CoM along the contact force F meets the
           ground z = 0 (the paper's definition with eq. 6), ``c_xy - F_xy c_z / F_z``
    13:16  measured Hdot: moment of the contact forces and the push about the CoM
    16:19  left sole position
    19:22  right sole position
    22:24  left / right foot in contact (normal force above ``contact_force``)
    24     total normal force
    25     pelvis height
    26     torso tilt from vertical [rad]
    27     pelvis tilt from vertical [rad]
    28:31  the WBC's commanded Hdot: its QP corner forces about the CoM
    ====== ===================================================================

    With less than ``cop_force`` of total normal force (flight) the CoP and the CMP
    are the CoM's ground point. The plant context is a scratch workspace, written
    from the inputs at each evaluation.

    Args:
      plant: the finalized MultibodyPlant of the robot.
      qp_corners: 3x4 contact points of the WBC's forces in a sole frame (None:
        the sole corners).
      contact_force: ``humanoid.sensing.log_contact_force`` [N].
      cop_force: ``humanoid.sensing.log_cop_force`` [N].
      robot: the :class:`~drake_dcm.robots.robot.Robot` in ``plant`` (sole frames, foot,
        base and torso bodies); None: the shipped humanoid.
    """

    def __init__(self, plant, qp_corners=None, contact_force: float = 5.0,
                 cop_force: float = 1.0, robot=None):
        super().__init__()
        self._plant = plant
        self._ctx = plant.CreateDefaultContext()
        self._contact_force, self._cop_force = float(contact_force), float(cop_force)
        robot = robot if robot is not None else load_robot()
        self._feet = robot.sole_frames(plant)
        self._foot_bodies = [b.index() for b in robot.foot_bodies(plant)]
        self._pelvis = robot.base_body(plant)
        self._torso = robot.torso_body(plant)
        self._world = plant.world_body().index()
        nx = plant.num_positions() + plant.num_velocities()
        self._x = self.DeclareVectorInputPort("plant_state", nx)
        self._cr = self.DeclareAbstractInputPort("contact_results",
                                                 AbstractValue.Make(plant_contact_results()))
        self._push = self.DeclareVectorInputPort("push_force", 3)
        self._fqp = self.DeclareVectorInputPort("qp_contact_forces", 24)
        self._corners = robot.contact_points() if qp_corners is None else \
            np.asarray(qp_corners)
        self.DeclareVectorOutputPort("probe", PROBE_SIZE, self._calc)

    def _calc(self, context, output):
        p, ctx = self._plant, self._ctx
        p.SetPositionsAndVelocities(ctx, self._x.Eval(context))
        c = p.CalcCenterOfMassPositionInWorld(ctx)
        cd = p.CalcCenterOfMassTranslationalVelocityInWorld(ctx)
        L = p.CalcSpatialMomentumInWorldAboutPoint(ctx, c).rotational()
        cr = self._cr.Eval(context)
        n = cr.num_point_pair_contacts()
        fs = np.zeros((n, 3))
        pts = np.zeros((n, 3))
        bodies = np.zeros(n, dtype=int)
        for i in range(n):
            info = cr.point_pair_contact_info(i)
            f = info.contact_force()
            if info.bodyB_index() == self._world:
                fs[i], bodies[i] = -f, int(info.bodyA_index())
            else:
                fs[i], bodies[i] = f, int(info.bodyB_index())
            pts[i] = info.contact_point()
        F = fs.sum(axis=0)
        M = _cross(pts - c, fs).sum(axis=0)
        mz = (fs[:, 2:3] * pts[:, :2]).sum(axis=0)
        fz_foot = np.array([fs[bodies == int(b), 2].sum() for b in self._foot_bodies])
        fpush = np.asarray(self._push.Eval(context))
        ptorso = self._torso.EvalPoseInWorld(ctx).multiply(self._torso.default_com())
        M += _cross(ptorso - c, fpush)
        if F[2] > self._cop_force:
            cop = mz / F[2]
            cmp = c[:2] - F[:2] / F[2] * c[2]
        else:
            cop = cmp = c[:2].copy()
        soles = [f.CalcPoseInWorld(ctx).translation() for f in self._feet]
        Rp = self._pelvis.EvalPoseInWorld(ctx).rotation().matrix()
        Rt = self._torso.EvalPoseInWorld(ctx).rotation().matrix()
        tilt = lambda R: float(np.arccos(np.clip(R[2, 2], -1.0, 1.0)))  # noqa: E731
        out = np.concatenate([c, cd, L, cop, cmp, M, soles[0], soles[1],
                              (fz_foot > self._contact_force).astype(float), [F[2]],
                              [self._pelvis.EvalPoseInWorld(ctx).translation()[2]],
                              [tilt(Rt)], [tilt(Rp)]])
        # the WBC's commanded centroidal Hdot (its QP corner forces about the CoM)
        fq = np.asarray(self._fqp.Eval(context)).reshape(2, 4, 3)
        hq = np.zeros(3)
        for i, fr in enumerate(self._feet):
            pts = p.CalcPointsPositions(ctx, fr, self._corners, p.world_frame()).T
            hq += _cross(pts - c, fq[i]).sum(axis=0)
        output.SetFromVector(np.concatenate([out, hq]))


def _cross(a, b):
    """Row-wise cross product (np.cross is slow for small arrays)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
                     a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


def plant_contact_results():
    from pydrake.multibody.plant import ContactResults
    return ContactResults()
