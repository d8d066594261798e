#!/usr/bin/env python3
"""The controller process's diagram of two source trees, benchmarked alternately on the
same recorded humanoid states.

    python tools/controller_ab.py OLD_TREE NEW_TREE [--rounds 3] [--scenario paper_fig2]

Each tree is a checkout of this repository (e.g. ``git archive <commit> | tar -x -C old``).
The states are recorded once, by NEW_TREE (``bench_controller.record_humanoid_states``);
every round then runs ``drake-dcm bench --controller``'s process-diagram replay
(``bench_controller.hardware_controller``) once per tree, in a fresh process, alternating
trees so that a loaded machine slows both alike. Printed per round and tree: CPU-s per
simulated second, the part of it outside the systems (Drake's framework and the loop), the
MPC tick's and the WBC update's median CPU (ms); then each figure's median over the rounds
and the ratio old / new.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

RECORD = r"""
import sys
import numpy as np
sys.path.insert(0, sys.argv[1])
from drake_dcm.apps import bench_controller as bc
from drake_dcm.config.load import load_scenario
t, x = bc.record_humanoid_states(load_scenario(sys.argv[2]))
np.savez(sys.argv[3], times=t, states=x)
"""

CHILD = r"""
import json, sys
import numpy as np
sys.path.insert(0, sys.argv[1])
from drake_dcm.apps import bench_controller as bc
from drake_dcm.config.load import load_scenario
z = np.load(sys.argv[3])
r = bc.hardware_controller(load_scenario(sys.argv[2]), z["times"], z["states"])
ms = r["timings_ms"]
print(json.dumps(dict(cpu=r["cpu_per_sim_s"], framework=r["framework_cpu_per_sim_s"],
                      mpc=ms["mpc_tick_cpu"]["median"], wbc=ms["wbc_update_cpu"]["median"])))
"""

FIGURES = ("cpu", "framework", "mpc", "wbc")


def _tree(path):
    path = os.path.abspath(path)
    if not os.path.isfile(os.path.join(path, "drake_dcm", "__init__.py")):
        raise SystemExit(f"error: {path} is not a checkout of drake-dcm (no drake_dcm/__init__.py)")
    return path


def _run(code, *args):
    out = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True)
    if out.returncode != 0:
        raise SystemExit(f"error: the benchmark of {args[0]} failed:\n{out.stderr[-2000:]}")
    return out.stdout


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--scenario", default="paper_fig2")
    a = ap.parse_args(argv)
    if a.rounds < 1:
        raise SystemExit(f"error: --rounds: expected at least 1, got {a.rounds}")
    trees = {"old": _tree(a.old), "new": _tree(a.new)}
    with tempfile.TemporaryDirectory() as tmp:
        states = os.path.join(tmp, "states.npz")
        _run(RECORD, trees["new"], a.scenario, states)
        res = {k: [] for k in trees}
        for i in range(a.rounds):
            for name, tree in trees.items():
                r = json.loads(_run(CHILD, tree, a.scenario, states).splitlines()[-1])
                res[name].append(r)
                print(f"round {i + 1} {name}: " + ", ".join(
                    f"{k} {r[k]:.3f}" for k in FIGURES), flush=True)
    med = {n: {k: sorted(r[k] for r in rs)[len(rs) // 2] for k in FIGURES}
           for n, rs in res.items()}
    print("median over the rounds (cpu and framework in CPU-s per simulated s, mpc and wbc "
          "in ms):")
    for k in FIGURES:
        print(f"  {k:9s} old {med['old'][k]:.3f}  new {med['new'][k]:.3f}  old/new "
              f"{med['old'][k] / med['new'][k]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
