"""report.html and summary.html: user text escaped, offline rendering, the summary's numbers.

One pipeline run on a quick simulated recording whose user-supplied strings
(citation, robot name and source, joint names, the joint file's name) carry
script and markup. The page is parsed (no script but the 3D view's, no
injected element or attribute), opened in headless Chromium with the network
blocked (no request leaves, no raw TeX, every image loads), its summary
checked against metrics.json, the models and the held-out predictions, and
every path in it checked to exist relative to the report's folder.
"""

import json
import re

import numpy as np
import pandas as pd
import pytest
import yaml
from html_checks import JOINT_FILE, assert_no_injection, browse, page_of

from calib_lib import config, io
from calib_lib.robot.robots import load_robot
from calib_lib.simulate import simulate, write_recording
from calib_lib.workbook import pipeline
from calib_lib.workbook.settings import RunSettings

ARTIFACTS = config.REPORTS_DIR / "test-artifacts"


# every hostile string carries XSS- (never in base64): the marker must only ever appear as text
CITATION = (
    "<script>alert('XSS-c1')</script> <img src=\"http://example.invalid/XSS-c0.png\" "
    "onerror=\"alert('XSS-c2')\"> [XSS-c3](javascript:alert(3)) ![XSS-c4](http://example."
    'invalid/i.png) <b class="XSS-c5">bold</b> & `tick` | pipe'
)


# a robot name is one path component (no slash), so its markup cannot close tags
ROBOT_NAME = "<script>alert('XSS-r1')<i onclick=alert(1)>XSS-r2<img src=x onerror=alert(2)>"


ROBOT_SOURCE = '<iframe src="http://example.invalid/XSS-r3"></iframe>'


JOINT_NAMES = [f"j{i}<b onmouseover=alert({i})>XSS-j{i}</b>" for i in range(1, 7)]


@pytest.fixture(scope="module")
def hostile_run(tmp_path_factory):
    """(dataset folder, run folder) of a quick recording with hostile user strings."""
    root = tmp_path_factory.mktemp("report")
    folder = write_recording(simulate("quick", seed=11), root / "raw")
    ur5 = load_robot("ur5")
    robot = {
        "name": ROBOT_NAME,
        "source": ROBOT_SOURCE,
        "joint_names": JOINT_NAMES,
        "dh": [
            {"d": d, "a": a, "alpha": al, "theta_offset": t}
            for d, a, al, t in zip(ur5.d, ur5.a, ur5.alpha, ur5.theta_offset, strict=True)
        ],
        "tool_offset_m": list(ur5.tool),
    }
    (folder / "robot.yaml").write_text(yaml.safe_dump(robot))
    spec = yaml.safe_load((folder / "dataset.yaml").read_text())
    (folder / "joints.csv").rename(folder / JOINT_FILE)
    spec |= {"citation": CITATION, "robot": "robot.yaml"}
    spec["joints"]["file"] = JOINT_FILE
    (folder / "dataset.yaml").write_text(yaml.safe_dump(spec))
    quick = RunSettings(cv=5, protocol="group-kfold", pose_counts=(), ablation=False)
    out = pipeline.run(folder, root / "reports", quick)
    return folder, out


def test_user_text_is_escaped_in_the_report(hostile_run):
    _, out = hostile_run
    soup = page_of(out / "report.html")
    scripts = soup.find_all("script")
    assert scripts and all(s.find_parent(id="summary") for s in scripts)  # the 3D view's only
    assert not any("XSS-" in s.get_text() for s in scripts)
    assert_no_injection(soup)
    text = " ".join(soup.get_text(" ").split())
    assert " ".join(CITATION.split()) in text  # shown as typed
    assert ROBOT_NAME in text and JOINT_FILE in text


@pytest.mark.browser
def test_report_renders_completely_offline(hostile_run):
    _, out = hostile_run
    shot = ARTIFACTS / "report-summary.png"
    seen = browse(out / "report.html", shot)
    print(f"screenshot of the summary: {shot}")
    assert seen["blocked"] == [] and seen["dialogs"] == [] and seen["errors"] == []
    text = seen["text"]
    assert "\\begin{" not in text and not re.search(r"\$[^$\s][^$]*\$", text), "raw TeX"
    assert len(seen["images"]) >= 12 and all(c and w > 0 for c, w in seen["images"])
    assert len(seen["math"]) >= 9 and min(seen["math"]) > 0  # notebook 00's displays at least
    assert (out / "report.html").stat().st_size < 8e6


def _summary_rows(soup) -> dict:
    table = soup.find(id="summary").find("table")
    rows = {}
    for tr in table.find("tbody").find_all("tr"):
        cells = [td.get_text() for td in tr.find_all("td")]
        rows[cells[0]] = cells[1:]
    return rows


def _number(text: str) -> float:
    return float("nan") if text == "–" else float(text.split()[0])


