"""Lagrange equations of motion of lumped mechanical models and their first-order affine form.

A model is given by its kinetic energy ``T``, potential energy ``V``, Rayleigh dissipation
function ``R`` and generalised forces ``Q`` as sympy expressions in the coordinates ``q`` and
velocities ``dq`` (plain symbols, not functions of time). :func:`equations_of_motion` applies
Lagrange's equation (paper eq. 9),

    d/dt dL/d(dq_k) - dL/dq_k + dR/d(dq_k) = Q_k,   L = T - V,

and returns ``M(q) ddq + h(q, dq) = Q``. :func:`affine_system` rewrites it as the input-affine
first-order system of paper eq. 10, ``x' = f(x) + sum_j g_j(x) u_j`` with the state ordered
``x = [q_1, dq_1, q_2, dq_2, ...]`` as in the paper.
"""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

__all__ = ["LagrangeModel", "EquationsOfMotion", "AffineSystem", "equations_of_motion",
           "affine_system"]


@dataclass(frozen=True)
class LagrangeModel:
    """Symbolic definition of a lumped mechanical model.

    Parameters
    ----------
    coordinates : tuple of sympy.Symbol
        Generalised coordinates ``q`` (SI: m or rad).
    velocities : tuple of sympy.Symbol
        Their time derivatives ``dq``, same order (m/s or rad/s).
    kinetic : sympy.Expr
        Kinetic energy ``T(q, dq)`` in J; must be quadratic in ``dq``.
    potential : sympy.Expr
        Potential energy ``V(q)`` in J.
    dissipation : sympy.Expr
        Rayleigh dissipation function ``R(q, dq)`` in W (half the dissipated power).
    forces : tuple of sympy.Expr
        Generalised non-conservative forces ``Q_k`` (N or N m), affine in the inputs.
    inputs : tuple of sympy.Symbol
        Input symbols ``u`` (e.g. motor torques) appearing in ``forces``.
    parameters : tuple of sympy.Symbol
        Physical parameters (all remaining free symbols).
    """

    coordinates: tuple
    velocities: tuple
    kinetic: sp.Expr
    potential: sp.Expr
    dissipation: sp.Expr
    forces: tuple
    inputs: tuple
    parameters: tuple

    def __post_init__(self):
        n = len(self.coordinates)
        if len(self.velocities) != n or len(self.forces) != n:
            raise ValueError(f"coordinates, velocities and forces must have equal length, got "
                             f"{n}, {len(self.velocities)}, {len(self.forces)}")
        known = set(self.coordinates) | set(self.velocities) | set(self.inputs) | set(self.parameters)
        exprs = [self.kinetic, self.potential, self.dissipation, *self.forces]
        unknown = set().union(*(sp.sympify(e).free_symbols for e in exprs)) - known
        if unknown:
            raise ValueError(f"symbols {sorted(map(str, unknown))} are neither coordinates, "
                             "velocities, inputs nor parameters")

    def definition(self) -> dict:
        """A JSON-serialisable, canonical description (``srepr`` strings) used for cache keys."""
        return {
            "q": [sp.srepr(s) for s in self.coordinates],
            "dq": [sp.srepr(s) for s in self.velocities],
            "T": sp.srepr(self.kinetic),
            "V": sp.srepr(self.potential),
            "R": sp.srepr(self.dissipation),
            "Q": [sp.srepr(sp.sympify(e)) for e in self.forces],
            "u": [sp.srepr(s) for s in self.inputs],
            "parameters": [sp.srepr(s) for s in self.parameters],
        }


@dataclass(frozen=True)
class EquationsOfMotion:
    """``M(q) ddq + h(q, dq) = Q(q, dq, u)`` for a :class:`LagrangeModel`.

    Attributes
    ----------
    model : LagrangeModel
    mass_matrix : sympy.Matrix
        ``M(q)``, symmetric, n x n.
    h : sympy.Matrix
        Velocity, stiffness, gravity and dissipation terms, n x 1.
    forces : sympy.Matrix
        ``Q``, n x 1.
    """

    model: LagrangeModel
    mass_matrix: sp.Matrix
    h: sp.Matrix
    forces: sp.Matrix

    def residual(self, accelerations) -> sp.Matrix:
        """``M ddq + h - Q`` for the given acceleration symbols/expressions (n x 1)."""
        return self.mass_matrix * sp.Matrix(accelerations) + self.h - self.forces

    def input_matrix(self) -> sp.Matrix:
        """``B = dQ/du`` (n x m); ``Q = Q0 + B u``."""
        return self.forces.jacobian(sp.Matrix(self.model.inputs))

    def stiffness_matrix(self) -> sp.Matrix:
        """Linearised stiffness ``K(q) = d(h - Q)/dq`` at ``dq = 0`` (inputs held constant)."""
        at_rest = {v: 0 for v in self.model.velocities}
        return (self.h - self.forces).jacobian(sp.Matrix(self.model.coordinates)).subs(at_rest)

    def damping_matrix(self) -> sp.Matrix:
        """Linearised damping ``D(q) = d(h - Q)/d(dq)`` at ``dq = 0``."""
        at_rest = {v: 0 for v in self.model.velocities}
        return (self.h - self.forces).jacobian(sp.Matrix(self.model.velocities)).subs(at_rest)


