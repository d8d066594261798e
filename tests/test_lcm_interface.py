"""LCM robot interface: each system alone on memq://, every fault, and the full loop."""
import logging

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.lcm import DrakeLcm
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.lcm import LcmInterfaceSystem, LcmPublisherSystem
from pydrake.systems.primitives import ConstantVectorSource

from drake_dcm import robot
from drake_dcm.lcmtypes import robot_command_t
from drake_dcm.lcm_io import faults
from drake_dcm.lcm_io.validation import MODE_DAMPING, MODE_HOLD, MODE_NORMAL, REJECT_KINDS
from drake_dcm.systems.lcm.controller_status_encoder import ControllerStatusEncoder
from drake_dcm.lcm_io.joint_map import JointMap, state_message
from drake_dcm.lcm_io.raw import RawLcmMessage, make_raw_publisher, make_raw_subscriber
from drake_dcm.systems.lcm.robot_command_decoder import RobotCommandDecoder
from drake_dcm.systems.lcm.robot_command_encoder import RobotCommandEncoder
from drake_dcm.systems.lcm.robot_state_decoder import RobotStateDecoder
from drake_dcm.systems.lcm.robot_state_encoder import RobotStateEncoder
from drake_dcm.stations.lcm_interface import add_robot_lcm_driver, add_robot_lcm_interface

N = robot.NUM_JOINTS


@pytest.fixture(scope="module")
def plant():
    p = MultibodyPlant(0.0)
    robot.add_humanoid(p)
    p.Finalize()
    return p


@pytest.fixture(scope="module")
def jmap(plant):
    return JointMap(plant)


def make_x(plant, seed=0):
    """A standing state with a tilted base and non-zero velocities everywhere."""
    rng = np.random.default_rng(seed)
    ctx = plant.CreateDefaultContext()
    robot.standing_posture(plant, ctx)
    q = plant.GetPositions(ctx)
    q[:4] = RotationMatrix(RollPitchYaw(0.05, -0.1, 0.3)).ToQuaternion().wxyz()
    q[4:7] += rng.normal(0, 0.01, 3)
    q[7:] += rng.normal(0, 0.05, N)
    return np.concatenate([q, rng.normal(0, 0.5, plant.num_velocities())])


def counts(d):
    return {k: int(v) for k, v in d.items() if v}


# ------------------------------------------------------------------------------------
# controller side: state decoder (+ encoder for the watchdog) on memq://
# ------------------------------------------------------------------------------------
class StateRig:
    """LcmInterfaceSystem + raw subscriber + RobotStateDecoder (+ RobotCommandEncoder
    fed by the decoder's watchdog), on a private memq:// bus."""

    def __init__(self, plant, timeout=0.02):
        self.lcm = DrakeLcm("memq://")
        b = DiagramBuilder()
        b.AddSystem(LcmInterfaceSystem(self.lcm))
        sub = b.AddSystem(make_raw_subscriber("ROBOT_STATE", self.lcm))
        self.dec = b.AddSystem(RobotStateDecoder(plant, timeout=timeout))
        self.enc = b.AddSystem(RobotCommandEncoder(plant))
        tau = b.AddSystem(ConstantVectorSource(np.full(N, 10.0)))
        b.Connect(sub.get_output_port(), self.dec.GetInputPort("lcm_message"))
        b.Connect(self.dec.GetOutputPort("watchdog_tripped"),
                  self.enc.GetInputPort("watchdog_tripped"))
        b.Connect(self.dec.GetOutputPort("state_utime"), self.enc.GetInputPort("state_utime"))
        b.Connect(tau.get_output_port(), self.enc.GetInputPort("joint_torques"))
        self.sim = Simulator(b.Build())
        self.sim.Initialize()
        self.root = self.sim.get_mutable_context()

    @property
    def t(self):
        return self.root.get_time()

    def send(self, msg, dt=0.002):
        data = msg if isinstance(msg, bytes) else msg.encode()
        self.lcm.Publish("ROBOT_STATE", data, None)
        self.sim.AdvanceTo(self.t + dt)

    def out(self, name):
        return self.dec.GetOutputPort(name).Eval(self.dec.GetMyContextFromRoot(self.root))

    def command(self) -> robot_command_t:
        return self.enc.GetOutputPort("lcm_message").Eval(
            self.enc.GetMyContextFromRoot(self.root))

    def counts(self):
        return counts(self.dec.rejection_counts(self.root))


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
    assert list(msg.joint_name) == robot.JOINT_NAMES
    np.testing.assert_array_equal(msg.base_orientation, x[:4])
    np.testing.assert_array_equal(msg.base_angular_velocity, x[27:30])
    np.testing.assert_array_equal(msg.base_linear_velocity, x[30:33])


