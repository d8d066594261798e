"""What several commands share: the scenario argument and its command-line overrides,
and the checks of a command's input that must run before any simulation starts."""
from __future__ import annotations

import os
from pathlib import Path

from drake_dcm.config.load import load_scenario, validate, with_settings
from drake_dcm.config.scenario import MODES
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


def check_output_path(path, option: str) -> None:
    """Refuse an output file the command could not write, before it does any work: its
    folder must exist and be writable, and the path must not be a folder. ``path``
    None (the option not given) passes. Nothing is created."""
    if path is None:
        return
    p = Path(path)
    if str(path) == "" or str(path).endswith(("/", os.sep)) or p.is_dir():
        raise UserError(f"{option}: {str(path)!r} names a folder, not a file")
    folder = p.parent
    if not folder.is_dir():
        raise UserError(f"{option}: {path}: no such folder {str(folder)!r}")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise UserError(f"{option}: {path}: the folder {str(folder)!r} is not writable")
    if p.exists() and not os.access(p, os.W_OK):
        raise UserError(f"{option}: {path}: the file is not writable")


def check_plot_path(path, option: str = "--plot") -> None:
    """:func:`check_output_path`, and the file's extension names an image format
    matplotlib writes (none: PNG)."""
    check_output_path(path, option)
    if path is None or not Path(path).suffix:
        return
    from matplotlib.figure import Figure
    formats = Figure().canvas.get_supported_filetypes()
    if Path(path).suffix[1:].lower() not in formats:
        raise UserError(f"{option}: {path}: unknown image format {Path(path).suffix!r} "
                        f"(one of {', '.join('.' + f for f in sorted(formats))})")


def check_output_paths(args, *options: str) -> None:
    """:func:`check_output_path` of each ``--option`` of ``args`` (``"--log"`` reads
    ``args.log``; ``--plot`` is :func:`check_plot_path`)."""
    for option in options:
        check = check_plot_path if option == "--plot" else check_output_path
        check(getattr(args, option.lstrip("-").replace("-", "_"), None), option)


def add_set_argument(p) -> None:
    """``--set PATH=VALUE``, repeatable: any scenario field (``drake-dcm config`` lists them)."""
    p.add_argument("--set", action="append", default=[], metavar="PATH=VALUE",
                   help="set a scenario field, e.g. mpc.weights.hdot=1e-4 (repeatable; "
                        "`drake-dcm config` lists the fields)")


def add_robot_argument(p) -> None:
    """``--robot NAME|PATH``: the robot description the humanoid runs (``humanoid.robot``)."""
    p.add_argument("--robot", help="the humanoid's robot: a shipped description (drake-dcm "
                                   "robots) or a description YAML path (default: the "
                                   "scenario's humanoid.robot)")


def add_scenario_arguments(p, push_help: str = "push force FX,FY in N") -> None:
    """The scenario and the overrides every simulating command takes."""
    p.add_argument("scenario", help="a shipped scenario name or a YAML path")
    add_robot_argument(p)
    p.add_argument("--mode", help=f"one of {', '.join(MODES)}")
    p.add_argument("--push", help=push_help)
    p.add_argument("--push-start", type=float)
    p.add_argument("--push-duration", type=float)
    add_set_argument(p)


def scenario_with_overrides(args):
    """The scenario of ``args.scenario`` with the command-line overrides applied: first
    ``--set`` (in order), then the named options (``--mode``, ``--push``, ...); the
    result is validated. ``--robot`` is applied first: its description's defaults lie
    under the scenario file's values."""
    s = load_scenario(args.scenario, robot=getattr(args, "robot", None))
    s = with_settings(s, getattr(args, "set", None) or [])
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


def check_humanoid_height(s) -> None:
    """Refuse a scenario the humanoid cannot run, before a run builds it: its robot
    (``humanoid.robot``) must load, its description's names must be in its model and its
    standing posture must put both soles flat at the scenario's initial stance with the
    CoM at the height the run starts at (``height.com_height``, capped by
    ``humanoid.max_com_height``): :func:`drake_dcm.robots.checks.check_robot`."""
    from drake_dcm.robots.checks import check_robot
    check_robot(s)
