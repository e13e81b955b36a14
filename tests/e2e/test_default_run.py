"""Whole runs of the default settings: each notebook alone on a fresh clone, calib run on the
default dataset against the committed expected results, and a run with 30 poses."""

import json
import subprocess
from pathlib import Path

import numpy as np
import papermill
import pytest

from calib_lib import config
from calib_lib.simulate import simulate, write_recording
from calib_lib.workbook import metrics_file, pipeline
from calib_lib.workbook.steps import inputs

NOTEBOOKS = sorted(config.NOTEBOOKS_DIR.glob("*.ipynb"))
EXPECTED = Path(__file__).resolve().parents[1] / "data" / "expected"


def _fresh_clone(tmp_path) -> Path:
    """The tracked files of the working tree in a new folder (a clone with this change)."""
    root = config.PROJECT_ROOT
    files = subprocess.run(
        ["git", "-C", str(root), "ls-files", "-co", "--exclude-standard"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    clone = tmp_path / "clone"
    for name in files:
        if (root / name).is_file():
            (clone / name).parent.mkdir(parents=True, exist_ok=True)
            (clone / name).write_bytes((root / name).read_bytes())
    return clone


@pytest.mark.parametrize("notebook", [p.stem for p in NOTEBOOKS])
def test_each_notebook_runs_alone_with_its_defaults_on_a_fresh_clone(
    notebook, tmp_path, monkeypatch
):
    clone = _fresh_clone(tmp_path)
    monkeypatch.setenv("PYTHONPATH", str(clone))  # the kernel imports the clone's calib_lib
    papermill.execute_notebook(
        str(clone / "notebooks" / f"{notebook}.ipynb"),
        str(tmp_path / "out.ipynb"),
        kernel_name=pipeline.KERNEL,
        cwd=str(clone / "notebooks"),
        progress_bar=False,
    )
    default = inputs.DEFAULT_ISO_TEST if notebook == "05_iso9283" else inputs.DEFAULT_DATASET
    run = clone / "reports" / default
    expected = {
        "00_derive_kinematics": [],
        "01_synchronize": ["static/sync.json", "static/poses.csv"],
        "02_fit_mlssvr": ["models/mlssvr.json", "tables/hyperparameters.csv"],
        "03_figures_table3": ["figures/fig11.png", "table3.csv", "heldout/mlssvr.csv"],
        "04_beyond_the_paper": ["beyond/tables/models.csv", "models/hybrid.json"],
        "05_iso9283": ["iso9283.csv", "iso9283.png"],
    }[notebook]
    for name in expected:
        assert (run / name).is_file(), name


def _relative_difference(a, b, path=""):
    """Largest relative difference of the numbers of two JSON values (keys must agree)."""
    if isinstance(a, dict):
        assert set(a) == set(b), (path, set(a) ^ set(b))
        return max((_relative_difference(a[k], b[k], f"{path}/{k}") for k in a), default=0.0)
    if isinstance(a, list):
        assert len(a) == len(b), path
        return max(
            (_relative_difference(x, y, path) for x, y in zip(a, b, strict=True)), default=0.0
        )
    if isinstance(a, float) or isinstance(b, float):
        return abs(a - b) / max(abs(a), abs(b), 1e-300)
    assert a == b, (path, a, b)
    return 0.0


def test_default_run_equals_the_committed_expected_results(tmp_path, capfd, monkeypatch):
    """``calib run`` on the default dataset: progress and one warning on the console (the
    paper's MLS-SVR, held out, worse than the nominal model: issue 30's warnings that
    matter); its
    metrics.json and table3.csv as committed before the workbook layer was rebuilt
    (provenance aside; ``beyond.compensation`` since issue 17's compensation; the
    scenario's realism, the auto method and the hybrid's extended search since issue
    15; the sync's drift factor since issue 18: drift -0.0132 ppm for -0.0137, every
    other figure within 3e-6 relative, table3.csv unchanged; since issue 28 the
    held-out figures of 10 group folds, not one fold per waypoint of its 38; since issue
    30 an empty ``plausibility``: no implausible fitted value; since issue 29 the hybrid's
    kernel faded outside a training fold's joint ranges: its held-out and compensation
    figures within 2e-6 relative), to 1e-9 relative. The
    folds run on 2 worker processes (``calib_lib.parallel``); the expected copy was made
    in one."""
    from calib_lib.workbook.cli import main

    monkeypatch.setenv("CALIB_WORKERS", "2")

    folder = write_recording(simulate("paper", seed=0), tmp_path / "raw")
    assert main(["run", str(folder), "--out", str(tmp_path / "reports")]) == 0
    console = capfd.readouterr()
    warned = [line for line in console.err.splitlines() if line.strip()]
    assert len(warned) == 1 and warned[0].startswith("warning: mlssvr: held-out mean 3D error")
    progress = [line for line in console.out.splitlines() if " ... " in line]
    assert [line.split(":")[0] for line in progress] == [p.stem for p in NOTEBOOKS[:5]]
    out = tmp_path / "reports" / "sim-paper-seed0"
    got = json.loads((out / "metrics.json").read_text())
    want = json.loads((EXPECTED / "default-metrics.json").read_text())
    got.pop("provenance"), want.pop("provenance")
    assert _relative_difference(got, want) < 1e-9
    assert (out / "table3.csv").read_text() == (EXPECTED / "default-table3.csv").read_text()
    for name in ("figures/pose_count_study.png", "tables/pose_count_study.csv"):
        assert (out / "beyond" / name).is_file(), name  # the studies the quick runs skip
    assert len(got["beyond"]["auto"]["ablation"]) > 2


def test_thirty_poses_run_with_the_geometric_models_and_a_reported_mlssvr_skip(tmp_path, capsys):
    """Fewer poses than MLS-SVR's 40 regressors: every other model runs, MLS-SVR is skipped."""
    from beyond_data import general_joints, measure, true_robot, write_static_dataset

    from calib_lib.workbook.cli import main

    robot, true_model = true_robot(seed=5)
    samples = measure(true_model, general_joints(np.random.default_rng(6), 30))
    folder = write_static_dataset(tmp_path / "thirty", samples, "ur5", robot.tool)
    # 5 folds for 30 groups; without the simulated studies, which do not read the data
    quick = ["--cv", "5", "--protocol", "group-kfold", "--pose-counts", "", "--no-ablation"]
    assert main(["run", str(folder), *quick, "--out", str(tmp_path / "out")]) == 0
    capsys.readouterr()
    metrics = metrics_file.read(tmp_path / "out" / "thirty" / "metrics.json")
    assert metrics["hyperparameters"]["skipped"].startswith("MLS-SVR not identifiable: 30 ")
    assert set(metrics["holdout"]) == {"nominal", "geometric", "hybrid", "auto"}
    assert metrics["holdout"]["geometric"]["n"] == 30
    assert "calibrated" not in metrics["table3"]
    assert metrics["plausibility"] == []  # the declared tool and robot are the true ones
    models_table = (tmp_path / "out" / "thirty" / "beyond" / "tables" / "models.csv").read_text()
    assert "mlssvr" not in models_table and "geometric" in models_table
    html = (tmp_path / "out" / "thirty" / "report.html").read_text()
    assert "MLS-SVR not identifiable: 30 static samples" in html
