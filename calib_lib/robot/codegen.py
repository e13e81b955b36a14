"""Vectorised NumPy functions generated from SymPy expressions.

``compile_function`` turns expressions into the source of a Python function
whose inputs are arrays: common subexpressions are shared (``sympy.cse``),
every operation is an elementwise NumPy call over the samples, and evaluating
the result never calls SymPy. Generated sources are cached in memory and on
disk (``config.CACHE_DIR``/codegen), so each robot structure is generated once.

The cache key is the function name, the caller's structure key and the
``fingerprint`` of everything that determines the generated source: the
package and SymPy versions and the source code of the derivation and of the
code generation (``DERIVATION_SOURCES``). Any edit of those files, or another
SymPy, gives new keys, so a changed derivation never serves old functions.

Trust (the disk cache holds code that is executed): a cached source is read
only when nobody but the current user can have written it. The cache folder,
its ``codegen/`` folder and the file must each be owned by the current user
(effective uid), be no symbolic link and not be writable by group or others
(``st_mode & 0o022 == 0``); the file must be a regular file. The checks are
made on the opened descriptors that are then read (the folder opened with
``O_NOFOLLOW``, the file opened relative to it), so nothing can be swapped in
between check and read. Whoever could replace a file in such a folder can
already write as this user, so a digest kept elsewhere would add no proof;
none is kept. The folders are created with mode 0o700 and the files written
with mode 0o600 (``calib_lib.files.atomic_target``). A cache folder that fails
a check (a shared folder, a group-writable one, one owned by someone else) is
not used at all: one line on stderr names it and the reason, once per process,
and the functions are generated in memory, nothing is read from or written to
it. A file that fails a check inside a trusted folder is not executed and is
replaced by the generated source.
"""

from __future__ import annotations

import hashlib
import os
import stat
import sys
from collections.abc import Callable, Iterable, Sequence
from functools import lru_cache
from importlib.metadata import version
from pathlib import Path

import numpy as np

from calib_lib import __version__, config
from calib_lib.files import atomic_target

#: modules whose source determines the generated functions: the SymPy derivation,
#: the expressions built from it (kinematics) and this code generator
DERIVATION_SOURCES = tuple(
    Path(__file__).with_name(name)
    for name in (
        "structure.py",
        "symbolic.py",
        "chain_exprs.py",
        "kinematics.py",
        "codegen_source.py",
        "codegen.py",
    )
)
_MEMORY: dict[str, Callable] = {}
_WARNED: set[str] = set()  # the untrusted cache folders and files already named
_DIR_FLAGS = os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW


class Untrusted(Exception):
    """A cache path that others could have written: ``str(err)`` says which and why."""


def _namespace() -> dict:
    names = ("sin", "cos", "sqrt", "arctan2", "exp", "log", "tan", "arcsin", "arccos")
    return {"asarray": np.asarray, **{n: getattr(np, n) for n in names}, "pi": np.pi}


def fingerprint(sources: Iterable[Path] = DERIVATION_SOURCES) -> str:
    """Hex SHA-256 of the package and SymPy versions and the given source files."""
    digest = hashlib.sha256(f"calib_lib {__version__}|sympy {version('sympy')}".encode())
    for path in sources:
        digest.update(f"|{Path(path).name}|".encode())
        digest.update(Path(path).read_bytes())
    return digest.hexdigest()


@lru_cache(maxsize=1)
def _current_fingerprint() -> str:
    """``fingerprint()`` of the running code, read once per process."""
    return fingerprint()


def cache_key(name: str, key: str, code_fingerprint: str) -> str:
    """The 24 hex digits naming a generated function's cache entry."""
    return hashlib.sha256(f"{code_fingerprint}|{name}|{key}".encode()).hexdigest()[:24]


