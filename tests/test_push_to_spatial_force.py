"""PushToSpatialForce alone: the spatial force's body, point and value, and its effect
on a free-floating humanoid (the linear momentum rate is the force)."""
import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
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


def test_the_plant_gains_momentum_at_the_rate_of_the_force():
    """Without gravity or contact, the robot at rest pushed at the torso's CoM: the
    CoM accelerates at F / m."""
    b = DiagramBuilder()
    p = MultibodyPlant(0.0)        # a plant of its own: a system belongs to one diagram
    robot.add_to(p)
    p.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    p.Finalize()
    p = b.AddSystem(p)
    torso = p.GetBodyByName(robot.torso_body_name)
    push = b.AddSystem(PushToSpatialForce(p, torso))
    F = np.array([120.0, 40.0, 0.0])
    src = b.AddSystem(ConstantVectorSource(F))
    b.Connect(src.get_output_port(), push.get_input_port())
    b.Connect(push.get_output_port(), p.get_applied_spatial_force_input_port())
    zero = b.AddSystem(ConstantVectorSource(np.zeros(p.num_actuators())))
    b.Connect(zero.get_output_port(), p.get_actuation_input_port())
    d = b.Build()
    ctx = d.CreateDefaultContext()
    pctx = p.GetMyMutableContextFromRoot(ctx)
    robot.standing_posture(p, pctx)
    vdot = d.EvalTimeDerivatives(ctx).get_generalized_velocity().CopyToVector()
    Jcom = p.CalcJacobianCenterOfMassTranslationalVelocity(
        pctx, JacobianWrtVariable.kV, p.world_frame(), p.world_frame())
    a_com = Jcom @ vdot          # v = 0: no bias acceleration
    np.testing.assert_allclose(a_com, F / p.CalcTotalMass(pctx), rtol=1e-9, atol=1e-9)
