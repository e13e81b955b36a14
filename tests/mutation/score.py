"""Mutation score per module from mutmut's caches (``make mutate`` prints it).

Killed (also slowly: "suspicious") and timed-out mutants count as caught; a
module's score is caught over tested (untested mutants, if a run was cut
short, and skipped ones, outside a sample, are shown apart). Several caches
(runs in different copies of the project) are merged mutant by mutant.
Usage: python tests/mutation/score.py [.mutmut-cache ...]
"""

import sqlite3
import sys
from collections import Counter
from pathlib import Path

CAUGHT = ("ok_killed", "ok_suspicious", "bad_timeout")  # suspicious: killed, slowly


def statuses(cache: Path) -> dict[tuple, tuple[str, str]]:
    """{(file, line number, line, index): (file, status)}, read without writing to the cache."""
    if not cache.is_file():
        raise SystemExit(f"{cache}: no mutmut cache here (make mutate writes it)")
    rows = sqlite3.connect(f"file:{cache}?mode=ro", uri=True).execute(
        "SELECT SourceFile.filename, Line.line_number, Line.line, Mutant.'index', Mutant.status"
        " FROM Mutant JOIN Line ON Mutant.line = Line.id"
        " JOIN SourceFile ON Line.sourcefile = SourceFile.id"
    )
    return {(f, n, line, i): (f, status) for f, n, line, i, status in rows}


def main(caches: list[str]) -> None:
    merged: dict[tuple, tuple[str, str]] = {}
    for cache in caches or [".mutmut-cache"]:
        for key, (filename, status) in statuses(Path(cache)).items():
            if key not in merged or merged[key][1] in ("untested", "skipped"):
                merged[key] = (filename, status)  # a tested status wins over none
    found: dict[str, Counter] = {}
    for filename, status in merged.values():
        found.setdefault(filename, Counter())[status] += 1
    total = Counter()
    for filename, counts in sorted(found.items()):
        total += counts
        print(_line(filename, counts))
    print(_line("all", total))


def _line(name: str, counts: Counter) -> str:
    caught = sum(counts[s] for s in CAUGHT)
    tested = sum(counts.values()) - counts["untested"] - counts["skipped"]
    score = f"{100 * caught / tested:5.1f} %" if tested else "  n/a"
    return (
        f"{name:45s} {score}  caught {caught} of {tested} tested"
        f" (survived {counts['bad_survived']},"
        f" untested {counts['untested']}, outside the sample {counts['skipped']})"
    )


if __name__ == "__main__":
    main(sys.argv[1:])
