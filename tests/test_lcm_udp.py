"""lcm_udp: URL parsing, and the wire format against python lcm on the loopback."""
import time

import pytest

from drake_dcm.lcm_io.udp import UdpmBus, parse_udpm_url

URL = "udpm://239.255.76.67:7667?ttl=0"


def test_parse_url():
    assert parse_udpm_url(URL) == ("239.255.76.67", 7667, 0, 2 ** 21)
    assert parse_udpm_url("udpm://239.1.2.3:5000?ttl=1&recv_buf_size=4096") == \
        ("239.1.2.3", 5000, 1, 4096)
    for bad in ("udpm://10.0.0.1:7667", "udpm://239.255.76.67:7667?tll=0", "memq://",
                "udpm://robot:7667"):
        with pytest.raises(ValueError):
            parse_udpm_url(bad)


@pytest.fixture()
def bus():
    try:
        b = UdpmBus(URL)
    except OSError:
        pytest.skip("no multicast route on lo (ip route add 224.0.0.0/4 dev lo)")
    yield b
    b.close()


def _drain(handle, until, timeout=1.0):
    t0 = time.monotonic()
    while not until() and time.monotonic() - t0 < timeout:
        handle(10)


def test_round_trip_and_python_lcm_interop(bus):
    lcm = pytest.importorskip("lcm")
    other = lcm.LCM(URL)
    got_lcm, got_bus = [], []
    other.subscribe("TEST_A", lambda ch, data: got_lcm.append(data))
    bus.subscribe("TEST_B", lambda ch, data: got_bus.append((ch, data)))
    other.handle_timeout(1)                  # python lcm joins the group lazily
    bus.handle_timeout(0)
    payloads = [bytes([i]) * (100 * i + 1) for i in range(5)]
    for p in payloads:
        bus.publish("TEST_A", p)             # bus -> python lcm
        other.publish("TEST_B", p)           # python lcm -> bus
        bus.publish("TEST_C", p)             # nobody listens: read and dropped
    _drain(other.handle_timeout, lambda: len(got_lcm) == len(payloads))
    _drain(bus.handle_timeout, lambda: len(got_bus) == len(payloads))
    assert got_lcm == payloads
    assert got_bus == [("TEST_B", p) for p in payloads]
