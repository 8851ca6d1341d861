"""The low-frequency asymptote of a frequency response: the reference of the loop metrics.

A transfer function ``H(s)`` of a lumped linear system behaves near ``s = 0`` as the leading term
of its expansion, ``H(j w) ~ c (j w)^n`` (``n`` an integer: 0 a finite, nonzero zero-frequency gain
``c``, as of a closed loop; -1 an integrator, as of a motor speed per torque without friction; +1 a
differentiator, as of a motor speed per torque against a spring to ground). The bandwidth and the
relative resonance peak of :mod:`.metrics` are measured against it, so that they do not depend on
where a frequency grid begins.

Two ways to obtain it:

* :func:`model_asymptote`: from a model, a callable ``f -> H(f)`` that can be evaluated at any
  frequency (a linearised machine with its discrete controllers, an analytic transfer function).
  It is evaluated at :data:`ASYMPTOTE_FREQUENCIES_HZ` (0.01, 0.001, 0.0001 Hz, far below the
  dynamics of a feed drive's loops) and the leading term is read at the lowest one; the order
  must be the same integer between every pair and the coefficient must agree between the two
  lowest to :data:`MODEL_RTOL`, else the response has not reached its asymptote there (a
  ``ValueError`` saying so). The term of a real-rational ``H`` after the leading one changes the
  magnitude only in second order of ``w tau``: at 0.0001 Hz by less than 1e-6 for every time
  constant ``tau`` below 1 s.
* :func:`fitted_asymptote`: from a measured FRF alone (no model), the lowest lines (at least 6,
  and all up to 3 times the lowest) fitted with a low-order rational model with real coefficients
  (Sanathanan-Koerner iteration, ``H(s) s^-n = B(s) / A(s)``, degrees 1/1 up to 3/3 as long as
  each at least halves the residual), the asymptote ``c = B(0)``: an extrapolation, exact for
  responses of that order, as good as the lowest lines and the model order otherwise.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["ASYMPTOTE_FREQUENCIES_HZ", "MODEL_RTOL", "FIT_RTOL", "LowFrequencyAsymptote", "model_asymptote",
           "asymptote_from_values", "fitted_asymptote", "as_asymptote"]

#: where a model is evaluated for its asymptote, Hz (decreasing; the lowest gives the coefficient)
ASYMPTOTE_FREQUENCIES_HZ = (1e-2, 1e-3, 1e-4)
#: agreement of the coefficient between the two lowest frequencies required of a model (relative)
MODEL_RTOL = 1e-3
#: relative RMS residual at which :func:`fitted_asymptote` takes the model order reached
FIT_RTOL = 1e-9
#: largest distance of the log-magnitude slope from an integer accepted as the order
_SLOPE_TOL = 0.02


@dataclass(frozen=True)
class LowFrequencyAsymptote:
    """The leading term ``H(j 2 pi f) ~ gain (j 2 pi f)^order`` of a response at low frequency.

    Attributes
    ----------
    gain : complex
        The coefficient ``c``: the unit of ``H`` times ``s^order``.
    order : int
        The power of ``j w`` (0: a finite zero-frequency gain; -1: one integrator).
    source : str
        ``"model"`` (:func:`model_asymptote`), ``"fit"`` (:func:`fitted_asymptote`) or ``"given"``
        (a zero-frequency gain given as a number, :func:`as_asymptote`).
    detail : str
        How it was obtained (frequencies, lines, fit residual).
    """
    gain: complex
    order: int = 0
    source: str = "given"
    detail: str = ""

    def __post_init__(self):
        g = complex(self.gain)
        if not (math.isfinite(g.real) and math.isfinite(g.imag)) or g == 0:
            raise ValueError(f"LowFrequencyAsymptote: gain must be finite and nonzero, got {self.gain!r}")
        if int(self.order) != self.order:
            raise ValueError(f"LowFrequencyAsymptote: order must be a whole number, got {self.order!r}")
        object.__setattr__(self, "gain", g)
        object.__setattr__(self, "order", int(self.order))

    def value(self, f: ArrayLike) -> np.ndarray:
        """The leading term at the frequencies ``f`` (Hz), complex."""
        s = 2j * np.pi * np.asarray(f, float)
        return self.gain * s ** self.order

    def magnitude(self, f: ArrayLike) -> np.ndarray:
        """``|gain| (2 pi f)^order`` at ``f`` (Hz)."""
        return abs(self.gain) * (2.0 * np.pi * np.asarray(f, float)) ** self.order

    @property
    def dc_gain(self) -> float:
        """``|gain|`` of an asymptote of order 0 (the zero-frequency gain), else NaN."""
        return abs(self.gain) if self.order == 0 else math.nan

    def as_dict(self) -> dict:
        """Plain data: the coefficient's magnitude (dB for order 0) and phase, the order, the source."""
        return {"gain_abs": abs(self.gain), "gain_db": 20.0 * math.log10(abs(self.gain)),
                "gain_phase_deg": math.degrees(math.atan2(self.gain.imag, self.gain.real)), "order": self.order,
                "source": self.source, "detail": self.detail}


