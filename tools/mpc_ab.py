#!/usr/bin/env python3
"""The MPC tick of two source trees, timed alternately on the same recorded ticks.

    python tools/mpc_ab.py OLD_TREE NEW_TREE [--rounds 3] [--horizons 50,100,200]
                           [--scenario paper_comparison] [--whole-run]

Each tree is a checkout of this repository (e.g. ``git archive <commit> | tar -x -C old``).
Every round runs ``drake-dcm bench``'s fast-tick replay (``bench.replay(..., naive=False)``
on ``bench.record_states`` of the scenario, the 300 ticks ``bench`` selects, or every tick
of the run with ``--whole-run``) once per tree,
in a fresh process, alternating trees so that a loaded machine slows both alike. Printed
per horizon: the tick's median and p99 (wall and thread CPU, microseconds) of each tree,
the best of the rounds, and the ratio old / new. The trees' decisions are compared too
(the commanded CoP, Hdot and footsteps of every tick, bit for bit).
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys

CHILD = r"""
import json, sys
import numpy as np
sys.path.insert(0, sys.argv[1])
from drake_dcm.apps import bench
from drake_dcm.config.load import load_scenario
from drake_dcm.mpc.tick import MpcTick
s = load_scenario(sys.argv[3])
times, states = bench.record_states(s)
if sys.argv[4] != "whole":
    start = int(max(0, min(len(times) - 300, round((s.push.start - 0.5) / s.mpc.period))))
    times, states = times[start:start + 300], states[start:start + 300]
out = {}
for N in map(int, sys.argv[2].split(",")):
    cfg = bench.configure(s, N, s.mpc.preview_steps) if N else s
    r = bench.replay(cfg, times, states, naive=False)
    tick = MpcTick(cfg)
    st = tick.initial_state()
    dec = []
    for t, x in zip(times, states):
        st, o = tick.step(st, float(t), x)
        dec.append(np.concatenate([o.cop, o.hdot, o.footsteps.ravel()]))
    out[N] = dict(wall=r["fast_us"], cpu=r["fast_cpu_us"], phases=r["phases_median_us"],
                  decisions=np.array(dec).tobytes().hex())
print(json.dumps(out))
"""


def run(tree, horizons, scenario, whole):
    r = subprocess.run([sys.executable, "-c", CHILD, tree, horizons, scenario,
                        "whole" if whole else "window"], capture_output=True, text=True,
                       check=True)
    return json.loads(r.stdout.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--horizons", default="50,100,200",
                    help="horizon samples N (0: the scenario's own MPC)")
    ap.add_argument("--scenario", default="paper_comparison")
    ap.add_argument("--whole-run", action="store_true", help="every tick of the run")
    ap.add_argument("--json", help="write every round's figures here")
    args = ap.parse_args(argv)
    rounds = {"old": [], "new": []}
    for k in range(args.rounds):
        for name in ("old", "new"):
            rounds[name].append(run(getattr(args, name), args.horizons, args.scenario,
                                    args.whole_run))
            print(f"round {k + 1}: {name} done", file=sys.stderr, flush=True)
    print(f"{'N':>4} | {'old median':>10} {'p99':>6} | {'new median':>10} {'p99':>6} | "
          f"{'ratio':>5} | cpu: {'old median':>10} {'p99':>6} | {'new median':>10} {'p99':>6} | "
          f"decisions")
    for N in args.horizons.split(","):
        best = {name: {kind: {stat: min(r[N][kind][stat] for r in rounds[name])
                              for stat in ("median", "p99")} for kind in ("wall", "cpu")}
                for name in rounds}
        same = all(r[N]["decisions"] == rounds["old"][0][N]["decisions"]
                   for name in rounds for r in rounds[name])
        o, n = best["old"], best["new"]
        print(f"{N:>4} | {o['wall']['median']:>10.0f} {o['wall']['p99']:>6.0f} | "
              f"{n['wall']['median']:>10.0f} {n['wall']['p99']:>6.0f} | "
              f"{o['wall']['median'] / n['wall']['median']:>5.2f} | "
              f"cpu: {o['cpu']['median']:>10.0f} {o['cpu']['p99']:>6.0f} | "
              f"{n['cpu']['median']:>10.0f} {n['cpu']['p99']:>6.0f} | "
              f"{'identical' if same else 'DIFFER'}")
        print("      phases (new, median us): " + "  ".join(
            f"{k} {v:.0f}" for k, v in rounds["new"][-1][N]["phases"].items()))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rounds, fh)


if __name__ == "__main__":
    main()
