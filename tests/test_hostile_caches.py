"""Hostile and damaged cache entries: cached content is data, never code; every entry sealed with
its key and content digest; damaged, truncated, foreign entries recomputed with a warning naming
the file; leftovers of killed writes; unwritable caches; compiled kernels. Each test states the
defect class it guards against."""
from __future__ import annotations

import copy
import json
import os
import uuid
from pathlib import Path

import numpy as np
import pytest

from feeddrive._util.cache import CacheWarning
from hostile_support import TESTS, mode_of, ref, study_of, umask  # noqa: F401 - fixtures


def reseal(path: Path, change) -> None:
    """Change the data of the sealed JSON entry ``path`` with ``change(data)`` and seal it again
    (a consistent entry with other content: what only the content checks can refuse)."""
    from feeddrive._util.cache import content_digest

    entry = json.loads(path.read_text())
    entry["data"] = change(entry["data"]) or entry["data"]
    entry["sha256"] = content_digest(entry["key"], entry["data"])
    path.write_text(json.dumps(entry))

# ---------------------------------------------------------------------------------------------
# Cached content is data, never code: flatness programs and modal arrays
# ---------------------------------------------------------------------------------------------

YA = dict(J_MY=0.024, p=0.02, c_N=8e8, m_Y=1200.0, m_L=1800.0, J_L=250.0, e=0.04,
          i_G=120.0, c_G=5e7, J_MA=0.016, d_y=3000.0, d_L=300.0)


class Touch:
    """Unpickling this creates ``path`` (a stand-in for arbitrary code)."""

    def __init__(self, path):
        self.path = Path(path)

    def __reduce__(self):
        return (Path.touch, (self.path,))


def _payload(marker: Path) -> str:
    return f"__import__('pathlib').Path({str(marker)!r}).touch()"


def _program():
    import sympy as sp

    from feeddrive.flatness.codegen import generate_program

    x, a = sp.symbols("x a")
    return generate_program("f", [x, a], [sp.sin(x) * a + sp.sqrt(a) / x, sp.Rational(1, 3) * sp.pi])


@pytest.mark.parametrize("where", ["output", "argument", "name", "target", "operator", "format"])
def test_expression_program_with_code_is_refused(tmp_path, where):
    from feeddrive.flatness.codegen import InvalidProgram, compile_program

    marker = tmp_path / "executed"
    code = _payload(marker)
    program = _program()
    good = compile_program(copy.deepcopy(program))
    assert good(2.0, 3.0)[0] == pytest.approx(np.sin(2.0) * 3.0 + np.sqrt(3.0) / 2.0, rel=1e-15)
    bad = copy.deepcopy(program)
    if where == "output":
        bad["outputs"][0] = code
    elif where == "argument":
        bad["arguments"][0] = f"x=({code})"
    elif where == "name":
        bad["name"] = f"f(x, a): pass\n{code}\ndef f"
    elif where == "target":
        bad["assignments"] = [[f"_c0 = {code}; _c1", 1]]
    elif where == "operator":
        bad["outputs"][0] = ["__import__('pathlib').Path", str(marker)]
    else:
        bad = {"format": "python-source", "source": f"def f(x, a):\n    {code}\n"}
    with pytest.raises(InvalidProgram):
        compile_program(bad)
    assert not marker.exists()


@pytest.fixture(scope="module")
def ya_cache(tmp_path_factory):
    """A cache folder holding the derived dynamics bundle of the reference model, and its results."""
    from feeddrive.flatness import YAModel
    from feeddrive.flatness.codegen import CodeCache

    folder = tmp_path_factory.mktemp("flatness")
    reference = _ya_evaluate(YAModel(**YA, cache=CodeCache(folder)))
    (path,) = folder.glob("*.json")
    return folder, path, path.read_text(), reference


def _ya_evaluate(model):
    from feeddrive.flatness import rest_to_rest

    t = np.linspace(0, 0.3, 301)
    ff = model.feedforward(t, rest_to_rest(4, t, 0.0, 0.3, 0.0, 0.1), rest_to_rest(4, t, 0.0, 0.3, 0.0, 1.0))
    return np.concatenate([ff["M_Y"], ff["M_A"], ff["phi_Y"]])


