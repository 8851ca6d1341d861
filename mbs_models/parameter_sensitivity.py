"""How the linearised machine changes with a machine key: ``dM/dp``, ``dD/dp``, ``dK/dp`` from the
assembly, and the derivative of its frequency response.

A stiffness, a damping, a mass or an inertia of the machine file enters the assembled machine
(:mod:`.assembly`) as parameters of its objects: the stiffness and damping of a connector (a
screw, a gear mesh, a guide column, a bearing's friction), the mass, centre of mass and inertia
of a rigid body or a reflected motor. :class:`ParameterSensitivity` finds those parameters by
assembling the machine (without the static solution) with the key changed by the factors
``exp(+-delta)`` and comparing it item by item with the machine's own assembly; when only such
object parameters differ (:data:`DERIVABLE_PARAMETERS`; the nodes, markers, loads and sensors
the same, no reduced flexible body changed), the derivative with respect to ``x = ln p`` is

    dM/dx = N (M_q(+) - M_q(-)) N^T / (2 delta),   likewise D and K,

(:func:`matrix_derivative`), ``M_q(+-)`` Exudyn's analytic system matrices
(:func:`~.linearize.system_matrices`) at the state of the linearisation (:func:`~.linearize.linearisation_state`: the static equilibrium, its
holding torques applied, the friction connectors in the linearisation's state) with those
parameters set, ``N`` the linearisation's nullspace. The loads, their markers and the sensors do
not change, nor the drives' torque factors and the sensors' scales, so neither do ``B`` and
``C``: ``dB/dp = dC/dp = 0`` for every key this covers (a key that changes a load, a marker, a
torque factor or a sensor, e.g. a gear ratio or a screw pitch, is refused).

The difference is exact for parameters the matrices depend on linearly (a connector's stiffness
or damping, a body's mass, first moment and inertia), whatever ``delta``; a key that sets a
parameter through a function of its own (a nut stiffness in series with the screw shaft, the
bristle stiffness ``F_c / z_c`` of a friction at rest) has an error ``O(delta^2)``. The static state
is held: the change of the equilibrium with the key (the sag of a heavier bridge, its holding
torques) is left out: against central differences of the rebuilt machine the plant's derivative
deviates by 2e-7 to 8e-5 for the connectors, the inertias and the slide's mass, by 3e-4 to 5e-4
for the bridge's mass and eccentricity on the reference machine at A = 60 deg and by 1e-2 on the
single-drive machine, where a line lies 0.14 Hz from a lightly damped mode whose small shift is
most of the column (``tests/test_parameter_sensitivity.py``).

:class:`Resolvent` gives the frequency response of the linearised machine on a grid and its
derivative for a change ``(dM, dD, dK)``,

    G = C(jw) Z^-1 B,   dG = -C(jw) Z^-1 dZ Z^-1 B,   Z = K - w^2 M + j w D,   C(jw) = C_q + j w C_v,

from two batched solves per line (``Z^-1 B`` and ``C(jw) Z^-1``) shared by every key.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .linearize import LinearModel, linearisation_state, system_matrices
from .machine_model import MachineModel

__all__ = ["DERIVABLE_PARAMETERS", "DERIVABLE_OBJECTS", "NotDerivable", "ObjectChange", "MatrixDerivative",
           "object_changes", "ParameterSensitivity", "matrix_derivative", "Resolvent"]

#: the object parameters whose change :class:`ParameterSensitivity` takes into the matrices
DERIVABLE_PARAMETERS = ("stiffness", "damping", "mass", "inertia", "centerOfMass", "physicsMass", "physicsInertia",
                        "physicsCenterOfMass")
#: the object types whose parameters may change: connectors and rigid bodies (a reduced flexible
#: body's matrices are set at assembly; a change of them needs a new linearisation)
DERIVABLE_OBJECTS = ("Connector", "RigidBody", "Mass1D", "MassPoint", "Rotor1D")
#: items compared between two assemblies besides the objects
_ITEMS = ("Node", "Marker", "Load", "Sensor")


class NotDerivable(ValueError):
    """A key changes more of the assembly than object parameters the matrices take (the message says what)."""


@dataclass(frozen=True)
class ObjectChange:
    """One object parameter a key changes: its values in the assemblies at ``exp(+delta)`` and ``exp(-delta)``."""
    item: int
    parameter: str
    name: str
    plus: object
    minus: object


@dataclass(frozen=True)
class MatrixDerivative:
    """``d(M, D, K)/dx`` in the linearisation's coordinates ``z`` (``x = ln p``) and what changed."""
    dM: np.ndarray
    dD: np.ndarray
    dK: np.ndarray
    changes: tuple


