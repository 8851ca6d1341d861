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

    def save(self, out_dir) -> Path:
        """Write the signals as ``signals.csv`` (time first, full precision) into the output folder
        ``out_dir`` (one run: :mod:`feeddrive._util.output_folder`)."""
        from .._util.atomicio import atomic_write_text
        from .._util.output_folder import write_output_folder

        df = self.to_pandas()
        text = f"# step_s: {self.step!r}\n" + df.to_csv(float_format="%.17g")
        return write_output_folder(out_dir, lambda folder: atomic_write_text(folder / "signals.csv", text),
                                   facts={"engine": self.engine, "model": self.model})
