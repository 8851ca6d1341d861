"""Craig-Bampton (RBE2) modal models of the FE structures, cached on disk, and their Exudyn bodies.

Pipeline: an FE model (nodes, surface triangles, M, K) in exudyn's ``FEMinterface`` is reduced
with 6 static (RBE2) modes per interface except the first, plus ``n_eigenmodes`` fixed-interface
eigenmodes, into the data of exudyn's ``ObjectFFRFreducedOrderInterface``, and
:func:`add_modal_body` adds the ``ObjectFFRFreducedOrder`` with one ``MarkerSuperElementRigid``
per interface. Two reductions give the same model (``reduction``):

* ``"feeddrive"`` (default): :mod:`~feeddrive.mbs_models.fem_reduction`, exudyn's conventions,
  one factorisation of the interior stiffness (CHOLMOD when installed, else SuperLU) for the static
  modes and the shift-invert eigen-solver, a work estimate before it starts and a progress bar;
  made for bodies of CAD size (a million DOF);
* ``"exudyn"``: exudyn's ``ComputeHurtyCraigBamptonModes`` (scipy, ``HCBstaticModeSelection.RBE2``)
  and ``ObjectFFRFreducedOrderInterface(fem)``, plus the free-free frequencies of the full model.

The free-free frequencies of the full FE model (:attr:`ModalModel.free_free_frequencies`) only
serve reports; the ``feeddrive`` reduction computes them when asked (``free_free=True``: a second
factorisation of the whole mesh), else the array is empty.

Floating frame
--------------
The first interface becomes the floating frame (exudyn excludes its 6 rigid-body static modes): no
mode moves the first interface's nodes, so the body's reference node follows that interface
rigidly. The node's reference position is the body-frame origin (the node coordinates are in the
body frame); the markers sit at the interface centres (node means). Order the interfaces so that
the first one is where the body is best "held" (bridge: left journal; slide: left bearing seat).

Cache
-----
A reduced model is written to ``feeddrive._util.cache.cache_dir("modal")`` keyed by a stable hash of
geometry, material, mesh and mode settings and the exudyn version. The cache keeps what the
simulation needs (exudyn's reduced-order data, interfaces, frequencies), not the full M and K:
a model loaded from the cache has ``fem.massMatrix is None`` (rebuild the mesh for them). An entry
is one NPZ of plain numeric arrays and a JSON ``info`` text, written private (``0600``) and read
with ``allow_pickle=False``; an entry that is not exactly that is reported (``CacheWarning``) and
rebuilt.

Determinism: ARPACK's start vector makes the eigenvectors of degenerate (repeated) eigenvalues an
arbitrary basis of their eigenspace; each eigenmode's sign is normalised (positive projection on a
fixed irregular probe vector), and the cache pins one realisation.
"""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from .._util.build_lock import exclusive_entry
from .._util.cache import cache_dir, stable_hash
from .fem_modal_cache import load_reduced, save_reduced
from .fem_mesh import FEMesh, bridge_mesh, slide_mesh
from ..config.structure import BridgeStructure, ModalSettings, SlideStructure, StructuralMaterial
from .modal_body import ModalBody, add_modal_body, reduced_free_free_modes  # public names of this module too

__all__ = [
    "Interface",
    "ModalModel",
    "ModalBody",
    "fem_interface_from_mesh",
    "modal_model_from_fem",
    "modal_model_from_mesh",
    "bridge_modal_model",
    "slide_modal_model",
    "add_modal_body",
    "free_free_frequencies",
    "free_free_modes",
    "reduced_free_free_modes",
    "REDUCTIONS",
    "BRIDGE_INTERFACES",
    "SLIDE_INTERFACES",
    "SLIDE_NUT_CENTRE",
    "CACHE_FORMAT",
]

CACHE_FORMAT = 4  # bump when the cached content changes (4: sealed entries, feeddrive._util.cache)
#: the feeddrive reduction's part of the cache key (bump when its result changes beyond round-off)
_REDUCTION_TAG = "feeddrive-cb-1"


