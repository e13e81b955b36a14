"""The ``calib`` command: one subcommand per stage of the workbook.

User-input problems (DatasetError, and ValueError from argument checks) print
one line ``error: <file>: <what is wrong>`` to stderr and exit with status 2;
``--debug`` shows the full traceback instead.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from calib_lib import __version__
from calib_lib.errors import DatasetError


def _report(args) -> None:
    from calib_lib import pipeline

    out = pipeline.run_kinematics_report(args.robot, Path(args.out))
    print(f"report written to {out}")


def _add_report(sub) -> None:
    p = sub.add_parser("report", help="run the report notebooks with papermill")
    p.add_argument("--robot", default="ur5-paper", help="robot for the derivation notebook")
    p.add_argument("--out", default="reports", help="output folder (default: reports)")
    p.set_defaults(func=_report)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="calib",
        description="Calibrate robot forward kinematics from laser-tracker measurements.",
    )
    parser.add_argument("--version", action="version", version=f"calib {__version__}")
    parser.add_argument("--debug", action="store_true", help="show full tracebacks on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for add in (_add_report,):
        add(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        args.func(args)
    except (DatasetError, ValueError, FileNotFoundError) as err:
        if args.debug:
            raise
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
