"""FaultyLcmPublisher: a periodic LCM publisher that drops, delays or cuts its stream."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from drake_dcm.lcm_io.faults import StreamFaults
from drake_dcm.lcm_io.raw import RawLcmMessage, shared_deepcopy

#: Order of the ``counters`` output port.
COUNTER_NAMES = ("sent", "dropped", "cut", "delayed")


@dataclass(frozen=True)
class _PublisherMemory:
    queue: tuple = ()           # held-back messages, (due time, utime, bytes), oldest first
    rng: tuple = ()             # PCG64 state (state, inc, has_uint32, uinteger) of the drops
    counts: tuple = (0, 0, 0, 0)
    __deepcopy__ = shared_deepcopy


def _pack_rng(bit_generator) -> tuple:
    st = bit_generator.state
    return (st["state"]["state"], st["state"]["inc"], st["has_uint32"], st["uinteger"])


class FaultyLcmPublisher(LeafSystem):
    """A periodic LCM publisher (like ``LcmPublisherSystem``) that injects
    :class:`~drake_dcm.lcm_io.faults.StreamFaults` into its stream.

    .. pydrake_system::

        name: FaultyLcmPublisher
        input_ports: [lcm_message]
        output_ports: [counters]

    ``lcm_message``: abstract :class:`~drake_dcm.lcm_io.raw.RawLcmMessage` of a type whose
    first field is ``int64 utime`` (the encoders' ``raw_message``). Every ``period``,
    from ``offset``, the current message is cut (inside the cut window), dropped (with
    probability ``faults.drop``), held back for ``faults.latency`` or sent; held-back
    messages whose time has come are sent after it. ``counters`` (4): messages sent,
    dropped, cut and delayed so far, in :data:`COUNTER_NAMES` order.

    State (one abstract value): the held-back messages, the drop generator's state
    (numpy PCG64 seeded with ``faults.seed``) and the counters, so a cloned Context
    continues the same stream. The messages go out as the side effect of a periodic
    unrestricted update (a publish event cannot change state); the generator object
    used to draw is a workspace loaded from the state at each draw.

    ``on_send(utime)``, if given, is called after each message went out (a process
    recording send times for latency measurements).
    """

    def __init__(self, channel: str, lcm, period: float, faults: StreamFaults | None = None,
                 offset: float = 0.0, on_send=None):
        super().__init__()
        self.set_name(f"faulty_publisher_{channel}")
        self.channel, self.lcm = channel, lcm
        self.period, self.offset = float(period), float(offset)
        self.faults = faults or StreamFaults()
        self.on_send = on_send
        self._gen = np.random.default_rng(self.faults.seed)     # workspace, see above
        self._in = self.DeclareAbstractInputPort("lcm_message",
                                                 AbstractValue.Make(RawLcmMessage()))
        self.DeclareAbstractState(AbstractValue.Make(
            _PublisherMemory(rng=_pack_rng(self._gen.bit_generator))))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self.period, self.offset, self._on_tick)
        self.DeclareVectorOutputPort(
            "counters", len(COUNTER_NAMES),
            lambda c, o: o.SetFromVector(np.array(self._mem(c).counts, float)),
            {self.all_state_ticket()})

    def _mem(self, context) -> _PublisherMemory:
        return context.get_abstract_state(0).get_value()

    def _draw(self, packed) -> tuple[float, tuple]:
        """A uniform draw from the generator state ``packed``, and the state after it."""
        bg = self._gen.bit_generator
        bg.state = {"bit_generator": "PCG64", "state": {"state": packed[0], "inc": packed[1]},
                    "has_uint32": packed[2], "uinteger": packed[3]}
        return self._gen.random(), _pack_rng(bg)

    def _send(self, utime, data):
        self.lcm.Publish(self.channel, data)
        if self.on_send is not None:
            self.on_send(utime)

    def _on_tick(self, context, state):
        t = context.get_time()
        f = self.faults
        mem = self._mem(context)
        sent, dropped, cut, delayed = mem.counts
        queue, rng = list(mem.queue), mem.rng
        data = self._in.Eval(context).data
        utime = int.from_bytes(data[8:16], "big", signed=True)   # after the fingerprint
        if f.in_cut(t):
            cut += 1
        else:
            drop = False
            if f.drop > 0:
                u, rng = self._draw(rng)
                drop = u < f.drop
            if drop:
                dropped += 1
            elif f.latency > 0:
                delayed += 1
                queue.append((t + f.latency, utime, data))
            else:
                self._send(utime, data)
                sent += 1
        while queue and queue[0][0] <= t + 1e-9:
            _, u_, d = queue.pop(0)
            self._send(u_, d)
            sent += 1
        state.get_mutable_abstract_state(0).set_value(
            _PublisherMemory(tuple(queue), rng, (sent, dropped, cut, delayed)))

    def counters(self, context) -> dict:
        """{name: count} in ``context`` (the root context or this system's own)."""
        try:
            ctx = self.GetMyContextFromRoot(context)
        except RuntimeError:
            ctx = context
        return dict(zip(COUNTER_NAMES, (int(v) for v in self._mem(ctx).counts)))
