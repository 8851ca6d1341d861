"""Identification of the machine at one pose in body-attached coordinates (for the fast engine).

The Exudyn machine (:func:`feeddrive.mbs_models.assembly.build_machine`) is brought into the
static equilibrium in which the direct measuring systems (linear scales, bridge encoders) read
the pose exactly, and linearised there (:func:`feeddrive.mbs_models.linearize.linearize`: mass,
tangent stiffness with the gravity and geometric terms, damping, motor-torque input, sensors).
The linearisation lives in nullspace coordinates whose basis is different at every pose; here it
is transformed into coordinates ``w`` that mean the same thing at every pose (59 for the
reference machine):

========================  =====================================================================
slide (translates only)   position of the frame origin (global, m), rotation vector (global,
                          rad; microradians), its modal coordinates
bridge                    rotation angle about the A axis (global x, rad; = A at rest), its
                          modal coordinates (body-attached by construction)
Y drives                  load-side motor position (m; the ``ObjectMass1D`` coordinate)
A drives                  rotor angle about A (rad; load side)
========================  =====================================================================

The remaining Exudyn coordinates (bridge position and tilts, workpiece, rotor positions and
tilts, the Euler-parameter normalisation) follow from the joints. With ``q`` the Exudyn ODE2
coordinates and ``N`` the nullspace of the linearisation (``q - q0 = N^T z``), ``w - w0 = V z``
with ``V = S W N^T`` (``W = dw/dq`` at the equilibrium, ``S`` the selection above), so the
mechanics in ``w`` is ``M_w = V^-T M V^-1`` etc. In these coordinates the pose enters only
through the bridge angle A (trigonometrically) and the screw stiffness; the rigid-body motions
are fixed vectors (:attr:`PoseIdentification.rigid_y`, :attr:`PoseIdentification.rigid_a`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

import exudyn as exu

from ...mbs_models.assembly import build_machine
from ...mbs_models.machine_model import MachineModel
from ...mbs_models.linearize import linearisation_state, linearize
from ...config.pose import Pose
from .quadratic import quadratic_forces

__all__ = ["CoordinateMap", "PoseIdentification", "coordinate_map", "start_equilibrium", "identify_pose",
           "FastIdentificationError"]


class FastIdentificationError(RuntimeError):
    """The machine model does not have the structure the fast engine relies on."""


def _ep_global_rate_matrix(e: np.ndarray) -> np.ndarray:
    """``G`` with the global angular velocity ``omega = 2 G e'`` of Euler parameters ``e`` (4,)."""
    e0, e1, e2, e3 = e
    return np.array([[-e1, e0, -e3, e2], [-e2, e3, e0, -e1], [-e3, -e2, e1, e0]])


@dataclass(frozen=True)
class CoordinateMap:
    """Where the coordinates ``w`` sit among Exudyn's ODE2 coordinates (see module docstring).

    ``names`` (n_w,) labels; ``slide_pos`` (3,) and ``slide_ep`` (4,) ODE2 indices of the slide's
    rigid node, ``slide_modal``, ``bridge_modal`` the modal coordinates, ``bridge_ep`` (4,) the
    bridge's Euler parameters, ``y_masses`` the Y motor coordinates and ``rotors`` the rotor
    angles (first Rxyz angle) in drive order of each axis; ``drive_w`` per drive (machine order)
    its index in ``w``; ``i_bridge`` the index of the bridge angle in ``w``, ``i_slide_y`` of the
    slide's y position.
    """

    names: tuple
    slide_pos: np.ndarray
    slide_ep: np.ndarray
    slide_modal: np.ndarray
    bridge_ep: np.ndarray
    bridge_modal: np.ndarray
    y_masses: np.ndarray
    rotors: np.ndarray
    drive_w: np.ndarray
    i_bridge: int
    i_slide_y: int

    @property
    def n(self) -> int:
        return len(self.names)


