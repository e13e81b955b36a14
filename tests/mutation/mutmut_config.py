"""mutmut 2's hook for ``make mutate``: each mutant is tested by the tests that run its line.

``run.py`` sets ``MUTATION_LINES`` (the map of ``lines.py``) and
``MUTATION_RUNNER`` (the test command without tests). A line that none of the
module's tests runs while testing (code run at import: constants, defaults of
class fields) keeps mutmut's default command: all the module's tests.
"""

import json
import os
import shlex

_TESTS_BY_LINE = json.loads(open(os.environ["MUTATION_LINES"]).read())


def pre_mutation(context):
    tests = _TESTS_BY_LINE.get(context.filename, {}).get(str(context.current_line_index + 1))
    if tests:
        runner = os.environ["MUTATION_RUNNER"]
        context.config.test_command = runner + " " + " ".join(shlex.quote(t) for t in tests)
