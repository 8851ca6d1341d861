"""The schema of a machine file: one frozen dataclass per table, each field with its unit, range
check and meaning (the metadata :mod:`.machine` validates against), the error every problem with a
file raises, and the path-planning limits of an axis.

SI units and radians inside; a key names its unit where it is not SI (``max_speed_rpm``).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from .statics import TENSION_STARTS
from .structure import BridgeStructure, ModalSettings, SlideStructure, StructuralMaterial

__all__ = ["MachineConfigError", "SamplingCfg", "YAxisCfg", "AAxisCfg", "SlideCfg", "BridgeCfg", "LumpedCfg",
           "MotorCfg", "CurrentFilterCfg", "DriveControlCfg", "DriveCfg", "GantryCfg", "MainSubCfg", "StructureCfg",
           "MachineInfo", "EnvironmentCfg", "ScrewCfg", "AxisLimits", "DRIVE_LOCATIONS", "SCREW_BEARINGS"]


class MachineConfigError(ValueError):
    """A machine description is invalid; the message names the file and the dotted key."""

    def __init__(self, source: str, key: str, problem: str):
        self.source, self.key, self.problem = source, key, problem
        where = f"{source}: {key}" if key else source
        super().__init__(f"{where}: {problem}")


def _num(check: str = "positive", doc: str = "", default=dataclasses.MISSING):
    """A float field with a range check: positive, nonnegative, unit (0..1), any."""
    return field(default=default, metadata={"check": check, "doc": doc})


def _count(check: str = "nonnegative", doc: str = "", default=dataclasses.MISSING):
    return field(default=default, metadata={"check": check, "doc": doc, "int": True})


def _choice(*choices: str, default=dataclasses.MISSING, doc: str = ""):
    return field(default=default, metadata={"choices": choices, "doc": doc})


@dataclass(frozen=True)
class MachineInfo:
    name: str
    description: str = ""


@dataclass(frozen=True)
class EnvironmentCfg:
    gravity: float = _num("nonnegative", "m/s^2 along -y", 9.81)


@dataclass(frozen=True)
class SamplingCfg:
    """Controller cycles (s) and dead times (whole samples)."""
    current_cycle: float = _num(doc="s")
    speed_cycle: float = _num(doc="s, whole multiple of current_cycle")
    position_cycle: float = _num(doc="s, whole multiple of speed_cycle")
    interpolator_cycle: float = _num(doc="s, whole multiple of position_cycle")
    measurement_delay: int = _count(doc="samples of each loop's cycle", default=1)
    computation_delay: int = _count(doc="samples of each loop's cycle", default=1)
    setpoint_delay: int = _count(doc="position cycles", default=1)

    def ratio(self, slow: str, fast: str) -> int:
        """Whole-number ratio of two cycles, e.g. ``ratio("speed_cycle", "current_cycle")``."""
        return int(round(getattr(self, slow) / getattr(self, fast)))


#: bearing arrangements of a ball screw (``y_axis.screw.bearing_arrangement``)
SCREW_BEARINGS = ("fixed-free", "fixed-supported", "fixed-fixed")


@dataclass(frozen=True)
class ScrewCfg:
    """Ball-screw geometry of one Y drive: its axial stiffness as a function of the nut position.

    The screw runs along y between a fixed (axially clamped) bearing at the motor end and the
    other end. The nut sits at the distance ``x`` (m) from the fixed bearing, ``x = nut_position +
    Y`` if the fixed bearing is at the bottom (``fixed_end = "bottom"``), ``x = nut_position - Y``
    if it is at the top, with the slide position Y (m). The axial stiffness of the drive (load
    side, N/m) is the nut, the screw and the bearings in series (:meth:`stiffness`):

    * ``fixed-free``: the screw between the fixed bearing and the nut, ``E A / x``, in series with
      the fixed bearing ``bearing_stiffness`` and the nut ``nut_stiffness``;
    * ``fixed-supported``: the supported end is a floating (radial) bearing that carries no axial
      force, so axially the same as fixed-free;
    * ``fixed-fixed``: both ends axially clamped; the two screw sections, each in series with its
      bearing (``bearing_stiffness`` each), act in parallel, ``1 / (1/k_b + x/(E A)) + 1 / (1/k_b
      + (L - x)/(E A))``, which for rigid bearings is ``E A L / (x (L - x))``; then the nut in
      series.

    ``A = pi d^2 / 4`` with the root (core) diameter ``d``. Screw torsion is not included (it
    adds to the motor-side compliance, not to the axial train).

    Parameters
    ----------
    length : float
        L, m, between the bearings (the free end for fixed-free).
    diameter : float
        d, m, root diameter.
    youngs_modulus : float
        E, Pa, screw material.
    bearing_arrangement : str
        One of ``fixed-free``, ``fixed-supported``, ``fixed-fixed``.
    nut_stiffness, bearing_stiffness : float
        Axial stiffness of the (preloaded) nut and of one fixed bearing, N/m.
    nut_position : float
        Distance of the nut from the fixed bearing at Y = 0, m.
    fixed_end : str
        ``bottom`` or ``top``: where the fixed bearing is (x grows or shrinks with Y).
    """
    length: float = _num(doc="m, between the bearings")
    diameter: float = _num(doc="m, root diameter")
    bearing_arrangement: str = _choice(*SCREW_BEARINGS, doc="axial support of the screw ends")
    nut_stiffness: float = _num(doc="N/m, axial, preloaded nut")
    bearing_stiffness: float = _num(doc="N/m, axial, one fixed bearing")
    nut_position: float = _num(doc="m, nut from the fixed bearing at Y = 0")
    fixed_end: str = _choice("bottom", "top", default="bottom", doc="where the fixed bearing is")
    youngs_modulus: float = _num(doc="Pa", default=2.1e11)

    @property
    def axial_rigidity(self) -> float:
        """E A, N (A = pi d^2 / 4 of the root diameter)."""
        return self.youngs_modulus * math.pi * self.diameter ** 2 / 4.0

    def nut_distance(self, y):
        """Distance x (m) of the nut from the fixed bearing at slide position ``y`` (m)."""
        return self.nut_position + y if self.fixed_end == "bottom" else self.nut_position - y

    def stiffness(self, y):
        """Axial stiffness of the drive (nut + screw + bearings in series), N/m, at slide position
        ``y`` (m, float or array); raises ValueError where the nut leaves the screw (x not in (0, L))."""
        x = np.asarray(self.nut_distance(np.asarray(y, dtype=float)), dtype=float)
        if np.any(x <= 0.0) or np.any(x >= self.length):
            raise ValueError(f"nut at x = {np.min(x):g} .. {np.max(x):g} m from the fixed bearing lies outside "
                             f"the screw (0, {self.length:g}) m (y_axis.screw.length, nut_position)")
        ea, kb = self.axial_rigidity, self.bearing_stiffness
        if self.bearing_arrangement == "fixed-fixed":
            k_screw = 1.0 / (1.0 / kb + x / ea) + 1.0 / (1.0 / kb + (self.length - x) / ea)
        else:
            k_screw = 1.0 / (1.0 / kb + x / ea)
        k = 1.0 / (1.0 / k_screw + 1.0 / self.nut_stiffness)
        return float(k) if k.ndim == 0 else k


@dataclass(frozen=True)
class YAxisCfg:
    pitch: float = _num(doc="m/rev")
    screw_damping: float = _num("nonnegative", "N s/m per drive")
    guide_friction: float = _num("nonnegative", "N s/m, viscous, whole slide")
    guide_stiffness: float = _num(doc="N/m per column, normal to the rails")
    sync_limit: float = _num(doc="m, gantry synchronism limit")
    max_velocity: float = _num(doc="m/s")
    max_acceleration: float = _num(doc="m/s^2")
    max_jerk: float = _num(doc="m/s^3")
    screw_stiffness: float = _num("nonnegative", "N/m per drive, axial, constant; 0: from y_axis.screw", 0.0)
    weight_compensation: float = _num("nonnegative", "N, counterbalance force on the slide, up, whole slide", 0.0)
    guide_coulomb: float = _num("nonnegative", "N, Coulomb friction of the guides, whole slide", 0.0)
    guide_shoe_spacing: float = _num("nonnegative", "m, upper to lower guide shoe of a column; 0: structure.slide.beam_height", 0.0)
    presliding_range: float = _num(doc="m, pre-sliding range of the guides' Coulomb friction: the bristle deflection "
                                       "at which they slide (bristle stiffness guide_coulomb / presliding_range)",
                                   default=5e-6)
    presliding_damping: float = _num("nonnegative", "N s/m, damping of the guides' bristles while they stick, "
                                                    "whole slide", 0.0)
    screw: ScrewCfg | None = field(default=None, metadata={"doc": "ball-screw geometry (stiffness vs nut position)"})
    travel: tuple[float, ...] = field(default=(), metadata={"doc": "[min, max] m of the slide; [] unlimited"})

    def screw_stiffness_at(self, y):
        """Axial stiffness per drive, N/m, at slide position ``y`` (m): the constant
        ``screw_stiffness`` if it is given (> 0; it replaces the screw geometry), else
        ``screw.stiffness(y)``."""
        if self.screw_stiffness > 0.0 or self.screw is None:
            return self.screw_stiffness if np.ndim(y) == 0 else np.full(np.shape(y), self.screw_stiffness)
        return self.screw.stiffness(y)

    @property
    def stiffness_varies(self) -> bool:
        """True if the screw stiffness follows the nut position (a screw geometry, no constant)."""
        return self.screw is not None and not self.screw_stiffness > 0.0


@dataclass(frozen=True)
class AAxisCfg:
    gear_ratio: float = _num(doc="motor/load")
    gear_stiffness: float = _num(doc="N m/rad per side, load side")
    gear_damping: float = _num("nonnegative", "N m s/rad per side, load side")
    backlash: float = _num("nonnegative", "rad per mesh, load side (full dead band)")
    bearing_friction: float = _num("nonnegative", "N m s/rad, both bearings")
    sync_limit: float = _num(doc="rad, gantry synchronism limit")
    max_velocity: float = _num(doc="rad/s")
    max_acceleration: float = _num(doc="rad/s^2")
    max_jerk: float = _num(doc="rad/s^3")
    bearing_coulomb: float = _num("nonnegative", "N m, Coulomb friction of both bearings together", 0.0)
    presliding_range: float = _num(doc="rad, pre-sliding range of the bearings' Coulomb friction: the bristle "
                                       "deflection at which they slide (bristle stiffness bearing_coulomb / "
                                       "presliding_range)", default=1e-5)
    presliding_damping: float = _num("nonnegative", "N m s/rad, damping of the bearings' bristles while they stick, "
                                                    "both together", 0.0)
    range: tuple[float, ...] = field(default=(), metadata={"doc": "[min, max] deg of the A axis; [] unlimited"})


@dataclass(frozen=True)
class SlideCfg:
    mass: float = _num(doc="kg, Y carriage")
    screw_distance: float = _num(doc="m, between the guide columns (x = -+screw_distance/2), where the screws of "
                                     "a two-screw slide sit")


@dataclass(frozen=True)
class BridgeCfg:
    mass: float = _num(doc="kg, bridge + load")
    inertia: float = _num(doc="kg m^2 about the centre of mass, parallel to A")
    eccentricity: float = _num("nonnegative", "m, centre of mass from the A axis")


@dataclass(frozen=True)
class LumpedCfg:
    """Overrides of the lumped design model of paper Fig. 4 (keywords of
    :class:`feeddrive.flatness.YAModel`): a key given here replaces the value derived from the
    detailed data (:mod:`feeddrive.config.design_model`); an absent key (None) keeps the derived one."""
    J_MY: float | None = _num(doc="kg m^2, all Y motors", default=None)
    p: float | None = _num(doc="m/rev", default=None)
    c_N: float | None = _num(doc="N/m, screw/nut, all drives, at the design position c_N_y", default=None)
    m_Y: float | None = _num(doc="kg", default=None)
    m_L: float | None = _num(doc="kg", default=None)
    J_L: float | None = _num(doc="kg m^2", default=None)
    e: float | None = _num("nonnegative", "m", None)
    i_G: float | None = _num(doc="-", default=None)
    c_G: float | None = _num(doc="N m/rad, load side, all sides", default=None)
    J_MA: float | None = _num(doc="kg m^2, all A motors", default=None)
    d_y: float | None = _num("nonnegative", "N s/m", None)
    d_L: float | None = _num("nonnegative", "N m s/rad", None)
    d_N: float | None = _num("nonnegative", "N s/m", None)
    d_G: float | None = _num("nonnegative", "N m s/rad", None)
    d_MY: float | None = _num("nonnegative", "N m s/rad", None)
    d_MA: float | None = _num("nonnegative", "N m s/rad", None)
    c_N_y: float | None = _num("any", "m, the design position: slide position Y at which the design model takes "
                                      "c_N where no move gives one (default: mid-travel)", None)
    F_W: float | None = _num("nonnegative", "N, counterbalance force on the slide (up)", None)
    F_c: float | None = _num("nonnegative", "N, Coulomb friction of the Y guides", None)
    z_F: float | None = _num(doc="m, its pre-sliding range", default=None)
    d_F: float | None = _num("nonnegative", "N s/m, its bristle damping", None)
    T_c: float | None = _num("nonnegative", "N m, Coulomb friction of the A bearings", None)
    z_T: float | None = _num(doc="rad, its pre-sliding range", default=None)
    d_T: float | None = _num("nonnegative", "N m s/rad, its bristle damping", None)


@dataclass(frozen=True)
class MotorCfg:
    inertia: float = _num(doc="kg m^2, motor side")
    torque_constant: float = _num(doc="N m/A")
    resistance: float = _num(doc="ohm")
    inductance: float = _num(doc="H")
    peak_torque: float = _num(doc="N m")
    max_speed_rpm: float = _num(doc="rpm")
    dc_link_voltage: float = _num(doc="V", default=600.0)
    rated_torque: float = _num("nonnegative", "N m, continuous (S1) torque at standstill; 0: not given", 0.0)

    @property
    def max_speed(self) -> float:
        """Maximum motor speed in rad/s."""
        return self.max_speed_rpm * 2.0 * math.pi / 60.0

    @property
    def peak_current(self) -> float:
        """Current limit in A (peak torque / torque constant)."""
        return self.peak_torque / self.torque_constant


@dataclass(frozen=True)
class CurrentFilterCfg:
    """A current-setpoint filter.

    ``lowpass``: PT2 with natural frequency ``frequency`` (Hz) and ``damping``.
    ``notch``: general second order (s^2/wz^2 + 2 dz s/wz + 1)/(s^2/wp^2 + 2 dp s/wp + 1) with
    wp = 2 pi ``frequency``, dp = ``damping``, wz = 2 pi ``zero_frequency`` (default: frequency),
    dz = ``zero_damping`` (0: full notch).
    """
    type: str = _choice("lowpass", "notch")
    frequency: float = _num(doc="Hz")
    damping: float = _num(doc="-", default=0.7)
    zero_frequency: float = _num("nonnegative", "Hz, notch only; 0: equal to frequency", 0.0)
    zero_damping: float = _num("nonnegative", "-, notch only", 0.0)


@dataclass(frozen=True)
class DriveControlCfg:
    K_pi: float = _num(doc="V/A")
    T_ni: float = _num(doc="s")
    K_pn: float = _num(doc="N m s/rad")
    T_nn: float = _num(doc="s")
    K_v: float = _num(doc="1/s")
    speed_ffw: float = _num("unit", "0..1", 1.0)
    torque_ffw: float = _num("unit", "0..1", 1.0)
    speed_setpoint_filter: float = _num("nonnegative", "s, PT1 time constant; 0: off", 0.0)
    current_filters: tuple[CurrentFilterCfg, ...] = ()
    emf_precontrol: bool = field(default=False, metadata={"doc": "back-EMF voltage feedforward in the current loop"})
    friction_ffw: float = _num("unit", "0..1, weight of the Coulomb-friction compensation in the feedforward", 0.0)


#: where a drive acts along x (the A axis): ``left`` at negative x, ``right`` at positive x (the
#: guide columns and the bridge ends), ``centre`` at x = 0 (a single Y ball screw between the columns)
DRIVE_LOCATIONS = ("left", "right", "centre")


@dataclass(frozen=True)
class DriveCfg:
    """One drive: its axis, where it acts, its motor and its controller.

    ``location``: a Y drive's ball-screw nut sits on the slide's guide column of that side
    (``left``, ``right``) or, for a single screw, at the middle of the slide (``centre``); an A
    motor drives the gear wheel at that end of the bridge (``left`` or ``right``).
    """
    axis: str = _choice("Y", "A")
    location: str = _choice(*DRIVE_LOCATIONS)
    motor: MotorCfg
    control: DriveControlCfg
    position_feedback: str = _choice("motor", "direct", default="motor", doc="encoder used by the position loop")


@dataclass(frozen=True)
class GantryCfg:
    guide: str
    synchronized: tuple[str, ...]


@dataclass(frozen=True)
class MainSubCfg:
    main: str
    sub: str
    K_pp: float = _num(doc="(rad/s)/(N m)")
    T_np: float = _num(doc="s")
    tension_torque: float = _num("nonnegative", "N m, motor side")
    T_ep: float = _num(doc="s")
    weighting: float = _num("unit", "share of the main", 0.5)
    tension_start: str = _choice(*TENSION_STARTS, default="established",
                                 doc="the tension at t = 0: established (the machine rests with it) or ramped in "
                                     "through the T_ep prefilter from zero")


@dataclass(frozen=True)
class StructureCfg:
    """Geometry, material and modal settings of the flexible bodies (see mbs_models.geometry)."""
    material: StructuralMaterial = StructuralMaterial()
    bridge: BridgeStructure = BridgeStructure()
    slide: SlideStructure = SlideStructure()
    modal: ModalSettings = ModalSettings()


@dataclass(frozen=True)
class AxisLimits:
    """Limits of one axis for path planning.

    Attributes
    ----------
    torque : float
        Peak motor torque, N m, summed over the axis' motors (motor side).
    speed : float
        Maximum motor speed, rad/s.
    velocity, acceleration, jerk : float
        Load-side limits (m/s, m/s^2, m/s^3 for Y; rad/s, rad/s^2, rad/s^3 for A); ``jerk``
        is only used by the s-curves (default: unlimited).
    """
    torque: float
    speed: float
    velocity: float
    acceleration: float
    jerk: float = math.inf

    @classmethod
    def from_object(cls, obj, axis: str) -> "AxisLimits":
        """Read the limits from any object with these attributes (or a mapping; ``jerk`` optional)."""
        values = {}
        for name in ("torque", "speed", "velocity", "acceleration", "jerk"):
            value = obj.get(name) if isinstance(obj, Mapping) else getattr(obj, name, None)
            if value is None:
                if name == "jerk":
                    continue
                raise ValueError(f"limits of axis {axis} lack {name!r}")
            value = float(value)
            if not (value > 0 and (math.isfinite(value) or name == "jerk")):
                raise ValueError(f"limit {axis}.{name} must be positive and finite, got {value}")
            values[name] = value
        return cls(**values)
