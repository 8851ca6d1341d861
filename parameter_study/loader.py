"""Study files: a parameter study declared in TOML, read into a :class:`~.study.ParameterStudy`.

The format (``feeddrive study FILE``)::

    study = "lumped_modes"         # a registered name or an import path "package.module:function"
    machine = "reference"          # a shipped machine ("reference", the default, or "single_drive")
                                   # or a machine file, relative to this file
    name = "screw stiffness"       # optional: title of the report (default: the file name)
    timeout_s = 600                # optional: a case running longer fails ("timeout after 600 s")

    [settings]                     # passed to the study function as a dict
    phi_L = 0.0

    [parameters]                   # zipped: equal-length lists, varied together
    "drives.Y1.motor.inertia" = [0.010, 0.012, 0.014]
    "drives.Y2.motor.inertia" = [0.010, 0.012, 0.014]

    [grid]                         # cartesian product, crossed with [parameters]
    "y_axis.screw_stiffness" = [3e8, 4e8]
    "settings.phi_L" = [0.0, 0.5]

    [random]                       # crossed with the above; the same draws for every grid point
    samples = 8                    # number of draws
    seed = 1                       # default 0
    "bridge.inertia" = { low = 200.0, high = 300.0 }                                # uniform
    "a_axis.gear_stiffness" = { low = 1e7, high = 1e8, distribution = "loguniform" }

Quote dotted keys; unquoted dotted keys (TOML nested tables) are read as the same dotted keys.
Random draws use ``numpy.random.default_rng(seed)`` with one column per key in sorted key order,
so the sample does not depend on the order of the lines in the file.
"""
from __future__ import annotations

import math
import os
import tomllib
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from .._util.atomicio import read_small_text
from ..config.reader import shipped_machines
from .space import _DISTRIBUTIONS, RandomSample, StudyConfigError

__all__ = ["read_study_file", "MAX_STUDY_FILE_BYTES"]


#: A study file larger than this (1 MiB) is refused before it is read.
MAX_STUDY_FILE_BYTES = 1 << 20


_TOP_KEYS = ("study", "machine", "name", "description", "timeout_s", "settings", "parameters", "grid", "random")


def _spelling(parts: Sequence[str]) -> str:
    """A TOML key as written: its parts joined by dots, a part holding a dot quoted."""
    return ".".join(f'"{p}"' if "." in p or not p else p for p in parts)


def _flatten(block: Mapping[str, Any], leaf: Callable[[Any], bool], src: str = "", table: str = "",
             parts: tuple[str, ...] = (), spelled: dict[str, str] | None = None) -> dict[str, Any]:
    """The dotted keys of the nested ``block``; a key that two spellings give (``bridge.inertia``
    as a dotted key and as one quoted key ``"bridge.inertia"``) is an error naming both."""
    out: dict[str, Any] = {}
    spelled = {} if spelled is None else spelled
    for k, v in block.items():
        here = (*parts, k)
        if isinstance(v, dict) and not leaf(v):
            out.update(_flatten(v, leaf, src, table, here, spelled))
            continue
        key = ".".join(here)
        if key in spelled:
            raise StudyConfigError(src, f"{table}.{key}" if table else key,
                                   f"given twice, as {spelled[key]} and as {_spelling(here)} (TOML reads a quoted "
                                   f"key with dots as one key, an unquoted one as nested tables): give it once")
        spelled[key] = _spelling(here)
        out[key] = v
    return out


