"""Mode tracking by the modal assurance criterion (feeddrive.analysis.mode_tracking): against the
closed-form modes of a system whose modes cross in frequency, and on the reference machine,
where the resonance picked by rank jumps over A and the tracked mode does not."""
import numpy as np
import pytest
from scipy.linalg import eigh
from scipy.stats import ortho_group

from feeddrive.analysis.mode_clusters import CLUSTER_RTOL
from feeddrive.analysis.mode_tracking import chain_parents, grid_parents, mac, track_modes


def test_mac_of_parallel_orthogonal_and_weighted_shapes():
    """MAC is 1 for parallel shapes (any scale and sign), 0 for orthogonal ones, exactly (to
    rounding, 1e-12), and with a weight W the W-orthogonal shapes give 0."""
    rng = np.random.default_rng(0)
    a = rng.normal(size=5)
    assert mac(a, -3.0 * a)[0, 0] == pytest.approx(1.0, abs=1e-12)
    b = rng.normal(size=5)
    b -= a * (a @ b) / (a @ a)
    assert mac(a, b)[0, 0] == pytest.approx(0.0, abs=1e-12)
    w = rng.uniform(1.0, 5.0, size=5)
    c = rng.normal(size=5)
    c -= a * (a @ (w * c)) / (a @ (w * a))            # W-orthogonal to a, not orthogonal
    assert mac(a, c, w)[0, 0] == pytest.approx(0.0, abs=1e-12)
    assert mac(a, c)[0, 0] > 1e-3
    assert mac(a, c, np.diag(w))[0, 0] == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ValueError, match="weight: expected shape"):
        mac(a, c, np.ones(4))
    with pytest.raises(ValueError, match="same number of coordinates"):
        mac(a, np.ones(4))


def test_parents_of_a_chain_and_of_a_grid():
    assert chain_parents(3) == (-1, 0, 1)
    # 2 x 3 grid, inner fastest: along the row, and each row's first after the previous row's first
    assert grid_parents(2, 3) == (-1, 0, 1, 0, 3, 4)
    with pytest.raises(ValueError, match="parents: expected"):
        track_modes([np.eye(2)] * 2, [np.ones(2)] * 2, parents=(-1, 1))


def _crossing_family(p_values, masses, Q):
    """M = diag(m), K(p) = M^1/2 Q diag(lam(p)) Q^T M^1/2: modes phi_i = M^-1/2 Q e_i with
    lam_1 = (2 pi (50 + 40 p))^2 rising through the fixed lam_2 = (2 pi 70)^2 at p = 0.5."""
    Mh = np.diag(np.sqrt(masses))
    fam = []
    for p in p_values:
        f_exact = np.array([50.0 + 40.0 * p, 70.0, 120.0])
        K = Mh @ Q @ np.diag((2 * np.pi * f_exact) ** 2) @ Q.T @ Mh
        lam, Phi = eigh(K, np.diag(masses))              # sorted by frequency
        fam.append((np.sqrt(lam) / (2 * np.pi), Phi, f_exact))
    return fam


def test_tracked_branches_keep_their_shapes_through_a_crossing():
    """Three modes of known shapes; the first rises through the second. The sorted frequencies
    swap at the crossing; the tracked branches keep their closed-form shapes (MAC > 0.9 required,
    measured 1 - 1e-12: the shapes do not change with p) and frequencies (to 1e-9 relative)."""
    Q = ortho_group.rvs(3, random_state=1)
    masses = np.array([2.0, 1.0, 0.5])
    ps = np.linspace(0.0, 1.0, 11)[:-1] + 0.05             # never exactly at the crossing
    fam = _crossing_family(ps, masses, Q)
    shapes_exact = np.diag(1 / np.sqrt(masses)) @ Q
    tr = track_modes([Phi for _, Phi, _ in fam], [f for f, _, _ in fam], weights=[masses] * len(fam))
    # sorted: the lowest mode is the rising one before the crossing, the fixed one after it
    low = [int(np.argmax(mac(shapes_exact, Phi[:, 0])[:, 0])) for _, Phi, _ in fam]
    assert low[0] == 0 and low[-1] == 1
    for p, (f, Phi, f_exact) in enumerate(fam):
        got = Phi[:, tr.index[p]]
        assert np.diag(mac(shapes_exact, got, masses)) == pytest.approx(np.ones(3), abs=1e-9)
        assert tr.frequencies_hz[p] == pytest.approx(f_exact, rel=1e-9)
    assert tr.mac.min() > 0.9
    assert tr.branch("T1") == pytest.approx(50.0 + 40.0 * ps, rel=1e-9)
    # picked by rank, the lowest frequency stops rising at the crossing
    assert [f[0] for f, _, _ in fam][-1] == pytest.approx(70.0, rel=1e-9)


