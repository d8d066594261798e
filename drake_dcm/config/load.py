"""Reading a scenario: YAML -> :class:`~drake_dcm.config.scenario.Scenario`, every error
naming its field.

:func:`check_fields` walks the raw YAML against the dataclass schema before
``pydrake.common.yaml.yaml_load_typed`` sees it, so that an unknown field or a value of
the wrong type is reported by its path (``mpc.horizon_samples: expected an integer``).
Numbers written in exponent notation without a decimal point (``1e9``), which YAML 1.1
reads as text, are accepted as numbers. :func:`validate` then checks the bounds every
field declares and the rules between fields.

The robot a scenario runs on (``humanoid.robot``, or ``robot=`` / ``--robot``) lays its
description's defaults under the file's values (:func:`scenario_layers`): a field the
file does not set takes the robot's value (``--set humanoid.robot=...``:
:func:`switch_robot`). Robot descriptions are read with the same field checks
(:func:`drake_dcm.config.robot_description.load_description`).
"""
from __future__ import annotations

import copy
import dataclasses as dc
import typing
from importlib import resources
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump, yaml_load_data, yaml_load_typed

from drake_dcm.config.fields import _check_value, check_bounds, check_fields
from drake_dcm.config.robot_description import (DEFAULT_ROBOT, description_path,
                                                load_description, robot_ref,
                                                scenario_defaults)
from drake_dcm.config.scenario import Scenario
from drake_dcm.errors import ConfigError


def validate(s: Scenario) -> Scenario:
    """The declared bounds of every field and the rules between fields. Returns ``s``."""
    check_bounds(s)
    g = s.gait
    for i, f in enumerate(g.footsteps):
        if len(f.position) not in (2, 3):
            raise ConfigError(f"gait.footsteps[{i}].position: expected [x, y] or [x, y, z], "
                              f"got {len(f.position)} values")
    feet = {"left": g.left_foot, "right": g.right_foot}
    if g.left_foot[1] <= g.right_foot[1]:
        raise ConfigError("gait.left_foot: the left foot must be left of the right foot (legs cross)")
    for i, step in enumerate(g.footsteps):
        other = feet["right" if step.side == "left" else "left"]
        lateral = (step.position[1] - other[1]) * (1 if step.side == "left" else -1)
        if lateral <= 0:
            raise ConfigError(f"gait.footsteps[{i}]: the {step.side} foot at y={step.position[1]} "
                              f"crosses the other foot at y={other[1]} (legs cross)")
        feet[step.side] = step.position
    h = s.height
    if h.com_height + h.change <= 0.1:
        raise ConfigError(f"height.change: the CoM would end at {h.com_height + h.change:g} m "
                          f"(height.com_height {h.com_height:g} + change {h.change:g})")
    first, last = h.change_steps
    if first > last:
        raise ConfigError(f"height.change_steps: expected [first, last] with first <= last, "
                          f"got {h.change_steps}")
    if h.change and last > len(g.footsteps):
        raise ConfigError(f"height.change_steps: step {last} does not exist "
                          f"({len(g.footsteps)} footsteps)")
    m = s.mpc
    sl = m.step_limits
    if sl.min_width >= sl.max_width:
        raise ConfigError(f"mpc.step_limits.min_width: must be < max_width ({sl.max_width:g}), "
                          f"got {sl.min_width:g}")
    if abs(round(m.period / s.sim.plant_period) * s.sim.plant_period - m.period) > 1e-9:
        raise ConfigError(f"mpc.period: must be a multiple of sim.plant_period "
                          f"({s.sim.plant_period:g} s), got {m.period:g}")
    if not m.solver.schedule:
        raise ConfigError("mpc.solver.schedule: needs at least one phase")
    tm = m.timing
    for lo, hi in (("min_swing", "max_swing"), ("min_dsp", "max_dsp")):
        if getattr(tm, lo) > getattr(tm, hi):
            raise ConfigError(f"mpc.timing.{lo}: must be <= {hi} ({getattr(tm, hi):g}), "
                              f"got {getattr(tm, lo):g}")
    hm = s.humanoid
    if abs(round(hm.wbc_period / s.sim.plant_period) * s.sim.plant_period - hm.wbc_period) > 1e-9:
        raise ConfigError(f"humanoid.wbc_period: must be a multiple of sim.plant_period "
                          f"({s.sim.plant_period:g} s), got {hm.wbc_period:g}")
    description_path(hm.robot)
    if hm.wbc.contact_half_size and len(hm.wbc.contact_half_size) != 2:
        raise ConfigError(f"humanoid.wbc.contact_half_size: expected [] or [x, y], got "
                          f"{hm.wbc.contact_half_size}")
    _validate_terrain(s)
    return s


