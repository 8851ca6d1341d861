"""Import FE models from commercial FEM (Abaqus, Ansys) into the modal pipeline.

The files are read by exudyn's ``FEMinterface`` readers; every file is validated here first, so
that a file exudyn cannot read gives a :class:`FEMImportError` naming the file and the problem
instead of a deep stack trace.

Abaqus
------
* input file (``.inp``): a ``*Part`` (or ``*Instance``) header directly followed by ``*Node``
  (lines ``id, x, y, z``, ids 1..n in order) and one ``*Element, type=...`` block of
  C3D4, C3D8(R), C3D10 (also the hybrid and modified C3D10H, C3D10MH, C3D10HS: the same
  10-node tetrahedron, Tet10) or C3D20(R) elements. Keywords as Abaqus/CAE writes them (``*Part``,
  ``*Node``, ``*Element``): exudyn's reader is case-sensitive.
* matrices (``*MATRIX OUTPUT, STIFFNESS, MASS, FORMAT=COORDINATE``): lines ``row col value``,
  1-based global DOF ``3 (node - 1) + k``. Both triangles (as Abaqus writes them) or one
  triangle (symmetrised after reading) are accepted.

Ansys
-----
* nodes (named-selection export ``.txt``): a header line, then ``number x y z`` (tab or space
  separated, decimal comma allowed), node numbers a permutation of 1..n.
* mass / stiffness matrices: MatrixMarket coordinate ``symmetric`` files (``*SMAT`` + ``*EXPORT,
  MMF``), one triangle, 1-based rows/cols in the solver's DOF order.
* DOF mapping vector (MatrixMarket array ``n 1``): the node number of each 3-DOF block.
* elements (optional ``.txt``): a header line, then ``number type n1 n2 ...`` with node numbers
  of the nodes file.

Interfaces (:func:`set_interfaces`): at least 3 distinct nodes that do not lie on one line (an
RBE2 interface on collinear nodes leaves a rotation unconstrained and a singular reduced mass
matrix).
"""
from __future__ import annotations

import hashlib
import os
import warnings
from pathlib import Path

import numpy as np

from .fem_mesh import Block
from .fem_modal import ModalModel, modal_model_from_fem

__all__ = [
    "FEMImportError",
    "import_abaqus",
    "import_ansys",
    "set_interfaces",
    "nodes_in_box",
    "modal_model_from_abaqus",
    "modal_model_from_ansys",
]

_ABAQUS_ELEMENT_NODES = {"C3D4": 4, "C3D8": 8, "C3D8R": 8, "C3D10": 10, "C3D10H": 10, "C3D10MH": 10,
                         "C3D10HS": 10, "C3D20": 20, "C3D20R": 20}


class FEMImportError(ValueError):
    """An FE file that cannot be imported; the message names the file and the problem."""


#: largest FE text file read (nodes, elements, DOF mapping, Abaqus input), bytes
MAX_FE_FILE_BYTES = 1 << 30


def _read_lines(path, what: str) -> list[str]:
    from .._util.atomicio import read_small_text

    p = Path(path)
    if not os.path.lexists(p):
        raise FEMImportError(f"{p}: {what} not found")
    try:  # a regular file of at most MAX_FE_FILE_BYTES (the one reader of input files)
        return read_small_text(p, MAX_FE_FILE_BYTES, what).splitlines()
    except ValueError as exc:
        raise FEMImportError(f"{p}: cannot read {what}: {exc}") from None


