"""The documentation: its example runs as committed, its numbers are right by independent
code, it lists every command and module, and the site builds offline without a warning.

No test here reads prose: figures come from committed files (docs/examples/, the results
files that docs/hooks.py turns into tables), and the lists are checked by name. Also: the
top level of ``calib_lib`` (lazy entries) and the notebooks' typed parameters, which the
pipeline page's "Running the notebooks by hand" relies on.
"""

import contextlib
import io
import json
import os
import re
import subprocess
import sys
from pathlib import Path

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
from calib_lib.workbook.cli import build_parser, main

ROOT = config.PROJECT_ROOT
README = ROOT / "README.md"
EXAMPLES = ROOT / "docs" / "examples"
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


def readme_part(name: str) -> str:
    """The README between its snippet markers ``[start:name]`` and ``[end:name]`` (the
    parts that docs/commands.md includes)."""
    text = README.read_text(encoding="utf-8")
    return text[text.index(f"[start:{name}]") : text.index(f"[end:{name}]")]


@pytest.fixture(scope="module")
def example():
    """docs/examples/quickstart.py, run from the project folder: (namespace, stdout, printed)."""
    path = EXAMPLES / "quickstart.py"
    namespace = {"__name__": "docs_example"}
    stdout = io.StringIO()
    with contextlib.chdir(ROOT), contextlib.redirect_stdout(stdout):
        exec(compile(path.read_text(encoding="utf-8"), str(path), "exec"), namespace)
    return namespace, stdout.getvalue(), (EXAMPLES / "quickstart.txt").read_text(encoding="utf-8")


def number(pattern: str, text: str) -> float:
    return float(re.search(pattern, text).group(1))


def test_example_prints_what_is_committed(example):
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
    assert calib_lib.METHODS is calib_lib.calibrate.models.METHODS  # with "auto"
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


def test_by_hand_calls_every_notebook_in_order():
    """docs/examples/by_hand.sh (included in the pipeline page): a papermill call of every
    notebook, in order, with parameters it declares."""
    script = (EXAMPLES / "by_hand.sh").read_text(encoding="utf-8")
    calls = re.findall(r"^papermill notebooks/(\w+)\.ipynb .*$", script, flags=re.M)
    names = sorted(p.stem for p in config.NOTEBOOKS_DIR.glob("*.ipynb"))
    assert calls == names
    for name, call in zip(names, re.findall(r"^papermill .*$", script, flags=re.M), strict=True):
        given = set(re.findall(r"-p (\w+)", call))
        declared = set(papermill.inspect_notebook(str(config.NOTEBOOKS_DIR / f"{name}.ipynb")))
        assert given and given <= declared, name
        assert {"dataset", "output_dir"} <= given or name == "00_derive_kinematics", name


def test_calibration_conf_with_large_d_deltas_has_the_model_fk(tmp_path, capsys):
    """calib fit --exports on the real UR5: d deltas of hundreds of metres that cancel; the
    file (read back with its comment) gives the model's FK to 1e-9 m by plain DH products."""
    out = tmp_path / "exports"
    argv = ["fit", str(config.REAL_UR5_DIR), "--method", "geometric"]
    assert main([*argv, "--out", str(tmp_path / "geometric.json"), "--exports", str(out)]) == 0
    console = capsys.readouterr()
    text = (out / "calibration.conf").read_text()
    assert "# Large delta_d of joints 2-4" in text
    # the file and the console say which model it holds and flag its angle deltas (issue 30)
    assert "these files hold the geometric model" in console.out
    # hundreds of metres, as in UR's own files, and theta deltas of about a radian that sum to
    # nearly nothing over the parallel joints 2-4: no controller warning
    assert console.err == "" and "WARNING" not in text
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


def command_names(parser, prefix="calib") -> set[str]:
    """``calib COMMAND`` for every subcommand of the parser, ``calib iso9283 STEP`` for steps."""
    names = set()
    for action in parser._actions:
        if action.__class__.__name__ == "_SubParsersAction":
            for name, sub in action.choices.items():
                steps = command_names(sub, f"{prefix} {name}")
                names |= steps or {f"{prefix} {name}"}
    return names