def test_reference_machine_a_drive_resonance_does_not_jump(tmp_path):
    """Rigid reference machine over A across 40 and 275 deg: the plant resonance picked by rank
    (``A_plant_res1_hz``) is the first resonance of the speed-controlled plant whichever mode it
    belongs to (measured 66.5-67.6 Hz here, not the drive-train mode; with a weaker
    peak it falls below detection and the rank jumps to the next mode), while the tracked A drive
    mode and its plant resonance stay with the drive-train mode (102.8-103.5 Hz over the whole
    circle, measured) and move by less than 1 Hz, and the tracked branch is the same mode all
    along (MAC > 0.9 with the neighbouring pose)."""
    from feeddrive import load_machine, reference_machine_path
    from feeddrive.studies.sweep import run_pose_sweep

    m = load_machine(reference_machine_path())
    res = run_pose_sweep(m, None, a_deg=[35.0, 40.0, 270.0, 275.0], executor="serial",
                         settings={"axes": ["A"], "n_freqs": 200})
    t = res.table
    rank, tracked = np.asarray(t["A_plant_res1_hz"]), np.asarray(t["A_plant_res_tracked_hz"])
    assert np.all(np.abs(rank - tracked) > 20.0), (rank, tracked)  # the rank picks another mode
    for col in ("f_A_drive_tracked_hz", "A_plant_res_tracked_hz"):
        v = t[col]
        assert np.all(np.isfinite(v)) and np.ptp(v) < 1.0, (col, v)
    lab = res.tracked.branch_of("A drive train, in phase")
    assert t[f"mac_{lab}"].min() > 0.9
    assert 0.0 < t["zeta_A_drive_tracked"].min() < 0.2
    # the repeated antiphase eigenvalue in the table, the summary and the report: one group of three
    # branches, MAC and subspace MAC >= 0.99, the others alone at their frequencies
    summary = res.summary()["tracked_modes"]
    group = [k for k, b in summary.items() if b["shares_frequency_with"]]
    assert len(group) == 3 and all(set(summary[k]["shares_frequency_with"]) == set(group) - {k} for k in group)
    for k in group:
        assert min(t[f"mac_{k}"]) >= 0.99 and min(t[f"mac_subspace_{k}"]) >= 0.99
        assert summary[k]["min_subspace_mac"] >= 0.99
    files = res.save(tmp_path, figures=False)
    row = [ln for ln in files["report"].read_text().splitlines() if ln.startswith(f"| {group[0]} |")]
    assert row and row[0].rstrip(" |").endswith(", ".join(g for g in group if g != group[0]))


def _cluster_family(p_values, masses, Q, rotate=None, split=0.0, seed=2):
    """M = diag(m), K(p) = M^1/2 Q(p) diag(lam(p)) Q(p)^T M^1/2 with six modes: a threefold
    eigenvalue at 70 Hz (split by ``split`` relative, random per model), a mode rising through a
    fixed one (100 + 40 p Hz through 120 Hz at p = 0.5) and one at 200 Hz. The solver's basis of
    the cluster is turned by a random orthogonal matrix (and random signs) at every model: the
    arbitrary basis another solver would return. ``rotate(p)``: the orthogonal Q(p) (default Q)."""
    rng = np.random.default_rng(seed)
    Mh = np.diag(np.sqrt(masses))
    fam = []
    for p in p_values:
        Qp = Q if rotate is None else rotate(p)
        f_exact = np.array([70.0, 70.0, 70.0, 100.0 + 40.0 * p, 120.0, 200.0])
        f_exact[:3] *= 1.0 + split * rng.uniform(-1.0, 1.0, 3)
        K = Mh @ Qp @ np.diag((2 * np.pi * f_exact) ** 2) @ Qp.T @ Mh
        lam, Phi = eigh(K, np.diag(masses))
        f = np.sqrt(lam) / (2 * np.pi)
        c = [i for i in range(6) if abs(f[i] - 70.0) < 1.0]
        Phi[:, c] = Phi[:, c] @ ortho_group.rvs(3, random_state=rng) @ np.diag(rng.choice([-1.0, 1.0], 3))
        fam.append((f, Phi, np.diag(1 / np.sqrt(masses)) @ Qp, f_exact))
    return fam


