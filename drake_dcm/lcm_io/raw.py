"""Raw LCM payloads: a subscriber output that is not decoded, and immutable memories.

Decoders validate the bytes themselves (:mod:`drake_dcm.lcm_io.validation`), so the
subscriber must not decode: :class:`RawLcmSerializer` hands over a :class:`RawLcmMessage`.
"""
from __future__ import annotations

from dataclasses import dataclass

from pydrake.common.value import AbstractValue
from pydrake.lcm import DrakeLcm
from pydrake.systems.lcm import LcmPublisherSystem, LcmSubscriberSystem, SerializerInterface


def shared_deepcopy(self, memo):
    """Immutable values: a copy is the value itself. Drake clones every abstract
    state on each unrestricted update (pydrake: ``copy.deepcopy``); the frozen
    memories below are never mutated in place, so sharing them is safe and saves
    most of the Python time of a 1 kHz LCM loop."""
    return self


def evolve(mem, **changes):
    """``dataclasses.replace`` for the frozen memories below, without re-running
    ``__init__`` (they have no ``__post_init__``): it costs a tenth, and the decoders
    call it several times per message."""
    new = object.__new__(type(mem))
    new.__dict__.update(mem.__dict__)
    new.__dict__.update(changes)
    return new


@dataclass(frozen=True)
class Held:
    """An LCM message held in abstract state, treated as immutable."""
    msg: object
    __deepcopy__ = shared_deepcopy


def to_utime(t: float) -> int:
    """Context time in s -> LCM utime (integer microseconds)."""
    return int(round(t * 1e6))


# ---------------------------------------------------------------------------------
# raw-bytes subscription
# ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class RawLcmMessage:
    """A received LCM payload. ``count`` increases with every received message (0:
    nothing received yet), so a decoder can tell a new message, even an exact
    re-send, from the held one."""
    count: int = 0
    data: bytes = b""
    __deepcopy__ = shared_deepcopy


class RawLcmSerializer(SerializerInterface):
    """Serializer for Drake's LcmSubscriberSystem / LcmPublisherSystem that does not
    decode: the subscriber's output is a :class:`RawLcmMessage`. Used so that a
    message of the wrong type is rejected and counted by the decoder instead of
    raising inside the subscriber.

    Stateless: the subscriber deserializes into (a copy of) its own abstract state, so
    the count of a received message is the held message's count + 1, kept in the
    subscriber's Context (a cloned Context continues its own count)."""

    def __repr__(self):
        return "RawLcmSerializer()"

    def CreateDefaultValue(self):
        return AbstractValue.Make(RawLcmMessage())

    def Deserialize(self, buffer, abstract_value):
        held = abstract_value.get_value()
        abstract_value.set_value(RawLcmMessage(held.count + 1, bytes(buffer)))

    def Serialize(self, abstract_value):
        value = abstract_value.get_value()
        return value.data if isinstance(value, RawLcmMessage) else bytes(value)


def make_raw_subscriber(channel: str, lcm) -> LcmSubscriberSystem:
    """LcmSubscriberSystem on ``channel`` whose output is a :class:`RawLcmMessage`."""
    return LcmSubscriberSystem(channel, RawLcmSerializer(), lcm)


def make_raw_publisher(channel: str, lcm, period: float, offset: float = 0.0
                       ) -> LcmPublisherSystem:
    """LcmPublisherSystem on ``channel`` publishing a :class:`RawLcmMessage` input (the
    encoders' ``raw_message``) every ``period``, from ``offset``."""
    return LcmPublisherSystem(channel, RawLcmSerializer(), lcm, period, offset)


def as_drake_lcm(lcm):
    return DrakeLcm(lcm) if isinstance(lcm, str) else lcm

