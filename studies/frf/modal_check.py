"""The modal basis check of the flexible FRF and sweep studies: eigenmodes are added to the
Craig-Bampton bodies until the linearised FRFs and the loops' metrics no longer change by more
than a tolerance (:func:`modal_convergence`, :func:`converged_modal_machine`)."""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from ...config.pose import Pose
from .linearised import axis_frfs, check_f_max, default_f_max, linear_model
from .result import DEFAULT_POSE, frf_metrics

__all__ = ["MODAL_CHECK_DB", "MODAL_CHECK_HZ", "ModalConvergence", "modal_convergence", "converged_modal_machine"]


#: default tolerance of the modal basis check of the flexible FRF and sweep studies, dB: eigenmodes
#: are added until the linearised FRFs in the band of :data:`MODAL_CHECK_HZ` and the loops'
#: margins, peaks and bandwidths over the whole grid change by less than this
MODAL_CHECK_DB = 1.0


#: top of the band in which the modal basis check compares the FRFs themselves, Hz (the margins,
#: peaks and bandwidths are compared over the whole grid, up to the speed cycle's Nyquist frequency)
MODAL_CHECK_HZ = 500.0


#: the loop metrics the modal basis check compares (per axis), and their kind: "db" (compared to
#: the tolerance), "deg" (to the phase of a tol_db amplitude change), "hz" (relative, likewise)
_CHECKED_METRICS = (("gm_speed_db", "db"), ("peak_speed_db", "db"), ("pm_speed_deg", "deg"), ("bw_speed_hz", "hz"),
                    ("gm_position_db", "db"), ("peak_position_db", "db"), ("pm_position_deg", "deg"),
                    ("bw_position_hz", "hz"))


@dataclass(frozen=True)
class ModalConvergence:
    """Result of :func:`modal_convergence`.

    Attributes
    ----------
    counts : tuple of int
        Fixed-interface eigenmodes per modal body (bridge and slide alike), in the order tried.
    changes_db : tuple of float
        Per count after the first: the largest change of the FRFs' magnitude (dB; the plant and
        the closed speed loop of every axis checked) from the previous count, in the band up to
        ``band_hz``.
    phase_changes_deg : tuple of float
        The same for the phase, deg.
    converged : bool
        ``confirm`` successive changes fell below ``tol_db``.
    n_eigenmodes : int
        The count that is converged: the first whose FRFs change by less than ``tol_db`` over
        each of the next ``confirm`` additions (the largest count tried if none did).
    tol_db : float
    f_max_hz : float
        Top of the checked grid (just below the speed cycle's Nyquist frequency by default), Hz.
    axes : tuple of str
    pose : Pose
    confirm : int
        Successive changes below ``tol_db`` that the check required.
    band_hz : float
        Top of the band in which the FRFs themselves were compared, Hz.
    metric_changes : tuple of dict
        Per count after the first: each checked loop metric's change from the previous count
        (``"<axis>_<metric>"``: dB, deg or Hz as the metric), as far as both counts define it.
    """
    counts: tuple
    changes_db: tuple
    phase_changes_deg: tuple
    converged: bool
    n_eigenmodes: int
    tol_db: float
    f_max_hz: float
    axes: tuple
    pose: Pose
    confirm: int = 1
    band_hz: float = 0.0
    metric_changes: tuple = ()

    def as_dict(self) -> dict[str, Any]:
        return {"counts": list(self.counts), "changes_db": list(self.changes_db),
                "phase_changes_deg": list(self.phase_changes_deg), "converged": self.converged,
                "n_eigenmodes": self.n_eigenmodes, "tol_db": self.tol_db, "f_max_hz": self.f_max_hz,
                "axes": list(self.axes), "pose": {"Y_m": self.pose.y, "A_deg": self.pose.a_deg},
                "confirm": self.confirm, "band_hz": self.band_hz,
                "metric_changes": [dict(c) for c in self.metric_changes]}


