"""URScript pose targets: find the pose literals a program moves to, and rewrite them.

A target is the pose argument of ``movel`` (pose), ``movep`` (pose), ``movej``
(q, when it is a pose), ``movec`` (pose_via, pose_to) and ``get_inverse_kin``
(x), given positionally or by name. It is compensable when it is a literal
``p[x, y, z, rx, ry, rz]`` of six plain numbers (m, rotation vector in rad),
or a variable whose every assignment is such a literal and whose every use is
as a target. Everything else that a move goes to is listed with the reason
(a pose computed at run time, ``pose_trans`` of variables, a variable also
used in an expression, a literal with a non-numeric component); joint-space
targets (``[q1, ..., q6]``) are left alone. The ``qnear`` of
``get_inverse_kin`` (a joint literal, or a variable assigned one once) is
kept as the seed of its target's IK branch.

``rewrite`` replaces only the numbers inside the chosen literals: every other
byte of the program (comments, strings, spacing, line ends) stays as it was.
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
_NAME_START = frozenset(string.ascii_letters + "_")
_SKIPPED = frozenset("# \t\r\f\v")  # the first characters of comments and spaces
_OPEN, _CLOSE = frozenset("(["), frozenset(")]")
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
DECIMALS = 10  # digits after the point of rewritten numbers: 5e-11 m or rad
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


@dataclass(frozen=True)
class Target:
    """A pose a move goes to: compensable (``reason`` empty) or listed with the reason."""

    line: int
    context: str  # "movel", "movec pose_to", "p1 =", ...
    text: str
    literal: PoseLiteral | None
    seed: np.ndarray | None = None  # qnear of get_inverse_kin (rad)
    reason: str = ""


@dataclass(frozen=True)
class ProgramTargets:
    """What ``find_targets`` finds: targets in program order and the set_tcp calls."""

    targets: list[Target]
    tcps: list[tuple[int, str, np.ndarray | None]]  # (line, text, p[...] values or None)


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
    if c in _NAME_START:
        return "name"
    if c.isdecimal() or (c == "." and len(token) > 1):
        return "number"
    if c == "#":
        return "comment"
    if c in "\"'":
        return "string"
    if c == "\n":
        return "newline"
    return "space" if c in _SKIPPED else "op"


def _blocks(text: str):
    """(offset, text) of pieces of about BLOCK characters that end at a line end."""
    start = 0
    while start < len(text):
        end = text.find("\n", start + BLOCK)
        end = len(text) if end < 0 else end + 1
        yield start, text[start:end]
        start = end


def _tokens(text: str):
    """(token, offset) of every token of ``text``, in one pass."""
    for offset, block in _blocks(text):
        tokens = _TOKEN.findall(block)
        starts = itertools.accumulate(map(len, tokens), initial=offset)  # one more: the end
        yield from zip(tokens, starts, strict=False)


def tokenize(text: str) -> list[Token]:
    """Every character of ``text`` in exactly one token, in order."""
    out, line = [], 1
    for token, start in _tokens(text):
        out.append(Token(_kind(token), token, start, line))
        line += token == "\n"
    return out


def _check_lines(text: str, path) -> None:
    for number, line in enumerate(text.split("\n"), start=1):
        if len(line) > MAX_LINE_CHARS:
            raise DatasetError(
                path,
                f"line {number}: {len(line)} characters, longer than the limit of "
                f"{MAX_LINE_CHARS} for a line of a program",
            )


def _statements(text: str, path):
    """Each statement (code tokens, split at newlines outside brackets) with its brackets
    matched, in one pass; DatasetError for brackets nested deeper than MAX_DEPTH."""
    st, stack, line = _Statement(text), [], 1
    for token, start in _tokens(text):
        c = token[0]
        if c == "\n":
            line += 1
            if not stack and st.texts:
                yield st
                st = _Statement(text)
            continue
        if c in _SKIPPED:
            continue
        k = len(st.texts)
        if token in _OPEN:
            stack.append(k)
            st.commas[k] = []
            if len(stack) > MAX_DEPTH:
                raise DatasetError(
                    path,
                    f"line {line}: brackets nested deeper than the limit of {MAX_DEPTH} "
                    "for a program",
                )
        elif token in _CLOSE:
            if stack:
                st.closes[stack.pop()] = k
        elif token == ",":
            if stack:
                st.commas[stack[-1]].append(k)
        elif c in _NAME_START:
            st.names.append(k)
        st.texts.append(token)
        st.starts.append(start)
        st.lines.append(line)
    if st.texts:
        yield st


class _Statement:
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
        if len(t) > head + 2 and t[head][0] in _NAME_START and t[head + 1] == "=":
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
                if b - a > 1 and t[a][0] in _NAME_START and t[a + 1] == "=":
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


@dataclass(frozen=True)
class _Assigned:
    """What an assignment's expression is: a pose literal, a bracketed list, joint values."""

    line: int
    literal: PoseLiteral | None
    bracketed: bool
    joints: np.ndarray | None


