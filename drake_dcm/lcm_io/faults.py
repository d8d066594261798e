"""Fault injection for the LCM robot interface (tests, ``robot-sim`` fault drills).

Every function returns a *new* message (or bytes) and leaves its argument alone.
The faults are the ones :class:`~drake_dcm.systems.lcm.robot_state_decoder.RobotStateDecoder`
and :class:`~drake_dcm.systems.lcm.robot_command_decoder.RobotCommandDecoder` must reject:

=====================  =====================================  ==================
fault                  function                               counted as
=====================  =====================================  ==================
NaN / inf in a field   ``with_value(msg, field, nan)``        ``non_finite``
one joint missing      ``drop_joint(msg)``                    ``joint_count``
unknown joint name     ``rename_joint(msg, 0, "tail")``       ``unknown_joint``
repeated joint name    ``rename_joint(msg, 1, names[0])``     ``unknown_joint``
bad quaternion         ``with_value(msg, "base_orientation",  ``malformed``
                       ..., index=None)``
wrong type on channel  ``wrong_type_bytes()``                 ``malformed``
truncated payload      ``truncated(msg.encode())``            ``malformed``
old / repeated seq     ``with_seq(msg, seq)``                 ``out_of_order`` /
                                                              ``duplicate``
=====================  =====================================  ==================
"""
from __future__ import annotations

import dataclasses
import math

from drake_dcm.lcmtypes import controller_status_t

NAN = math.nan
INF = math.inf

_JOINT_ARRAYS = ("joint_position", "joint_velocity", "joint_torque", "feedforward_torque",
                 "desired_position", "desired_velocity", "stiffness", "damping")


def copy_message(msg):
    """Deep copy through the wire format (NaN and inf survive encoding)."""
    return type(msg).decode(msg.encode())


def with_seq(msg, seq: int, utime: int | None = None):
    out = copy_message(msg)
    out.seq = int(seq)
    if utime is not None:
        out.utime = int(utime)
    return out


def with_value(msg, field: str, value, index: int | None = 0):
    """``msg.field[index] = value`` (``index=None``: replace the whole array/scalar)."""
    out = copy_message(msg)
    if index is None:
        setattr(out, field, value)
    else:
        arr = list(getattr(out, field))
        arr[index] = value
        setattr(out, field, arr)
    return out


def drop_joint(msg, index: int = -1):
    """Remove one joint from every joint array (``num_joints`` consistent)."""
    out = copy_message(msg)
    for f in ("joint_name",) + _JOINT_ARRAYS:
        if hasattr(out, f):
            arr = list(getattr(out, f))
            del arr[index]
            setattr(out, f, arr)
    out.num_joints -= 1
    return out


def rename_joint(msg, index: int, name: str):
    out = copy_message(msg)
    names = list(out.joint_name)
    names[index] = name
    out.joint_name = names
    return out


def wrong_type_bytes() -> bytes:
    """A valid LCM message of another type (fingerprint mismatch)."""
    return controller_status_t().encode()


def truncated(data: bytes, n_bytes: int = 7) -> bytes:
    return bytes(data[:-n_bytes])


@dataclasses.dataclass
class StreamFaults:
    """Faults applied to a published message stream.

    ``drop``: fraction of messages dropped at random (seeded by ``seed``);
    ``latency``: s added before a message goes out; ``cut_start`` / ``cut_duration``:
    nothing is sent in ``[cut_start, cut_start + cut_duration)`` (context time).
    """
    drop: float = 0.0
    latency: float = 0.0
    cut_start: float | None = None
    cut_duration: float = 0.0
    seed: int = 0

    def active(self) -> bool:
        return self.drop > 0 or self.latency > 0 or (self.cut_start is not None
                                                     and self.cut_duration > 0)

    def in_cut(self, t: float) -> bool:
        return self.cut_start is not None and \
            self.cut_start - 1e-9 <= t < self.cut_start + self.cut_duration - 1e-9
