"""Vectorised NumPy functions generated from SymPy expressions.

``compile_function`` turns expressions into the source of a Python function
whose inputs are arrays: common subexpressions are shared (``sympy.cse``),
every operation is an elementwise NumPy call over the samples, and evaluating
the result never calls SymPy. Generated sources are cached in memory and on
disk (``config.CACHE_DIR``/codegen), so each robot structure is generated once.

The cache key is the function name, the caller's structure key and the
``fingerprint`` of everything that determines the generated source: the
package and SymPy versions and the source code of the derivation and of the
code generation (``DERIVATION_SOURCES``). Any edit of those files, or another
SymPy, gives new keys, so a changed derivation never serves old functions.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Iterable, Sequence
from functools import lru_cache
from pathlib import Path

import numpy as np
import sympy as sp
from sympy.printing.numpy import NumPyPrinter

from calib_lib import __version__, config
from calib_lib.files import write_text

#: modules whose source determines the generated functions: the SymPy derivation,
#: the expressions built from it (kinematics) and this code generator
DERIVATION_SOURCES = tuple(
    Path(__file__).with_name(name) for name in ("symbolic.py", "kinematics.py", "codegen.py")
)
_MEMORY: dict[str, Callable] = {}


class _Printer(NumPyPrinter):
    """NumPy printer that writes floats with full double precision."""

    def _print_Float(self, expr):
        return repr(float(expr))


def _source(name: str, inputs: Sequence[tuple[str, Sequence[sp.Symbol]]], exprs) -> str:
    """Python source of ``name(*arrays) -> list of arrays`` computing exprs."""
    printer = _Printer({"fully_qualified_modules": False, "inline": True})
    lines = [f"def {name}({', '.join(arg for arg, _ in inputs)}):"]
    for arg, symbols in inputs:
        lines.append(f"    {arg} = asarray({arg}, dtype=float)")
        for k, symbol in enumerate(symbols):
            lines.append(f"    {symbol} = {arg}[..., {k}]")
    replacements, reduced = sp.cse(list(exprs), symbols=sp.numbered_symbols("_x"))
    for symbol, expr in replacements:
        lines.append(f"    {symbol} = {printer.doprint(expr)}")
    lines.append(f"    return [{', '.join(printer.doprint(e) for e in reduced)}]")
    return "\n".join(lines) + "\n"


def _namespace() -> dict:
    names = ("sin", "cos", "sqrt", "arctan2", "exp", "log", "tan", "arcsin", "arccos")
    return {"asarray": np.asarray, **{n: getattr(np, n) for n in names}, "pi": np.pi}


def fingerprint(sources: Iterable[Path] = DERIVATION_SOURCES) -> str:
    """Hex SHA-256 of the package and SymPy versions and the given source files."""
    digest = hashlib.sha256(f"calib_lib {__version__}|sympy {sp.__version__}".encode())
    for path in sources:
        digest.update(f"|{Path(path).name}|".encode())
        digest.update(Path(path).read_bytes())
    return digest.hexdigest()


@lru_cache(maxsize=1)
def _current_fingerprint() -> str:
    """``fingerprint()`` of the running code, read once per process."""
    return fingerprint()


def cache_key(name: str, key: str, code_fingerprint: str) -> str:
    """The 24 hex digits naming a generated function's cache entry."""
    return hashlib.sha256(f"{code_fingerprint}|{name}|{key}".encode()).hexdigest()[:24]


def compile_function(
    name: str,
    inputs: Sequence[tuple[str, Sequence[sp.Symbol]]],
    build_exprs: Callable[[], Sequence[sp.Expr]],
    key: str,
) -> Callable:
    """A NumPy function of the given inputs, from expressions built on demand.

    Args:
        name: function name (appears in tracebacks).
        inputs: (argument name, symbols) pairs; argument k is an array whose
            last axis holds the values of its symbols in order.
        build_exprs: returns the expressions; called only when neither cache
            holds the function, since building may be slow.
        key: identifies the expressions among those of the same code (a
            structure description); it is hashed with ``fingerprint()``.
    Returns:
        f(*arrays) -> list of arrays, one per expression, broadcast over the
        leading axes of the inputs (constants stay scalars).
    """
    digest = cache_key(name, key, _current_fingerprint())
    if digest in _MEMORY:
        return _MEMORY[digest]
    path = config.CACHE_DIR / "codegen" / f"{name}_{digest}.py"
    try:
        source = path.read_text()
    except OSError:
        source = _source(name, inputs, build_exprs())
        try:
            write_text(path, source)
        except OSError:
            pass  # a read-only cache only costs the regeneration next time
    namespace = _namespace()
    exec(compile(source, str(path), "exec"), namespace)
    _MEMORY[digest] = namespace[name]
    return namespace[name]
