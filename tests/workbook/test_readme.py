"""The README's Python example runs as printed, and its numbers are right by independent code.

Also: the top level of ``calib_lib`` (lazy entries) and the notebooks' typed
parameters, which the README's "Running the notebooks by hand" relies on.
"""

import contextlib
import io
import json
import re
import subprocess
import sys

import numpy as np
import pandas as pd
import papermill
import pytest
from conftest import chain_positions
from sklearn.model_selection import GroupKFold

import calib_lib
from calib_lib import config
from calib_lib.calibrate import exports, models
from calib_lib.robot.robots import load_robot
from calib_lib.workbook.cli import main

README = config.PROJECT_ROOT / "README.md"
JACOBI_CSV = config.REAL_UR5_DIR / "3D_UR5_uncalibrated_grid_cleaned.csv"
ENTRIES = (
    "load_robot",
    "fk",
    "regressor_matrix",
    "derive",
    "MLSSVR",
    "load_dataset",
    "fit",
    "RunSettings",
    "__version__",
)


def readme_section(title: str) -> str:
    text = README.read_text(encoding="utf-8")
    start = text.index(f"\n## {title}\n")
    end = text.find("\n## ", start + 1)
    return text[start : end if end > 0 else None]


def fenced_blocks(section: str) -> list[tuple[str, str]]:
    """(language, body) of each fenced block of a README section."""
    return re.findall(r"^```(\w*)\n(.*?)^```$", section, flags=re.S | re.M)


@pytest.fixture(scope="module")
def example():
    """The README's example, run from the project folder: (namespace, stdout, printed block)."""
    blocks = fenced_blocks(readme_section("Quick start in Python"))
    code = next(body for language, body in blocks if language == "python")
    printed = next(body for language, body in blocks if language == "")
    namespace = {"__name__": "readme_example"}
    stdout = io.StringIO()
    with contextlib.chdir(config.PROJECT_ROOT), contextlib.redirect_stdout(stdout):
        exec(compile(code, "README.md", "exec"), namespace)
    return namespace, stdout.getvalue(), printed


def number(pattern: str, text: str) -> float:
    return float(re.search(pattern, text).group(1))


def test_readme_prints_what_it_says(example):
    _, stdout, printed = example
    assert stdout == printed


def test_fk_line_is_the_plain_dh_product(example):
    namespace, stdout, _ = example
    robot = namespace["robot"]
    reference = chain_positions(
        robot.d, robot.a, robot.alpha, robot.theta_offset, robot.tool, namespace["q0"]
    )[0]
    shown = np.array(re.search(r"fk \(m\): \[(.*)\]", stdout).group(1).split(), dtype=float)
    np.testing.assert_allclose(shown, reference, atol=5e-7)


def raw_jacobi():
    """q (rad), xyz (m) and step order straight from the CSV (measured = target - deviation)."""
    table = pd.read_csv(JACOBI_CSV)
    q = np.radians(table[[f"joint_{k}" for k in range(1, 7)]].to_numpy())
    xyz = np.column_stack([table[f"{a}_t"] - table[f"{a}_dif"] for a in "xyz"]) / 1000.0
    return q, xyz, table["step_order"].to_numpy()


def primal_mlssvr(X, Y, gamma, lam):
    """Linear MLS-SVR from its objective, |w0|^2 + lam/m sum |v_t|^2 + gamma sum |xi_t|^2,
    as one stacked least-squares problem in (w0, v_1..v_m, b); returns predict(X)."""
    n, d = X.shape
    m = Y.shape[1]
    unknowns = d * (m + 1) + m
    rows = []
    for t in range(m):
        block = np.zeros((n, unknowns))
        block[:, :d] = X
        block[:, d * (t + 1) : d * (t + 2)] = X
        block[:, d * (m + 1) + t] = 1.0
        rows.append(np.sqrt(gamma) * block)
    ridge = np.zeros((d * (m + 1), unknowns))
    ridge[:d, :d] = np.eye(d)
    ridge[d:, d : d * (m + 1)] = np.sqrt(lam / m) * np.eye(d * m)
    A = np.vstack([*rows, ridge])
    rhs = np.concatenate([np.sqrt(gamma) * Y.T.ravel(), np.zeros(d * (m + 1))])
    x = np.linalg.lstsq(A, rhs, rcond=None)[0]
    w0, v, b = x[:d], x[d : d * (m + 1)].reshape(m, d), x[d * (m + 1) :]

    def predict(Xt):
        return Xt @ (w0[:, None] + v.T) + b

    return predict


def test_grid_search_line_matches_an_independent_grouped_cv(example):
    """Every grid point by the primal objective, on GroupKFold's folds: same best, same RMS."""
    namespace, stdout, _ = example
    grid = namespace["search"].param_grid
    X, Y, groups = namespace["Phi"], namespace["s"].xyz, namespace["s"].group
    folds = list(GroupKFold(n_splits=5).split(X, Y, groups))
    scores = {}
    for gamma in grid["gamma"]:
        for lam in grid["lam"]:
            mse = []
            for train, test in folds:
                predict = primal_mlssvr(X[train], Y[train], gamma, lam)
                mse.append(np.mean((predict(X[test]) - Y[test]) ** 2))
            scores[gamma, lam] = np.mean(mse)
    search = namespace["search"]
    results = search.cv_results_
    for params, score in zip(results["params"], results["mean_test_score"], strict=True):
        assert -score == pytest.approx(scores[params["gamma"], params["lam"]], rel=1e-6), params
    gamma, lam = min(scores, key=scores.get)
    best = primal_mlssvr(X, Y, gamma, lam)(X)
    assert np.abs(search.best_estimator_.predict(X) - best).max() < 1e-9  # m
    assert f"best {{'gamma': {gamma}, 'lam': {lam}}}" in stdout
    shown = number(r"CV RMS per axis ([\d.]+) um", stdout)
    assert shown == pytest.approx(np.sqrt(scores[gamma, lam]) * 1e6, abs=0.051)
    assert 20 < shown < 500  # a calibrated UR5: tens of micrometres, not millimetres


