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

from dataclasses import dataclass

import numpy as np

from calib_lib.calibrate.urscript_reader import Move, statements
from calib_lib.calibrate.urscript_syntax import (
    NAME_START,
    TARGET_PARAMS,
    PoseLiteral,
    check_lines,
)

DECIMALS = 10  # digits after the point of rewritten numbers: 5e-11 m or rad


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
    check_lines(text, path)
    assigned: dict[str, list[_Assigned]] = {}
    direct, seeds, tcps, other_uses = [], {}, [], {}
    target_names: set[str] = set()
    for st in statements(text, path):
        if isinstance(st, Move):  # what its tokens give: a target with no seed
            direct.append(Target(st.line, st.call, st.literal.text, st.literal))
            continue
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
                elif hi - lo == 1 and st.texts[lo][0] in NAME_START:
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
    return format_numbers([value])[0]


def format_numbers(values) -> list[str]:
    """``format_number`` of each value, formatted in one operation."""
    flat = np.asarray(values, dtype=float).ravel().tolist()
    texts = (f"%.{DECIMALS}f\n" * len(flat) % tuple(flat)).split("\n")[:-1]
    trimmed = [text.rstrip("0") for text in texts]  # never past the point
    return ["0.0" if t == "-0." else t + "0" if t[-1] == "." else t for t in trimmed]


def rewrite(text: str, changes: list[tuple[PoseLiteral, np.ndarray]]) -> str:
    """The program with the numbers of each literal replaced by new values (6,)."""
    literals = [literal for literal, _ in changes]
    values = np.array([v for _, v in changes], dtype=float).reshape(-1, 6)
    return splice(text, list(zip(literals, rewritten_literals(literals, values), strict=True)))


def splice(text: str, replacements: list[tuple[PoseLiteral, str]]) -> str:
    """The program with each literal (none overlapping) replaced by a new text."""
    pieces, last = [], 0
    for literal, new in sorted(replacements, key=lambda change: change[0].start):
        pieces += [text[last : literal.start], new]
        last = literal.end
    return "".join(pieces) + text[last:]


def rewritten_literals(literals: list[PoseLiteral], values: np.ndarray) -> list[str]:
    """The text of each literal with the numbers of its components replaced by its row of
    ``values`` (N, 6)."""
    numbers = format_numbers(values)
    rows = [numbers[k : k + 6] for k in range(0, len(numbers), 6)]
    out = []
    for literal, row in zip(literals, rows, strict=True):
        text, offset = literal.text, literal.start
        pieces, last = [], 0
        for (start, end), number in zip(literal.spans, row, strict=True):
            pieces += [text[last : start - offset], number]
            last = end - offset
        pieces.append(text[last:])
        out.append("".join(pieces))
    return out
