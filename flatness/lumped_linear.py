"""The lumped Y/A model (docs/lumped_model.md) linearised at rest at a pose: M, D, K, B and its modes.

In the coordinates ``q = [phi_Y, y, phi_A, phi_L]`` with ``k = p / (2 pi)`` and the inputs
``u = [M_Y, M_A]`` (the axes' total motor torques), about a state at rest at the bridge angle
``phi_L0`` (the holding torques balancing gravity and the counterbalance)::

    M ddq + D dq + K q = B u

    M = [[J_MY, 0,                  0,    0                  ],
         [0,    m_Y + m_L,          0,    m_L e cos(phi_L0)  ],
         [0,    0,                  J_MA, 0                  ],
         [0,    m_L e cos(phi_L0),  0,    J_L + m_L e^2      ]]
    K = c_N a_N a_N^T + c_G a_G a_G^T - m_L g e sin(phi_L0) e_4 e_4^T
    D = diag(d_MY, d_y, d_MA, d_L) + d_N a_N a_N^T + d_G a_G a_G^T
    B = [e_1, e_3]

with the coupling rows ``a_N = [k, -1, 0, 0]`` (screw deflection ``k phi_Y - y``) and
``a_G = [0, 0, 1/i_G, -1]`` (gear twist ``phi_A / i_G - phi_L``). The mass matrix is the kinetic
energy's Hessian at the pose (its derivative terms vanish at rest), the stiffness the potential's
(the gravity pendulum of the eccentric bridge on ``phi_L``), the damping the dissipation
function's, ``B`` the generalised forces' ``Q = [M_Y, F_W, M_A, 0]`` per input. The Coulomb
friction is left out: the linearisation of sliding contacts, whose force does not change with a
small speed change (as the machine's own linearisation by default, docs/mbs_model.md). With ``c_N`` at the pose's slide
position the pose is the bridge angle alone.

One function, :func:`lumped_linearization`, for every user: the model's resonances
(:meth:`feeddrive.flatness.YAModel.eigenfrequencies`, the study ``lumped_modes``) and the
lumped part of the deflection feedforward's inverse series
(:func:`feeddrive.simulation.deflection.lumped_inverse_series`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np
import scipy.linalg

__all__ = ["LumpedLinearization", "lumped_linearization"]

_REQUIRED = ("J_MY", "p", "c_N", "m_Y", "m_L", "J_L", "e", "i_G", "c_G", "J_MA")
_OPTIONAL = {"d_MY": 0.0, "d_y": 0.0, "d_MA": 0.0, "d_L": 0.0, "d_N": 0.0, "d_G": 0.0, "g": 9.81}


@dataclass(frozen=True)
class LumpedLinearization:
    """The lumped Y/A model linearised at rest (module docstring).

    Attributes
    ----------
    M, D, K : (4, 4) ndarray
        Mass (kg, kg m^2 ...), damping and stiffness in ``q = [phi_Y, y, phi_A, phi_L]``.
    B : (4, 2) ndarray
        Generalised force per input ``[M_Y, M_A]`` (N m).
    a_N, a_G : (4,) ndarray
        The coupling rows: screw deflection (m) and gear twist (rad) per ``q``.
    c_N, c_G : float
        Screw (N/m) and gear (N m/rad) stiffness.
    phi_L : float
        The bridge angle of the pose, rad.
    """
    M: np.ndarray
    D: np.ndarray
    K: np.ndarray
    B: np.ndarray
    a_N: np.ndarray
    a_G: np.ndarray
    c_N: float
    c_G: float
    phi_L: float

    def transfer(self, s) -> np.ndarray:
        """``G(s) = (s^2 M + s D + K)^-1 B`` (4, 2): the coordinates per input torque at the complex
        frequency ``s`` (1/s)."""
        return np.linalg.solve(s * s * self.M + s * self.D + self.K, self.B)

    def modes(self) -> dict[str, float]:
        """The screw/nut mode of Y and the gear mode of A with the motors free (no control).

        Of the four modes two are rigid (each axis turning as a whole; A with the small stiffness
        of the gravity pendulum); the two elastic ones are told apart by the strain energy they
        put into ``c_N`` and ``c_G``.

        Returns
        -------
        dict
            ``f_Y_hz``, ``f_A_hz``: undamped frequencies (Hz); ``zeta_Y``, ``zeta_A``: modal damping
            ratios (the diagonal of the modal damping matrix, exact where the damping is modal;
            NaN for a mode of zero frequency).
        """
        w2, V = scipy.linalg.eigh(self.K, self.M)      # ascending; M-normalised: V^T M V = I
        elastic = (2, 3)
        share = []
        for j in elastic:
            e_N = self.c_N * float(self.a_N @ V[:, j]) ** 2
            e_G = self.c_G * float(self.a_G @ V[:, j]) ** 2
            share.append(e_N / (e_N + e_G))
        j_Y, j_A = elastic if share[0] >= share[1] else elastic[::-1]
        out = {}
        for axis, j in (("Y", j_Y), ("A", j_A)):
            omega = math.sqrt(max(w2[j], 0.0))
            out[f"f_{axis}_hz"] = omega / (2.0 * math.pi)
            out[f"zeta_{axis}"] = float(V[:, j] @ self.D @ V[:, j]) / (2.0 * omega) if omega > 0 else math.nan
        return {k: out[k] for k in ("f_Y_hz", "f_A_hz", "zeta_Y", "zeta_A")}


def lumped_linearization(params: Mapping[str, float], phi_L: float = 0.0) -> LumpedLinearization:
    """The lumped Y/A model linearised at rest at the bridge angle ``phi_L`` (rad).

    Parameters
    ----------
    params : mapping
        The lumped symbols of docs/lumped_model.md (:class:`feeddrive.flatness.YAModel`'s keywords,
        e.g. ``machine.lumped()``): ``J_MY, p, c_N, m_Y, m_L, J_L, e, i_G, c_G, J_MA``; optional
        ``d_MY, d_y, d_MA, d_L, d_N, d_G`` (default 0) and ``g`` (default 9.81). Other keys (the
        counterbalance, the Coulomb friction) are ignored.
    phi_L : float
        Bridge angle of the pose, rad.

    Raises
    ------
    ValueError
        A required symbol is missing, or a value is not a finite number.
    """
    missing = [k for k in _REQUIRED if k not in params]
    if missing:
        raise ValueError(f"lumped_linearization: missing lumped symbol(s) {missing}")
    v = {}
    for key in (*_REQUIRED, *_OPTIONAL):
        raw = params.get(key, _OPTIONAL.get(key))
        try:
            v[key] = float(raw)
        except (TypeError, ValueError):
            raise ValueError(f"lumped_linearization: {key}: expected a number, got {raw!r}") from None
        if not math.isfinite(v[key]):
            raise ValueError(f"lumped_linearization: {key}: expected a finite number, got {raw!r}")
    phi_L = float(phi_L)
    k = v["p"] / (2.0 * math.pi)
    m_L, e = v["m_L"], v["e"]
    M = np.diag([v["J_MY"], v["m_Y"] + m_L, v["J_MA"], v["J_L"] + m_L * e * e])
    M[1, 3] = M[3, 1] = m_L * e * math.cos(phi_L)
    a_N = np.array([k, -1.0, 0.0, 0.0])
    a_G = np.array([0.0, 0.0, 1.0 / v["i_G"], -1.0])
    K = v["c_N"] * np.outer(a_N, a_N) + v["c_G"] * np.outer(a_G, a_G)
    K[3, 3] -= m_L * v["g"] * e * math.sin(phi_L)
    D = (np.diag([v["d_MY"], v["d_y"], v["d_MA"], v["d_L"]])
         + v["d_N"] * np.outer(a_N, a_N) + v["d_G"] * np.outer(a_G, a_G))
    B = np.zeros((4, 2))
    B[0, 0] = B[2, 1] = 1.0
    return LumpedLinearization(M, D, K, B, a_N, a_G, v["c_N"], v["c_G"], phi_L)
