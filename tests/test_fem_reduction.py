"""feeddrive's Craig-Bampton (RBE2) reduction against exudyn's, its solvers, estimate, progress bar,
and the C3D10 test-mesh generator with the Abaqus import.

Small meshes keep this file fast; bench/bench_fem_scale.py runs the same comparisons at scale.
"""
import io
import warnings

import numpy as np
import pytest
from scipy.linalg import subspace_angles

from feeddrive._util.work_limits import WorkLimitError, WorkLimits, WorkWarning
from feeddrive.mbs_models.fem_generate import box_beam_tet10, tet10_dof, write_abaqus_c3d10
from feeddrive.mbs_models.fem_import import import_abaqus, modal_model_from_abaqus, nodes_in_box
from feeddrive.mbs_models.fem_mesh import bridge_mesh
from feeddrive.mbs_models.fem_modal import add_modal_body, fem_interface_from_mesh, modal_model_from_fem
from feeddrive.mbs_models.fem_reduction import craig_bampton_rbe2, estimate_reduction, rbe2_boundary_map, split_interior
from feeddrive.mbs_models.ffrf_data import ffrf_reduced_data
from feeddrive.mbs_models.fem_solvers import available_solvers, factorize_spd, resolve_solver
from feeddrive.config.structure import BridgeStructure, ModalSettings, StructuralMaterial

SETTINGS = ModalSettings(element_size=0.2)
N_EIG = 8


@pytest.fixture(scope="module")
def mesh():
    return bridge_mesh(BridgeStructure(), StructuralMaterial(), SETTINGS)


@pytest.fixture(scope="module")
def pair(mesh):
    """The bridge reduced by exudyn and by feeddrive (no cache)."""
    names = list(mesh.node_sets)
    exu = modal_model_from_fem("bridge", fem_interface_from_mesh(mesh), names, N_EIG, reduction="exudyn",
                               free_free=False)
    own = modal_model_from_fem("bridge", fem_interface_from_mesh(mesh), names, N_EIG)
    return exu, own


def _relative(H, H_ref) -> float:
    """Largest relative difference of two FRF matrices over the frequencies (Frobenius norms)."""
    return float(np.max(np.linalg.norm(H - H_ref, axis=(1, 2)) / np.linalg.norm(H_ref, axis=(1, 2))))


def _receptance(model, eta=0.02, f_max=2000.0, n=200, K=None):
    """Interface receptance of the reduced body clamped at its floating frame, 2 % hysteretic damping."""
    K = np.asarray(model.reduced.stiffnessMatrixReduced) if K is None else K
    M = np.asarray(model.reduced.massMatrixReduced)
    s = 6 * (len(model.interfaces) - 1)
    return np.array([np.linalg.solve(K * (1 + 1j * eta) - (2 * np.pi * f) ** 2 * M, np.eye(K.shape[0])[:, :s])[:s]
                     for f in np.linspace(1.0, f_max, n)])


def test_reduction_agrees_with_exudyns(pair, mesh):
    exu, own = pair
    assert own.n_modal_coordinates == exu.n_modal_coordinates == 6 * 2 + N_EIG
    # both solve K_ii to its conditioning (about 1e-16 cond(K_ii) ~ 1e-9 on this mesh): frequencies
    # agree far below 1e-7 (measured 5e-9; bench/bench_fem_scale.py: the same at scale)
    assert own.fixed_interface_frequencies == pytest.approx(exu.fixed_interface_frequencies, rel=1e-7)
    # the same subspace (individual vectors of repeated eigenvalues may differ): principal angles
    assert np.max(subspace_angles(exu.mode_basis, own.mode_basis)) < 1e-6
    # the static modes are unique: column by column
    s = 12
    scale = np.abs(exu.mode_basis[:, :s]).max()
    assert np.abs(own.mode_basis[:, :s] - exu.mode_basis[:, :s]).max() < 1e-6 * scale
    # the interface FRF of the reduced bodies up to 2 kHz (2 % damping): the static block of the
    # reduced K is a Schur complement formed with cancellation; exudyn forms it in float64, which
    # moves its resonance peaks by 1.4e-6 to 1.1e-5 (measured on this mesh against its own basis
    # formed in extended precision, on two installations: the float64 sums depend on the order the
    # linear algebra adds them in); feeddrive forms it in extended precision: against exudyn's
    # basis so formed the FRFs agree to the bases' difference (measured 2e-8)
    H_exu, H_own = _receptance(exu), _receptance(own)
    assert _relative(H_own, H_exu) < 3e-5
    from feeddrive.mbs_models.ffrf_data import _extended_product

    K_exu = _extended_product(mesh.stiffness_matrix.tocsr(), exu.mode_basis)
    H_exu_ext = _receptance(exu, K=K_exu)
    assert _relative(H_own, H_exu_ext) < 1e-7
    assert _relative(H_exu, H_exu_ext) > 1e-7  # the float64 formation is what separates them
    assert own.mass == pytest.approx(exu.mass, rel=1e-13)
    assert np.allclose(own.inertia, exu.inertia, rtol=0, atol=1e-12 * np.abs(exu.inertia).max())


