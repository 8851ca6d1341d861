"""Cache of the generated code: cold start derives and stores, warm start loads only."""
import json

import numpy as np
import pytest
import sympy as sp

from feeddrive._util.cache import CacheWarning
from feeddrive.flatness import YAModel, rest_to_rest, ya_model
from feeddrive.flatness.codegen import CodeCache, compile_function, generate_source

REFERENCE = dict(J_MY=0.024, p=0.02, c_N=8e8, m_Y=1200.0, m_L=1800.0, J_L=250.0, e=0.04,
                 i_G=120.0, c_G=5e7, J_MA=0.016, d_y=3000.0, d_L=300.0)


def evaluate(model):
    t = np.linspace(0, 0.3, 301)
    ff = model.feedforward(t, rest_to_rest(4, t, 0.0, 0.3, 0.0, 0.1),
                           rest_to_rest(4, t, 0.0, 0.3, 0.0, 1.0))
    return np.concatenate([ff["M_Y"], ff["M_A"], ff["phi_Y"]])


def test_warm_start_does_not_derive(tmp_path, monkeypatch):
    cache = CodeCache(tmp_path)
    calls = []
    derive = ya_model.derive_bundle
    monkeypatch.setattr(ya_model, "derive_bundle", lambda *a: calls.append(a) or derive(*a))
    cold = evaluate(YAModel(**REFERENCE, cache=cache))
    assert len(calls) == 1
    files = list(tmp_path.glob("*.json"))
    assert len(files) == 1
    stored = json.loads(files[0].read_text())["data"]   # a sealed entry (key, digest, data)
    assert stored["rhs_program"]["name"] == "rhs"      # expression data, neither source nor pickle
    assert not any("def " in line for line in files[0].read_text().splitlines())

    def refuse(*args):
        raise AssertionError("derivation must not run on a warm start")

    monkeypatch.setattr(ya_model, "derive_bundle", refuse)
    warm = evaluate(YAModel(**REFERENCE, cache=cache))
    np.testing.assert_array_equal(cold, warm)          # same source -> bit-identical results


def test_corrupt_cache_is_rederived(tmp_path, monkeypatch):
    cache = CodeCache(tmp_path)
    reference = evaluate(YAModel(**REFERENCE, cache=cache))
    (path,) = tmp_path.glob("*.json")
    path.write_text("{ truncated")
    calls = []
    derive = ya_model.derive_bundle
    monkeypatch.setattr(ya_model, "derive_bundle", lambda *a: calls.append(a) or derive(*a))
    with pytest.warns(CacheWarning, match="not valid JSON"):
        again = evaluate(YAModel(**REFERENCE, cache=cache))
    np.testing.assert_array_equal(again, reference)
    assert len(calls) == 1 and json.loads(path.read_text())["key"] == path.stem


def test_key_depends_on_definition_and_versions(monkeypatch):
    undamped = ya_model.ya_lagrange_model(False, False).definition()
    damped = ya_model.ya_lagrange_model(True, True).definition()
    assert CodeCache.key(undamped) != CodeCache.key(damped)
    assert CodeCache.key(undamped) == CodeCache.key(ya_model.ya_lagrange_model(False, False).definition())
    before = CodeCache.key(undamped)
    monkeypatch.setattr(sp, "__version__", sp.__version__ + ".post-test")
    assert CodeCache.key(undamped) != before


def test_default_cache_folder_follows_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("FEEDDRIVE_CACHE", str(tmp_path))
    YAModel(**REFERENCE)
    assert list((tmp_path / "flatness").glob("*.json"))


def test_generated_source_numpy_and_math_backends():
    x, a = sp.symbols("x a")
    exprs = [sp.sin(x) * a + sp.sin(x) ** 2, a]
    f_np = compile_function(generate_source("f", [x, a], exprs), "f")
    f_m = compile_function(generate_source("f", [x, a], exprs, backend="math"), "f")
    xs = np.linspace(0, 1, 5)
    np.testing.assert_allclose(f_np(xs, 2.0)[0], 2 * np.sin(xs) + np.sin(xs) ** 2, rtol=1e-15)
    assert f_m(0.3, 2.0)[0] == pytest.approx(2 * np.sin(0.3) + np.sin(0.3) ** 2, rel=1e-15)
    with pytest.raises(ValueError, match="backend"):
        generate_source("f", [x], [x], backend="c")
