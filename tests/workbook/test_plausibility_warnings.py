"""Warnings that matter reach the user (issues 29, 30): a tool offset 15 mm off printed by
``calib fit``, in parameters.json, metrics.json and first in the report's summary; a model
worse after calibration than before in the summary; a correct dataset gets none. Point 8's
tables: the auto gains in percent, the ablation's fold spread of one fold, the split's
wording."""

import json

import numpy as np
import pandas as pd
import pytest
from beyond_data import TOOL, general_joints, measure, true_robot, write_static_dataset

from calib_lib.evaluate import validation
from calib_lib.workbook import describe, metrics_file, summary_page
from calib_lib.workbook.cli import main
from calib_lib.workbook.folder import RunFolder

TOOL_ERROR_M = 0.015


def _dataset(folder, tool_z: float):
    """A static UR5 dataset of 60 general poses of a true robot whose tool is TOOL, its
    dataset.yaml declaring the tool point (0, 0, tool_z) m."""
    _, true_model = true_robot(seed=16)
    samples = measure(true_model, general_joints(np.random.default_rng(17), 60))
    return write_static_dataset(folder, samples, "ur5", (0.0, 0.0, tool_z)), true_model


@pytest.mark.parametrize("wrong", [True, False])
def test_calib_fit_warns_of_a_tool_offset_15_mm_off_and_exports_it(tmp_path, capsys, wrong):
    folder, true_model = _dataset(tmp_path / "tool", TOOL[2] - TOOL_ERROR_M * wrong)
    out, exports = tmp_path / "m.json", tmp_path / "exports"
    args = ["fit", str(folder), "--method", "geometric", "--out", str(out)]
    assert main([*args, "--exports", str(exports)]) == 0
    console = capsys.readouterr()
    found = json.loads((exports / "parameters.json").read_text())["plausibility"]
    # the fitted values' warnings; a controller file's (its DH deltas) may follow
    lines = [x for x in console.err.splitlines() if "for a controller file" not in x]
    if not wrong:
        assert lines == [] and found == []
        return
    (line,) = lines
    assert line.startswith("warning: geometric: tool offset fitted at (")
    (finding,) = found
    assert finding["kind"] == "tool_offset" and finding["message"] in line
    true_tool = true_model.params[-3:]
    np.testing.assert_allclose(finding["fitted"], true_tool, atol=0.3e-3)
    assert f"{1e3 * finding['fitted'][2]:.2f}" in line  # the fitted t_z in mm
    assert f"tool_offset_m: [{finding['fitted'][0]:.6f}," in line  # and as dataset.yaml's m
    # calib compensate with that model says it too: every correction is about 15 mm
    targets = tmp_path / "targets.csv"
    targets.write_text("x,y,z\n400.0,-100.0,300.0\n")
    compensate = ["compensate", str(out), "--targets", str(targets)]
    assert main([*compensate, "--out", str(tmp_path / "c.csv")]) == 0
    assert line in capsys.readouterr().err.splitlines()


def _content(plausibility, geometric_um=100.0, iso=()):
    return {
        "plausibility": plausibility,
        "holdout": {"nominal": {"mean3d_um": 800.0}, "geometric": {"mean3d_um": geometric_um}},
        "hyperparameters": {"skipped": "MLS-SVR skipped"},
        "iso9283": list(iso),
    }


def _warnings(tmp_path, content):
    robot, true_model = true_robot(seed=16)
    train = measure(true_model, general_joints(np.random.default_rng(17), 10))
    return summary_page.warnings(RunFolder(tmp_path), content, [], train, robot)


def test_the_summary_lists_the_plausibility_findings_first(tmp_path):
    finding = {"kind": "tool_offset", "message": "geometric: tool offset fitted at (0, 0, 46.8) mm"}
    got = _warnings(tmp_path, _content([finding]))
    assert got == [finding["message"], "MLS-SVR skipped"]
    got = _warnings(tmp_path, _content([finding], geometric_um=900.0))
    assert got[0] == finding["message"] and got[1].startswith("geometric: held-out")
    assert _warnings(tmp_path, _content([])) == ["MLS-SVR skipped"]


def test_the_summary_warns_when_calibration_makes_the_error_larger(tmp_path):
    """Held out: geometric 900 um after, nominal 800 um before; ISO 9283: mean AP_p 0.5 mm
    after, 0.2 mm before (the mean over two poses, one of them better after)."""
    iso = [
        {"stage": "before", "pose": "P1", "AP_p": 0.3},
        {"stage": "before", "pose": "P2", "AP_p": 0.1},
        {"stage": "after", "pose": "P1", "AP_p": 0.2},
        {"stage": "after", "pose": "P2", "AP_p": 0.8},
    ]
    got = _warnings(tmp_path, _content([], geometric_um=900.0, iso=iso))
    assert got[0].startswith("geometric: held-out mean 3D error after calibration 900.0 um, ")
    assert "above the nominal model's 800.0 um before" in got[0]
    assert got[1].startswith("ISO 9283: mean AP_p after calibration 0.5000 mm, above 0.2000 mm")
    assert got[2:] == ["MLS-SVR skipped"]
    assert summary_page.after_above_before(_content([], iso=iso[:2])) == []


def test_metrics_json_takes_the_plausibility_section(tmp_path):
    path = tmp_path / "metrics.json"
    metrics_file.update(path, plausibility=[{"kind": "tool_offset"}])
    assert metrics_file.read(path)["plausibility"] == [{"kind": "tool_offset"}]


def test_the_auto_selection_shows_gains_of_a_few_percent_in_percent():
    steps = [
        {"stage": "switch", "candidate": "compliance", "error_um": 96.61, "before_um": 100.0}
        | {"gain": 0.0339, "z": 3.456, "z_needed": 2.5, "accepted": True},
        {"stage": "switch", "candidate": "drift", "error_um": 98.0, "before_um": 100.0}
        | {"gain": 0.0201, "z": 1.0, "z_needed": 2.5, "accepted": False},
    ]
    table = describe.selection_table(steps)
    assert table["gain_pct"].tolist() == [3.39, 2.01]
    assert "gain" not in table and list(table.columns).index("gain_pct") == 4
    assert table["z"].tolist() == [3.46, 1.0]


def test_the_ablation_of_one_fold_shows_a_dash_for_its_spread():
    """A given split is one fold: no spread across folds (None), shown as a dash."""
    ablation = pd.DataFrame(
        {"mean3d_um": [120.04, 130.0], "fold_sd_um": [None, None], "rms_um": [150.0, 160.0]},
        index=pd.Index(["auto", "geometric"], name="model"),
    )
    table = describe.ablation_table(ablation)
    assert table["fold_sd_um"].tolist() == [describe.NO_SPREAD] * 2
    assert list(table.columns) == ["mean3d_um", "fold_sd_um", "rms_um"]
    ablation["fold_sd_um"] = [4.04, 5.06]
    assert describe.ablation_table(ablation)["fold_sd_um"].tolist() == [4.0, 5.1]


def test_the_split_protocol_says_it_is_the_datasets_train_test_split():
    text = validation.describe("split", 1)
    assert text.startswith("a train/test split by the dataset's split column")
    assert "group" not in text
    assert "groups" in validation.describe("group-kfold", 10)
    with pytest.raises(ValueError, match="protocol"):
        validation.describe("loo")
