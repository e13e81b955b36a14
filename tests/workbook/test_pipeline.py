"""Facts behind the pipeline's results that need no run: Table 3's statistics, calib
predict's errors (the docs' figures come from committed files: tests/workbook/test_docs.py)."""

import numpy as np
import pytest

from calib_lib import paper
from calib_lib.evaluate import metrics
from calib_lib.workbook.cli import main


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