def make_targets() -> set[str]:
    """The Makefile's targets with a ``## `` help text (what ``make help`` lists)."""
    text = (ROOT / "Makefile").read_text(encoding="utf-8")
    return set(re.findall(r"^([a-zA-Z_-]+):.*## ", text, flags=re.M))


def table_entries(part: str) -> set[str]:
    """The first column's command of each table row: ``calib fit``, ``make report``."""
    firsts = re.findall(r"^\| `([^`]+)` \|", part, flags=re.M)
    entries = set()
    for first in firsts:
        words = first.split()
        n = next((k for k, w in enumerate(words) if not re.fullmatch(r"[a-z][a-z0-9-]*", w)), None)
        entries.add(" ".join(words[:n]))
    return entries


def test_command_table_lists_every_command_and_make_target():
    entries = table_entries(readme_part("commands"))
    commands = command_names(build_parser())
    assert {"calib compensate", "calib iso9283 plan", "calib iso9283 evaluate"} <= commands
    assert commands <= entries, commands - entries
    targets = {f"make {t}" for t in make_targets()}
    assert {"make docs", "make test", "make help"} <= targets
    assert targets <= entries, targets - entries


#: folders the layout describes as a whole, not module by module
WHOLE = {"io", "simulate", "plots", "calibrate/models", "workbook/steps", "workbook/batch"}
WHOLE |= {"workbook/cli"}  # when the CLI is a package: its modules are the `calib` command


def test_layout_lists_every_module():
    """Every module of calib_lib by name in the layout (``name.py`` at the top level), or its
    folder (a WHOLE one) by name."""
    layout = readme_part("layout")
    words = set(re.findall(r"[a-z0-9_]+(?:\.py)?", layout))
    package = ROOT / "calib_lib"
    missing = []
    for path in sorted(package.rglob("*.py")):
        folder = path.parent.relative_to(package).as_posix()
        if path.name == "__init__.py":
            name = path.parent.name
        elif any(folder == w or folder.startswith(w + "/") for w in WHOLE):
            name = next(w for w in WHOLE if folder == w or folder.startswith(w + "/"))
            name = name.rsplit("/", 1)[-1]
        else:
            name = path.name if folder == "." else path.stem
        if name not in words:
            missing.append(path.relative_to(package).as_posix())
    assert not missing, missing


def mkdocs_build(site: Path) -> subprocess.CompletedProcess:
    mkdocs = Path(sys.executable).parent / "mkdocs"
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1", "PYTHONPATH": str(ROOT)}
    argv = [str(mkdocs), "build", "--strict", "--site-dir", str(site)]
    return subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, env=env, timeout=120)


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """The docs site, built as make docs builds it (strict), into a temporary folder."""
    site = tmp_path_factory.mktemp("site")
    done = mkdocs_build(site)
    return site, done


def test_docs_build_strictly_without_warnings(site):
    folder, done = site
    log = done.stdout + done.stderr
    assert done.returncode == 0, log
    assert not re.findall(r"^.*\b(WARNING|ERROR)\b.*$", log, flags=re.M)
    pages = {p.stem for p in (ROOT / "docs").glob("*.md")}
    assert pages <= {p.stem for p in folder.glob("*.html")}  # every page built


def test_docs_fetch_nothing_from_the_network(site):
    """No script, style sheet or font from another host: the site reads offline."""
    folder, _ = site
    for page in folder.rglob("*.html"):
        html = page.read_text(encoding="utf-8")
        assert not re.findall(r"<(?:script|link|img)[^>]+(?:src|href)=\"(?:https?:)?//", html), page
        assert "fonts.googleapis" not in html and "fonts.gstatic" not in html, page
    assert (folder / "search" / "search_index.json").is_file()  # search, built locally


def rendered_tables(page: Path, header: str) -> list[list[list[str]]]:
    """The body rows (cells as text) of each HTML table of a page whose header row starts
    with ``header``, in page order."""
    html = page.read_text(encoding="utf-8")
    tables = []
    for table in re.findall(r"<table>(.*?)</table>", html, flags=re.S):
        cells = [re.findall(r"<t[hd][^>]*>(.*?)</t[hd]>", row) for row in table.split("<tr>")[1:]]
        if cells and cells[0][0] == header:
            tables.append(cells[1:])
    return tables