def modal_convergence(machine, pose: Pose = DEFAULT_POSE, *, axes: Sequence[str] = ("Y", "A"),
                      tol_db: float = 0.5, step: int | None = None, max_eigenmodes: int = 128, f_min: float = 1.0,
                      f_max: float | None = None, n_freqs: int = 200, build_kw: Mapping | None = None,
                      on_step=None, confirm: int = 1, band_hz: float | None = None) -> ModalConvergence:
    """Modal basis check of the flexible machine: add eigenmodes until the FRFs stop changing.

    Starting from the machine's ``[structure.modal]`` eigenmode counts (the larger of bridge and
    slide), both bodies get more fixed-interface eigenmodes at a time: the count doubles
    (``step`` None), or grows by ``step``. At each count the linearised FRFs of every axis in
    ``axes`` are computed on a log grid up to ``f_max`` and compared with the previous count: the
    plant and the closed speed loop in magnitude at every frequency up to ``band_hz``, and over
    the whole grid the loops' margins, resonance peaks and bandwidths (``gm``, ``peak``, ``pm``,
    ``bw`` of the speed and the position loop, :func:`frf_metrics`), which the resonances above
    the band still move where the open loop comes near unity gain. The basis is converged at the
    first count whose FRFs change by less than ``tol_db`` in the band, and whose dB metrics by
    less than ``tol_db``, phase margins by less than the phase of a ``tol_db`` amplitude change
    (``ln(10)/20 tol_db`` rad, 6.6 deg per dB) and bandwidths by less than that relative amount,
    over each of the next ``confirm`` additions. A
    doubling adds as many modes as the basis holds (the fixed-interface spectrum extends from the
    n-th to the 2n-th frequency), so one small change after a doubling is evidence; after a small
    addition it is not (a mode entering the band with a later addition can move the FRFs by more
    than an earlier one did: ask for ``confirm`` > 1 then).

    Parameters
    ----------
    machine : feeddrive.Machine
    pose : Pose
    axes : sequence of {"Y", "A"}
    tol_db : float
        Largest magnitude change accepted, dB (> 0).
    step : int or None
        Eigenmodes added per body per step (>= 1); None: the count doubles.
    max_eigenmodes : int
        Stop (not converged) beyond this count.
    f_min, f_max, n_freqs : float, float or None, int
        The grid, Hz (``f_max`` None: :func:`default_f_max`).
    build_kw : mapping, optional
        Passed to :func:`~feeddrive.mbs_models.assembly.build_machine`.
    on_step : callable, optional
        Called after every count as ``on_step(count, change_db)`` (``change_db`` None for the first).
    confirm : int
        Successive additions that must each change the FRFs by less than ``tol_db`` (>= 1).
    band_hz : float or None
        Top of the band of the FRF comparison, Hz (None: ``f_max``; above ``f_max``: ``f_max``).

    Returns
    -------
    ModalConvergence
    """
    if not (isinstance(tol_db, (int, float)) and tol_db > 0):
        raise ValueError(f"tol_db: expected a number > 0 dB, got {tol_db!r}")
    if step is not None and (isinstance(step, bool) or int(step) != step or step < 1):
        raise ValueError(f"step: expected None (doubling) or a whole number >= 1, got {step!r}")
    if isinstance(confirm, bool) or int(confirm) != confirm or confirm < 1:
        raise ValueError(f"confirm: expected a whole number >= 1, got {confirm!r}")
    f_max = default_f_max(machine) if f_max is None else check_f_max(machine, f_max)
    if not 0 < f_min < f_max:
        raise ValueError(f"f_min, f_max: expected 0 < f_min < f_max, got {f_min!r}, {f_max!r}")
    f = np.logspace(math.log10(f_min), math.log10(f_max), int(n_freqs))
    ms = machine.structure.modal
    n = max(int(ms.bridge_eigenmodes), int(ms.slide_eigenmodes))
    if n > max_eigenmodes:
        raise ValueError(f"max_eigenmodes: expected at least the machine's count {n}, got {max_eigenmodes!r}")
    band = f_max if band_hz is None else min(float(band_hz), f_max)
    if not band > f_min:
        raise ValueError(f"band_hz: expected a frequency above f_min = {f_min!r} Hz, got {band_hz!r}")
    in_band = f <= band
    rel = math.log(10.0) / 20.0 * float(tol_db)  # the relative change of a tol_db amplitude change
    counts, dmag, dph, dmet, ok_met = [], [], [], [], []
    prev = prev_met = None
    converged = False
    while n <= max_eigenmodes:
        m = machine.with_values({"structure.modal.bridge_eigenmodes": n, "structure.modal.slide_eigenmodes": n})
        ml = linear_model(m, pose, "flexible", **dict(build_kw or {}))
        rs = [axis_frfs(m, pose, a, f, "flexible", model_and_lin=ml) for a in axes]
        H = np.concatenate([np.stack([r.plant.H, r.speed_closed.H]) for r in rs])[:, in_band]
        met = {}
        for r in rs:
            mt = frf_metrics(r)
            for key, _ in _CHECKED_METRICS:
                v = mt.get(f"{r.axis}_{key}")
                if v is not None and getattr(v, "reason", None) is None and math.isfinite(float(v)):
                    met[f"{r.axis}_{key}"] = float(v)
        counts.append(n)
        if prev is not None:
            ok = np.isfinite(H) & np.isfinite(prev) & (H != 0) & (prev != 0)
            dmag.append(float(np.max(np.abs(20.0 * np.log10(np.abs(H[ok]) / np.abs(prev[ok]))))))
            dph.append(float(np.max(np.abs(np.degrees(np.angle(H[ok] / prev[ok]))))))
            kinds = dict(_CHECKED_METRICS)
            change, small = {}, dmag[-1] < tol_db
            for k in sorted(set(met) & set(prev_met)):
                d = met[k] - prev_met[k]
                change[k] = d
                kind = kinds[k.split("_", 1)[1]]
                limit = (tol_db if kind == "db" else math.degrees(rel) if kind == "deg"
                         else rel * abs(prev_met[k]))
                small = small and abs(d) < limit
            dmet.append(change)
            ok_met.append(small)
        if on_step is not None:
            on_step(n, dmag[-1] if prev is not None else None)
        if len(ok_met) >= confirm and all(ok_met[-int(confirm):]):
            converged = True
            break
        prev, prev_met = H, met
        n = 2 * n if step is None else n + int(step)
    n_conv = counts[-1 - int(confirm)] if converged else counts[-1]
    return ModalConvergence(tuple(counts), tuple(dmag), tuple(dph), converged, n_conv, float(tol_db), f_max,
                            tuple(axes), pose, int(confirm), float(band), tuple(dmet))