def test_summary_numbers_against_the_run_folder(hostile_run):
    folder, out = hostile_run
    soup = page_of(out / "report.html")
    rows = _summary_rows(soup)
    m = json.loads((out / "metrics.json").read_text())
    samples = io.load_dataset(out / "static").poses
    heldout = m["holdout"] | {"geometric+compliance": m["beyond"]["geometric_compliance_holdout"]}
    assert set(rows) == set(heldout)
    models_table = pd.read_csv(out / "beyond/tables/models.csv", header=[0, 1], index_col=0)
    ratios, standard_errors = {}, {}
    for label, stats in heldout.items():
        cells = [_number(c) for c in rows[label]]
        # columns: training MAE, mean 3D, max; held-out MAE, mean 3D, fold sd, max
        assert cells[3] == pytest.approx(stats["mae_um"]["mean"], abs=0.05)
        assert cells[4] == pytest.approx(stats["mean3d_um"], abs=0.05)
        assert cells[6] == pytest.approx(stats["max_um"], abs=0.05)
        predicted = pd.read_csv(out / "heldout" / f"{label}.csv").to_numpy()
        folds = json.loads((out / "heldout" / f"{label}.folds.json").read_text())
        per_fold = [
            np.mean([np.linalg.norm(predicted[i] - samples.xyz[i]) * 1e6 for i in fold])
            for fold in folds
        ]
        sd = np.std(per_fold, ddof=1)
        standard_errors[label] = sd / np.sqrt(len(folds))
        assert cells[5] == pytest.approx(sd, abs=0.05)
        assert f"{sd / np.sqrt(len(folds)):.1f} ({len(folds)} folds)" in rows[label][5]
        if label == "mlssvr":  # the saved model is Table 3's calibrated one
            assert cells[0] == pytest.approx(m["table3"]["calibrated"]["mae_um"]["mean"], abs=0.05)
        else:
            assert cells[0] == pytest.approx(
                models_table.loc[label, ("training", "mae_mean")], 0.05
            )
            assert cells[1] == pytest.approx(models_table.loc[label, ("training", "mean3d")], 0.05)
        if not np.isnan(cells[1]):
            ratios[label] = stats["mean3d_um"] / cells[1]
    # the lowest error as printed, a tie to the simpler model
    printed = {k: float(f"{v['mean3d_um']:.1f}") for k, v in heldout.items()}
    simpler = ("nominal", "geometric", "geometric+compliance", "auto", "hybrid", "mlssvr")
    best = next(k for k in simpler if printed.get(k) == min(printed.values()))
    summary = soup.find(id="summary")
    assert summary.find("tr", class_="recommended").td.get_text() == best
    recommendation = next(p for p in summary.find_all("p") if "Recommended" in p.get_text())
    assert f"Recommended: {best}" in recommendation.get_text(" ")
    limit = heldout[best]["mean3d_um"] + standard_errors[best]
    close = [k for k in rows if k != best and heldout[k]["mean3d_um"] <= limit]
    sentence = re.search(r"\. ([\w+, ]+) within one fold standard error", recommendation.text)
    assert (sentence and sentence.group(1).split(", ")) == (close or None)
    warnings = [li.get_text(" ") for li in summary.find("ul", class_="warnings").find_all("li")]
    flagged = {w.split(":")[0] for w in warnings if "times its training" in w}
    assert flagged == {k for k, r in ratios.items() if r > 3.0} and flagged
    assert any(w.startswith("MLS-SVR: its regressors have rank") for w in warnings)


PATH_TOKEN = re.compile(r"(?:\.\.?/|[\w.+-]+/)+[\w.+-]*\.(?:csv|json|yaml|conf|png|script|ipynb)")


def test_every_path_is_relative_and_exists(hostile_run):
    folder, out = hostile_run
    soup = page_of(out / "report.html")
    for element in soup.find_all(["a", "img"]):
        target = element.get("href") or element.get("src") or ""
        if target and not target.startswith(("data:", "#", "https:", "http:")):
            assert (out / target).exists(), target
    for script in soup.find_all(["script", "style"]):
        script.decompose()
    text = " ".join(soup.get_text(" ").split()).replace(" ".join(CITATION.split()), "")
    text = re.sub(r"calib_lib\.simulate, scenario \S+ seed \d+; truth in \S+", "", text)
    tokens = set(PATH_TOKEN.findall(text))
    assert {"models/geometric.json", "beyond/exports/parameters.json"} <= tokens
    for token in tokens:
        assert (out / token).exists(), token
    for absolute in (str(out.parent), str(folder.parent), "/tmp/"):
        assert absolute not in text
    assert not re.search(rf"\.{re.escape(out.name)}-\w+", text)  # the staging folder


def test_kinematics_report_is_offline_too(tmp_path):
    out = pipeline.run_kinematics_report("ur5", tmp_path)
    soup = page_of(out / "report.html")
    assert not soup.find_all(["script", "link"])
    assert len(soup.find_all("math")) >= 9 and "\\begin{" not in soup.get_text()
