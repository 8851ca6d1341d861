"""Results of a parameter study: one :class:`CaseResult` per case, the :class:`StudyTable` of all
cases, the :class:`RunInfo` of a run and the on-disk :class:`CaseCache` that makes an interrupted
study resume where it stopped.

The table is ordered by case index, whatever executor ran the cases and in whatever order they
finished; run-dependent data (timing, whether a case came from the cache) stays in the
:class:`CaseResult` objects and out of :attr:`StudyTable.rows` and the CSV, so that two runs of the
same study give equal tables.
"""
from __future__ import annotations

import csv
import functools
import hashlib
import inspect
import io
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import numpy as np

from .._util.atomicio import atomic_write_text, json_text
from .._util.cache import cache_dir, read_cache_json, reject_entry, stable_hash, write_cache_json
from .._util.undefined import Undefined
from .timing import time_split

__all__ = ["CaseResult", "StudyTable", "RunInfo", "StudyResult", "CaseCache", "case_key",
           "encode_metrics", "decode_metrics", "undefined_reasons", "TABLE_COLUMNS"]


# ------------------------------------------------------------------------------ cases ---
@dataclass(frozen=True)
class CaseResult:
    """The outcome of one case.

    Attributes
    ----------
    index : int
        Position of the case in the study (0-based).
    parameters : dict
        The varied values of this case, dotted key -> value.
    status : str
        ``"ok"`` or ``"failed"``.
    metrics : dict
        Metric name -> float (empty for a failed case); a metric without a value is a
        :class:`~feeddrive._util.undefined.Undefined` (NaN or inf with its reason).
    error_type, error_message : str
        Exception type name and message of a failed case (empty when ok).
    seconds : float
        Computing time of the case (of the original computation for a cached case).
    cached : bool
        The result was read from the case cache instead of being computed in this run.
    key : str
        The cache key of the case.
    traceback : str
        Formatted traceback of a failed case (empty when ok).
    timing : dict
        Where the case's time went: CPU and wall seconds per phase (set-up, simulation,
        metrics), the worker and the how-manieth case of it this was, what it built
        (:attr:`feeddrive.parameter_study.tasks.CaseOutcome.timing`; of the original computation
        for a cached case; empty when unknown).
    """
    index: int
    parameters: Mapping[str, Any]
    status: str
    metrics: Mapping[str, float] = field(default_factory=dict)
    error_type: str = ""
    error_message: str = ""
    seconds: float = 0.0
    cached: bool = False
    key: str = ""
    traceback: str = ""
    timing: Mapping[str, Any] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def error(self) -> str:
        """``"Type: message"`` of a failed case, else ``""``."""
        return f"{self.error_type}: {self.error_message}" if self.error_type else ""


# ------------------------------------------------------------------------------ table ---
def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)


def _metric_value(v: Any) -> float:
    return v if isinstance(v, Undefined) else float(v)


#: Columns of every study table besides the varied keys and the metrics.
TABLE_COLUMNS = ("case", "status", "error")


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


