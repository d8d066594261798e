"""The LCM wire format of robot_state_t and robot_command_t, read and written directly.

The generated Python (:mod:`drake_dcm.lcmtypes`) builds a message object and packs
it field by field, every joint name included, too slow for a 1 kHz Python loop. The
layout (big-endian, ``lcmtypes/*.lcm``) is::

  fingerprint (8) | int64 head fields | int32 n | n x (uint32 len + 1, utf-8, NUL)
                  | float64 arrays (per_joint x n, then the fixed ones) | int8 tail

:class:`Layout` splits a payload into (head, joint-name block, float64 array, tail)
and joins them again, byte-identical to ``msg.encode()`` of the generated class. The
joint-name block of a joint map never changes, so it is encoded once and, on
receipt, compared as bytes (:meth:`Layout.parse` caches the last block seen; the
result of a parse never depends on that cache, only its speed).
"""
from __future__ import annotations

import struct

import numpy as np

from drake_dcm.lcmtypes import robot_command_t, robot_state_t

_F8 = np.dtype(">f8")


class WireError(ValueError):
    """The payload is not a well-formed message of the layout's type. ``kind``:
    ``wrong_type`` (another type's fingerprint), ``truncated`` (shorter than the message
    it starts), ``oversized`` (longer than it) or ``malformed`` (a negative count)."""

    def __init__(self, kind: str, detail: str):
        super().__init__(detail)
        self.kind = kind


def name_block(names) -> bytes:
    """The encoded ``string joint_name[n]`` block."""
    out = []
    for n in names:
        b = n.encode("utf-8")
        out.append(struct.pack(">I", len(b) + 1) + b + b"\0")
    return b"".join(out)


def block_names(block: bytes, n: int) -> list[str]:
    """The names of a block returned by :meth:`Layout.parse` (strict utf-8; a
    string's last byte, the NUL, is dropped as the generated decoder does)."""
    names, off = [], 0
    for _ in range(n):
        (k,) = struct.unpack_from(">I", block, off)
        names.append(block[off + 4:off + 3 + k].decode("utf-8"))
        off += 4 + k
    return names


class Layout:
    """One message type: ``n_head`` int64 fields, then the joint count and names, the
    float64 arrays ``per_joint`` (names; n values each) and ``fixed`` ((name, size)
    pairs), and an int8 ``tail`` field if ``tail``."""

    def __init__(self, lcm_type, n_head: int, per_joint, fixed=(), tail: bool = False):
        self.lcm_type = lcm_type
        self.fields = tuple(per_joint) + tuple(f for f, _ in fixed)
        self.fingerprint = lcm_type._get_packed_fingerprint()
        self._head = struct.Struct(">" + "q" * n_head + "i")
        self.per_joint, self.fixed = len(per_joint), sum(k for _, k in fixed)
        self._sizes = tuple(k for _, k in fixed)
        self._tail = struct.Struct(">b") if tail else None
        self._last = (None, b"")        # cache: (n, name block) of the last parse

    def _unpack_head(self, data) -> tuple:
        if data[:8] != self.fingerprint:
            if len(data) < 8 and self.fingerprint.startswith(bytes(data)):
                raise WireError("truncated", "truncated in the fingerprint")
            raise WireError("wrong_type", f"not a {self.lcm_type.__name__} (fingerprint "
                                          f"{bytes(data[:8]).hex() or 'none'})")
        if len(data) < 8 + self._head.size:
            raise WireError("truncated", "truncated in the header")
        return self._head.unpack_from(data, 8)

    def header(self, data) -> tuple:
        """The int64 head fields (e.g. utime, seq) only; WireError if ``data`` is not
        of this type."""
        return self._unpack_head(data)[:-1]

    def parse(self, data):
        """(head tuple, n, name block bytes, float64 array (native order), tail int or
        None). WireError on a wrong fingerprint, a truncated payload or trailing bytes."""
        *head, n = self._unpack_head(data)
        if n < 0:
            raise WireError("malformed", f"negative joint count {n}")
        start = 8 + self._head.size
        # each joint takes at least a 5-byte name and its float64s: a count the payload
        # cannot hold is cut off here, before a long walk through the names
        if n * (5 + 8 * self.per_joint) + 8 * self.fixed > len(data) - start:
            raise WireError("truncated", f"{len(data)} bytes cannot hold {n} joints")
        last_n, block = self._last
        if n == last_n and data.startswith(block, start):
            off = start + len(block)
        else:
            off = start
            try:
                for _ in range(n):
                    off += 4 + struct.unpack_from(">I", data, off)[0]
            except struct.error:
                raise WireError("truncated", "truncated in the joint names") from None
            if off > len(data):
                raise WireError("truncated", "truncated in the joint names")
            block = bytes(data[start:off])
            self._last = (n, block)
        count = self.per_joint * n + self.fixed
        end = off + 8 * count + (self._tail.size if self._tail else 0)
        if len(data) != end:
            if len(data) < end:
                raise WireError("truncated", f"{len(data)} bytes, the message needs {end}")
            raise WireError("oversized", f"{len(data)} bytes, {len(data) - end} after the "
                                         "end of the message")
        values = np.frombuffer(data, _F8, count, off).astype(float)
        tail = self._tail.unpack_from(data, end - self._tail.size)[0] if self._tail else None
        return tuple(head), n, block, values, tail

    def field_of(self, index: int, n: int) -> str:
        """Name of the field holding ``values[index]`` of a message of n joints."""
        sizes = (n,) * self.per_joint + self._sizes
        for name, k in zip(self.fields, sizes):
            if index < k:
                return name
            index -= k
        raise IndexError(index)

    def join(self, head, n: int, block: bytes, values, tail=None) -> bytes:
        """The payload (``len(values) == per_joint * n + fixed``)."""
        parts = [self.fingerprint, self._head.pack(*head, n), block,
                 np.asarray(values, _F8).tobytes()]
        if self._tail is not None:
            parts.append(self._tail.pack(tail))
        return b"".join(parts)


#: robot_state_t: head utime, seq
STATE = Layout(robot_state_t, 2, ("joint_position", "joint_velocity", "joint_torque"),
               (("base_position", 3), ("base_orientation", 4), ("base_linear_velocity", 3),
                ("base_angular_velocity", 3), ("left_foot_wrench", 6),
                ("right_foot_wrench", 6)))
#: robot_command_t: head utime, seq, state_utime; tail mode
COMMAND = Layout(robot_command_t, 3, ("feedforward_torque", "desired_position",
                                      "desired_velocity", "stiffness", "damping"), tail=True)
