"""Abaqus / Ansys imports into the modal pipeline, and clear errors for files exudyn cannot read.

The test writes a small scikit-fem beam (Hex8 = Abaqus C3D8) in both formats itself and checks
that the imported model reduces to the same frequencies as the original matrices.
"""
import os

import numpy as np
import pytest
from scipy.sparse import tril

from feeddrive.mbs_models.fem_import import (FEMImportError, import_abaqus, import_ansys, modal_model_from_abaqus,
                                             modal_model_from_ansys, nodes_in_box)
from feeddrive.mbs_models.fem_modal import free_free_frequencies

L, B, H = 1.0, 0.1, 0.12  # beam, m
E, NU, RHO = 2.1e11, 0.3, 7850.0


@pytest.fixture(scope="module")
def beam():
    from skfem import Basis, BilinearForm, ElementHex1, ElementVector, MeshHex
    from skfem.helpers import dot
    from skfem.models.elasticity import lame_parameters, linear_elasticity

    mesh = MeshHex.init_tensor(np.linspace(0, L, 9), np.linspace(0, H, 3), np.linspace(0, B, 3))
    vb = Basis(mesh, ElementVector(ElementHex1()))
    lam, mu = lame_parameters(E, NU)
    K = linear_elasticity(lam, mu).assemble(vb).tocsr()
    M = BilinearForm(lambda u, v, w: RHO * dot(u, v)).assemble(vb).tocsr()
    p = mesh.p.T
    # Abaqus C3D8 node order: bottom face (z min) counter-clockwise, then top face
    corner = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)]
    hexes = []
    for t in mesh.t.T:
        q = p[t]
        lo, hi = q.min(axis=0), q.max(axis=0)
        local = np.round((q - lo) / (hi - lo)).astype(int)
        hexes.append([t[[tuple(r) for r in local].index(c)] for c in corner])
    return p, np.array(hexes), M, K


def write_abaqus(folder, beam, keyword_case=str, drop_last_dof=False, extra_dof=False, triangle=False,
                 instance=False):
    p, hexes, M, K = beam
    inp = folder / "beam.inp"
    lines = ["*Heading", "** test beam", keyword_case("*Part") + ", name=beam", keyword_case("*Node")]
    if instance:  # Abaqus/CAE assembly layout: empty part, mesh in the instance
        lines[2:4] = ["*Part, name=beam", "*End Part", "*Assembly, name=Assembly",
                      "*Instance, name=beam-1, part=beam", "*Node"]
    lines += [f"{i + 1}, {x:.17g}, {y:.17g}, {z:.17g}" for i, (x, y, z) in enumerate(p)]
    lines += [keyword_case("*Element") + ", type=C3D8"]
    lines += [f"{e + 1}, " + ", ".join(str(n + 1) for n in h) for e, h in enumerate(hexes)]
    lines += ["*End Part"]
    inp.write_text("\n".join(lines) + "\n")
    files = []
    for name, A in (("MASS1", M), ("STIF1", K)):
        C = (tril(A) if triangle else A).tocoo()
        keep = np.ones(C.nnz, dtype=bool)
        if drop_last_dof:
            keep = (C.row < A.shape[0] - 1) & (C.col < A.shape[0] - 1)
        rows = [f"{r + 1} {c + 1} {v:.17e}" for r, c, v in zip(C.row[keep], C.col[keep], C.data[keep])]
        if extra_dof:
            rows.append(f"{A.shape[0] + 1} {A.shape[0] + 1} 1.0")
        f = folder / f"beam_{name}.mtx"
        f.write_text("\n".join(rows) + "\n")
        files.append(f)
    return inp, files[0], files[1]


