"""The paper's studies: what ``make demo`` runs on the shipped reference machine.

It chains the studies that reproduce the paper's results on one machine and writes each into
its own sub-folder of ``out_dir``, with one ``report.md`` on top that links them:

``feedforward/``
    Joint Y/A rest-to-rest move, optimised transition time, exact feedforward torques and motor
    angles (:func:`feeddrive.studies.feedforward.run_feedforward_study`).
``frf/``
    Paper Fig. 3 at Y = 0, A = 90 deg: speed-controlled plant, closed speed loop, closed position
    loop of Y and A, linearised (controllers' discrete frequency responses closed around the
    MIMO plant) and simulated measurement (PRBS in the time domain, H1 and coherence), rigid
    variant (:func:`feeddrive.studies.frf.run_frf_study`).
``frf_flexible/``
    The same FRFs of the flexible machine (Craig-Bampton slide and bridge), linearised only: a
    time-domain measurement of the flexible machine costs 20-40 s per simulated second.
``positioning/``
    Paper Fig. 5: joint and single-axis moves, s-curve + standard NC feedforward against the
    polynomial + exact feedforward (the paper's method with the NC's setpoint timing, and its
    untimed ablation), on the flexible machine through the fast engine (identified from the
    Exudyn model once, then cached; :func:`feeddrive.studies.positioning.run_positioning_study`).
"""
from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping

from ..config.pose import Pose

__all__ = ["SeedStudyResult", "run_seed_study", "DEMO_POSITIONING", "DEMO_FRF_POSE", "PARTS"]


#: The positioning part of the demo (paper Fig. 5, ``docs/fig5_positioning.png``): the paper's
#: comparison, the structure-aware variant, and the untimed ablation that shows what the setpoint
#: timing is worth, on the flexible machine through the fast engine.
DEMO_POSITIONING: Mapping[str, Any] = {
    "feedforwards": ("scurve_standard", "poly_exact", "poly_structural", "poly_exact_untimed"),
    "model": "flexible", "engine": "fast"}

#: The pose of the demo's FRFs (paper Fig. 3, ``docs/fig3_frf_A.png``).
DEMO_FRF_POSE = Pose(y=0.0, a_deg=90.0)

#: The parts of the demo: sub-folder -> attribute of :class:`SeedStudyResult`.
PARTS = ("feedforward", "frf", "frf_flexible", "positioning")