def test_exudyn_body_of_either_reduction_has_the_same_linearised_frequencies(pair):
    import exudyn as exu_
    from exudyn.solver import ComputeODE2Eigenvalues

    freqs = []
    for model in pair:
        SC = exu_.SystemContainer()
        mbs = SC.AddSystem()
        add_modal_body(mbs, model)
        mbs.Assemble()
        lam, _ = ComputeODE2Eigenvalues(mbs)
        freqs.append(np.sqrt(np.abs(np.sort(lam)))[6:] / (2 * np.pi))
    assert freqs[1] == pytest.approx(freqs[0], rel=1e-7)


def test_ffrf_data_equals_exudyns_interface(mesh, pair):
    from exudyn.FEM import ObjectFFRFreducedOrderInterface

    _, own = pair
    fem = fem_interface_from_mesh(mesh)
    fem.modeBasis = {"matrix": own.mode_basis, "type": "HCBmodes"}
    ref = ObjectFFRFreducedOrderInterface(fem).GetDictionary()
    data = ffrf_reduced_data(mesh.nodes, mesh.mass_matrix, mesh.stiffness_matrix, own.mode_basis,
                             fem.GetSurfaceTriangles())
    assert str(data["rigidBodyNodeType"]) == str(ref["rigidBodyNodeType"])
    assert list(data["infoList"]) == list(ref["infoList"])
    assert np.array_equal(data["trigList"], ref["trigList"])
    for key, value in ref.items():
        if key in ("rigidBodyNodeType", "infoList", "trigList", "postProcessingModes"):
            continue
        a, b = np.asarray(value, dtype=float), np.asarray(data[key], dtype=float)
        assert a.shape == b.shape, key
        # the same sums in another order: round-off of the largest entry; the centre of mass is
        # zero here, so its scale is the body size
        scale = 1.0 if key in ("chiU", "chiUtilde") else np.abs(a).max()
        # the reduced K: feeddrive accumulates it in extended precision, exudyn in float64, whose
        # round-off of the cancelling static block is 1.4e-9 of the largest entry here
        tol = 1e-8 if key == "stiffnessMatrixReduced" else 1e-12
        assert np.abs(a - b).max() <= tol * scale, key


def _bridge_problem(mesh):
    names = list(mesh.node_sets)
    b = [mesh.node_sets[n] for n in names]
    w = [np.full(v.size, 1.0 / v.size) for v in b]
    return b, w


