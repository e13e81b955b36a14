"""calib run on an ISO 9283 test: notebooks 00 and 05, the report's section."""

import json

import pytest

from calib_lib import io
from calib_lib.calibrate import models
from calib_lib.evaluate.iso9283 import evaluate_iso9283
from calib_lib.workbook import cli


@pytest.fixture(scope="module")
def simulated(iso9283_simulated):
    return iso9283_simulated


def test_calib_run_on_an_iso_test_reports_it_before_and_after(simulated, tmp_path, capsys):
    """The report section: calib run on an ISO 9283 test runs notebooks 00 and 05."""
    folder = simulated / "sim-iso9283-seed0"
    args = ["run", str(folder), "--model", str(simulated / "geometric.json")]
    assert cli.main(args + ["--out", str(tmp_path)]) == 0
    capsys.readouterr()
    run = tmp_path / "sim-iso9283-seed0"
    names = sorted(p.name for p in (run / "notebooks").iterdir())
    assert names == ["00_derive_kinematics.ipynb", "05_iso9283.ipynb"]
    metrics = json.loads((run / "metrics.json").read_text())
    rows = {(r["pose"], r["stage"]): r for r in metrics["iso9283"]}
    direct = evaluate_iso9283(io.load_dataset(folder), models.load(simulated / "geometric.json"))
    for _, row in direct.table.iterrows():
        for column in ("AP_p", "RP_l"):
            assert rows[(row["pose"], row["stage"])][column] == pytest.approx(row[column], 1e-12)
    html = (run / "report.html").read_text()
    assert "ISO 9283 pose accuracy and repeatability" in html and "after calibration" in html
    # issue 30: a title and a summary first (AP before and after per pose, RP, the verdict),
    # units in every table header
    from bs4 import BeautifulSoup

    page = BeautifulSoup(html, "html.parser")
    assert page.find("title").get_text() == "ISO 9283 test: sim-iso9283-seed0"
    assert page.find("h1").get_text() == "ISO 9283 test: sim-iso9283-seed0"
    assert html.index('id="summary"') < html.index("Sections:")
    summary = page.find("section", id="summary")
    assert "Calibration lowered AP_p at 5 of 5 poses" in summary.get_text()
    cells = [[td.get_text() for td in tr.find_all("td")] for tr in summary.find_all("tr")[1:]]
    after = {r["pose"]: r["AP_p"] for r in metrics["iso9283"] if r["stage"] == "after"}
    assert {c[0]: float(c[3]) for c in cells} == pytest.approx(after, abs=5e-5)
    for table in page.find_all("table"):
        for th in table.find_all("th"):
            text = th.get_text().strip()
            if text.startswith(("AP", "RP", "l_mean", "S_l")):
                assert text.endswith("(mm)"), text


def test_calib_run_with_relative_paths_from_the_callers_directory(simulated, monkeypatch, capsys):
    """Issue 30 (point 6): ``calib run DATASET --model models/x.json`` with relative paths;
    notebook 05 runs in notebooks/ and reads the caller's model."""
    monkeypatch.chdir(simulated)
    args = ["run", "sim-iso9283-seed0", "--model", "geometric.json", "--out", "relative-out"]
    assert cli.main(args) == 0, capsys.readouterr().err
    capsys.readouterr()
    metrics = json.loads((simulated / "relative-out/sim-iso9283-seed0/metrics.json").read_text())
    assert {r["stage"] for r in metrics["iso9283"]} == {"before", "after"}


def test_calib_run_takes_a_registered_model_by_a_relative_path(
    simulated, tmp_path, capsys, monkeypatch
):
    """Issue 29: a model re-registered by calib register (here to the ISO test's own poses)
    is what calib run --model reads, given relative to the caller's directory."""
    folder = simulated / "sim-iso9283-seed0"
    monkeypatch.chdir(tmp_path)
    register = ["register", str(simulated / "geometric.json"), str(folder), "--out", "reg.json"]
    assert cli.main(register) == 0
    assert cli.main(["run", str(folder), "--model", "reg.json", "--out", "run"]) == 0
    capsys.readouterr()
    metrics = json.loads((tmp_path / "run" / "sim-iso9283-seed0" / "metrics.json").read_text())
    rows = {(r["pose"], r["stage"]): r for r in metrics["iso9283"]}
    direct = evaluate_iso9283(io.load_dataset(folder), models.load(tmp_path / "reg.json"))
    after = direct.stage("after")
    assert len(after) == 5
    for pose, row in after.iterrows():
        assert rows[(pose, "after")]["AP_p"] == pytest.approx(row["AP_p"], 1e-12)