# ------------------------------------------------------------------------------------ Abaqus --
def _validate_abaqus_input(path) -> tuple[str, int]:
    """Check an Abaqus input file for what exudyn's reader needs; return (typeName, node count)."""
    lines = _read_lines(path, "Abaqus input file")
    header = None
    for i, line in enumerate(lines):
        s = line.strip()
        for key in ("*Part", "*Instance"):
            if s.lower().startswith(key.lower()) and not s.lower().startswith("*end"):
                if not s.startswith(key):
                    raise FEMImportError(f"{path}: line {i + 1}: keyword {s.split(',')[0]!r} must be written "
                                         f"{key!r} (exudyn's Abaqus reader is case-sensitive)")
                nxt = lines[i + 1].strip() if i + 1 < len(lines) else ""
                if nxt.lower().startswith("*node"):
                    if not nxt.startswith("*Node"):
                        raise FEMImportError(f"{path}: line {i + 2}: keyword {nxt.split(',')[0]!r} must be "
                                             f"written '*Node' (exudyn's Abaqus reader is case-sensitive)")
                    header = (i, key[1:])
                    break
        if header is not None:
            break
    if header is None:
        raise FEMImportError(f"{path}: no '*Part' (or '*Instance') header directly followed by '*Node' "
                             f"(exudyn reads the nodes of the first such part)")
    start, type_name = header
    # exudyn takes the FIRST line starting with '*<typeName>': it must be this one
    first = next(i for i, line in enumerate(lines) if line.startswith("*" + type_name))
    if first != start:
        raise FEMImportError(f"{path}: line {first + 1}: an earlier '*{type_name}' without nodes; exudyn "
                             f"reads only the first '*{type_name}' (merge parts or use one instance)")
    i = start + 2
    ids = []
    while i < len(lines) and not lines[i].startswith("*"):
        fields = lines[i].split(",")
        if len(fields) != 4:
            raise FEMImportError(f"{path}: line {i + 1}: expected 'id, x, y, z', got {lines[i].strip()!r}")
        try:
            ids.append(int(fields[0]))
            [float(v) for v in fields[1:]]
        except ValueError:
            raise FEMImportError(f"{path}: line {i + 1}: non-numeric node data {lines[i].strip()!r}") from None
        i += 1
    n = len(ids)
    if n == 0:
        raise FEMImportError(f"{path}: '*Node' block is empty")
    if ids != list(range(1, n + 1)):
        raise FEMImportError(f"{path}: node ids must be 1..{n} in order (exudyn numbers nodes by position)")
    if i >= len(lines) or not lines[i].lower().startswith("*element"):
        raise FEMImportError(f"{path}: line {i + 1}: expected '*Element, type=...' after the nodes")
    if not lines[i].startswith("*Element"):
        raise FEMImportError(f"{path}: line {i + 1}: keyword must be written '*Element' (case-sensitive)")
    try:
        etype = lines[i].split(",")[1].split("=")[1].strip()
    except IndexError:
        raise FEMImportError(f"{path}: line {i + 1}: expected '*Element, type=<type>'") from None
    if etype not in _ABAQUS_ELEMENT_NODES:
        raise FEMImportError(f"{path}: line {i + 1}: element type {etype!r} not supported by exudyn "
                             f"(supported: {', '.join(_ABAQUS_ELEMENT_NODES)})")
    n_el_nodes = _ABAQUS_ELEMENT_NODES[etype]
    i += 1
    n_elements = 0
    while i < len(lines) and not lines[i].startswith("*"):
        text, first_line = lines[i].strip(), i
        while text.endswith(",") and i + 1 < len(lines) and not lines[i + 1].startswith("*"):
            i += 1
            text += lines[i].strip()
        fields = [f for f in text.split(",")]
        if len(fields) != n_el_nodes + 1:
            raise FEMImportError(f"{path}: line {first_line + 1}: {etype} needs an id and {n_el_nodes} nodes, "
                                 f"got {len(fields) - 1}")
        try:
            conn = [int(f) for f in fields[1:]]
        except ValueError:
            raise FEMImportError(f"{path}: line {first_line + 1}: non-integer node numbers") from None
        bad = [c for c in conn if not 1 <= c <= n]
        if bad:
            raise FEMImportError(f"{path}: line {first_line + 1}: element refers to node {bad[0]}, which is not "
                                 f"in the '*Node' block (nodes 1..{n})")
        n_elements += 1
        i += 1
    if n_elements == 0:
        raise FEMImportError(f"{path}: '*Element' block is empty")
    return type_name, n


