"""`drake-dcm diagnose LOG`: where a humanoid run departed from what the MPC planned.

Reads an ``.npz`` of ``drake-dcm simulate SCENARIO --model humanoid --log LOG`` and
prints the divergences between the plan and what the robot did, in time order, the
first one at or after the push marked (:mod:`drake_dcm.evaluation.diagnosis`); ``--plot``
draws the planned and realised signals with those times marked; ``--json`` prints the
events and the summary as one JSON object.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from drake_dcm.errors import UserError


def load_npz(path: str) -> dict:
    p = Path(path)
    if not p.is_file():
        raise UserError(f"diagnose: no such file {path}")
    try:
        with np.load(p, allow_pickle=False) as z:
            return {k: (z[k][()] if z[k].shape == () else z[k]) for k in z.files}
    except (OSError, ValueError) as e:
        raise UserError(f"diagnose: {path} is not a run log (.npz): {type(e).__name__}")


def cmd_diagnose(args) -> int:
    from drake_dcm.apps.common import check_plot_path
    from drake_dcm.evaluation.diagnosis import diagnose_log, format_diagnosis
    check_plot_path(args.plot, "--plot")
    log = load_npz(args.log)
    robot = None
    if args.robot:
        from drake_dcm.robots import load_robot
        robot = load_robot(args.robot, field="--robot")
    d = diagnose_log(log, robot, hold=args.hold)
    if args.plot:
        from drake_dcm.evaluation.plots import plot_diagnosis
        plot_diagnosis(log, d, args.plot)
    if args.json:
        out = dict(robot=d["robot"], scenario=d["scenario"], push_start=d["push_start"],
                   events=d["events"], first=d["first"],
                   summary=dict(d["summary"], landings=[
                       dict(lg, landed=lg["landed"].tolist(), commanded=lg["commanded"].tolist())
                       for lg in d["summary"]["landings"]]))
        print(json.dumps(out, indent=1))
    else:
        print(format_diagnosis(d))
        if args.plot:
            print(f"  plots: {args.plot}")
    return 0


def add_parser(sub):
    p = sub.add_parser("diagnose", help="a humanoid run log: where it left the MPC's plan")
    p.add_argument("log", help="an .npz of `simulate --model humanoid --log`")
    p.add_argument("--robot", help="the robot description (default: the one the log names)")
    p.add_argument("--plot", help="write the planned and realised signals (.png)")
    p.add_argument("--hold", type=float, default=0.02,
                   help="a divergence counts once it lasts this long (s)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_diagnose)
