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
"""

from __future__ import annotations

import multiprocessing
import os
import shutil
import tempfile
import uuid
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool

from calib_lib.errors import UsageError
from calib_lib.workbook.batch import kernels
from calib_lib.workbook.batch.jobs import Job, execute, one_line, row

DASK_MISSING = "Dask is not installed; pip install calib_lib[dask] (or dask[distributed])"
CRASHED = "the worker process died while running this dataset (killed, out of memory or crashed)"


def default_workers() -> int:
    """The number of cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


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
                client = Client(scheduler, timeout="20s")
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
