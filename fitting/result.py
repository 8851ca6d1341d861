"""The result of a fit: the fitted machine, the parameter table, the residuals before and after,
the identifiability, and its figures and files.

Convention of the package's results: ``plot(ax=None) -> Figure``, ``save(dir)``,
``to_pandas()``, ``summary() -> dict``; plus ``.machine``, the fitted machine.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

__all__ = ["FitResult", "ParameterEstimate"]


@dataclass(frozen=True)
class ParameterEstimate:
    """One fitted key: start and fitted value, 95 % interval (the key's unit), determined or not."""
    key: str
    start: float
    value: float
    ci95: tuple
    determined: bool
    unit: str = ""

    @property
    def change(self) -> float:
        """``value / start - 1``."""
        return self.value / self.start - 1.0 if self.start else math.nan


@dataclass(eq=False)
class FitResult:
    """Result of :func:`feeddrive.fitting.fit`.

    Attributes
    ----------
    machine : feeddrive.Machine
        The fitted machine (the start machine with the fitted keys set).
    start_machine : feeddrive.Machine
    parameters : tuple of ParameterEstimate
    measurements : tuple of Measurement
    freqs : list of ndarray
        The lines each measurement's fit used, Hz.
    measured, start_responses, fitted_responses : list of ndarray (complex)
        On those lines.
    residual_start, residual_fit : list of dict
        Per measurement: RMS and largest magnitude (dB) and phase (deg) error, lines
        (:func:`~.objective.residual_db`).
    identifiability : Identifiability
    model : str
    strategy : str
    stages : list of dict
        Band and cost of every solver stage.
    starts : list of dict
        The multi-start candidates solved.
    cpu_seconds, wall_seconds : float
    n_evaluations : int
        Model evaluations (each a linearisation per pose and the loops closed).
    warnings : list of str
    source : str
        The set file (or ``"<list>"``).
    executor : str
    friction : tuple of FrictionMeasurement
        The constant-speed runs (:mod:`.friction`), apart from the FRF ``measurements``.
    friction_start, friction_fit : list of ndarray
        Their model torques (N m) at the start and fitted.
    residual_friction_start, residual_friction_fit : list of dict
        RMS and largest torque error per friction measurement, N m.
    sensitivities : dict
        Per key how its Jacobian column was computed: ``"matrix derivatives"`` or ``"finite
        differences (why)"`` (:mod:`.sensitivity`).
    """
    machine: Any
    start_machine: Any
    parameters: tuple
    measurements: tuple
    freqs: list
    measured: list
    start_responses: list
    fitted_responses: list
    residual_start: list
    residual_fit: list
    identifiability: Any
    model: str = "rigid"
    strategy: str = "continuation"
    stages: list = field(default_factory=list)
    starts: list = field(default_factory=list)
    cpu_seconds: float = 0.0
    wall_seconds: float = 0.0
    n_evaluations: int = 0
    warnings: list = field(default_factory=list)
    source: str = "<list>"
    executor: str = "serial"
    friction: tuple = ()
    friction_start: list = field(default_factory=list)
    friction_fit: list = field(default_factory=list)
    residual_friction_start: list = field(default_factory=list)
    residual_friction_fit: list = field(default_factory=list)
    sensitivities: dict = field(default_factory=dict)

    # ------------------------------------------------------------------------ access ---
    def __getitem__(self, key: str) -> ParameterEstimate:
        for p in self.parameters:
            if p.key == key:
                return p
        raise KeyError(f"no fitted parameter {key!r}; fitted: {', '.join(p.key for p in self.parameters)}")

    @property
    def labels(self) -> list[str]:
        """A unique label per measurement: its file name, else axis, kind and pose."""
        out = []
        for i, m in enumerate(self.measurements):
            name = m.name or m.label
            out.append(name if name not in out else f"{name} ({i + 1})")
        return out

    # ------------------------------------------------------------------ conventions ---
    def summary(self) -> dict[str, Any]:
        """JSON-ready: ``parameters`` {key: start, value, ci95, determined, unit}, ``residual_db``
        per measurement before and after, the identifiability, the run."""
        return {
            "parameters": {p.key: {"start": p.start, "value": p.value, "ci95": [p.ci95[0], p.ci95[1]],
                                   "determined": p.determined, "unit": p.unit} for p in self.parameters},
            "residual_db": {label: {"before": b, "after": a, "axis": m.axis, "kind": m.kind,
                                    "pose": {"Y_m": m.pose.y, "A_deg": m.pose.a_deg},
                                    "offset_speed": m.offset_speed, "friction": m.friction}
                            for label, m, b, a in zip(self.labels, self.measurements, self.residual_start,
                                                      self.residual_fit)},
            "residual_nm": {fm.name or fm.label: {"before": b, "after": a, "axis": fm.axis}
                            for fm, b, a in zip(self.friction, self.residual_friction_start,
                                                self.residual_friction_fit)},
            "identifiability": self.identifiability.as_dict(),
            "model": self.model, "strategy": self.strategy, "stages": list(self.stages), "starts": list(self.starts),
            "cpu_seconds": self.cpu_seconds, "wall_seconds": self.wall_seconds,
            "n_evaluations": self.n_evaluations, "executor": self.executor, "sensitivities": dict(self.sensitivities),
            "warnings": list(self.warnings),
            "source": self.source, "machine": self.machine.name, "machine_digest": self.machine.digest(),
        }

    def to_pandas(self):
        """The parameter table: one row per key (start, value, change, 95 % interval, determined, unit)."""
        import pandas as pd

        rows = [{"key": p.key, "start": p.start, "value": p.value, "change": p.change, "ci95_low": p.ci95[0],
                 "ci95_high": p.ci95[1], "determined": p.determined, "unit": p.unit} for p in self.parameters]
        return pd.DataFrame(rows).set_index("key")

    def plot(self, ax=None):
        """Magnitude of every measurement: measured, the start model and the fitted model.

        Parameters
        ----------
        ax : matplotlib Axes or sequence of Axes, optional
            One per measurement (a single Axes for a single measurement); None: a new figure.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from .._util.atomicio import new_figure

        n = len(self.measurements) + len(self.friction)
        if ax is None:
            cols = min(n, 4)
            rows = int(math.ceil(n / cols))
            fig = new_figure(False, figsize=(4.2 * cols, 3.2 * rows), layout="constrained")
            axes = list(np.atleast_1d(fig.subplots(rows, cols)).ravel())
            for a in axes[n:]:
                a.set_visible(False)
        else:
            axes = list(np.atleast_1d(ax).ravel())
            if len(axes) != n:
                raise ValueError(f"ax: expected {n} axes (one per measurement), got {len(axes)}")
            fig = axes[0].figure
        k = len(self.measurements)
        for a, i in zip(axes, range(n)):
            if i < k:
                self._magnitude(a, i)
            else:
                self._friction(a, i - k)
        return fig

    def _friction(self, a, i: int):
        fm = self.friction[i]
        order = np.argsort(fm.speed)
        a.plot(fm.speed[order], fm.torque[order], ".", color="0.35", label="measured")
        a.plot(fm.speed[order], self.friction_start[i][order], "--", color="C1", lw=1.0, label="start")
        a.plot(fm.speed[order], self.friction_fit[i][order], "-", color="C0", lw=1.2, label="fitted")
        a.set_title(f"{fm.axis} friction runs", fontsize=9)
        a.set_xlabel("speed [m/s]" if fm.axis == "Y" else "speed [rad/s]")
        a.set_ylabel("motor torque, sum [N m]")
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7)

    def _magnitude(self, a, i: int, legend: bool = True):
        f = self.freqs[i]
        db = lambda H: 20.0 * np.log10(np.abs(H))  # noqa: E731
        a.semilogx(f, db(self.measured[i]), ".", ms=2.5, color="0.35", label="measured")
        a.semilogx(f, db(self.start_responses[i]), "--", color="C1", lw=1.0, label="start")
        a.semilogx(f, db(self.fitted_responses[i]), "-", color="C0", lw=1.2, label="fitted")
        m = self.measurements[i]
        a.set_title(f"{m.axis} {m.kind}, {m.pose.label()}", fontsize=9)
        a.set_xlabel("f [Hz]")
        a.set_ylabel("|H| [dB]")
        a.grid(True, which="both", alpha=0.3)
        if legend:
            a.legend(fontsize=7)

    def plot_measurement(self, i: int, path: str | os.PathLike | None = None):
        """Bode plot (magnitude and phase) of measurement ``i``: measured, start, fitted; saved
        atomically to ``path`` if given. Returns the figure."""
        from .._util.atomicio import atomic_save_figure, new_figure

        fig = new_figure(path is not None, figsize=(7.0, 5.0), layout="constrained")
        a0, a1 = fig.subplots(2, 1, sharex=True)
        self._magnitude(a0, i)
        a0.set_xlabel("")
        f = self.freqs[i]
        ph = lambda H: np.degrees(np.angle(H))  # noqa: E731
        a1.semilogx(f, ph(self.measured[i]), ".", ms=2.5, color="0.35")
        a1.semilogx(f, ph(self.start_responses[i]), "--", color="C1", lw=1.0)
        a1.semilogx(f, ph(self.fitted_responses[i]), "-", color="C0", lw=1.2)
        a1.set_ylabel("phase [deg]")
        a1.set_xlabel("f [Hz]")
        a1.set_ylim(-185, 185)
        a1.grid(True, which="both", alpha=0.3)
        if path is not None:
            atomic_save_figure(fig, path)
        return fig

    def save(self, out_dir: str | os.PathLike, *, figures: bool = True) -> dict[str, Path]:
        """Write ``fitted.toml`` (checked before it is renamed into place), ``fit.json``,
        ``report.md`` and, unless ``figures`` is false, ``fit_overview.png`` and one Bode figure
        ``fit_<n>.png`` per measurement into ``out_dir``. Returns name -> path."""
        from .._util.atomicio import atomic_save_figure, atomic_write_json, atomic_write_text
        from .._util.output_folder import write_output_folder
        from .fitted_file import write_fitted_machine
        from .report import fit_report, fitted_notes

        def write(out: Path) -> dict[str, Path]:
            files: dict[str, Path] = {}
            files["fitted"] = write_fitted_machine(self.machine, out / "fitted.toml", fitted_notes(self))
            files["json"] = atomic_write_json(out / "fit.json", self.summary(), indent=2)
            if figures:
                from .._util.atomicio import new_figure

                fig = self.plot(self._overview_axes(new_figure(True, figsize=self._overview_size(),
                                                               layout="constrained")))
                files["overview"] = atomic_save_figure(fig, out / "fit_overview.png")
                for i in range(len(self.measurements)):
                    self.plot_measurement(i, out / f"fit_{i + 1}.png")
                    files[f"figure_{i + 1}"] = out / f"fit_{i + 1}.png"
            files["report"] = atomic_write_text(out / "report.md", fit_report(self, files))
            return files
        return write_output_folder(out_dir, write, facts={"machine": self.machine.name,
                                                           "machine_digest": self.machine.digest(), "model": self.model})

    def _overview_size(self):
        n = len(self.measurements) + len(self.friction)
        cols = min(n, 4)
        return (4.2 * cols, 3.2 * int(math.ceil(n / cols)))

    def _overview_axes(self, fig):
        n = len(self.measurements) + len(self.friction)
        cols = min(n, 4)
        rows = int(math.ceil(n / cols))
        axes = list(np.atleast_1d(fig.subplots(rows, cols)).ravel())
        for a in axes[n:]:
            a.set_visible(False)
        return axes[:n]
