"""Plant-free closed-loop simulator for tests and quick studies (pure numpy, no Exudyn).

A linear mechanical plant is given as continuous matrices ``x' = A x + B M`` (``M``: the drives'
motor torques, N m) with outputs per drive ``motor_angle = C_angle x`` (rad),
``motor_speed = C_speed x`` (rad/s) and ``load_position = C_load x`` (m or rad). It is discretised
with a zero-order hold at the bank's current cycle (exact for the held cycle-mean torque the
bank returns) and stepped alternately with :meth:`ControllerBank.step`.

Optional friction (``LinearPlant.friction``): per entry ``(i, element, m)`` a friction element
(:class:`feeddrive.physics.friction.CoulombFriction`, Coulomb friction with pre-sliding) acting on
the velocity state ``x_i`` of a body of mass (or inertia) ``m``, the acceleration ``-F / m``; the
element's step (:meth:`~feeddrive.physics.friction.CoulombFriction.step`) per plant step with the
velocity of the step's start held, its bristle state carried from step to step (starting
unloaded), its force held over the step (explicit, symplectic; accurate while ``sigma_0 T^2 / m``
and ``sigma_1 T / m`` are well below 1: below 1e-3 for the reference machine's axes).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from ..physics.friction import CoulombFriction
from .discretize import zoh

__all__ = ["LinearPlant", "rigid_inertia", "two_mass", "star", "combine", "machine_plant", "simulate_lumped_plant", "LumpedPlantResult"]


@dataclass(frozen=True)
class LinearPlant:
    """Continuous linear mechanics (see the module docstring); matrices as float arrays."""
    A: np.ndarray
    B: np.ndarray
    C_angle: np.ndarray
    C_speed: np.ndarray
    C_load: np.ndarray
    friction: tuple = ()

    def __post_init__(self):
        object.__setattr__(self, "friction", tuple((int(i), f, float(m)) for i, f, m in self.friction))
        for i, f, m in self.friction:
            if not (0 <= i < np.shape(self.A)[0] and isinstance(f, CoulombFriction) and m > 0):
                raise ValueError(f"LinearPlant: friction: expected (state index, CoulombFriction, mass > 0), "
                                 f"got {(i, f, m)}")
        for k in ("A", "B", "C_angle", "C_speed", "C_load"):
            object.__setattr__(self, k, np.atleast_2d(np.asarray(getattr(self, k), dtype=float)))
        n, m = self.B.shape
        if self.A.shape != (n, n):
            raise ValueError(f"LinearPlant: A: expected shape {(n, n)}, got {self.A.shape}")
        for k in ("C_angle", "C_speed", "C_load"):
            if getattr(self, k).shape != (m, n):
                raise ValueError(f"LinearPlant: {k}: expected shape {(m, n)}, got {getattr(self, k).shape}")

    @property
    def n_drives(self) -> int:
        return self.B.shape[1]

    def rest_state(self, torques, load_position=0.0) -> np.ndarray:
        """The state at rest under the constant motor torques ``torques`` (N m, per drive) with the
        direct measuring systems reading ``load_position`` (m or rad, scalar or per drive): the
        solution of ``A x + B M = 0``, ``C_load x = load_position`` (e.g. the motors of a main-sub
        pair twisted against each other by its tension).

        Raises ValueError when there is none (a net torque on a free body, or inconsistent
        positions).
        """
        M = np.asarray(torques, dtype=float).reshape(-1)
        if M.shape != (self.n_drives,):
            raise ValueError(f"LinearPlant.rest_state: expected {self.n_drives} torques, got {M.shape}")
        target = np.broadcast_to(np.asarray(load_position, dtype=float), (self.n_drives,))
        lhs = np.vstack([self.A, self.C_load])
        rhs = np.concatenate([-self.B @ M, target])
        x, *_ = np.linalg.lstsq(lhs, rhs, rcond=None)
        scale = max(float(np.max(np.abs(rhs))), 1e-300)
        if np.max(np.abs(lhs @ x - rhs)) > 1e-9 * scale:
            raise ValueError("LinearPlant.rest_state: the plant has no rest state under these torques "
                             f"({M.tolist()} N m) at the load positions {target.tolist()}")
        return x

    def discretize(self, T_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Zero-order-hold discretisation ``(A_d, B_d)`` over ``T_s`` (s), via the augmented matrix exponential."""
        return zoh(self.A, self.B, T_s)


