"""URScript reader: one linear pass, its limits as one line, strings never read as code;
a program's literals compensate exactly as the same points given as targets."""

import re

import hypothesis.strategies as st
import numpy as np
import pandas as pd
import pytest
from beyond_data import general_joints, measure, true_robot
from hypothesis import given, settings

from calib_lib.calibrate import (
    compensation,
    compensation_files,
    models,
    planning,
    urscript,
    urscript_syntax,
)
from calib_lib.errors import DatasetError
from calib_lib.robot import kinematics
from calib_lib.robot.geometry import matrix_rotation_vector

LITERAL = "p[0.1, -0.5, 0.2, 3.14, 0, 0]"


def test_nesting_beyond_the_limit_is_one_line_naming_the_line():
    text = "movel(\n" * 20_000 + LITERAL + ")" * 20_000 + "\n"
    with pytest.raises(DatasetError) as err:
        urscript.find_targets(text, "deep.script")
    limit = urscript_syntax.MAX_DEPTH
    assert str(err.value) == (
        f"deep.script: line {limit + 1}: brackets nested deeper than the limit of {limit} "
        "for a program"
    )


def _nested(depth: int, payload: int) -> str:
    """A statement of ``depth`` nested moves around a literal and a list of ``payload``."""
    inner = f"{LITERAL}, [{', '.join(['0'] * payload)}]"
    return "movel(" * depth + inner + ")" * depth + "\n"


def test_nesting_at_the_limit_is_read():
    """Its cost against a flat statement's: benchmarks/bench_compensation_inputs.py."""
    deep = _nested(urscript_syntax.MAX_DEPTH - 1, 4000)  # and p[ inside
    flat = _nested(1, 4000)
    found = urscript.find_targets(deep)
    (target,) = [t for t in found.targets if not t.reason]  # the innermost move's literal
    assert target.text == LITERAL
    np.testing.assert_array_equal(target.literal.values, [0.1, -0.5, 0.2, 3.14, 0, 0])
    assert len(urscript.find_targets(flat).targets) == 1


@pytest.mark.parametrize(
    "line",
    [
        'textmsg("movel(p[0.1, -0.5, 0.2, 3.14, 0, 0])',  # no closing quote
        "textmsg('movel(p[0.1, -0.5, 0.2, 3.14, 0, 0])",
        'textmsg("a \\" movel(p[0.1, -0.5, 0.2, 3.14, 0, 0])',  # an escaped quote
        'textmsg("x") # "movel(p[0.1, -0.5, 0.2, 3.14, 0, 0])',
    ],
)
def test_a_literal_in_a_string_or_comment_is_never_rewritten(line):
    text = f"{line}\nmovel({LITERAL})\n"
    found = urscript.find_targets(text)
    assert [(t.line, t.reason) for t in found.targets] == [(2, "")]
    (target,) = found.targets
    out = urscript.rewrite(text, [(target.literal, np.array([0.2, -0.4, 0.1, 3.0, 0.1, 0.0]))])
    assert out == f"{line}\nmovel(p[0.2, -0.4, 0.1, 3.0, 0.1, 0.0])\n"


def test_a_line_longer_than_the_limit_is_one_line():
    limit = urscript_syntax.MAX_LINE_CHARS
    text = f"movel({LITERAL})\n# " + "x" * limit + "\n"
    with pytest.raises(DatasetError) as err:
        urscript.find_targets(text, "long.script")
    assert str(err.value) == (
        f"long.script: line 2: {limit + 2} characters, longer than the limit of {limit} "
        "for a line of a program"
    )


def test_a_program_larger_than_the_limit_is_refused_before_it_is_read(tmp_path):
    path = tmp_path / "big.script"
    with open(path, "wb") as f:
        f.truncate(urscript_syntax.MAX_PROGRAM_BYTES + 1)  # sparse: no time, no disk
    with pytest.raises(DatasetError) as err:
        compensation_files.read_program(path)
    limit = urscript_syntax.MAX_PROGRAM_BYTES / 1e6
    assert str(err.value) == (
        f"{path}: {(limit * 1e6 + 1) / 1e6:.1f} MB, larger than the limit of {limit:g} MB "
        "for a program"
    )


