"""Where a batch's jobs run: a local process pool (default) or a Dask cluster.

Both take a list of ``Job`` and yield one summary row per job as it finishes,
in the order they finish; neither ever raises for a failing dataset.

- ``run_local(jobs, workers)``: a pool of ``workers`` spawned processes (each
  prepared by ``kernels.prepare_worker``: one thread, IPC kernels), one dataset
  at a time per process, so one kernel at a time per worker. If a worker
  process dies (killed, out of memory), the pool breaks and takes every
  unfinished job with it: those are run again, each in a process of its own,
  so the crash falls on the dataset that caused it alone.
- ``run_dask(jobs, scheduler, workers)``: the same task on Dask distributed:
  ``scheduler="local"`` starts a ``LocalCluster`` of ``workers`` processes
  with one thread each; any other value is the address of a running
  scheduler (``tcp://host:8786``). The workers need calib_lib installed and
  the dataset and output folders at the same paths (a shared file system).

A scheduler address is checked before anything runs (``check_scheduler``):
its form (``tcp://HOST:PORT`` or ``tls://HOST:PORT``, port 1-65535), then a
probe that connects, sends a Dask client's handshake and reads the
scheduler's, all within ``SCHEDULER_TIMEOUT_S`` (30 s) in total, and checks
that answer's framing as Dask's. Any failure is a
UsageError naming ``--scheduler`` and the address. Connecting to a scheduler
trusts it: Dask exchanges pickled tasks and results with it.
"""

from __future__ import annotations

import ipaddress
import multiprocessing
import re
import shutil
import socket
import ssl
import struct
import sys
import tempfile
import time
import uuid
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool

from calib_lib.errors import UsageError
from calib_lib.workbook.batch import kernels
from calib_lib.workbook.batch.jobs import Job, execute, one_line, row

DASK_MISSING = "Dask is not installed; pip install calib_lib[dask] (or dask[distributed])"
CRASHED = "the worker process died while running this dataset (killed, out of memory or crashed)"
SCHEDULER_TIMEOUT_S = 30.0  # connecting to a Dask scheduler and its first answer, in total
MAX_HANDSHAKE_BYTES = 1 << 16  # a scheduler's handshake is about 60 bytes
_ADDRESS = re.compile(r"(tcp|tls)://(\[[^\]]*\]|[^:/\[\]]*):([0-9]+)")
_LABEL = re.compile(r"[A-Za-z0-9_](?:[A-Za-z0-9_-]{0,61}[A-Za-z0-9_])?")  # _: Docker names


def _pool(workers: int, scratch: str) -> ProcessPoolExecutor:
    # spawn, not fork: a fresh interpreter whose environment is set before numpy is imported,
    # and no copies of the parent's threads or ZMQ sockets
    return ProcessPoolExecutor(
        max_workers=workers,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=kernels.prepare_worker,
        initargs=(scratch,),
    )


def run_local(jobs: list[Job], workers: int) -> Iterator[dict]:
    """Run jobs on a local pool of ``workers`` processes; yields rows as they finish."""
    if not jobs:
        return
    scratch = tempfile.mkdtemp(prefix="calib-batch-")  # the workers' private folders
    try:
        yield from _run_pool(jobs, workers, scratch)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def _run_pool(jobs: list[Job], workers: int, scratch: str) -> Iterator[dict]:
    crashed = []
    pool = _pool(min(workers, len(jobs)), scratch)
    try:
        futures = {pool.submit(execute, job): job for job in jobs}
        for future in as_completed(futures):
            try:
                yield future.result()
            except BrokenProcessPool:
                crashed.append(futures[future])
            except Exception as err:  # e.g. a job that cannot be sent to the worker
                yield row(futures[future], "failed", one_line(err))
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    if crashed:
        with ThreadPoolExecutor(min(workers, len(crashed))) as threads:
            isolated = [threads.submit(_isolated, job, scratch) for job in crashed]
            for future in as_completed(isolated):
                yield future.result()


