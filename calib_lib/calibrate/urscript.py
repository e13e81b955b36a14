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

import re
from dataclasses import dataclass

import numpy as np

_TOKEN = re.compile(
    r"""(?P<comment>\#[^\n]*)
    |(?P<string>"(?:[^"\\\n]|\\.)*"|'(?:[^'\\\n]|\\.)*')
    |(?P<number>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)
    |(?P<name>[A-Za-z_]\w*)
    |(?P<newline>\n)
    |(?P<space>[ \t\r\f\v]+)
    |(?P<op>==|!=|<=|>=|.)""",
    re.VERBOSE | re.DOTALL,
)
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


@dataclass(frozen=True)
class Token:
    kind: str
    text: str
    start: int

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


def tokenize(text: str) -> list[Token]:
    """Every character of ``text`` in exactly one token, in order."""
    return [Token(m.lastgroup, m.group(), m.start()) for m in _TOKEN.finditer(text)]


def _statements(tokens: list[Token]) -> list[list[Token]]:
    """Code tokens (no spaces, comments) split at newlines outside brackets."""
    out, current, depth = [], [], 0
    for token in tokens:
        if token.kind in ("space", "comment"):
            continue
        if token.kind == "newline":
            if depth == 0:
                out.append(current)
                current = []
            continue
        if token.text in "([":
            depth += 1
        elif token.text in ")]":
            depth = max(depth - 1, 0)
        current.append(token)
    return [s for s in out + [current] if s]


def _closing(tokens: list[Token], open_at: int) -> int:
    """Index of the bracket that closes tokens[open_at] (len(tokens) when unclosed)."""
    depth = 0
    for k in range(open_at, len(tokens)):
        if tokens[k].text in "([":
            depth += 1
        elif tokens[k].text in ")]":
            depth -= 1
            if depth == 0:
                return k
    return len(tokens)


def _split_commas(tokens: list[Token]) -> list[list[Token]]:
    """Items of a bracketed list's inside, split at its own commas."""
    items, current, depth = [], [], 0
    for token in tokens:
        if token.text in "([":
            depth += 1
        elif token.text in ")]":
            depth -= 1
        if token.text == "," and depth == 0:
            items.append(current)
            current = []
        else:
            current.append(token)
    return items + [current]


def _line(text: str, offset: int) -> int:
    return text.count("\n", 0, offset) + 1


def _source(text: str, tokens: list[Token]) -> str:
    return text[tokens[0].start : tokens[-1].end] if tokens else ""


def _number(item: list[Token]) -> float | None:
    """The value of an item that is a plain number with an optional sign, else None."""
    if len(item) == 2 and item[0].text in "+-" and item[1].kind == "number":
        return float(item[1].text) * (-1 if item[0].text == "-" else 1)
    if len(item) == 1 and item[0].kind == "number":
        return float(item[0].text)
    return None


def _whole(expr: list[Token], opener: str) -> bool:
    """Whether expr is one bracketed list opened by its first token ``opener``."""
    return bool(expr) and expr[0].text == opener and _closing(expr, 0) == len(expr) - 1


def _pose_literal(text: str, expr: list[Token]) -> PoseLiteral | None:
    """The PoseLiteral of an expression that is exactly p[...], else None."""
    if len(expr) < 3 or expr[0].text != "p" or not _whole(expr[1:], "["):
        return None
    items = _split_commas(expr[2:-1])
    values = [_number(item) for item in items]
    start, end = expr[0].start, expr[-1].end
    problem = ""
    if len(items) != 6:
        problem = f"{len(items)} components, a pose has 6"
    elif None in values:
        k = values.index(None)
        problem = f"component {k + 1} ({_source(text, items[k]) or 'empty'}) is not a number"
    spans = tuple((item[0].start, item[-1].end) for item in items if item)
    return PoseLiteral(
        start,
        end,
        _line(text, start),
        text[start:end],
        None if problem else np.array(values, dtype=float),
        spans,
        problem,
    )


def _joint_list(expr: list[Token]) -> np.ndarray | None:
    """Values of an expression that is exactly [n1, ..., n6] of plain numbers, else None."""
    if not _whole(expr, "["):
        return None
    values = [_number(item) for item in _split_commas(expr[1:-1])]
    return None if len(values) != 6 or None in values else np.array(values, dtype=float)


@dataclass(frozen=True)
class _Call:
    name: str
    line: int
    args: dict  # parameter name -> expression tokens (target and qnear/tcp only)
    span: tuple[int, int]  # token indices of the call within its statement


def _calls(text: str, statement: list[Token]) -> list[_Call]:
    out = []
    for i, token in enumerate(statement[:-1]):
        if token.kind != "name" or token.text not in PARAMS or statement[i + 1].text != "(":
            continue
        close = _closing(statement, i + 1)
        params, args = PARAMS[token.text], {}
        for k, item in enumerate(_split_commas(statement[i + 2 : close])):
            if len(item) > 1 and item[0].kind == "name" and item[1].text == "=":
                args[item[0].text] = item[2:]
            elif k < len(params):
                args[params[k]] = item
        out.append(_Call(token.text, _line(text, token.start), args, (i, close)))
    return out


def _assignment(statement: list[Token]) -> tuple[str, list[Token]] | None:
    """(variable, expression) of ``[global|local] name = expression``, else None."""
    head = 1 if statement[0].text in ("global", "local") else 0
    if (
        len(statement) > head + 2
        and statement[head].kind == "name"
        and statement[head + 1].text == "="
    ):
        return statement[head].text, statement[head + 2 :]
    return None


def _is_inverse_kin(expr: list[Token]) -> bool:
    return len(expr) > 2 and expr[0].text == "get_inverse_kin" and _whole(expr[1:], "(")