def write_ansys(folder, beam, both_triangles=False, n_mapping=None):
    p, hexes, M, K = beam
    n = p.shape[0]
    rng = np.random.default_rng(1)
    node_numbers = rng.permutation(n) + 1  # node i of the mesh gets Ansys number node_numbers[i]
    order = rng.permutation(n)  # solver order: block b holds mesh node order[b]
    nodes = folder / "nodes.txt"
    lines = ["Knotennummer\tX-Position (m)\tY-Position (m)\tZ-Position (m)"]
    for i in rng.permutation(n):  # any line order; decimal comma as in German exports
        lines.append(f"{node_numbers[i]}\t" + "\t".join(f"{v:.17g}".replace(".", ",") for v in p[i]))
    nodes.write_text("\n".join(lines) + "\n")
    # Ansys numbering sorted by number == exudyn node order: mesh node i is exudyn node node_numbers[i]-1
    perm = np.concatenate([[3 * order[b] + c for c in range(3)] for b in range(n)])
    mapping = folder / "mapping.txt"
    mapped = node_numbers[order][: (n if n_mapping is None else n_mapping)]
    mapping.write_text("%%MatrixMarket matrix array integer general\n%\n"
                       f"{mapped.size} 1\n" + "\n".join(str(v) for v in mapped) + "\n")
    files = []
    for name, A in (("mass", M), ("stiffness", K)):
        As = A[perm][:, perm]
        C = (As if both_triangles else tril(As)).tocoo()
        body = [f"{r + 1} {c + 1} {v:.17e}" for r, c, v in zip(C.row, C.col, C.data)]
        f = folder / f"{name}.txt"
        f.write_text("%%MatrixMarket matrix coordinate real symmetric\n% Creator: test\n"
                     f"{A.shape[0]} {A.shape[0]} {len(body)}\n" + "\n".join(body) + "\n")
        files.append(f)
    # exudyn node k (0-based) = mesh node with node_numbers == k + 1
    exudyn_to_mesh = np.argsort(node_numbers)
    return nodes, files[0], files[1], mapping, exudyn_to_mesh


def end_faces(fem):
    return {"root": nodes_in_box(fem, (-1e-9, -1, -1), (1e-9, 1, 1)),
            "tip": nodes_in_box(fem, (L - 1e-9, -1, -1), (L + 1e-9, 1, 1))}


@pytest.fixture()
def cache_env(tmp_path, monkeypatch):
    monkeypatch.setenv("FEEDDRIVE_CACHE", str(tmp_path / "cache"))


def reference_frequencies(beam):
    _, _, M, K = beam
    return free_free_frequencies(M, K, 6)


@pytest.mark.parametrize("triangle, instance", [(False, False), (True, True)])
def test_abaqus_import_reproduces_the_original_model(tmp_path, beam, cache_env, triangle, instance):
    inp, mfile, kfile = write_abaqus(tmp_path, beam, triangle=triangle, instance=instance)
    fem = import_abaqus(inp, mfile, kfile)
    p, _, M, K = beam
    assert np.array_equal(fem.GetNodePositionsAsArray(), p)
    # exact text round trip; symmetrising a stored triangle (A + A^T - diag) costs round-off
    assert abs(fem.massMatrix - M).max() <= 1e-15 * abs(M).max()
    assert abs(fem.stiffnessMatrix - K).max() <= 1e-15 * abs(K).max()
    assert len(fem.GetSurfaceTriangles()) > 0
    model = modal_model_from_abaqus("beam", inp, mfile, kfile, end_faces, n_eigenmodes=4, free_free=True)
    # same matrices: frequencies equal to the shift-invert Lanczos precision (ARPACK, about 1e-9)
    assert model.free_free_frequencies[:6] == pytest.approx(reference_frequencies(beam), rel=1e-7)
    assert model.n_modal_coordinates == 6 + 4
    assert model.mass == pytest.approx(RHO * L * B * H, rel=1e-12)
    again = modal_model_from_abaqus("beam", inp, mfile, kfile, end_faces, n_eigenmodes=4, free_free=True)
    assert again.from_cache and np.array_equal(again.mode_basis, model.mode_basis)
    again.cache_file.write_bytes(b"truncated")  # a damaged cache entry is rebuilt, not an error
    rebuilt = modal_model_from_abaqus("beam", inp, mfile, kfile, end_faces, n_eigenmodes=4, free_free=True)
    assert not rebuilt.from_cache and np.allclose(rebuilt.free_free_frequencies, model.free_free_frequencies)


