"""Fast engine for large motions of the flexible machine: pose-scheduled exact-ZOH mechanics with the
compiled controller bank.

Between the nonlinear Exudyn machine (:func:`feeddrive.simulation.exudyn_engine.simulate`,
reference, ~20 CPU s per simulated s) and its linearisation at one pose
(:func:`feeddrive.simulation.lti_engine.simulate_linear`, exact only near that pose), this engine
runs the full flexible machine -- both modal bodies, six drives, all loops at their rates --
through large moves (A over its whole circle, Y over its travel)::

    fm = FastMachine.identify(machine, model="flexible", y_range=(0.0, 0.6), a_range_deg=None)
    res = fm.simulate(bank, t_end, start=Pose(y=0.0, a_deg=0.0))       # a SimulationResult

Design
------
*Coordinates* (:mod:`.identify`): ``w`` = slide position, rotation and modal coordinates,
bridge angle about A and modal coordinates, Y motor positions, A rotor angles. They mean the
same at every pose; the slide only translates and the bridge turns about an axis fixed in the
slide, so the linear part depends on A only through the rotation and on Y only through the
screw stiffness.

*Reduction* (:mod:`.reduce`, ``reduce_hz``): the modal coordinates are replaced by a
constant basis -- the fixed-interface modes below ``reduce_hz`` plus the static shapes (constraint
modes, the quasi-static response to the motor torques and the mesh and screw forces, the
inertia relief of the axes, the equilibrium sag); the discrete coordinates stay as they are.
Default None: unreduced (the motor-side loops see modes up to about 2 kHz, so a cut-off low
enough to pay costs more than the accuracy target allows on sharp setpoint steps;
``bench/bench_fast_engine.py front`` measures the trade).

*Identification* (all from the Exudyn model): at ``n_a`` poses on the A range, the static
equilibrium in which scales and encoders read the pose, and the linearisation there (mass,
tangent stiffness incl. gravity and joint geometric stiffness, damping, motor-torque input,
sensors), transformed to ``w``. Each quantity is fitted by a trigonometric series of degree
``harmonics`` in A (default 2: ``c0 + c1 cos A + s1 sin A + c2 cos 2A + s2 sin 2A``): mass,
stiffness, damping, input and sensor matrices, the equilibrium ``E(A)`` (less the rigid rotation
``r_A A``) and the holding torques ``u0(A)``. Y enters by the rigid translation ``r_Y`` (the
identification poses share one Y, ``y_ref``) and by a stiffness law ``k(Y)`` of the screws
(``screw_stiffness``; default: the machine's own law over the nut position, ``y_axis.screw``),
which acts on the identified screw deflection rows as the difference from the identified
stiffness ``k(y_ref)``.

*Large-motion terms*: the equilibrium and holding torques follow the pose (gravity of the
eccentric bridge, its pose-dependent static deflection); the mass matrix ``M(A)`` carries the
y''-A coupling ``m_L e cos A``, and its derivative gives the velocity-quadratic forces
``h = M'(A) w' A' - 1/2 e_A w'^T M'(A) w'`` (centripetal ``-m_L e sin A A'^2`` on Y among them)
-- the structure of the lumped model's ``T = m_L (y'^2 + 2 e cos A y' A' + e^2 A'^2)/2``,
``V = m_L g e sin A``, with the coefficients of the Exudyn model. ``M(A)`` changes with A only,
not with the deformation, so ``h`` misses the centrifugal load of the turning bridge (and its
workpiece) on its own deformation, ``-1/2 dM_AA/dq A'^2``, and holds a force ``dM_qY/dA A' Y'``
on the bridge's modes without ``-dM_AY/dq A' Y'``, which cancels it (a translating frame has no
Coriolis force): the identification measures the rigid motions' velocity-quadratic forces on the
Exudyn machine at every pose (:mod:`.quadratic`, ``Q_AA`` per A'^2, ``Q_AY`` per A' Y'), and the
loop adds what ``h`` does not hold of them (``rigid_quadratic``). On the joint move Y 0.2 -> 0.35 m
with A 60 -> 100 deg of the reference machine they move the workpiece point by up to 0.18 um:
without them ``poly_structural``'s WCP dynamic RMS deviation is 19.5 % below converged Exudyn,
with them 0.19 % (``bench/bench_fast_fidelity.py table --machines reference --moves issue``, with
and without ``--fast-settings '{"rigid_quadratic": false}'``).

*Integrator*: per plant step (one current cycle, or ``substeps`` per cycle) the mechanics is the
linearisation at the present pose with the torques held, sampled exactly (ZOH):
``x+ = [E; 0] + Phi (x - [E; 0]) + Gamma_u (u - u0) + Gamma_f F + g_h``. ``Phi``, ``Gamma`` are
precomputed on a fine A table (``table_step_deg``) from the fitted series and blended linearly
between the two nearest nodes; the state is re-centred on the equilibrium of the present pose
every step, so the linear part only ever sees the deformation.

*Dead band and friction*: state-dependent forces along sensor coordinates, held over the step
(explicit): per gear mesh the difference of the dead-band torque (:mod:`feeddrive.mbs_models.
backlash`) from the linear contact torque; per guide column and bearing the friction element's
law, Coulomb friction with pre-sliding (:mod:`feeddrive.physics.friction`; ``guide_coulomb``,
``bearing_coulomb`` and their pre-sliding settings, default: the machine's, which the identified
linearisation leaves out): its bristle deflection, the channel's state, advanced exactly with the
channel's speed held over the step, starting unloaded at rest, and its force (the force of the
step's middle: symplectic, it leaves the bristle spring's energy unchanged, where a force held
from the step's start would feed it); and a constant force (``weight_compensation``, N upwards, split over the nuts of the Y
drives). Explicit treatment is stable while the bristle's ``omega h`` and ``damping x step /
mass`` stay small: the engine checks them against the smallest mass of the coordinate it acts on.

*Validity*: at the midpoint of every pair of neighbouring identification poses the machine is
linearised afresh and compared with the fit: ``interpolation_error`` = the larger relative
deviation of the sampled matrices ``Phi - I`` and ``Gamma_u``; plus the error of the linear blend
on the fine table. The domain is the set of A cells whose error is below ``tolerance`` and the Y
range; :meth:`FastMachine.simulate` raises :class:`FastDomainError` when a run leaves it.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from ..._util.blas_threads import one_blas_thread
from ..._util.deprecation import renamed
from ...config.pose import Pose
from ..result import SimulationError, SimulationResult
from .cache import identify_grid, load_validity, store_validity
from .series import fit_trig, trig_value
from .settings import ENGINE_NAME, FastDomainError, FastSettings
from .tables import KernelTables
from .validity import check_fit

__all__ = ["FastMachine", "FastDrive", "FastStart"]


# ------------------------------------------------------------------------------ cache ---


# ----------------------------------------------------------------------------- engine ---
@dataclass(frozen=True)
class FastDrive:
    """A drive of the fast machine: ``axis`` "Y" or "A", ``side`` "left" or "right"."""

    name: str
    axis: str
    side: str


@dataclass
class FastStart:
    """The machine at rest at ``pose`` as the fast engine starts it: what a caller needs to build a
    bank (``holding_torques``, N m motor side in ``drives`` order)."""

    pose: Pose
    drives: dict
    holding_torques: np.ndarray
    model: str = "flexible-fast"
    variant = renamed("model")
    fast: object = None   # the FastMachine it is the start of


@dataclass
class FastMachine(KernelTables):
    """The identified machine (see module docstring); build with :meth:`identify`."""

    machine: object
    model: str
    settings: FastSettings
    y_range: tuple
    a_range: tuple | None
    grid: np.ndarray
    coef: dict
    outputs: tuple
    inputs: tuple
    names: tuple
    rigid_y: np.ndarray
    rigid_a: np.ndarray
    validity: dict
    identification_time: float
    reduction: object = None
    _tables: dict = field(default=None, repr=False)

    # -------------------------------------------------------------------- identification ---
    @classmethod
    def identify(cls, machine, model: str = "flexible", y_range=(0.0, 0.6), a_range_deg=None,
                 **settings) -> "FastMachine":
        """Identify ``machine`` (Exudyn model ``model``) on the pose range and check the fit (with
        one BLAS thread: :mod:`feeddrive._util.blas_threads`).

        Parameters
        ----------
        machine : feeddrive.Machine
        model : {"flexible"}
            Exudyn model kind (the engine needs the two modal bodies).
        y_range : (float, float)
            Y travel of the domain, m.
        a_range_deg : (float, float) or None
            A range of the domain, deg; None: the whole circle.
        **settings
            Fields of :class:`FastSettings`.
        """
        with one_blas_thread():
            return cls._identify(machine, model, y_range, a_range_deg, settings)

    @classmethod
    def _identify(cls, machine, model, y_range, a_range_deg, settings) -> "FastMachine":
        c0 = time.process_time()
        s = FastSettings(**settings)
        if model != "flexible":
            raise ValueError(f"model: the fast engine runs the flexible machine, got {model!r}")
        y_lo, y_hi = (float(v) for v in y_range)
        if not y_hi >= y_lo:
            raise ValueError(f"y_range: expected (low, high), got {y_range!r}")
        y_ref = y_lo if s.y_ref is None else float(s.y_ref)
        if a_range_deg is None:
            grid = 2.0 * math.pi * np.arange(s.n_a) / s.n_a
            mids = grid + math.pi / s.n_a
            a_range = None
        else:
            a_lo, a_hi = (math.radians(float(v)) for v in a_range_deg)
            if not a_hi > a_lo:
                raise ValueError(f"a_range_deg: expected (low, high), got {a_range_deg!r}")
            grid = np.linspace(a_lo, a_hi, s.n_a)
            mids = 0.5 * (grid[1:] + grid[:-1])
            a_range = (a_lo, a_hi)
        if s.n_a < 2 * s.harmonics + 1:
            raise ValueError(f"n_a = {s.n_a}: a series of degree {s.harmonics} needs at least "
                             f"{2 * s.harmonics + 1} poses")
        data, info = identify_grid(machine, model, grid, y_ref)
        red = None
        if s.reduce_hz is not None:
            from .reduce import modal_reduction, reduce_pose_data

            red = modal_reduction(data, info["names"], s.reduce_hz, outputs=info["outputs"])
            data = reduce_pose_data(data, red)
            info = dict(info, names=list(red.names))
        H = s.harmonics
        ra, ry = data["rigid_a"], data["rigid_y"]
        Cq0 = fit_trig(grid, data["C_q"], H)[0]
        # winding of the outputs over the turn of A (encoders 1, A motor angles i_G); the workpiece
        # point is periodic in A
        rho_a = np.mean(data["C_q"] @ ra, axis=0)
        rho_a[[i for i, n in enumerate(info["outputs"]) if n.startswith(("wcp", "tcp_wcp"))]] = 0.0
        rho_y = Cq0 @ ry
        coef = {k: fit_trig(grid, data[k], H)
                for k in ("M", "K", "D", "B", "C_q", "C_v", "u0", "axis_centre", "Q_AA", "Q_AY")}
        coef["E"] = fit_trig(grid, data["w0"] - np.outer(grid, ra), H)
        coef["y0"] = fit_trig(grid, data["y0"] - np.outer(grid, rho_a), H)
        coef["rho_a"], coef["rho_y"] = rho_a, rho_y
        fm = cls(machine=machine, model=model, settings=s, y_range=(y_lo, y_hi), a_range=a_range, grid=grid, coef=coef,
                 outputs=tuple(info["outputs"]), inputs=tuple(info["inputs"]), names=tuple(info["names"]),
                 rigid_y=ry, rigid_a=ra, validity={}, identification_time=0.0, reduction=red)
        fm._constant_rows(data)
        validity = load_validity(fm)
        if validity is None:
            mid, _ = identify_grid(machine, model, mids, y_ref)
            if red is not None:
                mid = reduce_pose_data(mid, red)
            validity = check_fit(fm, mids, mid)
            store_validity(fm, validity)
        validity["tolerance"] = s.tolerance
        validity["valid_cells"] = [e <= s.tolerance for e in validity["cell_error"]]
        fm.validity = validity
        fm.identification_time = time.process_time() - c0
        return fm

    def _constant_rows(self, data) -> None:
        """Sensor rows that do not depend on the pose (scales, encoders, motors, screws, meshes) and
        their offsets; the pose rows ``P`` and offsets."""
        c = self.coef
        Cq0, Cv0 = c["C_q"][0], c["C_v"][0]
        off = np.mean(data["y0"] - np.einsum("jyw,jw->jy", data["C_q"], data["w0"]), axis=0)
        var = np.max(np.abs(data["C_q"] - Cq0[None]), axis=(0, 2)) / np.maximum(np.max(np.abs(Cq0), axis=1), 1e-300)
        c["Cq0"], c["Cv0"], c["y_off"], c["row_variation"] = Cq0, Cv0, off, var
        o = self.outputs
        y_rows = [o.index(f"scale:{n}") for n in self.machine.axis_drives("Y")]
        a_rows = sorted({o.index(f"encoder:{self.machine.drives[n].location}") for n in self.machine.axis_drives("A")})
        c["P_pose"] = np.vstack([Cq0[y_rows].mean(axis=0), Cq0[a_rows].mean(axis=0)])
        # the clamping-face centre in the bridge frame (the nominal WCP of a pose, see sensors)
        from ...mbs_models.assembly import bridge_rotation

        tcp0 = np.array([data["y0"][0][o.index(f"wcp:{k}")] - data["y0"][0][o.index(f"tcp_wcp:{k}")] for k in "xyz"])
        c["clamp"] = bridge_rotation(float(self.grid[0])).T @ (tcp0 - np.array([0.0, self.y_ref, 0.0]))
        c["p_off"] = np.array([off[y_rows].mean(), off[a_rows].mean()])

    def linearization(self, a: float, y: float | None = None):
        """``M, K, D, B, C_q, C_v`` of the identification at bridge angle ``a`` (rad), in the
        coordinates ``w`` (inputs :attr:`inputs`, sensor rows :attr:`outputs`); with ``y`` (m) the
        machine at that Y: the screws with the stiffness law's value there in ``K`` (the one
        dependence on Y of these coordinates besides the rigid motion, module docstring), as the
        engine runs it (:meth:`stiffness_change`); None: at the identification's Y, ``y_ref``."""
        c = self.coef
        M, K, D, B = self._matrices(a)
        if y is not None:
            K = K + self.stiffness_change(y)
        return M, K, D, B, trig_value(c["C_q"], a), trig_value(c["C_v"], a)

    def _matrices(self, a: float):
        c = self.coef
        M = trig_value(c["M"], a)
        return 0.5 * (M + M.T), trig_value(c["K"], a), trig_value(c["D"], a), trig_value(c["B"], a)


    def restricted(self, y_range=None, tolerance: float | None = None, y_margin: float | None = None) -> "FastMachine":
        """A copy with a narrower Y range and/or another tolerance or Y margin (the identification
        and the sampled tables are shared; the cells are re-judged against the tolerance)."""
        lo, hi = self.y_range if y_range is None else (float(v) for v in y_range)
        if not (self.y_range[0] <= lo <= hi <= self.y_range[1]):
            raise ValueError(f"y_range {y_range!r}: expected a part of the identified {self.y_range!r}")
        s = self.settings
        s = replace(s, tolerance=s.tolerance if tolerance is None else float(tolerance),
                    y_margin=s.y_margin if y_margin is None else float(y_margin), y_ref=self.y_ref)
        v = dict(self.validity, tolerance=s.tolerance,
                 valid_cells=[e <= s.tolerance for e in self.validity["cell_error"]])
        return replace(self, settings=s, y_range=(lo, hi), validity=v)

    def _table_nodes(self) -> np.ndarray:
        step = math.radians(self.settings.table_step_deg)
        if self.a_range is None:
            n = max(int(round(2 * math.pi / step)), 3)
            return 2 * math.pi * np.arange(n) / n
        n = max(int(math.ceil((self.a_range[1] - self.a_range[0]) / step)) + 1, 2)
        return np.linspace(self.a_range[0], self.a_range[1], n)

    # ----------------------------------------------------------------------------- run ---
    @property
    def domain(self) -> dict:
        """The validity domain: Y range (m), A cells (deg) with their error estimate and whether
        they are inside the tolerance."""
        v = self.validity
        edges = list(np.degrees(self.grid)) + ([360.0] if self.a_range is None else [])
        cells = [{"a_deg": (float(edges[i]), float(edges[i + 1])), "error": float(v["cell_error"][i]),
                  "valid": bool(v["valid_cells"][i])} for i in range(len(v["cell_error"]))]
        return {"y_range": self.y_range, "a_cells": cells, "tolerance": self.settings.tolerance}

    def _cell_of(self, a):
        if self.a_range is None:
            width = 2 * math.pi / len(self.grid)
            return np.floor(np.mod(a, 2 * math.pi) / width).astype(int) % len(self.grid)
        return np.clip(np.searchsorted(self.grid, a, side="right") - 1, 0, len(self.grid) - 2)

    def equilibrium(self, pose: Pose) -> tuple[np.ndarray, np.ndarray]:
        """``w`` (absolute) and the holding torques (N m) of the machine at rest at ``pose`` (linear
        meshes, before seating them in the dead band; with the weight compensation)."""
        c = self.coef
        y_ref = self.y_ref
        w = trig_value(c["E"], pose.a) + self.rigid_a * pose.a + self.rigid_y * (pose.y - y_ref)
        u0 = trig_value(c["u0"], pose.a)
        f_wc = self.settings.weight_compensation
        if f_wc:
            # the compensation pushes at the nut interfaces: it relieves the
            # screws (their force and deflection drop by the same share), the slide stays as it is
            m = self.machine
            k = m.y_axis.pitch / (2.0 * math.pi)
            y_drives = m.axis_drives("Y")
            for n in y_drives:
                i = self.inputs.index(n)
                share = 1.0 - f_wc / len(y_drives) * k / u0[i]
                j = self.outputs.index(f"screw:{n}")
                d = c["y_off"][j] + c["Cq0"][j] @ w
                iw = self.names.index(f"motor:{n}")
                w[iw] += d * (share - 1.0) / c["Cq0"][j, iw]
                u0[i] *= share
        return w, u0

    @property
    def y_ref(self) -> float:
        return self.y_range[0] if self.settings.y_ref is None else float(self.settings.y_ref)

    def axis_centre(self, pose: Pose) -> np.ndarray:
        """Global (y, z) of the A axis of the machine at rest at ``pose``, m."""
        return trig_value(self.coef["axis_centre"], pose.a) + np.array([pose.y - self.y_ref, 0.0])

    def start_model(self, pose: Pose) -> FastStart:
        """The start state as a caller building a bank needs it (drives and holding torques)."""
        _, u0 = self.equilibrium(pose)
        drives = {n: FastDrive(n, self.machine.drives[n].axis, self.machine.drives[n].location) for n in self.inputs}
        return FastStart(pose=pose, drives=drives, holding_torques=u0, fast=self)

    def friction_elements(self) -> tuple:
        """The Coulomb friction of the guides (whole slide) and of the bearings (both) as friction
        elements (:mod:`feeddrive.physics.friction`): the machine's (:meth:`Machine.friction`), or
        the settings' ``guide_coulomb``, ``guide_presliding_range``, ``guide_presliding_damping``,
        ``bearing_coulomb``, ... where given."""
        from ...physics.friction import CoulombFriction

        s, m = self.settings, self.machine

        def element(law, prefix):
            given = [getattr(s, f"{prefix}_{k}") for k in ("coulomb", "presliding_range", "presliding_damping")]
            own = (law.force, law.presliding_range, law.damping)
            return CoulombFriction(*(o if g is None else g for g, o in zip(given, own)))

        return element(m.friction("Y"), "guide"), element(m.friction("A"), "bearing")

    def start_state(self, pose: Pose, backlash: bool | None = None) -> np.ndarray:
        """``x0 = [w, 0]``: at rest at ``pose``, every loaded mesh seated on its flank."""
        t = self.kernel_tables(backlash)
        w, _ = self.equilibrium(pose)
        w = w.copy()
        for j, nm in enumerate(t["channel_names"]):
            if not nm.startswith("dead_band:"):
                continue
            d = t["CH_off"][j] + t["CH_row"][j] @ w
            stiff, half = t["CH_par"][j, 0], t["CH_par"][j, 2]
            if abs(d) * stiff < 1e-9:
                continue
            drive = nm.split(":", 1)[1]
            iw = self.names.index(f"rotor:{drive}")
            w[iw] += math.copysign(half, d) / t["CH_row"][j, iw]
        for j, nm in enumerate(t["channel_names"]):
            if nm.startswith("screw_law:"):  # the screw carries its load at the law's stiffness
                d = t["CH_off"][j] + t["CH_row"][j] @ w
                iw = self.names.index(f"motor:{nm.split(':', 1)[1]}")
                w[iw] += d * (t["CH_par"][j, 0] / self.screw_stiffness_at(pose.y) - 1.0) / t["CH_row"][j, iw]
        return np.concatenate([w, np.zeros_like(w)])

    def _check_pose(self, pose: Pose) -> None:
        lo, hi = self.y_range
        if not lo - 1e-9 <= pose.y <= hi + 1e-9:
            raise FastDomainError(f"start pose {pose.label()}: Y outside the identified range {lo:g}..{hi:g} m")
        if self.a_range is not None and not self.a_range[0] - 1e-9 <= pose.a <= self.a_range[1] + 1e-9:
            raise FastDomainError(f"start pose {pose.label()}: A outside the identified range "
                                  f"{math.degrees(self.a_range[0]):g}..{math.degrees(self.a_range[1]):g} deg")

    def simulate(self, bank, t_end: float, start: Pose = Pose(), backlash: bool | None = None,
                 output_step: float | None = None, plant=None) -> SimulationResult:
        """Closed-loop run of ``t_end`` s from rest at ``start`` with the controller bank ``bank``.

        The bank (a :class:`feeddrive.control.bank.ControllerBank`, with or without
        measuring-function excitation, e.g. the simulated FRF measurement of
        :func:`feeddrive.studies.frf.measurement.simulated_axis_frfs`) is reset and stepped once per
        current cycle, compiled; drives it does not control keep the holding torques of the start
        pose. Returns a :class:`~.exudyn_engine.SimulationResult` with the
        Exudyn engine's signals plus ``pose:Y`` (m) and ``pose:A`` (rad), ``model``
        ``"flexible-fast"``; its ``coupling`` attribute holds the engine name, settings, domain
        and the run's domain check. ``output_step`` (s; rounded to a whole number of plant steps,
        at least one): the signals at that step only (the result's ``step``); None: at every plant
        step. The torques are those of every current cycle. ``plant``: a function of the run's
        plant tables (:class:`~.kernel.FastTables`) returning the tables to run, e.g. the model
        perturbed within its uncertainty (:mod:`.estimate`); None: the identified ones.

        Raises
        ------
        FastDomainError
            The run left the identified domain (Y range, A range, or an A cell whose error
            estimate exceeds the tolerance); the message names time and pose.
        SimulationError
            Non-finite state.
        """
        from ...control import bank_kernel
        from ..exudyn_coupling import CouplingError, steps_for
        from .kernel import run_fast_loop

        if not bank_kernel.available():
            raise ValueError(f"FastMachine.simulate: the fast engine needs numba, which is not installed: "
                             f"{bank_kernel.NUMBA_EXTRA}")
        if not bank_kernel.supports(bank):
            raise ValueError(f"FastMachine.simulate: expected a feeddrive.control.ControllerBank, got "
                             f"{type(bank).__module__}.{type(bank).__qualname__}")
        self._check_pose(start)
        s = self.settings
        Tc = self.machine.sampling.current_cycle
        if abs(bank.cycle - Tc) > 1e-12 * Tc:
            raise CouplingError(f"bank cycle {bank.cycle!r} s differs from the machine's current cycle {Tc!r} s")
        drives = self.inputs
        unknown = [n for n in bank.drive_names if n not in drives]
        if unknown:
            raise CouplingError(f"controller bank drives {unknown} are not drives of the machine {drives}")
        order = [drives.index(n) for n in bank.drive_names]
        a_lo, a_hi = self.a_range if self.a_range is not None else (-np.inf, np.inf)
        tables = self.fast_tables(backlash, y_lo=self.y_range[0] - s.y_margin, y_hi=self.y_range[1] + s.y_margin,
                                  a_lo=a_lo - 1e-9, a_hi=a_hi + 1e-9)
        if plant is not None:
            tables = plant(tables)
        rows = self.kernel_rows(bank.drive_names, backlash)
        h = self.kernel_tables(backlash)["step"]
        out_every = 1
        if output_step is not None:
            if not (isinstance(output_step, (int, float)) and math.isfinite(output_step) and output_step > 0):
                raise ValueError(f"output_step: expected a time > 0 (s), got {output_step!r}")
            out_every = max(1, int(round(float(output_step) / h)))
        n = steps_for(t_end, Tc) * s.substeps
        x0 = self.start_state(start, backlash)
        _, u0 = self.equilibrium(start)
        bank.reset()
        wall0, cpu0 = time.perf_counter(), time.process_time()
        status, k, OUT, U, _, info = run_fast_loop(bank, n, s.substeps, tables, rows, x0, u0, order,
                                                   out_every=out_every)
        wall = time.perf_counter() - wall0
        if status == 2:
            raise SimulationError(f"fast engine: non-finite state at t = {k * h:.6g} s (start {start.label()})")
        if status == 3:
            raise FastDomainError(f"fast engine: the run left the identified domain at t = {k * h:.6g} s, pose "
                                  f"Y = {info[1]:.6g} m, A = {math.degrees(info[2]):.6g} deg (domain: Y "
                                  f"{self.y_range[0]:g}..{self.y_range[1]:g} m"
                                  + ("" if self.a_range is None else
                                     f", A {math.degrees(self.a_range[0]):g}..{math.degrees(self.a_range[1]):g} deg")
                                  + ")")
        signals = self._kernel_signals(OUT, start)
        cells = np.unique(self._cell_of(signals["pose:A"]))
        bad = [int(i) for i in cells if not self.validity["valid_cells"][int(i)]]
        check = {"a_cells_visited": [int(i) for i in cells], "max_cell_error": float(max(
            self.validity["cell_error"][int(i)] for i in cells)), "tolerance": s.tolerance,
            "y_min": float(signals["pose:Y"].min()), "y_max": float(signals["pose:Y"].max())}
        if bad:
            cells_deg = [self.domain["a_cells"][i]["a_deg"] for i in bad]
            raise FastDomainError(f"fast engine: the run visits A cells {cells_deg} "
                                  f"whose interpolation error exceeds the tolerance {s.tolerance:g}")
        info_out = {"engine": ENGINE_NAME, "settings": asdict(s), "y_range": self.y_range,
                    "a_range_deg": None if self.a_range is None else tuple(math.degrees(v) for v in self.a_range),
                    "domain_check": check, "channels": list(self.kernel_tables(backlash)["channel_names"]),
                    "step": h, "cpu_time": time.process_time() - cpu0}
        torque = U[::s.substeps].copy()
        torque_t = Tc * np.arange(len(torque))
        ho = h * out_every
        return SimulationResult(t=ho * np.arange(OUT.shape[1]), signals=signals, drive_names=drives,
                                torque_t=torque_t, torque=torque, wall_time=wall, steps=n, step=ho, pose=start,
                                model="flexible-fast",
                                controller_log=getattr(bank, "log", None), coupling=info_out)

    def tool_point(self, pose: Pose) -> np.ndarray:
        """The tool centre point of a run started at ``pose``: the nominal workpiece centre point
        there (global, m), as the Exudyn model's ``tcp`` of a model built at that pose."""
        from ...mbs_models.assembly import bridge_rotation

        return np.array([0.0, pose.y, 0.0]) + bridge_rotation(pose.a) @ self.coef["clamp"]


