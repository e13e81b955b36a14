"""The ``calib`` command: one subcommand per stage of the workbook.

One module per command group (``run``: run, report, batch; ``fit``: fit,
register, predict, compensate; ``sync``: check, sync, simulate, simulate-fleet; ``plan``: plan,
iso9283); a handler reads its arguments, makes one library call and prints
that result's summary line. The run settings' options are generated from
``RunSettings`` (``options``).

Exit status and messages on stderr:

- 2, user input: a DatasetError prints ``error: <file>: <what is wrong>``, a
  UsageError (a bad argument) ``error: <what is wrong>``; argparse's own
  checks print one line too, ``error: <option>: <what is wrong>`` (``Parser``),
  and every numeric option's value is checked as it is parsed
  (``calib_lib.values.Number``: finite, in range, whole where counted);
- 2 too when the system refuses a user's path (a full disk, a read-only or
  protected folder, a name too long, a file where a folder is needed, a
  symbolic-link loop, an I/O error): ``error: <path>: <what>``, and for a
  relative path in a working directory that was deleted, one line saying so;
- 130, Ctrl-C: one line; the output being written is removed, none is left
  half-written;
- 1, any other exception: a defect in calib_lib, one line that says so;
- ``--debug`` prints the full traceback before that line.

Every path argument is made absolute against the caller's working directory before
the command runs (``paths``): the notebooks run in another directory.

Every output goes through ``calib_lib.files`` (staged, then renamed) and is
checked to be apart from the command's inputs (``files.check_apart``). Each
command declares its outputs (``set_defaults(outputs=...)``: the paths, from its
arguments, at or below which it writes); its handler runs inside
``files.declared_outputs`` of them and of the generated code's cache, so a
write anywhere else is a defect, refused. A command that declares none writes
nothing.
"""

from __future__ import annotations

import argparse
import errno
import os
import re
import sys
import traceback

from calib_lib import __version__, config, progress
from calib_lib.errors import DatasetError, UsageError
from calib_lib.files import declared_outputs, name_problem, published_path
from calib_lib.workbook.cli import fit, paths, plan, run, sync
from calib_lib.workbook.cli.options import settings_of as _settings
from calib_lib.workbook.settings import PROTOCOLS

__all__ = ["PROTOCOLS", "_settings", "build_parser", "main"]

INTERNAL_ERROR = "calib: internal error (a defect in calib_lib, please report it)"
INTERRUPTED = "calib: interrupted; the output being written was removed"
NO_CWD = (
    "the working directory no longer exists (deleted?), so a relative path means nothing: "
    "change to an existing folder or give absolute paths"
)
# pathlib's error for a symbolic-link loop before Python 3.13 (since: OSError ELOOP)
_LOOP = re.compile(r"Symlink loop from '(.*)'", re.DOTALL)
# the system refusing to write an output: a problem of the user's output path, not a defect
OUTPUT_ERRNOS = {
    errno.ENOSPC,
    errno.EDQUOT,
    errno.EROFS,
    errno.EACCES,
    errno.EPERM,
    errno.ENAMETOOLONG,
    errno.EEXIST,
    errno.ENOTDIR,
    errno.EISDIR,
}


class Parser(argparse.ArgumentParser):
    """argparse's parser (and its subcommands') whose errors are one line and exit 2:
    ``error: --dwell: expected ...`` for an option's value, else ``error: <prog>: <what>``."""

    def error(self, message: str):
        found = re.fullmatch(r"argument (\S+): (.*)", message, re.DOTALL)
        text = f"{found[1]}: {found[2]}" if found else f"{self.prog}: {message}"
        self.exit(2, f"error: {' '.join(text.split())}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="calib",
        description="Calibrate robot forward kinematics from laser-tracker measurements.",
    )
    parser.add_argument("--version", action="version", version=f"calib {__version__}")
    parser.add_argument("--debug", action="store_true", help="show full tracebacks on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for add in (
        run.add_run,
        run.add_report,
        fit.add_fit,
        fit.add_register,
        fit.add_predict,
        fit.add_compensate,
        sync.add_check,
        sync.add_sync,
        sync.add_simulate,
        plan.add_plan,
        run.add_batch,
        sync.add_simulate_fleet,
        plan.add_iso9283,
    ):
        add(sub)
    paths.declare(sub)
    return parser


