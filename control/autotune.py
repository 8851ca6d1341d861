"""Pose-robust commissioning of one axis from plant frequency responses (no Exudyn in here).

Input: the plant FRFs of an axis at several poses (drive torques -> motor speeds, optionally
torques -> fed-back positions), from the linearised machine or measured; output: speed-loop
gains ``K_pn``, ``T_nn``, current-setpoint filters (a PT2 low-pass and notches) common to all
drives of the axis, and the position gain ``K_v``, chosen so that the *worst* pose still meets
the requirements while the worst-pose speed-loop bandwidth is as high as possible.

Loops (all drives of the axis with the same speed-loop settings, the gantry and main-sub
couplings in the MIMO plant and, for main-sub, the torque equalisation in the controller)::

    tau = B F_n w_set - E w,      w = G tau                         (n drives)
    B = K_T T_i H_n D_n A,  A = c (I - c K_T^-1 Q K_T)^-1 K_T^-1,  E = B M_n + K_T Y_e

as :func:`feeddrive.control.freqresp.close_speed_loops` (``c`` the speed controller incl. filters,
``Q`` the main-sub equalisation, ``T_i``/``Y_e`` the closed current loop, delays, holds). Per case:

* **margins**: the loops broken at the torques along the axis' symmetry modes ``v`` (common mode,
  gantry antiphase, main/sub antiphase and their combination: Helmert x Hadamard vectors over the
  gantry units and the main-sub pairs), ``L_v = v^T (S^-1 - I) v`` with ``S = (I + E G)^-1``: for a
  machine symmetric in its drives these are the exact decoupled loops (characteristic loci; the
  off-diagonal modal coupling of the reference machine is below 1e-6 of the loop gain). Margins by
  :func:`~feeddrive.analysis.metrics.stability_margins` (phase margin: angular distance from -1 at every gain crossover; gain
  margin at the -180 deg crossings with ``|L| < 1``; an encirclement of -1 found on the grid gives
  a negative gain margin); the worst mode counts;
* **speed bandwidth and peak**: the axis' closed speed loop ``T 1`` (every drive gets the same speed
  setpoint, as from the axis' position controllers), per drive: -3 dB bandwidth and resonance
  peak relative to the low-frequency gain; the worst drive counts;
* **position loop**: closed as in :func:`~feeddrive.control.freqresp.close_position_loops` with the
  common ``K_v``; per fed-back position the peak of the axis response (relative to DC) and, broken
  along the gantry modes of the position-controlled drives, the margins.

A case measured on a machine (:meth:`PlantCase.measured`) is a SISO FRF of the axis' common
mode: speed of the guide drive per motor torque applied equally to all drives of the axis. It is
evaluated as one drive with that plant (the loops of identical drives driven identically), its
position with the motor encoder (``x = w/(j w motor_per_load)``).

Method (:func:`tune_axis_loops`), deterministic:

1. **Resonances** (:func:`resonance_clusters`): the peaks of ``|G_ii|`` and of the common mode
   ``|sum_j G_ij|`` of every drive at every case (:func:`~feeddrive.analysis.metrics.plant_resonances`,
   prominence >= 3 dB, in ``[notch_min_hz, notch_max_hz]``), clustered in frequency order (a cluster
   reaches at most ``cluster_tolerance``, relative, above its lowest member). Up to ``max_notches`` of the ``max_candidates`` most prominent
   clusters get a notch, chosen by greedy forward selection (add the notch that most improves the
   best start-grid design of step 2 (depths 0 and 0.5 tried), while it improves): centred at
   the geometric mean of the cluster's extreme frequencies, pole damping
   ``max(min_notch_damping, (f_hi - f_lo)/f_c)`` so that the notch covers the pose spread; its depth
   (``zero_damping / damping``: 0 a full notch, 1 none) is an optimisation variable.
2. **Speed loop**: a deterministic start grid over the rigid-body crossover ``f_c`` (``K_pn = J 2 pi f_c``
   with ``J`` estimated from the plant's mass line, ``T_nn = 4/(2 pi f_c)``; the present settings
   are a further start point when they fit the parameterisation), then Nelder-Mead on
   ``x = [ln K_pn, ln T_nn, ln f_lowpass, depth_1..k]`` within :class:`TuneBounds`, minimising
   ``-ln(worst-pose bandwidth) + 100 * violation`` (the normalised sum of margin and peak shortfalls
   over all cases and drives). Notches the optimiser left shallower than ``drop_notch_depth`` are
   removed if the margins stay met. ``T_nn`` is bounded above (default 20 ms): bandwidth alone
   would drive it to a pure P controller. If the optimum still violates a requirement, or its worst-pose
   bandwidth is below ``min_bandwidth_hz``, :class:`TuningInfeasibleError` names the case (pose),
   the violated requirement and the plant resonance nearest to where it is violated (or that none
   is near: then the loop delays limit it).
3. **Position gain**: the largest ``K_v`` (scan over a log grid, then bisection) for which every case
   meets the position-loop peak ``<= position_peak_db + position_tolerance_db`` and the margins.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from scipy.optimize import minimize

from ..machine import CurrentFilterCfg
from ..analysis.metrics import bandwidth, plant_resonances, resonance_peak, stability_margins
from .drive import DrivePars
from .filters import from_filter_cfg
from .freqresp import drive_responses, equalisation_matrix, pi_response
from .mainsub import MainSubPars
from .pi import PIPars

__all__ = ["TuneRequirements", "TuneBounds", "PlantCase", "ResonanceCluster", "SpeedSettings",
           "CaseEvaluation", "TuneResult", "TuningInfeasibleError", "default_frequencies",
           "resonance_clusters", "notch_filters", "refine_frequencies", "symmetry_modes",
           "AxisLoops", "evaluate", "tune_axis_loops", "largest_position_gain"]

_BIG = 100.0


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
    """
    name: str
    f: np.ndarray
    G: np.ndarray
    G_x: np.ndarray | None = None
    kind: str = "model"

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

    @classmethod
    def measured(cls, name: str, f, H) -> "PlantCase":
        """A measured common-mode FRF ``H`` (rad/s per N m on every drive) as a 1-drive case."""
        H = np.asarray(H, complex)
        return cls(name, np.asarray(f, float), H.reshape(-1, 1, 1), None, "measured")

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


