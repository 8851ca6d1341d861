"""Static deflection of the workpiece centre point along a move: the machine at rest at each pose.

The deviation of the workpiece centre point (WCP) from its nominal path has a *static* part --
the machine at rest at a pose sags differently from the machine at rest at the start pose
(gravity of the eccentric bridge turns with A; slide and bridge deform under it; the screw
stiffness follows Y) -- and a *dynamic* part, what the motion adds. A move whose static part is
large can have a small dynamic part and the other way round; only the dynamic part is what a
feedforward can change.

:func:`static_path` evaluates the machine at rest (static equilibrium, the direct measuring
systems reading the pose) on a tensor grid of poses spanning the move -- up to ``n_y`` values of Y
and ``n_a`` of A (fewer on a short travel), one where an axis does not move -- with the engine's own mechanics: for
``engine="fast"`` the identified equilibrium of :class:`feeddrive.simulation.fast.engine.
FastMachine` (the state the fast engine starts from, at that pose), else the Exudyn model built
and brought to rest at each pose (:func:`feeddrive.mbs_models.assembly.build_machine`). The
static WCP deviation at a pose is the WCP at rest there minus the nominal point: the WCP at rest
at the start carried by the planned Y travel and A rotation about the start's axis centre.
:meth:`StaticPath.deviation` interpolates it (bicubic in A and Y where there are four nodes or
more, else of the order the nodes allow) at the poses of a trajectory.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["StaticPath", "static_path"]


@dataclass(frozen=True, eq=False)
class StaticPath:
    """Static WCP deviation on a grid of poses.

    Attributes
    ----------
    y_nodes : (n_y,) ndarray
        Y of the grid, m (increasing; one value where Y does not move).
    a_nodes : (n_a,) ndarray
        A of the grid, rad (increasing; one value where A does not move).
    deviation_nodes : (n_y, n_a, 2) ndarray
        WCP at rest minus the nominal point, global y and z, m (zero at the start pose).
    """
    y_nodes: np.ndarray
    a_nodes: np.ndarray
    deviation_nodes: np.ndarray

    def deviation(self, y, a) -> np.ndarray:
        """Static WCP deviation (global y, z; m) at the poses ``(y, a)`` (m, rad), shape ``(n, 2)``."""
        from scipy.interpolate import RectBivariateSpline

        y, a = np.broadcast_arrays(np.asarray(y, float), np.asarray(a, float))
        yn, an, d = self.y_nodes, self.a_nodes, self.deviation_nodes
        out = np.empty(y.shape + (2,))
        for k in range(2):
            if yn.size == 1 and an.size == 1:
                out[..., k] = d[0, 0, k]
            elif yn.size == 1:
                out[..., k] = _spline_1d(an, d[0, :, k])(a)
            elif an.size == 1:
                out[..., k] = _spline_1d(yn, d[:, 0, k])(y)
            else:
                sp = RectBivariateSpline(yn, an, d[:, :, k], kx=min(3, yn.size - 1), ky=min(3, an.size - 1))
                out[..., k] = sp.ev(y, a)
        return out


def _spline_1d(x, v):
    from scipy.interpolate import make_interp_spline

    return make_interp_spline(x, v, k=min(3, x.size - 1))


#: the widest spacing of the grid's nodes: Y (m) and A (rad); a shorter travel takes fewer nodes
Y_SPACING = 0.025
A_SPACING = math.radians(2.5)


def _nodes(move, n, spacing, fewest) -> np.ndarray:
    """At most ``n`` nodes over ``move``, as few as keep them ``spacing`` apart, at least ``fewest``."""
    lo, hi = sorted(map(float, move))
    if lo == hi:
        return np.array([lo])
    return np.linspace(lo, hi, min(n, max(fewest, 1 + math.ceil((hi - lo) / spacing - 1e-9))))


def static_path(machine, model, y_move, a_move, *, engine: str = "exudyn", n_y: int = 3, n_a: int = 7,
                simulation=None) -> StaticPath:
    """The static WCP deviation over the poses of a move (module docstring).

    Parameters
    ----------
    machine : feeddrive.Machine
    model : feeddrive.mbs_models.assembly.MachineModel
        The model of the runs, built at the start pose ``(y_move[0], a_move[0])``: its kind,
        dead-band setting and rest axis centre are used (not its present state).
    y_move : (float, float)
        Y start and end, m.
    a_move : (float, float)
        A start and end, rad.
    engine : str
        ``"fast"``: the fast engine's identified equilibria; any other: Exudyn static solutions.
    n_y, n_a : int
        The most grid nodes over the Y and A travel (where the axis moves), >= 2; a short travel
        takes as few as keep them :data:`Y_SPACING` (25 mm, the spacing of the screws' sampled
        stiffness law) and :data:`A_SPACING` (2.5 deg) apart, at least 2 in Y and 3 in A (the
        static deviation curves with A: on moves of 0.5 to 5 deg a straight line between two
        nodes misses it by 0.1 to 3 % of its value, a parabola through three by at most 4e-4;
        tests/test_fast_rest_model.py).
    simulation : mapping, optional
        The engine options of the runs (``fast_settings`` for the fast engine).

    Returns
    -------
    StaticPath
    """
    from ..mbs_models.assembly import build_machine
    from ..config.pose import Pose

    for name, n in (("n_y", n_y), ("n_a", n_a)):
        if isinstance(n, bool) or not isinstance(n, int) or n < 2:
            raise ValueError(f"static_path: {name}: expected a whole number >= 2, got {n!r}")
    y0, a0 = float(y_move[0]), float(a_move[0])
    yn, an = _nodes(y_move, n_y, Y_SPACING, 2), _nodes(a_move, n_a, A_SPACING, min(3, n_a))
    wcp = np.empty((yn.size, an.size, 2))
    if engine == "fast":
        from .engines import fast_machine_of

        fm = fast_machine_of(model, dict(simulation or {}).get("fast_settings"))   # as the runs take it
        backlash = model.backlash

        def rest(pose):
            sig = fm._signals(fm.start_state(pose, backlash)[None, :], pose)
            return np.array([sig["wcp:y"][0], sig["wcp:z"][0]])

    else:
        def rest(pose):             # a model of its own at every pose: ``model`` may have run already
            mod = build_machine(machine, pose, model=model.model, backlash=model.backlash)
            v = mod.sensor_values(["wcp:y", "wcp:z"])
            return np.array([v["wcp:y"], v["wcp:z"]])

    start = rest(Pose.from_radians(y0, a0))
    # the centre of the nominal path as the runs take it (:func:`feeddrive.simulation.moves.simulate_move`)
    centre = getattr(model, "rest_axis_centre", None)
    c_y, c_z = (y0, 0.0) if centre is None else map(float, centre)
    r_y, r_z = start[0] - c_y, start[1] - c_z
    for i, y in enumerate(yn):
        for j, a in enumerate(an):
            da = a - a0
            nominal = np.array([c_y + (y - y0) + math.cos(da) * r_y - math.sin(da) * r_z,
                                c_z + math.sin(da) * r_y + math.cos(da) * r_z])
            wcp[i, j] = rest(Pose.from_radians(float(y), float(a))) - nominal
    return StaticPath(yn, an, wcp)
