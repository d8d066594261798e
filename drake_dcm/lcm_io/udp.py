"""LCM's UDP multicast transport (``udpm://GROUP:PORT?ttl=N``) on plain sockets.

The processes' network side (:class:`drake_dcm.lcm_io.bridge.LcmBridge`). The python
``lcm`` package receives in a thread of its own that wakes for every datagram on the
group, our own included (multicast loops them back to every socket on the host), which
costs each process CPU at 1.6 kHz of traffic. Here the main loop reads the socket
itself when it pumps, a datagram on a channel nobody subscribed to costs one ``recv``,
and the kernel buffer (``recv_buf_size``, default 2 MB) holds what arrives while the
loop is busy.

Wire format (LCM's "short" message, every message of ours is far below its 64 kB):
``uint32 0x4c433032 ("LC02") | uint32 sequence number | channel, NUL | payload``, all
big-endian. Fragmented ("LC03") messages are not sent, and are dropped on receipt
(counted in ``ignored``).
"""
from __future__ import annotations

import select
import socket
import struct
from urllib.parse import parse_qs, urlparse

MAGIC_SHORT = 0x4c433032
MAX_DATAGRAM = 65499            # LCM's limit of a short message (header included)
_HEAD = struct.Struct(">II")


def parse_udpm_url(url: str) -> tuple[str, int, int, int]:
    """(group, port, ttl, recv_buf_size) of ``udpm://GROUP:PORT?ttl=N&recv_buf_size=B``
    (LCM's defaults 239.255.76.67, 7667, ttl 0); ValueError if malformed."""
    u = urlparse(url)
    if u.scheme != "udpm":
        raise ValueError(f"not a udpm:// URL: {url!r}")
    opts = {k: v[-1] for k, v in parse_qs(u.query, strict_parsing=bool(u.query)).items()}
    unknown = set(opts) - {"ttl", "recv_buf_size"}
    if unknown:
        raise ValueError(f"unknown udpm option(s) {sorted(unknown)}")
    group = u.hostname or "239.255.76.67"
    try:
        first_octet = socket.inet_aton(group)[0]
    except OSError:
        raise ValueError(f"{group!r} is not an IPv4 address") from None
    if first_octet >> 4 != 0xE:
        raise ValueError(f"{group} is not a multicast address")
    return group, u.port or 7667, int(opts.get("ttl", 0)), int(opts.get("recv_buf_size",
                                                                        2 ** 21))


class UdpmBus:
    """The ``lcm.LCM`` calls the bridge uses: ``subscribe(channel, handler)`` (one
    handler per channel, called ``handler(channel, data)``), ``publish(channel, data)``
    and ``handle_timeout(ms)`` (wait up to ``ms`` for a datagram, then read every
    pending one; returns how many were read)."""

    def __init__(self, url: str):
        group, port, ttl, rcvbuf = parse_udpm_url(url)
        self._dest = (group, port)
        self._tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._tx.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, ttl)
        self._tx.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            probe.connect(self._dest)       # OSError here without a multicast route
        # (sendto, not a connected socket: a connected one is not looped back at ttl 0)
        self._rcvbuf = rcvbuf
        self._rx = None
        self._handlers = {}
        self._seq = 0
        self.ignored = 0

    def _open_rx(self):
        # at the first handle_timeout, as python lcm does: a process that is still
        # starting up does not queue what was sent meanwhile (a stale backlog)
        rx = self._rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        rx.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, self._rcvbuf)
        rx.bind(("", self._dest[1]))
        rx.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP,
                      socket.inet_aton(self._dest[0]) + socket.inet_aton("0.0.0.0"))
        rx.setblocking(False)
        return rx

    def subscribe(self, channel: str, handler) -> None:
        self._handlers[channel.encode()] = (channel, handler)

    def publish(self, channel: str, data: bytes) -> None:
        msg = b"".join((_HEAD.pack(MAGIC_SHORT, self._seq), channel.encode(), b"\0", data))
        if len(msg) > MAX_DATAGRAM:
            raise ValueError(f"{len(data)} bytes on {channel}: too large for one datagram")
        self._seq = (self._seq + 1) & 0xFFFFFFFF
        self._tx.sendto(msg, self._dest)

    def handle_timeout(self, timeout_ms: int) -> int:
        rx = self._rx or self._open_rx()
        if timeout_ms > 0 and not select.select((rx,), (), (), timeout_ms * 1e-3)[0]:
            return 0
        n = 0
        recv, handlers = rx.recv, self._handlers
        while True:
            try:
                msg = recv(MAX_DATAGRAM)
            except BlockingIOError:
                return n
            n += 1
            end = msg.find(b"\0", 8)
            if end < 0 or _HEAD.unpack_from(msg)[0] != MAGIC_SHORT:
                self.ignored += 1
                continue
            sub = handlers.get(msg[8:end])
            if sub is not None:
                sub[1](sub[0], msg[end + 1:])

    def close(self) -> None:
        self._tx.close()
        if self._rx is not None:
            self._rx.close()
