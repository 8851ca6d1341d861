"""Results of the FRF study: one frequency response (:class:`FRF`), the FRFs of one axis
(:class:`AxisFRFs`) and of the whole study (:class:`FRFStudyResult`), their scalar metrics
(:func:`frf_metrics`: bandwidths, peaks, margins, plant resonances) and their Bode figure
(:func:`frf_figure`). :mod:`.linearised` and :mod:`.measurement` compute the FRFs from the machine,
:mod:`.report` writes the study's files.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Iterator, Mapping

import numpy as np

from ...config.pose import Pose
from ..._util.undefined import Undefined
from ..._util.deprecation import renamed

__all__ = ["FRF", "AxisFRFs", "FRFStudyResult", "KINDS", "METHODS", "DEFAULT_POSE", "TITLES", "UNITS",
           "frf_metrics", "frf_figure"]

#: the three FRFs of an axis (paper Fig. 3 a, b, c)
KINDS = ("plant", "speed_closed", "position_closed")
METHODS = ("linearised", "simulated")
DEFAULT_POSE = Pose(y=0.0, a_deg=90.0)
TITLES = {"plant": "speed-controlled plant", "speed_closed": "closed speed loop",
           "position_closed": "closed position loop"}
UNITS = {"plant": "rad/s per N m", "speed_closed": "1", "position_closed": "1"}

# ------------------------------------------------------------------------------ results ---
@dataclass(frozen=True, eq=False)
class FRF:
    """One frequency response (unpacks as ``f, H = frf``).

    Attributes
    ----------
    f : ndarray (n,)
        Frequencies, Hz.
    H : ndarray complex (n,)
        Response (``unit``).
    kind : str
        One of :data:`KINDS`.
    method : str
        ``"linearised"``, ``"simulated"`` or ``"measured"``.
    unit : str
    coherence : ndarray (n,) or None
        Of a simulated (or measured) estimate.
    label : str
    nyquist_hz : float or None
        The Nyquist frequency of the sampled loop the FRF measures (the speed cycle's for the
        plant and the speed loop, the position cycle's for the position loop), Hz: above it a
        sampled loop has no response of its own (it repeats), so margins, peaks and bandwidths
        are computed below it (:func:`frf_metrics`), whatever the grid. None: not known.
    asymptote_source : LowFrequencyAsymptote, callable or None
        The low-frequency asymptote of the transfer function, or a callable that computes it when
        :attr:`asymptote` is first read (the many FRFs of a model fit need none).
    unstable_poles_source : int, callable or None
        Of an open loop: its number of unstable poles (:attr:`unstable_poles`), or a callable that
        computes it from the model when first read.
    """
    f: np.ndarray
    H: np.ndarray
    kind: str
    method: str
    unit: str = ""
    coherence: np.ndarray | None = None
    label: str = ""
    nyquist_hz: float | None = None
    asymptote_source: Any = field(default=None, repr=False)
    unstable_poles_source: Any = field(default=None, repr=False)

    @property
    def asymptote(self):
        """The low-frequency asymptote of the transfer function
        (:class:`~feeddrive.analysis.asymptote.LowFrequencyAsymptote`), the reference of the
        bandwidth and the relative peak (:func:`frf_metrics`): of a linearised closed loop from its
        model, of a simulated one from the linearised model of the same machine at the same pose.
        None: fitted to the FRF's own lowest lines when a metric needs it (a measured FRF)."""
        return self._computed("asymptote_source")

    @property
    def unstable_poles(self) -> int | None:
        """Of an open loop: the number of its poles outside the stability region (a complex pair
        counting twice), the ``unstable_poles`` of its Nyquist criterion
        (:func:`feeddrive.analysis.metrics.stability_margins`), computed from the model when first
        read (:func:`~.loop_poles.open_loop_unstable_poles`); None: not known (a measured FRF, or one
        pickled before it was read)."""
        n = self._computed("unstable_poles_source")
        return None if n is None else int(n)

    def _computed(self, name: str):
        """The field ``name``; where it holds a callable, its value, computed when first read and
        kept in its place."""
        v = getattr(self, name)
        if callable(v):
            v = v()
            object.__setattr__(self, name, v)
        return v

    def __getstate__(self) -> dict:
        # pickled with its asymptote computed (a callable of a model does not travel); the count of
        # an open loop's unstable poles only if it was read (it costs a model evaluation)
        n = self.unstable_poles_source
        return dict(self.__dict__, asymptote_source=self.asymptote,
                    unstable_poles_source=None if callable(n) else n)

    def __iter__(self) -> Iterator[np.ndarray]:
        return iter((self.f, self.H))

    def __len__(self) -> int:
        return self.f.size

    def magnitude_db(self) -> np.ndarray:
        """``20 log10 |H|``, dB."""
        with np.errstate(divide="ignore"):
            return 20.0 * np.log10(np.abs(self.H))

    def phase_deg(self, unwrap: bool = True) -> np.ndarray:
        """Phase, deg (unwrapped along frequency over the finite points by default,
        :func:`feeddrive.analysis.phase.unwrap_finite`)."""
        from ...analysis.phase import unwrap_finite

        ph = np.angle(self.H)
        return np.degrees(unwrap_finite(ph) if unwrap else ph)

    def valid(self, coherence_min: float | None = None) -> np.ndarray:
        """Boolean mask: finite, nonzero, f > 0 and (if given and known) coherence > ``coherence_min``."""
        m = (self.f > 0) & np.isfinite(self.H) & (self.H != 0)
        if coherence_min is not None and self.coherence is not None:
            m &= np.nan_to_num(self.coherence) > coherence_min
        return m

    def draw(self, axes, **kwargs) -> None:
        """Draw the Bode plot (magnitude dB over phase deg, log frequency) into two axes;
        ``kwargs`` go to ``Axes.semilogx``."""
        m = self.valid()
        kw = {"label": self.label or self.method} | kwargs
        axes[0].semilogx(self.f[m], self.magnitude_db()[m], **kw)
        kw.pop("label")
        axes[1].semilogx(self.f[m], self.phase_deg()[m], **kw)
        axes[0].set_ylabel("magnitude in dB")
        axes[1].set_ylabel("phase in deg")
        axes[1].set_xlabel("frequency in Hz")

    def plot(self, ax=None, **kwargs):
        """Bode plot (magnitude dB over phase deg, log frequency).

        Parameters
        ----------
        ax : two matplotlib Axes, optional
            Magnitude and phase; None: a new pyplot figure.
        **kwargs
            Passed to ``Axes.semilogx``.

        Returns
        -------
        matplotlib.figure.Figure
        """
        axes = _axes(ax, (2,), figsize=(5, 5))
        self.draw(axes, **kwargs)
        axes[0].set_title(TITLES.get(self.kind, self.kind), fontsize=10)
        return axes[0].figure

    def summary(self) -> dict[str, Any]:
        """JSON-ready: kind, method, unit, the frequency lines and the largest magnitude."""
        m = self.valid()
        out: dict[str, Any] = {"kind": self.kind, "method": self.method, "unit": self.unit, "label": self.label,
                               "n_lines": int(self.f.size),
                               "asymptote": None if self.asymptote is None else self.asymptote.as_dict()}
        if m.any():
            db = self.magnitude_db()[m]
            k = int(np.argmax(db))
            out.update(f_min_hz=float(self.f[m][0]), f_max_hz=float(self.f[m][-1]), peak_db=float(db[k]),
                       peak_hz=float(self.f[m][k]))
        return out

    def columns(self) -> dict[str, np.ndarray]:
        """The lines as columns: ``frequency_hz``, ``magnitude_db``, ``phase_deg`` (unwrapped),
        ``coherence`` (NaN without one)."""
        coh = self.coherence if self.coherence is not None else np.full(self.f.size, np.nan)
        return {"frequency_hz": self.f, "magnitude_db": self.magnitude_db(), "phase_deg": self.phase_deg(),
                "coherence": coh}

    def to_pandas(self):
        """:meth:`columns` as a :class:`pandas.DataFrame` indexed by frequency (Hz)."""
        pd = _pandas("FRF.to_pandas")
        cols = self.columns()
        return pd.DataFrame(cols, index=pd.Index(cols.pop("frequency_hz"), name="frequency_hz"))

    def save(self, out_dir: str | os.PathLike) -> dict[str, Path]:
        """Write ``frf_<kind>_<method>.csv`` (:meth:`columns`) and ``frf_<kind>_<method>.png``
        (:meth:`plot`) into ``out_dir``. Returns the paths by name."""
        from ..._util.atomicio import atomic_save_figure, atomic_write_text, new_figure
        from ..._util.output_folder import write_output_folder

        stem = f"frf_{self.kind}_{self.method}"
        fig = new_figure(True, figsize=(5, 5), layout="constrained")
        self.plot(fig.subplots(2, 1, sharex=True))

        def write(out: Path) -> dict[str, Path]:
            from .report import csv_text

            return {f"{stem}.csv": atomic_write_text(out / f"{stem}.csv", csv_text(self.columns())),
                    f"{stem}.png": atomic_save_figure(fig, out / f"{stem}.png")}
        return write_output_folder(out_dir, write, facts={"kind": self.kind, "method": self.method, "unit": self.unit})


def _pandas(what: str):
    try:
        import pandas as pd
    except ImportError:
        raise ImportError(f"{what} needs pandas (pip install pandas)") from None
    return pd


def _axes(ax, shape: tuple[int, ...], **figure_kw) -> np.ndarray:
    """``ax`` as an array of ``shape`` (a ValueError naming the count otherwise), or the axes of a
    new pyplot figure of that grid."""
    if ax is None:
        from ..._util.atomicio import new_figure

        fig = new_figure(False, layout="constrained", **figure_kw)
        grid = fig.subplots(*shape, sharex="col" if len(shape) == 2 else True)
        return np.asarray(grid).reshape(shape)
    axes = np.asarray(ax, dtype=object)
    if axes.size != int(np.prod(shape)):
        raise ValueError(f"ax: expected {int(np.prod(shape))} axes, got {axes.size}")
    return axes.reshape(shape)


@dataclass(frozen=True, eq=False)
class AxisFRFs:
    """The three FRFs of one axis at one pose by one method, and the open loops for the margins.

    Attributes
    ----------
    axis : str
        "Y" or "A".
    pose : Pose
    model : str
        The model kind, "rigid" or "flexible" (``variant``: its former name, deprecated).
    method : str
        "linearised" or "simulated".
    plant, speed_closed, position_closed : FRF
    speed_open, position_open : FRF
        ``L_n`` and ``L_p`` of the module docstring.
    measured_drive : str
        The drive whose signals are the FRFs' outputs (the guide drive).
    excited : dict
        kind -> tuple of excited drives.
    wall_seconds : float
        Computing time.
    """
    axis: str
    pose: Pose
    model: str
    variant = renamed("model")
    method: str
    plant: FRF
    speed_closed: FRF
    position_closed: FRF
    speed_open: FRF
    position_open: FRF
    measured_drive: str
    excited: Mapping[str, tuple] = field(default_factory=dict)
    wall_seconds: float = 0.0

    def __iter__(self) -> Iterator[FRF]:
        return iter((self.plant, self.speed_closed, self.position_closed))

    def __getitem__(self, kind: str) -> FRF:
        if kind not in KINDS + ("speed_open", "position_open"):
            raise KeyError(f"unknown FRF {kind!r}; expected one of {', '.join(KINDS)}, speed_open, position_open")
        return getattr(self, kind)

    def metrics(self, **kw) -> dict[str, float]:
        """See :func:`frf_metrics`."""
        return frf_metrics(self, **kw)

    def plot(self, ax=None, **kwargs):
        """Three-column Bode plot: plant, closed speed loop, closed position loop.

        Parameters
        ----------
        ax : (2, 3) matplotlib Axes, optional
            Magnitude row over phase row; None: a new pyplot figure.
        **kwargs
            Passed to ``Axes.semilogx``.

        Returns
        -------
        matplotlib.figure.Figure
        """
        axes = _axes(ax, (2, 3), figsize=(13, 6))
        for c, frf in enumerate(self):
            frf.draw(axes[:, c], **kwargs)
            axes[0, c].set_title(f"{self.axis}: {TITLES[frf.kind]}")
        return axes[0, 0].figure

    def summary(self) -> dict[str, Any]:
        """JSON-ready: axis, pose, model kind, method, the measured and excited drives and the
        :func:`frf_metrics` (bandwidths, peaks, margins, plant resonances)."""
        return {"axis": self.axis, "pose": {"Y_m": self.pose.y, "A_deg": self.pose.a_deg}, "model": self.model,
                "method": self.method, "measured_drive": self.measured_drive,
                "excited": {k: list(v) for k, v in self.excited.items()}, "metrics": self.metrics(),
                "wall_seconds": self.wall_seconds}

    def facts(self) -> dict[str, str]:
        """What the FRFs are of: axis, pose, model kind, method (the header of their files)."""
        return {"axis": self.axis, "pose": self.pose.label(), "model": self.model, "method": self.method}

    def columns(self) -> dict[str, np.ndarray]:
        """All five FRFs (the three of paper Fig. 3 and the open loops) as columns: ``kind`` and
        those of :meth:`FRF.columns` (the table of ``frf_<axis>_<method>.csv``)."""
        frfs = (*self, self.speed_open, self.position_open)
        parts = [f.columns() for f in frfs]
        out = {"kind": np.concatenate([np.full(f.f.size, f.kind, dtype=object) for f in frfs])}
        out.update({k: np.concatenate([p[k] for p in parts]) for k in parts[0]})
        return out

    def to_pandas(self):
        """:meth:`columns` as a long :class:`pandas.DataFrame`."""
        return _pandas("AxisFRFs.to_pandas").DataFrame(self.columns())

    def save(self, out_dir: str | os.PathLike) -> dict[str, Path]:
        """Write ``frf_<axis>_<method>.csv`` (:meth:`columns`), ``frf_<axis>_<method>.png``
        (:meth:`plot`) and ``summary.json`` (:meth:`summary`) into ``out_dir``. Returns the paths
        by name."""
        from ..._util.atomicio import atomic_save_figure, atomic_write_json, atomic_write_text, new_figure
        from ..._util.output_folder import write_output_folder

        stem = f"frf_{self.axis}_{self.method}"
        fig = new_figure(True, figsize=(13, 6), layout="constrained")
        self.plot(fig.subplots(2, 3, sharex="col"))

        def write(out: Path) -> dict[str, Path]:
            from .report import csv_text

            return {f"{stem}.csv": atomic_write_text(out / f"{stem}.csv", csv_text(self.columns())),
                    f"{stem}.png": atomic_save_figure(fig, out / f"{stem}.png"),
                    "summary.json": atomic_write_json(out / "summary.json", self.summary(), indent=2)}
        return write_output_folder(out_dir, write, facts=self.facts())



# ------------------------------------------------------------------------------ the study ---
@dataclass(frozen=True, eq=False)
class FRFStudyResult:
    """Result of :func:`run_frf_study`.

    ``results[axis][method]`` -> :class:`AxisFRFs`; ``metrics[axis][method]`` -> dict;
    ``deviations`` ``"<axis>:<kind>"`` -> :class:`~feeddrive.analysis.deviation.FRFDeviation`
    (simulated - measured, for each method: key ``"<axis>:<kind>:<method>"``); ``files`` name ->
    path; ``measured`` ``"<axis>:<kind>"`` -> MeasuredFRF; ``modal``: the
    :class:`~feeddrive.studies.frf.modal_check.ModalConvergence` of the modal basis check, or None;
    ``measurement``: the simulated measurement's settings (excitation amplitudes, offset speeds:
    ``MeasurementSettings.as_dict()``), or None without one.
    """
    pose: Pose
    model: str
    variant = renamed("model")
    results: Mapping[str, Mapping[str, AxisFRFs]]
    metrics: Mapping[str, Mapping[str, Mapping[str, float]]]
    deviations: Mapping[str, Any] = field(default_factory=dict)
    measured: Mapping[str, Any] = field(default_factory=dict)
    files: Mapping[str, Path] = field(default_factory=dict)
    wall_seconds: float = 0.0
    f_range: tuple = (1.0, 1000.0)
    position_cycle: float = 1e-3
    modal: Any = None
    measurement: Mapping[str, Any] | None = None

    def __iter__(self):
        return iter((self.results, self.metrics))

    def summary(self) -> dict[str, Any]:
        """JSON-ready summary: pose, model kind, metrics per axis and method, deviations."""
        return {"pose": {"Y_m": self.pose.y, "A_deg": self.pose.a_deg}, "model": self.model,
                "metrics": {a: {m: dict(v) for m, v in d.items()} for a, d in self.metrics.items()},
                "excited": {a: {k: list(v) for k, v in next(iter(d.values())).excited.items()}
                            for a, d in self.results.items()},
                "measured_drive": {a: next(iter(d.values())).measured_drive for a, d in self.results.items()},
                "deviations": {k: v.as_dict() for k, v in self.deviations.items()},
                "modal_convergence": None if self.modal is None else self.modal.as_dict(),
                "measurement": None if self.measurement is None else dict(self.measurement),
                "wall_seconds": self.wall_seconds}

    def plot(self, ax=None, *, axis: str | None = None, coherence_min: float = 0.9):
        """The Fig. 3 style figure of one axis (three columns, all methods and measurements,
        :func:`frf_figure`).

        Parameters
        ----------
        ax : (2, 3) matplotlib Axes, optional
            None: a new pyplot figure.
        axis : {"Y", "A"}, optional
            Default: the first axis of the study.
        coherence_min : float
            Lines of a simulated measurement with a lower coherence are not drawn.

        Returns
        -------
        matplotlib.figure.Figure
        """
        if isinstance(ax, str):
            raise TypeError(f"FRFStudyResult.plot(ax=None, *, axis=...): give the axis by name, axis={ax!r}")
        axis = next(iter(self.results)) if axis is None else axis
        if axis not in self.results:
            raise ValueError(f"axis: expected one of {', '.join(self.results)}, got {axis!r}")
        return frf_figure(self, axis, ax, coherence_min=coherence_min)

    def to_pandas(self):
        """Every FRF of the study in one long :class:`pandas.DataFrame` (``axis``, ``method`` and
        the columns of :meth:`AxisFRFs.to_pandas`)."""
        pd = _pandas("FRFStudyResult.to_pandas")
        return pd.concat([r.to_pandas().assign(axis=a, method=m) for a, d in self.results.items()
                          for m, r in d.items()], ignore_index=True)

    def save(self, out_dir: str | os.PathLike, *, figures: bool = True,
             coherence_min: float = 0.9) -> dict[str, Path]:
        """Write the study's files into ``out_dir``: ``frf_<axis>_<method>.csv``, ``frf_<axis>.png``
        (unless ``figures`` is false), ``summary.json`` and ``report.md``
        (:func:`~feeddrive.studies.frf.report.write_frf_study`). Returns the paths by name."""
        from .report import write_frf_study

        return dict(write_frf_study(self, out_dir, figures=figures, coherence_min=coherence_min).files)


def frf_figure(res: FRFStudyResult, axis: str, ax=None, *, coherence_min: float = 0.9):
    """The Fig. 3 style figure of one axis of ``res`` (three columns: plant, closed speed loop,
    closed position loop; every method and measurement) drawn into ``ax`` ((2, 3) axes) or a new
    pyplot figure. Returns the figure."""
    from ...analysis.deviation import overlay_frf

    axes = _axes(ax, (2, 3), figsize=(14, 6.5))
    styles = {"linearised": {"color": "C0"}, "simulated": {"color": "C1", "marker": ".", "markersize": 3,
                                                            "linestyle": "none"}}
    for meth, r in res.results[axis].items():
        for c, frf in enumerate(r):
            if len(frf) == 0:
                continue
            m = frf.valid(coherence_min if meth == "simulated" else None)
            m &= (frf.f >= res.f_range[0]) & (frf.f <= res.f_range[1])
            if frf.kind == "position_closed":        # up to the position loop's Nyquist frequency
                m &= frf.f < 0.5 / res.position_cycle
            frf2 = replace(frf, f=frf.f[m], H=frf.H[m])
            frf2.draw(axes[:, c], label=f"{meth}" + (f" (coh > {coherence_min:g})" if meth == "simulated" else ""),
                      **styles.get(meth, {}))
    for c, kind in enumerate(KINDS):
        meas = res.measured.get(f"{axis}:{kind}")
        if meas is not None:
            overlay_frf(axes[:, c], meas, label="measured")
        axes[0, c].set_title(f"{axis}: {TITLES[kind]}")
        axes[0, c].grid(True, which="both", alpha=0.3)
        axes[1, c].grid(True, which="both", alpha=0.3)
        axes[0, c].legend(fontsize=7)
    fig = axes[0, 0].figure
    fig.suptitle(f"{axis} axis at {res.pose.label()}, {res.model} model")
    return fig


# ------------------------------------------------------------------------------ metrics ---
def frf_metrics(r: AxisFRFs, *, coherence_min: float = 0.9, n_resonances: int = 3,
                plant_range: tuple[float, float] | None = None) -> dict[str, float]:
    """Scalar metrics of one axis' FRFs (keys prefixed ``<axis>_``; a metric without a value is a
    :class:`~feeddrive._util.undefined.Undefined` with the reason).

    ``bw_speed_hz``, ``bw_position_hz`` (-3 dB), ``peak_speed_hz``/``_db`` and
    ``peak_position_hz``/``_db`` (resonance peak, dB; 0 Hz and 0 dB when nothing rises above the
    asymptote), both relative to the closed loop's low-frequency asymptote :attr:`FRF.asymptote`
    (fitted to the lowest lines where the FRF has none), so that they do not depend on the grid,
    ``gm_speed_db``, ``pm_speed_deg`` and ``fc_speed_hz``: the margins the tuner meets
    (:func:`feeddrive.analysis.metrics.stability_margins`: the smallest gain margin over the phase
    crossovers; where the phase crossings above 0 dB do not cancel, the Nyquist criterion with the
    open loop's unstable poles from the model, :attr:`FRF.unstable_poles`, and of a closed loop it
    finds unstable ``-inf``, undefined with the reason; the smallest phase margin, the angular
    distance from -1, over all gain crossovers,
    e.g. also those around a resonance, and the frequency of that gain crossover; every metric from
    the lines below the Nyquist frequency of the loop, :attr:`FRF.nyquist_hz`), the same for
    ``position``, and the first ``n_resonances`` plant resonances
    ``plant_res<i>_hz``/``_db`` in ``plant_range`` (Hz; default 5 Hz to the highest frequency of
    the plant FRF). Simulated estimates use only points with
    coherence above ``coherence_min`` and report ``coherent_fraction_<kind>``, the fraction of
    their lines that pass (a limit cycle or an unsettled transient shows as a low fraction).
    """
    from ...analysis.metrics import bandwidth, plant_resonances, resonance_peak, stability_margins

    a = r.axis
    out: dict[str, float] = {}
    def nan(why):
        return Undefined(why)

    def sel(frf: FRF):
        m = frf.valid(coherence_min if r.method != "linearised" else None)
        if frf.nyquist_hz is not None:   # a sampled loop: its own response lies below its Nyquist frequency
            m &= frf.f < frf.nyquist_hz
        return frf.f[m], frf.H[m]

    for tag, frf in (("speed", r.speed_closed), ("position", r.position_closed)):
        f, H = sel(frf)
        if f.size >= 2:
            out[f"{a}_bw_{tag}_hz"] = bandwidth(f, H, reference=frf.asymptote)
            pk = resonance_peak(f, H, reference=frf.asymptote)
            out[f"{a}_peak_{tag}_hz"], out[f"{a}_peak_{tag}_db"] = pk.f_hz, pk.relative_db
        else:
            out[f"{a}_bw_{tag}_hz"] = out[f"{a}_peak_{tag}_hz"] = out[f"{a}_peak_{tag}_db"] = nan(
                f"fewer than 2 usable frequency lines in the {tag} closed loop")
    for tag, frf in (("speed", r.speed_open), ("position", r.position_open)):
        f, H = sel(frf)
        if f.size >= 2:
            mg = stability_margins(f, H)
            if not mg.stable and frf.unstable_poles_source is not None:
                # the crossings do not cancel: a stable open loop's closed loop is unstable, but an
                # open loop with unstable poles (from the model) is stable with that many
                # counter-clockwise encirclements
                mg = stability_margins(f, H, unstable_poles=frf.unstable_poles)
            gm = mg.gain_margin_db
            if not mg.stable and not isinstance(gm, Undefined):
                gm = Undefined(f"the closed {tag} loop is unstable: its open loop encircles -1 {mg.encirclements} "
                               f"times clockwise with {mg.unstable_poles} unstable open-loop poles"
                               + ("" if frf.unstable_poles is not None else " (assumed: not known)"), -math.inf)
            out[f"{a}_gm_{tag}_db"], out[f"{a}_pm_{tag}_deg"] = gm, mg.phase_margin_deg
            out[f"{a}_fc_{tag}_hz"] = mg.f_gain_crossover_hz
        else:
            why = nan(f"fewer than 2 usable frequency lines in the {tag} open loop")
            out[f"{a}_gm_{tag}_db"] = out[f"{a}_pm_{tag}_deg"] = out[f"{a}_fc_{tag}_hz"] = why
    if r.method != "linearised":
        for kind in KINDS:
            frf = r[kind]
            out[f"{a}_coherent_fraction_{kind}"] = (float(np.mean(frf.valid(coherence_min)))
                                                    if frf.f.size else nan(f"no {kind} frequency lines"))
    f, H = sel(r.plant)
    if plant_range is None:
        plant_range = (5.0, float(r.plant.f[-1]) if r.plant.f.size else 5.0)
    res = plant_resonances(f, H, f_range=plant_range) if f.size >= 3 else []
    res = sorted(res, key=lambda x: -x.prominence_db)[:n_resonances]
    res = sorted(res, key=lambda x: x.f_hz)
    for i in range(n_resonances):
        why = f"fewer than {i + 1} plant resonances in {plant_range[0]:g}..{plant_range[1]:g} Hz"
        out[f"{a}_plant_res{i + 1}_hz"] = res[i].f_hz if i < len(res) else nan(why)
        out[f"{a}_plant_res{i + 1}_db"] = res[i].magnitude_db if i < len(res) else nan(why)
    return {k: v if isinstance(v, Undefined) else float(v) for k, v in out.items()}
