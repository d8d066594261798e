"""The typed configuration: every field declared and documented, every bound enforced and
named, ``--set`` settings, numbers in exponent notation, ``drake-dcm config``."""
import copy
import dataclasses as dc
import math
import typing

import pytest

from drake_dcm.apps.cli import main
from drake_dcm.config.fields import check_bounds, describe
from drake_dcm.config.load import load_scenario, validate, with_settings
from drake_dcm.config.scenario import Scenario
from drake_dcm.errors import ConfigError

BOUND_KEYS = ("gt", "ge", "lt", "le", "choices", "length", "max_length")


def _fields(obj, path=""):
    """(path, owner object, dataclass field, type) of every field of a configuration,
    depth first; the items of a list of sections too (``gait.footsteps[0].side``)."""
    hints = typing.get_type_hints(type(obj))
    for f in dc.fields(obj):
        where = f"{path}.{f.name}" if path else f.name
        yield where, obj, f, hints[f.name]
        v = getattr(obj, f.name)
        if dc.is_dataclass(v):
            yield from _fields(v, where)
        elif isinstance(v, list):
            for i, item in enumerate(v):
                if dc.is_dataclass(item):
                    yield from _fields(item, f"{where}[{i}]")


_BASE = load_scenario("paper_comparison")


def _full_scenario():
    """A scenario in which every list of sections has an item (footsteps, schedule)."""
    return copy.deepcopy(_BASE)


def test_every_field_is_declared_with_param_and_documented():
    seen = 0
    for where, _, f, t in _fields(_full_scenario()):
        seen += 1
        assert "doc" in f.metadata, f"{where}: not declared with param()"
        if not dc.is_dataclass(t):
            assert f.metadata["doc"].strip(), f"{where}: no description"
    assert seen > 150


def test_every_size_field_has_an_upper_bound():
    """Counts (int fields) and list sizes: a huge value must be refused, not allocated."""
    for where, _, f, t in _fields(_full_scenario()):
        m = f.metadata
        item = typing.get_args(t)[0] if typing.get_origin(t) is list else None
        if t is int or item is int:
            assert m.get("le") is not None or m.get("lt") is not None, f"{where}: no upper bound"
        if item is not None:
            assert m.get("length") is not None or m.get("max_length") is not None, \
                f"{where}: no bound on its length"


def _outside(f, t, current):
    """Values outside each bound the field declares, as (bound, value)."""
    m = f.metadata
    item = typing.get_args(t)[0] if typing.get_origin(t) is list else t
    integer = item is int
    out = []
    for key in ("gt", "ge", "lt", "le"):
        b = m.get(key)
        if b is None:
            continue
        step = 1 if integer else max(1e-3, 1e-3 * abs(b))
        bad = {"gt": b, "ge": b - step, "lt": b, "le": b + step}[key]
        if integer:
            bad = int(bad)
        if isinstance(current, list):
            n = m.get("length") or max(len(current), 1)
            out.append((key, [bad] * n))
        else:
            out.append((key, bad))
    if m.get("choices") is not None:
        out.append(("choices", "no-such-choice"))
    if m.get("length") is not None:
        out.append(("length", list(current) + list(current[:1] or [0.0])))
    if m.get("max_length") is not None:
        proto = current[0] if current else 0.1
        out.append(("max_length", [proto] * (m["max_length"] + 1)))
    return out


def test_check_bounds_refuses_every_bounded_field_by_name():
    checked = 0
    for where, _, f, t in _fields(_full_scenario()):
        if not any(f.metadata.get(k) is not None for k in BOUND_KEYS):
            continue
        for bound, bad in _outside(f, t, getattr(_owner(where), f.name)):
            s = _full_scenario()
            setattr(_owner(where, s), f.name, bad)
            with pytest.raises(ConfigError) as e:
                check_bounds(s)
            assert str(e.value).startswith(where + ":") or str(e.value).startswith(where + "["), \
                (where, bound, bad, str(e.value))
            checked += 1
    assert checked > 100


def _owner(where, s=None):
    """The object that holds the field ``where`` in ``s`` (default: a fresh scenario)."""
    obj = _full_scenario() if s is None else s
    for part in where.split(".")[:-1]:
        name, _, index = part.partition("[")
        obj = getattr(obj, name)
        if index:
            obj = obj[int(index[:-1])]
    return obj


def test_the_shipped_scenarios_and_the_defaults_are_valid():
    validate(Scenario())
    for name in ("paper_fig2", "paper_comparison"):
        check_bounds(load_scenario(name))


# ------------------------------------------------------------------ --set
def test_with_settings_sets_typed_values():
    s = with_settings(load_scenario("paper_comparison"),
                      ["mpc.weights.hdot=1e-4", "push.force=[1e3, 0]", "mpc.horizon_samples=60",
                       "gait.footsteps=[{side: left, position: [0.3, 0.1]}]",
                       "height.change_steps=[1, 1]", "mpc.mode=cop", "humanoid.wbc.w_hdot=3",
                       "name=2024"])
    assert s.mpc.weights.hdot == 1e-4 and s.push.force == [1000.0, 0.0]
    assert s.mpc.horizon_samples == 60 and isinstance(s.mpc.horizon_samples, int)
    assert s.gait.footsteps[0].side == "left" and s.gait.footsteps[0].position == [0.3, 0.1]
    assert len(s.gait.footsteps) == 1 and dc.is_dataclass(s.gait.footsteps[0])
    assert s.mpc.mode == "cop" and s.humanoid.wbc.w_hdot == 3.0 and s.name == "2024"


