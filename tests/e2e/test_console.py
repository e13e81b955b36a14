"""What a user sees of ``calib run``: quiet kernels, one line per notebook, the headline.

A notebook that takes long also prints progress lines below its first line, then
the line again with its time (``calib_lib.progress``; tests/unit/base/test_progress.py).

Also: the run's files follow the user's umask, and a kernel that dies or a cell
that fails is still reported (the quiet kernels hide nothing).
"""

import asyncio
import re
import signal
import stat

import nbformat
import pytest
from jupyter_client.manager import AsyncKernelManager

from calib_lib import config
from calib_lib.workbook import metrics_file, pipeline
from calib_lib.workbook.batch import kernels
from calib_lib.workbook.cli import main

NOISE = re.compile(r"WARNING|ERROR|Traceback|IPKernelApp")
PROGRESS = re.compile(r"^(\d\d_\w+): (.+) \.\.\. (\d+\.\d) s$")
LONG_STEP = re.compile(r"^(\d\d_\w+): (.+) \.\.\.$|^  .+: \d+ of \d+, about \d+ (s|min) left$")
MODES = {0o022: (0o644, 0o755), 0o027: (0o640, 0o750)}  # umask: (files, folders)


@pytest.fixture(scope="module")
def dataset(quick_dataset):
    return quick_dataset


@pytest.fixture(scope="module")
def runs(quick_calib_run):
    """One ``calib run`` per umask of MODES (conftest's quick_calib_run): {umask: (out folder,
    status, stdout, stderr)}."""
    return {umask: quick_calib_run(umask) for umask in MODES}


@pytest.mark.parametrize("umask", MODES)
def test_calib_run_is_quiet_and_tells_progress_and_result(runs, dataset, umask):
    out, status, stdout, stderr = runs[umask]
    assert status == 0, stderr
    noisy = [line for line in (stdout + stderr).splitlines() if NOISE.search(line)]
    assert not noisy, noisy
    lines = [line for line in stdout.splitlines() if not LONG_STEP.match(line)]
    folder = out / dataset.name
    notebooks = sorted(p.stem for p in (folder / "notebooks").iterdir())
    assert len(notebooks) == 5 and len(lines) == len(notebooks) + 2
    for line, name in zip(lines[:-2], notebooks, strict=True):
        match = PROGRESS.match(line)
        assert match, line
        assert match.group(1) == name and match.group(2) == pipeline.WHAT[name]
    assert lines[-2] == f"report written to {folder / 'report.html'}"
    assert (folder / "report.html").is_file()
    metrics = metrics_file.read(folder / "metrics.json")
    errors = {method: stats["mean3d_um"] for method, stats in metrics["holdout"].items()}
    errors["geometric+compliance"] = metrics["beyond"]["geometric_compliance_holdout"]["mean3d_um"]
    # the lowest error as printed, a tie to the simpler model
    printed = {label: float(f"{value:.1f}") for label, value in errors.items()}
    simpler = ("nominal", "geometric", "geometric+compliance", "auto", "hybrid", "mlssvr")
    best = next(label for label in simpler if printed.get(label) == min(printed.values()))
    assert lines[-1] == (
        f"held-out mean 3D error ({metrics['holdout_protocol']}): nominal "
        f"{errors['nominal']:.1f} um, recommended model {best} {errors[best]:.1f} um"
    )
    assert errors[best] < errors["nominal"]  # a calibration that helps, on simulated errors


@pytest.mark.parametrize("umask", MODES)
def test_run_outputs_follow_the_umask(runs, dataset, umask):
    out, status, _, stderr = runs[umask]
    assert status == 0, stderr
    file_mode, folder_mode = MODES[umask]
    folder = out / dataset.name
    paths = [out, folder, *folder.rglob("*")]
    assert len(paths) > 20
    for path in paths:
        mode = stat.S_IMODE(path.stat().st_mode)
        assert mode == (folder_mode if path.is_dir() else file_mode), (path, oct(mode))


def probe_notebook(path, source: str):
    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "P", "language": "python"}
    nb.cells.append(nbformat.v4.new_code_cell(source))
    nbformat.write(nb, path)
    return path


