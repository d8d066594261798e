"""Typed scenario description, loaded from YAML.

A scenario is everything one simulation needs: the robot's reduced-model
parameters, the footstep plan and its timing, the CoM height plan, the MPC's
configuration and a push. Files are read with
``pydrake.common.yaml.yaml_load_typed``; before that, :func:`check_fields` walks
the raw YAML against the dataclass schema so that any error names the field
(``mpc.horizon_samples: must be > 0, got 0``) instead of failing deep inside.
"""


import dataclasses as dc
import math
import typing
from importlib import resources
from pathlib import Path

from pydrake.common.yaml import yaml_load_data, yaml_load_typed

MODES = ("cop", "cop+steps", "cop+cmp", "cop+steps+cmp")


class ScenarioError(ValueError):
    """A user error in a scenario: the message names the field."""


@dc.dataclass
class Robot:
    """Reduced-model robot parameters (SURENA III-like)."""
    mass: float = 90.0                 # kg
    foot_length: float = 0.22          # m, sole along x
    foot_width: float = 0.13           # m, sole along y
    hdot_max: float = 90.0             # N.m, upper body's |dH/dt| (paper: 70-90)
    h_max: float = 12.0                # N.m.s, upper body's |H| budget
    leg_reach: float = 0.60            # m, max horizontal hip-to-foot distance at touchdown


@dc.dataclass
class Footstep:
    side: str = "left"                 # which foot is placed: left | right
    position: list[float] = dc.field(default_factory=lambda: [0.0, 0.0])


@dc.dataclass
class Gait:
    """Footstep plan and the paper's phase timing (initial DSP, SSP, middle DSP, final DSP)."""
    initial_dsp: float = 1.0
    ssp: float = 0.6
    middle_dsp: float = 0.2
    final_dsp: float = 2.0
    left_foot: list[float] = dc.field(default_factory=lambda: [0.0, 0.1])
    right_foot: list[float] = dc.field(default_factory=lambda: [0.0, -0.1])
    footsteps: list[Footstep] = dc.field(default_factory=list)
    contact_size: list[float] = dc.field(default_factory=lambda: [0.0, 0.0])  # usable contact
    # surface under each foot [length, width] (e.g. a rock); 0 = the whole sole


@dc.dataclass
class Height:
    """CoM height above the ground: constant, or a smooth change over some steps."""
    com_height: float = 0.85           # m above ground at t = 0
    change: float = 0.0                # m, total change (negative = lowering)
    change_steps: list[int] = dc.field(default_factory=lambda: [1, 1])  # 1-based first, last step
    ground: float = 0.0                # m, ground height


@dc.dataclass
class StepLimits:
    """Footstep reachability relative to the stance foot, and eq. (15)."""
    max_forward: float = 0.45          # m, step ahead of the stance foot
    max_backward: float = 0.25         # m, step behind the stance foot
    min_width: float = 0.16            # m, lateral distance between feet (no crossing)
    max_width: float = 0.40            # m
    com_distance: float = 0.60         # m, eq. (15): |p_j - x(t_touchdown)| <= l per axis


@dc.dataclass
class Weights:
    """Cost weights of eq. (10) in SI units, plus the documented extensions."""
    cop_rate: float = 1e-3             # alpha_1, (m/s)^-2
    hdot: float = 2e-5                 # alpha_2, (N.m)^-2
    hddot: float = 1e-8                # alpha_3, (N.m/s)^-2
    cop_tracking: float = 1.0          # alpha_4, m^-2
    dcm_tracking: float = 50.0         # alpha_5, m^-2 (strong: see README)
    step_adjustment: float = 2.0       # footstep deviation from the plan, m^-2 (Griffin 2016)
    angular_momentum: float = 1e-4     # upper-body budget H, (N.m.s)^-2
    terminal: float = 1e4              # penalty on cop_N = xi_N of eq. (14) when soft, m^-2
    terminal_com: float = 10.0         # penalty on cop_N = x_N of eq. (14) when soft, m^-2: kept
    # mild because a horizon that ends in single support otherwise demands the CoM stop
    # over one foot, which drove OSQP to its iteration cap (paper_fig2: 39 -> 0 fallbacks)


