"""Linearisation of the machine model at its static equilibrium: M, K, D, inputs, outputs, FRFs, modes.

The mechanics is linearised as ``ComputeLinearizedSystem(..., projectIntoConstraintNullspace=True)``
does, at the initial state (the static equilibrium that :func:`~.assembly.build_machine` set, with
its holding torques applied), but with the complete tangent stiffness: K from central differences
of the static residual along the constraint nullspace, so it contains the Jacobian of the loads
(gravity on the eccentric bridge: the pendulum stiffness -m_L g e sin A) and the geometric
stiffness of loaded joints, both missing from Exudyn's function (its K is kept as ``K_analytic``).
With the nullspace ``N`` of the constraint Jacobian (rows orthonormal), ``q = q0 + N^T z`` and

    M z'' + D z' + K z = B u,     y = C_q z + C_v z'

where ``u`` are the motor air-gap torques (N m, motor side, drive order) and ``y`` the sensors
(:mod:`.sensors`). ``B`` comes from the change of Exudyn's ODE2 right-hand side per unit motor
torque; ``C_q``, ``C_v`` from central differences of the sensor readings. The gear meshes are
linearised in tooth contact (dead band closed, as under tension). Controllers are not part of it:
close the loops in numpy/scipy with these matrices.

Mode labels come from where a mode stores its strain energy: the ball screws (Y drive train),
the gear meshes (A drive train), the rest (guide shoes, bearings' structure, FE modes).
"""
from __future__ import annotations

import contextlib
from dataclasses import dataclass, field
from typing import Iterator

import numpy as np
import scipy.linalg

import exudyn as exu

from .equilibrium import copy_state, static_settings
from .friction_connectors import set_friction_active
from .machine_model import MachineModel, apply_motor_torque, screw_stiffness
from .._util.deprecation import renamed

__all__ = ["LinearModel", "ModesResult", "linearize", "linearisation_state", "system_matrices", "FRICTION_STATES", "friction_states", "modal_analysis", "modes", "RIGID_BODY_LIMIT_HZ",
           "modal_damping_ratios", "modal_damping_matrix", "coordinate_masses"]

#: Hz, modes below this are reported as rigid-body modes (free motors: 0 Hz; gravity pendulum of the
#: eccentric bridge well below)
RIGID_BODY_LIMIT_HZ = 1.0
#: Hz: a mode with lambda < 0 diverges at the rate sqrt(-lambda); below this rate (an e-folding
#: time above 16 s) it is the numerical rest of a zero eigenvalue, not reported as unstable
NEUTRAL_LIMIT_HZ = 0.01
#: bytes of the dynamic stiffness matrices :meth:`LinearModel.frf` forms and factorises in one call
#: (a block of frequencies that stays in the cache)
_FRF_CHUNK_BYTES = 2**20


