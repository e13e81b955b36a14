"""Progress of long work: what, how far, an estimate, at most every ``INTERVAL_S``.

A loop over ``each(items, what)`` says nothing while it is quick. Once
``INTERVAL_S`` have passed without a line, it writes one line (after an item,
never after the last)::

    [progress] held-out folds (auto): 12 of 38, about 70 s left

to the sink: stdout inside ``on_console()`` (the CLI's commands), else, in
an IPython kernel (a notebook by hand, or run by papermill), the cell's
output; elsewhere (a library call, a test) nothing. ``calib run`` forwards
the lines of its notebooks to its console (``workbook.pipeline``) and leaves
them out of report.html (``PREFIX`` marks them).

The quiet time is counted across loops (on the same clock): since the last line
of any loop, or since the first loop began. So a run of many loops, each quick,
still says where it is every ``INTERVAL_S``, as long as its items are. A loop
inside another's item names the outer loops first::

    [progress] counts: 1 of 3, about 40 s left; held-out folds (hybrid): 4 of 10, about 6 s left
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from typing import TextIO, TypeVar

INTERVAL_S = 10.0  # s between two lines of one loop, and before its first
PREFIX = "[progress] "
Item = TypeVar("Item")
_state: dict = {"console": False}


@contextmanager
def on_console():
    """Within it, progress lines go to stdout (as it is when each line is written)."""
    before, _state["console"] = _state["console"], True
    try:
        yield
    finally:
        _state["console"] = before


def _sink() -> TextIO | None:
    if _state["console"]:
        return sys.stdout
    ipython = sys.modules.get("IPython")
    if ipython is not None and ipython.get_ipython() is not None:
        return sys.stdout
    return None


def _duration(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 120 else f"{seconds / 60:.0f} min"


def each(
    items: Iterable[Item], what: str, clock: Callable[[], float] | None = None
) -> Iterator[Item]:
    """The items, one by one, with a progress line at most every INTERVAL_S (s of clock,
    default ``time.monotonic``); the estimate assumes items of equal cost."""
    items = list(items)
    clock = clock or time.monotonic
    start = clock()
    if _state.get("clock") is not clock:  # the first loop on this clock
        _state.update(clock=clock, last=start, loops=[])
    loop = {"what": what, "done": 0, "n": len(items), "start": start}
    loops = _state["loops"]
    loops.append(loop)
    try:
        for item in items:
            yield item
            loop["done"] += 1
            now = clock()
            if now - _state["last"] >= INTERVAL_S and loop["done"] < loop["n"]:
                sink = _sink()
                if sink is not None:
                    line = "; ".join(_line(outer, now) for outer in loops)
                    print(PREFIX + line, file=sink, flush=True)
                _state["last"] = now
    finally:
        loops.remove(loop)


def _line(loop: dict, now: float) -> str:
    """How far one running loop is, with an estimate once an item is done."""
    done, n = loop["done"], loop["n"]
    line = f"{loop['what']}: {done} of {n}"
    if done:
        line += f", about {_duration((now - loop['start']) / done * (n - done))} left"
    return line
