"""Code generation for derived expressions, and its on-disk cache.

Expressions are turned into an *expression program*: plain JSON data (argument names, common
subexpressions eliminated by sympy, each expression a tree of numbers, names and operators from a
fixed vocabulary), made by :func:`generate_program`. :func:`compile_program` checks a program
against that vocabulary and only then prints it as Python source with the package's own printer
and compiles it: every operator, function and constant in the compiled code comes from this
module, a name can only be an argument or an earlier subexpression, a number only a number.

The cache stores programs, never source text or pickles: :class:`CodeCache` keeps one sealed JSON
entry per key in ``feeddrive._util.cache.cache_dir("flatness")`` (its key and the digest of its
content, checked on read: :func:`feeddrive._util.cache.read_cache_json`), written atomically. An
entry whose digest does not match (a changed byte that still parses), sealed for another key, or
that is not such a program (damaged, or written by someone else) is derived again (with a
:class:`~feeddrive._util.cache.CacheWarning`), never executed.
"""
from __future__ import annotations

import importlib.metadata
import keyword
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import sympy as sp

from .._util.cache import cache_dir, read_cache_json, reject_entry, stable_hash, write_cache_json

__all__ = ["generate_program", "compile_program", "render_source", "generate_source",
           "compile_function", "InvalidProgram", "CodeCache", "CODEGEN_VERSION", "PROGRAM_FORMAT",
           "package_version"]

#: Bumped whenever the generated code's conventions change (invalidates caches).
CODEGEN_VERSION = 3

#: Format tag of an expression program (see :func:`generate_program`).
PROGRAM_FORMAT = "feeddrive-expression-program-1"

#: Functions a program may call, per backend: program name -> qualified name in the compiled code.
_FUNCTIONS = {
    "numpy": {"sin": "numpy.sin", "cos": "numpy.cos", "tan": "numpy.tan", "asin": "numpy.arcsin",
              "acos": "numpy.arccos", "atan": "numpy.arctan", "sinh": "numpy.sinh",
              "cosh": "numpy.cosh", "tanh": "numpy.tanh", "exp": "numpy.exp", "log": "numpy.log",
              "sqrt": "numpy.sqrt", "abs": "numpy.abs"},
    "math": {"sin": "math.sin", "cos": "math.cos", "tan": "math.tan", "asin": "math.asin",
             "acos": "math.acos", "atan": "math.atan", "sinh": "math.sinh", "cosh": "math.cosh",
             "tanh": "math.tanh", "exp": "math.exp", "log": "math.log", "sqrt": "math.sqrt",
             "abs": "math.fabs"},
}
_CONSTANTS = {"numpy": {"pi": "numpy.pi", "E": "numpy.e"}, "math": {"pi": "math.pi", "E": "math.e"}}
_SYMPY_FUNCTIONS = {sp.sin: "sin", sp.cos: "cos", sp.tan: "tan", sp.asin: "asin", sp.acos: "acos",
                    sp.atan: "atan", sp.sinh: "sinh", sp.cosh: "cosh", sp.tanh: "tanh",
                    sp.exp: "exp", sp.log: "log", sp.Abs: "abs"}
_RESERVED = {"numpy", "math"}
_MAX_DEPTH = 120            # nesting of one expression tree (the Python parser allows ~200 brackets)
_MAX_INT = 2 ** 63          # integer literals
_MAX_LITERAL_EXPONENT = 64  # x ** n with a literal integer n


class InvalidProgram(ValueError):
    """An expression program does not follow the format of :func:`generate_program`."""


def package_version() -> str:
    """Installed feeddrive version (``"unknown"`` if not installed)."""
    try:
        return importlib.metadata.version("feeddrive")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def _tree(expr):
    """JSON tree of a sympy expression (see :func:`generate_program`)."""
    if expr.is_Symbol:
        return str(expr)
    if expr.is_Integer:
        return int(expr)
    if expr.is_Rational:
        return ["/", int(expr.p), int(expr.q)]
    if expr.is_Float:
        return float(expr)
    if expr is sp.pi:
        return ["pi"]
    if expr is sp.E:
        return ["E"]
    if expr.is_Add:
        return ["+", *(_tree(a) for a in expr.args)]
    if expr.is_Mul:
        return ["*", *(_tree(a) for a in expr.args)]
    if expr.is_Pow:
        return ["**", _tree(expr.base), _tree(expr.exp)]
    name = _SYMPY_FUNCTIONS.get(type(expr))
    if name is not None and len(expr.args) == 1:
        return [name, _tree(expr.args[0])]
    raise NotImplementedError(f"no expression-program form for {type(expr).__name__} ({expr})")


