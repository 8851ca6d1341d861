"""Code generation for derived expressions, and its on-disk cache.

Expressions are turned into plain Python source (common subexpressions eliminated, printed by
sympy's ``NumPyPrinter`` or ``PythonCodePrinter``) and compiled with :func:`compile_function`.
The source text - not a pickle - is what the cache stores: :class:`CodeCache` keeps one JSON
file per key in ``feeddrive.cache.cache_dir("flatness")``, written atomically.
"""
from __future__ import annotations

import importlib.metadata
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import sympy as sp
from sympy.printing.numpy import NumPyPrinter
from sympy.printing.pycode import PythonCodePrinter

from ..atomicio import atomic_write_text
from ..cache import cache_dir, stable_hash

__all__ = ["generate_source", "compile_function", "CodeCache", "CODEGEN_VERSION", "package_version"]

#: Bumped whenever the generated code's conventions change (invalidates caches).
CODEGEN_VERSION = 2


def package_version() -> str:
    """Installed feeddrive version (``"unknown"`` if not installed)."""
    try:
        return importlib.metadata.version("feeddrive")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def generate_source(name: str, arguments, expressions, backend: str = "numpy") -> str:
    """Python source of ``def name(*arguments): return (expressions...)``.

    Parameters
    ----------
    name : str
        Function name (a Python identifier).
    arguments : sequence of sympy.Symbol
        Positional arguments, in order; their names must be identifiers.
    expressions : sequence of sympy.Expr
        Returned as a tuple, same order.
    backend : {"numpy", "math"}
        ``"numpy"`` gives vectorised code (``numpy.cos``...), ``"math"`` fast scalar code.
    """
    if backend == "numpy":
        printer = NumPyPrinter({"fully_qualified_modules": True})
    elif backend == "math":
        printer = PythonCodePrinter({"fully_qualified_modules": True})
    else:
        raise ValueError(f"backend must be 'numpy' or 'math', got {backend!r}")
    names = [str(a) for a in arguments]
    for a in names:
        if not a.isidentifier():
            raise ValueError(f"argument name {a!r} is not a Python identifier")
    replacements, reduced = sp.cse([sp.sympify(e) for e in expressions],
                                   symbols=sp.numbered_symbols("_c"), optimizations="basic")
    lines = [f"def {name}({', '.join(names)}):"]
    for sym, expr in replacements:
        lines.append(f"    {sym} = {printer.doprint(expr)}")
    lines.append(f"    return ({''.join(printer.doprint(e) + ', ' for e in reduced)})")
    return "\n".join(lines) + "\n"


def compile_function(source: str, name: str):
    """Compile ``source`` (from :func:`generate_source`) and return the function ``name``."""
    namespace = {"numpy": np, "math": math}
    exec(compile(source, f"<feeddrive.flatness generated {name}>", "exec"), namespace)
    return namespace[name]


@dataclass(frozen=True)
class CodeCache:
    """Cache of generated source bundles, one JSON file per key.

    Parameters
    ----------
    folder : pathlib.Path, optional
        Defaults to ``feeddrive.cache.cache_dir("flatness")``.
    """

    folder: Path | None = None

    def _folder(self) -> Path:
        return Path(self.folder) if self.folder is not None else cache_dir("flatness")

    @staticmethod
    def key(definition) -> str:
        """Key for a JSON-serialisable model ``definition`` plus sympy/package/codegen versions."""
        return stable_hash({"definition": definition, "sympy": sp.__version__,
                            "feeddrive": package_version(), "codegen": CODEGEN_VERSION}, length=24)

    def path(self, key: str) -> Path:
        return self._folder() / f"{key}.json"

    def load(self, key: str) -> dict | None:
        """The stored bundle for ``key``, or ``None`` if absent or unreadable."""
        path = self.path(key)
        try:
            bundle = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        if not isinstance(bundle, dict) or bundle.get("key") != key:
            return None
        return bundle

    def store(self, key: str, bundle: dict) -> Path:
        """Write ``bundle`` (JSON-serialisable) for ``key`` atomically."""
        return atomic_write_text(self.path(key), json.dumps({**bundle, "key": key}, indent=1))
