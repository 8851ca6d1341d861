"""FE models of a chosen size for tests and benchmarks: a thin-walled box beam in quadratic tetrahedra
(Abaqus C3D10), written as the Abaqus export that :mod:`feeddrive.mbs_models.fem_import` reads.

No large file lives in the repository: a test or a benchmark generates the body it needs, from a
few thousand to millions of degrees of freedom. The body is the closed box section of
:func:`~feeddrive.mbs_models.fem_mesh.box_section_blocks` (the bridge's shape: walls and end
diaphragms), gridded as the structured meshes are, each hexahedral cell split into six tetrahedra
(scikit-fem ``MeshHex.to_meshtet``), with the 10-node quadratic tetrahedron (``ElementTetP2``,
whose node order is Abaqus C3D10's: corners, then the mid-edge nodes 1-2, 2-3, 3-1, 1-4, 2-4, 3-4).
Its interfaces: the two end faces (``left``, ``right``) and a patch in the middle of the top
face (``clamp``).

:func:`write_abaqus_c3d10` writes the input file (``*Part``, ``*Node``, ``*Element, type=C3D10``)
and the mass and stiffness matrices as ``*MATRIX OUTPUT, FORMAT=COORDINATE`` writes them
(``row col value``, 1-based DOF ``3 (node - 1) + k``), one triangle (``triangle="lower"``) or
both.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from ..config.structure import StructuralMaterial
from .fem_mesh import Block, assemble_elasticity, box_section_blocks, structured_hex_mesh

__all__ = ["Tet10Model", "box_beam_tet10", "box_beam_element_size", "tet10_dof", "write_abaqus_c3d10",
           "box_beam_interfaces"]


@dataclass(frozen=True)
class Tet10Model:
    """A C3D10 FE model.

    Attributes
    ----------
    nodes : ndarray, shape (n, 3)
        Node positions, m.
    elements : ndarray, shape (n_elements, 10)
        Node indices (0-based) in Abaqus C3D10 order, positive volume.
    mass_matrix, stiffness_matrix : scipy.sparse.csr_matrix, shape (3 n, 3 n)
        Consistent mass (kg) and stiffness (N/m), node-wise interleaved.
    node_sets : dict[str, ndarray]
        Interface name -> node indices (``left``, ``right``, ``clamp``).
    """

    nodes: np.ndarray
    elements: np.ndarray
    mass_matrix: sp.csr_matrix
    stiffness_matrix: sp.csr_matrix
    node_sets: dict

    @property
    def n_dof(self) -> int:
        """Degrees of freedom, 3 per node."""
        return 3 * int(self.nodes.shape[0])


_BEAM = dict(length=1.5, width=0.4, height=0.4, wall=0.025, diaphragm_thickness=0.025)


def box_beam_interfaces(length=_BEAM["length"], height=_BEAM["height"], width=_BEAM["width"],
                        clamp_length=0.3) -> dict:
    """Boxes (lower, upper corner, m) of the box beam's interface regions."""
    x0, x1, hy, hz = -0.5 * length, 0.5 * length, 0.5 * height, 0.5 * width
    eps = 1e-6
    return {"left": ((x0 - eps, -hy - eps, -hz - eps), (x0 + eps, hy + eps, hz + eps)),
            "right": ((x1 - eps, -hy - eps, -hz - eps), (x1 + eps, hy + eps, hz + eps)),
            "clamp": ((-0.5 * clamp_length, hy - eps, -hz - eps), (0.5 * clamp_length, hy + eps, hz + eps))}


def _tet_mesh(element_size: float):
    blocks = box_section_blocks(**_BEAM)
    boxes = box_beam_interfaces()
    extra = [Block(tuple(lo), tuple(up)) for lo, up in boxes.values()]
    return structured_hex_mesh(blocks, element_size, extra_blocks=extra).to_meshtet()


def tet10_dof(mesh) -> int:
    """Degrees of freedom of the 10-node tetrahedra on a linear tetrahedral mesh: 3 (vertices + edges)."""
    return 3 * (mesh.p.shape[1] + mesh.edges.shape[1])


def box_beam_element_size(target_dof: float) -> float:
    """The grid size (m) whose C3D10 box beam has about ``target_dof`` DOF (within a few per cent).

    Secant steps on ``log DOF`` over ``log size`` (the walls are one cell thick: DOF ~ size^-2).
    """
    if not (target_dof >= 1e3 and math.isfinite(target_dof)):
        raise ValueError(f"box_beam_element_size: target_dof: expected a number >= 1000, got {target_dof!r}")
    h = 0.5 * math.sqrt(1.2e5 / target_dof) * 0.1
    n = tet10_dof(_tet_mesh(h))
    slope = -2.0
    for _ in range(8):
        if abs(n / target_dof - 1.0) < 0.02:
            break
        h_new = h * (target_dof / n) ** (1.0 / slope)
        n_new = tet10_dof(_tet_mesh(h_new))
        if n_new != n and h_new != h:
            slope = min(-0.5, math.log(n_new / n) / math.log(h_new / h))
        h, n = h_new, n_new
    return h