def converged_modal_machine(machine, pose: Pose = DEFAULT_POSE, *, tol_db: float = MODAL_CHECK_DB,
                            axes: Sequence[str] = ("Y", "A"), f_min: float = 1.0, f_max: float | None = None,
                            band_hz: float | None = MODAL_CHECK_HZ, **kw) -> tuple[Any, ModalConvergence]:
    """The machine with its modal basis converged: :func:`modal_convergence` at ``pose`` and the
    machine with ``structure.modal.bridge_eigenmodes`` and ``slide_eigenmodes`` set to the
    converged count (the largest count tried if none converged, with a warning on stderr).

    Parameters
    ----------
    machine : feeddrive.Machine
    pose : Pose
    tol_db, axes, f_min, f_max, band_hz, **kw
        As :func:`modal_convergence` (``band_hz`` default :data:`MODAL_CHECK_HZ`).

    Returns
    -------
    machine : feeddrive.Machine
        The same machine if its counts already are the converged count.
    check : ModalConvergence
    """
    check = modal_convergence(machine, pose, axes=axes, tol_db=tol_db, f_min=f_min, f_max=f_max, band_hz=band_hz,
                              **kw)
    if not check.converged:
        print(f"feeddrive: warning: {machine.name}: the modal basis is not converged to {check.tol_db:g} dB up to "
              f"{check.f_max_hz:.0f} Hz with {check.counts[-1]} eigenmodes per body (last change "
              f"{check.changes_db[-1] if check.changes_db else float('nan'):.2f} dB); the FRFs use "
              f"{check.n_eigenmodes}", file=sys.stderr)
    ms = machine.structure.modal
    n = int(check.n_eigenmodes)
    if int(ms.bridge_eigenmodes) == n and int(ms.slide_eigenmodes) == n:
        return machine, check
    return machine.with_values({"structure.modal.bridge_eigenmodes": n, "structure.modal.slide_eigenmodes": n}), check
