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
fast engine's identification of the flexible machine (pose-resolved over the A circle, and over
the Y of the move: the screws' stiffness follows the nut, and with it the drives' deflection),
or the linearisation of a model at its start pose. The derivatives of ``delta`` (the speed and
torque feedforward of the shifted command) follow by the product and chain rules from the
trajectory's derivatives up to order 6 and those of the coefficients over A and Y.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["QuasiStatic", "quasi_static", "PathCoefficients", "path_coefficients", "deflection_offsets",
           "inverse_series", "lumped_inverse_series", "feedforward_correction", "SERIES_FREQUENCIES_HZ",
           "FIT_FREQUENCIES_HZ", "RIDGE", "POSE_STEP", "Y_NODES"]

#: Hz, the two frequencies the coefficients of eq. (1) are fitted at.
FIT_FREQUENCIES_HZ = (0.25, 0.5)
#: Regularisation of the inverse of ``J`` (scaled coordinates, dimensionless): a direction the
#: axes move the WCP in by less than ``RIDGE`` (times the radius) is compensated only partly.
RIDGE = 0.1
#: A step between the poses the coefficients are taken at along the path, rad.
POSE_STEP = math.radians(2.0)
#: Nut positions the coefficients are taken at over a move of Y (its ends and middle: the
#: quadratic through them follows the screws' stiffness law, which is smooth over the travel).
Y_NODES = 3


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


def _measured_motion_response(M, K, D, BS, C_q, C_v, meas, E, f: float):
    """At ``f`` (Hz): the sensors' response ``T`` (outputs x sides) to the side torques ``BS``, and
    the side torques ``u`` (sides x 2) that move the measuring systems (rows ``meas``) as the unit
    motions ``E``."""
    s = 2j * math.pi * f
    T = (C_q + s * C_v) @ np.linalg.solve(K + s * D + s * s * M, BS)
    # least squares: on a rigid part two measuring systems read the same coordinate (equal
    # rows); the motion E is consistent with them, so the solution is exact
    return T, np.linalg.lstsq(T[meas], E, rcond=None)[0]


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
        T, u = _measured_motion_response(M, K, D, BS, C_q, C_v, meas, E, f)
        P.append(T[wcp] @ u)
    w1, w2 = (2.0 * math.pi * f for f in FIT_FREQUENCIES_HZ)
    R1, R2 = P[0].real, P[1].real
    H_a = (R1 - R2) / (w2 ** 2 - w1 ** 2)
    J = R1 + w1 ** 2 * H_a
    I1, I2 = P[0].imag / w1, P[1].imag / w2
    H_v = (w2 ** 2 * I1 - w1 ** 2 * I2) / (w2 ** 2 - w1 ** 2)
    return QuasiStatic(float(a), J, H_v, H_a)


def _spline_derivatives(nodes, table, a, order: int) -> np.ndarray:
    """``d^j T / dA^j`` of a table ``T`` over the angles ``nodes`` at ``a`` (n,), j = 0..order,
    (order + 1, n, ...): the cubic spline over the nodes (at most three: linear; one: constant),
    constant outside the nodes' range (its derivatives zero there)."""
    a = np.asarray(a, float)
    out = np.zeros((order + 1, a.size) + table.shape[1:])
    ac = np.clip(a, nodes[0], nodes[-1])
    if len(nodes) == 1:
        out[0] = table[0]
        return out
    inside = ((a >= nodes[0]) & (a <= nodes[-1])).reshape((-1,) + (1,) * (table.ndim - 1))
    if len(nodes) < 4:
        flat = table.reshape(len(nodes), -1)
        out[0] = np.stack([np.interp(ac, nodes, flat[:, j]) for j in range(flat.shape[1])],
                          axis=-1).reshape((a.size,) + table.shape[1:])
        if order >= 1:
            i = np.clip(np.searchsorted(nodes, ac, side="right") - 1, 0, len(nodes) - 2)
            dn = (nodes[i + 1] - nodes[i]).reshape((-1,) + (1,) * (table.ndim - 1))
            out[1] = np.where(inside, (table[i + 1] - table[i]) / dn, 0.0)
        return out
    from scipy.interpolate import CubicSpline

    spl = CubicSpline(nodes, table, axis=0)
    out[0] = spl(ac)
    for j in range(1, order + 1):
        out[j] = np.where(inside, spl(ac, j), 0.0)
    return out


