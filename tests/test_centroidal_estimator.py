"""CentroidalStateEstimator alone, with hand-checkable inputs; its contact threshold."""
import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant

from drake_dcm.robots import load_robot
from drake_dcm.systems.centroidal_estimator import CentroidalStateEstimator

robot = load_robot()     # the shipped humanoid


@pytest.fixture(scope="module")
def setup():
    plant = MultibodyPlant(1e-3)
    robot.add_to(plant)
    plant.Finalize()
    est = CentroidalStateEstimator(plant)
    ctx = plant.CreateDefaultContext()
    robot.standing_posture(plant, ctx, com_height=0.80)
    return plant, est, ctx


def _outputs(est, x):
    c = est.CreateDefaultContext()
    est.get_input_port(0).FixValue(c, x)
    return {name: est.GetOutputPort(name).Eval(c)
            for name in ("com_state", "centroidal_angular_momentum", "contact_state",
                         "dcm", "pelvis_pose")}



def test_standing_static(setup):
    plant, est, ctx = setup
    out = _outputs(est, plant.GetPositionsAndVelocities(ctx))
    np.testing.assert_allclose(out["com_state"][:3], [0, 0, 0.80], atol=1e-6)
    np.testing.assert_allclose(out["com_state"][3:], 0.0, atol=1e-12)
    np.testing.assert_allclose(out["centroidal_angular_momentum"], 0.0, atol=1e-12)
    np.testing.assert_array_equal(out["contact_state"], [1.0, 1.0])
    np.testing.assert_allclose(out["dcm"], out["com_state"][:3], atol=1e-12)
    assert abs(np.linalg.norm(out["pelvis_pose"][3:]) - 1.0) < 1e-12


def test_base_translation(setup):
    plant, est, ctx = setup
    v = np.zeros(plant.num_velocities())
    vb = np.array([0.3, -0.2, 0.1])
    v[3:6] = vb                      # floating base: [w_WB, v_WB] in v
    x = np.concatenate([plant.GetPositions(ctx), v])
    out = _outputs(est, x)
    np.testing.assert_allclose(out["com_state"][3:], vb, atol=1e-12)
    np.testing.assert_allclose(out["centroidal_angular_momentum"], 0.0, atol=1e-10)
    omega = np.sqrt(9.81 / 0.80)
    np.testing.assert_allclose(out["dcm"], out["com_state"][:3] + vb / omega, atol=1e-9)


def test_base_rotation_angular_momentum(setup):
    """Rigid-body yaw rotation of the whole robot about the vertical axis
    through the CoM: L = I_c w (composite inertia about the CoM), computed independently by summing the
    bodies' spatial inertias."""
    plant, est, ctx = setup
    c = plant.CalcCenterOfMassPositionInWorld(ctx)
    wz = 0.7
    # base at p_B, rotating about the axis through c: v_B = w x (p_B - c)
    p_B = plant.GetFreeBodyPose(ctx, plant.GetBodyByName("pelvis")).translation()
    v = np.zeros(plant.num_velocities())
    v[0:3] = [0, 0, wz]
    v[3:6] = np.cross([0, 0, wz], p_B - c)
    out = _outputs(est, np.concatenate([plant.GetPositions(ctx), v]))
    I_c = np.zeros((3, 3))
    for bi in plant.GetBodyIndices(plant.GetModelInstanceByName("humanoid")):
        body = plant.get_body(bi)
        X = body.EvalPoseInWorld(ctx)
        M = body.CalcSpatialInertiaInBodyFrame(ctx)
        M_W = M.ReExpress(X.rotation()).Shift(c - X.translation())
        I_c += M_W.CalcRotationalInertia().CopyToFullMatrix3()
    np.testing.assert_allclose(out["centroidal_angular_momentum"], I_c @ [0, 0, wz],
                               rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(out["com_state"][3:], 0.0, atol=1e-12)


def test_lifted_foot(setup):
    plant, est, ctx = setup
    ctx2 = plant.CreateDefaultContext()
    ctx2.SetTimeStateAndParametersFrom(ctx)
    # bend the left knee more: the left foot leaves the ground
    j = plant.GetJointByName("l_knee")
    j.set_angle(ctx2, j.get_angle(ctx2) + 0.3)
    out = _outputs(est, plant.GetPositionsAndVelocities(ctx2))
    np.testing.assert_array_equal(out["contact_state"], [0.0, 1.0])
    # lift the whole robot by 1 cm: no contact at all
    X = plant.GetFreeBodyPose(ctx, plant.GetBodyByName("pelvis"))
    plant.SetFreeBodyPose(ctx2, plant.GetBodyByName("pelvis"),
                          RigidTransform(X.rotation(), X.translation() + [0, 0, 0.01]))
    j.set_angle(ctx2, j.get_angle(ctx))
    out = _outputs(est, plant.GetPositionsAndVelocities(ctx2))
    np.testing.assert_array_equal(out["contact_state"], [0.0, 0.0])


def test_contact_threshold_and_outputs_of_one_state(setup):
    """The robot lifted 3 mm is in contact under the default 5 mm threshold
    (``humanoid.sensing.contact_height``), not under 2 mm; the soles and the pelvis
    pose follow the lift; the controller subdiagram passes the configured height."""
    plant, est, ctx = setup
    ctx2 = plant.CreateDefaultContext()
    ctx2.SetTimeStateAndParametersFrom(ctx)
    pelvis = plant.GetBodyByName("pelvis")
    X = plant.GetFreeBodyPose(ctx, pelvis)
    plant.SetFreeBodyPose(ctx2, pelvis, RigidTransform(X.rotation(), X.translation() + [0, 0, 0.003]))
    x = plant.GetPositionsAndVelocities(ctx2)
    np.testing.assert_array_equal(_outputs(est, x)["contact_state"], [1.0, 1.0])
    tight = CentroidalStateEstimator(plant, contact_height_threshold=0.002)
    np.testing.assert_array_equal(_outputs(tight, x)["contact_state"], [0.0, 0.0])
    c = est.CreateDefaultContext()
    est.get_input_port(0).FixValue(c, x)
    soles = est.GetOutputPort("sole_positions").Eval(c)
    np.testing.assert_allclose(soles[[2, 5]], 0.003, atol=1e-9)
    half = robot.description.standing.stance_width / 2
    np.testing.assert_allclose(soles[[1, 4]], [half, -half],
                               atol=1e-9)
    pose = est.GetOutputPort("pelvis_pose").Eval(c)
    np.testing.assert_allclose(pose[:3], X.translation() + [0, 0, 0.003], atol=1e-12)
    from pydrake.systems.framework import DiagramBuilder
    from drake_dcm.config.humanoid import humanoid_scenario
    from drake_dcm.config.load import load_scenario
    from drake_dcm.model.gait import FootstepPlan
    from drake_dcm.model.height import HeightPlan
    from drake_dcm.stations.walking_controller import add_walking_controller
    s, _ = humanoid_scenario(load_scenario("paper_comparison"))
    s.humanoid.sensing.contact_height = 0.002
    plan = FootstepPlan.from_scenario(s)
    _, parts = add_walking_controller(DiagramBuilder(), s, plant, plan,
                                      HeightPlan.from_scenario(s, plan))
    np.testing.assert_array_equal(_outputs(parts["estimator"], x)["contact_state"], [0.0, 0.0])