@dataclass(frozen=True, eq=False)
class Interface:
    """A rigid (RBE2) interface of a modal body.

    Attributes
    ----------
    name : str
        Interface name (``"left"``, ``"bearing_left"``, ...).
    nodes : ndarray of int
        FE node indices.
    weights : ndarray
        Node weights (uniform, summing to 1) used by the RBE2 static modes and the marker.
    centre : ndarray, shape (3,)
        Weighted mean of the node positions in the body frame, m (the marker position).
    """

    name: str
    nodes: np.ndarray
    weights: np.ndarray
    centre: np.ndarray


@dataclass(frozen=True, eq=False)
class ModalModel:
    """A Craig-Bampton reduced flexible body ready to be added to an Exudyn mbs.

    Attributes
    ----------
    name : str
        Body name.
    fem : exudyn.FEM.FEMinterface
        Nodes, surface, node sets, mode basis, eigenvalues (and M, K unless loaded from the cache).
    reduced : exudyn.FEM.ObjectFFRFreducedOrderInterface
        Reduced-order data for ``ObjectFFRFreducedOrder``.
    interfaces : dict[str, Interface]
        Interfaces in mode order; the first one is the floating frame.
    mass : float
        FE mass, kg.
    centre_of_mass : ndarray, shape (3,)
        Centre of mass in the body frame, m.
    inertia : ndarray, shape (3, 3)
        Inertia tensor about the centre of mass, body-frame axes, kg m^2.
    n_modal_coordinates : int
        Number of modal coordinates: 6 (interfaces - 1) + n_eigenmodes.
    n_eigenmodes : int
        Number of fixed-interface eigenmodes.
    free_free_frequencies : ndarray
        First n_eigenmodes + 6 flexible eigenfrequencies of the free-free full FE model, Hz; empty
        when the reduction was not asked for them (``free_free=False``).
    fixed_interface_frequencies : ndarray
        Eigenfrequencies of the fixed-interface eigenmodes (all interfaces clamped), Hz.
    modal_damping : float
        Damping ratio at the first fixed-interface eigenfrequency (stiffness-proportional).
    build_time : float
        Wall time to build (or load) this model, s.
    from_cache : bool
        True if loaded from the cache.
    cache_file : pathlib.Path or None
        Cache file of this model.
    """

    name: str
    fem: object
    reduced: object
    interfaces: dict
    mass: float
    centre_of_mass: np.ndarray
    inertia: np.ndarray
    n_modal_coordinates: int
    n_eigenmodes: int
    free_free_frequencies: np.ndarray
    fixed_interface_frequencies: np.ndarray
    modal_damping: float
    build_time: float = 0.0
    from_cache: bool = False
    cache_file: Path | None = None

    @property
    def stiffness_damping_factor(self) -> float:
        """Stiffness-proportional damping factor beta = 2 zeta / omega_1, s."""
        if self.fixed_interface_frequencies.size == 0 or self.modal_damping == 0.0:
            return 0.0
        return 2.0 * self.modal_damping / (2.0 * np.pi * self.fixed_interface_frequencies[0])

    @property
    def node_positions(self) -> np.ndarray:
        """FE node positions in the body frame, (n, 3), m."""
        return np.asarray(self.reduced.xRef).reshape(-1, 3)

    @property
    def mode_basis(self) -> np.ndarray:
        """Mode basis (3 n, n_modal_coordinates), columns: static modes then eigenmodes."""
        return np.asarray(self.reduced.modeBasis)