def _isolated(job: Job, scratch: str) -> dict:
    """One job in a process of its own: a crash there is this job's failure."""
    with _pool(1, scratch) as pool:
        try:
            return pool.submit(execute, job).result()
        except BrokenProcessPool:
            return row(job, "failed", CRASHED)


def _shown(text: str) -> str:
    return text if text.isprintable() and text.strip() == text and text else repr(text)


def scheduler_address(text: str) -> tuple[str, str, int]:
    """(scheme, host, port) of ``tcp://HOST:PORT`` or ``tls://HOST:PORT``; UsageError else.

    HOST is a host name, an IPv4 address or an IPv6 address in brackets.
    """
    option = f"--scheduler {_shown(text)}"
    match = _ADDRESS.fullmatch(text)
    if match is None:
        raise UsageError(
            f"{option}: not a scheduler address; expected local, tcp://HOST:PORT or tls://HOST:PORT"
        )
    scheme, host, port = match[1], match[2], int(match[3])
    if not 1 <= port <= 65535:
        raise UsageError(f"{option}: port {match[3]} is not within 1-65535")
    if host.startswith("["):
        try:
            host = str(ipaddress.IPv6Address(host[1:-1]))
        except ValueError:
            raise UsageError(f"{option}: {host} is not an IPv6 address") from None
    elif len(host) > 253 or not all(_LABEL.fullmatch(part) for part in host.split(".")):
        raise UsageError(f"{option}: {host!r} is not a host name or IP address")
    return scheme, host, port


def check_scheduler(scheduler: str, timeout_s: float | None = None) -> None:
    """UsageError unless ``scheduler`` is ``local`` or answers like a Dask scheduler.

    Checks the address's form, that Dask is installed, then connects and reads
    the scheduler's handshake within ``timeout_s`` (default ``SCHEDULER_TIMEOUT_S``)
    seconds in total.
    """
    if scheduler == "local":
        require_dask(scheduler)
        return
    parts = scheduler_address(scheduler)
    require_dask(scheduler)
    _probe(scheduler, parts, SCHEDULER_TIMEOUT_S if timeout_s is None else timeout_s)


class _Malformed(Exception):
    """The peer's bytes are not a Dask message."""


def _receive(sock: socket.socket, n: int, deadline: float) -> bytes:
    """Exactly ``n`` bytes before ``deadline`` (time.monotonic); TimeoutError, _Malformed."""
    data = b""
    while len(data) < n:
        left = deadline - time.monotonic()
        if left <= 0:
            raise TimeoutError
        sock.settimeout(left)
        chunk = sock.recv(n - len(data))
        if not chunk:
            said = f" after {data[:16]!r}" if data else " without answering"
            raise _Malformed(f"it closed the connection{said}")
        data += chunk
    return data


def _handshake(sock: socket.socket, deadline: float) -> None:
    """Send a Dask client's handshake, read one message in Dask's TCP framing (a length,
    a frame count, frame lengths)."""
    import pickle

    import msgpack  # a dependency of distributed

    info = {"compression": None, "python": tuple(sys.version_info[:3])}
    frame = msgpack.packb({**info, "pickle-protocol": pickle.HIGHEST_PROTOCOL})
    sock.settimeout(max(deadline - time.monotonic(), 1e-3))
    sock.sendall(struct.pack("QQQ", 16 + len(frame), 1, len(frame)) + frame)
    head = _receive(sock, 8, deadline)
    (size,) = struct.unpack("Q", head)  # native order, as distributed.comm.tcp
    if not 16 <= size <= MAX_HANDSHAKE_BYTES:
        raise _Malformed(f"its answer is not a Dask scheduler's (it began {head!r})")
    body = _receive(sock, size, deadline)
    (count,) = struct.unpack_from("Q", body)
    if not 1 <= count <= (size - 8) // 8:
        raise _Malformed(f"its answer is not a Dask scheduler's (it began {(head + body)[:16]!r})")
    lengths = struct.unpack_from(f"{count}Q", body, 8)
    if not size - 8 - 8 * count <= sum(lengths) <= MAX_HANDSHAKE_BYTES:
        raise _Malformed(f"its answer is not a Dask scheduler's (frames of {sum(lengths)} bytes)")


