"""Shared by the controller and robot-sim processes: timing constants, counters, Ctrl-C."""
from __future__ import annotations

import signal
import time

import numpy as np

FIRST_STATE_TIMEOUT = 30.0     # s wall, controller: wait this long for the first state
HOLD_RESEND_PERIOD = 0.005     # s wall, robot-sim: initial state re-sent while waiting
CHUNK = 0.01                   # s sim, the loop's AdvanceTo step (re-arm checks, Ctrl-C)
PACE_STEP = 0.001              # s sim, controller step when pacing to the robot's clock
START_GRACE = 2.0              # s wall, controller: wait for the robot's clock to start
MAX_LEAD = 0.002               # s, the controller's clock may lead the newest robot state
MAX_LAG = 0.005                # s, robot-sim --sync: max lead over the controller's clock
SYNC_TIMEOUT = 1.0             # s wall, robot-sim --sync: stop waiting for a silent controller
FALL_CHECK_PERIOD = 0.005      # s sim, robot-sim: how often the fall test runs
# s wall, controller: OSQP time limit of an MPC tick. A 10 ms period also holds five WBC
# solves, and a longer MPC tick delays the next command: measured on paper_fig2 at real
# time, 3 ms let the robot fall 1.4 s after the push in 3 of 3 runs; with 1.5 ms it
# recovered in 4 of 6 (README, LCM section).
MPC_TIME_LIMIT = 0.0015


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
    if not hasattr(proc, "cpu_start") or t <= 0:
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

