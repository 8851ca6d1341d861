"""The result of one simulated move (:class:`MoveRun`): its signals against the reference, the
following errors and the metrics table.

Following error
---------------
The *reference* of an axis is its planned trajectory delayed by the setpoint transmission
(``sampling.setpoint_delay`` position cycles), common to all axes and variants. The *following
error* is reference minus the measured value, what the axis' position loops measure
(:func:`axis_measurement`): the mean
over its position-controlled drives of each one's own measuring system, a linear scale
(``scale:<drive>``) or the bridge's rotary encoder of its side (``encoder:left|right``), and for a
drive on its motor encoder (``position_feedback = "motor"``) the motor angle over
``motor_per_load`` less its follow-up offset (:attr:`feeddrive.control.ControllerBank.
setpoint_offsets`: at switch-on the drive took its reading as its setpoint, the commands are
offsets from there). So the following error of such a drive is the one its own loop sees; what
the load deviates from it (the twist of screw or gear under the move's torques) is not in it,
it is in the WCP rows. For an axis at standstill it is its deviation from the rest position
(the cross-axis disturbance). A
variant with the deflection feedforward gives the drives shifted commands: its reference is the
shifted command (what the drive's trace shows), and :meth:`MoveRun.path_deviation` is the
programmed path minus the measured value. The workpiece centre point (WCP, ``wcp:y|z``) is
compared with its nominal path: the start point carried along the programmed Y travel and A
rotation. That deviation is split into its *static*
part (``"WCP_static"``: the machine at rest at the reference pose deviates from the nominal
point by its pose-dependent sag, :mod:`feeddrive.simulation.static_path`) and its *dynamic*
part (``"WCP_dynamic"``: the deviation vector less the static one, what the motion adds and what
a feedforward can change). The static part is the machine at rest with its load at each pose;
with drives on motor encoders the load ends off the pose by the change of their drive trains'
static twist, and that part is in ``"WCP_dynamic"``. (The drives' own setpoint minus delayed measurement is their
*control deviation*, logged by the bank as ``control_deviation``.)
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..._util.undefined import Undefined
from .plan import SCENARIOS
from .variants import MoveVariant

__all__ = ["MoveRun", "METRIC_FIELDS", "METRIC_AXES", "DISPLAY_UNITS", "axis_measurement", "FLAGS",
           "UNSTABLE_FINAL_SHARE", "SATURATED_SHARE", "AT_LIMIT"]


#: Metric columns of the table (units of the row's axis: m or rad; times in s; the torque's share
#: of its limit and the share of the move's time it sits there, 1).
METRIC_FIELDS = ("peak_following_error", "rms_following_error", "overshoot", "residual_amplitude",
                 "settling_time", "final_error", "peak_disturbance", "peak_torque_ratio", "saturated_fraction")

#: The findings a metric row can carry in its ``flags`` (``;``-separated, empty when none): a run
#: that ends this way is a finding, not a success (the command line exits 3).
FLAGS = ("unstable", "saturated")
#: ``unstable``: a moving axis ends further from its target than this share of its travel (or its
#: error is not finite)
UNSTABLE_FINAL_SHARE = 0.01
#: ``saturated``: the axis' torque sits at its limit for more than this share of the move
#: (from the move's start to its end, ``t_S`` to ``t_E``)
SATURATED_SHARE = 0.10
#: the torque counts as at its limit from this share of the limit on
AT_LIMIT = 0.999


#: Rows of the metrics table per run: the measured axes and the WCP deviation, whole and split.
METRIC_AXES = ("Y", "A", "WCP", "WCP_dynamic", "WCP_static")


_WCP_AXES = ("WCP", "WCP_dynamic", "WCP_static")


_AXIS_UNIT = {"Y": "m", "A": "rad", "WCP": "m", "WCP_dynamic": "m", "WCP_static": "m"}


DISPLAY_UNITS = {"Y": (1e6, "um"), "A": (180.0 * 3600.0 / math.pi, "arcsec"), "WCP": (1e6, "um"),
                 "WCP_dynamic": (1e6, "um"), "WCP_static": (1e6, "um")}


def axis_measurement(res, model, bank, axis: str) -> np.ndarray:
    """What the position loops of ``axis`` measure over the run ``res`` (m or rad): the mean over
    the bank's position-controlled drives of the axis of their own measuring systems (a linear
    scale or the bridge encoder of the drive's side; a motor encoder as angle / motor_per_load
    less the drive's follow-up offset, :attr:`feeddrive.control.ControllerBank.setpoint_offsets`),
    the module docstring's measured value."""
    from ...mbs_models.sensors import load_position_sensor

    offsets = bank.setpoint_offsets
    signals = []
    for p in bank.pars:
        if p.axis != axis or not p.position_control:
            continue
        if p.position_feedback == "direct":
            signals.append(res[load_position_sensor(model, p.name)])
        else:
            signals.append(res[f"motor_angle:{p.name}"] * (1.0 / p.motor_per_load) - offsets[p.name])
    return np.mean(signals, axis=0)


