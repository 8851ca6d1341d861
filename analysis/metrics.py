"""Metrics of positioning moves (time domain) and of control loops (frequency domain).

Positioning
-----------
:func:`positioning_metrics` evaluates a rest-to-rest move from sampled time, setpoint and actual
position: following error (``setpoint - actual``, peak and RMS over the record), overshoot beyond
the end position (signed in the direction of motion), residual vibration after the end of the
move, and the settling time into a tolerance band (default :func:`tolerance_for` the axis:
1 um for linear, 1 arcsec for rotary axes). :func:`standstill_metrics` gives the cross-axis
disturbance of an axis that should stand still while another one moves (paper Fig. 5 c, d).

Loops
-----
From a frequency response (frequencies in Hz, complex values):

* :func:`stability_margins` of an open loop: the nominal stability by the Nyquist criterion (given
  the open loop's unstable poles), gain margin (dB) at the phase crossovers, phase margin (deg) at
  the gain crossovers, interpolated linearly in log frequency (magnitude in dB, unwrapped phase);
  of several crossings the worst (smallest) margin is reported.
* :func:`bandwidth` of a closed loop: first frequency where the magnitude falls below
  ``level_db`` (-3 dB) relative to the low-frequency asymptote of the transfer function
  (:mod:`.asymptote`: from the model where there is one, else fitted to the lowest lines), not
  to the grid's lowest line, so that it is the same on every grid; :func:`phase_bandwidth`: first
  frequency where the phase reaches -90 (or -180) deg.
* :func:`resonance_peak` of a closed loop: the largest magnitude (dB, absolute and relative to
  the same asymptote) and its frequency (0 Hz when nothing rises above the asymptote).
* :func:`plant_resonances`: local maxima (and optionally minima: antiresonances) of a plant
  magnitude with a minimum prominence in dB.

All results are frozen dataclasses with ``as_dict()`` (floats only, suited for a study table).
"""
from __future__ import annotations

import math
import re
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.signal import find_peaks

from .._util.undefined import Undefined
from .asymptote import LowFrequencyAsymptote, as_asymptote
from .line_interpolation import cubic_crossing, cubic_peak, parabolic_peak
from .margins import Margins, stability_margins
from .phase import unwrap_finite
from .records import FloatRecord as _FloatRecord, frf_arrays as _frf_arrays

__all__ = ["LINEAR_TOLERANCE_M", "ROTARY_TOLERANCE_RAD", "tolerance_for",
           "PositioningMetrics", "positioning_metrics", "StandstillMetrics", "standstill_metrics",
           "end_of_move", "Margins", "stability_margins", "bandwidth", "below_grid", "phase_bandwidth",
           "ResonancePeak", "resonance_peak", "Resonance", "plant_resonances"]

#: Default settling band of a linear axis, m (1 um).
LINEAR_TOLERANCE_M = 1e-6
#: Default settling band of a rotary axis, rad (1 arcsec).
ROTARY_TOLERANCE_RAD = math.pi / (180.0 * 3600.0)

_LINEAR_NAMES = set("XYZUVW")
_ROTARY_NAMES = set("ABC")


def tolerance_for(axis: str) -> float:
    """Default settling tolerance of an axis.

    Parameters
    ----------
    axis : str
        ``"linear"`` or ``"rotary"``, or an axis name: X, Y, Z, U, V, W (linear), A, B, C (rotary),
        optionally followed by digits (``"Y1"``, ``"A2"``); case-insensitive.

    Returns
    -------
    float
        1e-6 m for a linear axis, 1 arcsec = pi/648000 rad for a rotary axis.
    """
    name = str(axis).strip().upper()
    if name == "LINEAR":
        return LINEAR_TOLERANCE_M
    if name == "ROTARY":
        return ROTARY_TOLERANCE_RAD
    m = re.fullmatch(r"([A-Z])\d*", name)
    if m and m.group(1) in _LINEAR_NAMES:
        return LINEAR_TOLERANCE_M
    if m and m.group(1) in _ROTARY_NAMES:
        return ROTARY_TOLERANCE_RAD
    raise ValueError(f"unknown axis {axis!r}: expected 'linear', 'rotary' or an axis name "
                     f"X/Y/Z/U/V/W (linear) or A/B/C (rotary), optionally with digits")


