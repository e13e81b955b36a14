"""The whole pipeline through papermill on small simulated data and the real UR5 data, and
calib fit / predict on its outputs."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from clock_truth import CLOCK_S
from conftest import robot_positions

from calib_lib import config, io
from calib_lib.calibrate import models
from calib_lib.errors import DatasetError
from calib_lib.evaluate import metrics
from calib_lib.io.truth import read_truth
from calib_lib.simulate import simulate, write_recording
from calib_lib.workbook import pipeline
from calib_lib.workbook.cli import main
from calib_lib.workbook.settings import RunSettings

AXES_KEYS = {"x", "y", "z", "mean"}


STAT_KEYS = {"mae_um", "mean3d_um", "rms_um", "p95_um", "max_um", "n"}
BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "results"


def _horn_registration(src, dst):
    """Rigid (R, t) with dst ~ src @ R.T + t by Horn's unit quaternion (1987): a second
    method beside the code's SVD (Kabsch)."""
    a, b = src - src.mean(axis=0), dst - dst.mean(axis=0)
    (xx, xy, xz), (yx, yy, yz), (zx, zy, zz) = a.T @ b
    n = np.array(
        [
            [xx + yy + zz, yz - zy, zx - xz, xy - yx],
            [yz - zy, xx - yy - zz, xy + yx, zx + xz],
            [zx - xz, xy + yx, -xx + yy - zz, yz + zy],
            [xy - yx, zx + xz, yz + zy, -xx - yy + zz],
        ]
    )
    w, x, y, z = np.linalg.eigh(n)[1][:, -1]
    rotation = np.array(
        [
            [w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (y * x + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
            [2 * (z * x - w * y), 2 * (z * y + w * x), w * w - x * x - y * y + z * z],
        ]
    )
    return rotation, dst.mean(axis=0) - src.mean(axis=0) @ rotation.T


def _uncalibrated(robot, q, xyz, fit_rows):
    """The uncalibrated FK: an independent DH chain registered by Horn's method (m)."""
    positions = robot_positions(robot, q)
    rotation, translation = _horn_registration(positions[fit_rows], xyz[fit_rows])
    return positions @ rotation.T + translation


def _percentile_95(values):
    """The 95th percentile by linear interpolation between order statistics, by hand."""
    ordered = sorted(values)
    rank = 0.95 * (len(ordered) - 1)
    low = int(rank)
    high = min(low + 1, len(ordered) - 1)
    return ordered[low] + (rank - low) * (ordered[high] - ordered[low])


def _axis_stats_by_hand(predicted, measured):
    """Table 3's statistics in plain numpy (um): MAE per axis and their mean, sigma per
    axis (RMS) and their quadratic mean."""
    error = (predicted - measured) * 1e6
    mae = np.abs(error).mean(axis=0)
    sigma = np.sqrt((error**2).mean(axis=0))
    return {
        "mae_um": {**dict(zip("xyz", mae, strict=True)), "mean": mae.sum() / 3},
        "sigma_um": {**dict(zip("xyz", sigma, strict=True)), "mean": np.sqrt(sigma @ sigma / 3)},
    }


def _heldout_stats_by_hand(predicted, measured):
    """Held-out statistics in plain numpy (um) on the rows that were held out."""
    tested = np.isfinite(predicted).all(axis=1)
    error = (predicted[tested] - measured[tested]) * 1e6
    norm = np.sqrt((error**2).sum(axis=1))
    mae = np.abs(error).mean(axis=0)
    return {
        "mae_um": {**dict(zip("xyz", mae, strict=True)), "mean": mae.sum() / 3},
        "mean3d_um": norm.sum() / len(norm),
        "rms_um": np.sqrt((norm**2).sum() / len(norm)),
        "p95_um": _percentile_95(norm),
        "max_um": max(norm),
        "n": len(norm),
    }


def _close(got, want, rel, path=""):
    """Every number of want equals got's to rel (keys of want must be in got)."""
    if isinstance(want, dict):
        for key, value in want.items():
            _close(got[key], value, rel, f"{path}/{key}")
    else:
        assert got == pytest.approx(want, rel=rel), path


def check_run_against_independent_numbers(out, samples, robot, recomputed_heldout=("nominal",)):
    """table3.csv, metrics.json and the report's tables of a run, recomputed from the saved
    models, held-out predictions and the measurements with plain numpy."""
    m = json.loads((out / "metrics.json").read_text())
    fit_rows = np.arange(len(samples)) if samples.split is None else samples.split == "train"
    q, xyz = samples.q[fit_rows], samples.xyz[fit_rows]
    uncalibrated = _uncalibrated(robot, samples.q, samples.xyz, fit_rows)[fit_rows]
    calibrated = models.load(out / "models" / "mlssvr.json").predict(q)
    want = {
        "uncalibrated": _axis_stats_by_hand(uncalibrated, xyz),
        "calibrated": _axis_stats_by_hand(calibrated, xyz),
    }
    _close(m["table3"], want, rel=1e-6)  # two registrations agree to rounding
    table = pd.read_csv(out / "table3.csv", index_col=[0, 1])
    html = (out / "report.html").read_text()
    for index, label in (("mae_um", "MAE"), ("sigma_um", "sigma")):
        for axis in ("x", "y", "z", "mean"):
            row = (label, "Mean" if axis == "mean" else axis.upper())
            for column in ("calibrated", "uncalibrated"):
                value = want[column][index][axis]
                assert table.loc[row, f"{column}_um"] == pytest.approx(value, abs=0.0051), row
                assert f"<td>{value:.1f}</td>" in html, (row, column, value)
    for model, stats in m["holdout"].items():
        predicted = pd.read_csv(out / "heldout" / f"{model}.csv").to_numpy(dtype=float)
        expected = _heldout_stats_by_hand(predicted, samples.xyz)
        _close(stats, expected, rel=1e-9)
        assert stats["n"] == expected["n"]
        if model in ("nominal", "mlssvr"):
            for key in ("mean3d_um", "rms_um", "p95_um", "max_um"):
                assert f"<td>{expected[key]:.1f}</td>" in html, (model, key)
    folds = json.loads((out / "heldout" / "nominal.folds.json").read_text())
    predicted = pd.read_csv(out / "heldout" / "nominal.csv").to_numpy(dtype=float)
    for test in folds:  # the held-out file itself: each fold by a registration without it
        train = np.setdiff1d(np.arange(len(samples)), test)
        again = _uncalibrated(robot, samples.q, samples.xyz, train)[test]
        assert np.abs(again - predicted[test]).max() < 1e-9
    return m


@pytest.fixture(scope="module")
def quick_run(quick_dataset, quick_calib_run):
    """A quick simulated recording and the pipeline's output for it (``calib run --cv 5``)."""
    reports, status, _, stderr = quick_calib_run(0o022)
    assert status == 0, stderr
    return quick_dataset, reports / quick_dataset.name, reports.parent


def test_pipeline_writes_every_output(quick_run):
    folder, out, root = quick_run
    assert out == root / "reports" / folder.name
    for name in (
        "report.html",
        "metrics.json",
        "table3.csv",
        "table3.md",
        "models/nominal.json",
        "models/mlssvr.json",
        "tables/hyperparameters.csv",
        "tables/coefficients.csv",
        "static/poses.csv",
        "static/sync.json",
    ):
        assert (out / name).is_file(), name
    assert sorted(p.name for p in (out / "figures").iterdir()) == [
        f"fig{n:02d}.png" for n in range(6, 12)
    ]
    assert sorted(p.stem for p in (out / "notebooks").iterdir()) == [
        "00_derive_kinematics",
        "01_synchronize",
        "02_fit_mlssvr",
        "03_figures_table3",
        "04_beyond_the_paper",
    ]
    assert not [p for p in out.parent.iterdir() if p.name.startswith(".")]


def test_metrics_keys_and_values(quick_run):
    folder, out, root = quick_run
    m = json.loads((out / "metrics.json").read_text())
    assert m["dataset"] == folder.name and m["data"] == "simulated" and m["robot"] == "ur5"
    truth = read_truth(folder).spec["clock"]
    assert abs(m["sync"]["offset_s"] - truth["offset_s"]) < CLOCK_S
    assert m["sync"]["static_count"] == len(io.load_dataset(out / "static").poses.q)
    for column in ("uncalibrated", "calibrated"):
        assert set(m["table3"][column]) == {"mae_um", "sigma_um"}
        assert set(m["table3"][column]["mae_um"]) == AXES_KEYS
    assert set(m["holdout"]) == {"nominal", "mlssvr", "geometric", "hybrid", "auto"}
    for stats in m["holdout"].values():
        assert set(stats) == STAT_KEYS and set(stats["mae_um"]) == AXES_KEYS
    # the numbers themselves: test_numbers_equal_an_independent_computation


def test_numbers_equal_an_independent_computation(quick_run):
    """Table 3, the held-out statistics and the report's tables of the quick run."""
    _, out, _ = quick_run
    static = io.load_dataset(out / "static")
    m = check_run_against_independent_numbers(out, static.poses, static.robot)
    assert m["holdout"]["nominal"]["n"] == len(static.poses)  # every point held out once


@pytest.fixture(scope="module")
def real_run(tmp_path_factory):
    """The pipeline on the committed real UR5 dataset, without the simulated pose-count study
    and the ablation (tests/unit/calibrate/test_selection.py covers it)."""
    out = tmp_path_factory.mktemp("real")
    return pipeline.run(config.REAL_UR5_DIR, out, RunSettings(pose_counts=(), ablation=False))


def test_real_dataset_numbers_equal_an_independent_computation(real_run):
    data = io.load_dataset(config.REAL_UR5_DIR)
    m = check_run_against_independent_numbers(real_run, data.poses, data.robot)
    assert m["data"] == "measured" and m["holdout_protocol"] == "group-kfold"
    assert m["holdout"]["nominal"]["n"] == len(data.poses) == 1000
    # the docs' held-out table of the real UR5 (benchmarks/results/accuracy.json, written by
    # benchmarks/bench_accuracy.py on the same folds) is this run's, at its 0.1 um
    bench = json.loads((BENCH / "accuracy.json").read_text())["real-ur5-jacobi2025"]
    for label, stats in m["holdout"].items():
        assert stats["mean3d_um"] == pytest.approx(bench[label]["mean3d_um"], abs=0.05), label


def test_table3_and_report_say_which_data(quick_run):
    _, out, _ = quick_run
    table = pd.read_csv(out / "table3.csv", index_col=[0, 1])
    assert list(table.columns) == [
        "calibrated_um",
        "uncalibrated_um",
        "paper_calibrated_um",
        "paper_uncalibrated_um",
    ]
    assert table.loc[("MAE", "Mean"), "paper_uncalibrated_um"] == 71.9
    assert "SIMULATED data" in (out / "table3.md").read_text()
    html = (out / "report.html").read_text()
    assert "SIMULATED data (not a measurement)" in html
    assert html.count("data:image/png;base64") >= 9  # figures 6-11 and more, embedded
    assert "import numpy" not in html  # code hidden


def test_static_dataset_skips_synchronisation(quick_run, tmp_path):
    _, out, _ = quick_run
    quick = RunSettings(cv=5, protocol="group-kfold", pose_counts=(), ablation=False)
    static = pipeline.run(out / "static", tmp_path, quick)
    notebooks = sorted(p.stem for p in (static / "notebooks").iterdir())
    assert "01_synchronize" not in notebooks and len(notebooks) == 4
    m = json.loads((static / "metrics.json").read_text())
    assert "sync" not in m and m["holdout_protocol"] == "group-kfold"


def test_failed_run_leaves_no_output(quick_run, tmp_path):
    folder, _, root = quick_run
    other = write_recording(simulate("quick", seed=12), tmp_path / "other")
    broken = tmp_path / "broken"
    broken.mkdir()
    spec = yaml.safe_load((folder / "dataset.yaml").read_text())
    spec["joints"]["file"] = str(folder / spec["joints"]["file"])
    spec["tracker"]["file"] = str(other / spec["tracker"]["file"])  # another run's tracker
    (broken / "dataset.yaml").write_text(yaml.safe_dump(spec))
    with pytest.raises(DatasetError, match="no clear correlation peak"):
        pipeline.run(broken, tmp_path / "reports")
    assert not (tmp_path / "reports").exists() or not list((tmp_path / "reports").iterdir())


def test_fit_and_predict_round_trip(quick_run, tmp_path, capsys):
    _, out, _ = quick_run
    static = io.load_dataset(out / "static")
    samples = static.poses
    for method in ("nominal", "mlssvr"):
        model_file = tmp_path / f"{method}.json"
        assert (
            main(
                [
                    "fit",
                    str(out / "static"),
                    "--method",
                    method,
                    "--out",
                    str(model_file),
                    "--cv",
                    "5",
                ]
            )
            == 0
        )
        model = models.load(model_file)
        joints = tmp_path / "joints.csv"
        pd.DataFrame(np.degrees(samples.q), columns=[f"q{i}" for i in range(1, 7)]).to_csv(
            joints, index=False
        )
        predictions = tmp_path / f"{method}.csv"
        assert (
            main(
                [
                    "predict",
                    str(model_file),
                    "--joints",
                    str(joints),
                    "--angle-unit",
                    "deg",
                    "--out",
                    str(predictions),
                ]
            )
            == 0
        )
        lines = predictions.read_text().splitlines()
        assert lines[0] == "x,y,z,inside_measured_range" and len(lines) == len(samples) + 1
        assert len(lines[1].split(",")[0].split(".")[1]) >= 6
        table = pd.read_csv(predictions)
        assert (table["inside_measured_range"] == 1).all()  # the fitted samples themselves
        written = table[["x", "y", "z"]].to_numpy() * 1e-3
        assert np.abs(written - model.predict(samples.q)).max() < 1e-9
        error = metrics.axis_stats(written, samples.xyz)["mae_um"]["mean"]
        assert error < (30.0 if method == "mlssvr" else 200.0)
    capsys.readouterr()


def test_fit_a_recording_synchronises_it(quick_run, tmp_path, capsys):
    folder, _, _ = quick_run
    assert main(["fit", str(folder), "--method", "nominal", "--out", str(tmp_path / "m.json")]) == 0
    assert "fitted to" in capsys.readouterr().out
    assert models.load(tmp_path / "m.json").method == "nominal"


def test_split_column_fits_only_train_rows(quick_run, tmp_path, capsys):
    _, out, _ = quick_run
    static = io.load_dataset(out / "static")
    poses = static.poses
    split = np.where(poses.group % 3 == 0, "test", "train")
    target = tmp_path / "split"
    target.mkdir()
    io.write_poses(target / "poses.csv", poses.q, poses.xyz, group=poses.group, split=split)
    spec = dict(static.spec)
    io.write_dataset_yaml(target, spec)
    assert main(["fit", str(target), "--method", "nominal", "--out", str(tmp_path / "n.json")]) == 0
    assert f"fitted to {int((split == 'train').sum())} static samples" in capsys.readouterr().out


def test_same_inputs_and_seed_give_the_same_bytes(quick_run, quick_calib_run):
    """Determinism: Table 3, metrics.json (it holds no times) and every figure, byte by byte,
    of a second run in another process (test_console's run with another umask)."""
    folder, out, _ = quick_run
    reports, status, _, stderr = quick_calib_run(0o027)
    assert status == 0, stderr
    again = reports / folder.name
    files = ["table3.csv", "table3.md", "metrics.json"] + [
        f"figures/fig{n:02d}.png" for n in range(6, 12)
    ]
    for name in files:
        assert (again / name).read_bytes() == (out / name).read_bytes(), name
    provenance = json.loads((again / "metrics.json").read_text())["provenance"]
    assert set(provenance) == {"workbook_version", "git", "packages", "parameters", "inputs_sha256"}
    assert set(provenance["inputs_sha256"]) == {"dataset.yaml", "joints.csv", "tracker.csv"}
    assert provenance["parameters"]["cv"] == 5
