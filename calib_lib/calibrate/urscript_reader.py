"""The one pass over a URScript program: its statements, the common one-line move read whole.

A line that starts outside brackets and is a move to a pose literal of six plain
numbers with plain-number arguments, ``movel(p[0.1, -0.5, 0.2, 3.14, 0, 0], a=1.2,
v=0.25)`` (``MOVE``: movel, movej or movep; optional comment), is read by one match of
one regular expression and becomes a ``Move``; every other piece of the program goes
through the tokens and ``Statement`` of ``urscript_syntax``. A ``Move`` is what the
tokens would give for the same line (tests/unit/calibrate/test_program_reader.py): the
shortcut changes the time only. Both are linear in the text: no repetition of ``MOVE``
can give back what it matched (possessive and atomic), so a line that fails costs one
scan of it.
"""

from __future__ import annotations

import re
from typing import NamedTuple

import numpy as np

from calib_lib.calibrate.urscript_syntax import (
    CLOSE,
    MAX_DEPTH,
    NAME_START,
    OPEN,
    SKIPPED,
    PoseLiteral,
    Statement,
    token_spans,
)
from calib_lib.errors import DatasetError

_SPACE = r"[ \t\r\f\v]*+"  # the spaces of urscript_syntax's tokens, never a newline
_NUMBER = r"(?>(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?)"  # a number token, ASCII
_COMPONENT = rf"{_SPACE}([+-]?{_NUMBER}){_SPACE}"  # the number text float() reads, signed
_ARGUMENT = rf",{_SPACE}(?:[avtr]{_SPACE}={_SPACE})?[+-]?{_NUMBER}{_SPACE}"
#: groups: 1 the move, 2 the literal p[...], 3-8 its six components
MOVE = re.compile(
    rf"^{_SPACE}(movel|movej|movep){_SPACE}\({_SPACE}"
    rf"(p{_SPACE}\[{','.join([_COMPONENT] * 6)}\]){_SPACE}(?:{_ARGUMENT})*+\){_SPACE}"
    r"(?:\#[^\n]*+)?(?:\n|\Z)",
    re.MULTILINE,
)
_COMPONENTS = (3, 4, 5, 6, 7, 8)


class Move(NamedTuple):
    """A line that is one move to a pose literal (``MOVE``)."""

    call: str
    line: int
    literal: PoseLiteral


def statements(text: str, path):
    """Each statement of ``text`` in order: a ``Move``, or a ``Statement`` of tokens with
    its brackets matched. DatasetError for brackets nested deeper than MAX_DEPTH."""
    reader = _Tokens(text, path)
    last = 0
    for move in MOVE.finditer(text):
        start = move.start()
        if start > last:
            yield from reader.read(last, start)
        last = move.end()
        if reader.stack:  # inside brackets opened on an earlier line: not a statement
            yield from reader.read(start, last)
            continue
        yield Move(move[1], reader.line, _literal(text, move, reader.line))
        reader.line += 1  # MOVE ends at the end of its line
    yield from reader.read(last, len(text))
    if reader.statement.texts:
        yield reader.statement


def _literal(text: str, move: re.Match, line: int) -> PoseLiteral:
    start, end = move.span(2)
    values = np.array(list(map(float, move.group(*_COMPONENTS))))
    spans = tuple(map(move.span, _COMPONENTS))
    return PoseLiteral(start, end, line, text[start:end], values, spans)


class _Tokens:
    """The token reader's state from one piece of the text to the next: the open
    brackets, the line and the statement so far."""

    def __init__(self, text: str, path):
        self.text, self.path = text, path
        self.stack: list[int] = []  # token indices of the open brackets
        self.line = 1
        self.statement = Statement(text)

    def read(self, start: int, end: int):
        """The statements that the whole lines text[start:end] complete."""
        st, stack, line = self.statement, self.stack, self.line
        for token, offset in token_spans(self.text, start, end):
            c = token[0]
            if c == "\n":
                line += 1
                if not stack and st.texts:
                    yield st
                    st = Statement(self.text)
                continue
            if c in SKIPPED:
                continue
            k = len(st.texts)
            if token in OPEN:
                stack.append(k)
                st.commas[k] = []
                if len(stack) > MAX_DEPTH:
                    raise DatasetError(
                        self.path,
                        f"line {line}: brackets nested deeper than the limit of {MAX_DEPTH} "
                        "for a program",
                    )
            elif token in CLOSE:
                if stack:
                    st.closes[stack.pop()] = k
            elif token == ",":
                if stack:
                    st.commas[stack[-1]].append(k)
            elif c in NAME_START:
                st.names.append(k)
            st.texts.append(token)
            st.starts.append(offset)
            st.lines.append(line)
        self.statement, self.line = st, line