@pytest.mark.parametrize("split", [0.0, 1e-6])
def test_a_repeated_eigenvalue_is_followed_as_a_subspace_beside_a_crossing(split):
    """Fixed closed-form shapes: the three modes of the (nearly, 1e-6) repeated eigenvalue come
    in an arbitrary basis at every model. Tracked, each branch is the same combination at every
    model as at the root (member MAC with the root's shape 1 to 1e-9; measured 1 - 4e-16), the
    cluster's subspace MAC is 1, its branches share one frequency (70 Hz to the split), and the
    crossing of two distinct modes is followed by their own shapes as before. Without clusters
    (cluster_rtol = 0) the members' MAC between neighbours drops (below 0.9 required; measured
    0.26 and 0.53: the defect)."""
    Q = ortho_group.rvs(6, random_state=3)
    masses = np.array([2.0, 1.0, 0.5, 1.5, 3.0, 0.8])
    ps = np.linspace(0.0, 1.0, 11)[:-1] + 0.05
    fam = _cluster_family(ps, masses, Q, split=split)
    shapes = [Phi for _, Phi, _, _ in fam]
    tr = track_modes(shapes, [f for f, _, _, _ in fam], weights=[masses] * len(fam))
    root = shapes[0][:, tr.index[0]]
    for p, (f, Phi, exact, f_exact) in enumerate(fam):
        got = (Phi @ tr.rotations[p])[:, tr.index[p]]
        assert np.diag(mac(root, got, masses)) == pytest.approx(np.ones(6), abs=1e-9)
        # the rotated members stay mass-normalised eigenvectors of the cluster (to rounding)
        assert got.T @ np.diag(masses) @ got == pytest.approx(np.eye(6), abs=1e-9)
        assert tr.frequencies_hz[p, :3] == pytest.approx(np.full(3, 70.0), rel=max(2 * split, 1e-12))
        # the crossing: the rising mode stays T4 (closed-form shape, frequency to 1e-9)
        assert mac(exact[:, 3], got[:, 3], masses)[0, 0] == pytest.approx(1.0, abs=1e-9)
        assert tr.frequencies_hz[p, 3:] == pytest.approx(f_exact[3:], rel=1e-9)
        # one cluster (numbered in frequency order at each model) for the three, one each for the rest
        assert list(tr.cluster[p, :3]) == [0, 0, 0] and sorted(tr.cluster[p, 3:]) == [1, 2, 3]
    assert tr.mac.min() > 1 - 1e-9 and tr.subspace_mac.min() > 1 - 1e-9
    assert tr.shared_frequency("T1") == ("T2", "T3") and tr.shared_frequency("T4") == ()
    assert tr.branch("T4") == pytest.approx(100.0 + 40.0 * ps, rel=1e-9)
    plain = track_modes(shapes, [f for f, _, _, _ in fam], weights=[masses] * len(fam), cluster_rtol=0.0)
    assert plain.mac[:, :3].min() < 0.9