def _parse_triplets(path, what: str, skip_header_lines: int) -> np.ndarray:
    """``row col value`` lines as an (m, 3) float array: numpy's C reader, the line-wise reader
    only to name what is wrong in a file numpy refuses."""
    p = Path(path)
    if not p.is_file():
        raise FEMImportError(f"{p}: {what} not found")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # an empty file: reported below
            data = np.loadtxt(p, dtype=float, ndmin=2, skiprows=skip_header_lines, comments=None)
        if data.shape[0] and data.shape[1] == 3:
            return data
    except (ValueError, UnicodeDecodeError):
        pass
    lines = _read_lines(path, what)[skip_header_lines:]
    rows = [ln.split() for ln in lines if ln.strip()]
    if not rows:
        raise FEMImportError(f"{path}: {what} has no entries")
    if any(len(r) != 3 for r in rows):
        k = next(j for j, r in enumerate(rows) if len(r) != 3)
        raise FEMImportError(f"{path}: {what}: expected 'row col value' per line, got {' '.join(rows[k])!r}")
    try:
        return np.array(rows, dtype=float)
    except ValueError:
        raise FEMImportError(f"{path}: {what}: non-numeric entries") from None


def _read_triplets(path, what: str, n_dof: int, one_based=True, skip_header_lines=0) -> np.ndarray:
    """Parse ``row col value`` lines; check indices against ``n_dof``; return (m, 3) 0-based triplets."""
    data = _parse_triplets(path, what, skip_header_lines)
    if not np.all(np.isfinite(data)):
        raise FEMImportError(f"{path}: {what}: non-numeric entries (NaN or inf)")
    idx = data[:, :2]
    if not np.all(idx == np.round(idx)):
        raise FEMImportError(f"{path}: {what}: row/column indices must be integers")
    data[:, :2] -= 1 if one_based else 0
    if data[:, :2].min() < 0:
        raise FEMImportError(f"{path}: {what}: indices must be >= {1 if one_based else 0}")
    size = int(data[:, :2].max()) + 1
    if size > n_dof:
        raise FEMImportError(f"{path}: {what} has {size} DOF, but the mesh has {n_dof // 3} nodes = {n_dof} DOF "
                             f"(mismatched DOF counts)")
    diag = np.zeros(n_dof, dtype=bool)
    on_diag = data[:, 0] == data[:, 1]
    diag[data[on_diag, 0].astype(int)] = True
    if not diag.all():
        missing = np.flatnonzero(~diag)
        raise FEMImportError(f"{path}: {what}: missing matrix entries: no diagonal entry for {missing.size} of "
                             f"{n_dof} DOF (first: DOF {missing[0] + 1}, node {missing[0] // 3 + 1}); "
                             f"mismatched DOF counts or a truncated file")
    return data


def _storage(triplets) -> str:
    off = triplets[:, 0] != triplets[:, 1]
    if not off.any():
        return "diagonal"
    lower = np.all(triplets[off, 0] > triplets[off, 1])
    upper = np.all(triplets[off, 0] < triplets[off, 1])
    return "lower" if lower else "upper" if upper else "full"


def _check_symmetric(matrix, path, what):
    asym = abs(matrix - matrix.T).max()
    scale = abs(matrix).max()
    if asym > 1e-9 * scale:
        raise FEMImportError(f"{path}: {what} is not symmetric (max |A - A^T| = {asym:.3g}, max |A| = {scale:.3g})")


def _symmetrise_triangle(matrix):
    import scipy.sparse as sp

    d = sp.diags(matrix.diagonal())
    return (matrix + matrix.T - d).tocsr()


def import_abaqus(input_file, mass_file, stiffness_file):
    """Read an Abaqus mesh and its mass and stiffness matrices into an exudyn ``FEMinterface``.

    Parameters
    ----------
    input_file : path-like
        Abaqus input file with one part or instance (see module docstring).
    mass_file, stiffness_file : path-like
        Matrices in coordinate format (``FORMAT=COORDINATE``).

    Returns
    -------
    exudyn.FEM.FEMinterface
        Nodes (m), elements, surface triangles, M (kg) and K (N/m) as scipy CSR.

    Raises
    ------
    FEMImportError
        If a file is missing or not in the form exudyn reads (message names file and problem).
    """
    from exudyn.FEM import FEMinterface

    import scipy.sparse as sp

    type_name, n_nodes = _validate_abaqus_input(input_file)
    n_dof = 3 * n_nodes
    fem = FEMinterface()
    fem.ImportFromAbaqusInputFile(str(input_file), typeName=type_name)
    # the matrices as exudyn's ReadMassMatrixFromAbaqus / ReadStiffnessMatrixFromAbaqus build them
    # (triplets, 1-based -> 0-based, scipy CSR summing duplicates), from the one validated read
    for attr, path, what in (("massMatrix", mass_file, "mass matrix"),
                             ("stiffnessMatrix", stiffness_file, "stiffness matrix")):
        t = _read_triplets(path, what, n_dof)
        storage = _storage(t)
        A = sp.csr_matrix((t[:, 2], (t[:, 0].astype(np.int64), t[:, 1].astype(np.int64))), shape=(n_dof, n_dof))
        del t
        if storage in ("lower", "upper"):
            A = _symmetrise_triangle(A)
        _check_symmetric(A, path, what)
        setattr(fem, attr, A)
    return fem


