"""calib batch: a local pool and a Dask LocalCluster on quick simulated robots, and its parts.

Full pipeline runs are few (each takes 12-25 s): one batch of 4 fleet robots
plus 1 broken dataset on 2 workers, a second run of it that skips the 4, and
a Dask LocalCluster batch of 2 datasets. Everything else is cheap.
"""

import csv
import json
import os
import shutil
import subprocess
import sys
import threading
from pathlib import Path

import pytest
import yaml

from calib_lib import io
from calib_lib.errors import DatasetError
from calib_lib.simulate import fleet_members, simulate_fleet
from calib_lib.workbook import provenance
from calib_lib.workbook.batch import code_fingerprint, jobs, kernels, run_batch, summary, up_to_date
from calib_lib.workbook.cli import main
from calib_lib.workbook.settings import RunSettings

PARAMETERS = RunSettings(cv=5, pose_counts=(), ablation=False).parameters()  # quick runs
BROKEN = "broken-run"
PEAK = "no clear correlation peak"


def read_summary(out: Path) -> dict[str, dict]:
    with open(out / "summary.csv", newline="") as handle:
        return {r["dataset"]: r for r in csv.DictReader(handle)}


def batch_cli(*args) -> int:
    """calib batch ... through main(); its exit status (SystemExit(1) when a dataset failed)."""
    try:
        quick = ["--cv", "5", "--pose-counts", "", "--no-ablation"]
        return main(["batch", "--no-progress", *quick, *map(str, args)])
    except SystemExit as stop:
        return stop.code


def broken_dataset(raw: Path, joints_of: Path, tracker_of: Path) -> Path:
    """A dataset whose tracker file belongs to another run: its synchronisation must fail."""
    folder = raw / BROKEN
    folder.mkdir()
    shutil.copy(joints_of / "joints.csv", folder)
    shutil.copy(tracker_of / "tracker.csv", folder)
    spec = yaml.safe_load((joints_of / "dataset.yaml").read_text())
    spec["name"] = BROKEN
    (folder / "dataset.yaml").write_text(yaml.safe_dump(spec, sort_keys=False))
    return folder


@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    root = tmp_path_factory.mktemp("batch")
    robots = simulate_fleet(4, seed=5, out=root / "raw", scenario="quick")
    return root, robots, broken_dataset(root / "raw", robots[0], robots[1])


@pytest.fixture(scope="module")
def first(fleet):
    """The batch of the 4 robots and the broken dataset, 2 workers (4 datasets on 2 kernels)."""
    root, robots, broken = fleet
    out = root / "out"
    status = batch_cli(*robots, broken, "--workers", "2", "--out", out)
    kept = root / "first-summary"  # the second run rewrites the summary
    kept.mkdir()
    for name in ("summary.csv", "summary.html"):
        shutil.copy(out / name, kept)
    return out, status, kept


def test_fleet_robots_differ_and_are_reproducible(fleet, tmp_path):
    root, robots, _ = fleet
    assert [r.name for r in robots] == [f"fleet-5-{k}" for k in range(4)]
    members = fleet_members(12, seed=5)
    assert len({m.name for m in members}) == 12 and members[0].name == "fleet-5-00"
    assert len({m.offset_s for m in members}) == 12 and len({m.drift_ppm for m in members}) == 12
    assert {m.noise for m in members} == {"typical", "mpe"}
    truths = [yaml.safe_load((root / "raw" / f"{r.name}.truth.yaml").read_text()) for r in robots]
    offsets = {t["clock"]["offset_s"] for t in truths}
    assert len(offsets) == 4
    assert main(["simulate-fleet", "--n", "1", "--seed", "5", "--out", str(tmp_path)]) == 0
    for name in ("dataset.yaml", "joints.csv", "tracker.csv"):
        assert (tmp_path / "fleet-5-0" / name).read_bytes() == (robots[0] / name).read_bytes()
    assert main(["simulate-fleet", "--n", "1", "--seed", "5", "--out", str(tmp_path)]) == 2


def test_four_complete_outputs_and_one_failure(first, fleet):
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
    assert "4 ok, 0 skipped (up to date),\n1 failed" in page and PEAK in page
    assert f'<a href="{robots[0].name}/report.html">' in page
    assert "<script" not in page and "http" not in page  # self-contained


def test_second_run_skips_the_up_to_date(first, fleet):
    out, _, _ = first
    _, robots, broken = fleet

    def stamps():  # every file of the four outputs: a skipped dataset is not run again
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
    assert [rows[r.name]["status"] for r in robots] == ["skipped"] * 4
    assert rows[BROKEN]["status"] == "failed" and PEAK in rows[BROKEN]["error"]
    assert rows[robots[0].name]["table3_calibrated_mae_um"] != ""  # numbers of the output
    assert stamps() == before and len(before) > 4 * 30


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


