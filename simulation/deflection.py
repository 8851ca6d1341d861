"""Structural feedforward: axis commands that put the workpiece centre point on its path.

The drives hold their measuring systems (the linear scales of Y, the rotary encoders of the
bridge) on the commanded path; the workpiece centre point (WCP) between them lags by the elastic
deflection of the structure under the inertial and damping loads of the motion. At frequencies
well below the first structural mode that deflection is quasi-static. With the measuring systems
following axis coordinates ``m = (Y, A)`` the WCP's global (y, z) position relative to its rest
at the pose is, to second order in frequency,

    wcp(s) = (J + s H_v + s^2 H_a) m(s),                                             (1)

``J`` (2 x 2; m/m and m/rad) the kinematic Jacobian of the WCP, ``H_v`` (m s per m or rad) the
deflection per unit axis velocity (the viscous guide and bearing forces passing through the
structure) and ``H_a`` (m s^2 per m or rad) per unit axis acceleration. They follow from the
linearised machine (mass, stiffness, damping, motor-torque input and sensor rows): the transfer
``T(s) = (C_q + s C_v)(K + s D + s^2 M)^-1 B S`` from the axis torques ``S`` (each Y drive on its
own, each A side's motors in equal share, as the torque equalisation of a main-sub pair does) to
the measuring systems and the WCP gives ``P(s) = T_wcp(s) T_meas(s)^+`` (the WCP per motion of
the measuring systems, whatever the torques that produce it; a pseudo-inverse, since on a rigid
part two measuring systems read the same coordinate); its unit Y and unit A motions are
``P(s) e_Y`` and ``P(s) e_A``. ``J``, ``H_v``, ``H_a`` are the coefficients of (1) fitted to ``P``
at two frequencies far below the first mode (:data:`FIT_FREQUENCIES_HZ`; the next term of the
series, ``s^3``/``s^4``, is below ``(f / f_1)^2`` of them, about 1e-5 relative for a first
structural mode near 100 Hz).

The compensation shifts the axis commands by ``delta`` so that ``J delta`` cancels the deflection
``d = H_v m' + H_a m''`` of the programmed motion: ``delta = -J^+ d`` with a regularised
inverse in coordinates where A is scaled by the WCP's radius about the axis (:data:`RIDGE`): both
axes move the WCP in y, only A moves it in z (tangentially), so where the WCP's radius vector is
nearly horizontal the z part cannot be removed and is only partly compensated. The second-order
effect of ``delta`` itself (its own acceleration, about 1e-3 of the programmed one) is neglected.

The coefficients are taken at poses along the programmed path (:func:`path_coefficients`): the
fast engine's identification of the flexible machine (pose-resolved over the A circle), or the
linearisation of a model at its start pose. ``delta`` is sampled on a grid of
:data:`SPLINE_STEP` and interpolated by a quintic spline, whose derivatives 1..4 give the speed
and torque feedforward of the shifted command.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["QuasiStatic", "quasi_static", "PathCoefficients", "path_coefficients", "deflection_offsets",
           "FIT_FREQUENCIES_HZ", "RIDGE", "SPLINE_STEP"]

#: Hz, the two frequencies the coefficients of eq. (1) are fitted at.
FIT_FREQUENCIES_HZ = (0.25, 0.5)
#: Regularisation of the inverse of ``J`` (scaled coordinates, dimensionless): a direction the
#: axes move the WCP in by less than ``RIDGE`` (times the radius) is compensated only partly.
RIDGE = 0.1
#: s, sample step of the offsets before their spline (the derivatives' accuracy: the offsets vary
#: on the time scale of the move, tenths of a second).
SPLINE_STEP = 5e-4
#: A step between the poses the coefficients are taken at along the path, rad.
POSE_STEP = math.radians(2.0)


@dataclass(frozen=True)
class QuasiStatic:
    """The coefficients of eq. (1) at one pose (global y, z of the WCP; columns Y, A).

    Attributes
    ----------
    a : float
        Bridge angle of the pose, rad.
    J : (2, 2) ndarray
        WCP per axis coordinate: m/m (column Y), m/rad (column A).
    H_v : (2, 2) ndarray
        WCP deflection per axis velocity, m per (m/s) or per (rad/s).
    H_a : (2, 2) ndarray
        WCP deflection per axis acceleration, m per (m/s^2) or per (rad/s^2).
    """
    a: float
    J: np.ndarray
    H_v: np.ndarray
    H_a: np.ndarray

    def gain(self) -> np.ndarray:
        """``G`` (2, 4): axis offsets (m, rad) per ``[Y'', A'', Y', A']`` (``delta = G s``)."""
        rho = float(np.hypot(*self.J[:, 1]))
        scale = np.diag([1.0, rho if rho > 0 else 1.0])
        Js = self.J @ np.linalg.inv(scale)
        inv = np.linalg.solve(Js.T @ Js + RIDGE ** 2 * np.eye(2), Js.T)
        return -np.linalg.inv(scale) @ inv @ np.hstack([self.H_a, self.H_v])


def _axis_patterns(inputs, outputs, machine):
    """Torque patterns ``S`` (inputs x sides) and the rows of the measuring systems per side, and
    the unit Y and unit A motion of those sides."""
    drives = machine.drives
    y_drives = list(machine.axis_drives("Y"))
    sides = sorted({drives[n].location for n in machine.axis_drives("A")})
    cols, meas, e_y, e_a = [], [], [], []
    for n in y_drives:
        s = np.zeros(len(inputs))
        s[inputs.index(n)] = 1.0
        cols.append(s)
        meas.append(outputs.index(f"scale:{n}"))
        e_y.append(1.0)
        e_a.append(0.0)
    for side in sides:
        names = [n for n in machine.axis_drives("A") if drives[n].location == side]
        s = np.zeros(len(inputs))
        for n in names:
            s[inputs.index(n)] = 1.0 / len(names)
        cols.append(s)
        meas.append(outputs.index(f"encoder:{side}"))
        e_y.append(0.0)
        e_a.append(1.0)
    return np.column_stack(cols), meas, np.column_stack([e_y, e_a])


def quasi_static(M, K, D, B, C_q, C_v, inputs, outputs, machine, a: float = 0.0) -> QuasiStatic:
    """The coefficients of eq. (1) of a linearised machine.

    Parameters
    ----------
    M, K, D : (n, n) ndarray
        Mass, tangent stiffness and damping in any coordinates of the machine at rest at a pose.
    B : (n, m) ndarray
        Motor-torque input (N m per drive, ``inputs`` order).
    C_q, C_v : (p, n) ndarray
        Sensor rows on the coordinates and their rates (``outputs`` order; ``scale:<Y drive>``,
        ``encoder:<side>``, ``wcp:y``, ``wcp:z`` needed).
    inputs, outputs : sequence of str
    machine : feeddrive.Machine
        For the drives of each axis and their sides.
    a : float
        The pose's bridge angle, rad (recorded only).
    """
    inputs, outputs = list(inputs), list(outputs)
    S, meas, E = _axis_patterns(inputs, outputs, machine)
    wcp = [outputs.index("wcp:y"), outputs.index("wcp:z")]
    BS = B @ S
    P = []
    for f in FIT_FREQUENCIES_HZ:
        s = 2j * math.pi * f
        X = np.linalg.solve(K + s * D + s * s * M, BS)
        T = (C_q + s * C_v) @ X
        # least squares: on a rigid part two measuring systems read the same coordinate (equal
        # rows); the motion E is consistent with them, so the solution is exact
        P.append(T[wcp] @ np.linalg.lstsq(T[meas], E, rcond=None)[0])
    w1, w2 = (2.0 * math.pi * f for f in FIT_FREQUENCIES_HZ)
    R1, R2 = P[0].real, P[1].real
    H_a = (R1 - R2) / (w2 ** 2 - w1 ** 2)
    J = R1 + w1 ** 2 * H_a
    I1, I2 = P[0].imag / w1, P[1].imag / w2
    H_v = (w2 ** 2 * I1 - w1 ** 2 * I2) / (w2 ** 2 - w1 ** 2)
    return QuasiStatic(float(a), J, H_v, H_a)


@dataclass(frozen=True)
class PathCoefficients:
    """The offset gains ``G`` (:meth:`QuasiStatic.gain`) at bridge angles ``a`` along a path.

    Attributes
    ----------
    a : (k,) ndarray
        Bridge angles, rad, ascending.
    G : (k, 2, 4) ndarray
        Gains at those angles.
    source : str
        Where the linearisations came from.
    points : tuple of QuasiStatic
    """
    a: np.ndarray
    G: np.ndarray
    source: str
    points: tuple

    def at(self, a) -> np.ndarray:
        """``G`` at angles ``a`` (n,), (n, 2, 4): cubic spline over the poses (constant outside)."""
        a = np.clip(np.asarray(a, float), self.a[0], self.a[-1])
        if len(self.a) == 1:
            return np.broadcast_to(self.G[0], (a.size, 2, 4)).copy()
        if len(self.a) < 4:
            return np.stack([np.stack([np.interp(a, self.a, self.G[:, i, j]) for j in range(4)], axis=-1)
                             for i in range(2)], axis=1)
        from scipy.interpolate import CubicSpline

        return CubicSpline(self.a, self.G, axis=0)(a)


def _fast_matrices(fm, a: float):
    """M, K, D, B, C_q, C_v of the fast engine's identification at bridge angle ``a`` (rad)."""
    from .fast_engine import _eval

    M, K, D, B = fm._matrices(a)
    return M, K, D, B, _eval(fm.coef["C_q"], a), _eval(fm.coef["C_v"], a)