def fem_interface_from_mesh(mesh: FEMesh):
    """An exudyn ``FEMinterface`` holding the nodes, surface, node sets, M and K of ``mesh``."""
    from exudyn.FEM import FEMinterface

    fem = FEMinterface()
    fem.nodes = {"Position": np.ascontiguousarray(mesh.nodes, dtype=float)}
    fem.elements = [{"Name": mesh.name, "Hex27": mesh.hexahedra}]  # informational (exudyn draws the surface)
    fem.surface = [{"Name": mesh.name, "Trigs": mesh.triangles}]
    fem.massMatrix = mesh.mass_matrix.tocsr()
    fem.stiffnessMatrix = mesh.stiffness_matrix.tocsr()
    fem.nodeSets = [
        {"Name": k, "NodeNumbers": v, "NodeWeights": np.full(v.size, 1.0 / v.size), "type": "boundary"}
        for k, v in mesh.node_sets.items()
    ]
    fem.metaData = {"source": "feeddrive.mbs_models.fem_mesh (scikit-fem Hex27)"}
    return fem


def free_free_modes(mass_matrix, stiffness_matrix, n_flexible: int, n_rigid: int = 6, solver: str = "auto"):
    """First ``n_flexible`` free-free eigenmodes of an FE model (rigid-body modes skipped).

    Shift-invert Lanczos (scipy ``eigsh``) about a small negative shift, so the singular
    free-free K needs no constraint; the shifted matrix (symmetric positive definite) is factorised
    once by :func:`~feeddrive.mbs_models.fem_solvers.factorize_spd` (``solver``: CHOLMOD when
    installed, else SuperLU with a symmetric minimum-degree ordering) and the Lanczos start vector
    is fixed (deterministic).

    Returns
    -------
    frequencies : ndarray, Hz
    shapes : ndarray, shape (n_dof, n_flexible), mass-normalised
    """
    from scipy.sparse.linalg import LinearOperator, eigsh

    from .fem_solvers import factorize_spd

    sigma = -1.0e3  # (rad/s)^2, below the rigid-body modes
    M = mass_matrix.tocsr()
    K = stiffness_matrix.tocsr()
    factor = factorize_spd((K - sigma * M).tocsr(), solver)
    op_inv = LinearOperator(K.shape, matvec=factor.solve, dtype=float)
    v0 = np.ones(K.shape[0]) / np.sqrt(K.shape[0])
    lam, vec = eigsh(K, k=n_flexible + n_rigid, M=M, sigma=sigma, which="LM", OPinv=op_inv, v0=v0)
    order = np.argsort(lam)[n_rigid:]
    return np.sqrt(np.abs(lam[order])) / (2.0 * np.pi), vec[:, order]


def free_free_frequencies(mass_matrix, stiffness_matrix, n_flexible: int, n_rigid: int = 6,
                          solver: str = "auto") -> np.ndarray:
    """First ``n_flexible`` free-free eigenfrequencies, Hz (see :func:`free_free_modes`)."""
    return free_free_modes(mass_matrix, stiffness_matrix, n_flexible, n_rigid, solver)[0]


def _normalise_mode_signs(mode_basis: np.ndarray, first: int) -> None:
    """In place: flip columns from ``first`` on so that their projection on a fixed probe is positive.

    The probe is a fixed, irregular vector (no symmetry), so symmetric and antisymmetric modes of
    symmetric structures get a reproducible sign (a largest-entry rule would tie there).
    """
    probe = np.sin(1.0 + 0.618033988749895 * np.arange(mode_basis.shape[0]))
    for j in range(first, mode_basis.shape[1]):
        if probe @ mode_basis[:, j] < 0.0:
            mode_basis[:, j] *= -1.0


def _mass_properties(reduced):
    """Mass, centre of mass and inertia about it from exudyn's reduced-order data."""
    m = float(reduced.totalMass)
    c = np.asarray(reduced.chiU, dtype=float).copy()
    J0 = np.asarray(reduced.inertiaLocal, dtype=float)  # about the body-frame origin
    J = J0 - m * (np.dot(c, c) * np.eye(3) - np.outer(c, c))
    return m, c, 0.5 * (J + J.T)


