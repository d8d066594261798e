"""RobotCommandEncoder: never NaN, torques clipped, DAMPING on a tripped watchdog."""
import numpy as np
import pytest
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.lcm import LcmPublisherSystem

from drake_dcm.config.lcm import LcmConfig
from drake_dcm.lcm_io.joint_map import JointMap, default_damping_gains
from drake_dcm.lcm_io.validation import MODE_DAMPING, MODE_NORMAL
from drake_dcm.lcmtypes import robot_command_t
from drake_dcm.systems.lcm.robot_command_encoder import RobotCommandEncoder

from lcm_helpers import N, humanoid_plant


@pytest.fixture(scope="module")
def plant():
    return humanoid_plant()


@pytest.fixture(scope="module")
def jmap(plant):
    return JointMap(plant)


def test_command_encoder_never_nan_and_clips(plant, jmap):
    lcm = DrakeLcm("memq://")
    received = []
    lcm.Subscribe("ROBOT_COMMAND", received.append)
    b = DiagramBuilder()
    enc = b.AddSystem(RobotCommandEncoder(plant))
    pub = b.AddSystem(LcmPublisherSystem.Make("ROBOT_COMMAND", lcm_type=robot_command_t,
                                              lcm=lcm, publish_period=0.001))
    b.Connect(enc.GetOutputPort("lcm_message"), pub.get_input_port())
    sim = Simulator(b.Build())
    root = sim.get_mutable_context()
    ctx = enc.GetMyMutableContextFromRoot(root)
    tau = np.linspace(-1000, 1000, N)
    enc.GetInputPort("joint_torques").FixValue(ctx, tau)
    enc.GetInputPort("desired_positions").FixValue(ctx, np.full(N, 0.3))
    enc.GetInputPort("stiffness").FixValue(ctx, np.full(N, 50.0))
    enc.GetInputPort("state_utime").FixValue(ctx, [1234.0])
    sim.AdvanceTo(0.0105)
    msg = enc.GetOutputPort("lcm_message").Eval(ctx)
    assert msg.mode == MODE_NORMAL and msg.state_utime == 1234
    np.testing.assert_array_equal(msg.feedforward_torque,
                                  np.clip(tau, -jmap.limits, jmap.limits))
    assert list(msg.stiffness) == [50.0] * N and list(msg.desired_position) == [0.3] * N
    assert enc.GetOutputPort("clip_count").Eval(ctx)[0] > 0
    bad = tau.copy()
    bad[3] = np.nan
    enc.GetInputPort("joint_torques").FixValue(ctx, bad)
    sim.AdvanceTo(0.0155)
    msg = enc.GetOutputPort("lcm_message").Eval(ctx)
    assert msg.mode == MODE_DAMPING and list(msg.feedforward_torque) == [0.0] * N
    assert enc.GetOutputPort("nan_count").Eval(ctx)[0] == 5
    enc.GetInputPort("joint_torques").FixValue(ctx, tau)
    enc.GetInputPort("damping").FixValue(ctx, np.full(N, np.inf))
    sim.AdvanceTo(0.0175)
    assert enc.GetOutputPort("lcm_message").Eval(ctx).mode == MODE_DAMPING
    enc.GetInputPort("damping").FixValue(ctx, np.full(N, 3.0))
    qd = np.full(N, 0.3)
    qd[5] = np.nan                                   # a NaN desired position: damping,
    enc.GetInputPort("desired_positions").FixValue(ctx, qd)      # and the message finite
    sim.AdvanceTo(0.0195)
    msg = enc.GetOutputPort("lcm_message").Eval(ctx)
    assert msg.mode == MODE_DAMPING and np.all(np.isfinite(msg.desired_position))
    lcm.HandleSubscriptions(0)
    msgs = [robot_command_t.decode(d) for d in received]
    assert len(msgs) >= 17
    assert [m.seq for m in msgs] == sorted({m.seq for m in msgs})       # strictly increasing
    for m in msgs:
        for f in ("feedforward_torque", "desired_position", "desired_velocity", "stiffness",
                  "damping"):
            assert np.all(np.isfinite(getattr(m, f)))
        assert np.all(np.abs(m.feedforward_torque) <= jmap.limits[jmap.u_index])


def test_tripped_watchdog_sends_damping_with_the_configured_gains(plant, jmap):
    cfg = LcmConfig(damping_leg=31.0, damping_upper=2.5)
    gains = default_damping_gains(cfg)
    assert set(gains) == {31.0, 2.5}
    enc = RobotCommandEncoder(plant, period=0.002, offset=0.0001, damping_gains=gains)
    sim = Simulator(enc)
    ctx = sim.get_mutable_context()
    enc.GetInputPort("joint_torques").FixValue(ctx, np.full(N, 7.0))
    enc.GetInputPort("stiffness").FixValue(ctx, np.full(N, 40.0))
    enc.GetInputPort("watchdog_tripped").FixValue(ctx, [0.0])
    sim.AdvanceTo(0.0042)                           # updates at 0.1, 2.1, 4.1 ms
    msg = enc.GetOutputPort("lcm_message").Eval(ctx)
    assert msg.mode == MODE_NORMAL and msg.seq == 3 and msg.utime == 4100
    assert list(msg.feedforward_torque) == [7.0] * N
    enc.GetInputPort("watchdog_tripped").FixValue(ctx, [1.0])
    sim.AdvanceTo(0.0062)
    msg = enc.GetOutputPort("lcm_message").Eval(ctx)
    assert msg.mode == MODE_DAMPING and enc.GetOutputPort("command_mode").Eval(ctx)[0] == 1
    assert list(msg.stiffness) == [0.0] * N and list(msg.feedforward_torque) == [0.0] * N
    np.testing.assert_array_equal(msg.damping, gains)       # names in robot.JOINT_NAMES order
    assert enc.GetOutputPort("nan_count").Eval(ctx)[0] == 0


def test_commands_whose_wbc_solve_overran_are_counted(plant):
    """wbc_overruns: commands whose whole-body QP took longer than the command period."""
    enc = RobotCommandEncoder(plant, period=0.002)
    sim = Simulator(enc)
    ctx = sim.get_mutable_context()
    enc.GetInputPort("joint_torques").FixValue(ctx, np.zeros(N))
    status = np.zeros(enc.GetInputPort("wbc_status").size())
    status[0] = 1.0
    for k, solve_s in enumerate((0.0005, 0.0025, np.nan, 0.0021, 0.002)):
        status[1] = solve_s
        enc.GetInputPort("wbc_status").FixValue(ctx, status)
        sim.AdvanceTo(0.002 * k + 0.001)
    assert enc.GetOutputPort("wbc_overruns").Eval(ctx)[0] == 2
    assert enc.GetOutputPort("nan_count").Eval(ctx)[0] == 0     # (the status is not a command)