def _tls(sock: socket.socket, host: str, deadline: float) -> socket.socket:
    """The TLS handshake over ``sock`` with Dask's client TLS settings, before ``deadline``."""
    from distributed.security import Security

    context = Security().get_connection_args("client").get("ssl_context")
    if context is None:  # no certificates configured: the probe only needs the protocol
        context = ssl.create_default_context()
        context.check_hostname = False
        context.verify_mode = ssl.CERT_NONE
    sock.settimeout(max(deadline - time.monotonic(), 1e-3))
    return context.wrap_socket(sock, server_hostname=host)


def _probe(address: str, parts: tuple[str, str, int], timeout_s: float) -> None:
    """Connect to ``address`` (its ``scheduler_address`` parts) and read the scheduler's
    handshake within ``timeout_s``."""
    scheme, host, port = parts
    deadline = time.monotonic() + timeout_s
    option = f"--scheduler {address}"
    try:
        sock = socket.create_connection((host, port), timeout=timeout_s)
    except TimeoutError:
        raise UsageError(f"{option}: no connection within {timeout_s:g} s") from None
    except OSError as err:
        raise UsageError(f"{option}: cannot connect to it ({one_line(err)})") from None
    stream = sock
    try:
        try:
            if scheme == "tls":
                stream = _tls(sock, host, deadline)
            _handshake(stream, deadline)
        except TimeoutError:
            raise UsageError(
                f"{option}: connected, but no answer within {timeout_s:g} s "
                "(is a Dask scheduler listening there?)"
            ) from None
        except _Malformed as err:
            raise UsageError(f"{option}: {err}; is a Dask scheduler listening there?") from None
        except ssl.SSLError as err:
            raise UsageError(f"{option}: the TLS handshake failed ({one_line(err)})") from None
        except OSError as err:
            raise UsageError(
                f"{option}: the connection failed ({one_line(err)}); "
                "is a Dask scheduler listening there?"
            ) from None
    finally:
        stream.close()
        sock.close()


def require_dask(scheduler: str = "local") -> None:
    """Raise a UsageError that says how to install Dask when it is missing."""
    try:
        import dask  # noqa: F401
        import distributed  # noqa: F401
    except ImportError:
        raise UsageError(f"--scheduler {scheduler}: {DASK_MISSING}") from None


def run_dask(jobs: list[Job], scheduler: str, workers: int) -> Iterator[dict]:
    """Run jobs on Dask distributed; ``scheduler`` is ``local`` or a scheduler address."""
    require_dask(scheduler)
    import dask
    from distributed import Client, LocalCluster, as_completed

    if not jobs:
        return
    cluster = None
    try:
        if scheduler == "local":
            env = kernels.single_thread_env()
            spawn_env = {**dask.config.get("distributed.nanny.pre-spawn-environ", {}), **env}
            with dask.config.set({"distributed.nanny.pre-spawn-environ": spawn_env}):
                cluster = LocalCluster(
                    n_workers=min(workers, len(jobs)),
                    threads_per_worker=1,
                    processes=True,
                    env=env,
                    dashboard_address=None,
                )
            client = Client(cluster)
        else:
            try:
                client = Client(scheduler, timeout=f"{SCHEDULER_TIMEOUT_S:g}s")
            except (OSError, TimeoutError) as err:
                raise UsageError(
                    f"--scheduler {scheduler}: cannot connect to it ({one_line(err)})"
                ) from None
        try:
            token = uuid.uuid4().hex[:8]
            futures = {
                client.submit(execute, job, key=f"calib-batch-{job.name}-{token}", pure=False): job
                for job in jobs
            }
            for future in as_completed(futures):
                try:
                    yield future.result()
                except Exception as err:  # e.g. KilledWorker: the task killed its workers
                    yield row(futures[future], "failed", f"dask: {one_line(err)}")
        finally:
            client.close()
    finally:
        if cluster is not None:
            cluster.close()
