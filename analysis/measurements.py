"""Measured data from the real machine: CSV readers and writers of measured FRFs and time traces
(their comparison with a simulation: :mod:`.deviation`).

File formats
------------
Both formats are plain-text CSV (UTF-8, a byte-order mark is accepted):

* Lines whose first non-blank character is ``#`` are comments, anywhere in the file. A comment
  of the form ``# key: value`` is kept as metadata (``metadata[key] = value``, both stripped);
  other comments are ignored. Blank lines are ignored.
* The first other line is the header: the column names, case-insensitive, surrounding blanks
  and double quotes stripped. Columns may come in any order; unknown columns are ignored by
  the FRF reader and kept by the trace reader.
* The field separator is ``;`` if the header contains one, else ``,`` (Sinumerik exports use
  either). Every data line has as many fields as the header.
* Numbers use a decimal point (``1.5``, ``-2e-3``); a decimal comma is rejected with a hint.
  NaN and inf are rejected.

Measured FRF (:func:`read_frf_csv`, :func:`write_frf_csv`, :class:`MeasuredFRF`)::

    # source: Sinumerik One, measuring function speed controller plant
    # pose: Y = 0 mm, A = 90 deg
    frequency_hz,magnitude_db,phase_deg,coherence
    1.0,-21.3,-92.1,0.998
    1.5,-24.9,-91.4,0.999

  ``frequency_hz`` in Hz, strictly increasing, >= 0; ``magnitude_db`` as ``20 log10 |H|`` in dB;
  ``phase_deg`` in degrees (wrapped or unwrapped); optional ``coherence`` in [0, 1].

Measured time trace (:func:`read_trace_csv`, :func:`write_trace_csv`, :class:`MeasuredTrace`)::

    # axis: Y
    time_s;position_m;following_error_m
    0.000;0.100000;0.0
    0.001;0.100002;-1.2e-6

  ``time_s`` in s, strictly increasing, plus one or more signal columns named with their SI
  unit (``position_m``, ``position_rad``, ``following_error_m``, ``speed_rad_s``, ...).

Errors in a file raise :class:`MeasurementFileError` (a ``ValueError``) whose message names the
file, the line number (1-based) and the column: missing columns, non-numeric values, NaN/inf,
non-increasing frequency/time, wrong field counts, an empty file or one without data lines.
"""
from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike

from .phase import unwrap_finite
from .._util.atomicio import atomic_write_text

__all__ = ["MeasurementFileError", "MeasuredFRF", "MeasuredTrace", "read_frf_csv", "read_columns_csv", "write_frf_csv",
           "read_trace_csv", "write_trace_csv", "FRF_COLUMNS", "TIME_COLUMN", "MAX_MEASUREMENT_FILE_BYTES"]

#: Required columns of a measured FRF file (``coherence`` is optional).
FRF_COLUMNS = ("frequency_hz", "magnitude_db", "phase_deg")
#: The time column of a measured trace file.
TIME_COLUMN = "time_s"

#: largest measured-data file read, bytes (64 MiB: about 300,000 samples of 10 signals; a
#: measuring function's export is far smaller)
MAX_MEASUREMENT_FILE_BYTES = 64 << 20

_META = re.compile(r"#\s*([^:]+?)\s*:\s*(.*?)\s*$")
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*$")


class MeasurementFileError(ValueError):
    """A measured data file is malformed; the message names file, line and column."""


# ------------------------------------------------------------------------ data classes ---
def check_axis(name: str, x: np.ndarray, *, nonneg: bool = False) -> np.ndarray:
    """``x`` as a strictly increasing, finite 1-D axis (``nonneg``: >= 0), else ValueError naming ``name``."""
    x = np.asarray(x, float)
    if x.ndim != 1 or x.size < 1:
        raise ValueError(f"{name} must be a non-empty 1-D array, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} contains NaN or inf")
    if np.any(np.diff(x) <= 0):
        k = int(np.nonzero(np.diff(x) <= 0)[0][0])
        raise ValueError(f"{name} must be strictly increasing: {name}[{k + 1}] = "
                         f"{float(x[k + 1])!r} follows {float(x[k])!r}")
    if nonneg and x[0] < 0:
        raise ValueError(f"{name} must be >= 0, got {float(x[0])!r}")
    return x


def check_values(name: str, x, n: int) -> np.ndarray:
    """``x`` as ``n`` finite values, else ValueError naming ``name``."""
    x = np.asarray(x, float)
    if x.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} contains NaN or inf")
    return x