def _check_args(args) -> None:
    """UsageError for option values that no dataset can satisfy."""
    if args.command == "batch" and not args.datasets and not args.glob:
        raise UsageError("no datasets: give dataset folders or --glob PATTERN")
    if args.command == "simulate" and args.name is not None and name_problem(args.name):
        raise UsageError(f"--name {args.name!r}: {name_problem(args.name)}")
    if args.command == "fit" and args.exports and args.method not in ("geometric", "hybrid"):
        raise UsageError("--exports: only geometric and hybrid models have parameters")


def _one_line(err: BaseException) -> str:
    """The exception's message on one line; a failed notebook cell's own error only."""
    if hasattr(err, "ename") and hasattr(err, "evalue"):  # papermill's PapermillExecutionError
        return f"in a notebook cell: {err.ename}: {' '.join(str(err.evalue).split())}"
    return " ".join(str(err).split())


def _cwd_is_gone() -> bool:
    try:
        os.getcwd()
    except FileNotFoundError:
        return True
    return False


def _refused_write(err: BaseException) -> str:
    """``<path>: <what>`` when the system refused a user's path (to write an output, to
    follow its links, to read it), else ""."""
    loop = _LOOP.fullmatch(str(err)) if type(err) is RuntimeError else None
    if loop:
        return f"{published_path(loop[1])}: a symbolic-link loop"
    if isinstance(err, OSError):
        number, what, path = err.errno, err.strerror or _one_line(err), err.filename
        if number is None and not path:  # raised by calib_lib.files with its own message
            return _one_line(err)
        if number == errno.ENOENT and not os.path.isabs(path or "") and _cwd_is_gone():
            return f"{published_path(path)}: {NO_CWD}" if path else NO_CWD
    else:  # an OSError in a notebook cell: papermill's ename and evalue
        found = re.match(r"\[Errno (\d+)\] ([^:]+)(?:: '(.*)')?", str(getattr(err, "evalue", "")))
        if getattr(err, "ename", None) is None or found is None:
            return ""
        number, what, path = int(found[1]), found[2], found[3]
        if number not in OUTPUT_ERRNOS:
            return ""
    return f"{published_path(path)}: {what}" if path else what


def _interrupted(err: BaseException) -> bool:
    """Ctrl-C, in this process or in a notebook's kernel."""
    return isinstance(err, KeyboardInterrupt) or getattr(err, "ename", "") == "KeyboardInterrupt"


def main(argv: list[str] | None = None) -> int:
    """Run one ``calib`` command; returns the exit status (0, 2 bad input, 130 Ctrl-C, 1 defect)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    paths.make_absolute(args)  # against the caller's directory: notebooks run elsewhere
    try:
        _check_args(args)
        declared = getattr(args, "outputs", lambda args: [])(args)
        options = {v: f"--{k.replace('_', '-')}" for k, v in vars(args).items() if v in declared}
        with (
            declared_outputs([*declared, config.CACHE_DIR], options),  # the cache: generated code
            progress.on_console(),
        ):
            args.func(args)
    except (DatasetError, UsageError) as err:
        if args.debug:
            traceback.print_exc()
        print(f"error: {_one_line(err)}", file=sys.stderr)
        return 2
    except BaseException as err:
        if isinstance(err, SystemExit):
            raise
        if args.debug:
            traceback.print_exc()
        if _interrupted(err):
            import logging
            import warnings

            # the interrupted kernel's pending tasks, reported at exit, are not news; nor is
            # its start, interrupted before it ran, when its frames are released
            logging.getLogger("asyncio").setLevel(logging.CRITICAL)
            warnings.filterwarnings("ignore", "coroutine .* was never awaited", RuntimeWarning)
            print(INTERRUPTED, file=sys.stderr)
            return 130
        refused = _refused_write(err)
        if refused:  # a path of the user's that the system refuses (full, read-only, too long)
            print(f"error: {refused}", file=sys.stderr)
            return 2
        hint = "" if args.debug else "; run with --debug for the traceback"
        print(f"{INTERNAL_ERROR}: {type(err).__name__}: {_one_line(err)}{hint}", file=sys.stderr)
        return 1
    return 0
