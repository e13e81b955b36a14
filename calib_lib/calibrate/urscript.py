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
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from calib_lib.errors import DatasetError

_TOKEN = re.compile(
    r"""(?P<comment>\#[^\n]*)
    |(?P<string>"(?:[^"\\\n]|\\[^\n])*"?|'(?:[^'\\\n]|\\[^\n])*'?)
    |(?P<number>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)
    |(?P<name>[A-Za-z_]\w*)
    |(?P<newline>\n)
    |(?P<space>[ \t\r\f\v]+)
    |(?P<op>==|!=|<=|>=|.)""",
    re.VERBOSE,
)  # no repetition crosses a newline, so one pass is linear; a string without its closing
# quote runs to the end of its line (a string still: never read as code)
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


def _tokens(text: str):
    """Tokens of ``text`` with their line numbers, in one pass."""
    line = 1
    for match in _TOKEN.finditer(text):
        kind = match.lastgroup
        yield Token(kind, match.group(), match.start(), line)
        line += kind == "newline"


def tokenize(text: str) -> list[Token]:
    """Every character of ``text`` in exactly one token, in order."""
    return list(_tokens(text))


def _check_lines(text: str, path) -> None:
    for number, line in enumerate(text.split("\n"), start=1):
        if len(line) > MAX_LINE_CHARS:
            raise DatasetError(
                path,
                f"line {number}: {len(line)} characters, longer than the limit of "
                f"{MAX_LINE_CHARS} for a line of a program",
            )


def _statements(text: str, path):
    """Code tokens (no spaces, comments) of each statement: split at newlines outside
    brackets; DatasetError for brackets nested deeper than MAX_DEPTH."""
    current, depth = [], 0
    for token in _tokens(text):
        kind = token.kind
        if kind == "space" or kind == "comment":
            continue
        if kind == "newline":
            if depth == 0 and current:
                yield _Statement(text, current)
                current = []
            continue
        if token.text in "([":
            depth += 1
            if depth > MAX_DEPTH:
                raise DatasetError(
                    path,
                    f"line {token.line}: brackets nested deeper than the limit of {MAX_DEPTH} "
                    "for a program",
                )
        elif token.text in ")]":
            depth = max(depth - 1, 0)
        current.append(token)
    if current:
        yield _Statement(text, current)


