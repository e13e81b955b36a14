"""URScript's syntax: tokens, and a statement's tokens with their brackets matched.

``tokenize`` puts every character of a program in exactly one token;
``urscript_reader.statements`` splits the code into ``Statement`` (at newlines outside
brackets) and matches each bracket, its commas and its names in the same pass, so
reading a program is linear in its length. Strings (one without its closing quote runs to the end
of its line) and comments are tokens of their own, never read as code.

Limits, each refused with one line naming the file and the line:
``MAX_PROGRAM_BYTES`` (``check_size``, before the file is read),
``MAX_LINE_CHARS`` (``check_lines``) and ``MAX_DEPTH`` brackets open at once.
"""

from __future__ import annotations

import itertools
import re
import string
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from calib_lib.errors import DatasetError

_TOKEN = re.compile(
    r"""\#[^\n]*
    |"(?:[^"\\\n]|\\[^\n])*"?|'(?:[^'\\\n]|\\[^\n])*'?
    |(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?
    |[A-Za-z_]\w*
    |\n
    |[ \t\r\f\v]+
    |==|!=|<=|>=|.""",
    re.VERBOSE,
)  # comment, string, number, name, newline, spaces, operator (``_kind``): no repetition
# crosses a newline, so one pass is linear; a string without its closing quote runs to
# the end of its line (a string still: never read as code)
NAME_START = frozenset(string.ascii_letters + "_")
SKIPPED = frozenset("# \t\r\f\v")  # the first characters of comments and spaces
OPEN, CLOSE = frozenset("(["), frozenset(")]")
BLOCK = 1 << 20  # characters tokenised at once (whole lines)
#: parameters of the moves in URScript's order; the target ones are in TARGET_PARAMS
PARAMS = {
    "movel": ("pose", "a", "v", "t", "r"),
    "movep": ("pose", "a", "v", "r"),
    "movej": ("q", "a", "v", "t", "r"),
    "movec": ("pose_via", "pose_to", "a", "v", "r", "mode"),
    "get_inverse_kin": ("x", "qnear", "maxPositionError", "maxOrientationError", "tcp"),
}
TARGET_PARAMS = ("pose", "q", "pose_via", "pose_to", "x")
MAX_PROGRAM_BYTES = 16_000_000  # a larger program is refused before it is read
MAX_LINE_CHARS = 100_000  # characters of one line
MAX_DEPTH = 100  # brackets ( [ open at once


class Token(NamedTuple):
    kind: str
    text: str
    start: int
    line: int

    @property
    def end(self) -> int:
        return self.start + len(self.text)


@dataclass(frozen=True)
class PoseLiteral:
    """A literal p[...] of the program: its span, line and the spans of its six numbers."""

    start: int
    end: int
    line: int
    text: str
    values: np.ndarray | None  # (6,) m and rad; None when a component is not a plain number
    spans: tuple[tuple[int, int], ...]  # character spans of the six components' numbers
    problem: str = ""  # why values is None


def check_size(path, size: int) -> None:
    """DatasetError for a program of more than MAX_PROGRAM_BYTES bytes."""
    if size > MAX_PROGRAM_BYTES:
        raise DatasetError(
            path,
            f"{size / 1e6:.1f} MB, larger than the limit of {MAX_PROGRAM_BYTES / 1e6:g} MB "
            "for a program",
        )


def _kind(token: str) -> str:
    """The kind of a token of ``_TOKEN``, from its first character."""
    c = token[0]
    if c in NAME_START:
        return "name"
    if c.isdecimal() or (c == "." and len(token) > 1):
        return "number"
    if c == "#":
        return "comment"
    if c in "\"'":
        return "string"
    if c == "\n":
        return "newline"
    return "space" if c in SKIPPED else "op"


def token_spans(text: str, start: int = 0, end: int | None = None):
    """(token, offset) of every token of the whole lines text[start:end], in one pass
    (``BLOCK`` characters at a time)."""
    end = len(text) if end is None else end
    while start < end:
        stop = text.find("\n", start + BLOCK, end)
        stop = end if stop < 0 else stop + 1
        tokens = _TOKEN.findall(text, start, stop)
        starts = itertools.accumulate(map(len, tokens), initial=start)  # one more: the end
        yield from zip(tokens, starts, strict=False)
        start = stop


def tokenize(text: str) -> list[Token]:
    """Every character of ``text`` in exactly one token, in order."""
    out, line = [], 1
    for token, start in token_spans(text):
        out.append(Token(_kind(token), token, start, line))
        line += token == "\n"
    return out


def check_lines(text: str, path) -> None:
    for number, line in enumerate(text.split("\n"), start=1):
        if len(line) > MAX_LINE_CHARS:
            raise DatasetError(
                path,
                f"line {number}: {len(line)} characters, longer than the limit of "
                f"{MAX_LINE_CHARS} for a line of a program",
            )


