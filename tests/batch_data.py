"""The datasets and helpers of the calib batch tests (tests/workbook and tests/e2e)."""

import csv
import shutil
from pathlib import Path

import yaml

from calib_lib.simulate import simulate_fleet
from calib_lib.workbook.cli import main
from calib_lib.workbook.settings import RunSettings

PARAMETERS = RunSettings(  # quick runs
    cv=5, protocol="group-kfold", pose_counts=(), ablation=False
).parameters()
BROKEN = "broken-run"
PEAK = "no clear correlation peak"


def read_summary(out: Path) -> dict[str, dict]:
    with open(out / "summary.csv", newline="") as handle:
        return {r["dataset"]: r for r in csv.DictReader(handle)}


def batch_cli(*args) -> int:
    """calib batch ... through main(); its exit status (SystemExit(1) when a dataset failed)."""
    try:
        quick = ["--cv", "5", "--protocol", "group-kfold", "--pose-counts", "", "--no-ablation"]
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


def fleet_datasets(root: Path, count: int = 4) -> tuple[Path, list[Path], Path]:
    """(root, ``count`` quick fleet robots simulated into root/raw, a broken dataset beside
    them)."""
    robots = simulate_fleet(count, seed=5, out=root / "raw", scenario="quick")
    return root, robots, broken_dataset(root / "raw", robots[0], robots[1])
