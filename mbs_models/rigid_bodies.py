"""Rigid-body mass properties of the machine parts (rigid variant, workpiece split).

The rigid variant needs the same masses and inertias as the flexible one without meshing: the
structures are unions of axis-aligned blocks (:mod:`feeddrive.mbs_models.fem_mesh`), whose mass
properties follow exactly from a tensor grid through all block faces (a grid cell is either inside
the union or outside), each cell a homogeneous box.

The workpiece is the rigid remainder of the bridge data: bridge structure + workpiece together
have ``bridge.mass``, their centre of mass lies ``bridge.eccentricity`` from the A axis along the
bridge frame's +y (the clamping face normal) and their inertia about that centre of mass,
parallel to A, is ``bridge.inertia``. The workpiece's own inertia about its centre of mass is
taken isotropic (a compact workpiece; only its x component is fixed by the data).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .fem_mesh import Block, bridge_blocks, slide_blocks

__all__ = ["MassProperties", "blocks_mass_properties", "bridge_structure_properties",
           "slide_structure_properties", "workpiece_properties", "combine", "MassPropertiesError"]


class MassPropertiesError(ValueError):
    """The described masses/inertias are inconsistent (e.g. a negative workpiece mass)."""


@dataclass(frozen=True)
class MassProperties:
    """Mass (kg), centre of mass (m, body frame) and inertia tensor about the COM (kg m^2, body axes)."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray

    def inertia_about(self, point) -> np.ndarray:
        """Inertia tensor about ``point`` (parallel-axis theorem), kg m^2."""
        r = np.asarray(self.com, float) - np.asarray(point, float)
        return self.inertia + self.mass * (r @ r * np.eye(3) - np.outer(r, r))


def _box_inertia(mass: float, size: np.ndarray) -> np.ndarray:
    a, b, c = size
    return mass / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])


def blocks_mass_properties(blocks: list[Block], density: float) -> MassProperties:
    """Exact mass properties of the union of (possibly overlapping) axis-aligned ``blocks``.

    The figures of a set of blocks are computed once per process (every model build of a machine
    asks for them) and handed out as copies."""
    key = tuple((tuple(map(float, b.lower)), tuple(map(float, b.upper))) for b in blocks)
    mass, com, J = _union_mass_properties(key, float(density))
    return MassProperties(mass, com.copy(), J.copy())


@lru_cache(maxsize=64)
def _union_mass_properties(blocks: tuple, density: float) -> tuple[float, np.ndarray, np.ndarray]:
    """``(mass, com, inertia about the com)`` of the union of ``blocks`` ((lower, upper) per block)."""
    lo = np.array([b[0] for b in blocks], float)
    up = np.array([b[1] for b in blocks], float)
    grids = [np.unique(np.round(np.concatenate([lo[:, k], up[:, k]]), 12)) for k in range(3)]
    cx, cy, cz = (0.5 * (g[1:] + g[:-1]) for g in grids)
    dx, dy, dz = (np.diff(g) for g in grids)
    C = np.stack(np.meshgrid(cx, cy, cz, indexing="ij"), axis=-1).reshape(-1, 3)
    S = np.stack(np.meshgrid(dx, dy, dz, indexing="ij"), axis=-1).reshape(-1, 3)
    inside = np.zeros(len(C), bool)
    for b_lo, b_up in blocks:
        inside |= np.all((C > np.asarray(b_lo)) & (C < np.asarray(b_up)), axis=1)
    C, S = C[inside], S[inside]
    m = density * np.prod(S, axis=1)
    mass = float(m.sum())
    com = (m[:, None] * C).sum(axis=0) / mass
    J = np.zeros((3, 3))
    for mi, ci, si in zip(m, C, S):
        r = ci - com
        J += _box_inertia(mi, si) + mi * (r @ r * np.eye(3) - np.outer(r, r))
    com.flags.writeable = False
    J.flags.writeable = False
    return mass, com, J


def combine(*parts: MassProperties) -> MassProperties:
    """Mass properties of rigidly joined parts given in one frame."""
    mass = sum(p.mass for p in parts)
    com = sum(p.mass * np.asarray(p.com) for p in parts) / mass
    J = sum(p.inertia_about(com) for p in parts)
    return MassProperties(float(mass), com, J)


def bridge_structure_properties(structure, material) -> MassProperties:
    """The bridge structure alone (box, end plates, journals, flanges), bridge frame, material density."""
    return blocks_mass_properties(bridge_blocks(structure), material.density)


def slide_structure_properties(structure, mass: float) -> MassProperties:
    """The slide structure scaled to ``mass`` (non-structural mass spread like the structure)."""
    p = blocks_mass_properties(slide_blocks(structure), 1.0)
    f = mass / p.mass
    return MassProperties(mass, p.com, p.inertia * f)


def workpiece_properties(bridge_cfg, structure_props: MassProperties) -> MassProperties:
    """The eccentric rigid workpiece that completes the bridge structure to the ``[bridge]`` data.

    Raises :class:`MassPropertiesError` if the structure alone is heavier, or has more inertia
    about A, than the described bridge + load.
    """
    m_tot, e, J_L = bridge_cfg.mass, bridge_cfg.eccentricity, bridge_cfg.inertia
    m_s = structure_props.mass
    m_w = m_tot - m_s
    if m_w <= 0.0:
        raise MassPropertiesError(
            f"bridge.mass = {m_tot:g} kg is not larger than the bridge structure's own mass {m_s:.6g} kg "
            "(structure.bridge geometry, structure.material.density): no mass left for the workpiece")
    c_tot = np.array([0.0, e, 0.0])
    c_w = (m_tot * c_tot - m_s * np.asarray(structure_props.com)) / m_w
    J_s = structure_props.inertia_about(c_tot)[0, 0]
    r = c_w - c_tot
    J_w = J_L - J_s - m_w * (r[1] ** 2 + r[2] ** 2)
    if J_w <= 0.0:
        raise MassPropertiesError(
            f"bridge.inertia = {J_L:g} kg m^2 is not larger than the part the bridge structure and the "
            f"workpiece offset already contribute ({J_L - J_w:.6g} kg m^2)")
    return MassProperties(float(m_w), c_w, J_w * np.eye(3))
