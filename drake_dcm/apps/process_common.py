"""Shared by the controller and robot-sim processes: loop granularities, counters, Ctrl-C.

The tunables of both processes (timeouts, pacing leads, periods) are fields of the
scenario's ``lcm`` section (:class:`drake_dcm.config.lcm.LcmConfig`).
"""
from __future__ import annotations

import signal
import time

from drake_dcm.evaluation.stats import summary_stats

# Loop granularities, not tunables: how often the loops look at the bus, the watchdog,
# Ctrl-C and the robot's pose.
CHUNK = 0.01                # s sim, between re-arm / trip / Ctrl-C checks
PACE_STEP = 0.001           # s sim, robot-sim's AdvanceTo step paced to the controller
UPDATE_LEAD = 1e-5          # s sim, the controller loop's last stop before a state decoding:
                            # the Simulator step from there reads the bus, so the decoding
                            # uses the newest state that has arrived by then
FALL_CHECK_PERIOD = 0.005   # s sim, robot-sim's fall test (its pose queries cost CPU)
COUNTER_LOG_PERIOD = 0.01   # s sim, robot-sim's driver loggers without --log (only summed)


def _ms(values):
    """A sample of seconds as the counters print it."""
    if not len(values):
        return "n/a"
    st = summary_stats(values, "ms")
    return (f"median {st['median']:.2f} ms, p99 {st['p99']:.2f} ms, max {st['max']:.2f} ms "
            f"(n={len(values)})")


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

