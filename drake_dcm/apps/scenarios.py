"""`drake-dcm scenarios`: the shipped scenarios, one line each."""
from __future__ import annotations

from drake_dcm.config.load import load_scenario, shipped_scenarios


def cmd_scenarios(args) -> int:
    for name in shipped_scenarios():
        print(f"{name:20s} {load_scenario(name).description}")
    return 0


def add_parser(sub):
    sub.add_parser("scenarios", help="list the shipped scenarios").set_defaults(func=cmd_scenarios)
