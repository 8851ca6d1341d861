"""Craig-Bampton reduction of bodies of CAD size: solver comparison, agreement with exudyn, 300k / 1M DOF.

    python bench/bench_fem_scale.py                       # everything (about 20 min CPU, 8 GB peak)
    python bench/bench_fem_scale.py --parts agreement      # only the agreement with exudyn's reduction
    python bench/bench_fem_scale.py --parts solvers --solver-dof 3e5
    python bench/bench_fem_scale.py --parts targets --target-dof 3e5 1e6
    python bench/bench_fem_scale.py --parts orderings --target-dof 3e5

Parts (``--parts``):

``reference``
    The reference machine's slide and bridge modal models at ``--reference-sizes`` (0.15 m, the
    machine file's, and 0.07 m) with exudyn's and with feeddrive's reduction, each in its own
    process with an empty cache: CPU s, peak memory, and the fixed-interface frequencies' largest
    difference.
``agreement``
    feeddrive's reduction against exudyn's ``ComputeHurtyCraigBamptonModes`` +
    ``ObjectFFRFreducedOrderInterface`` on meshes both can do (the built-in bridge and slide at
    ``--agreement-size``, a C3D10 box beam from :mod:`feeddrive.mbs_models.fem_generate`): the
    largest relative difference of the fixed-interface eigenfrequencies, the largest principal
    angle between the mode bases, and of the interface receptance (the reduced body clamped at its
    floating frame, 2 % hysteretic damping) up to 2 kHz; CPU time of both in the same run.
``solvers``
    One reduction (``--eigenmodes`` eigenmodes + 12 interface modes) of the C3D10 box beam of about
    ``--solver-dof`` DOF with every installed factorisation (CHOLMOD, PARDISO, MUMPS, SuperLU) and
    an AMG-preconditioned LOBPCG (pyamg; static modes by AMG-preconditioned CG), each in its own
    process: DOF, CPU s, peak memory (the process's high-water mark), factor nonzeros, and the
    eigenfrequencies' largest difference against the first solver.
``targets``
    At each ``--target-dof``: the C3D10 export (generate, write, import with
    :func:`~feeddrive.mbs_models.fem_import.import_abaqus`, reduce) and the built-in slide mesher
    at the element size giving that many DOF, with the default solver; CPU of the reduction
    (``modal_model_from_fem``, i.e. the mode basis and exudyn's reduced-order data) against the
    targets 90 s (300k) and 300 s (1M), and the peak memory against 8 GB; the peak of every
    stage (the mesher's assembly or the import, then the reduction's stages: split, order,
    factorise, eigen, static, rayleigh-ritz, reduced data) and the stage where the process peaks.
    The peaks are the process's high-water mark (``VmHWM``), restarted at each stage, so
    ``/usr/bin/time`` reads the last stage's; a child run alone with ``--no-reset`` keeps it whole::

        /usr/bin/time -v python bench/bench_fem_scale.py --child target --case hex27-slide \
            --dof 1e6 --element-size 0.0203 --no-reset
``orderings``
    At each ``--target-dof``, the C3D10 box beam and the built-in slide: the nonzeros of CHOLMOD's
    factor of ``K_ii`` for each of ``--orderings`` (default, AMD, METIS, NESDIS) and the CPU time
    of its analysis; the values CHOLMOD stores for it (dense supernodes, relaxed or fundamental),
    its update workspace and the buffer of the factorisation in place.

CPU times are ``time.process_time`` of the child process (2 cores: OpenBLAS/MKL/OpenMP threads set
to 1); the load average is printed with every table.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

TARGET_CPU_S = {3e5: 90.0, 1e6: 300.0}
#: iteration budgets of the factor-free candidate (its accuracy is printed against the first solver)
CG_MAXITER = 100
LOBPCG_MAXITER = 40
LOBPCG_TIMEOUT_S = 300.0
TARGET_PEAK_GB = 8.0


def _load() -> str:
    return " ".join(open("/proc/loadavg").read().split()[:3])


def _peak_gb() -> float:
    """Peak resident memory of this process since the last :func:`_reset_peak`, GB (VmHWM)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return float(line.split()[1]) * 1024 / 1e9
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / 1e9  # ru_maxrss: KiB on Linux


def _reset_peak() -> None:
    """Restart the peak-memory count at the current resident memory (Linux ``clear_refs`` 5)."""
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
    except OSError:
        pass