def _plain(value):
    """A parameter value comparable with ``==``: item indices as ints, matrix containers dense."""
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    kind = type(value).__name__
    if kind.endswith("Index"):
        return int(value)
    if kind == "MatrixContainer":
        return np.asarray(value.Convert2DenseMatrix())
    return value


def _same(a, b) -> bool:
    a, b = _plain(a), _plain(b)
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        try:
            return np.array_equal(np.asarray(a), np.asarray(b))
        except ValueError:
            return False
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return a == b


def _differences(d0: dict, d1: dict) -> list[str]:
    keys = set(d0) | set(d1)
    return sorted(k for k in keys if not k.startswith("V") and (k not in d0 or k not in d1 or not _same(d0[k], d1[k])))


def _counts(mbs) -> tuple:
    sd = mbs.systemData
    return (sd.NumberOfObjects(),) + tuple(getattr(sd, f"NumberOf{k}s")() for k in _ITEMS)


def _inputs_and_outputs(model: MachineModel) -> tuple:
    """What ``B`` and ``C`` take from the model besides its items: each drive's torque factor
    (motor torque to load-side load) and each sensor's component and scale."""
    return (tuple((n, d.motor_per_load) for n, d in model.drives.items()),
            tuple((n, int(s.sensor), s.component, s.scale) for n, s in model.sensors.items()))


def object_changes(base, plus, minus) -> tuple[ObjectChange, ...]:
    """The object parameters in which the assemblies ``plus`` and ``minus`` (:class:`MachineModel`)
    differ from ``base``. Raises :class:`NotDerivable` naming the first difference that is not
    one of them (another item, a drive's torque factor or a sensor's scale, a parameter outside
    :data:`DERIVABLE_PARAMETERS`, an object type outside :data:`DERIVABLE_OBJECTS`)."""
    mb = base.mbs
    for other in (plus, minus):
        if _counts(other.mbs) != _counts(mb):
            raise NotDerivable("the key changes the number of items of the assembly")
        if _inputs_and_outputs(other) != _inputs_and_outputs(base):
            raise NotDerivable("the key changes a drive's torque factor or a sensor's scale (B or C)")
        for kind in _ITEMS:
            get0, get1 = getattr(mb, f"Get{kind}"), getattr(other.mbs, f"Get{kind}")
            for i in range(getattr(mb.systemData, f"NumberOf{kind}s")()):
                diff = _differences(get0(i), get1(i))
                if diff:
                    raise NotDerivable(f"the key changes {kind.lower()} {i} ({', '.join(diff)})")
    out = []
    for i in range(mb.systemData.NumberOfObjects()):
        d0, dp, dm = mb.GetObject(i), plus.mbs.GetObject(i), minus.mbs.GetObject(i)
        names = sorted(set(_differences(d0, dp)) | set(_differences(d0, dm)))
        if not names:
            continue
        kind = str(d0.get("objectType", ""))
        bad = [n for n in names if n not in DERIVABLE_PARAMETERS]
        if bad or not kind.startswith(DERIVABLE_OBJECTS):
            raise NotDerivable(f"the key changes {', '.join(bad or names)} of object {d0.get('name', i)!r} ({kind})")
        out += [ObjectChange(i, n, str(d0.get("name", i)), dp[n], dm[n]) for n in names]
    if not out:
        raise NotDerivable("the key changes no object parameter of the assembly (it enters the static state "
                           "or the controllers only)")
    return tuple(out)


class ParameterSensitivity:
    """The object parameters machine keys change in the assembly at one pose (module docstring).

    Parameters
    ----------
    machine : feeddrive.Machine
    pose : Pose
    model : {"rigid", "flexible"}
    build_kw : mapping, optional
        As given to :func:`~.assembly.build_machine` for the linearised model (``backlash``,
        ``modal_models``, ...); the assemblies of the changed machines use it too.
    """

    def __init__(self, machine, pose, model: str = "rigid", build_kw=None):
        self.pose, self.variant = pose, model
        self.build_kw = {"backlash": False} | dict(build_kw or {})
        self._base = self._assemble(machine)

    def _assemble(self, machine) -> MachineModel:
        from .assembly import build_machine

        return build_machine(machine, self.pose, model=self.variant, equilibrium=False, **self.build_kw)

    def changes(self, plus, minus, known: Sequence[ObjectChange] | None = None) -> tuple[ObjectChange, ...]:
        """The object parameters of the machines ``plus`` and ``minus`` (the machine with one key
        times ``exp(+delta)`` and ``exp(-delta)``) that differ from the machine's; raises
        :class:`NotDerivable` (:func:`object_changes`). ``known``: the changes of the same key
        found before (at this pose, for another value of it): only their parameters are read."""
        a, b = self._assemble(plus), self._assemble(minus)
        if known is None:
            return object_changes(self._base, a, b)
        return tuple(ObjectChange(c.item, c.parameter, c.name, a.mbs.GetObjectParameter(c.item, c.parameter),
                                  b.mbs.GetObjectParameter(c.item, c.parameter)) for c in known)