# ------------------------------------------------------------------------------------- Ansys --
def _validate_ansys_nodes(path) -> int:
    lines = _read_lines(path, "Ansys node file")
    rows = [ln.split() for ln in lines[1:] if ln.strip()]
    if not rows:
        raise FEMImportError(f"{path}: Ansys node file has no nodes (expected a header line, then 'number x y z')")
    numbers = []
    for k, r in enumerate(rows):
        if len(r) != 4:
            raise FEMImportError(f"{path}: line {k + 2}: expected 'number x y z', got {' '.join(r)!r}")
        try:
            numbers.append(int(r[0]))
            [float(v.replace(",", ".")) for v in r[1:]]
        except ValueError:
            raise FEMImportError(f"{path}: line {k + 2}: non-numeric node data {' '.join(r)!r}") from None
    n = len(numbers)
    if sorted(numbers) != list(range(1, n + 1)):
        raise FEMImportError(f"{path}: node numbers must be a permutation of 1..{n} (exudyn numbers nodes by rank)")
    return n


def _mmf_header(path, what, lines, kind):
    k = 0
    if not lines or not lines[0].startswith("%%MatrixMarket"):
        raise FEMImportError(f"{path}: {what}: expected a MatrixMarket file ('%%MatrixMarket' in line 1)")
    head = lines[0].lower()
    if kind not in head:
        raise FEMImportError(f"{path}: {what}: expected a MatrixMarket '{kind}' file, got {lines[0].strip()!r}")
    while k < len(lines) and lines[k].startswith("%"):
        k += 1
    if k >= len(lines):
        raise FEMImportError(f"{path}: {what}: size line missing")
    return head, k


def _validate_ansys_matrix(path, what, n_dof):
    lines = _read_lines(path, what)
    head, k = _mmf_header(path, what, lines, "coordinate")
    if "symmetric" not in head:
        raise FEMImportError(f"{path}: {what}: exudyn's Ansys reader expects a 'symmetric' MatrixMarket file "
                             f"(one triangle)")
    try:
        nr, nc, nnz = (int(v) for v in lines[k].split())
    except ValueError:
        raise FEMImportError(f"{path}: {what}: line {k + 1}: expected 'rows cols entries'") from None
    if nr != nc or nr != n_dof:
        raise FEMImportError(f"{path}: {what} is {nr} x {nc}, but the nodes give {n_dof} DOF (mismatched DOF counts)")
    body = [ln for ln in lines[k + 1:] if ln.strip()]
    if len(body) != nnz:
        raise FEMImportError(f"{path}: {what}: header announces {nnz} entries, file has {len(body)} "
                             f"(missing matrix entries or truncated file)")
    trip = _read_triplets(path, what, n_dof, skip_header_lines=k + 1)
    if _storage(trip) == "full":
        raise FEMImportError(f"{path}: {what}: both triangles stored; a 'symmetric' MatrixMarket file holds one "
                             f"(exudyn would double the off-diagonal terms)")


