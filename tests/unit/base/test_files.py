"""The safe writer: failed writes leave nothing, foreign folders are never replaced."""

import os
import stat
import subprocess
import sys

import pytest

from calib_lib import files
from calib_lib.errors import UsageError


def dead_pid() -> int:
    """The pid of a process that has just ended."""
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


def test_failed_write_leaves_the_old_file_and_nothing_else(tmp_path):
    path = files.write_text(tmp_path / "out.txt", "old\n")
    with pytest.raises(RuntimeError, match="half way"), files.atomic_target(path) as tmp:
        tmp.write_text("new, incomplete")
        raise RuntimeError("half way")
    assert path.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"]
    with pytest.raises(RuntimeError), files.atomic_target(tmp_path / "never.txt") as tmp:
        tmp.write_text("x")
        raise RuntimeError
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"]


def test_a_file_is_replaced_whole_and_json_has_the_callers_bytes(tmp_path):
    path = files.write_text(tmp_path / "a" / "b.txt", "first version, long\n")
    assert files.write_text(path, "second\n").read_text() == "second\n"
    value = {"b": 1, "a": [1, 2.5]}
    assert files.write_json(tmp_path / "v.json", value).read_text() == (
        '{\n  "a": [\n    1,\n    2.5\n  ],\n  "b": 1\n}\n'
    )
    unsorted = files.write_json(tmp_path / "m.json", value, indent=1, sort_keys=False)
    assert unsorted.read_text() == '{\n "b": 1,\n "a": [\n  1,\n  2.5\n ]\n}\n'
    assert files.write_bytes(tmp_path / "raw", b"\x00\xff").read_bytes() == b"\x00\xff"


def test_contents_are_fsynced_before_the_rename(tmp_path, monkeypatch):
    events = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd):
        events.append(("fsync", os.readlink(f"/proc/self/fd/{fd}")))
        real_fsync(fd)

    def replace(src, dst):
        events.append(("replace", str(src)))
        real_replace(src, dst)

    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(os, "replace", replace)
    files.write_text(tmp_path / "out.txt", "data\n")
    (_, staged), *_ = (e for e in events if e[0] == "replace")
    assert events.index(("fsync", staged)) < events.index(("replace", staged))
    assert events[-1] == ("fsync", str(tmp_path))


def test_a_folder_is_never_replaced_by_a_file(tmp_path):
    folder = tmp_path / "data"
    folder.mkdir()
    (folder / "mine.csv").write_text("measured\n")
    with pytest.raises(FileExistsError, match="folder"):
        files.write_text(folder, "x")
    assert (folder / "mine.csv").read_text() == "measured\n"
    assert [p.name for p in tmp_path.iterdir()] == ["data"]


def test_staged_folder_publishes_with_a_marker(tmp_path):
    final = tmp_path / "reports" / "run"
    with files.staged_folder(final, "report") as staging:
        assert staging.parent == final.parent and staging.name.startswith(".run.staging-")
        assert not final.exists() and list(staging.iterdir()) == []
        files.write_text(staging / "table.csv", "a\n1\n")
    assert sorted(p.name for p in final.parent.iterdir()) == ["run"]
    assert (final / "table.csv").read_text() == "a\n1\n"
    assert (final / files.MARKER).read_text() == "report\n"
    assert files.output_kind(final) == "report"


def test_an_earlier_output_of_the_same_kind_is_replaced_only_when_allowed(tmp_path):
    final = tmp_path / "run"
    with files.staged_folder(final, "report") as staging:
        (staging / "old.txt").write_text("old\n")
    with pytest.raises(FileExistsError, match="not asked"), files.staged_folder(final, "report"):
        pytest.fail("the body must not run")
    with pytest.raises(FileExistsError, match="kind 'report', not 'dataset'"):
        with files.staged_folder(final, "dataset", replace=True):
            pytest.fail("the body must not run")
    with files.staged_folder(final, "report", replace=True) as staging:
        (staging / "new.txt").write_text("new\n")
    assert sorted(p.name for p in final.iterdir()) == [files.MARKER, "new.txt"]
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


