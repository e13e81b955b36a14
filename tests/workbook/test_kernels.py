"""The notebook kernels' log filter: only a closed socket's late stream event is dropped."""

import errno
import logging

import zmq

from calib_lib.workbook import kernels


def _record(error) -> logging.LogRecord:
    info = (type(error), error, None) if error else None
    return logging.LogRecord(
        "tornado.general", logging.ERROR, __file__, 1, "Uncaught exception in ZMQStream callback",
        None, info,
    )  # fmt: skip


def test_only_a_closed_sockets_late_event_is_dropped():
    noise = kernels.ClosedSocketNoise()
    assert not noise.filter(_record(zmq.ZMQError(errno.ENOTSOCK)))
    assert noise.filter(_record(zmq.ZMQError(errno.EAGAIN)))  # another socket error: logged
    assert noise.filter(_record(OSError(errno.ENOTSOCK, "not a socket")))  # not pyzmq's
    assert noise.filter(_record(ValueError("a real defect")))
    assert noise.filter(_record(None))


def test_the_kernel_manager_installs_the_filter_once():
    kernels.kernel_manager()
    kernels.kernel_manager()
    installed = logging.getLogger("tornado.general").filters
    assert sum(isinstance(f, kernels.ClosedSocketNoise) for f in installed) == 1
