"""calib batch's parts without a notebook: the fleet simulator, dataset names and globs, a
dataset that fails before its kernel, a dead pool worker, one-line messages. (The batch runs
on kernels: tests/e2e/test_batch_runs.py.)"""

import shutil
import sys
import threading
from pathlib import Path

import pytest
import yaml
from batch_data import PARAMETERS, PEAK, batch_cli, fleet_datasets, read_summary

from calib_lib import config
from calib_lib.errors import DatasetError, UsageError
from calib_lib.simulate import fleet_members
from calib_lib.workbook.batch import jobs, run_batch, summary
from calib_lib.workbook.cli import main


@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    return fleet_datasets(tmp_path_factory.mktemp("batch"))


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


def test_the_code_fingerprint_covers_the_whole_package_and_the_notebooks():
    """Every file of calib_lib counts (a change to the sync or a model reruns a batch), by its
    path below the project, and every notebook."""
    names = {name for name, _ in jobs.fingerprinted_files()}
    package = Path(jobs.__file__).resolve().parents[2]
    every = {f"calib_lib/{p.relative_to(package)}" for p in package.rglob("*.py")}
    assert every <= names and "calib_lib/sync/clock.py" in names
    assert {n for n in names if n.startswith("notebooks/")} == {
        f"notebooks/{p.name}" for p in config.NOTEBOOKS_DIR.glob("*.ipynb")
    }


def test_the_summary_replaces_only_an_earlier_summary(tmp_path):
    rows = [jobs.row("a", "failed", "boom", source="x")]
    for name in (None, *summary.FILES):
        summary.write_csv(rows, tmp_path / summary.CSV)
        summary.write_html(rows, tmp_path / summary.HTML, f"Batch summary: {tmp_path.name}")
        if name is None:
            summary.check_outputs(tmp_path)  # its own earlier files: replaced
            continue
        (tmp_path / name).write_text("a user's own file\n")
        with pytest.raises(UsageError, match=f"{name}: exists and is not a batch summary"):
            summary.check_outputs(tmp_path)