def _check_metadata(metadata) -> dict[str, str]:
    md = {str(k).strip(): str(v).strip() for k, v in dict(metadata or {}).items()}
    for k, v in md.items():
        if not k or ":" in k or "\n" in k or "\r" in k or "\n" in v or "\r" in v:
            raise ValueError(f"metadata key {k!r} / value {v!r}: keys must be non-empty "
                             f"without ':' and neither may contain line breaks")
    return md


@dataclass(frozen=True, eq=False)
class MeasuredFRF:
    """A measured frequency response. Unpacks as ``f, H = frf``.

    Attributes
    ----------
    f : ndarray (n,)
        Frequencies, Hz, strictly increasing, >= 0.
    magnitude_db : ndarray (n,)
        ``20 log10 |H|``, dB.
    phase_deg : ndarray (n,)
        Phase, deg.
    coherence : ndarray (n,) or None
        Coherence in [0, 1], if measured.
    name : str
        A label (the file name when read).
    metadata : dict
        ``key: value`` comments of the file.
    """
    f: np.ndarray
    magnitude_db: np.ndarray
    phase_deg: np.ndarray
    coherence: np.ndarray | None = None
    name: str = ""
    metadata: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self):
        f = check_axis("frequency_hz", self.f, nonneg=True)
        object.__setattr__(self, "f", f)
        object.__setattr__(self, "magnitude_db", check_values("magnitude_db", self.magnitude_db, f.size))
        object.__setattr__(self, "phase_deg", check_values("phase_deg", self.phase_deg, f.size))
        if self.coherence is not None:
            c = check_values("coherence", self.coherence, f.size)
            if np.any((c < 0) | (c > 1)):
                raise ValueError("coherence must lie in [0, 1]")
            object.__setattr__(self, "coherence", c)
        object.__setattr__(self, "metadata", _check_metadata(self.metadata))

    @classmethod
    def from_complex(cls, f: ArrayLike, H: ArrayLike, coherence: ArrayLike | None = None, *,
                     name: str = "", metadata: Mapping[str, str] | None = None,
                     unwrap: bool = False, drop_nonfinite: bool = False) -> "MeasuredFRF":
        """Build from a complex response (e.g. a SISO :class:`~feeddrive.analysis.estimation.FRFEstimate`).

        ``unwrap`` stores the unwrapped phase; ``drop_nonfinite`` drops points where ``H`` (or
        the coherence) is not finite or ``H == 0`` (e.g. the DC bin of an estimate).
        """
        f = np.asarray(f, float)
        H = np.asarray(H, complex)
        c = None if coherence is None else np.asarray(coherence, float)
        if H.shape != f.shape or (c is not None and c.shape != f.shape):
            raise ValueError(f"H and coherence must have the shape of f {f.shape}, got "
                             f"{H.shape} and {None if c is None else c.shape}")
        if drop_nonfinite:
            ok = np.isfinite(H) & (H != 0)
            if c is not None:
                ok &= np.isfinite(c)
            f, H, c = f[ok], H[ok], (None if c is None else c[ok])
        ph = np.angle(H)
        if unwrap:
            ph = unwrap_finite(ph)
        with np.errstate(divide="ignore"):
            mag = 20.0 * np.log10(np.abs(H))
        return cls(f, mag, np.degrees(ph), c, name, metadata or {})

    @property
    def H(self) -> np.ndarray:
        """Complex response ``10**(magnitude_db/20) exp(j phase)``."""
        return 10.0 ** (self.magnitude_db / 20.0) * np.exp(1j * np.radians(self.phase_deg))

    def __iter__(self) -> Iterator[np.ndarray]:
        return iter((self.f, self.H))

    def __len__(self) -> int:
        return self.f.size


@dataclass(frozen=True, eq=False)
class MeasuredTrace:
    """A measured time trace: a time axis and named signals.

    Attributes
    ----------
    t : ndarray (n,)
        Times, s, strictly increasing.
    signals : dict of str -> ndarray (n,)
        Signals by column name (in file order), SI units as the names say.
    name : str
        A label (the file name when read).
    metadata : dict
        ``key: value`` comments of the file.
    """
    t: np.ndarray
    signals: Mapping[str, np.ndarray]
    name: str = ""
    metadata: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self):
        t = check_axis(TIME_COLUMN, self.t)
        sig = {}
        for k, v in dict(self.signals).items():
            key = str(k).strip().lower()
            if not _NAME.match(key) or key == TIME_COLUMN:
                raise ValueError(f"signal name {k!r} must be an identifier other than "
                                 f"{TIME_COLUMN!r}")
            if key in sig:
                raise ValueError(f"duplicate signal name {key!r}")
            sig[key] = check_values(key, v, t.size)
        if not sig:
            raise ValueError("a trace needs at least one signal besides time_s")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "signals", sig)
        object.__setattr__(self, "metadata", _check_metadata(self.metadata))

    @property
    def names(self) -> list[str]:
        """Signal names in order."""
        return list(self.signals)

    def __getitem__(self, name: str) -> np.ndarray:
        key = name.strip().lower()
        if key == TIME_COLUMN:
            return self.t
        try:
            return self.signals[key]
        except KeyError:
            raise KeyError(f"trace {self.name or '<unnamed>'} has no signal {name!r}; "
                           f"signals: {', '.join(self.signals)}") from None

    def __len__(self) -> int:
        return self.t.size


