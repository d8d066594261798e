"""The LCM interface builders (stations/lcm_interface.py): the full loop controller <-> driver
over one memq:// bus, what they read from the scenario's ``lcm`` section, and the raw
serializer. Each system has its own test module (test_robot_state_decoder.py, ...)."""
import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.lcm import LcmInterfaceSystem
from pydrake.systems.primitives import ConstantVectorSource

from drake_dcm.config.lcm import LcmConfig
from drake_dcm.lcm_io import faults
from drake_dcm.lcm_io.joint_map import JointMap, default_damping_gains
from drake_dcm.lcm_io.raw import RawLcmMessage, RawLcmSerializer, make_raw_subscriber
from drake_dcm.stations.lcm_interface import add_robot_lcm_driver, add_robot_lcm_interface

from lcm_helpers import N, humanoid_plant, make_x


@pytest.fixture(scope="module")
def plant():
    return humanoid_plant()


@pytest.fixture(scope="module")
def jmap(plant):
    return JointMap(plant)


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


def test_builders_read_the_lcm_section(plant, jmap):
    """Channels, timeouts, periods and damping gains come from the LcmConfig; an empty
    status channel adds no status blocks."""
    cfg = LcmConfig(state_channel="S", command_channel="C", status_channel="",
                    watchdog_timeout=0.007, command_timeout=0.03, state_period=0.002,
                    quaternion_tolerance=0.2, damping_leg=11.0, damping_upper=3.0)
    lcm = DrakeLcm("memq://")
    seen = {"S": 0, "C": 0}
    for ch in seen:
        lcm.Subscribe(ch, lambda d, ch=ch: seen.__setitem__(ch, seen[ch] + 1))
    b = DiagramBuilder()
    ctl = add_robot_lcm_interface(b, plant, lcm, cfg, period=0.004)
    drv = add_robot_lcm_driver(b, plant, lcm, cfg, add_interface_system=False)
    assert not any(k.startswith("status_") for k in ctl)
    assert "status_encoder" not in ctl["systems"]
    dec, enc = ctl["systems"]["decoder"], ctl["systems"]["command_encoder"]
    assert (dec.timeout, dec.period, dec.quat_tol) == (0.007, 0.004, 0.2)
    assert (enc.period, enc.offset) == (0.004, pytest.approx(0.0002))
    cdec = drv["systems"]["command_decoder"]
    assert (cdec.timeout, cdec.period) == (0.03, 0.002)
    assert drv["systems"]["state_encoder"].period == 0.002
    gains = jmap.to_actuator_order(default_damping_gains(cfg), np.arange(N))
    np.testing.assert_array_equal(enc.damping_gains, gains)
    np.testing.assert_array_equal(cdec.damping_gains, gains)
    for port, val in ((drv["plant_state"], make_x(plant, 3)),
                      (ctl["joint_torques"], np.zeros(N))):
        src = b.AddSystem(ConstantVectorSource(val))
        b.Connect(src.get_output_port(), port)
    sim = Simulator(b.Build())
    sim.AdvanceTo(0.1)
    lcm.HandleSubscriptions(0)
    assert 45 <= seen["S"] <= 51 and 22 <= seen["C"] <= 26
    assert ctl["watchdog_tripped"].Eval(dec.GetMyContextFromRoot(sim.get_context()))[0] == 0


def test_driver_with_faults_exports_the_publisher_counters(plant):
    lcm = DrakeLcm("memq://")
    b = DiagramBuilder()
    drv = add_robot_lcm_driver(b, plant, lcm, state_faults=faults.StreamFaults(
        cut_start=0.0, cut_duration=0.01))
    src = b.AddSystem(ConstantVectorSource(make_x(plant, 4)))
    b.Connect(src.get_output_port(), drv["plant_state"])
    sim = Simulator(b.Build())
    sim.AdvanceTo(0.0201)
    pub = drv["systems"]["state_publisher"]
    np.testing.assert_array_equal(
        drv["publisher_counters"].Eval(pub.GetMyContextFromRoot(sim.get_context())),
        [11, 0, 10, 0])                          # ticks at 0.05, 1.05, ..., 20.05 ms


def test_raw_serializer_counts_in_the_subscriber_context():
    """The message count is the held message's + 1: an exact re-send is a new message,
    and a cloned Context continues its own count."""
    ser = RawLcmSerializer()
    value = AbstractValue.Make(RawLcmMessage())
    ser.Deserialize(b"ab", value)
    ser.Deserialize(b"ab", value)
    assert value.get_value() == RawLcmMessage(2, b"ab")
    assert ser.Serialize(value) == b"ab"
    lcm = DrakeLcm("memq://")
    b = DiagramBuilder()
    b.AddSystem(LcmInterfaceSystem(lcm))
    sub = b.AddSystem(make_raw_subscriber("X", lcm))
    diagram = b.Build()
    sim = Simulator(diagram)
    for k in range(3):
        lcm.Publish("X", b"m", None)
        sim.AdvanceTo(0.001 * (k + 1))
    root = sim.get_context()
    assert sub.get_output_port().Eval(sub.GetMyContextFromRoot(root)) == RawLcmMessage(3, b"m")
    branch = Simulator(diagram, root.Clone())
    lcm.Publish("X", b"n", None)
    branch.AdvanceTo(0.005)
    got = sub.get_output_port().Eval(sub.GetMyContextFromRoot(branch.get_context()))
    assert got == RawLcmMessage(4, b"n")
    assert sub.get_output_port().Eval(sub.GetMyContextFromRoot(root)).count == 3
