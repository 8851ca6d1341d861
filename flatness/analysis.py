"""Lie derivatives, vector relative degree and decoupling matrix (paper eqs. 4-7).

For ``x' = f(x) + sum_j g_j(x) u_j`` and outputs ``y_l = h_l(x)`` the relative degree ``r_l`` is
the smallest ``k`` with ``L_gj L_f^(k-1) h_l != 0`` for some input ``j``; then

    y_l^(r_l) = L_f^(r_l) h_l + sum_j L_gj L_f^(r_l - 1) h_l u_j          (paper eq. 6)

with ``b(x)`` the vector of ``L_f^(r_l) h_l`` and ``D(x)`` the decoupling matrix.
"""
from __future__ import annotations

import random
from dataclasses import dataclass

import sympy as sp

from .lagrange import AffineSystem

__all__ = ["lie_derivative", "is_identically_zero", "RelativeDegree", "relative_degree"]


def lie_derivative(scalar: sp.Expr, field: sp.Matrix, state) -> sp.Expr:
    """``L_field scalar = grad(scalar) . field`` (not simplified)."""
    return sum((sp.diff(scalar, x) * fx for x, fx in zip(state, field) if fx != 0), sp.Integer(0))


def is_identically_zero(expr: sp.Expr, seed: int = 0, trials: int = 3, digits: int = 40) -> bool:
    """Decide whether ``expr`` vanishes identically.

    Structural zeros are recognised exactly. Otherwise the expression is evaluated at ``trials``
    random points (free symbols drawn uniformly from [0.5, 2], ``digits`` significant digits):
    a non-zero value proves ``expr`` is not identically zero; an expression that vanishes at all
    random points is taken as zero (it is a non-zero analytic function with probability 0).
    """
    expr = sp.sympify(expr)
    if expr == 0:
        return True
    symbols = sorted(expr.free_symbols, key=str)
    rng = random.Random(seed)
    for _ in range(trials):
        point = {s: sp.Rational(rng.randint(500, 2000), 1000) for s in symbols}
        value = expr.evalf(digits, subs=point)
        if abs(value) > sp.Float(10) ** (-(digits // 2)):
            return False
    return True


@dataclass(frozen=True)
class RelativeDegree:
    """Result of :func:`relative_degree`.

    Attributes
    ----------
    degrees : list of int
        Vector relative degree ``[r_1, ..., r_m]``.
    lie_series : list of list of sympy.Expr
        ``[h_l, L_f h_l, ..., L_f^(r_l) h_l]`` per output (the rows of paper eq. 5 plus ``b_l``).
    decoupling_matrix : sympy.Matrix
        ``D(x)`` of paper eq. 6, m x m.
    b : sympy.Matrix
        ``[L_f^(r_l) h_l]``, m x 1.
    regular : bool
        ``D(x)`` is not identically singular. Only then is ``degrees`` a vector relative degree
        and paper eq. 7 applicable; otherwise ``degrees`` are the per-output relative degrees
        (the outputs may still be flat, e.g. through a dynamic extension).
    """

    degrees: list
    lie_series: list
    decoupling_matrix: sp.Matrix
    b: sp.Matrix
    regular: bool = True

    @property
    def total(self) -> int:
        """``r = r_1 + ... + r_m``; equals the state dimension for exact linearisation."""
        return sum(self.degrees)


def relative_degree(system: AffineSystem, outputs) -> RelativeDegree:
    """Vector relative degree, Lie series and decoupling matrix of ``outputs`` for ``system``.

    ``r_l`` is determined per output; :attr:`RelativeDegree.regular` tells whether the
    decoupling matrix is regular (generic points), as the vector relative degree requires.

    Parameters
    ----------
    system : AffineSystem
    outputs : sequence of sympy.Expr
        Output functions ``h_l(x)``.

    Raises
    ------
    ValueError
        If some output has no finite relative degree (no input reaches it within n derivatives).
    """
    x = system.state
    n, m = len(x), system.input_fields.shape[1]
    fields = [system.input_fields.col(j) for j in range(m)]
    degrees, series, rows = [], [], []
    for h in outputs:
        lie = [sp.sympify(h)]
        for k in range(1, n + 1):
            coupling = [lie_derivative(lie[-1], g, x) for g in fields]
            if not all(is_identically_zero(c) for c in coupling):
                degrees.append(k)
                rows.append(coupling)
                lie.append(lie_derivative(lie[-1], system.drift, x))
                break
            lie.append(lie_derivative(lie[-1], system.drift, x))
        else:
            raise ValueError(f"output {h} has no relative degree <= n = {n}")
        series.append(lie)
    d = sp.Matrix(rows)
    b = sp.Matrix([s[-1] for s in series])
    regular = not is_identically_zero(d.det(method="berkowitz"))
    return RelativeDegree(degrees, series, d, b, regular)
