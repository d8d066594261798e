"""The nominal standing posture of a described robot (``standing`` of its description).

Both soles flat on z = 0, centred at (feet_x, +-stance_width / 2), the base body
upright, the CoM at a requested height above the feet centre. Two methods:

* ``sagittal`` (:func:`sagittal_posture`): legs whose hip pitch, knee and ankle pitch
  axes are parallel (a planar chain thigh - shank - ankle above the sole, the other leg
  joints at 0, the feet under the hips). The analytic two-link IK gives the leg angles
  for a pelvis position; the pelvis height and x are iterated (the CoM moves almost
  rigidly with the pelvis) until the CoM is at the requested point. Angle convention:
  positive pitch rotates about +y, positive knee is flexion.
* ``ik`` (:func:`ik_posture`): Drake's InverseKinematics on the whole model: sole
  positions and orientations and the base orientation as equalities, the CoM as an
  equality, the torso and arm joints at ``standing.nominal`` (the legs alone set the
  height), the knee bent at least ``standing.min_knee``, the joint limits, and a
  quadratic cost to ``standing.nominal`` (for legs with more joints than the sole pose
  needs); solved from the nominal posture every time, so a posture depends only on its
  height. Any leg geometry.

Both raise :class:`PostureError` (a ValueError) when no posture puts both soles flat
with the CoM at the height: the knees would have to straighten, or the IK fails.
"""
from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform


class PostureError(ValueError):
    """No standing posture at the requested CoM height."""


def leg_ik_sagittal(dx: float, dz: float, thigh: float, shank: float):
    """Hip-pitch, knee, ankle-pitch for a flat foot with an upright pelvis.

    (dx, dz) is the ankle position minus the hip position (dz < 0), in the
    sagittal plane. Positive pitch rotates about +y (a positive hip pitch swings
    the leg backwards, positive knee is flexion). Returns (q_hip, q_knee, q_ankle).
    """
    l1, l2 = thigh, shank
    d2 = dx * dx + dz * dz
    c = np.clip((d2 - l1 * l1 - l2 * l2) / (2 * l1 * l2), -1.0, 1.0)
    q_knee = float(np.arccos(c))
    phi = np.arctan2(-dx, -dz)  # direction of the hip->ankle vector from -z
    beta = np.arctan2(l2 * np.sin(q_knee), l1 + l2 * np.cos(q_knee))
    q_hip = float(phi - beta)
    return q_hip, q_knee, -(q_hip + q_knee)


def _joint(plant, name, model_instance):
    return plant.GetJointByName(name) if model_instance is None else \
        plant.GetJointByName(name, model_instance)


def _body(plant, name, model_instance):
    return plant.GetBodyByName(name) if model_instance is None else \
        plant.GetBodyByName(name, model_instance)


def nominal_values(d) -> dict:
    """Every actuated joint's nominal angle (``standing.nominal``; 0 if not listed)."""
    values = {n: 0.0 for n in d.actuated_joints()}
    values.update({jv.name: float(jv.value) for jv in d.standing.nominal})
    return values


def _set_sagittal(d, plant, context, pelvis_xz, model_instance):
    st, legs = d.standing, d.joints.legs
    x_p, z_p = pelvis_xz
    plant.SetFreeBodyPose(context, _body(plant, d.base_body, model_instance),
                          RigidTransform([x_p, 0.0, z_p]))
    # the ankle is ankle_height above the sole; feet at x = 0
    q_h, q_k, q_a = leg_ik_sagittal(0.0 - x_p, st.ankle_height - z_p, st.thigh, st.shank)
    values = nominal_values(d)
    for leg in (legs.left, legs.right):
        for i, n in enumerate(leg):
            values[n] = {legs.hip_pitch: q_h, legs.knee: q_k, legs.ankle_pitch: q_a}.get(i, 0.0)
    for n, val in values.items():
        _joint(plant, n, model_instance).set_angle(context, val)


def sagittal_posture(d, plant, context, com_height: float, model_instance=None,
                     feet_x: float = 0.0) -> None:
    """Set ``context`` to the ``sagittal`` standing posture (see the module docstring)."""
    st = d.standing
    x_p, z_p = 0.0, com_height + 0.04
    z_max = st.thigh + st.shank + st.ankle_height - 1e-6
    for _ in range(30):
        _set_sagittal(d, plant, context, (x_p, min(z_p, z_max)), model_instance)
        com = plant.CalcCenterOfMassPositionInWorld(context)
        err_x, err_z = com[0] - 0.0, com[2] - com_height
        if abs(err_x) < 1e-9 and abs(err_z) < 1e-9:
            break
        # the CoM moves almost rigidly with the pelvis: unit-gain fixed point
        x_p -= err_x
        z_p -= err_z
    if z_p > z_max:
        raise PostureError(f"com_height {com_height} not reachable with bent knees")
    _set_sagittal(d, plant, context, (x_p + feet_x, z_p), model_instance)