def _interfaces_from_fem(fem, names) -> dict:
    nodes = fem.GetNodePositionsAsArray()
    out = {}
    for s in fem.nodeSets:
        idx = np.asarray(s["NodeNumbers"], dtype=np.int64)
        w = np.asarray(s["NodeWeights"], dtype=float)
        out[s["Name"]] = Interface(s["Name"], idx, w, (w[:, None] * nodes[idx]).sum(axis=0))
    return {k: out[k] for k in names}


def _cache_path(name: str, key: str) -> Path:
    return cache_dir("modal") / f"{name}-{key}.npz"


def _save_cache(model: ModalModel, key: str) -> Path | None:
    """Write the model to its cache entry (:func:`~.fem_modal_cache.save_reduced`)."""
    return save_reduced(model, _cache_path(model.name, key), CACHE_FORMAT, key)


def _load_cache(name: str, key: str):
    """The cached ModalModel or None (absent or unreadable entries are rebuilt;
    :func:`~.fem_modal_cache.load_reduced`)."""
    parts = load_reduced(name, _cache_path(name, key), CACHE_FORMAT, key)
    return None if parts is None else _finish(name, *parts)


def _finish(name, fem, reduced, names, n_eigenmodes, ff, damping, build_time, from_cache, cache_file):
    m, c, J = _mass_properties(reduced)
    return ModalModel(
        name=name, fem=fem, reduced=reduced, interfaces=_interfaces_from_fem(fem, names),
        mass=m, centre_of_mass=c, inertia=J, n_modal_coordinates=int(reduced.nModes),
        n_eigenmodes=int(n_eigenmodes), free_free_frequencies=np.asarray(ff, dtype=float),
        fixed_interface_frequencies=np.sqrt(np.abs(np.asarray(fem.eigenValues, dtype=float))) / (2 * np.pi),
        modal_damping=float(damping), build_time=float(build_time), from_cache=from_cache, cache_file=cache_file,
    )


REDUCTIONS = ("feeddrive", "exudyn")