def test_kernels_are_interrupted_on_request_but_not_at_shutdown():
    """The cause of ``ERROR | KeyboardInterrupt caught in kernel`` after a successful notebook:
    jupyter_client's manager sends SIGINT before every shutdown request; ours only when asked."""

    def recording(manager):
        class Recording(manager):
            async def _async_signal_kernel(self, signum):
                sent.append(signum)
                await super()._async_signal_kernel(signum)

        return Recording

    async def interrupt_then_shut_down(manager):
        km = recording(manager)(kernel_name="python3")
        await km.start_kernel()
        await km.interrupt_kernel()
        await km.shutdown_kernel()

    for manager, expected in (
        (AsyncKernelManager, [signal.SIGINT, signal.SIGINT]),
        (kernels.kernel_manager(), [signal.SIGINT]),
    ):
        sent = []
        asyncio.run(interrupt_then_shut_down(manager))
        assert sent == expected, manager


KERNEL_FILTER_PROBE = """
import errno, json, logging, sys, zmq
log = logging.getLogger("tornado.general")
def passes(error):
    try:
        raise error
    except Exception:
        record = log.makeRecord(log.name, logging.ERROR, "f", 1, "m", (), sys.exc_info())
    return log.filter(record)
def asyncio_passes(text):
    loop = logging.getLogger("asyncio")
    return loop.filter(loop.makeRecord(loop.name, logging.ERROR, "f", 1, text, (), None))
pending = "Task was destroyed but it is pending!\\ntask: <Task pending name='Task-42' coro="
print(json.dumps([passes(zmq.ZMQError(errno.ENOTSOCK)), passes(zmq.ZMQError(errno.EAGAIN)),
                  sorted(k for k in globals() if not k.startswith("_") and k == "calib_lib"),
                  asyncio_passes(pending + "<Kernel.dispatch_control() running>>"),
                  asyncio_passes(pending + "<my_own_task() running>>")]))
"""


def test_a_kernel_drops_its_closed_sockets_late_event_and_nothing_else(tmp_path):
    """The kernel's own tornado log (ipykernel prints it to the run's stderr) drops the
    ENOTSOCK record of a socket closed by the shutdown, as the manager's does; the start-up
    line leaves no name in the notebook's namespace; asyncio's record of a pending ipykernel task
    destroyed at exit is dropped too (it once reached a default run's stderr), any other kept."""
    import json

    import papermill

    probe = probe_notebook(tmp_path / "probe.ipynb", KERNEL_FILTER_PROBE)
    done = papermill.execute_notebook(
        str(probe),
        str(tmp_path / "out.ipynb"),
        kernel_name=pipeline.KERNEL,
        kernel_manager_class=kernels.kernel_manager(),
        progress_bar=False,
    )
    assert json.loads(done.cells[0].outputs[0]["text"]) == [False, True, [], False, True]


@pytest.mark.parametrize(
    ("source", "reported"),
    [
        (
            "raise ValueError('a cell that fails')",
            "in a notebook cell: ValueError: a cell that fails",
        ),
        ("import os; os._exit(3)", "DeadKernelError: Kernel died"),
    ],
)
def test_a_failing_cell_or_a_dead_kernel_is_still_reported(
    dataset, tmp_path, monkeypatch, capsys, source, reported
):
    """calib run whose first notebook fails: its progress line says so, exit 1, one line."""
    notebooks = tmp_path / "notebooks"
    notebooks.mkdir()
    probe_notebook(notebooks / f"{pipeline.DERIVE}.ipynb", source)
    monkeypatch.setattr(config, "NOTEBOOKS_DIR", notebooks)
    assert main(["run", str(dataset), "--out", str(tmp_path / "reports"), "--cv", "5"]) == 1
    captured = capsys.readouterr()
    assert captured.out == f"{pipeline.DERIVE}: {pipeline.WHAT[pipeline.DERIVE]} ... failed\n"
    assert reported in captured.err and captured.err.count("\n") == 1
    assert not (tmp_path / "reports" / dataset.name).exists()