def coordinate_map(model: MachineModel) -> CoordinateMap:
    """The coordinates ``w`` of the flexible machine ``model`` (slide and bridge modal bodies)."""
    mbs = model.mbs
    if model.model != "flexible":
        raise FastIdentificationError(f"the fast engine needs the flexible machine model, got {model.model!r}")
    slide, bridge = model.parts["slide"], model.parts["bridge"]
    for part in (slide, bridge):
        if mbs.GetNode(part.node)["nodeType"] != "RigidBodyEP":
            raise FastIdentificationError(f"part {part.name!r}: expected a modal body on an Euler-parameter node")
    i_s = mbs.GetNodeODE2Index(slide.node)
    i_b = mbs.GetNodeODE2Index(bridge.node)
    sm0 = mbs.GetNodeODE2Index(slide.modal_node)
    bm0 = mbs.GetNodeODE2Index(bridge.modal_node)
    slide_modal = np.arange(sm0, sm0 + slide.n_modal)
    bridge_modal = np.arange(bm0, bm0 + bridge.n_modal)
    y_drives = [n for n, d in model.drives.items() if d.axis == "Y"]
    a_drives = [n for n, d in model.drives.items() if d.axis == "A"]
    y_masses = np.array([mbs.GetNodeODE2Index(model.drives[n].node) for n in y_drives])
    rotors = np.array([mbs.GetNodeODE2Index(model.drives[n].node) + 3 for n in a_drives])
    names = (["slide:x", "slide:y", "slide:z", "slide:rx", "slide:ry", "slide:rz"]
             + [f"slide:q{k}" for k in range(slide.n_modal)] + ["bridge:a"]
             + [f"bridge:q{k}" for k in range(bridge.n_modal)]
             + [f"motor:{n}" for n in y_drives] + [f"rotor:{n}" for n in a_drives])
    i_bridge = 6 + slide.n_modal
    first_y = i_bridge + 1 + bridge.n_modal
    drive_w = np.array([first_y + (y_drives.index(n) if n in y_drives else len(y_drives) + a_drives.index(n))
                        for n in model.drives])
    return CoordinateMap(tuple(names), np.arange(i_s, i_s + 3), np.arange(i_s + 3, i_s + 7), slide_modal,
                         np.arange(i_b + 3, i_b + 7), bridge_modal, y_masses, rotors, drive_w, i_bridge, 1)


def _absolute_q(mbs) -> tuple[np.ndarray, np.ndarray]:
    """(reference + current ODE2 coordinates, current ODE2 coordinates) of ``mbs``."""
    sd = mbs.systemData
    q = np.array(sd.GetODE2Coordinates())
    ref = np.array(sd.GetODE2Coordinates(exu.ConfigurationType.Reference))
    return ref + q, q


def w_of_q(cmap: CoordinateMap, q_abs: np.ndarray, a_hint: float) -> np.ndarray:
    """Absolute coordinates ``w`` of the absolute ODE2 coordinates ``q_abs``; the bridge angle is
    taken on the branch nearest to ``a_hint`` (rad)."""
    w = np.empty(cmap.n)
    w[0:3] = q_abs[cmap.slide_pos]
    es = q_abs[cmap.slide_ep]
    es = es / np.linalg.norm(es)
    w[3:6] = 2.0 * math.copysign(1.0, es[0]) * es[1:]
    ns = len(cmap.slide_modal)
    w[6:6 + ns] = q_abs[cmap.slide_modal]
    eb = q_abs[cmap.bridge_ep]
    a = 2.0 * math.atan2(eb[1], eb[0]) + 0.5 * math.pi
    w[cmap.i_bridge] = a_hint + math.remainder(a - a_hint, 2.0 * math.pi)
    nb = len(cmap.bridge_modal)
    w[cmap.i_bridge + 1:cmap.i_bridge + 1 + nb] = q_abs[cmap.bridge_modal]
    k = cmap.i_bridge + 1 + nb
    w[k:k + len(cmap.y_masses)] = q_abs[cmap.y_masses]
    k += len(cmap.y_masses)
    w[k:k + len(cmap.rotors)] = q_abs[cmap.rotors]
    return w


def w_jacobian(cmap: CoordinateMap, q_abs: np.ndarray, n_ode2: int) -> np.ndarray:
    """``S W = dw/dq`` (n_w, n_ode2) at ``q_abs`` (rotations as global rotation increments)."""
    J = np.zeros((cmap.n, n_ode2))
    J[0:3, cmap.slide_pos] = np.eye(3)
    J[3:6, cmap.slide_ep] = 2.0 * _ep_global_rate_matrix(q_abs[cmap.slide_ep])
    ns = len(cmap.slide_modal)
    J[6:6 + ns, cmap.slide_modal] = np.eye(ns)
    J[cmap.i_bridge, cmap.bridge_ep] = 2.0 * _ep_global_rate_matrix(q_abs[cmap.bridge_ep])[0]
    nb = len(cmap.bridge_modal)
    J[cmap.i_bridge + 1:cmap.i_bridge + 1 + nb, cmap.bridge_modal] = np.eye(nb)
    k = cmap.i_bridge + 1 + nb
    for j, i in enumerate(np.concatenate([cmap.y_masses, cmap.rotors])):
        J[k + j, i] = 1.0
    return J


def start_equilibrium(machine, pose: Pose, variant: str = "flexible", backlash: bool = False) -> MachineModel:
    """The machine model at ``pose`` in static equilibrium with the motors turned so that the
    linear scales read ``pose.y`` and the bridge encoders ``pose.a`` (as the positioning study
    starts its moves). ``backlash`` False: linear meshes (tooth contact), the fast engine adds the
    dead band itself."""
    model = build_machine(machine, pose, model=variant, backlash=backlash)    # at rest (bring_to_rest)
    return model