class StudyTable:
    """The metrics of every case of a study, in case order.

    Parameters
    ----------
    parameters : sequence of str
        The varied (dotted) keys, in declaration order.
    cases : sequence of CaseResult
        Any order; the table sorts them by index.

    Notes
    -----
    Metric names never share a column name (``case``, ``status``, ``error``, a varied key): such a
    metric is refused when the case runs (the case fails), and a table built from such cases raises
    ``ValueError``.

    ``table[name]`` is a float array of a parameter or metric column (NaN where a case failed or a
    value is not numeric); ``x, y = table.xy(param, metric)`` gives the two columns of the
    successful cases, sorted by ``x``. Iterating gives the rows (dicts).
    """

    def __init__(self, parameters: Sequence[str], cases: Sequence[CaseResult]):
        self.parameters: tuple[str, ...] = tuple(parameters)
        self.cases: tuple[CaseResult, ...] = tuple(sorted(cases, key=lambda c: c.index))
        names: dict[str, None] = {}
        for c in self.cases:
            for m in c.metrics:
                names.setdefault(m, None)
        self.metrics: tuple[str, ...] = tuple(names)
        clash = [m for m in self.metrics if m in TABLE_COLUMNS or m in self.parameters]
        if clash:
            raise ValueError(f"StudyTable: metric {clash[0]!r} has the name of a table column; metric names "
                             f"must differ from {', '.join((*TABLE_COLUMNS, *self.parameters))}")

    # -- views -------------------------------------------------------------------------------
    @property
    def columns(self) -> tuple[str, ...]:
        """``case``, the parameters, ``status``, the metrics, ``error``."""
        return ("case", *self.parameters, "status", *self.metrics, "error")

    @property
    def rows(self) -> tuple[dict[str, Any], ...]:
        """One dict per case with the keys of :attr:`columns` (metrics NaN for a failed case;
        :class:`~feeddrive._util.undefined.Undefined` where a metric has no value)."""
        out = []
        for c in self.cases:
            row: dict[str, Any] = {"case": c.index}
            row.update({p: c.parameters.get(p) for p in self.parameters})
            row["status"] = c.status
            row.update({m: _metric_value(c.metrics.get(m, math.nan)) for m in self.metrics})
            row["error"] = c.error
            out.append(row)
        return tuple(out)

    @property
    def failed(self) -> tuple[CaseResult, ...]:
        return tuple(c for c in self.cases if not c.ok)

    @property
    def succeeded(self) -> tuple[CaseResult, ...]:
        return tuple(c for c in self.cases if c.ok)

    def varied(self) -> tuple[str, ...]:
        """The parameters that take more than one value in the table."""
        return tuple(p for p in self.parameters
                     if len({json.dumps(c.parameters.get(p), sort_keys=True, default=repr) for c in self.cases}) > 1)

    def __len__(self) -> int:
        return len(self.cases)

    def __iter__(self) -> Iterator[dict[str, Any]]:
        return iter(self.rows)

    def __getitem__(self, name: str) -> np.ndarray:
        if name in self.metrics:
            return np.array([float(c.metrics.get(name, math.nan)) for c in self.cases])
        if name in self.parameters or name == "case":
            vals = [c.index if name == "case" else c.parameters.get(name) for c in self.cases]
            return np.array([float(v) if _is_number(v) else math.nan for v in vals])
        raise KeyError(f"no column {name!r}; parameters: {', '.join(self.parameters) or '(none)'}; "
                       f"metrics: {', '.join(self.metrics) or '(none)'}")

    def xy(self, over: str, metric: str, where: Sequence[bool] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(x, y)``: parameter ``over`` and ``metric`` of the successful cases, sorted by ``x``.

        ``where`` (one bool per row) selects a subset of the cases.
        """
        x, y = self[over], self[metric]
        ok = np.array([c.ok for c in self.cases], dtype=bool) & np.isfinite(x)
        if where is not None:
            ok &= np.asarray(where, dtype=bool)
        order = np.argsort(x[ok], kind="stable")
        return x[ok][order], y[ok][order]

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, StudyTable):
            return NotImplemented
        return self.columns == other.columns and _rows_equal(self.rows, other.rows)

    def __repr__(self) -> str:
        return (f"StudyTable({len(self)} cases, {len(self.failed)} failed; parameters: "
                f"{', '.join(self.parameters) or '-'}; metrics: {', '.join(self.metrics) or '-'})")

    # -- output ------------------------------------------------------------------------------
    def to_csv(self, path: str | os.PathLike | None = None) -> str:
        """The table as CSV text (floats with full precision); written atomically to ``path`` if given."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(self.columns)
        for row in self.rows:
            w.writerow([_csv_value(row[c]) for c in self.columns])
        text = buf.getvalue()
        if path is not None:
            atomic_write_text(path, text)
        return text

    def to_markdown(self, digits: int = 6) -> str:
        """The table as a GitHub markdown table (numbers to ``digits`` significant digits)."""
        cols = self.columns if self.failed else tuple(c for c in self.columns if c != "error")

        def cell(v: Any) -> str:
            if isinstance(v, Undefined):
                return "undefined"
            if isinstance(v, float):
                return "" if math.isnan(v) else f"{v:.{digits}g}"
            return str(v).replace("|", "\\|").replace("\n", " ")
        lines = ["| " + " | ".join(f"`{c}`" if "." in c else c for c in cols) + " |",
                 "|" + "|".join("---:" if c not in ("status", "error") else ":---" for c in cols) + "|"]
        lines += ["| " + " | ".join(cell(r[c]) for c in cols) + " |" for r in self.rows]
        return "\n".join(lines)

    def plot(self, metric: str | None = None, over: str | None = None, by: str | None = None, ax=None,
             fmt: str = "o-", **kwargs):
        """Plot ``metric`` over the parameter ``over``, one line per value of ``by``.

        Parameters
        ----------
        metric : str, optional
            Default: the first metric.
        over : str, optional
            Default: the only varied parameter (an error if there are several).
        by : str, optional
            A second parameter: one line per distinct value.
        ax : matplotlib Axes, optional
        fmt : str
            Matplotlib format string (``"o"``: markers only).
        **kwargs
            Passed to ``Axes.plot``.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from .._util.atomicio import new_figure

        if not self.metrics:
            raise ValueError("StudyTable.plot: no metrics to plot (all cases failed?)")
        metric = metric or self.metrics[0]
        if metric not in self.metrics:
            raise ValueError(f"StudyTable.plot: unknown metric {metric!r}; metrics: {', '.join(self.metrics)}")
        if over is None:
            varied = self.varied()
            if len(varied) != 1:
                raise ValueError(f"StudyTable.plot: give over= (varied parameters: {', '.join(varied) or 'none'})")
            over = varied[0]
        if over not in self.parameters:
            raise ValueError(f"StudyTable.plot: unknown parameter {over!r}; parameters: "
                             f"{', '.join(self.parameters) or '(none)'}")
        if ax is None:
            ax = new_figure(False, figsize=(6.0, 4.0), layout="constrained").subplots()
        if by is None:
            x, y = self.xy(over, metric)
            ax.plot(x, y, fmt, **kwargs)
        else:
            if by not in self.parameters:
                raise ValueError(f"StudyTable.plot: unknown parameter by={by!r}")
            labels = [_fmt(c.parameters.get(by)) for c in self.cases]
            for label in dict.fromkeys(labels):
                x, y = self.xy(over, metric, where=[lb == label for lb in labels])
                ax.plot(x, y, fmt, label=f"{by} = {label}", **kwargs)
            ax.legend(fontsize="small")
        ax.set_xlabel(over)
        ax.set_ylabel(metric)
        ax.grid(True, alpha=0.3)
        return ax.figure

    def to_pandas(self):
        """:attr:`rows` as a :class:`pandas.DataFrame` indexed by ``case`` (undefined metrics NaN)."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("StudyTable.to_pandas needs pandas (pip install pandas)") from None
        rows = [{k: (float(v) if isinstance(v, Undefined) else v) for k, v in r.items()} for r in self.rows]
        return pd.DataFrame(rows, columns=list(self.columns)).set_index("case")

    @classmethod
    def from_csv(cls, path: str | os.PathLike) -> "StudyTable":
        """Read a table written by :meth:`to_csv` (values as numbers where they parse); the header
        lines ``# key: value`` of an output folder's CSV are skipped."""
        from .._util.atomicio import read_small_text

        text = read_small_text(path, 256 << 20, "study table")   # the one reader of input files
        reader = csv.reader(line for line in io.StringIO(text, newline="") if not line.startswith("#"))
        header = next(reader)
        rows = list(reader)
        i_status, i_error = header.index("status"), header.index("error")
        params, metrics = header[1:i_status], header[i_status + 1:i_error]
        cases = []
        for r in rows:
            status = r[i_status]
            err = r[i_error]
            etype, _, emsg = err.partition(": ")
            cases.append(CaseResult(
                index=int(r[0]), parameters={p: _parse(v) for p, v in zip(params, r[1:i_status])},
                status=status,
                metrics={m: (float(v) if v != "" else Undefined("no value in the CSV"))
                         for m, v in zip(metrics, r[i_status + 1:i_error])} if status == "ok" else {},
                error_type=etype, error_message=emsg))
        return cls(params, cases)


def _csv_value(v: Any) -> str:
    if isinstance(v, Undefined):
        return ""  # no value; the reason is in summary.json
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, dict)):
        return json.dumps(v)
    return "" if v is None else str(v)


