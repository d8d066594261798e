"""Documented, bounded configuration fields, and the checks that name a bad one.

Every tunable is a dataclass field declared with :func:`param`: its default, a one-line
description, its unit and its bounds live in one place. :func:`check_bounds` walks a
loaded configuration and raises :class:`~drake_dcm.errors.ConfigError` naming the first
field outside its bounds (``mpc.horizon_samples: must be <= 1000, got 100000``);
:func:`describe` lists the fields with their values (``drake-dcm config``).
:func:`check_fields` checks raw YAML against a dataclass schema, naming the first field
that does not fit (unknown, or of the wrong type).
"""
from __future__ import annotations

import dataclasses as dc
import json
import math
import typing

from drake_dcm.errors import ConfigError


def param(default=dc.MISSING, doc: str = "", *, unit: str = "", gt=None, ge=None, lt=None,
          le=None, choices=None, length=None, max_length=None, factory=None):
    """A dataclass field with its description and bounds (see the module docstring).

    ``gt``/``ge``/``lt``/``le`` bound a number (or every number of a list), ``choices``
    a text, ``length`` a list's size, ``max_length`` its largest size. ``factory``
    makes a mutable default."""
    meta = dict(doc=doc, unit=unit, gt=gt, ge=ge, lt=lt, le=le, choices=choices, length=length,
                max_length=max_length)
    if factory is not None:
        return dc.field(default_factory=factory, metadata=meta)
    if isinstance(default, (list, dict)) or dc.is_dataclass(default):
        raise TypeError("mutable default: use factory=")
    return dc.field(default=default, metadata=meta)


def _fmt(v) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def _check_number(where, v, m):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return
    if not math.isfinite(v):
        raise ConfigError(f"{where}: must be finite, got {v}")
    for key, ok, word in (("gt", lambda b: v > b, ">"), ("ge", lambda b: v >= b, ">="),
                          ("lt", lambda b: v < b, "<"), ("le", lambda b: v <= b, "<=")):
        b = m.get(key)
        if b is not None and not ok(b):
            raise ConfigError(f"{where}: must be {word} {_fmt(b)}, got {_fmt(v)}")


def check_bounds(obj, path: str = "") -> None:
    """Raise ConfigError naming the first field of ``obj`` (a dataclass tree) that is
    outside the bounds its :func:`param` declares."""
    for f in dc.fields(obj):
        v = getattr(obj, f.name)
        where = f"{path}.{f.name}" if path else f.name
        m = f.metadata
        if dc.is_dataclass(v):
            check_bounds(v, where)
            continue
        if isinstance(v, list):
            n = m.get("length")
            if n is not None and len(v) != n:
                raise ConfigError(f"{where}: expected {n} values, got {len(v)}")
            n = m.get("max_length")
            if n is not None and len(v) > n:
                raise ConfigError(f"{where}: at most {n} values, got {len(v)}")
            for i, item in enumerate(v):
                if dc.is_dataclass(item):
                    check_bounds(item, f"{where}[{i}]")
                else:
                    _check_number(f"{where}[{i}]", item, m)
            continue
        if m.get("choices") is not None and v not in m["choices"]:
            raise ConfigError(f"{where}: must be one of {', '.join(map(str, m['choices']))}, "
                              f"got {v!r}")
        _check_number(where, v, m)


def _text(v) -> str:
    """A field's value as it is written in a scenario file (YAML flow style)."""
    if dc.is_dataclass(v):
        return "{" + ", ".join(f"{f.name}: {_text(getattr(v, f.name))}" for f in dc.fields(v)) + "}"
    if isinstance(v, list):
        return "[" + ", ".join(_text(x) for x in v) + "]"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):      # quoted (JSON is YAML) unless it reads back as itself
        from pydrake.common.yaml import yaml_load_data
        try:
            plain = yaml_load_data(f"v: {v}")["v"] == v and "\n" not in v
        except Exception:   # (the YAML parser's own error types)
            plain = False
        return v if plain else json.dumps(v)
    return repr(v)          # (floats: the shortest text that reads back the same number)


def describe(obj, path: str = "") -> list[tuple[str, str, str, str]]:
    """(field path, value, unit, description) of every field of ``obj``, depth first:
    a configuration, or a class for its defaults (those of ``obj()``: a section's
    default can differ from its class's, e.g. ``humanoid.wbc``). Values are written as
    in a scenario file."""
    if isinstance(obj, type):
        obj = obj()
    out = []
    for f in dc.fields(obj):
        where = f"{path}.{f.name}" if path else f.name
        v = getattr(obj, f.name)
        if dc.is_dataclass(v):
            out += describe(v, where)
            continue
        out.append((where, _text(v), f.metadata.get("unit", ""), f.metadata.get("doc", "")))
    return out


def _number(where, value, integer: bool):
    """``value`` as a number of the field ``where``: an int or float, or a text that reads
    as one (YAML 1.1 reads ``1e9`` as text)."""
    if isinstance(value, str):
        try:
            value = float(value.strip())
        except ValueError:
            kind = "an integer" if integer else "a number"
            raise ConfigError(f"{where}: expected {kind}, got {value!r}") from None
        if integer and value.is_integer() and abs(value) < 2 ** 53:
            value = int(value)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where}: expected {'an integer' if integer else 'a number'}, "
                          f"got {value!r}")
    if integer and not isinstance(value, int):
        raise ConfigError(f"{where}: expected an integer, got {value!r}")
    return value


def check_fields(schema, data, path: str = ""):
    """``data`` (raw YAML) checked against ``schema``; numbers given as text converted.
    Raises ConfigError naming the first field that does not fit."""
    hints = typing.get_type_hints(schema)
    if not isinstance(data, dict):
        raise ConfigError(f"{path or 'scenario'}: expected a mapping, got {data!r}")
    out = {}
    for key, value in data.items():
        where = f"{path}.{key}" if path else str(key)
        if key not in hints:
            raise ConfigError(f"{where}: unknown field (known: {', '.join(hints)})")
        out[key] = _check_value(hints[key], value, where)
    return out


def _check_value(t, value, where):
    origin = typing.get_origin(t)
    if dc.is_dataclass(t):
        return check_fields(t, value, where)
    if origin is list:
        (item,) = typing.get_args(t)
        if not isinstance(value, list):
            raise ConfigError(f"{where}: expected a list, got {value!r}")
        return [_check_value(item, v, f"{where}[{i}]") for i, v in enumerate(value)]
    if t is float:
        return float(_number(where, value, integer=False))
    if t is int:
        return _number(where, value, integer=True)
    if t is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {value!r}")
        return value
    if t is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected text, got {value!r}")
    return value