def test_static_modes_are_rigid_interfaces_in_equilibrium(mesh):
    b, w = _bridge_problem(mesh)
    cb = craig_bampton_rbe2(mesh.mass_matrix, mesh.stiffness_matrix, mesh.nodes, b, w, 4)
    Psi = cb.mode_basis
    dof_b, T = rbe2_boundary_map(mesh.nodes, b, w)
    mask = np.ones(Psi.shape[0], dtype=bool)
    mask[dof_b] = False
    dof_i = np.flatnonzero(mask)
    K_ii, K_ib = split_interior(mesh.stiffness_matrix, dof_i, dof_b)
    assert abs(K_ii - mesh.stiffness_matrix.tocsr()[dof_i][:, dof_i]).max() == 0.0
    assert abs(K_ib - mesh.stiffness_matrix.tocsr()[dof_i][:, dof_b]).max() == 0.0
    s = 12
    # interface nodes move rigidly: u = t + theta x (p - p0) for the unit motions, nothing at the first
    left = b[0]
    assert np.abs(Psi[np.concatenate([3 * left, 3 * left + 1, 3 * left + 2])]).max() == 0.0
    right = b[1]
    p0 = mesh.nodes[right].mean(axis=0)
    d = mesh.nodes[right] - p0
    rot_z = Psi[:, 5].reshape(-1, 3)[right]  # 6th static mode: rotation about z of the second interface
    assert np.allclose(rot_z, np.cross(d, [0.0, 0.0, 1.0]), atol=1e-15)  # exudyn's Skew(d) theta = d x theta
    # interior: no force from the static modes (K_ii Psi_i + K_ib Psi_b = 0), to the solve's round-off
    res = K_ii @ Psi[dof_i, :s] + K_ib @ Psi[dof_b, :s]
    assert np.abs(res).max() < 1e-9 * np.abs(K_ib @ Psi[dof_b, :s]).max()
    # eigenmodes: mass-orthonormal on the interior, zero on the interfaces, K-orthogonal
    M_ii, _ = split_interior(mesh.mass_matrix, dof_i, dof_b, with_boundary=False)
    X = Psi[dof_i, s:]
    assert np.allclose(X.T @ (M_ii @ X), np.eye(4), atol=1e-10)
    assert np.allclose(X.T @ (K_ii @ X), np.diag(cb.eigenvalues), rtol=0, atol=1e-8 * cb.eigenvalues.max())
    assert np.abs(Psi[dof_b, s:]).max() == 0.0


@pytest.fixture(scope="module")
def superlu_basis(mesh):
    b, w = _bridge_problem(mesh)
    return craig_bampton_rbe2(mesh.mass_matrix, mesh.stiffness_matrix, mesh.nodes, b, w, 4, solver="superlu")


@pytest.mark.parametrize("solver", available_solvers())
def test_every_installed_solver_gives_the_same_basis(mesh, superlu_basis, solver):
    b, w = _bridge_problem(mesh)
    ref = superlu_basis
    cb = craig_bampton_rbe2(mesh.mass_matrix, mesh.stiffness_matrix, mesh.nodes, b, w, 4, solver=solver)
    assert cb.solver == solver
    assert cb.eigenvalues == pytest.approx(ref.eigenvalues, rel=1e-7)
    assert np.max(subspace_angles(ref.mode_basis, cb.mode_basis)) < 1e-6


def test_solver_names_and_an_indefinite_matrix():
    import scipy.sparse as sp

    with pytest.raises(ValueError, match="expected one of"):
        resolve_solver("umfpack")
    assert resolve_solver("auto") in available_solvers()
    A = sp.diags([1.0, -1.0, 2.0]).tocsr()
    for solver in set(available_solvers()) - {"superlu"}:  # SuperLU factorises indefinite matrices
        with pytest.raises(np.linalg.LinAlgError):
            factorize_spd(A, solver)


def test_work_estimate_refuses_beyond_the_limits_unless_forced(mesh):
    b, w = _bridge_problem(mesh)
    n = mesh.stiffness_matrix.shape[0]
    est = estimate_reduction(n, mesh.stiffness_matrix.nnz, mesh.mass_matrix.nnz, 3 * sum(v.size for v in b), 12, 4)
    assert est.n_dof == n and est.factor_nnz > mesh.stiffness_matrix.nnz / 2 and est.memory_bytes > 0
    with pytest.raises(WorkLimitError, match=r"Craig-Bampton reduction of bridge .* DOF, factor"):
        craig_bampton_rbe2(mesh.mass_matrix, mesh.stiffness_matrix, mesh.nodes, b, w, 4, name="bridge",
                           limits=WorkLimits(max_dof=1000))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        craig_bampton_rbe2(mesh.mass_matrix, mesh.stiffness_matrix, mesh.nodes, b, w, 2, name="bridge",
                           limits=WorkLimits(max_dof=1000), force=True)
    assert any(issubclass(c.category, WorkWarning) and "--force" in str(c.message) for c in caught)