@dc.dataclass
class Mpc:
    mode: str = "cop+steps+cmp"
    period: float = 0.01               # s, MPC re-solve period; also the first interval
    horizon_samples: int = 100         # N
    preview_steps: int = 3             # m
    horizon_time: float = 0.0          # s; 0 = preview_steps * (ssp + middle_dsp)
    weights: Weights = dc.field(default_factory=Weights)
    step_limits: StepLimits = dc.field(default_factory=StepLimits)
    osqp_eps: float = 1e-5             # OSQP eps_abs = eps_rel (the iterations and accuracy
                                       # it gives: SparseDcmMpc.SCHEDULE)
    terminal: str = "soft"             # eq. (14): hard equalities, or soft (penalised)


@dc.dataclass
class Push:
    force: list[float] = dc.field(default_factory=lambda: [0.0, 0.0])  # N, world x, y
    start: float = 0.0                 # s
    duration: float = 0.0              # s


@dc.dataclass
class Sim:
    plant_period: float = 0.001        # s
    settle_time: float = 1.0           # s simulated after the plan ends
    fall_com_margin: float = 0.35      # m, CoM this far outside the support polygon = fall
    capture_tolerance: float = 0.02    # m, final DCM distance to the support polygon
    capture_speed: float = 0.05        # m/s, final CoM speed to count as standing


@dc.dataclass
class Scenario:
    name: str = ""
    description: str = ""
    robot: Robot = dc.field(default_factory=Robot)
    gait: Gait = dc.field(default_factory=Gait)
    height: Height = dc.field(default_factory=Height)
    mpc: Mpc = dc.field(default_factory=Mpc)
    push: Push = dc.field(default_factory=Push)
    sim: Sim = dc.field(default_factory=Sim)


# ---------------------------------------------------------------- loading
def _type_name(t) -> str:
    return getattr(t, "__name__", str(t))


def check_fields(schema, data, path: str = "") -> None:
    """Raise ScenarioError naming the first field of ``data`` that does not fit ``schema``."""
    hints = typing.get_type_hints(schema)
    if not isinstance(data, dict):
        raise ScenarioError(f"{path or 'scenario'}: expected a mapping, got {data!r}")
    for key, value in data.items():
        where = f"{path}.{key}" if path else key
        if key not in hints:
            raise ScenarioError(f"{where}: unknown field (known: {', '.join(hints)})")
        _check_value(hints[key], value, where)


def _check_value(t, value, where):
    origin = typing.get_origin(t)
    if dc.is_dataclass(t):
        check_fields(t, value, where)
    elif origin is list:
        (item,) = typing.get_args(t)
        if not isinstance(value, list):
            raise ScenarioError(f"{where}: expected a list, got {value!r}")
        for i, v in enumerate(value):
            _check_value(item, v, f"{where}[{i}]")
    elif t is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ScenarioError(f"{where}: expected a number, got {value!r}")
        if not math.isfinite(value):
            raise ScenarioError(f"{where}: must be finite, got {value!r}")
    elif t is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{where}: expected an integer, got {value!r}")
    elif t is str:
        if not isinstance(value, str):
            raise ScenarioError(f"{where}: expected text, got {value!r}")


def _positive(where, value):
    if not value > 0:
        raise ScenarioError(f"{where}: must be > 0, got {value}")


def _non_negative(where, value):
    if not value >= 0:
        raise ScenarioError(f"{where}: must be >= 0, got {value}")


