"""The model of a measurement: the FRF a measured machine would show, from the machine data.

Each measurement is modelled as the linearised FRF with the discrete controllers at its pose
(:func:`feeddrive.studies.frf.linearised.axis_frfs`: the controllers' frequency responses closed
around the linearised MIMO plant, the plant ZOH-sampled at the current cycle), for its axis,
kind and excitation, with its controller settings (``control``), on its own frequency lines.
The mechanics is linearised once per pose and friction state and shared by the measurements
there (controller settings do not enter the mechanics).

Friction: the measured axis's guides or bearings are linearised as the measurement says
(``friction``: ``"sliding"``, as with an offset speed, or ``"rest"``), the other axis's at rest
(it stands during the measurement: its guides or bearings stick).

A measurement with an offset speed covers a travel while it is taken; it is modelled at its
pose, the pose at the middle of the averaged periods (the mean pose), which holds while the
plant changes little over the travel (a short excitation: the simulated measurement travels
``offset_speed`` times its duration, about 1.3 s at the default settings, less a quarter
of the first settling period: the offset is brought in over its first half).

For the flexible model the reduced bodies are computed once for the start machine; a change of
a material key is a scaling of their matrices (:mod:`.modal_scaling`), never a new reduction.
"""
from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from ..config.pose import Pose

__all__ = ["MeasurementModel", "friction_state"]


def friction_state(measurement) -> dict[str, str]:
    """The friction states of the linearisation of ``measurement``: ``{"Y": ..., "A": ...}``."""
    other = "A" if measurement.axis == "Y" else "Y"
    return {measurement.axis: measurement.friction, other: "rest"}


class MeasurementModel:
    """Model FRFs of a list of measurements on given frequency lines.

    Parameters
    ----------
    measurements : sequence of Measurement
    freqs : sequence of ndarray
        The lines of each measurement, Hz (> 0).
    model : {"rigid", "flexible"}
    base_machine : feeddrive.Machine, optional
        The machine whose reduced bodies the flexible model scales (default: the first machine
        evaluated).
    """

    def __init__(self, measurements: Sequence, freqs: Sequence[np.ndarray], model: str = "rigid",
                 base_machine=None):
        if model not in ("rigid", "flexible"):
            raise ValueError(f"model: expected 'rigid' or 'flexible', got {model!r}")
        self.measurements = tuple(measurements)
        self.freqs = [np.asarray(f, float) for f in freqs]
        self.model = model
        self._base_machine = base_machine
        self._base_modal = None
        # pose and friction state -> {(axis, excite, control): [measurement indices]}
        self.groups: dict[tuple, dict[tuple, list[int]]] = {}
        for i, m in enumerate(self.measurements):
            st = friction_state(m)
            g = (m.pose.y, m.pose.a_deg, st["Y"], st["A"])
            c = (m.axis, m.excite, tuple(sorted(m.control.items())))
            self.groups.setdefault(g, {}).setdefault(c, []).append(i)
        self.n_linearisations = 0

    def _modal_models(self, machine):
        from .modal_scaling import base_modal_models, scaled_modal_models

        if self._base_modal is None:
            self._base_machine = self._base_machine or machine
            self._base_modal = base_modal_models(self._base_machine)
        return scaled_modal_models(self._base_modal, self._base_machine, machine)

    def build_kw(self, machine) -> dict:
        """The keywords of :func:`~feeddrive.mbs_models.assembly.build_machine` for ``machine`` (the
        scaled reduced bodies of the flexible model)."""
        return {"modal_models": self._modal_models(machine)} if self.model == "flexible" else {}

    def linearise(self, machine) -> dict:
        """``{group: (MachineModel, LinearModel)}``: the machine built and linearised at every pose
        and friction state of the measurements (the keys of :attr:`groups`)."""
        from ..studies.frf.linearised import linear_model

        build_kw = self.build_kw(machine)
        out = {}
        for (y, a_deg, fy, fa) in self.groups:
            out[(y, a_deg, fy, fa)] = linear_model(machine, Pose(y=y, a_deg=a_deg), self.model,
                                                   friction={"Y": fy, "A": fa}, **build_kw)
            self.n_linearisations += 1
        return out

    def grid(self, idx: Sequence[int], band_limit: float | None = None) -> np.ndarray:
        """The lines of the measurements ``idx`` together (Hz, increasing; at or below ``band_limit``)."""
        f = np.unique(np.concatenate([self.freqs[i] for i in idx]))
        return f if band_limit is None else f[f <= band_limit]

    def responses(self, machine, linearised: Mapping | None = None) -> list[np.ndarray]:
        """The model FRF of every measurement on its lines (complex; the plant in rad/s per N m);
        ``linearised``: :meth:`linearise` of ``machine``, when already at hand."""
        from ..studies.frf.linearised import axis_frfs

        lins = self.linearise(machine) if linearised is None else linearised
        out: list = [None] * len(self.measurements)
        for g, calls in self.groups.items():
            pose = Pose(y=g[0], a_deg=g[1])
            for (axis, excite, control), idx in calls.items():
                mc = machine.with_values(dict(control)) if control else machine
                f = self.grid(idx)
                grid = f if f.size > 1 else np.array([f[0], 2.0 * f[0]])   # the FRFs take two lines at least
                r = axis_frfs(mc, pose, axis, grid, self.model, excite=excite, model_and_lin=lins[g])
                for i in idx:
                    H = r[self.measurements[i].kind].H
                    out[i] = H[np.searchsorted(f, self.freqs[i])]
        return out
