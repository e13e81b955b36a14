"""make mutate's warm pytest (tests/mutation/server.py): only a failing test counts as a kill."""

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parents[1] / "mutation"))
from run import warm_pytest  # noqa: E402

SERVER = Path(__file__).parents[1] / "mutation" / "server.py"
TESTS = """
def test_passes():
    assert 1 + 1 == 2

def test_fails():
    assert 1 + 1 == 3
"""


def _status(client, cwd, *args):
    return subprocess.run([*client, *args], cwd=cwd, capture_output=True, text=True, timeout=120)


def test_client_without_a_server_is_a_tooling_error_not_a_kill(tmp_path):
    run = _status([sys.executable, str(SERVER), "run", str(tmp_path / "none.sock")], tmp_path)
    assert run.returncode == 3  # mutmut 2 counts only status 1 as killed
    assert "none.sock" in run.stderr


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    with warm_pytest(tmp_path_factory.mktemp("server") / "s.sock") as command:
        yield command


@pytest.mark.parametrize(
    ("args", "status"),
    [
        (["test_toy.py::test_passes"], 0),
        (["test_toy.py::test_fails"], 1),
        (["test_broken.py"], 1),  # an import error at collection kills too
        (["test_broken.py::test_a"], 1),  # also with the test named (pytest's status 4)
        (["test_syntax.py::test_a", "test_toy.py::test_passes"], 1),
        (["test_toy.py::test_missing"], 3),  # no such test: the tooling, not the mutant
        (["--no-such-option", "test_toy.py"], 3),  # a usage error
    ],
)
def test_server_status_is_mutmuts_kill_only_for_a_failing_run(client, tmp_path, args, status):
    (tmp_path / "test_toy.py").write_text(TESTS)
    (tmp_path / "test_broken.py").write_text("import no_such_module_anywhere\n")
    (tmp_path / "test_syntax.py").write_text("def test_a():\n    return (1, /2)\n")
    assert _status(client, tmp_path, *args).returncode == status


def test_a_client_that_goes_away_has_its_pytest_killed_and_the_server_goes_on(client, tmp_path):
    """mutmut kills a client past its own timeout: the server must not hang on that run's
    pytest (here blocked on a FIFO nobody writes) nor die on the closed connection."""
    fifo, pid_file = tmp_path / "never", tmp_path / "pid"
    os.mkfifo(fifo)
    (tmp_path / "test_hangs.py").write_text(
        "import os, pathlib\n"
        "def test_hangs():\n"
        f"    pathlib.Path({str(pid_file)!r}).write_text(str(os.getpid()))\n"
        f"    open({str(fifo)!r}).read()\n"
    )
    hung = subprocess.Popen([*client, "test_hangs.py"], cwd=tmp_path)
    deadline = time.monotonic() + 60
    while not (pid_file.exists() and pid_file.read_text()):  # the test has started
        assert hung.poll() is None and time.monotonic() < deadline
        time.sleep(0.05)
    hung.kill()
    hung.wait()
    (tmp_path / "test_toy.py").write_text(TESTS)
    assert _status(client, tmp_path, "test_toy.py::test_passes").returncode == 0
    with pytest.raises(ProcessLookupError):
        os.kill(int(pid_file.read_text()), 0)