def rigid_inertia(J: float, motor_per_load: float = 1.0, damping: float = 0.0) -> LinearPlant:
    """One drive on a rigid inertia ``J`` (kg m^2, motor side) with viscous ``damping`` (N m s/rad).

    States ``[angle, speed]``; load position = angle / motor_per_load.
    """
    return LinearPlant(A=[[0.0, 1.0], [0.0, -damping / J]], B=[[0.0], [1.0 / J]],
                       C_angle=[[1.0, 0.0]], C_speed=[[0.0, 1.0]], C_load=[[1.0 / motor_per_load, 0.0]])


def two_mass(J_M: float, J_L: float, c: float, d: float = 0.0, motor_per_load: float = 1.0,
             d_L: float = 0.0) -> LinearPlant:
    """One drive on a two-mass oscillator, all motor side.

    ``J_M``, ``J_L`` (kg m^2), shaft stiffness ``c`` (N m/rad), damping ``d`` (N m s/rad), load
    viscous friction ``d_L``. States ``[phi_M, w_M, phi_L, w_L]``; the direct measuring system
    reads ``phi_L / motor_per_load``.
    """
    A = [[0, 1, 0, 0],
         [-c / J_M, -d / J_M, c / J_M, d / J_M],
         [0, 0, 0, 1],
         [c / J_L, d / J_L, -c / J_L, -(d + d_L) / J_L]]
    return LinearPlant(A=A, B=[[0], [1 / J_M], [0], [0]], C_angle=[[1, 0, 0, 0]], C_speed=[[0, 1, 0, 0]],
                       C_load=[[0, 0, 1 / motor_per_load, 0]])


def star(motor_inertias: Sequence[float], stiffness: Sequence[float], load_inertia: float,
         motor_per_load: Sequence[float], damping: Sequence[float] | float = 0.0,
         load_damping: float = 0.0) -> LinearPlant:
    """Several drives, each motor tied by its own spring to one common rigid load, load side.

    Parameters (load side: m, kg, N/m for a linear axis; rad, kg m^2, N m/rad for a rotary one)
    ----------
    motor_inertias : motor inertias, kg m^2 (motor side; reflected with motor_per_load^2)
    stiffness : spring of each drive to the load, load side
    load_inertia : common load mass or inertia
    motor_per_load : per drive, motor angle per load unit
    damping : spring damping per drive, load side; load_damping: viscous load friction

    States ``[x_1, v_1, ..., x_n, v_n, x_L, v_L]`` (load units); torque M_i acts as force M_i * mpl_i.
    """
    n = len(motor_inertias)
    damping = np.broadcast_to(np.asarray(damping, dtype=float), (n,))
    N = 2 * n + 2
    A = np.zeros((N, N))
    B = np.zeros((N, n))
    Ca, Cs, Cl = np.zeros((n, N)), np.zeros((n, N)), np.zeros((n, N))
    L = 2 * n
    A[L, L + 1] = 1.0
    A[L + 1, L + 1] -= load_damping / load_inertia
    for i, (J, c, g, dd) in enumerate(zip(motor_inertias, stiffness, motor_per_load, damping)):
        m = J * g * g
        x, v = 2 * i, 2 * i + 1
        A[x, v] = 1.0
        A[v, x] -= c / m
        A[v, L] += c / m
        A[v, v] -= dd / m
        A[v, L + 1] += dd / m
        A[L + 1, L] -= c / load_inertia
        A[L + 1, x] += c / load_inertia
        A[L + 1, L + 1] -= dd / load_inertia
        A[L + 1, v] += dd / load_inertia
        B[v, i] = g / m
        Ca[i, x] = g
        Cs[i, v] = g
        Cl[i, L] = 1.0
    return LinearPlant(A, B, Ca, Cs, Cl)


