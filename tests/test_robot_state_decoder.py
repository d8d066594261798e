"""RobotStateDecoder: validation, rejection counts, watchdog and re-arm, state in the Context."""
import logging

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator

from drake_dcm.lcm_io import faults
from drake_dcm.lcm_io.joint_map import JointMap, state_message
from drake_dcm.lcm_io.raw import RawLcmMessage
from drake_dcm.lcm_io.validation import MODE_DAMPING, MODE_NORMAL
from drake_dcm.systems.lcm.robot_state_decoder import RobotStateDecoder

from lcm_helpers import N, StateRig, humanoid_plant, make_x


@pytest.fixture(scope="module")
def plant():
    return humanoid_plant()


@pytest.fixture(scope="module")
def jmap(plant):
    return JointMap(plant)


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
        ("wrong_type", faults.wrong_type_bytes()),
        ("truncated", faults.truncated(m.encode())),
        ("truncated", m.encode()[:5]),
        ("oversized", m.encode() + b"\x00"),
        ("wrong_type", b"garbage"),
        ("truncated", m.encode()[:24] + (2 ** 31 - 1).to_bytes(4, "big") + b"\0" * 60),
        ("malformed", m.encode()[:24] + (-3).to_bytes(4, "big", signed=True) + b"\0" * 60),
    ]


@pytest.mark.parametrize("case", range(17))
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
    assert dec.rejection_counts(ctx)["wrong_type"] == 1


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


@pytest.mark.parametrize("ahead, gap, trips", [(0.025, 0.03, False), (0.0, 0.03, True),
                                              (3600.0, 0.03, False), (3600.0, 0.045, True)])
def test_watchdog_counts_a_state_from_its_own_time_at_most_a_timeout_past_receipt(
        plant, jmap, ahead, gap, trips):
    """A 20 ms timeout and states ``gap`` apart on the decoder's clock: a stream whose
    states are 25 ms ahead of that clock (a controller catching up behind the robot) is
    fresh at 30 ms gaps; the same stream with its states' times equal to their receipt
    trips. A clock an hour ahead extends a state's freshness by one timeout only: fresh
    at 30 ms gaps, tripped at 45. Once the stream stops, each trips within two timeouts."""
    rig = StateRig(plant, timeout=0.02)
    x = make_x(plant)
    t0 = rig.t
    rig.send(state_message(jmap, x, 0, 1), dt=0.01)     # the clocks' origin
    for k in range(1, 8):
        utime = int(round((rig.t - t0 + ahead) * 1e6))
        rig.send(state_message(jmap, x, utime, k + 1), dt=gap if k < 7 else 0.001)
    assert rig.out("watchdog_tripped")[0] == float(trips)
    t_last = rig.t - 0.001
    rig.sim.AdvanceTo(t_last + 0.04 + 0.003)       # (+ the decoder's polling periods)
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


def test_preload_rearm_and_a_cloned_context_branch(plant, jmap):
    """The decoder's memory is its Context's: a preloaded state, then two branches of a
    cloned Context fed different messages evolve independently."""
    dec = RobotStateDecoder(plant, timeout=0.01)
    sim = Simulator(dec)
    ctx = sim.get_mutable_context()
    x0, x1, x2 = make_x(plant, 1), make_x(plant, 2), make_x(plant, 3)
    assert dec.preload(ctx, state_message(jmap, x0, 0, 1).encode())
    assert not dec.preload(ctx, faults.with_value(state_message(jmap, x0, 0, 2),
                                                  "joint_position", faults.NAN))
    np.testing.assert_array_equal(dec.GetOutputPort("plant_state").Eval(ctx), x0)
    assert dec.rejection_counts(ctx)["non_finite"] == 1
    branch = ctx.Clone()
    port = dec.GetInputPort("lcm_message")
    port.FixValue(ctx, AbstractValue.Make(RawLcmMessage(1, state_message(jmap, x1, 1000, 3)
                                                        .encode())))
    port.FixValue(branch, AbstractValue.Make(RawLcmMessage(1, state_message(jmap, x2, 1000, 3)
                                                           .encode())))
    sim.AdvanceTo(0.005)
    other = Simulator(dec, branch)
    other.AdvanceTo(0.005)
    np.testing.assert_array_equal(dec.GetOutputPort("plant_state").Eval(ctx), x1)
    np.testing.assert_array_equal(dec.GetOutputPort("plant_state").Eval(branch), x2)
    other.AdvanceTo(0.03)                       # the branch alone goes silent and trips
    assert dec.is_tripped(branch) and not dec.is_tripped(ctx)
    dec.rearm(branch)
    assert not dec.is_tripped(branch)
    assert dec.GetOutputPort("accepted_count").Eval(ctx)[0] == 2