def path_coefficients(model, a_move, *, fast_settings=None) -> PathCoefficients:
    """The offset gains along an A move ``a_move = (start, end)`` (rad) for ``model``.

    A flexible model: the fast engine's identification of the machine (every
    :data:`POSE_STEP` of the path, both ends included; the identification is cached on disk and
    shared with the engine). Otherwise the linearisation of ``model`` at its start pose
    (:func:`feeddrive.mbs_models.linearize.linearize`), one set for the whole path.
    """
    machine = model.machine
    lo, hi = sorted(float(v) for v in a_move)
    if getattr(model, "variant", None) == "flexible":
        from .engines import fast_machine_of

        fm = fast_machine_of(model, fast_settings)
        n = max(2, int(math.ceil((hi - lo) / POSE_STEP)) + 1) if hi > lo else 1
        angles = np.linspace(lo, hi, n)
        pts = tuple(quasi_static(*_fast_matrices(fm, a), fm.inputs, fm.outputs, machine, a) for a in angles)
        source = "fast-engine identification of the flexible machine"
    else:
        from ..mbs_models.linearize import linearize

        lin = linearize(model)
        pts = (quasi_static(lin.M, lin.K, lin.D, lin.B, lin.C_q, lin.C_v, lin.inputs, lin.outputs, machine,
                            model.pose.a),)
        angles = np.array([model.pose.a])
        source = f"linearisation of the {model.variant} model at {model.pose.label()}"
    return PathCoefficients(np.asarray(angles, float), np.stack([p.gain() for p in pts]), source, pts)


