"""Machine tables, strictly: the schema's dataclasses built from a parsed TOML table (unknown and
missing keys fail, every value converted to its annotated type and checked against its range), and
a validated machine back to plain nested tables.

Every error is a :class:`~.schema.MachineConfigError` naming the file, the dotted key, the value
and what was expected. The schema of a dataclass (its resolved annotations) and the plan of an
annotated type are looked up once per process: resolving them is most of the cost of building a
machine.
"""
from __future__ import annotations

import collections.abc
import copy
import dataclasses
import functools
import math
import re
import types
import typing
from types import MappingProxyType
from typing import Any, Mapping

from .schema import MachineConfigError

__all__ = ["build_table", "to_plain", "plain_copy", "fail", "REMOVED_KEYS"]


def _mapping_value(tp):
    """The value type of ``dict[str, X]`` / ``Mapping[str, X]``, else None."""
    if typing.get_origin(tp) in (dict, collections.abc.Mapping):
        return typing.get_args(tp)[1]
    return None


def fail(src: str, key: str, msg: str) -> typing.NoReturn:
    """Raise the :class:`~.schema.MachineConfigError` of file ``src``, dotted ``key``: ``msg``."""
    raise MachineConfigError(src, key, msg)


@functools.lru_cache(maxsize=None)
def _type_plan(tp) -> tuple[str, Any]:
    """``(kind, type)`` of an annotated schema type (once per type): ``("table", cls)`` for a
    dataclass, ``("mapping", value type)``, ``("array", element type)``, else ``("leaf", tp)``;
    an optional type is its non-None member."""
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        (tp,) = [a for a in typing.get_args(tp) if a is not type(None)]
    if dataclasses.is_dataclass(tp):
        return "table", tp
    inner = _mapping_value(tp)
    if inner is not None:
        return "mapping", inner
    if typing.get_origin(tp) is tuple:
        (elem, _ellipsis) = typing.get_args(tp)
        return "array", elem
    return "leaf", tp


