"""The one safe writer: every output is written under a staging name, then renamed.

Rules (issue 13, never destroy a user's data):

- a failed write leaves no output, and an earlier file or folder at the
  target stays as it was;
- a staging folder is named ``.<name>.staging-<pid>-<hex>``, beside the
  target ``<name>``; those of killed runs (their pid no longer alive) are
  removed on the next write of the same target;
- file contents are fsynced before the rename, and the folder after it;
- files and folders get the user's umask (0644 / 0755 with umask 022);
- a file target is replaced only by a file (the caller named it); a folder
  is never replaced, except by ``staged_folder(final, kind, replace=True)``
  when it carries the marker ``.calib-output`` naming the same ``kind``: an
  earlier output of that kind, written by this module.

The marker ``.calib-output`` is a one-line text file (the kind, e.g.
``report``) that ``staged_folder`` writes into every folder it publishes.
Remove a folder's marker to protect it from being replaced.

Checks for the callers: ``name_problem`` (a name read from a file, e.g. a
dataset's or a robot's, must be one path component), ``check_apart`` (an
output is never, contains no and lies inside no input), ``check_file_output`` (a
file output replaces only an earlier output of its kind) and
``check_folder_output`` (the same for a folder, before ``staged_folder``), so
that a command refuses before it writes anything; ``resolved`` (a user's
path made absolute, its links followed, or one line naming it); ``published_path``
names a staging path as the user will see it, for error messages.

``declared_outputs(paths)``: within it, ``atomic_target`` and ``staged_folder``
write only at or below those paths (a staging path counts as the path it is
published as); anything else is a defect (RuntimeError). The ``calib`` command
runs every handler inside the outputs it declares.
"""

from __future__ import annotations

import errno
import json
import os
import re
import secrets
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from pathlib import Path

from calib_lib.errors import DatasetError, UsageError

MARKER = ".calib-output"
MAX_NAME_BYTES = 128  # a name's staging and truth names stay below the 255 bytes of a file name
_STAGING = re.compile(r"\.(.+)\.staging-\d+-[0-9a-f]+")


_DECLARED: ContextVar[tuple[Path, ...] | None] = ContextVar("declared_outputs", default=None)


@contextmanager
def declared_outputs(paths, options=None) -> Iterator[None]:
    """Within: every write of this module goes at or below one of ``paths`` (resolved by
    ``resolved``: a path that cannot be, e.g. a symbolic-link loop, is one line naming it
    and its option from ``options``, a dict path -> option name)."""
    options = options or {}
    token = _DECLARED.set(tuple(resolved(path, options.get(path)) for path in paths))
    try:
        yield
    finally:
        _DECLARED.reset(token)


def _check_declared(path: Path) -> None:
    """RuntimeError when outputs are declared and ``path`` (as published) is none of them."""
    declared = _DECLARED.get()
    if declared is None:
        return
    target = published_path(Path(path).resolve())
    if not any(target.is_relative_to(d) for d in declared):
        raise RuntimeError(f"{target}: not at or below an output this command declared")


def name_problem(name) -> str:
    """Why ``name`` cannot be one file or folder name of an output; "" when it can.

    A name is text, not empty, at most ``MAX_NAME_BYTES`` bytes in UTF-8, holds
    no ``/``, ``\\``, NUL or other control character and does not start with
    ``.`` (hidden, ``.`` or ``..``).
    """
    if not isinstance(name, str):
        return f"expected text, got {type(name).__name__}"
    if not name:
        return "is empty"
    if "/" in name or "\\" in name:
        return "contains '/' or '\\'; it names one folder, not a path"
    if not name.isprintable():
        return "contains a control character (NUL, newline, ...)"
    if name.startswith("."):
        return "starts with '.' (hidden, '.' or '..')"
    size = len(name.encode("utf-8", "surrogatepass"))
    if size > MAX_NAME_BYTES:
        return f"is {size} bytes long; at most {MAX_NAME_BYTES} are allowed"
    return ""


def check_apart(out: str | Path, inputs, option: str = "--out", what: str = "the input") -> None:
    """UsageError when the output ``out`` is, contains or lies inside one of ``inputs``.

    Paths are compared after resolving symbolic links, and an existing output by
    inode too, so neither a symbolic nor a hard link hides an input. ``option``
    names the output in the message (``--out``, ``--exports``), ``what`` the
    paths it must keep apart from.
    """
    target = resolved(out, option)
    for item in inputs:
        source = resolved(item)
        if target == source or _same_file(target, source):
            relation = "is"
        elif target.is_relative_to(source):
            relation = "lies inside"
        elif source.is_relative_to(target):
            relation = "contains"
        else:
            continue
        raise UsageError(
            f"{option} {out}: {relation} {what} {item}; an output never goes into or "
            "over an input or another output: choose a path apart from them"
        )