def deflection_offsets(coeffs: PathCoefficients, t, traj_y, traj_a) -> tuple[np.ndarray, np.ndarray]:
    """Axis command offsets and their derivatives 0..4 on the grid ``t``.

    Parameters
    ----------
    coeffs : PathCoefficients
    t : (N,) ndarray
        Time grid, s, ascending.
    traj_y, traj_a : (>= 3, N) ndarray
        Programmed positions and derivatives (rows 0, 1, 2 used) of Y (m) and A (rad).

    Returns
    -------
    dY, dA : (5, N) ndarray
        Offsets of the Y (m) and A (rad) commands and their derivatives 1..4 (per s^k).
    """
    from scipy.interpolate import make_interp_spline

    t = np.asarray(t, float)
    n = max(8, int(math.ceil((t[-1] - t[0]) / SPLINE_STEP)) + 1)
    tc = np.linspace(t[0], t[-1], n)
    rows = [np.interp(tc, t, r) for r in (traj_y[2], traj_a[2], traj_y[1], traj_a[1])]
    a = np.interp(tc, t, traj_a[0])
    d = np.einsum("nij,jn->in", coeffs.at(a), np.vstack(rows))
    out = []
    for k in range(2):
        spl = make_interp_spline(tc, d[k], k=5)
        out.append(np.vstack([spl(t, nu) for nu in range(5)]))
    return out[0], out[1]
