"""The result of one simulation run (every engine), and the error a failed run raises."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._util.deprecation import renamed

__all__ = ["SimulationError", "SimulationResult"]


class SimulationError(RuntimeError):
    """A time simulation failed; the message names time, pose and the last sensor values."""


@dataclass
class SimulationResult:
    """Sensor time series of one run.

    ``t`` (n,) s, the end of each step (the first entry is t = 0, the initial state);
    ``signals[name]`` (n,) in the sensor's unit (see :mod:`feeddrive.mbs_models.sensors`), plus
    ``canting`` and ``torsion``; ``torque`` (n_steps, n_drives) the motor torques (N m) applied
    during each step (``torque_t`` their start times); ``controller_log``: the bank's log if a
    controller ran; ``model`` the model kind (``"rigid"``, ``"flexible"``, ``"flexible-fast"``,
    ``"<kind>-linear"``); ``engine`` the engine that ran it; ``wall_time`` and ``cpu_time`` (s) of the
    time integration alone (the process's CPU time, all threads).
    """

    t: np.ndarray
    signals: dict
    drive_names: tuple
    torque_t: np.ndarray
    torque: np.ndarray
    wall_time: float
    steps: int
    step: float
    pose: object
    model: str
    engine: str = "exudyn"
    cpu_time: float = float("nan")
    solution_file: Path | None = None
    controller_log: object = None
    coupling: object = field(default=None, repr=False)
    variant = renamed("model")

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.signals[name]
        except KeyError:
            raise KeyError(f"no signal {name!r}; signals: {', '.join(self.signals)}") from None

    @property
    def wall_time_per_simulated_second(self) -> float:
        return self.wall_time / max(self.t[-1] - self.t[0], 1e-300)

    @property
    def cpu_time_per_simulated_second(self) -> float:
        return self.cpu_time / max(self.t[-1] - self.t[0], 1e-300)

    def to_pandas(self):
        """The signals as a :class:`pandas.DataFrame` indexed by time ``t`` (s); the torques,
        held over each step from ``torque_t``, as ``torque:<drive>`` sampled at ``t``."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("SimulationResult.to_pandas needs pandas (pip install pandas)") from None
        cols = dict(self.signals)
        if len(self.torque_t):
            idx = np.clip(np.searchsorted(self.torque_t, self.t, side="right") - 1, 0, len(self.torque_t) - 1)
            cols.update({f"torque:{n}": self.torque[idx, i] for i, n in enumerate(self.drive_names)})
        df = pd.DataFrame(cols, index=pd.Index(self.t, name="time_s"))
        df.attrs.update({"engine": self.engine, "model": self.model, "step_s": self.step,
                         "wall_time_s": self.wall_time, "cpu_time_s": self.cpu_time})
        return df

    def summary(self) -> dict:
        """JSON-ready: engine, model kind, drives, step, steps, simulated time, the wall and CPU
        time of the time integration and the names of the signals."""
        return {"engine": self.engine, "model": self.model, "drives": list(self.drive_names), "step_s": self.step,
                "steps": int(self.steps), "t_end_s": float(self.t[-1]) if len(self.t) else 0.0,
                "wall_time_s": self.wall_time, "cpu_time_s": self.cpu_time, "signals": list(self.signals)}

    def plot(self, ax=None, *, signals=None):
        """The signals over time (top) and the motor torques held over each step (bottom).

        Parameters
        ----------
        ax : two matplotlib Axes, optional
            None: a new pyplot figure.
        signals : sequence of str, optional
            Signal names (default: the measuring systems, ``scale:*`` and ``encoder:*``).

        Returns
        -------
        matplotlib.figure.Figure
        """
        from .._util.atomicio import new_figure

        names = list(signals) if signals is not None else [n for n in self.signals
                                                           if n.startswith(("scale:", "encoder:"))]
        for n in names:
            self[n]                         # KeyError naming the signals for an unknown one
        if ax is None:
            ax = new_figure(False, figsize=(8, 6), layout="constrained").subplots(2, 1, sharex=True)
        if len(ax) != 2:
            raise ValueError(f"ax: expected two axes (signals, torques), got {len(ax)}")
        for n in names:
            ax[0].plot(self.t, self[n], lw=1.0, label=n)
        ax[0].set_ylabel("signal (SI unit)")
        if len(self.torque_t):
            for i, n in enumerate(self.drive_names):
                ax[1].step(self.torque_t, self.torque[:, i], where="post", lw=0.8, label=n)
        ax[1].set_ylabel("motor torque (N m)")
        ax[1].set_xlabel("t (s)")
        for a in ax:
            a.grid(True, alpha=0.3)
            if a.get_legend_handles_labels()[0]:
                a.legend(fontsize=7, ncol=2)
        ax[0].set_title(f"{self.model} model, engine {self.engine}", fontsize=10)
        return ax[0].figure

    def save(self, out_dir) -> dict[str, Path]:
        """Write the signals as ``signals.csv`` (:meth:`to_pandas`: time first, full precision) and
        ``summary.json`` (:meth:`summary`) to ``out_dir``, atomically. Returns the paths by name."""
        from .._util.atomicio import atomic_write_json, atomic_write_text
        from .._util.output_folder import write_output_folder

        text = self.to_pandas().to_csv(float_format="%.17g")

        def write(out: Path) -> dict[str, Path]:
            return {"signals.csv": atomic_write_text(out / "signals.csv", text),
                    "summary.json": atomic_write_json(out / "summary.json", self.summary())}
        return write_output_folder(out_dir, write, facts={"engine": self.engine, "model": self.model,
                                                           "step_s": repr(self.step)})
