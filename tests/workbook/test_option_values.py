"""Values and paths that must not pass unchecked (issue 26): every numeric option of every
``calib`` command is a ``calib_lib.values.Number`` that refuses non-finite and absurd values
in one line naming the option; a user's path that the system refuses (a link loop, an I/O
error, a relative path in a deleted working directory) is one line naming it."""

from __future__ import annotations

import argparse
import errno
import math
import os
from pathlib import Path

import pytest

from calib_lib.errors import UsageError
from calib_lib.values import Number
from calib_lib.workbook.cli import build_parser, main
from calib_lib.workbook.settings import RunSettings

MODEL = Path(__file__).parents[1] / "data" / "models" / "geometric-v1.json"  # with drift
ABSURD = ("inf", "nan", "-inf", "-1e308", "1e308", "9" * 400)  # the last: beyond a float
# the shortest command line of each command that takes numeric options (nothing runs:
# the parser refuses the value first)
MINIMAL = {
    "run": ["run", "x"],
    "report": ["report"],
    "fit": ["fit", "x", "--method", "nominal", "--out", "m.json"],
    "register": ["register", "m.json", "x", "--out", "o.json"],
    "check": ["check", "x"],
    "sync": ["sync", "x", "--out", "o"],
    "simulate": ["simulate", "--out", "o"],
    "plan": ["plan", "--out", "o"],
    "batch": ["batch", "x"],
    "simulate-fleet": ["simulate-fleet", "--n", "2", "--out", "o"],
    "iso9283 plan": ["iso9283", "plan", "--out", "o"],
}
# numeric options that are not one Number, and why
NOT_ONE_NUMBER = {
    (command, "pose_counts"): "a list: each count is settings.POSE_COUNT (tested below)"
    for command in ("run", "report", "batch")
}