def _interfaces(fem):
    from feeddrive.mbs_models.fem_generate import box_beam_interfaces
    from feeddrive.mbs_models.fem_import import nodes_in_box

    return {k: nodes_in_box(fem, lo, up) for k, (lo, up) in box_beam_interfaces().items()}


def _child_generate(args) -> dict:
    """Generate the C3D10 box beam: an Abaqus export (``--format abaqus``) or an NPZ of M, K, nodes, sets."""
    import scipy.sparse as sp

    from feeddrive.mbs_models.fem_generate import box_beam_tet10, write_abaqus_c3d10

    t = time.process_time()
    model = box_beam_tet10(target_dof=args.dof)
    out = {"dof": model.n_dof, "generate_cpu_s": time.process_time() - t}
    folder = Path(args.folder)
    t = time.process_time()
    if args.format == "abaqus":
        files = write_abaqus_c3d10(folder, model)
        out["files_gb"] = sum(f.stat().st_size for f in files) / 1e9
    else:
        sp.save_npz(folder / "M.npz", model.mass_matrix, compressed=False)
        sp.save_npz(folder / "K.npz", model.stiffness_matrix, compressed=False)
        np.savez(folder / "model.npz", nodes=model.nodes, **{f"set_{k}": v for k, v in model.node_sets.items()})
    out["write_cpu_s"] = time.process_time() - t
    out["peak_gb"] = _peak_gb()
    return out


def _load_npz(folder: Path):
    import scipy.sparse as sp

    with np.load(folder / "model.npz") as z:
        nodes = z["nodes"]
        sets = {k[4:]: z[k] for k in z.files if k.startswith("set_")}
    return nodes, sp.load_npz(folder / "M.npz").tocsr(), sp.load_npz(folder / "K.npz").tocsr(), sets


# ----------------------------------------------------------------------------------------- child --
def _child_solver(args) -> dict:
    """One reduction of the generated box beam (NPZ in ``--folder``) with one solver (or LOBPCG + AMG)."""
    from feeddrive.mbs_models.fem_reduction import craig_bampton_rbe2

    nodes, M, K, sets = _load_npz(Path(args.folder))
    names = ["left", "right", "clamp"]
    b = [sets[n] for n in names]
    w = [np.full(v.size, 1.0 / v.size) for v in b]
    out = {"dof": int(K.shape[0]), "solver": args.solver, "peak_before_gb": _peak_gb()}
    _reset_peak()
    t = time.process_time()
    if args.solver == "lobpcg-amg":
        freqs, nnz = _lobpcg_amg(nodes, M, K, b, w, args.eigenmodes)
        out.update(cpu_s=time.process_time() - t, factor_nnz=nnz, frequencies=freqs.tolist())
    else:
        cb = craig_bampton_rbe2(M, K, nodes, b, w, args.eigenmodes, solver=args.solver, force=True)
        out.update(cpu_s=time.process_time() - t, stages=cb.cpu_s, factor_nnz=cb.factor_nnz,
                   frequencies=(np.sqrt(cb.eigenvalues) / (2 * np.pi)).tolist())
        out["peak_gb"] = _peak_gb()
        if cb.factor_nnz < 0:  # CHOLMOD: counted after the peak was read, from its ordering
            from feeddrive.mbs_models.fem_reduction import rbe2_boundary_map, split_interior
            from feeddrive.mbs_models.fem_solvers import CHOLMOD_ORDERING

            dof_b, _ = rbe2_boundary_map(nodes, b, w)
            mask = np.ones(K.shape[0], dtype=bool)
            mask[dof_b] = False
            K_ii, _ = split_interior(K, np.flatnonzero(mask), dof_b, with_boundary=False)
            out["factor_nnz"] = cholmod_factor_nnz(K_ii, CHOLMOD_ORDERING)
    out.setdefault("peak_gb", _peak_gb())
    return out