def _parse(text: str) -> Any:
    for conv in (int, float, json.loads):
        try:
            return conv(text)
        except (ValueError, TypeError):
            pass
    return text


def _rows_equal(a: Sequence[dict], b: Sequence[dict]) -> bool:
    if len(a) != len(b):
        return False
    for ra, rb in zip(a, b):
        if ra.keys() != rb.keys():
            return False
        for k in ra:
            va, vb = ra[k], rb[k]
            if isinstance(va, float) and isinstance(vb, float) and math.isnan(va) and math.isnan(vb):
                continue
            if va != vb:
                return False
    return True


# --------------------------------------------------------------------------- run info ---
@dataclass(frozen=True)
class RunInfo:
    """What was run: enough to reproduce it and to hand the result on."""
    title: str
    study: str
    study_function: str
    machine_name: str
    machine_source: str
    machine_digest: str
    machine_file: str
    machine_file_sha256: str
    version: str
    settings: Mapping[str, Any]
    space: Mapping[str, Any]
    executor: str
    started: str
    finished: str
    wall_seconds: float
    n_cases: int
    n_ok: int
    n_failed: int
    n_cached: int
    python: str
    platform: str
    #: where the base machine's lumped design model comes from, its [lumped] overrides named
    #: (:func:`feeddrive.config.design_model.describe`)
    design_model: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {k: (dict(v) if isinstance(v, Mapping) else v) for k, v in self.__dict__.items()}