def combine(*plants: LinearPlant) -> LinearPlant:
    """Uncoupled plants side by side (block diagonal); drives in the order given."""
    N = sum(p.A.shape[0] for p in plants)
    n = sum(p.n_drives for p in plants)
    A, B = np.zeros((N, N)), np.zeros((N, n))
    Ca, Cs, Cl = np.zeros((n, N)), np.zeros((n, N)), np.zeros((n, N))
    o = d = 0
    for p in plants:
        s, m = p.A.shape[0], p.n_drives
        A[o:o + s, o:o + s] = p.A
        B[o:o + s, d:d + m] = p.B
        Ca[d:d + m, o:o + s] = p.C_angle
        Cs[d:d + m, o:o + s] = p.C_speed
        Cl[d:d + m, o:o + s] = p.C_load
        o, d = o + s, d + m
    return LinearPlant(A, B, Ca, Cs, Cl)


def machine_plant(machine, y: float = 0.0) -> LinearPlant:
    """A linear test plant of a machine's drives (file order): one :func:`star` per axis.

    The Coulomb friction of the axes (:meth:`Machine.friction`: ``y_axis.guide_coulomb`` on the
    slide, ``a_axis.bearing_coulomb`` on the bridge, ``LinearPlant.friction``).

    Y: the drives' screws (each of the axial stiffness at the slide position ``y``, m,
    ``y_axis.screw_stiffness_at(y)``) to slide + bridge (``m_Y + m_L``),
    guide friction; A: each drive tied with half its side's ``gear_stiffness`` to the bridge
    (``J_L + m_L e^2``), bearing friction. No gravity, tilt, backlash or coupling of the axes;
    for controller tests, not a machine model.
    """
    names = tuple(machine.drives)
    blocks, friction, offset = [], [], 0
    for axis in ("Y", "A"):
        ds = machine.axis_drives(axis)
        if not ds:
            continue
        mpl = machine.motor_per_load(axis)
        J = [machine.drives[n].motor.inertia for n in ds]
        if axis == "Y":
            c = [float(machine.y_axis.screw_stiffness_at(y))] * len(ds)
            dmp = machine.y_axis.screw_damping
            load, ld = machine.slide.mass + machine.bridge.mass, machine.y_axis.guide_friction
        else:
            per_side = {}
            for n in ds:
                per_side[machine.drives[n].location] = per_side.get(machine.drives[n].location, 0) + 1
            c = [machine.a_axis.gear_stiffness / per_side[machine.drives[n].location] for n in ds]
            dmp = machine.a_axis.gear_damping / 2.0
            load = machine.bridge.inertia + machine.bridge.mass * machine.bridge.eccentricity ** 2
            ld = machine.a_axis.bearing_friction
        blocks.append((ds, star(J, c, load, [mpl] * len(ds), dmp, ld)))
        element = machine.friction(axis)
        if element.active:  # on the load's velocity, the last state of the star
            friction.append((offset + 2 * len(ds) + 1, element, load))
        offset += 2 * len(ds) + 2
    N = sum(p.A.shape[0] for _, p in blocks)
    n = len(names)
    A, B = np.zeros((N, N)), np.zeros((N, n))
    Ca, Cs, Cl = np.zeros((n, N)), np.zeros((n, N)), np.zeros((n, N))
    o = 0
    for ds, p in blocks:
        s = p.A.shape[0]
        cols = [names.index(d) for d in ds]
        A[o:o + s, o:o + s] = p.A
        B[o:o + s, cols] = p.B
        Ca[cols, o:o + s] = p.C_angle
        Cs[cols, o:o + s] = p.C_speed
        Cl[cols, o:o + s] = p.C_load
        o += s
    return LinearPlant(A, B, Ca, Cs, Cl, friction=tuple(friction))


