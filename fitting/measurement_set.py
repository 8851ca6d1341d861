"""The measurements a fit is made to: the set file (TOML) and the measured FRFs it lists.

A set file lists one ``[[measurement]]`` table per measured FRF, each with its pose and the
settings it was taken with; paths are relative to the set file::

    [[measurement]]
    file = "y_plant_a90.csv"          # the measured-FRF format (feeddrive.analysis.measurements)
    axis = "Y"
    kind = "plant"                    # plant | speed_closed | position_closed (the names frf writes) | friction
    pose = { y = 0.0, a_deg = 90.0 }  # m, deg: the pose at the middle of the averaged periods
    band = [5.0, 800.0]               # optional, Hz: the lines the fit uses
    excite = "all"                    # optional: all | guide (as frf --excite)
    offset_speed = 0.01               # optional, m/s or rad/s (load side): the measuring function's offset
    amplitude = 5.0                   # optional, as recorded (N m, rad/s motor, m or rad); reported
    friction = "rest"                 # optional: the measured axis's friction in the model, rest | sliding
    weight = 1.0                      # optional: the measurement's weight in the objective
    control = { "drives.Y1.control.K_pn" = 12.0 }   # optional: controller settings while measuring

``kind = "friction"``: constant-speed runs, motor torque against axis speed
(:mod:`.friction`: its file format and model), with the keys ``file``, ``axis``, ``kind``,
``pose`` (for runs whose file gives no pose), ``weight`` and ``noise_nm`` (optional: the
standard deviation of a run's mean torque, N m; the runs are then weighted by it, else relative
to the file's largest torque)::

    [[measurement]]
    file = "y_friction.csv"
    axis = "Y"
    kind = "friction"
    pose = { y = 0.4, a_deg = 0.0 }
    noise_nm = 0.05

Keys
----
``file``, ``axis``, ``kind``, ``pose`` are required. A measurement with an ``offset_speed`` is
modelled as the linearisation about sliding of the measured axis (its guides or bearings slide,
their Coulomb friction is a constant force); one without as the linearisation about rest (they
stick within their pre-sliding range: the bristle stiffness and damping), unless ``friction``
says otherwise (``friction = "sliding"`` at rest: the fit's report warns that the stiffness and
damping keys then absorb the pre-sliding). The other axis stands during a measurement: its
friction is modelled at rest.

Errors name the set file and the entry (``set.toml: measurement[2].kind: ...``) or, for a
measured file, the file and its line (:class:`~feeddrive.analysis.measurements.MeasurementFileError`).
"""
from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import numpy as np

from ..config.pose import Pose
from .errors import FitInputError

__all__ = ["Measurement", "MeasurementSet", "read_measurement_set", "write_measurement_set", "FRF_KINDS",
           "SET_KEYS", "MAX_SET_FILE_BYTES"]

#: the FRF kinds a set file may name (the names ``frf`` writes)
FRF_KINDS = ("plant", "speed_closed", "position_closed")
#: the keys of a ``[[measurement]]`` table
SET_KEYS = ("file", "axis", "kind", "pose", "band", "excite", "offset_speed", "amplitude", "friction", "weight",
            "control", "noise_nm")
#: largest set file read, bytes (a set file lists files; it is never large)
MAX_SET_FILE_BYTES = 1_000_000


