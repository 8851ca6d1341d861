"""The FRF study (paper Fig. 3) of the Y and A axes at a pose: the quick :func:`frf` of one axis,
:func:`compute_frf_study` (linearised and simulated FRFs, metrics, the modal basis check),
:func:`run_frf_study` (computed, then written) and the parameter-study case :func:`frf_case`.

Metrics per axis: bandwidth (-3 dB) and resonance peak of both closed loops, plant resonances,
gain and phase margins of the open speed loop ``L_n = P (C_n D_n H_n T_i M_n + k_T Y_e)`` (the
plant ``P`` times the measured drive's speed controller, delays, hold and closed current loop)
and of the open position loop ``L_p = M_p T_p / (1 - M_p T_p)`` (from the closed position loop
``T_p`` and its measurement delay ``M_p``), for each method. Python use: :mod:`feeddrive.studies.frf`.
"""
from __future__ import annotations

import math
import os
import time
from dataclasses import replace
from typing import Any, Mapping, Sequence

import numpy as np

from ..._util.deprecation import renamed_keyword
from ...config.pose import Pose
from .linearised import axis_frfs, check_f_max, default_f_max, linear_model
from .measurement import MeasurementSettings, measurement_friction, simulated_axis_frfs
from .modal_check import MODAL_CHECK_DB, MODAL_CHECK_HZ, converged_modal_machine
from .result import DEFAULT_POSE, KINDS, METHODS, AxisFRFs, FRFStudyResult, frf_metrics

__all__ = ["frf", "compute_frf_study", "run_frf_study", "frf_case", "FRF_CASE_SETTINGS"]


def frf(machine, pose: Pose = DEFAULT_POSE, axis: str = "Y", model: str = "rigid", *,
        method: str = "linearised", freqs=None, excite: str = "all",
        settings: MeasurementSettings | None = None) -> AxisFRFs:
    """FRFs of one axis at a pose (paper Fig. 3): plant, closed speed loop, closed position loop.

    Parameters
    ----------
    machine : feeddrive.Machine, str or path-like
        The machine, a machine file or a shipped name (``"reference"``).
    pose : Pose
    axis : {"Y", "A"}
    model : {"rigid", "flexible"}
    method : {"linearised", "simulated"}
        The controllers' discrete frequency responses closed around the linearised MIMO plant,
        or a simulated NC measurement (PRBS excitation, H1 estimate, coherence) on the engine of
        ``settings.engine``.
    freqs : array_like, optional
        Frequencies of the linearised FRFs, Hz.
    excite : {"all", "guide"}
        Excite every drive of the axis or the guide drive only.
    settings : MeasurementSettings, optional
        Of the simulated measurement.

    Returns
    -------
    AxisFRFs
        With ``.plot()``; the plant in rad/s per N m (motor side), the closed loops dimensionless.
    """
    from ...config.machine import Machine
    from ...config.reader import load_machine

    machine = machine if isinstance(machine, Machine) else load_machine(machine)
    if method == "linearised":
        if settings is not None:
            raise ValueError("settings: only for method='simulated'")
        return axis_frfs(machine, pose, axis, freqs, model, excite=excite)
    if method == "simulated":
        if freqs is not None:
            raise ValueError("freqs: only for method='linearised' (a measurement has its own frequency lines)")
        return simulated_axis_frfs(machine, pose, axis, model, excite=excite, settings=settings)
    raise ValueError(f"method: expected 'linearised' or 'simulated', got {method!r}")


