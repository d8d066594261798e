"""The processes' LCM: one Drake ``DrakeLcm`` per process, on the network URL itself.

The diagrams publish and subscribe on it directly and ``LcmInterfaceSystem`` pumps its
subscriptions at every simulator step; the processes' own waits (the first state, the
robot's hold, the pacing of one clock to the other) call :func:`pump`. liblcm's
``udpm://`` provider reassembles fragmented (LC03) messages. A DrakeLcm subscription
holds one message between two handlings, the first to arrive: the later ones are
dropped (on ``memq://`` every one is delivered). A loop that reads the newest state must
therefore handle the bus as states arrive, not after a wait
(:meth:`~drake_dcm.apps.controller_process.ControllerProcess.advance_to`).
``drake-dcm bench --lcm`` (:mod:`drake_dcm.apps.bench_lcm`)
measured this stack against python ``lcm`` and a hand-written socket transport, both
bridged into an in-process bus: it is the fastest of the three and the only one without
a copy of every message.

``DrakeLcm`` does not refuse a URL it cannot open (liblcm prints an error and the
instance stays silent), so :func:`open_lcm` checks the URL first and, for ``udpm://``,
that a message sent comes back (which needs a multicast route on the interface).
"""
from __future__ import annotations

import contextlib
import os
import socket
import sys
import time
from urllib.parse import parse_qs, urlparse

from drake_dcm.errors import UserError

UDPM_OPTIONS = ("ttl", "recv_buf_size")


@contextlib.contextmanager
def _quiet_stderr():
    """Silence C-level stderr (liblcm prints its own error lines)."""
    sys.stderr.flush()
    fd = os.dup(2)
    try:
        with open(os.devnull, "w") as dn:
            os.dup2(dn.fileno(), 2)
            yield
    finally:
        os.dup2(fd, 2)
        os.close(fd)


def parse_udpm_url(url: str) -> tuple[str, int, int]:
    """(group, port, ttl) of ``udpm://GROUP:PORT?ttl=N`` (LCM's defaults 239.255.76.67,
    7667, ttl 0); ValueError naming what is wrong."""
    u = urlparse(url)
    if u.scheme != "udpm":
        raise ValueError(f"not a udpm:// URL: {url!r}")
    opts = {k: v[-1] for k, v in parse_qs(u.query, keep_blank_values=bool(u.query)).items()}
    unknown = set(opts) - set(UDPM_OPTIONS)
    if unknown:
        raise ValueError(f"unknown udpm option(s) {sorted(unknown)}")
    group = u.hostname or "239.255.76.67"
    try:
        first_octet = socket.inet_aton(group)[0]
        port = u.port or 7667
    except (OSError, ValueError):
        raise ValueError(f"{u.netloc!r} is not an IPv4 address and port") from None
    if group.count(".") != 3 or first_octet >> 4 != 0xE:
        raise ValueError(f"{group} is not a multicast address")
    try:
        ttl = int(opts.get("ttl", 0))
        int(opts.get("recv_buf_size", 0))
    except ValueError:
        raise ValueError("ttl and recv_buf_size must be integers") from None
    return group, port, ttl


def _loops_back(lcm, timeout: float = 0.5) -> bool:
    """Whether a message published on ``lcm`` comes back to it within ``timeout`` s
    (the probe's subscription stays: pydrake's subscriptions live as long as the
    DrakeLcm; its channel is private to the process)."""
    channel = f"DRAKE_DCM_PROBE_{os.getpid()}_{id(lcm)}"
    got = []
    lcm.Subscribe(channel, got.append)
    t0 = time.monotonic()
    next_send = t0
    while not got and time.monotonic() - t0 < timeout:
        if time.monotonic() >= next_send:
            lcm.Publish(channel, b"")
            next_send += 0.05
        lcm.HandleSubscriptions(10)
    return bool(got)


def open_lcm(url: str):
    """The process's DrakeLcm on ``url`` (``memq://`` in-process, or ``udpm://``);
    UserError (exit 2) if the URL is malformed or does not work here."""
    from pydrake.lcm import DrakeLcm
    if url.startswith("memq://"):
        return DrakeLcm(url)
    hint = "(expected memq:// or udpm://GROUP:PORT?ttl=N)"
    try:
        group, port, _ = parse_udpm_url(url)
    except ValueError as e:
        raise UserError(f"cannot open LCM URL {url!r}: {e} {hint}") from None
    with _quiet_stderr():
        lcm = DrakeLcm(url)
        ok = _loops_back(lcm)
    if not ok:
        raise UserError(f"cannot open LCM URL {url!r}: no message comes back on "
                        f"{group}:{port} (no multicast route? ip route add 224.0.0.0/4 "
                        "dev lo)")
    return lcm


def pump(lcm, timeout_ms: int = 0) -> int:
    """Handle the messages held by ``lcm``'s subscriptions (one each, the first since the
    last handling, on ``udpm://``), waiting up to ``timeout_ms`` for the first one; the
    number handled."""
    return lcm.HandleSubscriptions(int(timeout_ms))