def cholmod_factor_nnz(A, ordering: str = "default") -> int:
    """Nonzeros of CHOLMOD's Cholesky factor of A (both triangles, or the upper one) in its
    fill-reducing ``ordering`` (``sksparse.cholmod.analyze``'s ``ordering_method``), by the
    symbolic factorisation of Davis's LDL (elimination tree, row counts; O(nnz(L)), numba),
    without a copy of L."""
    import numba
    import scipy.sparse as sp
    from sksparse.cholmod import analyze

    from feeddrive.mbs_models.fem_solvers import permute_upper

    upper = sp.triu(sp.csr_matrix(A), format="csr")
    lower = sp.csc_matrix((upper.data, upper.indices, upper.indptr), shape=upper.shape)
    P = analyze(lower, mode="simplicial", ordering_method=ordering).P()
    del lower
    U = permute_upper(upper, P).tocsc()  # column k: its rows <= k
    del upper

    @numba.njit(cache=False)
    def count(n, Ap, Ai):
        parent = np.full(n, -1, dtype=np.int64)
        flag = np.full(n, -1, dtype=np.int64)
        total = n
        for k in range(n):
            flag[k] = k
            for p in range(Ap[k], Ap[k + 1]):
                i = Ai[p]
                while i < k and flag[i] != k:
                    if parent[i] == -1:
                        parent[i] = k
                    total += 1
                    flag[i] = k
                    i = parent[i]
        return total

    return int(count(U.shape[0], U.indptr.astype(np.int64), U.indices.astype(np.int64)))


def _child_orderings(args) -> dict:
    """nnz of CHOLMOD's factor of K_ii for each ordering: the built-in slide or the C3D10 box beam."""
    import scipy.sparse as sp
    from sksparse.cholmod import analyze

    from feeddrive.mbs_models.fem_reduction import rbe2_boundary_map, split_interior

    if args.case == "c3d10":
        from feeddrive.mbs_models.fem_generate import box_beam_tet10

        model = box_beam_tet10(target_dof=args.dof)
        K, nodes, sets = model.stiffness_matrix, model.nodes, [model.node_sets[k] for k in ("left", "right", "clamp")]
        del model
    else:
        from feeddrive.config.structure import ModalSettings, SlideStructure, StructuralMaterial
        from feeddrive.mbs_models.fem_mesh import slide_mesh

        mesh = slide_mesh(SlideStructure(), StructuralMaterial(), ModalSettings(element_size=args.element_size))
        K, nodes, sets = mesh.stiffness_matrix, mesh.nodes, list(mesh.node_sets.values())
        del mesh
    dof_b, _ = rbe2_boundary_map(nodes, sets, [np.full(v.size, 1.0 / v.size) for v in sets])
    mask = np.ones(K.shape[0], dtype=bool)
    mask[dof_b] = False
    K_ii, _ = split_interior(K, np.flatnonzero(mask), dof_b, with_boundary=False, upper=True)
    out = {"case": args.case, "dof": int(K.shape[0]), "n_interior": int(K_ii.shape[0]), "nnz_upper": int(K_ii.nnz)}
    del K
    lower = sp.csc_matrix((K_ii.data, K_ii.indices, K_ii.indptr), shape=K_ii.shape)
    for ordering in args.orderings:
        t = time.process_time()
        P = analyze(lower, mode="simplicial", ordering_method=ordering).P()
        cpu = time.process_time() - t
        out[ordering] = {"factor_nnz": cholmod_factor_nnz(K_ii, ordering), "analyse_cpu_s": cpu}
        out[ordering].update(_stored_values(K_ii, P))
    return out


def _stored_values(upper, perm) -> dict:
    """What CHOLMOD stores for the factor in ``perm``'s order (its symbolic analysis, in place:
    :class:`~feeddrive.mbs_models.cholmod_inplace.InplaceCholesky`, the numerical factorisation not
    run): values with the relaxed and with the fundamental supernodes, the update workspace in bytes."""
    from feeddrive.mbs_models import cholmod_inplace
    from feeddrive.mbs_models.fem_solvers import permute_upper

    if not cholmod_inplace.available():
        return {}
    ordered = permute_upper(upper, np.asarray(perm))
    relaxed = cholmod_inplace.InplaceCholesky(ordered, relaxed=True)
    out = {"stored_relaxed": relaxed.stored}
    del relaxed
    fundamental = cholmod_inplace.InplaceCholesky(ordered)
    out.update(stored=fundamental.stored, workspace_bytes=fundamental.workspace_bytes,
               buffer_bytes=fundamental.buffer_bytes)
    return out


