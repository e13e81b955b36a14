"""The workbook layer: layers, one default per setting, thin notebooks, reuse of steps."""

import ast
import json
import re
import subprocess
from pathlib import Path

import numpy as np
import papermill
import pytest

from calib_lib import config, io, sync
from calib_lib.errors import DatasetError, UsageError
from calib_lib.simulate import simulate, write_recording
from calib_lib.workbook import metrics_file, pipeline
from calib_lib.workbook.cli import _settings, build_parser
from calib_lib.workbook.folder import RunFolder
from calib_lib.workbook.settings import DEFAULTS, RunSettings
from calib_lib.workbook.steps import inputs

PACKAGE = Path(__file__).resolve().parents[2] / "calib_lib"
EXPECTED = Path(__file__).resolve().parents[1] / "data" / "expected"
# low to high; a module may import from its own layer or below
LAYERS = (
    {"config", "errors", "files", "folds", "paper", "reading"},
    {"robot"},
    {"io"},
    {"sync", "mlssvr", "simulate"},
    {"calibrate"},
    {"evaluate"},
    {"plots"},
    {"workbook"},
)


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _resolve(name: str) -> str:
    """The calib_lib module an imported dotted name refers to (a module or a package)."""
    parts = name.split(".")
    while parts:
        candidate = PACKAGE.parent.joinpath(*parts)
        if candidate.with_suffix(".py").is_file() or (candidate / "__init__.py").is_file():
            return ".".join(parts)
        parts = parts[:-1]
    raise AssertionError(f"cannot resolve {name}")


def _imports(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {_resolve(a.name) for a in node.names if a.name.startswith("calib_lib.")}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module.startswith("calib_lib"):
                found |= {_resolve(f"{node.module}.{a.name}") for a in node.names}
    return found


def _layer(module: str) -> int:
    top = module.split(".")[1] if "." in module else ""
    return next(i for i, names in enumerate(LAYERS) if top in names)


def _graph() -> dict[str, set[str]]:
    files = [p for p in PACKAGE.rglob("*.py") if "__pycache__" not in p.parts]
    return {_module_name(p): _imports(p) - {_module_name(p)} for p in files}


def _upward(graph) -> list[str]:
    return [
        f"{m} -> {d}"
        for m, deps in graph.items()
        if m != "calib_lib"  # the package's top level exposes entries of every layer
        for d in deps
        if d != "calib_lib" and _layer(d) > _layer(m)
    ]


def test_no_module_imports_from_a_higher_layer():
    graph = _graph()
    assert len(graph) > 60
    assert _upward(graph) == []
    graph["calib_lib.robot.kinematics"].add("calib_lib.workbook.pipeline")  # a planted one
    assert _upward(graph) == ["calib_lib.robot.kinematics -> calib_lib.workbook.pipeline"]


def test_no_import_circle():
    graph = {m: {d for d in deps if d != "calib_lib"} for m, deps in _graph().items()}
    state: dict[str, int] = {}

    def visit(module, trail):
        state[module] = 1
        for dep in sorted(graph.get(module, ())):
            # a package's __init__ importing its own submodules is not a circle
            if dep.startswith(module + ".") or module.startswith(dep + "."):
                continue
            if state.get(dep) == 1:
                raise AssertionError(" -> ".join([*trail, module, dep]))
            if dep not in state:
                visit(dep, [*trail, module])
        state[module] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module, [])


def test_cli_defaults_are_the_run_settings():
    parser = build_parser()
    for command in (["run", "x"], ["batch", "x"], ["report"]):
        assert _settings(parser.parse_args(command)) == DEFAULTS
    args = parser.parse_args(["fit", "x", "--method", "nominal", "--out", "m.json"])
    assert _settings(args) == RunSettings()
    quick = parser.parse_args(["batch", "x", "--pose-counts", "", "--no-ablation"])
    assert _settings(quick) == RunSettings(pose_counts=(), ablation=False)
    other = parser.parse_args(["run", "x", "--pose-counts", "12, 30"])
    assert _settings(other).pose_counts == (12, 30) and _settings(other).ablation


def test_pose_counts_that_are_not_numbers_are_one_line(capsys):
    with pytest.raises(SystemExit) as stop:
        build_parser().parse_args(["run", "x", "--pose-counts", "ten"])
    assert stop.value.code == 2
    assert "expected whole numbers separated by commas, got 'ten'" in capsys.readouterr().err


NOTEBOOKS = sorted(config.NOTEBOOKS_DIR.glob("*.ipynb"))
FIELDS = set(DEFAULTS.parameters())


