"""Stability margins of an open loop from its frequency response: the nominal stability by the
Nyquist criterion (given the open loop's unstable poles), the gain margin at the phase crossovers
and the phase margin at the gain crossovers (:func:`stability_margins`, also exported by
:mod:`.metrics`)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .._util.undefined import Undefined
from .phase import unwrap_finite, wrap_phase_deg
from .records import FloatRecord, frf_arrays

__all__ = ["Margins", "stability_margins"]


def _crossings(logf: np.ndarray, g: np.ndarray, level: float) -> tuple[np.ndarray, np.ndarray]:
    """Interpolated positions (in logf) where g crosses level, and the interval indices."""
    d = g - level
    idx = np.nonzero((d[:-1] == 0) | (np.sign(d[:-1]) * np.sign(d[1:]) < 0))[0]
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.where(d[idx] == 0, 0.0, d[idx] / (d[idx] - d[idx + 1]))
    return logf[idx] + frac * (logf[idx + 1] - logf[idx]), idx


def _phase_crossings(logf: np.ndarray, ph: np.ndarray) -> np.ndarray:
    """Interpolated positions (in logf) where the unwrapped phase ``ph`` (deg, finite) crosses
    ``-180 + 360 k`` for any whole ``k``, ordered by ``k``, then by frequency: the crossings of
    :func:`_crossings` at each level, level by level, in one pass over the grid (each interval is
    tested against the few levels its two ends can bracket, with the same arithmetic)."""
    a, b = ph[:-1], ph[1:]
    k_lo = np.floor((np.minimum(a, b) + 180.0) / 360.0)
    k_hi = np.ceil((np.maximum(a, b) + 180.0) / 360.0)
    counts = (k_hi - k_lo + 1.0).astype(np.int64)
    i = np.repeat(np.arange(a.size), counts)
    k = np.repeat(k_lo, counts) + (np.arange(i.size) - np.repeat(np.cumsum(counts) - counts, counts))
    level = -180.0 + 360.0 * k
    d0, d1 = ph[i] - level, ph[i + 1] - level
    hit = (d0 == 0) | (np.sign(d0) * np.sign(d1) < 0)
    i, k, d0, d1 = i[hit], k[hit], d0[hit], d1[hit]
    order = np.lexsort((i, k))
    i, d0, d1 = i[order], d0[order], d1[order]
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.where(d0 == 0, 0.0, d0 / (d0 - d1))
    return logf[i] + frac * (logf[i + 1] - logf[i])


def _interp_at(logf, x, at):
    return np.interp(at, logf, x)


@dataclass(frozen=True)
class Margins(FloatRecord):
    """Stability margins of an open loop.

    Attributes
    ----------
    gain_margin_db : float
        Of a stable closed loop: ``-20 log10 |L|`` at the phase crossover with ``|L| < 1`` closest
        to 1, dB: the gain increase that makes the closed loop unstable (``inf`` if there is none).
        Of an unstable one (``stable`` False): negative, the margin at the crossing with the
        largest ``|L|`` (see :func:`stability_margins`).
    phase_margin_deg : float
        Angular distance of ``L`` from -1 at the gain crossover with the smallest one, 0..180 deg
        (``inf`` if |L| never crosses 1).
    f_phase_crossover_hz : float
        Frequency of that phase crossover, Hz (nan if none).
    f_gain_crossover_hz : float
        Frequency of that gain crossover, Hz (nan if none).
    n_phase_crossovers, n_gain_crossovers : int
        Number of crossings found.
    stable : bool
        The closed loop ``L / (1 + L)`` is stable by the Nyquist criterion on the grid, given the
        open loop's ``unstable_poles``.
    unstable_poles : int
        The open loop's poles outside the stability region the criterion was given (a complex
        pair counts twice).
    encirclements : int
        Clockwise encirclements of -1 by the whole Nyquist curve (both frequency signs) on the
        grid; stable if it is ``-unstable_poles``.
    """
    gain_margin_db: float
    phase_margin_deg: float
    f_phase_crossover_hz: float
    f_gain_crossover_hz: float
    n_phase_crossovers: int
    n_gain_crossovers: int
    stable: bool = True
    unstable_poles: int = 0
    encirclements: int = 0


def stability_margins(f: ArrayLike, L: ArrayLike, *, unstable_poles: int = 0) -> Margins:
    """Gain and phase margins of an open-loop frequency response (negative feedback).

    Parameters
    ----------
    f : array_like (n,)
        Frequencies, Hz, increasing (points at f <= 0 or non-finite values are ignored).
    L : array_like complex (n,)
        Open-loop response (the closed loop is ``L / (1 + L)``).
    unstable_poles : int, optional
        Number of poles of ``L`` in the right half-plane (outside the unit circle, for a sampled
        loop), a complex pair counting twice; 0 (default) for an open loop that is stable (or
        only marginally so, integrators). It is what ``L`` alone cannot tell: e.g. a plant
        estimated as a ratio of two closed-loop responses has such poles where the denominator
        has non-minimum-phase zeros.

    Returns
    -------
    Margins

    Notes
    -----
    * Phase margin: at every gain crossover ``|L| = 1`` the angular distance of ``L`` from -1,
      ``180 - |wrap(angle L)|`` deg (0..180); the smallest counts. A resonance that crosses
      0 dB with phase lead (phase-stabilised) is as good as its distance from -1.
    * Nominal stability on the grid (Nyquist): every crossing of the unwrapped phase with
      -180 + k 360 deg where ``|L| > 1`` is a crossing of the negative real axis left of -1,
      clockwise where the phase falls, counter-clockwise where it rises; with their mirror
      images at negative frequencies they sum to the clockwise encirclements ``N`` of -1, and
      the closed loop is stable if ``N = -unstable_poles`` (zero for a stable open loop: the
      crossings cancel, as for a phase-stabilised resonance or a conditionally stable loop).
      The crossings at the grid's ends are not seen: with an odd ``unstable_poles`` (a real
      unstable pole, whose curve starts on the real axis) the gain margin is undefined (NaN, with
      the reason) and ``stable`` False.
    * Gain margin: if stable, ``-20 log10 |L|`` at the phase crossovers with ``|L| < 1``, the
      smallest counts (``inf`` if none): raising the gain by it moves -1 onto the curve, and the
      encirclement count, so stability, changes there (python-control's ``stability_margins``
      upper gain margin). If not stable, the (negative) margin at the crossing with the largest
      ``|L|``.

    Magnitude (dB) and unwrapped phase (deg) are interpolated linearly in ``log10 f`` between
    the grid points; the grid must resolve the phase (no jumps of 180 deg between neighbours).
    A loop that is zero at every frequency (no coupling at all) has infinite margins.
    """
    if isinstance(unstable_poles, bool) or int(unstable_poles) != unstable_poles or unstable_poles < 0:
        raise ValueError(f"unstable_poles: expected a whole number >= 0, got {unstable_poles!r}")
    P = int(unstable_poles)
    La = np.asarray(L, complex)
    if La.shape == np.shape(f) and not np.any(np.isfinite(La) & (La != 0)):
        why = "the loop is zero at every frequency"
        return Margins(Undefined(why, math.inf), Undefined(why, math.inf), Undefined(why), Undefined(why), 0, 0,
                       P == 0, P, 0)
    f, L = frf_arrays(f, L, "L")
    lf = np.log10(f)
    mag = 20.0 * np.log10(np.maximum(np.abs(L), 1e-300))
    ph = np.degrees(unwrap_finite(np.angle(L)))
    x_gc, _ = _crossings(lf, mag, 0.0)
    if x_gc.size:
        dist = 180.0 - np.abs(wrap_phase_deg(_interp_at(lf, ph, x_gc)))
        i = int(np.argmin(dist))
        pm, f_gc = float(dist[i]), float(10 ** x_gc[i])
    else:
        pm = Undefined("no gain crossover (|L| never crosses 1)", math.inf)
        f_gc = Undefined("no gain crossover (|L| never crosses 1)")
    xs = _phase_crossings(lf, ph)
    gms = -_interp_at(lf, mag, xs)
    slope = _interp_at(lf, ph, xs + 1e-9) - _interp_at(lf, ph, xs - 1e-9)
    net = int(np.sum((gms < 0) & (slope < 0))) - int(np.sum((gms < 0) & (slope > 0)))
    stable = 2 * net == -P
    if P % 2:
        why = (f"{P} unstable open-loop poles: an odd number (a real one), whose half encirclement lies at the "
               f"grid's ends, is not resolved")
        return Margins(Undefined(why), pm, Undefined(why), f_gc, int(xs.size), int(x_gc.size), False, P, 2 * net)
    if not stable:
        j = int(np.argmin(gms)) if gms.size else -1
    else:
        ok = np.nonzero(gms >= 0)[0]
        j = int(ok[np.argmin(gms[ok])]) if ok.size else -1
    if j >= 0:
        gm, f_pc = float(gms[j]), float(10 ** xs[j])
    else:
        why = "no phase crossover (the phase never reaches -180 deg)" if not xs.size else \
            "no phase crossover with |L| < 1"
        if not stable:
            why = (f"the closed loop is unstable ({2 * net} clockwise encirclements of -1 with {P} unstable "
                   f"open-loop poles) and the phase never reaches -180 deg")
        gm, f_pc = Undefined(why, math.inf if stable else -math.inf), Undefined(why)
    return Margins(gm, pm, f_pc, f_gc, int(xs.size), int(x_gc.size), bool(stable), P, 2 * net)