def part_orderings(args) -> None:
    rows = []
    for dof in args.target_dof:
        rows.append(_run_child(["orderings", "--case", "c3d10", "--dof", dof, "--orderings", *args.orderings]))
        rows.append(_run_child(["orderings", "--case", "hex27-slide", "--dof", dof, "--element-size",
                                _slide_size_for(dof), "--orderings", *args.orderings]))
    print(f"\n## CHOLMOD's fill-reducing orderings: nonzeros of the factor of K_ii, CPU s of the analysis "
          f"(load {_load()})")
    print("| body | DOF | " + " | ".join(args.orderings) + " |")
    print("|---|---|" + "---|" * len(args.orderings))
    for r in rows:
        if "error" in r:
            print(f"| - | failed: {r['error'][:100]} |")
            continue
        print(f"| {r['case']} | {r['dof']} | " + " | ".join(
            f"{r[o]['factor_nnz']:.3g} ({r[o]['analyse_cpu_s']:.1f} s)" for o in args.orderings) + " |")
    if any("stored" in r.get(o, {}) for r in rows for o in args.orderings):
        print("\nCHOLMOD's stored values of the factor (dense supernodes) with its relaxed amalgamation / "
              "with the fundamental supernodes (feeddrive's), update workspace GB, in-place buffer GB:")
        print("| body | DOF | " + " | ".join(args.orderings) + " |")
        print("|---|---|" + "---|" * len(args.orderings))
        for r in rows:
            if "error" not in r:
                print(f"| {r['case']} | {r['dof']} | " + " | ".join(
                    f"{r[o]['stored_relaxed']:.4g} / {r[o]['stored']:.4g}, {r[o]['workspace_bytes'] / 1e9:.2f}, "
                    f"{r[o]['buffer_bytes'] / 1e9:.2f}" if "stored" in r[o] else "-" for o in args.orderings) + " |")


def _lobpcg_amg(nodes, M, K, b, w, n_eig):
    """Static modes by AMG-preconditioned CG, fixed-interface modes by AMG-preconditioned LOBPCG."""
    import pyamg
    from scipy.sparse.linalg import cg, lobpcg

    from feeddrive.mbs_models.fem_reduction import rbe2_boundary_map, split_interior

    dof_b, T = rbe2_boundary_map(nodes, b, w)
    mask = np.ones(K.shape[0], dtype=bool)
    mask[dof_b] = False
    dof_i = np.flatnonzero(mask)
    K_ii, K_ib = split_interior(K, dof_i, dof_b)
    M_ii, _ = split_interior(M, dof_i, dof_b, with_boundary=False)
    # near-null space of elasticity: the six rigid-body modes of the interior nodes
    x = np.zeros((dof_i.size, 6))
    node = dof_i // 3
    comp = dof_i % 3
    p = nodes[node]
    for k in range(3):
        x[comp == k, k] = 1.0
    # rotations: u = theta x p
    x[comp == 0, 4], x[comp == 0, 5] = p[comp == 0, 2], -p[comp == 0, 1]
    x[comp == 1, 3], x[comp == 1, 5] = -p[comp == 1, 2], p[comp == 1, 0]
    x[comp == 2, 3], x[comp == 2, 4] = p[comp == 2, 1], -p[comp == 2, 0]
    ml = pyamg.smoothed_aggregation_solver(K_ii.tocsr(), B=x, max_coarse=2000)
    P = ml.aspreconditioner()
    rhs = -(K_ib @ T).toarray()
    for j in range(rhs.shape[1]):
        cg(K_ii, rhs[:, j], rtol=1e-10, maxiter=CG_MAXITER, M=P)
    rng = np.random.default_rng(0)
    X0 = rng.standard_normal((dof_i.size, n_eig + 4))
    lam, _ = lobpcg(K_ii, X0, B=M_ii, M=P, tol=1e-8, maxiter=LOBPCG_MAXITER, largest=False)
    lam = np.sort(lam)[:n_eig]
    nnz = sum(level.A.nnz for level in ml.levels)  # operator complexity instead of a factor
    return np.sqrt(np.abs(lam)) / (2 * np.pi), -nnz