def _leibniz(f, g, order: int) -> list:
    """The time derivatives 0..order of a product from those of its factors (lists, broadcastable)."""
    return [sum(math.comb(n, j) * f[j] * g[n - j] for j in range(n + 1)) for n in range(order + 1)]


@dataclass(frozen=True)
class PathCoefficients:
    """The offset gains ``G`` (:meth:`QuasiStatic.gain`) at bridge angles ``a`` along a path, and at
    nut positions ``y`` where the machine changes with Y.

    Over A the tables are cubic splines through the angles, over Y the polynomial through the
    nut positions (degree ``len(y) - 1``); both constant outside their nodes.

    Attributes
    ----------
    a : (k,) ndarray
        Bridge angles, rad, ascending.
    G : (k, 2, 4) ndarray, or (n_y, k, 2, 4) with ``y``
        Gains at those angles (and nut positions).
    source : str
        Where the linearisations came from.
    points : tuple of QuasiStatic
        Per node (Y-major with ``y``).
    dT, dR : (k, 4, 2, 2) and (k, 3, 2, 2) ndarray or None; with ``y`` a leading axis (n_y, ...)
        With a lumped model given: the flexible model's inverse series less the lumped model's
        (:func:`inverse_series`, :func:`lumped_inverse_series`), orders 1..4 of the axis torques
        (N m per m or rad s^-k) and 1..3 of the motor angles (rad per m or rad s^-k).
    y : (n_y,) ndarray or None
        Nut positions, m, ascending; None: the tables do not depend on Y.
    """
    a: np.ndarray
    G: np.ndarray
    source: str
    points: tuple
    dT: np.ndarray | None = None
    dR: np.ndarray | None = None
    y: np.ndarray | None = None

    def _y_series(self, table) -> tuple[float, np.ndarray]:
        """The centre ``y_c`` and the coefficients (n_y, k, ...) of ``table`` (n_y, k, ...) in
        powers of ``Y - y_c`` (the polynomial through the nut positions)."""
        yc = float(np.mean(self.y))
        V = np.vander(self.y - yc, len(self.y), increasing=True)
        flat = table.reshape(len(self.y), -1)
        return yc, np.linalg.solve(V, flat).reshape(table.shape)

    def _powers(self, y, order: int) -> list:
        """``(Y - y_c)^p`` and their time derivatives 0..order (lists over p of lists over the
        order, (N,) each) from ``y`` (order + 1, N) the nut position and its derivatives (held
        constant outside the nodes)."""
        yc = float(np.mean(self.y))
        y = np.asarray(y, float)
        inside = (y[0] >= self.y[0]) & (y[0] <= self.y[-1])
        u = [np.clip(y[0], self.y[0], self.y[-1]) - yc] + [np.where(inside, y[n], 0.0) for n in range(1, order + 1)]
        one = [np.ones_like(u[0])] + [np.zeros_like(u[0])] * order
        pw = [one]
        for _ in range(1, len(self.y)):
            pw.append(_leibniz(pw[-1], u, order))
        return pw

    def _interp(self, table, a, y=None) -> np.ndarray:
        """``table`` at angles ``a`` (n,) (and nut positions ``y`` (n,) where it depends on Y)."""
        a = np.asarray(a, float).ravel()
        if self.y is None:
            return _spline_derivatives(self.a, table, a, 0)[0]
        if y is None:
            raise ValueError("PathCoefficients: the tables depend on Y: give the nut positions")
        _, C = self._y_series(table)
        pw = self._powers(np.asarray(y, float).reshape(1, -1), 0)
        ex = (-1,) + (1,) * (table.ndim - 2)
        return sum(pw[p][0].reshape(ex) * _spline_derivatives(self.a, C[p], a, 0)[0] for p in range(len(self.y)))

    def at(self, a, y=None) -> np.ndarray:
        """``G`` at angles ``a`` (n,) (and nut positions ``y`` (n,)), (n, 2, 4)."""
        return self._interp(self.G, a, y)

    def derivatives(self, a, order: int) -> np.ndarray:
        """``d^j G / dA^j`` at angles ``a`` (n,), j = 0..order, (order + 1, n, 2, 4): of the cubic
        spline over the poses (at most three poses: linear; one: constant; zero outside the poses'
        range). Tables that do not depend on Y only (:meth:`along` for any)."""
        if self.y is not None:
            raise ValueError("PathCoefficients.derivatives: the tables depend on Y: use along()")
        return _spline_derivatives(self.a, self.G, a, order)

    def along(self, traj_y, traj_a, order: int) -> list:
        """``d^n/dt^n G(Y(t), A(t))``, n = 0..order, along a trajectory (lists of (N, 2, 4)) from the
        rows 0..order of ``traj_y`` (m) and ``traj_a`` (rad): Faa di Bruno over A (up to the fourth
        derivative), Leibniz over the powers of Y."""
        return self._along(self.G, traj_y, traj_a, order)

    def _along(self, table, traj_y, traj_a, order: int) -> list:
        """:meth:`along` of any of the tables (``G``, ``dT``, ``dR``)."""
        if order > 4:
            raise ValueError(f"PathCoefficients.along: order {order} > 4")
        traj_a = np.asarray(traj_a, float)
        N = traj_a.shape[1]
        tables = [table] if self.y is None else list(self._y_series(table)[1])
        rest = tables[0].shape[1:]
        ex = (N,) + (1,) * len(rest)
        pw = [[np.ones(N)] + [np.zeros(N)] * order] if self.y is None \
            else self._powers(np.asarray(traj_y, float)[:order + 1], order)
        a1, a2, a3, a4 = (traj_a[k].reshape(ex) if k <= order else 0.0 for k in (1, 2, 3, 4))
        out = [np.zeros((N,) + rest) for _ in range(order + 1)]
        for p, tab in enumerate(tables):
            g = _spline_derivatives(self.a, tab, traj_a[0], order)
            gt = [g[0]]   # d^j/dt^j T_p(A(t)) by Faa di Bruno
            if order >= 1:
                gt.append(g[1] * a1)
            if order >= 2:
                gt.append(g[2] * a1 ** 2 + g[1] * a2)
            if order >= 3:
                gt.append(g[3] * a1 ** 3 + g[2] * 3 * a1 * a2 + g[1] * a3)
            if order >= 4:
                gt.append(g[4] * a1 ** 4 + g[3] * 6 * a1 ** 2 * a2 + g[2] * (3 * a2 ** 2 + 4 * a1 * a3) + g[1] * a4)
            up = [v.reshape(ex) for v in pw[p]]
            for n, v in enumerate(_leibniz(up, gt, order)):
                out[n] += v
        return out


