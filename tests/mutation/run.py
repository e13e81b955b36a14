"""``make mutate`` for one module: mutmut 2, a warm pytest, and the tests that run each line.

Usage: python tests/mutation/run.py MODULE TEST [TEST ...]   (from the project folder)
MUTATION_SAMPLE=f (0 < f <= 1, default 1) tests a fixed random fraction f of the
mutants (``mutmut_config.py``); the others are counted as skipped.

1. record which of the given tests run which lines of MODULE (``lines.py``);
2. start the warm pytest (``server.py``);
3. run mutmut over MODULE: each mutant with the tests that run its line, or
   with all the given tests for a line none of them runs (``mutmut_config.py``);
4. stop the server. Results accumulate in ``.mutmut-cache`` (``mutmut results``,
   ``mutmut show ID``, ``python tests/mutation/score.py``).

mutmut writes each mutant over MODULE and puts the original back after it;
if a run is cut short, MODULE may be left mutated: ``git diff`` shows it and
``git checkout MODULE`` (or MODULE.bak) restores it.
"""

import contextlib
import os
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
PYTEST = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider"]
ENV = {**os.environ, "PYTHONPATH": os.getcwd(), "MPLBACKEND": "Agg"}
HOOKS = f"{os.getcwd()}{os.pathsep}{HERE}"  # the project, then lines.py and mutmut_config.py


def main(module: str, tests: list[str]) -> int:
    work = Path(tempfile.mkdtemp(prefix="calib-mutate-"))
    lines = record_lines(module, tests, work / "lines.json")
    with warm_pytest(work / "pytest.sock") as client:
        runner = shlex.join(client)
        env = {**ENV, "PYTHONPATH": HOOKS, "MUTATION_LINES": str(lines), "MUTATION_RUNNER": runner}
        command = [
            str(Path(sys.executable).with_name("mutmut")), "run", "--paths-to-mutate", module,
            "--tests-dir", "tests", "--no-progress", "--simple-output",
            "--runner", runner + " " + " ".join(shlex.quote(t) for t in tests),
        ]  # fmt: skip
        status = subprocess.run(command, env=env).returncode
    return status & 1  # mutmut 2's bit 1 is a fatal error; the others report mutants


def record_lines(module: str, tests: list[str], path: Path) -> Path:
    """Run the tests once with ``lines.py``: which of them run which lines of module."""
    print(f"{module}: recording which tests run which of its lines", flush=True)
    env = {**ENV, "PYTHONPATH": HOOKS, "MUTATION_TRACE": module, "MUTATION_LINES": str(path)}
    plugin = ["-p", "lines", "-q", "-p", "no:cacheprovider"]
    subprocess.run([sys.executable, "-m", "pytest", *plugin, *tests], env=env, check=True)
    return path


@contextlib.contextmanager
def warm_pytest(socket_path: Path, timeout_s: float = 120):
    """The warm pytest server (``server.py``) while the block runs; yields its client command."""
    server = subprocess.Popen(
        [sys.executable, str(HERE / "server.py"), "serve", str(socket_path)], env=ENV
    )
    try:
        deadline = time.monotonic() + timeout_s
        while not socket_path.exists():
            if server.poll() is not None or time.monotonic() > deadline:
                raise SystemExit(f"the warm pytest did not start (status {server.poll()})")
            time.sleep(0.2)
        yield [sys.executable, str(HERE / "server.py"), "run", str(socket_path), *PYTEST[3:]]
    finally:
        subprocess.run([sys.executable, str(HERE / "server.py"), "stop", str(socket_path)])
        server.wait()


if __name__ == "__main__":
    if len(sys.argv) < 3:
        raise SystemExit(__doc__)
    sys.exit(main(sys.argv[1], sys.argv[2:]))
