"""Issue 13: no command destroys a user's data.

Every command that writes is tried with outputs on, around or inside its
inputs, with hostile names, on a read-only or full disk, with over-long names,
with a file where a folder belongs, and interrupted (Ctrl-C, SIGKILL). Each
must end with one line and exit 2 (or 130, or a correct result), and a
snapshot of the whole folder around it (names, sizes, sha256) must be
unchanged outside its own output.

Read-only and full disks need root (``chattr +i``, ``mount -t tmpfs``): the
machine of these tests runs as root; elsewhere those tests are skipped, with
the reason.
"""

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from output_checks import build_world, outside, snapshot

from calib_lib import files, io
from calib_lib.errors import DatasetError
from calib_lib.robot.robots import load_robot
from calib_lib.workbook.cli import INTERRUPTED, main

CALIB = [sys.executable, "-m", "calib_lib.workbook.cli"]
HOSTILE_NAMES = ["../evil", "a/b", "a\\b", ".hidden", "..", "", "a\x00b", "a\nb", "n" * 129]


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    """Inputs of every command (``output_checks.build_world``)."""
    return build_world(tmp_path_factory.mktemp("world"))


# command -> (arguments with {w} the world root and OUT the output, what OUT is)
COMMANDS = {
    "run": (["run", "{w}/DATA/raw/x", "--out", "OUT"], "parent"),
    "report": (["report", "--dataset", "{w}/DATA/raw/x", "--out", "OUT"], "parent"),
    "report-robot": (["report", "--robot", "{w}/robots/r.yaml", "--out", "OUT"], "parent"),
    "batch": (
        ["batch", "{w}/DATA/raw/x", "--workers", "1", "--no-progress", "--out", "OUT"],
        "parent",
    ),
    "sync": (["sync", "{w}/DATA/raw/x", "--out", "OUT"], "parent"),
    "fit": (["fit", "{w}/DATA/raw/s", "--method", "geometric", "--out", "OUT"], "file"),
    "fit-exports": (
        [
            "fit",
            "{w}/DATA/raw/s",
            "--method",
            "geometric",
            "--out",
            "{w}/unused.json",
            "--exports",
            "OUT",
        ],
        "folder",
    ),
    "predict": (["predict", "{w}/m.json", "--joints", "{w}/j.csv", "--out", "OUT"], "file"),
    "plan": (
        ["plan", "--robot", "{w}/robots/r.yaml", "--n", "8", "--candidates", "40", "--out", "OUT"],
        "folder",
    ),
    "iso9283-plan": (
        ["iso9283", "plan", "--robot", "{w}/robots/r.yaml", "--cycles", "2", "--out", "OUT"],
        "folder",
    ),
    "simulate": (["simulate", "--scenario", "quick", "--out", "OUT"], "parent"),
    "simulate-fleet": (["simulate-fleet", "--n", "1", "--out", "OUT"], "parent"),
}


def calib(world: Path, command: str, out, capsys) -> tuple[int, list[str]]:
    """Run one command of COMMANDS in this process; (status, stderr lines)."""
    args = [a.replace("{w}", str(world)) for a in COMMANDS[command][0]]
    status = main([str(out) if a == "OUT" else a for a in args])
    return status, capsys.readouterr().err.splitlines()


def assert_refused(world, command, out, capsys, expected=""):
    """One line ``error: ...`` (containing ``expected``), exit 2, nothing changed in world."""
    before = snapshot(world)
    status, lines = calib(world, command, out, capsys)
    assert status == 2 and len(lines) == 1 and lines[0].startswith("error: "), lines
    assert expected in lines[0], lines[0]
    assert snapshot(world) == before
    return lines[0]


# outputs that are, contain or lie inside an input of the command
OVERLAPS = {
    "run": ["DATA/raw/x", "DATA/raw", "DATA", "DATA/raw/x/r", "link", "."],
    "report": ["DATA/raw/x", "DATA/raw", "DATA/raw/x/tracker.csv", "link"],
    "report-robot": ["robots", "robots/r.yaml", "."],
    "batch": ["DATA/raw/x", "DATA/raw", "DATA/raw/x/sub", "link"],
    "sync": ["DATA/raw", "DATA", "DATA/raw/x", "DATA/raw/x/static", "link"],
    "fit": ["DATA/raw/s/dataset.yaml", "DATA/raw/s/poses.csv", "DATA/raw/s/m.json", "link/s/m"],
    "fit-exports": ["DATA/raw/s", "DATA/raw", "DATA/raw/s/exports"],
    "predict": ["j.csv", "m.json", "link/../../j.csv"],
    "plan": ["robots", "robots/r.yaml", "."],
    "iso9283-plan": ["robots", "robots/r.yaml", "."],
}


