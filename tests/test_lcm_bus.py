"""lcm_io.bus: the one LCM stack (Drake's DrakeLcm on the URL, LcmInterfaceSystem pumping
it). URLs are checked before use; over real UDP multicast on the loopback, fragmented,
truncated and oversized messages and messages of another type on the robot's state
channel are rejected, counted and logged once per kind, never a crash and never NaN."""
import logging
import os
import time

import numpy as np
import pytest
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.lcm import LcmInterfaceSystem

from drake_dcm.errors import UserError
from drake_dcm.lcm_io import faults
from drake_dcm.lcm_io.bus import open_lcm, parse_udpm_url, pump
from drake_dcm.lcm_io.joint_map import JointMap, state_bytes
from drake_dcm.lcm_io.raw import make_raw_subscriber
from drake_dcm.lcm_io.wire import STATE, name_block
from drake_dcm.systems.lcm.robot_state_decoder import RobotStateDecoder

from lcm_helpers import counts, humanoid_plant, make_x

# a port of its own: other LCM tests (and processes) use LCM's default 7667
URL = "udpm://239.255.76.67:7681?ttl=0"
LIMIT = 65499 - 9           # liblcm: a payload plus its channel above this is fragmented


def test_parse_udpm_url():
    assert parse_udpm_url("udpm://239.255.76.67:7667?ttl=0") == ("239.255.76.67", 7667, 0)
    assert parse_udpm_url("udpm://239.1.2.3:5000?ttl=1&recv_buf_size=4096") == \
        ("239.1.2.3", 5000, 1)
    for bad in ("udpm://10.0.0.1:7667", "udpm://239.255.76.67:7667?tll=0", "memq://",
                "udpm://robot:7667", "udpm://239.1.1.1:99999", "udpm://239.1.1:7667",
                "udpm://239.1.1.1:7667?ttl=x"):
        with pytest.raises(ValueError):
            parse_udpm_url(bad)


@pytest.mark.parametrize("url", ["udpm://10.0.0.1:7667", "tcpq://localhost:7700",
                                 "udpm://239.255.76.67:7667?tll=0"])
def test_open_lcm_refuses_what_drake_lcm_would_accept_silently(url):
    with pytest.raises(UserError, match="cannot open LCM URL"):
        open_lcm(url)


@pytest.fixture(scope="module")
def bus():
    try:
        return open_lcm(URL)
    except UserError:
        pytest.skip("no multicast route on lo (ip route add 224.0.0.0/4 dev lo)")


@pytest.fixture(scope="module")
def plant():
    return humanoid_plant()


def test_a_subscription_holds_the_first_message_since_it_was_handled(bus):
    """What the controller loop's waits rely on (they handle the bus as states arrive): on
    udpm:// a DrakeLcm subscription keeps the first of the messages that arrived since it
    was last handled and drops the later ones."""
    channel = f"BUS_HOLD_{os.getpid()}"
    got = []
    bus.Subscribe(channel, got.append)
    sender = DrakeLcm(URL)
    for k in range(5):
        sender.Publish(channel, bytes([k]) * 1000)
        time.sleep(0.001)
    time.sleep(0.05)
    while pump(bus, 0):
        pass
    # one message, not the newest (the first that arrived: 0 unless UDP lost it)
    assert len(got) == 1 and got[0][0] < 4
    sender.Publish(channel, bytes([5]) * 1000)
    t0 = time.monotonic()
    while len(got) < 2 and time.monotonic() - t0 < 2.0:
        pump(bus, 10)
    assert len(got) == 2 and got[1][0] == 5


