"""mutmut 2's hook for ``make mutate``: each mutant is tested by the tests that run its line.

``run.py`` sets ``MUTATION_LINES`` (the map of ``lines.py``) and
``MUTATION_RUNNER`` (the test command without tests). A line that the tracer
did not see on its own (the continuation of a statement) takes the tests of
the innermost statement around it. A line inside a function that no test
runs cannot change any test's outcome: its mutant is recorded as surviving
without running the tests. A line of a class body (a dataclass field or
option acts through generated methods the tracer does not see) keeps mutmut's
default command, all the module's tests. A module constant is tested by the
tests that run the module's lines that use its name; a line with none of
these keeps the default command too. A use of the name in another module is
not seen: a mutant that survives is checked by hand (``survivors.md``).
With ``MUTATION_SAMPLE`` = f < 1, a fixed random fraction f of the mutants is
tested (chosen by a hash of file, line and mutation, uniform in [0, 1), so
every run draws the same ones) and the others are skipped; ``a:b`` tests the
mutants whose hash lies in [a, b), so that copies of the project can share a
sample (``score.py`` merges their caches).
"""

import ast
import hashlib
import json
import os
import re
import shlex
import sys
from functools import cache

_TESTS_BY_LINE = json.loads(open(os.environ["MUTATION_LINES"]).read())
_SAMPLE = [float(v) for v in os.environ.get("MUTATION_SAMPLE", "1").split(":")]
_SAMPLE_FROM, _SAMPLE_TO = _SAMPLE if len(_SAMPLE) == 2 else (0.0, _SAMPLE[0])
_SURVIVES = shlex.join([sys.executable, "-c", "pass"])  # no test runs the line
_ASSIGNED = re.compile(r"^\s*([A-Za-z_]\w*)\s*(?::[^=]+)?=(?!=)")


def pre_mutation(context):
    if not in_sample(context.filename, context.current_line_index, context.mutation_id.index):
        context.skip = True
        return
    tests = tests_for(context.filename, context.current_line_index + 1)
    if tests == ("",):
        context.config.test_command = _SURVIVES
    elif tests:
        runner = os.environ["MUTATION_RUNNER"]
        context.config.test_command = runner + " " + " ".join(shlex.quote(t) for t in tests)


def in_sample(filename: str, line_index: int, index: int) -> bool:
    """Whether a mutant is in the fixed sample of ``MUTATION_SAMPLE``."""
    digest = hashlib.sha256(f"{filename}:{line_index}:{index}".encode()).digest()
    return _SAMPLE_FROM <= int.from_bytes(digest[:8], "big") / 2**64 < _SAMPLE_TO


@cache
def tests_for(filename: str, line: int) -> tuple[str, ...]:
    """The tests of a mutant on ``line`` of ``filename``: ("",) when none can see it,
    () when all the module's tests should run."""
    by_line = _TESTS_BY_LINE.get(filename, {})
    first, last, scope = _statements(filename).get(line, (line, line, "module"))
    found = dict.fromkeys(t for n in range(first, last + 1) for t in by_line.get(str(n), ()))
    if found:
        return tuple(found)
    if scope == "function":
        return ("",)
    if scope == "class":
        return ()
    source = _source(filename)
    assigned = _ASSIGNED.match(source[line - 1])
    if assigned is None:
        return ()
    name = re.compile(rf"\b{re.escape(assigned.group(1))}\b")
    for number, text in enumerate(source, start=1):
        if number != line and name.search(text.split("#")[0]):
            found.update(dict.fromkeys(by_line.get(str(number), ())))
    return tuple(found)


@cache
def _statements(filename: str) -> dict[int, tuple[int, int, str]]:
    """{line: (first, last) line of the innermost simple statement around it, and its
    scope: "function", "class" (a class body outside its methods) or "module"};
    compound statements count only their header (a def: its signature)."""
    found: dict[int, tuple[int, int, str]] = {}

    def visit(node, scope: str) -> None:
        for child in ast.iter_child_nodes(node):
            inner = scope
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                inner = "function"
            elif isinstance(child, ast.ClassDef) and scope != "function":
                inner = "class"
            if isinstance(child, ast.stmt):
                bodies = [v for v in vars(child).values() if isinstance(v, list)
                          and v and isinstance(v[0], ast.stmt)]  # fmt: skip
                last = max(child.lineno, bodies[0][0].lineno - 1) if bodies else child.end_lineno
                for line in range(child.lineno, last + 1):
                    found[line] = (child.lineno, last, scope)
            visit(child, inner)

    visit(ast.parse("\n".join(_source(filename))), "module")
    return found


@cache
def _source(filename: str) -> list[str]:
    """The module as it was before the first mutant (pre_mutation runs before mutmut writes)."""
    with open(filename) as f:
        return f.read().splitlines()