def test_progress_bar_only_when_asked(mesh, capsys):
    b, w = _bridge_problem(mesh)
    craig_bampton_rbe2(mesh.mass_matrix, mesh.stiffness_matrix, mesh.nodes, b, w, 2)
    assert capsys.readouterr().err == ""
    stream = io.StringIO()
    craig_bampton_rbe2(mesh.mass_matrix, mesh.stiffness_matrix, mesh.nodes, b, w, 2, progress=stream, name="bridge")
    text = stream.getvalue()
    assert "Craig-Bampton bridge" in text and "100%" in text
    with pytest.raises(ValueError, match="progress"):
        craig_bampton_rbe2(mesh.mass_matrix, mesh.stiffness_matrix, mesh.nodes, b, w, 2, progress="yes")


@pytest.fixture(scope="module")
def beam():
    return box_beam_tet10(element_size=0.1)


def test_c3d10_box_beam_is_exact_in_mass_and_written_as_abaqus_reads_it(beam, tmp_path, monkeypatch):
    monkeypatch.setenv("FEEDDRIVE_CACHE", str(tmp_path / "cache"))
    rho = StructuralMaterial().density
    volume = 1.5 * 0.4 * 0.4 - (1.5 - 2 * 0.025) * (0.4 - 2 * 0.025) ** 2  # box, walls and diaphragms 25 mm
    ones = np.zeros(beam.n_dof)
    ones[0::3] = 1.0
    assert ones @ (beam.mass_matrix @ ones) == pytest.approx(rho * volume, rel=1e-12)  # affine Tet10: exact
    corners = beam.nodes[beam.elements[:, :4]]
    for k, (a, c) in enumerate([(0, 1), (1, 2), (2, 0), (0, 3), (1, 3), (2, 3)]):  # C3D10 mid-edge nodes
        assert np.allclose(beam.nodes[beam.elements[:, 4 + k]], 0.5 * (corners[:, a] + corners[:, c]), atol=1e-15)
    vol = np.einsum("ij,ij->i", np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]),
                    corners[:, 3] - corners[:, 0])
    assert np.all(vol > 0)
    for triangle in ("lower", "both"):
        files = write_abaqus_c3d10(tmp_path, beam, name=f"beam_{triangle}", triangle=triangle)
        fem = import_abaqus(*files)
        assert np.array_equal(fem.GetNodePositionsAsArray(), beam.nodes)
        assert abs(fem.stiffnessMatrix - beam.stiffness_matrix).max() <= 1e-15 * abs(beam.stiffness_matrix).max()
        assert abs(fem.massMatrix - beam.mass_matrix).max() <= 1e-15 * abs(beam.mass_matrix).max()
    boxes = {"left": ((-0.751, -1, -1), (-0.749, 1, 1)), "right": ((0.749, -1, -1), (0.751, 1, 1))}
    model = modal_model_from_abaqus("beam", *files, lambda f: {k: nodes_in_box(f, *v) for k, v in boxes.items()},
                                    n_eigenmodes=4)
    direct = craig_bampton_rbe2(beam.mass_matrix, beam.stiffness_matrix, beam.nodes,
                                [beam.node_sets["left"], beam.node_sets["right"]],
                                [np.full(beam.node_sets[k].size, 1.0 / beam.node_sets[k].size)
                                 for k in ("left", "right")], 4)
    assert model.fixed_interface_frequencies == pytest.approx(np.sqrt(direct.eigenvalues) / (2 * np.pi), rel=1e-9)


def test_box_beam_meets_a_dof_target():
    from feeddrive.mbs_models.fem_generate import _tet_mesh, box_beam_element_size

    h = box_beam_element_size(2e4)
    assert tet10_dof(_tet_mesh(h)) == pytest.approx(2e4, rel=0.05)
    with pytest.raises(ValueError, match="exactly one"):
        box_beam_tet10()


def test_spilling_the_matrices_changes_nothing_but_the_memory(mesh):
    names = list(mesh.node_sets)
    kept = modal_model_from_fem("bridge", fem_interface_from_mesh(mesh), names, 4, spill=False)
    fem = fem_interface_from_mesh(mesh)
    spilled = modal_model_from_fem("bridge", fem, names, 4, spill=True)
    assert np.array_equal(spilled.mode_basis, kept.mode_basis)
    assert np.array_equal(spilled.fixed_interface_frequencies, kept.fixed_interface_frequencies)
    # the FE interface has its matrices back (read from the temporary folder, exactly)
    assert abs(fem.stiffnessMatrix - mesh.stiffness_matrix).max() == 0.0
    assert abs(fem.massMatrix - mesh.mass_matrix).max() == 0.0
