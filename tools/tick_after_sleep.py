#!/usr/bin/env python3
"""The MPC tick's CPU time back to back and after a sleep, on the same recorded ticks.

    python tools/tick_after_sleep.py [--scenario paper_fig2] [--sleeps 0,0.0001,0.001,0.009]
                                     [--rounds 2] [--spin 0]

A controller in real time sleeps between its ticks (it waits for the robot's states and
the wall clock); ``drake-dcm bench`` runs them back to back. This replays the 300 ticks
``bench`` replays (``bench.push_window`` of a closed-loop LIPM run) through a fresh
``MpcTick``, sleeping the
given time before each, and prints the tick's median and p90 thread CPU time per sleep,
the sleeps taking turns in each round; ``--spin S``: busy for S s after each sleep, before
the tick (does a core kept busy recover the tick?). Nothing else needs to run: what a sleep costs the
next tick on this machine (caches and predictors the core's other work or the host
evicted, clock ramp-up) is in the CPU time.
"""
from __future__ import annotations

import argparse
import sys
import time

import numpy as np


def run(s, times, states, sleep, spin=0.0):
    from drake_dcm.mpc.tick import MpcTick
    tick = MpcTick(s)
    state = tick.initial_state()
    cpu = []
    for t, x in zip(times, states):
        if sleep:
            time.sleep(sleep)
        end = time.perf_counter() + spin
        while time.perf_counter() < end:
            pass
        c = time.thread_time()
        state, _ = tick.step(state, float(t), x)
        cpu.append(time.thread_time() - c)
    cpu = np.array(cpu[20:]) * 1e3      # (the first ticks warm the caches of a fresh tick)
    return float(np.median(cpu)), float(np.percentile(cpu, 90))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="paper_fig2")
    ap.add_argument("--sleeps", default="0,0.0001,0.001,0.009",
                    help="comma-separated sleeps before each tick, s")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--spin", type=float, default=0.0,
                    help="s busy after each sleep, before the tick")
    a = ap.parse_args(argv)
    try:
        sleeps = [float(v) for v in a.sleeps.split(",")]
    except ValueError:
        raise SystemExit(f"error: --sleeps: expected comma-separated seconds, got {a.sleeps!r}")
    if any(not 0.0 <= v <= 1.0 for v in sleeps) or a.rounds < 1 or not 0.0 <= a.spin <= 1.0:
        raise SystemExit("error: --sleeps and --spin: each in [0, 1] s; --rounds: at least 1")
    from drake_dcm.apps import bench
    from drake_dcm.config.load import load_scenario
    s = load_scenario(a.scenario)
    times, states = bench.push_window(s, *bench.record_states(s), 300)
    for r in range(a.rounds):
        for sleep in sleeps:
            med, p90 = run(s, times, states, sleep, a.spin)
            print(f"round {r + 1}, sleep {1e3 * sleep:6.2f} ms, spin {1e3 * a.spin:.2f} ms: "
                  f"tick CPU median {med:.3f} ms, p90 {p90:.3f} ms", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