def test_a_turning_eigenspace_is_aligned_step_by_step():
    """The cluster's eigenspace turns with p (Q(p) = expm(p S) Q0, S skew: 0.3 rad over the
    family in all six directions). The tracked cluster's subspace MAC between neighbours equals
    the closed form (the cosines of the principal angles: the singular values of
    Q_c(p)^T Q_c(p')), and the aligned members follow with MAC >= 0.99 (each step turns the space
    by ~0.03 rad: measured 1 - MAC 5e-4, 1 - subspace MAC 7e-4)."""
    from scipy.linalg import expm

    rng = np.random.default_rng(4)
    A = rng.normal(size=(6, 6))
    S = 0.3 * (A - A.T) / np.linalg.norm(A - A.T, 2)
    Q0 = ortho_group.rvs(6, random_state=5)
    masses = np.ones(6)
    ps = np.linspace(0.0, 1.0, 11)[:-1] + 0.05
    rot = lambda p: expm(p * S) @ Q0  # noqa: E731
    fam = _cluster_family(ps, masses, Q0, rotate=rot)
    tr = track_modes([Phi for _, Phi, _, _ in fam], [f for f, _, _, _ in fam])
    for p in range(1, len(ps)):
        sv = np.linalg.svd(rot(ps[p - 1])[:, :3].T @ rot(ps[p])[:, :3], compute_uv=False)
        assert tr.subspace_mac[p, :3] == pytest.approx(np.full(3, sv.min() ** 2), abs=1e-9)
    assert tr.mac[:, :3].min() >= 0.99
    assert tr.subspace_mac[1:, :3].max() < 1 - 1e-6    # the space does turn


def test_cluster_tools_against_closed_forms():
    """frequency_clusters chains neighbours within the tolerance; procrustes_rotation recovers a
    known rotation (exactly, to rounding) and completes the basis with fewer targets;
    subspace_mac is cos^2 of the known principal angle; split_by_forms diagonalises the first form
    and splits its degenerate space by the second."""
    from feeddrive.analysis.mode_clusters import frequency_clusters, procrustes_rotation, split_by_forms, subspace_mac

    assert frequency_clusters([10.0, 5.0, 10.0005, 10.001, 20.0], rtol=1e-4) == [[1], [0, 2, 3], [4]]
    assert frequency_clusters([1.0, 1.0], rtol=0.0) == [[0, 1]]
    with pytest.raises(ValueError, match="rtol"):
        frequency_clusters([1.0], rtol=-1.0)
    R0 = ortho_group.rvs(3, random_state=6)
    T = np.linalg.qr(np.random.default_rng(7).normal(size=(8, 3)))[0]
    R = procrustes_rotation(T @ R0.T, T)
    assert R == pytest.approx(R0, abs=1e-12)
    R2 = procrustes_rotation(T @ R0.T, T[:, :2])
    assert (T @ R0.T @ R2)[:, :2] == pytest.approx(T[:, :2], abs=1e-12)
    assert R2.T @ R2 == pytest.approx(np.eye(3), abs=1e-12)
    th = 0.3
    P = np.eye(4)[:, :2]
    Pth = np.column_stack([np.eye(4)[:, 0], np.cos(th) * np.eye(4)[:, 1] + np.sin(th) * np.eye(4)[:, 2]])
    assert subspace_mac(P, Pth) == pytest.approx(np.cos(th) ** 2, abs=1e-12)
    assert subspace_mac(P[:, 0], P) == pytest.approx(1.0, abs=1e-12)
    F1, F2 = np.diag([1.0, 0.0, 0.0]), np.array([[0, 0, 0], [0, 1.0, 1.0], [0, 1.0, 1.0]])
    G = ortho_group.rvs(3, random_state=8)
    B = split_by_forms([G.T @ F1 @ G, G.T @ F2 @ G])
    # in the original coordinates: e1 (first form 1), then (e2 + e3)/sqrt 2 (second form 2), then the rest
    E = G @ B
    assert np.abs(E[:, 0]) == pytest.approx([1, 0, 0], abs=1e-12)
    assert np.abs(E[:, 1]) == pytest.approx([0, 2 ** -0.5, 2 ** -0.5], abs=1e-12)
    assert np.abs(E[:, 2]) == pytest.approx([0, 2 ** -0.5, 2 ** -0.5], abs=1e-12)


def _rigid_reference_modes(poses, turn_clusters=False, seed=9):
    """PoseModes of the rigid reference machine at ``poses``; ``turn_clusters``: each pose's basis
    of its repeated eigenvalues but the first pose's turned by a random orthogonal matrix (another
    solver's basis)."""
    from feeddrive import load_machine, reference_machine_path
    from feeddrive.analysis.mode_clusters import frequency_clusters
    from feeddrive.studies.frf.linearised import linear_model
    from feeddrive.studies.sweep import pose_modes

    m = load_machine(reference_machine_path())
    rng = np.random.default_rng(seed)
    out = []
    for pose in poses:
        pm = pose_modes(*linear_model(m, pose, "rigid"), 12)
        if turn_clusters and out:
            S = pm.shapes.copy()
            for c in frequency_clusters(pm.frequencies_hz):
                if len(c) > 1:
                    S[:, c] = S[:, c] @ ortho_group.rvs(len(c), random_state=rng)
            pm = type(pm)(pm.pose, pm.frequencies_hz, S, pm.weight, pm.damping, pm.labels, None)
        out.append(pm)
    return out


