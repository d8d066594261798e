"""lcm_wire: byte-identical to the generated LCM Python, and strict on bad payloads."""
import numpy as np
import pytest

from drake_dcm.robots import load_robot
from drake_dcm.lcmtypes import robot_command_t, robot_state_t
from drake_dcm.lcm_io.wire import COMMAND, STATE, WireError, block_names, name_block

robot = load_robot()     # the shipped humanoid

NAMES = list(robot.joint_names)
N = len(NAMES)


def _state(rng, names=NAMES):
    m = robot_state_t()
    m.utime, m.seq, m.num_joints, m.joint_name = 123456, 42, len(names), list(names)
    n = len(names)
    m.joint_position, m.joint_velocity, m.joint_torque = (rng.normal(size=n).tolist()
                                                          for _ in range(3))
    m.base_position, m.base_orientation = [0.1, -0.0, 0.8], [1.0, 0.0, 0.0, 0.0]
    m.base_linear_velocity, m.base_angular_velocity = [np.nan, 1.0, -np.inf], [1.0, 2.0, 3.0]
    m.left_foot_wrench, m.right_foot_wrench = [5e-324] * 6, list(range(6))
    return m


def _command(rng, mode=robot_command_t.MODE_HOLD):
    m = robot_command_t()
    m.utime, m.seq, m.state_utime, m.num_joints, m.joint_name = 7, 8, -9, N, NAMES
    for f in ("feedforward_torque", "desired_position", "desired_velocity", "stiffness",
              "damping"):
        setattr(m, f, rng.normal(size=N).tolist())
    m.mode = mode
    return m


def test_parse_join_round_trip_is_byte_identical():
    rng = np.random.default_rng(0)
    for layout, msg in ((STATE, _state(rng)), (COMMAND, _command(rng)),
                        (STATE, _state(rng, NAMES[::-1])), (STATE, _state(rng, ["é", ""]))):
        data = msg.encode()
        head, n, block, values, tail = layout.parse(data)
        assert layout.join(head, n, block, values, tail) == data
        assert layout.join(head, n, block, values, tail) == data    # remembered block
        assert block == name_block(msg.joint_name)
        assert block_names(block, n) == list(msg.joint_name)
        want = np.concatenate([np.asarray(getattr(msg, f), float) for f in layout.fields])
        np.testing.assert_array_equal(values, want)
        assert head[:2] == (msg.utime, msg.seq) and layout.header(data) == head
    assert COMMAND.parse(_command(rng).encode())[4] == robot_command_t.MODE_HOLD
    assert STATE.field_of(3 * N + 3, N) == "base_orientation"
    assert COMMAND.field_of(4 * N, N) == "damping"


@pytest.mark.parametrize("cut", [1, 8, 40, 3 * 8 * N, 600, len(_state(np.random.default_rng(1)).encode()) - 3])
def test_truncated_trailing_and_foreign_payloads_are_rejected_by_kind(cut):
    rng = np.random.default_rng(1)
    data = _state(rng).encode()
    for kind, bad in (("truncated", data[:-cut]), ("oversized", data + b"\0" * cut),
                      ("wrong_type", _command(rng).encode()), ("wrong_type", b"garbage"),
                      ("truncated", b""),
                      ("truncated", data[:24] + (2 ** 31 - 1).to_bytes(4, "big") + data[28:]),
                      ("malformed", data[:24] + (2 ** 32 - 1).to_bytes(4, "big") + data[28:])):
        with pytest.raises(WireError) as err:
            STATE.parse(bad)
        assert err.value.kind == kind, (kind, str(err.value))
