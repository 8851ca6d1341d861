"""FRF study (paper Fig. 3): speed-controlled plant, closed speed loop and closed position loop of
the Y and A axes at a pose, linearised and as a simulated NC measurement.

Three FRFs per axis, each computed two ways:

``linearised``
    The machine model (:func:`feeddrive.mbs_models.linearize.linearize`) gives ``G(jw)``, all
    motor torques -> all motor speeds and -> all fed-back positions (MIMO: gantry and main-sub
    drives included). It is sampled with a zero-order hold at the current cycle
    (``G zoh_response(T_c)``: the bank's torque is held over each cycle; the time simulation
    writes the held torques with their exact impulse, ``hold="impulse"``, so it holds them the
    same way, without an extra half-cycle delay) and the controllers of
    all drives are closed around it with their discrete frequency responses
    (:func:`feeddrive.control.freqresp.close_speed_loops` /
    :func:`~feeddrive.control.freqresp.close_position_loops`).
``simulated``
    A time simulation of the machine with the controller bank
    (:func:`feeddrive.simulation.exudyn_engine.simulate`) in which the bank's measuring-function
    excitation (:class:`feeddrive.control.bank.DriveExcitation`) injects a seeded PRBS (default)
    or band-limited noise, and the FRF is estimated from the logged signals as the NC does it
    (:mod:`feeddrive.studies.signals`: H1 estimate and coherence; indirect estimate for the
    plant).

What is excited and measured (``excite="all"``, the default; ``"guide"`` excites the guide drive
only):

=====================  ==========================================================================
speed-controlled plant  torque-setpoint excitation (N m, per speed cycle, added after the
                        current-setpoint filters) on every drive of the axis (``"guide"``: the
                        guide drive only); **all drives of the machine speed-controlled** (position
                        controllers off, speed setpoint 0), the other drives held by their speed
                        controllers. Estimate: guide motor speed over guide actual torque,
                        ``G = H_{w r} / H_{M r}`` (indirect, at the current cycle), rad/s per N m.
closed speed loop       speed-setpoint excitation (rad/s, per speed cycle) on every drive of the
                        axis (``"guide"``: the guide and its sub, which gets its main's speed
                        setpoint); all drives speed-controlled. Estimate: guide motor speed over
                        the excitation at the speed cycle (H1), 1.
closed position loop    position-setpoint excitation (m or rad, per position cycle) on every
                        position-controlled drive of the axis (a gantry's setpoint comes from the
                        guide's interpolator; subs follow their main); all position loops closed,
                        the other axis holds its position. Estimate: guide fed-back position over
                        the setpoint at the position cycle (H1), 1.
=====================  ==========================================================================

Metrics per axis: bandwidth (-3 dB) and resonance peak of both closed loops, plant resonances,
gain and phase margins of the open speed loop ``L_n = P (C_n D_n H_n T_i M_n + k_T Y_e)`` (the
plant ``P`` times the measured drive's speed controller, delays, hold and closed current loop)
and of the open position loop ``L_p = M_p T_p / (1 - M_p T_p)`` (from the closed position loop
``T_p`` and its measurement delay ``M_p``), for each method.

The study is split by concern: :mod:`.frf_compute` computes (linearised and simulated FRFs,
metrics), :mod:`.frf_result` holds the results, :mod:`.frf_report` writes them; this module
re-exports their public names and :func:`run_frf_study` computes and then writes.

Python
------
>>> from feeddrive import load_machine, reference_machine_path
>>> from feeddrive.studies.frf import axis_frfs, run_frf_study
>>> m = load_machine(reference_machine_path())
>>> r = axis_frfs(m, Pose(y=0.0, a_deg=90), "Y", np.logspace(0, 3, 300), "rigid")   # doctest: +SKIP
>>> f, H = r.speed_closed                                                                   # doctest: +SKIP
>>> run_frf_study(m, "results/frf")                                                         # doctest: +SKIP
"""
from __future__ import annotations

import os
import time
from dataclasses import replace
from typing import Mapping, Sequence

from ..pose import Pose
from .frf_compute import (FRF_CASE_SETTINGS, MeasurementSettings, axis_frfs, compute_frf_study, excitation_plan, frf,
                          frf_case, linear_model, simulated_axis_frfs)
from .frf_report import write_frf_study
from .frf_result import DEFAULT_POSE, FRF, KINDS, METHODS, AxisFRFs, FRFStudyResult, frf_metrics

__all__ = ["FRF", "AxisFRFs", "FRFStudyResult", "MeasurementSettings", "KINDS", "METHODS",
           "frf", "excitation_plan", "linear_model", "axis_frfs", "simulated_axis_frfs", "frf_metrics",
           "run_frf_study", "compute_frf_study", "write_frf_study", "frf_case", "FRF_CASE_SETTINGS", "DEFAULT_POSE"]


def run_frf_study(machine, out_dir: str | os.PathLike | None, *, pose: Pose = DEFAULT_POSE,
                  model: str = "rigid", axes: Sequence[str] = ("Y", "A"), f_min: float = 1.0,
                  f_max: float | None = None, n_freqs: int = 400, methods: Sequence[str] = METHODS,
                  measured: Mapping[str, str | os.PathLike] | None = None, excite: str = "all",
                  measurement: MeasurementSettings | None = None, sim_variant: str | None = None,
                  coherence_min: float = 0.9, figures: bool = True,
                  modal_tol_db: float | None = None) -> FRFStudyResult:
    """The FRF study of paper Fig. 3 for the axes at ``pose``.

    Parameters
    ----------
    machine : feeddrive.Machine
    out_dir : path or None
        Writes ``report.md``, ``summary.json``, ``frf_<axis>_<method>.csv`` and ``frf_<axis>.png``
        (atomic writes); None: nothing written.
    pose : Pose
        Default Y = 0, A = 90 deg.
    model : {"rigid", "flexible"}
        Of the linearised model (and of the simulation unless ``sim_variant``).
    axes : sequence of {"Y", "A"}
    f_min, f_max, n_freqs : float, float, int
        Log-spaced grid of the linearised FRFs, Hz.
    methods : subset of ("linearised", "simulated")
    measured : mapping ``"<axis>:<kind>"`` -> CSV path, optional
        Measured FRFs (:func:`~feeddrive.studies.measurements.read_frf_csv`), kind one of
        :data:`KINDS`; overlaid and compared (``frf_deviation``, within the simulated range).
    excite : {"all", "guide"}
    measurement : MeasurementSettings, optional
        Of the simulated measurement.
    sim_variant : str, optional
        Variant of the time simulation (default ``variant``; the flexible one runs 40-77 s per
        simulated second).
    coherence_min : float
        Simulated points used for metrics and plots.
    modal_tol_db : float, optional
        Flexible model: the modal basis check
        (:func:`~feeddrive.studies.frf_compute.modal_convergence`), in the report.
    """
    t0 = time.perf_counter()
    res = compute_frf_study(machine, pose=pose, model=model, axes=axes, f_min=f_min, f_max=f_max, n_freqs=n_freqs,
                            methods=methods, measured=measured, excite=excite, measurement=measurement,
                            sim_variant=sim_variant, coherence_min=coherence_min, modal_tol_db=modal_tol_db)
    if out_dir is None:
        return res
    res = write_frf_study(res, out_dir, figures=figures, coherence_min=coherence_min)
    return replace(res, wall_seconds=time.perf_counter() - t0)
