"""Shared by the controller and robot-sim processes: loop granularities, counters, Ctrl-C.

The tunables of both processes (timeouts, pacing leads, periods) are fields of the
scenario's ``lcm`` section (:class:`drake_dcm.config.lcm.LcmConfig`).
"""
from __future__ import annotations

import signal
import time

import numpy as np

# Loop granularities, not tunables: how often the loops look at the bus, the watchdog,
# Ctrl-C and the robot's pose.
CHUNK = 0.01                # s sim, between re-arm / trip / Ctrl-C checks
PACE_STEP = 0.001           # s sim, AdvanceTo step of a loop that paces to the other clock
FALL_CHECK_PERIOD = 0.005   # s sim, robot-sim's fall test (its pose queries cost CPU)
COUNTER_LOG_PERIOD = 0.01   # s sim, robot-sim's driver loggers without --log (only summed)


def _pct(values, q):
    v = np.asarray(values, float)
    return float(np.percentile(v, q)) if len(v) else float("nan")


def _ms(values):
    v = np.asarray(values, float)
    if not len(v):
        return "n/a"
    return f"median {1e3 * _pct(v, 50):.2f} ms, p99 {1e3 * _pct(v, 99):.2f} ms, " \
           f"max {1e3 * v.max():.2f} ms (n={len(v)})"


def _cpu_per_sim_s(proc) -> float:
    """Process CPU time (user + sys, both threads) since the clock started, per
    simulated second: what a real-time run needs of one core (wall time is noisy on
    shared cores)."""
    t = proc.root.get_time()
    if getattr(proc, "cpu_start", None) is None or t <= 0:
        return float("nan")
    return (time.process_time() - proc.cpu_start) / t


class _Interrupt:
    """SIGINT/SIGTERM -> a flag checked by the loops (counters still printed)."""

    def __init__(self):
        self.hit = False
        self._old = {}

    def __enter__(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self._old[sig] = signal.signal(sig, self._on)
            except ValueError:      # not the main thread
                pass
        return self

    def _on(self, *_):
        self.hit = True

    def __exit__(self, *exc):
        for sig, h in self._old.items():
            signal.signal(sig, h)