@dataclass(frozen=True)
class SeedStudyResult:
    """Outputs of :func:`run_seed_study`: the sub-study results and the wall time per part (s).

    The result convention: :meth:`summary` (the parts' key figures, flat), :meth:`plot` (Fig. 5 of
    the positioning part), :meth:`to_pandas` (the key figures as a table), :meth:`save` (every part
    into its sub-folder).
    """
    out_dir: Path | None
    feedforward: Any
    frf: Any
    frf_flexible: Any
    positioning: Any
    wall_seconds: Mapping[str, float] = field(default_factory=dict)
    files: Mapping[str, Path] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        """Key figures of every part, flat (units in the names; the sub-folders hold the rest)."""
        out: dict[str, Any] = {"feedforward.t_T_s": self.feedforward.t_T}
        frfs = (("rigid", self.frf), ("flexible", self.frf_flexible))
        for kind, res in frfs:
            if res is None:
                continue
            for axis, by_method in res.summary()["metrics"].items():
                for method, mt in by_method.items():
                    for name in ("bw_speed_hz", "gm_speed_db", "pm_speed_deg", "bw_position_hz"):
                        out[f"frf.{kind}.{method}.{axis}.{name}"] = mt[f"{axis}_{name}"]
        pos = self.positioning
        out["positioning.t_T_s"] = pos.plan.t_T
        scale = {"Y": (1e6, "um"), "A": (180 / math.pi * 3600, "arcsec"), "WCP_dynamic": (1e6, "um")}
        for scen, axis, name in (("joint", "Y", "peak_following_error"), ("joint", "A", "peak_following_error"),
                                 ("joint", "WCP_dynamic", "peak_following_error"),
                                 ("a_only", "Y", "peak_disturbance"), ("y_only", "A", "peak_disturbance")):
            if scen not in pos.scenarios:
                continue
            f, unit = scale[axis]
            for ff in pos.variants:
                out[f"positioning.{scen}.{ff}.{axis}.{name}_{unit}"] = pos.metric(scen, ff, axis, name) * f
        out.update({f"wall.{k}_s": v for k, v in self.wall_seconds.items()})
        return out

    def plot(self, ax=None):
        """Paper Fig. 5 of the positioning part (:meth:`PositioningStudyResult.plot`); returns the figure."""
        return self.positioning.plot(ax)

    def to_pandas(self):
        """:meth:`summary` as a :class:`pandas.DataFrame` (index ``quantity``, column ``value``)."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("SeedStudyResult.to_pandas needs pandas (pip install pandas)") from None
        s = self.summary()
        return pd.DataFrame({"value": list(s.values())}, index=pd.Index(list(s), name="quantity"))

    def save(self, out_dir: str | os.PathLike) -> dict[str, Path]:
        """Write every part into its sub-folder of ``out_dir`` (``feedforward/``, ``frf/``,
        ``frf_flexible/``, ``positioning/``: each part's own ``save``). Returns the paths as
        ``"<part>/<name>"``."""
        from .._util.output_folder import write_output_folder

        def write(out: Path) -> dict[str, Path]:
            files: dict[str, Path] = {}
            for name in PARTS:
                res = getattr(self, name)
                if res is not None:
                    files.update({f"{name}/{k}": Path(v) for k, v in res.save(out / name).items()})
            return files
        return write_output_folder(out_dir, write, facts={"machine": self.positioning.machine_name})


def run_seed_study(machine, out_dir: str | os.PathLike | None, *, frf_pose=None,
                   positioning: Mapping[str, Any] | None = None, flexible_frf: bool = True) -> SeedStudyResult:
    """Run the paper's studies on ``machine`` and write them into ``out_dir`` (see the module
    docstring; :meth:`SeedStudyResult.save`).

    Parameters
    ----------
    machine : feeddrive.Machine
    out_dir : path or None
        None: nothing written.
    frf_pose : feeddrive.config.pose.Pose, optional
        Pose of the FRFs (default :data:`DEMO_FRF_POSE`, Y = 0, A = 90 deg as paper Fig. 3).
    positioning : mapping, optional
        Keywords for :func:`~feeddrive.studies.positioning.run_positioning_study` over
        :data:`DEMO_POSITIONING` (the flexible model, engine ``"fast"``, variants
        ``scurve_standard``, ``poly_exact``, ``poly_structural``, ``poly_exact_untimed``).
    flexible_frf : bool
        Also the linearised FRFs of the flexible machine (builds and caches its modal models on
        first use).
    """
    from .feedforward import run_feedforward_study
    from .frf import run_frf_study
    from .positioning import run_positioning_study

    pose = DEMO_FRF_POSE if frf_pose is None else frf_pose
    wall: dict[str, float] = {}

    def timed(name, func, *args, **kw):
        t0 = time.perf_counter()
        res = func(*args, **kw)
        wall[name] = time.perf_counter() - t0
        return res

    ff = timed("feedforward", run_feedforward_study, machine, None)
    frf = timed("frf", run_frf_study, machine, None, pose=pose, model="rigid")
    frf_flex = (timed("frf_flexible", run_frf_study, machine, None, pose=pose,
                      model="flexible", methods=("linearised",)) if flexible_frf else None)
    pos = timed("positioning", run_positioning_study, machine, None, **{**DEMO_POSITIONING, **dict(positioning or {})})
    result = SeedStudyResult(None, ff, frf, frf_flex, pos, wall)
    return result if out_dir is None else replace(result, out_dir=Path(out_dir), files=result.save(out_dir))
