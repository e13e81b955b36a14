"""calib batch on kernels: a local pool and a Dask LocalCluster on quick simulated robots.

Full pipeline runs are few (each about 40 s here): one batch of 3 fleet robots
plus 1 broken dataset on 2 workers, a second run of it that skips the 3, and
a Dask LocalCluster batch of 2 datasets; and worker kernels on probe notebooks.
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from batch_data import BROKEN, PARAMETERS, PEAK, batch_cli, fleet_datasets, read_summary

from calib_lib import io
from calib_lib.workbook import provenance
from calib_lib.workbook.batch import code_fingerprint, kernels, up_to_date


@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    return fleet_datasets(tmp_path_factory.mktemp("batch"), count=3)


@pytest.fixture(scope="module")
def first(fleet):
    """The batch of the 3 robots and the broken dataset, 2 workers (4 datasets on 2 kernels)."""
    root, robots, broken = fleet
    out = root / "out"
    status = batch_cli(*robots, broken, "--workers", "2", "--out", out)
    kept = root / "first-summary"  # the second run rewrites the summary
    kept.mkdir()
    for name in ("summary.csv", "summary.html"):
        shutil.copy(out / name, kept)
    return out, status, kept


def test_three_complete_outputs_and_one_failure(first, fleet):
    out, status, _ = first
    _, robots, _ = fleet
    assert status == 1
    for robot in robots:
        final = out / robot.name
        for name in ("report.html", "metrics.json", "batch.json", "table3.csv"):
            assert (final / name).is_file(), (robot.name, name)
        record = json.loads((final / "batch.json").read_text())
        metrics = json.loads((final / "metrics.json").read_text())
        assert record["inputs_sha256"] == metrics["provenance"]["inputs_sha256"]
        assert record["parameters"] == metrics["provenance"]["parameters"] == PARAMETERS
        assert record["code"] == code_fingerprint()
    assert not (out / BROKEN).exists()
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]  # no temporary folders
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [r.name for r in robots] + ["summary.csv", "summary.html"]
    )


def test_summary_rows(first, fleet):
    out, _, kept = first
    _, robots, _ = fleet
    rows = read_summary(kept)
    assert list(rows) == [r.name for r in robots] + [BROKEN]  # the order given
    assert rows[BROKEN]["status"] == "failed" and PEAK in rows[BROKEN]["error"]
    assert rows[BROKEN]["error"].startswith(str(fleet[2] / "tracker.csv"))
    for robot in robots:
        r = rows[robot.name]
        metrics = json.loads((out / robot.name / "metrics.json").read_text())
        assert r["status"] == "ok" and r["error"] == ""
        assert int(r["static_count"]) == metrics["sync"]["static_count"] > 50
        assert float(r["offset_s"]) == pytest.approx(metrics["sync"]["offset_s"], abs=1e-6)
        unc = metrics["table3"]["uncalibrated"]["mae_um"]["mean"]
        assert float(r["table3_uncalibrated_mae_um"]) == pytest.approx(unc, abs=0.01)
        for method in ("nominal", "mlssvr"):
            held = metrics["holdout"][method]["mean3d_um"]
            assert float(r[f"holdout_{method}_mean3d_um"]) == pytest.approx(held, abs=0.01)
        assert 0 < float(r["elapsed_s"]) < float("inf")  # a duration, whatever the machine
    page = (kept / "summary.html").read_text()
    assert "3 ok, 0 skipped (up to date),\n1 failed" in page and PEAK in page
    assert f'<a href="{robots[0].name}/report.html">' in page
    assert "<script" not in page and "http" not in page  # self-contained


def test_second_run_skips_the_up_to_date(first, fleet):
    out, _, _ = first
    _, robots, broken = fleet

    def stamps():  # every file of the three outputs: a skipped dataset is not run again
        return {
            p: p.stat().st_mtime_ns
            for r in robots
            for p in (out / r.name).rglob("*")
            if p.is_file()
        }

    before = stamps()
    status = batch_cli(*robots, broken, "--workers", "2", "--out", out)
    assert status == 1  # the broken one fails again
    rows = read_summary(out)
    assert [rows[r.name]["status"] for r in robots] == ["skipped"] * 3
    assert rows[BROKEN]["status"] == "failed" and PEAK in rows[BROKEN]["error"]
    assert rows[robots[0].name]["table3_calibrated_mae_um"] != ""  # numbers of the output
    assert stamps() == before and len(before) > 3 * 30


def test_up_to_date_rule(first, fleet):
    out, _, _ = first
    _, robots, _ = fleet
    final = out / robots[0].name
    inputs = provenance.input_hashes(io.load_dataset(robots[0]))
    code = code_fingerprint()
    assert up_to_date(final, inputs, PARAMETERS, code)
    assert not up_to_date(final, {**inputs, "tracker.csv": "0" * 64}, PARAMETERS, code)
    assert not up_to_date(final, inputs, {**PARAMETERS, "cv": 10}, code)
    assert not up_to_date(final, inputs, PARAMETERS, {**code, "code_sha256": "0" * 64})
    assert not up_to_date(out / "missing", inputs, PARAMETERS, code)
    copy = out.parent / "copy-without-record"
    shutil.copytree(final, copy)
    (copy / "batch.json").unlink()  # e.g. a calib run output: not known to be up to date
    assert not up_to_date(copy, inputs, PARAMETERS, code)


def test_dask_local_cluster(first, fleet):
    pytest.importorskip("distributed", reason="Dask is an optional extra: calib_lib[dask]")
    root, robots, broken = fleet
    out = root / "out-dask"
    status = batch_cli(robots[0], broken, "--scheduler", "local", "--workers", "2", "--out", out)
    assert status == 1
    rows = read_summary(out)
    assert rows[robots[0].name]["status"] == "ok"
    assert rows[BROKEN]["status"] == "failed" and PEAK in rows[BROKEN]["error"]
    assert (out / robots[0].name / "batch.json").is_file() and not (out / BROKEN).exists()
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]
    # the same numbers as the local pool's run of the same dataset
    pool = json.loads((first[0] / robots[0].name / "metrics.json").read_text())
    dask = json.loads((out / robots[0].name / "metrics.json").read_text())
    assert dask["table3"] == pool["table3"] and dask["holdout"] == pool["holdout"]


PROBE = r"""
import json, nbformat, papermill
from calib_lib.workbook.batch import kernels