def resonance_clusters(cases: Sequence[PlantCase], bounds: TuneBounds = TuneBounds(), *,
                       prominence_db: float = 3.0) -> list[ResonanceCluster]:
    """Plant resonances over all cases, clustered (module docstring, step 1); sorted by frequency."""
    found: list[tuple[float, float, str]] = []
    for c in cases:
        curves = [c.G[:, i, i] for i in range(c.G.shape[1])] + list(c.common_mode().T)
        for H in curves:
            for r in plant_resonances(c.f, H, prominence_db=prominence_db,
                                      f_range=(bounds.notch_min_hz, bounds.notch_max_hz)):
                found.append((r.f_hz, r.prominence_db, c.name))
    found.sort()
    clusters: list[list[tuple[float, float, str]]] = []
    for item in found:
        if clusters and item[0] <= clusters[-1][0][0] * (1.0 + bounds.cluster_tolerance):
            clusters[-1].append(item)
        else:
            clusters.append([item])
    out = []
    for cl in clusters:
        lo, hi = cl[0][0], cl[-1][0]
        members = {}
        for fr, _, name in cl:
            members.setdefault(name, fr)
        out.append(ResonanceCluster(lo, hi, math.sqrt(lo * hi), max(p for _, p, _ in cl),
                                    tuple(sorted(members.items(), key=lambda m: m[1]))))
    return out


def notch_filters(clusters: Sequence[ResonanceCluster], depths: Sequence[float],
                  bounds: TuneBounds = TuneBounds()) -> list[CurrentFilterCfg]:
    """One notch per cluster: centre ``f_center``, damping covering the spread, ``zero_damping = depth * damping``."""
    out = []
    for c, depth in zip(clusters, depths):
        d = max(bounds.min_notch_damping, (c.f_hi - c.f_lo) / c.f_center)
        out.append(CurrentFilterCfg(type="notch", frequency=float(c.f_center), damping=float(d),
                                    zero_frequency=0.0, zero_damping=float(d * min(max(depth, 0.0), 1.0))))
    return out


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


# ---------------------------------------------------------------------------- loops ---
def _diag_vec(rs, attr, n_f):
    return np.stack([np.broadcast_to(np.asarray(getattr(r, attr), complex), (n_f,)) for r in rs], axis=-1)


def symmetry_modes(drives: Sequence[DrivePars], main_sub: Sequence[MainSubPars] = ()) -> tuple[np.ndarray, tuple[str, ...]]:
    """Orthonormal modal vectors of an axis (columns, drives in the given order) and their names:
    common mode, gantry antiphase, main/sub antiphase (see the module docstring)."""
    names = [d.name for d in drives]
    V, modes, _, _ = _symmetry_modes(names, main_sub, [1.0 if d.position_control else 0.0 for d in drives])
    return V, modes