@dataclass(frozen=True, eq=False)
class MoveRun:
    """Signals of one simulated move (scenario x variant), at the output sample time.

    Attributes
    ----------
    scenario : str
    variant : MoveVariant
    t : (n,) ndarray
        Simulation time, s (the move starts at ``t_S``).
    reference, actual : dict "Y" | "A" -> (n,) ndarray
        Reference (planned, delayed by the setpoint transmission) and measured position (m, rad).
    wcp_error : (n, 2) ndarray
        Workpiece centre point minus its nominal path, global y and z, m.
    wcp_static : (n, 2) ndarray
        The static part of ``wcp_error``: the deviation of the machine at rest at the programmed
        pose of each sample (global y, z; m; :mod:`feeddrive.simulation.static_path`).
    path : dict "Y" | "A" -> (n,) ndarray or None
        The programmed path (delayed as the reference) where it differs from the reference: a
        variant with the deflection feedforward, whose drives follow shifted commands; None
        otherwise.
    torque : dict "Y" | "A" -> (n,) ndarray
        Sum of the axis' motor torques, N m (held over each step).
    t_S, t_E : float
        Start and end of the move (reference), s.
    wall_time : float
        Wall time of the simulation, s.
    engine : str
        The engine that ran it.
    cpu_time : float
        CPU time of the simulation, s.
    estimate : RunEstimate or None
        The error estimate of the fast engine's run (:mod:`.estimate`): the metric rows carry
        its columns; None: none.
    """
    scenario: str
    variant: MoveVariant
    t: np.ndarray
    reference: Mapping[str, np.ndarray]
    actual: Mapping[str, np.ndarray]
    wcp_error: np.ndarray
    torque: Mapping[str, np.ndarray]
    t_S: float
    t_E: float
    wall_time: float
    engine: str = "exudyn"
    cpu_time: float = float("nan")
    wcp_static: np.ndarray | None = None
    path: Mapping[str, np.ndarray] | None = None
    estimate: Any = None

    def path_deviation(self, axis: str) -> np.ndarray:
        """The programmed path (delayed as the reference) minus the measured value, m or rad: the
        following error for every variant but one with the deflection feedforward, whose
        reference is the shifted command (there the difference is the shift)."""
        if axis not in ("Y", "A"):
            raise ValueError(f"MoveRun.path_deviation: unknown axis {axis!r}; expected 'Y' or 'A'")
        return (self.reference if self.path is None else self.path)[axis] - self.actual[axis]

    def error(self, axis: str) -> np.ndarray:
        """Following error: reference minus measured (m, rad); ``"WCP"``: ``|wcp_error|`` (m),
        ``"WCP_dynamic"``: ``|wcp_error - wcp_static|``, ``"WCP_static"``: ``|wcp_static|`` (m)."""
        if axis in _WCP_AXES:
            if axis == "WCP":
                d = self.wcp_error
            else:
                if self.wcp_static is None:
                    raise ValueError(f"MoveRun.error({axis!r}): the run has no static WCP deviation")
                d = self.wcp_static if axis == "WCP_static" else self.wcp_error - self.wcp_static
            return np.hypot(d[:, 0], d[:, 1])
        if axis not in ("Y", "A"):
            raise ValueError(f"MoveRun.error: unknown axis {axis!r}; expected one of {', '.join(METRIC_AXES)}")
        return self.reference[axis] - self.actual[axis]

    def moving(self, axis: str) -> bool:
        return axis in SCENARIOS[self.scenario]

    def trace_columns(self) -> dict[str, np.ndarray]:
        """The signals as trace-file columns (names with their SI unit)."""
        cols = {}
        for axis, u in (("Y", "m"), ("A", "rad")):
            a = axis.lower()
            cols[f"{a}_reference_{u}"] = self.reference[axis]
            cols[f"{a}_actual_{u}"] = self.actual[axis]
            cols[f"{a}_following_error_{u}"] = self.error(axis)
        cols["wcp_error_y_m"] = self.wcp_error[:, 0]
        cols["wcp_error_z_m"] = self.wcp_error[:, 1]
        if self.wcp_static is not None:
            cols["wcp_static_y_m"] = self.wcp_static[:, 0]
            cols["wcp_static_z_m"] = self.wcp_static[:, 1]
        cols["y_torque_nm"] = self.torque["Y"]
        cols["a_torque_nm"] = self.torque["A"]
        return cols

    def metrics(self, machine, tolerance: Mapping[str, float],
                axes=("Y", "A", "WCP")) -> list[dict[str, Any]]:
        """Metric rows (fields :data:`METRIC_FIELDS`, see the module docstring) for ``axes`` (of
        :data:`METRIC_AXES`; the WCP rows take the settling band of Y); with an :attr:`estimate`
        also its columns (:func:`~.estimate.estimate_columns`: the estimated error of the peak,
        RMS and residual, and ``error_flag``)."""
        from ...analysis.metrics import positioning_metrics

        sel = self.t >= self.t_S - 1e-12
        t = self.t[sel]
        rows = []
        for axis in axes:
            e = self.error(axis)[sel]
            tol = tolerance["Y" if axis in _WCP_AXES else axis]
            row = {"scenario": self.scenario, "feedforward": self.variant.name, "axis": axis,
                   "role": "path" if axis in _WCP_AXES else "moving" if self.moving(axis) else "standstill",
                   "unit": _AXIS_UNIT[axis], "tolerance": tol}
            if axis in _WCP_AXES:
                # |e| >= 0: the settling band and the residual of the error magnitude
                pm = positioning_metrics(t, np.zeros_like(e), e, self.t_E, tolerance=tol)
                vals = {"overshoot": Undefined("not defined for the path deviation"),
                        "peak_disturbance": Undefined("not defined for the path deviation"),
                        "residual_amplitude": float(np.max(e[t >= self.t_E])),
                        "peak_torque_ratio": Undefined("not defined for the path deviation"),
                        "saturated_fraction": Undefined("not defined for the path deviation")}
                found = []
            else:
                ref, act = self.reference[axis][sel], self.actual[axis][sel]
                pm = positioning_metrics(t, ref, act, self.t_E, tolerance=tol)
                lim = machine.axis_limits(axis).torque
                torque = np.abs(self.torque[axis][sel])
                during = t <= self.t_E + 1e-12
                vals = {"overshoot": pm.overshoot if self.moving(axis) else Undefined("the axis stands still"),
                        "residual_amplitude": pm.residual_amplitude,
                        "peak_disturbance": (Undefined("the axis moves") if self.moving(axis)
                                             else pm.peak_following_error),
                        "peak_torque_ratio": float(np.max(torque) / lim),
                        "saturated_fraction": float(np.mean(torque[during] >= AT_LIMIT * lim))}
                found = []
                travel = abs(float(ref[-1] - ref[0]))
                if self.moving(axis) and not (abs(e[-1]) <= UNSTABLE_FINAL_SHARE * travel):
                    found.append("unstable")
                if vals["saturated_fraction"] > SATURATED_SHARE:
                    found.append("saturated")
            vals.update(peak_following_error=pm.peak_following_error,
                        rms_following_error=pm.rms_following_error,
                        settling_time=pm.settling_time, final_error=float(abs(e[-1])))
            row.update({k: vals[k] if isinstance(vals[k], Undefined) else float(vals[k]) for k in METRIC_FIELDS})
            row["flags"] = ";".join(found)
            rows.append(row)
        if self.estimate is not None:
            rows = self.estimate.annotate(rows, self.estimate.other.metrics(machine, tolerance, axes))
        return rows
