"""What several commands share: the scenario argument and its command-line overrides."""
from __future__ import annotations

from drake_dcm.config.scenario import MODES
from drake_dcm.config.load import load_scenario, validate
from drake_dcm.errors import UserError


def floats(text: str, n: int, name: str) -> list[float]:
    """``n`` comma-separated numbers of option ``name``."""
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise UserError(f"{name}: expected {n} comma-separated numbers, got {text!r}")
    if len(vals) != n:
        raise UserError(f"{name}: expected {n} comma-separated numbers, got {text!r}")
    return vals


def add_scenario_arguments(p, push_help: str = "push force FX,FY in N") -> None:
    """The scenario and the overrides every simulating command takes."""
    p.add_argument("scenario", help="a shipped scenario name or a YAML path")
    p.add_argument("--mode", help=f"one of {', '.join(MODES)}")
    p.add_argument("--push", help=push_help)
    p.add_argument("--push-start", type=float)
    p.add_argument("--push-duration", type=float)


def scenario_with_overrides(args):
    """The scenario of ``args.scenario`` with the command-line overrides applied."""
    s = load_scenario(args.scenario)
    if getattr(args, "mode", None):
        if args.mode not in MODES:
            raise UserError(f"--mode: unknown mode {args.mode!r} (one of {', '.join(MODES)})")
        s.mpc.mode = args.mode
    if getattr(args, "push", None) is not None:
        s.push.force = floats(args.push, 2, "--push")
    if getattr(args, "push_start", None) is not None:
        s.push.start = args.push_start
    if getattr(args, "push_duration", None) is not None:
        s.push.duration = args.push_duration
    if getattr(args, "horizon", None) is not None:
        s.mpc.horizon_samples = args.horizon
    return validate(s)
