"""Issue 30 end to end: the report of measured data of a robot other than the paper's has no
simulated study, no paper column set beside its own, no text naming another robot, a
compensation study inside the measured joint ranges, and exports that say what they hold."""

import json
import re
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
import yaml
from bs4 import BeautifulSoup
from html_checks import browse

from calib_lib import io
from calib_lib.evaluate import coverage
from calib_lib.simulate import simulate, write_recording
from calib_lib.workbook.cli import main
from calib_lib.workbook.steps import studies

ROBOT = "kr6-r900"
TOOL_ERROR_M = 0.015  # planted in planted_run's dataset.yaml tool offset (x)


@pytest.fixture(scope="module")
def measured_run(tmp_path_factory):
    """(dataset folder, run folder) of ``calib run`` (default pose counts) on a KR 6 recording
    marked measured as a user's dataset.yaml does: ``source: measured``, no truth file."""
    root = tmp_path_factory.mktemp("measured")
    rec = simulate("quick", seed=2, robot=ROBOT, waypoints=30, duration=240.0, geometry="paper")
    dataset = write_recording(rec, root / "data", "csv", "csv")
    spec = yaml.safe_load((dataset / "dataset.yaml").read_text())
    spec["source"] = "measured"
    del spec["citation"]  # it names the truth file
    (dataset / "dataset.yaml").write_text(yaml.safe_dump(spec, sort_keys=False))
    for truth in (root / "data").glob("*.truth.yaml"):
        truth.unlink()
    child = subprocess.run(
        [sys.executable, "-m", "calib_lib.workbook.cli", "run", str(dataset)]
        + ["--out", str(root / "reports"), "--protocol", "group-kfold", "--cv", "5"]
        + ["--no-ablation"],
        capture_output=True,
        text=True,
        timeout=1800,  # a hang guard only
    )
    assert child.returncode == 0, child.stderr
    return dataset, root / "reports" / dataset.name


def test_the_report_holds_no_study_or_paper_column_of_another_robot(measured_run):
    _, out = measured_run
    page = BeautifulSoup((out / "report.html").read_text(), "html.parser")
    for tag in page(["style", "script"]):
        tag.decompose()
    text = page.get_text(" ")
    assert "MEASURED data" in text and ROBOT in text
    assert not re.search(r"ur5|ur10|ur3", text, re.IGNORECASE)
    assert "Pose-count study" not in text and "noise floor" not in text.lower()
    assert "paper_calibrated_um" not in text and "Errata against the paper" not in text
    assert "The paper's values are not set beside these" in text
    assert not list((out / "beyond").rglob("pose_count_study.*"))
    assert list(pd.read_csv(out / "table3.csv").columns) == [
        "index",
        "axis",
        "calibrated_um",
        "uncalibrated_um",
    ]


def test_the_compensation_targets_lie_inside_the_measured_ranges(measured_run):
    _, out = measured_run
    measured = io.load_dataset(out / "static").poses.q
    tables = out / "beyond" / "tables"
    targets = pd.read_csv(tables / "compensation_targets.csv").to_numpy()
    assert len(targets) == 200 and not coverage.outside_measured(measured, targets).any()
    compensated = pd.read_csv(tables / "compensated_joints.csv").to_numpy()
    ok = np.isfinite(compensated).all(axis=1)
    assert ok.sum() >= 0.9 * len(compensated)
    moved = np.ptp(measured, axis=0) > 0.01  # rad; the tool-down program keeps joint 4 still
    assert not coverage.outside_measured(measured[:, moved], compensated[ok][:, moved]).any()
    metrics = json.loads((out / "metrics.json").read_text())
    best = studies.compensation_model(metrics["holdout"])[0]
    text = (out / "notebooks" / "04_beyond_the_paper.ipynb").read_text()
    assert "inside the measured joint ranges" in text and f"({best})" in text


def test_the_exports_say_which_model_they_hold(measured_run):
    _, out = measured_run
    exported = json.loads((out / "beyond" / "exports" / "parameters.json").read_text())
    assert exported["export"][0].startswith("these files hold the geometric model (held-out")
    deltas = json.loads((out / "beyond" / "exports" / "ur_deltas.json").read_text())
    assert deltas["export"][0] == exported["export"][0]


@pytest.fixture(scope="module")
def planted_run(tmp_path_factory):
    """(dataset folder, run folder) of ``calib run`` on a static KR 6 dataset of 80 general
    poses, marked measured, whose dataset.yaml declares the tool TOOL_ERROR_M off in x (the
    tool-down recording above cannot identify its tool: no finding could name it)."""
    from beyond_data import TOOL, general_joints, measure, true_robot, write_static_dataset

    root = tmp_path_factory.mktemp("planted")
    _, true_model = true_robot(seed=31, name=ROBOT)
    samples = measure(true_model, general_joints(np.random.default_rng(32), 80))
    tool = (TOOL[0] + TOOL_ERROR_M, TOOL[1], TOOL[2])
    folder = write_static_dataset(root / "kr6-planted", samples, ROBOT, tool, "measured")
    quick = ["--cv", "5", "--pose-counts", "", "--no-ablation"]
    assert main(["run", str(folder), *quick, "--out", str(root / "reports")]) == 0
    return folder, root / "reports" / folder.name


@pytest.mark.browser
def test_the_report_renders_offline_and_its_summary_warns_of_the_planted_tool(
    planted_run, tmp_path
):
    """The browser test on a measured non-UR5 run: no request leaves, every image loads,
    no raw TeX or MathML in the visible text or in any id, and the summary's first warning
    names the tool offset planted 15 mm off, with the fitted value to put in dataset.yaml."""
    dataset, out = planted_run
    seen = browse(out / "report.html", tmp_path / "summary.png")
    assert seen["blocked"] == [] and seen["dialogs"] == [] and seen["errors"] == []
    text = seen["text"]
    assert "\\begin{" not in text and not re.search(r"\$[^$\s][^$]*\$", text), "raw TeX"
    assert "<math" not in text and "mathml" not in text.lower()
    assert len(seen["images"]) >= 8 and all(c and w > 0 for c, w in seen["images"])
    page = BeautifulSoup((out / "report.html").read_text(), "html.parser")
    ids = [element["id"] for element in page.find_all(id=True)]
    assert ids and not [i for i in ids if re.search(r"[<>\"]|math", i)]
    warnings = page.find(id="summary").find("ul", class_="warnings").find_all("li")
    first = warnings[0].get_text()
    assert "tool offset" in first and "dataset.yaml" in first, first
    declared = yaml.safe_load((dataset / "dataset.yaml").read_text())["tool_offset_m"]
    fitted_x = float(re.search(r"tool_offset_m: \[([-0-9.e]+),", first)[1])
    assert abs(fitted_x - (declared[0] - TOOL_ERROR_M)) < 1e-3  # m: the true tool, found