def equations_of_motion(model: LagrangeModel) -> EquationsOfMotion:
    """Derive ``M(q) ddq + h(q, dq) = Q`` by Lagrange's equation (paper eq. 9).

    The total time derivative ``d/dt dL/d(dq)`` is expanded by the chain rule, so
    ``M = d^2 T / d(dq)^2`` and ``h = d^2 T/(d(dq) dq) dq - dL/dq + dR/d(dq)``.

    Raises
    ------
    ValueError
        If ``T`` is not quadratic in the velocities (``M`` would depend on them).
    """
    q, dq = list(model.coordinates), list(model.velocities)
    lagrangian = model.kinetic - model.potential
    mass = sp.hessian(model.kinetic, dq)
    if any(e.has(*dq) for e in mass):
        raise ValueError("kinetic energy T must be quadratic in the velocities")
    n = len(q)
    h = []
    for i in range(n):
        dl_ddq = sp.diff(lagrangian, dq[i])
        convective = sum(sp.diff(dl_ddq, q[j]) * dq[j] for j in range(n))
        h.append(sp.expand(convective - sp.diff(lagrangian, q[i]) + sp.diff(model.dissipation, dq[i])))
    mass = mass.applyfunc(sp.expand)
    return EquationsOfMotion(model, mass, sp.Matrix(h), sp.Matrix([sp.sympify(f) for f in model.forces]))


@dataclass(frozen=True)
class AffineSystem:
    """Input-affine first-order system ``x' = f(x) + G(x) u`` (paper eq. 4a / 10a).

    Attributes
    ----------
    state : tuple of sympy.Symbol
        ``x = [q_1, dq_1, q_2, dq_2, ...]``.
    drift : sympy.Matrix
        ``f(x)``, n x 1.
    input_fields : sympy.Matrix
        ``G(x) = [g_1 ... g_m]``, n x m.
    inputs : tuple of sympy.Symbol
    parameters : tuple of sympy.Symbol
    """

    state: tuple
    drift: sp.Matrix
    input_fields: sp.Matrix
    inputs: tuple
    parameters: tuple


def _inverse(matrix: sp.Matrix) -> sp.Matrix:
    """Symbolic inverse as adjugate / factored determinant, entries cancelled."""
    det = sp.factor(matrix.det())
    if det == 0:
        raise ValueError("mass matrix is singular")
    return (matrix.adjugate() / det).applyfunc(sp.cancel)


def affine_system(eom: EquationsOfMotion) -> AffineSystem:
    """First-order input-affine form of ``eom`` (paper eq. 10).

    ``ddq = M^-1 (Q0 - h) + M^-1 B u`` with ``Q = Q0 + B u``.

    Raises
    ------
    ValueError
        If ``Q`` is not affine in the inputs.
    """
    model = eom.model
    u = sp.Matrix(model.inputs)
    b = eom.input_matrix()
    if any(e.has(*model.inputs) for e in b):
        raise ValueError("generalised forces Q must be affine in the inputs")
    q0 = eom.forces.subs({s: 0 for s in model.inputs})
    m_inv = _inverse(eom.mass_matrix)
    acc_drift = (m_inv * (q0 - eom.h)).applyfunc(sp.expand)
    acc_input = (m_inv * b).applyfunc(sp.cancel)
    n = len(model.coordinates)
    state, drift, fields = [], [], []
    for i in range(n):
        state += [model.coordinates[i], model.velocities[i]]
        drift += [model.velocities[i], acc_drift[i]]
        fields += [[0] * len(u), list(acc_input.row(i))]
    return AffineSystem(tuple(state), sp.Matrix(drift), sp.Matrix(fields), tuple(model.inputs),
                        tuple(model.parameters))