def matrix_derivative(model: MachineModel, lin: LinearModel, changes: Sequence[ObjectChange], delta: float,
                      friction="sliding") -> MatrixDerivative:
    """``d(M, D, K)/dx`` of the linearisation ``lin`` of ``model`` (as :func:`~.linearize.linearize`
    with ``friction``) for the object parameter ``changes`` of a key at ``exp(+-delta)``
    (:meth:`ParameterSensitivity.changes` at the model's pose), ``x`` the key's logarithm."""
    mbs = model.mbs
    saved = [(c.item, c.parameter, mbs.GetObjectParameter(c.item, c.parameter)) for c in changes]
    mats = []
    with linearisation_state(model, friction):
        try:
            for side in ("plus", "minus"):
                for c in changes:
                    mbs.SetObjectParameter(c.item, c.parameter, getattr(c, side))
                Mq, Kq, Dq, _ = system_matrices(model)
                mats.append((Mq, Dq, Kq))
        finally:
            for item, name, value in saved:
                mbs.SetObjectParameter(item, name, value)
    N = lin.nullspace
    dM, dD, dK = (N @ (a - b) @ N.T / (2.0 * delta) for a, b in zip(*mats))
    return MatrixDerivative(dM, dD, dK, tuple(changes))


class Resolvent:
    """The frequency response of a linearised machine on the lines ``f`` (Hz) and its derivative.

    ``X = Z^-1 B`` and ``Y = C(jw) Z^-1`` are computed once (two batched solves per line, ``Y``
    for the ``outputs`` asked for); then :meth:`frf` is ``C(jw) X`` and :meth:`derivative`
    ``-Y dZ X``, both (n_f, n_outputs, n_inputs) in the order of ``outputs`` (default
    ``lin.outputs``) and ``lin.inputs``: sensor unit per N m, as :meth:`LinearModel.frf`.
    """

    def __init__(self, lin: LinearModel, f: Sequence[float], outputs: Sequence[str] | None = None):
        self.lin = lin
        self.outputs = tuple(lin.outputs if outputs is None else outputs)
        rows = [lin.output_index(o) for o in self.outputs]
        self.f = np.asarray(f, float)
        self.w = 2.0 * np.pi * self.f
        w = self.w[:, None, None]
        Z = lin.K[None] - w ** 2 * lin.M[None] + 1j * w * lin.D[None]
        C = lin.C_q[rows][None] + 1j * w * lin.C_v[rows][None]
        self.X = np.linalg.solve(Z, np.broadcast_to(lin.B.astype(complex), (self.f.size,) + lin.B.shape))
        self.Y = np.swapaxes(np.linalg.solve(np.swapaxes(Z, 1, 2), np.swapaxes(C, 1, 2)), 1, 2)
        self._G = C @ self.X
        # X as one (n, n_f n_inputs) block: a matrix times X for every line is one product
        self._X_block = np.moveaxis(self.X, 1, 0).reshape(self.X.shape[1], -1)

    def frf(self) -> np.ndarray:
        """``G = C(jw) Z^-1 B`` on every line."""
        return self._G

    def derivative(self, dM: np.ndarray, dD: np.ndarray, dK: np.ndarray) -> np.ndarray:
        """``dG = -C(jw) Z^-1 (dK - w^2 dM + j w dD) Z^-1 B`` on every line."""
        n_f, n, m = self.X.shape
        dZX = np.zeros((n_f, n, m), complex)
        for mat, factor in ((dK, None), (dM, -self.w ** 2), (dD, 1j * self.w)):
            if not np.any(mat):
                continue
            part = np.moveaxis((mat @ self._X_block).reshape(n, n_f, m), 1, 0)
            dZX += part if factor is None else factor[:, None, None] * part
        return -self.Y @ dZX