@dataclass(frozen=True)
class StudyResult:
    """A finished parameter study: the table, what was run and the files written.

    ``table, info = result`` unpacks it.
    """
    table: StudyTable
    info: RunInfo
    out_dir: Path | None = None
    files: Mapping[str, Path] = field(default_factory=dict)

    def __iter__(self):
        return iter((self.table, self.info))

    def summary(self) -> dict[str, Any]:
        """JSON-ready summary: run info, counts, the metrics of every case, failures, files."""
        return {
            "run": self.info.to_dict(),
            "parameters": list(self.table.parameters),
            "metrics": list(self.table.metrics),
            "cases": [{"case": c.index, "parameters": dict(c.parameters), "status": c.status,
                       "metrics": encode_metrics(c.metrics), "undefined": undefined_reasons(c.metrics),
                       "error_type": c.error_type,
                       "error_message": c.error_message, "seconds": c.seconds, "cached": c.cached,
                       "key": c.key, "timing": dict(c.timing)} for c in self.table.cases],
            "timing": time_split(self.table.cases),
            "failed": [{"case": c.index, "error_type": c.error_type, "error_message": c.error_message}
                       for c in self.table.failed],
            "files": {k: str(v) for k, v in self.files.items()},
        }

    def plot(self, ax=None, *, metric: str | None = None, over: str | None = None, by: str | None = None,
             fmt: str = "o-", **kwargs):
        """``metric`` over the parameter ``over``, one line per value of ``by``, into the Axes
        ``ax`` or a new pyplot figure (:meth:`StudyTable.plot`); returns the figure."""
        if isinstance(ax, str):
            raise TypeError(f"StudyResult.plot(ax=None, *, metric=...): give the metric by name, metric={ax!r}")
        return self.table.plot(metric, over=over, by=by, ax=ax, fmt=fmt, **kwargs)

    def to_pandas(self):
        """The table (:meth:`StudyTable.to_pandas`)."""
        return self.table.to_pandas()

    def save(self, out_dir: str | os.PathLike, *, figures: bool = True) -> dict[str, Path]:
        """Write ``cases.csv``, the figures (``fig_<parameter>.png``), ``summary.json`` and
        ``report.md`` into ``out_dir`` (:func:`~feeddrive.parameter_study.report.write_study_outputs`).
        Returns the paths by name."""
        from .report import write_study_outputs

        return write_study_outputs(self, out_dir, figures=figures)


# ------------------------------------------------------------------------------ cache ---
def encode_metrics(metrics: Mapping[str, float]) -> dict[str, float | None]:
    """Metrics for strict JSON: a declared :class:`~feeddrive._util.undefined.Undefined` as ``null``
    (its reason: :func:`undefined_reasons`); any other non-finite value raises ``ValueError``."""
    out: dict[str, float | None] = {}
    for k, v in metrics.items():
        if isinstance(v, Undefined):
            out[k] = None
        elif not math.isfinite(v):
            raise ValueError(f"metric {k!r} is {v!r}: not finite and not declared undefined")
        else:
            out[k] = float(v)
    return out


def undefined_reasons(metrics: Mapping[str, float]) -> dict[str, dict[str, str]]:
    """``{name: {"reason": ..., "value": "nan" | "inf" | "-inf"}}`` of the undefined metrics."""
    return {k: {"reason": v.reason, "value": repr(float(v))} for k, v in metrics.items()
            if isinstance(v, Undefined)}


def decode_metrics(data: Mapping[str, float | None], undefined: Mapping[str, Any] | None = None) -> dict[str, float]:
    """Inverse of :func:`encode_metrics` plus :func:`undefined_reasons`.

    Raises ``ValueError`` for a value that is not a finite number, or ``null`` without a reason.
    """
    undefined = undefined or {}
    out: dict[str, float] = {}
    for k, v in data.items():
        if v is None:
            u = undefined.get(k)
            if not isinstance(u, Mapping) or u.get("value") not in ("nan", "inf", "-inf"):
                raise ValueError(f"metric {k!r} is null without a reason")
            out[k] = Undefined(u.get("reason"), float(u["value"]))
        elif isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ValueError(f"metric {k!r} is {v!r}; expected a finite number")
        else:
            out[k] = float(v)
    return out


