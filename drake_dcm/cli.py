"""`drake-dcm`: simulate | scenarios | sweep | bench | controller | robot-sim | plot-log.

User errors (bad scenario, bad option) print one line ``drake-dcm: error: ...`` on
stderr and exit with status 2, without a traceback.
"""
from __future__ import annotations

import argparse
import sys

from .scenario import MODES, ScenarioError, load_scenario, shipped_scenarios, validate


class UserError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise UserError(message)


def _floats(text: str, n: int, name: str) -> list[float]:
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise UserError(f"{name}: expected {n} comma-separated numbers, got {text!r}")
    if len(vals) != n:
        raise UserError(f"{name}: expected {n} comma-separated numbers, got {text!r}")
    return vals


def scenario_with_overrides(args):
    s = load_scenario(args.scenario)
    if getattr(args, "mode", None):
        if args.mode not in MODES:
            raise UserError(f"--mode: unknown mode {args.mode!r} (one of {', '.join(MODES)})")
        s.mpc.mode = args.mode
    if getattr(args, "push", None) is not None:
        s.push.force = _floats(args.push, 2, "--push")
    if getattr(args, "push_start", None) is not None:
        s.push.start = args.push_start
    if getattr(args, "push_duration", None) is not None:
        s.push.duration = args.push_duration
    if getattr(args, "horizon", None) is not None:
        s.mpc.horizon_samples = args.horizon
    return validate(s)


def cmd_scenarios(args):
    for name in shipped_scenarios():
        s = load_scenario(name)
        print(f"{name:20s} {s.description}")
    return 0


def cmd_simulate(args):
    from .results import dumps, human_summary, make_log, save_log, summarize
    s = scenario_with_overrides(args)
    if args.model == "humanoid":
        from .diagrams.humanoid_sim import run_humanoid_cli
        return run_humanoid_cli(s, args)
    from .diagrams.lipm import run_lipm
    run = run_lipm(s)
    log = make_log(run)
    summary = summarize(log, run["plan"], s)
    if args.log:
        save_log(args.log, log)
    if args.plot:
        from .plots import plot_run
        plot_run(log, run["plan"], args.plot, title=f"{s.name} [{s.mpc.mode}] push {s.push.force} N")
    print(dumps(summary) if args.json else human_summary(summary))
    return 0


def main(argv=None) -> int:
    p = _Parser(prog="drake-dcm", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    sub.add_parser("scenarios", help="list the shipped scenarios").set_defaults(func=cmd_scenarios)
    sim = sub.add_parser("simulate", help="simulate one scenario")
    sim.add_argument("scenario", help="a shipped scenario name or a YAML path")
    sim.add_argument("--model", choices=("lipm", "humanoid"), default="lipm")
    sim.add_argument("--mode", help=f"one of {', '.join(MODES)}")
    sim.add_argument("--push", help="push force FX,FY in N")
    sim.add_argument("--push-start", type=float)
    sim.add_argument("--push-duration", type=float)
    sim.add_argument("--horizon", type=int, help="MPC horizon samples N")
    sim.add_argument("--log", help="write the run log (.npz)")
    sim.add_argument("--plot", help="write the plots (.png)")
    sim.add_argument("--json", action="store_true", help="print one JSON object")
    sim.add_argument("--meshcat", action="store_true", help="humanoid: serve a live Meshcat")
    sim.add_argument("--html", help="humanoid: write the Meshcat replay as one HTML file")
    sim.set_defaults(func=cmd_simulate)
    from . import bench as _bench, compare_logs as _cmp, lcm_processes as _lcm, sweep as _sweep
    _sweep.add_parser(sub)
    _cmp.add_parser(sub)
    _bench.add_parser(sub)
    _lcm.add_lcm_parsers(sub)
    try:
        args = p.parse_args(argv)
        return args.func(args)
    except (UserError, ScenarioError, ValueError) as e:
        print(f"drake-dcm: error: {str(e).splitlines()[0] if str(e) else type(e).__name__}",
              file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into head & co.
        return 0
    except KeyboardInterrupt:
        print("drake-dcm: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    # Run the imported module's main, so that its UserError is the class the commands raise.
    from drake_dcm.cli import main as _main
    sys.exit(_main())