def _validate_ansys_mapping(path, n_nodes):
    lines = _read_lines(path, "DOF mapping vector")
    _, k = _mmf_header(path, "DOF mapping vector", lines, "array")
    try:
        n, one = (int(v) for v in lines[k].split())
    except ValueError:
        raise FEMImportError(f"{path}: DOF mapping vector: line {k + 1}: expected 'n 1'") from None
    body = [ln.strip() for ln in lines[k + 1:] if ln.strip()]
    if one != 1 or n != len(body):
        raise FEMImportError(f"{path}: DOF mapping vector: header '{n} {one}' does not match {len(body)} lines")
    try:
        nodes = [int(v) for v in body]
    except ValueError:
        raise FEMImportError(f"{path}: DOF mapping vector: non-integer node numbers") from None
    if sorted(nodes) != list(range(1, n_nodes + 1)):
        raise FEMImportError(f"{path}: DOF mapping vector must list each of the {n_nodes} nodes once "
                             f"(mismatched DOF counts), got {n} entries")


def import_ansys(nodes_file, mass_file, stiffness_file, dof_mapping_file, elements_file=None):
    """Read Ansys exports (nodes, MMF mass and stiffness, DOF mapping) into an exudyn ``FEMinterface``.

    Parameters
    ----------
    nodes_file : path-like
        Nodal coordinates (named-selection export), m.
    mass_file, stiffness_file : path-like
        MatrixMarket coordinate symmetric files, kg and N/m.
    dof_mapping_file : path-like
        MatrixMarket array with the node number of each 3-DOF block of the matrices.
    elements_file : path-like, optional
        Element connectivity (for the surface drawing); without it the body has no surface.

    Returns
    -------
    exudyn.FEM.FEMinterface

    Raises
    ------
    FEMImportError
    """
    from exudyn.FEM import FEMinterface

    n_nodes = _validate_ansys_nodes(nodes_file)
    n_dof = 3 * n_nodes
    _validate_ansys_mapping(dof_mapping_file, n_nodes)
    for path, what in ((mass_file, "mass matrix"), (stiffness_file, "stiffness matrix")):
        _validate_ansys_matrix(path, what, n_dof)
    fem = FEMinterface()
    fem.ReadNodalCoordinatesFromAnsys(str(nodes_file))
    fem.ReadMassMatrixFromAnsys(str(mass_file), str(dof_mapping_file))
    fem.ReadStiffnessMatrixFromAnsys(str(stiffness_file), str(dof_mapping_file))
    if elements_file is not None:
        lines = _read_lines(elements_file, "Ansys element file")
        for k, ln in enumerate(lines[1:]):
            r = ln.split()
            if len(r) < 3 or r[0] != str(k + 1):
                raise FEMImportError(f"{elements_file}: line {k + 2}: expected 'number type nodes...' numbered "
                                     f"from 1 without gaps")
            try:
                conn = [int(v) for v in r[2:]]
            except ValueError:
                raise FEMImportError(f"{elements_file}: line {k + 2}: non-integer node numbers in "
                                     f"{' '.join(r[2:])!r}") from None
            bad = [c for c in conn if not 1 <= c <= n_nodes]
            if bad:
                raise FEMImportError(f"{elements_file}: line {k + 2}: element {r[0]} refers to node {bad[0]}, "
                                     f"which is not in the nodes file {nodes_file} (nodes 1..{n_nodes})")
        fem.ReadElementsFromAnsys(str(elements_file))
    for attr, path, what in (("massMatrix", mass_file, "mass matrix"),
                             ("stiffnessMatrix", stiffness_file, "stiffness matrix")):
        A = getattr(fem, attr).tocsr()
        if A.shape != (n_dof, n_dof):
            raise FEMImportError(f"{path}: {what} maps to shape {A.shape}, expected ({n_dof}, {n_dof})")
        _check_symmetric(A, path, what)
        setattr(fem, attr, A)
    return fem


# ---------------------------------------------------------------------------- interfaces ------
def nodes_in_box(fem, lower, upper) -> np.ndarray:
    """Indices of the ``fem`` nodes inside the closed axis-aligned box [lower, upper], m."""
    return np.flatnonzero(Block(tuple(lower), tuple(upper)).contains(fem.GetNodePositionsAsArray(), tol=1e-9))