def path_coefficients(model, a_move, *, y_move=None, fast_settings=None, lumped=None) -> PathCoefficients:
    """The offset gains along a move ``a_move = (start, end)`` of A (rad) and ``y_move`` of Y (m) for ``model``.

    A flexible model (or a start of the fast engine, :class:`feeddrive.simulation.fast.engine.FastStart`):
    the fast engine's identification of the machine (every :data:`POSE_STEP` of the A path, both
    ends included; the identification is cached on disk and shared with the engine); with
    ``y_move`` at :data:`Y_NODES` nut positions over the Y path too, with the screws' stiffness
    there (:meth:`~feeddrive.simulation.fast.engine.FastMachine.linearization`); without, at the
    identification's Y. Otherwise the linearisation of ``model`` at its start pose
    (:func:`feeddrive.mbs_models.linearize.linearize`), one set for the whole path.
    """
    fm = getattr(model, "fast", None)   # a start of the fast engine carries its identification
    machine = fm.machine if fm is not None else model.machine
    lo, hi = sorted(float(v) for v in a_move)
    ys = None
    if fm is not None or getattr(model, "model", None) == "flexible":
        from .engines import fast_machine_of

        fm = fm if fm is not None else fast_machine_of(model, fast_settings)
        n = max(2, int(math.ceil((hi - lo) / POSE_STEP)) + 1) if hi > lo else 1
        angles = np.linspace(lo, hi, n)
        if y_move is not None:
            y_lo, y_hi = sorted(float(v) for v in y_move)
            ys = np.linspace(y_lo, y_hi, Y_NODES) if y_hi > y_lo else np.array([y_lo])
        mats = [(fm.linearization(a, None if ys is None else y), fm.inputs, fm.outputs)
                for y in ([None] if ys is None else ys) for a in angles]
        source = "fast-engine identification of the flexible machine"
    else:
        from ..mbs_models.linearize import linearize

        lin = linearize(model)
        mats = [((lin.M, lin.K, lin.D, lin.B, lin.C_q, lin.C_v), lin.inputs, lin.outputs)]
        angles = np.array([model.pose.a])
        source = f"linearisation of the {model.model} model at {model.pose.label()}"
    a_of = np.tile(angles, 1 if ys is None else len(ys))
    pts = tuple(quasi_static(*m, i, o, machine, a) for (m, i, o), a in zip(mats, a_of))
    shape = (len(angles),) if ys is None else (len(ys), len(angles))
    dT = dR = None
    if lumped is not None:
        dT, dR = [], []
        for (m, i, o), a in zip(mats, a_of):
            T, R = inverse_series(*m, i, o, machine)
            Tl, Rl = lumped_inverse_series(lumped, a)
            dT.append((T - Tl)[1:5])
            dR.append((R - Rl)[1:4])
        dT, dR = np.stack(dT).reshape(shape + (4, 2, 2)), np.stack(dR).reshape(shape + (3, 2, 2))
    G = np.stack([p.gain() for p in pts]).reshape(shape + (2, 4))
    return PathCoefficients(np.asarray(angles, float), G, source, pts, dT, dR, ys)