def _commands(parser, prefix=()):
    """(command name, its parser) for every command and nested step of ``calib``."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield " ".join((*prefix, name)), sub
                yield from _commands(sub, (*prefix, name))


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _is_numeric(action) -> bool:
    """An option that takes a number: by its type, its default or its const."""
    if action.nargs == 0:  # a flag (store_true, ...): takes no value
        return False
    listed = isinstance(action.default, tuple) and all(map(_is_number, action.default))
    given = _is_number(action.default) or _is_number(action.const) or listed
    return action.type in (int, float) or isinstance(action.type, Number) or given


def _numeric_options(parser):
    """(command, action) of every numeric option, and those that are not one Number."""
    found, unchecked = [], []
    for command, sub in _commands(parser):
        for action in sub._actions:
            if action.option_strings and _is_numeric(action):
                if isinstance(action.type, Number):
                    found.append((command, action))
                elif (command, action.dest) not in NOT_ONE_NUMBER:
                    unchecked.append((command, action.dest))
    return found, unchecked


NUMERIC = _numeric_options(build_parser())[0]


def test_every_numeric_option_is_a_number_bounded_on_both_sides():
    found, unchecked = _numeric_options(build_parser())
    assert unchecked == []
    assert len(found) >= 40  # run, report, batch, fit, sync, simulate, the plans: all seen
    for command, action in found:
        spec = action.type
        assert spec.low is not None and spec.high is not None, (command, action.dest)
        assert math.isfinite(spec.low) and math.isfinite(spec.high)
        if action.default is not None:  # every default passes its own check
            assert spec.problem(action.default) == "", (command, action.dest)


def test_a_new_numeric_option_without_the_helper_fails_the_walk():
    """A plain ``type=float`` or a numeric default, as a new command would add them."""
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    sub.choices["plan"].add_argument("--speed", type=float)
    sub.choices["predict"].add_argument("--limit", default=3)
    assert sorted(_numeric_options(parser)[1]) == [("plan", "speed"), ("predict", "limit")]


@pytest.mark.parametrize("command, action", NUMERIC, ids=[f"{c}:{a.dest}" for c, a in NUMERIC])
def test_absurd_values_are_one_line_naming_the_option(command, action, capsys):
    flags = "/".join(action.option_strings)
    count = action.nargs if isinstance(action.nargs, int) else 1
    for text in ABSURD:
        with pytest.raises(argparse.ArgumentTypeError):
            action.type(text)
        # '-1e308' after a flag of 3 values reads as an option to argparse: it refuses
        # with "--tool: expected 3 arguments", one line naming the option too
        given = (
            [f"{action.option_strings[0]}={text}"]
            if count == 1
            else [action.option_strings[0], *[text] * count]
        )
        with pytest.raises(SystemExit) as stop:
            main([*MINIMAL[command], *given])
        lines = capsys.readouterr().err.splitlines()
        assert stop.value.code == 2 and len(lines) == 1, lines
        assert lines[0].startswith(f"error: {flags}: expected "), lines


def test_dwell_inf_is_refused_and_nothing_is_written(tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:
        main(["iso9283", "plan", "--dwell", "inf", "--out", str(tmp_path / "plan")])
    assert stop.value.code == 2
    assert capsys.readouterr().err == (
        "error: --dwell: expected a finite number of seconds > 0 and <= 3600, got inf\n"
    )
    assert list(tmp_path.iterdir()) == []


def test_a_far_tracker_is_one_line_naming_the_option(capsys):
    with pytest.raises(SystemExit):
        main(["iso9283", "plan", "--tracker-position", "1e308", "0", "0", "--out", "o"])
    assert capsys.readouterr().err == (
        "error: --tracker-position: expected a finite number of metres from -100 to 100, "
        "got 1e308\n"
    )


@pytest.mark.parametrize(
    "text, value",
    [("0", 0), ("4294967295", 2**32 - 1), (" 7 ", 7)],
)
def test_a_seed_takes_whole_numbers_in_numpys_range(text, value):
    from calib_lib.values import SEED

    assert SEED(text) == value
    for bad in ("-1", "4294967296", "1.5", "1e3", "", "seven"):
        with pytest.raises(argparse.ArgumentTypeError, match=f"got {bad}$"):
            SEED(bad)


@pytest.mark.parametrize(
    "values",
    [
        {"cv": math.inf},
        {"cv": 2.5},
        {"threshold_mm_s": math.nan},
        {"min_static": -1},
        {"candidates": True},
        {"compensation_targets": 10**7},
        {"seed": -3},
        {"pose_counts": (10, math.inf)},
        {"pose_counts": (10, 10**6)},
        {"pose_counts": (math.nan,)},
    ],
)
def test_run_settings_given_in_python_meet_the_same_numbers(values):
    """A notebook's parameters reach RunSettings without the parser: the same checks."""
    name = next(iter(values))
    with pytest.raises(UsageError, match=f"^{name}: expected "):
        RunSettings(**values)


def test_pose_counts_are_bounded(capsys):
    for text in ("10,inf", "10,1e308", "10,-1e308", "nan", "10,100000"):
        with pytest.raises(SystemExit):
            main(["run", "x", f"--pose-counts={text}"])
        lines = capsys.readouterr().err.splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: --pose-counts: expected"), lines


# --- paths the system refuses ---------------------------------------------------------


def _loop(folder: Path) -> Path:
    os.symlink("b", folder / "a")
    os.symlink("a", folder / "b")
    return folder / "a"


def _joints(folder: Path, time_s: float = 1.0) -> Path:
    path = folder / "joints.csv"
    path.write_text(
        f"q1,q2,q3,q4,q5,q6,time\n0,-1.5,1.5,0,1.5,0,0\n0.1,-1.4,1.4,0,1.5,0,{time_s}\n"
    )
    return path


def _run(args, capsys) -> tuple[int, list[str]]:
    status = main([str(a) for a in args])
    return status, capsys.readouterr().err.splitlines()


def test_a_link_loop_as_out_or_joints_is_one_line_naming_it(tmp_path, capsys):
    loop = _loop(tmp_path)
    joints = _joints(tmp_path)
    status, lines = _run(["predict", MODEL, "--joints", joints, "--out", loop], capsys)
    assert status == 2 and lines == [f"error: --out {loop}: a symbolic-link loop"]
    out = tmp_path / "p.csv"
    status, lines = _run(["predict", MODEL, "--joints", loop, "--out", out], capsys)
    assert status == 2 and lines == [f"error: {loop}: a symbolic-link loop"]
    assert not out.exists()