@dataclass
class LinearModel:
    """The linearised machine (see module docstring). Shapes: n = len(z), m inputs, p outputs."""

    M: np.ndarray
    K: np.ndarray
    D: np.ndarray
    B: np.ndarray
    C_q: np.ndarray
    C_v: np.ndarray
    nullspace: np.ndarray
    q0: np.ndarray
    inputs: tuple
    outputs: tuple
    K_analytic: np.ndarray | None = None

    def output_index(self, name: str) -> int:
        try:
            return self.outputs.index(name)
        except ValueError:
            raise KeyError(f"no sensor {name!r}; sensors: {', '.join(self.outputs)}") from None

    def input_index(self, name: str) -> int:
        try:
            return self.inputs.index(name)
        except ValueError:
            raise KeyError(f"no drive {name!r}; drives: {', '.join(self.inputs)}") from None

    def frf(self, frequencies_hz, inputs=None, outputs=None) -> np.ndarray:
        """Frequency responses, complex array (n_freq, n_outputs, n_inputs): sensor unit per N m.

        ``inputs``/``outputs``: drive / sensor names (default all).
        """
        ii = [self.input_index(n) for n in (self.inputs if inputs is None else inputs)]
        oo = [self.output_index(n) for n in (self.outputs if outputs is None else outputs)]
        B = self.B[:, ii]
        Cq, Cv = self.C_q[oo], self.C_v[oo]
        f = np.atleast_1d(np.asarray(frequencies_hz, float))
        out = np.empty((f.size, len(oo), len(ii)), complex)
        n = self.M.shape[0]
        chunk = max(1, _FRF_CHUNK_BYTES // (16 * n * n))  # dynamic stiffness matrices per solve
        for k0 in range(0, f.size, chunk):
            w = 2.0 * np.pi * f[k0:k0 + chunk]
            Z = self.K[None] - (w * w)[:, None, None] * self.M[None] + (1j * w)[:, None, None] * self.D[None]
            X = np.linalg.solve(Z, np.broadcast_to(B, (w.size,) + B.shape))
            for j, wj in enumerate(w):
                out[k0 + j] = (Cq + 1j * wj * Cv) @ X[j]
        return out

    def state_space(self):
        """(A, B, C, D) of x = [z, z']: continuous time, inputs motor torques, outputs sensors."""
        n = self.M.shape[0]
        Minv = np.linalg.inv(self.M)
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ self.K, -Minv @ self.D]])
        Bs = np.vstack([np.zeros_like(self.B), Minv @ self.B])
        Cs = np.hstack([self.C_q, self.C_v])
        return A, Bs, Cs, np.zeros((Cs.shape[0], Bs.shape[1]))


@dataclass
class ModesResult:
    """Undamped eigenfrequencies and mode shapes of the open-loop mechanics (motors free).

    ``frequencies_hz`` = sqrt(|lambda|) / 2 pi; ``eigenvalues`` lambda (1/s^2, negative for an unstable
    mode, e.g. the bridge's inverted gravity pendulum around A = 90 deg);
    ``labels``: one per mode (see :func:`modal_analysis`); ``energy``: per mode the strain-energy
    fractions ``screws`` (Y drive train), ``meshes`` (A drive train), ``other``; ``shapes``: mode
    shapes in the ODE2 coordinates (columns, modal mass 1); ``deflections``: per mode the screw and
    mesh deflections keyed by sensor name.
    """

    frequencies_hz: np.ndarray
    labels: list
    energy: list
    shapes: np.ndarray
    deflections: list
    pose: object = None
    model: str = ""
    n_modal_coordinates: int = 0
    eigenvalues: np.ndarray | None = None
    linear_model: LinearModel | None = field(default=None, repr=False)
    variant = renamed("model")

    def find(self, label: str) -> list:
        """Indices of the modes with ``label``."""
        return [i for i, l in enumerate(self.labels) if l == label]

    @property
    def unstable(self) -> list:
        """Per mode: True where it diverges (lambda < 0, its ``frequencies_hz`` the rate
        sqrt(-lambda) / 2 pi of an exponential, not of an oscillation; the bridge's inverted
        gravity pendulum for A in (0, 180) deg), beyond :data:`NEUTRAL_LIMIT_HZ`."""
        if self.eigenvalues is None:
            return [False] * len(self.frequencies_hz)
        limit = (2.0 * np.pi * NEUTRAL_LIMIT_HZ) ** 2
        return [bool(v < -limit) for v in np.asarray(self.eigenvalues, float)]

    def to_dict(self) -> dict:
        return {
            "pose": {"Y": self.pose.y, "A_deg": self.pose.a_deg} if self.pose is not None else None,
            "model": self.model,
            "n_modal_coordinates": self.n_modal_coordinates,
            "frequencies_hz": [float(f) for f in self.frequencies_hz],
            "labels": list(self.labels),
            "unstable": self.unstable,
            "energy": [{k: float(v) for k, v in e.items()} for e in self.energy],
        }


