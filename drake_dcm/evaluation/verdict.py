"""The recovered/fell verdict of a run, for both models and every kind of run.

A run is judged at its end (:func:`reached_end`): it must not have fallen and must
have lasted to its stop time (the plan plus the settle time). It then counts as
recovered when :func:`capture` holds: the DCM xi = x + xdot / omega (eq. 7's
divergent component) lies within ``tolerance`` of the support polygon, so the CoP can
still bring it to rest, and the horizontal CoM speed is below ``max_speed``. A lean
run may stop earlier once :func:`early_capture` holds after the last touchdown: the
DCM ``depth`` inside the final support polygon means the CoP alone holds it (0-step
capturability, Koolen et al. 2012), so the rest of the run cannot fall.

The thresholds are the caller's configuration (``sim.capture_tolerance``,
``sim.capture_speed``, ``sim.capture_depth``; the humanoid's ``humanoid.verdict``).
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from drake_dcm.model.gait import depth_inside, distance_outside

# Slack of the end-time comparison: the simulator's clock sums plant steps, so a run
# to t_stop may end a rounding error short of it.
END_TIME_SLACK = 1e-6


class Capture(NamedTuple):
    """:func:`capture`'s answer and the two numbers it compared."""
    captured: bool
    dcm_outside: float      # m, distance of the DCM outside the support polygon (0 inside)
    speed: float            # m/s, horizontal CoM speed


def capture(polygon, dcm, com_vel, tolerance: float, max_speed: float) -> Capture:
    """The capture rule: the DCM (``dcm[:2]``) at most ``tolerance`` [m] outside the
    convex counter-clockwise ``polygon`` (k, 2) and the horizontal CoM speed
    ``|com_vel[:2]|`` at most ``max_speed`` [m/s]."""
    dcm_out = float(distance_outside(polygon, dcm))
    v = np.asarray(com_vel, dtype=float)
    speed = math.hypot(float(v[0]), float(v[1]))
    return Capture(bool(dcm_out <= tolerance and speed <= max_speed), dcm_out, speed)


def reached_end(fell: bool, t_end: float, t_stop: float) -> bool:
    """The end-of-run rule: a run that did not fall and lasted to ``t_stop`` [s] (the
    plan's duration plus the settle time) is judged by :func:`capture`; any other is
    not recovered."""
    return not fell and float(t_end) >= float(t_stop) - END_TIME_SLACK


def early_capture(polygon, dcm, depth: float) -> bool:
    """The early-capture rule, checked after the last touchdown: the DCM at least
    ``depth`` [m] inside every edge of the final support ``polygon``."""
    return depth_inside(polygon, dcm) >= depth