def _child_target(args) -> dict:
    """The C3D10 export in ``--folder`` imported, or the built-in slide mesher, reduced with the default solver."""
    from feeddrive.mbs_models.fem_modal import fem_interface_from_mesh, modal_model_from_fem

    out = {"case": args.case, "target_dof": args.dof}
    if args.case == "c3d10":
        from feeddrive.mbs_models.fem_import import import_abaqus, set_interfaces

        folder = Path(args.folder)
        t = time.process_time()
        fem = import_abaqus(folder / "box.inp", folder / "box_MASS1.mtx", folder / "box_STIF1.mtx")
        out["import_cpu_s"] = time.process_time() - t
        names = set_interfaces(fem, _interfaces(fem))
    else:
        from feeddrive.mbs_models.fem_mesh import slide_mesh
        from feeddrive.config.structure import ModalSettings, SlideStructure, StructuralMaterial

        t = time.process_time()
        mesh = slide_mesh(SlideStructure(), StructuralMaterial(), ModalSettings(element_size=args.element_size))
        out["generate_cpu_s"] = time.process_time() - t
        fem = fem_interface_from_mesh(mesh)
        names = list(mesh.node_sets)
        del mesh
    out["dof"] = int(fem.massMatrix.shape[0])
    out["nnz_k"] = int(fem.stiffnessMatrix.nnz)
    out["peak_before_gb"] = _peak_gb()
    stages = {"import" if args.case == "c3d10" else "assembly": out["peak_before_gb"]}

    def on_stage(name):
        # the peak of each stage: the high-water mark restarted after each (--no-reset: the
        # process's high-water mark at the end of each stage, for /usr/bin/time's figure)
        stages[name] = _peak_gb()
        if not args.no_reset:
            _reset_peak()

    if not args.no_reset:
        _reset_peak()
    t = time.process_time()
    model = modal_model_from_fem(args.case, fem, names, args.eigenmodes, force=True, on_stage=on_stage)
    out["cpu_s"] = time.process_time() - t
    out["peak_gb"] = max(v for k, v in stages.items() if k not in ("import", "assembly"))
    out["stage_peaks_gb"] = stages
    out["peak_stage"] = max(stages, key=stages.get)  # the first stage that reached the peak
    out["process_peak_gb"] = max(stages.values())
    out["modes"] = int(model.n_modal_coordinates)
    out["f_fixed_hz"] = model.fixed_interface_frequencies[:3].tolist()
    return out


# ------------------------------------------------------------------------------------ agreement --
def _receptance(model, eta=0.02, f_max=2000.0, n=400, K=None):
    """Interface receptance of the reduced body clamped at its floating frame: (n, s, s) complex."""
    r = model.reduced
    K = np.asarray(r.stiffnessMatrixReduced) if K is None else K
    M = np.asarray(r.massMatrixReduced)
    s = 6 * (len(model.interfaces) - 1)
    out = []
    for f in np.linspace(1.0, f_max, n):
        w = 2 * np.pi * f
        out.append(np.linalg.solve(K * (1 + 1j * eta) - w * w * M, np.eye(K.shape[0])[:, :s])[:s])
    return np.asarray(out)


def _compare(name, fem_factory, names, n_eig):
    from scipy.linalg import subspace_angles

    from feeddrive.mbs_models.fem_modal import modal_model_from_fem

    t = time.process_time()
    exu = modal_model_from_fem(name, fem_factory(), names, n_eig, reduction="exudyn", free_free=False)
    t_exu = time.process_time() - t
    t = time.process_time()
    own = modal_model_from_fem(name, fem_factory(), names, n_eig)
    t_own = time.process_time() - t
    df = np.max(np.abs(own.fixed_interface_frequencies / exu.fixed_interface_frequencies - 1.0))
    angle = float(np.max(subspace_angles(exu.mode_basis, own.mode_basis)))
    from feeddrive.mbs_models.ffrf_data import _extended_product

    def rel(H, H_ref):
        return float(np.max(np.linalg.norm(H - H_ref, axis=(1, 2)) / np.linalg.norm(H_ref, axis=(1, 2))))

    H1, H2 = _receptance(exu), _receptance(own)
    # exudyn's bases with its reduced K accumulated in extended precision, as feeddrive forms it
    H1x = _receptance(exu, K=_extended_product(fem_factory().stiffnessMatrix.tocsr(), exu.mode_basis))
    # exudyn against itself (ARPACK's random start vector), feeddrive's CHOLMOD against its SuperLU
    again = modal_model_from_fem(name, fem_factory(), names, n_eig, reduction="exudyn", free_free=False)
    lu = modal_model_from_fem(name, fem_factory(), names, n_eig, solver="superlu")
    return dict(name=name, dof=int(exu.mode_basis.shape[0]), modes=int(own.n_modal_coordinates), df=float(df),
                angle=angle, frf=rel(H2, H1), frf_ext=rel(H2, H1x), exu_ext=rel(H1, H1x),
                floor=rel(_receptance(again), H1), spread=rel(_receptance(lu), H2), t_exu=t_exu, t_own=t_own)