def _ode2_matrices(mbs):
    """M, K, D of the ODE2 coordinates and the constraint Jacobian C (n_ode2 x n_ae) at the current state.

    Like ``ComputeLinearizedSystem``, but K includes the Jacobian of the loads (gravity on the
    eccentric bridge gives the pendulum stiffness -m g e sin A, which Exudyn's function omits).
    """
    ss = static_settings()
    solver = exu.MainSolverStatic()
    solver.InitializeSolver(mbs, ss)
    n2 = solver.GetODE2size()
    n1 = solver.GetODE1size()
    solver.ComputeMassMatrix(mbs)
    M = np.array(solver.GetSystemMassMatrix())[:n2, :n2]
    solver.ComputeJacobianODE2RHS(mbs, scalarFactor_ODE2=-1.0, scalarFactor_ODE2_t=0.0, scalarFactor_ODE1=0.0,
                                  computeLoadsJacobian=1)
    solver.ComputeJacobianAE(mbs, scalarFactor_ODE2=1.0, scalarFactor_ODE2_t=0.0, scalarFactor_ODE1=0.0,
                             velocityLevel=False)
    J = np.array(solver.GetSystemJacobian())
    K = J[:n2, :n2]
    C = J[:n2, n2 + n1:]
    solver.ComputeJacobianODE2RHS(mbs, scalarFactor_ODE2=0.0, scalarFactor_ODE2_t=-1.0, scalarFactor_ODE1=0.0,
                                  computeLoadsJacobian=0)
    D = np.array(solver.GetSystemJacobian())[:n2, :n2]
    solver.FinalizeSolver(mbs, ss)
    return M, K, D, C


def _residual(mbs, q: np.ndarray) -> np.ndarray:
    """ODE2 part of the static residual (forces minus constraint forces C_q^T lambda) at ``q``."""
    sd = mbs.systemData
    sd.SetODE2Coordinates(q, exu.ConfigurationType.Initial)  # the solver starts from the initial state
    ss = static_settings()
    solver = exu.MainSolverStatic()
    solver.InitializeSolver(mbs, ss)
    solver.ComputeNewtonResidual(mbs, ss)
    r = np.array(solver.GetSystemResidual())[:q.size]
    solver.FinalizeSolver(mbs, ss)
    return r


def _tangent_stiffness(mbs, N: np.ndarray) -> np.ndarray:
    """K N^T = -d(residual)/dq N^T at fixed multipliers, central differences along the nullspace.

    Complete tangent: springs, loads (gravity on eccentric masses) and the geometric stiffness
    of loaded joints (e.g. the workpiece hanging on its clamp joint off the A axis), which
    Exudyn's ``ComputeLinearizedSystem`` leaves out.
    """
    sd = mbs.systemData
    ini = exu.ConfigurationType.Initial
    q0 = np.array(sd.GetODE2Coordinates(ini))
    eps = 1e-7
    out = np.zeros((N.shape[1], N.shape[0]))
    try:
        for j in range(N.shape[0]):
            out[:, j] = -(_residual(mbs, q0 + eps * N[j]) - _residual(mbs, q0 - eps * N[j])) / (2 * eps)
    finally:
        sd.SetODE2Coordinates(q0, ini)
        sd.SetODE2Coordinates(q0)
    return out


def _nullspace(C: np.ndarray, n: int, tol: float = 1e-12) -> np.ndarray:
    """Rows: an orthonormal basis of the coordinates the constraints allow (SVD of C)."""
    if C.size == 0:
        return np.eye(n)
    U, sv, _ = scipy.linalg.svd(C)
    rank = int((np.abs(sv) > tol).sum())
    return U[:, rank:].T


def _rhs(mbs, solver) -> np.ndarray:
    solver.ComputeODE2RHS(mbs)
    return np.array(solver.GetSystemResidual())


def _input_matrix(model: MachineModel, n_ode2: int) -> np.ndarray:
    mbs = model.mbs
    ss = static_settings()
    solver = exu.MainSolverStatic()
    solver.InitializeSolver(mbs, ss)
    saved = np.array(model.load_values if model.load_values is not None else np.zeros(len(model.drives)))
    for d in model.drives.values():
        apply_motor_torque(mbs, d, 0.0)
    r0 = _rhs(mbs, solver)[:n_ode2]
    B = np.zeros((n_ode2, len(model.drives)))
    for j, d in enumerate(model.drives.values()):
        apply_motor_torque(mbs, d, 1.0)
        B[:, j] = _rhs(mbs, solver)[:n_ode2] - r0
        apply_motor_torque(mbs, d, 0.0)
    solver.FinalizeSolver(mbs, ss)
    for M, d in zip(saved, model.drives.values()):
        apply_motor_torque(mbs, d, float(M))
    return B


