"""Plausibility bounds of the machine-file keys: impossible values are errors, unusual ones warnings.

Every leaf key of a machine file has one entry in :data:`BOUNDS`, a dotted key pattern in which
``*`` stands for a drive, gantry-group or main-sub-pair name and ``[*]`` for an array index
(``drives.*.control.current_filters[*].frequency``). A number outside the entry's *hard* range
``[low, high]`` cannot describe a machine (or implies absurd work, e.g. a 1e6-sample dead time):
:func:`check_values` reports it as an error. A number inside the hard range but outside the
*soft* range ``[soft_low, soft_high]`` is legal but unusual for a machine-tool feed drive: it is
reported as a warning, naming the key. Non-numeric keys (names, choices, flags) have entries too
(kind ``"text"``, ``"choice"``, ``"flag"``, ``"name"``), so that a key added to the file format
without a bound is caught by the test that walks the schema.

Cross-key checks (:func:`cross_checks`): the main-sub tension torque against the peak torque of
its motors, the dead times in samples against the loop cycles.

This module is data and pure functions: it imports nothing from the package, and the machine
loader (:func:`feeddrive.load_machine`) turns the returned issues into
:class:`feeddrive.MachineConfigError` (errors) and :class:`MachineWarning` (warnings).
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Iterator, Mapping

__all__ = ["Bound", "BoundIssue", "MachineWarning", "BOUNDS", "MAX_TEXT_LENGTH", "pattern_of",
           "flatten", "bound_for", "check_values", "cross_checks"]

#: longest accepted string value (names, descriptions), characters
MAX_TEXT_LENGTH = 10_000


class MachineWarning(UserWarning):
    """A machine-file value is legal but unusual; the message names the file and the dotted key."""


@dataclass(frozen=True)
class Bound:
    """Plausibility bound of one key.

    Parameters
    ----------
    low, high : float
        Hard range (inclusive): outside it the value is an error. For ``kind="text"`` ``high``
        is the maximum length in characters.
    soft_low, soft_high : float
        Usual range (inclusive), within the hard range: outside it the value gives a warning.
    unit : str
        Unit of the key as written in the file (for the messages).
    kind : str
        ``"number"`` (the default), ``"text"``, ``"choice"`` (checked by the schema), ``"flag"``
        (a boolean) or ``"name"`` (a drive name, checked by the loader's cross-checks).
    zero_ok : bool
        0 is accepted (hard and soft) even below ``low`` (``0`` switches the feature off).
    """
    low: float = -math.inf
    high: float = math.inf
    soft_low: float = -math.inf
    soft_high: float = math.inf
    unit: str = ""
    kind: str = "number"
    zero_ok: bool = False


@dataclass(frozen=True)
class BoundIssue:
    """A value outside its bound: ``severity`` is ``"error"`` or ``"warning"``."""
    key: str
    severity: str
    message: str


def _n(low, high, soft_low, soft_high, unit, zero_ok=False) -> Bound:
    return Bound(float(low), float(high), float(soft_low), float(soft_high), unit, "number", zero_ok)


_TEXT = Bound(high=MAX_TEXT_LENGTH, kind="text")
_CHOICE = Bound(kind="choice")
_FLAG = Bound(kind="flag")
_NAME = Bound(high=200, kind="name")

# shared ranges (hard low, hard high, soft low, soft high, unit)
_DAMPER = _n(0, 1e9, 0, 1e6, "N s/m")
_ROT_DAMPER = _n(0, 1e9, 0, 1e6, "N m s/rad")
_MASS = _n(1e-3, 1e6, 10, 1e5, "kg")
_INERTIA = _n(1e-6, 1e7, 0.1, 1e5, "kg m^2")
_MOTOR_INERTIA = _n(1e-7, 10, 1e-5, 1, "kg m^2")
_LENGTH = _n(1e-4, 100, 1e-3, 10, "m")
_TIME_CONSTANT = _n(1e-6, 100, 1e-4, 1, "s")
_PITCH = _n(1e-4, 1.0, 2e-3, 0.1, "m/rev")
_GEAR = _n(1e-2, 1e5, 1, 1000, "-")
_DELAY = _n(0, 100, 0, 4, "samples")

#: bound of every leaf key of a machine file (dotted pattern -> bound)
BOUNDS: Mapping[str, Bound] = {
    "machine.name": Bound(high=200, kind="text"),
    "machine.description": _TEXT,
    "environment.gravity": _n(0, 100, 9.7, 9.9, "m/s^2", zero_ok=True),
    # sampling: cycles below 1 us or a dead time of hundreds of samples are no controller
    "sampling.current_cycle": _n(1e-6, 1e-2, 1e-5, 1e-3, "s"),
    "sampling.speed_cycle": _n(1e-6, 0.1, 2e-5, 4e-3, "s"),
    "sampling.position_cycle": _n(1e-6, 1.0, 1e-4, 2e-2, "s"),
    "sampling.interpolator_cycle": _n(1e-6, 10.0, 1e-4, 5e-2, "s"),
    "sampling.measurement_delay": _DELAY,
    "sampling.computation_delay": _DELAY,
    "sampling.setpoint_delay": _n(0, 1000, 0, 10, "position cycles"),
    # Y axis
    "y_axis.pitch": _PITCH,
    "y_axis.screw_stiffness": _n(1e3, 1e12, 1e7, 5e9, "N/m", zero_ok=True),  # 0: derived from the screw
    "y_axis.screw_damping": _DAMPER,
    "y_axis.guide_friction": _DAMPER,
    "y_axis.guide_stiffness": _n(1e3, 1e13, 1e7, 1e11, "N/m"),
    "y_axis.sync_limit": _n(1e-9, 1.0, 1e-6, 1e-2, "m"),
    "y_axis.max_velocity": _n(1e-6, 100, 1e-3, 5, "m/s"),
    "y_axis.max_acceleration": _n(1e-6, 1e4, 1e-2, 50, "m/s^2"),
    "y_axis.max_jerk": _n(1e-3, 1e7, 0.1, 1e4, "m/s^3"),
    "y_axis.travel[*]": _n(-100, 100, -5, 5, "m"),
    "y_axis.guide_shoe_spacing": _n(1e-3, 100, 0.05, 3, "m"),
    "y_axis.weight_compensation": _n(0, 1e8, 0, 1e6, "N"),
    "y_axis.guide_coulomb": _n(0, 1e7, 0, 1e4, "N"),
    # pre-sliding of rolling guides, nuts and bearings: micrometres (docs/references.md)
    "y_axis.presliding_range": _n(1e-9, 1e-2, 1e-7, 1e-4, "m"),
    "y_axis.presliding_damping": _n(0, 1e9, 0, 1e6, "N s/m"),
    # ball screw of each Y drive: steel screws of 8-200 mm and up to 10 m are what is built
    "y_axis.screw.length": _n(1e-2, 50, 0.1, 10, "m"),
    "y_axis.screw.diameter": _n(1e-3, 1.0, 8e-3, 0.2, "m"),
    "y_axis.screw.youngs_modulus": _n(1e8, 1e13, 5e10, 4e11, "Pa"),
    "y_axis.screw.bearing_arrangement": _CHOICE,
    "y_axis.screw.nut_stiffness": _n(1e3, 1e13, 1e7, 1e11, "N/m"),
    "y_axis.screw.bearing_stiffness": _n(1e3, 1e13, 1e7, 1e11, "N/m"),
    "y_axis.screw.nut_position": _n(-50, 50, 0, 10, "m", zero_ok=True),
    "y_axis.screw.fixed_end": _CHOICE,
    # A axis
    "a_axis.gear_ratio": _GEAR,
    "a_axis.gear_stiffness": _n(1.0, 1e12, 1e5, 1e10, "N m/rad"),
    "a_axis.gear_damping": _ROT_DAMPER,
    "a_axis.backlash": _n(0, 0.1, 0, 1e-2, "rad"),
    "a_axis.bearing_friction": _ROT_DAMPER,
    "a_axis.sync_limit": _n(1e-9, 1.0, 1e-6, 5e-2, "rad"),
    "a_axis.max_velocity": _n(1e-6, 1e3, 1e-3, 50, "rad/s"),
    "a_axis.max_acceleration": _n(1e-6, 1e5, 1e-2, 500, "rad/s^2"),
    "a_axis.max_jerk": _n(1e-3, 1e8, 0.1, 1e5, "rad/s^3"),
    "a_axis.range[*]": _n(-1e6, 1e6, -3600, 3600, "deg"),
    "a_axis.bearing_coulomb": _n(0, 1e7, 0, 1e4, "N m"),
    "a_axis.presliding_range": _n(1e-10, 1e-1, 1e-7, 1e-3, "rad"),
    "a_axis.presliding_damping": _n(0, 1e9, 0, 1e6, "N m s/rad"),
    # bodies
    "slide.mass": _MASS,
    "slide.screw_distance": _n(1e-3, 100, 0.1, 10, "m"),
    "bridge.mass": _MASS,
    "bridge.inertia": _INERTIA,
    "bridge.eccentricity": _n(0, 10, 0, 0.5, "m"),
    # lumped design model
    "lumped.J_MY": _MOTOR_INERTIA,
    "lumped.p": _PITCH,
    "lumped.c_N": _n(1e3, 1e13, 1e7, 1e10, "N/m"),
    "lumped.m_Y": _MASS,
    "lumped.m_L": _MASS,
    "lumped.J_L": _INERTIA,
    "lumped.e": _n(0, 10, 0, 0.5, "m"),
    "lumped.i_G": _GEAR,
    "lumped.c_G": _n(1.0, 1e13, 1e5, 1e11, "N m/rad"),
    "lumped.J_MA": _MOTOR_INERTIA,
    "lumped.d_y": _DAMPER,
    "lumped.d_L": _ROT_DAMPER,
    "lumped.d_N": _DAMPER,
    "lumped.d_G": _ROT_DAMPER,
    "lumped.d_MY": _ROT_DAMPER,
    "lumped.d_MA": _ROT_DAMPER,
    "lumped.c_N_y": _n(-100, 100, -5, 5, "m", zero_ok=True),
    "lumped.F_W": _n(0, 1e8, 0, 1e6, "N"),
    "lumped.F_c": _n(0, 1e7, 0, 1e4, "N"),
    "lumped.z_F": _n(1e-9, 1e-2, 1e-7, 1e-4, "m"),
    "lumped.d_F": _n(0, 1e9, 0, 1e6, "N s/m"),
    "lumped.T_c": _n(0, 1e7, 0, 1e4, "N m"),
    "lumped.z_T": _n(1e-10, 1e-1, 1e-7, 1e-3, "rad"),
    "lumped.d_T": _n(0, 1e9, 0, 1e6, "N m s/rad"),
    # drives
    "drives.*.axis": _CHOICE,
    "drives.*.location": _CHOICE,
    "drives.*.position_feedback": _CHOICE,
    "drives.*.motor.inertia": _MOTOR_INERTIA,
    "drives.*.motor.torque_constant": _n(1e-3, 100, 0.1, 10, "N m/A"),
    "drives.*.motor.resistance": _n(1e-4, 1e3, 1e-2, 50, "ohm"),
    "drives.*.motor.inductance": _n(1e-7, 10, 1e-4, 0.1, "H"),
    "drives.*.motor.peak_torque": _n(1e-3, 1e5, 0.5, 2000, "N m"),
    "drives.*.motor.rated_torque": _n(1e-3, 1e5, 0.2, 2000, "N m", zero_ok=True),  # 0: not given
    "drives.*.motor.max_speed_rpm": _n(1.0, 1e5, 100, 2e4, "rpm"),
    "drives.*.motor.dc_link_voltage": _n(1.0, 1e4, 24, 1000, "V"),
    "drives.*.control.K_pi": _n(1e-6, 1e5, 0.1, 1000, "V/A"),
    "drives.*.control.T_ni": _TIME_CONSTANT,
    "drives.*.control.K_pn": _n(1e-9, 1e5, 1e-3, 1000, "N m s/rad"),
    "drives.*.control.T_nn": _TIME_CONSTANT,
    "drives.*.control.K_v": _n(1e-6, 1e4, 1, 300, "1/s"),
    "drives.*.control.friction_ffw": _n(0, 1, 0, 1, "-"),
    "drives.*.control.speed_ffw": _n(0, 1, 0, 1, "-"),
    "drives.*.control.torque_ffw": _n(0, 1, 0, 1, "-"),
    "drives.*.control.speed_setpoint_filter": _n(0, 10, 0, 0.05, "s"),
    "drives.*.control.emf_precontrol": _FLAG,
    "drives.*.control.current_filters[*].type": _CHOICE,
    # below 0.1 Hz a current-setpoint filter is no filter (its time constants exceed any run);
    # the upper limit is the speed-loop Nyquist frequency (checked by the loader)
    "drives.*.control.current_filters[*].frequency": _n(0.1, 1e6, 1.0, 2e4, "Hz"),
    "drives.*.control.current_filters[*].damping": _n(1e-4, 10, 1e-2, 2, "-"),
    "drives.*.control.current_filters[*].zero_frequency": _n(0.1, 1e6, 1.0, 2e4, "Hz", zero_ok=True),
    "drives.*.control.current_filters[*].zero_damping": _n(0, 10, 0, 2, "-"),
    # couplings
    "gantry.*.guide": _NAME,
    "gantry.*.synchronized[*]": _NAME,
    "main_sub.*.main": _NAME,
    "main_sub.*.sub": _NAME,
    "main_sub.*.K_pp": _n(1e-9, 1e5, 1e-3, 100, "(rad/s)/(N m)"),
    "main_sub.*.T_np": _TIME_CONSTANT,
    "main_sub.*.tension_torque": _n(0, 1e5, 0, 2000, "N m"),
    "main_sub.*.T_ep": _TIME_CONSTANT,
    "main_sub.*.weighting": _n(0, 1, 0, 1, "-"),
    "main_sub.*.tension_start": _CHOICE,
    # flexible structure
    "structure.material.youngs_modulus": _n(1e6, 1e13, 1e10, 5e11, "Pa"),
    "structure.material.poisson_ratio": _n(1e-6, 0.4999, 0.2, 0.35, "-"),
    "structure.material.density": _n(1.0, 1e5, 1000, 2e4, "kg/m^3"),
    **{f"structure.bridge.{k}": _LENGTH for k in (
        "length", "width", "height", "wall", "end_plate_thickness", "journal_diameter", "journal_length",
        "flange_diameter", "flange_thickness", "clamp_length")},
    **{f"structure.slide.{k}": _LENGTH for k in (
        "beam_length", "beam_height", "beam_depth", "beam_wall", "axis_height", "cheek_spacing",
        "cheek_thickness", "cheek_top", "bearing_seat_diameter", "column_length")},
    "structure.modal.bridge_eigenmodes": _n(1, 200, 1, 40, "modes"),
    "structure.modal.slide_eigenmodes": _n(1, 200, 1, 40, "modes"),
    "structure.modal.modal_damping": _n(0, 0.99, 0, 0.1, "-"),
    # the DOF count that an element size implies is estimated before meshing (feeddrive._util.work_limits)
    "structure.modal.element_size": _n(1e-3, 10, 0.02, 1, "m"),
}

#: tables whose first level below is a user-chosen name
_NAMED_TABLES = ("drives", "gantry", "main_sub")


@lru_cache(maxsize=4096)
def pattern_of(key: str) -> str:
    """The :data:`BOUNDS` pattern of a dotted key: ``drives.Y1.motor.inertia`` ->
    ``drives.*.motor.inertia``, ``...current_filters[2].frequency`` -> ``...current_filters[*].frequency``."""
    if "[" in key:
        key = re.sub(r"\[\d+\]", "[*]", key)
    parts = key.split(".")
    if len(parts) > 2 and parts[0] in _NAMED_TABLES:
        parts[1] = "*"
    return ".".join(parts)


def flatten(data: Mapping[str, Any], prefix: str = "") -> Iterator[tuple[str, Any]]:
    """Dotted leaf keys and values of a nested machine dict (array items as ``key[i]``), in the
    dict's order."""
    out: list[tuple[str, Any]] = []
    for k, v in data.items():
        _leaves(f"{prefix}.{k}" if prefix else str(k), v, out)
    return iter(out)


def _leaves(key: str, v: Any, out: list) -> None:
    if isinstance(v, Mapping):
        for k, w in v.items():
            _leaves(f"{key}.{k}", w, out)
    elif isinstance(v, (list, tuple)):
        for i, item in enumerate(v):
            _leaves(f"{key}[{i}]", item, out)
    else:
        out.append((key, v))


def bound_for(key: str) -> Bound | None:
    """The bound of a dotted key, None if the table has none."""
    return BOUNDS.get(pattern_of(key))


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def _check_one(key: str, value: Any, bound: Bound) -> BoundIssue | None:
    if bound.kind == "text":
        if isinstance(value, str) and len(value) > bound.high:
            return BoundIssue(key, "error", f"expected at most {int(bound.high)} characters, got {len(value)}")
        return None
    if bound.kind != "number" or isinstance(value, bool) or not isinstance(value, (int, float)):
        return None  # choices, flags and names: checked by the schema and the cross-checks
    v = float(value)
    unit = f" {bound.unit}" if bound.unit and bound.unit != "-" else ""
    if bound.zero_ok and v == 0.0:
        return None
    zero = " (or 0)" if bound.zero_ok else ""
    if not (bound.low <= v <= bound.high):
        return BoundIssue(key, "error", f"{_fmt(v)}{unit} is outside the possible range "
                                        f"[{_fmt(bound.low)}, {_fmt(bound.high)}]{unit}{zero}")
    if not (bound.soft_low <= v <= bound.soft_high):
        return BoundIssue(key, "warning", f"{_fmt(v)}{unit} is unusual (usual range "
                                          f"[{_fmt(bound.soft_low)}, {_fmt(bound.soft_high)}]{unit}{zero}); "
                                          f"check the value")
    return None


def check_values(data: Mapping[str, Any]) -> list[BoundIssue]:
    """Check every leaf of a nested machine dict (the file's keys) against :data:`BOUNDS`.

    Parameters
    ----------
    data : mapping
        The machine as a nested dict (``Machine.to_dict()`` or the parsed file).

    Returns
    -------
    list of BoundIssue
        Errors first, then warnings, each in file order. A key without a bound is not reported
        here (the schema test fails for it).
    """
    issues = []
    for key, value in flatten(data):
        bound = bound_for(key)
        if bound is not None:
            issue = _check_one(key, value, bound)
            if issue is not None:
                issues.append(issue)
    return sorted(issues, key=lambda i: i.severity != "error")


def cross_checks(data: Mapping[str, Any]) -> list[BoundIssue]:
    """Relations between keys (a validated machine's nested dict, ``Machine.to_dict()``).

    * ``main_sub.<pair>.tension_torque``: at or above the smaller peak torque of main and sub the
      pair cannot hold the tension and move (error); above half of it, little torque is left for
      the axis (warning).
    * ``drives.<name>.motor.rated_torque`` above the motor's peak torque is impossible (error).
    * Dead times: ``(measurement_delay + computation_delay) * position_cycle`` above 1 s is no
      position loop (error), above 20 ms unusual (warning); ``setpoint_delay * position_cycle``
      likewise.
    """
    issues: list[BoundIssue] = []
    drives = data.get("drives") or {}
    for name, pair in (data.get("main_sub") or {}).items():
        peaks = [drives.get(pair.get(role), {}).get("motor", {}).get("peak_torque") for role in ("main", "sub")]
        peaks = [float(p) for p in peaks if isinstance(p, (int, float))]
        tension = pair.get("tension_torque")
        if not peaks or not isinstance(tension, (int, float)):
            continue
        peak = min(peaks)
        key = f"main_sub.{name}.tension_torque"
        if tension >= peak:
            issues.append(BoundIssue(key, "error", f"{_fmt(tension)} N m is at or above the peak torque "
                                                   f"{_fmt(peak)} N m of the pair's motors "
                                                   f"({pair.get('main')}, {pair.get('sub')})"))
        elif tension > 0.5 * peak:
            issues.append(BoundIssue(key, "warning", f"{_fmt(tension)} N m is more than half the peak torque "
                                                     f"{_fmt(peak)} N m of the pair's motors; check the value"))
    for name, drive in drives.items():
        motor = drive.get("motor", {}) if isinstance(drive, Mapping) else {}
        rated, peak = motor.get("rated_torque"), motor.get("peak_torque")
        if isinstance(rated, (int, float)) and isinstance(peak, (int, float)) and rated > peak:
            issues.append(BoundIssue(f"drives.{name}.motor.rated_torque", "error",
                                     f"{_fmt(rated)} N m is above the motor's peak torque {_fmt(peak)} N m"))
    s = data.get("sampling") or {}
    cycle = s.get("position_cycle")
    if isinstance(cycle, (int, float)) and cycle > 0:
        for key, samples in (("sampling.measurement_delay",
                              (s.get("measurement_delay", 1) or 0) + (s.get("computation_delay", 1) or 0)),
                             ("sampling.setpoint_delay", s.get("setpoint_delay", 1) or 0)):
            dead = samples * cycle
            what = (f"{samples} samples of the position cycle {_fmt(cycle)} s are a dead time of {_fmt(dead)} s"
                    if key == "sampling.setpoint_delay" else
                    f"measurement + computation delay of {samples} samples of the position cycle "
                    f"{_fmt(cycle)} s are a dead time of {_fmt(dead)} s")
            if dead > 1.0:
                issues.append(BoundIssue(key, "error", f"{what}, above the possible 1 s"))
            elif dead > 0.02:
                issues.append(BoundIssue(key, "warning", f"{what}, above the usual 20 ms; check the value"))
    return sorted(issues, key=lambda i: i.severity != "error")
