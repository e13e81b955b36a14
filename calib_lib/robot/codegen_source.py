"""The Python source of a vectorised NumPy function computing SymPy expressions.

``function_source`` is the generation half of ``calib_lib.robot.codegen``
(which caches and loads the result without SymPy): the common subexpressions
are shared (``sympy.cse``) and every operation is an elementwise NumPy call.
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp
from sympy.printing.numpy import NumPyPrinter


class _Printer(NumPyPrinter):
    """NumPy printer that writes floats with full double precision."""

    def _print_Float(self, expr):
        return repr(float(expr))


def function_source(name: str, inputs: Sequence[tuple[str, Sequence[str]]], exprs) -> str:
    """Python source of ``name(*arrays) -> list of arrays`` computing exprs.

    inputs: (argument name, symbol names) pairs: argument k's last axis holds the
    values of its symbols, in order.
    """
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