def modal_model_from_fem(name: str, fem, interface_names, n_eigenmodes: int, modal_damping: float = 0.0,
                         cache_key=None, *, reduction: str = "feeddrive", solver: str = "auto", progress=None,
                         force: bool = False, free_free: bool | None = None, spill: bool | None = None,
                         on_stage=None) -> ModalModel:
    """Craig-Bampton (RBE2) reduce a ``FEMinterface`` that holds nodes, M, K and node sets.

    Parameters
    ----------
    name : str
        Body name.
    fem : exudyn.FEM.FEMinterface
        With ``nodes['Position']``, ``massMatrix``, ``stiffnessMatrix`` (scipy CSR) and
        ``nodeSets`` named as in ``interface_names`` (weights summing to 1).
    interface_names : sequence of str
        Interfaces in mode order; the first one becomes the floating frame.
    n_eigenmodes : int
        Fixed-interface eigenmodes to keep (>= 1).
    modal_damping : float
        Damping ratio at the first fixed-interface eigenfrequency.
    cache_key : JSON-serialisable, optional
        If given, the model is loaded from / stored in the modal cache under
        ``stable_hash([cache_key, exudyn version, CACHE_FORMAT, n_eigenmodes, interface_names,
        modal_damping])``, with the reduction and ``free_free`` in the key for the ``feeddrive``
        reduction.
    reduction : {"feeddrive", "exudyn"}
        Which Craig-Bampton implementation (module docstring).
    solver : str
        Factorisation of the ``feeddrive`` reduction (:data:`~feeddrive.mbs_models.fem_solvers.SOLVERS`).
    progress : None, bool, "auto" or text stream
        Progress bar of the ``feeddrive`` reduction (silent by default).
    force : bool
        Run the ``feeddrive`` reduction even beyond the work limits of :mod:`feeddrive._util.work_limits`.
    free_free : bool, optional
        Also compute the free-free frequencies of the full model (default: only with ``exudyn``).
    spill : bool, optional
        Move ``fem``'s M and K to a temporary folder while the ``feeddrive`` reduction's factor is
        built (default: when the estimated peak memory calls for it,
        :func:`~feeddrive.mbs_models.fem_reduction.spill_wanted`); frees memory only when nothing
        else refers to them.
    on_stage : callable, optional
        Called with the name of each stage of the ``feeddrive`` reduction as it ends (those of
        :func:`~feeddrive.mbs_models.fem_reduction.craig_bampton_rbe2`, then ``"reduced data"``,
        and ``"free-free"`` when computed), e.g. to read the memory of each stage.

    Returns
    -------
    ModalModel

    Raises
    ------
    feeddrive._util.work_limits.WorkLimitError
        The ``feeddrive`` reduction's estimate is beyond the limits (unless ``force``).
    """
    names = list(interface_names)
    if not names:
        raise ValueError(f"{name}: at least one interface is needed (the floating frame)")
    if isinstance(n_eigenmodes, bool) or not isinstance(n_eigenmodes, (int, np.integer)) or n_eigenmodes < 1:
        raise ValueError(f"{name}: n_eigenmodes must be an integer >= 1, got {n_eigenmodes!r}")
    if not 0.0 <= modal_damping < 1.0:
        raise ValueError(f"{name}: modal_damping must be a damping ratio in [0, 1), got {modal_damping!r}")
    if reduction not in REDUCTIONS:
        raise ValueError(f"{name}: reduction: expected one of {', '.join(REDUCTIONS)}, got {reduction!r}")
    if free_free is None:
        free_free = reduction == "exudyn"
    sets = {s["Name"]: s for s in fem.nodeSets}
    missing = [n for n in names if n not in sets]
    if missing:
        raise ValueError(f"{name}: interfaces {missing} are not node sets of the FE model (have {sorted(sets)})")
    key = None
    if cache_key is not None:
        own = [] if reduction == "exudyn" else [{"reduction": _REDUCTION_TAG, "free_free": bool(free_free)}]
        key = _model_key([cache_key] + own if own else cache_key, n_eigenmodes, names, modal_damping)
        # a second process that needs the same model waits for this one's entry
        with exclusive_entry(_cache_path(name, key), lambda: _load_cache(name, key)) as cached:
            if cached is not None:
                return cached
            return _reduce(name, fem, names, sets, n_eigenmodes, modal_damping, key, reduction, solver, progress,
                           force, free_free, spill, on_stage)
    return _reduce(name, fem, names, sets, n_eigenmodes, modal_damping, key, reduction, solver, progress,
                   force, free_free, spill, on_stage)