def part_agreement(args) -> None:
    from feeddrive.mbs_models.fem_generate import box_beam_tet10
    from feeddrive.mbs_models.fem_import import set_interfaces
    from feeddrive.mbs_models.fem_mesh import bridge_mesh, slide_mesh
    from feeddrive.mbs_models.fem_modal import fem_interface_from_mesh
    from feeddrive.config.structure import BridgeStructure, ModalSettings, SlideStructure, StructuralMaterial

    settings = ModalSettings(element_size=args.agreement_size)
    rows = []
    for name, mesher, structure in (("bridge", bridge_mesh, BridgeStructure()), ("slide", slide_mesh, SlideStructure())):
        mesh = mesher(structure, StructuralMaterial(), settings)
        rows.append(_compare(f"{name} Hex27 h={args.agreement_size:g}", lambda: fem_interface_from_mesh(mesh),
                             list(mesh.node_sets), args.eigenmodes))
    beam = box_beam_tet10(target_dof=args.agreement_dof)

    def beam_fem():
        from exudyn.FEM import FEMinterface

        fem = FEMinterface()
        fem.nodes = {"Position": beam.nodes}
        fem.surface = []
        fem.massMatrix, fem.stiffnessMatrix = beam.mass_matrix, beam.stiffness_matrix
        set_interfaces(fem, beam.node_sets)
        return fem

    rows.append(_compare("box beam C3D10", beam_fem, list(beam.node_sets), args.eigenmodes))
    print(f"\n## Agreement with exudyn's reduction ({args.eigenmodes} eigenmodes; load {_load()})")
    print("| mesh | DOF | modes | eigenfrequency rel. diff | largest principal angle | interface FRF to 2 kHz "
          "(rel.) | FRF vs exudyn's bases, K_red in extended precision | exudyn's float64 K_red vs extended | "
          "FRF exudyn vs exudyn | FRF CHOLMOD vs SuperLU | CPU exudyn s | CPU feeddrive s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['name']} | {r['dof']} | {r['modes']} | {r['df']:.1e} | {r['angle']:.1e} | {r['frf']:.1e} | "
              f"{r['frf_ext']:.1e} | {r['exu_ext']:.1e} | {r['floor']:.1e} | {r['spread']:.1e} | {r['t_exu']:.1f} | "
              f"{r['t_own']:.1f} |")
    print("targets: eigenfrequencies <= 1e-8, angle <= 1e-6, FRF <= 1e-6; the FRF is the largest relative "
          "difference over 1..2000 Hz (a resonance peak at 2 % damping)")


def _run_child(argv, timeout=None) -> dict:
    cmd = [sys.executable, __file__, "--child"] + [str(a) for a in argv]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"error": f"stopped after {timeout:.0f} s wall (not converged)"}
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
    if proc.returncode != 0 or not lines:
        return {"error": (proc.stderr.strip().splitlines() or ["?"])[-1]}
    return json.loads(lines[-1])


def part_solvers(args) -> None:
    from feeddrive.mbs_models.fem_solvers import available_solvers

    solvers = args.solvers or (available_solvers() + (["lobpcg-amg"] if _has("pyamg") else []))
    with tempfile.TemporaryDirectory(dir=args.tmp) as folder:
        gen = _run_child(["generate", "--dof", args.solver_dof, "--folder", folder, "--format", "npz"])
        rows = [(s, _run_child(["solver", "--solver", s, "--folder", folder, "--eigenmodes", args.eigenmodes],
                               timeout=LOBPCG_TIMEOUT_S if s == "lobpcg-amg" else None)) for s in solvers]
    ref = next((r["frequencies"] for _, r in rows if "frequencies" in r), None)
    print(f"\n## Solver comparison: one Craig-Bampton reduction, C3D10 box beam, {args.eigenmodes} eigenmodes + "
          f"12 interface modes (load {_load()}; generated in {gen.get('generate_cpu_s', 0):.0f} CPU s)")
    print("| solver | DOF | CPU s | peak memory GB of the reduction (before it: the loaded model) | factor nonzeros "
          "| eigenfrequency rel. diff to the first |")
    print("|---|---|---|---|---|---|")
    for s, r in rows:
        if "error" in r:
            print(f"| {s} | - | - | - | - | failed: {r['error'][:80]} |")
            continue
        nnz = r["factor_nnz"]
        nnz_text = f"{nnz:.3g}" if nnz >= 0 else f"(AMG hierarchy {-nnz:.3g})"
        d = np.max(np.abs(np.asarray(r["frequencies"]) / np.asarray(ref) - 1.0))
        print(f"| {s} | {r['dof']} | {r['cpu_s']:.1f} | {r['peak_gb']:.2f} ({r['peak_before_gb']:.2f}) | "
              f"{nnz_text} | {d:.1e} |")


