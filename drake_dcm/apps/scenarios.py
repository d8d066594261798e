"""`drake-dcm scenarios`: the shipped scenarios, one line each.
`drake-dcm config [SCENARIO]`: every configuration field with its value (the scenario's,
or the defaults), unit and description."""
from __future__ import annotations

from drake_dcm.apps.common import add_robot_argument, add_set_argument
from drake_dcm.config.fields import describe
from drake_dcm.config.load import load_scenario, shipped_scenarios, switch_robot, with_settings
from drake_dcm.config.scenario import Scenario


def cmd_scenarios(args) -> int:
    for name in shipped_scenarios():
        print(f"{name:20s} {load_scenario(name).description}")
    return 0


def config_table(s, width: int = 24) -> str:
    """The lines of ``drake-dcm config``: field path, value (as in a scenario file),
    unit and description; values longer than ``width`` characters get a line of their
    own."""
    rows = describe(s)
    wp = max(len(r[0]) for r in rows)
    wv = min(width, max(len(r[1]) for r in rows))
    wu = max(len(r[2]) for r in rows)
    lines = [f"{'field':{wp}s}  {'value':{wv}s}  {'unit':{wu}s}  description"]
    for path, value, unit, doc in rows:
        if len(value) > wv:
            lines.append(f"{path:{wp}s}  {'(below)':{wv}s}  {unit:{wu}s}  {doc}")
            lines.append(f"{'':{wp}s}    = {value}")
        else:
            lines.append(f"{path:{wp}s}  {value:{wv}s}  {unit:{wu}s}  {doc}")
    return "\n".join(lines)


def cmd_config(args) -> int:
    if args.scenario:
        s = load_scenario(args.scenario, robot=args.robot)
    else:
        s = Scenario() if args.robot is None else switch_robot(Scenario(), args.robot)
    s = with_settings(s, args.set or [])
    print(f"# {args.scenario if args.scenario else 'defaults'}"
          f"{' on ' + s.humanoid.robot if args.robot else ''}"
          f"{' with ' + ', '.join(args.set) if args.set else ''}")
    print(config_table(s))
    return 0


def add_parser(sub):
    sub.add_parser("scenarios", help="list the shipped scenarios").set_defaults(func=cmd_scenarios)
    p = sub.add_parser("config", help="every configuration field: value, unit, description")
    p.add_argument("scenario", nargs="?", help="a shipped scenario name or a YAML path "
                                               "(default: the defaults)")
    add_robot_argument(p)
    add_set_argument(p)
    p.set_defaults(func=cmd_config)