class Statement:
    """A statement's code tokens (texts, offsets, lines), each bracket's closing bracket,
    its own commas, and the indices of the names. An expression is a range [lo, hi) of
    token indices."""

    def __init__(self, text: str):
        self.text = text
        self.texts: list[str] = []
        self.starts: list[int] = []
        self.lines: list[int] = []
        self.closes: dict[int, int] = {}  # opening index -> closing index
        self.commas: dict[int, list[int]] = {}  # opening index -> indices of its own commas
        self.names: list[int] = []

    def end(self, k: int) -> int:
        return self.starts[k] + len(self.texts[k])

    def closing(self, k: int) -> int:
        """Index of the bracket that closes token k (len(texts) when unclosed)."""
        return self.closes.get(k, len(self.texts))

    def items(self, k: int) -> list[tuple[int, int]]:
        """Ranges of the items inside the bracket k, split at its own commas."""
        bounds = [k, *self.commas[k], self.closing(k)]
        return [(a + 1, b) for a, b in itertools.pairwise(bounds)]

    def source(self, lo: int, hi: int) -> str:
        hi = min(hi, len(self.texts))
        return self.text[self.starts[lo] : self.end(hi - 1)] if hi > lo else ""

    def number(self, lo: int, hi: int) -> float | None:
        """The value of an item that is a plain number with an optional sign, else None."""
        t = self.texts
        if hi - lo == 2 and t[lo] in ("+", "-") and _kind(t[lo + 1]) == "number":
            return float(t[lo + 1]) * (-1 if t[lo] == "-" else 1)
        if hi - lo == 1 and _kind(t[lo]) == "number":
            return float(t[lo])
        return None

    def whole(self, lo: int, hi: int, opener: str) -> bool:
        """Whether [lo, hi) is one bracketed list opened by its first token ``opener``."""
        return hi > lo and self.texts[lo] == opener and self.closing(lo) == hi - 1

    def pose_literal(self, lo: int, hi: int) -> PoseLiteral | None:
        """The PoseLiteral of an expression that is exactly p[...], else None."""
        if hi - lo < 3 or self.texts[lo] != "p" or not self.whole(lo + 1, hi, "["):
            return None
        items = self.items(lo + 1)
        values = [self.number(a, b) for a, b in items]
        start, end = self.starts[lo], self.end(hi - 1)
        problem = ""
        if len(items) != 6:
            problem = f"{len(items)} components, a pose has 6"
        elif None in values:
            k = values.index(None)
            problem = f"component {k + 1} ({self.source(*items[k]) or 'empty'}) is not a number"
        spans = tuple((self.starts[a], self.end(b - 1)) for a, b in items if b > a)
        return PoseLiteral(
            start,
            end,
            self.lines[lo],
            self.text[start:end],
            None if problem else np.array(values, dtype=float),
            spans,
            problem,
        )

    def joint_list(self, lo: int, hi: int) -> np.ndarray | None:
        """Values of an expression that is exactly [n1, ..., n6] of plain numbers, else None."""
        if not self.whole(lo, hi, "["):
            return None
        values = [self.number(a, b) for a, b in self.items(lo)]
        return None if len(values) != 6 or None in values else np.array(values, dtype=float)

    def is_inverse_kin(self, lo: int, hi: int) -> bool:
        return hi - lo > 2 and self.texts[lo] == "get_inverse_kin" and self.whole(lo + 1, hi, "(")

    def assignment(self) -> tuple[str, int] | None:
        """(variable, index where the expression starts) of ``[global|local] name = ...``."""
        t = self.texts
        head = 1 if t[0] in ("global", "local") else 0
        if len(t) > head + 2 and t[head][0] in NAME_START and t[head + 1] == "=":
            return t[head], head + 2
        return None

    def _called(self, names):
        """(name index, opening index) of each call of one of ``names``."""
        t = self.texts
        return [(k - 1, k) for k in self.commas if k and t[k] == "(" and t[k - 1] in names]

    def calls(self):
        """(name, line, args: parameter -> range) of its moves."""
        t = self.texts
        for i, opening in self._called(PARAMS):
            params, args = PARAMS[t[i]], {}
            for k, (a, b) in enumerate(self.items(opening)):
                if b - a > 1 and t[a][0] in NAME_START and t[a + 1] == "=":
                    args[t[a]] = (a + 2, b)
                elif k < len(params):
                    args[params[k]] = (a, b)
            yield t[i], self.lines[i], args

    def tcp_calls(self) -> list[tuple[int, str, np.ndarray | None]]:
        """(line, call text, p[...] values or None) of each set_tcp call."""
        out = []
        for i, opening in self._called(("set_tcp",)):
            close = self.closing(opening)
            literal = self.pose_literal(i + 2, close)
            values = None if literal is None else literal.values
            out.append((self.lines[i], self.source(i, close + 1), values))
        return out

    def other_uses(self, target_uses: set[int], out: dict) -> None:
        """Add to ``out`` variable -> (line, statement span) of its first use other than as a
        whole target (the names at the indices ``target_uses``)."""
        t = self.texts
        assignment = self.assignment()
        skip = assignment[1] if assignment else 0
        span = (self.starts[0], self.end(len(t) - 1))
        for k in self.names:
            if k < skip or k in target_uses:
                continue
            following = t[k + 1] if k + 1 < len(t) else ""
            if following in ("(", "=") or (t[k] == "p" and following == "["):
                continue
            if t[k] not in out:
                out[t[k]] = (self.lines[k], span)
