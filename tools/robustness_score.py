"""Robustness score of the humanoid loop: how many of 21 hard cases survive a tuning.

Near the edge of recovery the humanoid's outcome flips with small changes (a few ms of
state latency, a weight), so one run says little about a tuning. This runs a fixed set:

- 10 in-process runs (``run_humanoid_verdict``, the humanoid sweep's lean run): paper_fig2 with 0, 250 and 300 N; paper_comparison
  with no push, 220 N forward, 260 N and 270 N left, 170 N right, 400 N forward and back;
- 8 lock-step LCM runs (``run_lockstep``) of paper_fig2, with and without its push, at
  4, 6, 8 and 10 ms of added state latency;
- 3 lock-step runs of paper_comparison (220 N) at 0, 4 and 8 ms.

It prints the number that did not fall and lists the falls. Deterministic: the same
tuning gives the same score on any machine (no real time, no time limits).

    python tools/robustness_score.py                          # the shipped tuning
    python tools/robustness_score.py --set humanoid.wbc.w_hdot=3 --set humanoid.swing.apex=0.08

``--set PATH=VALUE``: a scenario setting applied to every case. About 90 s on 2 cores.
"""
from __future__ import annotations

import argparse
import sys
from multiprocessing import Pool

CASES = ([("in-process", "paper_fig2", (f, 0.0), 0.0) for f in (0.0, 250.0, 300.0)]
         + [("in-process", "paper_comparison", f, 0.0) for f in (
             (0.0, 0.0), (220.0, 0.0), (0.0, 260.0), (400.0, 0.0), (-400.0, 0.0),
             (0.0, 270.0), (0.0, -170.0))]
         + [("lock-step", "paper_fig2", (f, 0.0), lat) for lat in (0.004, 0.006, 0.008, 0.010)
            for f in (0.0, 250.0)]
         + [("lock-step", "paper_comparison", (220.0, 0.0), lat) for lat in (0.0, 0.004, 0.008)])


def _run(job):
    kind, name, force, latency, settings = job
    from drake_dcm.simulation.humanoid import run_humanoid_verdict
    from drake_dcm.simulation.lockstep import run_lockstep
    from drake_dcm.config.load import load_scenario, with_settings
    from drake_dcm.lcm_io.faults import StreamFaults
    s = with_settings(load_scenario(name), settings)
    s.push.force = list(force)
    if kind == "in-process":
        return run_humanoid_verdict(s)[1]      # the sweep's lean run: fell_at or None
    t_end = 6.0 if name == "paper_fig2" else 4.5
    rob, _ = run_lockstep(s, t_end, faults=StreamFaults(latency=latency) if latency else None)
    return rob.fell_at


def main(argv=None) -> int:
    from drake_dcm.config.load import load_scenario, with_settings
    from drake_dcm.errors import UserError
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--set", action="append", default=[], metavar="PATH=VALUE",
                   help="a scenario setting for every case, e.g. humanoid.wbc.w_hdot=3")
    p.add_argument("--workers", type=int, default=2)
    a = p.parse_args(argv)
    if a.workers < 1:
        raise SystemExit(f"error: --workers: must be >= 1, got {a.workers}")
    try:
        with_settings(load_scenario("paper_comparison"), a.set)
    except UserError as e:
        raise SystemExit(f"error: {e}")
    jobs = [c + (tuple(a.set),) for c in CASES]
    with Pool(a.workers) as pool:
        falls = pool.map(_run, jobs, chunksize=1)
    survived = sum(f is None for f in falls)
    print(f"survived {survived} of {len(CASES)}  (--set {' '.join(a.set) or '-'})")
    for (kind, name, force, lat), f in zip(CASES, falls):
        if f is not None:
            print(f"  fell at {f:.3f} s: {kind} {name} push {force[0]:g},{force[1]:g} N, "
                  f"latency {lat * 1e3:g} ms")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except SystemExit as e:
        if isinstance(e.code, str):
            print(e.code, file=sys.stderr)
            sys.exit(2)
        raise