def _check_spans_a_plane(name: str, positions: np.ndarray) -> None:
    """Refuse interface nodes on one line (or one point): rank of the centred coordinates < 2."""
    centred = positions - positions.mean(axis=0)
    s = np.linalg.svd(centred, compute_uv=False)
    scale = max(float(np.abs(positions).max()), float(s[0]) if s.size else 0.0, 1e-300)
    rank = int(np.sum(s > 1e-9 * scale))
    if rank < 2:
        shape = "one point" if rank == 0 else "one line"
        raise ValueError(f"interface {name!r}: its {positions.shape[0]} nodes lie on {shape} (rank {rank} of the "
                         f"centred node coordinates, 2 or 3 needed): a rigid interface on them leaves a rotation "
                         f"free and the reduced mass matrix singular; select nodes spanning a face")


def set_interfaces(fem, interfaces) -> list[str]:
    """Store interface node sets (uniform weights) in ``fem``; returns the names in order.

    Parameters
    ----------
    interfaces : dict[str, array_like of int]
        Interface name -> node indices (0-based); the first becomes the floating frame.

    Raises
    ------
    ValueError
        Fewer than 3 nodes, indices out of range, nodes shared with an earlier interface, or nodes
        on one line (rank < 2 of their centred coordinates).
    """
    n = fem.NumberOfNodes()
    sets, seen = [], set()
    for name, nodes in interfaces.items():
        idx = np.unique(np.asarray(nodes, dtype=np.int64))
        if idx.size < 3:
            raise ValueError(f"interface {name!r}: needs at least 3 nodes, got {idx.size}")
        if idx.min() < 0 or idx.max() >= n:
            raise ValueError(f"interface {name!r}: node indices must lie in 0..{n - 1}")
        if seen.intersection(idx.tolist()):
            raise ValueError(f"interface {name!r}: shares nodes with an earlier interface")
        _check_spans_a_plane(name, fem.GetNodePositionsAsArray()[idx])
        seen.update(idx.tolist())
        sets.append({"Name": name, "NodeNumbers": idx, "NodeWeights": np.full(idx.size, 1.0 / idx.size),
                     "type": "boundary"})
    fem.nodeSets = sets
    return list(interfaces)


def _files_key(files) -> list[str]:
    return [hashlib.sha256(Path(f).read_bytes()).hexdigest() for f in files if f is not None]


def modal_model_from_abaqus(name, input_file, mass_file, stiffness_file, interfaces, n_eigenmodes: int,
                            modal_damping: float = 0.0, use_cache: bool = True, **options) -> ModalModel:
    """Import Abaqus files and reduce them (Craig-Bampton RBE2) like the built-in structures.

    ``interfaces``: dict name -> node indices, or a callable ``fem -> dict`` (e.g. using
    :func:`nodes_in_box`). The cache key is the files' content hash plus the interfaces.
    ``options``: the keywords of :func:`~feeddrive.mbs_models.fem_modal.modal_model_from_fem`
    (``reduction``, ``solver``, ``progress``, ``force``, ``free_free``).
    """
    fem = import_abaqus(input_file, mass_file, stiffness_file)
    return _reduce(name, fem, interfaces, n_eigenmodes, modal_damping,
                   _files_key([input_file, mass_file, stiffness_file]) if use_cache else None, options)


def modal_model_from_ansys(name, nodes_file, mass_file, stiffness_file, dof_mapping_file, interfaces,
                           n_eigenmodes: int, modal_damping: float = 0.0, elements_file=None,
                           use_cache: bool = True, **options) -> ModalModel:
    """Import Ansys exports and reduce them (Craig-Bampton RBE2); see :func:`modal_model_from_abaqus`."""
    fem = import_ansys(nodes_file, mass_file, stiffness_file, dof_mapping_file, elements_file)
    files = [nodes_file, mass_file, stiffness_file, dof_mapping_file, elements_file]
    return _reduce(name, fem, interfaces, n_eigenmodes, modal_damping, _files_key(files) if use_cache else None,
                   options)


def _reduce(name, fem, interfaces, n_eigenmodes, modal_damping, files_key, options):
    sets = interfaces(fem) if callable(interfaces) else interfaces
    names = set_interfaces(fem, sets)
    key = None
    if files_key is not None:
        key = {"kind": "import", "files": files_key,
               "interfaces": {k: np.asarray(v).tolist() for k, v in sets.items()}}
    return modal_model_from_fem(name, fem, names, n_eigenmodes, modal_damping, cache_key=key, **options)