@dataclass(frozen=True, eq=False)
class Measurement:
    """One measured FRF and how it was taken.

    Attributes
    ----------
    data : feeddrive.analysis.measurements.MeasuredFRF
        Frequencies (Hz), magnitude (dB), phase (deg), coherence.
    axis : {"Y", "A"}
    kind : {"plant", "speed_closed", "position_closed"}
        The plant in rad/s per N m (motor side), the closed loops dimensionless (as ``frf``).
    pose : Pose
        The pose at the middle of the averaged periods.
    band : (float, float) or None
        The lines used, Hz (None: all).
    excite : {"all", "guide"}
    offset_speed : float
        Load side, m/s or rad/s (0: at rest).
    amplitude : float or None
        As recorded (reported only).
    friction : {"sliding", "rest"} or None
        The state of the measured axis's friction in the model; None (the default): ``"sliding"``
        with an offset speed, ``"rest"`` without.
    weight : float
        Of the measurement in the objective (> 0).
    control : mapping
        Machine keys (dotted) set while measuring (controller settings).
    name : str
        A label (the file name).
    where : str
        Where it was declared, for messages (``set.toml: measurement[1]``).
    """
    data: Any
    axis: str
    kind: str
    pose: Pose
    band: tuple | None = None
    excite: str = "all"
    offset_speed: float = 0.0
    amplitude: float | None = None
    friction: str | None = None
    weight: float = 1.0
    control: Mapping[str, Any] = field(default_factory=dict)
    name: str = ""
    where: str = ""

    def __post_init__(self):
        where = self.where or "measurement"
        if self.axis not in ("Y", "A"):
            raise FitInputError(f"{where}.axis: expected 'Y' or 'A', got {self.axis!r}")
        if self.kind not in FRF_KINDS:
            raise FitInputError(f"{where}.kind: expected one of {', '.join(FRF_KINDS)}, got {self.kind!r}")
        if not isinstance(self.pose, Pose):
            raise FitInputError(f"{where}.pose: expected a Pose, got {self.pose!r}")
        if self.excite not in ("all", "guide"):
            raise FitInputError(f"{where}.excite: expected 'all' or 'guide', got {self.excite!r}")
        if self.friction is None:
            object.__setattr__(self, "friction", "sliding" if self.offset_speed else "rest")
        if self.friction not in ("sliding", "rest"):
            raise FitInputError(f"{where}.friction: expected 'sliding' or 'rest', got {self.friction!r}")
        for key in ("offset_speed", "weight"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or (key == "weight" and v <= 0):
                raise FitInputError(f"{where}.{key}: expected a finite number{' > 0' if key == 'weight' else ''}, "
                                    f"got {v!r}")
        if self.band is not None:
            b = self.band
            if (not isinstance(b, (tuple, list)) or len(b) != 2
                    or any(isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) for x in b)
                    or not 0 <= b[0] < b[1]):
                raise FitInputError(f"{where}.band: expected [low, high] in Hz with 0 <= low < high, got {b!r}")
            object.__setattr__(self, "band", (float(b[0]), float(b[1])))
        f = np.asarray(self.data.f)
        if self.band is not None and not np.any((f >= self.band[0]) & (f <= self.band[1]) & (f > 0)):
            raise FitInputError(f"{where}.band: no line of {self.name or 'the file'} lies in {list(self.band)} Hz "
                                f"(its lines: {f[0]:g} .. {f[-1]:g} Hz)")
        object.__setattr__(self, "control", dict(self.control))

    @property
    def label(self) -> str:
        """``"Y plant at Y=0 m, A=90 deg"``."""
        return f"{self.axis} {self.kind} at {self.pose.label()}"

    def lines(self, coherence_min: float = 0.0) -> np.ndarray:
        """Mask of the lines the fit uses: ``f > 0``, inside ``band``, coherence >= ``coherence_min``."""
        d = self.data
        ok = d.f > 0
        if self.band is not None:
            ok &= (d.f >= self.band[0]) & (d.f <= self.band[1])
        if d.coherence is not None:
            ok &= d.coherence >= coherence_min
        return ok


