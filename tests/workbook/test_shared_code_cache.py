"""calib predict with CALIB_CACHE at a shared folder (mode 1777) holding planted code.

Another user's files under exactly the names the workbook would load
(``codegen.cache_key``) are never run: the command gives the right
predictions, writes nothing into the shared folder and says once why.
"""

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from calib_lib.robot import codegen, structure
from calib_lib.robot.robots import load_robot

MODELS = Path(__file__).parents[1] / "data" / "models"
STRANGER = 12345  # a uid that is not the test's


def _names(robot) -> list[str]:
    """Every generated-code file name the workbook may load for ``robot``."""
    fingerprint = codegen.fingerprint()
    key = structure.structure_key(robot)
    names = [(n, key) for n in ("position", "pose", "regressors")]
    names += [(n, f"hayati{robot.n_joints}") for n in ("position_params", "jacobian_params")]
    return [f"{n}_{codegen.cache_key(n, k, fingerprint)}.py" for n, k in names]


def test_calib_predict_never_runs_code_planted_in_a_shared_cache(tmp_path):
    record = json.loads((MODELS / "predictions-v1.json").read_text())
    model = json.loads((MODELS / "plain-v1.json").read_text())
    robot = load_robot("ur5").with_tool(model["robot"]["tool"])
    shared, marker = tmp_path / "shared", tmp_path / "marker"
    (shared / "codegen").mkdir(parents=True)
    for folder in (shared, shared / "codegen"):
        os.chmod(folder, 0o1777)
    for name in _names(robot):
        planted = shared / "codegen" / name
        function = name.rsplit("_", 1)[0]
        planted.write_text(
            f"open({str(marker)!r}, 'a').write('ran')\ndef {function}(*a):\n    return [0.0]*40\n"
        )
        os.chown(planted, STRANGER, STRANGER)
    before = {p.name: p.read_bytes() for p in (shared / "codegen").iterdir()}
    joints = tmp_path / "joints.csv"
    rows = [",".join(f"q{i}" for i in range(1, 7))] + [",".join(map(repr, q)) for q in record["q"]]
    joints.write_text("\n".join(rows) + "\n")
    out = tmp_path / "predicted.csv"
    child = subprocess.run(
        [sys.executable, "-m", "calib_lib.workbook.cli", "predict", str(MODELS / "plain-v1.json")]
        + ["--joints", str(joints), "--out", str(out)],
        capture_output=True,
        text=True,
        env={**os.environ, "CALIB_CACHE": str(shared)},
        timeout=300,
    )
    assert child.returncode == 0, child.stderr
    assert not marker.exists()
    assert {p.name: p.read_bytes() for p in (shared / "codegen").iterdir()} == before
    assert sorted(p.name for p in shared.iterdir()) == ["codegen"]
    assert child.stderr.splitlines() == [
        f"calib: warning: generated-code cache not used: {shared}: group or others may write "
        "in it (mode 1777); generating in memory"
    ]
    with out.open() as stream:
        predicted = np.array([[float(v) for v in row] for row in list(csv.reader(stream))[1:]])
    np.testing.assert_allclose(predicted, np.array(record["plain"]) * 1000, rtol=0, atol=1e-6)
