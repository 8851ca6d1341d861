"""Drive-train resonances of a machine at a pose, and current-setpoint notches that sit on none of them.

The resonances a drive's current-setpoint notches are meant to suppress are the peaks of the plant
its speed loop sees: the flexible machine model linearised at the pose
(:func:`feeddrive.studies.frf.linearised.linear_model`: static equilibrium, meshes in tooth
contact), motor speed (rad/s) per motor torque (N m), sampled with the zero-order hold of the
current cycle, on the grid of the tuner refined until every lightly damped peak is resolved
(:func:`feeddrive.control.tune_loops.refine_frequencies`). Two curves per drive, the ones the tuner
places its notches on (:func:`feeddrive.control.autotune.resonance_clusters`): the drive's own
response ``|G_ii|`` and its response to the same torque on every drive of its axis, the common
mode ``|sum_j G_ij|``. A resonance is a peak of either curve with a prominence of at least
:data:`PROMINENCE_DB` (:func:`feeddrive.analysis.metrics.plant_resonances`).

Why the flexible model: it is what places the notches. The reference machine's notches (Y 124.2 Hz;
A 243.9, 326.2 and 497.4 Hz) sit within 4 % of its flexible model's peaks at :data:`REFERENCE_POSE`
(Y 125.5 Hz; A 244.6, 314.3 and 508.0 Hz, where the slide on its guide shoes and the bridge move
with the drive trains); the rigid model has no A peak within 25 % of 244 or 497 Hz and its
nearest Y peak at 141.8 Hz, and the lumped model one resonance per axis (Y 128 Hz, A 102 Hz)
(``tests/test_hostile_check.py``).

A notch is left behind (:func:`notch_findings`) when its centre frequency is more than
:data:`NOTCH_TOLERANCE` (10 %) away from every resonance of its drive, ``|f_notch / f_r - 1| >
0.1`` for every ``f_r``: the tuner centres a notch on the resonances of all its poses, so on the
machine it was tuned for it sits within half its width (damping 0.15 at least) of the resonance
at any one pose.

Cost: one linearisation of the flexible machine and two refined FRF grids, about 1 s of CPU with
the modal models in the cache (their first reduction takes about 7 s more); no time simulation.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config.pose import Pose

__all__ = ["REFERENCE_POSE", "NOTCH_TOLERANCE", "PROMINENCE_DB", "DriveResonances", "drive_resonances",
           "notch_findings"]

#: the pose the check linearises the machine at: the slide at Y = 0, the bridge at A = 0 (its
#: assembled reference orientation)
REFERENCE_POSE = Pose(y=0.0, a_deg=0.0)
#: a notch further than this share from every resonance of its drive is reported
NOTCH_TOLERANCE = 0.10
#: dB, the smallest prominence of a peak that counts as a resonance (the tuner's)
PROMINENCE_DB = 3.0


@dataclass(frozen=True)
class DriveResonances:
    """The drive-train resonances of the drives of a machine at a pose (module docstring).

    Attributes
    ----------
    pose : Pose
    model : str
        The model kind linearised (``"flexible"`` or ``"rigid"``).
    frequencies_hz : dict
        Drive name -> resonance frequencies, Hz, ascending (the peaks of both curves).
    prominence_db : dict
        Drive name -> their prominences, dB (the larger where both curves peak within 0.5 %).
    """

    pose: Pose
    model: str
    frequencies_hz: dict
    prominence_db: dict

    def nearest(self, drive: str, f_hz: float) -> tuple[float, float]:
        """``(f_r, d)``: the resonance of ``drive`` nearest ``f_hz`` (Hz) in relative terms and the
        relative distance ``f_hz / f_r - 1``; ``(nan, inf)`` when the drive has none."""
        fr = np.asarray(self.frequencies_hz[drive], float)
        if fr.size == 0:
            return float("nan"), float("inf")
        d = f_hz / fr - 1.0
        i = int(np.argmin(np.abs(d)))
        return float(fr[i]), float(d[i])


def _merge(found: list) -> tuple[list[float], list[float]]:
    """Peaks of several curves as one ascending list: peaks within 0.5 % are one (the more prominent)."""
    out: list[list[float]] = []
    for f, p in sorted(found):
        if out and f <= out[-1][0] * 1.005:
            if p > out[-1][1]:
                out[-1] = [f, p]
            continue
        out.append([f, p])
    return [f for f, _ in out], [p for _, p in out]


def drive_resonances(machine, pose: Pose = REFERENCE_POSE, *, model: str = "flexible",
                     prominence_db: float = PROMINENCE_DB) -> DriveResonances:
    """The drive-train resonances of every drive of ``machine`` at ``pose`` (module docstring).

    Parameters
    ----------
    machine : feeddrive.Machine
    pose : Pose
        Default :data:`REFERENCE_POSE`.
    model : {"flexible", "rigid"}
        The model kind linearised (the check uses the flexible one: module docstring).
    prominence_db : float
        Smallest prominence of a resonance, dB.

    Returns
    -------
    DriveResonances
    """
    from ..analysis.metrics import plant_resonances
    from ..control.drive import DrivePars
    from ..control.freqresp import zoh_response
    from ..control.mainsub import MainSubPars
    from ..control.tune_data import default_frequencies
    from ..control.tune_loops import refine_frequencies, symmetry_modes
    from .frf.linearised import default_f_max, linear_model

    _, lin = linear_model(machine, pose, model)
    cycle = machine.sampling.current_cycle
    freqs, proms = {}, {}
    for axis in ("Y", "A"):
        names = list(machine.axis_drives(axis))
        if not names:
            continue
        drives = [DrivePars.from_machine(machine, n) for n in names]
        pairs = [MainSubPars.from_machine(machine, p) for p, c in machine.main_sub.items() if c.main in names]
        V, _ = symmetry_modes(drives, pairs)
        speeds = [f"motor_speed:{n}" for n in names]

        def plant(f, names=names, speeds=speeds):
            return lin.frf(f, inputs=names, outputs=speeds) * zoh_response(cycle, f)[:, None, None]

        f, G = refine_frequencies(plant, default_frequencies(f_max=default_f_max(machine)), V)
        common = G.sum(axis=2)
        for i, n in enumerate(names):
            found = [(r.f_hz, r.prominence_db) for H in (G[:, i, i], common[:, i])
                     for r in plant_resonances(f, H, prominence_db=prominence_db)]
            freqs[n], proms[n] = _merge(found)
    return DriveResonances(pose, model, freqs, proms)


def notch_findings(machine, resonances: DriveResonances | None = None, *,
                   tolerance: float = NOTCH_TOLERANCE) -> list:
    """The current-setpoint notches of ``machine`` more than ``tolerance`` away from every
    drive-train resonance of their drive (module docstring), as
    :class:`feeddrive.config.checks.Finding`: one per notch, naming the drives that have it (the
    drives of an axis usually share their filters), its frequency, the nearest resonance and how far
    it is. ``resonances``: default :func:`drive_resonances` at :data:`REFERENCE_POSE` (computed
    only when the machine has a notch)."""
    from ..config.checks import Finding

    notches = [(n, i, float(flt.frequency)) for n, d in machine.drives.items()
               for i, flt in enumerate(d.control.current_filters) if flt.type == "notch"]
    if not notches:
        return []
    res = drive_resonances(machine) if resonances is None else resonances
    groups: dict[tuple, list[tuple[str, float]]] = {}
    for name, i, f in notches:
        f_r, d = res.nearest(name, f)
        if abs(d) > tolerance:  # drives whose notch and nearest resonance agree to 0.5 Hz: one finding
            key = (i, round(f, 1), None if f_r != f_r else round(2.0 * f_r))
            groups.setdefault(key, []).append((name, d))
    out = []
    for (i, f, f_r), members in groups.items():
        names, d = [n for n, _ in members], members[0][1]
        where = (f"no drive-train resonance of the {res.model} model at {res.pose.label()}" if f_r is None else
                 f"{abs(d):.0%} {'above' if d > 0 else 'below'} the nearest drive-train resonance "
                 f"{0.5 * f_r:.1f} Hz of the {res.model} model at {res.pose.label()}")
        out.append(Finding(f"drives.{names[0]}.control.current_filters[{i}]",
                           f"notch {f:.1f} Hz of {', '.join(names)} is {where} (more than {tolerance:.0%} from "
                           f"every one): it suppresses nothing there; retune the filters (feeddrive tune)"))
    return out
