"""Mode tracking by the modal assurance criterion (feeddrive.analysis.mode_tracking): against the
closed-form modes of a system whose modes cross in frequency, and on the reference machine,
where the resonance picked by rank jumps over A and the tracked mode does not."""
import numpy as np
import pytest
from scipy.linalg import eigh
from scipy.stats import ortho_group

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
