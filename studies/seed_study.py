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
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from .._util.output_folder import output_writer

__all__ = ["SeedStudyResult", "run_seed_study"]


@dataclass(frozen=True)
class SeedStudyResult:
    """Outputs of :func:`run_seed_study`: the sub-study results and the wall time per part (s)."""
    out_dir: Path
    feedforward: Any
    frf: Any
    frf_flexible: Any
    positioning: Any
    wall_seconds: Mapping[str, float] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        """Key figures of every part, flat (units in the names; the sub-folders hold the rest)."""
        out: dict[str, Any] = {"feedforward.t_T_s": self.feedforward.t_T}
        frfs = (("rigid", self.frf), ("flexible", self.frf_flexible))
        for variant, res in frfs:
            if res is None:
                continue
            for axis, by_method in res.summary()["metrics"].items():
                for method, mt in by_method.items():
                    for name in ("bw_speed_hz", "gm_speed_db", "pm_speed_deg", "bw_position_hz"):
                        out[f"frf.{variant}.{method}.{axis}.{name}"] = mt[f"{axis}_{name}"]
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


@output_writer("out_dir")
def run_seed_study(machine, out_dir: str | os.PathLike, *, frf_pose=None, positioning: Mapping[str, Any] | None = None,
                   flexible_frf: bool = True) -> SeedStudyResult:
    """Run the paper's studies on ``machine`` into ``out_dir`` (see the module docstring).

    Parameters
    ----------
    machine : feeddrive.Machine
    out_dir : path
    frf_pose : feeddrive.config.pose.Pose, optional
        Pose of the FRFs (default Y = 0, A = 90 deg as paper Fig. 3).
    positioning : mapping, optional
        Keywords for :func:`~feeddrive.studies.positioning.run_positioning_study` (default: the
        flexible model, engine ``"fast"``, variants ``scurve_standard``, ``poly_exact``,
        ``poly_exact_untimed``).
    flexible_frf : bool
        Also the linearised FRFs of the flexible machine (builds and caches its modal models on
        first use).
    """
    from ..config.pose import Pose
    from .feedforward import run_feedforward_study
    from .frf import run_frf_study
    from .positioning import run_positioning_study

    out = Path(out_dir)
    pose = Pose(y=0.0, a_deg=90.0) if frf_pose is None else frf_pose
    wall: dict[str, float] = {}

    def timed(name, func, *args, **kw):
        t0 = time.perf_counter()
        res = func(*args, **kw)
        wall[name] = time.perf_counter() - t0
        return res

    ff = timed("feedforward", run_feedforward_study, machine, out / "feedforward")
    frf = timed("frf", run_frf_study, machine, out / "frf", pose=pose, model="rigid")
    frf_flex = (timed("frf_flexible", run_frf_study, machine, out / "frf_flexible", pose=pose,
                      model="flexible", methods=("linearised",)) if flexible_frf else None)
    # the paper's comparison, the structure-aware variant, and the untimed ablation that shows
    # what the setpoint timing is worth
    pos_kw = {"feedforwards": ("scurve_standard", "poly_exact", "poly_structural", "poly_exact_untimed"),
              "model": "flexible",
              "engine": "fast", **dict(positioning or {})}
    pos = timed("positioning", run_positioning_study, machine, out / "positioning", **pos_kw)
    return SeedStudyResult(out, ff, frf, frf_flex, pos, wall)
