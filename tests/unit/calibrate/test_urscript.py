"""URScript targets: found, rewritten, every other byte kept; and compensated programs."""

import re

import numpy as np
import pytest
from beyond_data import general_joints, measure, true_robot

from calib_lib.calibrate import compensation_files, models, urscript, urscript_syntax
from calib_lib.errors import DatasetError

PROGRAM = """\
def calib_program():
  # movel(p[0.1, 0.2, 0.3, 0, 3.14, 0]) in a comment stays
  set_tcp(p[0.000000, 0.000000, 0.169500, 0, 0, 0])
  global home_q = [-1.57, -1.57, -1.57, -1.57, 1.57, 0]
  global Waypoint_1_p=p[.1,-.45,.3,3.14159,0,0]
  Waypoint_1_q=[-1.6,-1.5,-1.6,-1.6,1.57,0.01]
  offset = p[0, 0, 0.05, 0, 0, 0]
  frame = p[0.2, -0.5, 0.2, 0, 3.1, 0]
  def helper(target):
    movel(target, a=0.3, v=0.1)
  end
  movej(home_q, a=1.2, v=0.5)
  movej([-1.5, -1.6, -1.5, -1.6, 1.57, 0], a=1.2, v=0.5)
  movej(p[0.05, -0.5, 0.25, 3.1, 0.1, 0], a=1.2, v=0.5)
  movel( p[ 0.1, -0.5,  0.2, -3.14, 0.0, 0.0 ] , a=0.3, v=0.1)  # first
  movep(pose=p[0.12, -0.52, 0.22, 3.14, 0, 0], a=0.3, v=0.1, r=0.01)
  movec(p[0.13, -0.5, 0.2, 3.14, 0, 0], p[0.15,
        -0.48, 0.2, 3.14, 0, 0], a=0.3, v=0.1)
  movej(get_inverse_kin(Waypoint_1_p, qnear=Waypoint_1_q), a=1.4, v=1.05)
  movel(Waypoint_1_p)
  movel(pose_trans(frame, offset))
  movel(frame)
  movel(p[0.1, -0.5, z, 3.14, 0, 0])
  textmsg("movel(p[1,2,3,4,5,6])")
  sleep(3)
end
calib_program()
"""
LITERAL_LINES = {5, 14, 15, 16, 17, 18}  # the lines of the compensable pose literals
LISTED_LINES = {8, 10, 21, 23}  # moves to poses that cannot be evaluated, and frame


def test_targets_are_found_with_their_reasons():
    found = urscript.find_targets(PROGRAM)
    chosen = {(t.line, t.context) for t in found.targets if not t.reason}
    assert chosen == {
        (5, "Waypoint_1_p ="),
        (14, "movej"),
        (15, "movel"),
        (16, "movep"),
        (17, "movec pose_via"),
        (17, "movec pose_to"),
    }
    listed = {t.line: t.reason for t in found.targets if t.reason}
    assert set(listed) == LISTED_LINES  # not offset (no move goes to it), nor joint lists
    assert "also used in 'movel(pose_trans(frame, offset))' on line 21" in listed[8]
    assert "not assigned in the program" in listed[10]
    assert listed[21] == "a pose computed at run time"
    assert listed[23] == "component 3 (z) is not a number"
    by_line = {t.line: t for t in found.targets}
    np.testing.assert_array_equal(by_line[5].seed, [-1.6, -1.5, -1.6, -1.6, 1.57, 0.01])
    np.testing.assert_array_equal(by_line[5].literal.values, [0.1, -0.45, 0.3, 3.14159, 0, 0])
    np.testing.assert_array_equal(by_line[15].literal.values, [0.1, -0.5, 0.2, -3.14, 0, 0])
    assert [line for line, _, _ in found.tcps] == [3]


def test_rewrite_keeps_every_other_byte_and_parses_back():
    found = urscript.find_targets(PROGRAM)
    chosen = [t for t in found.targets if not t.reason]
    rng = np.random.default_rng(1)
    new_values = [t.literal.values + rng.normal(0, 1e-3, 6) for t in chosen]
    out = urscript.rewrite(PROGRAM, list(zip([t.literal for t in chosen], new_values, strict=True)))
    before, after = PROGRAM.splitlines(keepends=True), out.splitlines(keepends=True)
    assert len(before) == len(after)
    changed = {k + 1 for k, (a, b) in enumerate(zip(before, after, strict=True)) if a != b}
    assert changed == LITERAL_LINES
    # outside the literals the changed lines are identical too
    again = [t for t in urscript.find_targets(out).targets if not t.reason]
    assert [(t.line, t.context) for t in again] == [(t.line, t.context) for t in chosen]
    outside_old = _outside(PROGRAM, [t.literal for t in chosen])
    outside_new = _outside(out, [t.literal for t in again])
    assert outside_old == outside_new
    for t, values in zip(again, new_values, strict=True):
        np.testing.assert_allclose(t.literal.values, values, rtol=0, atol=1e-9)


def _outside(text, literals):
    """The text with every literal's inside p[...] cut out."""
    pieces, last = [], 0
    for literal in sorted(literals, key=lambda x: x.start):
        pieces.append(text[last : literal.start])
        last = literal.end
    return "".join(pieces) + text[last:]


