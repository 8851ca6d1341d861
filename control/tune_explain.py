"""Explanation texts of the axis tuner: which requirement a case violates, by how much, and the
plant resonance nearest to where it is violated (or that none is near: then the loop delays limit
it), for the messages of :class:`~feeddrive.control.tune_data.TuningInfeasibleError`.
"""
from __future__ import annotations

import math
from typing import Sequence

from .tune_data import CaseEvaluation, ResonanceCluster, TuneRequirements

__all__ = ["nearest_resonance", "explain_violation", "requirements_text"]


def nearest_resonance(f_hz: float, clusters: Sequence[ResonanceCluster]) -> ResonanceCluster | None:
    """The cluster whose nearer extreme is closest to ``f_hz`` (Hz) in log frequency; None if none or
    ``f_hz`` is not finite."""
    if not clusters or not math.isfinite(f_hz):
        return None
    return min(clusters, key=lambda c: min(abs(math.log(c.f_lo / f_hz)), abs(math.log(c.f_hi / f_hz))))


def explain_violation(e: CaseEvaluation, req: TuneRequirements, clusters, what: str = "speed") -> tuple[str, float, str]:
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
    cl = nearest_resonance(f_at, clusters)
    if cl is None:
        return text + "; no plant resonance found in the notch range", math.nan, key
    span = f"{cl.f_center:.1f} Hz ({cl.f_lo:.1f}-{cl.f_hi:.1f} Hz over the cases)"
    if cl.f_lo / 1.5 <= f_at <= cl.f_hi * 1.5:
        return text + f"; limiting plant resonance {span}", cl.f_center, key
    return (text + f"; not near a plant resonance (nearest {span}): the loop's delays and lags limit it",
            cl.f_center, key)


def requirements_text(req: TuneRequirements) -> str:
    """The speed-loop requirements of ``req`` as one line of text (margins, peak, bandwidth target)."""
    t = (f"phase margin >= {req.phase_margin_deg:g} deg, gain margin >= {req.gain_margin_db:g} dB, "
         f"closed speed loop peak <= {req.max_peak_db:g} dB")
    return t + (f", bandwidth >= {req.min_bandwidth_hz:g} Hz" if req.min_bandwidth_hz > 0 else "")
