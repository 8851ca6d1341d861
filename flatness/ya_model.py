"""The lumped Y/A model of paper Fig. 4 (docs/lumped_model.md) and its exact feedforward.

Generalised coordinates ``q = [phi_Y, y, phi_A, phi_L]`` with ``k = p / (2 pi)``:

    T = 1/2 J_MY phi_Y'^2 + 1/2 m_Y y'^2 + 1/2 J_MA phi_A'^2 + 1/2 J_L phi_L'^2
        + 1/2 m_L (y'^2 + 2 e cos(phi_L) y' phi_L' + e^2 phi_L'^2)
    V = (m_Y + m_L) g y + m_L g e sin(phi_L) + 1/2 c_N (k phi_Y - y)^2 + 1/2 c_G (phi_A/i_G - phi_L)^2
    R = 1/2 (d_MY phi_Y'^2 + d_y y'^2 + d_MA phi_A'^2 + d_L phi_L'^2)
        + 1/2 d_N (k phi_Y' - y')^2 + 1/2 d_G (phi_A'/i_G - phi_L')^2
    Q = [M_Y, F_W, M_A, 0]

with ``F_W`` (N) a constant upward counterbalance force on the slide (weight compensation). It is
not a symbol of the derivation: with ``phi_Y' = phi_Y + F_W / (k c_N)`` the model with ``F_W`` is
exactly the model without it driven by ``M_Y + k F_W`` (the slide's equation keeps its form, the
motor's gains ``-k F_W``), so :class:`YAModel` applies it by that shift of ``phi_Y`` and ``M_Y``.

The equations of motion, the affine state-space form, the flat parametrisation and the relative
degree analysis are all derived symbolically from ``T, V, R, Q`` by the generic code in
:mod:`~feeddrive.flatness.lagrange`, :mod:`~feeddrive.flatness.flat` and
:mod:`~feeddrive.flatness.analysis`; the generated numeric code is cached on disk.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import make_interp_spline

from ..physics.friction import CoulombFriction, bristle_slides
from .codegen import CodeCache, InvalidProgram, compile_program
from .flat import CompiledFlatParametrisation
from .lumped_linear import lumped_linearization
from .lumped_simulation import STATE_NAMES, LumpedSimulation
from .stable_inversion import (hermite_refine, integrate_zero_dynamics, quintic_midpoint,
                               substeps_needed)
from .ya_derivation import (OPTIONAL_PARAMETERS, PARAMETER_ORDER, REQUIRED_PARAMETERS, cached, derive_analysis,
                            derive_bundle, ya_lagrange_model)

__all__ = ["YAModel", "ya_lagrange_model", "LumpedSimulation", "REQUIRED_PARAMETERS", "OPTIONAL_PARAMETERS",
           "EXTERNAL_PARAMETERS", "STATE_NAMES", "FRICTION_COUPLINGS"]

#: Required keywords that may be zero (the centre-of-mass offset: COM on the A axis).
_MAY_BE_ZERO = frozenset({"e"})

#: Keywords of :class:`YAModel` outside the symbolic derivation (finite, >= 0) and their defaults:
#: the counterbalance force ``F_W`` (N, up, on the slide), the Coulomb friction of the Y guides
#: ``F_c`` (N) and of the A bearings ``T_c`` (N m) with their pre-sliding ranges ``z_F`` (m) and
#: ``z_T`` (rad), both > 0, and bristle dampings ``d_F`` (N s/m) and ``d_T`` (N m s/rad).
EXTERNAL_PARAMETERS = {"F_W": 0.0, "F_c": 0.0, "z_F": 5e-6, "d_F": 0.0, "T_c": 0.0, "z_T": 1e-5, "d_T": 0.0}
_POSITIVE_EXTERNAL = frozenset({"z_F", "z_T"})

_REST_TOLERANCE = 1e-9      # |derivative at t[0]| <= this * max |derivative| counts as rest
_FORCING_TOLERANCE = 1e-12  # interpolation error of the zero-dynamics forcing, relative
_COARSE_DEFECT = 1e-10      # 4th-order Taylor defect per sample interval (relative) above which
                            # the grid counts as coarse and the forcing's error is estimated


def _int_list(value) -> list:
    if not (isinstance(value, list) and all(isinstance(v, int) and not isinstance(v, bool) for v in value)):
        raise InvalidProgram(f"expected a list of integers, got {value!r:.80}")
    return value


def _boolean(value) -> bool:
    if not isinstance(value, bool):
        raise InvalidProgram(f"expected a boolean, got {value!r:.80}")
    return value


#: How the couplings carry the Coulomb friction in the feedforward (:class:`YAModel`, ``friction_coupling``).
FRICTION_COUPLINGS = ("exact", "quasi_static")


def _friction_motor_jet(t, force, r, c, d):
    """Motor angle, speed and acceleration (rad, rad/s, rad/s^2) that the friction of the load adds
    to the feedforward of one axis: the coupling (stiffness ``c``, damper ``d``, motor angle per
    coupling deflection ``1 / r``) carries the friction force ``f`` of the load (``force``: ``f``,
    ``f'``, ``f''`` along the motion, :meth:`feeddrive.physics.friction.CoulombFriction.along`) on top (the
    motor train is linear, so the contributions superpose exactly): ``c s + d s' = f`` from rest
    (for ``d > 0`` the first-order zero dynamics ``s' = -c/d s + f/d``, integrated as the model's
    own by :func:`~feeddrive.flatness.stable_inversion.integrate_zero_dynamics`; ``s''`` from the
    equation, ``(f' - c s') / d``, so that it jumps with ``f'`` where the friction law's slope does
    and needs no impulse), ``phi = s / r``. Without the damper ``s = f / c`` and ``s''`` lacks the
    impulse of ``f''`` where ``f'`` jumps (:meth:`feeddrive.physics.friction.CoulombFriction.along`)."""
    f, df, ddf = force
    if d == 0:
        s, ds, dds = f / c, df / c, ddf / c
    else:
        s, ds, _ = integrate_zero_dynamics(t, -c / d, f / d, df / d, ddf / d)
        dds = (df - c * ds) / d
    return s / r, ds / r, dds / r