def test_state_with_permuted_joint_order_is_mapped_by_name(plant, jmap):
    rig = StateRig(plant)
    x = make_x(plant, seed=1)
    msg = state_message(jmap, x, 1000, 1)
    perm = np.random.default_rng(3).permutation(N)
    for f in ("joint_name", "joint_position", "joint_velocity", "joint_torque"):
        setattr(msg, f, [list(getattr(msg, f))[i] for i in perm])
    rig.send(msg)
    np.testing.assert_array_equal(rig.out("plant_state"), x)
    assert not rig.counts()


def test_out_of_order_and_duplicate_seq_dropped_and_counted(plant, jmap):
    rig = StateRig(plant)
    x1, x2, x3 = make_x(plant, 1), make_x(plant, 2), make_x(plant, 3)
    m2 = state_message(jmap, x2, 2000, 2)
    rig.send(state_message(jmap, x1, 1000, 1))
    rig.send(m2)
    np.testing.assert_array_equal(rig.out("plant_state"), x2)
    rig.send(state_message(jmap, x3, 3000, 2))      # duplicate seq, other content
    rig.send(m2.encode())                          # exact re-send
    rig.send(state_message(jmap, x3, 3000, 1))      # older seq
    np.testing.assert_array_equal(rig.out("plant_state"), x2)   # held
    assert rig.out("state_utime")[0] == 2000
    assert rig.counts() == {"duplicate": 2, "out_of_order": 1}
    rig.send(state_message(jmap, x3, 3000, 7))      # gaps are fine
    np.testing.assert_array_equal(rig.out("plant_state"), x3)
    assert rig.out("accepted_count")[0] == 3


def _faulty(jmap, x):
    m = state_message(jmap, x, 5000, 10)
    return [
        ("joint_count", faults.drop_joint(m)),
        ("unknown_joint", faults.rename_joint(m, 3, "tail_wag")),
        ("unknown_joint", faults.rename_joint(m, 1, m.joint_name[0])),
        ("non_finite", faults.with_value(m, "joint_position", faults.NAN, 4)),
        ("non_finite", faults.with_value(m, "joint_velocity", faults.INF, 0)),
        ("non_finite", faults.with_value(m, "base_position", -faults.INF, 2)),
        ("non_finite", faults.with_value(m, "base_orientation", faults.NAN, 0)),
        ("non_finite", faults.with_value(m, "right_foot_wrench", faults.NAN, 5)),
        ("non_finite", faults.with_value(m, "joint_torque", faults.NAN, 19)),
        ("malformed", faults.with_value(m, "base_orientation", [0.5, 0, 0, 0], None)),
        ("malformed", faults.wrong_type_bytes()),
        ("malformed", faults.truncated(m.encode())),
        ("malformed", m.encode() + b"\x00"),
        ("malformed", b"garbage"),
    ]


@pytest.mark.parametrize("case", range(14))
def test_invalid_state_rejected_counted_last_valid_held(plant, jmap, case, caplog):
    rig = StateRig(plant)
    x_good, x_bad = make_x(plant, 1), make_x(plant, 2)
    rig.send(state_message(jmap, x_good, 1000, 1))
    kind, bad = _faulty(jmap, x_bad)[case]
    with caplog.at_level(logging.WARNING, "drake_dcm.lcm"):
        rig.send(bad)
        rig.send(bad if isinstance(bad, bytes) else faults.with_seq(bad, 11))
    assert rig.counts() == {kind: 2}
    np.testing.assert_array_equal(rig.out("plant_state"), x_good)
    assert rig.out("state_utime")[0] == 1000
    logged = [r for r in caplog.records if "rejected" in r.getMessage()]
    assert len(logged) == 1 and kind in logged[0].getMessage()     # logged once per kind
    rig.send(state_message(jmap, x_bad, 6000, 12))                  # recovers
    np.testing.assert_array_equal(rig.out("plant_state"), x_bad)