# ------------------------------------------------------------------------- time domain ---
def _time_arrays(t, *signals, names):
    t = np.asarray(t, float)
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"t must be a 1-D array of at least 2 times in s, got shape {t.shape}")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ValueError("t must be finite and strictly increasing")
    out = [t]
    for name, x in zip(names, signals):
        x = np.asarray(x, float)
        if x.shape != t.shape:
            raise ValueError(f"{name} must have the shape of t {t.shape}, got {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ValueError(f"{name} contains NaN or inf")
        out.append(x)
    return out


def end_of_move(t: ArrayLike, setpoint: ArrayLike, rtol: float = 1e-9) -> float:
    """Time at which the setpoint reaches its final value for good, s.

    The first sample from which on ``|setpoint - setpoint[-1]| <= rtol * max(|stroke|, tiny)``.
    """
    t, s = _time_arrays(t, setpoint, names=("setpoint",))
    stroke = np.max(np.abs(s - s[-1]))
    if stroke == 0.0:
        return float(t[0])
    off = np.nonzero(np.abs(s - s[-1]) > rtol * stroke)[0]
    return float(t[min(off[-1] + 1, t.size - 1)])


@dataclass(frozen=True)
class PositioningMetrics(_FloatRecord):
    """Metrics of one rest-to-rest positioning move (units of the position: m or rad).

    Attributes
    ----------
    peak_following_error : float
        ``max |setpoint - actual|`` over the record.
    rms_following_error : float
        RMS of ``setpoint - actual`` over the record.
    overshoot : float
        ``max(direction (actual - end_position))`` for ``t >= t_end``; positive beyond the end
        position in the direction of motion, negative if the axis stays short of it.
    residual_amplitude : float
        ``(max - min) / 2`` of ``actual - end_position`` (optionally linearly detrended) in the
        window ``[t_end, t_end + window]``.
    settling_time : float
        Time after ``t_end`` from which on ``|actual - end_position| <= tolerance`` (interpolated
        linearly at the last exit); ``0`` if never outside, ``inf`` if outside at the last sample.
    tolerance : float
        The settling band used.
    t_end : float
        End of the move (setpoint at its final value), s.
    end_position : float
        Final setpoint.
    stroke : float
        ``end_position - setpoint[0]``.
    """
    peak_following_error: float
    rms_following_error: float
    overshoot: float
    residual_amplitude: float
    settling_time: float
    tolerance: float
    t_end: float
    end_position: float
    stroke: float

    @property
    def settled(self) -> bool:
        """The axis entered the band and stayed within it until the end of the record."""
        return math.isfinite(self.settling_time)


def _settling_time(t: np.ndarray, dev: np.ndarray, tol: float, t0: float) -> float:
    """Time after t0 from which on |dev| <= tol; linear interpolation at the last exit."""
    outside = np.abs(dev) > tol
    if not outside.any():
        return 0.0
    k = np.nonzero(outside)[0][-1]
    if k == dev.size - 1:
        return Undefined("does not settle within the tolerance band before the record ends", math.inf)
    a0, a1 = abs(dev[k]), abs(dev[k + 1])
    # |dev| crosses tol between k and k+1 (|dev| may change sign in between: interpolate |dev|)
    frac = (a0 - tol) / (a0 - a1) if a0 != a1 else 0.0
    return float(max(t[k] + frac * (t[k + 1] - t[k]), t0) - t0)


def positioning_metrics(t: ArrayLike, setpoint: ArrayLike, actual: ArrayLike,
                        t_end: float | None = None, *, axis: str = "linear",
                        tolerance: float | None = None, window: float | None = None,
                        detrend: bool = False) -> PositioningMetrics:
    """Positioning metrics of a rest-to-rest move.

    Parameters
    ----------
    t : array_like (N,)
        Times, s, strictly increasing.
    setpoint, actual : array_like (N,)
        Position setpoint and actual position (m or rad).
    t_end : float, optional
        End of the move, s; default :func:`end_of_move` of the setpoint.
    axis : str, optional
        For the default tolerance (:func:`tolerance_for`).
    tolerance : float, optional
        Settling band half-width (m or rad); overrides ``axis``.
    window : float, optional
        Length of the residual-vibration window after ``t_end``, s; default to the record end.
    detrend : bool, optional
        Remove a least-squares straight line from the residual before taking peak-to-peak / 2
        (a slow creep then does not count as vibration).

    Returns
    -------
    PositioningMetrics
    """
    t, s, x = _time_arrays(t, setpoint, actual, names=("setpoint", "actual"))
    t_end = end_of_move(t, s) if t_end is None else float(t_end)
    if not t[0] <= t_end < t[-1]:
        raise ValueError(f"t_end = {t_end!r} s must lie in [t[0], t[-1]) = [{t[0]}, {t[-1]}) s")
    tol = tolerance_for(axis) if tolerance is None else float(tolerance)
    if not tol > 0:
        raise ValueError(f"tolerance must be > 0, got {tol!r}")
    end = float(s[-1])
    stroke = end - float(s[0])
    e = s - x
    after = t >= t_end
    dev = x[after] - end
    overshoot = float(np.max(np.sign(stroke) * dev)) if stroke != 0 else Undefined("no stroke: the setpoint does not move")
    t_win_end = t[-1] if window is None else t_end + float(window)
    w = after & (t <= t_win_end)
    res = x[w] - end
    if detrend and res.size >= 2:
        res = res - np.polyval(np.polyfit(t[w] - t_end, res, 1), t[w] - t_end)
    resid = float(0.5 * (res.max() - res.min())) if res.size else Undefined("no samples in the residual window")
    return PositioningMetrics(
        peak_following_error=float(np.max(np.abs(e))),
        rms_following_error=float(np.sqrt(np.mean(e ** 2))),
        overshoot=overshoot, residual_amplitude=resid,
        settling_time=_settling_time(t[after], dev, tol, t_end),
        tolerance=tol, t_end=t_end, end_position=end, stroke=stroke)


@dataclass(frozen=True)
class StandstillMetrics(_FloatRecord):
    """Disturbance of an axis that should stand still (units of the position: m or rad).

    Attributes
    ----------
    peak_disturbance : float
        ``max |actual - reference|``.
    rms_disturbance : float
        RMS of ``actual - reference``.
    half_peak_to_peak : float
        ``(max - min) / 2`` of ``actual``.
    t_peak : float
        Time of the peak, s.
    reference : float
        The standstill position used.
    """
    peak_disturbance: float
    rms_disturbance: float
    half_peak_to_peak: float
    t_peak: float
    reference: float


def standstill_metrics(t: ArrayLike, actual: ArrayLike, reference: float | None = None, *,
                       t_range: tuple[float, float] | None = None) -> StandstillMetrics:
    """Peak cross-axis disturbance of an axis that should stand still.

    Parameters
    ----------
    t, actual : array_like (N,)
        Times (s) and actual position (m or rad).
    reference : float, optional
        Standstill position; default ``actual`` at the first sample of the range.
    t_range : (float, float), optional
        Evaluate only ``t_range[0] <= t <= t_range[1]`` (s).
    """
    t, x = _time_arrays(t, actual, names=("actual",))
    if t_range is not None:
        sel = (t >= t_range[0]) & (t <= t_range[1])
        if not sel.any():
            raise ValueError(f"t_range {t_range!r} s contains no sample of t "
                             f"[{t[0]}, {t[-1]}] s")
        t, x = t[sel], x[sel]
    ref = float(x[0]) if reference is None else float(reference)
    d = x - ref
    k = int(np.argmax(np.abs(d)))
    return StandstillMetrics(peak_disturbance=float(abs(d[k])),
                             rms_disturbance=float(np.sqrt(np.mean(d ** 2))),
                             half_peak_to_peak=float(0.5 * (x.max() - x.min())),
                             t_peak=float(t[k]), reference=ref)


# -------------------------------------------------------------------- frequency domain ---
def _relative_db(f: np.ndarray, T: np.ndarray, reference) -> tuple[np.ndarray, LowFrequencyAsymptote]:
    """``20 log10 |T / asymptote|`` at the lines, dB, and the asymptote (:func:`~.asymptote.as_asymptote`)."""
    ref = as_asymptote(reference, f, T)
    return 20.0 * np.log10(np.abs(T) / ref.magnitude(f)), ref


def bandwidth(f: ArrayLike, T: ArrayLike, level_db: float = -3.0, *,
              reference: LowFrequencyAsymptote | float | None = None) -> float:
    """Closed-loop bandwidth: first frequency where ``|T|`` falls ``level_db`` below its
    low-frequency asymptote.

    Parameters
    ----------
    f : array_like (n,)
        Frequencies, Hz, increasing.
    T : array_like complex (n,)
        Closed-loop response.
    level_db : float, optional
        Level relative to the asymptote, dB (negative).
    reference : LowFrequencyAsymptote, float or None
        The low-frequency asymptote of ``T`` (:mod:`feeddrive.analysis.asymptote`): from the model
        of the loop where there is one (:func:`~.asymptote.model_asymptote`), or its zero-frequency
        gain as a number; None: fitted to the lowest lines of ``T``
        (:func:`~.asymptote.fitted_asymptote`, for a measured FRF without a model).

    Returns
    -------
    float
        Frequency, Hz, where the cubic through the dB magnitudes (over log frequency) of the two
        lines around the crossing and their neighbours crosses the level
        (:func:`~.line_interpolation.cubic_crossing`); undefined
        (NaN with the reason) if the magnitude stays above the level over the grid or is below it
        already at the lowest line (the bandwidth then lies below the grid).
    """
    f, T = _frf_arrays(f, T, "T")
    rel, _ = _relative_db(f, T, reference)
    below = np.nonzero(rel < level_db)[0]
    if below.size == 0:
        return Undefined(f"|T| stays above {level_db:g} dB up to {float(f[-1]):g} Hz")
    k = int(below[0])
    if k == 0:
        return Undefined(f"|T| is {float(rel[0]):.2f} dB below its low-frequency asymptote already at the lowest "
                         f"line {float(f[0]):g} Hz: the bandwidth lies below the grid")
    return float(10 ** cubic_crossing(np.log10(f), rel, k, level_db))


def below_grid(f: ArrayLike, T: ArrayLike, level_db: float = -3.0, *,
               reference: LowFrequencyAsymptote | float | None = None) -> bool:
    """``|T|`` is already ``level_db`` below its low-frequency asymptote at the lowest line (its
    :func:`bandwidth` lies below the grid)."""
    f, T = _frf_arrays(f, T, "T")
    return bool(_relative_db(f[:1], T[:1], as_asymptote(reference, f, T))[0][0] < level_db)


def phase_bandwidth(f: ArrayLike, T: ArrayLike, phase_deg: float = -90.0) -> float:
    """First frequency where the unwrapped closed-loop phase falls to ``phase_deg``, Hz.

    The phase is unwrapped from the lowest frequency (taken near 0 deg for a closed loop with
    unit DC gain) and interpolated linearly in log frequency; ``nan`` if it is never reached.
    """
    f, T = _frf_arrays(f, T, "T")
    ph = np.degrees(unwrap_finite(np.angle(T)))
    below = np.nonzero(ph <= phase_deg)[0]
    if below.size == 0:
        return Undefined(f"the phase stays above {phase_deg:g} deg up to {float(f[-1]):g} Hz")
    k = int(below[0])
    if k == 0:
        return float(f[0])
    lf = np.log10(f)
    frac = (ph[k - 1] - phase_deg) / (ph[k - 1] - ph[k])
    return float(10 ** (lf[k - 1] + frac * (lf[k] - lf[k - 1])))


@dataclass(frozen=True)
class ResonancePeak(_FloatRecord):
    """The largest magnitude of a closed loop.

    Attributes
    ----------
    f_hz : float
        Frequency of the peak, Hz (the cubic through the dB magnitudes over log f of the largest
        line and three neighbours, :func:`~.line_interpolation.cubic_peak`).
    magnitude_db : float
        Peak magnitude, dB (absolute).
    relative_db : float
        Peak magnitude relative to the low-frequency asymptote, dB (0: the largest magnitude is the
        asymptote's, at 0 Hz).
    """
    f_hz: float
    magnitude_db: float
    relative_db: float


def resonance_peak(f: ArrayLike, T: ArrayLike, *,
                   reference: LowFrequencyAsymptote | float | None = None) -> ResonancePeak:
    """Resonance peak of a closed loop: the largest magnitude relative to its low-frequency
    asymptote.

    Returns the interpolated frequency (Hz) and magnitude (dB, absolute and relative to the
    asymptote ``reference``, as in :func:`bandwidth`). A response that nowhere on the grid rises
    above its asymptote has its largest magnitude at 0 Hz: ``f_hz = 0``, ``relative_db = 0``,
    ``magnitude_db`` the asymptote's (order 0).
    """
    f, T = _frf_arrays(f, T, "T")
    rel, ref = _relative_db(f, T, reference)
    k = int(np.argmax(rel))
    if rel[k] <= 0.0:
        return ResonancePeak(0.0, 20.0 * math.log10(abs(ref.gain)) if ref.order == 0 else
                             Undefined(f"the largest magnitude is at 0 Hz, where an asymptote of order {ref.order} "
                                       f"has none"), 0.0)
    x, y = cubic_peak(np.log10(f), rel, k)
    return ResonancePeak(10 ** x, y + 20.0 * math.log10(float(ref.magnitude(10 ** x))), y)


@dataclass(frozen=True)
class Resonance:
    """A resonance (or antiresonance) of a plant FRF.

    Attributes
    ----------
    f_hz : float
        Frequency, Hz (parabolic interpolation on dB over log f).
    magnitude_db : float
        Magnitude there, dB.
    prominence_db : float
        Prominence of the peak (of the dip for an antiresonance), dB.
    kind : str
        ``"resonance"`` or ``"antiresonance"``.
    """
    f_hz: float
    magnitude_db: float
    prominence_db: float
    kind: str = "resonance"

    def as_dict(self) -> dict[str, float | str]:
        """Field name -> value."""
        return asdict(self)


def plant_resonances(f: ArrayLike, G: ArrayLike, *, prominence_db: float = 3.0,
                     antiresonances: bool = False,
                     f_range: tuple[float, float] | None = None) -> list[Resonance]:
    """Resonances of a plant FRF: local maxima of ``|G|`` (dB) with a minimum prominence.

    Parameters
    ----------
    f : array_like (n,)
        Frequencies, Hz, increasing.
    G : array_like complex (n,)
        Plant response (e.g. motor speed per torque).
    prominence_db : float, optional
        Minimum prominence, dB (:func:`scipy.signal.find_peaks`): how far a peak stands out
        over the higher of the two minima that separate it from higher terrain.
    antiresonances : bool, optional
        Also return local minima (with the same prominence in the inverted magnitude).
    f_range : (float, float), optional
        Only peaks with ``f_range[0] <= f <= f_range[1]`` (Hz).

    Returns
    -------
    list of Resonance
        Sorted by frequency.
    """
    f, G = _frf_arrays(f, G, "G")
    db = 20 * np.log10(np.abs(G))
    lf = np.log10(f)
    out: list[Resonance] = []
    for kind, sign in (("resonance", 1.0), ("antiresonance", -1.0)):
        if kind == "antiresonance" and not antiresonances:
            continue
        idx, props = find_peaks(sign * db, prominence=prominence_db)
        for k, prom in zip(idx, props["prominences"]):
            x, y = parabolic_peak(lf, sign * db, int(k))
            if f_range is not None and not f_range[0] <= 10 ** x <= f_range[1]:
                continue
            out.append(Resonance(float(10 ** x), float(sign * y), float(prom), kind))
    return sorted(out, key=lambda r: r.f_hz)
