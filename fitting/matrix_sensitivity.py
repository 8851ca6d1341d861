"""Jacobian columns by matrix derivatives: the keys that enter the linearised machine's M, D, K.

A key that the assembly takes as parameters of its connectors and rigid bodies (the stiffnesses
and dampings of the screws, gear meshes, guides and bearings, the masses and inertias of the
rigid parts and the reflected motors; :mod:`feeddrive.mbs_models.parameter_sensitivity`) changes
the linearised machine by ``dM, dD, dK`` (``dB = dC = 0``) at the linearisation the residuals at
``x`` were computed on: no new linearisation. Its column of the Jacobian is, per measured line,

    dr / dx_j = sqrt(w gamma^2) [Re(dH / H), Im(dH / H)]      (:mod:`.objective`: r = sqrt(w gamma^2) ln(H / H_m))

where ``dH`` is the change of the measurement's model FRF: the plant's derivative
``dG = -C(jw) Z^-1 dZ Z^-1 B`` (:class:`~feeddrive.mbs_models.parameter_sensitivity.Resolvent`,
one factorisation per line for all keys) carried through the discrete loop closure of
:func:`feeddrive.studies.frf.linearised.axis_frfs` (the controllers closed around ``G``, a rational
function of it) as the closure's directional difference
``(H(G + h dG, m(x + h e_j)) - H(G, m(x))) / h``, :data:`CLOSURE_STEP` in ``x``: the closure is
evaluated on the changed machine too, so a key that also enters the controllers is carried
whole. The closure is smooth in ``G``, so its difference at that step is within about 1e-6 of
the column; no machine is assembled, solved for its equilibrium or linearised again, and the
plant is solved once per line for all keys (what a column costs: ``bench/bench_fit.py
jacobian``). The friction runs' rows (:mod:`.friction`: statics, cheap) stay on forward
differences of their torques (the step of :func:`~.sensitivity.jacobian`).

A key the assembly does not take that way (a controller setting, a gear ratio, a counterbalance,
a material key of the flexible model, which rescales its reduced bodies) is refused here, with the
reason, and its column stays on finite differences (:mod:`.sensitivity`).
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from ..config.pose import Pose

__all__ = ["MatrixSensitivity", "CLOSURE_STEP", "KEY_DELTA"]

#: step in the scaled coordinates of the loop closure's directional difference
CLOSURE_STEP = 1e-6
#: the key's change (``exp(+-KEY_DELTA)``) of the assemblies the matrix derivative compares
KEY_DELTA = 1e-3


class _ChangedPlant:
    """What :func:`~feeddrive.studies.frf.linearised.axis_frfs` reads of a ``LinearModel`` (its
    inputs, outputs and :meth:`frf`) for the plant ``G + h dG`` on one grid: ``G`` and ``dG`` from
    the :class:`~feeddrive.mbs_models.parameter_sensitivity.Resolvent` of the linearisation for
    the outputs the closure asks for (one per set of outputs, shared by every key in
    ``resolvents``), ``dG`` for the matrix derivative ``change`` (None: ``G`` itself)."""

    def __init__(self, lin, f: np.ndarray, resolvents: dict, change=None, h: float = 0.0):
        self.lin, self._f, self._resolvents, self._change, self._h = lin, f, resolvents, change, h
        self.inputs, self.outputs = lin.inputs, lin.outputs

    def frf(self, frequencies_hz, inputs=None, outputs=None) -> np.ndarray:
        from ..mbs_models.parameter_sensitivity import Resolvent

        if not np.array_equal(np.asarray(frequencies_hz, float), self._f):
            raise ValueError("the changed plant holds another frequency grid")
        outputs = tuple(self.outputs if outputs is None else outputs)
        res = self._resolvents.get(outputs)
        if res is None:
            res = self._resolvents[outputs] = Resolvent(self.lin, self._f, outputs)
        H = res.frf()
        if self._change is not None:
            H = H + self._h * res.derivative(self._change.dM, self._change.dD, self._change.dK)
        ii = [self.inputs.index(n) for n in (self.inputs if inputs is None else inputs)]
        return H[:, :, ii]


def _controllers(machine) -> tuple:
    """The settings of every drive's controllers and of the main-sub couplings (what the loop closure reads)."""
    from ..control.drive import DrivePars
    from ..control.mainsub import MainSubPars

    return (tuple(DrivePars.from_machine(machine, n) for n in machine.drives),
            tuple(MainSubPars.from_machine(machine, p) for p in machine.main_sub))


