#!/usr/bin/env python3
"""The whole-body QP of two source trees, solved back to back on the same recorded inputs.

    python tools/wbc_ab.py OLD_TREE NEW_TREE [--rounds 3] [--scenario paper_fig2]

Each tree is a checkout of this repository (e.g. ``git worktree add /tmp/old <commit>``).
NEW_TREE records once what its WholeBodyController was given at every tick of
``drake-dcm bench --controller``'s subdiagram replay (the plant state and the task inputs);
every round then replays those inputs through each tree's WholeBodyController, one solve
after the other in a fresh process, trees taking turns so that a change in the machine's
speed falls on both. Printed per round and tree: the solve's median and p99 thread CPU time
(the ``status`` figure); then the medians over the rounds, their ratio, and the largest
difference of the two trees' torques and contact forces (the same QP gives the same
solution to the solver's tolerance).
"""
from __future__ import annotations

import os
import sys
import tempfile

import numpy as np

import ab_trees

# the inputs of every solve, in NEW_TREE
RECORD = r"""
import sys
import numpy as np
sys.path.insert(0, sys.argv[1])
from drake_dcm.apps import bench_controller as bc
from drake_dcm.config.load import load_scenario
from drake_dcm.systems import whole_body_controller as wm
s = load_scenario(sys.argv[2])
t, x = bc.record_humanoid_states(s)
rows = []
solve = wm.WholeBodyController.solve
def spy(self, x_plant, com, comv, coma, hdot, sched, swing, h_des=None, warm=None,
        patches=None):
    rows.append(np.concatenate([x_plant, com, comv, coma, hdot, sched, swing,
                                np.zeros(3) if h_des is None else h_des,
                                np.full(8, np.nan) if patches is None else patches]))
    return solve(self, x_plant, com, comv, coma, hdot, sched, swing, h_des, warm, patches)
wm.WholeBodyController.solve = spy
bc.humanoid_controller(s, t, x)
np.savez(sys.argv[3], rows=np.array(rows))
"""

# one tree's WBC (built as the controller builds it) over the recorded inputs
CHILD = r"""
import json, sys
import numpy as np
sys.path.insert(0, sys.argv[1])
from pydrake.systems.framework import DiagramBuilder
from drake_dcm.config.humanoid import humanoid_scenario
from drake_dcm.config.load import load_scenario
from drake_dcm.model.gait import FootstepPlan
from drake_dcm.model.height import HeightPlan
from drake_dcm.stations.hardware_station import controller_plant
from drake_dcm.stations.walking_controller import add_walking_controller
from drake_dcm.systems.whole_body_controller import WholeBodyController
s, _ = humanoid_scenario(load_scenario(sys.argv[2]))
plan = FootstepPlan.from_scenario(s)
plant = controller_plant(s)
_, parts = add_walking_controller(DiagramBuilder(), s, plant, plan,
                                  HeightPlan.from_scenario(s, plan))
wbc = next(p for p in parts.values() if isinstance(p, WholeBodyController))
rows = np.load(sys.argv[3])["rows"]
nx = plant.num_positions() + plant.num_velocities()
cpu, out, warm = [], [], None
for r in rows:
    k = nx
    com, comv, coma, hdot = (r[k + 3 * i:k + 3 * i + 3] for i in range(4))
    sched, swing, h = r[k + 12:k + 14], r[k + 14:k + 26], r[k + 26:k + 29]
    patches = None if np.isnan(r[k + 29]) else r[k + 29:k + 37]
    sol = wbc.solve(r[:nx], com, comv, coma, hdot, sched, swing, h, warm=warm, patches=patches)
    warm = sol.warm
    cpu.append(sol.cpu_time)
    out.append(np.concatenate([sol.tau, sol.forces]))
np.save(sys.argv[4], np.array(out))
print(json.dumps(dict(median=1e3 * float(np.median(cpu)),
                      p99=1e3 * float(np.percentile(cpu, 99)), nu=len(sol.tau))))
"""


def main(argv=None) -> int:
    a = ab_trees.parse(__doc__, argv)
    with tempfile.TemporaryDirectory() as tmp:
        outs = {k: os.path.join(tmp, k + ".npy") for k in ("old", "new")}
        res = ab_trees.take_turns(
            a, RECORD, CHILD, tmp, lambda i, name, r: print(
                f"round {i} {name}: solve CPU median {r['median']:.3f} ms, p99 {r['p99']:.3f} ms",
                flush=True), child_args=lambda name: (outs[name],))
        o, n = np.load(outs["old"]), np.load(outs["new"])
        nu = res["new"][0]["nu"]
    med = {k: sorted(r["median"] for r in rs)[len(rs) // 2] for k, rs in res.items()}
    print(f"{len(o)} solves; median over the rounds: old {med['old']:.3f} ms, new "
          f"{med['new']:.3f} ms, new / old {med['new'] / med['old']:.2f}")
    print(f"largest difference: torques {np.abs(o[:, :nu] - n[:, :nu]).max():.2g} N m, "
          f"contact forces {np.abs(o[:, nu:] - n[:, nu:]).max():.2g} N")
    return 0


if __name__ == "__main__":
    sys.exit(main())
