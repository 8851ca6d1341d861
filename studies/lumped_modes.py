"""Built-in study ``lumped_modes``: eigenfrequencies of the lumped Y/A model (docs/lumped_model.md).

The lumped model has the coordinates q = [phi_Y, y, phi_A, phi_L] with k = p / (2 pi)::

    M = [[J_MY, 0,                      0,    0                        ],
         [0,    m_Y + m_L,              0,    m_L e cos(phi_L0)        ],
         [0,    0,                      J_MA, 0                        ],
         [0,    m_L e cos(phi_L0),      0,    J_L + m_L e^2            ]]

    K = c_N [k, -1]^T [k, -1]  on (phi_Y, y)  +  c_G [1/i_G, -1]^T [1/i_G, -1]  on (phi_A, phi_L)
        - m_L g e sin(phi_L0)  on (phi_L, phi_L)

linearised about the bridge angle ``phi_L0`` (a state at rest; the holding torques balance gravity).
With the motors free (no control), two modes are rigid (the axes turning as a whole); the other two
are the screw/nut mode of Y and the gear mode of A, the first mechanical resonances a drive engineer
tunes the speed loop against. The eccentricity ``e`` couples them weakly.

This study is cheap (a 4x4 eigenproblem) and is the reference example of a study function.
"""
from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np
import scipy.linalg

from ..undefined import Undefined

__all__ = ["lumped_modes", "lumped_matrices", "LUMPED_MODES_SETTINGS"]

#: Settings of :func:`lumped_modes` and their defaults.
LUMPED_MODES_SETTINGS: Mapping[str, Any] = {"phi_L": 0.0, "parameters": "derived"}


def lumped_matrices(params: Mapping[str, float], phi_L: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mass, stiffness and damping matrices of the lumped Y/A model linearised about ``phi_L``.

    Parameters
    ----------
    params : mapping
        The lumped symbols of docs/lumped_model.md (``J_MY, p, c_N, m_Y, m_L, J_L, e, i_G, c_G,
        J_MA``; optional ``d_y, d_L, d_N, d_G, d_MY, d_MA`` (default 0) and ``g`` (default 9.81)),
        e.g. ``machine.derived_lumped()`` or ``machine.lumped()``.
    phi_L : float
        Bridge angle (rad) of the linearisation.

    Returns
    -------
    M, K, D : ndarray, shape (4, 4)
        In the coordinates q = [phi_Y, y, phi_A, phi_L].
    """
    g = params.get
    k = g("p") / (2.0 * math.pi)
    m_L, e, i_G = g("m_L"), g("e"), g("i_G")
    M = np.diag([g("J_MY"), g("m_Y") + m_L, g("J_MA"), g("J_L") + m_L * e * e])
    M[1, 3] = M[3, 1] = m_L * e * math.cos(phi_L)
    a_N = np.array([k, -1.0, 0.0, 0.0])          # screw deflection  k phi_Y - y
    a_G = np.array([0.0, 0.0, 1.0 / i_G, -1.0])  # gear twist        phi_A / i_G - phi_L
    K = g("c_N") * np.outer(a_N, a_N) + g("c_G") * np.outer(a_G, a_G)
    K[3, 3] -= m_L * g("g", 9.81) * e * math.sin(phi_L)
    D = (np.diag([g("d_MY", 0.0), g("d_y", 0.0), g("d_MA", 0.0), g("d_L", 0.0)])
         + g("d_N", 0.0) * np.outer(a_N, a_N) + g("d_G", 0.0) * np.outer(a_G, a_G))
    return M, K, D


def lumped_modes(machine, settings: Mapping[str, Any]) -> dict[str, float]:
    """Screw and gear resonances of the lumped Y/A model of ``machine``.

    Parameters
    ----------
    machine : feeddrive.Machine
    settings : dict
        ``phi_L`` (rad, default 0): bridge angle of the linearisation.
        ``parameters`` (``"derived"`` (default) or ``"lumped"``): take the lumped parameters as they
        follow from the detailed data (:meth:`Machine.derived_lumped`) or from the file's
        ``[lumped]`` design table (:meth:`Machine.lumped`).

    Returns
    -------
    dict
        ``f_Y_hz``, ``f_A_hz``: undamped frequencies (Hz) of the Y screw/nut mode and the A gear
        mode; ``zeta_Y``, ``zeta_A``: their modal damping ratios (diagonal of the modal damping
        matrix, exact when the damping is modal).

    Raises
    ------
    ValueError
        An unknown setting or a setting of the wrong type.
    """
    unknown = sorted(set(settings) - set(LUMPED_MODES_SETTINGS))
    if unknown:
        raise ValueError(f"lumped_modes: unknown setting {unknown[0]!r}; expected one of: "
                         f"{', '.join(LUMPED_MODES_SETTINGS)}")
    phi_L = settings.get("phi_L", LUMPED_MODES_SETTINGS["phi_L"])
    if isinstance(phi_L, bool) or not isinstance(phi_L, (int, float)) or not math.isfinite(phi_L):
        raise ValueError(f"lumped_modes: settings.phi_L: expected a finite number (rad), got {phi_L!r}")
    source = settings.get("parameters", LUMPED_MODES_SETTINGS["parameters"])
    if source == "derived":
        params = machine.derived_lumped()
    elif source == "lumped":
        params = machine.lumped()
    else:
        raise ValueError(f"lumped_modes: settings.parameters: expected 'derived' or 'lumped', got {source!r}")

    M, K, D = lumped_matrices(params, float(phi_L))
    w2, V = scipy.linalg.eigh(K, M)            # ascending; M-normalised: V^T M V = I
    elastic = (2, 3)                           # two rigid modes (free motors), two elastic ones
    k = params["p"] / (2.0 * math.pi)
    a_N = np.array([k, -1.0, 0.0, 0.0])
    a_G = np.array([0.0, 0.0, 1.0 / params["i_G"], -1.0])
    screw_share = []
    for j in elastic:
        e_N = params["c_N"] * float(a_N @ V[:, j]) ** 2
        e_G = params["c_G"] * float(a_G @ V[:, j]) ** 2
        screw_share.append(e_N / (e_N + e_G))
    j_Y, j_A = elastic if screw_share[0] >= screw_share[1] else elastic[::-1]
    out: dict[str, float] = {}
    for axis, j in (("Y", j_Y), ("A", j_A)):
        omega = math.sqrt(max(w2[j], 0.0))
        out[f"f_{axis}_hz"] = omega / (2.0 * math.pi)
        out[f"zeta_{axis}"] = float(V[:, j] @ D @ V[:, j]) / (2.0 * omega) if omega > 0 else Undefined(
            "zero eigenfrequency (a rigid-body mode)")
    return {k_: out[k_] for k_ in ("f_Y_hz", "f_A_hz", "zeta_Y", "zeta_A")}
