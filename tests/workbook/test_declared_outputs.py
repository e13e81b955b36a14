"""Issue 26: every path a ``calib`` command writes, tried against a user's own files there.

``DECLARED`` holds, for every command of ``build_parser()`` (enumerated, so a new
command without an entry fails ``test_every_command_declares_its_outputs``),
cases of arguments and the paths they write. For each case a user's files
(sentinels) are placed at every declared path, one at a time and all at once;
``--out`` is also given at a user's file, at ``.`` in a folder of notes, at the
input and at the input's parent. Each must end with exit 2 and one line
``error: ...``, every file byte-identical (sha256) and nothing new left behind.
Without sentinels a case writes exactly its declared paths (and again, over its
own earlier outputs); what a command declares to the writer
(``files.declared_outputs``) covers them. The commands that run notebooks (run, report, batch) are
tried on their refusals only, which come before any notebook runs.
"""

from __future__ import annotations

import argparse
import os
from dataclasses import dataclass
from pathlib import Path

import pytest
from output_checks import build_world, snapshot

from calib_lib.files import MARKER
from calib_lib.simulate import simulate
from calib_lib.simulate.iso9283 import write_iso_test
from calib_lib.workbook.cli import build_parser, main


@dataclass(frozen=True)
class Case:
    """One way to call a command: ``argv`` ({w} the world of inputs, OUT the output) writes
    ``writes`` (OUT itself or OUT with a suffix; a trailing "/" marks a folder, holding
    ``inner`` files); ``inputs`` (world-relative) are the inputs ``--out`` is tried on."""

    argv: tuple[str, ...]
    writes: tuple[str, ...]
    inner: tuple[str, ...] = ()
    inputs: tuple[str, ...] = ()
    slow: bool = False  # runs notebooks: its refusals only
    again: bool = True  # a second run replaces the first's outputs


EXPORTS = ("parameters.json", "ur_deltas.json", "calibration.conf", "kinematics.yaml")
FLEET = ("OUT/fleet-0-0/", "OUT/fleet-0-0.truth.yaml", "OUT/fleet-0-1/", "OUT/fleet-0-1.truth.yaml")
DECLARED = {
    "run": [
        Case(("run", "{w}/DATA/raw/x", "--out", "OUT"), ("OUT/x/",), (), ("DATA/raw/x",), True)
    ],
    "report": [
        Case(
            ("report", "--dataset", "{w}/DATA/raw/x", "--out", "OUT"),
            ("OUT/x/",),
            inputs=("DATA/raw/x",),
            slow=True,
        ),
        Case(
            ("report", "--robot", "{w}/robots/r.yaml", "--out", "OUT"),
            ("OUT/kinematics-r/",),
            inputs=("robots/r.yaml",),
            slow=True,
        ),
    ],
    "batch": [
        Case(
            ("batch", "{w}/DATA/raw/x", "--workers", "1", "--no-progress", "--out", "OUT"),
            ("OUT/x/", "OUT/summary.csv", "OUT/summary.html"),
            inputs=("DATA/raw/x",),
            slow=True,
        )
    ],
    "fit": [
        Case(
            ("fit", "{w}/DATA/raw/s", "--method", "geometric", "--out", "OUT"),
            ("OUT",),
            inputs=("DATA/raw/s/poses.csv",),
        ),
        Case(
            ("fit", "{w}/DATA/raw/s", "--method", "geometric", "--out", "OUT.json")
            + ("--exports", "OUT"),
            ("OUT.json", "OUT/"),
            EXPORTS,
            ("DATA/raw/s",),
        ),
    ],
    "register": [
        Case(
            ("register", "{w}/m.json", "{w}/DATA/raw/s", "--out", "OUT"),
            ("OUT",),
            inputs=("m.json", "DATA/raw/s/poses.csv"),
        )
    ],
    "predict": [
        Case(
            ("predict", "{w}/m.json", "--joints", "{w}/j.csv", "--out", "OUT"),
            ("OUT",),
            inputs=("j.csv",),
        )
    ],
    "compensate": [
        Case(
            ("compensate", "{w}/m.json", "--targets", "{w}/t.csv", "--out", "OUT"),
            ("OUT",),
            inputs=("t.csv",),
        ),
        Case(
            ("compensate", "{w}/m.json", "--program", "{w}/cell.script", "--out", "OUT"),
            ("OUT", "OUT.changes.csv"),
            inputs=("cell.script",),
        ),
    ],
    "check": [],  # writes nothing: test_check_command holds its inputs' trees unchanged
    "sync": [Case(("sync", "{w}/DATA/raw/x", "--out", "OUT"), ("OUT/x/",), (), ("DATA/raw/x",))],
    "simulate": [
        Case(
            ("simulate", "--scenario", "quick", "--name", "q", "--out", "OUT"),
            ("OUT/q/", "OUT/q.truth.yaml"),
            again=False,
        ),
        Case(
            ("simulate", "--scenario", "quick", "--name", "q", "--overwrite", "--out", "OUT"),
            ("OUT/q/", "OUT/q.truth.yaml"),
        ),
    ],
    "simulate-fleet": [Case(("simulate-fleet", "--n", "2", "--overwrite", "--out", "OUT"), FLEET)],
    "plan": [
        Case(
            ("plan", "--robot", "{w}/robots/r.yaml", "--n", "8", "--candidates", "40")
            + ("--out", "OUT"),
            ("OUT/",),
            ("program.csv", "program.script", "plan.json"),
            ("robots/r.yaml",),
        )
    ],
    "iso9283 plan": [
        Case(
            ("iso9283", "plan", "--robot", "{w}/robots/r.yaml", "--cycles", "2", "--out", "OUT"),
            ("OUT/",),
            ("program.script", "commanded.csv", "plan.json"),
            ("robots/r.yaml",),
        )
    ],
    "iso9283 evaluate": [
        Case(
            ("iso9283", "evaluate", "{w}/DATA/iso", "--out", "OUT"),
            ("OUT/",),
            ("iso9283.csv", "iso9283.md", "iso9283.png", "metrics.json"),
            ("DATA/iso",),
        )
    ],
}
CASES = [
    pytest.param(case, id=f"{command}-{k}")
    for command, cases in DECLARED.items()
    for k, case in enumerate(cases)
]