@pytest.mark.parametrize("command, out", [(c, o) for c, outs in OVERLAPS.items() for o in outs])
def test_an_output_on_or_around_an_input_is_refused(world, capsys, command, out):
    line = assert_refused(world, command, world / out, capsys)
    assert "input" in line and "apart" in line


@pytest.mark.parametrize("command", ["fit", "predict"])
def test_a_folder_is_never_replaced_by_a_file_output(world, capsys, command):
    line = assert_refused(world, command, world / "robots", capsys)
    assert "robots" in line


@pytest.mark.parametrize(
    "command, out",
    [
        ("fit", "DATA/raw/x/dataset.yaml"),
        ("fit", "j.csv"),
        ("fit", "afile"),
        ("predict", "DATA/raw/x/joints.csv"),
        ("predict", "robots/r.yaml"),
        ("predict", "afile"),
    ],
)
def test_a_file_output_replaces_only_an_earlier_output_of_its_kind(world, capsys, command, out):
    assert_refused(world, command, world / out, capsys, "it is not replaced")


@pytest.mark.parametrize("command", ["fit", "predict"])
def test_a_file_output_replaces_its_earlier_self(world, tmp_path, capsys, command):
    out = tmp_path / "out"
    assert calib(world, command, out, capsys)[0] == 0
    first = out.read_bytes()
    if command == "fit":  # the same model, other bytes
        out.write_text(json.dumps(json.loads(first), indent=4))
    else:  # other positions, the same header
        out.write_bytes(first.replace(b"\n-", b"\n9").replace(b",-", b",9"))
    assert out.read_bytes() != first
    assert calib(world, command, out, capsys)[0] == 0
    assert out.read_bytes() == first and sorted(tmp_path.iterdir()) == [out]


@pytest.mark.parametrize("command", ["fit-exports", "plan", "iso9283-plan"])
def test_a_folder_output_never_replaces_a_users_folder_or_file(world, capsys, command):
    (world / "users").mkdir(exist_ok=True)
    (world / "users" / "notes.txt").write_text("mine\n")
    assert_refused(world, command, world / "users", capsys, "not an output of calib")
    assert_refused(world, command, world / "afile", capsys, "afile")


def test_a_plan_folder_replaces_only_an_earlier_plan_of_its_kind(world, tmp_path, capsys):
    """calib plan and calib iso9283 plan each replace their own earlier folder, and
    neither replaces the other's (the .calib-output markers plan, iso9283-plan)."""
    plan, test = tmp_path / "plan", tmp_path / "test"
    for command, out, kind in (("plan", plan, "plan"), ("iso9283-plan", test, "iso9283-plan")):
        assert calib(world, command, out, capsys)[0] == 0
        assert (out / ".calib-output").read_text() == f"{kind}\n"
        (out / "plan.json").write_text("{}\n")
        assert calib(world, command, out, capsys)[0] == 0  # its earlier self: replaced
        assert json.loads((out / "plan.json").read_text())["robot"] == "r"
    names = sorted(p.name for p in test.iterdir())
    assert names == [".calib-output", "commanded.csv", "plan.json", "program.script"]
    assert_refused(world, "plan", test, capsys, "not 'plan'")
    assert_refused(world, "iso9283-plan", plan, capsys, "not 'iso9283-plan'")


def test_simulate_never_replaces_a_users_dataset(world, capsys):
    before = snapshot(world)
    raw = world / "DATA" / "raw"
    args = ["simulate", "--scenario", "quick", "--name", "s", "--overwrite", "--out", str(raw)]
    assert main(args) == 2
    assert "not an output of calib" in capsys.readouterr().err
    (world / "fleet").mkdir()
    (world / "fleet" / "fleet-0-0").mkdir()
    assert main(["simulate-fleet", "--n", "1", "--overwrite", "--out", str(world / "fleet")]) == 2
    assert "not an output of calib" in capsys.readouterr().err
    for path in (world / "fleet" / "fleet-0-0", world / "fleet"):
        path.rmdir()
    assert snapshot(world) == before


