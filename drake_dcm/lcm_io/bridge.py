"""The processes' network side: LCM between a network URL and the diagram's in-process bus."""
from __future__ import annotations

import contextlib
import os
import sys

from drake_dcm.errors import UserError


@contextlib.contextmanager
def _quiet_stderr():
    """Silence C-level stderr (liblcm prints its own error line)."""
    sys.stderr.flush()
    fd = os.dup(2)
    try:
        with open(os.devnull, "w") as dn:
            os.dup2(dn.fileno(), 2)
            yield
    finally:
        os.dup2(fd, 2)
        os.close(fd)


class LcmBridge:
    """The network side of a process: the network bus (``udpm://``:
    :class:`drake_dcm.lcm_io.udp.UdpmBus`; another LCM URL: python ``lcm.LCM(url)``) <->
    an in-process ``DrakeLcm("memq://")`` (``local``) that the diagram uses.

    Why: ``DrakeLcm.HandleSubscriptions`` on ``udpm://`` hands over at most one
    datagram per call, so a busy 1 kHz loop leaves messages in the kernel until they
    are lost; draining the socket at every pump receives them all, without python
    lcm's receive thread, which wakes for every datagram on the group (our own
    looped-back ones too). ``inbound`` channels are copied network -> local,
    ``outbound`` local -> network (never both: udpm loops our own messages back)."""

    def __init__(self, url: str, inbound, outbound):
        from pydrake.lcm import DrakeLcm
        try:
            with _quiet_stderr():
                if url.startswith("udpm://"):
                    from drake_dcm.lcm_io.udp import UdpmBus
                    self.net = UdpmBus(url)
                else:
                    import lcm as _lcm
                    self.net = _lcm.LCM(url)
        except Exception:  # noqa: BLE001
            raise UserError(f"cannot open LCM URL {url!r} (bad scheme, address or port, "
                              "or no multicast route: ip route add 224.0.0.0/4 dev lo)")
        self.url = url
        self.local = DrakeLcm("memq://")
        self.received = {ch: 0 for ch in inbound}
        for ch in inbound:
            self.net.subscribe(ch, self._in)
        for ch in outbound:
            self.local.Subscribe(ch, lambda data, ch=ch: self.net.publish(ch, data))

    def _in(self, channel, data):
        self.received[channel] = self.received.get(channel, 0) + 1
        self.local.Publish(channel, data)

    def pump(self, timeout_ms: int = 0) -> int:
        """Deliver everything pending both ways; wait up to ``timeout_ms`` for the first
        network message. Returns the number of network messages received."""
        n = 0
        drain(self.local)
        if self.net.handle_timeout(int(timeout_ms)) > 0:
            n += 1
            while self.net.handle_timeout(0) > 0:
                n += 1
        drain(self.local)
        return n


def open_lcm(url: str, inbound=(), outbound=()):
    """(DrakeLcm for the diagram, LcmBridge or None) for ``url``: ``memq://`` is used
    directly, anything else through an :class:`LcmBridge`; UserError (exit 2) if the
    URL cannot be opened."""
    from pydrake.lcm import DrakeLcm
    if url.startswith("memq://"):
        return DrakeLcm(url), None
    bridge = LcmBridge(url, inbound, outbound)
    return bridge.local, bridge


def pump(lcm, bridge=None, timeout_ms: int = 0) -> int:
    if bridge is not None:
        return bridge.pump(timeout_ms)
    n = lcm.HandleSubscriptions(int(timeout_ms))
    return n + drain(lcm)


def drain(lcm, limit: int = 10000) -> int:
    """Handle every pending message of a DrakeLcm (the subscriber systems keep the
    newest)."""
    n = 0
    while n < limit and lcm.HandleSubscriptions(0) > 0:
        n += 1
    return n

