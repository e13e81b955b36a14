"""Safe kernel start-ups and one numerical thread per batch worker.

Every notebook runs on the quiet IPC kernels of ``calib_lib.workbook.kernels``.
Several notebooks starting kernels at the same moment on one machine race in
three places: jupyter_client picks free TCP ports by binding and releasing
them, so two kernels can be handed the same port before either binds it
(``Address already in use``, ZMQ errors, ``Kernel died before replying to
kernel_info``); connection files share one runtime folder; and a start-up
slowed down by a busy machine can time out. A batch worker therefore:

- starts kernels over IPC (Unix sockets) instead of TCP, each under a unique
  name in a private folder of its process (``workbook.kernels``): no ports to
  race for. The same folder is the process's ``JUPYTER_RUNTIME_DIR``, and
  holds its kernels' IPython profile (``IPYTHONDIR``), so that kernels of
  different workers do not contend for one IPython history database;
- retries a kernel start-up that fails (``ATTEMPTS`` tries in all, with a short
  randomised pause), but only while no cell of the notebook has run: an error
  in a cell (a DatasetError, any exception) is never retried;
- sets ``OMP_NUM_THREADS``, ``OPENBLAS_NUM_THREADS``, ``MKL_NUM_THREADS``,
  ``NUMEXPR_NUM_THREADS`` and ``VECLIB_MAXIMUM_THREADS`` to 1 before anything
  numerical is imported, so the kernels it starts (which inherit its
  environment) use one thread each, and limits what is already loaded with
  threadpoolctl as a second guard.

``prepare_worker()`` does all of this once per process and makes
``BatchEngine`` papermill's default engine there, so ``calib_lib.workbook.pipeline``
runs unchanged. Nothing here is applied to the process that calls
``calib_lib.workbook.batch.run_batch``: only to its worker processes.
"""

from __future__ import annotations

import logging
import os
import random
import time

from calib_lib.parallel import WORKERS_VARIABLE
from calib_lib.workbook.kernels import kernel_manager, private_dir

THREAD_VARIABLES = (
    "OMP_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "MKL_NUM_THREADS",
    "NUMEXPR_NUM_THREADS",
    "VECLIB_MAXIMUM_THREADS",
    WORKERS_VARIABLE,  # a job's folds in its own process: the batch has a job per core
)
ENGINE_NAME = "calib-batch"
ATTEMPTS = 3  # kernel start-ups per notebook

log = logging.getLogger(__name__)
_state: dict = {}


def single_thread_env() -> dict[str, str]:
    """The environment variables that limit BLAS, OpenMP, numexpr and the folds
    (``calib_lib.parallel``) to one thread."""
    return dict.fromkeys(THREAD_VARIABLES, "1")


def _kernel_classes():
    """IPCKernelManager and BatchEngine, built on first use (papermill imports are heavy)."""
    if "classes" in _state:
        return _state["classes"]
    import zmq
    from papermill.engines import NBClientEngine

    IPCKernelManager = kernel_manager()

    class BatchEngine(NBClientEngine):
        """papermill's nbclient engine with IPC kernels and retried kernel start-ups."""

        retry_errors = (RuntimeError, TimeoutError, OSError, zmq.ZMQError)

        @classmethod
        def execute_managed_notebook(cls, nb_man, kernel_name, **kwargs):
            kwargs.setdefault("kernel_manager_class", IPCKernelManager)
            for attempt in range(1, ATTEMPTS + 1):
                try:
                    return super().execute_managed_notebook(nb_man, kernel_name, **kwargs)
                except cls.retry_errors as err:
                    if attempt == ATTEMPTS or cells_started(nb_man.nb):
                        raise
                    log.warning(
                        "kernel start-up failed (%s: %s); attempt %d of %d",
                        type(err).__name__,
                        err,
                        attempt + 1,
                        ATTEMPTS,
                    )
                    time.sleep(random.uniform(0.5, 1.5) * attempt)
            raise AssertionError("unreachable")

    _state["classes"] = IPCKernelManager, BatchEngine
    return _state["classes"]


def cells_started(nb) -> bool:
    """Whether papermill has started any cell of this notebook (then it is not a start-up)."""
    return any(cell.metadata.get("papermill", {}).get("start_time") for cell in nb.cells)


def prepare_worker(base: str | None = None) -> None:
    """Make this process a batch worker: one thread, private runtime folder, BatchEngine.

    Idempotent; the process pool calls it as its initializer (before numpy is
    imported there), with the base folder of ``private_dir``, and every task
    calls it again (Dask workers).
    """
    os.environ.update(single_thread_env())
    os.environ["JUPYTER_RUNTIME_DIR"] = private_dir(base)
    os.environ["IPYTHONDIR"] = os.path.join(private_dir(), "ipython")
    if _state.get("engine_pid") != os.getpid():
        from papermill.engines import papermill_engines

        _, engine = _kernel_classes()
        papermill_engines.register(None, engine)  # what calib_lib.workbook.pipeline uses
        papermill_engines.register(ENGINE_NAME, engine)
        _state["engine_pid"] = os.getpid()