# ------------------------------------------------------------------------ parsing ---
def _err(path, line, msg) -> MeasurementFileError:
    where = f"{path}" if line is None else f"{path}: line {line}"
    return MeasurementFileError(f"{where}: {msg}")


def _read_table(path, *, kind: str, axis: str, required: Sequence[str]):
    """Parse a CSV file: returns columns {name: ndarray}, line numbers, metadata."""
    from .._util.atomicio import read_small_text

    path = Path(path)
    try:  # a regular file of at most MAX_MEASUREMENT_FILE_BYTES, UTF-8 (the one reader of input files)
        text = read_small_text(path, MAX_MEASUREMENT_FILE_BYTES, "measured-data file")
    except ValueError as exc:
        raise MeasurementFileError(f"{path}: {exc}") from None
    metadata: dict[str, str] = {}
    header = None
    sep = ","
    rows: list[tuple[int, list[str]]] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            m = _META.match(line)
            if m:
                metadata[m.group(1)] = m.group(2)
            continue
        if header is None:
            sep = ";" if ";" in line else ","
            header = [h.strip().strip('"').strip().lower() for h in line.split(sep)]
            header_line = lineno
            for i, h in enumerate(header):
                if not h:
                    raise _err(path, lineno, f"header column {i + 1} has no name (header: {line!r})")
                if header.index(h) != i:
                    raise _err(path, lineno, f"column {h!r} appears twice in the header")
            continue
        fields = [v.strip().strip('"').strip() for v in line.split(sep)]
        if len(fields) != len(header):
            raise _err(path, lineno, f"{len(fields)} fields with separator {sep!r}, the header "
                       f"has {len(header)} ({', '.join(header)})")
        rows.append((lineno, fields))
    if header is None:
        raise _err(path, None, f"empty file: no header line (expected a {kind} header with "
                   f"columns {', '.join(required)})")
    missing = [c for c in required if c not in header]
    if missing:
        raise _err(path, header_line, f"missing column(s) {', '.join(map(repr, missing))}; "
                   f"header has {', '.join(header)}; expected {', '.join(required)}")
    if not rows:
        raise _err(path, None, f"no data lines after the header (line {header_line})")
    data = np.empty((len(rows), len(header)))
    for r, (lineno, fields) in enumerate(rows):
        for c, v in enumerate(fields):
            data[r, c] = _parse_number(path, lineno, header[c], v, sep)
    lines = np.array([ln for ln, _ in rows])
    cols = {h: data[:, i] for i, h in enumerate(header)}
    x = cols[axis] if axis is not None else np.arange(len(rows), dtype=float)
    bad = np.nonzero(np.diff(x) <= 0)[0]
    if bad.size:
        k = int(bad[0])
        raise _err(path, lines[k + 1], f"column {axis!r}: {float(x[k + 1])!r} does not increase "
                   f"(previous value {float(x[k])!r} on line {lines[k]}); expected strictly "
                   f"increasing")
    return cols, header, lines, metadata


def _parse_number(path, lineno, column, v, sep) -> float:
    if v == "":
        raise _err(path, lineno, f"column {column!r}: empty value; expected a number")
    try:
        x = float(v)
    except ValueError:
        hint = ""
        if re.fullmatch(r"[+-]?\d+,\d*([eE][+-]?\d+)?", v):
            hint = " (decimal comma? use a decimal point)"
        raise _err(path, lineno, f"column {column!r}: {v!r} is not a number{hint}") from None
    if not math.isfinite(x):
        raise _err(path, lineno, f"column {column!r}: {v!r} is not a finite number (NaN/inf)")
    return x


