"""The whole pipeline on a recording with every fault at once: it copes and says what it found."""

import json

import nbformat
import numpy as np
from clock_truth import BLUNDER_CLOCK_S

from calib_lib import io
from calib_lib.simulate import faults, simulate, write_recording
from calib_lib.workbook import pipeline
from calib_lib.workbook.settings import RunSettings

# 5 folds, no pose-count study, no ablation
QUICK = RunSettings(cv=5, protocol="group-kfold", pose_counts=(), ablation=False)


def test_pipeline_completes_on_a_faulty_recording_and_says_so(tmp_path):
    rng = np.random.default_rng(4)
    rec = simulate("quick", seed=33, dropout=0.10, outliers=0.02, drift_ppm=100.0, stop=3.0)
    folder = write_recording(rec, tmp_path / "raw")
    t, q = faults.duplicate_samples(rng, rec.joint_t, faults.wrap_joint(rec.joint_q), 0.01)
    io.write_joints(folder / "joints.csv", *faults.swap_neighbours(rng, t, q, 0.005))
    out = pipeline.run(folder, tmp_path / "reports", QUICK)
    metrics = json.loads((out / "metrics.json").read_text())
    span = rec.joint_t[-1] - rec.joint_t[0]  # 77 s: judge the clock by its time error
    for elapsed in (0.0, span):
        error = (
            metrics["sync"]["offset_s"]
            - rec.offset_s
            + (metrics["sync"]["drift_ppm"] - 100.0) * 1e-6 * elapsed
        )
        assert abs(error) < BLUNDER_CLOCK_S  # 2 % blunders among the faults
    executed = nbformat.read(out / "notebooks" / "01_synchronize.ipynb", as_version=4)
    text = json.dumps([c.get("outputs", []) for c in executed.cells])
    assert "dropped" in text and "sorted by time" in text
    table3 = metrics["table3"]
    assert table3["calibrated"]["mae_um"]["mean"] < table3["uncalibrated"]["mae_um"]["mean"]
    assert all(np.isfinite(s["mean3d_um"]) for s in metrics["holdout"].values())