def test_tokens_cover_every_character_of_any_text():
    rng = np.random.default_rng(2)
    alphabet = list("p[](),=#\"' \t\r\n.-+e0123456789abcxyz_$\\") + ["é", "\u00a0", "\x00"]
    for _ in range(200):
        text = "".join(rng.choice(alphabet, rng.integers(0, 80)))
        assert "".join(t.text for t in urscript_syntax.tokenize(text)) == text
        found = urscript.find_targets(text)  # never an exception, whatever the text
        chosen = [t.literal for t in found.targets if not t.reason]
        assert urscript.rewrite(text, [(lit, lit.values) for lit in chosen]).count("p[") == (
            text.count("p[")
        )


def test_crlf_line_ends_and_strings_stay():
    text = 'movel(p[0.1, -0.5, 0.2, 3.14, 0, 0])\r\ntextmsg("p[1, 2, 3, 4, 5, 6]")\r\n'
    (target,) = urscript.find_targets(text).targets
    out = urscript.rewrite(text, [(target.literal, np.array([0.2, -0.4, 0.1, 3.0, 0.1, -0.1]))])
    assert out == 'movel(p[0.2, -0.4, 0.1, 3.0, 0.1, -0.1])\r\ntextmsg("p[1, 2, 3, 4, 5, 6]")\r\n'


@pytest.mark.parametrize(
    ("value", "text"),
    [(0.5, "0.5"), (-0.25, "-0.25"), (0.0, "0.0"), (-1e-12, "0.0"), (1 / 3, "0.3333333333")],
)
def test_format_number(value, text):
    assert urscript.format_number(value) == text


def test_format_numbers_of_a_block_in_order():
    values = [[0.5, -0.25, 0.0], [-1e-12, 1 / 3, 100.0]]
    assert urscript.format_numbers(np.array(values)) == [
        *("0.5", "-0.25", "0.0", "0.0", "0.3333333333", "100.0")
    ]


@pytest.fixture(scope="module")
def model():
    robot, true_model = true_robot(seed=31, scale=3.0)
    samples = measure(true_model, general_joints(np.random.default_rng(32), 200))
    return models.fit("geometric", samples, robot), true_model


def test_compensated_program_round_trip(model):
    geometric, _ = model
    out, table = compensation_files.compensate_program(geometric, PROGRAM)
    before, after = PROGRAM.splitlines(keepends=True), out.splitlines(keepends=True)
    changed = {k + 1 for k, (a, b) in enumerate(zip(before, after, strict=True)) if a != b}
    assert changed == LITERAL_LINES
    done = table[table["status"] == "compensated"]
    assert set(done["line"]) == LITERAL_LINES - {18} and len(done) == 6  # movec: 2 on 17
    # the rewritten literals parse back to the compensated poses
    found = [t for t in urscript.find_targets(PROGRAM).targets if not t.reason]
    values = np.array([t.literal.values for t in found])
    seeds = np.array([t.seed if t.seed is not None else compensation_files.HOME_Q for t in found])
    expected = compensation_files.compensate_targets(geometric, values[:, :3], values[:, 3:], seeds)
    again = [t for t in urscript.find_targets(out).targets if not t.reason]
    written = np.array([t.literal.values for t in again])
    np.testing.assert_allclose(written[:, :3], expected.positions, rtol=0, atol=1e-9)
    np.testing.assert_allclose(written[:, 3:], expected.rotation_vectors, rtol=0, atol=1e-9)
    # and the model puts the tool at the program's original positions
    rotation, translation = geometric.base_transform()
    np.testing.assert_allclose(
        geometric.predict(expected.q), values[:, :3] @ rotation.T + translation, atol=1e-9
    )
    listed = table[table["status"] == "left as written"]
    assert set(listed["line"]) == LISTED_LINES and (listed["reason"] != "").all()


def test_program_targets_not_ok_are_left_as_written(model):
    geometric, _ = model
    text = (
        "movel(p[2.5, 0, 0.2, 3.14, 0, 0])\nmovel(p[0.1, -0.5, 0.2, 3.14, 0, 0])\n"
        "movel(p[1e999, 0, 0, 0, 0, 0])\nmovel(p[0.1, -0.5, 0.2, 180, 0, 0])\n"
    )
    out, table = compensation_files.compensate_program(geometric, text)
    lines = text.splitlines()
    assert out.splitlines()[0] == lines[0] and out.splitlines()[2:] == lines[2:]
    assert list(table["status"]) == ["left as written", "compensated"] + ["left as written"] * 2
    assert list(table["reason"][[0, 2, 3]]) == [
        "unreachable",
        "not a finite number",
        "a rotation vector longer than 2 pi rad (in degrees?)",
    ]
    old, new = (np.array(re.findall(r"-?\d+\.?\d*", table[c][1]), float) for c in ("old", "new"))
    correction = table["correction_mm"].to_numpy(float)  # the move of the one rewritten
    assert correction[1] == pytest.approx(np.linalg.norm(new[:3] - old[:3]) * 1e3, abs=1e-6)
    assert np.isnan(correction[[0, 2, 3]]).all()


def test_a_program_with_another_tcp_is_refused(model):
    geometric, _ = model
    text = "set_tcp(p[0, 0, 0.2, 0, 0, 0])\nmovel(p[0.1, -0.5, 0.2, 3.14, 0, 0])\n"
    with pytest.raises(DatasetError, match="line 1: set_tcp"):
        compensation_files.compensate_program(geometric, text, "prog.script")