def test_decoder_accepts_decoded_message_objects(plant, jmap):
    """Input from LcmSubscriberSystem.Make(lcm_type=robot_state_t): works without LCM."""
    dec = RobotStateDecoder(plant)
    sim = Simulator(dec)
    ctx = sim.get_mutable_context()
    x = make_x(plant, 4)
    dec.GetInputPort("lcm_message").FixValue(ctx, AbstractValue.Make(
        state_message(jmap, x, 10, 1)))
    sim.AdvanceTo(0.003)
    np.testing.assert_array_equal(dec.GetOutputPort("plant_state").Eval(ctx), x)
    dec.GetInputPort("lcm_message").FixValue(ctx, AbstractValue.Make(RawLcmMessage(
        1, faults.wrong_type_bytes())))
    sim.AdvanceTo(0.006)
    assert dec.rejection_counts(ctx)["malformed"] == 1


def test_watchdog_trips_commands_damping_until_rearm(plant, jmap):
    rig = StateRig(plant, timeout=0.02)
    x = make_x(plant)
    for k in range(10):                                 # 1 message every 2 ms: healthy
        rig.send(state_message(jmap, x, 2000 * k, k + 1))
    assert rig.out("watchdog_tripped")[0] == 0 and rig.out("fresh")[0] == 1
    cmd = rig.command()
    assert cmd.mode == MODE_NORMAL and list(cmd.feedforward_torque) == [10.0] * N
    assert cmd.state_utime == 18000
    t_last = rig.t - 0.002
    rig.sim.AdvanceTo(t_last + 0.015)                   # silent, within the timeout
    assert rig.out("watchdog_tripped")[0] == 0
    rig.sim.AdvanceTo(t_last + 0.025)                   # beyond the timeout
    assert rig.out("watchdog_tripped")[0] == 1 and rig.out("fresh")[0] == 0
    rig.sim.AdvanceTo(rig.t + 0.002)
    cmd = rig.command()
    assert cmd.mode == MODE_DAMPING
    assert list(cmd.feedforward_torque) == [0.0] * N and list(cmd.stiffness) == [0.0] * N
    assert list(cmd.desired_velocity) == [0.0] * N and min(cmd.damping) > 0
    for k in range(10, 20):                             # states resume: still tripped
        rig.send(state_message(jmap, x, 2000 * k, k + 1))
    assert rig.out("watchdog_tripped")[0] == 1 and rig.command().mode == MODE_DAMPING
    rig.dec.rearm(rig.root)
    for k in range(20, 30):
        rig.send(state_message(jmap, x, 2000 * k, k + 1))
    assert rig.out("watchdog_tripped")[0] == 0 and rig.command().mode == MODE_NORMAL
    # invalid states do not feed the watchdog
    for k in range(15):
        rig.send(faults.with_value(state_message(jmap, x, 0, 100 + k), "joint_position",
                                   faults.NAN))
    assert rig.out("watchdog_tripped")[0] == 1


def test_watchdog_rearm_port_rising_edge(plant):
    dec = RobotStateDecoder(plant, timeout=0.01)
    sim = Simulator(dec)
    ctx = sim.get_mutable_context()
    dec.GetInputPort("rearm").FixValue(ctx, [0.0])
    sim.AdvanceTo(0.02)                         # never any state: trips from the start
    assert dec.GetOutputPort("watchdog_tripped").Eval(ctx)[0] == 1
    dec.GetInputPort("rearm").FixValue(ctx, [1.0])
    sim.AdvanceTo(0.022)
    assert dec.GetOutputPort("watchdog_tripped").Eval(ctx)[0] == 0
    sim.AdvanceTo(0.04)                         # held high: no second re-arm
    assert dec.GetOutputPort("watchdog_tripped").Eval(ctx)[0] == 1


# ------------------------------------------------------------------------------------
# controller side: command encoder
# ------------------------------------------------------------------------------------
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
    lcm.HandleSubscriptions(0)
    msgs = [robot_command_t.decode(d) for d in received]
    assert len(msgs) >= 15
    assert [m.seq for m in msgs] == sorted({m.seq for m in msgs})       # strictly increasing
    for m in msgs:
        for f in ("feedforward_torque", "desired_position", "desired_velocity", "stiffness",
                  "damping"):
            assert np.all(np.isfinite(getattr(m, f)))
        assert np.all(np.abs(m.feedforward_torque) <= jmap.limits[jmap.u_index])


