"""calib's exit status: 2 and one line for bad input, 1 and one line for a defect of the code."""

import re

import numpy as np
import papermill
import pytest
from beyond_data import TOOL, general_joints, measure, true_robot

from calib_lib import io
from calib_lib.calibrate import planning
from calib_lib.errors import DatasetError, UsageError
from calib_lib.workbook import cli
from calib_lib.workbook.cli import main

INTERNAL = "calib: internal error (a defect in calib_lib, please report it): "


def stderr_lines(capsys) -> list[str]:
    return capsys.readouterr().err.splitlines()


def one_group_dataset(folder):
    """A static dataset whose 40 poses all belong to one group."""
    robot, true_model = true_robot(seed=3)
    samples = measure(true_model, general_joints(np.random.default_rng(4), 40))
    io.write_poses(folder / "poses.csv", samples.q, samples.xyz, group=np.zeros(40, dtype=int))
    spec = {
        "name": "one-group",
        "kind": "static",
        "robot": "ur5",
        "tool_offset_m": list(TOOL),
        "poses": {"file": "poses.csv", "angle_unit": "rad", "length_unit": "mm"},
        "source": "simulated",
    }
    io.write_dataset_yaml(folder, spec)
    return folder


@pytest.mark.parametrize(
    "args, expected",
    [
        (
            ["fit", "{tmp}/missing", "--method", "nominal", "--out", "{tmp}/m.json"],
            "error: .*missing: dataset folder not found",
        ),
        (["plan", "--n", "0", "--out", "{tmp}/plan"], "error: --n: expected a whole number"),
        (["plan", "--n", "20", "--candidates", "10", "--out", "{tmp}/p"], "error: --n 20: .*10"),
        (
            ["run", "{tmp}/missing", "--cv", "1", "--out", "{tmp}/r"],
            "error: --cv: expected a whole number from 2 to 1000, got 1",
        ),
        (["batch", "--out", "{tmp}/r"], "error: no datasets: give dataset folders or --glob"),
        (["batch", "{tmp}/x", "--workers", "0", "--out", "{tmp}/r"], "error: --workers: .* 0$"),
        (["simulate-fleet", "--n", "0", "--out", "{tmp}/f"], "error: --n: .* from 1 to 1000"),
        (["simulate", "--waypoints", "1", "--out", "{tmp}/s"], "error: --waypoints: .*got 1$"),
        (["simulate", "--dwell", "100", "--out", "{tmp}/s"], "error: program too short"),
        (
            ["plan", "--n", "3", "--candidates", "30", "--out", "{tmp}/file/plan"],
            "error: .*file.*directory",
        ),
    ],
)
def test_bad_input_is_one_line_with_status_2(tmp_path, capsys, args, expected):
    (tmp_path / "file").write_text("a file, not a folder")
    try:
        status = main([a.replace("{tmp}", str(tmp_path)) for a in args])
    except SystemExit as stop:  # refused by the parser (an option's value)
        status = stop.code
    lines = stderr_lines(capsys)
    assert status == 2 and len(lines) == 1, lines
    assert re.match(expected, lines[0]), lines[0]


def test_models_name_a_dataset_problem_not_a_defect(tmp_path, capsys):
    """One group: neither the hybrid nor the grouped MLS-SVR search can form 2 folds."""
    folder = one_group_dataset(tmp_path / "one-group")
    for method in (["hybrid"], ["mlssvr", "--search", "grouped"]):
        status = main(["fit", str(folder), "--method", *method, "--out", str(tmp_path / "m.json")])
        lines = stderr_lines(capsys)
        assert status == 2 and len(lines) == 1, lines
        assert lines[0].startswith("error: ") and "at least 2" in lines[0] and "group" in lines[0]
    assert not (tmp_path / "m.json").exists()


def test_fit_exports_of_a_model_without_parameters(tmp_path, capsys):
    folder = one_group_dataset(tmp_path / "one-group")
    args = ["fit", str(folder), "--method", "nominal", "--out", str(tmp_path / "m.json")]
    assert main([*args, "--exports", str(tmp_path / "ex")]) == 2
    assert stderr_lines(capsys)[-1] == (
        "error: --exports: only geometric and hybrid models have parameters"
    )


def _plant(monkeypatch, error):
    def broken(*args, **kwargs):
        raise error

    monkeypatch.setattr(planning, "plan", broken)


@pytest.mark.parametrize(
    "error, shown",
    [
        (
            TypeError("unsupported operand type(s) for +: 'int' and 'str'"),
            "TypeError: unsupported operand type(s) for +: 'int' and 'str'",
        ),
        (ValueError("planted\nover two lines"), "ValueError: planted over two lines"),
        (KeyError("rank"), "KeyError: 'rank'"),
        (
            papermill.PapermillExecutionError(4, 4, "fit()", "ValueError", "bad shape", ["tb"]),
            "PapermillExecutionError: in a notebook cell: ValueError: bad shape",
        ),
    ],
)
def test_a_defect_is_one_line_with_status_1(tmp_path, capsys, monkeypatch, error, shown):
    """A plain ValueError is a defect too: only DatasetError and UsageError are bad input."""
    _plant(monkeypatch, error)
    status = main(["plan", "--n", "3", "--candidates", "30", "--out", str(tmp_path / "p")])
    lines = stderr_lines(capsys)
    assert status == 1 and len(lines) == 1, lines
    assert lines[0] == f"{INTERNAL}{shown}; run with --debug for the traceback"


@pytest.mark.parametrize(
    "error, status",
    [(TypeError("planted defect"), 1), (DatasetError("poses.csv", "planted bad row"), 2)],
)
def test_debug_prints_the_traceback(tmp_path, capsys, monkeypatch, error, status):
    _plant(monkeypatch, error)
    args = ["--debug", "plan", "--n", "3", "--candidates", "30", "--out", str(tmp_path / "p")]
    assert main(args) == status
    err = capsys.readouterr().err
    assert err.startswith("Traceback (most recent call last):")
    assert "in _plan\n" in err and "in broken\n" in err  # the frames down to the raise
    assert str(error) in err.splitlines()[-1]
    assert "--debug for the traceback" not in err


def test_usage_and_dataset_errors_stay_value_errors():
    """Library callers that catch ValueError keep working."""
    assert issubclass(UsageError, ValueError) and issubclass(DatasetError, ValueError)
    assert cli.INTERNAL_ERROR + ": " == INTERNAL
