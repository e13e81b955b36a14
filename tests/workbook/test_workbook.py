"""The workbook layer: layers, one default per setting, thin notebooks, reuse of steps."""

import ast
import json
import re
from pathlib import Path

import numpy as np
import papermill
import pytest

from calib_lib import config, io, sync
from calib_lib.errors import DatasetError, UsageError
from calib_lib.simulate import simulate, write_recording
from calib_lib.workbook import metrics_file
from calib_lib.workbook.cli import _settings, build_parser
from calib_lib.workbook.folder import RunFolder
from calib_lib.workbook.settings import DEFAULTS, RunSettings
from calib_lib.workbook.steps import inputs

PACKAGE = Path(__file__).resolve().parents[2] / "calib_lib"
# low to high; a module may import from its own layer or below
LAYERS = (
    {
        "config",
        "errors",
        "files",
        "folds",
        "lazy",
        "paper",
        "parallel",
        "progress",
        "reading",
        "values",
    },
    {"robot"},
    {"io"},
    {"sync", "mlssvr", "simulate"},
    {"calibrate"},
    {"evaluate"},
    {"plots"},
    {"workbook"},
)
# inside workbook/, low to high, by the name below calib_lib.workbook: the run's parts
# (settings, files, pages, kernels), the notebooks' steps, a single run, the batch runner
# over many runs, the command line over all
WORKBOOK_LAYERS = (
    {
        "settings",
        "folder",
        "provenance",
        "metrics_file",
        "describe",
        "html_safety",
        "mathml",
        "kernels",
        "cache",
        "summary_page",
    },
    {"steps"},
    # one command's work each
    {"pipeline", "fitting", "registering", "model_files", "plans", "checking"},
    {"batch"},
    {"cli"},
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


def _workbook_part(module: str) -> str | None:
    """The name below calib_lib.workbook (``batch`` for calib_lib.workbook.batch.jobs)."""
    parts = module.split(".")
    return parts[2] if parts[:2] == ["calib_lib", "workbook"] and len(parts) > 2 else None


def _upward_in_workbook(graph) -> list[str]:
    def layer(part):
        return next(i for i, names in enumerate(WORKBOOK_LAYERS) if part in names)

    return [
        f"{m} -> {d}"
        for m, deps in graph.items()
        if _workbook_part(m)
        for d in deps
        if _workbook_part(d) and layer(_workbook_part(d)) > layer(_workbook_part(m))
    ]


def test_inside_the_workbook_no_module_imports_from_a_higher_sub_layer():
    """steps < pipeline < batch < cli: a single run never depends on the batch runner."""
    graph = _graph()
    parts = {_workbook_part(m) for m in graph} - {None}
    assert not parts - set().union(*WORKBOOK_LAYERS), "give each workbook module its sub-layer"
    assert {"steps", "pipeline", "batch", "cli"} <= parts
    assert _upward_in_workbook(graph) == []
    graph["calib_lib.workbook.pipeline"].add("calib_lib.workbook.batch.kernels")  # a planted one
    assert _upward_in_workbook(graph) == [
        "calib_lib.workbook.pipeline -> calib_lib.workbook.batch.kernels"
    ]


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
    err = capsys.readouterr().err
    assert err == (
        "error: --pose-counts: expected whole numbers separated by commas, each from 2 to "
        "1000, got 'ten'\n"
    )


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