def refine_frequencies(frf, f, V: np.ndarray | None = None, *, max_phase_step_deg: float = 10.0,
                       max_mag_step_db: float = 2.0, max_points: int = 8000, max_rounds: int = 14):
    """A grid that resolves lightly damped resonances and antiresonances of a plant.

    Parameters
    ----------
    frf : callable
        ``frf(f) -> (n_f, n, n)`` complex plant response at the frequencies ``f`` (Hz).
    f : array
        Starting grid, Hz, increasing.
    V : (n, m) array, optional
        Modal vectors; the curves ``v^T G v`` are checked too (their zeros can be sharp where the
        entries are smooth).

    Returns ``(f, G)``: every interval where an entry or modal curve turns by more than
    ``max_phase_step_deg`` or changes by more than ``max_mag_step_db`` is halved (geometric mean),
    round by round, up to ``max_points`` points or ``max_rounds`` rounds.
    """
    f = np.asarray(f, float)
    G = np.asarray(frf(f), complex)

    def curves(G):
        c = G.reshape(G.shape[0], -1)
        if V is not None:
            c = np.hstack([c, np.einsum("ik,fij,jk->fk", V, G, V)])
        return c

    for _ in range(max_rounds):
        c = curves(G)
        with np.errstate(divide="ignore", invalid="ignore"):
            r = c[1:] / c[:-1]
            dphi = np.degrees(np.abs(np.angle(r)))
            dmag = np.abs(20.0 * np.log10(np.abs(r)))
        bad = np.nonzero(np.any((np.nan_to_num(dphi, nan=0.0) > max_phase_step_deg)
                                | (np.nan_to_num(dmag, nan=0.0, posinf=0.0) > max_mag_step_db), axis=1)
                         & (f[1:] / f[:-1] > 1.0 + 1e-7))[0]
        if bad.size == 0 or f.size + bad.size > max_points:
            break
        f_new = np.sqrt(f[bad] * f[bad + 1])
        G_new = np.asarray(frf(f_new), complex)
        order = np.argsort(np.concatenate([f, f_new]), kind="stable")
        f = np.concatenate([f, f_new])[order]
        G = np.concatenate([G, G_new])[order]
    return f, G


def _helmert(k: int) -> np.ndarray:
    """Orthonormal ``k x k`` basis, first column ``1/sqrt(k)`` (Helmert)."""
    H = np.zeros((k, k))
    H[:, 0] = 1.0 / math.sqrt(k)
    for j in range(1, k):
        H[:j, j] = 1.0 / math.sqrt(j * (j + 1))
        H[j, j] = -j / math.sqrt(j * (j + 1))
    return H


def _symmetry_modes(names, main_sub, pc):
    """Modal vectors of an axis: gantry units (a drive or a main-sub pair) x within the pair.

    Returns ``(V, names, Vp, position_names)``: columns of ``V`` (n x n, orthonormal) span the
    drives, those of ``Vp`` the position-controlled drives (k x k). Common mode first.
    """
    n = len(names)
    pairs = {p.main: p.sub for p in main_sub}
    subs = set(pairs.values())
    units = [[names.index(d)] + ([names.index(pairs[d])] if d in pairs else []) for d in names if d not in subs]
    k = len(units)
    across = ["common"] + (["gantry antiphase"] if k == 2 else [f"gantry differential {j}" for j in range(1, k)])
    Ha = _helmert(k)
    sizes = {len(u) for u in units}
    if sizes == {1}:
        V = np.zeros((n, k))
        for a, u in enumerate(units):
            V[u[0]] = Ha[a]
        mode_names = tuple(across)
    elif sizes == {2}:
        Hw = np.array([[1.0, 1.0], [1.0, -1.0]]) / math.sqrt(2.0)
        V = np.zeros((n, 2 * k))
        mode_names = []
        for j, wname in enumerate(("", "main/sub antiphase")):
            for i, aname in enumerate(across):
                col = j * k + i
                for a, u in enumerate(units):
                    for b, idx in enumerate(u):
                        V[idx, col] = Ha[a, i] * Hw[b, j]
                mode_names.append(aname if not wname else (wname if aname == "common" else f"{aname} + {wname}"))
        mode_names = tuple(mode_names)
    else:  # mixed units: one loop per drive (no symmetry to use)
        V, mode_names = np.eye(n), tuple(names)
    Vp = Ha if int(sum(pc)) == k else np.eye(int(sum(pc)))
    pnames = tuple(across) if int(sum(pc)) == k else tuple(n_ for n_, c in zip(names, pc) if c)
    return V, mode_names, Vp, pnames


