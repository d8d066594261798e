"""What the A/B tools share (``controller_ab.py``, ``wbc_ab.py``): their arguments (two source
trees, rounds) and running a benchmark child in a fresh process against one tree."""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys


def parse(doc: str, argv, scenario: str = "paper_fig2") -> argparse.Namespace:
    """OLD NEW [--rounds R] [--scenario S], the trees checked (one-line errors)."""
    ap = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--scenario", default=scenario)
    a = ap.parse_args(argv)
    if a.rounds < 1:
        raise SystemExit(f"error: --rounds: expected at least 1, got {a.rounds}")
    a.old, a.new = tree(a.old), tree(a.new)
    return a


def tree(path: str) -> str:
    path = os.path.abspath(path)
    if not os.path.isfile(os.path.join(path, "drake_dcm", "__init__.py")):
        raise SystemExit(f"error: {path} is not a checkout of drake-dcm (no drake_dcm/__init__.py)")
    return path


def run(code: str, *args: str) -> str:
    """The stdout of ``python -c code args`` (args[0]: the tree); a failure exits."""
    out = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True)
    if out.returncode != 0:
        raise SystemExit(f"error: the benchmark of {args[0]} failed:\n{out.stderr[-2000:]}")
    return out.stdout


def take_turns(a: argparse.Namespace, record: str, child: str, tmp: str, show,
               child_args=lambda name: ()) -> dict:
    """Record once with the new tree (``record``'s arguments: tree, scenario, an ``.npz``
    path in ``tmp``), then ``a.rounds`` rounds of ``child`` per tree, trees taking turns
    (arguments: tree, scenario, that path, ``*child_args(name)``). A child's last line of
    output is its figures as JSON; ``show(round, name, figures)`` prints them. Returns
    {"old": [figures per round], "new": [...]}."""
    trees = {"old": a.old, "new": a.new}
    data = os.path.join(tmp, "recorded.npz")
    run(record, trees["new"], a.scenario, data)
    res = {k: [] for k in trees}
    for i in range(a.rounds):
        for name, path in trees.items():
            r = json.loads(run(child, path, a.scenario, data, *child_args(name)).splitlines()[-1])
            res[name].append(r)
            show(i + 1, name, r)
    return res
