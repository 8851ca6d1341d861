"""Structured quadratic hexahedral (Hex27) FE meshes of the bridge and the slide, with M and K.

A structure is described as a union of axis-aligned solid blocks (walls, plates, journals) in its
body frame. The mesher lays a tensor grid through every block face (and every interface-region
face), subdivides each interval to the target element size, and keeps the grid cells whose centre
lies in a block: the mesh is conforming, the geometry exact (affine hexahedra), and walls get one
quadratic element through their thickness. Round parts are equal-area square prisms (see
:mod:`feeddrive.config.structure`).

Linear-elastic mass and stiffness matrices are assembled with scikit-fem on ``ElementHex2``
(27 nodes per hexahedron). The coordinate order is the one exudyn's ``FEMinterface`` expects:
node-wise interleaved ``[u_x0, u_y0, u_z0, u_x1, ...]`` with the nodes in :attr:`FEMesh.nodes`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..config.structure import BridgeStructure, ModalSettings, SlideStructure, StructuralMaterial

__all__ = [
    "Block",
    "FEMesh",
    "structured_hex_mesh",
    "box_section_blocks",
    "bridge_blocks",
    "slide_blocks",
    "blocks_volume",
    "box_section_mesh",
    "bridge_mesh",
    "slide_mesh",
    "slide_structural_volume",
    "assemble_elasticity",
]

_TOL = 1e-9  # m, geometric tolerance for grid and node-set tests (meshes are O(1 m))


@dataclass(frozen=True)
class Block:
    """Axis-aligned box ``lower <= x <= upper`` in a body frame, m."""

    lower: tuple[float, float, float]
    upper: tuple[float, float, float]

    def __post_init__(self):
        lo = np.asarray(self.lower, dtype=float)
        up = np.asarray(self.upper, dtype=float)
        if lo.shape != (3,) or up.shape != (3,) or not np.all(np.isfinite(lo)) or not np.all(np.isfinite(up)):
            raise ValueError(f"Block: lower/upper must be 3 finite numbers, got {self.lower!r}, {self.upper!r}")
        if np.any(up - lo <= 0.0):
            raise ValueError(f"Block: expected upper > lower in every axis, got {self.lower!r}, {self.upper!r}")

    @property
    def volume(self) -> float:
        """Block volume, m^3."""
        return float(np.prod(np.subtract(self.upper, self.lower)))

    def contains(self, points: np.ndarray, tol: float = _TOL) -> np.ndarray:
        """Boolean mask of ``points`` (n, 3) inside the closed box (with tolerance ``tol``)."""
        p = np.atleast_2d(points)
        return np.all((p >= np.asarray(self.lower) - tol) & (p <= np.asarray(self.upper) + tol), axis=1)


@dataclass(frozen=True)
class FEMesh:
    """A Hex27 FE model of one structure, in its body frame.

    Attributes
    ----------
    name : str
        Structure name (``"bridge"``, ``"slide"``, ...).
    nodes : ndarray, shape (n, 3)
        Node positions, m (27 nodes per hexahedron: vertices, edge, face and cell midpoints).
    hexahedra : ndarray, shape (n_elements, 27)
        Node indices of each element (scikit-fem ``ElementHex2`` order).
    triangles : ndarray, shape (n_triangles, 3)
        Surface triangles (8 per quadratic boundary face, using its 9 nodes), for drawing.
    node_sets : dict[str, ndarray]
        Interface name -> sorted node indices, in the order the interfaces were given.
    mass_matrix, stiffness_matrix : scipy.sparse.csr_matrix, shape (3n, 3n)
        Consistent mass (kg) and stiffness (N/m) matrices, node-wise interleaved coordinates.
    density : float
        Density used for the mass matrix, kg/m^3 (structural density times any non-structural
        mass factor).
    volume : float
        Meshed solid volume, m^3.
    """

    name: str
    nodes: np.ndarray
    hexahedra: np.ndarray
    triangles: np.ndarray
    node_sets: dict
    mass_matrix: sp.csr_matrix
    stiffness_matrix: sp.csr_matrix
    density: float
    volume: float

    @property
    def n_nodes(self) -> int:
        """Number of nodes."""
        return int(self.nodes.shape[0])

    @property
    def mass(self) -> float:
        """Total mass from the mass matrix (rigid translation in x), kg."""
        ones = np.zeros(3 * self.n_nodes)
        ones[0::3] = 1.0
        return float(ones @ (self.mass_matrix @ ones))


def _grid_coordinates(breaks: np.ndarray, element_size: float) -> np.ndarray:
    """Subdivide the sorted breakpoints so that no interval exceeds ``element_size``."""
    coords = [breaks[0]]
    for a, b in zip(breaks[:-1], breaks[1:]):
        n = max(1, int(math.ceil((b - a) / element_size - 1e-9)))
        coords.extend(np.linspace(a, b, n + 1)[1:])
    return np.asarray(coords)


def _unique_breaks(values) -> np.ndarray:
    """Sorted breakpoints with near-duplicates (closer than _TOL) merged."""
    v = np.sort(np.asarray(values, dtype=float))
    keep = np.concatenate(([True], np.diff(v) > _TOL))
    return v[keep]


def structured_hex_mesh(blocks, element_size: float, extra_blocks=()):
    """Conforming linear hexahedral mesh of the union of ``blocks`` on a tensor grid.

    Parameters
    ----------
    blocks : sequence of Block
        Solid blocks (may overlap), body frame, m.
    element_size : float
        Maximum grid interval, m.
    extra_blocks : sequence of Block
        Regions whose faces shall be grid planes too (interface regions); not meshed by themselves.

    Returns
    -------
    skfem.MeshHex
        The mesh (unused grid vertices removed).
    """
    from skfem import MeshHex

    if not blocks:
        raise ValueError("structured_hex_mesh: blocks must not be empty")
    if not (element_size > 0 and math.isfinite(element_size)):
        raise ValueError(f"structured_hex_mesh: element_size must be positive and finite, got {element_size!r}")
    all_blocks = list(blocks) + list(extra_blocks)
    axes = []
    for k in range(3):
        lo = min(b.lower[k] for b in blocks)
        up = max(b.upper[k] for b in blocks)
        values = [b.lower[k] for b in all_blocks] + [b.upper[k] for b in all_blocks]
        values = [v for v in values if lo - _TOL <= v <= up + _TOL]
        axes.append(_grid_coordinates(_unique_breaks(values), element_size))
    grid = MeshHex.init_tensor(*axes)
    centres = grid.p[:, grid.t].mean(axis=1).T
    inside = np.zeros(centres.shape[0], dtype=bool)
    for b in blocks:
        inside |= b.contains(centres, tol=0.0)
    t = grid.t[:, inside]
    used = np.unique(t)
    remap = -np.ones(grid.p.shape[1], dtype=np.int64)
    remap[used] = np.arange(used.size)
    return MeshHex(np.ascontiguousarray(grid.p[:, used]), np.ascontiguousarray(remap[t]))


def blocks_volume(mesh) -> float:
    """Volume of a linear hexahedral mesh of axis-aligned cells, m^3."""
    p = mesh.p[:, mesh.t]
    extent = p.max(axis=1) - p.min(axis=1)
    return float(np.prod(extent, axis=0).sum())


def _surface_triangles(mesh, basis) -> np.ndarray:
    """Triangulate each boundary face of an axis-aligned Hex27 mesh into 8 triangles (outward normals)."""
    facets = mesh.boundary_facets()
    elems = mesh.f2t[0, facets]
    edofs = basis.element_dofs[:, elems].T  # (nf, 27) scalar dofs == node indices
    pts = basis.doflocs[:, edofs].transpose(1, 2, 0)  # (nf, 27, 3)
    fverts = mesh.p[:, mesh.facets[:, facets]].transpose(2, 1, 0)  # (nf, 4, 3)
    normal_axis = np.argmin(np.ptp(fverts, axis=1), axis=1)  # (nf,)
    tris = []
    for f in range(facets.size):
        k = normal_axis[f]
        level = fverts[f, 0, k]
        on_face = np.abs(pts[f, :, k] - level) < _TOL
        nodes = edofs[f, on_face]
        p = pts[f, on_face]
        if nodes.size != 9:
            raise RuntimeError("internal error: quadratic face without 9 nodes")
        u_axis, v_axis = [a for a in range(3) if a != k]
        cell_centre = pts[f].mean(axis=0)
        outward = np.sign(level - cell_centre[k])
        iu = np.searchsorted(np.unique(np.round(p[:, u_axis], 12)), np.round(p[:, u_axis], 12))
        iv = np.searchsorted(np.unique(np.round(p[:, v_axis], 12)), np.round(p[:, v_axis], 12))
        g = np.empty((3, 3), dtype=np.int64)
        g[iu, iv] = nodes
        # (u, v, k) right-handed if k follows v cyclically; flip to make the normal outward
        right_handed = (v_axis - u_axis) % 3 == 1 and (k - v_axis) % 3 == 1
        flip = (outward > 0) != right_handed
        for i in range(2):
            for j in range(2):
                a, b, c, d = g[i, j], g[i + 1, j], g[i + 1, j + 1], g[i, j + 1]
                pair = [(a, b, c), (a, c, d)]
                tris.extend([(t[0], t[2], t[1]) if flip else t for t in pair])
    return np.asarray(tris, dtype=np.int64)


def _gradient_products(basis):
    """Scalar matrices G[i, j][a, b] = int dN_a/dx_i dN_b/dx_j dV for i <= j, on one CSR pattern."""
    from skfem import BilinearForm

    products = {}
    for i in range(3):
        for j in range(i, 3):
            @BilinearForm
            def form(u, v, w, i=i, j=j):
                return v.grad[i] * u.grad[j]

            coo = form.coo_data(basis)  # kept unpruned: every form on the connectivity's pattern
            products[i, j] = sp.coo_matrix((coo.data, (coo.indices[0], coo.indices[1])), shape=coo.shape).tocsr()
    return products


def assemble_elasticity(basis, material: StructuralMaterial, density: float, mass_basis=None):
    """Linear-elastic stiffness and consistent mass of a scalar Lagrange ``basis`` (any element), vector DOF.

    ``mass_basis``: the same element with another quadrature for the mass (default ``basis``; the
    quadratic tetrahedra need order 2 for K on affine elements, 4 for M).

    The vector matrices are built from scalar forms (scikit-fem's vector-valued assembly loops over
    all basis pairs and is about 30x slower for quadratic elements):
    ``K[3a+i, 3b+j] = lam G_ij[a,b] + mu G_ji[a,b] + mu delta_ij sum_k G_kk[a,b]`` with
    ``G_ij[a,b] = int dN_a/dx_i dN_b/dx_j dV``, and ``M = M_scalar (x) I_3``. K is written as 3 x 3
    blocks on the scalar pattern (memory: the 3 x 3 block data and the CSR result, no COO copy).
    A test checks both against scikit-fem's ``linear_elasticity`` on ``ElementVector``.

    Returns
    -------
    M, K : scipy.sparse.csr_matrix, node-wise interleaved coordinates, kg and N/m
    """
    from skfem import BilinearForm
    from skfem.models.elasticity import lame_parameters

    lam, mu = lame_parameters(material.youngs_modulus, material.poisson_ratio)

    @BilinearForm
    def mass_form(u, v, w):
        return density * u * v

    G = _gradient_products(basis)
    S = G[0, 0]
    for g in G.values():  # the forms share the pattern of the element connectivity
        if not (np.array_equal(g.indptr, S.indptr) and np.array_equal(g.indices, S.indices)):
            raise RuntimeError("internal error: gradient products on different sparsity patterns")
    # G_ji = G_ij^T on the same (symmetric) pattern: the transpose as a permutation of the entries
    T = sp.csr_matrix((np.arange(S.nnz, dtype=np.float64), S.indices, S.indptr), shape=S.shape).T.tocsr()
    if not (np.array_equal(T.indptr, S.indptr) and np.array_equal(T.indices, S.indices)):
        raise RuntimeError("internal error: unsymmetric sparsity pattern")
    perm = T.data.astype(np.int64)
    del T
    laplace = G[0, 0].data + G[1, 1].data + G[2, 2].data
    blocks = np.empty((S.nnz, 3, 3))
    for i in range(3):
        for j in range(3):
            g_ij = G[i, j].data if i <= j else G[j, i].data[perm]
            g_ji = G[j, i].data if j <= i else G[i, j].data[perm]
            blocks[:, i, j] = lam * g_ij + mu * g_ji + (mu * laplace if i == j else 0.0)
    del laplace, perm
    n = 3 * basis.N
    K = sp.bsr_matrix((blocks, S.indices, S.indptr), shape=(n, n)).tocsr()
    del blocks, G
    K.sort_indices()
    coo = mass_form.coo_data(basis if mass_basis is None else mass_basis)
    Ms = sp.coo_matrix((coo.data, (coo.indices[0], coo.indices[1])), shape=coo.shape).tocsr()
    del coo
    M = sp.bsr_matrix((Ms.data[:, None, None] * np.eye(3), Ms.indices, Ms.indptr), shape=(n, n)).tocsr()
    M.eliminate_zeros()
    M.sort_indices()
    return M, K


def _assemble(mesh, material: StructuralMaterial, density: float):
    """Assemble Hex27 (``ElementHex2``) stiffness and consistent mass; returns (scalar basis, M, K)."""
    from skfem import Basis, ElementHex2

    basis = Basis(mesh, ElementHex2(), intorder=4)
    M, K = assemble_elasticity(basis, material, density)
    return basis, M, K


def _hex27_mesh(name, blocks, regions, material, element_size, density=None) -> FEMesh:
    """Mesh ``blocks``, assemble M and K, and collect the node set of each region list."""
    extra = [b for region in regions.values() for b in region]
    mesh = structured_hex_mesh(blocks, element_size, extra_blocks=extra)
    rho = material.density if density is None else density
    sbasis, M, K = _assemble(mesh, material, rho)
    nodes = sbasis.doflocs.T.copy()
    node_sets = {}
    for set_name, region in regions.items():
        mask = np.zeros(nodes.shape[0], dtype=bool)
        for b in region:
            mask |= b.contains(nodes)
        idx = np.flatnonzero(mask)
        if idx.size < 3:
            raise ValueError(f"{name}: interface region {set_name!r} contains {idx.size} nodes (expected >= 3)")
        node_sets[set_name] = idx
    taken = np.concatenate(list(node_sets.values())) if node_sets else np.zeros(0, dtype=np.int64)
    if np.unique(taken).size != taken.size:
        raise ValueError(f"{name}: interface node sets overlap (exudyn's Craig-Bampton needs disjoint sets)")
    return FEMesh(
        name=name,
        nodes=nodes,
        hexahedra=sbasis.element_dofs.T.copy(),
        triangles=_surface_triangles(mesh, sbasis),
        node_sets=node_sets,
        mass_matrix=M,
        stiffness_matrix=K,
        density=float(rho),
        volume=blocks_volume(mesh),
    )


def box_section_blocks(length, width, height, wall, diaphragm_thickness, x0=None):
    """Blocks of a closed rectangular box along x with solid end diaphragms.

    Parameters
    ----------
    length, width, height, wall, diaphragm_thickness : float
        Overall length (x, including the diaphragms), outer width (z), outer height (y), wall
        thickness and end-diaphragm thickness, m.
    x0 : float, optional
        Start of the box in x, m; default centred (-length/2).

    Returns
    -------
    list of Block
    """
    x0 = -0.5 * length if x0 is None else x0
    x1 = x0 + length
    hy, hz = 0.5 * height, 0.5 * width
    t = wall
    return [
        Block((x0, hy - t, -hz), (x1, hy, hz)),  # top wall
        Block((x0, -hy, -hz), (x1, -hy + t, hz)),  # bottom wall
        Block((x0, -hy, hz - t), (x1, hy, hz)),  # front wall (+z)
        Block((x0, -hy, -hz), (x1, hy, -hz + t)),  # rear wall (-z)
        Block((x0, -hy, -hz), (x0 + diaphragm_thickness, hy, hz)),  # left diaphragm
        Block((x1 - diaphragm_thickness, -hy, -hz), (x1, hy, hz)),  # right diaphragm
    ]


def bridge_blocks(structure: BridgeStructure):
    """Solid blocks of the bridge (box, end plates, journals, gear flanges), bridge frame, m."""
    s = structure
    blocks = box_section_blocks(s.length, s.width, s.height, s.wall, s.end_plate_thickness)
    hj, hf = 0.5 * s.journal_side, 0.5 * s.flange_side
    xe = 0.5 * s.length
    xj = xe + s.journal_length
    xf = xj + s.flange_thickness
    for sign in (-1.0, 1.0):
        for (a, b, h) in ((xe, xj, hj), (xj, xf, hf)):
            lo, up = sorted((sign * a, sign * b))
            blocks.append(Block((lo, -h, -h), (up, h, h)))
    return blocks


def _bridge_regions(s: BridgeStructure):
    """Interface regions of the bridge: the left/right journals, the central clamping patch.

    Each journal region holds all nodes of the journal prism (its end planes included), so the
    node mean is the bearing centre; the gear flange hangs on it elastically.
    """
    xe = 0.5 * s.length
    xj = xe + s.journal_length
    hj = 0.5 * s.journal_side
    hy, hz = 0.5 * s.height, 0.5 * s.width
    eps = 1e-6
    return {
        "left": [Block((-xj, -hj, -hj), (-xe, hj, hj))],
        "right": [Block((xe, -hj, -hj), (xj, hj, hj))],
        "clamp": [Block((-0.5 * s.clamp_length, hy - eps, -hz), (0.5 * s.clamp_length, hy, hz))],
    }


def slide_blocks(structure: SlideStructure):
    """Solid blocks of the slide (cross beam box, end plates, diaphragms, cheeks), slide frame, m."""
    s = structure
    y_top = -s.axis_height
    y_bot = y_top - s.beam_height
    hz = 0.5 * s.beam_depth
    hx = 0.5 * s.beam_length
    t = s.beam_wall
    blocks = [
        Block((-hx, y_top - t, -hz), (hx, y_top, hz)),  # top wall
        Block((-hx, y_bot, -hz), (hx, y_bot + t, hz)),  # bottom wall
        Block((-hx, y_bot, hz - t), (hx, y_top, hz)),  # front wall
        Block((-hx, y_bot, -hz), (hx, y_top, -hz + t)),  # rear wall
        Block((-hx, y_bot, -hz), (-hx + t, y_top, hz)),  # left end plate
        Block((hx - t, y_bot, -hz), (hx, y_top, hz)),  # right end plate
    ]
    xc = 0.5 * s.cheek_spacing
    for sign in (-1.0, 1.0):
        x = sign * xc
        ht = 0.5 * s.cheek_thickness
        blocks.append(Block((x - ht, y_top, -hz), (x + ht, s.cheek_top, hz)))  # cheek
        blocks.append(Block((x - 0.5 * t, y_bot, -hz), (x + 0.5 * t, y_top, hz)))  # diaphragm, centred under the cheek
    return blocks


def _slide_regions(s: SlideStructure, nut_centre: bool = False):
    """Interface regions of the slide: bearing seats and nut + guide-shoe patches (rear face); with
    ``nut_centre`` also the nut patch of a single ball screw at the middle of the rear face (x = 0,
    ``column_length`` wide, the beam's height, like a column patch)."""
    xc = 0.5 * s.cheek_spacing
    ht = 0.5 * s.cheek_thickness
    hs = 0.5 * s.bearing_seat_side
    xs = 0.5 * s.screw_distance
    hc = 0.5 * s.column_length
    y_top = -s.axis_height
    y_bot = y_top - s.beam_height
    hz = 0.5 * s.beam_depth
    eps = 1e-6
    return {
        "bearing_left": [Block((-xc - ht, -hs, -hs), (-xc + ht, hs, hs))],
        "bearing_right": [Block((xc - ht, -hs, -hs), (xc + ht, hs, hs))],
        "column_left": [Block((-xs - hc, y_bot, -hz), (-xs + hc, y_top, -hz + eps))],
        "column_right": [Block((xs - hc, y_bot, -hz), (xs + hc, y_top, -hz + eps))],
        **({"nut_centre": [Block((-hc, y_bot, -hz), (hc, y_top, -hz + eps))]} if nut_centre else {}),
    }


def box_section_mesh(length, width, height, wall, diaphragm_thickness,
                     material: StructuralMaterial = StructuralMaterial(), element_size: float = 0.1) -> FEMesh:
    """Hex27 mesh of a plain closed box section with end diaphragms (no interfaces), centred at 0."""
    blocks = box_section_blocks(length, width, height, wall, diaphragm_thickness)
    return _hex27_mesh("box", blocks, {}, material, element_size)


def bridge_mesh(structure: BridgeStructure = BridgeStructure(), material: StructuralMaterial = StructuralMaterial(),
                settings: ModalSettings = ModalSettings()) -> FEMesh:
    """Hex27 mesh of the bridge with interfaces ``left``, ``right``, ``clamp`` (bridge frame).

    ``left``/``right`` hold all nodes of each journal (bearing seat), node mean = bearing centre
    x = -+journal_centre_x; bearing and gear both act on this one rigid interface per end (the
    gear flange is modelled as elastic structure hanging on the journal). ``clamp`` is the central patch of
    the top face (x-length ``structure.clamp_length``, full width) where the workpiece is clamped.
    The mass is the structure only.
    """
    regions = _bridge_regions(structure)
    return _hex27_mesh("bridge", bridge_blocks(structure), regions, material, settings.element_size)


def slide_structural_volume(structure: SlideStructure, element_size: float, nut_centre: bool = False) -> float:
    """Solid volume of the slide mesh, m^3 (used for the non-structural mass factor)."""
    regions = _slide_regions(structure, nut_centre)
    extra = [b for region in regions.values() for b in region]
    return blocks_volume(structured_hex_mesh(slide_blocks(structure), element_size, extra_blocks=extra))


def slide_mesh(structure: SlideStructure = SlideStructure(), material: StructuralMaterial = StructuralMaterial(),
               settings: ModalSettings = ModalSettings(), nut_centre: bool = False) -> FEMesh:
    """Hex27 mesh of the slide with interfaces ``bearing_left``, ``bearing_right``, ``column_left``,
    ``column_right`` (slide frame), and ``nut_centre`` (the nut of a single ball screw at the middle
    of the rear face) if ``nut_centre``.

    The density is scaled by the non-structural mass factor ``structure.mass / (rho V)`` so that
    the FE mass equals the described slide mass (stiffness unchanged). A factor below 1 (the
    described mass is lighter than the steel shape) is accepted down to 0.5; outside 0.5..2 a
    ValueError names ``SlideStructure.mass``.
    """
    volume = slide_structural_volume(structure, settings.element_size, nut_centre)
    density = structure.mass / volume
    factor = density / material.density
    if not 0.5 <= factor <= 2.0:
        raise ValueError(f"SlideStructure.mass: {structure.mass:.1f} kg is {factor:.2f} times the structural FE mass "
                         f"{material.density * volume:.1f} kg; expected a non-structural mass factor in 0.5..2 "
                         f"(adjust the slide geometry or mass)")
    return _hex27_mesh("slide", slide_blocks(structure), _slide_regions(structure, nut_centre), material,
                       settings.element_size, density=density)
