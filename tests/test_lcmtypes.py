"""The committed Python LCM bindings match lcmtypes/*.lcm and round-trip."""
import importlib.util
import math
from pathlib import Path

import pytest

from drake_dcm import lcmtypes
from drake_dcm.lcmtypes import controller_status_t, robot_command_t, robot_state_t

REPO = Path(__file__).resolve().parents[1]


def _load_generator():
    spec = importlib.util.spec_from_file_location("gen_lcmtypes",
                                                  REPO / "tools" / "gen_lcmtypes.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _tree(root: Path):
    return {p.relative_to(root).as_posix(): p.read_bytes()
            for p in sorted(root.rglob("*.py")) if "__pycache__" not in p.parts}


def test_committed_bindings_match_regeneration(tmp_path):
    gen = _load_generator()
    gen.generate(tmp_path)
    fresh = _tree(tmp_path)
    committed = _tree(REPO / "drake_dcm" / "lcmtypes")
    assert fresh.keys() == committed.keys(), "run: python tools/gen_lcmtypes.py"
    for name in fresh:
        assert fresh[name] == committed[name], f"{name} is stale: python tools/gen_lcmtypes.py"


def test_every_lcm_struct_is_exported():
    gen = _load_generator()
    names = gen.type_names()
    assert set(names) == {"robot_state_t", "robot_command_t", "controller_status_t"}
    for n in names:
        assert hasattr(lcmtypes, n)


def test_robot_state_round_trip():
    m = robot_state_t()
    m.utime, m.seq, m.num_joints = 123456789, 42, 2
    m.joint_name = ["a", "b"]
    m.joint_position, m.joint_velocity, m.joint_torque = [1.0, 2.0], [3.0, 4.0], [5.0, -6.0]
    m.base_position = [0.1, 0.2, 0.9]
    m.base_orientation = [1.0, 0.0, 0.0, 0.0]
    m.base_linear_velocity = [0.3, 0.0, 0.0]
    m.base_angular_velocity = [0.0, 0.0, 0.1]
    m.left_foot_wrench = [0, 0, 450.0, 0, 0, 0]
    m.right_foot_wrench = [0, 0, 430.0, 1.0, 0, 0]
    d = robot_state_t.decode(m.encode())
    for f in robot_state_t.__slots__:
        a, b = getattr(m, f), getattr(d, f)
        assert (list(a) if isinstance(a, (list, tuple)) else a) == \
            (list(b) if isinstance(b, (list, tuple)) else b), f


def test_robot_command_round_trip_and_modes():
    assert (robot_command_t.MODE_NORMAL, robot_command_t.MODE_DAMPING,
            robot_command_t.MODE_HOLD) == (0, 1, 2)
    m = robot_command_t()
    m.utime, m.seq, m.state_utime, m.num_joints = 10, 11, 9, 1
    m.joint_name = ["knee"]
    m.feedforward_torque, m.desired_position, m.desired_velocity = [1.5], [0.2], [0.0]
    m.stiffness, m.damping, m.mode = [100.0], [5.0], robot_command_t.MODE_HOLD
    d = robot_command_t.decode(m.encode())
    assert (d.utime, d.seq, d.state_utime, d.mode) == (10, 11, 9, 2)
    assert list(d.joint_name) == ["knee"] and list(d.stiffness) == [100.0]


def test_controller_status_2d_footsteps_round_trip():
    m = controller_status_t()
    m.num_footsteps = 3
    m.footsteps = [[0.0, 0.1, 0.0], [0.3, -0.1, 0.0], [0.6, 0.1, 0.05]]
    m.dcm, m.watchdog_state, m.rejected_nan = [0.1, 0.0, 0.8], 1, 7
    m.liftoff, m.touchdown, m.next_touchdown = [1.0, 1.7, 2.5], [1.5, 2.3, 3.1], 1.5
    d = controller_status_t.decode(m.encode())
    assert [list(s) for s in d.footsteps] == m.footsteps
    assert (list(d.liftoff), list(d.touchdown), d.next_touchdown) == \
        (m.liftoff, m.touchdown, 1.5)
    assert d.watchdog_state == 1 and d.rejected_nan == 7 and list(d.dcm) == m.dcm


def test_nan_survives_wire_and_fingerprints_differ():
    m = robot_state_t()
    m.num_joints, m.joint_name = 1, ["a"]
    m.joint_position, m.joint_velocity, m.joint_torque = [math.nan], [0.0], [0.0]
    assert math.isnan(robot_state_t.decode(m.encode()).joint_position[0])
    fps = {t._get_packed_fingerprint() for t in
           (robot_state_t, robot_command_t, controller_status_t)}
    assert len(fps) == 3
    with pytest.raises(ValueError):
        robot_command_t.decode(m.encode())