def model_asymptote(response: Callable[[np.ndarray], ArrayLike], *,
                    frequencies_hz: ArrayLike = ASYMPTOTE_FREQUENCIES_HZ,
                    rtol: float = MODEL_RTOL, what: str = "the response") -> LowFrequencyAsymptote | list:
    """The low-frequency asymptote of a model's response, evaluated where it has reached it.

    Parameters
    ----------
    response : callable
        ``response(f)`` for frequencies ``f`` (Hz, 1-D array) -> complex array ``(n_f,)`` or
        ``(n_f, m)`` (``m`` responses at once, e.g. one per drive).
    frequencies_hz : array_like
        Where to evaluate, Hz, at least 3 (default :data:`ASYMPTOTE_FREQUENCIES_HZ`).
    rtol : float
        Required agreement of the coefficient ``|c|`` between the two lowest frequencies.
    what : str
        Named in the error.

    Returns
    -------
    LowFrequencyAsymptote, or a list of them for ``(n_f, m)`` responses
        ``source="model"``.

    Raises
    ------
    ValueError
        If the response is zero or not finite there, its log-magnitude slope is not the same whole
        number between the frequencies, or the coefficient still changes by more than ``rtol``.
    """
    f = np.sort(np.asarray(frequencies_hz, float))[::-1]
    return asymptote_from_values(f, response(f), rtol=rtol, what=what)


def asymptote_from_values(f: ArrayLike, H: ArrayLike, *, rtol: float = MODEL_RTOL,
                          what: str = "the response") -> LowFrequencyAsymptote | list:
    """:func:`model_asymptote` of a model's values ``H`` (``(n_f,)`` or ``(n_f, m)``) already
    evaluated at the frequencies ``f`` (Hz, at least 3 distinct, in any order)."""
    f = np.asarray(f, float)
    H = np.asarray(H, complex)
    if f.ndim != 1 or f.size < 3 or np.any(f <= 0) or np.unique(f).size != f.size:
        raise ValueError(f"frequencies: expected at least 3 distinct frequencies > 0 Hz, got {f!r}")
    if H.shape[0] != f.size:
        raise ValueError(f"{what}: expected {f.size} values (one per frequency), got shape {H.shape}")
    order = np.argsort(f)[::-1]
    f, H = f[order], H[order]
    single = H.ndim == 1
    H2 = H.reshape(f.size, -1)
    out = []
    for j in range(H2.shape[1]):
        h = H2[:, j]
        name = what if single else f"{what} [{j}]"
        if not np.all(np.isfinite(h)) or np.any(h == 0):
            raise ValueError(f"{name}: zero or not finite at {', '.join(f'{x:g}' for x in f)} Hz: no low-frequency "
                             f"asymptote can be read there")
        slopes = np.diff(np.log10(np.abs(h))) / np.diff(np.log10(f))
        n = int(round(float(slopes[-1])))
        if np.any(np.abs(slopes - n) > _SLOPE_TOL):
            raise ValueError(f"{name}: the log-magnitude slope between {', '.join(f'{x:g}' for x in f)} Hz is "
                             f"{', '.join(f'{s:.3f}' for s in slopes)}, not one whole number: the response has not "
                             f"reached its low-frequency asymptote there")
        c = h / (2j * np.pi * f) ** n
        dev = abs(abs(c[-2]) / abs(c[-1]) - 1.0)
        if dev > rtol:
            raise ValueError(f"{name}: the coefficient of (j w)^{n} changes by {dev:.2e} between {f[-2]:g} and "
                             f"{f[-1]:g} Hz (more than {rtol:g}): the response has not reached its low-frequency "
                             f"asymptote there")
        out.append(LowFrequencyAsymptote(complex(c[-1]), n, "model",
                                         f"the model at {f[-1]:g} Hz (order {n}; {dev:.1e} from {f[-2]:g} Hz)"))
    return out[0] if single else out


def _sk_fit(w: np.ndarray, h: np.ndarray, n_num: int, n_den: int, iterations: int = 20):
    """Real coefficients ``b`` (n_num + 1), ``a`` (n_den, a_0 = 1) of ``B(s)/A(s)`` fitted to ``h``
    at ``s = j w`` (Sanathanan-Koerner: Levy's linearised problem reweighted by ``1/|A|``)."""
    s = 1j * w
    Vb = s[:, None] ** np.arange(n_num + 1)[None, :]
    Va = s[:, None] ** np.arange(1, n_den + 1)[None, :]
    weight = np.ones(w.size)
    b = np.zeros(n_num + 1)
    a = np.zeros(n_den)
    for _ in range(iterations):
        # B(s) - h A_1(s) = h, A = 1 + A_1, each line divided by |A_previous|
        M = np.hstack([Vb, -h[:, None] * Va]) / weight[:, None]
        rhs = h / weight
        Mr = np.vstack([M.real, M.imag])
        rr = np.concatenate([rhs.real, rhs.imag])
        scale = np.maximum(np.linalg.norm(Mr, axis=0), 1e-300)
        x = np.linalg.lstsq(Mr / scale, rr, rcond=None)[0] / scale
        b_new, a_new = x[:n_num + 1], x[n_num + 1:]
        weight = np.abs(1.0 + Va @ a_new)
        weight = np.where(weight > 0, weight, 1.0)
        converged = np.allclose(b_new, b, rtol=1e-10, atol=0) and np.allclose(a_new, a, rtol=1e-10, atol=0)
        b, a = b_new, a_new
        if converged:
            break
    return b, a