@dataclass(frozen=True, eq=False)
class MeasurementSet:
    """The measurements of a fit, in set-file order; ``source``: the set file (or ``"<list>"``)."""
    measurements: tuple
    source: str = "<list>"

    def __iter__(self) -> Iterator[Measurement]:
        return iter(self.measurements)

    def __len__(self) -> int:
        return len(self.measurements)

    def __getitem__(self, i) -> Measurement:
        return self.measurements[i]

    @property
    def poses(self) -> tuple:
        """The distinct poses, in order of appearance."""
        out = []
        for m in self.measurements:
            if all((m.pose.y, m.pose.a_deg) != (p.y, p.a_deg) for p in out):
                out.append(m.pose)
        return tuple(out)

    @property
    def axes(self) -> tuple:
        return tuple(dict.fromkeys(m.axis for m in self.measurements))

    def check_against(self, machine) -> None:
        """Check every measurement against ``machine``: its pose inside the travel (``y_axis.travel``,
        ``a_axis.range``), its axis with drives, its control keys valid machine keys (the error
        names the entry and the key)."""
        for m in self.measurements:
            try:
                for pose in getattr(m, "poses", (m.pose,)):
                    machine.check_pose(pose, f"{m.where}.pose:")
            except ValueError as exc:
                raise FitInputError(str(exc)) from None
            if not machine.axis_drives(m.axis):
                raise FitInputError(f"{m.where}.axis: machine {machine.name!r} has no drives on axis {m.axis!r}")
            if getattr(m, "control", None):
                try:
                    machine.with_values(m.control)
                except ValueError as exc:
                    raise FitInputError(f"{m.where}.control: {exc}") from None


def _number(where: str, key: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise FitInputError(f"{where}.{key}: expected a finite number, got {v!r}")
    return float(v)


def _pose(where: str, v) -> Pose:
    if not isinstance(v, Mapping) or set(v) - {"y", "a_deg"} or not v:
        raise FitInputError(f"{where}.pose: expected {{ y = METRES, a_deg = DEGREES }}, got {v!r}")
    return Pose(y=_number(where, "pose.y", v.get("y", 0.0)), a_deg=_number(where, "pose.a_deg", v.get("a_deg", 0.0)))


def _entry(table: Mapping[str, Any], where: str, base: Path) -> Measurement:
    from ..analysis.measurements import read_frf_csv

    if not isinstance(table, Mapping):
        raise FitInputError(f"{where}: expected a table, got {table!r}")
    unknown = [k for k in table if k not in SET_KEYS]
    if unknown:
        raise FitInputError(f"{where}.{unknown[0]}: unknown key; expected one of {', '.join(SET_KEYS)}")
    for k in ("file", "axis", "kind", "pose"):
        if k not in table:
            raise FitInputError(f"{where}: missing key {k!r} (required: file, axis, kind, pose)")
    if not isinstance(table["file"], str) or not table["file"]:
        raise FitInputError(f"{where}.file: expected a file name, got {table['file']!r}")
    path = (base / table["file"]).resolve() if not Path(table["file"]).is_absolute() else Path(table["file"])
    if not path.is_file():
        raise FitInputError(f"{where}.file: {path}: no such file")
    if table["kind"] == "friction":
        from .friction import read_friction_csv

        extra = [k for k in table if k not in ("file", "axis", "kind", "pose", "weight", "noise_nm")]
        if extra:
            raise FitInputError(f"{where}.{extra[0]}: not a key of a friction measurement (file, axis, kind, pose, "
                                f"weight, noise_nm)")
        if table["axis"] not in ("Y", "A"):
            raise FitInputError(f"{where}.axis: expected 'Y' or 'A', got {table['axis']!r}")
        return read_friction_csv(path, table["axis"], _pose(where, table["pose"]),
                                 weight=_number(where, "weight", table.get("weight", 1.0)), where=where,
                                 noise_nm=table.get("noise_nm"))
    if table["kind"] not in FRF_KINDS:
        raise FitInputError(f"{where}.kind: expected one of {', '.join(FRF_KINDS)} or friction, got "
                            f"{table['kind']!r}")
    if "noise_nm" in table:
        raise FitInputError(f"{where}.noise_nm: a key of a friction measurement only (the torque noise of its "
                            f"runs); an FRF's lines are weighted by their coherence")
    data = read_frf_csv(path)
    ctrl = table.get("control", {})
    if not isinstance(ctrl, Mapping):
        raise FitInputError(f"{where}.control: expected a table of dotted machine keys, got {ctrl!r}")
    amp = table.get("amplitude")
    return Measurement(data=data, axis=table["axis"], kind=table["kind"], pose=_pose(where, table["pose"]),
                       band=table.get("band"), excite=table.get("excite", "all"),
                       offset_speed=table.get("offset_speed", 0.0),
                       amplitude=None if amp is None else _number(where, "amplitude", amp),
                       friction=table.get("friction"), weight=table.get("weight", 1.0),
                       control=ctrl, name=path.name, where=where)


def read_measurement_set(path: str | os.PathLike, machine=None) -> MeasurementSet:
    """Read a set file (format: the module docstring) and every measured file it lists.

    Parameters
    ----------
    path : path-like
    machine : feeddrive.Machine, optional
        Check the poses and control keys against it (:meth:`MeasurementSet.check_against`).

    Raises
    ------
    FitInputError
        Naming the set file and the entry and key.
    feeddrive.analysis.measurements.MeasurementFileError
        Naming the measured file, the line and the column.
    """
    from .._util.atomicio import read_small_text

    path = Path(path)
    try:  # a regular file of at most MAX_SET_FILE_BYTES (the one reader of input files)
        text = read_small_text(path, MAX_SET_FILE_BYTES, "set file")
    except ValueError as exc:
        raise FitInputError(f"{path}: {exc}") from None
    try:
        data = tomllib.loads(text)
    except (tomllib.TOMLDecodeError, RecursionError) as exc:
        raise FitInputError(f"{path}: not a TOML file: {exc}") from None
    unknown = [k for k in data if k != "measurement"]
    if unknown:
        raise FitInputError(f"{path}: unknown table or key {unknown[0]!r}; expected [[measurement]] tables")
    tables = data.get("measurement")
    if not isinstance(tables, list) or not tables:
        raise FitInputError(f"{path}: no [[measurement]] table; expected at least one")
    ms = MeasurementSet(tuple(_entry(t, f"{path}: measurement[{i + 1}]", path.parent) for i, t in enumerate(tables)),
                        str(path))
    if machine is not None:
        ms.check_against(machine)
    return ms


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f'"{k}" = {_toml_value(x)}' if "." in k else f"{k} = {_toml_value(x)}"
                                for k, x in v.items()) + " }"
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to a set file")