def read_frf_csv(path: str | os.PathLike) -> MeasuredFRF:
    """Read a measured FRF file (format: module docstring).

    Returns
    -------
    MeasuredFRF
        ``name`` is the file name; unknown columns are ignored.

    Raises
    ------
    MeasurementFileError
        Naming file, line and column, for any malformed content.
    """
    cols, header, lines, metadata = _read_table(path, kind="FRF", axis="frequency_hz",
                                                required=FRF_COLUMNS)
    f = cols["frequency_hz"]
    if f[0] < 0:
        raise _err(path, lines[0], f"column 'frequency_hz': {float(f[0])!r} < 0; expected >= 0 Hz")
    coh = cols.get("coherence")
    if coh is not None:
        bad = np.nonzero((coh < 0) | (coh > 1))[0]
        if bad.size:
            k = int(bad[0])
            raise _err(path, lines[k], f"column 'coherence': {float(coh[k])!r} outside [0, 1]")
    return MeasuredFRF(f, cols["magnitude_db"], cols["phase_deg"], coh, Path(path).name, metadata)


def read_columns_csv(path: str | os.PathLike, required: Sequence[str], kind: str = "table"):
    """Read a CSV of numeric columns in this module's format, the rows in any order.

    Returns ``(columns, line_numbers, metadata)``: ``{name: ndarray}`` of every column, the file's
    line number of each row, the ``# key: value`` comments. Raises :class:`MeasurementFileError`
    naming the file, the line and the column (missing ``required`` columns, non-numbers, NaN/inf).
    """
    cols, _, lines, metadata = _read_table(path, kind=kind, axis=None, required=tuple(required))
    return cols, lines, metadata


def read_trace_csv(path: str | os.PathLike, columns: Sequence[str] | None = None) -> MeasuredTrace:
    """Read a measured time trace file (format: module docstring).

    Parameters
    ----------
    path : path-like
    columns : sequence of str, optional
        Signal columns that must be present (besides ``time_s``).

    Returns
    -------
    MeasuredTrace
        All columns but ``time_s`` as signals, in file order.
    """
    req = [TIME_COLUMN] + [c.strip().lower() for c in (columns or [])]
    cols, header, lines, metadata = _read_table(path, kind="trace", axis=TIME_COLUMN, required=req)
    sig = {h: cols[h] for h in header if h != TIME_COLUMN}
    if not sig:
        raise _err(path, None, f"no signal column besides {TIME_COLUMN!r}; expected e.g. "
                   f"position_m or position_rad")
    for h in sig:
        if not _NAME.match(h):
            raise _err(path, None, f"column name {h!r} is not an identifier (letters, digits, _)")
    return MeasuredTrace(cols[TIME_COLUMN], sig, Path(path).name, metadata)


def _fmt(x: float) -> str:
    return repr(float(x))          # shortest repr that round-trips exactly


def _check_sep(sep: str) -> str:
    if sep not in (",", ";"):
        raise ValueError(f"sep must be ',' or ';', got {sep!r}")
    return sep


def _meta_lines(metadata: Mapping[str, str]) -> list[str]:
    return [f"# {k}: {v}" for k, v in _check_metadata(metadata).items()]


def write_frf_csv(path: str | os.PathLike, frf: MeasuredFRF, *, sep: str = ",") -> Path:
    """Write a :class:`MeasuredFRF` atomically in the FRF file format; returns the path.

    Values are written with Python's shortest round-tripping float representation, so reading
    the file back gives identical arrays and metadata.
    """
    sep = _check_sep(sep)
    names = list(FRF_COLUMNS) + (["coherence"] if frf.coherence is not None else [])
    arrays = [frf.f, frf.magnitude_db, frf.phase_deg] + (
        [frf.coherence] if frf.coherence is not None else [])
    out = ["# feeddrive measured FRF (frequency in Hz, magnitude in dB, phase in deg)"]
    out += _meta_lines(frf.metadata)
    out.append(sep.join(names))
    out += [sep.join(_fmt(a[i]) for a in arrays) for i in range(frf.f.size)]
    return atomic_write_text(path, "\n".join(out) + "\n")


def write_trace_csv(path: str | os.PathLike, trace: MeasuredTrace, *, sep: str = ",") -> Path:
    """Write a :class:`MeasuredTrace` atomically in the trace file format; returns the path."""
    sep = _check_sep(sep)
    names = [TIME_COLUMN] + trace.names
    arrays = [trace.t] + [trace.signals[n] for n in trace.names]
    out = ["# feeddrive measured time trace (time in s, signals in the units of their names)"]
    out += _meta_lines(trace.metadata)
    out.append(sep.join(names))
    out += [sep.join(_fmt(a[i]) for a in arrays) for i in range(trace.t.size)]
    return atomic_write_text(path, "\n".join(out) + "\n")


# ------------------------------------------------------------------------ deviations ---


# ------------------------------------------------------------------------ overlays ---