def resolved(path: str | Path, option: str | None = None) -> Path:
    """``path`` absolute, its symbolic links followed; when the system cannot (a link loop,
    a relative path in a working directory that was deleted, a name too long, no permission)
    a UsageError ``<option> <path>: <why>``, or without an option a DatasetError naming it."""
    try:
        return Path(path).resolve()
    except RuntimeError:  # Python < 3.13: pathlib's own error for a loop
        why = "a symbolic-link loop"
    except OSError as err:
        if err.errno == errno.ELOOP:
            why = "a symbolic-link loop"
        elif err.filename is None and not Path(path).is_absolute():
            why = "a relative path, and the working directory no longer exists"
        else:
            why = err.strerror or str(err)
    if option is None:
        raise DatasetError(path, why)
    raise UsageError(f"{option} {path}: {why}")


def _same_file(a: Path, b: Path) -> bool:
    """Whether the existing paths ``a`` and ``b`` are one file (device and inode)."""
    try:
        return os.path.samefile(a, b)
    except OSError:  # either absent or unreadable: not the same existing file
        return False


def check_file_output(path: str | Path, kind: str, is_earlier) -> None:
    """UsageError when a folder is at ``path``, or the file ``path`` exists and
    ``is_earlier(path)`` says it is not an earlier output of this ``kind`` (e.g. "a model
    file of calib fit")."""
    path = Path(path)
    if path.is_dir():
        raise UsageError(f"--out {path}: is a folder; a file output never replaces a folder")
    if path.is_file() and not is_earlier(path):
        raise UsageError(
            f"--out {path}: exists and is not {kind}; it is not replaced: "
            "move it away or choose another name"
        )


def check_folder_output(final: str | Path, kind: str) -> None:
    """FileExistsError when ``final`` exists and is not a folder output of ``kind`` (what
    ``staged_folder(final, kind, replace=True)`` refuses), for a command to check all its
    outputs before it writes any."""
    _check_replaceable(Path(final), kind, replace=True)


def published_path(path: str | Path) -> Path:
    """``path`` with each staging folder ``.<name>.staging-<pid>-<hex>`` named ``<name>``.

    The file ``<name>`` inside the staging folder of ``atomic_target`` is ``<name>``.
    """
    parts, staged = [], None
    for part in Path(path).parts:
        if part == staged:
            staged = None
            continue
        match = _STAGING.fullmatch(part)
        staged = match[1] if match else None
        parts.append(staged or part)
    return Path(*parts)


@contextmanager
def _named(path: Path) -> Iterator[None]:
    """An OSError that names no file (a failed write, a full disk) is raised naming ``path``."""
    try:
        yield
    except OSError as err:
        if err.filename is None and err.errno is not None:
            raise OSError(err.errno, err.strerror, str(path)) from err
        raise


