"""The reader's one-regex path for a one-line move finds exactly what the tokens find."""

import random
import re

import numpy as np
import pytest

from calib_lib.calibrate import urscript, urscript_reader
from calib_lib.errors import DatasetError

CALLS = ["movel", "movej", "movep", "movec", "movelx", "get_inverse_kin", "xmovel"]
NUMBERS = ["0.1", "-0.5", "+3", ".5", "5.", "1e-05", "2E+3", "1.e5", "-0", "7"]
ODD_NUMBERS = ["1e", "1.2.3", "- 0.5", "--1", "0x1", "\u0663", "z", "", "1 2", "."]
SPACES = ["", "", " ", "  ", "\t", "\r", "\f"]
ARGUMENTS = [", a=1.2", ", v = 0.25", ", 1.2", ", r=-0.01", ", t=2"]
ODD_ARGUMENTS = [
    ", a=acc",
    ", tcp=p[0,0,0.1,0,0,0]",
    ", pose=1",
    ", qnear=[0,0,0,0,0,0]",
    ", a==1",
    ", t=1e",
    ", p[0.1, 0, 0.2, 3.14, 0, 0]",
    ",",
]
ENDS = [")", ")", ")  # note", ")\r", "))", "", ") p1", ");", ")#"]
OTHER_LINES = [
    "movel(",
    ")",
    "acc = 1",
    "p1 = p[0.1, 0, 0.2, 3.14, 0, 0]",
    "movel(p1, a=acc)",
    'textmsg("',
    "# movel(p[0.1, 0, 0.2, 3.14, 0, 0])",
    "",
    "  set_tcp(p[0, 0, 0.1, 0, 0, 0])",
    "x = [",
]


def _move(rng) -> str:
    """A line of a move to a literal: mostly of the shortcut's form, some just outside it."""

    def pick(options, odd=(), p_odd=0.0):
        return rng.choice(odd if odd and rng.random() < p_odd else options)

    def space():
        return pick(SPACES)

    components = [space() + pick(NUMBERS, ODD_NUMBERS, 0.03) + space() for _ in range(6)]
    if rng.random() < 0.05:
        components = components[: rng.randrange(8)]
    arguments = [pick(ARGUMENTS, ODD_ARGUMENTS, 0.1) for _ in range(rng.randrange(4))]
    call = pick(["movel", "movej", "movep"], CALLS, 0.1)
    return (
        f"{space()}{call}{space()}({space()}p{space()}[{','.join(components)}]{space()}"
        f"{''.join(arguments)}{space()}{pick(ENDS[:2], ENDS, 0.2)}"
    )


def _program(rng) -> str:
    lines = [
        _move(rng) if rng.random() < 0.7 else rng.choice(OTHER_LINES)
        for _ in range(rng.randrange(1, 12))
    ]
    return "\n".join(lines) + rng.choice(["", "\n", "\r\n"])


def _found(text: str):
    """Everything find_targets gives (values to the bit), or its error's line."""
    try:
        found = urscript.find_targets(text, "p.script")
    except DatasetError as err:
        return str(err)
    targets = []
    for t in found.targets:
        lit = t.literal
        literal = lit and (lit.start, lit.end, lit.line, lit.text, lit.spans, lit.problem)
        values = None if lit is None or lit.values is None else lit.values.tobytes()
        seed = None if t.seed is None else t.seed.tobytes()
        targets.append((t.line, t.context, t.text, t.reason, literal, values, seed))
    tcps = [(line, call, v if v is None else v.tobytes()) for line, call, v in found.tcps]
    return targets, tcps


def test_the_one_line_shortcut_finds_what_the_tokens_find(monkeypatch):
    rng = random.Random(5)
    programs = [_program(rng) for _ in range(400)]
    shortcut = [_found(text) for text in programs]
    moves = sum(1 for text in programs for _ in urscript_reader.MOVE.finditer(text))
    literals = sum(len(found[0]) for found in shortcut if isinstance(found, tuple))
    monkeypatch.setattr(urscript_reader, "MOVE", re.compile(r"(?!)"))  # never matches
    tokens = [_found(text) for text in programs]
    assert moves > 500 and literals > moves + 200, (moves, literals)  # both paths, often
    for text, a, b in zip(programs, shortcut, tokens, strict=True):
        assert a == b, text


@pytest.mark.parametrize(
    ("text", "line", "numbers", "values"),
    [
        (
            "movel(p[0.1, -0.5, 0.2, 3.14, 0, 0], a=1.2, v=0.25)\n",
            1,
            ["0.1", "-0.5", "0.2", "3.14", "0", "0"],
            [0.1, -0.5, 0.2, 3.14, 0, 0],
        ),
        (
            "def f():\r\n  movej( p [ .5 ,-0,1e-05, +3, 5., 2E+3 ] , 1.2, r=0)  # x\r\nend\r\n",
            2,
            [".5", "-0", "1e-05", "+3", "5.", "2E+3"],
            [0.5, -0.0, 1e-5, 3.0, 5.0, 2000.0],
        ),
    ],
)
def test_the_shortcut_reads_the_common_line_whole(text, line, numbers, values):
    (move,) = [st for st in urscript_reader.statements(text, None) if hasattr(st, "call")]
    assert move.line == move.literal.line == line
    literal = move.literal
    assert text[literal.start : literal.end] == literal.text
    assert literal.text.startswith("p") and literal.text.endswith("]")
    assert [text[a:b] for a, b in literal.spans] == numbers
    np.testing.assert_array_equal(literal.values, values)
    assert np.signbit(literal.values).tolist() == [v.startswith("-") for v in numbers]
