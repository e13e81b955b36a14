"""Where a fitted model was measured: its training samples' joint ranges and conditions.

A model's ``domain`` holds the range [low, high] of each joint's readings
(rad) over the samples it was fitted to, and, for a model with the
temperature or drift term, the range of the samples' temperature (deg C) or
time (s). A row (q, temperature, time) lies inside when every joint reading
and every condition the model uses is within its range, to ``TOLERANCE``
(a reading written in degrees and read back; ``outside``);
elsewhere the model extrapolates. Joint readings are compared as given, not
modulo a turn: q and q + 2 pi are one arm pose but different cable and gear
states.

Outside the joint ranges, two kinds of terms behave differently (held-out
evidence: docs/models.md, "Domain of validity"):

- the kernel residual (``models.hybrid``) fades to zero: its correction is
  weighted by exp(-d^2 / (2 m^2)), d the distance (rad) of q from the box of
  joint ranges, m = ``KERNEL_MARGIN`` (``kernel_weight``). Fitted to the
  residuals of the measured poses, it knows nothing of other ones;
- joint-periodic terms repeat with their period, so they hold wherever the
  measured range covered that period: order * range / (2 pi) >=
  ``COVERED_PERIODS`` (``admits``). A term of lower order (less than that
  share of its period measured: it cannot be told from the geometry's smooth
  terms) is held at its value at the nearest measured reading
  (``terms.harmonic_angles``), and ``auto`` asks more of it
  (``harmonic_selection.UNCOVERED_GAIN``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

KERNEL_MARGIN = 0.3  # rad: the kernel residual's fade outside the measured joint ranges
COVERED_PERIODS = 1.5  # periods of a joint-periodic term its joint's measured range must span
CONDITIONS = {"temperature": "deg C", "time": "s"}  # condition -> unit
TOLERANCE = 1e-9  # rad, deg C, s: a reading this far beyond a range is inside (unit rounding)


@dataclass(frozen=True)
class Domain:
    """The measured ranges: joints low, high (n,) rad; conditions {name: (low, high)}."""

    low: np.ndarray
    high: np.ndarray
    conditions: dict

    @classmethod
    def of(cls, q, temperature=None, time=None, used=()) -> Domain:
        """The ranges of training joints q (N, n) rad and of the conditions in ``used``."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        given = {"temperature": temperature, "time": time}
        ranges = {
            name: (float(np.min(given[name])), float(np.max(given[name])))
            for name in used
            if given[name] is not None
        }
        return cls(q.min(axis=0), q.max(axis=0), ranges)

    @property
    def span(self) -> np.ndarray:
        """(n,) rad: each joint's measured range."""
        return self.high - self.low

    def admits(self, joint: int, order: int) -> bool:
        """Whether joint (from 1)'s range covers COVERED_PERIODS periods of order ``order``."""
        return self.span[joint - 1] > 0 and order >= self.lowest_order(joint)

    def lowest_order(self, joint: int) -> int:
        """The lowest joint-periodic order ``admits`` for joint (from 1); ValueError for a joint
        that did not move."""
        span = self.span[joint - 1]
        if span <= 0:
            raise ValueError(f"joint {joint} did not move: no joint-periodic order is admitted")
        return int(np.ceil(COVERED_PERIODS * 2 * np.pi / span - 1e-9))

    def distance(self, q) -> np.ndarray:
        """(N,) rad: Euclidean distance of each row of q from the box of joint ranges."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        beyond = np.maximum(self.low - q, 0.0) + np.maximum(q - self.high, 0.0)
        return np.sqrt((beyond**2).sum(axis=1))

    def nearest(self, q) -> np.ndarray:
        """(N, n) rad: each reading of q clipped into its joint's measured range."""
        return np.clip(np.atleast_2d(np.asarray(q, dtype=float)), self.low, self.high)

    def kernel_weight(self, q) -> np.ndarray:
        """(N,) in [0, 1]: 1 inside the joint ranges, exp(-d^2 / (2 KERNEL_MARGIN^2)) outside."""
        return np.exp(-0.5 * (self.distance(q) / KERNEL_MARGIN) ** 2)

    def outside_by(self, q, temperature=None, time=None) -> dict[str, np.ndarray]:
        """{"joint j" | condition: (N,) bool}: rows beyond that range (a condition not given
        is not checked)."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        out = {
            f"joint {j + 1}": _beyond(q[:, j], self.low[j], self.high[j])
            for j in range(len(self.low))
        }
        given = {"temperature": temperature, "time": time}
        for name, (low, high) in self.conditions.items():
            if given[name] is not None:
                out[name] = _beyond(np.asarray(given[name], dtype=float), low, high)
        return out

    def outside(self, q, temperature=None, time=None) -> np.ndarray:
        """(N,) bool: rows with a joint or a used condition beyond its measured range."""
        flags = self.outside_by(q, temperature, time)
        return np.logical_or.reduce(list(flags.values()))

    def summary(self, q, temperature=None, time=None, what: str = "rows") -> str:
        """One line: how many rows (``what``) lie outside, and beyond which ranges ("" when
        none)."""
        flags = self.outside_by(q, temperature, time)
        outside = np.logical_or.reduce(list(flags.values()))
        if not outside.any():
            return ""
        which = ", ".join(f"{name} {int(f.sum())}" for name, f in flags.items() if f.any())
        return (
            f"{int(outside.sum())} of {len(outside)} {what} lie outside the model's measured "
            f"range ({which}): the model extrapolates there"
        )

    def to_dict(self) -> dict:
        return {
            "joint_low_rad": self.low.tolist(),
            "joint_high_rad": self.high.tolist(),
            **{f"{name}_range": list(r) for name, r in self.conditions.items()},
        }


def _beyond(values: np.ndarray, low: float, high: float) -> np.ndarray:
    """(N,) bool: values more than TOLERANCE below low or above high."""
    return (values < low - TOLERANCE) | (values > high + TOLERANCE)
