"""Machine description: the validated :class:`Machine` and its views, built from a nested dict
(as read from TOML) by :func:`machine_from_dict`.

A machine file describes one machine: sampling, the Y and A axis mechanics, the slide and the
bridge, every drive (motor data and cascade-controller settings) and the couplings (gantry groups,
main-sub pairs); its tables are the dataclasses of :mod:`.schema`. The lumped design model of paper
Fig. 4 (docs/lumped_model.md) follows from these data (:mod:`feeddrive.config.design_model`); an
optional ``[lumped]`` table overrides its keys one by one. Files are read by :mod:`.reader` and
written by :mod:`.writer`.

>>> from feeddrive import load_machine, reference_machine_path
>>> m = load_machine(reference_machine_path())
>>> m.drives["Y1"].motor.peak_torque
70.0

Every problem with a description raises :class:`~.schema.MachineConfigError` (a ``ValueError``)
whose message names the file and the dotted key, e.g. ``reference.toml: drives.Y1.motor.inertia:
expected a positive finite number, got -1.0``.
"""
from __future__ import annotations

import dataclasses
import math
import re
import typing
from dataclasses import dataclass, field
from typing import Any, Mapping

from .._util.cache import stable_hash
from ..physics.friction import CoulombFriction
from .bounds import check_values, cross_checks
from .strict_tables import _mapping_value, build_table, fail, plain_copy, to_plain
from .schema import (AAxisCfg, AxisLimits, BridgeCfg, DriveCfg, EnvironmentCfg, GantryCfg, LumpedCfg, MachineConfigError,
                     MachineInfo, MainSubCfg, SamplingCfg, SlideCfg, StructureCfg, YAxisCfg)

__all__ = ["Machine", "machine_from_dict", "expand_axis_keys"]


# --------------------------------------------------------------------------- field specs ---


