"""The symbolic definition of the lumped Y/A model (paper Fig. 4, docs/lumped_model.md) and the
products derived from it once and cached on disk: equations of motion, flat parametrisation and
dynamics code (:func:`derive_bundle`), relative degree and decoupling matrix
(:func:`derive_analysis`), each keyed on the model's symbolic definition (:func:`cached`)."""
from __future__ import annotations

import sympy as sp

from .analysis import relative_degree
from .._util.build_lock import exclusive_entry
from .codegen import CodeCache, InvalidProgram, generate_program
from .flat import flat_parametrisation
from .lagrange import LagrangeModel, affine_system, equations_of_motion

__all__ = ["ya_lagrange_model", "derive_bundle", "derive_analysis", "cached", "REQUIRED_PARAMETERS",
           "OPTIONAL_PARAMETERS", "PARAMETER_ORDER"]


#: Keywords of :class:`~.ya_model.YAModel` that must be given (finite, > 0 but for ``_MAY_BE_ZERO``), SI units.
REQUIRED_PARAMETERS = ("J_MY", "p", "c_N", "m_Y", "m_L", "J_L", "e", "i_G", "c_G", "J_MA")


#: Optional keywords (finite, >= 0) and their defaults.
OPTIONAL_PARAMETERS = {"d_MY": 0.0, "d_y": 0.0, "d_MA": 0.0, "d_L": 0.0, "d_N": 0.0, "d_G": 0.0,
                       "g": 9.81}


#: the order of the parameters in the generated code
PARAMETER_ORDER = REQUIRED_PARAMETERS + tuple(OPTIONAL_PARAMETERS)


def ya_lagrange_model(screw_damped: bool = True, gear_damped: bool = True) -> LagrangeModel:
    """Symbolic definition of the Y/A model (module docstring).

    Parameters
    ----------
    screw_damped, gear_damped : bool
        Keep the coupling dampers ``d_N`` / ``d_G`` in ``R``; with ``False`` they are removed
        structurally (relative degree 4 for that output instead of 3).
    """
    par = {name: sp.Symbol(name, positive=True) for name in PARAMETER_ORDER}
    phi_Y, y, phi_A, phi_L = q = sp.symbols("phi_Y y phi_A phi_L", real=True)
    dphi_Y, dy, dphi_A, dphi_L = dq = sp.symbols("dphi_Y dy dphi_A dphi_L", real=True)
    M_Y, M_A = u = sp.symbols("M_Y M_A", real=True)
    J_MY, p, c_N, m_Y, m_L, J_L, e, i_G, c_G, J_MA = (par[n] for n in REQUIRED_PARAMETERS)
    d_MY, d_y, d_MA, d_L, d_N, d_G, g = (par[n] for n in OPTIONAL_PARAMETERS)
    k = p / (2 * sp.pi)
    d_N = d_N if screw_damped else 0
    d_G = d_G if gear_damped else 0
    T = (J_MY * dphi_Y ** 2 + m_Y * dy ** 2 + J_MA * dphi_A ** 2 + J_L * dphi_L ** 2
         + m_L * (dy ** 2 + 2 * e * sp.cos(phi_L) * dy * dphi_L + e ** 2 * dphi_L ** 2)) / 2
    V = ((m_Y + m_L) * g * y + m_L * g * e * sp.sin(phi_L)
         + c_N * (k * phi_Y - y) ** 2 / 2 + c_G * (phi_A / i_G - phi_L) ** 2 / 2)
    R = ((d_MY * dphi_Y ** 2 + d_y * dy ** 2 + d_MA * dphi_A ** 2 + d_L * dphi_L ** 2) / 2
         + d_N * (k * dphi_Y - dy) ** 2 / 2 + d_G * (dphi_A / i_G - dphi_L) ** 2 / 2)
    return LagrangeModel(q, dq, T, V, R, (M_Y, 0, M_A, 0), u,
                         tuple(par[n] for n in PARAMETER_ORDER))


def derive_bundle(screw_damped: bool, gear_damped: bool) -> dict:
    """Derive equations of motion, flat parametrisation and dynamics code (slow, cached)."""
    model = ya_lagrange_model(screw_damped, gear_damped)
    eom = equations_of_motion(model)
    system = affine_system(eom)
    y, phi_L = model.coordinates[1], model.coordinates[3]
    flat = flat_parametrisation(eom, [y, phi_L], order=4)
    u = sp.Matrix(system.inputs)
    rhs = system.drift + system.input_fields * u
    par = list(model.parameters)
    return {
        "flat": flat.to_bundle(),
        "rhs_program": generate_program("rhs", list(system.state) + list(u) + par, list(rhs),
                                        backend="math"),
        "mass_program": generate_program("mass", list(model.coordinates) + par,
                                         list(eom.mass_matrix)),
    }


def derive_analysis(screw_damped: bool, gear_damped: bool) -> dict:
    """Relative degree, decoupling matrix ``D(x)`` and ``b(x)`` of paper eq. 6 (slow, cached)."""
    model = ya_lagrange_model(screw_damped, gear_damped)
    system = affine_system(equations_of_motion(model))
    y, phi_L = model.coordinates[1], model.coordinates[3]
    rd = relative_degree(system, [y, phi_L])
    args = list(system.state) + list(model.parameters)
    return {
        "relative_degree": list(rd.degrees),
        "regular": bool(rd.regular),
        "decoupling_program": generate_program("decoupling", args, list(rd.decoupling_matrix)),
        "b_program": generate_program("b", args, list(rd.b)),
    }


def cached(product: str, screw_damped: bool, gear_damped: bool, cache: CodeCache, derive, build):
    """``build(bundle)`` of the ``product`` bundle of a model variant, from ``cache`` or derived.

    The key hashes the model's symbolic definition (with sympy, feeddrive and code-generator
    versions, see :meth:`CodeCache.key`). The bundle is data (expression programs); one that
    ``build`` refuses (:class:`~feeddrive.flatness.codegen.InvalidProgram`, a missing field) is
    reported, derived again and overwritten.

    The built products are kept per process (:mod:`feeddrive._util.reuse`, store ``"lumped
    derivation"``, keyed on the cache entry's path, modification time and size): every
    :class:`~feeddrive.flatness.YAModel` after the first of a variant takes them from there, and
    an entry changed on disk is read again.
    """
    from .._util.reuse import reuse_store

    key = reuse_store("lumped definition", size=16).get(
        (product, bool(screw_damped), bool(gear_damped)),
        lambda: cache.key({"product": product, "model": ya_lagrange_model(screw_damped, gear_damped).definition(),
                           "outputs": ["y", "phi_L"]}))
    path = cache.path(key)
    try:
        st = path.stat()
        stamp = (st.st_mtime_ns, st.st_size)
    except OSError:
        stamp = None
    return reuse_store("lumped derivation", size=16).get(
        (str(path), stamp), lambda: _load_or_derive(key, product, screw_damped, gear_damped, cache, derive, build))


def _load_or_derive(key: str, product: str, screw_damped: bool, gear_damped: bool, cache: CodeCache, derive, build):
    # a second process that misses the same bundle waits for this one's derivation
    with exclusive_entry(cache.path(key), lambda: cache.load(key)) as bundle:
        if bundle is not None:
            try:
                return build(bundle)
            except (InvalidProgram, KeyError, TypeError) as exc:
                cache.reject(key, f"not a {product} bundle ({type(exc).__name__}: {exc})")
        bundle = derive(screw_damped, gear_damped)
        cache.store(key, bundle)
    return build(bundle)
