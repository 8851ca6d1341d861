"""The result of one move of :class:`~feeddrive.simulation.simulation.Simulation`
(:class:`MoveResult`): signals, following errors and the metrics `feeddrive move` reports, its
summary, figure, table and files."""
from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ..config.pose import Pose
from .moves import DISPLAY_UNITS, METRIC_AXES, MovePlan, MoveRun

__all__ = ["MoveResult", "TimeSignal"]


class TimeSignal(NamedTuple):
    """A signal over time: ``t`` (s) and ``value`` (SI unit of the signal); unpacks as ``t, value``."""

    t: np.ndarray
    value: np.ndarray


#: The WCP curves of the figure: the deviation and its two parts.
_WCP_CURVES = (("WCP", "whole"), ("WCP_dynamic", "dynamic part"), ("WCP_static", "static part"))


@dataclass(frozen=True, eq=False)
class MoveResult:
    """One simulated move: signals, following errors and metrics, grouped by axis.

    Attributes
    ----------
    run : MoveRun
        The signals at the sample time (reference, measured, WCP error, axis torques).
    plan : MovePlan
    machine : feeddrive.Machine
    pose : Pose
        The rest pose the move starts from.
    model : str
        The model kind.
    """

    run: MoveRun
    plan: MovePlan
    machine: Any
    pose: Pose
    model: str

    @property
    def engine(self) -> str:
        """The engine that ran the move."""
        return self.run.engine

    @property
    def t(self) -> np.ndarray:
        """Time, s (the move starts at :attr:`MovePlan.t_S`)."""
        return self.run.t

    @property
    def feedforward(self) -> str:
        return self.run.variant.name

    def following_error(self, axis: str) -> TimeSignal:
        """Following error of ``axis``: the planned trajectory delayed by the setpoint transmission
        minus the measured value (Y: mean of the linear scales, m; A: mean of the bridge encoders,
        rad; a drive on its motor encoder: that encoder less its follow-up offset, what its loop
        sees, :mod:`feeddrive.simulation.moves`); ``"WCP"``: the distance of the workpiece centre
        point from its nominal path, m, and ``"WCP_dynamic"`` / ``"WCP_static"`` its two parts."""
        return TimeSignal(self.run.t, self.run.error(_axis(axis, wcp=True)))

    def position(self, axis: str) -> TimeSignal:
        """Measured position of ``axis`` (m or rad), as its position loops measure it."""
        return TimeSignal(self.run.t, self.run.actual[_axis(axis)])

    def reference(self, axis: str) -> TimeSignal:
        """Reference of ``axis``: the plan delayed by the setpoint transmission (m or rad)."""
        return TimeSignal(self.run.t, self.run.reference[_axis(axis)])

    def metrics(self, tolerance: Mapping[str, float] | None = None) -> dict[str, dict[str, float]]:
        """Metrics per row of :data:`~feeddrive.simulation.moves.METRIC_AXES` (``"Y"``, ``"A"``,
        ``"WCP"`` and its parts ``"WCP_dynamic"``, ``"WCP_static"``), SI units (m, rad, s): the
        rows ``feeddrive move`` writes to ``metrics.csv``.

        ``tolerance``: settling bands ``{"Y": m, "A": rad}`` (default 1 um, 1 arcsec).
        """
        from ..analysis.metrics import tolerance_for

        tol = {"Y": tolerance_for("Y"), "A": tolerance_for("A"), **dict(tolerance or {})}
        return {r["axis"]: {k: v for k, v in r.items() if k not in ("scenario", "feedforward", "axis")}
                for r in self.run.metrics(self.machine, tol, METRIC_AXES)}

    def _facts(self) -> dict[str, Any]:
        return {"machine": self.machine.name, "machine_digest": self.machine.digest(), "model": self.model,
                "engine": self.engine, "feedforward": self.feedforward, "scenario": self.run.scenario,
                "pose": {"y_m": self.pose.y, "a_deg": self.pose.a_deg},
                "y_move_m": list(self.plan.y_move), "a_move_deg": [math.degrees(v) for v in self.plan.a_move],
                "t_S": self.plan.t_S, "t_T": self.plan.t_T, "t_E": self.run.t_E,
                "wall_time_s": self.run.wall_time, "cpu_time_s": self.run.cpu_time}

    def summary(self) -> dict[str, Any]:
        """JSON-ready: what was moved (machine, model, engine, feedforward, pose, moves, times) and
        :meth:`metrics` under ``"metrics"`` (the content of ``metrics.json``)."""
        return {**self._facts(), "metrics": self.metrics()}

    def __str__(self) -> str:
        m = self.metrics()
        parts = []
        for axis in ("Y", "A", "WCP_dynamic"):
            scale, unit = DISPLAY_UNITS[axis]
            parts.append(f"{axis} peak {scale * m[axis]['peak_following_error']:.3g} {unit}")
        return (f"{self.machine.name} ({self.model} model, engine {self.engine}): {self.run.scenario} move, "
                f"{self.feedforward}, t_T = {self.plan.t_T:.4f} s; " + ", ".join(parts))

    def to_pandas(self):
        """The signals as a :class:`pandas.DataFrame` indexed by time (columns named with their unit)."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("MoveResult.to_pandas needs pandas (pip install pandas)") from None
        df = pd.DataFrame(self.run.trace_columns(), index=pd.Index(self.run.t, name="time_s"))
        df.attrs.update(self._facts())
        return df

    def plot(self, ax=None):
        """Following errors of Y and A and the WCP deviation (whole, dynamic and static part) over
        time from the move start.

        Parameters
        ----------
        ax : sequence of three matplotlib Axes, optional
            Y, A, WCP; None: a new pyplot figure (shown by ``plt.show()``; the backend is the user's).

        Returns
        -------
        matplotlib.figure.Figure
        """
        from .._util.atomicio import new_figure
        from .moves.figure import draw_errors

        if ax is None:
            axes = new_figure(False, figsize=(8, 7), layout="constrained").subplots(3, 1, sharex=True)
        else:
            axes = list(np.atleast_1d(ax))
            if len(axes) != 3:
                raise ValueError(f"ax: expected three axes (Y, A, WCP), got {len(axes)}")
        for a, axis in zip(axes[:2], ("Y", "A")):
            draw_errors(a, [self.run], axis, t_before=math.inf)
            a.set_ylabel(f"{axis} {a.get_ylabel()}")
        for axis, part in _WCP_CURVES:
            if axis == "WCP" or self.run.wcp_static is not None:
                draw_errors(axes[2], [self.run], axis, t_before=math.inf, label=part)
        axes[2].set_ylabel(f"WCP deviation ({DISPLAY_UNITS['WCP'][1]})")
        axes[2].legend(loc="best", fontsize="small")
        axes[-1].set_xlabel("time from the move start (s)")
        axes[0].set_title(f"{self.machine.name}: {self.run.scenario} move, {self.model} model, engine {self.engine}\n"
                          f"{self.run.variant.label}", fontsize=10)
        return axes[0].figure

    def save(self, out_dir: str | os.PathLike) -> dict[str, Path]:
        """Write ``trace.csv`` (the signals; its ``#`` lines name the machine, the move and the
        engine), ``metrics.json`` (:meth:`summary`) and ``move.png`` to ``out_dir``
        (:func:`feeddrive._util.output_folder.write_output_folder`).

        Every file is written atomically; ``metrics.json`` is strict JSON (a metric that does not
        apply, e.g. the overshoot of a standing axis, is ``null`` with its reason under
        ``"undefined"``). Returns the paths by name.
        """
        from .._util.atomicio import atomic_save_figure, atomic_write_json, atomic_write_text, json_text, new_figure
        from .._util.output_folder import write_output_folder

        cols = self.run.trace_columns()
        data = np.column_stack([self.run.t, *cols.values()])
        lines = [",".join(["time_s", *cols])] + [",".join(repr(float(x)) for x in row) for row in data]
        fig = new_figure(True, figsize=(8, 7), layout="constrained")
        self.plot(fig.subplots(3, 1, sharex=True))

        def write(out: Path) -> dict[str, Path]:
            return {"trace.csv": atomic_write_text(out / "trace.csv", "\n".join(lines) + "\n"),
                    "metrics.json": atomic_write_json(out / "metrics.json", self.summary()),
                    "move.png": atomic_save_figure(fig, out / "move.png")}
        return write_output_folder(out_dir, write, facts={k: json_text(v, indent=None)
                                                           for k, v in self._facts().items()})


def _axis(axis: str, wcp: bool = False) -> str:
    allowed = METRIC_AXES if wcp else ("Y", "A")
    if axis not in allowed:
        raise ValueError(f"axis: expected one of {', '.join(allowed)}, got {axis!r}")
    return axis