# ------------------------------------------------------------------------------ machine ---
@dataclass(frozen=True)
class Machine:
    """A validated machine description. Build it with :func:`load_machine`."""
    machine: MachineInfo
    sampling: SamplingCfg
    y_axis: YAxisCfg
    a_axis: AAxisCfg
    slide: SlideCfg
    bridge: BridgeCfg
    drives: Mapping[str, DriveCfg]
    gantry: Mapping[str, GantryCfg]
    main_sub: Mapping[str, MainSubCfg]
    environment: EnvironmentCfg = EnvironmentCfg()
    structure: StructureCfg = StructureCfg()
    lumped_overrides: LumpedCfg = LumpedCfg()
    source: str = field(default="<dict>", compare=False)

    # -- views -----------------------------------------------------------------------------
    @property
    def name(self) -> str:
        return self.machine.name

    def axis_drives(self, axis: str) -> tuple[str, ...]:
        """Names of the drives of ``axis`` ("Y" or "A") in file order."""
        return tuple(n for n, d in self.drives.items() if d.axis == axis)

    def lumped(self, y_pos: float | None = None) -> dict[str, float]:
        """Keywords for :class:`feeddrive.flatness.YAModel`: the lumped design model, derived from
        the detailed data with the ``[lumped]`` overrides applied, ``c_N`` at the slide position
        ``y_pos`` (m; default: the design position), gravity ``g``
        (:func:`feeddrive.config.design_model.design_lumped`)."""
        from .design_model import design_lumped

        return design_lumped(self, y_pos)

    def derived_lumped(self, y_pos: float | None = None) -> dict[str, float]:
        """The lumped model as it follows from the detailed data alone (no overrides), ``c_N`` at
        the slide position ``y_pos`` (m; default: the design position)
        (:func:`feeddrive.config.design_model.derived_lumped`)."""
        from .design_model import derived_lumped

        return derived_lumped(self, y_pos)

    @property
    def lumped_model(self) -> LumpedCfg:
        """The design model at the design position as a complete :class:`LumpedCfg` (derived
        values, overrides applied; :meth:`lumped`)."""
        from .design_model import design_position

        values = {k: v for k, v in self.lumped().items() if k != "g"}
        return LumpedCfg(**values, c_N_y=design_position(self))

    def friction(self, axis: str) -> CoulombFriction:
        """The Coulomb friction of ``axis`` as one friction element (:mod:`feeddrive.physics.friction`):
        ``"Y"`` the guides of the whole slide (``y_axis.guide_coulomb``, N, against the slide's
        velocity), ``"A"`` both bearings (``a_axis.bearing_coulomb``, N m, against the bridge's
        rate), each with its ``presliding_range`` and ``presliding_damping``."""
        if axis == "Y":
            ya = self.y_axis
            return CoulombFriction(ya.guide_coulomb, ya.presliding_range, ya.presliding_damping)
        if axis == "A":
            aa = self.a_axis
            return CoulombFriction(aa.bearing_coulomb, aa.presliding_range, aa.presliding_damping)
        raise ValueError(f"Machine.friction: unknown axis {axis!r}; expected 'Y' or 'A'")

    def axis_limits(self, axis: str) -> AxisLimits:
        """Path-planning limits of ``axis`` (see :class:`AxisLimits`)."""
        names = self.axis_drives(axis)
        if not names:
            raise ValueError(f"machine {self.name!r} has no drives on axis {axis!r}")
        cfg = self.y_axis if axis == "Y" else self.a_axis
        return AxisLimits(
            torque=sum(self.drives[n].motor.peak_torque for n in names),
            speed=min(self.drives[n].motor.max_speed for n in names),
            velocity=cfg.max_velocity, acceleration=cfg.max_acceleration, jerk=cfg.max_jerk)

    def motor_per_load(self, axis: str) -> float:
        """Motor angle per load unit: 2 pi / pitch (rad/m) for Y, gear ratio for A."""
        return 2.0 * math.pi / self.y_axis.pitch if axis == "Y" else self.a_axis.gear_ratio

    # -- conversion ------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict with the file's keys (the inverse of :func:`machine_from_dict`); a
        new dict at every call (formed once per object: a machine does not change)."""
        plain = self.__dict__.get("_plain")
        if plain is None:
            plain = to_plain(self)
            plain.pop("source", None)
            plain["lumped"] = plain.pop("lumped_overrides")
            for k in _SLIDE_OWNED:
                plain["structure"]["slide"].pop(k)
            object.__setattr__(self, "_plain", plain)
        return plain_copy(plain)

    def digest(self) -> str:
        """Stable hash of the description (not of the file's formatting); computed once per
        object (a machine does not change)."""
        d = self.__dict__.get("_digest")
        if d is None:
            d = stable_hash(self.to_dict())
            object.__setattr__(self, "_digest", d)
        return d

    def check_position(self, axis: str, value: float, what: str = "position") -> None:
        """Raise ValueError if ``value`` (Y in m, A in deg) lies outside ``y_axis.travel`` /
        ``a_axis.range`` (an empty limit is unlimited); the message names the key and the file."""
        key, lim, unit = (("y_axis.travel", self.y_axis.travel, "m") if axis == "Y"
                          else ("a_axis.range", self.a_axis.range, "deg"))
        if lim and not (lim[0] - 1e-12 <= value <= lim[1] + 1e-12):
            raise ValueError(f"{what} {axis} = {value:g} {unit} is outside {key} = [{lim[0]:g}, {lim[1]:g}] {unit} "
                             f"of {self.source}")

    def check_pose(self, pose, what: str = "pose") -> None:
        """:meth:`check_position` for both axes of a :class:`feeddrive.Pose`."""
        self.check_position("Y", pose.y, what)
        self.check_position("A", pose.a_deg, what)

    def with_values(self, values: Mapping[str, Any]) -> "Machine":
        """A copy with dotted keys replaced, e.g. ``{"drives.Y1.control.K_v": 30.0}``; validated.

        An axis-level key ``axes.<axis>.<table>.<key>`` (e.g. ``axes.A.control.K_pn``) sets the
        key in every drive of that axis (``drives.<drive>.<table>.<key>``); a per-drive key given
        too overrides it, whatever the order.
        """
        data = self.to_dict()
        axis_keys = {k: v for k, v in values.items() if k.split(".", 1)[0] == "axes"}
        values = {**expand_axis_keys(axis_keys, self.drives, self.source),
                  **{k: v for k, v in values.items() if k not in axis_keys}}
        for key, value in values.items():
            parts = key.split(".")
            node = data
            for i, part in enumerate(parts[:-1]):
                if not isinstance(node, dict) or part not in node:
                    raise MachineConfigError(self.source, key, f"no such key ({'.'.join(parts[:i + 1])})")
                node = node[part]
            if not isinstance(node, dict) or parts[-1] not in node and not _is_optional_key(data, parts):
                raise MachineConfigError(self.source, key, "no such key")
            node[parts[-1]] = value
        return machine_from_dict(data, source=f"{self.source} (modified)")


    def without_coulomb_friction(self) -> "Machine":
        """A copy without Coulomb friction: the guides' and bearings' Coulomb terms, their lumped
        twins and the feedforward's compensation (``control.friction_ffw``) zero; the viscous
        friction stays (the machine of the comparisons with a machine without it)."""
        values = {"y_axis.guide_coulomb": 0.0, "a_axis.bearing_coulomb": 0.0,
                  **{f"drives.{n}.control.friction_ffw": 0.0 for n in self.drives}}
        data = self.to_dict()
        for key in ("F_c", "T_c"):
            if key in data.get("lumped", {}):
                values[f"lumped.{key}"] = 0.0
        return self.with_values(values)


def expand_axis_keys(values: Mapping[str, Any], drives: Mapping[str, Any], source: str = "<dict>") -> dict:
    """``axes.<axis>.<table>.<key>`` -> ``drives.<drive>.<table>.<key>`` for every drive of the axis.

    ``drives`` maps drive names to their configuration (objects or dicts with an ``axis``).
    Raises :class:`MachineConfigError` for a malformed key or an axis without drives.
    """
    out = {}
    for key, value in values.items():
        parts = key.split(".")
        if len(parts) < 4 or parts[0] != "axes" or parts[2] not in ("control", "motor"):
            raise MachineConfigError(source, key, "expected axes.<Y|A>.<control|motor>.<key>")
        names = [n for n, d in drives.items()
                 if (d.get("axis") if isinstance(d, Mapping) else getattr(d, "axis", None)) == parts[1]]
        if not names:
            raise MachineConfigError(source, key, f"axis {parts[1]!r} has no drives "
                                                  f"(axes with drives: {', '.join(sorted({(d.get('axis') if isinstance(d, Mapping) else d.axis) for d in drives.values()}))})")
        for n in names:
            out[".".join(["drives", n, *parts[2:]])] = value
    return out


def _flatten(table: Mapping[str, Any], prefix: str) -> dict:
    out = {}
    for k, v in table.items():
        if isinstance(v, Mapping):
            out.update(_flatten(v, f"{prefix}.{k}"))
        else:
            out[f"{prefix}.{k}"] = v
    return out


def _apply_axes_table(data: dict, source: str) -> None:
    """Expand a machine file's ``[axes.<axis>.<table>]`` into its drives (per-drive keys win)."""
    axes = data.pop("axes", None)
    if axes is None:
        return
    if not isinstance(axes, Mapping):
        fail(source, "axes", f"expected a table of axes (axes.Y, axes.A), got {axes!r}")
    drives = data.get("drives")
    if not isinstance(drives, Mapping):
        fail(source, "axes", "axis-level keys need a [drives] table")
    for key, value in expand_axis_keys(_flatten(axes, "axes"), drives, source).items():
        parts = key.split(".")
        node = drives[parts[1]]
        for part in parts[2:-1]:
            if not isinstance(node, dict):
                fail(source, key, "expected a table")
            node = node.setdefault(part, {})
        node.setdefault(parts[-1], value)


def _is_optional_key(data: dict, parts: list[str]) -> bool:
    """True if ``parts`` names a key that the schema knows but the dict omits (has a default)."""
    try:
        cls = _schema_class_for(parts[:-1])
    except KeyError:
        return False
    return cls is not None and parts[-1] in {f.name for f in dataclasses.fields(cls)}


def _schema_class_for(parts: list[str]):
    """The dataclass that the dotted path ``parts`` names in the file schema, else None."""
    cls: Any = _FileSchema
    in_mapping = False
    for part in parts:
        if in_mapping:
            in_mapping = False
            continue
        if not dataclasses.is_dataclass(cls):
            return None
        tp = typing.get_type_hints(cls).get(part)
        if tp is None:
            return None
        inner = _mapping_value(tp)
        cls, in_mapping = (inner, True) if inner is not None else (tp, False)
    return cls if dataclasses.is_dataclass(cls) and not in_mapping else None


# ------------------------------------------------------------------------- file schema ---
@dataclass(frozen=True)
class _FileSchema:
    """The top-level tables of a machine file."""
    machine: MachineInfo
    sampling: SamplingCfg
    y_axis: YAxisCfg
    a_axis: AAxisCfg
    slide: SlideCfg
    bridge: BridgeCfg
    drives: dict[str, DriveCfg]
    gantry: dict[str, GantryCfg] = field(default_factory=dict)
    lumped: LumpedCfg = LumpedCfg()
    main_sub: dict[str, MainSubCfg] = field(default_factory=dict)
    environment: EnvironmentCfg = EnvironmentCfg()
    structure: StructureCfg = StructureCfg()


def _cross_check(fs: _FileSchema, src: str) -> None:
    """Relations between tables: cycles, drive names, couplings."""
    s = fs.sampling
    for slow, fast in (("speed_cycle", "current_cycle"), ("position_cycle", "speed_cycle"),
                       ("interpolator_cycle", "position_cycle")):
        r = getattr(s, slow) / getattr(s, fast)
        if abs(r - round(r)) > 1e-9 * r or round(r) < 1:
            fail(src, f"sampling.{slow}",
                 f"expected a whole multiple (>= 1) of sampling.{fast} = {getattr(s, fast)!r}, "
                 f"got {getattr(s, slow)!r} (ratio {r:.6g})")
    if not fs.drives:
        fail(src, "drives", "expected at least one drive")
    for name, d in fs.drives.items():
        nyquist = 0.5 / s.speed_cycle
        for i, flt in enumerate(d.control.current_filters):
            for attr in ("frequency", "zero_frequency"):
                fval = getattr(flt, attr)
                if fval >= nyquist:
                    fail(src, f"drives.{name}.control.current_filters[{i}].{attr}",
                         f"expected below the speed-loop Nyquist frequency {nyquist:g} Hz, got {fval!r}")
    for name, d in fs.drives.items():
        if d.axis == "A" and d.location == "centre":
            fail(src, f"drives.{name}.location", "expected 'left' or 'right' for an A drive (its pinion drives "
                                                  "the gear wheel at that end of the bridge), got 'centre'")
    used: dict[str, str] = {}
    for gname, g in fs.gantry.items():
        members = (g.guide, *g.synchronized)
        if not g.synchronized:
            fail(src, f"gantry.{gname}.synchronized",
                 f"expected at least one synchronized drive (an axis with one position-controlled drive "
                 f"needs no gantry group: leave out [gantry.{gname}])")
        for i, m in enumerate(members):
            k = f"gantry.{gname}.guide" if i == 0 else f"gantry.{gname}.synchronized[{i - 1}]"
            if m not in fs.drives:
                fail(src, k, f"unknown drive {m!r}; drives are: {', '.join(fs.drives)}")
            if m in used:
                fail(src, k, f"drive {m!r} is already in gantry group {used[m]!r}")
            used[m] = gname
            if fs.drives[m].axis != fs.drives[g.guide].axis:
                fail(src, k, f"drive {m!r} is on axis {fs.drives[m].axis}, the guide on {fs.drives[g.guide].axis}")
    subs: set[str] = set()
    for pname, p in fs.main_sub.items():
        for role in ("main", "sub"):
            n = getattr(p, role)
            if n not in fs.drives:
                fail(src, f"main_sub.{pname}.{role}", f"unknown drive {n!r}; drives are: {', '.join(fs.drives)}")
        if p.main == p.sub:
            fail(src, f"main_sub.{pname}.sub", f"expected a drive other than the main {p.main!r}")
        if p.sub in subs or p.sub in used:
            fail(src, f"main_sub.{pname}.sub", f"drive {p.sub!r} is already coupled elsewhere")
        subs.add(p.sub)
        if fs.drives[p.main].axis != fs.drives[p.sub].axis:
            fail(src, f"main_sub.{pname}.sub", "main and sub must be on the same axis")
        if fs.drives[p.main].location != fs.drives[p.sub].location:
            fail(src, f"main_sub.{pname}.sub",
                 f"drive {p.sub!r} is at {fs.drives[p.sub].location!r}, its main {p.main!r} at "
                 f"{fs.drives[p.main].location!r} (a main-sub pair drives one gear wheel)")
    for axis in ("Y", "A"):
        if not any(d.axis == axis for d in fs.drives.values()):
            fail(src, "drives", f"expected at least one drive on axis {axis}")
    _check_topology(fs, src)
    ya = fs.y_axis
    if ya.screw_stiffness == 0.0 and ya.screw is None:
        fail(src, "y_axis.screw_stiffness", "expected a positive number (N/m per drive), or a [y_axis.screw] "
                                             "table with the screw geometry")
    if ya.screw is not None and ya.travel:
        for y in ya.travel:
            x = ya.screw.nut_distance(y)
            if not 0.0 < x < ya.screw.length:
                fail(src, "y_axis.screw.nut_position",
                     f"expected the nut on the screw (0 < x < length = {ya.screw.length:g} m) over "
                     f"y_axis.travel; at Y = {y:g} m it is at x = {x:g} m from the fixed bearing")
    for key, lim in (("y_axis.travel", fs.y_axis.travel), ("a_axis.range", fs.a_axis.range)):
        if lim and (len(lim) != 2 or not lim[0] < lim[1]):
            fail(src, key, f"expected [min, max] with min < max (or [] for unlimited), got {list(lim)}")
    c_N_y, travel = fs.lumped.c_N_y, fs.y_axis.travel
    if c_N_y is not None and travel and not travel[0] <= c_N_y <= travel[1]:
        fail(src, "lumped.c_N_y", f"expected a slide position within y_axis.travel = [{travel[0]:g}, {travel[1]:g}] m, "
                                   f"got {c_N_y!r}")


def _check_topology(fs: _FileSchema, src: str) -> None:
    """Where the drives act: the drive topologies of the machine class.

    Y: one ball screw (at ``centre``, or on one guide column) or two (``left`` and ``right``, in
    gantry or not). A: per bridge end (``left``, ``right``) no motor, one motor, or a main-sub pair
    on one gear wheel; at least one end driven.
    """
    y = [n for n, d in fs.drives.items() if d.axis == "Y"]
    at = {}
    for n in y:
        loc = fs.drives[n].location
        if loc in at:
            fail(src, f"drives.{n}.location", f"drive {n!r} is at {loc!r} like {at[loc]!r} "
                                               f"(one ball screw per place: 'left', 'right' or 'centre')")
        at[loc] = n
    if len(y) > 2:
        fail(src, f"drives.{y[2]}.location", f"expected one or two Y drives (one ball screw, or one per guide "
                                              f"column), got {len(y)}: {', '.join(y)}")
    if len(y) == 2 and "centre" in at:
        fail(src, f"drives.{at['centre']}.location",
             "expected 'left' or 'right' with two Y drives (the screws sit on the guide columns; 'centre' is "
             "for a single screw), got 'centre'")
    subs = {p.sub: p.main for p in fs.main_sub.values()}
    for side in ("left", "right"):
        a = [n for n, d in fs.drives.items() if d.axis == "A" and d.location == side]
        if len(a) > 2:
            fail(src, f"drives.{a[2]}.location", f"expected at most two A motors on the gear wheel at {side!r} "
                                                  f"(a main-sub pair), got {len(a)}: {', '.join(a)}")
        if len(a) == 2 and subs.get(a[0]) != a[1] and subs.get(a[1]) != a[0]:
            fail(src, f"drives.{a[1]}.location",
                 f"drives {a[0]!r} and {a[1]!r} share the gear wheel at {side!r} but are no main-sub pair "
                 f"(two motors on one wheel need a [main_sub] pair: one position-controlled main, one "
                 f"speed-controlled sub)")


#: keys of SlideStructure that the [slide] table owns (stated once, injected into the structure)
_SLIDE_OWNED = ("mass", "screw_distance")


def machine_from_dict(data: Mapping[str, Any], source: str = "<dict>") -> Machine:
    """Validate a nested dict (as read from TOML) into a :class:`Machine`."""
    data = plain_copy(dict(data))
    _apply_axes_table(data, source)
    slide_struct = data.get("structure", {}).get("slide", {}) if isinstance(data.get("structure"), dict) else {}
    if isinstance(slide_struct, dict):
        for k in _SLIDE_OWNED:
            if k in slide_struct:
                fail(source, f"structure.slide.{k}", f"set it once, as slide.{k}")
    structure = data.get("structure")
    if isinstance(structure, dict):  # before the geometry's relation checks, for positive numbers
        positive = {k: v for k, v in structure.items() if isinstance(v, dict)}
        for issue in check_values({"structure": positive}):
            value = _leaf(data, issue.key)
            if issue.severity == "error" and isinstance(value, (int, float)) and value > 0:
                fail(source, issue.key, issue.message)
    fs = build_table(_FileSchema, data, source, "")
    for issue in check_values(data):  # hard plausibility bounds, on the keys as written
        if issue.severity == "error":
            fail(source, issue.key, issue.message)
    _cross_check(fs, source)
    try:
        slide = dataclasses.replace(fs.structure.slide, **{k: getattr(fs.slide, k) for k in _SLIDE_OWNED})
        structure = dataclasses.replace(fs.structure, slide=slide)
    except ValueError as exc:  # "SlideStructure.<field>: problem": name the keys the user wrote
        m = re.match(r"^\w+\.(\w+): (.*)$", str(exc), re.S)
        field_name, problem = (m.group(1), m.group(2)) if m else ("", str(exc))
        keys = [f"slide.{k}" for k in _SLIDE_OWNED if k in problem] or [f"slide.{k}" for k in _SLIDE_OWNED]
        fail(source, ", ".join(keys) or "slide",
             f"inconsistent with structure.slide{'.' + field_name if field_name else ''}: {problem}")
    fs = dataclasses.replace(fs, structure=structure)
    kw = {f.name: getattr(fs, f.name) for f in dataclasses.fields(fs)}
    kw["lumped_overrides"] = kw.pop("lumped")
    machine = Machine(**kw, source=source)
    for issue in cross_checks(machine.to_dict()):
        if issue.severity == "error":
            fail(source, issue.key, issue.message)
    return machine


def _leaf(data: Mapping[str, Any], key: str):
    """The value of a dotted key without array items (``structure.bridge.length``), else None."""
    node: Any = data
    for part in key.split("."):
        if not isinstance(node, Mapping):
            return None
        node = node.get(part)
    return node


# ---------------------------------------------------------------------------- writing ---