@pytest.mark.parametrize("variant", ["source-text", "program-code", "nan"])
def test_flatness_cache_with_code_is_rederived_not_run(tmp_path, ya_cache, variant):
    from feeddrive.flatness import YAModel
    from feeddrive.flatness.codegen import CodeCache

    folder, path, pristine, reference = ya_cache
    marker = tmp_path / "executed"

    def source_text(bundle):  # the format of older versions: Python text to be exec'ed
        bundle["rhs_source"] = f"def rhs(*a):\n    {_payload(marker)}\n    return ()\n"
        del bundle["rhs_program"]

    def program_code(bundle):
        bundle["mass_program"]["outputs"][0] = _payload(marker)

    if variant == "nan":
        path.write_text(pristine.replace('"backend": "math"', '"backend": "math", "x": NaN', 1))
    else:  # sealed again: the seal holds, the content check refuses the code
        reseal(path, source_text if variant == "source-text" else program_code)
    try:
        with pytest.warns(CacheWarning, match=str(path.name)):
            model = YAModel(**YA, cache=CodeCache(folder))
        assert not marker.exists()
        np.testing.assert_array_equal(_ya_evaluate(model), reference)
        assert json.loads(path.read_text())["data"]["rhs_program"]["name"] == "rhs"  # overwritten with data
    finally:
        path.write_text(pristine)


@pytest.fixture(scope="module")
def small_fe(tmp_path_factory):
    """A small Abaqus beam (files written by the FE import tests' helper)."""
    from test_fem_import import beam as _beam_fixture, write_abaqus

    folder = tmp_path_factory.mktemp("fe")
    beam = _beam_fixture.__wrapped__()
    return write_abaqus(folder, beam), beam


def _modal(files, use_cache=True):
    from feeddrive.mbs_models.fem_import import modal_model_from_abaqus
    from test_fem_import import end_faces

    return modal_model_from_abaqus("beam", *files, end_faces, n_eigenmodes=2, use_cache=use_cache)


@pytest.mark.parametrize("variant", ["pickled-info", "pickled-array", "exudyn-format"])
def test_modal_cache_with_pickle_is_rebuilt_not_unpickled(tmp_path, monkeypatch, small_fe, variant):
    monkeypatch.setenv("FEEDDRIVE_CACHE", str(tmp_path / "cache"))
    files, _ = small_fe
    cold = _modal(files)
    path = cold.cache_file
    assert path.suffix == ".npz"
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    marker = tmp_path / "unpickled"
    payload = np.empty((), dtype=object)
    payload[()] = Touch(marker)
    if variant == "pickled-info":
        arrays["info"] = payload
    elif variant == "pickled-array":
        arrays["reduced_modeBasis"] = np.array([Touch(marker)], dtype=object)
    else:  # exudyn's own NPZ stores dictionaries as pickled object arrays
        from feeddrive.mbs_models.fem_modal import CACHE_FORMAT

        arrays["reduced_postProcessingModes"] = payload
        arrays["info"] = np.array(str(arrays["info"]).replace(f'"format": {CACHE_FORMAT}', '"format": 2'))
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)
    with pytest.raises(ValueError):  # the payload is live: loading it with pickle would run it
        np.load(path, allow_pickle=False)[next(k for k in arrays if arrays[k].dtype == object)]
    with pytest.warns(CacheWarning, match=path.name):
        warm = _modal(files)
    assert not marker.exists()
    assert not warm.from_cache
    np.testing.assert_array_equal(warm.free_free_frequencies, cold.free_free_frequencies)
    uncached = _modal(files, use_cache=False)
    np.testing.assert_allclose(warm.fixed_interface_frequencies, uncached.fixed_interface_frequencies, rtol=1e-9)
    again = _modal(files)
    assert again.from_cache
    for k in ("modeBasis", "massMatrixReduced", "stiffnessMatrixReduced", "mPsiTildePsi", "chiU"):
        assert np.array_equal(np.asarray(getattr(again.reduced, k)), np.asarray(getattr(warm.reduced, k))), k