def compile_function(
    name: str,
    inputs: Sequence[tuple[str, Sequence[str]]],
    build_exprs: Callable[[], Sequence],
    key: str,
) -> Callable:
    """A NumPy function of the given inputs, from expressions built on demand.

    Args:
        name: function name (appears in tracebacks).
        inputs: (argument name, symbol names) pairs; argument k is an array whose
            last axis holds the values of its symbols in order.
        build_exprs: returns the SymPy expressions in those symbols; called only
            when neither cache holds the function, since building may be slow
            (SymPy is imported only then).
        key: identifies the expressions among those of the same code (a
            structure description); it is hashed with ``fingerprint()``.
    Returns:
        f(*arrays) -> list of arrays, one per expression, broadcast over the
        leading axes of the inputs (constants stay scalars).
    """
    digest = cache_key(name, key, _current_fingerprint())
    if digest in _MEMORY:
        return _MEMORY[digest]
    file_name = f"{name}_{digest}.py"
    folder = _trusted_folder()
    try:
        source = None if folder is None else _read_trusted(folder, file_name)
    finally:
        if folder is not None:
            os.close(folder)
    if source is None:
        from calib_lib.robot.codegen_source import function_source

        source = function_source(name, inputs, build_exprs())
        if folder is not None:
            _store(file_name, source)
    namespace = _namespace()
    path = config.CACHE_DIR / "codegen" / file_name
    exec(compile(source, str(path), "exec"), namespace)  # the workbook's own source (above)
    _MEMORY[digest] = namespace[name]
    return namespace[name]


def _check(fd: int, path: Path, regular: bool = False) -> None:
    """Untrusted unless the opened ``path`` is this user's and writable by nobody else."""
    info = os.fstat(fd)
    if regular and not stat.S_ISREG(info.st_mode):
        raise Untrusted(f"{path}: is not a regular file")
    if info.st_uid != os.geteuid():
        raise Untrusted(f"{path}: is owned by uid {info.st_uid}, not by this user ({os.geteuid()})")
    if info.st_mode & 0o022:
        mode = stat.S_IMODE(info.st_mode)
        raise Untrusted(f"{path}: group or others may write in it (mode {mode:04o})")


def _open_folder(path: Path, parent_fd: int | None = None) -> int:
    """A descriptor of the folder ``path`` (created with mode 0o700 if missing), checked."""
    name = path.name if parent_fd is not None else path
    try:
        os.mkdir(name, 0o700, dir_fd=parent_fd)
    except FileExistsError:
        pass
    if os.path.islink(path):
        raise Untrusted(f"{path}: is a symbolic link")
    fd = os.open(name, _DIR_FLAGS, dir_fd=parent_fd)
    try:
        _check(fd, path)
    except BaseException:
        os.close(fd)
        raise
    return fd


def _trusted_folder() -> int | None:
    """A checked descriptor of ``CACHE_DIR/codegen``; None when it cannot be used.

    None without a word when the folder cannot be created or opened (a
    read-only place: the cost is generating again); None with one line on
    stderr, once per folder and process, when others could write in it.
    """
    cache = Path(config.CACHE_DIR)
    try:
        cache.parent.mkdir(parents=True, exist_ok=True)
        top = _open_folder(cache)
        try:
            return _open_folder(cache / "codegen", top)
        finally:
            os.close(top)
    except Untrusted as err:
        _warn(str(cache), f"generated-code cache not used: {err}; generating in memory")
    except OSError:
        pass
    return None


def _warn(where: str, message: str) -> None:
    """One line on stderr, once per process for each cache folder or file ``where``."""
    if where not in _WARNED:
        _WARNED.add(where)
        print(f"calib: warning: {message}", file=sys.stderr)


def _read_trusted(folder: int, file_name: str) -> str | None:
    """The cached source ``file_name`` in the checked folder, or None (absent or untrusted)."""
    path = config.CACHE_DIR / "codegen" / file_name
    try:
        fd = os.open(file_name, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK, dir_fd=folder)
    except OSError:
        return None  # absent, or a symbolic link (ELOOP): generated and replaced
    try:
        _check(fd, path, regular=True)
        with os.fdopen(fd, "rb", closefd=False) as stream:
            return stream.read().decode("utf-8")
    except (Untrusted, UnicodeDecodeError) as err:
        why = str(err) if isinstance(err, Untrusted) else f"{path}: not UTF-8 text"
        _warn(str(path), f"cached generated code not run: {why}; generated again")
        return None
    except OSError:
        return None
    finally:
        os.close(fd)


def _store(file_name: str, source: str) -> None:
    """Write a generated source into the cache, private to this user (mode 0o600)."""
    try:
        with atomic_target(config.CACHE_DIR / "codegen" / file_name) as tmp:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
            with os.fdopen(fd, "wb") as out:
                out.write(source.encode("utf-8"))
    except OSError:
        pass  # a read-only cache only costs the regeneration next time