def test_ansys_import_reproduces_the_original_model(tmp_path, beam, cache_env):
    nodes, mfile, kfile, mapping, exudyn_to_mesh = write_ansys(tmp_path, beam)
    fem = import_ansys(nodes, mfile, kfile, mapping)
    p, _, M, K = beam
    assert np.allclose(fem.GetNodePositionsAsArray(), p[exudyn_to_mesh], rtol=0, atol=1e-15)
    dof = np.concatenate([[3 * m + c for c in range(3)] for m in exudyn_to_mesh])
    assert abs(fem.massMatrix - M[dof][:, dof]).max() <= 1e-15 * abs(M).max()
    assert abs(fem.stiffnessMatrix - K[dof][:, dof]).max() <= 1e-15 * abs(K).max()
    model = modal_model_from_ansys("beam", nodes, mfile, kfile, mapping, end_faces, n_eigenmodes=4, free_free=True)
    assert model.free_free_frequencies[:6] == pytest.approx(reference_frequencies(beam), rel=1e-7)
    # same interfaces, same physics: fixed-interface frequencies equal the Abaqus route's
    inp, am, ak = write_abaqus(tmp_path, beam)
    other = modal_model_from_abaqus("beam", inp, am, ak, end_faces, n_eigenmodes=4, use_cache=False)
    assert model.fixed_interface_frequencies == pytest.approx(other.fixed_interface_frequencies, rel=1e-7)
    # rebuilt in the same process (ARPACK's start vector differs): the same mode basis, because
    # each eigenmode's sign is normalised (no repeated eigenvalues here: B != H)
    twice = modal_model_from_abaqus("beam", inp, am, ak, end_faces, n_eigenmodes=4, use_cache=False)
    assert np.allclose(twice.mode_basis, other.mode_basis, rtol=0, atol=1e-8 * np.abs(other.mode_basis).max())


def test_abaqus_bad_files_give_clear_errors(tmp_path, beam):
    inp, mfile, kfile = write_abaqus(tmp_path, beam, keyword_case=str.upper)
    with pytest.raises(FEMImportError, match=r"beam\.inp: line 3: keyword '\*PART' must be written '\*Part'"):
        import_abaqus(inp, mfile, kfile)
    inp, mfile, kfile = write_abaqus(tmp_path, beam)
    text = inp.read_text().replace("*Part, name=beam\n", "")
    inp.write_text(text)
    with pytest.raises(FEMImportError, match=r"beam\.inp: no '\*Part'"):
        import_abaqus(inp, mfile, kfile)
    inp, mfile, kfile = write_abaqus(tmp_path, beam, drop_last_dof=True)
    with pytest.raises(FEMImportError, match=r"beam_MASS1\.mtx: mass matrix: missing matrix entries"):
        import_abaqus(inp, mfile, kfile)
    inp, mfile, kfile = write_abaqus(tmp_path, beam, extra_dof=True)
    with pytest.raises(FEMImportError, match=r"beam_MASS1\.mtx: mass matrix has \d+ DOF, but the mesh has .*mismatched"):
        import_abaqus(inp, mfile, kfile)
    with pytest.raises(FEMImportError, match=r"missing\.inp: Abaqus input file not found"):
        import_abaqus(tmp_path / "missing.inp", mfile, kfile)
    inp, mfile, kfile = write_abaqus(tmp_path, beam)
    kfile.write_text(kfile.read_text().replace(" ", ",", 3))
    with pytest.raises(FEMImportError, match=r"beam_STIF1\.mtx: stiffness matrix: expected 'row col value'"):
        import_abaqus(inp, mfile, kfile)


def test_ansys_bad_files_give_clear_errors(tmp_path, beam):
    nodes, mfile, kfile, mapping, _ = write_ansys(tmp_path, beam, both_triangles=True)
    with pytest.raises(FEMImportError, match=r"mass\.txt: mass matrix: both triangles stored"):
        import_ansys(nodes, mfile, kfile, mapping)
    nodes, mfile, kfile, mapping, _ = write_ansys(tmp_path, beam, n_mapping=10)
    with pytest.raises(FEMImportError, match=r"mapping\.txt: DOF mapping vector must list each of the \d+ nodes"):
        import_ansys(nodes, mfile, kfile, mapping)
    nodes, mfile, kfile, mapping, _ = write_ansys(tmp_path, beam)
    lines = kfile.read_text().splitlines()
    kfile.write_text("\n".join(lines[:-5]) + "\n")
    with pytest.raises(FEMImportError, match=r"stiffness\.txt: stiffness matrix: header announces \d+ entries"):
        import_ansys(nodes, mfile, kfile, mapping)
    lines = nodes.read_text().splitlines()
    nodes.write_text("\n".join(lines[:-1]) + "\n")
    with pytest.raises(FEMImportError, match=r"nodes\.txt: node numbers must be a permutation"):
        import_ansys(nodes, mfile, kfile, mapping)
    nodes, mfile, kfile, mapping, _ = write_ansys(tmp_path, beam)
    os.remove(mapping)
    with pytest.raises(FEMImportError, match=r"mapping\.txt: DOF mapping vector not found"):
        import_ansys(nodes, mfile, kfile, mapping)
    assert issubclass(FEMImportError, ValueError)