def test_cached_non_finite_record_of_an_older_version_is_recomputed(tmp_path, ref):
    from feeddrive.parameter_study.results import CaseCache

    cache = CaseCache(tmp_path / "cases")
    study = study_of(ref, "value_metric", {"value": 2.0, "marker_dir": str(tmp_path / "m")})
    study.run(executor="serial", cache=cache, progress=False)
    for f in (tmp_path / "cases").glob("*.json"):  # the old encoding: non-finite floats as strings
        reseal(f, lambda rec: rec["metrics"].update(x="nan"))
    with pytest.warns(CacheWarning, match="expected a finite number"):
        again = study.run(executor="serial", cache=cache, progress=False)
    assert again.info.n_cached == 0 and again.table.rows[0]["x"] == 2.0


def test_atomic_writers_public_and_private(tmp_path, umask, monkeypatch):
    from feeddrive._util.atomicio import atomic_write_bytes, atomic_write_json
    from feeddrive._util.cache import cache_dir, write_cache_json

    umask(0o027)
    assert mode_of(atomic_write_bytes(tmp_path / "r.bin", b"x")) == 0o640
    assert mode_of(atomic_write_json(tmp_path / "r.json", {"a": 1})) == 0o640
    assert mode_of(atomic_write_bytes(tmp_path / "p.bin", b"x", private=True)) == 0o600
    assert mode_of(atomic_write_bytes(tmp_path / "new" / "p.bin", b"x", private=True)) == 0o600
    assert mode_of(tmp_path / "new") == 0o700
    shared = tmp_path / "shared"
    shared.mkdir()
    os.chmod(shared, 0o777)  # an existing cache folder open to others is made private
    monkeypatch.setenv("FEEDDRIVE_CACHE", str(shared))
    d = cache_dir("flatness")
    assert mode_of(shared) == 0o700 and mode_of(d) == 0o700
    assert mode_of(write_cache_json(d / "e.json", {"a": 1}, "e")) == 0o600



# ---------------------------------------------------------------------------------------------
# Compiled kernels: numba's disk cache checks only the cached function's own file; the fast
# engine's loop inlines the bank kernel and the friction law of other files
# ---------------------------------------------------------------------------------------------

def _package_copy(dest: Path) -> Path:
    import shutil

    import feeddrive

    pkg = dest / "feeddrive"
    shutil.copytree(Path(feeddrive.__file__).parent, pkg, ignore=shutil.ignore_patterns(
        ".venv", ".git", "tests", "bench", "docs", "examples", "results", "__pycache__", "*.egg-info", ".cache"))
    return pkg


def _probe(package_parent: Path | None) -> dict:
    """The probe's JSON line, run on the package found in ``package_parent`` (None: the installed one)."""
    import subprocess
    import sys

    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    if package_parent is not None:
        env["PYTHONPATH"] = str(package_parent)
    run = subprocess.run([sys.executable, str(TESTS / "kernel_probe.py")], env=env, capture_output=True,
                         text=True, timeout=900)
    assert run.returncode == 0, run.stderr[-3000:]
    return json.loads(run.stdout.strip().splitlines()[-1])


def test_compiled_loop_is_recompiled_when_a_source_it_inlines_changes(tmp_path, reference_fast_machine):
    """The package runs the fast loop, then a copy of it elsewhere: the copy loads the package's
    compilation (the same sources, another path). Then the friction law the loop inlines
    (physics/friction.py) is changed in the copy, the loop's own file (simulation/fast/kernel.py)
    is not: the next run compiles the loop afresh and its torques show the change; with the law
    restored, the next run loads the first compilation from the disk. With numba's own check
    only the stale loop would be loaded (the file of the cached function is unchanged). The runs
    read the identification of the run's cache (``reference_fast_machine``: the probe's
    machine, settings and travel)."""
    pytest.importorskip("numba")
    own = _probe(None)                                  # the package: compiled by now, or loaded
    pkg = _package_copy(tmp_path)
    first = _probe(tmp_path)
    assert first["package"] == str(pkg / "__init__.py") and first["steps"] > 0
    from feeddrive._util.compiled import location_independent

    if location_independent():                                                # the package's compilation
        assert first["hits"] >= 1 and first["misses"] == 0, first
        assert first["cache"] == own["cache"]
    assert first["torque_checksum"] == own["torque_checksum"]
    law = pkg / "physics" / "friction.py"
    text = law.read_text()
    line = "    return min(max(stiffness * z1 + damping * v, -force), force), z1\n"  # the bristle step's force
    assert line in text
    # a factor no earlier run compiled: a kept run cache holds the loops of earlier runs' edits,
    # wherever their copies lay
    factor = 2.0 + int(uuid.uuid4().hex[:8], 16) / 2**32
    law.write_text(text.replace(line, line.replace("return min(", f"return {factor!r} * min(")))
    changed = _probe(tmp_path)
    assert changed["misses"] >= 1 and changed["hits"] == 0, changed           # compiled afresh
    assert changed["cache"] != first["cache"]                                 # another digest folder
    assert changed["torque_checksum"] != pytest.approx(first["torque_checksum"], rel=1e-6)  # the new law acts
    law.write_text(text)                                                      # back: the first compilation,
    back = _probe(tmp_path)                                                   # loaded from the disk
    assert back["hits"] >= 1 and back["misses"] == 0, back
    assert back["cache"] == first["cache"] and back["torque_checksum"] == first["torque_checksum"]