def test_reference_machine_antiphase_modes_are_one_tracked_subspace():
    """Rigid reference machine, Y 0 and 0.4 m x A 0..270 deg: the three A antiphase modes share one
    eigenvalue (74.1 Hz). Tracked, they are three branches of one cluster, their labels at the
    first pose distinct (main/sub left, torsion, main/sub right: the basis the sides distinguish,
    mbs_models.linearize), each the same mode at every pose: MAC >= 0.99 with the neighbouring
    pose (measured 1 - 2e-16), the modal analysis' label at every pose the first pose's. With the
    basis of the cluster turned at random at every later pose (any solver's basis) the tracker
    turns it back (MAC >= 0.99 with the side basis at every pose); without clusters it does not
    (MAC below 0.9 required; measured 0.32)."""
    from feeddrive.analysis.mode_tracking import grid_parents
    from feeddrive.config.pose import Pose
    from feeddrive.studies.sweep import tracked_metrics

    ys, As = (0.0, 0.4), (0.0, 90.0, 180.0, 270.0)
    poses = [Pose(y=y, a_deg=a) for y in ys for a in As]
    par = grid_parents(len(ys), len(As))
    modes = _rigid_reference_modes(poses)
    # the cluster tolerance against the machine: the repeated eigenvalue is split by at most 1e-8
    # relative (measured 2.1e-9, the central-difference stiffness), the distinct modes of the
    # first eight are at least 1e-3 apart (measured 5.6e-3, the Y drive-train pair at A = 0)
    for m in modes:
        r = np.diff(m.frequencies_hz[:8]) / m.frequencies_hz[1:8]
        assert np.sum(r < CLUSTER_RTOL) == 2 and r[r < CLUSTER_RTOL].max() < 1e-8 and r[r >= CLUSTER_RTOL].min() > 1e-3
    tr, rows = tracked_metrics(modes, par)
    labs = {"A drive train, main/sub antiphase (left)", "A drive train, left/right antiphase (torsion)",
            "A drive train, main/sub antiphase (right)"}
    ks = [k for k, r in enumerate(tr.root_labels) if r in labs]
    assert {tr.root_labels[k] for k in ks} == labs
    cluster = {tr.labels[k] for k in ks}
    for k in ks:
        lab = tr.labels[k]
        assert set(tr.shared_frequency(lab)) == cluster - {lab}
        assert tr.mac[:, k].min() >= 0.99 and tr.subspace_mac[:, k].min() >= 0.99
        assert [m.labels[tr.index[p, k]] for p, m in enumerate(modes)] == [tr.root_labels[k]] * len(modes)
        assert [r[f"mac_{lab}"] for r in rows] == pytest.approx(tr.mac[:, k])
        assert np.ptp(tr.frequencies_hz[:, k]) < 1e-6 * tr.frequencies_hz[0, k]
    turned = _rigid_reference_modes(poses, turn_clusters=True)
    tr2 = track_modes([m.shapes for m in turned], [m.frequencies_hz for m in turned], parents=par,
                      weights=[m.weight for m in turned], n_branches=8)
    for k in ks:
        assert tr2.mac[:, k].min() >= 0.99
        for p in range(len(poses)):
            side = modes[p].shapes[:, tr.index[p, k]]
            got = (turned[p].shapes @ tr2.rotations[p])[:, tr2.index[p, k]]
            assert mac(side, got, modes[p].weight)[0, 0] >= 0.99
    plain = track_modes([m.shapes for m in turned], [m.frequencies_hz for m in turned], parents=par,
                        weights=[m.weight for m in turned], n_branches=8, cluster_rtol=0.0)
    assert plain.mac[:, ks].min() < 0.9
