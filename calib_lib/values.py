"""Numeric values given by a user: finite, in range, whole where counted.

``Number`` is the one check of a numeric option or setting. As the ``type=`` of an
argparse option it parses the text and refuses a bad value with one line naming
the option (``calib``'s parser prints ``error: --dwell: expected a finite number
of seconds > 0 and <= 3600, got inf``); ``check`` does the same for a value
given in Python (a RunSettings field, a notebook parameter), naming it.

This module imports nothing heavy: building ``calib``'s parser stays cheap.
"""

from __future__ import annotations

import argparse
import math
import numbers
from dataclasses import dataclass

from calib_lib.errors import UsageError

MAX_SEED = 2**32 - 1  # NumPy's legacy seeds; every seed of the workbook fits


@dataclass(frozen=True)
class Number:
    """A finite number (``whole``: an integer) of ``unit`` ("seconds", "m", ... or "")
    within ``low``..``high`` (None: no bound; ``above``: ``low`` itself excluded)."""

    unit: str = ""
    low: float | None = None
    high: float | None = None
    whole: bool = False
    above: bool = False

    def expected(self) -> str:
        """What the value must be, e.g. 'a finite number of seconds > 0 and <= 3600'."""
        what = "a whole number" if self.whole else "a finite number"
        if self.unit:
            what += f" of {self.unit}"
        low, high = _shown(self.low), _shown(self.high)
        if self.low is not None and self.high is not None and not self.above:
            return f"{what} from {low} to {high}"
        bounds = []
        if self.low is not None:
            bounds.append(f"{'>' if self.above else '>='} {low}")
        if self.high is not None:
            bounds.append(f"<= {high}")
        return " ".join([what, " and ".join(bounds)]).strip()

    def problem(self, value) -> str:
        """'' when ``value`` is acceptable, else 'expected ..., got <value>'."""
        if isinstance(value, bool) or not isinstance(value, numbers.Real):  # NumPy's too
            return f"expected {self.expected()}, got {_clipped(repr(value))}"
        try:
            number = float(value)
        except OverflowError:  # a whole number beyond any float
            number = math.inf if value > 0 else -math.inf
        fine = math.isfinite(number) and (number.is_integer() or not self.whole)
        if self.low is not None:
            fine = fine and (number > self.low if self.above else number >= self.low)
        if self.high is not None:
            fine = fine and number <= self.high
        return "" if fine else f"expected {self.expected()}, got {_clipped(str(value))}"

    def check(self, name: str, value) -> None:
        """UsageError ``<name>: expected ..., got <value>`` for a value that is not acceptable."""
        problem = self.problem(value)
        if problem:
            raise UsageError(f"{name}: {problem}")

    def __call__(self, text: str) -> int | float:
        """The value of an option's text; argparse.ArgumentTypeError (one line) if not
        acceptable."""
        try:
            value = int(text) if self.whole else float(text)
        except ValueError:
            value = None
        if value is None or self.problem(value):
            raise argparse.ArgumentTypeError(f"expected {self.expected()}, got {_clipped(text)}")
        return value


def _clipped(text: str, size: int = 40) -> str:
    """A value as given, at most ``size`` characters of it (a message stays one short line)."""
    return text if len(text) <= size else f"{text[:size]}... ({len(text)} characters)"


def _shown(bound) -> str:
    """A bound as text: whole numbers in full (4294967295), others as %g."""
    if bound is not None and float(bound).is_integer() and abs(bound) < 1e16:
        return str(int(bound))
    return f"{bound:g}" if bound is not None else ""


SEED = Number(low=0, high=MAX_SEED, whole=True)
