"""The upper body's centroidal angular-momentum budget, computed from the model.

The MPC bounds the centroidal Hdot and H per horizontal axis (the CMP modulation of the
paper's eq. 7 is ``[Hdot_y, -Hdot_x] / (m (g + zdd))``); on the multibody robot that
momentum comes from accelerating the torso and the arms. At the standing posture (at
``standing.max_com_height``), for each torso or arm joint j whose axis is within 45 deg
of the world axis e (x or y), with I_j the inertia of everything the joint moves about
its axis, tau_j its torque limit, v_j its velocity limit and D_j the smaller of the two
ranges from the posture to its limits, and the share ``f = upper_body.fraction``:

* Hdot_j = f tau_j |a_j . e|;
* H_j = min(I_j v_j, sqrt(I_j f tau_j f D_j)) |a_j . e|: the peak momentum of a
  bang-bang swing (accelerate at f tau_j / I_j through half of f D_j, brake through the
  other half), or of the velocity limit.

Momenta of nested joints add (an arm swinging on a turning torso), torques do not (the
torso joint carries the arm's reaction): per axis the budget is sum H_j over the aligned
joints and sum Hdot_j over the aligned joints with no aligned joint between them and
the base. The MPC's single bound per axis is the smaller axis's.
"""
from __future__ import annotations

import numpy as np

#: |a . e| at or above this counts a joint for the world axis e (45 deg)
_ALIGNED = np.cos(np.radians(45.0))


def upper_body_budget(robot) -> dict:
    """``{"hdot_max": N.m, "h_max": N.m.s, "axes": {"x": (hdot, h), "y": (hdot, h)}}``
    of ``robot`` (a :class:`~drake_dcm.robots.robot.Robot`), computed as the module
    docstring says."""
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.multibody.tree import JointIndex
    d = robot.description
    f = d.upper_body.fraction
    plant = MultibodyPlant(0.0)
    robot.add_to(plant)
    plant.Finalize()
    ctx = plant.CreateDefaultContext()
    robot.standing_posture(plant, ctx, com_height=d.standing.max_com_height)
    upper = [plant.GetJointByName(n) for n in (*d.joints.torso, *d.joints.arms)]
    efforts = {plant.get_joint_actuator(i).joint().name(): plant.get_joint_actuator(i)
               .effort_limit() for i in plant.GetJointActuatorIndices()}
    rows = []
    for j in upper:
        if j.num_velocities() != 1 or not hasattr(j, "revolute_axis"):
            continue
        F = j.frame_on_child()
        X_WF = F.CalcPoseInWorld(ctx)
        a_F = np.asarray(j.revolute_axis())
        a_W = X_WF.rotation().multiply(a_F)
        moved = plant.GetBodiesKinematicallyAffectedBy([JointIndex(j.index())])
        I_F = plant.CalcSpatialInertia(ctx, F, list(moved)).CalcRotationalInertia() \
            .CopyToFullMatrix3()
        inertia = float(a_F @ I_F @ a_F)
        q0 = j.get_angle(ctx)
        lo, hi = j.position_lower_limits()[0], j.position_upper_limits()[0]
        span = min(hi - q0, q0 - lo) if np.isfinite(lo) and np.isfinite(hi) else np.pi
        tau = efforts.get(j.name(), 0.0)
        tau = tau if np.isfinite(tau) else 0.0
        v = j.velocity_upper_limits()[0]
        v = v if np.isfinite(v) else np.inf
        h = min(inertia * v, float(np.sqrt(max(inertia * f * tau * f * span, 0.0))))
        rows.append((j, a_W, f * tau, h, moved))
    axes = {}
    for name, e in (("x", np.array([1.0, 0.0, 0.0])), ("y", np.array([0.0, 1.0, 0.0]))):
        aligned = [r for r in rows if abs(r[1] @ e) >= _ALIGNED]
        h_sum = sum(r[3] * abs(r[1] @ e) for r in aligned)
        # a joint moved by another aligned joint adds no torque of its own
        hdot_sum = sum(r[2] * abs(r[1] @ e) for r in aligned
                       if not any(r[0].child_body().index() in o[4] and o is not r
                                  for o in aligned))
        axes[name] = (float(hdot_sum), float(h_sum))
    return dict(hdot_max=min(a[0] for a in axes.values()),
                h_max=min(a[1] for a in axes.values()), axes=axes)