def _output_matrices(model: MachineModel, N: np.ndarray, names) -> tuple[np.ndarray, np.ndarray]:
    """Central differences of the sensors along the nullspace directions (positions and velocities)."""
    sd = model.mbs.systemData
    q0 = np.array(sd.GetODE2Coordinates())
    v0 = np.array(sd.GetODE2Coordinates_t())
    specs = [model.sensors[n] for n in names]
    from .machine_model import read_sensor

    def read():
        return np.array([read_sensor(model.mbs, s) for s in specs])

    n_z = N.shape[0]
    Cq = np.zeros((len(specs), n_z))
    Cv = np.zeros((len(specs), n_z))
    eps = 1e-7
    for j in range(n_z):
        dq = eps * N[j]
        sd.SetODE2Coordinates(q0 + dq)
        yp = read()
        sd.SetODE2Coordinates(q0 - dq)
        ym = read()
        Cq[:, j] = (yp - ym) / (2 * eps)
        sd.SetODE2Coordinates(q0)
        sd.SetODE2Coordinates_t(v0 + dq)
        yp = read()
        sd.SetODE2Coordinates_t(v0 - dq)
        ym = read()
        Cv[:, j] = (yp - ym) / (2 * eps)
        sd.SetODE2Coordinates_t(v0)
    return Cq, Cv


def _with_derived_outputs(model: MachineModel, names: tuple, Cq: np.ndarray, Cv: np.ndarray):
    """Append ``canting`` and ``torsion`` (see :func:`~.sensors.derived_signals`), linear in the sensors."""
    rows = {}
    side = {d.side: n for n, d in model.drives.items() if d.axis == "Y"}
    if "left" in side and "right" in side:
        w = np.zeros(len(names))
        w[names.index(f"scale:{side['right']}")] = 1.0 / model.machine.slide.screw_distance
        w[names.index(f"scale:{side['left']}")] = -1.0 / model.machine.slide.screw_distance
        rows["canting"] = w
    if "encoder:left" in names and "encoder:right" in names:
        w = np.zeros(len(names))
        w[names.index("encoder:right")], w[names.index("encoder:left")] = 1.0, -1.0
        rows["torsion"] = w
    if not rows:
        return names, Cq, Cv
    W = np.array(list(rows.values()))
    return names + tuple(rows), np.vstack([Cq, W @ Cq]), np.vstack([Cv, W @ Cv])


#: the states of the Coulomb friction that :func:`linearize` linearises about
FRICTION_STATES = ("sliding", "rest")


def friction_states(friction) -> dict[str, str]:
    """``{"Y": state, "A": state}`` of a ``friction`` argument of :func:`linearize`: one state of
    :data:`FRICTION_STATES` for both axes, or a mapping axis -> state (a missing axis: ``"sliding"``)."""
    states = {"Y": friction, "A": friction} if isinstance(friction, str) else {"Y": "sliding", "A": "sliding",
                                                                                 **dict(friction)}
    for axis, state in states.items():
        if axis not in ("Y", "A") or state not in FRICTION_STATES:
            raise ValueError(f"friction: expected one of {', '.join(FRICTION_STATES)} or a mapping "
                             f"{{'Y': state, 'A': state}}, got {friction!r}")
    return states