def _fmt(v) -> str:
    return "[" + ", ".join(f"{float(x):g}" for x in v) + "]"


def _validate_terrain(s: Scenario) -> None:
    """The rules of 3-D footsteps and terrain: each footstep's [x, y(, z)] and region,
    boxes above the floor and clear of the initial stance, no foot standing in a box or
    on the other foot, regions that contain their footsteps, and rises and drops the
    legs reach (``mpc.step_limits.max_rise`` / ``max_drop``)."""
    from drake_dcm.model.gait import foothold_geometry

    g, floor = s.gait, s.height.ground
    for i, f in enumerate(g.footsteps):
        r = f.region
        if r and (len(r) != 4 or not (r[0] < r[1] and r[2] < r[3])):
            raise ConfigError(f"gait.footsteps[{i}].region: expected [] or [x_min, x_max, "
                              f"y_min, y_max] with min < max, got {_fmt(r)}")
    for i, b in enumerate(s.terrain.boxes):
        if b.top <= floor:
            raise ConfigError(f"terrain.boxes[{i}].top: must be above the floor (height.ground "
                              f"{floor:g}), got {b.top:g}")
    geo = foothold_geometry(s)
    terrain, hts, surf = geo["terrain"], geo["heights"], geo["surfaces"]
    sole = np.array([0.5 * s.robot.foot_length, 0.5 * s.robot.foot_width])
    for k, (name, p) in enumerate((("left_foot", g.left_foot), ("right_foot", g.right_foot))):
        c = np.asarray(p[:2], float)
        for b in terrain.overlapping(c - sole, c + sole):
            if terrain.boxes[b].top > hts[k] + 1e-9:
                raise ConfigError(f"terrain.boxes[{b}]: intersects the initial {name.split('_')[0]} "
                                  f"foot at {_fmt(c)} (its top {terrain.boxes[b].top:g} m is above "
                                  f"the foot's {hts[k]:g} m)")
    if abs(hts[0] - hts[1]) > 1e-9:
        raise ConfigError(f"gait.right_foot: the initial feet must stand at one height (left "
                          f"{hts[0]:g} m, right {hts[1]:g} m)")
    sl = s.mpc.step_limits
    latest = {"left": 0, "right": 1}
    pos = {0: np.asarray(g.left_foot[:2], float), 1: np.asarray(g.right_foot[:2], float)}
    for i, f in enumerate(g.footsteps):
        k = 2 + i
        c = np.asarray(f.position[:2], float)
        where = f"gait.footsteps[{i}]"
        z = geo["given_z"][i]
        if z is not None and abs(z - hts[k]) > 1e-6:
            src = f"terrain.boxes[{surf[k].box}]" if surf[k].bounded else "the floor"
            raise ConfigError(f"{where}.position: z = {z:g} m is not the height of the terrain "
                              f"under the foot ({hts[k]:g} m, {src})")
        for b in terrain.overlapping(c - sole, c + sole):
            if terrain.boxes[b].top > hts[k] + 1e-9:
                raise ConfigError(f"{where}: the {f.side} foot at {_fmt(c)} stands in "
                                  f"terrain.boxes[{b}] (its top {terrain.boxes[b].top:g} m is "
                                  f"above the foot's surface at {hts[k]:g} m)")
        # A foot placed onto the other: its centre on the other's sole. (Soles that only
        # touch at their edges, feet side by side, are a plan the MPC handles.)
        other = latest["right" if f.side == "left" else "left"]
        d = np.abs(c - pos[other])
        if np.all(d < sole - 1e-9):
            raise ConfigError(f"{where}: the {f.side} foot at {_fmt(c)} overlaps the other foot "
                              f"at {_fmt(pos[other])} (its centre on the other's "
                              f"{2 * sole[0]:g} x {2 * sole[1]:g} m sole)")
        reg = geo["regions"][k]
        if reg is not None:
            lo, hi = np.asarray(reg[0], float), np.asarray(reg[1], float)
            if np.any(c < lo - 1e-9) or np.any(c > hi + 1e-9):
                box = f"its terrain box's (terrain.boxes[{surf[k].box}], terrain.region_margin " \
                      f"{s.terrain.region_margin:g} m)" if geo["derived"][i] else "its"
                raise ConfigError(f"{where}.region: {box} region x {_fmt([lo[0], hi[0]])}, "
                                  f"y {_fmt([lo[1], hi[1]])} does not contain the footstep at "
                                  f"{_fmt(c)}")
        rise = hts[k] - hts[other]
        if rise > sl.max_rise + 1e-9:
            raise ConfigError(f"{where}.position: a rise of {rise:g} m from the stance foot; the "
                              f"legs reach mpc.step_limits.max_rise = {sl.max_rise:g} m")
        if -rise > sl.max_drop + 1e-9:
            raise ConfigError(f"{where}.position: a drop of {-rise:g} m from the stance foot; the "
                              f"legs reach mpc.step_limits.max_drop = {sl.max_drop:g} m")
        latest[f.side] = k
        pos[k] = c