@pytest.mark.parametrize("setting,message", [
    ("mpc.weights.hdott=1", "mpc.weights.hdott: unknown field (known: cop_rate"),
    ("foo.bar=1", "foo: unknown field"),
    ("mpc.period.x=1", "mpc.period.x: unknown field"),
    ("mpc=1", "mpc: a section"),
    ("mpc.horizon_samples=abc", "mpc.horizon_samples: expected an integer"),
    ("mpc.horizon_samples=2.5", "mpc.horizon_samples: expected an integer"),
    ("robot.mass=[1, 2]", "robot.mass: expected a number"),
    ("mpc.terminal_cost=1", "mpc.terminal_cost: unknown field"),
    ("gait.left_foot=0.1", "gait.left_foot: expected a list"),
    ("sim.capture_speed=true", "sim.capture_speed: expected a number"),
    ("mpc.horizon_samples=100000", "mpc.horizon_samples: must be <= 1000, got 100000"),
    ("gait.ssp=1e9", "gait.ssp: must be <= 60"),
    ("push.force=[1, 2, 3]", "push.force: expected 2 values, got 3"),
    ("mpc.mode=hip", "mpc.mode: must be one of"),
    ("no-equals-sign", "--set: expected PATH=VALUE"),
])
def test_with_settings_names_the_bad_setting(setting, message):
    with pytest.raises(ConfigError) as e:
        with_settings(load_scenario("paper_comparison"), [setting])
    assert message in str(e.value), str(e.value)


# ------------------------------------------------------------------ YAML 1.1 numbers
def _yaml(tmp_path, old, new):
    from importlib import resources
    base = (resources.files("drake_dcm.config") / "scenarios" / "paper_comparison.yaml").read_text()
    assert old in base
    p = tmp_path / "s.yaml"
    p.write_text(base.replace(old, new, 1))
    return str(p)


def test_exponent_notation_without_a_point_is_a_number(tmp_path):
    s = load_scenario(_yaml(tmp_path, "  force: [220.0, 0.0]", "  force: [1e3, 0]"))
    assert s.push.force == [1000.0, 0.0] and all(isinstance(v, float) for v in s.push.force)
    s = load_scenario(_yaml(tmp_path, "  horizon_samples: 100", "  horizon_samples: 1e2"))
    assert s.mpc.horizon_samples == 100 and isinstance(s.mpc.horizon_samples, int)
    s = load_scenario(_yaml(tmp_path, "  ssp: 0.6", "  ssp: 6E-1"))
    assert s.gait.ssp == 0.6


def test_exponent_notation_out_of_bounds_names_the_field(tmp_path):
    with pytest.raises(ConfigError) as e:
        load_scenario(_yaml(tmp_path, "  ssp: 0.6", "  ssp: 1e9"))
    assert str(e.value) == "gait.ssp: must be <= 60, got 1e+09"


# ------------------------------------------------------------------ drake-dcm config
def test_describe_lists_every_leaf_field_with_the_scenarios_values():
    s = load_scenario("paper_fig2")
    rows = {r[0]: r for r in describe(s)}
    leaves = [w for w, _, f, t in _fields(s) if not dc.is_dataclass(t) and "[" not in w]
    assert sorted(rows) == sorted(leaves)
    assert rows["mpc.mode"][1] == "cop+cmp" and rows["gait.ssp"][1:3] == ("0.84", "s")
    assert rows["gait.ssp"][3] == "single support of each step"
    # the defaults of a class are those of a default instance (humanoid.wbc's factory)
    assert {r[0]: r for r in describe(Scenario)}["humanoid.wbc.kp_swing"][1] == "1600.0"


def test_describe_writes_values_that_read_back():
    s = load_scenario("paper_fig2")
    settings = [f"{path}={value}" for path, value, _, _ in describe(s)]
    back = with_settings(Scenario(), settings)
    assert back == s


def test_config_command(capsys):
    assert main(["config", "paper_fig2", "--set", "mpc.period=0.02"]) == 0
    out = capsys.readouterr().out.splitlines()
    row = next(line for line in out if line.startswith("mpc.period "))
    assert row.split()[1:3] == ["0.02", "s"] and "re-solve period" in row
    assert any(line.startswith("humanoid.wbc.kp_swing ") for line in out)
    assert main(["config"]) == 0
    out = capsys.readouterr().out
    assert "defaults" in out.splitlines()[0] and "mpc.horizon_samples" in out


def test_config_command_bad_setting(capsys):
    assert main(["config", "--set", "mpc.horizon_samples=0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "mpc.horizon_samples: must be >= 2" in err[0]


def test_bounds_are_finite_numbers():
    for where, _, f, _ in _fields(_full_scenario()):
        for key in ("gt", "ge", "lt", "le"):
            b = f.metadata.get(key)
            assert b is None or math.isfinite(b), where
