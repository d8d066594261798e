"""Robot descriptions: every shipped one loads and stands, a third robot (a toy biped
written here as a URDF with an STL mesh, friction, a mimic tag and no transmissions) is
prepared into the cache and stands, bad descriptions are refused with one line naming
the field before anything is simulated, the description's defaults lie under a
scenario's values, the LCM messages carry the robot's joints, and the G1 walks."""
import dataclasses as dc

import numpy as np
import pytest

from drake_dcm.apps.cli import main
from drake_dcm.config.humanoid import humanoid_scenario
from drake_dcm.config.load import load_scenario, switch_robot, with_settings
from drake_dcm.config.robot_description import load_description, scenario_defaults, shipped_robots
from drake_dcm.config.scenario import Scenario
from drake_dcm.config.wbc import walking_wbc_params
from drake_dcm.errors import ConfigError, UserError
from drake_dcm.robots import load_robot
from drake_dcm.robots.checks import check_model, check_standing


# ------------------------------------------------------------------ shipped robots
@pytest.mark.parametrize("name", ["humanoid", "talos", "g1"])
def test_shipped_description_loads_checks_and_stands(name):
    assert name in shipped_robots()
    robot = load_robot(name)
    plant = check_model(robot)
    d = robot.description
    assert plant.num_actuators() == robot.num_joints == len(set(robot.joint_names))
    names = [plant.get_joint_actuator(i).joint().name() for i in plant.GetJointActuatorIndices()]
    assert names == list(robot.joint_names)
    for h in (d.standing.max_com_height, d.standing.max_com_height - 0.1):
        check_standing(robot, plant, h, "height.com_height")
        ctx = plant.CreateDefaultContext()
        robot.standing_posture(plant, ctx, com_height=h)
        com = plant.CalcCenterOfMassPositionInWorld(ctx)
        np.testing.assert_allclose(com, [0.0, 0.0, h], atol=2e-6)
        for frame, y in zip(robot.sole_frames(plant), (1, -1)):
            pts = plant.CalcPointsPositions(ctx, frame, robot.contact_points(), plant.world_frame())
            np.testing.assert_allclose(pts[2], 0.0, atol=1e-6)
            assert abs(frame.CalcPoseInWorld(ctx).translation()[1]
                       - y * d.standing.stance_width / 2) < 1e-6
    # too high: the knees would have to straighten further than the description allows
    with pytest.raises(ConfigError, match="height.com_height: the .* cannot stand"):
        check_standing(robot, plant, d.standing.max_com_height + 0.3, "height.com_height")
    hdot, h = robot.upper_body_budget()
    assert hdot > 0 and h > 0
    assert 0.9 * {"humanoid": 90.5, "talos": 90.3, "g1": 33.3}[name] < robot.mass() \
        < 1.1 * {"humanoid": 90.5, "talos": 90.3, "g1": 33.3}[name]


def test_prepared_models_have_only_sole_contacts_and_their_actuators():
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder
    for name in ("talos", "g1"):
        robot = load_robot(name)
        b = DiagramBuilder()
        plant, sg = AddMultibodyPlantSceneGraph(b, 1e-3)
        robot.add_to(plant)
        plant.Finalize()
        inspector = sg.model_inspector()
        names = {inspector.GetName(g).split("::")[-1]
                 for bi in plant.GetBodyIndices(robot.base_body(plant).model_instance())
                 for g in plant.GetCollisionGeometriesForBody(plant.get_body(bi))}
        assert names == {f"{f}_corner_{k}" for f in robot.sole_frame_names for k in range(4)}
        visuals = [g for bi in plant.GetBodyIndices(robot.base_body(plant).model_instance())
                   for g in plant.GetVisualGeometriesForBody(plant.get_body(bi))]
        assert len(visuals) > 20
        assert all(inspector.GetShape(g).filename().endswith(".obj") for g in visuals
                   if hasattr(inspector.GetShape(g), "filename"))
        for n in robot.joint_names:
            act = plant.GetJointActuatorByName(n)
            assert np.isfinite(act.effort_limit()) and act.effort_limit() > 0
            assert act.default_reflected_inertia() > 0
        assert str(robot.model_file).endswith("model.urdf")
        assert "site-packages" not in str(robot.model_file)


