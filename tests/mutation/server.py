"""A warm pytest for ``make mutate``: third-party imports once, one fork per mutant.

mutmut 2 starts its test command once per mutant; most of a fast test run is
spent importing numpy, scipy, pandas, sympy and matplotlib. ``serve`` imports
them once and forks a fresh child per request; the child imports ``calib_lib``
from disk (so it sees the mutant mutmut has just written) and runs pytest.
``run`` is the command mutmut calls: it sends its pytest arguments to the
server and exits with status 1 (mutmut's "killed") when a test fails, the
import or collection fails (also of a module whose tests are named one by
one, for which pytest itself reports a usage error), or the run passes the
timeout; 0 when the tests pass; and 3 (never a kill) when the server cannot
be reached or pytest reports a usage error or no test, which are faults of
the tooling, not of the mutant. mutmut records 3 as a survivor, so such a
fault can only lower the score; ``recheck.py`` stops on it.
A client that goes away (mutmut's own timeout kills it) has its pytest killed
too, and the server goes on serving.

Usage: python tests/mutation/server.py serve SOCKET
       python tests/mutation/server.py run SOCKET [pytest arguments]
       python tests/mutation/server.py stop SOCKET
"""

import contextlib
import json
import os
import select
import signal
import socket
import sys

TIMEOUT_S = 900  # a mutant that makes the tests loop is killed (and counted caught)
KILLED = (1, 2, 3)  # pytest: tests failed, interrupted (collection), internal error
TOOLING_ERROR = 3  # this client's status when the run says nothing about the mutant
NOT_RUN = 4  # the child's status if pytest never ran (read as pytest's usage error)
PRELOAD = (
    "numpy",
    "scipy.linalg",
    "scipy.optimize",
    "scipy.signal",
    "scipy.interpolate",
    "scipy.spatial.transform",
    "scipy.stats",
    "pandas",
    "sympy",
    "matplotlib.pyplot",
    "yaml",
    "pytest",
    "hypothesis",
)


def serve(path: str) -> None:
    """Answer run requests on the Unix socket ``path`` until a stop request."""
    os.environ.setdefault("MPLBACKEND", "Agg")
    import importlib

    for name in PRELOAD:
        importlib.import_module(name)
    if any(name.startswith("calib_lib") for name in sys.modules):
        raise RuntimeError("calib_lib was imported by the preload: mutants would not be seen")
    server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    server.bind(path)
    server.listen(1)
    try:
        while True:
            conn, _ = server.accept()
            with conn:
                request = json.loads(_receive(conn))
                if request["stop"]:
                    return
                status = _wait(_start_child(server, conn, request), conn)
                if status is not None:
                    with contextlib.suppress(OSError):  # the client went away meanwhile
                        conn.sendall(str(status).encode())
    finally:
        server.close()
        os.unlink(path)


def _start_child(server: socket.socket, conn: socket.socket, request: dict) -> int:
    """Fork pytest in its own process group, in the client's folder; the child's pid."""
    pid = os.fork()
    if pid:
        with contextlib.suppress(OSError):  # the child may have done it already
            os.setpgid(pid, pid)
        return pid
    status = NOT_RUN
    try:
        os.setpgid(0, 0)
        server.close()
        conn.close()
        os.chdir(request["cwd"])
        sys.path.insert(0, request["cwd"])
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        signal.alarm(TIMEOUT_S)
        import pytest

        collection = _CollectionErrors()
        status = int(pytest.main(request["args"], plugins=[collection]))
        if collection.failed:  # pytest says 4 (usage) when a named test's module fails
            status = 2  # to import: the mutant broke it, so it is read as an interruption
    finally:
        os._exit(status)  # never back into the server's loop


class _CollectionErrors:
    """A pytest plugin: whether any module or package failed to collect."""

    failed = False

    def pytest_collectreport(self, report) -> None:
        self.failed = self.failed or report.failed


def _wait(pid: int, conn: socket.socket) -> int | None:
    """The child's exit status; None, with its process group killed, if the client
    goes away first (mutmut's own timeout kills the client)."""
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return os.waitstatus_to_exitcode(status)
        readable, _, _ = select.select([conn], [], [], 0.2)
        if readable and _closed(conn):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            return None


def _closed(conn: socket.socket) -> bool:
    """Whether the client closed a readable connection (it sends nothing after its request)."""
    try:
        return not conn.recv(1)
    except ConnectionResetError:
        return True


def _receive(conn: socket.socket) -> str:
    chunks = []
    while chunk := conn.recv(65536):
        chunks.append(chunk)
        if chunk.endswith(b"\n"):
            break
    return b"".join(chunks).decode()


def _send(path: str, request: dict) -> str:
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as conn:
        conn.connect(path)
        conn.sendall((json.dumps(request) + "\n").encode())
        return conn.recv(64).decode()


def main(argv: list[str]) -> int:
    command, path, *args = argv
    if command == "serve":
        serve(path)
        return 0
    if command == "stop":
        _send(path, {"stop": True})
        return 0
    try:
        status = int(_send(path, {"stop": False, "cwd": os.getcwd(), "args": args}))
    except (OSError, ValueError) as error:  # no server, or it died during the run
        print(f"mutation server {path}: {error}", file=sys.stderr)
        return TOOLING_ERROR
    if status == 0:
        return 0
    if status in KILLED or status < 0:  # < 0: ended by a signal, such as the timeout's alarm
        return 1  # mutmut 2 counts only status 1 as a kill
    print(f"pytest status {status} (usage error or no test): not a kill", file=sys.stderr)
    return TOOLING_ERROR


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
