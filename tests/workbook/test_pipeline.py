"""Facts behind the pipeline's results that need no run: the README's default-run numbers,
Table 3's statistics, calib predict's errors."""

import json
import re
from pathlib import Path

import numpy as np
import pytest

from calib_lib import paper
from calib_lib.evaluate import metrics
from calib_lib.workbook.cli import main

README = Path(__file__).resolve().parents[2] / "README.md"
EXPECTED = Path(__file__).resolve().parents[1] / "data" / "expected"


def test_readme_numbers_of_the_default_run():
    """The README's default-run figures at its precision, against the committed expected
    metrics.json (which tests/e2e/test_default_run.py ties to a fresh default run to 1e-9)."""
    text = " ".join(README.read_text().split())
    m = json.loads((EXPECTED / "default-metrics.json").read_text())
    mae = re.search(r"Table 3 MAE \(mean of x, y, z\): ([\d.]+) / ([\d.]+) um", text)
    unc, cal = m["table3"]["uncalibrated"]["mae_um"], m["table3"]["calibrated"]["mae_um"]
    assert mae.groups() == (f"{unc['mean']:.1f}", f"{cal['mean']:.1f}")
    held = re.search(r"MAE ([\d.]+) / ([\d.]+) um, mean 3D error ([\d.]+) / ([\d.]+) um", text)
    nominal, mlssvr = m["holdout"]["nominal"], m["holdout"]["mlssvr"]
    assert held.groups() == (
        f"{nominal['mae_um']['mean']:.1f}",
        f"{mlssvr['mae_um']['mean']:.1f}",
        f"{nominal['mean3d_um']:.0f}",
        f"{mlssvr['mean3d_um']:.0f}",
    )
    sync_line = re.search(r"seed 0: offset within ([\d.]+) ms, (\d+) static samples in (\d+)", text)
    assert sync_line.groups()[1:] == (str(m["sync"]["static_count"]), "38")
    assert float(sync_line.group(1)) == 0.15  # unit/sync/test_sync.py checks it against the truth


def test_predict_errors_name_the_file(tmp_path, capsys):
    assert (
        main(
            [
                "predict",
                str(tmp_path / "missing.json"),
                "--joints",
                "x.csv",
                "--out",
                str(tmp_path / "p.csv"),
            ]
        )
        == 2
    )
    assert "missing.json: file not found" in capsys.readouterr().err


def test_table3_sigma_mean_is_quadratic():
    """The paper's per-axis sigma reproduce its Mean row as a quadratic mean."""
    for column in ("calibrated", "uncalibrated"):
        sigma = paper.TABLE3[column]["sigma_um"]
        quadratic = np.sqrt(np.mean([sigma[a] ** 2 for a in "xyz"]))
        assert quadratic == pytest.approx(sigma["mean"], abs=0.15)
    errors = np.array([[3.0, -4.0, 0.0], [-3.0, 4.0, 12.0]]) * 1e-6
    stats = metrics.axis_stats(errors, np.zeros((2, 3)))
    assert stats["mae_um"] == pytest.approx({"x": 3.0, "y": 4.0, "z": 6.0, "mean": 13 / 3})
    assert stats["sigma_um"]["z"] == pytest.approx(np.sqrt(72.0))
    assert stats["sigma_um"]["mean"] == pytest.approx(np.sqrt((9 + 16 + 72) / 3))
    full = metrics.error_stats(errors, np.zeros((2, 3)))
    assert full["mean3d_um"] == pytest.approx((5.0 + 13.0) / 2)
    assert full["max_um"] == pytest.approx(13.0)