# ------------------------------------------------------------------ a third robot
def _box(ixx, iyy, izz, m):
    return (f'<inertial><mass value="{m}"/><inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" '
            f'ixy="0" ixz="0" iyz="0"/></inertial>')


def _toy_urdf(mesh_uri="package://toy/meshes/pelvis.stl", broken=False):
    """A 44 kg biped: 6-joint legs (thigh and shank 0.3 m), a torso joint, one arm joint
    per side and a wrist to lock; an STL visual and an STL collision mesh on the pelvis,
    joint friction, a mimic tag on a fixed joint, no transmissions."""
    links, joints = [], []
    links.append(f'<link name="pelvis">{_box(0.1, 0.1, 0.1, 10)}<visual><geometry>'
                 f'<mesh filename="{mesh_uri}"/></geometry></visual><collision><geometry>'
                 f'<mesh filename="{mesh_uri}"/></geometry></collision></link>')
    links.append(f'<link name="torso">{_box(0.3, 0.3, 0.1, 15)}</link>')
    joints.append('<joint name="torso_pitch" type="revolute"><parent link="pelvis"/>'
                  '<child link="torso"/><origin xyz="0 0 0.1"/><axis xyz="0 1 0"/>'
                  '<limit lower="-0.5" upper="0.5" effort="200" velocity="5"/>'
                  '<dynamics damping="0.5" friction="1.0"/></joint>')
    for s, y in (("l", 0.1), ("r", -0.1)):
        chain = [("hip_yaw", "0 0 1", f"0 {y} -0.05"), ("hip_roll", "1 0 0", "0 0 0"),
                 ("hip_pitch", "0 1 0", "0 0 0"), ("knee", "0 1 0", "0 0 -0.3"),
                 ("ankle_pitch", "0 1 0", "0 0 -0.3"), ("ankle_roll", "1 0 0", "0 0 0")]
        parent = "pelvis"
        for k, (jn, axis, xyz) in enumerate(chain):
            child = f"{s}_{jn}_link" if k < 5 else f"{s}_foot"
            lo, hi = (-0.2, 2.5) if jn == "knee" else (-1.5, 1.5)
            links.append(f'<link name="{child}">{_box(0.02, 0.02, 0.02, 1.0)}</link>')
            joints.append(f'<joint name="{s}_{jn}" type="revolute"><parent link="{parent}"/>'
                          f'<child link="{child}"/><origin xyz="{xyz}"/><axis xyz="{axis}"/>'
                          f'<limit lower="{lo}" upper="{hi}" effort="150" velocity="8"/>'
                          f'<dynamics damping="0.2" friction="0.5"/></joint>')
            parent = child
        links.append(f'<link name="{s}_arm">{_box(0.05, 0.05, 0.01, 2)}</link>')
        joints.append(f'<joint name="{s}_shoulder" type="revolute"><parent link="torso"/>'
                      f'<child link="{s}_arm"/><origin xyz="0 {2 * y} 0.3"/><axis xyz="0 1 0"/>'
                      f'<limit lower="-3" upper="3" effort="50" velocity="5"/></joint>')
        links.append(f'<link name="{s}_hand">{_box(0.001, 0.001, 0.001, 0.3)}</link>')
        joints.append(f'<joint name="{s}_wrist" type="revolute"><parent link="{s}_arm"/>'
                      f'<child link="{s}_hand"/><origin xyz="0 0 -0.3"/><axis xyz="1 0 0"/>'
                      f'<limit lower="-1" upper="1" effort="5" velocity="5"/></joint>')
        links.append(f'<link name="{s}_finger">{_box(0.001, 0.001, 0.001, 0.05)}</link>')
        joints.append(f'<joint name="{s}_finger_joint" type="fixed"><parent link="{s}_hand"/>'
                      f'<child link="{s}_finger"/><mimic joint="{s}_wrist"/></joint>')
    body = "\n".join(links + joints)
    return f'<?xml version="1.0"?>\n<robot name="toy">{body}' + ("" if broken else "</robot>")