def find_targets(text: str) -> ProgramTargets:
    """The targets of a URScript program and its set_tcp calls (module docstring)."""
    statements = _statements(tokenize(text))
    assigned: dict[str, list[tuple[int, list[Token]]]] = {}
    direct, seeds, tcps = [], {}, []
    target_uses: set[int] = set()  # token starts of variables used as whole targets
    target_names: set[str] = set()
    for statement in statements:
        assignment = _assignment(statement)
        if assignment:
            name, expr = assignment
            assigned.setdefault(name, []).append((_line(text, statement[0].start), expr))
        for call in _calls(text, statement):
            seed = _joint_list(call.args.get("qnear", []))
            qnear = call.args.get("qnear", [])
            if seed is None and len(qnear) == 1:
                seed = qnear[0].text  # a variable: resolved below
            for param in TARGET_PARAMS:
                expr = call.args.get(param)
                if not expr:
                    continue
                context = call.name if param in ("pose", "q", "x") else f"{call.name} {param}"
                if "tcp" in call.args:
                    reason = "its own tcp: the compensation holds for the model's tool point"
                    direct.append(
                        Target(call.line, context, _source(text, expr), None, None, reason)
                    )
                    continue
                if len(expr) == 1 and expr[0].kind == "name":
                    target_uses.add(expr[0].start)
                    target_names.add(expr[0].text)
                    if isinstance(seed, (str, np.ndarray)):
                        seeds.setdefault(expr[0].text, seed)
                direct.append((call, context, expr, seed))
        tcps += _tcp_calls(text, statement)
    other_uses = _other_uses(text, statements, target_uses)
    targets = []
    for entry in direct:
        if isinstance(entry, Target):
            targets.append(entry)
            continue
        call, context, expr, seed = entry
        seed = _resolve_seed(seed, assigned)
        literal = _pose_literal(text, expr)
        source = _source(text, expr)
        if literal is not None:
            targets.append(Target(call.line, context, source, literal, seed, literal.problem))
        elif _joint_list(expr) is not None or _whole(expr, "[") or _is_inverse_kin(expr):
            continue  # joint space, or a get_inverse_kin call listed on its own
        elif len(expr) == 1 and expr[0].kind == "name":
            reason = _variable_problem(text, expr[0].text, assigned)
            if reason:
                targets.append(Target(call.line, context, source, None, None, reason))
        else:
            targets.append(
                Target(call.line, context, source, None, None, "a pose computed at run time")
            )
    moved_to = {name: assigned[name] for name in target_names if name in assigned}
    seeds = {name: _resolve_seed(seed, assigned) for name, seed in seeds.items()}
    targets += _variable_targets(text, moved_to, other_uses, seeds)
    targets.sort(key=lambda t: (t.line, t.literal.start if t.literal else -1))
    return ProgramTargets(targets, tcps)


def _tcp_calls(text, statement) -> list[tuple[int, str, np.ndarray | None]]:
    """(line, call text, p[...] values or None) of each set_tcp call of a statement."""
    out = []
    for i, token in enumerate(statement[:-1]):
        if token.text == "set_tcp" and statement[i + 1].text == "(":
            close = _closing(statement, i + 1)
            literal = _pose_literal(text, statement[i + 2 : close])
            values = None if literal is None else literal.values
            out.append((_line(text, token.start), _source(text, statement[i : close + 1]), values))
    return out


def _other_uses(text, statements, target_uses) -> dict[str, tuple[int, str]]:
    """Variable -> (line, statement) of its first use other than as a whole target."""
    out = {}
    for statement in statements:
        lhs = _assignment(statement)
        skip = 2 + (statement[0].text in ("global", "local")) if lhs else 0
        for k, token in enumerate(statement[skip:], start=skip):
            following = statement[k + 1].text if k + 1 < len(statement) else ""
            if token.kind != "name" or token.start in target_uses or following in ("(", "="):
                continue
            if token.text == "p" and following == "[":
                continue
            out.setdefault(token.text, (_line(text, token.start), _source(text, statement)))
    return out


def _resolve_seed(seed, assigned) -> np.ndarray | None:
    """A qnear seed: joint values, or a variable assigned one joint literal once."""
    if isinstance(seed, str):
        values = assigned.get(seed, [])
        return _joint_list(values[0][1]) if len(values) == 1 else None
    return seed


def _variable_problem(text: str, name: str, assigned) -> str:
    """Why a variable used as a target is not compensated where it is used ('' if it is
    handled at its assignments: pose literals, or joint space)."""
    values = assigned.get(name, [])
    if not values:
        return f"{name} is not assigned in the program (a parameter or computed at run time)"
    kinds = [_pose_literal(text, expr) is not None or _whole(expr, "[") for _, expr in values]
    if all(kinds):
        return ""
    line, expr = values[kinds.index(False)]
    return f"{name} is assigned a pose computed at run time on line {line}"


def _variable_targets(text, assigned, other_uses, seeds) -> list[Target]:
    """Targets of the pose literals assigned to variables that moves go to."""
    out = []
    for name, values in assigned.items():
        literals = [(line, _pose_literal(text, expr)) for line, expr in values]
        if all(literal is None for _, literal in literals):
            continue
        reason = ""
        computed = [line for line, literal in literals if literal is None]
        if computed:
            reason = f"{name} is also assigned a computed value on line {computed[0]}"
        elif name in other_uses:
            line, statement = other_uses[name]
            reason = (
                f"{name} is also used in '{statement}' on line {line}; compensating "
                "its literal would move that too"
            )
        seed = seeds.get(name)
        for _, literal in literals:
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