class IkPostures:
    """``ik`` postures of one robot on its own kinematic plant (a cache: the postures
    are pure functions of the description and the height, solved once each)."""

    def __init__(self, robot):
        from pydrake.multibody.plant import MultibodyPlant
        self._robot = robot
        d = robot.description
        plant = MultibodyPlant(0.0)
        robot.add_to(plant)
        plant.Finalize()
        self.plant = plant
        self._context = plant.CreateDefaultContext()
        self._cache = {}
        values = nominal_values(d)
        self._joints = [plant.GetJointByName(n) for n in d.actuated_joints()]
        ctx = self._context
        for j in self._joints:
            j.set_angle(ctx, values[j.name()])
        base = plant.GetBodyByName(d.base_body)
        plant.SetFreeBodyPose(ctx, base, RigidTransform())
        soles = [f.CalcPoseInWorld(ctx).translation() for f in robot.sole_frames(plant)]
        com = plant.CalcCenterOfMassPositionInWorld(ctx)
        # the initial guess: nominal joints, soles near the ground, CoM above x = 0
        z0 = -0.5 * (soles[0][2] + soles[1][2])
        plant.SetFreeBodyPose(ctx, base, RigidTransform([-com[0], 0.0, z0]))
        self._q_nominal = plant.GetPositions(ctx).copy()
        self._base_q = base.floating_positions_start()

    def solve(self, com_height: float) -> tuple[np.ndarray, np.ndarray]:
        """(base position, joint angles in actuator order) of the posture at
        ``com_height``, with the feet centred at x = 0; PostureError if there is none."""
        key = round(float(com_height), 9)
        hit = self._cache.get(key)
        if hit is None:
            try:
                hit = self._solve(key)
            except PostureError as e:
                hit = e
            self._cache[key] = hit
        if isinstance(hit, PostureError):
            raise hit
        return hit[0].copy(), hit[1].copy()

    def _solve(self, h: float):
        from pydrake.multibody.inverse_kinematics import (ComPositionConstraint,
                                                          InverseKinematics)
        from pydrake.solvers import Solve
        d = self._robot.description
        st, legs = d.standing, d.joints.legs
        plant = self.plant
        world = plant.world_frame()
        ik = InverseKinematics(plant, with_joint_limits=True)
        prog, q = ik.prog(), ik.q()
        # base upright, yaw 0: its quaternion is the identity (x, y, z bounded to 0, w > 0;
        # w = 1 by the unit-norm constraint InverseKinematics adds, not bounded twice)
        b = self._base_q
        prog.AddBoundingBoxConstraint([0.5, 0.0, 0.0, 0.0], [1.5, 0.0, 0.0, 0.0], q[b:b + 4])
        # each sole's pose by 6 independent equalities: its origin, the y and z of a point
        # on its x axis and the z of a point on its y axis (an orientation constraint of
        # angle 0 has no gradient at its solution)
        y = 0.5 * st.stance_width
        hx, hy = 0.5 * d.sole.length, 0.5 * d.sole.width
        inf = np.inf
        for frame, side in zip(self._robot.sole_frames(plant), (1.0, -1.0)):
            p = np.array([0.0, side * y, 0.0])
            ik.AddPositionConstraint(frame, np.zeros(3), world, p, p)
            ik.AddPositionConstraint(frame, [hx, 0.0, 0.0], world, [-inf, side * y, 0.0],
                                     [inf, side * y, 0.0])
            ik.AddPositionConstraint(frame, [0.0, hy, 0.0], world, [-inf, -inf, 0.0],
                                     [inf, inf, 0.0])
        r = prog.NewContinuousVariables(3, "com")
        prog.AddConstraint(ComPositionConstraint(plant, None, world, ik.context()),
                           np.concatenate([q, r]))
        target = np.array([0.0, 0.0, h])
        prog.AddBoundingBoxConstraint(target, target, r)
        for leg in (legs.left, legs.right):
            j = plant.GetJointByName(leg[legs.knee])
            i = j.position_start()
            lo, hi = j.position_lower_limits()[0], j.position_upper_limits()[0]
            if legs.knee_flexion > 0:
                prog.AddBoundingBoxConstraint(max(lo, st.min_knee), hi, q[i])
            else:
                prog.AddBoundingBoxConstraint(lo, min(hi, -st.min_knee), q[i])
        # the torso and the arms at their nominal angles: the legs alone set the height
        # (else a CoM the legs cannot reach is met by raising the arms)
        legs_set = set(legs.left) | set(legs.right)
        for j in self._joints:
            if j.name() not in legs_set:
                i = j.position_start()
                prog.AddBoundingBoxConstraint(self._q_nominal[i], self._q_nominal[i], q[i])
        idx = np.array([j.position_start() for j in self._joints])
        prog.AddQuadraticErrorCost(np.eye(len(idx)), self._q_nominal[idx], q[idx])
        guess = self._q_nominal.copy()
        guess[self._base_q + 6] += h - self._com_z(guess)
        result = Solve(prog, np.concatenate([guess, target]), _solver_options())
        # a point SNOPT cannot improve further (its optimality test) is a posture when every
        # constraint holds: the soles' and the CoM's equalities leave the cost little to do
        feasible = result.is_success() or prog.CheckSatisfied(
            prog.GetAllConstraints(), result.GetSolution(), 1e-7)
        if not feasible:
            raise PostureError(f"InverseKinematics found no posture with both soles flat "
                               f"{st.stance_width:g} m apart and the CoM at {h:g} m "
                               f"({result.get_solution_result().name})")
        qs = result.GetSolution(q)
        quat = qs[self._base_q:self._base_q + 4]
        qs[self._base_q:self._base_q + 4] = quat / np.linalg.norm(quat)
        ctx = self._context
        plant.SetPositions(ctx, qs)
        err = self._residual(ctx, h)
        if err > st.tolerance:
            raise PostureError(f"InverseKinematics left a sole or the CoM {err:.2g} m off "
                               f"(standing.tolerance {st.tolerance:g}) at the CoM height "
                               f"{h:g} m")
        base_p = qs[self._base_q + 4:self._base_q + 7].copy()
        return base_p, np.array([j.get_angle(ctx) for j in self._joints])

    def _com_z(self, q) -> float:
        self.plant.SetPositions(self._context, q)
        return float(self.plant.CalcCenterOfMassPositionInWorld(self._context)[2])

    def _residual(self, ctx, h: float) -> float:
        """Largest error of the posture's soles (position, and the corner heights for
        flatness) and CoM [m]."""
        d = self._robot.description
        plant = self.plant
        y = 0.5 * d.standing.stance_width
        err = 0.0
        for frame, side in zip(self._robot.sole_frames(plant), (1.0, -1.0)):
            X = frame.CalcPoseInWorld(ctx)
            err = max(err, np.abs(X.translation() - [0.0, side * y, 0.0]).max())
            pts = plant.CalcPointsPositions(ctx, frame, self._robot.contact_points(),
                                            plant.world_frame())
            err = max(err, np.abs(pts[2]).max())
        com = plant.CalcCenterOfMassPositionInWorld(ctx)
        return max(err, float(np.abs(com - [0.0, 0.0, h]).max()))


def _solver_options():
    """Tight feasibility for the IK (its equalities are the soles' and the CoM's
    positions, which a standing start needs to well below a millimetre)."""
    from pydrake.solvers import IpoptSolver, SnoptSolver, SolverOptions
    o = SolverOptions()
    o.SetOption(SnoptSolver.id(), "Major feasibility tolerance", 1e-10)
    o.SetOption(SnoptSolver.id(), "Major optimality tolerance", 1e-7)
    o.SetOption(IpoptSolver.id(), "tol", 1e-10)
    o.SetOption(IpoptSolver.id(), "constr_viol_tol", 1e-10)
    return o


def ik_posture(robot, plant, context, com_height: float, model_instance=None,
               feet_x: float = 0.0) -> None:
    """Set ``context`` to the ``ik`` standing posture of ``robot`` (see the module
    docstring), solved on the robot's own kinematic plant and copied by joint name."""
    base_p, q = robot.ik_postures().solve(com_height)
    d = robot.description
    plant.SetFreeBodyPose(context, _body(plant, d.base_body, model_instance),
                          RigidTransform(base_p + [feet_x, 0.0, 0.0]))
    for n, val in zip(d.actuated_joints(), q):
        _joint(plant, n, model_instance).set_angle(context, float(val))
