"""Every run knob (a RunSettings field) has one name and one default: as the option of
calib run, report, batch (fit and sync where it applies), as the settings field and as
the parameter of every notebook that takes it."""

from __future__ import annotations

import dataclasses
import json

import pytest

from calib_lib import config, sync
from calib_lib.errors import UsageError
from calib_lib.paper import STATIC_SPEED_MM_S
from calib_lib.workbook.cli import _settings, build_parser
from calib_lib.workbook.settings import DEFAULTS, RunSettings

KNOBS = [f.name for f in dataclasses.fields(RunSettings)]
RUN_COMMANDS = {"run": ["run", "x"], "report": ["report"], "batch": ["batch", "x"]}
FIT = ["fit", "x", "--method", "nominal", "--out", "m.json"]
SYNC = ["sync", "x", "--out", "o"]
NOT_KNOBS = {"dataset", "output_dir", "robot"}  # the notebooks' inputs, not settings


def _subparser(name: str):
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    return sub.choices[name]


def _options(name: str) -> dict:
    """dest -> the option's action, for the run-settings options of a command."""
    return {a.dest: a for a in _subparser(name)._actions if a.option_strings}


def _flag(knob: str) -> str:
    name = knob.replace("_", "-")
    return f"--no-{name}" if getattr(DEFAULTS, knob) is True else f"--{name}"


def _parameters(path) -> dict:
    """name -> value of a notebook's parameters cell, run as papermill runs it."""
    cells = json.loads(path.read_text())["cells"]
    tagged = [c for c in cells if "parameters" in c.get("metadata", {}).get("tags", [])]
    assert len(tagged) == 1, path.name
    namespace: dict = {}
    exec("".join(tagged[0]["source"]), namespace)  # the repository's own cell
    return {k: v for k, v in namespace.items() if not k.startswith("__") and k != "DEFAULTS"}


NOTEBOOKS = {p.stem: _parameters(p) for p in sorted(config.NOTEBOOKS_DIR.glob("*.ipynb"))}


def test_the_knobs_are_the_settings_fields():
    assert len(KNOBS) == 14 and {"threshold_mm_s", "min_static", "estimate_drift"} <= set(KNOBS)


@pytest.mark.parametrize("command", RUN_COMMANDS)
@pytest.mark.parametrize("knob", KNOBS)
def test_each_knob_is_one_option_of_its_name_and_default(command, knob):
    options = _options(command)
    assert knob in options, f"calib {command} has no option for {knob}"
    action = options[knob]
    assert action.option_strings[0] == _flag(knob)
    assert action.default == getattr(DEFAULTS, knob)
    assert sum(a.dest == knob for a in options.values()) == 1
    parsed = _settings(build_parser().parse_args(RUN_COMMANDS[command]))
    assert getattr(parsed, knob) == getattr(DEFAULTS, knob)


def test_fit_and_sync_take_the_knobs_that_apply_to_them():
    fit, synchronise = _options("fit"), _options("sync")
    assert {k for k in KNOBS if k in fit} == {
        "seed",
        "search",
        "cv",
        "threshold_mm_s",
        "min_static",
        "estimate_drift",
        "average_dwells",
    }
    assert {k for k in KNOBS if k in synchronise} == {
        "threshold_mm_s",
        "min_static",
        "estimate_drift",
        "average_dwells",
    }
    for options in (fit, synchronise):
        for knob in KNOBS:
            if knob in options:
                assert options[knob].option_strings[0] == _flag(knob)
                assert options[knob].default == getattr(DEFAULTS, knob)
    assert _settings(build_parser().parse_args(FIT)) == DEFAULTS
    assert _settings(build_parser().parse_args(SYNC)) == DEFAULTS


def test_old_command_lines_still_work():
    """--threshold and --no-drift: the names before the knobs had one each."""
    parser = build_parser()
    for command in (RUN_COMMANDS["run"], FIT, SYNC):
        old = _settings(parser.parse_args([*command, "--threshold", "3.5", "--no-drift"]))
        new = _settings(parser.parse_args([*command, "--threshold-mm-s", "3.5"]))
        assert old.threshold_mm_s == new.threshold_mm_s == 3.5
        assert not old.estimate_drift and new.estimate_drift
    args = [*SYNC, "--min-static", "12", "--average-dwells"]
    assert _settings(parser.parse_args(args)) == RunSettings(min_static=12, average_dwells=True)


def test_the_sync_knobs_default_to_the_sync_settings_and_reach_them():
    """RunSettings's synchronisation defaults are SyncSettings's (and the paper's 2 mm/s)."""
    values = DEFAULTS.sync_values()
    assert sync.SyncSettings(**values) == sync.SyncSettings()
    assert set(values) == {"threshold_mm_s", "min_static", "estimate_drift", "average_dwells"}
    assert DEFAULTS.threshold_mm_s == STATIC_SPEED_MM_S == 2.0
    from calib_lib.workbook.steps.inputs import sync_settings

    chosen = RunSettings(
        threshold_mm_s=3.0, min_static=7, estimate_drift=False, average_dwells=True
    )
    assert sync_settings(chosen) == sync.SyncSettings(
        threshold_mm_s=3.0, min_static=7, estimate_drift=False, average_dwells=True
    )


@pytest.mark.parametrize("values", [{"min_static": -1}, {"threshold_mm_s": -1}])
def test_one_check_for_the_command_line_and_the_settings(values, capsys):
    from calib_lib.workbook.cli import main

    """The field's Number: the same words for a notebook's value and for the option's."""
    ((knob, value),) = values.items()
    with pytest.raises(UsageError, match=f"^{knob}: expected ") as refused:
        RunSettings(**values)
    with pytest.raises(SystemExit) as stop:
        main([*SYNC, f"{_flag(knob)}={value}"])
    assert stop.value.code == 2
    problem = str(refused.value).removeprefix(f"{knob}: ")
    err = capsys.readouterr().err
    assert err.startswith(f"error: {_flag(knob)}") and err.endswith(f": {problem}\n"), err


@pytest.mark.parametrize("notebook", NOTEBOOKS)
def test_each_notebook_parameter_is_a_knob_with_its_default(notebook):
    parameters = NOTEBOOKS[notebook]
    unknown = set(parameters) - set(KNOBS) - NOT_KNOBS
    assert not unknown, f"{notebook}: parameters that are no settings field: {unknown}"
    for knob in set(parameters) & set(KNOBS):
        expected = getattr(DEFAULTS, knob)
        if isinstance(expected, tuple):
            expected = list(expected)  # papermill passes a JSON list
        assert parameters[knob] == expected, f"{notebook}: {knob} default differs"


def test_a_notebook_that_synchronises_takes_every_sync_knob():
    """A notebook that takes one synchronisation setting takes them all, or it would
    synchronise again with other settings than the run's."""
    knobs = {f.name for f in dataclasses.fields(RunSettings) if "sync" in f.metadata}
    takers = [name for name, p in NOTEBOOKS.items() if knobs & set(p)]
    assert takers == [
        "01_synchronize",
        "02_fit_mlssvr",
        "03_figures_table3",
        "04_beyond_the_paper",
    ]
    for name in takers:
        assert knobs <= set(NOTEBOOKS[name]), name


def test_every_knob_reaches_a_notebook():
    """No setting that no notebook takes (the run passes each by its field name)."""
    taken = set().union(*NOTEBOOKS.values())
    assert set(KNOBS) <= taken
