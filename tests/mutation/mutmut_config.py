"""mutmut 2's hook for ``make mutate``: each mutant is tested by the tests that run its line.

``run.py`` sets ``MUTATION_LINES`` (the map of ``lines.py``) and
``MUTATION_RUNNER`` (the test command without tests). A line run only at
import (a module constant, a field of a dataclass) is tested by the tests that
run the module's lines that use its name; a line with neither keeps mutmut's
default command, all the module's tests. A use of the name in another module
is not seen: a mutant that survives is checked by hand (``survivors.md``).
With ``MUTATION_SAMPLE`` = f < 1, a fixed random fraction f of the mutants is
tested (chosen by a hash of file, line and mutation, so every run draws the
same ones) and the others are skipped.
"""

import hashlib
import json
import os
import re
import shlex
from functools import cache

_TESTS_BY_LINE = json.loads(open(os.environ["MUTATION_LINES"]).read())
_SAMPLE = float(os.environ.get("MUTATION_SAMPLE", "1"))
_ASSIGNED = re.compile(r"^\s*([A-Za-z_]\w*)\s*(?::[^=]+)?=(?!=)")


def pre_mutation(context):
    if not in_sample(context.filename, context.current_line_index, context.mutation_id.index):
        context.skip = True
        return
    tests = tests_for(context.filename, context.current_line_index + 1)
    if tests:
        runner = os.environ["MUTATION_RUNNER"]
        context.config.test_command = runner + " " + " ".join(shlex.quote(t) for t in tests)


def in_sample(filename: str, line_index: int, index: int) -> bool:
    """Whether a mutant is in the fixed sample of ``MUTATION_SAMPLE``."""
    digest = hashlib.sha256(f"{filename}:{line_index}:{index}".encode()).digest()
    return int.from_bytes(digest[:8], "big") / 2**64 < _SAMPLE


@cache
def tests_for(filename: str, line: int) -> tuple[str, ...]:
    """The tests that run ``line`` of ``filename``, or those that use the name it assigns."""
    by_line = _TESTS_BY_LINE.get(filename, {})
    if str(line) in by_line:
        return tuple(by_line[str(line)])
    source = _source(filename)
    assigned = _ASSIGNED.match(source[line - 1])
    if assigned is None:
        return ()
    name = re.compile(rf"\b{re.escape(assigned.group(1))}\b")
    found: dict[str, None] = {}
    for number, text in enumerate(source, start=1):
        if number != line and name.search(text.split("#")[0]):
            found.update(dict.fromkeys(by_line.get(str(number), ())))
    return tuple(found)


@cache
def _source(filename: str) -> list[str]:
    """The module as it was before the first mutant (pre_mutation runs before mutmut writes)."""
    with open(filename) as f:
        return f.read().splitlines()
