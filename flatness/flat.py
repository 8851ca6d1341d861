"""Flat parametrisation of underactuated spring-coupled chains (the exact feedforward's core).

The flat outputs are the unactuated coordinates (for the Y/A model: the slide position ``y`` and
the bridge angle ``phi_L``). Each unactuated equation of motion must contain exactly one
actuated coordinate ``q_a`` (the motor behind that output's spring), linearly, together with at
most its velocity (a damper in parallel):

    c0 q_a + c1 dq_a + rest(jet) = 0.

* ``c1 = 0`` (no coupling damper): ``q_a = -rest / c0`` is an explicit function of the outputs'
  jet (their derivatives up to order 2); ``dq_a``, ``ddq_a`` follow by total time derivatives,
  up to jet order 4 (relative degree 4, exact linearisation).
* ``c1 != 0``: the output has relative degree 3 and a first-order zero dynamics remains. It is
  written for the coupling deflection in actuated units, ``zeta = q_a - lam q_u`` (``lam``, the
  transmission ratio of the spring, from ``V``: ``lam = -V_{q_a q_u} / V_{q_a q_a}``), as
  ``zeta' = alpha zeta + beta(jet)`` with ``alpha = -c0 / c1`` constant, and integrated from rest
  by :mod:`feeddrive.flatness.stable_inversion`; ``beta``, ``beta'``, ``beta''`` are given here.
  Subtracting ``lam q_u`` symbolically removes the large rigid-body part from ``beta``, so the
  numeric integration works on the small deflection.

The actuated equations then give the inputs ``u = B_a^-1 (M ddq + h - Q0)_a`` (paper eq. 7
evaluated along the flat parametrisation).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp

from .codegen import InvalidProgram, compile_program, generate_program
from .lagrange import EquationsOfMotion

__all__ = ["jet_symbols", "total_derivative", "AxisParametrisation", "FlatParametrisation",
           "flat_parametrisation", "CompiledFlatParametrisation"]


def jet_symbols(output: sp.Symbol, order: int) -> tuple:
    """Symbols ``<name>_0 ... <name>_<order>`` for an output and its time derivatives."""
    return tuple(sp.Symbol(f"{output}_{k}", real=True) for k in range(order + 1))


def total_derivative(expr: sp.Expr, jets) -> sp.Expr:
    """Time derivative of ``expr(jet)`` by the chain rule over the jet symbols."""
    result = sp.Integer(0)
    for jet in jets:
        for k in range(len(jet) - 1):
            if expr.has(jet[k]):
                result += sp.diff(expr, jet[k]) * jet[k + 1]
    if any(expr.has(jet[-1]) for jet in jets):
        raise ValueError("jet order too small for this total derivative")
    return result


@dataclass(frozen=True)
class AxisParametrisation:
    """Flat parametrisation of one output and the actuated coordinate behind it.

    Attributes
    ----------
    output, actuated : sympy.Symbol
        Unactuated (flat output) and actuated coordinate.
    damped : bool
        ``True`` if a coupling damper lowers the relative degree (zero dynamics present).
    expressions : tuple of sympy.Expr
        ``(q_a, dq_a, ddq_a)`` in the jet if undamped; ``(alpha, lam, beta, beta', beta'')`` if
        damped (then ``q_a = zeta + lam q_u`` with ``zeta' = alpha zeta + beta``).
    """

    output: sp.Symbol
    actuated: sp.Symbol
    damped: bool
    expressions: tuple


@dataclass(frozen=True)
class FlatParametrisation:
    """Symbolic flat parametrisation (see module docstring).

    Attributes
    ----------
    jets : tuple of tuple of sympy.Symbol
        Jet symbols per output, orders ``0..order``.
    axes : tuple of AxisParametrisation
    actuated_symbols : tuple of (q_a, dq_a, ddq_a) per axis
        Symbols the input expressions are written in.
    inputs : tuple of sympy.Expr
        Inputs ``u`` in terms of the jets and ``actuated_symbols``.
    parameters : tuple of sympy.Symbol
    """

    jets: tuple
    axes: tuple
    actuated_symbols: tuple
    inputs: tuple
    parameters: tuple
    input_names: tuple = field(default=())

    def to_bundle(self) -> dict:
        """Expression programs of the numeric functions plus the metadata to rebuild them (data)."""
        jet_args = [s for jet in self.jets for s in jet]
        act_args = [s for triple in self.actuated_symbols for s in triple]
        par = list(self.parameters)
        axes = []
        for ax in self.axes:
            name = f"axis_{ax.actuated}"
            axes.append({"output": str(ax.output), "actuated": str(ax.actuated), "damped": ax.damped,
                         "function": name,
                         "program": generate_program(name, jet_args + par, ax.expressions)})
        return {
            "jet_arguments": [str(s) for s in jet_args],
            "actuated_arguments": [str(s) for s in act_args],
            "parameters": [str(s) for s in par],
            "inputs": list(self.input_names),
            "axes": axes,
            "input_program": generate_program("inputs", jet_args + act_args + par, self.inputs),
        }


def flat_parametrisation(eom: EquationsOfMotion, outputs, order: int = 4) -> FlatParametrisation:
    """Derive the flat parametrisation of ``eom`` for the unactuated ``outputs``.

    Parameters
    ----------
    eom : EquationsOfMotion
    outputs : sequence of sympy.Symbol
        The unactuated coordinates (flat outputs).
    order : int
        Highest jet order supplied at run time (4 covers relative degree 4).

    Raises
    ------
    NotImplementedError
        If the model does not have the spring-coupled structure described in the module docstring.
    """
    model = eom.model
    q, dq = list(model.coordinates), list(model.velocities)
    outputs = list(outputs)
    b = eom.input_matrix()
    actuated_rows = [i for i in range(len(q)) if any(e != 0 for e in b.row(i))]
    unactuated_rows = [i for i in range(len(q)) if i not in actuated_rows]
    if set(q[i] for i in unactuated_rows) != set(outputs) or len(outputs) != len(unactuated_rows):
        raise NotImplementedError("the flat outputs must be exactly the unactuated coordinates")
    jets = tuple(jet_symbols(o, order + 1) for o in outputs)
    dd = {c: sp.Symbol(f"dd{c}", real=True) for c in q}
    subs = {}
    for o, jet in zip(outputs, jets):
        i = q.index(o)
        subs[q[i]], subs[dq[i]], subs[dd[q[i]]] = jet[0], jet[1], jet[2]
    residual = eom.residual([dd[c] for c in q]).subs(subs)
    inputs0 = {u: 0 for u in model.inputs}

    axes, act_syms = [], []
    for o in outputs:
        row = residual[q.index(o)]
        present = [j for j in actuated_rows if row.has(q[j]) or row.has(dq[j])]
        if any(row.has(dd[q[j]]) for j in actuated_rows):
            raise NotImplementedError(f"equation of {o} has inertial coupling to an actuated coordinate")
        if len(present) != 1:
            raise NotImplementedError(f"equation of {o} must contain exactly one actuated coordinate, "
                                      f"found {[str(q[j]) for j in present]}")
        j = present[0]
        qa, dqa = q[j], dq[j]
        c0, c1 = sp.diff(row, qa), sp.diff(row, dqa)
        if c0.has(qa, dqa) or c1.has(qa, dqa):
            raise NotImplementedError(f"equation of {o} is not linear in {qa}, {dqa}")
        rest = row.subs({qa: 0, dqa: 0})
        if sp.simplify(c1) == 0:
            pos = sp.expand(-rest / c0)
            vel = sp.expand(total_derivative(pos, jets))
            acc = sp.expand(total_derivative(vel, jets))
            axes.append(AxisParametrisation(o, qa, False, (pos, vel, acc)))
        else:
            alpha = sp.simplify(-c0 / c1)
            if any(alpha.has(s) for jet in jets for s in jet):
                raise NotImplementedError(f"zero dynamics of {o} is not linear time-invariant")
            v_aa = sp.diff(model.potential, qa, qa)
            lam = sp.simplify(-sp.diff(model.potential, qa, o) / v_aa) if v_aa != 0 else None
            if lam is None or lam.has(*q):
                raise NotImplementedError(f"no constant transmission ratio between {qa} and {o}")
            jet = jets[outputs.index(o)]
            beta = sp.expand(-rest / c1 + alpha * lam * jet[0] - lam * jet[1])
            dbeta = sp.expand(total_derivative(beta, jets))
            ddbeta = sp.expand(total_derivative(dbeta, jets))
            axes.append(AxisParametrisation(o, qa, True, (alpha, lam, beta, dbeta, ddbeta)))
        act_syms.append((qa, dqa, dd[qa]))

    rows = sp.Matrix([residual[i] for i in actuated_rows])
    b_a = sp.Matrix([list(b.row(i)) for i in actuated_rows])
    u = (b_a.inv() * rows.subs(inputs0)).applyfunc(sp.expand)
    if any(e.has(*model.inputs) for e in u):
        raise NotImplementedError("inputs must enter the actuated equations affinely")
    for expr in [*u, *(e for ax in axes for e in ax.expressions)]:
        if any(expr.has(jet[-1]) for jet in jets):
            raise ValueError(f"jet order {order} is too small for these outputs")
    jets = tuple(jet[:-1] for jet in jets)
    return FlatParametrisation(jets, tuple(axes), tuple(act_syms), tuple(u), tuple(model.parameters),
                               tuple(str(s) for s in model.inputs))


class CompiledFlatParametrisation:
    """Numeric flat parametrisation compiled from a bundle (:meth:`FlatParametrisation.to_bundle`).

    Parameters
    ----------
    bundle : dict
        Expression programs and metadata (as stored in the cache); a bundle that does not have
        that form raises :class:`~feeddrive.flatness.codegen.InvalidProgram`.
    """

    def __init__(self, bundle: dict):
        try:
            self.jet_arguments = tuple(bundle["jet_arguments"])
            self.actuated_arguments = tuple(bundle["actuated_arguments"])
            self.parameters = tuple(bundle["parameters"])
            self.input_names = tuple(bundle["inputs"])
            self.axes = tuple({"output": ax["output"], "actuated": ax["actuated"],
                               "damped": ax["damped"], "call": compile_program(ax["program"])}
                              for ax in bundle["axes"])
            self._inputs = compile_program(bundle["input_program"])
        except (KeyError, TypeError) as exc:
            raise InvalidProgram(f"flat parametrisation bundle lacks {exc}") from None
        names = (*self.jet_arguments, *self.actuated_arguments, *self.parameters, *self.input_names,
                 *(ax["output"] for ax in self.axes), *(ax["actuated"] for ax in self.axes))
        if not all(isinstance(n, str) for n in names) or \
                not all(isinstance(ax["damped"], bool) for ax in self.axes):
            raise InvalidProgram("flat parametrisation bundle: names must be strings, 'damped' booleans")

    def axis(self, ax: dict, jet_values, parameter_values):
        """Evaluate one axis' expressions (see :class:`AxisParametrisation`)."""
        return ax["call"](*jet_values, *parameter_values)

    def inputs(self, jet_values, actuated_values, parameter_values):
        """Inputs ``u`` (tuple, one array per input) from jets and actuated coordinates."""
        return self._inputs(*jet_values, *actuated_values, *parameter_values)