def _make_parent(path: Path) -> None:
    """Create the folder of ``path``; NotADirectoryError naming it when a file is there."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise NotADirectoryError(
            errno.ENOTDIR, "is a file, not a directory for the output", str(path.parent)
        ) from None


def _staging_name(final: Path) -> Path:
    """A fresh staging path beside ``final`` (not created)."""
    return final.with_name(f".{final.name}.staging-{os.getpid()}-{secrets.token_hex(4)}")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # a process of another user
        return True
    return True


def remove_stale_staging(final: str | Path) -> list[Path]:
    """Remove the staging folders of ``final`` left by dead processes; returns them."""
    final = Path(final)
    pattern = re.compile(rf"\.{re.escape(final.name)}\.staging-(\d+)-[0-9a-f]+")
    removed = []
    if not final.parent.is_dir():
        return removed
    for entry in final.parent.iterdir():
        match = pattern.fullmatch(entry.name)
        if match is None or not entry.is_dir() or entry.is_symlink():
            continue
        if not _alive(int(match.group(1))):
            shutil.rmtree(entry)
            removed.append(entry)
    return removed


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_tree(path: Path) -> None:
    """fsync a file, or every file and folder under a folder."""
    if not path.is_dir():
        _fsync(path)
        return
    for folder, _, names in os.walk(path):
        for name in names:
            _fsync(Path(folder) / name)
        _fsync(Path(folder))


@contextmanager
def atomic_target(path: str | Path) -> Iterator[Path]:
    """A path named like ``path`` in a staging folder beside it, renamed to ``path`` on success.

    The caller creates a file or a folder (a ROS 2 bag, which takes its
    folder's name) at the yielded path. An existing file at ``path`` is
    replaced by a file; an existing folder is never replaced, nor a file by
    a folder (FileExistsError; checked before the caller writes anything).
    """
    path = Path(path)
    _check_declared(path)
    _make_parent(path)
    remove_stale_staging(path)
    if path.is_dir():
        raise FileExistsError(f"{path}: a folder exists there; it is never replaced")
    staging = _staging_name(path)
    staging.mkdir()
    try:
        with _named(path):
            tmp = staging / path.name
            yield tmp
            if path.is_dir() or (tmp.is_dir() and os.path.lexists(path)):
                raise FileExistsError(f"{path}: exists; a folder never replaces or is replaced")
            _fsync_tree(tmp)
            os.replace(tmp, path)
            _fsync(path.parent)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write bytes atomically (see ``atomic_target``); returns the path."""
    with atomic_target(path) as tmp, open(tmp, "xb") as out:
        out.write(data)
    return Path(path)


def write_text(path: str | Path, text: str) -> Path:
    """Write UTF-8 text atomically (newlines as given); returns the path."""
    return write_bytes(path, text.encode("utf-8"))


def write_json(path: str | Path, value, indent: int = 2, sort_keys: bool = True) -> Path:
    """Write ``json.dumps(value, indent, sort_keys)`` and a newline atomically; returns the path."""
    return write_text(path, json.dumps(value, indent=indent, sort_keys=sort_keys) + "\n")


def output_kind(folder: str | Path) -> str | None:
    """The kind named by a folder's ``.calib-output`` marker, or None without one."""
    marker = Path(folder) / MARKER
    if Path(folder).is_symlink() or not marker.is_file():
        return None
    return marker.read_text(encoding="utf-8").strip()


def _check_replaceable(final: Path, kind: str, replace: bool) -> None:
    """FileExistsError unless ``final`` is absent, or replaceable as an output of ``kind``."""
    if not os.path.lexists(final):
        return
    if not replace:
        raise FileExistsError(f"{final}: exists; not replaced (replacing was not asked for)")
    found = output_kind(final) if final.is_dir() else None
    if found != kind:
        what = (
            f"is not an output of calib (no {MARKER} marker)"
            if found is None
            else f"is a calib output of kind {found!r}, not {kind!r}"
        )
        raise FileExistsError(
            f"{final}: exists and {what}; it is not replaced: move it away or choose another output"
        )


@contextmanager
def staged_folder(final: str | Path, kind: str, replace: bool = False) -> Iterator[Path]:
    """A fresh, empty staging folder beside ``final``, published as ``final`` on success.

    Args:
        final: the folder to publish.
        kind: the output's kind (e.g. "report", "simulated-dataset"), written
            into the marker ``.calib-output`` of the published folder.
        replace: allow replacing an existing ``final`` that carries a marker
            of the same kind; anything else at ``final`` raises
            FileExistsError (checked on entry, before any work, and again
            before publishing).

    On failure only the staging folder is removed. On success an earlier
    output is moved to a staging name, the new folder renamed into place,
    then the earlier one removed.
    """
    final = Path(final)
    if not kind or "\n" in kind:
        raise ValueError(f"kind: expected a one-line name, got {kind!r}")
    _check_declared(final)
    _make_parent(final)
    remove_stale_staging(final)
    _check_replaceable(final, kind, replace)
    staging = _staging_name(final)
    staging.mkdir()
    retired = None
    try:
        with _named(final):
            yield staging
            write_text(staging / MARKER, kind + "\n")
            _fsync_tree(staging)
        _check_replaceable(final, kind, replace)
        if os.path.lexists(final):
            retired = _staging_name(final)
            final.rename(retired)
        try:
            staging.rename(final)
        except BaseException:
            if retired is not None:
                retired.rename(final)
                retired = None
            raise
        _fsync(final.parent)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
        if retired is not None:
            shutil.rmtree(retired, ignore_errors=True)