@contextlib.contextmanager
def linearisation_state(model: MachineModel, friction="sliding") -> Iterator[None]:
    """Inside the block, ``model`` is in the state :func:`linearize` linearises at: its initial
    state (the static equilibrium) as the current one, the gear meshes in tooth contact (dead band
    off), the Coulomb friction contacts active or not by ``friction`` (as :func:`linearize`) and
    the holding torques applied; all of it undone after the block."""
    states = friction_states(friction)
    mbs = model.mbs
    copy_state(mbs, exu.ConfigurationType.Initial, exu.ConfigurationType.Current)
    if model.dead_band is not None:
        model.dead_band.set_active(False)
    # sliding: the constant force has no slope; rest: the sticking bristles (the spring-dampers
    # from their rest anchors)
    set_friction_active(model, {axis: state == "rest" for axis, state in states.items()})
    saved = None if model.load_values is None else np.array(model.load_values)
    try:
        if model.holding_torques is not None:
            model.set_motor_torques(model.holding_torques)  # the loads of the equilibrium
        yield
    finally:
        if model.dead_band is not None:
            model.dead_band.set_active(True)
        set_friction_active(model, True)
        if saved is not None:
            model.set_motor_torques(saved)


def system_matrices(model: MachineModel) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Exudyn's analytic ``M, K, D`` of the ODE2 coordinates (K with the loads' Jacobian, without
    the joints' geometric stiffness) and the constraint Jacobian ``C`` at the current state; call
    it inside :func:`linearisation_state` for the state of the linearisation."""
    return _ode2_matrices(model.mbs)


def linearize(model: MachineModel, friction="sliding") -> LinearModel:
    """Linearise ``model`` at its initial state (its static equilibrium), meshes in tooth contact.

    Parameters
    ----------
    model : MachineModel
    friction : {"sliding", "rest"} or mapping axis -> state
        The state of the Coulomb friction contacts (``model.coulomb``: the Y guides, the A
        bearings) that the small motions of the linearisation start from, for both axes or per
        axis (``{"Y": "rest", "A": "sliding"}``: an A measurement with an offset speed while Y
        stands). ``"sliding"``: the guides or bearings slide at a constant speed; the sliding
        force does not change with a small speed change, so their contacts add nothing to
        ``D`` or ``K`` and are left out. ``"rest"``: they stick, unloaded, at the equilibrium (the
        model's start): the pre-sliding, the bristle stiffness ``F_c / z_c`` in ``K`` and its
        damping in ``D`` (what a motion within the pre-sliding range sees).
    """
    mbs = model.mbs
    sd = mbs.systemData
    ini = exu.ConfigurationType.Initial
    with linearisation_state(model, friction):
        Mq, Kq, Dq, Cc = _ode2_matrices(mbs)
        N = _nullspace(Cc, Mq.shape[0])
        M, D = N @ Mq @ N.T, N @ Dq @ N.T
        K = N @ _tangent_stiffness(mbs, N)
        K_exudyn = N @ Kq @ N.T  # Exudyn's analytic K (+ loads), without the joints' geometric stiffness
        n_ode2 = N.shape[1]
        B = N @ _input_matrix(model, n_ode2)
        names = tuple(model.sensors)
        Cq, Cv = _output_matrices(model, N, names)
        names, Cq, Cv = _with_derived_outputs(model, names, Cq, Cv)
    return LinearModel(M=np.asarray(M), K=np.asarray(K), D=np.asarray(D), B=B, C_q=Cq, C_v=Cv, nullspace=N,
                       q0=np.array(sd.GetODE2Coordinates(ini)), inputs=tuple(model.drives), outputs=names,
                       K_analytic=K_exudyn)


def _label(f, e_screw, e_mesh, screws, meshes, model, km) -> str:
    if f < RIGID_BODY_LIMIT_HZ:
        return "rigid body"
    if e_screw >= 0.5:
        s = np.array(list(screws.values()))
        return "Y drive train, in phase" if np.all(s * s[0] > 0) else "Y drive train, antiphase (canting)"
    if e_mesh >= 0.5:
        g = {n: v for n, v in meshes.items()}
        vals = np.array(list(g.values()))
        ref = vals[np.argmax(np.abs(vals))]
        if np.all(vals * ref > 0):
            return "A drive train, in phase"
        side_sum = {}
        for n, v in g.items():
            side_sum.setdefault(model.drives[n.split(":", 1)[1]].side, []).append(v)
        sums = {k: np.sum(v) for k, v in side_sum.items()}
        if len(sums) == 2 and sums["left"] * sums["right"] < 0 and \
                min(abs(sums["left"]), abs(sums["right"])) > 0.1 * np.max(np.abs(vals)):
            return "A drive train, left/right antiphase (torsion)"
        side_energy = {k: sum(km[n] * meshes[n] ** 2 for n in meshes if model.drives[n.split(":", 1)[1]].side == k)
                       for k in sums}
        total = sum(side_energy.values())
        side = max(side_energy, key=side_energy.get)
        return (f"A drive train, main/sub antiphase ({side})" if total > 0 and side_energy[side] >= 0.9 * total
                else "A drive train, main/sub antiphase")
    return "structure" if model.model == "flexible" else "guide shoes / slide"


def _side_basis(f, Phi, lin: LinearModel, model: MachineModel, stiffness: dict) -> np.ndarray:
    """``Phi`` with the basis of every repeated elastic eigenvalue (frequencies within
    :data:`~feeddrive.analysis.mode_clusters.CLUSTER_RTOL`) turned into the shapes that the sides of
    the machine distinguish: the drive-train strain energy on the first side (drive order), then
    on the next, stationary (:func:`~feeddrive.analysis.mode_clusters.split_by_forms`; a
    mass-normalised basis of the same eigenspace, in descending energy on the first side)."""
    from ..analysis.mode_clusters import frequency_clusters, split_by_forms

    clusters = [c for c in frequency_clusters(f) if len(c) > 1 and f[c[0]] >= RIGID_BODY_LIMIT_HZ]
    if not clusters:
        return Phi
    sides = list(dict.fromkeys(d.side for d in model.drives.values()))
    rows = {side: [(lin.output_index(n), k) for n, k in stiffness.items()
                   if model.drives[n.split(":", 1)[1]].side == side] for side in sides}
    Phi = Phi.copy()
    for c in clusters:
        P = Phi[:, c]
        forms = []
        for side in sides:
            C = np.array([lin.C_q[i] for i, _ in rows[side]]).reshape(-1, P.shape[0]) @ P
            forms.append(C.T @ (np.array([k for _, k in rows[side]])[:, None] * C))
        Phi[:, c] = P @ split_by_forms(forms)
    return Phi


def modal_analysis(model: MachineModel, lin: LinearModel | None = None) -> ModesResult:
    """Eigenfrequencies (Hz, ascending), mode shapes and labels of the undamped open-loop mechanics.

    Labels: ``rigid body`` (below :data:`RIGID_BODY_LIMIT_HZ`), ``Y drive train, in phase`` /
    ``antiphase (canting)`` (at least half the strain energy in the screws), ``A drive train, in
    phase`` / ``left/right antiphase (torsion)`` / ``main/sub antiphase`` (at least half in the
    meshes; ``main/sub antiphase (left)`` / ``(right)`` where one side holds at least 90 % of the
    meshes' energy), else ``guide shoes / slide`` (rigid) or ``structure`` (flexible).

    A repeated eigenvalue (frequencies within
    :data:`~feeddrive.analysis.mode_clusters.CLUSTER_RTOL`) has no unique shapes: its basis is
    the one the machine's sides distinguish (``_side_basis``: on the rigid reference machine the
    three A antiphase modes at one frequency come out as main against sub on the left side, the
    left against the right side, main against sub on the right side), not the solver's.
    """
    lin = linearize(model) if lin is None else lin
    Ks = 0.5 * (lin.K + lin.K.T)
    Ms = 0.5 * (lin.M + lin.M.T)
    lam, Phi = scipy.linalg.eigh(Ks, Ms)
    order = np.argsort(np.abs(lam))  # ascending frequency (an unstable mode has lambda < 0)
    lam, Phi = lam[order], Phi[:, order]
    f = np.sqrt(np.abs(lam)) / (2 * np.pi)
    screw_names = [n for n in lin.outputs if n.startswith("screw:")]
    mesh_names = [n for n in lin.outputs if n.startswith("mesh:")]
    ks = {n: screw_stiffness(model, n.split(":", 1)[1]) for n in screw_names}
    km = {n: model.drives[n.split(":", 1)[1]].mesh_stiffness for n in mesh_names}
    Phi = _side_basis(f, Phi, lin, model, {**ks, **km})
    labels, energy, defl = [], [], []
    for i in range(len(f)):
        phi = Phi[:, i]
        y = lin.C_q @ phi
        screws = {n: y[lin.output_index(n)] for n in screw_names}
        meshes = {n: y[lin.output_index(n)] for n in mesh_names}
        total = max(abs(lam[i]), 1e-300)  # phi^T K phi with phi^T M phi = 1
        e_s = sum(ks[n] * v * v for n, v in screws.items()) / total
        e_m = sum(km[n] * v * v for n, v in meshes.items()) / total
        if f[i] < RIGID_BODY_LIMIT_HZ:
            e_s = e_m = 0.0
        labels.append(_label(f[i], e_s, e_m, screws, meshes, model, km))
        energy.append({"screws": min(e_s, 1.0), "meshes": min(e_m, 1.0), "other": max(0.0, 1.0 - e_s - e_m)})
        defl.append({**screws, **meshes})
    return ModesResult(frequencies_hz=f, labels=labels, energy=energy, shapes=lin.nullspace.T @ Phi,
                       deflections=defl, pose=model.pose, model=model.model,
                       n_modal_coordinates=model.n_modal_coordinates, eigenvalues=lam, linear_model=lin)


def modes(machine, pose=None, model: str = "rigid", **build_kw) -> ModesResult:
    """Open-loop modes of ``machine`` at ``pose`` (motors free, no controller): build, bring into
    static equilibrium, linearise (meshes in contact) and solve the eigenproblem.

    ``build_kw`` go to :func:`~.assembly.build_machine` (e.g. ``modal_models``).
    """
    kind = model  # the model kind ("rigid" | "flexible")
    from .assembly import build_machine
    from ..config.pose import Pose

    model = build_machine(machine, Pose() if pose is None else pose, model=kind, **build_kw)
    return modal_analysis(model)


def modal_damping_ratios(modes: ModesResult) -> np.ndarray:
    """Modal damping ratio of every mode of ``modes`` (1): ``zeta_i = phi_i^T D phi_i / (2 omega_i)``
    with the mass-normalised undamped shapes ``phi_i`` (the diagonal of the modal damping matrix;
    NaN for a mode below :data:`RIGID_BODY_LIMIT_HZ`).

    Exact for proportional damping; otherwise the first-order estimate of the damped mode's
    damping (light damping, well separated modes).
    """
    d = np.diag(modal_damping_matrix(modes))
    w = 2.0 * np.pi * np.asarray(modes.frequencies_hz, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        zeta = d / (2.0 * w)
    return np.where(np.asarray(modes.frequencies_hz) >= RIGID_BODY_LIMIT_HZ, zeta, np.nan)


def modal_damping_matrix(modes: ModesResult, keep=None) -> np.ndarray:
    """The modal damping matrix ``Phi^T D Phi`` (1/s) of the mass-normalised undamped shapes of
    ``modes`` (of the modes ``keep``, default all): its diagonal over ``2 omega`` are the
    :func:`modal_damping_ratios`; a rotated basis ``Phi R`` of a repeated eigenvalue has
    ``R^T (Phi^T D Phi) R``."""
    lin = modes.linear_model
    if lin is None:
        raise ValueError("modes: expected a ModesResult of modal_analysis (it has no linear model)")
    shapes = modes.shapes if keep is None else modes.shapes[:, keep]
    Phi = lin.nullspace @ shapes          # back into the nullspace coordinates z
    return Phi.T @ (0.5 * (lin.D + lin.D.T)) @ Phi


def coordinate_masses(lin: LinearModel) -> np.ndarray:
    """Diagonal of the mass matrix in the ODE2 coordinates, ``diag(N^T M N)`` (kg, kg m^2 or the
    modal masses of a flexible body's modal coordinates): the weight that puts the coordinates of
    mode shapes on one scale for a mode correlation (MAC)."""
    N = lin.nullspace
    return np.einsum("ji,jk,ki->i", N, lin.M, N)
