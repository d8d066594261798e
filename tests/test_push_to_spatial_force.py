"""PushToSpatialForce alone: the spatial force's body, point and value, and its effect
on a free-floating humanoid (the linear momentum rate is the force)."""
import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_dcm.robots import load_robot
from drake_dcm.systems.push_to_spatial_force import PushToSpatialForce

robot = load_robot()     # the shipped humanoid


@pytest.fixture(scope="module")
def plant():
    p = MultibodyPlant(0.0)
    robot.add_to(p)
    p.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    p.Finalize()
    return p


def _out(sys, force):
    ctx = sys.CreateDefaultContext()
    sys.get_input_port().FixValue(ctx, np.asarray(force, dtype=float))
    return sys.get_output_port().Eval(ctx)


def test_body_point_and_value(plant):
    torso = plant.GetBodyByName(robot.torso_body_name)
    sys = PushToSpatialForce(plant, torso)
    forces = _out(sys, [250.0, -30.0, 5.0])
    assert len(forces) == 1
    f = forces[0]
    assert f.body_index == torso.index()
    np.testing.assert_array_equal(f.p_BoBq_B, torso.default_com())
    np.testing.assert_array_equal(f.F_Bq_W.translational(), [250.0, -30.0, 5.0])
    np.testing.assert_array_equal(f.F_Bq_W.rotational(), 0.0)
    # zero force: a zero wrench; a non-finite entry is applied as zero
    np.testing.assert_array_equal(_out(sys, np.zeros(3))[0].F_Bq_W.translational(), 0.0)
    np.testing.assert_array_equal(_out(sys, [np.nan, 10.0, np.inf])[0].F_Bq_W.translational(),
                                  [0.0, 10.0, 0.0])


def _pushed_momentum_rate(at_com: bool, F):
    """(Hdot about the CoM, CoM acceleration) of the robot at rest, without gravity or
    contact, pushed by F on its torso body (at the torso's CoM, or through the robot's)."""
    b = DiagramBuilder()
    p = MultibodyPlant(0.0)
    robot.add_to(p)
    p.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    p.Finalize()
    p = b.AddSystem(p)
    torso = p.GetBodyByName(robot.torso_body_name)
    push = b.AddSystem(PushToSpatialForce(p, torso, at_com=at_com))
    src = b.AddSystem(ConstantVectorSource(np.asarray(F, float)))
    b.Connect(src.get_output_port(), push.GetInputPort("force"))
    if at_com:
        b.Connect(p.get_state_output_port(), push.GetInputPort("plant_state"))
    b.Connect(push.get_output_port(), p.get_applied_spatial_force_input_port())
    zero = b.AddSystem(ConstantVectorSource(np.zeros(p.num_actuators())))
    b.Connect(zero.get_output_port(), p.get_actuation_input_port())
    d = b.Build()
    ctx = d.CreateDefaultContext()
    pctx = p.GetMyMutableContextFromRoot(ctx)
    robot.standing_posture(p, pctx)
    # the torso pitched forward and the base moved: the torso's CoM is then well away
    # from the robot's, ahead of it and above it
    torso_pitch = p.GetJointByName(robot.torso_joints[1])
    torso_pitch.set_angle(pctx, 0.4)
    q = p.GetPositions(pctx)
    q[4:7] += [0.3, -0.2, 0.05]
    p.SetPositions(pctx, q)
    vdot = d.EvalTimeDerivatives(ctx).get_generalized_velocity().CopyToVector()
    # at v = 0 the momentum's rate is the momentum of the velocities vdot (H = A(q) v)
    tmp = p.CreateDefaultContext()
    p.SetPositions(tmp, q)
    p.SetVelocities(tmp, vdot)
    c = p.CalcCenterOfMassPositionInWorld(tmp)
    h = p.CalcSpatialMomentumInWorldAboutPoint(tmp, c)
    return h.rotational(), h.translational() / p.CalcTotalMass(tmp)


def test_a_push_through_the_com_gives_no_angular_momentum():
    """``push.point: com``: the robot's CoM accelerates at F / m, as at the torso, but
    its centroidal angular momentum stays 0; at the torso's CoM the same push turns it."""
    F = np.array([300.0, -150.0, 0.0])
    hdot_com, acc_com = _pushed_momentum_rate(True, F)
    hdot_torso, acc_torso = _pushed_momentum_rate(False, F)
    np.testing.assert_allclose(acc_com, acc_torso, rtol=1e-9, atol=1e-9)
    assert np.linalg.norm(hdot_torso) > 10.0        # N.m: the torso's CoM is > 3 cm off
    assert np.linalg.norm(hdot_com) < 1e-6 * np.linalg.norm(hdot_torso)


def test_a_push_through_the_com_is_placed_from_the_state_and_zero_is_no_push(plant):
    torso = plant.GetBodyByName(robot.torso_body_name)
    sys = PushToSpatialForce(plant, torso, at_com=True)
    ctx = sys.CreateDefaultContext()
    pctx = plant.CreateDefaultContext()
    robot.standing_posture(plant, pctx)
    x = plant.GetPositionsAndVelocities(pctx)
    sys.GetInputPort("plant_state").FixValue(ctx, x)
    sys.GetInputPort("force").FixValue(ctx, [0.0, 80.0, 0.0])
    f = sys.get_output_port().Eval(ctx)[0]
    X_WB = torso.EvalPoseInWorld(pctx)
    np.testing.assert_allclose(X_WB.multiply(f.p_BoBq_B),
                               plant.CalcCenterOfMassPositionInWorld(pctx), atol=1e-12)
    np.testing.assert_array_equal(f.F_Bq_W.translational(), [0.0, 80.0, 0.0])
    # no force: the default point, and the state is not read (a NaN state is harmless)
    sys.GetInputPort("plant_state").FixValue(ctx, np.full(x.size, np.nan))
    sys.GetInputPort("force").FixValue(ctx, np.zeros(3))
    np.testing.assert_array_equal(sys.get_output_port().Eval(ctx)[0].F_Bq_W.translational(), 0.0)
    # a non-finite state under a push: no NaN leaves, the push is dropped
    sys.GetInputPort("force").FixValue(ctx, [50.0, 0.0, 0.0])
    f = sys.get_output_port().Eval(ctx)[0]
    assert np.all(np.isfinite(f.p_BoBq_B)) and np.all(np.isfinite(f.F_Bq_W.translational()))


def test_the_plant_gains_momentum_at_the_rate_of_the_force(plant):
    """Without gravity or contact, the robot at rest pushed at the torso's CoM: the
    CoM accelerates at F / m."""
    F = np.array([120.0, 40.0, 0.0])
    _, a_com = _pushed_momentum_rate(False, F)
    m = plant.CalcTotalMass(plant.CreateDefaultContext())
    np.testing.assert_allclose(a_com, F / m, rtol=1e-9, atol=1e-9)