def _reduce(name, fem, names, sets, n_eigenmodes, modal_damping, key, reduction, solver, progress, force,
            free_free, spill, on_stage) -> ModalModel:
    """The Craig-Bampton reduction of :func:`modal_model_from_fem`, stored under ``key`` unless None."""
    from exudyn.FEM import HCBstaticModeSelection, ObjectFFRFreducedOrderInterface

    t0 = time.perf_counter()
    fem.nodeSets = [sets[n] for n in names] + [s for s in fem.nodeSets if s["Name"] not in names]
    boundary = [np.asarray(sets[n]["NodeNumbers"], dtype=np.int64) for n in names]
    weights = [np.asarray(sets[n]["NodeWeights"], dtype=float) for n in names]
    n_static = 6 * (len(names) - 1)
    if reduction == "exudyn":
        fem.ComputeHurtyCraigBamptonModes(boundaryNodesList=boundary, nEigenModes=int(n_eigenmodes),
                                          useSparseSolver=True, computationMode=HCBstaticModeSelection.RBE2,
                                          boundaryNodesWeights=weights, timerTreshold=10**12)
        basis = fem.modeBasis["matrix"]
        order = np.argsort(fem.eigenValues)
        fem.eigenValues = np.asarray(fem.eigenValues)[order]
        basis[:, n_static:] = basis[:, n_static:][:, order]
        _normalise_mode_signs(basis, first=n_static)
        reduced = ObjectFFRFreducedOrderInterface(fem)
    else:
        from .ffrf_data import ffrf_reduced_data
        from .fem_reduction import (MatrixStore, craig_bampton_rbe2, estimate_reduction,
                                    spill_wanted)

        if spill is None:
            spill = spill_wanted(estimate_reduction(
                fem.stiffnessMatrix.shape[0], fem.stiffnessMatrix.nnz, fem.massMatrix.nnz,
                3 * sum(b.size for b in boundary), n_static, int(n_eigenmodes), solver))
        store = MatrixStore(fem.massMatrix, fem.stiffnessMatrix, spill=bool(spill))
        if store.spilled:
            fem.massMatrix = fem.stiffnessMatrix = None  # handed over to the store
        try:
            cb = craig_bampton_rbe2(None, None, fem.GetNodePositionsAsArray(), boundary, weights, int(n_eigenmodes),
                                    solver=solver, progress=progress, force=force, name=name, matrices=store,
                                    on_stage=on_stage)
        finally:
            fem.massMatrix, fem.stiffnessMatrix = store.get("M", keep=True), store.get("K", keep=True)
            store.close()
        basis = cb.mode_basis
        _normalise_mode_signs(basis, first=n_static)
        fem.modeBasis = {"matrix": basis, "type": "HCBmodes"}
        fem.eigenValues = cb.eigenvalues
        trigs = fem.GetSurfaceTriangles6() or fem.GetSurfaceTriangles()  # as ObjectFFRFreducedOrderInterface
        reduced = ObjectFFRFreducedOrderInterface()
        reduced.SetWithDictionary(ffrf_reduced_data(fem.GetNodePositionsAsArray(), fem.massMatrix,
                                                    fem.stiffnessMatrix, basis, trigs))
        reduced.massMatrixFFRFreduced = np.zeros((reduced.nODE2FFRFreduced, reduced.nODE2FFRFreduced))
        reduced.massMatrixFFRFreduced[0:3, 0:3] = reduced.Mtt
        reduced.massMatrixFFRFreduced[reduced.nODE2rigid:, reduced.nODE2rigid:] = reduced.massMatrixReduced
        if on_stage is not None:
            on_stage("reduced data")
    ff = (free_free_frequencies(fem.massMatrix, fem.stiffnessMatrix, int(n_eigenmodes) + 6,
                                solver="superlu" if reduction == "exudyn" else solver) if free_free else np.zeros(0))
    if free_free and on_stage is not None and reduction != "exudyn":
        on_stage("free-free")
    model = _finish(name, fem, reduced, names, n_eigenmodes, ff, modal_damping,
                    time.perf_counter() - t0, False, None)
    if key is not None:
        model = replace(model, cache_file=_save_cache(model, key), build_time=time.perf_counter() - t0)
    return model


def modal_model_from_mesh(mesh: FEMesh, n_eigenmodes: int, modal_damping: float = 0.0,
                          interface_names=None, cache_key=None, **options) -> ModalModel:
    """Craig-Bampton reduce an :class:`~feeddrive.mbs_models.fem_mesh.FEMesh` (interfaces = its node sets).

    ``options``: the keywords of :func:`modal_model_from_fem` (``reduction``, ``solver``,
    ``progress``, ``force``, ``free_free``).
    """
    names = list(mesh.node_sets) if interface_names is None else list(interface_names)
    name, fem = mesh.name, fem_interface_from_mesh(mesh)
    del mesh  # the FE interface holds the matrices now (a spilling reduction can free them)
    return modal_model_from_fem(name, fem, names, n_eigenmodes, modal_damping, cache_key, **options)


BRIDGE_INTERFACES = ("left", "right", "clamp")
SLIDE_INTERFACES = ("bearing_left", "bearing_right", "column_left", "column_right")
#: the slide interface of the nut of a single ball screw at the middle of the slide (``location = "centre"``)
SLIDE_NUT_CENTRE = "nut_centre"


