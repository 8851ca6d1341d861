"""Benchmark of the FEM-to-modal pipeline: meshing, Craig-Bampton build cold / cached, Exudyn body.

Plain script, prints figures; run ``python bench/bench_fem.py [--figures DIR]``. The cold build
uses an empty temporary cache folder (``FEEDDRIVE_CACHE``); the cached build reads what the cold
run stored there. With ``--figures DIR`` the first free-free modes of the reduced bridge and
slide are drawn as PNG files into DIR.
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--figures", type=Path, default=None, help="folder for mode-shape PNGs")
    parser.add_argument("--modes", type=int, default=4, help="number of mode figures per body")
    args = parser.parse_args(argv)

    with tempfile.TemporaryDirectory() as folder:
        os.environ["FEEDDRIVE_CACHE"] = folder
        import exudyn as exu

        from feeddrive.mbs_models.fem_mesh import bridge_mesh, slide_mesh
        from feeddrive.mbs_models.modal_body import add_modal_body, reduced_free_free_modes
        from feeddrive.mbs_models.fem_modal import bridge_modal_model, free_free_frequencies, slide_modal_model
        from feeddrive.config.structure import BridgeStructure, ModalSettings, SlideStructure, StructuralMaterial
        from feeddrive.mbs_models.mode_plot import plot_modal_model_mode

        settings = ModalSettings()
        print(f"settings: element_size {settings.element_size} m, eigenmodes bridge {settings.bridge_eigenmodes}, "
              f"slide {settings.slide_eigenmodes}")
        for name, mesher, builder, structure in (("bridge", bridge_mesh, bridge_modal_model, BridgeStructure()),
                                                 ("slide", slide_mesh, slide_modal_model, SlideStructure())):
            start = time.perf_counter()
            mesh = mesher(structure, StructuralMaterial(), settings)
            t_mesh = time.perf_counter() - start
            start = time.perf_counter()
            cold = builder(structure, StructuralMaterial(), settings)
            t_cold = time.perf_counter() - start
            start = time.perf_counter()
            warm = builder(structure, StructuralMaterial(), settings)
            t_warm = time.perf_counter() - start
            assert warm.from_cache
            f_red, _ = reduced_free_free_modes(warm, 6)
            print(f"{name}: {mesh.hexahedra.shape[0]} Hex27, {mesh.n_nodes} nodes, {3 * mesh.n_nodes} DOF; "
                  f"mesh + M, K {t_mesh:.2f} s")
            print(f"  modal build cold {t_cold:.2f} s (incl. meshing), cached {t_warm * 1e3:.1f} ms; "
                  f"modal coordinates {warm.n_modal_coordinates}; cache {warm.cache_file.stat().st_size / 1e6:.1f} MB")
            print(f"  mass {warm.mass:.2f} kg, COM {np.array2string(warm.centre_of_mass, precision=4)} m, "
                  f"inertia diag {np.array2string(np.diag(warm.inertia), precision=2)} kg m^2")
            ff = free_free_frequencies(mesh.mass_matrix, mesh.stiffness_matrix, 6)  # the full FE model
            print(f"  free-free FE (Hz): {np.array2string(ff, precision=1)}")
            print(f"  free-free reduced body, RBE2 interfaces (Hz): {np.array2string(f_red, precision=1)}")
            print(f"  fixed-interface (Hz): {np.array2string(warm.fixed_interface_frequencies, precision=1)}")
            # one Exudyn step cost of the free body (C++ ObjectFFRFreducedOrder)
            SC = exu.SystemContainer()
            mbs = SC.AddSystem()
            add_modal_body(mbs, warm, gravity=[0.0, -9.81, 0.0])
            mbs.Assemble()
            sim = exu.SimulationSettings()
            sim.timeIntegration.endTime = 0.1
            sim.timeIntegration.numberOfSteps = 1000
            sim.timeIntegration.verboseMode = 0
            sim.solution.file.write = False
            start = time.perf_counter()
            mbs.SolveDynamic(sim)
            print(f"  Exudyn free body, 1000 steps: {(time.perf_counter() - start) * 1e3:.0f} us/step")
            if args.figures is not None:
                args.figures.mkdir(parents=True, exist_ok=True)
                for k in range(args.modes):
                    plot_modal_model_mode(warm, index=k, path=args.figures / f"{name}_mode{k + 1}.png")
                print(f"  figures: {args.figures}/{name}_mode1..{args.modes}.png")


if __name__ == "__main__":
    main()
