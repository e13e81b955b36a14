"""The path arguments of every ``calib`` command, made absolute before the command runs.

The notebooks run in notebooks/, not in the caller's working directory, so every path a
user gives is taken against the caller's working directory once, here, before a handler
(and so any notebook) sees it (issue 30: a relative ``--model`` reached notebook 05).
``PATHS``: per command (``calib iso9283 plan``: "iso9283 plan"), the arguments (their
dest) that name a file or folder; ``ROBOTS``: those that name a built-in robot or a robot
YAML (only an existing file is a path); ``--glob`` patterns are taken against the directory too.
tests/workbook/test_relative_paths.py checks that every other text argument is listed in
``NOT_PATHS``. In a working directory that was deleted the paths stay as given (``main``
says in one line why a relative path means nothing there).
"""

from __future__ import annotations

import os

PATHS = {
    "run": ("dataset", "out", "model"),
    "report": ("dataset", "out", "model", "robot"),
    "batch": ("datasets", "glob", "out", "model"),
    "fit": ("dataset", "out", "exports"),
    "register": ("model", "dataset", "out"),
    "predict": ("model", "joints", "out"),
    "compensate": ("model", "targets", "program", "out", "seed_joints"),
    "sync": ("dataset", "out"),
    "check": ("dataset",),
    "simulate": ("out",),
    "plan": ("robot", "out", "model"),
    "simulate-fleet": ("out",),
    "iso9283 plan": ("robot", "out"),
    "iso9283 evaluate": ("dataset", "model", "out"),
}
ROBOTS = ("robot",)  # a built-in robot's name or a robot YAML
#: the text arguments that are no path: names, addresses, region and scenario specs
NOT_PATHS = {
    "run": ("pose_scenario",),
    "report": ("pose_scenario",),
    "batch": ("pose_scenario", "scheduler"),
    "simulate": ("name", "robot"),
    "plan": ("region",),
    "iso9283 plan": ("region",),
}


def declare(subparsers) -> None:
    """Each command's parser of ``subparsers`` gets its PATHS as the default ``paths``."""
    for name, parser in subparsers.choices.items():
        steps = [a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction"]
        for action in steps:
            for step, sub in action.choices.items():
                sub.set_defaults(paths=PATHS[f"{name} {step}"])
        if not steps:
            parser.set_defaults(paths=PATHS[name])


def _absolute(value: str, cwd: str) -> str:
    return os.path.join(cwd, os.path.expanduser(value))


def _absolute_robot(value: str, cwd: str) -> str:
    """A robot file's path made absolute; a built-in name, or a name that is neither (its
    error names what the user gave), as given."""
    from calib_lib.robot.robots import BUILTIN

    path = _absolute(value, cwd)
    return path if value.lower() not in BUILTIN and os.path.exists(path) else value


def make_absolute(args) -> None:
    """The path arguments of the parsed ``args`` (their command's ``paths``) made absolute
    against the working directory, in place; "" and None stay as they are."""
    try:
        cwd = os.getcwd()
    except FileNotFoundError:  # deleted: main's error says why a relative path fails
        return
    for dest in getattr(args, "paths", ()):
        value = getattr(args, dest, None)
        if not value:
            continue
        turn = _absolute_robot if dest in ROBOTS else _absolute
        if isinstance(value, list):
            setattr(args, dest, [turn(v, cwd) for v in value])
        else:
            setattr(args, dest, turn(value, cwd))