def generate_program(name: str, arguments, expressions, backend: str = "numpy") -> dict:
    """Expression program of ``def name(*arguments): return (expressions...)``: JSON data.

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

    Returns
    -------
    dict
        ``{"format", "name", "backend", "arguments", "assignments": [[name, tree], ...],
        "outputs": [tree, ...]}``; a tree is a number (int or float), a name (str), or a list
        ``[operator, operand...]`` with the operators ``+``, ``*``, ``**``, ``/`` (a rational:
        two integers), ``pi``, ``E`` and the functions of the backend (``sin``, ``cos``...).
    """
    if backend not in _FUNCTIONS:
        raise ValueError(f"backend must be 'numpy' or 'math', got {backend!r}")
    names = [str(a) for a in arguments]
    replacements, reduced = sp.cse([sp.sympify(e) for e in expressions],
                                   symbols=sp.numbered_symbols("_c"), optimizations="basic")
    program = {"format": PROGRAM_FORMAT, "name": name, "backend": backend, "arguments": names,
               "assignments": [[str(sym), _tree(expr)] for sym, expr in replacements],
               "outputs": [_tree(e) for e in reduced]}
    render_source(program)  # a derivation that gives an invalid program fails here, not later
    return program


def _identifier(value, what: str) -> str:
    if not isinstance(value, str) or not value.isidentifier() or keyword.iskeyword(value) \
            or value in _RESERVED or value.startswith("__"):
        raise InvalidProgram(f"{what} must be a plain Python identifier, got {value!r}")
    return value


def _render(node, names: set, backend: str, depth: int = 0) -> str:
    if depth > _MAX_DEPTH:
        raise InvalidProgram(f"expression nested deeper than {_MAX_DEPTH} levels")
    if isinstance(node, bool):
        raise InvalidProgram(f"a boolean is not an expression: {node!r}")
    if isinstance(node, int):
        if abs(node) >= _MAX_INT:
            raise InvalidProgram(f"integer literal out of range: {node}")
        return f"({node})" if node < 0 else str(node)
    if isinstance(node, float):
        if not math.isfinite(node):
            raise InvalidProgram(f"number literal must be finite, got {node!r}")
        return f"({node!r})" if node < 0 else repr(node)
    if isinstance(node, str):
        if node not in names:
            raise InvalidProgram(f"name {node!r} is neither an argument nor an earlier subexpression")
        return node
    if not isinstance(node, list) or not node or not isinstance(node[0], str):
        raise InvalidProgram(f"expected a number, a name or [operator, operand...], got {node!r:.80}")
    op, args = node[0], node[1:]
    if op == "/":
        if len(args) != 2 or not all(isinstance(a, int) and not isinstance(a, bool)
                                      and abs(a) < _MAX_INT for a in args) or args[1] == 0:
            raise InvalidProgram(f"a rational is [\"/\", p, q] with integers p, q != 0, got {node!r:.80}")
        return f"({args[0]}/{args[1]})"
    if op in _CONSTANTS[backend]:
        if args:
            raise InvalidProgram(f"constant {op!r} takes no operands")
        return _CONSTANTS[backend][op]
    sub = [_render(a, names, backend, depth + 1) for a in args]
    if op in ("+", "*"):
        if not sub:
            raise InvalidProgram(f"operator {op!r} needs at least one operand")
        return "(" + (" + " if op == "+" else "*").join(sub) + ")"
    if op == "**":
        if len(sub) != 2:
            raise InvalidProgram(f"operator '**' needs two operands, got {len(sub)}")
        exponent = args[1]
        if isinstance(exponent, int) and abs(exponent) > _MAX_LITERAL_EXPONENT:
            raise InvalidProgram(f"literal exponent out of range: {exponent}")
        sqrt = _FUNCTIONS[backend]["sqrt"]
        if exponent == ["/", 1, 2]:
            return f"{sqrt}({sub[0]})"
        if exponent == ["/", -1, 2]:
            return f"(1/{sqrt}({sub[0]}))"
        if exponent == -1:
            return f"(1/{sub[0]})"
        return f"({sub[0]}**{sub[1]})"
    if op in _FUNCTIONS[backend]:
        if len(sub) != 1:
            raise InvalidProgram(f"function {op!r} takes one operand, got {len(sub)}")
        return f"{_FUNCTIONS[backend][op]}({sub[0]})"
    raise InvalidProgram(f"unknown operator {op!r}")


