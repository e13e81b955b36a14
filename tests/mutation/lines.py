"""pytest plugin for ``make mutate``: which tests run which lines of a module.

Enabled by two environment variables: ``MUTATION_TRACE``, the path of the
module (a file or a folder), and ``MUTATION_LINES``, the JSON file written at
the end of the session: {file relative to the working folder: {line: [test ids]}}.
A line run only at import (module constants, class bodies) is run by no test
here; ``mutmut_config.py`` gives such lines every test.
"""

import json
import os
import sys
import threading
from pathlib import Path

import pytest


class LineRecorder:
    """Lines of the target files executed while each test runs (setup to teardown)."""

    def __init__(self, target: Path):
        self.target = str(target.resolve())
        self.tests_by_line: dict[tuple[str, int], list[str]] = {}
        self.hits: set[tuple[str, int]] = set()

    def _on_call(self, frame, event, arg):
        if not frame.f_code.co_filename.startswith(self.target):
            return None
        self.hits.add((frame.f_code.co_filename, frame.f_lineno))
        return self._on_line

    def _on_line(self, frame, event, arg):
        if event == "line":
            self.hits.add((frame.f_code.co_filename, frame.f_lineno))
        return self._on_line

    @pytest.hookimpl(hookwrapper=True)
    def pytest_runtest_protocol(self, item, nextitem):
        self.hits = set()
        threading.settrace(self._on_call)
        sys.settrace(self._on_call)
        yield
        sys.settrace(None)
        threading.settrace(None)
        for hit in self.hits:
            self.tests_by_line.setdefault(hit, []).append(item.nodeid)

    def write(self, path: Path) -> None:
        found: dict[str, dict[str, list[str]]] = {}
        for (filename, line), tests in sorted(self.tests_by_line.items()):
            name = os.path.relpath(filename)
            found.setdefault(name, {})[str(line)] = tests
        path.write_text(json.dumps(found, indent=0))


def pytest_configure(config):
    if os.environ.get("MUTATION_TRACE"):
        config.pluginmanager.register(
            LineRecorder(Path(os.environ["MUTATION_TRACE"])), "line-recorder"
        )


def pytest_unconfigure(config):
    recorder = config.pluginmanager.get_plugin("line-recorder")
    if recorder is not None:
        recorder.write(Path(os.environ["MUTATION_LINES"]))
