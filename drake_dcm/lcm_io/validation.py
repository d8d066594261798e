"""What the LCM decoders reject, and how they count it.

A message of another type on the channel (fingerprint mismatch), a truncated one, an
oversized one (more bytes than its own layout holds; a robot message fits one datagram,
so a fragmented one that liblcm reassembled is caught here or by its joint count), a
wrong joint count, an unknown or repeated joint name, a NaN or inf anywhere, another
malformed field (a bad quaternion, a name that is not utf-8, an unknown mode) or an
out-of-order / duplicate ``seq`` is rejected: not forwarded (the last valid value is
held), counted per kind (the order :data:`REJECT_KINDS`) and logged once per kind (python
``logging``: when the kind's count in the decoder's state was 0, so a cloned Context logs
as its original would).
"""
from __future__ import annotations

import logging

import numpy as np

from drake_dcm.lcmtypes import robot_command_t
from drake_dcm.lcm_io.raw import RawLcmMessage, evolve
from drake_dcm.lcm_io.wire import WireError

logger = logging.getLogger("drake_dcm.lcm")

#: Kinds of rejected messages, the order of every ``rejection_counts`` port.
REJECT_KINDS = ("out_of_order", "duplicate", "malformed", "non_finite",
                "joint_count", "unknown_joint", "wrong_type", "truncated", "oversized")
#: The kinds of a payload that does not decode as its type at all (controller_status_t's
#: ``rejected_malformed`` is their sum).
UNDECODABLE = ("malformed", "wrong_type", "truncated", "oversized")
N_KINDS = len(REJECT_KINDS)
KIND_INDEX = {k: i for i, k in enumerate(REJECT_KINDS)}

MODE_NORMAL = robot_command_t.MODE_NORMAL
MODE_DAMPING = robot_command_t.MODE_DAMPING
MODE_HOLD = robot_command_t.MODE_HOLD
MODES = (MODE_NORMAL, MODE_DAMPING, MODE_HOLD)


class Rejected(Exception):
    def __init__(self, kind, detail):
        super().__init__(detail)
        self.kind = kind


def unwrap(value):
    """(key, payload) of an ``lcm_message`` input value; key identifies the message."""
    if isinstance(value, RawLcmMessage):
        return (value.count if value.count > 0 else None), value.data
    if isinstance(value, (bytes, bytearray)):
        return (bytes(value) if len(value) else None), bytes(value)
    if value is None:
        return None, None
    try:
        data = value.encode()
        return data, data
    except Exception:  # noqa: BLE001 - any foreign object: identify it by identity
        return id(value), value


def parse(layout, payload):
    """``layout.parse`` of an encoded payload (or of a message object of the layout's
    type); any failure is a Rejected malformed."""
    if isinstance(payload, layout.lcm_type):
        try:
            payload = payload.encode()
        except Exception as e:  # noqa: BLE001 - inconsistent array lengths, bad types
            raise Rejected("malformed", f"cannot encode ({type(e).__name__}: {e})") from None
    if not isinstance(payload, (bytes, bytearray)):
        kind = "wrong_type" if hasattr(payload, "_get_packed_fingerprint") else "malformed"
        raise Rejected(kind, f"expected {layout.lcm_type.__name__}, "
                             f"got {type(payload).__name__}")
    try:
        return layout.parse(payload)
    except WireError as e:
        raise Rejected(e.kind, f"cannot decode as {layout.lcm_type.__name__} ({e})") from None


def check_finite(layout, values, n):
    if not np.isfinite(values).all():
        i = int(np.flatnonzero(~np.isfinite(values))[0])
        raise Rejected("non_finite", f"non-finite value in {layout.field_of(i, n)}")


def check_seq(seq, last_seq):
    if last_seq is not None:
        if seq == last_seq:
            raise Rejected("duplicate", f"duplicate seq {seq}")
        if seq < last_seq:
            raise Rejected("out_of_order", f"seq {seq} after {last_seq}")


class ValidatingMixin:
    """Shared by the LCM systems (mixed into a LeafSystem): one abstract state (a frozen
    dataclass, never changed in place), per-kind counting, and a log line the first time
    a kind is counted (decided from the counts in the state)."""

    _what = "message"

    def _count(self, counts, rej: Rejected, t: float):
        if counts[KIND_INDEX[rej.kind]] == 0:
            logger.warning("%s: rejected %s at t=%.4f: %s (kind '%s'; further rejections "
                           "of this kind are only counted)", self.get_name() or
                           type(self).__name__, self._what, t, rej, rej.kind)
        counts = list(counts)
        counts[KIND_INDEX[rej.kind]] += 1
        return tuple(counts)

    def _mem(self, context):
        return context.get_abstract_state(0).get_value()

    def _optional(self, port, context, default):
        return port.Eval(context) if port.HasValue(context) else default


class DecoderMixin(ValidatingMixin):
    """Shared by the two decoders: their memories carry ``key`` (the message last seen),
    ``counts`` and ``last_valid_time``; subclasses provide ``_msg_port`` and ``_accept``."""

    def _on_init(self, context, state):
        mem = evolve(self._mem(context), last_valid_time=context.get_time())
        state.get_mutable_abstract_state(0).set_value(mem)

    def _ignored(self, mem, rej) -> bool:
        """A rejection that is not counted (default: none)."""
        return False

    def rejection_counts(self, context) -> dict:
        """{kind: count} of this system in ``context`` (root or own context)."""
        try:
            ctx = self.GetMyContextFromRoot(context)
        except RuntimeError:
            ctx = context
        return dict(zip(REJECT_KINDS, self._mem(ctx).counts))

    def _receive(self, context, mem, t):
        """The memory after the message on the input port, each message handled once:
        accepted by ``_accept``, or its rejection counted by kind."""
        key, payload = unwrap(self._msg_port.Eval(context)) \
            if self._msg_port.HasValue(context) else (None, None)
        if key is None or key == mem.key:
            return mem
        mem = evolve(mem, key=key)
        try:
            return self._accept(mem, payload, t)
        except Rejected as rej:
            if self._ignored(mem, rej):
                return mem
            return evolve(mem, counts=self._count(mem.counts, rej, t))