@pytest.mark.parametrize("notebook", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_parameters_take_their_defaults_from_run_settings(notebook):
    declared = papermill.inspect_notebook(str(notebook))
    assert declared, "no parameters cell"
    for name, spec in declared.items():
        assert spec["inferred_type_name"] not in ("None", ""), name  # papermill shows the type
        if name in FIELDS:
            assert spec["default"].removeprefix("list(").startswith(f"DEFAULTS.{name}"), name
        else:
            assert name in ("dataset", "output_dir", "robot"), name


def _statements(source: str) -> int:
    """Code lines outside display: statements that are not imports or bare expressions
    (display(...), print(...), a table on the last line)."""
    lines = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.stmt) and not isinstance(
            node, ast.Expr | ast.Import | ast.ImportFrom | ast.For | ast.If
        ):
            lines |= set(range(node.lineno, node.end_lineno + 1))
    return len(lines)


@pytest.mark.parametrize("notebook", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebooks_are_thin_and_write_nothing(notebook):
    cells = json.loads(notebook.read_text())["cells"]
    code = [
        "".join(c["source"])
        for c in cells
        if c["cell_type"] == "code" and "parameters" not in c["metadata"].get("tags", [])
    ]
    assert sum(_statements(s) for s in code) <= 40
    text = "\n".join(code)
    for writer in ("open(", "to_csv", "savefig", "write_text", "models.save", ".fit("):
        assert writer not in text, writer


def _fresh_clone(tmp_path) -> Path:
    """The tracked files of the working tree in a new folder (a clone with this change)."""
    root = config.PROJECT_ROOT
    files = subprocess.run(
        ["git", "-C", str(root), "ls-files", "-co", "--exclude-standard"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    clone = tmp_path / "clone"
    for name in files:
        if (root / name).is_file():
            (clone / name).parent.mkdir(parents=True, exist_ok=True)
            (clone / name).write_bytes((root / name).read_bytes())
    return clone


@pytest.mark.parametrize("notebook", [p.stem for p in NOTEBOOKS])
def test_each_notebook_runs_alone_with_its_defaults_on_a_fresh_clone(
    notebook, tmp_path, monkeypatch
):
    clone = _fresh_clone(tmp_path)
    monkeypatch.setenv("PYTHONPATH", str(clone))  # the kernel imports the clone's calib_lib
    papermill.execute_notebook(
        str(clone / "notebooks" / f"{notebook}.ipynb"),
        str(tmp_path / "out.ipynb"),
        kernel_name=pipeline.KERNEL,
        cwd=str(clone / "notebooks"),
        progress_bar=False,
    )
    default = inputs.DEFAULT_ISO_TEST if notebook == "05_iso9283" else inputs.DEFAULT_DATASET
    run = clone / "reports" / default
    expected = {
        "00_derive_kinematics": [],
        "01_synchronize": ["static/sync.json", "static/poses.csv"],
        "02_fit_mlssvr": ["models/mlssvr.json", "tables/hyperparameters.csv"],
        "03_figures_table3": ["figures/fig11.png", "table3.csv", "heldout/mlssvr.csv"],
        "04_beyond_the_paper": ["beyond/tables/models.csv", "models/hybrid.json"],
        "05_iso9283": ["iso9283.csv", "iso9283.png"],
    }[notebook]
    for name in expected:
        assert (run / name).is_file(), name


def test_synchronisation_runs_once_and_is_reused(tmp_path, monkeypatch):
    data = io.load_dataset(write_recording(simulate("quick", seed=3), tmp_path / "raw"))
    folder = RunFolder(tmp_path / "run")
    first = inputs.synchronised(data, folder, DEFAULTS)
    calls = []
    real = sync.synchronize
    monkeypatch.setattr(sync, "synchronize", lambda *a, **k: calls.append(1) or real(*a, **k))
    again = inputs.synchronised(data, folder, DEFAULTS)
    assert calls == []  # loaded from static/
    assert np.array_equal(again.q, first.q) and again.clock.offset_s == first.clock.offset_s
    assert np.array_equal(again.clock.correlation, first.clock.correlation)
    other = inputs.synchronised(data, folder, RunSettings(threshold_mm_s=1.0))
    assert calls == [1]  # other settings: synchronised again
    assert other.counts["static"] < first.counts["static"]


def test_metrics_file_merges_held_out_entries_and_rejects_unknown_sections(tmp_path):
    path = tmp_path / "metrics.json"
    metrics_file.update(path, dataset="d", holdout={"nominal": {"n": 1}})
    metrics_file.update(path, holdout={"geometric": {"n": 2}}, beyond={"x": 1})
    content = metrics_file.read(path)
    assert content["holdout"] == {"nominal": {"n": 1}, "geometric": {"n": 2}}
    assert content["dataset"] == "d" and content["beyond"] == {"x": 1}
    with pytest.raises(ValueError):
        metrics_file.update(path, tables={})
    path.write_text('{"foo": 1}')
    with pytest.raises(DatasetError, match="unknown sections"):
        metrics_file.read(path)


@pytest.mark.parametrize(
    "values", [{"cv": 1}, {"search": "random"}, {"protocol": "loo"}, {"threshold_mm_s": 0}]
)
def test_bad_run_settings_are_usage_errors(values):
    with pytest.raises(UsageError):
        RunSettings(**values)


def _relative_difference(a, b, path=""):
    """Largest relative difference of the numbers of two JSON values (keys must agree)."""
    if isinstance(a, dict):
        assert set(a) == set(b), (path, set(a) ^ set(b))
        return max((_relative_difference(a[k], b[k], f"{path}/{k}") for k in a), default=0.0)
    if isinstance(a, list):
        assert len(a) == len(b), path
        return max(
            (_relative_difference(x, y, path) for x, y in zip(a, b, strict=True)), default=0.0
        )
    if isinstance(a, float) or isinstance(b, float):
        return abs(a - b) / max(abs(a), abs(b), 1e-300)
    assert a == b, (path, a, b)
    return 0.0


def test_default_run_equals_the_committed_expected_results(tmp_path, capfd):
    """``calib run`` on the default dataset: progress and no warning on the console; its
    metrics.json and table3.csv as committed before the workbook layer was rebuilt
    (provenance aside; ``beyond.compensation`` since issue 17's compensation; the
    scenario's realism, the auto method and the hybrid's extended search since issue
    15; the sync's drift factor since issue 18: drift -0.0132 ppm for -0.0137, every
    other figure within 3e-6 relative, table3.csv unchanged), to 1e-9 relative."""
    from calib_lib.workbook.cli import main

    folder = write_recording(simulate("paper", seed=0), tmp_path / "raw")
    assert main(["run", str(folder), "--out", str(tmp_path / "reports")]) == 0
    console = capfd.readouterr()
    assert not [line for line in console.err.splitlines() if line.strip()], console.err
    progress = [line for line in console.out.splitlines() if " ... " in line]
    assert [line.split(":")[0] for line in progress] == [p.stem for p in NOTEBOOKS[:5]]
    out = tmp_path / "reports" / "sim-paper-seed0"
    got = json.loads((out / "metrics.json").read_text())
    want = json.loads((EXPECTED / "default-metrics.json").read_text())
    got.pop("provenance"), want.pop("provenance")
    assert _relative_difference(got, want) < 1e-9
    assert (out / "table3.csv").read_text() == (EXPECTED / "default-table3.csv").read_text()


def test_thirty_poses_run_with_the_geometric_models_and_a_reported_mlssvr_skip(tmp_path, capsys):
    """Fewer poses than MLS-SVR's 40 regressors: every other model runs, MLS-SVR is skipped."""
    from beyond_data import general_joints, measure, true_robot

    from calib_lib.workbook.cli import main

    robot, true_model = true_robot(seed=5)
    samples = measure(true_model, general_joints(np.random.default_rng(6), 30))
    folder = tmp_path / "thirty"
    io.write_poses(folder / "poses.csv", samples.q, samples.xyz, group=samples.group)
    spec = {"name": "thirty", "kind": "static", "robot": "ur5", "source": "simulated"}
    poses = {"file": "poses.csv", "angle_unit": "rad", "length_unit": "mm"}
    spec |= {"tool_offset_m": list(robot.tool), "poses": poses}
    io.write_dataset_yaml(folder, spec)
    assert main(["run", str(folder), "--out", str(tmp_path / "out")]) == 0
    capsys.readouterr()
    metrics = metrics_file.read(tmp_path / "out" / "thirty" / "metrics.json")
    assert metrics["hyperparameters"]["skipped"].startswith("MLS-SVR not identifiable: 30 ")
    assert set(metrics["holdout"]) == {"nominal", "geometric", "hybrid", "auto"}
    assert metrics["holdout"]["geometric"]["n"] == 30
    assert "calibrated" not in metrics["table3"]
    models_table = (tmp_path / "out" / "thirty" / "beyond" / "tables" / "models.csv").read_text()
    assert "mlssvr" not in models_table and "geometric" in models_table
    html = (tmp_path / "out" / "thirty" / "report.html").read_text()
    assert "MLS-SVR not identifiable: 30 static samples" in html


def test_default_dataset_is_simulated_again_when_the_simulator_changed(
    tmp_path, monkeypatch, capsys
):
    from calib_lib import config
    from calib_lib.io.truth import truth_path
    from calib_lib.workbook.steps import inputs

    monkeypatch.setattr(config, "RAW_DIR", tmp_path)
    folder = inputs.default_dataset()
    assert "simulating the default dataset" in capsys.readouterr().out
    assert inputs.default_dataset() == folder
    assert capsys.readouterr().out == ""  # the same simulator: kept
    truth = truth_path(folder)
    text = truth.read_text()
    assert "simulator_fingerprint" in text
    truth.write_text(re.sub(r"simulator_fingerprint: \S+", "simulator_fingerprint: older", text))
    inputs.default_dataset()
    assert "simulating the default dataset" in capsys.readouterr().out
    assert "simulator_fingerprint: older" not in truth.read_text()