def find_targets(text: str, path=None) -> ProgramTargets:
    """The targets of a URScript program and its set_tcp calls (module docstring).

    One pass over the text, linear in its length. Raises DatasetError naming ``path``
    and the line for a line longer than MAX_LINE_CHARS or brackets nested deeper than
    MAX_DEPTH.
    """
    _check_lines(text, path)
    assigned: dict[str, list[_Assigned]] = {}
    direct, seeds, tcps, other_uses = [], {}, [], {}
    target_names: set[str] = set()
    for st in _statements(text, path):
        assignment = st.assignment()
        if assignment:
            name, lo = assignment
            hi = len(st.texts)
            assigned.setdefault(name, []).append(
                _Assigned(
                    st.lines[0],
                    st.pose_literal(lo, hi),
                    st.whole(lo, hi, "["),
                    st.joint_list(lo, hi),
                )
            )
        target_uses = set()  # indices of variables used as whole targets
        for call, line, args in st.calls():
            qnear = args.get("qnear", (0, 0))
            seed = st.joint_list(*qnear)
            if seed is None and qnear[1] - qnear[0] == 1:
                seed = st.texts[qnear[0]]  # a variable: resolved below
            for param in TARGET_PARAMS:
                lo, hi = args.get(param, (0, 0))
                if hi <= lo:
                    continue
                context = call if param in ("pose", "q", "x") else f"{call} {param}"
                source = st.source(lo, hi)
                if "tcp" in args:
                    reason = "its own tcp: the compensation holds for the model's tool point"
                    direct.append(Target(line, context, source, None, None, reason))
                    continue
                literal = st.pose_literal(lo, hi)
                if literal is not None:
                    direct.append((line, context, source, literal, seed))
                elif st.whole(lo, hi, "[") or st.is_inverse_kin(lo, hi):
                    continue  # joint space, or a get_inverse_kin call listed on its own
                elif hi - lo == 1 and st.texts[lo][0] in _NAME_START:
                    name = st.texts[lo]
                    target_uses.add(lo)
                    target_names.add(name)
                    if isinstance(seed, (str, np.ndarray)):
                        seeds.setdefault(name, seed)
                    direct.append((line, context, source, name, None))
                else:
                    reason = "a pose computed at run time"
                    direct.append(Target(line, context, source, None, None, reason))
        tcps += st.tcp_calls()
        st.other_uses(target_uses, other_uses)
    targets = []
    for entry in direct:
        if isinstance(entry, Target):
            targets.append(entry)
            continue
        line, context, source, what, seed = entry
        if isinstance(what, PoseLiteral):
            seed = _resolve_seed(seed, assigned)
            targets.append(Target(line, context, source, what, seed, what.problem))
        elif reason := _variable_problem(what, assigned):
            targets.append(Target(line, context, source, None, None, reason))
    moved_to = {name: assigned[name] for name in target_names if name in assigned}
    seeds = {name: _resolve_seed(seed, assigned) for name, seed in seeds.items()}
    targets += _variable_targets(text, moved_to, other_uses, seeds)
    targets.sort(key=lambda t: (t.line, t.literal.start if t.literal else -1))
    return ProgramTargets(targets, tcps)


def _resolve_seed(seed, assigned) -> np.ndarray | None:
    """A qnear seed: joint values, or a variable assigned one joint literal once."""
    if isinstance(seed, str):
        values = assigned.get(seed, [])
        return values[0].joints if len(values) == 1 else None
    return seed


def _variable_problem(name: str, assigned) -> str:
    """Why a variable used as a target is not compensated where it is used ('' if it is
    handled at its assignments: pose literals, or joint space)."""
    values = assigned.get(name, [])
    if not values:
        return f"{name} is not assigned in the program (a parameter or computed at run time)"
    for value in values:
        if value.literal is None and not value.bracketed:
            return f"{name} is assigned a pose computed at run time on line {value.line}"
    return ""


def _variable_targets(text, assigned, other_uses, seeds) -> list[Target]:
    """Targets of the pose literals assigned to variables that moves go to."""
    out = []
    for name, values in assigned.items():
        literals = [value.literal for value in values]
        if all(literal is None for literal in literals):
            continue
        reason = ""
        computed = [value.line for value in values if value.literal is None]
        if computed:
            reason = f"{name} is also assigned a computed value on line {computed[0]}"
        elif name in other_uses:
            line, (start, end) = other_uses[name]
            reason = (
                f"{name} is also used in '{text[start:end]}' on line {line}; compensating "
                "its literal would move that too"
            )
        seed = seeds.get(name)
        for literal in literals:
            if literal is not None:
                why = reason or literal.problem
                out.append(Target(literal.line, f"{name} =", literal.text, literal, seed, why))
    return out


def format_number(value: float) -> str:
    """Fixed-point text of a value with DECIMALS digits, trailing zeros dropped (0.5, -0.25)."""
    text = f"{value:.{DECIMALS}f}".rstrip("0")
    text = text + "0" if text.endswith(".") else text
    return "0.0" if text == "-0.0" else text


def rewrite(text: str, changes: list[tuple[PoseLiteral, np.ndarray]]) -> str:
    """The program with the numbers of each literal replaced by new values (6,)."""
    return splice(text, [(literal, rewritten_literal(literal, v)) for literal, v in changes])


def splice(text: str, replacements: list[tuple[PoseLiteral, str]]) -> str:
    """The program with each literal (none overlapping) replaced by a new text."""
    pieces, last = [], 0
    for literal, new in sorted(replacements, key=lambda change: change[0].start):
        pieces += [text[last : literal.start], new]
        last = literal.end
    return "".join(pieces) + text[last:]


def rewritten_literal(literal: PoseLiteral, values: np.ndarray) -> str:
    """The text of one literal with the numbers of its components replaced by ``values``."""
    pieces, last = [], literal.start
    for (start, end), value in zip(literal.spans, values, strict=True):
        pieces += [literal.text[last - literal.start : start - literal.start], format_number(value)]
        last = end
    return "".join(pieces) + literal.text[last - literal.start :]