def compute_frf_study(machine, *, pose: Pose = DEFAULT_POSE,
                  model: str = "rigid", axes: Sequence[str] = ("Y", "A"), f_min: float = 1.0,
                  f_max: float | None = None, n_freqs: int = 400, methods: Sequence[str] = METHODS,
                  measured: Mapping[str, str | os.PathLike] | None = None, excite: str = "all",
                  measurement: MeasurementSettings | None = None, sim_model: str | None = None,
                  coherence_min: float = 0.9, modal_tol_db: float | None = MODAL_CHECK_DB,
                  modal_band_hz: float | None = MODAL_CHECK_HZ, sim_variant: str | None = None) -> FRFStudyResult:
    """The FRF study of paper Fig. 3 for the axes at ``pose``, computed (nothing written:
    :func:`feeddrive.studies.frf.report.write_frf_study` writes it).

    Parameters
    ----------
    machine : feeddrive.Machine
    pose : Pose
        Default Y = 0, A = 90 deg.
    model : {"rigid", "flexible"}
        Of the linearised model (and of the simulation unless ``sim_model``).
    axes : sequence of {"Y", "A"}
    f_min, f_max, n_freqs : float, float or None, int
        Log-spaced grid of the linearised FRFs, Hz (``f_max`` None: :func:`default_f_max`, just
        below the speed cycle's Nyquist frequency).
    methods : subset of ("linearised", "simulated")
    measured : mapping ``"<axis>:<kind>"`` -> CSV path, optional
        Measured FRFs (:func:`~feeddrive.analysis.measurements.read_frf_csv`), kind one of
        :data:`KINDS`; overlaid and compared (``frf_deviation``, within the simulated range).
    excite : {"all", "guide"}
    measurement : MeasurementSettings, optional
        Of the simulated measurement.
    sim_variant : str, optional
        Deprecated name of ``sim_model``.
    sim_model : str, optional
        Model kind of the time simulation (default ``model``; the flexible one runs 40-77 s per
        simulated second).
    coherence_min : float
        Simulated points used for metrics and plots.
    modal_tol_db : float or None
        Flexible model (linearised or simulated): the modal basis is checked first
        (:func:`converged_modal_machine`: :func:`modal_convergence` with this tolerance, dB, on
        the FRFs up to ``modal_band_hz`` and on the loops' margins, peaks and bandwidths up to
        ``f_max``, on the study's grid, at ``pose``) and every FRF is computed with the converged eigenmode count,
        reported in ``modal``; default :data:`MODAL_CHECK_DB`. None: the machine's
        ``[structure.modal]`` counts, unchecked. The rigid model has no modal basis (ignored).
    modal_band_hz : float or None
        Top of the band of the check's FRF comparison, Hz (default :data:`MODAL_CHECK_HZ`; None:
        ``f_max``).
    """
    sim_model = renamed_keyword("compute_frf_study", "sim_variant", sim_variant, "sim_model", sim_model)
    model_kind = model  # the model kind ("rigid" | "flexible")
    from ...analysis.deviation import frf_deviation
    from ...analysis.measurements import read_frf_csv

    t0 = time.perf_counter()
    for m in methods:
        if m not in METHODS:
            raise ValueError(f"methods: unknown method {m!r}; expected {', '.join(METHODS)}")
    if not methods:
        raise ValueError("methods: expected at least one of " + ", ".join(METHODS))
    for a in axes:
        if a not in ("Y", "A"):
            raise ValueError(f"axes: expected 'Y' or 'A', got {a!r}")
    f_max = default_f_max(machine) if f_max is None else check_f_max(machine, f_max)
    if not (0 < f_min < f_max):
        raise ValueError(f"f_min, f_max: expected 0 < f_min < f_max, got {f_min!r}, {f_max!r}")
    meas = {}
    for key, path in (measured or {}).items():
        a, _, kind = key.partition(":")
        if a not in axes or kind not in KINDS:
            raise ValueError(f"measured: key {key!r}: expected '<axis>:<kind>' with axis in {tuple(axes)} and kind "
                             f"one of {', '.join(KINDS)}")
        meas[key] = read_frf_csv(path)
    modal = None
    if modal_tol_db is not None and "flexible" in (model_kind, sim_model):
        machine, modal = converged_modal_machine(machine, pose, tol_db=float(modal_tol_db), axes=tuple(axes),
                                                 f_min=f_min, f_max=f_max, band_hz=modal_band_hz,
                                                 n_freqs=int(n_freqs))
    f = np.logspace(math.log10(f_min), math.log10(f_max), int(n_freqs))
    results: dict[str, dict[str, AxisFRFs]] = {}
    metrics: dict[str, dict[str, dict]] = {}
    # beside a simulated measurement the linearisation models its friction (at rest both axes
    # sticking within their pre-sliding, with an offset speed the measured axis sliding); alone,
    # the mechanics without it (sliding); one model per distinct state
    lins: dict = {}
    for a in axes:
        results[a] = {}
        if "linearised" in methods:
            fr = measurement_friction(a, measurement) if "simulated" in methods else {"Y": "sliding", "A": "sliding"}
            key = tuple(sorted(fr.items()))
            if key not in lins:
                lins[key] = linear_model(machine, pose, model_kind, friction=fr)
            results[a]["linearised"] = axis_frfs(machine, pose, a, f, model_kind, excite=excite,
                                                 model_and_lin=lins[key])
        if "simulated" in methods:
            results[a]["simulated"] = simulated_axis_frfs(machine, pose, a, sim_model or model_kind, excite=excite,
                                                          settings=measurement)
        metrics[a] = {m: frf_metrics(r, coherence_min=coherence_min) for m, r in results[a].items()}
    devs = {}
    for key, mf in meas.items():
        a, _, kind = key.partition(":")
        for meth, r in results[a].items():
            frf = r[kind]
            ok = frf.valid(coherence_min if meth == "simulated" else None)
            if ok.sum() < 2:
                continue
            fs, Hs = frf.f[ok], frf.H[ok]
            lo, hi = max(fs[0], mf.f[mf.f > 0][0]), min(fs[-1], mf.f[-1])
            if lo >= hi:
                continue
            try:
                devs[f"{key}:{meth}"] = frf_deviation(mf, fs, Hs, f_range=(lo, hi))
            except ValueError:
                continue
    res = FRFStudyResult(pose, model_kind, results, metrics, devs, meas, {}, time.perf_counter() - t0,
                         (float(f_min), float(f_max)), machine.sampling.position_cycle, modal,
                         (measurement or MeasurementSettings()).as_dict() if "simulated" in methods else None)
    return res