class AxisLoops:
    """Precomputed controller responses of an axis for a set of cases (everything except ``C_n``).

    Parameters
    ----------
    drives : sequence of DrivePars
        The axis' drives in the order of the cases' ``G`` (their own speed gains/filters are ignored).
    main_sub : sequence of MainSubPars
        Couplings among ``drives``.
    cases : sequence of PlantCase
        A "measured" case uses the first drive alone.
    """

    def __init__(self, drives: Sequence[DrivePars], main_sub: Sequence[MainSubPars], cases: Sequence[PlantCase]):
        self.drives = tuple(drives)
        self.main_sub = tuple(main_sub)
        self.cases = tuple(cases)
        if not self.drives or not self.cases:
            raise ValueError("AxisLoops: expected at least one drive and one case")
        self.speed_cycle = self.drives[0].speed.cycle
        self._pre = [self._prepare(c) for c in self.cases]
        self._cache: dict = {}

    def _prepare(self, case: PlantCase) -> dict:
        drives = self.drives if case.kind == "model" else self.drives[:1]
        main_sub = self.main_sub if case.kind == "model" else ()
        n = len(drives)
        if case.G.shape[1] != n:
            raise ValueError(f"case {case.name!r}: G has {case.G.shape[1]} drives, expected {n} "
                             f"({', '.join(d.name for d in drives)})")
        f = case.f
        rs = [drive_responses(d, f) for d in drives]
        names = [d.name for d in drives]
        Q = equalisation_matrix(f, names, main_sub)
        kT = np.array([r.k_T for r in rs])
        mpl = np.array([r.motor_per_load for r in rs])
        if case.G_x is None:
            s_ = 2j * np.pi * f
            G_x = case.G / (s_[:, None, None] * mpl[None, :, None])
        else:
            G_x = case.G_x
        pc = np.array([1.0 if d.position_control else 0.0 for d in drives])
        P = np.eye(n)
        mains = {p.sub: p.main for p in main_sub}
        for i, d in enumerate(drives):
            if not d.position_control:
                P[i, :] = 0.0
                P[i, names.index(mains[d.name])] = 1.0
        if case.kind == "measured":
            pc[:] = 1.0
        V, modes, Vp, pmodes = _symmetry_modes(names, main_sub, pc)
        return dict(V=V, modes=modes, Vp=Vp, pmodes=pmodes, f=f, G=case.G, G_x=G_x, n=n, kT=kT, mpl=mpl, Q=Q,
                    has_Q=bool(main_sub),
                    Ti=_diag_vec(rs, "T_i", f.size), Ye=_diag_vec(rs, "Y_e", f.size),
                    Hn=_diag_vec(rs, "H_n", f.size), Dn=_diag_vec(rs, "D_n", f.size),
                    Mn=_diag_vec(rs, "M_n", f.size), Fn=_diag_vec(rs, "F_n", f.size),
                    Dp=_diag_vec(rs, "D_p", f.size), Hp=_diag_vec(rs, "H_p", f.size),
                    Mp=_diag_vec(rs, "M_p", f.size), pc=pc, P=P)

    def controller(self, s: SpeedSettings, f) -> np.ndarray:
        """``C_n(f)``: PI times the current-setpoint filters (speed cycle), N m per rad/s."""
        T = self.speed_cycle
        C = pi_response(PIPars(s.K_pn, s.T_nn, T), f)
        for i, flt in enumerate(s.filters):
            C = C * from_filter_cfg(flt, T, "tuner", f"current_filters[{i}]").frequency_response(f)
        return C

    def speed_matrices(self, k: int, s: SpeedSettings):
        """``(S, B_F, T, LE)`` of case ``k``: input sensitivity ``S = (I + LE)^-1``, setpoint->torque
        ``B F_n``, the axis' closed speed loop ``T = G S B F_n 1`` (n_f, n: every drive the same speed
        setpoint) and the loop matrix at the torques ``LE = E G``.

        The last few results are kept (per instance) for the position-gain search.
        """
        key = (k, s)
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        p = self._pre[k]
        n, f = p["n"], p["f"]
        c = self.controller(s, f)
        I = np.eye(n)
        kT = p["kT"]
        g = kT[None, :] * p["Ti"] * p["Hn"] * p["Dn"]          # (n_f, n): K_T T_i H_n D_n
        if p["has_Q"]:
            M = I[None] - c[:, None, None] * (p["Q"] * kT[None, None, :] / kT[None, :, None])
            A = c[:, None, None] * np.linalg.solve(M, np.broadcast_to(np.diag(1.0 / kT), M.shape))
            B = g[:, :, None] * A
            E = B * p["Mn"][:, None, :]
            E[:, range(n), range(n)] += kT[None, :] * p["Ye"]
            LE = E @ p["G"]
            BF = B * p["Fn"][:, None, :]
        else:                                                  # diagonal controller: scale rows
            b = g * c[:, None] / kT[None, :]
            LE = (b * p["Mn"] + kT[None, :] * p["Ye"])[:, :, None] * p["G"]
            BF = np.zeros((f.size, n, n), complex)
            BF[:, range(n), range(n)] = b * p["Fn"]
        S = np.linalg.inv(I[None] + LE)
        T = np.einsum("fij,fj->fi", p["G"], np.einsum("fij,fj->fi", S, BF.sum(axis=2)))
        if len(self._cache) > 4 * len(self.cases):
            self._cache.clear()
        self._cache[key] = out = (S, BF, T, LE)
        return out

    def modal_loops(self, k: int, s: SpeedSettings) -> tuple[np.ndarray, tuple[str, ...]]:
        """``(n_f, n_modes)`` loops of case ``k`` broken at the torques along the symmetry modes, and their names."""
        p = self._pre[k]
        LE = self.speed_matrices(k, s)[3]
        V = p["V"]
        return np.einsum("ik,fij,jk->fk", V, LE, V), p["modes"]

    def evaluate_speed(self, k: int, s: SpeedSettings) -> CaseEvaluation:
        """Speed-loop figures of case ``k`` (module docstring)."""
        p = self._pre[k]
        f = p["f"]
        _, _, Tax, LE = self.speed_matrices(k, s)
        V = p["V"]
        pm, gm, fg, fp, mode_pm, mode_gm = math.inf, math.inf, math.nan, math.nan, "", ""
        for i, name in enumerate(p["modes"]):
            L = np.einsum("i,fij,j->f", V[:, i], LE, V[:, i])
            m = stability_margins(f, L)
            if m.phase_margin_deg < pm:
                pm, fg, mode_pm = m.phase_margin_deg, m.f_gain_crossover_hz, name
            if m.gain_margin_db < gm:
                gm, fp, mode_gm = m.gain_margin_db, m.f_phase_crossover_hz, name
        bw, pk, fpk = math.inf, -math.inf, math.nan
        for i in range(p["n"]):
            b = bandwidth(f, Tax[:, i])
            bw = min(bw, f[-1] if math.isnan(b) else b)
            r = resonance_peak(f, Tax[:, i])
            if r.relative_db > pk:
                pk, fpk = r.relative_db, r.f_hz
        return CaseEvaluation(self.cases[k].name, pm, gm, fg, fp, bw, pk, fpk, phase_margin_mode=mode_pm,
                              gain_margin_mode=mode_gm)

    def position_matrices(self, k: int, s: SpeedSettings, K_v: float):
        """``(Lp, Tx)`` of case ``k``: position loop matrix (broken at the position-controller
        outputs) and the axis' closed position loop per fed-back position (common setpoint)."""
        p = self._pre[k]
        n = p["n"]
        S, BF, _, _ = self.speed_matrices(k, s)
        X = p["G_x"] @ (S @ BF) @ p["P"]
        Kd = p["Dp"] * p["Hp"] * (K_v * p["mpl"] * p["pc"])[None, :]
        Lp = Kd[:, :, None] * (p["Mp"][:, :, None] * X)
        Sp = np.linalg.inv(np.eye(n)[None] + Lp)
        W = Sp * Kd[:, None, :]
        return Lp, (X @ W).sum(axis=2)

    def position_modal_loops(self, k: int, s: SpeedSettings, K_v: float) -> tuple[np.ndarray, tuple[str, ...]]:
        """``(n_f, n_modes)`` position loops of case ``k`` along the gantry modes, and their names."""
        p = self._pre[k]
        Lp, _ = self.position_matrices(k, s, K_v)
        idx = np.nonzero(p["pc"])[0]
        Lpc = Lp[:, idx][:, :, idx]
        Vp = p["Vp"]
        return np.einsum("ik,fij,jk->fk", Vp, Lpc, Vp), p["pmodes"]

    def evaluate_position(self, k: int, s: SpeedSettings, K_v: float, speed: CaseEvaluation | None = None
                          ) -> CaseEvaluation:
        """Speed- and position-loop figures of case ``k`` with the common position gain ``K_v`` (1/s)."""
        speed = self.evaluate_speed(k, s) if speed is None else speed
        f = self._pre[k]["f"]
        _, Tx = self.position_matrices(k, s, K_v)
        pk, bw, pm, gm = -math.inf, math.inf, math.inf, math.inf
        for i in range(Tx.shape[1]):
            r = resonance_peak(f, Tx[:, i])
            pk = max(pk, r.relative_db)
            b = bandwidth(f, Tx[:, i])
            bw = min(bw, f[-1] if math.isnan(b) else b)
        Lm, _ = self.position_modal_loops(k, s, K_v)
        for j in range(Lm.shape[1]):
            m = stability_margins(f, Lm[:, j])
            pm, gm = min(pm, m.phase_margin_deg), min(gm, m.gain_margin_db)
        return dataclasses.replace(speed, K_v=float(K_v), position_peak_db=pk, position_bandwidth_hz=bw,
                                   position_phase_margin_deg=pm, position_gain_margin_db=gm)