def fitted_asymptote(f: ArrayLike, H: ArrayLike, *, n_lines: int = 6, span: float = 3.0,
                     order: int | None = None, rtol: float = FIT_RTOL) -> LowFrequencyAsymptote:
    """The low-frequency asymptote of a measured FRF alone, from its lowest lines.

    Parameters
    ----------
    f : array_like (n,)
        Frequencies, Hz, increasing (lines at f <= 0 or with non-finite or zero values ignored).
    H : array_like complex (n,)
    n_lines : int
        At least this many of the lowest lines take part (at least 4).
    span : float
        And every line up to ``span`` times the lowest one.
    order : int, optional
        The power ``n`` of the leading term (0 for a closed loop); default the log-magnitude
        slope between the two lowest lines, rounded.
    rtol : float
        The degree goes up from 1 while the relative RMS residual over the lines is above this
        and each degree more at least halves it (noise in the lines stops it).

    Returns
    -------
    LowFrequencyAsymptote
        ``source="fit"``: ``b_0`` of ``H(s) s^-n ~ B(s) / A(s)``, ``B`` and ``A`` (``a_0 = 1``) of
        equal degree 1, 2 or 3 (as far as the lines determine them, see ``rtol``) fitted to the
        lines, the degree and the relative RMS residual in ``detail``.
    """
    f = np.asarray(f, float)
    H = np.asarray(H, complex)
    if f.shape != H.shape or f.ndim != 1:
        raise ValueError(f"f and H: expected two 1-D arrays of one shape, got {f.shape} and {H.shape}")
    keep = (f > 0) & np.isfinite(f) & np.isfinite(H) & (H != 0)
    f, H = f[keep], H[keep]
    if f.size < 4:
        raise ValueError("fitted_asymptote: expected at least 4 finite, nonzero lines at f > 0 Hz")
    if np.any(np.diff(f) <= 0):
        raise ValueError("fitted_asymptote: f must be strictly increasing")
    sel = np.nonzero((np.arange(f.size) < max(int(n_lines), 4)) | (f <= span * f[0]))[0]
    fs, hs = f[sel], H[sel]
    if order is None:
        order = int(round(math.log10(abs(hs[1]) / abs(hs[0])) / math.log10(fs[1] / fs[0])))
    w = 2.0 * np.pi * fs
    g = hs / (1j * w) ** order
    x = w / w[0]                      # frequencies scaled to the lowest line: the fit's conditioning
    best = None
    for deg in (1, 2, 3):
        if 2 * deg + 1 > 2 * fs.size - 2:     # at least one equation more than unknowns
            break
        b, a = _sk_fit(x, g, deg, deg)
        s = 1j * x
        model = np.polyval(b[::-1], s) / (1.0 + np.polyval(np.concatenate([a[::-1], [0.0]]), s))
        resid = float(np.sqrt(np.mean(np.abs(model / g - 1.0) ** 2)))
        if not (math.isfinite(b[0]) and b[0] != 0):
            continue
        if best is not None and not resid < best[2] / 2.0:
            break                          # a degree more explains the lines hardly better: stop
        best = (deg, b[0], resid)
        if resid < rtol:
            break
    if best is None:
        raise ValueError("fitted_asymptote: the fit gives no finite, nonzero zero-frequency coefficient")
    deg, b0, resid = best
    return LowFrequencyAsymptote(complex(b0), int(order), "fit",
                                 f"fitted to {fs.size} lines {fs[0]:g}..{fs[-1]:g} Hz "
                                 f"(rational {deg}/{deg}, relative RMS residual {resid:.1e})")


def as_asymptote(reference, f: np.ndarray, H: np.ndarray) -> LowFrequencyAsymptote:
    """The reference of a closed-loop metric: ``reference`` itself (a
    :class:`LowFrequencyAsymptote`), a zero-frequency gain given as a number (order 0,
    ``source="given"``) or, for None, the asymptote of order 0 :func:`fitted_asymptote` reads
    from the lines ``f``, ``H`` themselves."""
    if reference is None:
        return fitted_asymptote(f, H, order=0)
    if isinstance(reference, LowFrequencyAsymptote):
        return reference
    try:
        g = complex(reference)
    except (TypeError, ValueError):
        raise TypeError(f"reference: expected a LowFrequencyAsymptote, a zero-frequency gain or None, "
                        f"got {reference!r}") from None
    return LowFrequencyAsymptote(g, 0, "given", "a zero-frequency gain given as a number")
