"""calib batch --scheduler: a malformed address, a silent or a foreign server are one line.

Local socket servers stand in for a scheduler that accepts and never answers, one
that answers with HTTP and one that hangs up; a real Dask scheduler passes the probe.
"""

import re
import socket
import threading
from contextlib import contextmanager

import pytest

from calib_lib.errors import UsageError
from calib_lib.workbook.batch import engines
from calib_lib.workbook.cli import main


@contextmanager
def server(answer: bytes | None, close: bool = False):
    """A TCP server on 127.0.0.1 that reads what a client sends first (its request), then
    sends ``answer`` (None: nothing) and hangs up if ``close``."""
    listener = socket.create_server(("127.0.0.1", 0))
    held, stop = [], threading.Event()

    def serve():
        listener.settimeout(0.1)
        while not stop.is_set():
            try:
                conn, _ = listener.accept()
            except TimeoutError:
                continue
            if answer is not None:
                conn.settimeout(2)
                conn.recv(4096)
                conn.sendall(answer)
            if close:
                conn.close()
            else:
                held.append(conn)  # never answers more, never hangs up

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        yield f"tcp://127.0.0.1:{listener.getsockname()[1]}"
    finally:
        stop.set()
        thread.join()
        for conn in held:
            conn.close()
        listener.close()


def _batch(address: str, tmp_path, capsys) -> tuple[int, list[str]]:
    out = tmp_path / "out"
    code = main(["batch", str(tmp_path / "any"), "--scheduler", address, "--out", str(out)])
    assert not out.exists()  # refused before anything is written
    return code, capsys.readouterr().err.splitlines()


def test_a_scheduler_that_never_answers_fails_within_the_timeout(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(engines, "SCHEDULER_TIMEOUT_S", 1.5)
    with server(None) as address:
        code, err = _batch(address, tmp_path, capsys)
    assert code == 2 and err == [
        f"error: --scheduler {address}: connected, but no answer within 1.5 s "
        "(is a Dask scheduler listening there?)"
    ]


def test_a_tls_scheduler_that_never_answers_fails_within_the_timeout(tmp_path, capsys):
    with server(None) as address:
        address = address.replace("tcp://", "tls://")
        with pytest.raises(UsageError, match=r"connected, but no answer within 1 s"):
            engines.check_scheduler(address, timeout_s=1)


@pytest.mark.parametrize(
    "answer, close, said",
    [
        (b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n", False, "its answer is not a"),
        (b"HTTP/1.1 400 Bad Request\r\n\r\n", True, "its answer is not a"),
        (b"", True, "it closed the connection without answering"),
        (b"\x10\x00\x00", True, r"it closed the connection after b'\\x10\\x00\\x00'"),
        ((24).to_bytes(8, "little") + (9).to_bytes(8, "little") + bytes(16), True, "is not a"),
    ],
)
def test_a_server_that_is_not_a_dask_scheduler_is_one_line(
    answer, close, said, tmp_path, capsys, monkeypatch
):
    monkeypatch.setattr(engines, "SCHEDULER_TIMEOUT_S", 5)
    with server(answer, close) as address:
        code, err = _batch(address, tmp_path, capsys)
    assert code == 2 and len(err) == 1, err
    assert err[0].startswith(f"error: --scheduler {address}: "), err[0]
    assert re.search(said, err[0]) and err[0].endswith("is a Dask scheduler listening there?")


def test_a_closed_port_is_one_line(tmp_path, capsys):
    with socket.create_server(("127.0.0.1", 0)) as unused:
        port = unused.getsockname()[1]
    code, err = _batch(f"tcp://127.0.0.1:{port}", tmp_path, capsys)
    assert code == 2 and len(err) == 1
    expected = f"error: --scheduler tcp://127.0.0.1:{port}: cannot connect to it ("
    assert err[0].startswith(expected), err


FORM = "not a scheduler address; expected local, tcp://HOST:PORT or tls://HOST:PORT"


@pytest.mark.parametrize(
    "address, message",
    [
        ("not an address", f"not an address: {FORM}"),
        ("tcp://127.0.0.1", f"tcp://127.0.0.1: {FORM}"),
        ("127.0.0.1:8786", f"127.0.0.1:8786: {FORM}"),
        ("http://host:8786", f"http://host:8786: {FORM}"),
        ("tcp://host:8786/path", f"tcp://host:8786/path: {FORM}"),
        ("", f"'': {FORM}"),
        ("tcp://host:8786\n", rf"'tcp://host:8786\\n': {FORM}"),
        ("tcp://127.0.0.1:0", "tcp://127.0.0.1:0: port 0 is not within 1-65535"),
        ("tcp://host:65536", "tcp://host:65536: port 65536 is not within 1-65535"),
        ("tcp://host:99999999999999999999", "tcp://host:9+: port 9+ is not within 1-65535"),
        ("tcp://bad_host!:8786", "tcp://bad_host!:8786: 'bad_host!' is not a host name or IP"),
        ("tcp://-dash.example:8786", "tcp://-dash.example:8786: '-dash.example' is not a host"),
        ("tcp://:8786", "tcp://:8786: '' is not a host name or IP address"),
        ("tls://[::zz]:8786", r"tls://\[::zz\]:8786: \[::zz\] is not an IPv6 address"),
    ],
)
def test_a_malformed_address_is_one_line_naming_it(address, message, tmp_path, capsys):
    code, err = _batch(address, tmp_path, capsys)
    assert code == 2 and len(err) == 1, err
    assert re.fullmatch(f"error: --scheduler {message}.*", err[0]), err[0]


@pytest.mark.parametrize("address", ["tcp://127.0.0.1:8786", "tls://[::1]:1", "tcp://a-b.c:1"])
def test_well_formed_addresses_are_read(address):
    scheme, host, port = engines.scheduler_address(address)
    assert f"{scheme}://{'[' + host + ']' if ':' in host else host}:{port}" == address


def test_a_real_dask_scheduler_passes_the_probe():
    from distributed import Scheduler

    async def check():
        async with Scheduler(host="127.0.0.1", port=0, dashboard_address=None) as scheduler:
            import asyncio

            await asyncio.to_thread(engines.check_scheduler, scheduler.address, 10)

    import asyncio

    asyncio.run(check())