def _convert(value, tp, src: str, key: str, meta: Mapping[str, Any]):
    """Convert a TOML value to the annotated type ``tp``, validating it."""
    kind, tp = _type_plan(tp)
    if kind == "table":
        return build_table(tp, value, src, key)
    if kind == "mapping":
        inner = tp
        if not isinstance(value, dict):
            fail(src, key, f"expected a table of {inner.__name__} entries, got {type(value).__name__}")
        return MappingProxyType({str(k): _convert(v, inner, src, f"{key}.{k}", {}) for k, v in value.items()})
    if kind == "array":
        elem = tp
        if isinstance(value, (str, dict)) or not isinstance(value, (list, tuple)):
            fail(src, key, f"expected an array, got {type(value).__name__} {value!r}")
        return tuple(_convert(v, elem, src, f"{key}[{i}]", {}) for i, v in enumerate(value))
    if tp is str:
        if not isinstance(value, str):
            fail(src, key, f"expected a string, got {type(value).__name__} {value!r}")
        choices = meta.get("choices")
        if choices and value not in choices:
            fail(src, key, f"expected one of {', '.join(map(repr, choices))}, got {value!r}")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            fail(src, key, f"expected true or false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            fail(src, key, f"expected a whole number, got {type(value).__name__} {value!r}")
        _check_range(value, meta.get("check", "nonnegative"), src, key)
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            fail(src, key, f"expected a number, got {type(value).__name__} {value!r}")
        value = float(value)
        if not math.isfinite(value):
            fail(src, key, f"expected a finite number, got {value!r}")
        _check_range(value, meta.get("check", "any"), src, key)
        return value
    raise TypeError(f"unsupported schema type {tp!r} at {key}")  # a bug in the schema, not the file


def _check_range(value, check: str, src: str, key: str) -> None:
    ok = {"positive": value > 0, "nonnegative": value >= 0, "unit": 0 <= value <= 1, "any": True}[check]
    if not ok:
        what = {"positive": "a positive", "nonnegative": "a non-negative", "unit": "a"}[check]
        rng = " in [0, 1]" if check == "unit" else ""
        fail(src, key, f"expected {what} finite number{rng}, got {value!r}")


#: keys of earlier versions of the file format and what replaced them
REMOVED_KEYS = {
    "y_axis.coulomb_velocity": "the Coulomb friction has no regularisation velocity; its pre-sliding is "
                               "y_axis.presliding_range (m) and y_axis.presliding_damping (N s/m)",
    "a_axis.coulomb_velocity": "the Coulomb friction has no regularisation velocity; its pre-sliding is "
                               "a_axis.presliding_range (rad) and a_axis.presliding_damping (N m s/rad)",
    "lumped.v_c": "the Coulomb friction has no regularisation velocity; its pre-sliding is lumped.z_F (m) and "
                  "lumped.d_F (N s/m)",
    "lumped.w_c": "the Coulomb friction has no regularisation velocity; its pre-sliding is lumped.z_T (rad) and "
                  "lumped.d_T (N m s/rad)",
}


@functools.lru_cache(maxsize=None)
def _schema_of(cls) -> tuple[dict, dict]:
    """The resolved annotations of dataclass ``cls`` and its init fields but ``source`` (once per
    class: resolving the annotations is most of the cost of building a machine)."""
    return typing.get_type_hints(cls), {f.name: f for f in dataclasses.fields(cls) if f.init and f.name != "source"}


def build_table(cls, data, src: str, key: str):
    """Build dataclass ``cls`` from the TOML table ``data`` (strict: unknown/missing keys fail)."""
    where = key or "top level"
    if not isinstance(data, dict):
        fail(src, key, f"expected a table, got {type(data).__name__} {data!r}")
    hints, fields = _schema_of(cls)
    unknown = sorted(set(data) - set(fields))
    for name in unknown:
        sub = f"{key}.{name}" if key else name
        if sub in REMOVED_KEYS:
            fail(src, sub, f"no longer a key: {REMOVED_KEYS[sub]}")
    if unknown:
        fail(src, f"{key}.{unknown[0]}" if key else unknown[0],
              f"unknown key in {where}; expected one of: {', '.join(fields)}")
    kwargs = {}
    for name, f in fields.items():
        sub = f"{key}.{name}" if key else name
        if name not in data:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                fail(src, sub, "missing key")
            continue
        kwargs[name] = _convert(data[name], hints[name], src, sub, f.metadata)
    try:
        return cls(**kwargs)
    except ValueError as exc:  # __post_init__ checks of subsystem dataclasses: "Class.field: problem"
        m = re.match(r"^\w+\.(\w+): (.*)$", str(exc), re.S)
        if m and m.group(1) in fields:
            fail(src, f"{key}.{m.group(1)}" if key else m.group(1), m.group(2))
        fail(src, key, str(exc))
    except TypeError as exc:
        fail(src, key, f"missing or invalid entries: {exc}")


def to_plain(obj):
    """``obj`` (a schema dataclass, a mapping, a tuple) as plain dicts and lists; an absent optional
    table (None) is left out."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)
                if getattr(obj, f.name) is not None}
    if isinstance(obj, Mapping):
        return {k: to_plain(v) for k, v in obj.items()}
    if isinstance(obj, tuple):
        return [to_plain(v) for v in obj]
    return obj


#: leaves a copy of a nested dict can share with the original
_IMMUTABLE_LEAVES = (str, int, float, bool, type(None))


def plain_copy(data):
    """A copy of a nested dict of tables and arrays: new dicts, lists and tuples, the immutable
    leaves (str, int, float, bool, None) shared, any other leaf deep-copied. The leaves are tested
    in the containers' loops, not by a call per leaf (a machine has a few hundred of them)."""
    if isinstance(data, dict):
        return {k: v if v.__class__ in _IMMUTABLE_LEAVES else plain_copy(v) for k, v in data.items()}
    if isinstance(data, list):
        return [v if v.__class__ in _IMMUTABLE_LEAVES else plain_copy(v) for v in data]
    if isinstance(data, tuple):
        return tuple(v if v.__class__ in _IMMUTABLE_LEAVES else plain_copy(v) for v in data)
    if data.__class__ in _IMMUTABLE_LEAVES:
        return data
    return copy.deepcopy(data)