#: Settings of :func:`frf_case` and their defaults.
FRF_CASE_SETTINGS: Mapping[str, Any] = {"y": 0.0, "a_deg": 90.0, "model": "rigid", "axes": ("Y", "A"),
                                        "excite": "all", "f_min": 1.0, "f_max": None, "n_freqs": 400,
                                        "friction": "sliding"}


def frf_case(machine, settings: Mapping[str, Any]) -> dict[str, float]:
    """Study function (registry name ``"frf"``): linearised FRF metrics at a pose.

    Settings (:data:`FRF_CASE_SETTINGS`, all optional; another key is an error): ``y`` (m,
    default 0), ``a_deg`` (default 90), ``model`` (``"rigid"``), ``axes`` (``["Y", "A"]``),
    ``excite`` (``"all"``), ``f_min``/``f_max`` (Hz, 1 / None: :func:`default_f_max`), ``n_freqs`` (400),
    ``friction`` (``"sliding"``, the mechanics without the Coulomb friction, or ``"rest"``, its
    pre-sliding). Returns
    :func:`frf_metrics` of every axis (``Y_bw_speed_hz``, ``Y_pm_speed_deg``, ...).
    """
    from ...parameter_study.settings import study_settings

    s = study_settings("frf", settings, FRF_CASE_SETTINGS)
    pose = Pose(y=float(s["y"]), a_deg=float(s["a_deg"]))
    model = str(s["model"])
    f_max = default_f_max(machine) if s["f_max"] is None else check_f_max(machine, s["f_max"], "frf: settings.f_max")
    f = np.logspace(math.log10(float(s["f_min"])), math.log10(f_max), int(s["n_freqs"]))
    ml = linear_model(machine, pose, model, friction=s["friction"])
    out: dict[str, float] = {}
    for a in s["axes"]:
        out.update(frf_metrics(axis_frfs(machine, pose, a, f, model, excite=str(s["excite"]), model_and_lin=ml)))
    return out


def run_frf_study(machine, out_dir: str | os.PathLike | None, *, pose: Pose = DEFAULT_POSE,
                  model: str = "rigid", axes: Sequence[str] = ("Y", "A"), f_min: float = 1.0,
                  f_max: float | None = None, n_freqs: int = 400, methods: Sequence[str] = METHODS,
                  measured: Mapping[str, str | os.PathLike] | None = None, excite: str = "all",
                  measurement: MeasurementSettings | None = None, sim_model: str | None = None,
                  coherence_min: float = 0.9, figures: bool = True,
                  modal_tol_db: float | None = MODAL_CHECK_DB,
                  modal_band_hz: float | None = MODAL_CHECK_HZ, sim_variant: str | None = None) -> FRFStudyResult:
    """The FRF study of paper Fig. 3 for the axes at ``pose``: :func:`compute_frf_study`, then
    :meth:`FRFStudyResult.save` (:func:`~feeddrive.studies.frf.report.write_frf_study`).

    Parameters
    ----------
    machine : feeddrive.Machine
    out_dir : path or None
        Writes ``report.md``, ``summary.json``, ``frf_<axis>_<method>.csv`` and ``frf_<axis>.png``
        (atomic writes); None: nothing written.
    figures : bool
        Write the figures too.
    pose, model, axes, f_min, f_max, n_freqs, methods, measured, excite, measurement, sim_model, coherence_min, modal_tol_db, modal_band_hz
        As :func:`~feeddrive.studies.frf.study.compute_frf_study`.
    """
    sim_model = renamed_keyword("run_frf_study", "sim_variant", sim_variant, "sim_model", sim_model)
    t0 = time.perf_counter()
    res = compute_frf_study(machine, pose=pose, model=model, axes=axes, f_min=f_min, f_max=f_max, n_freqs=n_freqs,
                            methods=methods, measured=measured, excite=excite, measurement=measurement,
                            sim_model=sim_model, coherence_min=coherence_min, modal_tol_db=modal_tol_db,
                            modal_band_hz=modal_band_hz)
    res = replace(res, wall_seconds=time.perf_counter() - t0)
    return res if out_dir is None else replace(res, files=res.save(out_dir, figures=figures,
                                                                   coherence_min=coherence_min))
