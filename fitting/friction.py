"""Friction measurements: constant-speed runs, motor torque against axis speed, and their model.

An NC records the motor torque of an axis travelling at constant speed in both directions (the
"friction characteristic"). Per run the mean torque of the axis's motors (their sum, motor side,
N m) at the axis speed (load side, m/s or rad/s), and for the A axis its angle. The file::

    # axis: Y
    speed,torque_nm[,y_m][,a_deg]
    -0.05,5.1
    0.05,8.9

The model of a run at speed ``v`` and pose ``(y, A)``:

    T(v) = T_hold(y, A) + k (F(v) + d v),

``T_hold`` the direction-independent part, the sum of the axis's holding torques at rest at that
pose (the rigid Exudyn machine's static solution, :func:`holding_torque`: on Y the weight of slide
and bridge less the counterbalance, on A the bridge's weight on its eccentricity, ``m_L g e cos A``; the main-sub
tension cancels in the sum), ``F`` the sliding force of the axis' Coulomb friction element
(:meth:`Machine.friction`: ``y_axis.guide_coulomb``, ``a_axis.bearing_coulomb``, the law every
engine applies, :meth:`~feeddrive.physics.friction.CoulombFriction.sliding_force`), ``d`` the
viscous friction (``y_axis.guide_friction``, ``a_axis.bearing_friction``) and ``k`` the load-to-motor factor (``pitch / 2 pi`` on Y, ``1 / i_G``
on A). So the runs in both directions separate the direction-independent part from the Coulomb
and viscous parts, and runs at several A angles separate the eccentric weight.

The residual of a run is its torque error on the scale of the FRF lines' log error (:mod:`.objective`):

* with the file's torque noise stated (``noise_nm`` in the set file: the standard deviation of a
  run's mean torque, N m), in units of that noise times :data:`NOISE_UNIT`,
  ``(T - T_m) / noise_nm * NOISE_UNIT``: a run off by its noise counts as an FRF line off by the
  noise of an NC measurement's line (0.2 dB), so the runs and the lines weigh by what each
  measures (the residual scatter of the fit and its intervals then stand for both), and a run
  many times its noise off is an outlier to the solver's robust loss as an FRF line would be;
* without it, relative to the largest measured torque of the file, ``(T - T_m) / max |T_m|``
  (a relative error: on Y the weight's holding torque makes every run count about as a line of
  the same relative error).

Either way times ``sqrt(weight)``.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
import numpy as np

from ..config.pose import Pose
from .errors import FitInputError

__all__ = ["FrictionMeasurement", "read_friction_csv", "friction_torques", "write_friction_csv", "FRICTION_COLUMNS",
           "NOISE_UNIT"]

#: required columns of a friction file (``y_m`` and ``a_deg`` optional)
FRICTION_COLUMNS = ("speed", "torque_nm")
#: the residual of a run off by its stated noise: the log error of an FRF line off by 0.2 dB
#: (0.023 Np; 1.3 deg of phase), the noise of an NC measurement's line (module docstring)
NOISE_UNIT = 0.2 * math.log(10.0) / 20.0


@dataclass(frozen=True, eq=False)
class FrictionMeasurement:
    """Constant-speed runs of one axis.

    Attributes
    ----------
    axis : {"Y", "A"}
    speed : ndarray
        Load side, m/s or rad/s (never 0: a run at rest is no friction run).
    torque : ndarray
        Sum of the axis's motor torques, N m.
    poses : tuple of Pose
        The pose of each run (the file's ``y_m`` / ``a_deg`` columns, else the set file's pose).
    weight : float
    name, where : str
    noise_nm : float or None
        The standard deviation of a run's mean torque, N m (None: not stated; the module docstring).
    kind : str
        ``"friction"``.
    """
    axis: str
    speed: np.ndarray
    torque: np.ndarray
    poses: tuple
    weight: float = 1.0
    name: str = ""
    where: str = ""
    noise_nm: float | None = None
    kind: str = field(default="friction", init=False)

    def __post_init__(self):
        where = self.where or "friction measurement"
        if self.axis not in ("Y", "A"):
            raise FitInputError(f"{where}.axis: expected 'Y' or 'A', got {self.axis!r}")
        v, t = np.asarray(self.speed, float), np.asarray(self.torque, float)
        if v.shape != t.shape or v.ndim != 1 or v.size < 2 or len(self.poses) != v.size:
            raise FitInputError(f"{where}: expected at least 2 runs with a speed, a torque and a pose each")
        if np.any(v == 0):
            raise FitInputError(f"{where}: a run at speed 0 (row {int(np.nonzero(v == 0)[0][0]) + 1}); friction "
                                f"runs travel at a constant speed in either direction")
        if not (np.any(v > 0) and np.any(v < 0)):
            raise FitInputError(f"{where}: runs in one direction only; both directions separate the "
                                f"direction-independent part from the friction")
        for key, x, what in (("weight", self.weight, ""),
                             ("noise_nm", self.noise_nm, " (N m: the standard deviation of a run's mean torque)")):
            if key == "noise_nm" and x is None:
                continue
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) or x <= 0:
                raise FitInputError(f"{where}.{key}: expected a finite number > 0{what}, got {x!r}")
        object.__setattr__(self, "speed", v)
        object.__setattr__(self, "torque", t)
        object.__setattr__(self, "poses", tuple(self.poses))

    @property
    def label(self) -> str:
        return f"{self.axis} friction ({self.speed.size} runs)"

    @property
    def pose(self) -> Pose:
        return self.poses[0]

    @property
    def scale(self) -> float:
        """The torque error whose residual is 1, N m: ``noise_nm / NOISE_UNIT`` when the noise is
        stated, else the largest measured torque (the module docstring)."""
        if self.noise_nm is not None:
            return float(self.noise_nm) / NOISE_UNIT
        return float(max(np.max(np.abs(self.torque)), 1e-12))


def read_friction_csv(path: str | os.PathLike, axis: str, pose: Pose, *, weight: float = 1.0,
                      where: str = "", noise_nm: float | None = None) -> FrictionMeasurement:
    """Read a friction file (format: the module docstring); ``pose`` for the columns it lacks,
    ``noise_nm`` its runs' torque noise (N m) when stated."""
    from ..analysis.measurements import read_columns_csv

    cols, _, _ = read_columns_csv(path, FRICTION_COLUMNS, kind="friction")
    n = cols["speed"].size
    y = cols.get("y_m", np.full(n, pose.y))
    a = cols.get("a_deg", np.full(n, pose.a_deg))
    poses = tuple(Pose(y=float(yi), a_deg=float(ai)) for yi, ai in zip(y, a))
    return FrictionMeasurement(axis, cols["speed"], cols["torque_nm"], poses, weight, Path(path).name,
                               where or str(path), noise_nm)


