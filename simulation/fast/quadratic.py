"""The velocity-quadratic forces of the Exudyn machine along the axes' rigid motions, in the fast
engine's coordinates ``w`` (:mod:`.identify`), at one state of rest.

With the machine at rest at a pose and given the velocity ``w' = v`` (a rigid motion: ``r_A`` a
unit A rate, ``r_Y`` a unit Y rate, or their sum), the generalised force that the velocity adds,
``Q(v)`` (N, N m per (rad/s)^2, (m/s)^2, ...), is what the machine's kinetic energy holds beyond
its mass matrix at rest: the centrifugal load of the turning bridge on its own deformation (the
distributed ``rho A'^2`` about the A axis, which bends the bridge as its weight does), the
centripetal force of its eccentric mass on the slide, and none for a translation. It is measured
on the Exudyn model itself, not derived: Exudyn's ODE2 right-hand side at the velocity ``v`` and
at ``-v`` (the velocity-linear forces, dampers, cancel in their mean), less the constraints' share
(``C^T q'' = -gamma(q, q')``: the joints' acceleration term, from a central difference of the
constraint Jacobian along ``q'``), mapped to ``w`` with the exact second derivative of the map
``w(q)``:

    q' = N^T z',  z'' = M_z^-1 N (f_Q - M q''_p),  w'' = V z'' + W q''_p + (d/dt W) q',  Q = M_w w''

(``N`` the constraint nullspace, ``V = W N^T``, ``W = dw/dq``, ``q''_p`` the smallest
acceleration with ``C^T q''_p = -gamma``). ``Q`` is quadratic in ``v``: the cross term of A and Y
is ``Q(r_A + r_Y) - Q(r_A) - Q(r_Y)``.
"""
from __future__ import annotations

import numpy as np

import exudyn as exu

from ...mbs_models.equilibrium import static_settings
from ...mbs_models.linearize import system_matrices

__all__ = ["quadratic_forces"]

#: step of the central differences along the velocity (rad, m per unit rate): the constraint
#: Jacobian and the map ``w(q)`` (its second difference) are smooth on that scale
_EPS_CONSTRAINT = 1e-6
_EPS_MAP = 1e-5


def _ode2_rhs(mbs, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Exudyn's ODE2 right-hand side (forces, with the velocity-quadratic ones) at ``q``, ``q' = v``."""
    sd = mbs.systemData
    ini, cur = exu.ConfigurationType.Initial, exu.ConfigurationType.Current
    sd.SetODE2Coordinates(q, ini)
    sd.SetODE2Coordinates_t(v, ini)
    ss = static_settings()
    solver = exu.MainSolverImplicitSecondOrder()
    solver.InitializeSolver(mbs, ss)
    sd.SetODE2Coordinates(q, cur)
    sd.SetODE2Coordinates_t(v, cur)
    solver.ComputeODE2RHS(mbs)
    r = np.array(solver.GetSystemResidual())[:q.size]
    solver.FinalizeSolver(mbs, ss)
    return r


def quadratic_forces(model, nullspace: np.ndarray, w_of_q, w_jacobian, velocities) -> list:
    """``Q(v)`` (module docstring) of the machine ``model`` for each velocity ``v`` of
    ``velocities`` (each (n_w,), in ``w``); call it inside
    :func:`feeddrive.mbs_models.linearize.linearisation_state` (the state of rest with its loads).

    Parameters
    ----------
    model : feeddrive.mbs_models.machine_model.MachineModel
    nullspace : (n_z, n_ode2) ndarray
        The linearisation's nullspace ``N`` (rows).
    w_of_q : callable
        ``w`` of the absolute ODE2 coordinates.
    w_jacobian : callable
        ``dw/dq`` (n_w, n_ode2) at the absolute ODE2 coordinates.
    velocities : sequence of (n_w,) ndarray

    Returns
    -------
    list of (n_w,) ndarray
        The generalised forces in ``w`` (unit of ``w``'s force per unit rate squared).
    """
    mbs = model.mbs
    sd = mbs.systemData
    ini, cur = exu.ConfigurationType.Initial, exu.ConfigurationType.Current
    q0 = np.array(sd.GetODE2Coordinates(ini))
    ref = np.array(sd.GetODE2Coordinates(exu.ConfigurationType.Reference))
    N = nullspace
    out = []
    try:
        Mq, _, _, C = system_matrices(model)
        W = w_jacobian(ref + q0)
        V = W @ N.T
        Vi = np.linalg.inv(V)
        Mz = N @ Mq @ N.T
        Mw = Vi.T @ Mz @ Vi
        f0 = _ode2_rhs(mbs, q0, np.zeros_like(q0))
        w0 = w_of_q(ref + q0)
        for wv in velocities:
            v = N.T @ (Vi @ np.asarray(wv, float))
            f_quad = 0.5 * (_ode2_rhs(mbs, q0, v) + _ode2_rhs(mbs, q0, -v)) - f0
            sd.SetODE2Coordinates_t(np.zeros_like(q0), ini)
            jac = []
            for s in (1.0, -1.0):
                sd.SetODE2Coordinates(q0 + s * _EPS_CONSTRAINT * v, ini)
                jac.append(system_matrices(model)[3])
            sd.SetODE2Coordinates(q0, ini)
            gamma = ((jac[0] - jac[1]) / (2.0 * _EPS_CONSTRAINT)).T @ v
            qpp = np.linalg.lstsq(C.T, -gamma, rcond=None)[0]
            zpp = np.linalg.solve(Mz, N @ (f_quad - Mq @ qpp))
            e = _EPS_MAP
            wpp_map = (w_of_q(ref + q0 + e * v) - 2.0 * w0 + w_of_q(ref + q0 - e * v)) / (e * e)
            out.append(Mw @ (V @ zpp + W @ qpp + wpp_map))
    finally:
        for cfg in (ini, cur):
            sd.SetODE2Coordinates(q0, cfg)
            sd.SetODE2Coordinates_t(np.zeros_like(q0), cfg)
    return out
