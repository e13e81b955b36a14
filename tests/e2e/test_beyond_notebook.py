"""Notebook 04 (beyond the paper) in a whole pipeline run: its models, tables and figures."""

import json

import pandas as pd
import pytest

STAT_KEYS = {"mae_um", "mean3d_um", "rms_um", "p95_um", "max_um", "n"}


@pytest.fixture(scope="module")
def beyond_run(quick_dataset, quick_calib_run):
    """(dataset, run folder) of ``calib run --cv 5`` on the quick recording, without the
    pose-count study and the ablation (conftest)."""
    reports, status, _, stderr = quick_calib_run(0o022)
    assert status == 0, stderr
    return quick_dataset, reports / quick_dataset.name


def test_notebook_04_adds_its_models_to_the_report(beyond_run):
    folder, out = beyond_run
    m = json.loads((out / "metrics.json").read_text())
    assert {"nominal", "mlssvr", "geometric", "hybrid"} <= set(m["holdout"])
    for method in ("geometric", "hybrid"):
        assert set(m["holdout"][method]) == STAT_KEYS
    floor = m["beyond"]["noise_floor_holdout"]
    assert m["holdout"]["geometric"]["n"] == floor["n"] == m["holdout"]["nominal"]["n"]
    assert m["holdout"]["geometric"]["mae_um"]["mean"] < m["holdout"]["nominal"]["mae_um"]["mean"]
    assert "provenance" in m  # notebook 04 ran before the provenance merge
    assert m["beyond"]["identifiability"]["rank"] == 17
    comp = m["beyond"]["compensation"]
    assert comp["geometric"]["mean3d_um"] < comp["nominal"]["mean3d_um"]
    for name in ("geometric.json", "hybrid.json"):
        assert (out / "models" / name).is_file()
    for name in (
        "figures/identifiability_singular_values.png",
        "figures/compensation.png",
        "tables/models.csv",
        "exports/calibration.conf",
        "exports/kinematics.yaml",
        "planning/program.script",
    ):
        assert (out / "beyond" / name).is_file(), name
    assert "Beyond the paper" in (out / "report.html").read_text()
    printed = _printed(out / "notebooks" / "04_beyond_the_paper.ipynb")
    table = pd.read_csv(out / "beyond" / "tables" / "models.csv", header=[0, 1], index_col=0)
    held_out = table[("holdout", "mean3d")].drop("noise_floor")
    # the lowest error as printed, a tie to the simpler model
    simpler = ("nominal", "geometric", "geometric+compliance", "auto", "hybrid", "mlssvr")
    best = next(
        k for k in simpler if k in held_out and round(held_out[k], 1) == held_out.round(1).min()
    )
    assert f"recommended model: {best}, held-out mean 3D error {held_out[best]:.1f} um" in printed
    mae = table[("holdout", "mae_mean")]
    assert f"noise floor MAE = {mae['geometric'] / mae['noise_floor']:.3f}" in printed
    assert f"{m['beyond']['identifiability']['rank']} of " in printed
    assert "auto chose: " in printed and "ablation skipped" in printed
    assert not list((out / "beyond").rglob("pose_count_study.*"))
    # issue 29: the measured ranges beside the joint limits, and what they mean for auto
    html = (out / "report.html").read_text()
    assert "Where the models were measured" in html and "measured_low_deg" in html
    assert "limit_low_deg" in html and "periodic_from_order" in html
    assert "covers fewer than 1.5 periods" in printed


def _printed(notebook) -> str:
    """Everything the executed notebook's cells printed."""
    cells = json.loads(notebook.read_text())["cells"]
    streams = [o for c in cells if c["cell_type"] == "code" for o in c.get("outputs", [])]
    return "".join("".join(o.get("text", "")) for o in streams if o["output_type"] == "stream")