def test_a_batch_dataset_named_like_the_summary_fails_alone(world, tmp_path, capsys):
    folder = tmp_path / "raw" / "a"
    folder.mkdir(parents=True)
    spec = yaml.safe_load((world / "DATA" / "raw" / "s" / "dataset.yaml").read_text())
    for name in ("summary.csv", "summary.html"):
        io.write_dataset_yaml(
            folder,
            spec
            | {
                "name": name,
                "poses": {
                    "file": str(world / "DATA/raw/s/poses.csv"),
                    "angle_unit": "rad",
                    "length_unit": "mm",
                },
            },
        )
        out = tmp_path / f"out-{name}"
        with pytest.raises(SystemExit, match="1"):  # a dataset failed
            main(["batch", str(folder), "--no-progress", "--out", str(out)])
        lines = capsys.readouterr().err.splitlines()
        assert lines == [lines[0]] and "the batch's summary file" in lines[0], lines
        assert sorted(p.name for p in out.iterdir()) == ["summary.csv", "summary.html"]
        assert (out / "summary.csv").is_file() and (out / "summary.html").is_file()


# names read from files must be one path component


@pytest.mark.parametrize("name", HOSTILE_NAMES)
def test_hostile_dataset_names_are_refused_where_they_are_read(tmp_path, world, name):
    folder = tmp_path / "d"
    folder.mkdir()
    spec = yaml.safe_load((world / "DATA" / "raw" / "s" / "dataset.yaml").read_text())
    spec["poses"]["file"] = str(world / "DATA/raw/s/poses.csv")
    (folder / "dataset.yaml").write_text(yaml.safe_dump(spec | {"name": name}))
    with pytest.raises(DatasetError, match=r"dataset\.yaml: name .*it names output folders"):
        io.load_dataset(folder)


@pytest.mark.parametrize("name", HOSTILE_NAMES)
def test_hostile_robot_names_are_refused_where_they_are_read(tmp_path, world, capsys, name):
    spec = yaml.safe_load((world / "robots" / "r.yaml").read_text())
    path = tmp_path / "inner" / "evil.yaml"
    path.parent.mkdir()
    path.write_text(yaml.safe_dump(spec | {"name": name}))
    with pytest.raises(DatasetError, match=r"evil\.yaml: name .*it names output folders"):
        load_robot(path)
    before = snapshot(tmp_path)
    assert main(["report", "--robot", str(path), "--out", str(tmp_path / "inner" / "out")]) == 2
    assert len(capsys.readouterr().err.splitlines()) == 1
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("name", HOSTILE_NAMES[:-1])
def test_hostile_simulate_names_are_refused(tmp_path, capsys, name):
    assert main(["simulate", "--scenario", "quick", "--name", name, "--out", str(tmp_path / "o")])
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: --name"), lines
    assert list(tmp_path.iterdir()) == []


def test_name_rules():
    assert files.name_problem("ur5-jacobi2025.v2") == ""
    assert files.name_problem("é" * 64) == ""  # 128 bytes
    assert "129 bytes" in files.name_problem("é" * 64 + "a")
    for name in HOSTILE_NAMES:
        assert files.name_problem(name), name


# the system refusing to write: read-only, full, too long, a file in the way


@contextlib.contextmanager
def immutable(folder: Path):
    """``folder`` made immutable (``chattr +i``): root cannot write into it either."""
    folder.mkdir()
    if subprocess.run(["chattr", "+i", str(folder)], capture_output=True).returncode:
        pytest.skip("chattr +i is not available here (needs root on ext4, xfs or tmpfs)")
    try:
        yield folder
    finally:
        subprocess.run(["chattr", "-i", str(folder)], check=True)
        folder.rmdir()


@contextlib.contextmanager
def tmpfs(folder: Path, options: str):
    """A tmpfs mounted at ``folder`` (``mount -t tmpfs -o options``)."""
    folder.mkdir()
    mount = ["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(folder)]
    if subprocess.run(mount, capture_output=True).returncode:
        folder.rmdir()
        pytest.skip("mounting a tmpfs is not allowed here (needs root)")
    try:
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], check=True)
        folder.rmdir()


@contextlib.contextmanager
def full_disk(folder: Path):
    """A 1 MB tmpfs filled up to its last byte."""
    with tmpfs(folder, "size=1m") as disk:
        with open(disk / "filler", "wb", buffering=0) as filler:
            with contextlib.suppress(OSError):
                while True:
                    filler.write(b"\0" * 4096)
        yield disk


def target(command: str, where: Path) -> Path:
    """The --out of a command in ``where``: the folder itself, or a file or folder in it."""
    kind = COMMANDS[command][1]
    return where if kind == "parent" else where / ("out.json" if kind == "file" else "out")


@pytest.mark.parametrize("command", list(COMMANDS))
def test_a_read_only_output_folder(world, capsys, command):
    with immutable(world / "ro") as ro:
        line = assert_refused(world, command, target(command, ro), capsys)
    assert "ro" in line and "Operation not permitted" in line


