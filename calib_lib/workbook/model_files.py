"""``calib predict`` and ``calib compensate``: a saved model applied to the files of a cell.

Each output file replaces only an earlier output of its kind
(``files.check_file_output``: a positions CSV with the header ``x,y,z``, a
targets CSV with ``q1..q6`` first, a program with its ``.changes.csv``, that
side table by its header) and is never, contains no and lies inside no input
(``check_apart``); every output is checked before anything is written. The compensation
modules are imported by the compensate commands only, so predict starts faster.
"""

from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from calib_lib import io
from calib_lib.calibrate import models
from calib_lib.errors import UsageError
from calib_lib.files import check_apart, check_file_output
from calib_lib.io.csv_streams import INSIDE_COLUMN

INSIDE = INSIDE_COLUMN.encode()


def _is_positions(path: Path) -> bool:
    with open(path, "rb") as lines:
        return lines.readline(64).rstrip(b"\r\n") in (b"x,y,z", b"x,y,z," + INSIDE)


def _is_compensated_targets(path: Path) -> bool:
    with open(path, "rb") as lines:
        return re.match(rb"q1,(q\d+,)*x_cmd,y_cmd,z_cmd,", lines.readline(256)) is not None


def _is_compensated_program(path: Path) -> bool:
    from calib_lib.calibrate import compensation_files

    side = compensation_files.changes_path(path)
    return side.is_file() and compensation_files.is_changes_table(side)


@dataclass(frozen=True)
class Written:
    """An output file, its one-line summary and the warnings for stderr."""

    path: Path
    summary: str
    warnings: tuple[str, ...] = ()

    def summary_line(self) -> str:
        return f"{self.summary} -> {self.path}"


def predict_file(model_file, joints, angle_unit: str, out) -> Written:
    """Tool positions (mm, the model's frame) at the joint angles of the CSV ``joints``
    (``angle_unit`` rad or deg; its time and temperature_c columns feed a model's terms)."""
    check_apart(out, [model_file, joints])
    check_file_output(out, "a positions CSV of calib predict", _is_positions)
    model = models.load(model_file)
    q = io.read_joint_angles(joints, angle_unit, model.robot.n_joints)
    conditions = io.read_joint_conditions(joints)
    xyz = models.predict_at(model, q, **conditions)
    measured = model.domain
    inside = None if measured is None else ~measured.outside(q, **conditions)
    path = io.write_positions(out, xyz, "mm", inside=inside)
    return Written(
        path,
        f"{len(q)} positions (mm, {model.method} model frame)",
        _outside(measured, q, conditions),
    )


def _outside(measured, q, conditions=None, what: str = "rows") -> tuple[str, ...]:
    """The domain's one warning line for these rows (none inside, or without a domain)."""
    line = "" if measured is None else measured.summary(q, **(conditions or {}), what=what)
    return (f"warning: {line}",) if line else ()


def compensate_targets(model_file, targets, frame: str, seed_joints, out) -> Written:
    """Joint targets that bring the model's tool to the CSV ``targets`` (x, y, z mm; rx, ry,
    rz rad) given in ``frame`` (base or tracker), IK branches seeded by ``seed_joints``."""
    from calib_lib.calibrate import compensation, compensation_files

    check_apart(out, [model_file, targets, *filter(None, [seed_joints])])
    check_file_output(out, "a CSV of calib compensate", _is_compensated_targets)
    model = models.load(model_file)
    points, result = compensation_files.compensate_file(model, targets, frame, seed_joints)
    path = compensation_files.write_targets(out, result, points, model.domain)
    counts = ", ".join(f"{n} {status}" for status, n in Counter(result.status).items())
    stuck = [k for k, status in enumerate(result.status) if status == compensation.STUCK]
    if stuck:  # the first one's singularity, and what to do
        counts += (
            f"; target {stuck[0] + 1} is {compensation.explained(result, stuck[0])}: "
            "give --seed-joints "
            "near the joints you mean, or move the target off the singularity"
        )
    solved = result.q[np.isfinite(result.q).all(axis=1)]
    warnings = (*_implausible(model), *_outside(model.domain, solved, what="targets"))
    return Written(path, f"{len(points)} targets: {counts}", warnings)


def _implausible(model) -> tuple[str, ...]:
    """calib fit's warnings of the model's implausible fitted values: a tool offset far from
    the declared one makes every correction about that large."""
    from calib_lib.calibrate import plausibility_findings

    return tuple(plausibility_findings.warning_lines(model))


def compensate_program(model_file, program, frame: str, seed_joints, out) -> Written:
    """The URScript ``program`` with its pose literals compensated, and beside it
    ``<out>.changes.csv``: what changed and why a target was left as written. Its poses
    are in the base frame: ``frame`` must be "base"."""
    from calib_lib.calibrate import compensation_files
    from calib_lib.robot import ik

    inputs = [model_file, program, *filter(None, [seed_joints])]
    side = compensation_files.changes_path(out)
    check_apart(out, inputs)
    check_apart(side, inputs, "--out's side table")
    earlier = "a program written by calib compensate (with its .changes.csv)"
    check_file_output(out, earlier, _is_compensated_program)
    side_kind = "a changes table of calib compensate"
    check_file_output(side, side_kind, compensation_files.is_changes_table)
    model = models.load(model_file)
    if frame != "base":
        raise UsageError("--frame tracker: a URScript program's poses are in the base frame")
    problem = ik.ur_structure_problem(model.robot)
    if problem:
        name = model.robot.name
        raise UsageError(f"--program: URScript runs on UR-type arms; {name!r}: {problem}")
    seed = None if seed_joints is None else compensation_files.read_seed(seed_joints, None)
    text = compensation_files.read_program(program)
    new, table = compensation_files.compensate_program(model, text, program, seed)
    path, side = compensation_files.write_program(out, new, table)
    counts = Counter(table["status"])
    return Written(
        path,
        f"{counts['compensated']} pose literals compensated, {counts['left as written']} "
        f"targets left as written (reasons in {side})",
        _implausible(model),
    )
