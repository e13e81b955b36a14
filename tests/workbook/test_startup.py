"""Start-up: a notebook's step and a model method import only what they use.

Each probe runs in a fresh interpreter (the test process has imported everything)
and lists which of the heavy modules an import brought in.
"""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

MODELS = Path(__file__).parents[1] / "data" / "models"  # format 1, with their predictions

HEAVY = (
    "sympy",
    "sklearn",
    "scipy.stats",
    "scipy.signal",
    "matplotlib",
    "papermill",
    "calib_lib.calibrate.selection",
    "calib_lib.mlssvr.estimator",
)
#: what ``calib predict`` and ``calib compensate`` must not import (issue 28)
NOT_FOR_A_MODEL = ("pandas", "sympy", "sklearn", "scipy.stats", "matplotlib", "papermill")


def loaded_after(code: str) -> set[str]:
    """The modules of HEAVY in sys.modules after running code in a new interpreter."""
    probe = (
        f"import sys, json\n{code}\nprint(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    return set(json.loads(out.stdout.splitlines()[-1]))


@pytest.mark.parametrize(
    ("step", "allowed"),
    [
        ("derive", {"sympy"}),
        ("synchronise", set()),  # scipy.signal only once a clock is fitted
        ("fit", set()),  # the MLS-SVR (scikit-learn) only once it is fitted
        ("figures", {"matplotlib"}),
        ("iso9283", {"matplotlib"}),
    ],
)
def test_a_step_imports_only_what_it_uses(step, allowed):
    assert loaded_after(f"import calib_lib.workbook.steps.{step}") == allowed


def test_the_steps_package_binds_functions_on_first_use():
    code = (
        "from calib_lib.workbook import steps\n"
        "names = ('beyond', 'derive', 'iso9283', 'synchronise', 'open_run')\n"
        "assert all(getattr(steps, n).__name__ == n for n in names)\n"
        "assert all(callable(getattr(steps, n)) for n in names)\n"
        "assert sorted(steps.__all__) == steps.__all__ and 'paper_figures' in steps.__all__"
    )
    assert loaded_after(code) >= {"matplotlib", "calib_lib.calibrate.selection"}  # beyond's
    with pytest.raises(AttributeError, match="has no attribute 'nope'"):
        from calib_lib.workbook import steps

        steps.nope  # noqa: B018


def test_a_geometric_model_needs_neither_scikit_learn_nor_the_selection():
    code = (
        "from calib_lib.calibrate import models\n"
        "assert models.METHODS['geometric'].__name__ == 'GeometricModel'\n"
        "assert list(models.METHODS) == ['nominal', 'mlssvr', 'geometric', 'hybrid', 'auto']\n"
        "assert models.predict_samples.__module__ == 'calib_lib.calibrate.models.base'"
    )
    assert loaded_after(code) == set()
    auto = "from calib_lib.calibrate import models; models.METHODS['auto']"
    assert loaded_after(auto) == {
        "calib_lib.calibrate.selection"
    }  # no scikit-learn: fits import it


def test_generated_code_loads_from_the_cache_without_sympy():
    code = (
        "import numpy as np\n"
        "from calib_lib.robot import kinematics\n"
        "q = np.zeros((2, 6))\n"
        "kinematics.fk('ur5', q), kinematics.regressor_matrix('ur5', q)\n"
        "kinematics.jacobian_params(q, kinematics.param_vector('ur5'))"
    )
    loaded_after(code)  # the first run may generate (the session's cache: conftest)
    assert loaded_after(code) == set()


def cli_loaded(argv: list[str]) -> set[str]:
    """The modules of NOT_FOR_A_MODEL in sys.modules after ``calib argv`` in a new
    interpreter (exit status 0 required)."""
    probe = (
        "import json, sys\n"
        "from calib_lib.workbook.cli import main\n"
        f"assert main({argv!r}) == 0\n"
        f"print(json.dumps([m for m in {NOT_FOR_A_MODEL!r} if m in sys.modules]))"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return set(json.loads(out.stdout.splitlines()[-1]))


@pytest.fixture(scope="module")
def joints_csv(tmp_path_factory) -> tuple[Path, dict]:
    """The joints, temperatures and times of ``predictions-v1.json`` as a CSV of calib predict."""
    record = json.loads((MODELS / "predictions-v1.json").read_text())
    path = tmp_path_factory.mktemp("predict") / "joints.csv"
    rows = zip(record["q"], record["temperature_c"], record["time_s"], strict=True)
    lines = [",".join(map(repr, [*q, c, t])) for q, c, t in rows]
    path.write_text("q1,q2,q3,q4,q5,q6,temperature_c,time\n" + "\n".join(lines) + "\n")
    return path, record


@pytest.mark.parametrize(
    ("model", "key"),
    [("plain", "plain"), ("geometric", "geometric"), ("hybrid", "hybrid"), ("auto", "auto")],
)
def test_predict_imports_no_table_symbolic_learning_or_plotting_module(
    joints_csv, tmp_path, model, key
):
    joints, record = joints_csv
    out = tmp_path / "p.csv"
    argv = ["predict", str(MODELS / f"{model}-v1.json"), "--joints", str(joints), "--out", str(out)]
    cli_loaded(argv)  # the first run may generate the FK code (the session's cache: conftest)
    assert cli_loaded(argv) == set()
    written = np.loadtxt(out, delimiter=",", skiprows=1)
    expected_mm = np.array(record[key]) * 1e3  # the code of the commit that wrote the files
    np.testing.assert_allclose(written, expected_mm, rtol=0, atol=5e-7)  # 6 decimals


def test_compensate_targets_imports_no_table_symbolic_learning_or_plotting_module(tmp_path):
    joints = tmp_path / "joints.csv"  # two ordinary poses of a UR5 (rad)
    joints.write_text("q1,q2,q3,q4,q5,q6\n0,-1.5,1.5,-1.5,-1.5,0\n0.1,-1.4,1.4,-1.6,-1.5,0.1\n")
    model, targets, out = str(MODELS / "plain-v1.json"), tmp_path / "t.csv", tmp_path / "c.csv"
    cli_loaded(["predict", model, "--joints", str(joints), "--out", str(targets)])
    argv = ["compensate", model, "--targets", str(targets), "--frame", "tracker"]
    argv += ["--seed-joints", str(joints), "--out", str(out)]
    cli_loaded(argv)  # the first run may generate the Jacobian's code
    assert cli_loaded(argv) == set()
    written = np.genfromtxt(out, delimiter=",", names=True, dtype=None, encoding="utf-8")
    solved = written["status"] == "ok"  # those solved reach their target (the other: unreachable)
    assert solved.any() and np.all(written["residual_mm"][solved] < 1e-6)