def feedforward_correction(coeffs: PathCoefficients, t, traj_y, traj_a) -> dict[str, np.ndarray]:
    """What the flexible model needs beyond the lumped exact feedforward, on the grid ``t``.

    ``M_Y``, ``M_A``: total motor torque per axis (N m), ``sum_k dT_k x^(k)``, k = 1..4;
    ``phi_Y``, ``phi_A`` (rad) and ``dphi_Y``, ``dphi_A`` (rad/s): mean motor angle and its rate,
    ``sum_k dR_k x^(k)`` (k = 1..3) and its time derivative ``sum_k (dR_k x^(k+1) + dR_k' x^(k))``
    (``dR_k'`` the coefficients' change along the path, over A and Y: the screws' compliance
    changes with the nut, which on the rate is of the order of the first term); ``x = (Y, A)``
    the commanded motion (rows 0..4 of ``traj_y``, ``traj_a``), the coefficients at the commanded
    A (and Y) of each sample.
    """
    if coeffs.dT is None:
        raise ValueError("feedforward_correction: the path coefficients were computed without a lumped model")
    x = np.stack([np.asarray(traj_y, float)[:5], np.asarray(traj_a, float)[:5]], axis=1)   # (5, 2, N)
    dT = coeffs._along(coeffs.dT, traj_y, traj_a, 0)[0]                                     # (N, 4, 2, 2)
    dR, dR_t = coeffs._along(coeffs.dR, traj_y, traj_a, 1)                                  # (N, 3, 2, 2)
    M = np.einsum("nkij,kjn->in", dT, x[1:5])
    phi = np.einsum("nkij,kjn->in", dR, x[1:4])
    dphi = np.einsum("nkij,kjn->in", dR, x[2:5]) + np.einsum("nkij,kjn->in", dR_t, x[1:4])
    return {"M_Y": M[0], "M_A": M[1], "phi_Y": phi[0], "phi_A": phi[1], "dphi_Y": dphi[0], "dphi_A": dphi[1]}


def deflection_offsets(coeffs: PathCoefficients, t, traj_y, traj_a) -> tuple[np.ndarray, np.ndarray]:
    """Axis command offsets and their derivatives 0..4 on the grid ``t``.

    ``delta = G(Y, A) s`` with ``s = [Y'', A'', Y', A']``; its derivatives by the product and chain
    rules, exactly: the trajectory's rows up to order 6 and the derivatives of ``G`` along the
    path (:meth:`PathCoefficients.along`).

    Parameters
    ----------
    coeffs : PathCoefficients
    t : (N,) ndarray
        Time grid, s, ascending.
    traj_y, traj_a : (7, N) ndarray
        Programmed positions and derivatives 0..6 of Y (m) and A (rad).

    Returns
    -------
    dY, dA : (5, N) ndarray
        Offsets of the Y (m) and A (rad) commands and their derivatives 1..4 (per s^k).
    """
    traj_y, traj_a = np.asarray(traj_y, float), np.asarray(traj_a, float)
    if traj_y.shape[0] < 7 or traj_a.shape[0] < 7:
        raise ValueError("deflection_offsets: expected the trajectories' derivatives 0..6 (7 rows), got "
                         f"{traj_y.shape[0]} and {traj_a.shape[0]}")
    # s^(j), j = 0..4: rows 2+j (accelerations) and 1+j (velocities)
    s_rows = [np.vstack([traj_y[2 + j], traj_a[2 + j], traj_y[1 + j], traj_a[1 + j]]) for j in range(5)]
    gt = coeffs.along(traj_y, traj_a, 4)                # d^j/dt^j G(Y(t), A(t)), j = 0..4
    out = np.zeros((5, 2, traj_a.shape[1]))
    for n in range(5):
        for j in range(n + 1):
            out[n] += math.comb(n, j) * np.einsum("nij,jn->in", gt[j], s_rows[n - j])
    return out[:, 0], out[:, 1]