def _has(module: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(module) is not None


def _slide_hex27_dof(h: float) -> int:
    """DOF of the built-in slide mesh at element size h: 3 (vertices + edges + faces + cells) of its grid."""
    from feeddrive.mbs_models.fem_mesh import _slide_regions, slide_blocks, structured_hex_mesh
    from feeddrive.config.structure import SlideStructure

    s = SlideStructure()
    extra = [b for region in _slide_regions(s).values() for b in region]
    m = structured_hex_mesh(slide_blocks(s), h, extra_blocks=extra)
    return 3 * (m.p.shape[1] + m.edges.shape[1] + m.facets.shape[1] + m.t.shape[1])


def _slide_size_for(dof: float) -> float:
    """Element size of the built-in slide mesh with about ``dof`` DOF (bisection on the grid count)."""
    lo, hi = 0.005, 0.3
    for _ in range(30):
        mid = (lo * hi) ** 0.5
        if _slide_hex27_dof(mid) > dof:
            lo = mid
        else:
            hi = mid
        if hi / lo < 1.01:
            break
    return hi


def part_targets(args) -> None:
    rows = []
    for dof in args.target_dof:
        with tempfile.TemporaryDirectory(dir=args.tmp) as folder:
            gen = _run_child(["generate", "--dof", dof, "--folder", folder, "--format", "abaqus"])
            row = _run_child(["target", "--case", "c3d10", "--dof", dof, "--folder", folder,
                              "--eigenmodes", args.eigenmodes])
        row.update({k: gen[k] for k in ("generate_cpu_s", "write_cpu_s", "files_gb") if k in gen})
        rows.append(row)
        h = _slide_size_for(dof)
        rows.append(_run_child(["target", "--case", "hex27-slide", "--dof", dof, "--element-size", h,
                                "--eigenmodes", args.eigenmodes]))
    print(f"\n## Targets: {args.eigenmodes} eigenmodes + interface modes, default solver (load {_load()})")
    print("| body | DOF | K nonzeros | modes | reduction CPU s | target s | peak GB of the reduction (before it) | "
          "the process's peak stage: GB | generate / write / import CPU s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if "error" in r:
            print(f"| - | - | - | - | failed: {r['error'][:100]} | | | | |")
            continue
        target = TARGET_CPU_S.get(min(TARGET_CPU_S, key=lambda k: abs(np.log(k / r["dof"]))))
        extra = " / ".join(f"{r[k]:.0f}" for k in ("generate_cpu_s", "write_cpu_s", "import_cpu_s") if k in r)
        if "files_gb" in r:
            extra += f" ({r['files_gb']:.1f} GB of files)"
        print(f"| {r['case']} | {r['dof']} | {r['nnz_k']:.3g} | {r['modes']} | {r['cpu_s']:.0f} | <= {target:.0f} | "
              f"{r['peak_gb']:.2f} ({r['peak_before_gb']:.2f}) <= {TARGET_PEAK_GB:.0f} | {r['peak_stage']}: "
              f"{r['stage_peaks_gb'][r['peak_stage']]:.2f} | {extra} |")
    print("stage peaks, GB (each stage's own high-water mark): " + "; ".join(
        f"{r['case']} {r['dof']}: " + ", ".join(f"{k} {v:.2f}" for k, v in r["stage_peaks_gb"].items())
        for r in rows if "error" not in r))


def _child_reference(args) -> dict:
    """Both modal models of the reference machine at one element size, one reduction, empty cache."""
    from feeddrive import load_machine, reference_machine_path
    from feeddrive.mbs_models.fem_modal import bridge_modal_model, slide_modal_model

    m = load_machine(reference_machine_path()).with_values({"structure.modal.element_size": args.element_size})
    s = m.structure
    with tempfile.TemporaryDirectory() as cache:
        os.environ["FEEDDRIVE_CACHE"] = cache
        t = time.process_time()
        slide = slide_modal_model(s.slide, s.material, s.modal, reduction=args.reduction)
        bridge = bridge_modal_model(s.bridge, s.material, s.modal, reduction=args.reduction)
        cpu = time.process_time() - t
    return {"element_size": args.element_size, "reduction": args.reduction, "cpu_s": cpu, "peak_gb": _peak_gb(),
            "dof": [int(slide.mode_basis.shape[0]), int(bridge.mode_basis.shape[0])],
            "f_slide": slide.fixed_interface_frequencies.tolist(), "f_bridge": bridge.fixed_interface_frequencies.tolist()}


def part_reference(args) -> None:
    rows = [(h, red, _run_child(["reference", "--element-size", h, "--reduction", red]))
            for h in args.reference_sizes for red in ("exudyn", "feeddrive")]
    print(f"\n## Reference machine: slide + bridge modal models (mesh, reduction, exudyn data), empty cache "
          f"(load {_load()})")
    print("| element size m | DOF slide + bridge | reduction | CPU s | peak GB | fixed-interface frequencies: largest "
          "rel. diff to exudyn's |")
    print("|---|---|---|---|---|---|")
    ref = {}
    for h, red, r in rows:
        if "error" in r:
            print(f"| {h:g} | - | {red} | failed: {r['error'][:80]} | | |")
            continue
        f = np.concatenate([r["f_slide"], r["f_bridge"]])
        ref.setdefault(h, f)
        d = np.max(np.abs(f / ref[h] - 1.0))
        print(f"| {h:g} | {r['dof'][0]} + {r['dof'][1]} | {red} | {r['cpu_s']:.1f} | {r['peak_gb']:.2f} | {d:.1e} |")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--parts", nargs="+", default=["reference", "agreement", "solvers", "targets"],
                        choices=["reference", "agreement", "solvers", "targets", "orderings"])
    parser.add_argument("--reference-sizes", type=float, nargs="+", default=[0.15, 0.07],
                        help="element sizes of the reference machine's bodies, m")
    parser.add_argument("--eigenmodes", type=int, default=20)
    parser.add_argument("--agreement-size", type=float, default=0.1, help="built-in mesh element size, m")
    parser.add_argument("--agreement-dof", type=float, default=6e4, help="DOF of the C3D10 beam compared")
    parser.add_argument("--solver-dof", type=float, default=3e5)
    parser.add_argument("--solvers", nargs="*", default=None)
    parser.add_argument("--target-dof", type=float, nargs="+", default=[3e5, 1e6])
    parser.add_argument("--orderings", nargs="+", default=["default", "amd", "metis", "nesdis"],
                        help="CHOLMOD's orderings compared by --parts orderings (at each --target-dof)")
    parser.add_argument("--tmp", default=None, help="folder for the generated Abaqus files (GBs at 1M DOF)")
    args = parser.parse_args(argv)
    print(f"# bench_fem_scale: load {_load()}, {os.cpu_count()} cores")
    if "reference" in args.parts:
        part_reference(args)
    if "agreement" in args.parts:
        part_agreement(args)
    if "solvers" in args.parts:
        part_solvers(args)
    if "targets" in args.parts:
        part_targets(args)
    if "orderings" in args.parts:
        part_orderings(args)


def child(argv) -> None:
    p = argparse.ArgumentParser()
    p.add_argument("kind", choices=["generate", "solver", "target", "reference", "orderings"])
    p.add_argument("--reduction", default="feeddrive")
    p.add_argument("--folder", default=None)
    p.add_argument("--format", default="npz", choices=["npz", "abaqus"])
    p.add_argument("--solver", default="auto")
    p.add_argument("--case", default="c3d10")
    p.add_argument("--dof", type=float, default=3e5)
    p.add_argument("--element-size", type=float, default=0.05)
    p.add_argument("--eigenmodes", type=int, default=20)
    p.add_argument("--orderings", nargs="+", default=["default"])
    p.add_argument("--no-reset", action="store_true",
                   help="target: never restart the high-water mark (the process's peak as /usr/bin/time "
                        "reads it; the stage figures are then the process's peak so far)")
    a = p.parse_args(argv)
    out = {"generate": _child_generate, "solver": _child_solver, "target": _child_target,
           "reference": _child_reference, "orderings": _child_orderings}[a.kind](a)
    from feeddrive._util.atomicio import json_text

    print(json_text(out, indent=None))


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        child(sys.argv[2:])
    else:
        main()
