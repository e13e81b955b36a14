"""Independent pieces of work (the folds of a held-out validation) on the machine's cores.

``map_each(function, items, what)`` gives ``[function(item) for item in items]``,
computed on ``workers()`` processes, with a progress line as they finish
(``progress.each``). Each item is computed alone, exactly as in a serial loop,
so the results do not depend on the number of workers.

The processes are fresh interpreters (spawn: no copies of a notebook kernel's
threads or sockets), started for each call, or once for all the calls inside
``shared_pool()``, and shut down before it returns (a pool left to the
interpreter's exit leaks its semaphores when a notebook kernel is stopped);
each runs BLAS on one thread. ``function`` and the items must pickle
(a module-level function, arrays, samples, robots). ``CALIB_WORKERS`` sets the
number of workers; 1 computes everything in this process (the test suite, and
each job of ``calib batch``, which already runs one job per core).
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager

from calib_lib import progress

WORKERS_VARIABLE = "CALIB_WORKERS"
_state: dict = {}  # "pool": the pool of an open ``shared_pool``


def cores() -> int:
    """The number of cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def workers() -> int:
    """The processes to use: ``CALIB_WORKERS``, else ``cores()``."""
    given = os.environ.get(WORKERS_VARIABLE, "").strip()
    if given:
        if not given.isdigit() or int(given) < 1:
            raise ValueError(f"{WORKERS_VARIABLE}={given!r}: expected a whole number >= 1")
        return int(given)
    return cores()


def _single_threaded() -> None:
    """A worker's initializer: BLAS on one thread, and no pools of its own."""
    from threadpoolctl import threadpool_limits

    os.environ[WORKERS_VARIABLE] = "1"
    threadpool_limits(1, user_api="blas")


def _new_pool(size: int) -> ProcessPoolExecutor:
    context = multiprocessing.get_context("spawn")
    return ProcessPoolExecutor(size, mp_context=context, initializer=_single_threaded)


@contextmanager
def shared_pool():
    """Within it, the calls of ``map_each`` share one pool of workers, started once (each
    worker's imports take seconds) and shut down when it ends."""
    if workers() <= 1 or "pool" in _state:
        yield
        return
    _state["pool"] = _new_pool(workers())
    try:
        yield
    finally:
        _state.pop("pool").shutdown(wait=True, cancel_futures=True)


def map_each(function: Callable, items: Iterable, what: str) -> list:
    """[function(item) for item in items], on the workers; progress lines named ``what``."""
    items = list(items)
    if workers() <= 1 or len(items) <= 1:
        return [function(item) for item in progress.each(items, what)]
    if "pool" in _state:
        return _computed(_state["pool"], function, items, what)
    pool = _new_pool(min(workers(), len(items)))
    try:
        return _computed(pool, function, items, what)
    finally:  # after an error, the items not begun are not computed
        pool.shutdown(wait=True, cancel_futures=True)


def _computed(pool: ProcessPoolExecutor, function: Callable, items: list, what: str) -> list:
    futures = [pool.submit(function, item) for item in items]
    try:
        return [future.result() for future in progress.each(futures, what)]
    except BaseException:
        for future in futures:
            future.cancel()
        raise