def commands(parser: argparse.ArgumentParser, prefix: str = "") -> set[str]:
    """Every command of the parser, a group's as "<group> <step>" (e.g. "iso9283 plan")."""
    found = set()
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                found |= commands(sub, f"{prefix}{name} ") or {prefix + name}
    return found


def test_every_command_declares_its_outputs(tmp_path):
    """The table covers every command, and what each command declares to the writer
    (``outputs``, the paths it may write at or below) covers the table's paths."""
    assert commands(build_parser()) == set(DECLARED)
    for command, cases in DECLARED.items():
        for case in cases:
            assert list(case.argv[: len(command.split())]) == command.split()
            args = build_parser().parse_args([fill(a, tmp_path, tmp_path / "o") for a in case.argv])
            declared = [Path(p).resolve() for p in args.outputs(args)]
            for path, _ in written(case, tmp_path, tmp_path / "o"):
                assert any(path.resolve().is_relative_to(d) for d in declared), (command, path)


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    """The inputs of output_checks.build_world, an ISO 9283 test, targets and a program."""
    root = build_world(tmp_path_factory.mktemp("declared"))
    write_iso_test(simulate("iso9283", seed=3, name="iso"), root / "DATA")
    (root / "t.csv").write_text("x,y,z\n400,100,300\n350,-120,420\n")
    (root / "cell.script").write_text("def cell():\n  movel(p[0.4, 0.1, 0.3, 0, 3.1416, 0])\nend\n")
    return root


def fill(text: str, world: Path, out) -> str:
    return text.replace("{w}", str(world)).replace("OUT", str(out))


def written(case: Case, world: Path, out) -> list[tuple[Path, bool]]:
    """The declared paths for this ``out``: (path, whether a folder)."""
    return [(Path(fill(w, world, out).rstrip("/")), w.endswith("/")) for w in case.writes]


def plant(path: Path, folder: bool, inner: tuple[str, ...]) -> None:
    """A user's own file at ``path``, or a folder of the user's files named like ``inner``."""
    if not folder:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(f"a user's own {path.name}, not an output\n")
        return
    path.mkdir(parents=True, exist_ok=True)
    for name in inner or ("notes.txt",):
        (path / name).write_text(f"a user's own {name}\n")