def box_beam_tet10(element_size: float | None = None, target_dof: float | None = None,
                   material: StructuralMaterial = StructuralMaterial()) -> Tet10Model:
    """The C3D10 box beam (1.5 m x 0.4 m x 0.4 m, walls 25 mm) at a grid size or a DOF target.

    Parameters
    ----------
    element_size : float, optional
        Grid size, m (the tetrahedra's longest edges are about sqrt(3) times that).
    target_dof : float, optional
        Alternatively: about this many DOF (:func:`box_beam_element_size`).
    material : StructuralMaterial
        Linear-elastic steel by default.

    Returns
    -------
    Tet10Model
    """
    from skfem import Basis, ElementTetP2

    if (element_size is None) == (target_dof is None):
        raise ValueError("box_beam_tet10: give exactly one of element_size and target_dof")
    h = box_beam_element_size(target_dof) if element_size is None else float(element_size)
    mesh = _tet_mesh(h)
    # exact quadrature on the affine tetrahedra: grad . grad of quadratics is quadratic (order 2), the
    # mass integrand quartic (order 4)
    M, K = assemble_elasticity(Basis(mesh, ElementTetP2(), intorder=2), material, material.density,
                               mass_basis=Basis(mesh, ElementTetP2(), intorder=4))
    basis = Basis(mesh, ElementTetP2(), intorder=1)
    nodes = basis.doflocs.T.copy()
    elements = basis.element_dofs.T.astype(np.int64)
    del basis
    # Abaqus wants positive volumes: swap corners 1, 2 (and the mid-edge nodes 2-3 <-> 3-1, 1-4 <-> 2-4)
    p = nodes[elements[:, :4]]
    vol = np.einsum("ij,ij->i", np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), p[:, 3] - p[:, 0])
    flip = vol < 0
    elements[flip] = elements[flip][:, [1, 0, 2, 3, 4, 6, 5, 8, 7, 9]]
    sets = {}
    for name, (lo, up) in box_beam_interfaces().items():
        sets[name] = np.flatnonzero(Block(lo, up).contains(nodes, tol=0.0))
    return Tet10Model(nodes=nodes, elements=elements, mass_matrix=M, stiffness_matrix=K, node_sets=sets)


def _write_triplets(path: Path, rows, cols, values, chunk: int = 1_000_000) -> None:
    """Write ``row col value`` lines (values as Python's shortest exact text), chunk by chunk."""
    with open(path, "w", encoding="ascii") as fh:
        for a in range(0, len(rows), chunk):
            b = min(len(rows), a + chunk)
            fh.write("\n".join(map("{} {} {!r}".format, rows[a:b].tolist(), cols[a:b].tolist(),
                                    values[a:b].tolist())))
            fh.write("\n")


def write_abaqus_c3d10(folder, model: Tet10Model, name: str = "box", triangle: str = "lower"):
    """Write ``model`` as an Abaqus export: ``NAME.inp``, ``NAME_MASS1.mtx``, ``NAME_STIF1.mtx``.

    Parameters
    ----------
    folder : path-like
        Existing folder.
    model : Tet10Model
    name : str
        File stem and part name.
    triangle : {"lower", "both"}
        Matrix entries written: the lower triangle (row >= col) or all.

    Returns
    -------
    (Path, Path, Path)
        Input file, mass matrix, stiffness matrix.
    """
    if triangle not in ("lower", "both"):
        raise ValueError(f"write_abaqus_c3d10: triangle: expected 'lower' or 'both', got {triangle!r}")
    folder = Path(folder)
    inp = folder / f"{name}.inp"
    with open(inp, "w", encoding="ascii") as fh:
        fh.write(f"*Heading\n** feeddrive box beam, {model.elements.shape[0]} C3D10, {model.n_dof} DOF\n")
        fh.write(f"*Part, name={name}\n*Node\n")
        ids = np.arange(1, model.nodes.shape[0] + 1)
        np.savetxt(fh, np.column_stack([ids, model.nodes]), fmt="%d, %.17g, %.17g, %.17g")
        fh.write("*Element, type=C3D10\n")
        e = np.column_stack([np.arange(1, model.elements.shape[0] + 1), model.elements + 1])
        np.savetxt(fh, e, fmt=", ".join(["%d"] * 11))
        fh.write("*End Part\n")
    out = [inp]
    for suffix, A in (("MASS1", model.mass_matrix), ("STIF1", model.stiffness_matrix)):
        C = (sp.tril(A) if triangle == "lower" else A).tocoo()
        path = folder / f"{name}_{suffix}.mtx"
        _write_triplets(path, C.row + 1, C.col + 1, C.data)
        out.append(path)
    return tuple(out)