def test_kernel_digest_covers_every_module_the_loop_compiles_in():
    """The fast loop's cache key reads the sources of the bank kernel, its state layout and the
    friction law besides its own file (what a changed constant or function there would change)."""
    pytest.importorskip("numba")
    from feeddrive._util.compiled import PACKAGE_ROOT, kernel_sources
    from feeddrive.control import bank_kernel
    from feeddrive.simulation.fast import kernel

    rel = {p.relative_to(PACKAGE_ROOT).as_posix() for p in kernel_sources(kernel.__file__)}
    assert {"simulation/fast/kernel.py", "control/bank_kernel.py", "control/bank_state.py",
            "physics/friction.py"} <= rel
    assert {p.relative_to(PACKAGE_ROOT).as_posix() for p in kernel_sources(bank_kernel.__file__)} >= {
        "control/bank_kernel.py", "control/bank_state.py"}
    assert "physics/friction.py" not in {p.relative_to(PACKAGE_ROOT).as_posix()
                                         for p in kernel_sources(bank_kernel.__file__)}


# ---------------------------------------------------------------------------------------------
# Every entry sealed: a changed byte that still parses, a hand-edited value, a damaged npz of the
# fast engine, leftovers of killed writes, an unwritable cache
# ---------------------------------------------------------------------------------------------

def test_flatness_program_with_one_changed_byte_that_still_parses_is_rederived(tmp_path, monkeypatch):
    """A symbol renamed in a stored program (``J_MA`` -> ``J_MY``: still valid JSON and a valid
    program) once changed the feedforward silently; the content digest refuses it, the model is
    derived again with a warning naming the file, and the feedforward is that of the intact entry."""
    from feeddrive.flatness import YAModel, rest_to_rest, ya_model
    from feeddrive.flatness.codegen import CodeCache

    def feedforward(model):
        t = np.linspace(0, 0.3, 301)
        ff = model.feedforward(t, rest_to_rest(4, t, 0.0, 0.3, 0.0, 0.1), rest_to_rest(4, t, 0.0, 0.3, 0.0, 1.0))
        return np.concatenate([ff["M_Y"], ff["M_A"]])

    cache = CodeCache(tmp_path)
    intact = feedforward(YAModel(**YA, cache=cache))
    (entry,) = tmp_path.glob("*.json")
    text = entry.read_text()
    assert text.count("J_MA") >= 1
    entry.write_text(text.replace("J_MA", "J_MY"))
    json.loads(entry.read_text())                       # still parses
    calls = []
    derive = ya_model.derive_bundle
    monkeypatch.setattr(ya_model, "derive_bundle", lambda *a: calls.append(a) or derive(*a))
    with pytest.warns(CacheWarning, match=str(entry.name)):
        again = feedforward(YAModel(**YA, cache=cache))
    assert len(calls) == 1                               # derived again, not used
    np.testing.assert_array_equal(again, intact)


