"""Shared pytest set-up: a non-interactive matplotlib backend; Exudyn's renderer is never started.

Fixtures shared by the whole test run (scope ``session``), so that what is expensive to build is
built once per run: the reference machine, with and without its Coulomb friction; the coarse test
machine (0.4 m elements, 4 + 4 eigenmodes) and its modal models; the fast engine's
identification of the reference machine without its Coulomb friction at the tests' settings
(:data:`FAST_TEST_SETTINGS`). Within the run the package itself keeps what a worker reuses
(:mod:`feeddrive._util.reuse`: identified fast machines, the linearised machines of a pose, the
lumped derivation, move plans), and the on-disk caches hold the modal models and
identifications.

A test that keeps its cache apart (its outputs, logs and study cases its own: ``FEEDDRIVE_CACHE``
in its ``tmp_path``) starts it from :func:`seeded_cache`: the reference machine's modal models and
the lumped derivations of its design model, built once per run, are copied in, so that a test of
what a command prints does not rebuild them (their building and their cache entries are tested
where they are the subject: tests/test_fem_modal.py, tests/test_hostile_caches.py).

The suite runs one worker process per core (``make test``): each runs its BLAS with one thread
(the environment of the commands it starts too), as two threads per worker would only take turns.

The slowest physics checks carry the marker ``slow``: ``make test`` runs them with the others and
``--durations`` lists the slowest of a run; ``pytest -m "not slow"`` leaves them out while
developing. The files that take longest run first (:data:`LONGEST_FILES`): ``make test`` hands
whole files to its workers in the order of the collection (``--dist loadfile
--no-loadscope-reorder``), so that the workers finish together instead of one of them ending the
run alone on a long file.
"""
import os
import shutil
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")
# one worker process per core (make test): BLAS threads would only take turns with the other
# worker; the commands the tests start inherit this
for _threads in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_threads, "1")

import pytest  # noqa: E402

#: The test files that take longest, longest first (CPU s of their tests and fixtures in a run of
#: the suite, ``pytest --durations=0``, summed per file): collected first, the rest after them
#: in their own order (:func:`pytest_collection_modifyitems`).
LONGEST_FILES = (
    "test_studies_frf.py", "test_hostile_caches.py", "test_fit_twin.py", "test_hostile_check.py",
    "test_studies_sweep.py", "test_fem_reduction.py", "test_loop_asymptote.py", "test_fit_progress.py",
    "test_examples.py", "test_fast_engine.py", "test_single_drive.py", "test_studies_positioning.py",
    "test_parameter_sensitivity.py", "test_result_convention.py", "test_seed_study.py",
    "test_fit_friction.py", "test_feedforward_study.py", "test_fit_sensitivity.py",
    "test_fast_engine_frf.py", "test_hostile_studies.py", "test_studies_dask.py", "test_studies_resume.py",
    "test_frf_offset_speed.py", "test_tune_study.py", "test_tune_autotune.py", "test_hostile_outputs.py",
)


def pytest_collection_modifyitems(config, items):
    """The files of :data:`LONGEST_FILES` first, longest first; the tests of a file in their order."""
    rank = {name: i for i, name in enumerate(LONGEST_FILES)}
    items.sort(key=lambda item: rank.get(Path(str(item.path)).name, len(rank)))


#: The fast engine's identification settings of the tests: the fewest A poses a series of degree 2
#: allows, plus one, and a 4 deg table (the engine's defaults: 12 poses, 1 deg).
FAST_TEST_SETTINGS = {"n_a": 6, "table_step_deg": 4.0}


@pytest.fixture(scope="session", autouse=True)
def one_blas_thread_per_worker():
    """One BLAS thread in the whole run (:mod:`feeddrive._util.blas_threads`), also where numpy was
    imported before this file set the environment."""
    from feeddrive._util.blas_threads import one_blas_thread

    with one_blas_thread():
        yield


@pytest.fixture(scope="session")
def fast_test_settings():
    return dict(FAST_TEST_SETTINGS)