def shown(rows: list[list[str]], label: str) -> list[float]:
    return [float(x) for x in next(row for row in rows if row[0] == label)[1:]]


def test_results_tables_are_the_committed_result_files(site):
    """The results and benchmarks pages show the committed files' numbers, to 0.1 um."""
    folder, _ = site
    expected = ROOT / "tests" / "data" / "expected"
    m = json.loads((expected / "default-metrics.json").read_text())
    holdout, compensation, real = rendered_tables(folder / "results.html", "model")[:3]
    for label in ("nominal", "mlssvr", "geometric", "hybrid", "auto"):
        stats = m["holdout"][label]
        wanted = [stats["mae_um"]["mean"], *(stats[k] for k in ("mean3d_um", "rms_um"))]
        wanted += [stats["p95_um"], stats["max_um"], stats["n"]]
        np.testing.assert_allclose(shown(holdout, label), wanted, atol=0.05 + 1e-9)
    floor = m["beyond"]["noise_floor_holdout"]["mean3d_um"]
    assert shown(holdout, "noise floor (the true model)")[1] == pytest.approx(floor, abs=0.05)
    reached = m["beyond"]["compensation"]["geometric"]["mean3d_um"]
    assert shown(compensation, "geometric")[1] == pytest.approx(reached, abs=0.05)
    sync, table3 = rendered_tables(folder / "results.html", "")
    assert sync[-1] == ["static samples", str(m["sync"]["static_count"])]
    csv = pd.read_csv(expected / "default-table3.csv", dtype=str)
    assert table3 == csv.to_numpy().tolist()  # as written in the file
    bench = json.loads((ROOT / "benchmarks" / "results" / "accuracy.json").read_text())
    for label, stats in bench["real-ur5-jacobi2025"].items():
        if label != "seconds":
            wanted = [stats[k] for k in ("mean3d_um", "p95_um", "max_um")]
            np.testing.assert_allclose(shown(real, label), wanted, atol=0.05 + 1e-9)
    (ratios,) = rendered_tables(folder / "benchmarks.html", "model")
    paper = bench["simulated-paper"]["geometric"]["floor_ratio_mae"]
    assert shown(ratios, "geometric")[0] == pytest.approx(paper, abs=5e-4 + 1e-12)


def _rows(part: str) -> dict[str, str]:
    """Each calib row of the command table: its command (``calib fit``) -> the whole row."""
    rows = {}
    for line in part.splitlines():
        found = table_entries(line)
        if found and line.startswith("| `calib "):
            rows[found.pop()] = line
    return rows


def _subparser(parser, words: list[str]):
    for action in parser._actions:
        if action.__class__.__name__ == "_SubParsersAction" and words:
            return _subparser(action.choices[words[0]], words[1:])
    return parser


def test_command_rows_are_the_commands_with_their_own_options():
    """Two ways (issue 30): a row for every calib subcommand and none for another, each
    naming only options its command has; the compensate row and help name every model kind
    that compensates (``compensation.METHODS``) and every status."""
    from calib_lib.calibrate import compensation

    rows = _rows(readme_part("commands"))
    parser = build_parser()
    assert set(rows) == command_names(parser)
    for command, row in rows.items():
        sub = _subparser(parser, command.split()[1:])
        known = {s for action in sub._actions for s in action.option_strings}
        used = set(re.findall(r"(?<![\w-])--[a-z][a-z0-9-]*", row))
        assert used <= known, (command, used - known)
    row = rows["calib compensate"]
    model_help = _subparser(parser, ["compensate"])._actions[1].help
    for kind in compensation.METHODS:
        assert f"{kind}," in row or f"{kind} or" in row or f"or {kind}" in row, kind
        assert kind in model_help, kind
    for status in ("ok", "unreachable", "singular", "near a singularity", "joint limit"):
        assert f"`{status}`" in row, status
