"""The survivors of a mutmut cache tested again, on the current code and tests.

Usage: python tests/mutation/recheck.py CACHE MODULE TEST [TEST ...]   (from the project folder)

Each survivor's mutation is applied to the line of the current source with the
same text (the one nearest its line number in the cache); the tests that run
that line now (``lines.py``, recorded first) decide, as in ``make mutate``.
Prints one line per survivor: killed, survived, or gone (its line is no longer
in the source). Like mutmut, it writes each mutant over the module and puts
the original back after it: run it in a copy of the project (a git worktree).
"""

import os
import signal
import sqlite3
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from run import record_lines, warm_pytest  # noqa: E402

from calib_lib.files import write_text  # noqa: E402


def survivors(cache: Path) -> list[tuple[str, str, int, int]]:
    """(file, line text, line index, mutation index) of each surviving mutant."""
    rows = sqlite3.connect(f"file:{cache}?mode=ro", uri=True).execute(
        "SELECT SourceFile.filename, Line.line, Line.line_number, Mutant.'index' FROM Mutant"
        " JOIN Line ON Mutant.line = Line.id JOIN SourceFile ON Line.sourcefile = SourceFile.id"
        " WHERE Mutant.status = 'bad_survived' ORDER BY Mutant.id"
    )
    return list(rows)


def _outcome(status: int) -> str:
    """killed or survived from the client's status, as mutmut reads it (``server.py``)."""
    if status not in (0, 1):
        raise SystemExit(f"the warm pytest failed (status {status}): no result for this mutant")
    return "killed" if status == 1 else "survived"


def main(cache: str, module: str, tests: list[str]) -> None:
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(1))  # put the original back on kill
    work = Path(tempfile.mkdtemp(prefix="calib-recheck-"))
    os.environ["MUTATION_LINES"] = str(record_lines(module, tests, work / "lines.json"))
    import mutmut_config  # reads MUTATION_LINES; mutmut imports it too
    from mutmut import Context, RelativeMutationID, mutate

    outcome = Counter()
    with warm_pytest(work / "pytest.sock") as client:
        for filename, text, line_index, index in survivors(Path(cache)):
            source = Path(filename).read_text()
            lines = source.splitlines()
            matches = [n for n, line in enumerate(lines) if line == text]
            if not filename.startswith(module) or not matches:
                outcome["gone"] += 1
                print(f"gone      {filename}:{line_index + 1}  {text.strip()[:70]}")
                continue
            now = min(matches, key=lambda n: abs(n - line_index))
            mutation = RelativeMutationID(line=text, index=index, line_number=now)
            mutated, _ = mutate(Context(source=source, mutation_id=mutation, filename=filename))
            selected = mutmut_config.tests_for(filename, now + 1)
            command = [*client, *(tests if not selected else selected)]
            try:
                write_text(filename, mutated)
                status = "survived" if selected == ("",) else None
                if status is None:
                    status = _outcome(subprocess.run(command, stdout=subprocess.DEVNULL).returncode)
            finally:
                write_text(filename, source)  # staged, then renamed: one step
            outcome[status] += 1
            print(f"{status:9s} {filename}:{now + 1}  {text.strip()[:70]}", flush=True)
    print(", ".join(f"{k} {v}" for k, v in sorted(outcome.items())))


if __name__ == "__main__":
    if len(sys.argv) < 4:
        raise SystemExit(__doc__)
    main(sys.argv[1], sys.argv[2], sys.argv[3:])
