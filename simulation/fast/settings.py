"""Settings of the fast engine (:class:`FastSettings`), its name in results, and the error of a run
that leaves the identified domain."""
from __future__ import annotations

from dataclasses import dataclass

from ..result import SimulationError

__all__ = ["FastSettings", "FastDomainError", "ENGINE_NAME"]

ENGINE_NAME = "fast-pose-scheduled-zoh"


class FastDomainError(SimulationError):
    """A fast-engine run left the domain in which its identification is valid."""


@dataclass(frozen=True)
class FastSettings:
    """Settings of :class:`FastMachine` (identification and run).

    Parameters
    ----------
    n_a : int
        Identification poses on the A range (equally spaced; full circle: ``360 / n_a`` deg apart).
    harmonics : int
        Degree of the trigonometric series in A.
    table_step_deg : float
        Spacing of the sampled-matrix table in A, deg. The blend's error shows first in the
        smallest responses: the Y axis's disturbance by an A move (17 nm on the default move
        with the polynomial) is 2.1 % off the converged Exudyn run at 2 deg, 0.08 % at 1 deg
        (``bench/bench_fast_engine.py compare --table-step-deg``); the speed is the same.
    tolerance : float
        Largest admissible ``interpolation_error`` (relative) of a cell of the domain.
    substeps : int
        Plant steps per current cycle (1: the bank's exact ZOH).
    update_every : int
        Plant steps between renewals of the blended matrices and of the velocity-quadratic forces
        (held between them: the forces of an eccentric load at speed follow A'^2). Against
        converged Exudyn on the joint move Y 0.2 -> 0.35 m with A 60 -> 100 deg,
        ``poly_structural``'s Y peak following error is 2.4 % off at 64 steps, 0.15 % at 16,
        0.08 % at 8 (``bench/bench_fast_fidelity.py``); each renewal costs about three plant steps.
    coriolis : bool
        Include the velocity-quadratic forces of ``M(A)``.
    rigid_quadratic : bool
        With ``coriolis``: include the velocity-quadratic forces of the axes' rigid motions that
        ``M(A)`` does not hold, measured on the Exudyn machine (:mod:`.quadratic`): the centrifugal
        load of the turning bridge on its deformation, and the cancellation of the force of a Y
        rate with an A rate on the bridge's modes. Without them, ``poly_structural``'s WCP
        dynamic RMS deviation on the joint move Y 0.2 -> 0.35 m with A 60 -> 100 deg is 19.5 %
        below converged Exudyn, with them 0.19 % (``bench/bench_fast_fidelity.py table
        --machines reference --moves issue [--fast-settings '{"rigid_quadratic": false}']``).
    backlash : bool
        Gear dead band per mesh (``a_axis.backlash``).
    guide_coulomb, guide_presliding_range, guide_presliding_damping : float or None
        Coulomb friction of the Y guides (N, whole slide, split over the columns), its pre-sliding
        range (m) and bristle damping (N s/m); None: the machine's ``y_axis.guide_coulomb``,
        ``y_axis.presliding_range``, ``y_axis.presliding_damping``.
    bearing_coulomb, bearing_presliding_range, bearing_presliding_damping : float or None
        Coulomb friction of the A bearings (N m, both together), its pre-sliding range (rad) and
        bristle damping (N m s/rad); None: the machine's ``a_axis.bearing_coulomb``,
        ``a_axis.presliding_range``, ``a_axis.presliding_damping``.
    weight_compensation : float
        Constant upward force on the slide (N, split over the nuts of the Y drives).
    screw_stiffness : tuple of (float, float) or None
        Axial stiffness law of each ball screw over the nut position, ``((Y, k), ...)`` (m, N/m,
        Y ascending; linear between the points, held beyond them); None: the machine's law
        (``y_axis.screw``, sampled every 25 mm over the Y range and its margin), or no law for a
        constant ``y_axis.screw_stiffness``.
    y_ref : float or None
        Y of the identification poses, m (default: the low end of ``y_range``).
    y_margin : float
        A run may leave the Y range by this much (following error, overshoot), m.
    reduce_hz : float or None
        Reduction of the modal coordinates (:mod:`.reduce`): fixed-interface modes up to
        this frequency (Hz) plus the static shapes; None: all modal coordinates.
    """

    n_a: int = 12
    harmonics: int = 2
    table_step_deg: float = 1.0
    tolerance: float = 2e-3
    substeps: int = 1
    update_every: int = 16
    coriolis: bool = True
    rigid_quadratic: bool = True
    backlash: bool = True
    guide_coulomb: float | None = None
    guide_presliding_range: float | None = None
    guide_presliding_damping: float | None = None
    bearing_coulomb: float | None = None
    bearing_presliding_range: float | None = None
    bearing_presliding_damping: float | None = None
    weight_compensation: float = 0.0
    screw_stiffness: tuple | None = None
    y_ref: float | None = None
    y_margin: float = 1e-3
    reduce_hz: float | None = None
