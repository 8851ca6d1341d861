"""The lumped design model of a machine: derived from its detailed data, with ``[lumped]`` overrides.

The exact feedforward, the standard feedforward's rigid inertias, the transition-time planning, the
lumped resonances and the deflection feedforward's lumped part all use the lumped Y/A model of
docs/lumped_model.md (the keywords of :class:`feeddrive.flatness.YAModel`). It is derived here,
once, from the detailed data (:func:`derived_lumped`):

=========  ==========================================================================
``J_MY``   the inertias of all Y motors (motor side, with couplings and spindles)
``p``      ``y_axis.pitch``
``c_N``    the axial stiffness of one Y drive at the slide position, times the Y drives
``m_Y``    ``slide.mass``
``m_L``    ``bridge.mass``; ``J_L`` ``bridge.inertia``; ``e`` ``bridge.eccentricity``
``i_G``    ``a_axis.gear_ratio``
``c_G``    ``a_axis.gear_stiffness`` (per side) times the sides carrying A motors
``J_MA``   the inertias of all A motors
``d_y``    ``y_axis.guide_friction``; ``d_L`` ``a_axis.bearing_friction``
``d_N``    ``y_axis.screw_damping`` (per drive) times the Y drives
``d_G``    ``a_axis.gear_damping`` (per side) times the A sides
``d_MY``   0 (the motors' own viscous friction is not a key of the machine); ``d_MA`` 0
``F_W``    ``y_axis.weight_compensation``
``F_c``    ``y_axis.guide_coulomb``, ``z_F`` its ``presliding_range``, ``d_F`` its ``presliding_damping``
``T_c``    ``a_axis.bearing_coulomb``, ``z_T`` its ``presliding_range``, ``d_T`` its ``presliding_damping``
``g``      ``environment.gravity``
=========  ==========================================================================

so that a study that changes any of these keys changes the model with it. The model has one
constant screw stiffness ``c_N``; the machine's follows the nut (``[y_axis.screw]``), so the model
takes it at one slide position: for a move, the middle of the move's Y travel
(:func:`feeddrive.simulation.moves.design_model_for_move`); where no move gives one (``feeddrive
check``, the lumped resonances), the *design position* (:func:`design_position`): the middle of
``y_axis.travel`` (0 without a travel), or ``lumped.c_N_y`` where the file gives it.

A key written in the file's ``[lumped]`` table overrides its derived value, one by one, for
deliberate model-mismatch studies (:func:`design_lumped`); the reports state the overrides
(:func:`overrides`, :func:`describe`). An overridden ``c_N`` holds at the design position and
follows the screw law elsewhere, ``c_N k(y) / k(y_design)``.
"""
from __future__ import annotations

import dataclasses
import math

__all__ = ["DESIGN_KEYS", "derived_lumped", "design_lumped", "design_position", "overrides", "override_table",
           "describe"]

#: The keys of the design model (YAModel keywords, ``g`` from the environment aside).
DESIGN_KEYS = ("J_MY", "p", "c_N", "m_Y", "m_L", "J_L", "e", "i_G", "c_G", "J_MA", "d_y", "d_L", "d_N", "d_G",
               "d_MY", "d_MA", "F_W", "F_c", "z_F", "d_F", "T_c", "z_T", "d_T")


def design_position(machine) -> float:
    """The slide position (m) where the design model takes ``c_N`` when no move gives one:
    ``lumped.c_N_y`` if the file gives it, else the middle of ``y_axis.travel``, else 0."""
    given = machine.lumped_overrides.c_N_y
    if given is not None:
        return float(given)
    travel = machine.y_axis.travel
    return 0.5 * (travel[0] + travel[1]) if travel else 0.0