# ------------------------------------------------------------------------------------
# robot-driver side: command decoder (joint PD)
# ------------------------------------------------------------------------------------
class DriverRig:
    def __init__(self, plant, x, timeout=0.01):
        self.lcm = DrakeLcm("memq://")
        b = DiagramBuilder()
        b.AddSystem(LcmInterfaceSystem(self.lcm))
        sub = b.AddSystem(make_raw_subscriber("ROBOT_COMMAND", self.lcm))
        self.dec = b.AddSystem(RobotCommandDecoder(plant, timeout=timeout))
        src = b.AddSystem(ConstantVectorSource(x))
        b.Connect(sub.get_output_port(), self.dec.GetInputPort("lcm_message"))
        b.Connect(src.get_output_port(), self.dec.GetInputPort("plant_state"))
        self.sim = Simulator(b.Build())
        self.sim.Initialize()
        self.root = self.sim.get_mutable_context()

    def send(self, msg, dt=0.002):
        self.lcm.Publish("ROBOT_COMMAND", msg if isinstance(msg, bytes) else msg.encode(),
                         None)
        self.sim.AdvanceTo(self.root.get_time() + dt)

    def out(self, name):
        return self.dec.GetOutputPort(name).Eval(self.dec.GetMyContextFromRoot(self.root))


def _command(plant, seq, ff, qd, vd, kp, kd, mode=MODE_NORMAL):
    enc = RobotCommandEncoder(plant)
    return enc.build(ff, qd, vd, kp, kd, mode, seq * 1000, seq, 0)


def test_command_decoder_pd_hold_and_timeout(plant, jmap):
    x = make_x(plant, 5)
    q, v = x[7:27], x[27 + 6:]          # actuator order == joint order for this model
    rig = DriverRig(plant, x, timeout=0.01)
    damp = rig.dec.damping_gains
    np.testing.assert_allclose(rig.out("actuation"), -damp * v)     # no command yet
    assert rig.out("command_timed_out")[0] == 1
    ff, qd, vd = np.linspace(-5, 5, N), q + 0.01, np.full(N, 0.1)
    kp, kd = np.full(N, 300.0), np.full(N, 4.0)
    rig.send(_command(plant, 1, ff, qd, vd, kp, kd))
    expect = np.clip(ff + kp * (qd - q) + kd * (vd - v), -jmap.limits, jmap.limits)
    np.testing.assert_allclose(rig.out("actuation"), expect, atol=1e-9)
    assert rig.out("command_timed_out")[0] == 0
    rig.sim.AdvanceTo(rig.root.get_time() + 0.007)                   # held between messages
    np.testing.assert_allclose(rig.out("actuation"), expect, atol=1e-9)
    rig.sim.AdvanceTo(rig.root.get_time() + 0.005)                   # > timeout: damping
    assert rig.out("command_timed_out")[0] == 1 and rig.out("command_mode")[0] == MODE_DAMPING
    np.testing.assert_allclose(rig.out("actuation"), -damp * v)
    rig.send(_command(plant, 2, ff, qd, vd, kp, kd, MODE_HOLD))       # resumes
    np.testing.assert_allclose(rig.out("actuation"), np.clip(
        kp * (qd - q) - kd * v, -jmap.limits, jmap.limits), atol=1e-9)
    rig.send(_command(plant, 3, ff, qd, vd, kp, kd, MODE_DAMPING))
    np.testing.assert_allclose(rig.out("actuation"), -rig.dec.damping_gains * v)
    # huge gains: clipped to the effort limits
    rig.send(_command(plant, 4, ff * 1e3, qd, vd, kp, kd))
    assert np.all(np.abs(rig.out("actuation")) <= jmap.limits)
    assert np.any(np.abs(rig.out("actuation")) == jmap.limits)