def render_source(program) -> str:
    """Python source of a checked expression program; raises :class:`InvalidProgram` otherwise."""
    if not isinstance(program, dict) or program.get("format") != PROGRAM_FORMAT:
        raise InvalidProgram(f"not an expression program (format {PROGRAM_FORMAT!r} expected)")
    backend = program.get("backend")
    if backend not in _FUNCTIONS:
        raise InvalidProgram(f"backend must be 'numpy' or 'math', got {backend!r}")
    name = _identifier(program.get("name"), "function name")
    arguments, assignments, outputs = (program.get(k) for k in ("arguments", "assignments", "outputs"))
    if not (isinstance(arguments, list) and isinstance(assignments, list) and isinstance(outputs, list)):
        raise InvalidProgram("arguments, assignments and outputs must be lists")
    names = set()
    for a in arguments:
        if _identifier(a, "argument name") in names:
            raise InvalidProgram(f"argument {a!r} given twice")
        names.add(a)
    lines = [f"def {name}({', '.join(arguments)}):"]
    for item in assignments:
        if not (isinstance(item, list) and len(item) == 2):
            raise InvalidProgram(f"an assignment is [name, expression], got {item!r:.80}")
        target = _identifier(item[0], "subexpression name")
        if target in names:
            raise InvalidProgram(f"subexpression {target!r} redefines a name")
        lines.append(f"    {target} = {_render(item[1], names, backend)}")
        names.add(target)
    lines.append(f"    return ({''.join(_render(e, names, backend) + ', ' for e in outputs)})")
    return "\n".join(lines) + "\n"


def compile_program(program):
    """The function of an expression program (checked by :func:`render_source`, then compiled).

    The compiled code sees only ``numpy`` and ``math`` (no builtins).
    """
    source = render_source(program)
    namespace = {"__builtins__": {}, "numpy": np, "math": math}
    exec(compile(source, f"<feeddrive.flatness program {program['name']}>", "exec"), namespace)
    return namespace[program["name"]]


def generate_source(name: str, arguments, expressions, backend: str = "numpy") -> str:
    """Python source of :func:`generate_program` (for reading; compile programs, not text)."""
    return render_source(generate_program(name, arguments, expressions, backend))


def compile_function(source: str, name: str):
    """Compile ``source`` made in this process by :func:`generate_source`; return ``name``.

    Never pass text read from a file: cached code is stored as a program
    (:func:`compile_program`).
    """
    namespace = {"numpy": np, "math": math}
    exec(compile(source, f"<feeddrive.flatness generated {name}>", "exec"), namespace)
    return namespace[name]


@dataclass(frozen=True)
class CodeCache:
    """Cache of derived bundles (expression programs and metadata), one JSON file per key.

    Parameters
    ----------
    folder : pathlib.Path, optional
        Defaults to ``feeddrive._util.cache.cache_dir("flatness")``.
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
        """The stored bundle for ``key`` (data only), or ``None`` if absent or unreadable.

        An unreadable file or one stored for another key is reported (``CacheWarning``).
        """
        path = self.path(key)
        bundle = read_cache_json(path, key)
        if bundle is None:
            return None
        if not isinstance(bundle, dict):
            reject_entry(path, f"not a bundle for key {key}")
            return None
        return bundle

    def reject(self, key: str, reason: str) -> None:
        """Report the stored bundle for ``key`` as unusable (it is derived again and overwritten)."""
        reject_entry(self.path(key), reason)

    def store(self, key: str, bundle: dict) -> Path | None:
        """Write ``bundle`` (JSON data) as the sealed entry of ``key`` (atomically, private to the
        user); None when the cache cannot be written (a warning)."""
        return write_cache_json(self.path(key), {**bundle, "key": key}, key)
