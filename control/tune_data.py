"""What the axis tuner works on and returns: requirements, search bounds, plant cases, settings,
per-case loop figures and the tuned result (data only, no computation beyond validation).

The tuner itself is :mod:`feeddrive.control.autotune`; the loop evaluation
:mod:`feeddrive.control.tune_loops`.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ..config.schema import CurrentFilterCfg

__all__ = ["TuneRequirements", "TuneBounds", "PlantCase", "ResonanceCluster", "SpeedSettings",
           "CaseEvaluation", "TuneResult", "TuningInfeasibleError", "default_frequencies"]


def default_frequencies(n: int = 1200, f_min: float = 1.0, f_max: float = 3900.0) -> np.ndarray:
    """Log-spaced evaluation grid, Hz (default 1 Hz .. 3.9 kHz, below the 4 kHz Nyquist of 125 us)."""
    return np.geomspace(f_min, f_max, int(n))


# ---------------------------------------------------------------------------- settings ---
@dataclass(frozen=True)
class TuneRequirements:
    """What the worst case must meet.

    Parameters
    ----------
    phase_margin_deg : float
        Minimum phase margin of every speed loop (and position loop), deg.
    gain_margin_db : float
        Minimum gain margin, dB.
    max_peak_db : float
        Maximum resonance peak of the closed speed loop relative to its low-frequency gain, dB.
    min_bandwidth_hz : float
        Target worst-pose speed-loop bandwidth, Hz (0: none); not reached -> infeasible.
    position_peak_db, position_tolerance_db : float
        The closed position loop may rise at most ``position_peak_db + position_tolerance_db``
        above its DC gain, dB.
    """
    phase_margin_deg: float = 45.0
    gain_margin_db: float = 6.0
    max_peak_db: float = 3.0
    min_bandwidth_hz: float = 0.0
    position_peak_db: float = 0.0
    position_tolerance_db: float = 0.1

    def __post_init__(self):
        for k in ("phase_margin_deg", "gain_margin_db", "max_peak_db", "min_bandwidth_hz",
                  "position_tolerance_db"):
            v = getattr(self, k)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"TuneRequirements.{k}: expected a finite number >= 0, got {v!r}")
        if not 0 < self.phase_margin_deg < 90:
            raise ValueError(f"TuneRequirements.phase_margin_deg: expected in (0, 90) deg, got {self.phase_margin_deg!r}")
        if not math.isfinite(self.position_peak_db):
            raise ValueError("TuneRequirements.position_peak_db: expected a finite number")


@dataclass(frozen=True)
class TuneBounds:
    """Search ranges.

    ``K_pn_factor``: K_pn between these multiples of the plant inertia estimate times
    ``2 pi`` Hz (N m s/rad); ``T_nn`` s; ``lowpass_hz`` Hz (PT2, damping ``lowpass_damping``);
    ``K_v`` 1/s; notches in ``[notch_min_hz, notch_max_hz]``, at most ``max_notches`` chosen among
    the ``max_candidates`` most prominent resonance clusters.
    """
    K_pn_factor: tuple[float, float] = (1.0, 3000.0)
    T_nn: tuple[float, float] = (1.0e-3, 20.0e-3)
    lowpass_hz: tuple[float, float] = (300.0, 3000.0)
    lowpass_damping: float = 0.7
    K_v: tuple[float, float] = (5.0, 1000.0)
    notch_min_hz: float = 40.0
    notch_max_hz: float = 3000.0
    max_notches: int = 3
    max_candidates: int = 6
    min_notch_damping: float = 0.15
    cluster_tolerance: float = 0.15
    drop_notch_depth: float = 0.9
    max_iterations: int = 600


# ------------------------------------------------------------------------------- plants ---
@dataclass(frozen=True, eq=False)
class PlantCase:
    """One pose of the axis: plant FRFs on the frequency grid ``f`` (Hz).

    ``G`` (n_f, n, n): drive torques (N m) -> motor speeds (rad/s), drives in the order of the
    axis; ``G_x`` (n_f, n, n): torques -> fed-back positions (m or rad; None: motor encoders,
    ``w / (j w motor_per_load)``); ``kind`` "model" or "measured" (see :meth:`measured`).

    ``f_low``, ``G_low``, ``G_x_low``: the same plant at a few frequencies far below the grid
    (:data:`~feeddrive.analysis.asymptote.ASYMPTOTE_FREQUENCIES_HZ`), where the closed loops have
    reached their low-frequency asymptotes, the reference of their bandwidths and peaks
    (:mod:`feeddrive.control.tune_loops`): from the model of a pose, from the plant asymptote
    fitted to the lowest lines of a measured FRF (:meth:`measured`). None: the closed loops'
    asymptotes are fitted to their own lowest lines.
    """
    name: str
    f: np.ndarray
    G: np.ndarray
    G_x: np.ndarray | None = None
    kind: str = "model"
    f_low: np.ndarray | None = None
    G_low: np.ndarray | None = None
    G_x_low: np.ndarray | None = None

    def __post_init__(self):
        f = np.asarray(self.f, float)
        G = np.asarray(self.G, complex)
        if f.ndim != 1 or G.ndim != 3 or G.shape[0] != f.size or G.shape[1] != G.shape[2]:
            raise ValueError(f"PlantCase {self.name!r}: expected f (n_f,) and G (n_f, n, n), got {f.shape}, {G.shape}")
        if np.any(np.diff(f) <= 0) or f[0] <= 0:
            raise ValueError(f"PlantCase {self.name!r}: f must be positive and strictly increasing")
        object.__setattr__(self, "f", f)
        object.__setattr__(self, "G", G)
        if self.G_x is not None:
            Gx = np.asarray(self.G_x, complex)
            if Gx.shape != G.shape:
                raise ValueError(f"PlantCase {self.name!r}: G_x must have the shape of G {G.shape}, got {Gx.shape}")
            object.__setattr__(self, "G_x", Gx)
        if self.kind not in ("model", "measured"):
            raise ValueError(f"PlantCase {self.name!r}: kind: expected 'model' or 'measured', got {self.kind!r}")
        if (self.f_low is None) != (self.G_low is None) or (self.G_x_low is not None and self.G_low is None):
            raise ValueError(f"PlantCase {self.name!r}: f_low and G_low (and G_x_low) go together")
        if self.f_low is not None:
            fl = np.asarray(self.f_low, float)
            Gl = np.asarray(self.G_low, complex)
            if fl.ndim != 1 or fl.size < 3 or np.any(np.diff(fl) <= 0) or fl[0] <= 0 or fl[-1] >= f[0]:
                raise ValueError(f"PlantCase {self.name!r}: f_low must be at least 3 increasing frequencies in "
                                 f"(0, {f[0]:g}) Hz, got {fl!r}")
            if Gl.shape != (fl.size,) + G.shape[1:]:
                raise ValueError(f"PlantCase {self.name!r}: G_low must have the shape {(fl.size,) + G.shape[1:]}, "
                                 f"got {Gl.shape}")
            if (self.G_x is None) != (self.G_x_low is None):
                raise ValueError(f"PlantCase {self.name!r}: G_x_low is needed exactly when G_x is given")
            object.__setattr__(self, "f_low", fl)
            object.__setattr__(self, "G_low", Gl)
            if self.G_x_low is not None:
                Gxl = np.asarray(self.G_x_low, complex)
                if Gxl.shape != Gl.shape:
                    raise ValueError(f"PlantCase {self.name!r}: G_x_low must have the shape of G_low {Gl.shape}, "
                                     f"got {Gxl.shape}")
                object.__setattr__(self, "G_x_low", Gxl)

    def low_case(self) -> "PlantCase | None":
        """The plant at ``f_low`` as a case of its own (None without one)."""
        if self.f_low is None:
            return None
        return PlantCase(f"{self.name} (low frequencies)", self.f_low, self.G_low, self.G_x_low, self.kind)

    @classmethod
    def measured(cls, name: str, f, H) -> "PlantCase":
        """A measured common-mode FRF ``H`` (rad/s per N m on every drive) as a 1-drive case; its
        plant at :data:`~feeddrive.analysis.asymptote.ASYMPTOTE_FREQUENCIES_HZ` the low-frequency
        asymptote fitted to its lowest lines (:func:`~feeddrive.analysis.asymptote.fitted_asymptote`:
        no model is given, so the lines are extrapolated)."""
        from ..analysis.asymptote import ASYMPTOTE_FREQUENCIES_HZ, fitted_asymptote

        f = np.asarray(f, float)
        H = np.asarray(H, complex)
        fl = np.sort(np.asarray(ASYMPTOTE_FREQUENCIES_HZ, float))
        Gl = fitted_asymptote(f, H.ravel()).value(fl).reshape(-1, 1, 1)
        return cls(name, f, H.reshape(-1, 1, 1), None, "measured", fl, Gl)

    def common_mode(self) -> np.ndarray:
        """``(n_f, n)``: speed of each drive per unit torque on every drive, ``G 1``."""
        return self.G.sum(axis=2)


@dataclass(frozen=True)
class ResonanceCluster:
    """Plant resonances of several cases close together (Hz): extremes, notch centre, members."""
    f_lo: float
    f_hi: float
    f_center: float
    prominence_db: float
    members: tuple[tuple[str, float], ...]

    def as_dict(self) -> dict:
        return {"f_lo_hz": self.f_lo, "f_hi_hz": self.f_hi, "f_center_hz": self.f_center,
                "prominence_db": self.prominence_db, "members": [list(m) for m in self.members]}


# ----------------------------------------------------------------------------- settings ---
@dataclass(frozen=True)
class SpeedSettings:
    """Speed-loop settings common to the drives of an axis: ``K_pn`` N m s/rad, ``T_nn`` s, filters."""
    K_pn: float
    T_nn: float
    filters: tuple[CurrentFilterCfg, ...] = ()

    def as_dict(self) -> dict:
        return {"K_pn": self.K_pn, "T_nn": self.T_nn, "current_filters": [dataclasses.asdict(f) for f in self.filters]}


@dataclass(frozen=True)
class CaseEvaluation:
    """Loop figures of one case (worst drive of the axis for each figure).

    Speed loop: ``phase_margin_deg``, ``gain_margin_db``, ``f_gain_crossover_hz``,
    ``f_phase_crossover_hz``, ``bandwidth_hz`` (-3 dB of the axis response), ``peak_db`` (relative),
    ``f_peak_hz``. Position loop (nan if not evaluated): ``K_v`` 1/s, ``position_peak_db``
    (relative), ``position_bandwidth_hz``, ``position_phase_margin_deg``, ``position_gain_margin_db``.
    """
    name: str
    phase_margin_deg: float
    gain_margin_db: float
    f_gain_crossover_hz: float
    f_phase_crossover_hz: float
    bandwidth_hz: float
    peak_db: float
    f_peak_hz: float
    K_v: float = math.nan
    position_peak_db: float = math.nan
    position_bandwidth_hz: float = math.nan
    position_phase_margin_deg: float = math.nan
    position_gain_margin_db: float = math.nan
    phase_margin_mode: str = ""
    gain_margin_mode: str = ""

    def as_dict(self) -> dict:
        return {k: (v if isinstance(v, str) else float(v)) for k, v in dataclasses.asdict(self).items()}

    def speed_violation(self, req: TuneRequirements) -> float:
        """Normalised shortfall of the speed-loop requirements (0: met)."""
        return (max(0.0, req.phase_margin_deg - self.phase_margin_deg) / req.phase_margin_deg
                + max(0.0, req.gain_margin_db - self.gain_margin_db) / max(req.gain_margin_db, 1.0)
                + max(0.0, self.peak_db - req.max_peak_db) / max(req.max_peak_db, 1.0))

    def position_violation(self, req: TuneRequirements) -> float:
        """Normalised shortfall of the position-loop requirements (0: met)."""
        lim = req.position_peak_db + req.position_tolerance_db
        return (max(0.0, self.position_peak_db - lim)
                + max(0.0, req.phase_margin_deg - self.position_phase_margin_deg) / req.phase_margin_deg
                + max(0.0, req.gain_margin_db - self.position_gain_margin_db) / max(req.gain_margin_db, 1.0))


class TuningInfeasibleError(ValueError):
    """No settings meet the requirements; the message names the case (pose) and the limiting resonance."""

    def __init__(self, message: str, case: str = "", resonance_hz: float = math.nan, requirement: str = ""):
        self.case, self.resonance_hz, self.requirement = case, resonance_hz, requirement
        super().__init__(message)


# ------------------------------------------------------------------------------ result ---
@dataclass(frozen=True)
class TuneResult:
    """The tuned settings of one axis and the figures before and after.

    ``settings`` the common speed-loop settings, ``K_v`` (1/s) the position gain feasible for this
    axis alone, ``before``/``after`` per case (:class:`CaseEvaluation`), ``clusters`` the plant
    resonances found, ``notched`` the clusters that got a notch in the result, ``info`` how the
    optimiser ran (evaluations, start point, objective).
    """
    axis: str
    drives: tuple[str, ...]
    settings: SpeedSettings
    K_v: float
    requirements: TuneRequirements
    before: tuple[CaseEvaluation, ...]
    after: tuple[CaseEvaluation, ...]
    clusters: tuple[ResonanceCluster, ...] = ()
    notched: tuple[ResonanceCluster, ...] = ()
    info: dict = field(default_factory=dict)

    @property
    def worst_bandwidth_hz(self) -> float:
        return min(e.bandwidth_hz for e in self.after)

    @property
    def worst_bandwidth_before_hz(self) -> float:
        return min(e.bandwidth_hz for e in self.before)

    @property
    def worst_case(self) -> str:
        return min(self.after, key=lambda e: e.bandwidth_hz).name

    def machine_values(self, K_v: float | None = None) -> dict:
        """Dotted machine keys of the result (every drive of the axis), for ``Machine.with_values``."""
        kv = self.K_v if K_v is None else K_v
        out = {}
        for d in self.drives:
            out[f"drives.{d}.control.K_pn"] = float(self.settings.K_pn)
            out[f"drives.{d}.control.T_nn"] = float(self.settings.T_nn)
            out[f"drives.{d}.control.current_filters"] = [dataclasses.asdict(f) for f in self.settings.filters]
            out[f"drives.{d}.control.K_v"] = float(kv)
        return out

    def with_K_v(self, K_v: float, after: Sequence[CaseEvaluation]) -> "TuneResult":
        return dataclasses.replace(self, K_v=float(K_v), after=tuple(after))

    def as_dict(self) -> dict:
        return {"axis": self.axis, "drives": list(self.drives), "settings": self.settings.as_dict(),
                "K_v": self.K_v, "requirements": dataclasses.asdict(self.requirements),
                "worst_bandwidth_hz": self.worst_bandwidth_hz,
                "worst_bandwidth_before_hz": self.worst_bandwidth_before_hz, "worst_case": self.worst_case,
                "before": [e.as_dict() for e in self.before], "after": [e.as_dict() for e in self.after],
                "clusters": [c.as_dict() for c in self.clusters], "notched": [c.as_dict() for c in self.notched],
                "info": dict(self.info)}