def test_a_link_loop_met_by_any_resolve_is_one_line(tmp_path, capsys):
    """A loop at --out is named with its option (the declared outputs); one at OUT/<name>
    is a path that exists and is not calib's: refused, one line naming it."""
    loop = _loop(tmp_path)
    status, lines = _run(["simulate", "--scenario", "quick", "--out", loop], capsys)
    assert status == 2 and lines == [f"error: --out {loop}: a symbolic-link loop"]
    out = tmp_path / "out"
    out.mkdir()
    inner = _loop(out)
    inner.rename(out / "sim-quick-seed0")
    status, lines = _run(["simulate", "--scenario", "quick", "--out", out], capsys)
    assert status == 2 and len(lines) == 1, lines
    assert lines[0].startswith(f"error: {out / 'sim-quick-seed0'}: exists and is not an output")
    assert sorted(p.name for p in out.iterdir()) == ["b", "sim-quick-seed0"]


@pytest.mark.parametrize(
    "command",
    [
        ["predict", MODEL, "--joints", "{joints}", "--out", "rel.csv"],
        ["iso9283", "plan", "--cycles", "2", "--out", "rel-plan"],
    ],
    ids=["check_apart", "writer"],
)
def test_a_relative_out_in_a_deleted_working_directory(tmp_path, monkeypatch, capsys, command):
    joints = _joints(tmp_path)
    gone = tmp_path / "gone"
    gone.mkdir()
    monkeypatch.chdir(gone)
    gone.rmdir()
    status, lines = _run([str(a).replace("{joints}", str(joints)) for a in command], capsys)
    assert status == 2 and len(lines) == 1, lines
    assert lines[0].startswith("error: --out rel")
    assert "working directory no longer exists" in lines[0]


def test_an_io_error_while_reading_names_the_file(tmp_path, monkeypatch, capsys):
    """The disk fails under the joints file (EIO on read): its name, in one line."""
    joints = _joints(tmp_path)
    real = os.fdopen

    class Failing:
        def __init__(self, fd):
            self.file = real(fd, "rb")

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.file.close()

        def read(self, *args):
            raise OSError(errno.EIO, os.strerror(errno.EIO))

    def fdopen(fd, *args, **kwargs):
        if os.path.realpath(f"/proc/self/fd/{fd}") == str(joints):
            return Failing(fd)
        return real(fd, *args, **kwargs)

    monkeypatch.setattr(os, "fdopen", fdopen)
    status, lines = _run(["predict", MODEL, "--joints", joints, "--out", tmp_path / "p"], capsys)
    assert status == 2
    assert lines == [f"error: {joints}: cannot read it (Input/output error)"]


def test_predict_refuses_a_time_stamp_beyond_1e10_s_naming_the_line(tmp_path, capsys):
    joints = _joints(tmp_path, time_s=1e11)
    out = tmp_path / "p.csv"
    status, lines = _run(["predict", MODEL, "--joints", joints, "--out", out], capsys)
    assert status == 2 and len(lines) == 1, lines
    assert lines[0] == (
        f"error: {joints}: line 3: time 1e+11 s lies beyond +-1e+10 s (the year 2286 in Unix "
        "time); no clock gives it"
    )
    assert not out.exists()
    ok = _joints(tmp_path, time_s=1e10)  # the limit itself is a time stamp
    assert _run(["predict", MODEL, "--joints", ok, "--out", out], capsys)[0] == 0


def test_a_name_too_long_is_one_line_naming_it(tmp_path, capsys):
    joints, long = _joints(tmp_path), tmp_path / ("x" * 300 + ".csv")
    status, lines = _run(["predict", MODEL, "--joints", long, "--out", tmp_path / "p"], capsys)
    assert status == 2 and lines == [f"error: {long}: cannot read it (File name too long)"]
    status, lines = _run(["predict", MODEL, "--joints", joints, "--out", long], capsys)
    assert status == 2 and lines == [f"error: {long}: File name too long"]
