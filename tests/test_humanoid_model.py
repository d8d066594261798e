"""The shipped humanoid model: mass, dimensions, standing posture, PD standing, and a
ground that Drake does not register for deformable contact (no warning)."""
import numpy as np
from pydrake.multibody.plant import (AddMultibodyPlantSceneGraph,
                                     DiscreteContactApproximation)
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_dcm.models import humanoid_sdf_path
from drake_dcm.robots import add_ground, load_robot

robot = load_robot("humanoid")


def _plant(pd=False):
    builder = DiagramBuilder()
    plant, sg = AddMultibodyPlantSceneGraph(builder, 1e-3)
    plant.set_discrete_contact_approximation(DiscreteContactApproximation.kSap)
    model = robot.add_to(plant)
    add_ground(plant, scene_graph=sg)
    if pd:
        robot.set_pd_gains(plant)
    plant.Finalize()
    return builder, plant, model


def test_sdf_path_exists():
    import os
    assert os.path.isfile(humanoid_sdf_path())


def test_model_dimensions():
    _, plant, model = _plant()
    ctx = plant.CreateDefaultContext()
    n = robot.num_joints
    assert n == 20
    assert str(robot.model_file) == humanoid_sdf_path()
    assert 85.0 <= plant.CalcTotalMass(ctx) <= 95.0
    assert plant.num_actuators() == n
    assert plant.num_velocities() == 6 + n
    assert plant.num_positions() == 7 + n
    # actuator order == joint_names, every actuator has a finite torque limit
    # and a reflected rotor inertia
    for i, name in enumerate(robot.joint_names):
        act = plant.get_joint_actuator(plant.GetJointActuatorIndices(model)[i])
        assert act.joint().name() == name
        lim = act.effort_limit()
        assert (200 <= lim <= 300) if robot.is_leg_joint(name) else (100 <= lim <= 150)
        assert act.default_reflected_inertia() > 0.0
        assert act.joint().default_damping() > 0.0


def test_standing_posture():
    _, plant, _ = _plant()
    ctx = plant.CreateDefaultContext()
    q = robot.standing_posture(plant, ctx, com_height=0.80)
    com = plant.CalcCenterOfMassPositionInWorld(ctx)
    assert abs(com[2] - 0.80) < 0.02
    assert abs(com[0]) < 1e-3 and abs(com[1]) < 1e-6
    knee = q[robot.joint_names.index("l_knee")]
    assert 0.45 < knee < 0.7
    for frame, y in zip(robot.sole_frames(plant), (0.10, -0.10)):
        X = frame.CalcPoseInWorld(ctx)
        np.testing.assert_allclose(X.rotation().matrix(), np.eye(3), atol=1e-9)
        np.testing.assert_allclose(X.translation(), [0.0, y, 0.0], atol=1e-9)
        corners = plant.CalcPointsPositions(ctx, frame, robot.contact_points(),
                                            plant.world_frame())
        np.testing.assert_allclose(corners[2], 0.0, atol=1e-9)


def test_collision_geometry_names():
    builder, plant, _ = _plant()
    diagram = builder.Build()
    sg = diagram.GetSubsystemByName("scene_graph")
    inspector = sg.model_inspector()
    names = set()
    for b in plant.GetBodyIndices(plant.GetModelInstanceByName("humanoid")):
        for gid in plant.GetCollisionGeometriesForBody(plant.get_body(b)):
            names.add(inspector.GetName(gid).split("::")[-1])
    assert names == {f"{s}_foot_corner_{k}" for s in "lr" for k in range(4)}


def test_stands_under_pd_hold():
    builder, plant, model = _plant(pd=True)
    ctx0 = plant.CreateDefaultContext()
    q_nom = robot.standing_posture(plant, ctx0)
    x_des = np.concatenate([q_nom, np.zeros(robot.num_joints)])
    src = builder.AddSystem(ConstantVectorSource(x_des))
    builder.Connect(src.get_output_port(), plant.get_desired_state_input_port(model))
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(robot.num_joints)))
    builder.Connect(zero.get_output_port(), plant.get_actuation_input_port(model))
    diagram = builder.Build()
    sim = Simulator(diagram)
    pctx = plant.GetMyMutableContextFromRoot(sim.get_mutable_context())
    robot.standing_posture(plant, pctx)
    pelvis = robot.base_body(plant)
    z0 = pelvis.EvalPoseInWorld(pctx).translation()[2]
    sim.AdvanceTo(2.0)
    z1 = pelvis.EvalPoseInWorld(pctx).translation()[2]
    assert z0 - z1 < 0.03
    for frame in robot.sole_frames(plant):
        corners = plant.CalcPointsPositions(pctx, frame, robot.contact_points(),
                                            plant.world_frame())
        assert np.all(np.abs(corners[2]) < 3e-3), corners[2]
        R = frame.CalcPoseInWorld(pctx).rotation().matrix()
        assert R[2, 2] > np.cos(np.radians(2.0))


_GROUND_SCRIPT = """
from pydrake.systems.framework import DiagramBuilder
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from drake_dcm.robots import add_ground, load_robot
b = DiagramBuilder()
plant, sg = AddMultibodyPlantSceneGraph(b, 1e-3)
load_robot().add_to(plant)
add_ground(plant, scene_graph=sg if {give} else None)
plant.Finalize()
ctx = b.Build().CreateDefaultContext()
gid = plant.GetCollisionGeometriesForBody(plant.world_body())[0]
inspector = sg.get_query_output_port().Eval(sg.GetMyContextFromRoot(ctx)).inspector()
props = inspector.GetProximityProperties(gid)
print(props.HasProperty("hydroelastic", "resolution_hint"))
"""


def test_ground_is_not_registered_for_deformable_contact():
    """Given the scene graph, add_ground clears its default hydroelastic properties:
    the half space then carries none, so Drake does not register it for deformable
    contact and does not print its warning about half spaces (a fresh process: Drake
    warns once per process). Without the scene graph it does."""
    import subprocess
    import sys
    runs = {}
    for give in (True, False):
        r = subprocess.run([sys.executable, "-c", _GROUND_SCRIPT.format(give=give)],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stderr
        runs[give] = (r.stdout.strip(), r.stderr)
    assert runs[True][0] == "False" and "half spaces" not in runs[True][1]
    assert runs[False][0] == "True" and "half spaces" in runs[False][1]