def derived_lumped(machine, y_pos: float | None = None) -> dict[str, float]:
    """The lumped model as it follows from the detailed data (module docstring), at the slide
    position ``y_pos`` (m; default :func:`design_position`), with gravity ``g``."""
    y, a = machine.axis_drives("Y"), machine.axis_drives("A")
    y_pos = design_position(machine) if y_pos is None else float(y_pos)
    sides = len({machine.drives[n].location for n in a})
    ya, aa = machine.y_axis, machine.a_axis
    return {
        "J_MY": sum(machine.drives[n].motor.inertia for n in y),
        "p": ya.pitch,
        "c_N": float(ya.screw_stiffness_at(y_pos)) * len(y),
        "m_Y": machine.slide.mass,
        "m_L": machine.bridge.mass,
        "J_L": machine.bridge.inertia,
        "e": machine.bridge.eccentricity,
        "i_G": aa.gear_ratio,
        "c_G": aa.gear_stiffness * sides,
        "J_MA": sum(machine.drives[n].motor.inertia for n in a),
        "d_y": ya.guide_friction,
        "d_L": aa.bearing_friction,
        "d_N": ya.screw_damping * len(y),
        "d_G": aa.gear_damping * sides,
        "d_MY": 0.0,
        "d_MA": 0.0,
        "F_W": ya.weight_compensation,
        "F_c": ya.guide_coulomb,
        "z_F": ya.presliding_range,
        "d_F": ya.presliding_damping,
        "T_c": aa.bearing_coulomb,
        "z_T": aa.presliding_range,
        "d_T": aa.presliding_damping,
        "g": machine.environment.gravity,
    }


def overrides(machine) -> dict[str, float]:
    """The keys the file's ``[lumped]`` table gives (overrides of the derived model), file order."""
    table = machine.lumped_overrides
    return {f.name: getattr(table, f.name) for f in dataclasses.fields(table) if getattr(table, f.name) is not None}


def design_lumped(machine, y_pos: float | None = None) -> dict[str, float]:
    """The design model: :func:`derived_lumped` at ``y_pos`` (m; default :func:`design_position`)
    with the ``[lumped]`` overrides applied (YAModel keywords and ``g``)."""
    y_design = design_position(machine)
    y_pos = y_design if y_pos is None else float(y_pos)
    out = derived_lumped(machine, y_pos)
    given = overrides(machine)
    given.pop("c_N_y", None)
    if "c_N" in given and machine.y_axis.stiffness_varies and y_pos != y_design:
        law = machine.y_axis.screw_stiffness_at
        given["c_N"] *= float(law(y_pos)) / float(law(y_design))
    out.update(given)
    return out


def override_table(machine) -> list[dict]:
    """One row per override: ``key``, the file's ``value``, the ``derived`` value (at the design
    position) and ``differs`` (beyond rounding, relative 1e-9)."""
    derived = derived_lumped(machine)
    travel = machine.y_axis.travel
    derived["c_N_y"] = 0.5 * (travel[0] + travel[1]) if travel else 0.0
    rows = []
    for key, value in overrides(machine).items():
        d = derived[key]
        rows.append({"key": key, "value": value, "derived": d,
                     "differs": not math.isclose(value, d, rel_tol=1e-9, abs_tol=1e-12)})
    return rows


def describe(machine) -> str:
    """One line for the reports: where the design model comes from, every override that differs
    from its derived value (with both values), and the overrides equal to theirs."""
    rows = override_table(machine)
    if not rows:
        return "derived from the detailed data (no [lumped] overrides)"
    parts = []
    for r in (r for r in rows if r["differs"]):
        rel = f", {(r['value'] - r['derived']) / r['derived']:+.1%}" if r["derived"] else ""
        parts.append(f"{r['key']} = {r['value']:g} (derived {r['derived']:g}{rel})")
    equal = [r["key"] for r in rows if not r["differs"]]
    text = "derived from the detailed data, with [lumped] overrides: " + ("; ".join(parts) if parts else "none that differ")
    if equal:
        text += f"; {len(equal)} equal to their derived values ({', '.join(equal)})"
    return text