def write_measurement_set(path: str | os.PathLike, measurements: Sequence[Measurement], *,
                          files: Sequence[str] | None = None) -> Path:
    """Write a set file for ``measurements``, each measured FRF beside it as CSV (atomic writes).

    ``files``: the CSV names (default ``<axis>_<kind>_<n>.csv``). Returns the set file's path.
    """
    from .._util.atomicio import atomic_write_text
    from ..analysis.measurements import write_frf_csv

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = list(files) if files is not None else [f"{m.axis.lower()}_{m.kind}_{i + 1}.csv"
                                                   for i, m in enumerate(measurements)]
    lines = []
    for m, name in zip(measurements, names):
        if getattr(m, "kind", "") == "friction":
            from .friction import write_friction_csv

            write_friction_csv(path.parent / name, m)
            entry = {"file": name, "axis": m.axis, "kind": "friction",
                     "pose": {"y": m.pose.y, "a_deg": m.pose.a_deg}}
            if m.weight != 1.0:
                entry["weight"] = m.weight
            if m.noise_nm is not None:
                entry["noise_nm"] = m.noise_nm
            lines += ["[[measurement]]"] + [f"{k} = {_toml_value(v)}" for k, v in entry.items()] + [""]
            continue
        write_frf_csv(path.parent / name, m.data)
        entry = {"file": name, "axis": m.axis, "kind": m.kind, "pose": {"y": m.pose.y, "a_deg": m.pose.a_deg}}
        if m.band is not None:
            entry["band"] = list(m.band)
        if m.excite != "all":
            entry["excite"] = m.excite
        if m.offset_speed:
            entry["offset_speed"] = m.offset_speed
        if m.amplitude is not None:
            entry["amplitude"] = m.amplitude
        if m.friction != "sliding":
            entry["friction"] = m.friction
        if m.weight != 1.0:
            entry["weight"] = m.weight
        if m.control:
            entry["control"] = dict(m.control)
        lines += ["[[measurement]]"] + [f"{k} = {_toml_value(v)}" for k, v in entry.items()] + [""]
    atomic_write_text(path, "\n".join(lines))
    return path