def test_a_folder_without_the_marker_is_never_replaced(tmp_path):
    final = tmp_path / "run"
    final.mkdir()
    (final / "thesis.tex").write_text("years of work\n")
    with pytest.raises(FileExistsError, match="no .calib-output marker"):
        with files.staged_folder(final, "report", replace=True):
            pytest.fail("the body must not run")
    assert [p.name for p in final.iterdir()] == ["thesis.tex"]
    assert [p.name for p in tmp_path.iterdir()] == ["run"]
    (tmp_path / "file").write_text("x\n")
    with pytest.raises(FileExistsError), files.staged_folder(tmp_path / "file", "report", True):
        pytest.fail("the body must not run")
    assert (tmp_path / "file").read_text() == "x\n"


def test_a_failed_folder_write_removes_only_its_staging(tmp_path):
    final = tmp_path / "run"
    with files.staged_folder(final, "report") as staging:
        (staging / "old.txt").write_text("old\n")
    with pytest.raises(RuntimeError), files.staged_folder(final, "report", replace=True) as staging:
        (staging / "new.txt").write_text("new\n")
        raise RuntimeError("the notebook failed")
    assert sorted(p.name for p in final.iterdir()) == [files.MARKER, "old.txt"]
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


@pytest.mark.parametrize("writer", ["file", "folder"])
def test_staging_of_a_dead_process_is_removed_on_the_next_write(tmp_path, writer):
    dead = tmp_path / f".out.staging-{dead_pid()}-0badc0de"
    alive = tmp_path / f".out.staging-{os.getppid()}-600dc0de"
    other = tmp_path / f".other.staging-{dead_pid()}-0badc0de"
    for folder in (dead, alive, other):
        folder.mkdir()
        (folder / "partial").write_text("half\n")
    if writer == "file":
        files.write_text(tmp_path / "out", "x\n")
    else:
        with files.staged_folder(tmp_path / "out", "report"):
            pass
    assert not dead.exists()
    assert (alive / "partial").is_file() and (other / "partial").is_file()


@pytest.mark.parametrize(
    ("umask", "file_mode", "folder_mode"), [(0o022, 0o644, 0o755), (0o077, 0o600, 0o700)]
)
def test_files_and_folders_get_the_users_umask(tmp_path, umask, file_mode, folder_mode):
    old = os.umask(umask)
    try:
        path = files.write_text(tmp_path / "new" / "out.txt", "x\n")
        with files.staged_folder(tmp_path / "run", "report") as staging:
            files.write_json(staging / "m.json", {})
            (staging / "sub").mkdir()
    finally:
        os.umask(old)
    assert mode(path) == file_mode and mode(path.parent) == folder_mode
    run = tmp_path / "run"
    assert mode(run) == folder_mode and mode(run / "sub") == folder_mode
    assert mode(run / "m.json") == file_mode and mode(run / files.MARKER) == file_mode


def test_check_apart_sees_through_symbolic_and_hard_links(tmp_path):
    source = tmp_path / "in.csv"
    source.write_text("q1\n")
    (tmp_path / "soft").symlink_to(source)
    os.link(source, tmp_path / "hard")
    for out in ("soft", "hard"):
        with pytest.raises(UsageError, match="is the input"):
            files.check_apart(tmp_path / out, [source])
    files.check_apart(tmp_path / "absent", [source])


def test_a_file_output_never_replaces_a_folder_or_a_foreign_file(tmp_path):
    mine = tmp_path / "mine.csv"
    mine.write_text("my own\n")
    for path in (tmp_path, mine):
        with pytest.raises(UsageError, match="not replaced|never replaces a folder"):
            files.check_file_output(path, "a test output", lambda p: False)
    files.check_file_output(mine, "a test output", lambda p: True)


def test_writes_outside_the_declared_outputs_are_refused(tmp_path):
    out = tmp_path / "out"
    with files.declared_outputs([out]):
        files.write_text(out / "a.txt", "inside\n")
        with files.staged_folder(out / "f", "report") as tmp:
            files.write_text(tmp / "b.txt", "inside a staging folder\n")
        for write in (
            lambda: files.write_text(tmp_path / "c.txt", "outside\n"),
            lambda: files.staged_folder(tmp_path / "g", "report").__enter__(),
        ):
            with pytest.raises(RuntimeError, match="not at or below an output"):
                write()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    assert (out / "f" / "b.txt").is_file()
    files.write_text(tmp_path / "c.txt", "no outputs declared: no limit\n")