kernels.prepare_worker()
IPC, _ = kernels._kernel_classes()
starts = []

def manager(failures):
    class Flaky(IPC):
        async def start_kernel(self, **kw):
            starts.append(1)
            if len(starts) <= failures:
                raise RuntimeError("Kernel died before replying to kernel_info")
            return await super().start_kernel(**kw)
    return Flaky

def notebook(path, source):
    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "P", "language": "python"}
    nb.cells.append(nbformat.v4.new_code_cell(source))
    nbformat.write(nb, path)
    return path

probe = notebook("TMP/probe.ipynb", '''import json, os, threadpoolctl, numpy
from ipykernel.kernelapp import IPKernelApp
print(json.dumps({"transport": IPKernelApp.instance().transport,
    "omp": os.environ["OMP_NUM_THREADS"], "runtime": os.environ["JUPYTER_RUNTIME_DIR"],
    "threads": [i["num_threads"] for i in threadpoolctl.threadpool_info()]}))''')
failing = notebook("TMP/failing.ipynb", "raise ValueError('in a cell')")
result = {}
done = papermill.execute_notebook(probe, "TMP/out.ipynb", kernel_manager_class=manager(1),
                                  progress_bar=False)
result["kernel"] = json.loads(done.cells[0].outputs[0]["text"])
result["retried_starts"] = len(starts)
starts.clear()
try:
    papermill.execute_notebook(failing, "TMP/out2.ipynb", kernel_manager_class=manager(0),
                               progress_bar=False)
except papermill.PapermillExecutionError as err:
    result["cell_error"] = err.ename
result["cell_error_starts"] = len(starts)
starts.clear()
try:
    papermill.execute_notebook(probe, "TMP/out3.ipynb", kernel_manager_class=manager(99),
                               progress_bar=False)
except RuntimeError as err:
    result["gave_up"] = str(err)
result["gave_up_starts"] = len(starts)
result["private_dir"] = kernels.private_dir()
print("RESULT" + json.dumps(result))
"""


def test_worker_kernels_ipc_one_thread_and_retried_startups(tmp_path):
    """In a prepared worker: kernels over IPC with one thread; start-ups retried, cells never."""
    env = {k: v for k, v in os.environ.items() if k not in kernels.THREAD_VARIABLES}
    done = subprocess.run(
        [sys.executable, "-c", PROBE.replace("TMP", str(tmp_path))],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    line = [x for x in done.stdout.splitlines() if x.startswith("RESULT")]
    assert line, done.stderr[-3000:]
    result = json.loads(line[0][len("RESULT") :])
    kernel = result["kernel"]
    assert kernel["transport"] == "ipc" and kernel["omp"] == "1"
    assert kernel["runtime"] == result["private_dir"] and kernel["threads"]
    assert set(kernel["threads"]) == {1}
    assert result["retried_starts"] == 2  # failed once, then started
    assert result["cell_error"] == "ValueError" and result["cell_error_starts"] == 1
    assert "Kernel died" in result["gave_up"] and result["gave_up_starts"] == kernels.ATTEMPTS
    assert not Path(result["private_dir"]).exists()  # removed when the worker exits