@dataclass(frozen=True)
class LumpedPlantResult:
    """``t`` (n,) s; ``x`` (n, n_states) plant states at ``t``; ``torque`` (n, n_drives) N m held from ``t``."""
    t: np.ndarray
    x: np.ndarray
    torque: np.ndarray


def simulate_lumped_plant(bank, plant: LinearPlant, t_end: float, x0=None,
             disturbance: Callable[[float], np.ndarray] | None = None, n_cycles: int = 1,
             load_forces: Sequence[tuple[int, float, Callable[[float], float]]] = ()) -> LumpedPlantResult:
    """Run ``bank`` on ``plant`` from ``bank``'s current state for ``t_end`` seconds.

    ``x0``: the plant's initial state; None: at rest under the bank's present torques with the
    loads at 0 (:meth:`LinearPlant.rest_state`; after a reset the bank's initial torques, e.g. a
    main-sub pair's tension), so that a bank at rest starts a plant at rest.
    ``disturbance(t)`` adds motor torques (N m, per drive) held over each step. ``n_cycles``
    current cycles are taken per bank call (the plant is stepped with the returned mean torque).
    ``load_forces``: per entry ``(i, m, F)`` a force ``F(t)`` (N or N m, a function of the step's
    start time, held over the step) acting as ``-F / m`` on the velocity state ``x_i`` of a body of
    mass (or inertia) ``m``, as a friction element of :attr:`LinearPlant.friction` does: a given
    friction force in place of the law.
    """
    if plant.n_drives != len(bank.drive_names):
        raise ValueError(f"simulate_lumped_plant: the plant has {plant.n_drives} inputs, the bank {len(bank.drive_names)} drives")
    T = bank.cycle * n_cycles
    Ad, Bd = plant.discretize(T)
    idx = [i for i, _, _ in plant.friction]
    given = [(int(i), float(m), F) for i, m, F in load_forces]
    if any(not (0 <= i < plant.A.shape[0] and m > 0 and callable(F)) for i, m, F in given):
        raise ValueError(f"simulate_lumped_plant: load_forces: expected (state index, mass > 0, function of t), "
                         f"got {list(load_forces)!r}")
    cols = idx + [i for i, _, _ in given]
    if cols:
        E = np.zeros((plant.A.shape[0], len(cols)))
        E[cols, range(len(cols))] = 1.0
        _, Ed = zoh(plant.A, E, T)
        elements = [f for _, f, _ in plant.friction]
        inv_mass = np.array([1.0 / m for _, _, m in plant.friction] + [1.0 / m for _, m, _ in given])
        states = [f.initial_state() for f in elements]
        acc = np.empty(len(cols))
    n = int(round(t_end / T))
    x = plant.rest_state(bank.torques) if x0 is None else np.asarray(x0, dtype=float).copy()
    xs = np.empty((n, x.size))
    tq = np.empty((n, plant.n_drives))
    ts = np.empty(n)
    Ca, Cs, Cl = plant.C_angle, plant.C_speed, plant.C_load
    t0 = bank.n_calls * bank.cycle
    for k in range(n):
        t = t0 + k * T
        M = bank.step(t, Ca @ x, Cs @ x, Cl @ x, n_cycles=n_cycles)
        ts[k], xs[k], tq[k] = t, x, M
        if disturbance is not None:
            M = M + np.asarray(disturbance(t), dtype=float)
        if cols:
            for j, (i, f) in enumerate(zip(idx, elements)):
                force, states[j] = f.step(x[i], T, states[j])
                acc[j] = force * inv_mass[j]
            for j, (_, _, F) in enumerate(given, start=len(idx)):
                acc[j] = float(F(t)) * inv_mass[j]
            x = Ad @ x + Bd @ M - Ed @ acc
        else:
            x = Ad @ x + Bd @ M
    return LumpedPlantResult(ts, xs, tq)