@pytest.fixture(scope="module")
def cell(tmp_path_factory):
    """A geometric model, 40 general target poses (m, rad), a program of them as pose
    literals and the same points as a targets CSV (mm)."""
    robot, true_model = true_robot(seed=31, scale=3.0)
    samples = measure(true_model, general_joints(np.random.default_rng(32), 200))
    model = models.fit("geometric", samples, robot)
    poses = kinematics.pose(
        robot, planning.candidate_poses(robot, 40, seed=9, orientation="general")
    )
    positions = poses[:, :3, 3]
    vectors = np.array([matrix_rotation_vector(r) for r in poses[:, :3, :3]])
    lines = [
        f"  movel(p[{', '.join(repr(float(v)) for v in (*p, *w))}], a=1.2, v=0.25)\n"
        for p, w in zip(positions, vectors, strict=True)
    ]
    program = "def cell():\n" + "".join(lines) + "end\n"
    table = pd.DataFrame(positions * 1e3, columns=["x", "y", "z"])
    table[["rx", "ry", "rz"]] = vectors
    csv = tmp_path_factory.mktemp("cell") / "targets.csv"
    csv.write_text(table.to_csv(index=False, float_format="%.17g"))
    return model, program, csv


def test_a_program_compensates_as_its_points_given_as_targets(cell):
    model, program, csv = cell
    points, result = compensation_files.compensate_file(model, csv)
    out, table = compensation_files.compensate_program(model, program)
    literals = [t.literal for t in urscript.find_targets(program).targets]
    np.testing.assert_allclose(
        [lit.values[:3] for lit in literals], points, rtol=0, atol=1e-12
    )  # the same points
    assert (table["status"] == "compensated").sum() == (result.status == "ok").sum() >= 35
    ok = result.status == "ok"
    np.testing.assert_allclose(
        table["residual_mm"].to_numpy(float), result.residual_m * 1e3, rtol=0, atol=1e-9
    )  # 1e-12 m
    new = np.hstack([result.positions, result.rotation_vectors])
    changes = [(lit, new[k]) for k, lit in enumerate(literals) if ok[k]]
    assert out == urscript.rewrite(program, changes)


def test_chunks_and_limits_of_many_targets(cell, monkeypatch):
    model, program, csv = cell
    points, whole = compensation_files.compensate_file(model, csv)
    monkeypatch.setattr(compensation, "CHUNK", 7)
    _, chunked = compensation_files.compensate_file(model, csv)
    for name in ("q", "positions", "rotation_vectors", "residual_m"):
        np.testing.assert_allclose(getattr(chunked, name), getattr(whole, name), rtol=0, atol=1e-12)
    assert list(chunked.status) == list(whole.status)
    monkeypatch.setattr(compensation_files, "MAX_TARGETS", 39)
    with pytest.raises(DatasetError, match=r"targets.csv: 40 targets, more than the limit of 39"):
        compensation_files.read_targets(csv)
    with pytest.raises(DatasetError, match=r"cell.script: \d+ pose literals, more than the limit"):
        compensation_files.compensate_program(model, program, "cell.script")


PIECES = {  # the kinds of the hostile probe: nesting, strings, comments, long lines
    "move": "movel(" + LITERAL + ")",
    "open": "movel(",
    "close": ")",
    "string": 'textmsg("movel(' + LITERAL + ')")',
    "unterminated": 'textmsg("movel(' + LITERAL,
    "comment": "# movel(" + LITERAL + ")",
    "newline": "\n",
    "long": "x = " + "1 + " * 30_000 + "1",
}


@settings(max_examples=80, derandomize=True, deadline=None, database=None)
@given(st.lists(st.sampled_from(sorted(PIECES)), max_size=400))
def test_any_program_of_the_hostile_kinds_is_read_or_refused_by_a_limit(kinds):
    """Read: every compensable literal is code (never in a string or comment); or refused
    with one of the two limits' lines naming the file (the size limit: before reading)."""
    text = "".join(PIECES[k] for k in kinds)
    try:
        found = urscript.find_targets(text, "p.script")
    except DatasetError as err:
        assert re.fullmatch(
            r"p\.script: line \d+: (brackets nested deeper than the limit of 100|\d+ "
            r"characters, longer than the limit of 100000 for a line of) a program",
            str(err),
        ), str(err)
        return
    code = _code_characters(text)
    for target in found.targets:
        if target.literal is not None:
            assert code[target.literal.start], target
            assert text[target.literal.start : target.literal.end] == LITERAL


def _code_characters(text: str) -> list[bool]:
    """Per character, whether it is code: not in a string (to its closing quote or the end
    of its line) nor in a comment (# to the end of the line); an independent scan."""
    out, quote, comment, escaped = [], "", False, False
    for c in text:
        if c == "\n":
            quote, comment, escaped = "", False, False
            out.append(True)
        elif comment:
            out.append(False)
        elif quote:
            out.append(False)
            if escaped:
                escaped = False
            elif c == "\\":
                escaped = True
            elif c == quote:
                quote = ""
        elif c in "\"'":
            quote = c
            out.append(False)
        elif c == "#":
            comment = True
            out.append(False)
        else:
            out.append(True)
    return out