class _Statement:
    """A statement's code tokens, each bracket's closing bracket and its own commas.

    An expression is a range [lo, hi) of token indices.
    """

    def __init__(self, text: str, tokens: list[Token]):
        self.text, self.tokens = text, tokens
        self.closes: dict[int, int] = {}  # opening index -> closing index
        self.commas: dict[int, list[int]] = {}  # opening index -> indices of its own commas
        stack = []
        for k, token in enumerate(tokens):
            if token.text in "([":
                stack.append(k)
                self.commas[k] = []
            elif token.text in ")]":
                if stack:
                    self.closes[stack.pop()] = k
            elif token.text == "," and stack:
                self.commas[stack[-1]].append(k)

    def closing(self, k: int) -> int:
        """Index of the bracket that closes tokens[k] (len(tokens) when unclosed)."""
        return self.closes.get(k, len(self.tokens))

    def items(self, k: int) -> list[tuple[int, int]]:
        """Ranges of the items inside the bracket tokens[k], split at its own commas."""
        bounds = [k, *self.commas[k], self.closing(k)]
        return [(a + 1, b) for a, b in itertools.pairwise(bounds)]

    def source(self, lo: int, hi: int) -> str:
        hi = min(hi, len(self.tokens))
        return self.text[self.tokens[lo].start : self.tokens[hi - 1].end] if hi > lo else ""

    def number(self, lo: int, hi: int) -> float | None:
        """The value of an item that is a plain number with an optional sign, else None."""
        t = self.tokens
        if hi - lo == 2 and t[lo].text in "+-" and t[lo + 1].kind == "number":
            return float(t[lo + 1].text) * (-1 if t[lo].text == "-" else 1)
        if hi - lo == 1 and t[lo].kind == "number":
            return float(t[lo].text)
        return None

    def whole(self, lo: int, hi: int, opener: str) -> bool:
        """Whether [lo, hi) is one bracketed list opened by its first token ``opener``."""
        return hi > lo and self.tokens[lo].text == opener and self.closing(lo) == hi - 1

    def pose_literal(self, lo: int, hi: int) -> PoseLiteral | None:
        """The PoseLiteral of an expression that is exactly p[...], else None."""
        t = self.tokens
        if hi - lo < 3 or t[lo].text != "p" or not self.whole(lo + 1, hi, "["):
            return None
        items = self.items(lo + 1)
        values = [self.number(a, b) for a, b in items]
        start, end = t[lo].start, t[hi - 1].end
        problem = ""
        if len(items) != 6:
            problem = f"{len(items)} components, a pose has 6"
        elif None in values:
            k = values.index(None)
            problem = f"component {k + 1} ({self.source(*items[k]) or 'empty'}) is not a number"
        spans = tuple((t[a].start, t[b - 1].end) for a, b in items if b > a)
        return PoseLiteral(
            start,
            end,
            t[lo].line,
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
        return (
            hi - lo > 2
            and self.tokens[lo].text == "get_inverse_kin"
            and self.whole(lo + 1, hi, "(")
        )

    def assignment(self) -> tuple[str, int] | None:
        """(variable, index where the expression starts) of ``[global|local] name = ...``."""
        t = self.tokens
        head = 1 if t[0].text in ("global", "local") else 0
        if len(t) > head + 2 and t[head].kind == "name" and t[head + 1].text == "=":
            return t[head].text, head + 2
        return None

    def calls(self):
        """(name, line, args: parameter -> range, call's opening index) of its moves."""
        t = self.tokens
        for i in range(len(t) - 1):
            if t[i].kind != "name" or t[i].text not in PARAMS or t[i + 1].text != "(":
                continue
            params, args = PARAMS[t[i].text], {}
            for k, (a, b) in enumerate(self.items(i + 1)):
                if b - a > 1 and t[a].kind == "name" and t[a + 1].text == "=":
                    args[t[a].text] = (a + 2, b)
                elif k < len(params):
                    args[params[k]] = (a, b)
            yield t[i].text, t[i].line, args

    def tcp_calls(self) -> list[tuple[int, str, np.ndarray | None]]:
        """(line, call text, p[...] values or None) of each set_tcp call."""
        t, out = self.tokens, []
        for i in range(len(t) - 1):
            if t[i].text == "set_tcp" and t[i + 1].text == "(":
                close = self.closing(i + 1)
                literal = self.pose_literal(i + 2, close)
                values = None if literal is None else literal.values
                out.append((t[i].line, self.source(i, close + 1), values))
        return out

    def other_uses(self, target_uses: set[int], out: dict) -> None:
        """Add to ``out`` variable -> (line, statement span) of its first use other than as a
        whole target (tokens at the indices ``target_uses``)."""
        t = self.tokens
        assignment = self.assignment()
        skip = assignment[1] if assignment else 0
        span = (t[0].start, t[-1].end)
        for k in range(skip, len(t)):
            token = t[k]
            following = t[k + 1].text if k + 1 < len(t) else ""
            if token.kind != "name" or k in target_uses or following in ("(", "="):
                continue
            if token.text == "p" and following == "[":
                continue
            if token.text not in out:
                out[token.text] = (token.line, span)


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
            hi = len(st.tokens)
            assigned.setdefault(name, []).append(
                _Assigned(
                    st.tokens[0].line,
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
                seed = st.tokens[qnear[0]].text  # a variable: resolved below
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
                elif hi - lo == 1 and st.tokens[lo].kind == "name":
                    name = st.tokens[lo].text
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
    pieces, last = [], 0
    spans = sorted(
        (span, value)
        for literal, values in changes
        for span, value in zip(literal.spans, values, strict=True)
    )
    for (start, end), value in spans:
        pieces += [text[last:start], format_number(value)]
        last = end
    return "".join(pieces) + text[last:]


def rewritten_literal(literal: PoseLiteral, values: np.ndarray) -> str:
    """The text of one literal after ``rewrite``."""
    shifted = [(s - literal.start, e - literal.start) for s, e in literal.spans]
    moved = PoseLiteral(0, len(literal.text), 1, literal.text, None, tuple(shifted))
    return rewrite(literal.text, [(moved, values)])
