"""A warm pytest for ``make mutate``: third-party imports once, one fork per mutant.

mutmut 2 starts its test command once per mutant; most of a fast test run is
spent importing numpy, scipy, pandas, sympy and matplotlib. ``serve`` imports
them once and forks a fresh child per request; the child imports ``calib_lib``
from disk (so it sees the mutant mutmut has just written) and runs pytest.
``run`` is the command mutmut calls: it sends its pytest arguments to the
server and exits with the child's status, so any failure of a test, of the
import or of collection kills the mutant, as does a run past the timeout.

Usage: python tests/mutation_server.py serve SOCKET
       python tests/mutation_server.py run SOCKET [pytest arguments]
       python tests/mutation_server.py stop SOCKET
"""

import json
import os
import signal
import socket
import sys

TIMEOUT_S = 900  # a mutant that makes the tests loop is killed (and counted caught)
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
                conn.sendall(str(_run_in_child(server, request)).encode())
    finally:
        server.close()
        os.unlink(path)


def _run_in_child(server: socket.socket, request: dict) -> int:
    """pytest in a forked child, in the client's folder; its exit status."""
    pid = os.fork()
    if pid == 0:
        server.close()
        os.chdir(request["cwd"])
        sys.path.insert(0, request["cwd"])
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        signal.alarm(TIMEOUT_S)
        import pytest

        os._exit(int(pytest.main(request["args"])))
    _, status = os.waitpid(pid, 0)
    return os.waitstatus_to_exitcode(status)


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
    status = int(_send(path, {"stop": False, "cwd": os.getcwd(), "args": args}))
    return 0 if status == 0 else 1  # mutmut 2 counts only status 1 as a kill


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