TOY = """\
name: toy
description: "a toy biped"
model:
  file: toy.urdf
  packages: [{name: toy, path: .}]
base_body: pelvis
torso_body: torso
feet:
  left: {frame: l_sole, body: l_foot, offset: [0.0, 0.0, -0.03]}
  right: {frame: r_sole, body: r_foot, offset: [0.0, 0.0, -0.03]}
sole: {length: 0.2, width: 0.1}
joints:
  legs:
    left: [l_hip_yaw, l_hip_roll, l_hip_pitch, l_knee, l_ankle_pitch, l_ankle_roll]
    right: [r_hip_yaw, r_hip_roll, r_hip_pitch, r_knee, r_ankle_pitch, r_ankle_roll]
  torso: [torso_pitch]
  arms: [l_shoulder, r_shoulder]
  locked: [{name: l_wrist, value: 0.3}, {name: r_wrist, value: -0.3}]
actuation: {armature_leg: 0.01, armature_upper: 0.005}
standing:
  stance_width: 0.2
  max_com_height: 0.55
  nominal: [{name: l_knee, value: 0.6}, {name: r_knee, value: 0.6}]
  min_knee: 0.2
"""


@pytest.fixture
def toy(tmp_path, monkeypatch):
    """The toy's folder (toy.urdf, meshes/pelvis.stl, toy.yaml), the cache in tmp_path."""
    import trimesh
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    folder = tmp_path / "toy"
    (folder / "meshes").mkdir(parents=True)
    trimesh.creation.box((0.2, 0.3, 0.1)).export(str(folder / "meshes" / "pelvis.stl"))
    (folder / "toy.urdf").write_text(_toy_urdf())
    (folder / "toy.yaml").write_text(TOY)
    return folder


def _variant(folder, old, new, name="bad.yaml"):
    text = TOY if old is None else TOY.replace(old, new, 1)
    assert old is None or old in TOY
    (folder / name).write_text(text)
    return str(folder / name)


def test_a_third_robot_is_prepared_once_into_the_cache_and_stands(toy, tmp_path):
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder
    robot = load_robot(str(toy / "toy.yaml"))
    cache = tmp_path / "cache" / "drake-dcm" / "robots"
    assert robot.model_file.parent.parent == cache and robot.model_file.is_file()
    assert list((robot.model_file.parent / "meshes").glob("*.obj"))
    text = robot.model_file.read_text()
    assert "friction" not in text and "mimic" not in text and ".stl" not in text
    b = DiagramBuilder()
    plant, sg = AddMultibodyPlantSceneGraph(b, 1e-3)
    robot.add_to(plant)
    plant.Finalize()
    # actuators: the description's order, named after their joints, with the armature
    names = [plant.get_joint_actuator(i).name() for i in plant.GetJointActuatorIndices()]
    assert names == list(robot.joint_names) == [
        *robot.leg_joints[0], *robot.leg_joints[1], "torso_pitch", "l_shoulder", "r_shoulder"]
    assert plant.GetJointActuatorByName("l_knee").default_reflected_inertia() == 0.01
    assert plant.GetJointActuatorByName("l_shoulder").default_reflected_inertia() == 0.005
    # the wrists are welded at their locked angle; only the soles collide
    assert plant.GetJointByName("l_wrist").type_name() == "weld"
    ctx = plant.CreateDefaultContext()
    R = plant.GetBodyByName("l_arm").EvalPoseInWorld(ctx).rotation().inverse().multiply(
        plant.GetBodyByName("l_hand").EvalPoseInWorld(ctx).rotation())
    assert abs(R.ToAngleAxis().angle() - 0.3) < 1e-9
    geoms = [sg.model_inspector().GetName(g).split("::")[-1]
             for bi in plant.GetBodyIndices(robot.base_body(plant).model_instance())
             for g in plant.GetCollisionGeometriesForBody(plant.get_body(bi))]
    assert sorted(geoms) == sorted(f"{s}_sole_corner_{k}" for s in "lr" for k in range(4))
    # the standing posture puts the soles (and the contact spheres' bottoms) on the ground
    check_standing(robot, check_model(robot), 0.55, "height.com_height")
    robot.standing_posture(plant, ctx, com_height=0.5)
    qa = plant.GetPositions(ctx)
    for frame in robot.sole_frames(plant):
        pts = plant.CalcPointsPositions(ctx, frame, robot.contact_points(), plant.world_frame())
        np.testing.assert_allclose(pts[2], 0.0, atol=1e-6)
    # a second load of the same description (a new process) reuses the copy
    mtime = robot.model_file.stat().st_mtime_ns
    from drake_dcm.robots.prepare import prepared_model
    again = prepared_model(robot.description, robot.model_path, {"toy": toy}, "robot toy")
    assert again == robot.model_file and again.stat().st_mtime_ns == mtime
    # the posture depends only on its height (the IK starts from the nominal every time)
    robot.ik_postures()._cache.clear()
    robot.standing_posture(plant, ctx, com_height=0.45)
    robot.standing_posture(plant, ctx, com_height=0.5)
    np.testing.assert_array_equal(plant.GetPositions(ctx), qa)
    # its torso and shoulders pitch: a budget about y only (none about x, so none at all)
    budget = robot.computed_budget()
    assert budget["axes"]["y"][0] > 0 and budget["axes"]["y"][1] > 0
    assert budget["axes"]["x"] == (0.0, 0.0) and budget["hdot_max"] == 0.0