def test_open_lcm_round_trip_fragmented_too(bus):
    """Payloads up to 200 kB (LC03 fragments above one datagram) arrive whole. (DrakeLcm
    queues one message per subscription between two handles: each is handled before
    the next is sent.)"""
    channel = f"BUS_TEST_{os.getpid()}"
    got = []
    bus.Subscribe(channel, got.append)
    sender = DrakeLcm(URL)
    sizes = (1, 1000, LIMIT - len(channel), LIMIT + 1, 200000)
    for k, size in enumerate(sizes):
        # UDP may drop a datagram when the receive buffer is full (a loaded machine); a
        # message lost whole is sent again, up to three times: what is tested is that the
        # fragments that arrive are put together
        for _ in range(3):
            sender.Publish(channel, bytes([k]) * size)
            t0 = time.monotonic()
            while len(got) <= k and time.monotonic() - t0 < 2.0:
                pump(bus, 10)
            if len(got) > k:
                break
    assert [len(g) for g in got] == list(sizes)
    assert all(g == bytes([k]) * len(g) for k, g in enumerate(got))


def test_bad_messages_over_udp_are_rejected_by_kind(bus, plant, caplog):
    """A decoder behind a real udpm:// DrakeLcm: messages above one datagram arrive
    fragmented (LC03) and reassembled by liblcm, and are rejected like the rest."""
    channel = f"ROBOT_STATE_{os.getpid()}"
    b = DiagramBuilder()
    b.AddSystem(LcmInterfaceSystem(bus))
    sub = b.AddSystem(make_raw_subscriber(channel, bus))
    dec = b.AddSystem(RobotStateDecoder(plant, timeout=10.0))
    b.Connect(sub.get_output_port(), dec.GetInputPort("lcm_message"))
    sim = Simulator(b.Build())
    sim.Initialize()
    root = sim.get_mutable_context()
    jm = JointMap(plant)
    sender = DrakeLcm(URL)
    seen = []
    bus.Subscribe(channel, lambda d: seen.append(len(d)))

    def send(data):
        n = len(seen)
        sender.Publish(channel, data)
        t0 = time.monotonic()
        while len(seen) == n and time.monotonic() - t0 < 2.0:
            sim.AdvanceTo(root.get_time() + 0.001)
        assert len(seen) == n + 1, "the message did not arrive"
        sim.AdvanceTo(root.get_time() + 0.002)       # the decoder's next poll
        ctx = dec.GetMyContextFromRoot(root)
        x = dec.GetOutputPort("plant_state").Eval(ctx)
        assert np.all(np.isfinite(x))
        return x

    x_good = make_x(plant, 3)
    good = state_bytes(jm, x_good, 1000, 1)
    np.testing.assert_array_equal(send(good), x_good)
    # a robot_state_t of 3000 joints: ~100 kB, sent in LC03 fragments, well formed
    n = 3000
    names = [f"j{i}" for i in range(n)]
    big = STATE.join((2000, 2), n, name_block(names), np.zeros(3 * n + 25))
    assert len(big) > LIMIT
    bad = [("joint_count", big),
           ("oversized", state_bytes(jm, x_good, 3000, 3) + bytes(100000)),   # fragmented
           ("oversized", state_bytes(jm, x_good, 3500, 4) + b"\0"),
           ("truncated", state_bytes(jm, x_good, 4000, 5)[:-9]),
           ("wrong_type", faults.wrong_type_bytes()),
           ("wrong_type", bytes(100000))]                                      # fragmented
    with caplog.at_level(logging.WARNING, "drake_dcm.lcm"):
        for _, data in bad + bad:
            np.testing.assert_array_equal(send(data), x_good)   # the last valid state held
    want = {}
    for kind, _ in bad + bad:
        want[kind] = want.get(kind, 0) + 1
    assert counts(dec.rejection_counts(root)) == want
    logged = [r.getMessage() for r in caplog.records if "rejected" in r.getMessage()]
    assert sorted(m.split("(kind '")[1].split("'")[0] for m in logged) == sorted(want)
    x_new = make_x(plant, 4)
    np.testing.assert_array_equal(send(state_bytes(jm, x_new, 9000, 9)), x_new)  # recovers