def state(paths) -> dict:
    """What is at each path: absent (None), a file's snapshot or a folder's."""
    found = {}
    for path, _ in paths:
        if path.is_dir():
            found[path] = snapshot(path)
        elif path.exists():
            found[path] = path.read_bytes()
        else:
            found[path] = None
    return found


def assert_refused(case: Case, world: Path, user: Path, out, capsys) -> str:
    """Exit 2 with one line, the world, the user's folder and every declared path unchanged."""
    paths = written(case, world, out)
    before = snapshot(world), snapshot(user), state(paths)
    status = main([fill(a, world, out) for a in case.argv])
    lines = capsys.readouterr().err.splitlines()
    assert status == 2 and len(lines) == 1 and lines[0].startswith("error: "), lines
    assert (snapshot(world), snapshot(user), state(paths)) == before
    return lines[0]


@pytest.mark.parametrize("case", CASES)
def test_a_users_file_at_any_declared_output_is_kept(world, tmp_path, capsys, case):
    for k in [*range(len(case.writes)), None]:  # each declared path alone, then all at once
        user = tmp_path / f"user{k}"
        out = user / "out"
        for i, (path, folder) in enumerate(written(case, world, out)):
            if k is None or i == k:
                plant(path, folder, case.inner)
        assert_refused(case, world, user, out, capsys)


@pytest.mark.parametrize("case", CASES)
def test_out_at_a_users_file_or_dot_is_refused(world, tmp_path, capsys, case, monkeypatch):
    (tmp_path / "notes.txt").write_text("a user's notes\n")
    assert_refused(case, world, tmp_path, tmp_path / "notes.txt", capsys)
    monkeypatch.chdir(tmp_path)
    for path, folder in written(case, world, "."):
        if not path.is_dir():  # "." itself is the user's folder
            plant(path, folder, case.inner)
    assert_refused(case, world, tmp_path, ".", capsys)


@pytest.mark.parametrize("case", [c for c in CASES if c.values[0].inputs])
def test_out_at_the_input_or_its_parent_is_refused(world, tmp_path, capsys, case):
    for name in case.inputs:
        for out in (world / name, (world / name).parent):
            assert_refused(case, world, tmp_path, out, capsys)


@pytest.mark.parametrize("case", [c for c in CASES if not c.values[0].slow])
def test_a_command_writes_its_declared_outputs_only(world, tmp_path, capsys, case):
    out = tmp_path / "out"
    paths = written(case, world, out)
    before = snapshot(world)
    for _ in range(2 if case.again else 1):  # the second run replaces the first's outputs
        assert main([fill(a, world, out) for a in case.argv]) == 0, capsys.readouterr().err
        assert snapshot(world) == before
        for path, folder in paths:
            assert path.is_dir() == folder and path.exists(), path
            assert not folder or (path / MARKER).is_file(), path
            assert not folder or set(case.inner) <= {p.name for p in path.iterdir()}, path
        found = {tmp_path / k for k in snapshot(tmp_path)}
        declared = {p for p, _ in paths}
        extra = {
            p
            for p in found
            if p not in declared and p != out and not any(p.is_relative_to(d) for d in declared)
        }
        assert not extra


def test_a_programs_side_table_is_never_its_input(world, tmp_path, capsys):
    """--program P.changes.csv --out P: the side table of the output is the input itself;
    and a side table hard-linked to the input."""
    program = tmp_path / "cell.script.changes.csv"
    program.write_bytes((world / "cell.script").read_bytes())
    case = DECLARED["compensate"][1]
    argv = [fill(a, world, tmp_path / "cell.script") for a in case.argv]
    argv[argv.index("--program") + 1] = str(program)
    before = snapshot(tmp_path)
    assert main(argv) == 2 and "is the input" in capsys.readouterr().err
    assert snapshot(tmp_path) == before
    os.link(world / "cell.script", tmp_path / "linked.script.changes.csv")
    line = assert_refused(case, world, tmp_path, tmp_path / "linked.script", capsys)
    assert "is the input" in line, line