# ------------------------------------------------------------- the flexible model's inversion ---
#: Hz, the three frequencies the series of the axis torques and motor angles are fitted at.
SERIES_FREQUENCIES_HZ = (0.5, 1.0, 2.0)


def _fit_series(P) -> np.ndarray:
    """Coefficients ``c_0..c_4`` (5, ...) of ``P(s) = sum_k c_k s^k`` from its values at
    :data:`SERIES_FREQUENCIES_HZ` (real part: even orders, imaginary part: odd orders)."""
    w = 2.0 * math.pi * np.asarray(SERIES_FREQUENCIES_HZ)
    P = np.asarray(P)
    shape = P.shape[1:]
    re = P.real.reshape(len(w), -1)
    im = (P.imag / w.reshape(-1, *([1] * len(shape)))).reshape(len(w), -1)
    even = np.linalg.solve(np.column_stack([np.ones_like(w), -w ** 2, w ** 4]), re)
    odd = np.linalg.lstsq(np.column_stack([np.ones_like(w), -w ** 2]), im, rcond=None)[0]
    c = np.zeros((5, re.shape[1]))
    c[0], c[2], c[4] = even
    c[1], c[3] = odd
    return c.reshape(5, *shape)


def inverse_series(M, K, D, B, C_q, C_v, inputs, outputs, machine) -> tuple[np.ndarray, np.ndarray]:
    """The linearised machine's inverse at low frequency: axis torques and motor angles per axis motion.

    With the measuring systems moving as ``m = (Y, A)`` (each Y drive held on its scale, each A
    side on its encoder, the motors of a side in equal share) the total motor torque of each axis
    ``M(s) = sum_k T_k s^k m(s)`` and the mean motor angle of each axis
    ``phi(s) = sum_k R_k s^k m(s)``, k = 0..4 (the series fitted at
    :data:`SERIES_FREQUENCIES_HZ`; the next terms are of relative size ``(f / f_1)^2``).

    Returns
    -------
    T : (5, 2, 2) ndarray
        N m per (m or rad) s^-k; rows Y, A (axis totals), columns Y, A (motion).
    R : (5, 2, 2) ndarray
        Motor rad per (m or rad) s^-k.
    """
    inputs, outputs = list(inputs), list(outputs)
    S, meas, E = _axis_patterns(inputs, outputs, machine)
    y_cols = [j for j in range(S.shape[1]) if E[j, 0] == 1.0]
    a_cols = [j for j in range(S.shape[1]) if E[j, 1] == 1.0]
    rows = {ax: [outputs.index(f"motor_angle:{n}") for n in machine.axis_drives(ax)] for ax in ("Y", "A")}
    BS = B @ S
    Ts, Rs = [], []
    for f in SERIES_FREQUENCIES_HZ:
        T, u = _measured_motion_response(M, K, D, BS, C_q, C_v, meas, E, f)   # u: side torques per unit (Y, A)
        Ts.append(np.vstack([u[y_cols].sum(axis=0), u[a_cols].sum(axis=0)]))
        ang = T @ u
        Rs.append(np.vstack([ang[rows["Y"]].mean(axis=0), ang[rows["A"]].mean(axis=0)]))
    return _fit_series(Ts), _fit_series(Rs)


def lumped_inverse_series(lumped: dict, a: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`inverse_series` of the lumped design model (the keywords of
    :class:`feeddrive.flatness.YAModel`) linearised at rest at bridge angle ``a`` (rad)
    (:func:`feeddrive.flatness.lumped_linear.lumped_linearization`, without Coulomb friction):
    the torques that move its flat outputs ``y``, ``phi_L`` and the motor angles they need."""
    from ..flatness.lumped_linear import lumped_linearization

    lin = lumped_linearization(lumped, a)
    flat, motor = [1, 3], [0, 2]   # q = [phi_Y, y, phi_A, phi_L]
    Ts, Rs = [], []
    for f in SERIES_FREQUENCIES_HZ:
        G = lin.transfer(2j * math.pi * f)
        u = np.linalg.inv(G[flat])
        Ts.append(u)
        Rs.append(G[motor] @ u)
    return _fit_series(Ts), _fit_series(Rs)