def validate(s: "Scenario") -> "Scenario":
    """Semantic checks: signs, sizes, modes and leg crossing. Returns ``s``."""
    for f in ("mass", "foot_length", "foot_width", "leg_reach"):
        _positive(f"robot.{f}", getattr(s.robot, f))
    for f in ("hdot_max", "h_max"):
        _non_negative(f"robot.{f}", getattr(s.robot, f))
    g = s.gait
    for f in ("initial_dsp", "ssp", "middle_dsp", "final_dsp"):
        _non_negative(f"gait.{f}", getattr(g, f))
    _positive("gait.ssp", g.ssp)
    for f in ("left_foot", "right_foot"):
        if len(getattr(g, f)) != 2:
            raise ScenarioError(f"gait.{f}: expected [x, y], got {getattr(g, f)}")
    if len(g.contact_size) != 2 or min(g.contact_size) < 0:
        raise ScenarioError(f"gait.contact_size: expected [length, width] >= 0, got {g.contact_size}")
    feet = {"left": g.left_foot, "right": g.right_foot}
    if g.left_foot[1] <= g.right_foot[1]:
        raise ScenarioError("gait.left_foot: the left foot must be left of the right foot (legs cross)")
    for i, step in enumerate(g.footsteps):
        where = f"gait.footsteps[{i}]"
        if step.side not in feet:
            raise ScenarioError(f"{where}.side: must be left or right, got {step.side!r}")
        if len(step.position) != 2:
            raise ScenarioError(f"{where}.position: expected [x, y], got {step.position}")
        other = feet["right" if step.side == "left" else "left"]
        lateral = (step.position[1] - other[1]) * (1 if step.side == "left" else -1)
        if lateral <= 0:
            raise ScenarioError(f"{where}: the {step.side} foot at y={step.position[1]} crosses the "
                                f"other foot at y={other[1]} (legs cross)")
        feet[step.side] = step.position
    h = s.height
    _positive("height.com_height", h.com_height)
    if h.com_height + h.change <= 0.1:
        raise ScenarioError(f"height.change: the CoM would end at {h.com_height + h.change} m")
    if len(h.change_steps) != 2 or not 1 <= h.change_steps[0] <= h.change_steps[1]:
        raise ScenarioError(f"height.change_steps: expected [first, last] with 1 <= first <= last, "
                            f"got {h.change_steps}")
    if h.change and h.change_steps[1] > len(g.footsteps):
        raise ScenarioError(f"height.change_steps: step {h.change_steps[1]} does not exist "
                            f"({len(g.footsteps)} footsteps)")
    m = s.mpc
    if m.mode not in MODES:
        raise ScenarioError(f"mpc.mode: unknown mode {m.mode!r} (one of {', '.join(MODES)})")
    if m.terminal not in ("soft", "hard"):
        raise ScenarioError(f"mpc.terminal: must be soft or hard, got {m.terminal!r}")
    _positive("mpc.period", m.period)
    _positive("mpc.osqp_eps", m.osqp_eps)
    if m.horizon_samples < 2:
        raise ScenarioError(f"mpc.horizon_samples: must be >= 2, got {m.horizon_samples}")
    _positive("mpc.preview_steps", m.preview_steps)
    _non_negative("mpc.horizon_time", m.horizon_time)
    for f in dc.fields(m.weights):
        _non_negative(f"mpc.weights.{f.name}", getattr(m.weights, f.name))
    sl = m.step_limits
    for f in dc.fields(sl):
        _positive(f"mpc.step_limits.{f.name}", getattr(sl, f.name))
    if sl.min_width >= sl.max_width:
        raise ScenarioError("mpc.step_limits.min_width: must be < max_width")
    if len(s.push.force) != 2:
        raise ScenarioError(f"push.force: expected [fx, fy], got {s.push.force}")
    _non_negative("push.start", s.push.start)
    _non_negative("push.duration", s.push.duration)
    _positive("sim.plant_period", s.sim.plant_period)
    _non_negative("sim.settle_time", s.sim.settle_time)
    _positive("sim.fall_com_margin", s.sim.fall_com_margin)
    if abs(round(m.period / s.sim.plant_period) * s.sim.plant_period - m.period) > 1e-9:
        raise ScenarioError("mpc.period: must be a multiple of sim.plant_period")
    return s


def shipped_scenarios() -> list[str]:
    folder = resources.files("drake_dcm") / "scenarios"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".yaml"))


def scenario_path(name_or_path: str) -> Path:
    """A shipped scenario's name or a YAML path -> the file's path."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml"):
        if not p.is_file():
            raise ScenarioError(f"scenario: no such file {name_or_path}")
        return p
    folder = resources.files("drake_dcm") / "scenarios"
    candidate = Path(str(folder / f"{name_or_path}.yaml"))
    if not candidate.is_file():
        raise ScenarioError(f"scenario: unknown scenario {name_or_path!r} "
                            f"(shipped: {', '.join(shipped_scenarios())})")
    return candidate


def load_scenario(name_or_path: str) -> "Scenario":
    path = scenario_path(name_or_path)
    text = path.read_text()
    try:
        raw = yaml_load_data(text) or {}
    except Exception as e:  # the YAML parser's own message names line/column
        raise ScenarioError(f"scenario {path.name}: not valid YAML: {str(e).splitlines()[0]}")
    check_fields(Scenario, raw)
    s = yaml_load_typed(schema=Scenario, data=text)
    if not s.name:
        s.name = path.stem
    return validate(s)
