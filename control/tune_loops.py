"""Loop evaluation of the axis tuner: closed speed and position loops of an axis over its plant
cases, their margins, bandwidths and peaks (no Exudyn in here).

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
  peak relative to its low-frequency asymptote; the worst drive counts;
* **position loop**: closed as in :func:`~feeddrive.control.freqresp.close_position_loops` with the
  common ``K_v``; per fed-back position the peak and the bandwidth of the axis response (relative
  to its low-frequency asymptote) and, broken along the gantry modes of the position-controlled
  drives, the margins.

The low-frequency asymptotes (:mod:`feeddrive.analysis.asymptote`) are those of the same closed
loops evaluated on the case's plant at :attr:`~feeddrive.control.tune_data.PlantCase.f_low`, far
below the grid (:func:`~feeddrive.analysis.asymptote.asymptote_from_values`), so that a figure
does not depend on where the grid begins and a loop whose zero-frequency gain is below 1 (a plant
with a spring to ground) is measured against that gain; a case without ``f_low`` fits them to
the closed loops' lowest lines.

A case measured on a machine (:meth:`PlantCase.measured`) is a SISO FRF of the axis' common
mode: speed of the guide drive per motor torque applied equally to all drives of the axis. It is
evaluated as one drive with that plant (the loops of identical drives driven identically), its
position with the motor encoder (``x = w/(j w motor_per_load)``).
"""
from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np

from ..analysis.asymptote import asymptote_from_values
from ..analysis.metrics import bandwidth, below_grid, resonance_peak, stability_margins
from .drive import DrivePars
from .filters import from_filter_cfg
from .freqresp import drive_responses, equalisation_matrix, pi_response
from .mainsub import MainSubPars
from .pi import PIPars
from .tune_data import CaseEvaluation, PlantCase, SpeedSettings

__all__ = ["refine_frequencies", "symmetry_modes", "AxisLoops", "evaluate"]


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
        self._pre_low = [None if c.low_case() is None else self._prepare(c.low_case()) for c in self.cases]
        self._cache: dict = {}
        self._cache_low: dict = {}     # of the low frequencies: kept apart, so neither clears the other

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

    def speed_matrices(self, k: int, s: SpeedSettings, low: bool = False):
        """``(S, B_F, T, LE)`` of case ``k``: input sensitivity ``S = (I + LE)^-1``, setpoint->torque
        ``B F_n``, the axis' closed speed loop ``T = G S B F_n 1`` (n_f, n: every drive the same speed
        setpoint) and the loop matrix at the torques ``LE = E G``; ``low``: at the case's ``f_low``.

        The last few results are kept (per instance) for the position-gain search.
        """
        key = (k, s)
        cache = self._cache_low if low else self._cache
        hit = cache.get(key)
        if hit is not None:
            return hit
        p = (self._pre_low if low else self._pre)[k]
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
        if len(cache) > 4 * len(self.cases):
            cache.clear()
        cache[key] = out = (S, BF, T, LE)
        return out

    def modal_loops(self, k: int, s: SpeedSettings) -> tuple[np.ndarray, tuple[str, ...]]:
        """``(n_f, n_modes)`` loops of case ``k`` broken at the torques along the symmetry modes, and their names."""
        p = self._pre[k]
        LE = self.speed_matrices(k, s)[3]
        V = p["V"]
        return np.einsum("ik,fij,jk->fk", V, LE, V), p["modes"]

    def asymptotes(self, k: int, s: SpeedSettings, K_v: float | None = None) -> list | None:
        """The low-frequency asymptotes of case ``k``'s closed speed loops (``K_v`` None) or closed
        position loops, one per drive (fed-back position), from the plant at ``f_low``
        (:func:`~feeddrive.analysis.asymptote.asymptote_from_values`); None without ``f_low``."""
        p = self._pre_low[k]
        if p is None:
            return None
        T = self.speed_matrices(k, s, low=True)[2] if K_v is None else self.position_matrices(k, s, K_v, low=True)[1]
        loop = "speed" if K_v is None else "position"
        return asymptote_from_values(p["f"], T, what=f"the closed {loop} loop of case {self.cases[k].name!r}")

    def evaluate_speed(self, k: int, s: SpeedSettings) -> CaseEvaluation:
        """Speed-loop figures of case ``k`` (module docstring)."""
        p = self._pre[k]
        f = p["f"]
        _, _, Tax, LE = self.speed_matrices(k, s)
        refs = self.asymptotes(k, s) or [None] * p["n"]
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
            bw = min(bw, _bandwidth_or_bound(f, Tax[:, i], refs[i]))
            r = resonance_peak(f, Tax[:, i], reference=refs[i])
            if r.relative_db > pk:
                pk, fpk = r.relative_db, r.f_hz
        return CaseEvaluation(self.cases[k].name, pm, gm, fg, fp, bw, pk, fpk, phase_margin_mode=mode_pm,
                              gain_margin_mode=mode_gm)

    def position_matrices(self, k: int, s: SpeedSettings, K_v: float, low: bool = False):
        """``(Lp, Tx)`` of case ``k``: position loop matrix (broken at the position-controller
        outputs) and the axis' closed position loop per fed-back position (common setpoint);
        ``low``: at the case's ``f_low``."""
        p = (self._pre_low if low else self._pre)[k]
        n = p["n"]
        S, BF, _, _ = self.speed_matrices(k, s, low)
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
        refs = self.asymptotes(k, s, K_v) or [None] * Tx.shape[1]
        pk, bw, pm, gm = -math.inf, math.inf, math.inf, math.inf
        for i in range(Tx.shape[1]):
            r = resonance_peak(f, Tx[:, i], reference=refs[i])
            pk = max(pk, r.relative_db)
            bw = min(bw, _bandwidth_or_bound(f, Tx[:, i], refs[i]))
        Lm, _ = self.position_modal_loops(k, s, K_v)
        for j in range(Lm.shape[1]):
            m = stability_margins(f, Lm[:, j])
            pm, gm = min(pm, m.phase_margin_deg), min(gm, m.gain_margin_db)
        return dataclasses.replace(speed, K_v=float(K_v), position_peak_db=pk, position_bandwidth_hz=bw,
                                   position_phase_margin_deg=pm, position_gain_margin_db=gm)


def _bandwidth_or_bound(f, T, reference) -> float:
    """The -3 dB bandwidth (Hz) of a closed loop for the worst-case search: the grid's top when
    it stays above the level, 0 when it is below it already at the lowest line."""
    b = bandwidth(f, T, reference=reference)
    if not math.isnan(b):
        return b
    return 0.0 if below_grid(f, T, reference=reference) else float(f[-1])


def evaluate(loops: AxisLoops, s: SpeedSettings, K_v: float | None = None) -> list[CaseEvaluation]:
    """Figures of every case (speed loop; with ``K_v`` also the position loop)."""
    if K_v is None:
        return [loops.evaluate_speed(k, s) for k in range(len(loops.cases))]
    return [loops.evaluate_position(k, s, K_v) for k in range(len(loops.cases))]