def evaluate(loops: AxisLoops, s: SpeedSettings, K_v: float | None = None) -> list[CaseEvaluation]:
    """Figures of every case (speed loop; with ``K_v`` also the position loop)."""
    if K_v is None:
        return [loops.evaluate_speed(k, s) for k in range(len(loops.cases))]
    return [loops.evaluate_position(k, s, K_v) for k in range(len(loops.cases))]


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


# ----------------------------------------------------------------------------- tuning ---
def _inertia_estimate(loops: AxisLoops) -> float:
    """Motor-side inertia per drive from the mass line ``1/(w |G 1|)`` in 5..20 Hz (median), kg m^2."""
    vals = []
    for c in loops.cases:
        band = (c.f >= 5.0) & (c.f <= 20.0)
        if not band.any():
            band = np.arange(c.f.size) < max(3, c.f.size // 20)
        H = c.common_mode()[band]
        w = 2 * np.pi * c.f[band]
        vals.extend((1.0 / (w[:, None] * np.abs(H))).ravel())
    return float(np.median(vals))


def _nearest_resonance(f_hz: float, clusters: Sequence[ResonanceCluster]) -> ResonanceCluster | None:
    if not clusters or not math.isfinite(f_hz):
        return None
    return min(clusters, key=lambda c: min(abs(math.log(c.f_lo / f_hz)), abs(math.log(c.f_hi / f_hz))))


def _explain(e: CaseEvaluation, req: TuneRequirements, clusters, what: str = "speed") -> tuple[str, float, str]:
    """(text, resonance Hz, requirement) for the worst violation of a case."""
    if what == "position":
        lim = req.position_peak_db + req.position_tolerance_db
        items = [(e.position_peak_db - lim, f"position-loop peak {e.position_peak_db:.2f} dB > {lim:g} dB",
                  e.position_bandwidth_hz, "position_peak_db")]
    else:
        items = [((req.phase_margin_deg - e.phase_margin_deg) / req.phase_margin_deg,
                  f"phase margin {e.phase_margin_deg:.1f} deg < {req.phase_margin_deg:g} deg "
                  f"(gain crossover {e.f_gain_crossover_hz:.1f} Hz)", e.f_gain_crossover_hz, "phase_margin_deg"),
                 ((req.gain_margin_db - e.gain_margin_db) / max(req.gain_margin_db, 1.0),
                  f"gain margin {e.gain_margin_db:.1f} dB < {req.gain_margin_db:g} dB "
                  f"(phase crossover {e.f_phase_crossover_hz:.1f} Hz)", e.f_phase_crossover_hz, "gain_margin_db"),
                 ((e.peak_db - req.max_peak_db) / max(req.max_peak_db, 1.0),
                  f"closed speed loop peak {e.peak_db:.2f} dB > {req.max_peak_db:g} dB at {e.f_peak_hz:.1f} Hz",
                  e.f_peak_hz, "max_peak_db")]
    v, text, f_at, key = max(items, key=lambda t: t[0])
    cl = _nearest_resonance(f_at, clusters)
    if cl is None:
        return text + "; no plant resonance found in the notch range", math.nan, key
    span = f"{cl.f_center:.1f} Hz ({cl.f_lo:.1f}-{cl.f_hi:.1f} Hz over the cases)"
    if cl.f_lo / 1.5 <= f_at <= cl.f_hi * 1.5:
        return text + f"; limiting plant resonance {span}", cl.f_center, key
    return (text + f"; not near a plant resonance (nearest {span}): the loop's delays and lags limit it",
            cl.f_center, key)


def _req_text(req: TuneRequirements) -> str:
    t = (f"phase margin >= {req.phase_margin_deg:g} deg, gain margin >= {req.gain_margin_db:g} dB, "
         f"closed speed loop peak <= {req.max_peak_db:g} dB")
    return t + (f", bandwidth >= {req.min_bandwidth_hz:g} Hz" if req.min_bandwidth_hz > 0 else "")


def tune_axis_loops(loops: AxisLoops, requirements: TuneRequirements = TuneRequirements(),
                    bounds: TuneBounds = TuneBounds(), *, axis: str = "",
                    before: SpeedSettings | None = None, K_v_before: float | None = None) -> TuneResult:
    """Tune the speed loop and the position gain of an axis over the cases of ``loops`` (module docstring).

    ``before``/``K_v_before``: the present settings, evaluated for the comparison (default: the
    first drive's). Raises :class:`TuningInfeasibleError`.
    """
    req, bd = requirements, bounds
    d0 = loops.drives[0]
    if before is None:
        before = SpeedSettings(d0.K_pn, d0.T_nn, tuple(d0.current_filters))
    K_v_before = d0.K_v if K_v_before is None else K_v_before
    clusters = resonance_clusters(loops.cases, bd)
    J = _inertia_estimate(loops)
    kp_lo, kp_hi = J * 2 * math.pi * bd.K_pn_factor[0], J * 2 * math.pi * bd.K_pn_factor[1]
    n_evals = [0]
    notched: list[ResonanceCluster] = []

    def settings(x, notched=notched) -> SpeedSettings:
        kp = float(np.clip(math.exp(x[0]), kp_lo, kp_hi))
        tn = float(np.clip(math.exp(x[1]), *bd.T_nn))
        flp = float(np.clip(math.exp(x[2]), *bd.lowpass_hz))
        depths = [float(np.clip(v, 0.0, 1.0)) for v in x[3:3 + len(notched)]]
        filt = [CurrentFilterCfg(type="lowpass", frequency=flp, damping=bd.lowpass_damping)]
        filt += notch_filters(notched, depths, bd)
        return SpeedSettings(kp, tn, tuple(filt))

    def score(s: SpeedSettings):
        n_evals[0] += 1
        ev = evaluate(loops, s)
        viol = sum(e.speed_violation(req) for e in ev)
        bw = min(e.bandwidth_hz for e in ev)
        return -math.log(max(bw, 1e-3)) + _BIG * viol, viol, bw, ev

    def start_grid(cands):
        """Best of a deterministic grid over the rigid-body crossover, notches on ``cands`` of depth 0 or 0.5."""
        starts = []
        for depth in ((0.0, 0.5) if cands else (0.0,)):
            for fc in np.geomspace(2.0, 500.0, 25):
                x = [math.log(J * 2 * math.pi * fc), math.log(float(np.clip(4.0 / (2 * math.pi * fc), *bd.T_nn))),
                     math.log(min(bd.lowpass_hz[1], max(bd.lowpass_hz[0], 2000.0)))] + [depth] * len(cands)
                starts.append((score(settings(x, cands))[:3], x))
        feasible = [s for s in starts if s[0][1] == 0.0]
        return max(feasible, key=lambda s: s[0][2]) if feasible else min(starts, key=lambda s: s[0][0])

    # 1. notches: greedy forward selection among the most prominent clusters
    candidates = sorted(clusters, key=lambda c: -c.prominence_db)[:max(bd.max_candidates, bd.max_notches)]
    best = start_grid([])
    while len(notched) < bd.max_notches:
        trials = [(start_grid(sorted(notched + [c], key=lambda c_: c_.f_center)), c)
                  for c in candidates if c not in notched]
        if not trials:
            break
        b_trial, c_trial = min(trials, key=lambda t: t[0][0][0])
        if b_trial[0][0] >= best[0][0] - 1e-3:
            break
        notched.append(c_trial)
        notched.sort(key=lambda c_: c_.f_center)
        best = b_trial
    k_notch = len(notched)
    x0 = np.array(best[1], float)
    # the present settings as a start point too, when the parameterisation can express them
    lp = [f for f in before.filters if f.type == "lowpass"]
    if (len(lp) == len(before.filters) <= 1 and all(f.damping == bd.lowpass_damping for f in lp)
            and kp_lo <= before.K_pn <= kp_hi and bd.T_nn[0] <= before.T_nn <= bd.T_nn[1]
            and all(bd.lowpass_hz[0] <= f.frequency <= bd.lowpass_hz[1] for f in lp)):
        x_b = [math.log(before.K_pn), math.log(before.T_nn),
               math.log(lp[0].frequency if lp else bd.lowpass_hz[1])] + [1.0] * k_notch
        if score(settings(x_b))[0] < best[0][0]:
            x0 = np.array(x_b, float)
            best = ((score(settings(x_b))[:3]), x_b)
    # 2. Nelder-Mead on the log parameters
    lo = [math.log(kp_lo), math.log(bd.T_nn[0]), math.log(bd.lowpass_hz[0])] + [0.0] * k_notch
    hi = [math.log(kp_hi), math.log(bd.T_nn[1]), math.log(bd.lowpass_hz[1])] + [1.0] * k_notch
    step = np.array([0.3, 0.4, 0.3] + [0.3] * k_notch)
    simplex = [x0] + [np.clip(x0 + np.eye(x0.size)[i] * step[i], lo, hi) for i in range(x0.size)]
    for i in range(1, len(simplex)):  # a step that hit a bound goes the other way
        if np.allclose(simplex[i], x0):
            simplex[i] = np.clip(x0 - np.eye(x0.size)[i - 1] * step[i - 1], lo, hi)
    res = minimize(lambda x: score(settings(x))[0], x0, method="Nelder-Mead", bounds=list(zip(lo, hi)),
                   options=dict(initial_simplex=np.array(simplex), maxiter=bd.max_iterations,
                                maxfev=bd.max_iterations * 2, xatol=1e-3, fatol=1e-4))
    x_best = res.x if res.fun <= best[0][0] else x0
    cost, viol, bw, ev = score(settings(x_best))
    # drop notches the optimiser made shallow, if the requirements stay met
    for i in range(k_notch):
        if x_best[3 + i] >= bd.drop_notch_depth:
            x_try = np.array(x_best)
            x_try[3 + i] = 1.0
            c2, v2, bw2, ev2 = score(settings(x_try))
            if v2 == 0.0 and bw2 >= 0.99 * bw:
                x_best, cost, viol, bw, ev = x_try, c2, v2, bw2, ev2
    s_best = settings(x_best)
    kept = tuple(c for c, dpt in zip(notched, list(x_best[3:3 + k_notch])) if dpt < 1.0)
    s_best = SpeedSettings(s_best.K_pn, s_best.T_nn, tuple(f for f in s_best.filters
                                                          if f.type == "lowpass" or f.zero_damping < f.damping))
    if viol > 0.0:
        worst = max(ev, key=lambda e: e.speed_violation(req))
        text, f_res, key = _explain(worst, req, clusters)
        raise TuningInfeasibleError(
            f"axis {axis or '?'}: no speed-loop settings meet the requirements ({_req_text(req)}) at every "
            f"pose; best found (K_pn {s_best.K_pn:.4g} N m s/rad, T_nn {s_best.T_nn * 1e3:.3g} ms) fails at "
            f"{worst.name}: {text}", worst.name, f_res, key)
    if bw < req.min_bandwidth_hz:
        worst = min(ev, key=lambda e: e.bandwidth_hz)
        # what stops more gain: the first requirement violated when K_pn is raised by half
        up = dataclasses.replace(s_best, K_pn=s_best.K_pn * 1.5)
        ev_up = evaluate(loops, up)
        lim = max(ev_up, key=lambda e: e.speed_violation(req))
        text, f_res, _ = _explain(lim, req, clusters)
        raise TuningInfeasibleError(
            f"axis {axis or '?'}: the bandwidth target {req.min_bandwidth_hz:g} Hz cannot be met ({_req_text(req)}): "
            f"the best worst-pose bandwidth is {bw:.1f} Hz at {worst.name} (K_pn {s_best.K_pn:.4g} N m s/rad); "
            f"with 1.5 x K_pn it fails at {lim.name}: {text}", lim.name, f_res, "min_bandwidth_hz")
    # 3. position gain
    K_v, after = largest_position_gain(loops, s_best, req, bd, axis=axis, clusters=clusters)
    before_ev = [loops.evaluate_position(k, before, K_v_before) for k in range(len(loops.cases))]
    info = {"method": "greedy notch selection on a start grid (25 crossover frequencies) + Nelder-Mead "
                      "on log parameters",
            "evaluations": n_evals[0], "objective": float(cost), "start_crossover_hz":
            float(math.exp(x0[0]) / (2 * math.pi * J)), "inertia_estimate_kgm2": J,
            "nelder_mead_success": bool(res.success), "nelder_mead_message": str(res.message)}
    return TuneResult(axis, tuple(d.name for d in loops.drives), s_best, K_v, req, tuple(before_ev),
                      tuple(after), tuple(clusters), kept, info)


def largest_position_gain(loops: AxisLoops, s: SpeedSettings, requirements: TuneRequirements = TuneRequirements(),
                          bounds: TuneBounds = TuneBounds(), *, axis: str = "",
                          clusters: Sequence[ResonanceCluster] = ()) -> tuple[float, list[CaseEvaluation]]:
    """The largest ``K_v`` (1/s) in ``bounds.K_v`` meeting the position-loop requirements at every case.

    Scan over 40 log-spaced values, then 30 bisection steps (relative resolution ~1e-6) between the
    last feasible and the first infeasible one. Returns ``(K_v, evaluations at K_v)``.
    """
    speed = [loops.evaluate_speed(k, s) for k in range(len(loops.cases))]

    def ev_at(kv):
        return [loops.evaluate_position(k, s, kv, speed[k]) for k in range(len(loops.cases))]

    def ok(evs):
        return all(e.position_violation(requirements) == 0.0 for e in evs)

    grid = np.geomspace(bounds.K_v[0], bounds.K_v[1], 40)
    ev0 = ev_at(grid[0])
    if not ok(ev0):
        worst = max(ev0, key=lambda e: e.position_violation(requirements))
        text, f_res, key = _explain(worst, requirements, clusters, "position")
        raise TuningInfeasibleError(f"axis {axis or '?'}: even K_v = {grid[0]:g} 1/s violates the position-loop "
                                    f"requirements at {worst.name}: {text}", worst.name, f_res, key)
    lo, lo_ev, hi = grid[0], ev0, None
    for kv in grid[1:]:
        e = ev_at(kv)
        if ok(e):
            lo, lo_ev = kv, e
        else:
            hi = kv
            break
    if hi is None:
        return float(lo), lo_ev
    for _ in range(30):
        mid = math.sqrt(lo * hi)
        e = ev_at(mid)
        if ok(e):
            lo, lo_ev = mid, e
        else:
            hi = mid
    return float(lo), lo_ev
