"""Issue 27 end to end: simulated recordings of a 7-joint arm (Panda) and an industrial 6R arm
(KUKA KR 6 R900, whose DH frame 0 is turned from its base frame) with known truth, through
``calib run`` and every command a user runs after it."""

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from calib_lib.simulate import simulate, write_recording
from calib_lib.workbook.cli import main

#: waypoints of each recording; with p identified parameters and N waypoints, a held-out
#: waypoint's mean 3D error is about sqrt(1 + p / 3(N - 1)) of the noise floor: 1.13-1.15 here
#: (bound 1.25), 1.04-1.07 at 80 waypoints (measured: docs/benchmarks.md, bench_any_arm)
WAYPOINTS = {"panda": 36, "kr6-r900": 30}


@pytest.fixture(scope="module", params=sorted(WAYPOINTS))
def arm_run(request, tmp_path_factory):
    """(robot name, dataset folder, run folder, metrics) of ``calib run`` on its recording
    (held out by 5 group folds: each model is fitted on 4/5 of the waypoints)."""
    name = request.param
    root = tmp_path_factory.mktemp(name)
    n = WAYPOINTS[name]
    rec = simulate("quick", seed=2, robot=name, waypoints=n, duration=8.0 * n, geometry="paper")
    dataset = write_recording(rec, root / "data", "csv", "csv")
    child = subprocess.run(
        [sys.executable, "-m", "calib_lib.workbook.cli", "run", str(dataset)]
        + ["--out", str(root / "reports"), "--protocol", "group-kfold", "--cv", "5"]
        + ["--pose-counts", "", "--no-ablation"],
        capture_output=True,
        text=True,
        timeout=1800,  # a hang guard only
    )
    assert child.returncode == 0, child.stderr
    out = root / "reports" / dataset.name
    return name, dataset, out, json.loads((out / "metrics.json").read_text())


def test_calib_run_reports_the_arm_and_its_geometric_model_at_the_noise_floor(arm_run):
    name, _, out, metrics = arm_run
    assert metrics["robot"] == name
    html = (out / "report.html").read_text()
    assert name in html and "simulated" in html
    floor = metrics["beyond"]["noise_floor_holdout"]["mean3d_um"]
    geometric = metrics["holdout"]["geometric"]["mean3d_um"]
    assert geometric < 1.25 * floor, (geometric, floor)
    assert metrics["holdout"]["nominal"]["mean3d_um"] > 2 * floor
    model = json.loads((out / "models" / "geometric.json").read_text())
    free = sum(model["free"]) if "free" in model else None
    rank = metrics["beyond"]["identifiability"]["rank"]
    assert rank > 10 and (free is None or rank <= free)
    compensation = metrics["beyond"]["compensation"]
    assert compensation["geometric"]["mean3d_um"] < 0.5 * compensation["nominal"]["mean3d_um"]
    planning = sorted(p.name for p in (out / "beyond" / "planning").iterdir())
    assert planning == ["program.csv"]  # no URScript for an arm that is no UR


def test_every_command_works_on_the_arms_recording(arm_run, tmp_path, capsys):
    name, dataset, out, _ = arm_run
    for method in ("nominal", "mlssvr", "geometric", "hybrid", "auto"):
        assert (
            main(
                ["fit", str(dataset), "--method", method, "--out", str(tmp_path / f"{method}.json")]
            )
            == 0
        )
    joints = pd.read_csv(out / "beyond" / "planning" / "program.csv").head(5)
    joints.to_csv(tmp_path / "q.csv", index=False)
    for method in ("geometric", "hybrid", "auto"):
        args = ["predict", str(tmp_path / f"{method}.json"), "--joints", str(tmp_path / "q.csv")]
        assert main([*args, "--out", str(tmp_path / f"{method}.csv")]) == 0
    predicted = pd.read_csv(tmp_path / "geometric.csv")[["x", "y", "z"]].to_numpy()
    assert predicted.shape == (5, 3) and np.isfinite(predicted).all()
    targets = pd.DataFrame({"x": [450.0, 480.0], "y": [0.0, 50.0], "z": [350.0, 300.0]})
    targets.to_csv(tmp_path / "targets.csv", index=False)
    args = [
        "compensate",
        str(tmp_path / "geometric.json"),
        "--targets",
        str(tmp_path / "targets.csv"),
    ]
    assert main([*args, "--out", str(tmp_path / "compensated.csv")]) == 0
    compensated = pd.read_csv(tmp_path / "compensated.csv")
    n = 7 if name == "panda" else 6
    assert list(compensated.columns[:n]) == [f"q{i}" for i in range(1, n + 1)]
    assert (compensated["status"] == "ok").all()
    assert (
        main(
            [
                "plan",
                "--robot",
                name,
                "--n",
                "20",
                "--candidates",
                "200",
                "--out",
                str(tmp_path / "plan"),
            ]
        )
        == 0
    )
    assert main(["iso9283", "plan", "--robot", name, "--out", str(tmp_path / "iso")]) == 0
    plan = json.loads((tmp_path / "iso" / "plan.json").read_text())
    assert plan["robot"] == name and "cylinder sector" in plan["region"]
    capsys.readouterr()
