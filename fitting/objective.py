"""The objective of a fit: the complex FRF error of every measured line.

For a line with measured response ``H_m`` and model response ``H``, the error is the complex
logarithm of their ratio, ``ln(H / H_m) = ln|H / H_m| + j (arg H - arg H_m)``: the magnitude
error in nepers (1 Np = 8.69 dB) and the phase error in radians, wrapped to +-pi (``np.angle``
of the ratio), on one scale (a relative error ``e`` of ``|H|`` is ``e`` Np, as ``e`` rad of phase
is; 1 dB corresponds to 6.6 deg). Each line is weighted by ``sqrt(w gamma^2)``, ``w`` the
measurement's weight and ``gamma^2`` its coherence (1 without one), so the residual vector is

    r = sqrt(w gamma^2) [Re ln(H / H_m), Im ln(H / H_m)]   for every used line.

Lines used: ``f > 0``, inside the measurement's band, coherence at least ``coherence_min``; a
``band_limit`` (Hz) keeps only the lines below it (the band continuation of :mod:`.solver`).
Friction measurements (:mod:`.friction`) add one residual per constant-speed run in every band,
its torque error in units of the file's stated noise on the lines' scale (``noise_nm``), else
relative to the file's largest torque.
Robustness to outlying lines is the solver's loss (``soft_l1``), not a weight.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from .model import MeasurementModel

__all__ = ["Objective", "log_error", "residual_db"]


def log_error(H: np.ndarray, H_meas: np.ndarray) -> np.ndarray:
    """``ln(H / H_meas)``: magnitude error (Np) + j phase error (rad, wrapped to +-pi)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.log(np.abs(H) / np.abs(H_meas)) + 1j * np.angle(H / H_meas)


def residual_db(H: np.ndarray, H_meas: np.ndarray, weights: np.ndarray | None = None) -> dict[str, float]:
    """RMS and largest magnitude error (dB) and phase error (deg, wrapped) of a model FRF against a
    measured one (coherence-weighted RMS when ``weights`` are given)."""
    e = log_error(H, H_meas)
    mag, ph = 20.0 / np.log(10.0) * e.real, np.degrees(e.imag)
    w = np.ones(mag.size) if weights is None else np.asarray(weights, float)
    w = w / w.sum()
    return {"magnitude_rms_db": float(np.sqrt(np.sum(w * mag ** 2))), "magnitude_max_db": float(np.max(np.abs(mag))),
            "phase_rms_deg": float(np.sqrt(np.sum(w * ph ** 2))), "phase_max_deg": float(np.max(np.abs(ph))),
            "n_lines": int(mag.size)}


class Objective:
    """Residuals of a measurement set against the model of a parameter vector.

    Parameters
    ----------
    measurements : MeasurementSet or sequence of Measurement
    space : ParameterSpace
    base_machine : feeddrive.Machine
        The start machine (the fitted keys are set on it).
    model : {"rigid", "flexible"}
    coherence_min : float
        Lines of a lower coherence are left out.
    """

    def __init__(self, measurements: Sequence, space, base_machine, model: str = "rigid",
                 coherence_min: float = 0.5):
        self.measurements = tuple(measurements)
        self.frf = tuple(m for m in self.measurements if getattr(m, "kind", "") != "friction")
        self.friction = tuple(m for m in self.measurements if getattr(m, "kind", "") == "friction")
        self.space = space
        self.base_machine = base_machine
        self.coherence_min = float(coherence_min)
        self.masks = [m.lines(self.coherence_min) for m in self.frf]
        for m, ok in zip(self.frf, self.masks):
            if not ok.any():
                from .errors import FitInputError
                raise FitInputError(f"{m.where or m.label}: no line left in its band with coherence >= "
                                    f"{self.coherence_min:g}")
        self.f = [m.data.f[ok] for m, ok in zip(self.frf, self.masks)]
        self.H_meas = [m.data.H[ok] for m, ok in zip(self.frf, self.masks)]
        self.weights = []
        for m, ok in zip(self.frf, self.masks):
            coh = np.ones(ok.sum()) if m.data.coherence is None else m.data.coherence[ok]
            self.weights.append(np.sqrt(m.weight * coh))
        self.model = MeasurementModel(self.frf, self.f, model, base_machine=base_machine)
        self.n_evaluations = 0
        self._last = None       # (x, machine, linearisations, evaluated) of the last evaluation
        #: called with :attr:`n_evaluations` after every model evaluation (the fit's progress bar)
        self.on_evaluation = None

    @property
    def n_lines(self) -> int:
        """FRF lines and friction runs."""
        return int(sum(f.size for f in self.f) + sum(m.speed.size for m in self.friction))

    def machine(self, x):
        return self.space.machine(self.base_machine, x)

    def responses(self, x) -> list[np.ndarray]:
        """The model FRF of every FRF measurement on its used lines at ``x``."""
        return self.evaluate(x)[0]

    def evaluate(self, x) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """``(FRFs, torques)``: the model FRF of every FRF measurement on its lines and the model
        torque of every friction run at ``x``."""
        return self.state(x)[2]

    def state(self, x):
        """``(machine, linearisations, (FRFs, torques))`` at ``x``: the machine, its linearisation
        per pose and friction state (:meth:`MeasurementModel.linearise`) and :meth:`evaluate`'s
        result. The last one is kept: the solver asks for the Jacobian where it has just evaluated."""
        from .friction import friction_torques

        x = np.asarray(x, float)
        if self._last is not None and np.array_equal(self._last[0], x):
            return self._last[1:]
        self.n_evaluations += 1
        m = self.machine(x)
        lins = self.model.linearise(m)
        evaluated = (self.model.responses(m, lins), [friction_torques(m, fm) for fm in self.friction])
        self._last = (x.copy(), m, lins, evaluated)
        if self.on_evaluation is not None:
            self.on_evaluation(self.n_evaluations)
        return self._last[1:]

    def residuals_of(self, evaluated, band_limit: float | None = None) -> np.ndarray:
        """The residual vector (module docstring) of :meth:`evaluate`'s model responses (FRFs alone
        when there are no friction measurements)."""
        responses, torques = evaluated if isinstance(evaluated, tuple) else (evaluated, [])
        parts = []
        for H, Hm, w, f in zip(responses, self.H_meas, self.weights, self.f):
            e = w * log_error(H, Hm)
            if band_limit is not None:
                e = e[f <= band_limit]
            parts += [e.real, e.imag]
        for T, fm in zip(torques, self.friction):
            parts.append(np.sqrt(fm.weight) * (T - fm.torque) / fm.scale)
        r = np.concatenate(parts)
        return np.where(np.isfinite(r), r, 10.0)   # a model line at 0 or inf: a large, finite error

    def residuals(self, x, band_limit: float | None = None) -> np.ndarray:
        return self.residuals_of(self.evaluate(x), band_limit)

    def residual_nm(self, torques: Sequence[np.ndarray]) -> list[dict]:
        """Per friction measurement: RMS and largest torque error, N m."""
        out = []
        for T, fm in zip(torques, self.friction):
            e = T - fm.torque
            out.append({"torque_rms_nm": float(np.sqrt(np.mean(e ** 2))), "torque_max_nm": float(np.max(np.abs(e))),
                        "n_runs": int(e.size)})
        return out

    def residual_db(self, responses: Sequence[np.ndarray]) -> list[dict]:
        """:func:`residual_db` per measurement (coherence-weighted RMS)."""
        return [residual_db(H, Hm, w ** 2) for H, Hm, w in zip(responses, self.H_meas, self.weights)]
