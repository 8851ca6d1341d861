"""Named solver configurations of :func:`feeddrive.simulation.exudyn_engine.simulate`.

``simulate(model, t_end, ..., solver=NAME)`` with NAME one of :data:`SOLVERS`:

* ``"default"`` -- the settings :func:`~feeddrive.simulation.exudyn_engine.dynamic_settings` has
  always used: generalized-alpha, modified Newton (Jacobian kept while it converges), Newton
  tolerances 1e-8, discontinuous iterations as Exudyn's default.
* ``"fast"`` -- the same integrator and physics; Newton tolerances 1e-6 (relative and absolute;
  measured on the flexible machine: the results move by ~1e-8 of their values, the iterations per
  step drop from ~2.9 to ~2.7 and the Jacobian updates from 3 to 1 per 50 steps), the Jacobian
  reused over steps; meant for mechanics steps of several current cycles with the ``"inertia"``
  predictor of the coupling (:mod:`feeddrive.control.substep`). Set ``sys.exudynFast = True``
  before importing exudyn for its C++ core without range checks (about 2x).
* ``"lean"`` -- the default of :func:`~feeddrive.simulation.exudyn_engine.simulate`: ``"fast"``
  with the relative Newton tolerance :func:`lean_tolerance` (1e-4 at one current cycle per step,
  falling with the cube of the step: faster than the second-order time-discretisation error, so
  that sub-stepped runs converge to the solution of the mechanics at second order), and the
  modified-Newton Jacobian renewed every :data:`LEAN_JACOBIAN_PERIOD` of simulated time (by the
  pre-step function; during a move the Jacobian of the flexible machine goes stale within a few
  steps: with a fresh one a step takes one iteration). Measured on the flexible machine, first
  0.3 s of the default positioning moves, one current cycle per step: 1.7 instead of 3.2
  (``"fast"``) Newton iterations per step, following errors within 0.007 % (Y) / 0.04 % (A) of
  their peak of ``"default"``'s (tolerance 1e-8; at 1e-5: 2.1 iterations, 0.001 % / 0.002 %); the
  time discretisation there: 0.02 % / 0.1 %.
* ``"reference"`` -- the straightforward configuration the fast ones are checked against: full
  Newton (Jacobian in every iteration), numerical ODE2 Jacobians
  (``newton.numericalDifferentiation.forODE2 = True``), tolerances 1e-8; used with the mechanics
  step equal to the current cycle.

Independently of the configuration, :func:`deactivate_idle_connectors` switches off, for the
duration of a run, connectors that exert nothing (zero stiffness and damping: the A motor
encoders outside the static solve); their sensors still read the same values (measured: equal to
the last digit), each saves about 60-80 us per residual on a modal-body marker.
"""
from __future__ import annotations

import exudyn as exu

__all__ = ["SOLVERS", "LEAN_JACOBIAN_PERIOD", "LEAN_TOLERANCE", "apply_solver", "lean_tolerance", "jacobian_period",
           "request_jacobian_update", "deactivate_idle_connectors", "restore_connectors"]

SOLVERS = ("default", "fast", "reference", "lean")
#: s of simulated time between two Jacobian updates of solver "lean" (measured on the flexible
#: machine: every 8 steps costs more in Jacobians than it saves in iterations, every 32 is ~10 %
#: cheaper than none)
LEAN_JACOBIAN_PERIOD = 2.0e-3
#: relative Newton tolerance of solver "lean" at one current cycle per step (see lean_tolerance)
LEAN_TOLERANCE = 1.0e-4


def apply_solver(ss: "exu.SimulationSettings", name: str) -> "exu.SimulationSettings":
    """Modify the settings ``ss`` (from ``dynamic_settings``) in place for configuration ``name``."""
    if name not in SOLVERS:
        raise ValueError(f"solver: expected one of {', '.join(SOLVERS)}, got {name!r}")
    nt = ss.timeIntegration.newton
    if name in ("fast", "lean"):
        if name == "fast":
            nt.useModifiedNewton = True  # "lean" keeps the caller's choice (modified by default)
        nt.modifiedNewtonJacUpdatePerStep = False
        nt.relativeTolerance = 1e-6
        nt.absoluteTolerance = 1e-6
        ss.timeIntegration.adaptiveStep = False
        if name == "lean":
            nt.relativeTolerance = LEAN_TOLERANCE  # simulate scales it with the step (lean_tolerance)
    elif name == "reference":
        nt.useModifiedNewton = False
        nt.numericalDifferentiation.forODE2 = True
        nt.relativeTolerance = 1e-8
        nt.absoluteTolerance = 1e-8
        ss.timeIntegration.adaptiveStep = False
    return ss


def lean_tolerance(step: float, cycle: float) -> float:
    """Relative Newton tolerance of ``"lean"`` at solver step ``step`` (s) for the current cycle
    ``cycle`` (s): ``LEAN_TOLERANCE min(1, (step / cycle)^3)``."""
    return LEAN_TOLERANCE * min(1.0, (float(step) / float(cycle)) ** 3)


def jacobian_period(name: str, step: float) -> int:
    """Solver steps between two requested Jacobian updates of configuration ``name`` (0: none)."""
    if name != "lean":
        return 0
    return max(1, int(round(LEAN_JACOBIAN_PERIOD / float(step))))


def request_jacobian_update(mbs) -> None:
    """Ask the running dynamic solver of ``mbs`` for a new Jacobian at its next step (from a
    pre-step function; ``SolveDynamic`` keeps the solver in ``mbs.sys``). Nothing while no solver
    runs."""
    solver = mbs.sys.get("dynamicSolver") if hasattr(mbs, "sys") else None
    if solver is not None:
        solver.conv.jacobianUpdateRequested = True


def deactivate_idle_connectors(model) -> list:
    """Switch off the drives' encoder connectors that have zero stiffness and damping; returns them."""
    mbs = model.mbs
    off = []
    for d in model.drives.values():
        enc = getattr(d, "encoder", None)
        if enc is None:
            continue
        p = mbs.GetObject(enc)
        if p.get("activeConnector", True) and float(p["stiffness"]) == 0.0 and float(p["damping"]) == 0.0:
            mbs.SetObjectParameter(enc, "activeConnector", False)
            off.append(enc)
    return off


def restore_connectors(model, connectors) -> None:
    """Undo :func:`deactivate_idle_connectors`."""
    for c in connectors:
        model.mbs.SetObjectParameter(c, "activeConnector", True)