def test_duplicate_names_stop_the_batch_before_it_starts(fleet, tmp_path):
    _, robots, _ = fleet
    twin = tmp_path / "elsewhere" / robots[0].name
    shutil.copytree(robots[0], twin)
    with pytest.raises(DatasetError, match="names must be unique"):
        run_batch([robots[0], twin], tmp_path / "out", progress=False)
    assert not (tmp_path / "out" / "summary.csv").exists()
    assert batch_cli(robots[0], twin, "--out", tmp_path / "out") == 2


def test_unreadable_dataset_fails_without_a_kernel(fleet, tmp_path, capfd):
    _, robots, _ = fleet
    folder = tmp_path / "no-tracker"
    shutil.copytree(robots[0], folder)
    (folder / "tracker.csv").unlink()
    result = run_batch([folder], tmp_path / "out", workers=2, progress=True)
    assert result.exit_status == 1 and result.counts == {"ok": 0, "failed": 1, "skipped": 0}
    assert "tracker.csv" in result.rows[0]["error"]
    assert read_summary(tmp_path / "out")["no-tracker"]["status"] == "failed"
    assert "1/1" in capfd.readouterr().err  # the progress bar, on stderr


def test_glob_keeps_dataset_folders(fleet):
    root, robots, broken = fleet
    from calib_lib.workbook.batch import find_datasets

    found = find_datasets([robots[0]], [str(root / "raw" / "*")])
    assert found[0] == robots[0] and sorted(found[1:]) == sorted([*robots[1:], broken])
    with pytest.raises(DatasetError, match="matches no dataset"):
        find_datasets([], [str(root / "raw" / "*.truth.yaml")])
    with pytest.raises(ValueError, match="no datasets"):
        find_datasets([], [])


def test_missing_dask_says_how_to_install(monkeypatch, fleet, tmp_path):
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(ValueError, match=r"pip install calib_lib\[dask\]"):
        run_batch([fleet[1][0]], tmp_path, scheduler="local", progress=False)


def test_one_line_messages():
    err = DatasetError("/data/x/tracker.csv", "no clear correlation peak")
    assert jobs.one_line(err) == "/data/x/tracker.csv: no clear correlation peak"
    assert jobs.one_line(RuntimeError("first\n  second\n")) == "RuntimeError: first second"

    class CellError(Exception):  # what papermill.PapermillExecutionError carries
        ename, evalue = "ZeroDivisionError", "division by zero"

    assert jobs.one_line(CellError("traceback...")) == "ZeroDivisionError: division by zero"
    columns = summary.columns_of([{"holdout_mlssvr_mean3d_um": 1, "holdout_nominal_mean3d_um": 2}])
    assert columns.index("holdout_nominal_mean3d_um") < columns.index("holdout_mlssvr_mean3d_um")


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


def test_a_dead_worker_fails_only_its_own_dataset(fleet, tmp_path, monkeypatch):
    """A worker killed mid-run breaks the pool: its jobs run again, one process each.

    The kills are synchronised on the pools themselves: a worker of the first pool is
    killed right after both jobs were submitted to it, and the worker of the first
    isolated re-run right after its job was; each job takes seconds, so neither can
    have finished."""
    from calib_lib.workbook.batch import engines
    from calib_lib.workbook.batch.jobs import Job

    broken = str(fleet[2])
    batch_jobs = [Job(broken, name, str(tmp_path), PARAMETERS) for name in ("first", "second")]
    real_pool, lock, pools, killed = engines._pool, threading.Lock(), [], []

    def pool_that_loses_a_worker(workers, scratch):
        pool = real_pool(workers, scratch)
        with lock:
            pools.append(pool)
            index = len(pools)  # 1: the pool of both jobs, 2: the first isolated re-run
        submitted, real_submit = [], pool.submit

        def submit(*args, **kwargs):
            future = real_submit(*args, **kwargs)
            submitted.append(future)
            if index <= 2 and len(submitted) == (2 if index == 1 else 1):
                victim = next(iter(pool._processes.values()))
                victim.kill()
                killed.append(victim.pid)
            return future

        pool.submit = submit
        return pool

    monkeypatch.setattr(engines, "_pool", pool_that_loses_a_worker)
    rows = list(engines.run_local(batch_jobs, 2))
    assert len(killed) == 2 and len(pools) == 3  # the pool, then one per job
    errors = sorted(r["error"] for r in rows)
    assert sorted(r["dataset"] for r in rows) == ["first", "second"]
    assert {r["status"] for r in rows} == {"failed"}
    assert errors[0].startswith(broken) and PEAK in errors[0]  # ran again: its own error
    assert errors[1] == engines.CRASHED
