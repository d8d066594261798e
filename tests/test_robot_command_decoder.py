"""RobotCommandDecoder: the joint PD, hold between messages, damping on timeout, rejections."""
import numpy as np
import pytest

from drake_dcm.lcm_io import faults
from drake_dcm.lcm_io.joint_map import JointMap
from drake_dcm.lcm_io.validation import MODE_DAMPING, MODE_HOLD

from lcm_helpers import N, DriverRig, counts, humanoid_plant, make_x
from lcm_helpers import command_message as _command


@pytest.fixture(scope="module")
def plant():
    return humanoid_plant()


@pytest.fixture(scope="module")
def jmap(plant):
    return JointMap(plant)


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
        "non_finite": 2, "joint_count": 1, "unknown_joint": 1, "malformed": 2,
        "wrong_type": 1, "truncated": 1, "duplicate": 1, "out_of_order": 1}