def write_friction_csv(path: str | os.PathLike, fm: FrictionMeasurement) -> Path:
    """Write ``fm`` in the friction format (atomic), with its poses."""
    from .._util.atomicio import atomic_write_text

    rows = [f"# axis: {fm.axis}", "speed,torque_nm,y_m,a_deg"]
    rows += [f"{float(v)!r},{float(t)!r},{float(p.y)!r},{float(p.a_deg)!r}" for v, t, p in zip(fm.speed, fm.torque, fm.poses)]
    return atomic_write_text(path, "\n".join(rows) + "\n")


def _viscous_and_ratio(machine, axis: str) -> tuple[float, float]:
    """The axis' viscous friction (N s/m or N m s/rad, load side) and its load per motor angle."""
    if axis == "Y":
        return machine.y_axis.guide_friction, machine.y_axis.pitch / (2.0 * math.pi)
    return machine.a_axis.bearing_friction, 1.0 / machine.a_axis.gear_ratio


def holding_torque(machine, axis: str, pose: Pose) -> float:
    """The sum of the axis's holding torques at rest at ``pose`` (motor side, N m): the rigid
    Exudyn machine's static solution (the plant the runs are simulated on, its rotor carriers
    included, which the closed forms of :mod:`feeddrive.config.statics` leave out: 0.4 kg on the
    reference slide, 0.0125 N m on Y)."""
    from ..mbs_models.assembly import build_machine

    model = build_machine(machine, pose, model="rigid", backlash=False)
    names = list(model.drives)
    return float(sum(t for n, t in zip(names, model.holding_torques) if machine.drives[n].axis == axis))


def friction_torques(machine, fm: FrictionMeasurement) -> np.ndarray:
    """The model torque of every run of ``fm`` (the module docstring), N m."""
    law = machine.friction(fm.axis)
    d, k = _viscous_and_ratio(machine, fm.axis)
    held: dict = {}
    out = np.empty(fm.speed.size)
    for i, (v, p) in enumerate(zip(fm.speed, fm.poses)):
        key = (p.y, p.a_deg)
        if key not in held:
            held[key] = holding_torque(machine, fm.axis, p)
        out[i] = held[key] + k * (float(law.sliding_force(v)) + d * v)
    return out