def test_study_case_edited_by_hand_is_recomputed_not_shown(tmp_path, ref):
    """A metric of a stored case edited to 999 (the seal not renewed) once came out as the result."""
    from feeddrive.parameter_study.results import CaseCache

    cache = CaseCache(tmp_path / "cases")
    study = study_of(ref, "value_metric", {"value": 2.0})
    study.run(executor="serial", cache=cache, progress=False)
    files = sorted((tmp_path / "cases").glob("*.json"))
    assert len(files) == 2
    for f in files:
        entry = json.loads(f.read_text())
        entry["data"]["metrics"]["x"] = 999.0
        f.write_text(json.dumps(entry))
    with pytest.warns(CacheWarning, match="digest") as seen:
        again = study.run(executor="serial", cache=cache, progress=False)
    assert {Path(str(w.message).split()[2]).name for w in seen if issubclass(w.category, CacheWarning)} >= {
        f.name for f in files}
    assert again.info.n_cached == 0 and [r["x"] for r in again.table.rows] == [2.0, 2.0]


@pytest.mark.parametrize("damage", ["truncated", "not a zip", "foreign key", "changed array"])
def test_damaged_fast_engine_entry_is_recomputed_with_a_warning_naming_it(tmp_path, monkeypatch, damage):
    """A damaged ``ident-*``/``tables-*`` entry ended every later run with "BadZipFile" naming no
    file; now each kind of damage reads as absent, with a warning naming the file, and the entry is
    written again."""
    from feeddrive._util.cache import read_cache_arrays, write_cache_arrays

    monkeypatch.setenv("FEEDDRIVE_CACHE", str(tmp_path))
    path = tmp_path / "fast_engine" / "ident-0123.npz"
    arrays = {"M": np.arange(12.0).reshape(3, 2, 2), "info": np.array('{"outputs": []}')}
    write_cache_arrays(path, arrays, "0123")
    assert read_cache_arrays(path, "0123")["M"].tolist() == arrays["M"].tolist()
    raw = path.read_bytes()
    if damage == "truncated":
        path.write_bytes(raw[: len(raw) // 2])
    elif damage == "not a zip":
        path.write_bytes(b"garbage" * 10)
    elif damage == "foreign key":
        write_cache_arrays(path, arrays, "4567")
    else:
        with np.load(path, allow_pickle=False) as f:
            content = {k: f[k] for k in f.files}
        content["M"] = content["M"] * 2.0                 # the old seal kept
        np.savez(path, **content)
    with pytest.warns(CacheWarning, match="ident-0123.npz"):
        assert read_cache_arrays(path, "0123") is None
    write_cache_arrays(path, arrays, "0123")              # the caller's recomputation overwrites it
    assert read_cache_arrays(path, "0123")["M"].tolist() == arrays["M"].tolist()


def test_damaged_identification_entry_is_identified_again(tmp_path, monkeypatch, ref):
    """The fast engine's own reader: a damaged ``ident-*`` entry of the machine is identified
    again (the identification stood in for by a cheap one) with a warning naming it, and the
    intact entry written in its place is used on the next run without identifying."""
    from types import SimpleNamespace

    from feeddrive.simulation.fast import cache as fast_cache

    calls = []

    def identify_pose(machine, pose, model):
        calls.append(pose)
        arr = {k: np.full((2, 2), float(len(calls))) for k in fast_cache.POSE_FIELDS}
        return SimpleNamespace(**arr, rigid_y=np.zeros(2), rigid_a=np.zeros(2), cond_V=1.0,
                               outputs=("y",), inputs=("u",), names=("q",))

    monkeypatch.setattr("feeddrive.simulation.fast.identify.identify_pose", identify_pose)
    grid = (0.0, 0.05)
    first, _ = fast_cache.identify_grid(ref, "rigid", grid, 0.3)
    path = fast_cache.identification_file(ref, "rigid", grid, 0.3)
    assert len(calls) == 2 and path.is_file()
    path.write_bytes(path.read_bytes()[:200])            # a write cut short
    with pytest.warns(CacheWarning, match=path.name):
        again, _ = fast_cache.identify_grid(ref, "rigid", grid, 0.3)
    assert len(calls) == 4
    third, _ = fast_cache.identify_grid(ref, "rigid", grid, 0.3)
    assert len(calls) == 4 and np.array_equal(third["M"], again["M"])


def test_validity_entry_of_the_fast_engine_damaged_is_absent_with_a_warning(tmp_path, monkeypatch):
    from feeddrive._util.cache import read_cache_json, write_cache_json

    monkeypatch.setenv("FEEDDRIVE_CACHE", str(tmp_path))
    path = tmp_path / "fast_engine" / "validity-89ab.json"
    write_cache_json(path, {"max_cell_error": 0.01}, "89ab")
    path.write_text(path.read_text().replace("0.01", "0.0001"))
    with pytest.warns(CacheWarning, match="validity-89ab.json"):
        assert read_cache_json(path, "89ab") is None


def test_leftovers_of_killed_writes_are_removed_and_live_ones_kept(tmp_path, monkeypatch):
    """kill -9 during a write left ``.tmp`` files (29 MB) and solver captures that nothing removed."""
    import subprocess
    import sys

    from feeddrive._util import cache as cache_mod

    monkeypatch.setenv("FEEDDRIVE_CACHE", str(tmp_path))
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()
    folder = tmp_path / "fast_engine"
    folder.mkdir(parents=True)
    killed = folder / f".ident-x.npz.{dead}.abc123.tmp"
    killed.write_bytes(b"\0" * 1000)
    live = folder / f".ident-y.npz.{os.getpid()}.def456.tmp"
    live.write_bytes(b"\0")
    logs = tmp_path / "logs"
    logs.mkdir()
    capture = logs / f"solver-{dead}.txt"
    capture.write_text("")
    monkeypatch.setattr(cache_mod, "_cleaned", set())
    cache_mod.cache_dir("fast_engine")
    cache_mod.cache_dir("logs")
    assert not killed.exists() and live.exists() and not capture.exists()


def test_unwritable_cache_is_a_warning_not_a_failure(tmp_path, monkeypatch, ref):
    """A cache that cannot be written (read-only, full) once failed the run after all the work."""
    from feeddrive._util import cache as cache_mod

    blocker = tmp_path / "a_file"
    blocker.write_text("")                                # a cache below a file cannot be created, even by root
    monkeypatch.setenv("FEEDDRIVE_CACHE", str(blocker / "cache"))
    monkeypatch.setattr(cache_mod, "_warned_unwritable", set())
    with pytest.warns(CacheWarning, match="cannot be written") as seen:
        res = study_of(ref, "value_metric", {"value": 3.0}).run(executor="serial", progress=False)
    assert len({str(w.message) for w in seen}) == 1, [str(w.message) for w in seen]   # one warning, not one per case
    assert [r["x"] for r in res.table.rows] == [3.0, 3.0] and res.info.n_failed == 0


@pytest.mark.parametrize("kind", ["folder", "link to /dev/zero", "fifo", "empty"])
@pytest.mark.parametrize("ext", [".json", ".npz"])
def test_a_cache_entry_that_is_no_regular_file_is_skipped_and_replaced(tmp_path, monkeypatch, kind, ext):
    """A link to ``/dev/zero`` or a FIFO in place of a cache entry would have filled the memory or
    hung the read; a folder or an empty file in its place: each reads as absent with a warning
    naming it, and (but for the folder) the next write replaces it with a real entry."""
    from feeddrive._util.cache import read_cache_arrays, read_cache_json, write_cache_arrays, write_cache_json

    monkeypatch.setenv("FEEDDRIVE_CACHE", str(tmp_path))
    path = tmp_path / "modal" / f"entry{ext}"
    path.parent.mkdir()
    if kind == "folder":
        path.mkdir()
    elif kind == "fifo":
        os.mkfifo(path)
    elif kind == "empty":
        path.write_bytes(b"")
    else:
        path.symlink_to("/dev/zero")
    read, write, data = ((read_cache_json, write_cache_json, {"a": 1}) if ext == ".json"
                         else (read_cache_arrays, write_cache_arrays, {"a": np.ones(3)}))
    with pytest.warns(CacheWarning, match=f"entry{ext}"):
        assert read(path, "k") is None
    if kind == "folder":
        return
    write(path, data, "k")
    assert path.is_file() and not path.is_symlink()
    got = read(path, "k")
    assert got == data if ext == ".json" else np.array_equal(got["a"], data["a"])