def test_geometric_line_by_the_exported_dh_and_the_raw_file(example):
    """The held-out error again: exported UR deltas, plain DH products, the CSV read by pandas."""
    namespace, stdout, _ = example
    model = namespace["model"]
    q, xyz, step = raw_jacobi()
    held_out = step % 5 == 0
    deltas = exports.ur_deltas(model)
    robot = exports.robot_from_deltas(namespace["data"].robot, deltas)
    frame = deltas["tracker_from_base"]
    positions = chain_positions(
        robot.d, robot.a, robot.alpha, robot.theta_offset, robot.tool, q[held_out]
    )
    positions = positions @ np.array(frame["R"]).T + frame["t_m"]
    assert np.abs(model.predict(q[held_out]) - positions).max() < 1e-9  # m
    error = np.linalg.norm(positions - xyz[held_out], axis=1)
    shown = number(r"held-out mean 3D error ([\d.]+) um", stdout)
    assert shown == pytest.approx(error.mean() * 1e6, abs=0.051)
    assert f"on {held_out.sum()} poses" in stdout and held_out.sum() == 200
    assert f"geometric: {int(model.free.sum())} parameters" in stdout


def test_top_level_entries_are_lazy_and_listed():
    """dir() lists the entries; importing calib_lib or building calib's parser loads no SymPy."""
    assert set(ENTRIES) <= set(dir(calib_lib))
    assert calib_lib.fk is calib_lib.robot.kinematics.fk
    assert calib_lib.fit is calib_lib.calibrate.models.fit
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        calib_lib.nope  # noqa: B018
    probe = (
        "import sys, calib_lib; before = set(sys.modules); "
        "from calib_lib.workbook import cli; cli.build_parser(); "
        "print(sorted(m for m in ('sympy', 'scipy', 'papermill', 'numpy') if m in sys.modules)); "
        "print(sorted(m for m in ('sympy', 'numpy') if m in before))"
    )
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert done.stdout.split("\n")[:2] == ["[]", "[]"]


def test_protocol_choices_of_the_command_are_the_validation_protocols():
    from calib_lib.evaluate.validation import PROTOCOLS
    from calib_lib.workbook import cli

    assert cli.PROTOCOLS == PROTOCOLS


def test_every_notebook_parameter_has_a_type_and_help():
    """What ``papermill --help-notebook`` shows: no "Unknown type", a help text each."""
    for path in sorted(config.NOTEBOOKS_DIR.glob("*.ipynb")):
        declared = papermill.inspect_notebook(str(path))
        assert declared, path.name
        for name, entry in declared.items():
            assert entry["inferred_type_name"] != "None", (path.name, name)  # "Unknown type"
            assert entry["help"], (path.name, name)


def test_readme_calls_every_notebook_by_hand_in_order():
    """The papermill calls of "Running the notebooks by hand": every notebook, in order,
    with the parameters it declares."""
    section = readme_section("Running the notebooks by hand")
    calls = re.findall(r"papermill notebooks/(\w+)\.ipynb[^\n]*(?:\\\n[^\n]*)*", section)
    names = sorted(p.stem for p in config.NOTEBOOKS_DIR.glob("*.ipynb"))
    assert calls == names
    for name in names:
        call = re.search(rf"papermill notebooks/{name}\.ipynb[^\n]*(?:\\\n[^\n]*)*", section)
        given = set(re.findall(r"-p (\w+)", call.group(0)))
        declared = set(papermill.inspect_notebook(str(config.NOTEBOOKS_DIR / f"{name}.ipynb")))
        assert given and given <= declared, name
        assert {"dataset", "output_dir"} <= given or name == "00_derive_kinematics", name


def test_calibration_conf_with_large_d_deltas_has_the_model_fk(tmp_path, capsys):
    """calib fit --exports on the real UR5: d deltas of hundreds of metres that cancel; the
    file (read back with its comment) gives the model's FK to 1e-9 m by plain DH products."""
    out = tmp_path / "exports"
    argv = ["fit", str(config.REAL_UR5_DIR), "--method", "geometric"]
    assert main([*argv, "--out", str(tmp_path / "geometric.json"), "--exports", str(out)]) == 0
    capsys.readouterr()
    text = (out / "calibration.conf").read_text()
    assert "# Large delta_d of joints 2-4" in text
    robot = load_robot("ur5", calibration=out / "calibration.conf")
    nominal = load_robot("ur5")
    delta_d = np.subtract(robot.d, nominal.d)
    assert np.abs(delta_d).max() > 100.0  # m
    assert abs(delta_d[1:4].sum()) < 0.01  # m: they cancel along the nearly common axis
    deltas = json.loads((out / "ur_deltas.json").read_text())
    np.testing.assert_array_equal(delta_d, deltas["delta_d"])
    model = models.load(tmp_path / "geometric.json")
    rng = np.random.default_rng(5)
    q = np.vstack([raw_jacobi()[0], rng.uniform(-np.pi, np.pi, (500, 6))])
    frame = deltas["tracker_from_base"]
    positions = chain_positions(
        robot.d, robot.a, robot.alpha, robot.theta_offset, deltas["tool_point_m"], q
    )
    positions = positions @ np.array(frame["R"]).T + frame["t_m"]
    assert np.abs(positions - model.predict(q)).max() < 1e-9  # m