def case_key(*, machine_digest: str, study: str, settings: Mapping[str, Any], version: str,
             code: str = "") -> str:
    """Cache key of a case: a hash of the machine digest, study name, settings, package version and
    the digest of the code that computes it (:func:`study_code_digest`)."""
    return stable_hash({"machine": machine_digest, "study": study, "settings": settings, "version": version,
                        "code": code}, length=32)


@functools.lru_cache(maxsize=None)
def _package_sources_digest(root: str) -> str:
    base = Path(root)
    files = sorted(p for p in base.glob("*.py"))
    for sub in sorted(d for d in base.iterdir() if (d / "__init__.py").is_file() and d.name != "tests"):
        files.extend(sorted(sub.rglob("*.py")))
    h = hashlib.sha256()
    for f in files:
        h.update(str(f.relative_to(base)).encode())
        h.update(hashlib.sha256(f.read_bytes()).digest())
    return h.hexdigest()


def study_code_digest(func) -> str:
    """Digest of the code a study function runs: every source file of the installed package and
    the file the function is defined in (also when it is a study module outside the package).

    A change to any of them, a changed default of the study function included, gives new case
    keys, so a cached case is never returned for code that would now compute something else. The
    package's part is hashed once per process (about 150 files, a few milliseconds); an edit to
    a source file during a running process is seen by the next process.
    """
    root = Path(__file__).resolve().parents[1]
    parts = [_package_sources_digest(str(root))]
    try:
        src = inspect.getsourcefile(func)
    except TypeError:  # a builtin or a C function: nothing of its own to hash
        src = None
    if src and Path(src).is_file():
        parts.append(hashlib.sha256(Path(src).read_bytes()).hexdigest())
    return hashlib.sha256("".join(parts).encode()).hexdigest()[:32]


class CaseCache:
    """Finished cases as small JSON files ``<key>.json`` in one folder, written atomically.

    Parameters
    ----------
    folder : path, optional
        Default: ``cache_dir("study_cases")`` (``$FEEDDRIVE_CACHE/study_cases``).

    Only successful cases are stored (metrics in the order the study function returned them,
    undefined ones as ``null`` with their reasons); a failed case is computed again on the next
    run. Every entry is sealed with its key and the digest of its content
    (:func:`feeddrive._util.cache.write_cache_json`): a file that cannot be read, is sealed for
    another key or by none, whose content does not match its digest (a value edited by hand) or
    that holds values that are not finite numbers counts as missing (with a
    :class:`~feeddrive._util.cache.CacheWarning` naming it). Entries are private to the user
    (``0600``); a cache that cannot be written is a warning, and the study goes on.
    """

    def __init__(self, folder: str | os.PathLike | None = None):
        self.folder = Path(folder) if folder is not None else cache_dir("study_cases")
        try:
            self.folder.mkdir(mode=0o700, parents=True, exist_ok=True)
        except OSError:
            pass  # a cache that cannot be written: every store warns, nothing is found

    def path(self, key: str) -> Path:
        return self.folder / f"{key}.json"

    def load(self, key: str) -> dict[str, Any] | None:
        """The stored record of ``key`` (with decoded ``metrics``), or None."""
        path = self.path(key)
        rec = read_cache_json(path, key)
        if rec is None:
            return None
        try:
            if not isinstance(rec, dict) or rec.get("key") != key or not isinstance(rec.get("metrics"), dict):
                raise ValueError(f"not a case record for key {key}")
            rec["metrics"] = decode_metrics(rec["metrics"], rec.get("undefined"))
            return rec
        except (ValueError, TypeError, AttributeError) as exc:
            reject_entry(path, str(exc))
            return None

    def store(self, key: str, record: Mapping[str, Any]) -> Path | None:
        """Write ``record`` (``metrics`` are encoded for strict JSON) as the sealed entry of
        ``key``, atomically, mode ``0600``; None when the cache cannot be written (a warning)."""
        rec = dict(record)
        rec["key"] = key
        metrics = rec.get("metrics", {})
        rec["metrics"] = encode_metrics(metrics)
        rec["undefined"] = undefined_reasons(metrics)
        return write_cache_json(self.path(key), rec, key, indent=1)

    def reject(self, key: str, reason: str) -> None:
        """Report the stored record of ``key`` as unusable (the case is computed again)."""
        reject_entry(self.path(key), reason)

    def __contains__(self, key: str) -> bool:
        return self.load(key) is not None

    def __repr__(self) -> str:
        return f"CaseCache({str(self.folder)!r})"