def test_command_decoder_rejects_faults(plant, jmap):
    x = make_x(plant, 6)
    rig = DriverRig(plant, x, timeout=1.0)
    z, one = np.zeros(N), np.ones(N)
    good = _command(plant, 5, one, z, z, z, z)
    rig.send(good)
    held = rig.out("actuation").copy()
    np.testing.assert_allclose(held, one)
    bad = [
        faults.with_value(good, "feedforward_torque", faults.NAN, 2),
        faults.with_value(good, "stiffness", faults.INF, 0),
        faults.drop_joint(good),
        faults.rename_joint(good, 0, "tail_wag"),
        faults.with_value(good, "mode", 7, None),
        faults.with_value(good, "damping", -1.0, 0),
        faults.wrong_type_bytes(),
        faults.truncated(good.encode()),
        good.encode(),                                     # exact re-send: duplicate
        faults.with_seq(good, 4),
    ]
    for k, m in enumerate(bad):
        rig.send(m if isinstance(m, bytes) or k >= 8 else faults.with_seq(m, 6 + k))
    np.testing.assert_allclose(rig.out("actuation"), held)
    assert counts(rig.dec.rejection_counts(rig.root)) == {
        "non_finite": 2, "joint_count": 1, "unknown_joint": 1, "malformed": 4,
        "duplicate": 1, "out_of_order": 1}


# ------------------------------------------------------------------------------------
# builders: the full loop controller <-> driver over one memq:// bus
# ------------------------------------------------------------------------------------
def test_full_loop_builders_and_status(plant, jmap):
    x = make_x(plant, 7)
    lcm = DrakeLcm("memq://")
    status = []
    lcm.Subscribe("CONTROLLER_STATUS", status.append)
    b = DiagramBuilder()
    ctl = add_robot_lcm_interface(b, plant, lcm, n_footsteps=2)
    drv = add_robot_lcm_driver(b, plant, lcm, add_interface_system=False)
    for port, val in ((drv["plant_state"], x), (ctl["joint_torques"], np.full(N, 1e4)),
                      (ctl["status_dcm"], [0.1, 0.0, 0.8]),
                      (ctl["status_footsteps"], [0, 0.1, 0, 0.3, -0.1, 0])):
        src = b.AddSystem(ConstantVectorSource(np.asarray(val, float)))
        b.Connect(src.get_output_port(), port)
    for name in ("plant_state", "joint_torques", "watchdog_tripped"):
        assert name in ctl
    sim = Simulator(b.Build())
    sim.AdvanceTo(0.1)
    root = sim.get_context()
    dec = ctl["systems"]["decoder"]
    np.testing.assert_array_equal(ctl["plant_state"].Eval(dec.GetMyContextFromRoot(root)), x)
    assert ctl["watchdog_tripped"].Eval(dec.GetMyContextFromRoot(root))[0] == 0
    cdec = drv["systems"]["command_decoder"]
    np.testing.assert_array_equal(drv["actuation"].Eval(cdec.GetMyContextFromRoot(root)),
                                  jmap.limits)
    lat = cdec.GetOutputPort("command_latency").Eval(cdec.GetMyContextFromRoot(root))[0]
    assert 0 < lat <= 0.01
    lcm.HandleSubscriptions(0)
    from drake_dcm.lcmtypes import controller_status_t
    s = controller_status_t.decode(status[-1])
    assert s.num_footsteps == 2 and list(s.footsteps[1]) == [0.3, -0.1, 0.0]
    assert list(s.dcm) == [0.1, 0.0, 0.8] and s.watchdog_state == 0
    # a wrong-type message on the state channel shows in the status
    lcm.Publish("ROBOT_STATE", faults.wrong_type_bytes(), None)
    sim.AdvanceTo(0.13)
    lcm.HandleSubscriptions(0)
    assert controller_status_t.decode(status[-1]).rejected_malformed >= 1


def test_status_encoder_defaults_are_finite():
    st = ControllerStatusEncoder(n_footsteps=1)
    sim = Simulator(st)
    ctx = sim.get_mutable_context()
    st.GetInputPort("cop").FixValue(ctx, [np.nan, 0.2])
    st.GetInputPort("rejection_counts").FixValue(ctx, [1, 2, 3, 4, 5, 6])
    sim.AdvanceTo(0.011)
    m = st.get_output_port().Eval(ctx)
    assert list(m.cop) == [0.0, 0.2] and m.wbc_status == 0 and m.seq == 2
    assert (m.dropped_out_of_order, m.rejected_malformed, m.rejected_nan,
            m.rejected_joint_mismatch) == (3, 3, 4, 11)
    assert len(REJECT_KINDS) == 6