def _structure_modal_model(kind, mesher, structure, material, settings, n_eigenmodes, names, use_cache, options):
    """Load from the cache (no meshing) or mesh, reduce and store."""
    key = None
    if use_cache:
        key = {"kind": kind, "structure": asdict(structure), "material": asdict(material),
               "element_size": settings.element_size, "mesher": "structured-hex27-v1"}
        reduction = options.get("reduction", "feeddrive")
        free_free = options.get("free_free")
        if free_free is None:
            free_free = reduction == "exudyn"
        own = [] if reduction == "exudyn" else [{"reduction": _REDUCTION_TAG, "free_free": bool(free_free)}]
        entry = _model_key([key] + own if own else key, n_eigenmodes, names, settings.modal_damping)
        # a second process that needs the same model waits for this one's entry (no meshing)
        with exclusive_entry(_cache_path(kind, entry), lambda: _load_cache(kind, entry)) as cached:
            if cached is not None:
                return cached
            return _mesh_and_reduce(mesher, structure, material, settings, n_eigenmodes, names, key, options)
    return _mesh_and_reduce(mesher, structure, material, settings, n_eigenmodes, names, key, options)


def _mesh_and_reduce(mesher, structure, material, settings, n_eigenmodes, names, key, options):
    t0 = time.perf_counter()
    model = modal_model_from_mesh(mesher(structure, material, settings), n_eigenmodes, settings.modal_damping,
                                  list(names), key, **options)
    return replace(model, build_time=time.perf_counter() - t0)


def bridge_modal_model(structure: BridgeStructure = BridgeStructure(),
                       material: StructuralMaterial = StructuralMaterial(),
                       settings: ModalSettings = ModalSettings(), use_cache: bool = True,
                       **options) -> ModalModel:
    """Modal model of the bridge (structure only), interfaces ``left`` (floating frame), ``right``, ``clamp``.

    With the defaults: 6 x 2 + 8 = 20 modal coordinates. Bridge body frame (see
    :mod:`feeddrive.config.structure`); the workpiece is not included (the assembly adds it).
    ``options``: the keywords of :func:`modal_model_from_fem` (``reduction``, ``solver``, ``progress``, ...).
    """
    return _structure_modal_model("bridge", bridge_mesh, structure, material, settings,
                                  settings.bridge_eigenmodes, BRIDGE_INTERFACES, use_cache, options)


def slide_modal_model(structure: SlideStructure = SlideStructure(),
                      material: StructuralMaterial = StructuralMaterial(),
                      settings: ModalSettings = ModalSettings(), use_cache: bool = True,
                      nut_centre: bool = False, **options) -> ModalModel:
    """Modal model of the Y slide, FE mass scaled to ``structure.mass``; interfaces ``bearing_left``
    (floating frame), ``bearing_right``, ``column_left``, ``column_right``, and with ``nut_centre``
    the nut of a single ball screw at the middle of the rear face (:data:`SLIDE_NUT_CENTRE`, six
    more static modes).

    With the defaults: 6 x 3 + 8 = 26 modal coordinates. Slide body frame (see
    :mod:`feeddrive.config.structure`). ``options``: as :func:`bridge_modal_model`.
    """
    names = SLIDE_INTERFACES + ((SLIDE_NUT_CENTRE,) if nut_centre else ())
    return _structure_modal_model("slide", lambda s, m, st: slide_mesh(s, m, st, nut_centre), structure, material,
                                  settings, settings.slide_eigenmodes, names, use_cache, options)


def _model_key(cache_key, n_eigenmodes, names, damping) -> str:
    """Cache key of a reduced model: the caller's key, exudyn version, format and mode settings."""
    import exudyn as exu

    return stable_hash([cache_key, exu.__version__, CACHE_FORMAT, int(n_eigenmodes), list(names), float(damping)])


