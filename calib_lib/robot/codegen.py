"""Vectorised NumPy functions generated from SymPy expressions.

``compile_function`` turns expressions into the source of a Python function
whose inputs are arrays: common subexpressions are shared (``sympy.cse``),
every operation is an elementwise NumPy call over the samples, and evaluating
the result never calls SymPy. Generated sources are cached in memory and on
disk (``config.CACHE_DIR``), keyed by a hash of the expressions, so each
robot structure is generated once.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import Callable, Sequence

import numpy as np
import sympy as sp
from sympy.printing.numpy import NumPyPrinter

from calib_lib import config

CODEGEN_VERSION = "1"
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


def _write_atomic(path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
    with os.fdopen(fd, "w") as handle:
        handle.write(text)
    os.replace(tmp, path)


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
        key: identifies the expressions (a structure description); it is
            hashed together with the code generator's version.
    Returns:
        f(*arrays) -> list of arrays, one per expression, broadcast over the
        leading axes of the inputs (constants stay scalars).
    """
    digest = hashlib.sha256(f"{CODEGEN_VERSION}|{name}|{key}".encode()).hexdigest()[:24]
    if digest in _MEMORY:
        return _MEMORY[digest]
    path = config.CACHE_DIR / "codegen" / f"{name}_{digest}.py"
    try:
        source = path.read_text()
    except OSError:
        source = _source(name, inputs, build_exprs())
        try:
            _write_atomic(path, source)
        except OSError:
            pass  # a read-only cache only costs the regeneration next time
    namespace = _namespace()
    exec(compile(source, str(path), "exec"), namespace)
    _MEMORY[digest] = namespace[name]
    return namespace[name]
