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

import sys
import tempfile

import ab_trees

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


def main(argv=None) -> int:
    a = ab_trees.parse(__doc__, argv)
    with tempfile.TemporaryDirectory() as tmp:
        res = ab_trees.take_turns(a, RECORD, CHILD, tmp, lambda i, name, r: print(
            f"round {i} {name}: " + ", ".join(f"{k} {r[k]:.3f}" for k in FIGURES), flush=True))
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
