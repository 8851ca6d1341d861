"""Hostile and damaged inputs: cache files, result values, metric names, permissions, FE files,
sleeping and dying study cases. Each test states the defect class it guards against."""
from __future__ import annotations

import copy
import json
import os
import pickle
from pathlib import Path

import numpy as np
import pytest

from feeddrive.cache import CacheWarning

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
    bundle = json.loads(pristine)
    if variant == "source-text":  # the format of older versions: Python text to be exec'ed
        bundle["rhs_source"] = f"def rhs(*a):\n    {_payload(marker)}\n    return ()\n"
        del bundle["rhs_program"]
        text = json.dumps(bundle)
    elif variant == "program-code":
        bundle["mass_program"]["outputs"][0] = _payload(marker)
        text = json.dumps(bundle)
    else:
        text = pristine.replace('"backend": "math"', '"backend": "math", "x": NaN', 1)
    path.write_text(text)
    try:
        with pytest.warns(CacheWarning, match=str(path.name)):
            model = YAModel(**YA, cache=CodeCache(folder))
        assert not marker.exists()
        np.testing.assert_array_equal(_ya_evaluate(model), reference)
        assert json.loads(path.read_text())["rhs_program"]["name"] == "rhs"  # overwritten with data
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
        arrays["reduced_postProcessingModes"] = payload
        arrays["info"] = np.array(str(arrays["info"]).replace('"format": 3', '"format": 2'))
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
