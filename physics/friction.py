"""The friction element: one law of friction at one contact, for every engine and both feedforwards.

A friction element gives the friction force ``F`` (N, or N m for a rotary contact) at the relative
velocity ``v`` (m/s or rad/s) of the two bodies it joins, in the sense of ``v``: the moving body
feels ``-F``, the body it slides on ``+F``. The law is Coulomb friction with an elastic pre-sliding
range: a bristle of stiffness ``sigma_0 = F_c / z_c`` and damping ``sigma_1`` in series with a
Coulomb slider (the elasto-plastic, "reset integrator" friction model), its internal state the
bristle's deflection ``z`` (m or rad, ``|z| <= z_c``)::

    stick:  F = sigma_0 z + sigma_1 v,   z' = v           while |sigma_0 z + sigma_1 v| <= F_c
    slip:   F = F_c sign(v),             z = z_c sign(v)  (the bristle stays at its limit)

so that a contact at rest is a spring-damper ``sigma_0``, ``sigma_1`` (the pre-sliding of rolling
guides and bearings at small amplitudes) and a sliding contact a constant force ``F_c``. The force
is continuous: it leaves the limit when the motion reverses (stick again from ``+-F_c``). ``z_c``
is the pre-sliding range, the displacement from rest (or from a reversal, half of it) after which
the contact slides. The law is rate-independent except for the bristle damper: its force along a
motion depends on the travelled displacement, not on the speed.

Its users, each through one method of the element:

* time-stepping engines: :meth:`CoulombFriction.step`, the bristle advanced over one step with the
  velocity held over it and its force, held over the step (the lumped plant); the compiled fast engine
  calls :func:`bristle_step`, the same arithmetic compiled by numba, with
  :meth:`~CoulombFriction.kernel_parameters`; the Exudyn machine applies the stick mode as a
  compiled spring-damper (:attr:`~CoulombFriction.stiffness`, :attr:`~CoulombFriction.damping`)
  from an anchor and the slip mode as a load, the mode and the anchor decided before each solver
  step by the same arithmetic (:func:`bristle_step`, :func:`bristle_slides`;
  :mod:`feeddrive.simulation.exudyn_friction`);
* the lumped model's forward simulation: :meth:`~CoulombFriction.value` and
  :meth:`~CoulombFriction.state_rate` (the bristle state integrated with the model's);
* the linearisation: :meth:`~CoulombFriction.rest_stiffness` and
  :meth:`~CoulombFriction.rest_damping` about a state at rest (stick), nothing about sliding;
* the feedforwards: :meth:`~CoulombFriction.along`, the force and its time derivatives along a
  planned motion from rest (orders 0..2): the sliding force once the motion has travelled the
  pre-sliding range, reached through the law's own pre-sliding, so that it has no step;
* the friction measurement of a model fit: :meth:`~CoulombFriction.sliding_force`.

Every method takes and returns the element's internal state (:attr:`~CoulombFriction.n_states`
numbers per contact), and callers keep the state an element starts with
(:meth:`~CoulombFriction.initial_state`: at rest, the bristle unloaded).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

__all__ = ["CoulombFriction", "bristle_advance", "bristle_force", "bristle_slides", "bristle_step", "KERNEL_BRISTLE"]

#: Code of the law in the compiled loops' channel tables.
KERNEL_BRISTLE = 1


def bristle_force(z: float, v: float, force: float, stiffness: float, damping: float) -> float:
    """The force of the law at the bristle deflection ``z`` and the velocity ``v``: the stick force
    ``stiffness z + damping v`` limited to ``+-force``."""
    return min(max(stiffness * z + damping * v, -force), force)


def bristle_advance(z: float, dx: float, v: float, force: float, stiffness: float, damping: float) -> float:
    """The bristle deflection after a travel ``dx`` that ends at the velocity ``v``: ``z + dx`` in
    stick, the limit ``+-force / stiffness`` where the stick force reaches ``force`` in the sense of
    ``v`` (slip). Exact for a velocity held over the travel."""
    if stiffness <= 0.0:
        return 0.0
    limit = force / stiffness
    z1 = min(max(z + dx, -limit), limit)
    f = stiffness * z1 + damping * v
    if v > 0.0 and f >= force:
        return limit
    if v < 0.0 and f <= -force:
        return -limit
    return z1


def bristle_slides(z: float, v: float, force: float, stiffness: float, damping: float) -> bool:
    """True where the contact slips at the bristle deflection ``z`` and the velocity ``v``: the
    stick force ``stiffness z + damping v`` stands at ``force`` in the sense of a non-zero ``v``."""
    f = stiffness * z + damping * v
    return (v > 0.0 and f >= force) or (v < 0.0 and f <= -force)


def bristle_step(v: float, h: float, z: float, force: float, stiffness: float, damping: float):
    """One step of ``h`` seconds with the velocity ``v`` held over it, from the deflection ``z``:
    ``(F, z1)``, ``z1`` the deflection at the step's end (:func:`bristle_advance` over ``v h``) and
    ``F`` its force (:func:`bristle_force` at ``z1``), to be held over the step.

    The held velocity's rectangle rule makes ``z1`` lag the true displacement by half a step, so
    ``F`` is the force of the step's middle, and the pair is symplectic Euler: a mass on the
    bristle keeps its energy (stable for ``omega h < 2``). The force of the bristle at the step's
    start would feed the spring (its amplitude grows by ``omega^2 h^2 / 2`` per step; advanced by
    half a step, by ``omega^2 h^2 / 4``).

    Plain scalar arithmetic that calls nothing, so that numba compiles the same function into the
    fast engine's loop (:mod:`feeddrive.simulation.fast.kernel`).
    """
    if stiffness <= 0.0:
        return 0.0, 0.0
    limit = force / stiffness
    z1 = min(max(z + v * h, -limit), limit)
    f = stiffness * z1 + damping * v
    if v > 0.0 and f >= force:
        z1 = limit
    elif v < 0.0 and f <= -force:
        z1 = -limit
    return min(max(stiffness * z1 + damping * v, -force), force), z1


def _hermite_increments(t: np.ndarray, jet) -> np.ndarray:
    """Displacement between neighbouring samples from the velocity jet ``[v, v', v'']`` (as many
    rows as given): the integral of its Hermite interpolant (exact for a velocity polynomial of
    degree 1, 3 or 5 between the samples)."""
    h = np.diff(t)
    v = jet[0]
    dx = 0.5 * h * (v[:-1] + v[1:])
    if len(jet) == 2:
        dx += h * h / 12.0 * (jet[1][:-1] - jet[1][1:])
    elif len(jet) == 3:
        dx += h * h / 10.0 * (jet[1][:-1] - jet[1][1:]) + h ** 3 / 120.0 * (jet[2][:-1] + jet[2][1:])
    return dx


@dataclass(frozen=True)
class CoulombFriction:
    """Coulomb friction with an elastic pre-sliding range (module docstring).

    Parameters
    ----------
    force : float
        ``F_c``, the sliding friction force (N; N m for a rotary contact), >= 0.
    presliding_range : float
        ``z_c``, the bristle deflection at which the contact slides (m; rad), > 0: the bristle
        stiffness is ``F_c / z_c``.
    damping : float, optional
        ``sigma_1``, the bristle's damping while the contact sticks (N s/m; N m s/rad), >= 0.

    Examples
    --------
    >>> f = CoulombFriction(force=1200.0, presliding_range=5e-6)
    >>> round(f.stiffness)
    240000000
    >>> float(f.value(0.0, [2.5e-6])), float(f.value(0.3, [5e-6]))
    (600.0, 1200.0)
    """
    force: float
    presliding_range: float
    damping: float = 0.0

    #: numbers of internal state per contact: the bristle deflection
    n_states: ClassVar[int] = 1

    def __post_init__(self):
        for name, positive in (("force", False), ("presliding_range", True), ("damping", False)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)) \
                    or not math.isfinite(value) or (value <= 0 if positive else value < 0):
                need = "> 0" if positive else ">= 0"
                raise ValueError(f"CoulombFriction.{name}: expected a finite number {need}, got {value!r}")
            object.__setattr__(self, name, float(value))

    # ---- data -----------------------------------------------------------------------------
    def scaled(self, share: float) -> "CoulombFriction":
        """The same law carrying ``share`` of the force, stiffness and damping (one of several
        equal contacts); the pre-sliding range stays."""
        return CoulombFriction(self.force * float(share), self.presliding_range, self.damping * float(share))

    @property
    def active(self) -> bool:
        """True if the element exerts any force (``force > 0``)."""
        return self.force > 0.0

    @property
    def stiffness(self) -> float:
        """``sigma_0 = F_c / z_c``, the bristle stiffness, N/m (N m/rad)."""
        return self.force / self.presliding_range

    def rest_stiffness(self) -> float:
        """The stiffness of the linearisation about a state at rest (stick): ``sigma_0``."""
        return self.stiffness if self.active else 0.0

    def rest_damping(self) -> float:
        """The damping of the linearisation about a state at rest (stick): ``sigma_1``."""
        return self.damping if self.active else 0.0

    def kernel_parameters(self) -> tuple[int, float, float, float]:
        """``(law code, F_c, sigma_0, sigma_1)`` of the compiled loops (:func:`bristle_step`)."""
        return KERNEL_BRISTLE, self.force, self.stiffness, self.damping

    # ---- the law --------------------------------------------------------------------------
    def initial_state(self) -> np.ndarray:
        """The internal state at rest, ``(n_states,)``: the bristle unloaded."""
        return np.zeros(self.n_states)

    def value(self, v, state):
        """The friction force at the relative velocity ``v`` and the bristle deflection ``state``
        (arrays or floats that broadcast; ``state`` as :meth:`initial_state` gives it), in the
        sense of ``v``."""
        z = np.asarray(state, dtype=float)
        z = z[..., 0] if z.ndim and z.shape[-1] == 1 and z.ndim > np.ndim(v) else z
        return np.clip(self.stiffness * z + self.damping * np.asarray(v, dtype=float), -self.force, self.force)

    def sliding_force(self, v):
        """The force of steady sliding at ``v`` (array or float): ``F_c sign(v)`` (0 at ``v = 0``)."""
        return self.force * np.sign(np.asarray(v, dtype=float))

    def sliding(self, v: float, state) -> bool:
        """True where the contact slips at the relative velocity ``v`` and the bristle deflection
        ``state`` (a float or :meth:`initial_state`'s shape): the stick force ``sigma_0 z + sigma_1
        v`` stands at ``F_c`` in the sense of a non-zero ``v``; False where it sticks (and for an
        inactive element)."""
        if not self.active:
            return False
        z = float(np.asarray(state, dtype=float).reshape(-1)[0])
        return bristle_slides(z, float(v), self.force, self.stiffness, self.damping)

    def state_rate(self, v, state):
        """Time derivative of the bristle deflection at ``v`` (``(n_states,)``): ``v`` while the
        contact sticks, 0 while the stick force stands at ``+-F_c`` in the sense of ``v`` (slip).
        The forward simulation of a model integrates it: the deflection then stays at the point
        where the stick force reached ``F_c``, which gives the same force as the law's jump to the
        limit (the damper's share ``sigma_1 v`` is then held by the deflection)."""
        if not self.active or self.sliding(v, state):
            return np.zeros(1)
        return np.array([float(v)])

    def step(self, v: float, h: float, state):
        """One time step of an engine that holds the velocity over the step: ``(F, next state)``.

        The state advances over the step of ``h`` seconds with the velocity ``v`` held (exact for
        it), and ``F`` is the force of the advanced bristle, to be held over the step
        (:func:`bristle_step`: the force of the step's middle, symplectic; explicit: stable while
        ``sigma_0 h^2 / m`` stays below 4 and ``sigma_1 h / m`` below 2 for the mass ``m`` it acts
        on, accurate while both are well below 1).
        """
        if not self.active:
            return 0.0, np.zeros(1)
        z = float(np.asarray(state, dtype=float).reshape(-1)[0])
        force, z1 = bristle_step(float(v), float(h), z, self.force, self.stiffness, self.damping)
        return force, np.array([z1])

    def along(self, t, jet):
        """The force and its time derivatives along a motion from rest: ``[F, F', F'']`` up to the
        order the jet allows.

        Parameters
        ----------
        t : (N,) array
            Times, s, strictly increasing; the bristle starts unloaded at ``t[0]``.
        jet : sequence of (N,) arrays
            The relative velocity and its time derivatives: ``[v]``, ``[v, v']`` or ``[v, v', v'']``.

        Returns
        -------
        list of (N,) arrays
            ``F`` and its first ``len(jet) - 1`` time derivatives: in stick ``F' = sigma_0 v +
            sigma_1 v'``, ``F'' = sigma_0 v' + sigma_1 v''``, in slip 0. The bristle deflection
            follows the displacement between the samples (the integral of the jet's Hermite
            interpolant) and the slip is taken at the first sample beyond the limit: ``F'`` jumps
            there and ``F''`` holds an impulse, which is left out.
        """
        if not 1 <= len(jet) <= 3:
            raise ValueError(f"CoulombFriction.along: expected the velocity and up to two of its derivatives, "
                             f"got {len(jet)} rows")
        t = np.asarray(t, dtype=float)
        rows = [np.asarray(r, dtype=float) for r in jet]
        n = t.size
        if not self.active:
            return [np.zeros(n) for _ in rows]
        v = rows[0]
        dx = _hermite_increments(t, rows)
        z = np.empty(n)
        zk = 0.0
        z[0] = zk
        F_c, k, d = self.force, self.stiffness, self.damping
        for i in range(1, n):
            zk = bristle_advance(zk, float(dx[i - 1]), float(v[i]), F_c, k, d)
            z[i] = zk
        F = np.clip(k * z + d * v, -F_c, F_c)
        stick = np.abs(k * z + d * v) < F_c
        out = [F]
        if len(rows) > 1:
            out.append(np.where(stick, k * v + d * rows[1], 0.0))
        if len(rows) > 2:
            out.append(np.where(stick, k * rows[1] + d * rows[2], 0.0))
        return out