def shipped_scenarios() -> list[str]:
    folder = resources.files("drake_dcm.config") / "scenarios"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".yaml"))


def scenario_path(name_or_path: str) -> Path:
    """A shipped scenario's name or a YAML path -> the file's path."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml"):
        if not p.is_file():
            raise ConfigError(f"scenario: no such file {name_or_path}")
        return p
    candidate = Path(str(resources.files("drake_dcm.config") / "scenarios" / f"{name_or_path}.yaml"))
    if not candidate.is_file():
        raise ConfigError(f"scenario: unknown scenario {name_or_path!r} "
                          f"(shipped: {', '.join(shipped_scenarios())})")
    return candidate


def _merge(base: dict, over: dict) -> dict:
    """``over`` laid on ``base`` (mappings merged key by key, anything else replaced)."""
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) \
            else v
    return out


def scenario_layers(ref: str, field: str = "humanoid.robot") -> dict:
    """The raw scenario mapping a robot lays under a scenario file: its description's
    defaults (:func:`~drake_dcm.config.robot_description.scenario_defaults`) and
    ``humanoid.robot`` itself."""
    ref = robot_ref(ref, field)
    d, _ = load_description(ref, field)
    layer = scenario_defaults(d)
    layer["humanoid"]["robot"] = ref
    return layer


def load_scenario(name_or_path: str, robot: str | None = None) -> Scenario:
    """The scenario of a shipped name or a YAML file, checked (ConfigError naming the
    file or the field otherwise). ``robot``: a robot description (name or path) in place
    of the file's ``humanoid.robot``; its defaults lie under the file's values."""
    path = scenario_path(name_or_path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        raise ConfigError(f"scenario {path}: not UTF-8 text (byte {e.start}); a scenario is a "
                          f"YAML text file") from None
    except OSError as e:
        raise ConfigError(f"scenario {path}: cannot read ({e.strerror or type(e).__name__})") from None
    try:
        raw = yaml_load_data(text) or {}
    except Exception as e:  # the YAML parser's own message names line and column
        msg = " ".join(str(e).split())
        raise ConfigError(f"scenario {path}: not valid YAML: {msg}") from None
    raw = check_fields(Scenario, raw)
    field = "humanoid.robot"
    if robot is not None:
        raw = _merge(raw, {"humanoid": {"robot": robot}})
        field = "--robot"
    layers = scenario_layers(raw.get("humanoid", {}).get("robot", DEFAULT_ROBOT), field)
    raw = _merge(layers, raw)
    raw["humanoid"]["robot"] = layers["humanoid"]["robot"]
    s = yaml_load_typed(schema=Scenario, data=yaml_dump(raw))
    if not s.name:
        s.name = path.stem
    return validate(s)


def _typed(t, value):
    """A value checked by :func:`_check_value` as the type ``t`` (dataclasses built)."""
    if dc.is_dataclass(t):
        hints = typing.get_type_hints(t)
        return t(**{k: _typed(hints[k], v) for k, v in value.items()})
    if typing.get_origin(t) is list:
        (item,) = typing.get_args(t)
        return [_typed(item, v) for v in value]
    return value


def with_settings(s: Scenario, settings) -> Scenario:
    """``s`` with ``settings`` applied in order, each ``path=value``
    (``mpc.weights.hdot=1e-4``, ``humanoid.wbc.w_hdot=3``, ``gait.contact_size=[0.1,0.08]``,
    ``gait.footsteps=[{side: left, position: [0.3, 0.1]}]``; the value is YAML, a text
    field takes it as written), and validated. ``s`` itself is changed. ConfigError
    naming the setting otherwise (unknown field, a section, a value of the wrong type
    or outside its bounds)."""
    for item in settings:
        path, sep, text = str(item).partition("=")
        path = path.strip()
        if not sep or not path:
            raise ConfigError(f"--set: expected PATH=VALUE, got {item!r}")
        *parents, leaf = path.split(".")
        obj = s
        for i, name in enumerate([*parents, leaf]):
            where = ".".join([*parents, leaf][:i + 1])
            if not dc.is_dataclass(obj):
                raise ConfigError(f"{where}: unknown field ({where.rpartition('.')[0]} is "
                                  f"not a section)")
            known = [f.name for f in dc.fields(obj)]
            if name not in known:
                raise ConfigError(f"{where}: unknown field (known: {', '.join(known)})")
            if i < len(parents):
                obj = getattr(obj, name)
        try:
            raw = yaml_load_data(f"v: {text}")["v"]
        except Exception:
            raise ConfigError(f"{path}: cannot read the value {text!r}") from None
        t = typing.get_type_hints(type(obj))[leaf]
        if dc.is_dataclass(t):
            raise ConfigError(f"{path}: a section; set its fields one by one "
                              f"({path}.{dc.fields(t)[0].name}=...)")
        if t is str and not isinstance(raw, str) and not isinstance(raw, (dict, list)):
            raw = text.strip()
        if path == "humanoid.robot":
            switch_robot(s, _check_value(t, raw, path))
            continue
        setattr(obj, leaf, _typed(t, _check_value(t, raw, path)))
    return validate(s)


def _leaves(layer: dict, prefix: str = ""):
    for k, v in layer.items():
        where = f"{prefix}.{k}" if prefix else k
        if isinstance(v, dict):
            yield from _leaves(v, where)
        else:
            yield where, v


def switch_robot(s: Scenario, ref: str) -> Scenario:
    """``s`` (changed) on the robot ``ref``: each field the old robot's description sets
    and ``s`` holds at that robot's value takes the new robot's value; a field set to
    something else keeps it."""
    old = dict(_leaves(scenario_layers(s.humanoid.robot)))
    new = dict(_leaves(scenario_layers(ref)))
    for where, value in new.items():
        *parents, leaf = where.split(".")
        obj = s
        for name in parents:
            obj = getattr(obj, name)
        if where == "humanoid.robot" or getattr(obj, leaf) == old.get(where):
            setattr(obj, leaf, copy.deepcopy(value))
    return s