@pytest.mark.parametrize("command", list(COMMANDS))
def test_a_read_only_file_system(world, capsys, command):
    with tmpfs(world / "rofs", "ro,size=1m") as ro:
        line = assert_refused(world, command, target(command, ro), capsys)
    assert "rofs" in line and "Read-only file system" in line


@pytest.mark.parametrize("command", list(COMMANDS))
def test_a_full_disk(world, capsys, command):
    with full_disk(world / "full") as disk:
        line = assert_refused(world, command, target(command, disk), capsys)
    assert "full" in line and "No space left on device" in line
    assert ".staging-" not in line  # the path the user gave, not the staging folder's


@pytest.mark.parametrize("command", list(COMMANDS))
def test_over_long_names(world, capsys, command):
    kind = COMMANDS[command][1]
    # 300 bytes is too long for any name; 244 fits, but not its staging name
    long = world / ("n" * 300 if kind == "parent" else "n" * 240 + ".out")
    line = assert_refused(world, command, long, capsys, "File name too long")
    assert ".staging-" not in line


@pytest.mark.parametrize("command", list(COMMANDS))
def test_a_file_where_a_folder_belongs(world, capsys, command):
    assert_refused(world, command, world / "afile" / "out", capsys, "afile")
    if COMMANDS[command][1] != "file":
        assert_refused(world, command, world / "afile", capsys, "afile")


# interrupted runs


def test_ctrl_c_is_one_line_and_leaves_nothing(tmp_path, capsys, monkeypatch):
    from calib_lib.calibrate import planning

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(planning, "plan", interrupted)
    assert main(["plan", "--n", "8", "--candidates", "40", "--out", str(tmp_path / "p")]) == 130
    assert capsys.readouterr().err.splitlines() == [INTERRUPTED]
    assert list(tmp_path.iterdir()) == []


def _as_from_a_terminal() -> None:
    """Ctrl-C at its default in the child: a suite started in the background of a
    non-interactive shell ignores SIGINT, and ignored signals are inherited."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start_run(world: Path, out: Path) -> subprocess.Popen:
    env = os.environ | {"PYTHONPATH": str(Path(__file__).parents[2])}
    command = [*CALIB, "run", str(world / "DATA/raw/x"), "--cv", "3", "--out", str(out)]
    return subprocess.Popen(
        command,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
        preexec_fn=_as_from_a_terminal,
    )


def wait_for(condition, process: subprocess.Popen, timeout_s: float = 300.0) -> None:
    """Poll until condition() (a hang guard only: generous)."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.05)


def staging(out: Path) -> list[Path]:
    return sorted(out.glob(".x.staging-*")) if out.is_dir() else []


@pytest.mark.e2e  # a calib run in a child process, interrupted
def test_ctrl_c_during_a_notebook(world):
    out = world / "interrupted"
    before = snapshot(world)
    process = start_run(world, out)
    wait_for(lambda: any((s / "notebooks").is_dir() for s in staging(out)), process)
    os.killpg(process.pid, signal.SIGINT)  # what a terminal sends on Ctrl-C
    _, err = process.communicate(timeout=300)
    assert process.returncode == 130, err
    # calib's one line; the lines of the dying kernel (its own process) are not calib's
    lines = err.decode().splitlines()
    assert lines.count(INTERRUPTED) == 1 and "calib_lib" not in err.decode(), lines
    assert "Task exception was never retrieved" not in lines, lines
    assert list(out.iterdir()) == []
    assert outside(snapshot(world), out, world) == before
    out.rmdir()


@pytest.mark.e2e  # a calib run in a child process, interrupted
def test_a_killed_runs_staging_is_removed_by_the_next_run(world, capsys):
    out = world / "killed"
    before = snapshot(world)
    process = start_run(world, out)
    wait_for(lambda: bool(staging(out)), process)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait(timeout=60)
    assert staging(out)  # left behind by the killed run
    quick = ["--cv", "3", "--protocol", "group-kfold", "--pose-counts", "", "--no-ablation"]
    assert main(["run", str(world / "DATA/raw/x"), *quick, "--out", str(out)]) == 0
    assert staging(out) == [] and sorted(p.name for p in out.iterdir()) == ["x"]
    assert files.output_kind(out / "x") == "report" and (out / "x" / "report.html").is_file()
    assert outside(snapshot(world), out, world) == before
    # without its marker the report is a user's folder: not replaced
    (out / "x" / files.MARKER).unlink()
    assert main(["run", str(world / "DATA/raw/x"), *quick, "--out", str(out)]) == 2
    assert "not an output of calib" in capsys.readouterr().err
    assert outside(snapshot(world), out, world) == before