class MatrixSensitivity:
    """The matrix-derivative columns of an :class:`~.objective.Objective`'s Jacobian.

    Attributes
    ----------
    refused : dict
        ``{key: reason}`` of the keys whose columns stay on finite differences (filled as keys
        are tried).
    """

    def __init__(self, objective):
        self.objective = objective
        self.refused: dict[str, str] = {}
        self._known: dict = {}          # (key, pose) -> the object parameters the key changes there

    def eligible(self, key: str) -> bool:
        """False when ``key`` is known not to enter the matrices alone (:attr:`refused`)."""
        from .modal_scaling import MATERIAL_KEYS

        if key in self.refused:
            return False
        if self.objective.model.model == "flexible" and key in MATERIAL_KEYS:
            self.refused[key] = "a material key: it rescales the reduced flexible bodies"
            return False
        return True

    def columns(self, x: Sequence[float], indices: Sequence[int], band_limit: float | None = None,
                friction_step: float = 1e-4) -> dict[int, np.ndarray]:
        """``{j: dr/dx_j}`` at ``x`` for the parameters ``indices`` that enter the matrices; the
        others (refused now or before) are left out, for finite differences. ``friction_step``:
        the forward step (in ``x``) of the friction runs' rows."""
        from ..mbs_models.parameter_sensitivity import NotDerivable, ParameterSensitivity, matrix_derivative
        from ..studies.frf.linearised import axis_frfs

        obj = self.objective
        mm = obj.model
        x = np.asarray(x, float)
        machine, lins, (responses, torques) = obj.state(x)
        keys = obj.space.keys
        todo = [j for j in indices if self.eligible(keys[j])]
        if not todo:
            return {}
        build_kw = mm.build_kw(machine)
        shifted = {}                                                 # machines at x + delta e_j, x - delta e_j, x + h e_j
        for j in list(todo):
            try:
                shifted[j] = self._shifted(machine, x, j)
            except ValueError:          # a step beyond the key's possible range: differences here
                todo.remove(j)
        changes: dict = {}                                           # (pose, j) -> the object parameters key j changes
        for pose in sorted({g[:2] for g in lins}):
            ps = ParameterSensitivity(machine, Pose(y=pose[0], a_deg=pose[1]), mm.model, build_kw)
            for j in list(todo):
                try:
                    changes[pose, j] = ps.changes(shifted[j][0], shifted[j][1], self._known.get((keys[j], pose)))
                except NotDerivable as exc:
                    self.refused[keys[j]] = str(exc)
                    todo.remove(j)
                else:
                    self._known[keys[j], pose] = changes[pose, j]
        dH: dict = {j: [None] * len(mm.measurements) for j in todo}
        for g, calls in mm.groups.items():
            if not todo:
                break
            pose = Pose(y=g[0], a_deg=g[1])
            model, lin = lins[g]
            derivs = {j: matrix_derivative(model, lin, changes[g[:2], j], KEY_DELTA, {"Y": g[2], "A": g[3]})
                      for j in todo}
            for (axis, excite, control), idx in calls.items():
                f = mm.grid(idx, band_limit)
                if f.size == 0:
                    continue
                grid = f if f.size > 1 else np.array([f[0], 2.0 * f[0]])
                resolvents: dict = {}
                for j in todo:
                    mc = shifted[j][2].with_values(dict(control)) if control else shifted[j][2]
                    moved = axis_frfs(mc, pose, axis, grid, mm.model, excite=excite, model_and_lin=(
                        model, _ChangedPlant(lin, grid, resolvents, derivs[j], CLOSURE_STEP)))
                    for i in idx:
                        fi = obj.f[i] if band_limit is None else obj.f[i][obj.f[i] <= band_limit]
                        dH[j][i] = (moved[mm.measurements[i].kind].H[np.searchsorted(grid, fi)]
                                    - responses[i][:fi.size]) / CLOSURE_STEP
        return {j: self._column(dH[j], responses, torques, x, j, band_limit, friction_step) for j in todo}

    def _shifted(self, machine, x: np.ndarray, j: int) -> tuple:
        """The machines at ``x + KEY_DELTA e_j``, ``x - KEY_DELTA e_j`` and the one the closure's
        difference is taken on: ``x + CLOSURE_STEP e_j`` when the key enters the controllers'
        settings, else ``machine`` (at ``x``) itself."""
        obj = self.objective
        out = []
        for h in (KEY_DELTA, -KEY_DELTA):
            xp = x.copy()
            xp[j] += h
            out.append(obj.machine(xp))
        if _controllers(out[0]) == _controllers(machine):
            return (*out, machine)
        xp = x.copy()
        xp[j] += CLOSURE_STEP
        return (*out, obj.machine(xp))

    def _column(self, dH: list, responses: list, torques: list, x: np.ndarray, j: int, band_limit,
                step: float) -> np.ndarray:
        """The residual derivative (the order of :meth:`Objective.residuals_of`) of parameter ``j``."""
        from .friction import friction_torques

        obj = self.objective
        if obj.friction:
            xp = x.copy()
            xp[j] += step
            machine_h = obj.machine(xp)
        parts = []
        for i, (H, w, f) in enumerate(zip(responses, obj.weights, obj.f)):
            keep = np.ones(f.size, bool) if band_limit is None else f <= band_limit
            if dH[i] is None:          # no line of it in the band
                e = np.zeros(int(keep.sum()), complex)
            else:
                with np.errstate(divide="ignore", invalid="ignore"):
                    e = w[keep] * dH[i] / H[keep]
                e = np.where(np.isfinite(e), e, 0.0)
            parts += [e.real, e.imag]
        for T, fm in zip(torques, obj.friction):
            Th = friction_torques(machine_h, fm)
            parts.append(np.sqrt(fm.weight) * (Th - T) / fm.scale / step)
        return np.concatenate(parts) if parts else np.zeros(0)
