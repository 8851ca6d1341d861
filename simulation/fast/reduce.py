"""Reduction of the modal coordinates of the fast engine's machine (component mode synthesis).

The coordinates ``w`` of :mod:`.identify` hold the modal coordinates of the slide and the
bridge beside the discrete ones (slide position and rotation, bridge angle, Y motor positions,
A rotor angles). The modal coordinates carry the coupled machine's modes up to several kHz, far
above the control bandwidth (speed loop about 100 Hz) and above what the current loop's ZOH
resolves well; they cost the engine most of its time (the sampled step is a dense product of the
state dimension squared).

The reduction keeps the discrete coordinates as they are and replaces the modal ones ``w_m`` by
``w_m = Q eta`` with a constant orthonormal basis ``Q`` (Craig-Bampton with static enrichment):

* the fixed-interface modes (discrete coordinates held) of the pose-mean mass and stiffness below
  ``cutoff_hz`` -- the dynamics of the structure up to there;
* the constraint modes ``-K_mm^-1 K_md`` of the pose-mean stiffness -- the quasi-static
  deformation under any motion of the discrete coordinates (exact static condensation of the
  modes above the cut-off for loads on the discrete coordinates);
* the quasi-static response ``K_mm^-1 f_m`` to the motor torques and to unit forces along the
  sensor rows (meshes, screws, scales, encoders) -- where the dead band and friction act;
* the inertia relief ``K_mm^-1 M_mw r`` of the rigid motions ``r`` (unit Y travel, unit A
  rotation): the structure's quasi-static deformation under its own inertia while an axis
  accelerates;
* the modal parts of the identified static equilibria at every pose (the gravity sag turning with
  A), so the equilibrium ``E(A)`` of the engine is represented exactly.

The mechanics is projected (Galerkin): ``M_z = T^T M T`` etc. with ``T = diag(I, Q)``, the
sensors ``C_z = C T``, the equilibria ``z0 = T^T w0`` (exact: ``w0`` lies in the span). The error
this costs is measured by the engine's validity check against fresh (unreduced) linearisations at
the midpoints: the reduced model's sampled matrices are compared there with the full ones on the
retained coordinates' responses (see :meth:`.engine.FastMachine.identify`).
"""
from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

__all__ = ["ModalReduction", "modal_reduction", "reduce_pose_data"]

#: singular values below this fraction of the largest are dropped from the basis
_RANK_TOL = 1e-9


@dataclass(frozen=True)
class ModalReduction:
    """The basis ``T`` (n_w, n_z) of the reduced coordinates ``z`` (``w = T z``, ``z = T^T w``).

    ``names`` of ``z``: the discrete coordinates' names, then ``ritz:k``; ``n_modes`` the
    fixed-interface modes kept (below ``cutoff_hz``).
    """

    T: np.ndarray
    names: tuple
    cutoff_hz: float
    n_modes: int

    @property
    def n(self) -> int:
        return self.T.shape[1]

    def digest(self) -> str:
        """Hash of the basis (the key of data derived from the reduced model)."""
        return hashlib.sha256(np.ascontiguousarray(np.round(self.T, 12)).tobytes()).hexdigest()[:20]


def _orth(cols: np.ndarray) -> np.ndarray:
    """Orthonormal basis of the span of the (normalised) columns, rank by :data:`_RANK_TOL`."""
    norms = np.linalg.norm(cols, axis=0)
    cols = cols[:, norms > 0] / norms[norms > 0]
    U, s, _ = np.linalg.svd(cols, full_matrices=False)
    return U[:, s > _RANK_TOL * s[0]]


def modal_reduction(data: dict, names, cutoff_hz: float, outputs=(), load_rows=("mesh:", "screw:")) -> ModalReduction:
    """The basis of the reduction (module docstring) from the identification ``data`` (stacked
    per pose: ``M``, ``K``, ``B``, ``C_q``, ``w0``) in the coordinates ``names``.

    Parameters
    ----------
    cutoff_hz : float
        Fixed-interface modes up to this frequency are kept, Hz (> 0).
    outputs : sequence of str
        Names of the sensor rows ``C_q``.
    load_rows : tuple of str
        Prefixes of the sensor rows along which forces act (the dead band on the meshes, the
        screw stiffness law on the screws): their quasi-static responses join the basis.
    """
    if not cutoff_hz > 0 or not math.isfinite(cutoff_hz):
        raise ValueError(f"reduction cut-off: expected a frequency > 0 Hz, got {cutoff_hz!r}")
    names = tuple(names)
    im = np.array([i for i, n in enumerate(names) if n.startswith(("slide:q", "bridge:q"))])
    idd = np.array([i for i, n in enumerate(names) if not n.startswith(("slide:q", "bridge:q"))])
    M = np.mean(data["M"], axis=0)
    K = np.mean(data["K"], axis=0)
    M = 0.5 * (M + M.T)
    Kmm, Mmm = K[np.ix_(im, im)], M[np.ix_(im, im)]
    lam, Phi = scipy.linalg.eigh(0.5 * (Kmm + Kmm.T), Mmm)
    keep = np.sqrt(np.maximum(lam, 0.0)) / (2 * math.pi) <= cutoff_hz
    Kmm_inv = np.linalg.inv(Kmm)
    constraint = -Kmm_inv @ K[np.ix_(im, idd)]
    rows = [i for i, n in enumerate(outputs) if n.startswith(tuple(load_rows))]
    loads = np.hstack([np.mean(data["B"], axis=0)[im], np.mean(data["C_q"], axis=0)[rows][:, im].T])
    static_loads = Kmm_inv @ loads
    # inertia relief: the quasi-static deformation under the inertia of the accelerated rigid
    # motions (unit Y travel, unit A rotation)
    inertia = Kmm_inv @ (M[im] @ np.stack([data["rigid_y"], data["rigid_a"]], axis=1))
    sag = data["w0"][:, im].T
    Q = _orth(np.hstack([Phi[:, keep], constraint, static_loads, inertia, sag]))
    T = np.zeros((len(names), len(idd) + Q.shape[1]))
    T[idd, np.arange(len(idd))] = 1.0
    T[np.ix_(im, np.arange(len(idd), T.shape[1]))] = Q
    znames = tuple(names[i] for i in idd) + tuple(f"ritz:{k}" for k in range(Q.shape[1]))
    return ModalReduction(T=T, names=znames, cutoff_hz=float(cutoff_hz), n_modes=int(np.sum(keep)))


def reduce_pose_data(data: dict, red: ModalReduction) -> dict:
    """The identification ``data`` (stacked per pose) in the reduced coordinates."""
    T = red.T
    out = dict(data)
    for k in ("M", "K", "D"):
        out[k] = np.einsum("wi,nwv,vj->nij", T, data[k], T)
    out["B"] = np.einsum("wi,nwd->nid", T, data["B"])
    for k in ("Q_AA", "Q_AY"):   # generalised forces
        out[k] = data[k] @ T
    out["C_q"] = data["C_q"] @ T
    out["C_v"] = data["C_v"] @ T
    out["w0"] = data["w0"] @ T
    for k in ("rigid_y", "rigid_a"):
        out[k] = T.T @ data[k]
    return out
