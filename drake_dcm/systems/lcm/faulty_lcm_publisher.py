"""FaultyLcmPublisher: a periodic LCM publisher that drops, delays or cuts its stream."""
from __future__ import annotations

import collections
import time

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from drake_dcm.lcm_io.faults import StreamFaults
from drake_dcm.lcm_io.raw import RawLcmMessage


class FaultyLcmPublisher(LeafSystem):
    """A periodic LCM publisher (like ``LcmPublisherSystem``) that injects
    :class:`StreamFaults`: input ``lcm_message`` (abstract, a
    :class:`~drake_dcm.lcm_io.raw.RawLcmMessage` of a type whose
    first field is ``int64 utime``); every ``period`` the current message is
    dropped, held back for ``latency`` or sent. Counters (python attributes):
    ``sent``, ``dropped``, ``cut``, ``delayed``; ``send_wall`` maps the message's
    ``utime`` to the wall-clock time it was sent (for latency measurements,
    last 20000 kept)."""

    def __init__(self, channel: str, lcm, period: float, faults: StreamFaults | None):
        super().__init__()
        self.set_name(f"faulty_publisher_{channel}")
        self.channel, self.lcm, self.period = channel, lcm, float(period)
        self.faults = faults or StreamFaults()
        self._rng = np.random.default_rng(self.faults.seed)
        self._queue = collections.deque()
        self.sent = self.dropped = self.cut = self.delayed = 0
        self.send_wall = {}
        self._order = collections.deque()
        self._in = self.DeclareAbstractInputPort("lcm_message",
                                                 AbstractValue.Make(RawLcmMessage()))
        self.DeclarePeriodicPublishEvent(self.period, 0.0, self._publish)

    def _send(self, utime, data):
        self.lcm.Publish(self.channel, data)
        self.sent += 1
        self.send_wall[utime] = time.monotonic()
        self._order.append(utime)
        if len(self._order) > 20000:
            self.send_wall.pop(self._order.popleft(), None)

    def _publish(self, context):
        t = context.get_time()
        f = self.faults
        data = self._in.Eval(context).data
        utime = int.from_bytes(data[8:16], "big", signed=True)   # after the fingerprint
        if f.in_cut(t):
            self.cut += 1
        elif f.drop > 0 and self._rng.random() < f.drop:
            self.dropped += 1
        elif f.latency > 0:
            self.delayed += 1
            self._queue.append((t + f.latency, utime, data))
        else:
            self._send(utime, data)
        while self._queue and self._queue[0][0] <= t + 1e-9:
            _, u, d = self._queue.popleft()
            self._send(u, d)

    def counters(self) -> dict:
        return dict(sent=self.sent, dropped=self.dropped, cut=self.cut, delayed=self.delayed)