def read_study_file(path: str | os.PathLike, *, machine=None) -> dict[str, Any]:
    """Read a study TOML file (format: module docstring) into the keywords of
    :class:`~.study.ParameterStudy` (``study``, ``machine``, ``settings``, ``parameters``, ``grid``,
    ``random``, ``name``, ``source``, ``timeout``).

    Parameters
    ----------
    path : path
    machine : Machine or path, optional
        Overrides the file's ``machine``.

    Raises
    ------
    StudyConfigError
        (a ``ValueError``) naming the file and the key.
    MachineConfigError
        The machine file is bad.
    FileNotFoundError
        The study file does not exist.
    """
    path = Path(path)
    src = str(path)
    if not path.exists():
        raise FileNotFoundError(f"study file not found: {path}")
    try:
        text = read_small_text(path, MAX_STUDY_FILE_BYTES, "study file")
    except ValueError as exc:
        raise StudyConfigError(src, "", str(exc)) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise StudyConfigError(src, "", f"invalid TOML: {exc}") from None
    except RecursionError:
        raise StudyConfigError(src, "", "invalid TOML: arrays or tables nested too deeply") from None
    unknown = [k for k in data if k not in _TOP_KEYS]
    if unknown:
        raise StudyConfigError(src, unknown[0], f"unknown key; expected one of: {', '.join(_TOP_KEYS)}")
    study = data.get("study")
    if not isinstance(study, str) or not study:
        raise StudyConfigError(src, "study", f"expected a study name or 'package.module:function', got {study!r}")
    for key in ("name", "description"):
        if key in data and not isinstance(data[key], str):
            raise StudyConfigError(src, key, f"expected a string, got {data[key]!r}")
    timeout = data.get("timeout_s")
    if timeout is not None and (isinstance(timeout, bool) or not isinstance(timeout, (int, float))
                                or not math.isfinite(timeout) or timeout <= 0):
        raise StudyConfigError(src, "timeout_s", f"expected a number of seconds > 0, got {timeout!r}")
    if machine is None:
        m = data.get("machine", "reference")
        if not isinstance(m, str) or not m:
            raise StudyConfigError(src, "machine", f"expected a shipped machine ({', '.join(shipped_machines())}) "
                                                   f"or a machine file path, got {m!r}")
        shipped = m in shipped_machines() and not (path.parent / m).is_file()
        machine = m if shipped else (path.parent / m)
        if not shipped and not os.path.lexists(machine):   # a FIFO or a device: load_machine says what it is
            raise StudyConfigError(src, "machine", f"machine file not found: {machine} (shipped machines: "
                                                   f"{', '.join(shipped_machines())})")
    tables = {}
    for key in ("settings", "parameters", "grid", "random"):
        block = data.get(key, {})
        if not isinstance(block, dict):
            raise StudyConfigError(src, key, f"expected a table [{key}], got {block!r}")
        tables[key] = block
    parameters = _flatten(tables["parameters"], lambda v: False, src, "parameters")
    grid = _flatten(tables["grid"], lambda v: False, src, "grid")
    random = None
    if tables["random"]:
        rnd = dict(tables["random"])
        samples = rnd.pop("samples", None)
        seed = rnd.pop("seed", 0)
        if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
            raise StudyConfigError(src, "random.samples", f"expected a whole number >= 1, got {samples!r}")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise StudyConfigError(src, "random.seed", f"expected a whole number >= 0, got {seed!r}")
        ranges = {}
        for key, spec in _flatten(rnd, lambda v: "low" in v or "high" in v, src, "random").items():
            where = f"random.{key}" if "." not in key else f"random.\"{key}\""
            if not isinstance(spec, dict):
                raise StudyConfigError(src, where, f"expected {{ low = ..., high = ... }}, got {spec!r}")
            extra = sorted(set(spec) - {"low", "high", "distribution"})
            if extra:
                raise StudyConfigError(src, f"{where}.{extra[0]}", "unknown key; expected low, high, distribution")
            dist = spec.get("distribution", "uniform")
            if dist not in _DISTRIBUTIONS:
                raise StudyConfigError(src, f"{where}.distribution",
                                       f"expected one of {', '.join(map(repr, _DISTRIBUTIONS))}, got {dist!r}")
            try:
                ranges[key] = _DISTRIBUTIONS[dist](spec.get("low"), spec.get("high"))
            except ValueError as exc:
                raise StudyConfigError(src, where, str(exc)) from None
        if not ranges:
            raise StudyConfigError(src, "random", "expected at least one key with { low = ..., high = ... }")
        random = RandomSample(samples, seed, ranges)
    return dict(study=study, machine=machine, settings=tables["settings"], parameters=parameters, grid=grid,
                random=random, name=data.get("name") or path.stem, source=src,
                timeout=float(timeout) if timeout is not None else None)
