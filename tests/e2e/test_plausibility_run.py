"""A run on a dataset whose declared tool offset is 15 mm off (issue 30): metrics.json
carries the finding, the report's summary names the tool and the fitted value first, and
calib run prints it on stderr."""

import re

import numpy as np
from beyond_data import TOOL, general_joints, measure, true_robot, write_static_dataset

from calib_lib.workbook import metrics_file
from calib_lib.workbook.cli import main

QUICK = ["--cv", "5", "--protocol", "group-kfold", "--pose-counts", "", "--no-ablation"]


def test_a_tool_offset_15_mm_off_is_the_first_warning_of_the_report(tmp_path, capsys):
    _, true_model = true_robot(seed=16)
    samples = measure(true_model, general_joints(np.random.default_rng(17), 60))
    folder = write_static_dataset(tmp_path / "tool-off", samples, "ur5", (0, 0, TOOL[2] - 0.015))
    assert main(["run", str(folder), *QUICK, "--out", str(tmp_path / "out")]) == 0
    console = capsys.readouterr().err.splitlines()
    run = tmp_path / "out" / "tool-off"
    (finding,) = metrics_file.read(run / "metrics.json")["plausibility"]
    assert finding["kind"] == "tool_offset"
    assert {"geometric", "hybrid", "auto"} <= set(finding["models"])
    np.testing.assert_allclose(finding["fitted"], true_model.params[-3:], atol=0.3e-3)
    html = (run / "report.html").read_text()
    first = re.search(r'<ul class="warnings"><li>(.*?)</li>', html).group(1)
    assert "tool offset fitted at (" in first and f"{1e3 * finding['fitted'][2]:.2f}" in first
    assert f"tool_offset_m: [{finding['fitted'][0]:.6f}," in first
    assert console[0] == f"warning: {finding['message']}"  # calib run prints it too
