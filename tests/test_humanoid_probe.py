"""HumanoidProbe alone on a standing robot (PD hold on the ground): CoP between the feet,
weight on the ground, both feet in contact, the push's moment, the WBC's commanded Hdot;
and in flight (no contact) the CoM's ground point."""
import numpy as np
import pytest
from pydrake.multibody.plant import (AddMultibodyPlantSceneGraph, ContactResults,
                                     DiscreteContactApproximation)
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_dcm.robots import add_ground, load_robot
from drake_dcm.systems.humanoid_probe import PROBE_SIZE, HumanoidProbe

robot = load_robot()     # the shipped humanoid

G = 9.81


@pytest.fixture(scope="module")
def standing():
    """A robot standing 1.5 s under a PD hold, and the contact results at its end."""
    b = DiagramBuilder()
    plant, sg = AddMultibodyPlantSceneGraph(b, 1e-3)
    plant.set_discrete_contact_approximation(DiscreteContactApproximation.kSap)
    model = robot.add_to(plant)
    add_ground(plant, scene_graph=sg)
    robot.set_pd_gains(plant)
    plant.Finalize()
    ctx0 = plant.CreateDefaultContext()
    q = robot.standing_posture(plant, ctx0)
    src = b.AddSystem(ConstantVectorSource(np.concatenate([q, np.zeros(robot.num_joints)])))
    b.Connect(src.get_output_port(), plant.get_desired_state_input_port(model))
    zero = b.AddSystem(ConstantVectorSource(np.zeros(robot.num_joints)))
    b.Connect(zero.get_output_port(), plant.get_actuation_input_port(model))
    d = b.Build()
    sim = Simulator(d)
    pctx = plant.GetMyMutableContextFromRoot(sim.get_mutable_context())
    robot.standing_posture(plant, pctx)
    sim.AdvanceTo(1.5)
    x = plant.GetPositionsAndVelocities(pctx)
    cr = plant.get_contact_results_output_port().Eval(pctx)
    return plant, x, cr


def _probe(plant, x, cr, push=np.zeros(3), qp=np.zeros(24), **kw):
    probe = HumanoidProbe(plant, **kw)
    ctx = probe.CreateDefaultContext()
    probe.GetInputPort("plant_state").FixValue(ctx, x)
    probe.GetInputPort("contact_results").FixValue(ctx, cr)
    probe.GetInputPort("push_force").FixValue(ctx, np.asarray(push, dtype=float))
    probe.GetInputPort("qp_contact_forces").FixValue(ctx, np.asarray(qp, dtype=float))
    out = np.array(probe.GetOutputPort("probe").Eval(ctx))
    assert out.shape == (PROBE_SIZE,)
    return out


def test_standing_robot(standing):
    plant, x, cr = standing
    out = _probe(plant, x, cr)
    pc = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(pc, x)
    c = plant.CalcCenterOfMassPositionInWorld(pc)
    m = plant.CalcTotalMass(pc)
    np.testing.assert_allclose(out[0:3], c, atol=1e-12)
    assert np.linalg.norm(out[3:6]) < 0.02                     # at rest
    # the weight is on the ground, shared by both feet
    assert abs(out[24] - m * G) < 0.03 * m * G, out[24]
    np.testing.assert_array_equal(out[22:24], [1.0, 1.0])
    # the CoP lies between the feet, near the CoM's ground point (almost static)
    lf, rf = out[16:19], out[19:22]
    cop, cmp, hdot = out[9:11], out[11:13], out[13:16]
    assert rf[1] < cop[1] < lf[1]
    assert abs(cop[0] - lf[0]) < robot.description.sole.length / 2
    np.testing.assert_allclose(cop, c[:2], atol=0.01)
    # eq. 7: the CMP is off the CoP by [Hdot_y, -Hdot_x] / F_z (contact points at z ~ 0)
    np.testing.assert_allclose(cmp - cop, np.array([hdot[1], -hdot[0]]) / out[24], atol=1e-4)
    # little moment about the CoM, upright pelvis and torso at the standing height
    assert np.linalg.norm(out[13:16]) < 0.05 * m * G * 0.1
    assert out[26] < 0.05 and out[27] < 0.05                   # within 3 degrees
    X = plant.GetBodyByName(robot.base_body_name).EvalPoseInWorld(pc)
    assert out[25] == pytest.approx(X.translation()[2])
    np.testing.assert_array_equal(out[28:31], 0.0)              # no QP forces given


def test_push_adds_its_moment_about_the_com(standing):
    """A forward push at the torso's CoM, above the CoM, pitches the robot forward:
    the measured Hdot_y rises by (p_torso - c)_z F_x."""
    plant, x, cr = standing
    F = np.array([100.0, 0.0, 0.0])
    d = _probe(plant, x, cr, push=F)[13:16] - _probe(plant, x, cr)[13:16]
    pc = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(pc, x)
    torso = plant.GetBodyByName(robot.torso_body_name)
    r = torso.EvalPoseInWorld(pc).multiply(torso.default_com()) \
        - plant.CalcCenterOfMassPositionInWorld(pc)
    np.testing.assert_allclose(d, np.cross(r, F), atol=1e-9)
    assert d[1] > 10.0


def test_commanded_hdot_of_the_qp_forces(standing):
    """100 N up at each left-foot QP corner: Hdot = sum (p_i - c) x f_i, i.e.
    (4 (y_l - c_y) 100, -4 (x_l - c_x) 100, 0) for the sole-centred corners."""
    plant, x, cr = standing
    qp = np.zeros(24)
    qp[2:12:3] = 100.0
    out = _probe(plant, x, cr, qp=qp)
    c, lf = out[0:3], out[16:19]
    np.testing.assert_allclose(out[28:31], [400.0 * (lf[1] - c[1]), -400.0 * (lf[0] - c[0]), 0.0],
                               atol=0.5)
    assert out[28] > 30.0          # the left foot is 0.1 m left of the CoM


def test_thresholds_and_flight(standing):
    plant, x, cr = standing
    # a contact-force threshold above the weight: no foot counts as in contact
    out = _probe(plant, x, cr, contact_force=1e4)
    np.testing.assert_array_equal(out[22:24], [0.0, 0.0])
    # no contact at all: the CoP and CMP are the CoM's ground point, nothing is NaN
    out = _probe(plant, x, ContactResults())
    assert np.all(np.isfinite(out))
    assert out[24] == 0.0
    np.testing.assert_array_equal(out[9:11], out[0:2])
    np.testing.assert_array_equal(out[11:13], out[0:2])
    # a total normal force below cop_force counts as flight as well
    out = _probe(plant, x, cr, cop_force=1e5)
    np.testing.assert_array_equal(out[9:11], out[0:2])
