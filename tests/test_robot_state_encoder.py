"""RobotStateEncoder: plant state -> robot_state_t, through LCM and alone."""
import numpy as np
import pytest
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.lcm import LcmInterfaceSystem
from pydrake.systems.primitives import ConstantVectorSource

from drake_dcm.robots import load_robot
from drake_dcm.lcm_io.joint_map import JointMap, state_bytes
from drake_dcm.lcm_io.raw import RawLcmMessage, make_raw_publisher, make_raw_subscriber
from drake_dcm.lcmtypes import robot_state_t
from drake_dcm.systems.lcm.robot_state_decoder import RobotStateDecoder
from drake_dcm.systems.lcm.robot_state_encoder import RobotStateEncoder

from lcm_helpers import N, counts, humanoid_plant, make_x

robot = load_robot()     # the shipped humanoid


@pytest.fixture(scope="module")
def plant():
    return humanoid_plant()


@pytest.fixture(scope="module")
def jmap(plant):
    return JointMap(plant)


def test_state_round_trip_through_lcm(plant, jmap):
    """RobotStateEncoder -> LcmPublisherSystem -> memq -> subscriber -> decoder
    reproduces the plant state, measured torques and foot wrenches exactly."""
    x = make_x(plant)
    tau = np.linspace(-50, 50, N)
    lw, rw = np.arange(6.0), -np.arange(6.0)
    lcm = DrakeLcm("memq://")
    b = DiagramBuilder()
    b.AddSystem(LcmInterfaceSystem(lcm))
    enc = b.AddSystem(RobotStateEncoder(plant))
    for name, val in (("plant_state", x), ("measured_joint_torques", tau),
                      ("left_foot_wrench", lw), ("right_foot_wrench", rw)):
        src = b.AddSystem(ConstantVectorSource(val))
        b.Connect(src.get_output_port(), enc.GetInputPort(name))
    pub = b.AddSystem(make_raw_publisher("ROBOT_STATE", lcm, 0.001))
    b.Connect(enc.GetOutputPort("raw_message"), pub.get_input_port())
    sub = b.AddSystem(make_raw_subscriber("ROBOT_STATE", lcm))
    dec = b.AddSystem(RobotStateDecoder(plant))
    b.Connect(sub.get_output_port(), dec.GetInputPort("lcm_message"))
    sim = Simulator(b.Build())
    sim.AdvanceTo(0.05)
    ctx = dec.GetMyContextFromRoot(sim.get_context())
    np.testing.assert_array_equal(dec.GetOutputPort("plant_state").Eval(ctx), x)
    np.testing.assert_array_equal(dec.GetOutputPort("measured_joint_torques").Eval(ctx), tau)
    np.testing.assert_array_equal(dec.GetOutputPort("foot_wrenches").Eval(ctx),
                                  np.concatenate([lw, rw]))
    assert dec.GetOutputPort("watchdog_tripped").Eval(ctx)[0] == 0
    assert dec.GetOutputPort("fresh").Eval(ctx)[0] == 1
    assert 0.04e6 <= dec.GetOutputPort("state_utime").Eval(ctx)[0] <= 0.05e6
    assert dec.GetOutputPort("accepted_count").Eval(ctx)[0] >= 40
    assert not counts(dec.rejection_counts(sim.get_context()))
    # the wire message itself: world-frame base, named joints
    msg = enc.GetOutputPort("lcm_message").Eval(enc.GetMyContextFromRoot(sim.get_context()))
    assert list(msg.joint_name) == list(robot.joint_names)
    np.testing.assert_array_equal(msg.base_orientation, x[:4])
    np.testing.assert_array_equal(msg.base_angular_velocity, x[27:30])
    np.testing.assert_array_equal(msg.base_linear_velocity, x[30:33])


def test_encoder_alone_seq_utime_and_continued_stream(plant, jmap):
    """Every period a new message: seq + 1, utime = context time, the inputs' values;
    a message set into the state continues that stream's seq."""
    enc = RobotStateEncoder(plant, period=0.002)
    sim = Simulator(enc)
    ctx = sim.get_mutable_context()
    x = make_x(plant, 8)
    enc.GetInputPort("plant_state").FixValue(ctx, x)
    enc.GetInputPort("right_foot_wrench").FixValue(ctx, np.arange(6.0))
    sim.AdvanceTo(0.0101)                           # updates at 0, 2, ..., 10 ms
    raw = enc.GetOutputPort("raw_message").Eval(ctx)
    msg = robot_state_t.decode(raw.data)
    assert raw.count == msg.seq == 6 and msg.utime == 10000
    assert list(msg.joint_torque) == [0.0] * N and list(msg.left_foot_wrench) == [0.0] * 6
    assert list(msg.right_foot_wrench) == list(np.arange(6.0))
    np.testing.assert_array_equal(msg.joint_position, x[jmap.q_index])
    ctx.get_mutable_abstract_state(0).set_value(RawLcmMessage(41, state_bytes(jmap, x, 0, 41)))
    sim.AdvanceTo(0.0121)
    assert robot_state_t.decode(enc.GetOutputPort("raw_message").Eval(ctx).data).seq == 42
    assert enc.GetOutputPort("lcm_message").Eval(ctx).seq == 42
