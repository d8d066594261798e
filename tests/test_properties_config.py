"""Property: any mutation of a valid scenario file (a field dropped, a value of another type,
a number written as text, a value out of its bounds, an unknown field) either loads or is
refused with one line naming the field (ConfigError); never another exception. The same
for ``--set PATH=VALUE``."""
import copy
import dataclasses as dc
import json
import re
import tempfile
import typing
from pathlib import Path

from hypothesis import given
from hypothesis import strategies as st
from pydrake.common.yaml import yaml_load_data

from drake_dcm.config.fields import describe
from drake_dcm.config.load import load_scenario, scenario_path, shipped_scenarios, with_settings
from drake_dcm.config.scenario import Scenario
from drake_dcm.errors import ConfigError

import properties

properties.load_profile()

BASES = {name: yaml_load_data(scenario_path(name).read_text()) for name in shipped_scenarios()}
LEAVES = [path for path, *_ in describe(Scenario)]
WORK = Path(tempfile.mkdtemp(prefix="drake_dcm_properties_"))


def _field_type(path: str):
    """The type of the field ``path`` (indices allowed: ``gait.footsteps[2].side``), or
    None when ``path`` names no field."""
    t = Scenario
    for part in re.sub(r"\[\d+\]", ".[]", path).split("."):
        if part == "[]":
            if typing.get_origin(t) is not list:
                return None
            (t,) = typing.get_args(t)
            continue
        if not dc.is_dataclass(t):
            return None
        hints = typing.get_type_hints(t)
        if part not in hints:
            return None
        t = hints[part]
    return t


def _check_refusal(msg: str, what: str):
    assert "\n" not in msg, f"{what}: a message of several lines: {msg!r}"
    head = msg.split(":", 1)[0]
    if head.startswith("scenario"):
        return
    if "unknown field" in msg:
        parent = head.rpartition(".")[0]
        assert parent == "" or _field_type(parent) is not None, f"{what}: {msg!r}"
        return
    assert _field_type(head) is not None, f"{what}: the message names no field: {msg!r}"


def _paths(tree, prefix=()):
    """Every (path, value) of a raw YAML tree (dict keys and list indices)."""
    out = [(prefix, tree)] if prefix else []
    if isinstance(tree, dict):
        for k, v in tree.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            out += _paths(v, prefix + (i,))
    return out


def _set(tree, path, value):
    node = tree
    for p in path[:-1]:
        node = node[p]
    if value is _DROP:
        del node[path[-1]]
    else:
        node[path[-1]] = value


_DROP = object()
values = st.one_of(
    st.just(_DROP), st.none(), st.booleans(), st.integers(-10**12, 10**12),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
    st.lists(st.floats(-1e3, 1e3), max_size=4), st.dictionaries(st.text(max_size=5), st.integers(),
                                                                max_size=2),
    st.sampled_from(["1e9", "1e400", "-0", "0x10", ".nan", "abc", "[1, 2", "{", "yes", "~"]))


def _load_text(text: str, what: str):
    p = WORK / "case.yaml"
    p.write_text(text)
    try:
        load_scenario(str(p))
    except ConfigError as e:
        _check_refusal(str(e), what)


@given(st.sampled_from(sorted(BASES)), st.data())
def test_mutated_scenario_file_loads_or_names_the_field(name, data):
    raw = copy.deepcopy(BASES[name])
    paths = _paths(raw)
    for _ in range(data.draw(st.integers(1, 3))):
        path, old = data.draw(st.sampled_from(paths))
        if isinstance(path[-1], int) and data.draw(st.booleans()):
            value = data.draw(values.filter(lambda v: v is not _DROP))
        elif isinstance(old, (int, float)) and not isinstance(old, bool) and data.draw(st.booleans()):
            # a number as text, or scaled far out of its bounds
            value = data.draw(st.sampled_from([str(old), f"'{old}'", old * 1e6, -abs(old) - 1.0,
                                               0, -1e-300]))
        else:
            value = data.draw(values)
        try:
            _set(raw, path, value)
        except (KeyError, IndexError, TypeError):
            continue                       # the path went with an earlier mutation
        paths = _paths(raw)
    _load_text(json.dumps(raw, default=str), f"{name} mutated")


@given(st.sampled_from(LEAVES), values.filter(lambda v: v is not _DROP))
def test_any_field_of_the_schema_set_to_any_value(path, value):
    """Fields the shipped files leave out too: a file setting one field to any value."""
    tree = {}
    node = tree
    *parents, leaf = path.split(".")
    for p in parents:
        node = node.setdefault(p, {})
    node[leaf] = value
    _load_text(json.dumps(tree, default=str), f"{path} = {value!r}")


@given(st.sampled_from(LEAVES + ["mpc", "mpc.nope", "nope", "gait.footsteps.side", ""]),
       st.one_of(st.text(max_size=20), st.sampled_from(
           ["1e9", "[0.1, 0.2]", "{side: left}", "-1", "true", "[{side: up, position: [1]}]"])))
def test_set_any_path_to_any_text(path, text):
    s = load_scenario("paper_comparison")
    try:
        with_settings(s, [f"{path}={text}"])
    except ConfigError as e:
        msg = str(e)
        if msg.startswith("--set"):
            return
        _check_refusal(msg, f"--set {path}={text}")