@dataclass
class PoseIdentification:
    """The machine at one pose in the coordinates ``w`` (see module docstring).

    Attributes
    ----------
    pose : Pose
    M, K, D : (n_w, n_w) ndarray
        Mass (kg, kg m^2, mixed), tangent stiffness and damping in ``w``.
    B : (n_w, n_drives) ndarray
        Generalised force per unit motor torque (motor side, N m), drive order.
    C_q, C_v : (n_y, n_w) ndarray
        Sensor rows (sensor unit per unit of ``w`` and of ``w'``), outputs :attr:`outputs`.
    w0 : (n_w,) ndarray
        ``w`` in the equilibrium (absolute: slide position in m, angles in rad).
    u0 : (n_drives,) ndarray
        Holding torques, N m (motor side).
    y0 : (n_y,) ndarray
        Sensor values in the equilibrium.
    outputs, inputs : tuple of str
    rigid_y, rigid_a : (n_w,) ndarray
        The rigid motions (unit Y travel, unit A rotation) in ``w``.
    cond_V : float
        Condition number of the nullspace-to-``w`` map (large: the coordinates do not fit).
    names : tuple of str
        Names of the coordinates ``w``.
    axis_centre : (2,) ndarray
        Global (y, z) of the A axis in the equilibrium (mean of the bridge's bearing points), m.
    Q_AA, Q_AY : (n_w,) ndarray
        The velocity-quadratic generalised forces of the machine at rest in ``w``
        (:mod:`.quadratic`): per unit A rate squared (``w' = r_A``; (rad/s)^-2) and the cross
        term per unit A rate times unit Y rate (``Q(r_A + r_Y) - Q(r_A) - Q(r_Y)``; (rad/s m/s)^-1).
    """

    pose: Pose
    M: np.ndarray
    K: np.ndarray
    D: np.ndarray
    B: np.ndarray
    C_q: np.ndarray
    C_v: np.ndarray
    w0: np.ndarray
    u0: np.ndarray
    y0: np.ndarray
    outputs: tuple
    inputs: tuple
    rigid_y: np.ndarray
    rigid_a: np.ndarray
    cond_V: float
    names: tuple
    axis_centre: np.ndarray
    Q_AA: np.ndarray
    Q_AY: np.ndarray


def identify_pose(machine, pose: Pose, variant: str = "flexible") -> PoseIdentification:
    """Equilibrium and linearisation of ``machine`` at ``pose``, in the coordinates ``w``."""
    from ..lti_engine import _equilibrium_outputs

    model = start_equilibrium(machine, pose, variant)
    lin = linearize(model)
    cmap = coordinate_map(model)
    mbs = model.mbs
    sd = mbs.systemData
    ini, cur = exu.ConfigurationType.Initial, exu.ConfigurationType.Current
    sd.SetODE2Coordinates(sd.GetODE2Coordinates(ini), cur)
    q_abs, _ = _absolute_q(mbs)
    N = lin.nullspace
    V = w_jacobian(cmap, q_abs, N.shape[1]) @ N.T
    cond = float(np.linalg.cond(V))
    if not np.isfinite(cond) or cond > 1e8:
        raise FastIdentificationError(f"pose {pose.label()}: the coordinates w do not parametrise the joints "
                                      f"(condition {cond:.3g})")
    Vi = np.linalg.inv(V)
    M = Vi.T @ lin.M @ Vi
    K = Vi.T @ lin.K @ Vi
    D = Vi.T @ lin.D @ Vi
    B = Vi.T @ lin.B
    Cq = lin.C_q @ Vi
    Cv = lin.C_v @ Vi
    ry = np.zeros(cmap.n)
    ry[cmap.i_slide_y] = 1.0
    ra = np.zeros(cmap.n)
    ra[cmap.i_bridge] = 1.0
    nb = len(cmap.bridge_modal)
    k = cmap.i_bridge + 1 + nb
    ry[k:k + len(cmap.y_masses)] = 1.0
    ra[k + len(cmap.y_masses):] = 1.0
    with linearisation_state(model):   # the forces of the rigid motions' velocities at rest
        q_aa, q_yy, q_sum = quadratic_forces(model, N, lambda q: w_of_q(cmap, q, pose.a),
                                             lambda q: w_jacobian(cmap, q, N.shape[1]), (ra, ry, ra + ry))
    y0 = _equilibrium_outputs(model, lin.outputs)
    bridge = model.parts["bridge"]
    centre = np.mean([np.asarray(mbs.GetMarkerOutput(bridge.add_marker(mbs, side, rotation=bridge.rotation.T),
                                                     exu.OutputVariableType.Position), float)
                      for side in ("left", "right")], axis=0)[1:3]
    w0 = w_of_q(cmap, q_abs, pose.a)
    return PoseIdentification(pose=pose, M=0.5 * (M + M.T), K=K, D=0.5 * (D + D.T), B=B, C_q=Cq, C_v=Cv, w0=w0,
                              u0=np.asarray(model.holding_torques, float).copy(), y0=y0, outputs=tuple(lin.outputs),
                              inputs=tuple(lin.inputs), rigid_y=ry, rigid_a=ra, cond_V=cond, names=cmap.names,
                              axis_centre=centre, Q_AA=q_aa, Q_AY=q_sum - q_aa - q_yy)