@pytest.fixture(scope="session")
def reference_machine():
    from feeddrive import load_machine, reference_machine_path

    return load_machine(reference_machine_path())


@pytest.fixture(scope="session")
def reference_without_coulomb(reference_machine):
    """The reference machine without its Coulomb friction (:meth:`Machine.without_coulomb_friction`)."""
    return reference_machine.without_coulomb_friction()


@pytest.fixture(scope="session")
def reference_fast_machine(reference_without_coulomb):
    """The fast engine's identification of the reference machine without its Coulomb friction over
    Y 0 .. 0.6 m and the whole A circle at :data:`FAST_TEST_SETTINGS`. The friction enters a fast
    machine as settings (``guide_coulomb``, ``bearing_coulomb``, ...) on this identification: the
    identification itself leaves the Coulomb friction out (the linearisation of a sliding guide)."""
    from feeddrive.simulation.fast.engine import FastMachine

    return FastMachine.identify(reference_without_coulomb, y_range=(0.0, 0.6), **FAST_TEST_SETTINGS)


@pytest.fixture(scope="session")
def coarse_flexible_machine():
    from feeddrive import load_machine, reference_machine_path

    m = load_machine(reference_machine_path())
    return m.with_values({"structure.modal.element_size": 0.4, "structure.modal.bridge_eigenmodes": 4,
                          "structure.modal.slide_eigenmodes": 4})


@pytest.fixture(scope="session")
def coarse_modal_models(coarse_flexible_machine):
    from feeddrive.mbs_models.fem_modal import bridge_modal_model, slide_modal_model

    s = coarse_flexible_machine.structure
    return {"slide": slide_modal_model(s.slide, s.material, s.modal),
            "bridge": bridge_modal_model(s.bridge, s.material, s.modal)}


@pytest.fixture(scope="session")
def cache_seed(reference_machine):
    """``{cache kind: [entry files or folders]}`` of the run's cache that :func:`seeded_cache`
    copies: the reference machine's two modal models (at its own element size and eigenmode
    counts), the lumped derivations its design model for moves needs (built here if the run has
    not yet) and the numba cache folders of the compiled kernels (their present sources' digests:
    what the run has compiled when a test seeds its cache, so that a command the test starts in a
    new process loads the kernels instead of compiling them)."""
    import feeddrive
    from feeddrive._util.cache import cache_dir
    from feeddrive._util.compiled import kernel_cache_folder
    from feeddrive.mbs_models.fem_modal import bridge_modal_model, slide_modal_model
    from feeddrive.flatness import YAModel
    from feeddrive.simulation.moves import DEFAULT_Y_MOVE, design_model_for_move

    s = reference_machine.structure
    models = (slide_modal_model(s.slide, s.material, s.modal), bridge_modal_model(s.bridge, s.material, s.modal))
    YAModel(**design_model_for_move(reference_machine, DEFAULT_Y_MOVE))
    kernels = [kernel_cache_folder(Path(feeddrive.__file__).parent / f)
               for f in ("control/bank_kernel.py", "simulation/fast/kernel.py")]
    return {"modal": [Path(m.cache_file) for m in models if m.cache_file is not None],
            "flatness": sorted(cache_dir("flatness").glob("*.json")), "numba": kernels}


@pytest.fixture(scope="session")
def seeded_cache(cache_seed):
    """``seeded_cache(folder)``: make ``folder`` a cache holding copies of :func:`cache_seed`'s
    entries (copies, not links: a test may change its entries in place) and return it."""
    def seed(folder):
        folder = Path(folder)
        for kind, files in cache_seed.items():
            d = folder / kind
            d.mkdir(mode=0o700, parents=True, exist_ok=True)
            for f in files:
                if f.is_dir():  # a kernel folder: what is compiled by now, the build locks left out
                    shutil.copytree(f, d / f.name, dirs_exist_ok=True, ignore=shutil.ignore_patterns("*.lock"))
                elif f.exists():
                    shutil.copy2(f, d / f.name)
        return folder
    return seed
