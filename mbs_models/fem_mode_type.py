"""Classify FE mode shapes of beam-like structures (bending, torsion, axial, local).

Each cross-section (nodes sharing one coordinate along the beam axis) is fitted, mass-weighted
in the least-squares sense, by a rigid section motion (3 translations, 3 rotations). The part of
the mode's kinetic energy this sectional rigid motion explains tells whether the mode is a beam
mode; its dominant component tells which one. Used for the mode-shape figure titles and to pick
the first bending / torsion mode in tests.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ModeType", "classify_mode"]

_AXES = "xyz"


@dataclass(frozen=True)
class ModeType:
    """Result of :func:`classify_mode`.

    Attributes
    ----------
    kind : str
        ``"bending-y"`` / ``"bending-z"`` (deflection along y / z), ``"torsion"``, ``"axial"``
        (for beam axis x; letters follow the actual axes), or ``"local"`` (panel / section
        distortion: less than half of the kinetic energy is sectional rigid motion, or the
        sections of a "bending" mode rotate more than they deflect).
    beam_fraction : float
        Share of the kinetic energy explained by rigid sectional motion, 0..1.
    component_fractions : dict[str, float]
        Share of the explained energy per component: ``axial``, ``bending-<a>``, ``torsion``.
    """

    kind: str
    beam_fraction: float
    component_fractions: dict


def classify_mode(nodes, mode, node_masses=None, axis: int = 0, decimals: int = 6) -> ModeType:
    """Classify one mode shape of a beam-like FE model.

    Parameters
    ----------
    nodes : array_like, shape (n, 3)
        Node positions, m.
    mode : array_like, shape (3 n,)
        Mode shape, node-wise interleaved coordinates ``[u_x0, u_y0, u_z0, ...]``.
    node_masses : array_like, shape (n,), optional
        Lumped node masses (e.g. row sums of the consistent mass matrix per node), kg; uniform
        if omitted.
    axis : int
        Beam axis (0, 1, 2 for x, y, z).
    decimals : int
        Rounding of the axial coordinate that defines a cross-section.

    Returns
    -------
    ModeType
    """
    p = np.asarray(nodes, dtype=float)
    n = p.shape[0]
    u = np.asarray(mode, dtype=float).reshape(n, 3)
    w = np.ones(n) if node_masses is None else np.asarray(node_masses, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or w.shape != (n,):
        raise ValueError("classify_mode: nodes must be (n, 3), mode (3 n,), node_masses (n,)")
    if axis not in (0, 1, 2):
        raise ValueError(f"classify_mode: axis must be 0, 1 or 2, got {axis!r}")
    total = float(np.sum(w * np.sum(u * u, axis=1)))
    if total == 0.0:
        raise ValueError("classify_mode: zero mode shape")
    a1, a2 = [k for k in range(3) if k != axis]
    energy = {"axial": 0.0, f"bending-{_AXES[a1]}": 0.0, f"bending-{_AXES[a2]}": 0.0, "torsion": 0.0}
    deflection = {f"bending-{_AXES[a1]}": 0.0, f"bending-{_AXES[a2]}": 0.0}  # translation part only
    explained = 0.0
    keys = np.round(p[:, axis], decimals)
    for key in np.unique(keys):
        idx = np.flatnonzero(keys == key)
        ws = w[idx]
        centre = (ws[:, None] * p[idx]).sum(axis=0) / ws.sum()
        r = p[idx] - centre
        # rigid section motion u = t + theta x r, columns: t (3), theta (3)
        A = np.zeros((3 * idx.size, 6))
        for k in range(3):
            A[k::3, k] = 1.0
        A[0::3, 4], A[0::3, 5] = r[:, 2], -r[:, 1]
        A[1::3, 3], A[1::3, 5] = -r[:, 2], r[:, 0]
        A[2::3, 3], A[2::3, 4] = r[:, 1], -r[:, 0]
        sw = np.sqrt(np.repeat(ws, 3))
        coef, *_ = np.linalg.lstsq(A * sw[:, None], u[idx].ravel() * sw, rcond=None)
        fit = (A @ coef).reshape(-1, 3)
        explained += float(np.sum(ws * np.sum(fit * fit, axis=1)))
        # split the fitted energy into components (translations + rotations of each kind)
        for name, cols in (("axial", [axis]), (f"bending-{_AXES[a1]}", [a1, 3 + a2]),
                           (f"bending-{_AXES[a2]}", [a2, 3 + a1]), ("torsion", [3 + axis])):
            part = np.zeros(6)
            part[cols] = coef[cols]
            f = (A @ part).reshape(-1, 3)
            energy[name] += float(np.sum(ws * np.sum(f * f, axis=1)))
            if name in deflection:
                deflection[name] += float(ws.sum() * coef[cols[0]] ** 2)
    beam_fraction = explained / total
    e_sum = sum(energy.values()) or 1.0
    fractions = {k: v / e_sum for k, v in energy.items()}
    kind = max(fractions, key=fractions.get) if beam_fraction >= 0.5 else "local"
    if kind in deflection and deflection[kind] < 0.5 * energy[kind]:
        kind = "local"  # sections rotate without deflecting: not beam bending (e.g. a plate leaning)
    return ModeType(kind=kind, beam_fraction=beam_fraction, component_fractions=fractions)