@pytest.fixture
def no_simulation(monkeypatch):
    """Fail the test if a run starts (the command should have refused its input first)."""
    import drake_dcm.simulation.humanoid as humanoid
    import drake_dcm.simulation.lipm as lipm

    def refuse(*a, **k):
        raise AssertionError("a simulation started")
    for mod, name in ((lipm, "run_lipm"), (lipm, "_LeanRun"), (humanoid, "run_humanoid"),
                      (humanoid, "run_humanoid_verdict")):
        monkeypatch.setattr(mod, name, refuse)


def _one_line(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("drake-dcm: error: "), err
    return err[0]


BAD = [
    ("  left: {frame: l_sole, body: l_foot,", "  left: {frame: l_sole, body: l_ankle,",
     "robot bad: feet.left.body: no link 'l_ankle' in the model"),
    ("base_body: pelvis", "base_body: hips", "robot bad: base_body: no body 'hips' in the model"),
    ("torso_body: torso", "torso_body: l_arm", None),       # a body, not the base: fine
    ("  torso: [torso_pitch]", "  torso: [waist]", "robot bad: joints: no joint 'waist' in the model"),
    ("  arms: [l_shoulder, r_shoulder]", "  arms: [l_shoulder]",
     "robot bad: joints.locked: the model's joints ['r_shoulder'] are neither actuated nor locked"),
    ("  locked: [{name: l_wrist, value: 0.3}, {name: r_wrist, value: -0.3}]",
     "  locked: [{name: l_wrist, value: 0.3}, {name: r_wrst, value: -0.3}]",
     "robot bad: joints.locked[1]: no joint 'r_wrst' in the model"),
    ("  file: toy.urdf", "  file: no_such.urdf", "robot bad: model.file: no such file"),
    ("  packages: [{name: toy, path: .}]", "  packages: [{name: toy, path: nowhere}]",
     "robot bad: model.packages[0].path: no such folder"),
    ("  packages: [{name: toy, path: .}]",
     "  packages: [{name: toy, path: ., distribution: no-such-distribution-xyz}]",
     "robot bad: model.packages[0].distribution: 'no-such-distribution-xyz' is not installed"),
    ("    left: [l_hip_yaw,", "    left: [l_hip_yaw, l_hip_yaw,", "robot bad: joints.legs.right: 6 joints, the left leg has 7"),
    ("sole: {length: 0.2, width: 0.1}", "sole: {length: 0.2, width: 0.1, colour: red}",
     "robot bad: sole.colour: unknown field"),
    ("  max_com_height: 0.55", "  max_com_height: 0.95",
     "robot bad: standing.max_com_height: the toy cannot stand with its CoM at 0.95 m"),
    ("  max_com_height: 0.55", "  max_com_height: 0.55\n  method: sagittal\n  thigh: 0.3",
     "robot bad: standing: the left sole is not flat on the ground"),
    ("  stance_width: 0.2", "  stance_width: 0.3",
     "gait.left_foot: the toy starts standing with its soles at (x, +-0.15) m"),
]


@pytest.mark.parametrize("old,new,message", BAD)
def test_bad_description_is_one_line_before_any_simulation(toy, capsys, no_simulation, old, new,
                                                            message):
    path = _variant(toy, old, new)
    argv = ["simulate", "paper_comparison", "--model", "humanoid", "--robot", path]
    if message is None:
        # the input is good: the run starts (and the fixture stops it)
        with pytest.raises(AssertionError, match="a simulation started"):
            main(argv)
        return
    assert main(argv) == 2
    line = _one_line(capsys)
    assert message in line, line


@pytest.mark.parametrize("what,message", [
    ("broken", "model.file: "),
    ("mesh", "cannot convert the mesh"),
    ("missing_mesh", "no such mesh file"),
])
def test_bad_model_files(toy, capsys, no_simulation, what, message):
    if what == "broken":
        (toy / "toy.urdf").write_text(_toy_urdf(broken=True))
    elif what == "mesh":
        (toy / "meshes" / "pelvis.dae").write_bytes(b"\x00not a mesh\x00" * 10)
        (toy / "toy.urdf").write_text(_toy_urdf("package://toy/meshes/pelvis.dae"))
    else:
        (toy / "toy.urdf").write_text(_toy_urdf("package://toy/meshes/gone.stl"))
    path = _variant(toy, None, None, "toy_bad.yaml")
    assert main(["simulate", "paper_comparison", "--model", "humanoid", "--robot", path]) == 2
    line = _one_line(capsys)
    assert "robot toy_bad: model.file" in line and message in line, line


def test_unparsable_model_without_preparation(tmp_path, capsys, no_simulation):
    (tmp_path / "m.sdf").write_text("<sdf version='1.9'><model name='x'><link name=")
    (tmp_path / "r.yaml").write_text(TOY.replace("  file: toy.urdf\n  packages: [{name: toy, "
                                                 "path: .}]", "  file: m.sdf\n  prepare: false"))
    assert main(["simulate", "paper_comparison", "--model", "humanoid", "--robot",
                 str(tmp_path / "r.yaml")]) == 2
    line = _one_line(capsys)
    assert "robot r: model.file:" in line and "does not parse" in line, line


def test_missing_frame_and_sagittal_stance(tmp_path, capsys, no_simulation):
    from importlib import resources
    shipped = (resources.files("drake_dcm.config") / "robots" / "humanoid.yaml").read_text()
    model = str(resources.files("drake_dcm") / "models" / "humanoid.sdf")
    base = shipped.replace("../../models/humanoid.sdf", model)
    for old, new, message in (
            ("left: {frame: l_sole}", "left: {frame: l_heel}",
             "robot h: feet.left.frame: no frame 'l_heel' in the model"),
            ("  stance_width: 0.2 ", "  stance_width: 0.3 ",
             "robot h: standing.stance_width: the left sole stands at y = 0.1000 m, not 0.15 m"),
            ("  hip_pitch: 2", "  hip_pitch: 7", "robot h: joints.legs.hip_pitch: index 7"),
            ("  knee_flexion: 1", "  knee_flexion: 0",
             "robot h: joints.legs.knee_flexion: must be +1 or -1")):
        assert old in base, old
        (tmp_path / "h.yaml").write_text(base.replace(old, new))
        assert main(["simulate", "paper_comparison", "--model", "humanoid", "--robot",
                     str(tmp_path / "h.yaml")]) == 2
        assert message in _one_line(capsys)
    (tmp_path / "h.yaml").write_text(base.replace("  stance_width: 0.2 ", "  stance_width: 0.3 "))
    robot = load_robot(str(tmp_path / "h.yaml"))
    with pytest.raises(ConfigError, match="standing.stance_width: the left sole stands at "
                                          "y = 0.1000 m, not 0.15 m"):
        check_standing(robot, check_model(robot), 0.8, "height.com_height")


@pytest.mark.parametrize("argv,message", [
    (["simulate", "paper_comparison", "--model", "humanoid", "--robot", "asimo"],
     "--robot: unknown robot 'asimo'"),
    (["simulate", "paper_comparison", "--robot", "nowhere.yaml"],
     "--robot: no such robot description file nowhere.yaml"),
    (["simulate", "paper_comparison", "--set", "humanoid.robot=asimo"],
     "humanoid.robot: unknown robot 'asimo'"),
    (["robots", "asimo"], "robot: unknown robot 'asimo'"),
    (["sweep", "paper_comparison", "--robot", "asimo"], "--robot: unknown robot"),
    (["controller", "paper_comparison", "--robot", "asimo"], "--robot: unknown robot"),
    (["robot-sim", "paper_comparison", "--robot", "asimo"], "--robot: unknown robot"),
    (["bench", "--robot", "asimo"], "--robot: unknown robot"),
    (["config", "--robot", "asimo"], "humanoid.robot: unknown robot"),
])
def test_unknown_robot(capsys, no_simulation, argv, message):
    assert main(argv) == 2
    assert message in _one_line(capsys)


# ------------------------------------------------------------------ scenario layers
def test_the_description_sets_the_humanoid_defaults_under_the_scenario():
    # the shipped humanoid's description is the scenario's class defaults
    s = Scenario()
    d, _ = load_description("humanoid")
    layer = scenario_defaults(d)
    assert dc.asdict(d.wbc) == dc.asdict(walking_wbc_params()) == dc.asdict(s.humanoid.wbc)
    assert layer["humanoid"]["max_com_height"] == s.humanoid.max_com_height
    assert layer["humanoid"]["verdict"]["fall_pelvis_height"] == s.humanoid.verdict.fall_pelvis_height
    assert layer["humanoid"]["swing"] == {"apex": s.humanoid.swing.apex,
                                          "touchdown_depth": s.humanoid.swing.touchdown_depth}
    assert layer["lcm"] == {"damping_leg": s.lcm.damping_leg, "damping_upper": s.lcm.damping_upper}
    assert layer["humanoid"]["servo"] == dc.asdict(s.humanoid.servo)
    assert dc.asdict(load_scenario("paper_comparison", robot="humanoid")) == \
        dc.asdict(load_scenario("paper_comparison"))
    # TALOS: its description's values, unless the scenario names the field
    t = load_scenario("paper_comparison", robot="talos")
    td, _ = load_description("talos")
    assert t.humanoid.robot == "talos" and t.humanoid.wbc.all_joint_limits
    assert t.humanoid.max_com_height == td.standing.max_com_height
    assert t.humanoid.verdict.fall_pelvis_height == td.fall.pelvis_height
    assert t.humanoid.swing.touchdown_depth == td.swing.touchdown_depth
    assert t.mpc == load_scenario("paper_comparison").mpc       # the reduced model's: untouched
    g = load_scenario("g1_walk")
    assert g.humanoid.robot == "g1" and g.lcm.damping_leg == load_description("g1")[0].damping.leg


def test_a_scenario_value_wins_over_the_robots(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text("humanoid:\n  robot: talos\n  max_com_height: 0.7\n  wbc: {kp_swing: 900.0}\n")
    s = load_scenario(str(p))
    assert s.humanoid.max_com_height == 0.7 and s.humanoid.wbc.kp_swing == 900.0
    assert s.humanoid.wbc.all_joint_limits                       # talos's, not the file's
    assert load_scenario(str(p), robot="humanoid").humanoid.wbc.kp_swing == 900.0
    # --set humanoid.robot switches the fields still at the old robot's values only
    s = with_settings(load_scenario("paper_comparison"), ["humanoid.wbc.kp_swing=900",
                                                          "humanoid.robot=g1"])
    g = load_scenario("paper_comparison", robot="g1")
    assert s.humanoid.robot == "g1" and s.humanoid.wbc.kp_swing == 900.0
    assert s.humanoid.wbc.all_joint_limits and s.humanoid.max_com_height == g.humanoid.max_com_height
    back = switch_robot(s, "humanoid")
    assert back.humanoid.max_com_height == 0.8 and not back.humanoid.wbc.all_joint_limits


def test_a_robots_servo_gains_are_the_scenarios_default(tmp_path):
    from importlib import resources
    shipped = (resources.files("drake_dcm.config") / "robots" / "humanoid.yaml").read_text()
    model = str(resources.files("drake_dcm") / "models" / "humanoid.sdf")
    desc = tmp_path / "soft.yaml"
    desc.write_text(shipped.replace("../../models/humanoid.sdf", model)
                    + "servo: {kp_leg: 120.0, kd_upper: 2.0}\n")
    s = load_scenario("paper_fig2", robot=str(desc))
    assert (s.humanoid.servo.kp_leg, s.humanoid.servo.kd_leg, s.humanoid.servo.kd_upper) == \
        (120.0, 20.0, 2.0)
    # a scenario's own value wins
    s = with_settings(load_scenario("paper_fig2", robot=str(desc)), ["humanoid.servo.kp_leg=0"])
    assert s.humanoid.servo.kp_leg == 0.0 and s.humanoid.servo.kd_upper == 2.0
    desc.write_text(shipped.replace("../../models/humanoid.sdf", model)
                    + "servo: {kp_leg: -1.0}\n")
    with pytest.raises(ConfigError, match="servo.kp_leg: must be >= 0"):
        load_scenario("paper_fig2", robot=str(desc))


def test_humanoid_runs_plan_with_the_robots_sole_and_budget():
    s, notes = humanoid_scenario(load_scenario("paper_comparison", robot="talos"))
    assert s.robot.foot_length == 0.21 and any("foot_length" in n for n in notes)
    assert s.robot.hdot_max == 90.0 and s.height.com_height == 0.85
    s, notes = humanoid_scenario(load_scenario("paper_comparison", robot="g1"))
    hdot, h = load_robot("g1").upper_body_budget()
    assert s.robot.hdot_max == hdot < 90 and s.robot.h_max == h and s.height.com_height == 0.66
    assert any("robot.mass 90 kg: the g1 model weighs 33.3 kg" in n for n in notes)
    _, notes = humanoid_scenario(load_scenario("g1_walk"))
    assert notes == []


def test_robots_command(capsys):
    assert main(["robots"]) == 0
    out = capsys.readouterr().out
    assert all(n in out for n in ("humanoid", "talos", "g1"))
    assert main(["robots", "g1"]) == 0
    out = capsys.readouterr().out
    assert "mass 33.34 kg; 23 actuated joints (6 per leg, 3 torso, 8 arms), 6 locked" in out


# ------------------------------------------------------------------ LCM and a walk
def test_lcm_messages_carry_the_robots_joints_and_a_mismatch_is_one_line():
    from pydrake.lcm import DrakeLcm

    from drake_dcm.apps.controller_process import ControllerProcess
    from drake_dcm.apps.robot_sim_process import RobotSimProcess
    from drake_dcm.lcm_io.joint_map import default_damping_gains
    from drake_dcm.lcmtypes import robot_state_t
    g1 = load_scenario("g1_walk")
    lcm = DrakeLcm("memq://")
    got = []
    lcm.Subscribe("ROBOT_STATE", got.append)
    ctl = ControllerProcess(load_scenario("g1_walk", robot="humanoid"), lcm)
    rob = RobotSimProcess(g1, lcm)
    rob.hold_step(0.0)
    with pytest.raises(UserError, match="joints do not match") as e:
        ctl.wait_first_state(timeout=1.0)
    assert len(str(e.value).splitlines()) == 1
    msg = robot_state_t.decode(got[-1])
    assert list(msg.joint_name) == list(load_robot("g1").joint_names)
    gains = default_damping_gains(g1.lcm, robot=load_robot("g1"))
    assert list(gains[:12]) == [g1.lcm.damping_leg] * 12 and gains[12] == g1.lcm.damping_upper


def test_g1_walks_two_steps():
    from drake_dcm.evaluation.humanoid_metrics import humanoid_summary
    from drake_dcm.model.gait import FootstepPlan
    from drake_dcm.simulation.humanoid import run_humanoid
    s = with_settings(load_scenario("g1_walk"), [
        "gait.footsteps=[{side: left, position: [0.25, 0.12]}, "
        "{side: right, position: [0.25, -0.12]}]", "gait.final_dsp=0.8", "sim.settle_time=0.5"])
    log = run_humanoid(s)
    s_run, notes = humanoid_scenario(s)
    sm = humanoid_summary(log, FootstepPlan.from_scenario(s_run), s_run, notes)
    print(f"g1 two steps: recovered {sm['recovered']}, touchdown errors "
          f"{sm['touchdown_error_m']} m, WBC solve median {sm['wbc_solve_ms']['median']:.2f} ms")
    assert sm["recovered"] and sm["fell_at"] is None and sm["wbc_failures"] == 0
    assert max(sm["touchdown_error_m"]) < 0.01
    assert sm["mpc_failures"] == 0 and notes == []


def test_the_porting_guide_explains_every_description_field():
    from pathlib import Path

    from drake_dcm.config.robot_description import RobotDescription
    guide = (Path(__file__).resolve().parents[1] / "docs" / "PORTING.md").read_text()

    def leaves(cls, prefix=""):
        import typing
        hints = typing.get_type_hints(cls)
        for f in dc.fields(cls):
            t = hints[f.name]
            item = typing.get_args(t)[0] if typing.get_origin(t) is list else None
            if f.name == "wbc":
                yield "wbc.*"
            elif dc.is_dataclass(t):
                yield from leaves(t, f"{prefix}{f.name}.")
            elif item is not None and dc.is_dataclass(item):
                yield from leaves(item, f"{prefix}{f.name}[i].")
            else:
                yield prefix + f.name
    missing = [p for p in leaves(RobotDescription)
               if p.rsplit(".", 1)[-1].replace("[i]", "") not in guide and p not in guide]
    assert not missing, missing


def test_a_humanoid_sweep_resumes_only_on_its_robot(tmp_path, capsys, no_simulation):
    import json
    p = tmp_path / "sweep.json"
    p.write_text(json.dumps(dict(scenario="paper_comparison", model="humanoid", robot="talos",
                                 cases=[])))
    assert main(["sweep", "paper_comparison", "--model", "humanoid", "--resume", str(p)]) == 2
    assert "is a sweep on the robot 'talos', not 'humanoid'" in _one_line(capsys)


def test_the_diagnosis_finds_what_went_wrong_and_when():
    """A made-up humanoid log: the left knee reaches its upper stop at 0.3 s, the right
    hip-pitch actuator its torque limit at 0.5 s, the MPC fails at 0.6 s, the measured CoP
    leaves the sole at 0.7 s, the right foot lifts at 0.8 s while planned in stance, and
    the robot falls at 0.9 s; the diagnosis lists them in that order."""
    from drake_dcm.evaluation.humanoid_diagnostics import diagnose, format_diagnosis
    from drake_dcm.model.gait import FootstepPlan
    from drake_dcm.stations.hardware_station import controller_plant
    s = load_scenario("paper_comparison")
    plant = controller_plant(s)
    robot = load_robot("humanoid")
    t = np.arange(0, 1.0, 0.01)
    n = len(t)
    ctx = plant.CreateDefaultContext()
    robot.standing_posture(plant, ctx)
    q = np.tile(plant.GetPositions(ctx), (n, 1))
    knee = plant.GetJointByName("l_knee")
    q[t >= 0.3, knee.position_start()] = knee.position_upper_limits()[0]
    tau = np.zeros((n, robot.num_joints))
    tau[t >= 0.5, robot.joint_names.index("r_hip_pitch")] = -250.0
    left, right = np.tile([0.0, 0.1, 0.0], (n, 1)), np.tile([0.0, -0.1, 0.0], (n, 1))
    right[t >= 0.8] = np.nan
    cop = np.zeros((n, 2))
    cop[t >= 0.7, 0] = 0.2
    sole = np.stack([left, right], axis=0)
    log = dict(t=t, q=q, tau=tau, mpc_t=t, mpc_status=(t >= 0.6).astype(float),
               wbc_ok=np.ones(n), wbc_t=t, cop=cop, left_foot=left, right_foot=right,
               contact_schedule=np.ones((n, 2)), fell=np.array(True), fell_at=np.array(0.9),
               dcm=np.zeros((n, 3)), mpc_desired_dcm=np.zeros((n, 3)),
               angular_momentum=np.zeros((n, 3)), mpc_desired_h=np.zeros((n, 2)),
               hdot_measured=np.zeros((n, 3)), mpc_desired_hdot=np.zeros((n, 2)),
               swing_foot_target=np.zeros((n, 12)), left_sole=sole[0], right_sole=sole[1],
               mass=np.array(90.5), normal_force=np.full(n, 888.0), pelvis_z=np.full(n, 0.9),
               pelvis_tilt=np.zeros(n), torso_tilt=np.zeros(n))
    d = diagnose(log, FootstepPlan.from_scenario(s), robot, plant)
    got = [(e["t"], e["what"].split(" (")[0]) for e in d["events"]]
    assert got == [(0.3, "joint l_knee at its upper limit"),
                   (0.5, "actuator r_hip_pitch at its torque limit 250 N.m"),
                   (0.6, "MPC tick without a solution"),
                   (0.7, "measured CoP more than 5 mm outside the patch"),
                   (0.8, "right foot planned in stance carries no load"),
                   (0.9, "fell")], got
    assert d["joint_limits"][0]["joint"] == "l_knee" and d["joint_limits"][0]["share"] == 0.7
    assert d["torque_limits"][0]["joint"] == "r_hip_pitch"
    assert "first occurrences" in format_diagnosis(d)