class YAModel:
    """Lumped nonlinear Y/A model with flatness-based exact feedforward (paper eq. 7).

    Parameters
    ----------
    J_MY : float
        Y motors + couplings + spindles, lumped, kg m^2 (motor side).
    p : float
        Ball-screw pitch, m/rev; ``k = p / (2 pi)`` m/rad.
    c_N : float
        Screw/nut axial stiffness, N/m (load side).
    m_Y : float
        Y carriage mass, kg.
    m_L, J_L : float
        Bridge + load mass (kg) and inertia about its centre of mass (kg m^2).
    e : float
        Centre-of-mass offset from the A axis, m; the centre of mass is at height
        ``y + e sin(phi_L)``.
    i_G : float
        Gear ratio motor / load.
    c_G : float
        Gear stiffness, N m/rad (load side).
    J_MA : float
        All A motors, kg m^2 (motor side).
    d_MY, d_y, d_MA, d_L : float, optional
        Viscous friction of Y motor (N m s/rad), guide (N s/m), A motor (N m s/rad), bearings
        (N m s/rad). Default 0.
    d_N, d_G : float, optional
        Coupling dampers parallel to ``c_N`` (N s/m) and ``c_G`` (N m s/rad). Default 0; if
        positive, that output has relative degree 3 and a stable zero dynamics.
    g : float, optional
        Gravity, m/s^2, acting along -y. Default 9.81.
    F_W, F_c, z_F, d_F, T_c, z_T, d_T : float, optional
        Counterbalance force on the slide (N, up), Coulomb friction of the Y guides (N) and the A
        bearings (N m) with their pre-sliding ranges (m, rad) and bristle dampings (N s/m,
        N m s/rad): the friction elements :attr:`friction` (:mod:`feeddrive.physics.friction`).
        Default 0 (the ranges 5e-6 m and 1e-5 rad).
    friction_coupling : {"exact", "quasi_static"}, optional
        How the feedforward's couplings carry the friction force ``f`` on top: ``"exact"`` (the
        default, the model's inverse) integrates ``c s + d s' = f`` through a damped coupling;
        ``"quasi_static"`` takes ``s = f / c``, leaving out the damper's lag ``d / c``. Where a
        load's friction breaks away (its bristle reaches the pre-sliding range) the force's rate
        jumps from ``sigma_0 v`` to 0, and the exact form answers with a torque spike
        ``J f'-jump / (d r)`` that lasts ``d / c`` (47 us on the reference machine's Y axis): a torque setpoint
        sampled once per current cycle cannot carry it, so the drives' setpoints and the
        transition-time planning of the moves take the quasi-static form
        (:func:`feeddrive.simulation.moves.design_model_for_move`; the exact one's spikes, caught
        or missed by the samples, disturb the closed loops). Both leave out the impulse
        ``J f'-jump / (c r)`` an undamped coupling would need there.
    cache : CodeCache, optional
        Where the generated code is cached; default ``cache_dir("flatness")``.

    Notes
    -----
    Sign conventions: ``y`` up (m), ``phi_L`` the bridge angle (rad), ``phi_Y`` and ``phi_A`` the
    motor angles (rad) with ``k phi_Y = y + s`` (``s`` the screw deflection, m, positive when the
    screw pushes the slide up) and ``phi_A / i_G = phi_L + w`` (``w`` the gear twist, rad).
    ``M_Y``, ``M_A`` are the total motor torques on the motor side (N m), positive in the sense of
    ``phi_Y``, ``phi_A``. At rest they hold gravity: ``M_Y = k ((m_Y + m_L) g - F_W)`` (``F_W``
    the counterbalance, default 0) and
    ``M_A = m_L g e cos(phi_L) / i_G``. ``phi_L = 0`` puts the centre of mass level with the A axis
    (largest gravity torque); a negative offset ``e`` is the same model with ``phi_L`` shifted by
    pi, so ``e`` must be non-negative here (``e = 0``: centre of mass on the A axis, no gravity
    torque and no Y/A coupling).

    Examples
    --------
    >>> import numpy as np
    >>> from feeddrive.flatness import YAModel, rest_to_rest
    >>> model = YAModel(J_MY=0.024, p=0.02, c_N=8e8, m_Y=1200, m_L=1800, J_L=250, e=0.04,
    ...                 i_G=120, c_G=5e7, J_MA=0.016, d_y=3000, d_L=300)
    >>> t = np.linspace(0.0, 0.6, 601)
    >>> ff = model.feedforward(t, rest_to_rest(4, t, 0.05, 0.55, 0.0, 0.3),
    ...                        rest_to_rest(4, t, 0.05, 0.55, 0.0, np.pi / 2))
    >>> round(float(ff["M_Y"][0]), 3)     # k (m_Y + m_L) g
    93.679
    """

    def __init__(self, *, cache: CodeCache | None = None, friction_coupling: str = "exact", **params):
        if friction_coupling not in FRICTION_COUPLINGS:
            raise ValueError(f"YAModel keyword friction_coupling: expected one of {', '.join(map(repr, FRICTION_COUPLINGS))}, "
                             f"got {friction_coupling!r}")
        self.friction_coupling = friction_coupling
        external = {n: params.pop(n, v) for n, v in EXTERNAL_PARAMETERS.items()}
        self._params = self._validate(params)
        for name, raw in external.items():
            try:
                value = float(raw)
            except (TypeError, ValueError):
                raise ValueError(f"YAModel keyword {name} must be a real number, got {raw!r}") from None
            if not (math.isfinite(value) and value >= 0) or (name in _POSITIVE_EXTERNAL and value == 0):
                what = "positive" if name in _POSITIVE_EXTERNAL else "non-negative"
                raise ValueError(f"YAModel keyword {name} must be finite and {what}, got {value}")
            external[name] = value
        self._external = external
        self._F_W = external["F_W"]
        #: the friction elements of the Y guides (on y) and the A bearings (on phi_L)
        self.friction = (CoulombFriction(external["F_c"], external["z_F"], external["d_F"]),
                         CoulombFriction(external["T_c"], external["z_T"], external["d_T"]))
        self._cache = cache if cache is not None else CodeCache()
        self.screw_damped = self._params["d_N"] > 0
        self.gear_damped = self._params["d_G"] > 0
        self._flat, self._rhs, self._mass = cached(
            "dynamics", self.screw_damped, self.gear_damped, self._cache, derive_bundle,
            lambda b: (CompiledFlatParametrisation(b["flat"]), compile_program(b["rhs_program"]),
                       compile_program(b["mass_program"])))
        self._analysis = None

    def __repr__(self) -> str:
        changed = {k: v for k, v in self.parameters.items()
                   if {**OPTIONAL_PARAMETERS, **EXTERNAL_PARAMETERS}.get(k) != v}
        return f"YAModel({', '.join(f'{k}={v:g}' for k, v in changed.items())})"

    # ---- parameters -------------------------------------------------------------------------
    @staticmethod
    def _validate(params: dict) -> dict:
        unknown = sorted(set(params) - set(PARAMETER_ORDER))
        if unknown:
            raise ValueError(f"unknown YAModel keyword(s) {unknown}; expected "
                             f"{list(PARAMETER_ORDER) + list(EXTERNAL_PARAMETERS)}")
        missing = [n for n in REQUIRED_PARAMETERS if n not in params]
        if missing:
            raise ValueError(f"missing YAModel keyword(s) {missing}")
        values = {}
        for name in PARAMETER_ORDER:
            raw = params.get(name, OPTIONAL_PARAMETERS.get(name))
            try:
                value = float(raw)
            except (TypeError, ValueError):
                raise ValueError(f"YAModel keyword {name} must be a real number, got {raw!r}") from None
            if not math.isfinite(value):
                raise ValueError(f"YAModel keyword {name} must be finite, got {value}")
            if name in REQUIRED_PARAMETERS and name not in _MAY_BE_ZERO and value <= 0:
                raise ValueError(f"YAModel keyword {name} must be positive, got {value}")
            if value < 0:
                raise ValueError(f"YAModel keyword {name} must be non-negative, got {value}")
            values[name] = value
        return values

    @property
    def parameters(self) -> dict:
        """The model parameters (SI), including defaults and ``F_W``."""
        return {**self._params, **self._external}

    def coulomb(self, dy, dphi_L, state=None):
        """Coulomb friction ``(F_f, T_f)`` of the guides (N, on the slide) and the bearings (N m, on
        the bridge) at the speeds ``dy`` (m/s), ``dphi_L`` (rad/s), in the sense of the motion: the
        friction elements :attr:`friction` (:mod:`feeddrive.physics.friction`: Coulomb friction with
        pre-sliding, the machine's law), docs/lumped_model.md. ``state``: the elements' internal
        states, the bristle deflections (default: at rest, unloaded)."""
        fy, fa = self.friction
        zy, za = self._friction_states(state)
        return fy.value(dy, zy), fa.value(dphi_L, za)

    def _friction_states(self, state):
        """The internal states of the two friction elements from their concatenation ``state``."""
        fy, fa = self.friction
        if state is None:
            return fy.initial_state(), fa.initial_state()
        state = np.asarray(state, dtype=float)
        return state[:fy.n_states], state[fy.n_states:fy.n_states + fa.n_states]

    def _friction_accelerations(self, x, par, state=None):
        """Accelerations (4,) of ``q`` from the Coulomb friction at state ``x`` (M(q)^-1 Q_f)."""
        F_f, T_f = self.coulomb(x[3], x[7], state)
        if not (F_f or T_f):
            return None
        return self._load_force_accelerations(x, par, float(F_f), float(T_f))

    def _load_force_accelerations(self, x, par, F_f: float, T_f: float) -> np.ndarray:
        """Accelerations (4,) of ``q`` at state ``x`` from the friction force ``F_f`` (N) on the
        slide and torque ``T_f`` (N m) on the bridge, in the sense of the motion: M(q)^-1 Q_f."""
        m = np.array([float(v) for v in self._mass(x[0], x[2], x[4], x[6], *par)]).reshape(4, 4)
        return np.linalg.solve(m, np.array([0.0, -F_f, 0.0, -T_f]))

    @property
    def _phi_shift(self) -> float:
        """``F_W / (k c_N)``, rad: the motor angle of the model without ``F_W`` less the true one."""
        return self._F_W / (self.k * self._params["c_N"])

    @property
    def k(self) -> float:
        """Screw lead per radian, m/rad."""
        return self._params["p"] / (2 * math.pi)

    def _par(self, names) -> list:
        return [self._params[n] for n in names]

    # ---- analysis ---------------------------------------------------------------------------
    def _load_analysis(self):
        if self._analysis is None:
            self._analysis = cached(
                "analysis", self.screw_damped, self.gear_damped, self._cache, derive_analysis,
                lambda b: (_int_list(b["relative_degree"]), compile_program(b["decoupling_program"]),
                           compile_program(b["b_program"]), _boolean(b["regular"])))
        return self._analysis

    @property
    def relative_degree(self) -> list:
        """Relative degrees of the outputs ``[y, phi_L]`` (paper eq. 6).

        ``[4, 4]`` without coupling dampers, ``[3, 3]`` with both ``d_N, d_G > 0``: vector
        relative degrees with a regular decoupling matrix. With exactly one coupling damper the
        per-output degrees are ``[3, 3]`` as well (the mass coupling ``m_L e cos(phi_L)`` carries
        the damper's force into the other output's third derivative) but ``D(x)`` is singular
        (:attr:`decoupling_regular` is ``False``); the flat parametrisation used by
        :meth:`feedforward` is still exact.
        """
        return list(self._load_analysis()[0])

    @property
    def decoupling_regular(self) -> bool:
        """Whether the decoupling matrix ``D(x)`` of paper eq. 6 is regular."""
        return bool(self._load_analysis()[3])

    def decoupling(self, x):
        """``D(x)`` (2 x 2 [x N]) and ``b(x)`` (2 [x N]) of paper eq. 6 at states ``x`` (8 [x N])."""
        _, d_fn, b_fn, _ = self._load_analysis()
        x = np.array(x, dtype=float)
        x[0] += self._phi_shift  # the counterbalance (module docstring)
        par = self._par(PARAMETER_ORDER)
        shape = x.shape[1:]
        d = np.array([np.broadcast_to(v, shape) for v in d_fn(*x, *par)]).reshape((2, 2) + shape)
        b = np.array([np.broadcast_to(v, shape) for v in b_fn(*x, *par)])
        return d, b + d[:, 0] * (self.k * self._F_W)

    # ---- feedforward ------------------------------------------------------------------------
    @staticmethod
    def _check_inputs(t, Y, PHI):
        t = np.asarray(t, dtype=float)
        if t.ndim != 1 or t.size < 2:
            raise ValueError(f"t must be a 1-D array of at least 2 samples, got shape {t.shape}")
        if not np.all(np.isfinite(t)):
            raise ValueError("t contains NaN or infinite values")
        if np.any(np.diff(t) <= 0):
            raise ValueError("t must be strictly increasing")
        arrays = []
        for name, a in (("Y", Y), ("PHI", PHI)):
            a = np.asarray(a, dtype=float)
            if a.ndim != 2 or a.shape[0] < 5 or a.shape[1] != t.size:
                raise ValueError(f"{name} must have shape (5, N) = (5, {t.size}) (derivative orders "
                                 f"0..4 in rows), got {a.shape}")
            a = a[:5]
            if not np.all(np.isfinite(a)):
                raise ValueError(f"{name} contains NaN or infinite values")
            scale = np.max(np.abs(a[1:]), axis=1)
            moving = np.abs(a[1:, 0]) > _REST_TOLERANCE * scale
            if np.any(moving):
                orders = [int(i) + 1 for i in np.flatnonzero(moving)]
                raise ValueError(f"{name} does not start at rest: derivative order(s) {orders} are "
                                 f"non-zero at t[0]; the feedforward integrates from rest")
            arrays.append(a)
        return t, arrays[0], arrays[1]

    def feedforward(self, t, Y, PHI) -> dict:
        """Exact feedforward for the flat outputs ``y(t)``, ``phi_L(t)`` (paper eq. 7).

        Parameters
        ----------
        t : (N,) array
            Strictly increasing times, s.
        Y, PHI : (5, N) arrays
            ``y`` (m) and ``phi_L`` (rad) and their derivatives of orders 0..4 (rows); the
            trajectory must start at rest (orders 1..4 zero at ``t[0]``).

        Returns
        -------
        dict of (N,) arrays
            ``M_Y``, ``M_A`` (total motor torques, N m, motor side), ``phi_Y``, ``dphi_Y``,
            ``ddphi_Y``, ``phi_A``, ``dphi_A``, ``ddphi_A`` (motor angles in rad and their
            derivatives), ``screw_deflection`` ``s = k phi_Y - y`` (m), ``gear_twist``
            ``w = phi_A / i_G - phi_L`` (rad), and ``x`` (8, N), the state in the order
            :data:`STATE_NAMES`.

        Notes
        -----
        Without coupling dampers the motor angles follow algebraically from the outputs, e.g.
        ``phi_Y = (y + F_N / c_N) / k`` with the screw force ``F_N`` from the slide's equation
        (``(m_Y + m_L) g`` at rest). With ``d_N > 0`` (``d_G > 0``) the first-order zero dynamics
        of ``phi_Y`` (``phi_A``) is integrated from rest by exact discretisation
        (:func:`~feeddrive.flatness.stable_inversion.integrate_zero_dynamics`); on coarse grids
        between samples on the degree-9 Hermite interpolant of the given jets (exact for
        ``rest_to_rest(4, ...)`` trajectories), so the result does not depend on the sampling.

        Raises
        ------
        ValueError
            For wrong shapes, non-increasing ``t``, NaN/inf values, or a trajectory that does not
            start at rest.
        """
        t, Y, PHI = self._check_inputs(t, Y, PHI)
        n = t.size
        jet = list(Y) + list(PHI)
        par = self._par(self._flat.parameters)
        actuated = {}
        for ax in self._flat.axes:
            values = self._axis_values(ax, jet, par, n)
            if ax["damped"]:
                output = {"y": Y, "phi_L": PHI}[ax["output"]]
                lam = float(values[1][0])
                zeta = self._invert_zero_dynamics(ax, t, Y, PHI, values, par)
                values = tuple(z + lam * output[i] for i, z in enumerate(zeta))
            actuated[ax["actuated"]] = values
        act = [v for ax in self._flat.axes for v in actuated[ax["actuated"]]]
        M_Y, M_A = (np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy()
                    for v in self._flat.inputs(jet, act, par))
        phi_Y, dphi_Y, ddphi_Y = (np.array(a) for a in actuated["phi_Y"])
        phi_A, dphi_A, ddphi_A = (np.array(a) for a in actuated["phi_A"])
        if self._F_W:  # the counterbalance (module docstring): shift back to the true motor
            M_Y = M_Y - self.k * self._F_W
            phi_Y = phi_Y - self._phi_shift
        p = self._params
        for element, jet_, r, c, d_c, J, d_M, out in (
                (self.friction[0], Y, self.k, p["c_N"], p["d_N"], p["J_MY"], p["d_MY"], "Y"),
                (self.friction[1], PHI, 1.0 / p["i_G"], p["c_G"], p["d_G"], p["J_MA"], p["d_MA"], "A")):
            if not element.active:
                continue
            force = element.along(t, jet_[1:4])
            dphi = _friction_motor_jet(t, force, r, c, d_c if self.friction_coupling == "exact" else 0.0)
            dM = J * dphi[2] + d_M * dphi[1] + r * force[0]
            if out == "Y":
                M_Y, phi_Y, dphi_Y, ddphi_Y = M_Y + dM, phi_Y + dphi[0], dphi_Y + dphi[1], ddphi_Y + dphi[2]
            else:
                M_A, phi_A, dphi_A, ddphi_A = M_A + dM, phi_A + dphi[0], dphi_A + dphi[1], ddphi_A + dphi[2]
        x = np.array([phi_Y, dphi_Y, Y[0], Y[1], phi_A, dphi_A, PHI[0], PHI[1]])
        return {"M_Y": M_Y, "M_A": M_A, "phi_Y": phi_Y, "dphi_Y": dphi_Y, "ddphi_Y": ddphi_Y,
                "phi_A": phi_A, "dphi_A": dphi_A, "ddphi_A": ddphi_A,
                "screw_deflection": self.k * phi_Y - Y[0],
                "gear_twist": phi_A / self._params["i_G"] - PHI[0], "x": x}

    def _axis_values(self, ax, jet, par, n):
        return [np.broadcast_to(np.asarray(v, dtype=float), (n,)) for v in
                self._flat.axis(ax, jet, par)]

    @staticmethod
    def _taylor_defect(t, Y, PHI) -> float:
        """Max over outputs and intervals of |y(t+h) - Taylor_4(y, t)(h)| / range of y."""
        h = np.diff(t)
        defect = 0.0
        for jet in (Y, PHI):
            span = float(np.ptp(jet[0]))
            if span > 0:
                taylor = sum(jet[k, :-1] * h ** k / math.factorial(k) for k in range(5))
                defect = max(defect, float(np.max(np.abs(jet[0, 1:] - taylor))) / span)
        return defect

    def _invert_zero_dynamics(self, ax, t, Y, PHI, values, par):
        """Stable inversion of one axis' zero dynamics along the samples: ``zeta, zeta', zeta''``.

        The forcing ``beta`` is known at the samples (with ``beta'``, ``beta''``); between them
        the integrator uses its quintic Hermite interpolant. On a coarse grid (the outputs'
        4th-order Taylor expansion over one interval misses their next sample by more than
        1e-10 of their range) that interpolant's error is estimated at the interval midpoints
        against ``beta`` evaluated on the degree-9 Hermite interpolant of the outputs' jets
        (exact for paper-eq.-8 polynomials with r <= 4); if it exceeds
        ``1e-12 max|beta - beta(t_0)|``, the zero dynamics is integrated on a grid refined by
        :func:`hermite_refine` and read back at the samples. (On fine grids the estimate would
        be rounding noise, and the interpolation error is negligible anyway.)
        """
        alpha, _, beta, dbeta, ddbeta = values
        alpha = float(alpha[0])
        if self._taylor_defect(t, Y, PHI) <= _COARSE_DEFECT:
            return integrate_zero_dynamics(t, alpha, beta, dbeta, ddbeta)

        def refined(m):
            t_fine, y_fine = hermite_refine(t, Y, m)
            return t_fine, list(y_fine) + list(hermite_refine(t, PHI, m)[1])

        _, mid = refined(2)
        mid_values = self._axis_values(ax, [row[1::2] for row in mid], par, t.size - 1)
        error = float(np.max(np.abs(mid_values[2] - quintic_midpoint(t, beta, dbeta, ddbeta))))
        variation = float(np.max(np.abs(beta - beta[0])))
        m = substeps_needed(error, _FORCING_TOLERANCE * variation) if variation > 0 else 1
        if m == 1:
            return integrate_zero_dynamics(t, alpha, beta, dbeta, ddbeta)
        t_fine, fine = refined(m)
        fine_values = self._axis_values(ax, fine, par, t_fine.size)
        xi = integrate_zero_dynamics(t_fine, alpha, *fine_values[2:])
        return tuple(a[::m] for a in xi)

    # ---- forward simulation -----------------------------------------------------------------
    def rhs(self, x, M_Y: float, M_A: float, state=None) -> list:
        """State derivative ``f(x) + g_Y M_Y + g_A M_A`` (paper eq. 10a) at one state (8,);
        ``state`` the friction elements' internal states, the bristle deflections (as
        :meth:`coulomb`; default: at rest, unloaded)."""
        x = list(x)
        x[0] += self._phi_shift
        par = self._par(PARAMETER_ORDER)
        out = list(self._rhs(*x, M_Y + self.k * self._F_W, M_A, *par))
        acc = self._friction_accelerations(x, par, state)
        if acc is not None:
            for i in range(4):
                out[2 * i + 1] += acc[i]
        return out

    def simulate(self, t, M_Y, M_A, x0, rtol: float = 1e-12, atol=1e-12,
                 method: str = "DOP853") -> LumpedSimulation:
        """Forward simulation of the full nonlinear model with scipy ``solve_ivp``.

        Parameters
        ----------
        t : (N,) array
            Output times, s (strictly increasing); the simulation runs from ``t[0]`` to ``t[-1]``.
        M_Y, M_A : (N,) arrays or callables
            Motor torques (N m) sampled at ``t`` (interpolated by a quintic spline) or functions
            of time; or ``M_Y`` a function of time giving both, ``(M_Y, M_A)``, and ``M_A`` None.
        x0 : (8,) array
            Initial state in the order :data:`STATE_NAMES`.
        rtol : float
            Relative integration tolerance.
        atol : float or (10,) array
            Absolute integration tolerance: one for every state, or one per state in the order
            :data:`STATE_NAMES` followed by the two bristle deflections of the friction elements
            (m of the guides, rad of the bearings).
        method : str
            ``solve_ivp`` method.
        """
        t = np.asarray(t, dtype=float)
        if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0):
            raise ValueError("t must be a strictly increasing 1-D array of at least 2 samples")
        x0 = np.asarray(x0, dtype=float)
        if x0.shape != (8,) or not np.all(np.isfinite(x0)):
            raise ValueError(f"x0 must be a finite array of shape (8,), got {x0.shape}")
        if callable(M_Y) and M_A is None:
            torques = M_Y
        elif callable(M_Y) and callable(M_A):
            torques = lambda s: (M_Y(s), M_A(s))  # noqa: E731
        else:
            samples = np.column_stack([np.asarray(M_Y, dtype=float), np.asarray(M_A, dtype=float)])
            if samples.shape != (t.size, 2):
                raise ValueError("M_Y and M_A must both be callables or arrays of shape (N,)")
            spline = make_interp_spline(t, samples, k=5 if t.size > 5 else t.size - 1)
            torques = spline
        par = self._par(PARAMETER_ORDER)
        rhs = self._rhs
        shift, m_w = self._phi_shift, self.k * self._F_W  # the counterbalance (module docstring)
        x0 = x0.copy()
        x0[0] += shift

        fy, fa = self.friction
        if fy.n_states != 1 or fa.n_states != 1:
            raise TypeError("simulate: friction elements of one internal state (a bristle deflection) expected")
        friction = fy.active or fa.active
        x0 = np.concatenate([x0, fy.initial_state(), fa.initial_state()])   # the bristles ride along
        atol = np.asarray(atol, dtype=float)
        if atol.shape not in ((), (10,)) or not np.all(np.isfinite(atol)) or np.any(atol <= 0):
            raise ValueError(f"atol must be a positive number or 10 positive numbers (the states and the two "
                             f"bristle deflections), got {atol!r}")
        atol = np.broadcast_to(atol, (10,))
        accelerations = self._load_force_accelerations
        # the friction elements' laws in scalars (CoulombFriction.value and .state_rate; the
        # right-hand side is evaluated some 10^5 times per simulated second)
        on_y, f_y, k_y, d_y = fy.active, fy.force, fy.stiffness, fy.damping
        on_a, f_a, k_a, d_a = fa.active, fa.force, fa.stiffness, fa.damping

        def fun(s, x):
            m_y, m_a = torques(s)
            out = np.empty(10)
            out[:8] = rhs(*x[:8], m_y + m_w, m_a, *par)
            v_y, v_a, z_y, z_a = x[3], x[7], x[8], x[9]
            if friction:
                F_f = min(max(k_y * z_y + d_y * v_y, -f_y), f_y)
                T_f = min(max(k_a * z_a + d_a * v_a, -f_a), f_a)
                if F_f or T_f:
                    out[1:8:2] += accelerations(x, par, F_f, T_f)
            out[8] = 0.0 if not on_y or bristle_slides(z_y, v_y, f_y, k_y, d_y) else v_y
            out[9] = 0.0 if not on_a or bristle_slides(z_a, v_a, f_a, k_a, d_a) else v_a
            return out

        sol = solve_ivp(fun, (t[0], t[-1]), x0, method=method, t_eval=t, rtol=rtol, atol=atol)
        if not sol.success:
            raise RuntimeError(f"forward simulation failed: {sol.message}")
        x = sol.y[:8].copy()
        x[0] -= shift
        return LumpedSimulation(sol.t, x)

    # ---- linearisation ----------------------------------------------------------------------
    def static_state(self, y: float = 0.0, phi_L: float = 0.0) -> np.ndarray:
        """Equilibrium state (8,) at rest at ``y`` (m), ``phi_L`` (rad), held by the motors."""
        Y = np.zeros((5, 2))
        PHI = np.zeros((5, 2))
        Y[0], PHI[0] = y, phi_L
        return self.feedforward([0.0, 1.0], Y, PHI)["x"][:, 0]

    def linearization(self, phi_L: float = 0.0):
        """The model linearised at rest at the bridge angle ``phi_L`` (rad): ``M``, ``D``, ``K``,
        ``B`` in the order ``q`` (:func:`feeddrive.flatness.lumped_linear.lumped_linearization`;
        ``K`` includes the gravity term ``-m_L g e sin(phi_L)`` of the bridge, the Coulomb friction
        is left out)."""
        return lumped_linearization(self._params, phi_L)

    def eigenfrequencies(self, phi_L: float = 0.0) -> dict:
        """Undamped first resonances of the linearised model at rest at ``phi_L`` (rad), Hz.

        Returns
        -------
        dict
            ``{"Y": f_Y, "A": f_A}``: the screw/nut mode and the gear mode
            (:meth:`~feeddrive.flatness.lumped_linear.LumpedLinearization.modes`).
        """
        modes = self.linearization(phi_L).modes()
        return {"Y": modes["f_Y_hz"], "A": modes["f_A_hz"]}
