"""Quiet kernels for papermill runs: IPC sockets in a private folder, no SIGINT at shutdown.

Every notebook of ``calib_lib.workbook.pipeline`` runs on an
``IPCKernelManager`` (``kernel_manager()``): its kernel listens on Unix
sockets, so ipykernel has no reason to warn about TCP without encryption, and
it is not sent SIGINT when it is shut down after its notebook has finished
(jupyter_client interrupts every kernel before a shutdown request; an idle
kernel that catches it logs ``ERROR | KeyboardInterrupt caught in kernel``).
A cell that fails or a kernel that dies is reported by papermill as before.
Each manager's sockets lie in ``private_dir()``, a folder of this process: no
ports to race for when several processes start kernels at once (the batch
runner, ``calib_lib.workbook.batch.kernels``, builds on this).
"""

from __future__ import annotations

import errno
import logging
import os
import shutil
import tempfile
import uuid

_SOCKET_PATH_MAX = 100  # AF_UNIX paths are limited to 104-108 bytes

_state: dict = {}


def private_dir(base: str | None = None) -> str:
    """This process's folder for kernel sockets and connection files (made once).

    It is made in ``base`` (default: the temporary folder) and removed when the
    process exits; a process that is killed cannot remove it, so the local
    pool gives its workers a base folder that it removes itself.
    """
    if _state.get("pid") != os.getpid():
        base = base or tempfile.gettempdir()
        if len(base) > _SOCKET_PATH_MAX - 48:
            base = "/tmp"
        path = tempfile.mkdtemp(prefix="calib-kernels-", dir=base)
        _state.update(pid=os.getpid(), dir=path)
        from multiprocessing.util import Finalize

        Finalize(None, shutil.rmtree, args=(path,), kwargs={"ignore_errors": True}, exitpriority=10)
    return _state["dir"]


class ClosedSocketNoise(logging.Filter):
    """Drops tornado's "Uncaught exception in ZMQStream callback" for a socket that a kernel's
    shutdown has already closed (ZMQError ENOTSOCK: pyzmq's stream handles an event queued
    before the close; nothing is lost). Every other record passes."""

    def filter(self, record: logging.LogRecord) -> bool:
        error = record.exc_info[1] if record.exc_info else None
        return not (type(error).__name__ == "ZMQError" and error.errno == errno.ENOTSOCK)


class PendingKernelTaskNoise(logging.Filter):
    """Drops asyncio's "Task was destroyed but it is pending!" for one of ipykernel's own
    tasks (its control and shell dispatchers, ``Kernel.``), destroyed when the kernel exits
    after its notebook has finished. Every other record passes."""

    def filter(self, record: logging.LogRecord) -> bool:
        text = record.getMessage()
        return not (text.startswith("Task was destroyed but it is pending!") and "Kernel." in text)


def quiet_closed_sockets() -> None:
    """``ClosedSocketNoise`` on tornado's logger of this process (the kernel manager's, and
    each kernel's: ipykernel prints tornado's records to the kernel's stderr, which is the
    run's), ``PendingKernelTaskNoise`` on asyncio's."""
    logging.getLogger("tornado.general").addFilter(ClosedSocketNoise())
    logging.getLogger("asyncio").addFilter(PendingKernelTaskNoise())


#: the kernel's start-up line that quiets its own closed sockets (no name left behind)
QUIET_KERNEL = (
    "--IPKernelApp.exec_lines="
    "__import__('calib_lib.workbook.kernels', fromlist=['_']).quiet_closed_sockets()"
)


def kernel_manager():
    """The kernel manager class of every notebook run: IPC sockets, no SIGINT at shutdown,
    no log of a closed kernel socket's late event (``ClosedSocketNoise``), here and in the
    kernel (``QUIET_KERNEL``).

    Built on first use (jupyter_client's imports are heavy).
    """
    if "manager" in _state:
        return _state["manager"]
    from jupyter_client.manager import AsyncKernelManager
    from traitlets import default

    quiet_closed_sockets()

    class IPCKernelManager(AsyncKernelManager):
        """A kernel manager whose kernel listens on Unix sockets in a private folder.

        Each manager takes a fresh name, ``<private_dir>/<12 hex digits>``, and
        the kernel's five channels are ``<name>-1`` .. ``<name>-5``: nothing is
        shared with another kernel, in this process or any other.
        """

        @default("transport")
        def _default_transport(self):
            return "ipc"

        @default("ip")
        def _default_ip(self):
            return os.path.join(private_dir(), uuid.uuid4().hex[:12])

        def format_kernel_cmd(self, extra_arguments=None):
            return super().format_kernel_cmd([*(extra_arguments or []), QUIET_KERNEL])

        async def _async_interrupt_kernel(self):
            """Interrupt, except on the way to a shutdown (then the kernel is only told to stop)."""
            if not self.shutting_down:
                await super()._async_interrupt_kernel()

    _state["manager"] = IPCKernelManager
    return IPCKernelManager
