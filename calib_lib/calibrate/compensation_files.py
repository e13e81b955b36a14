"""Compensation of files: a targets CSV and a URScript program (``calib compensate``).

Targets CSV: columns ``x,y,z`` in mm and optionally ``rx,ry,rz`` (a UR rotation
vector in rad), in the robot base frame as the model defines it or in the
tracker frame; other columns are ignored. The output has one row per target
in the same order (``target_columns``: the joints q1..qn of the model's arm first).

A program's compensable pose literals (``calib_lib.calibrate.urscript``) are
compensated in the base frame and rewritten when their status is ``ok``; the
side table lists every target, rewritten or left as written, with the reason.
URScript is a UR controller's language: a program needs a UR-type arm.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from calib_lib.calibrate import urscript, urscript_syntax
from calib_lib.calibrate.compensation import (
    OK,
    TOOL_DOWN,
    CompensationResult,
    compensate_targets,
    explained,
    target_problems,
    to_base_frame,
)
from calib_lib.errors import DatasetError
from calib_lib.files import write_text
from calib_lib.io.csv_streams import (
    INSIDE_COLUMN,
    XYZ,
    columns_array,
    frame_text,
    locators,
    read_joint_angles,
)
from calib_lib.io.table import check_units, read_table, require_columns
from calib_lib.io.validate import check_lengths
from calib_lib.robot.workspace import HOME_Q

if TYPE_CHECKING:
    import pandas as pd

ROTATION = ["rx", "ry", "rz"]
#: the output CSV's columns after the joints q1..qn (``target_columns``)
RESULT_COLUMNS = [
    "x_cmd",
    "y_cmd",
    "z_cmd",
    *ROTATION,
    "residual_mm",
    "orientation_residual_mrad",
    "correction_mm",
    "status",
    "sigma_min",
    "singular_joints",
]
CHANGE_COLUMNS = [
    "line",
    "target",
    "old",
    "new",
    "residual_mm",
    "correction_mm",
    "status",
    "reason",
]
TCP_TOL = 1e-6  # m and rad: a program's set_tcp must be the model's tool point to this
#: targets of one file (rows of a CSV, pose literals of a program); about 20 s of work on
#: the 2-core benchmark machine (benchmarks/bench_compensation_inputs.py)
MAX_TARGETS = 100_000


def _check_count(path, n: int, what: str) -> None:
    """DatasetError for more than MAX_TARGETS targets in one file."""
    if n > MAX_TARGETS:
        raise DatasetError(
            path, f"{n} {what}, more than the limit of {MAX_TARGETS} per file; split it"
        )


def read_targets(path) -> tuple[np.ndarray, np.ndarray | None]:
    """Target positions (N, 3) m and rotation vectors (N, 3) rad or None, from a CSV."""
    table = read_table(Path(path), delimiter=",")
    _check_count(table.path, len(table.lines), "targets")
    require_columns(table, XYZ)
    check_units(table, XYZ, "mm", "length_unit")
    given = [c for c in ROTATION if c in table.columns]
    if given and len(given) != 3:
        raise DatasetError(table.path, f"columns {given}: give all of rx, ry, rz or none")
    check_units(table, given, "rad", "angle_unit")
    positions = check_lengths(table.path, columns_array(table, XYZ), "mm", locators(table, XYZ)[1])
    vectors = columns_array(table, ROTATION) if given else None
    problems = target_problems(
        positions, np.broadcast_to(TOOL_DOWN, positions.shape) if vectors is None else vectors
    )
    if problems.any():
        k = int(np.flatnonzero(problems)[0])
        raise DatasetError(table.path, f"line {table.lines[k]}: {problems[k]}")
    return positions, vectors


def target_columns(n_joints: int) -> list[str]:
    """The output CSV's columns for an arm of n joints: q1..qn, then ``RESULT_COLUMNS``."""
    return [*(f"q{i}" for i in range(1, n_joints + 1)), *RESULT_COLUMNS]


def read_seed(path, rows: int | None, n_joints: int = 6) -> np.ndarray:
    """Seed joints (n,) rad of a CSV q1..qn of one row, or (rows, n) of one row per target."""
    seed = read_joint_angles(path, "rad", n_joints)
    if len(seed) == 1:
        return seed[0]
    if rows is None or len(seed) != rows:
        wanted = "one row" if rows is None else f"one row or one per target ({rows})"
        raise DatasetError(path, f"{len(seed)} rows of seed joints; give {wanted}")
    return seed


def compensate_file(
    model, path, frame: str = "base", seed_path=None, progress: bool = True
) -> tuple[np.ndarray, CompensationResult]:
    """(targets (N, 3) m in the base frame, ``compensate_targets``) of a targets CSV.

    ``frame`` is that of the file: "base" or "tracker" (positions and rotations);
    ``progress``: a progress bar on stderr for more than ``compensation.CHUNK`` targets.
    """
    positions, rotation_vectors = read_targets(path)
    if frame == "tracker":
        positions, rotation_vectors = to_base_frame(model, positions, rotation_vectors)
    joints = model.robot.n_joints
    seed = None if seed_path is None else read_seed(seed_path, len(positions), joints)
    result = compensate_targets(model, positions, rotation_vectors, seed, progress=progress)
    return positions, result


def write_targets(out, result: CompensationResult, targets_base: np.ndarray, measured=None) -> Path:
    """Write the output CSV (``target_columns``): mm and rad, empty cells where NaN; with the
    model's Domain ``measured``, a last column ``inside_measured_range`` (1 or 0: the joint
    target lies within the measured joint ranges; empty where there is none)."""
    values = np.column_stack(
        [
            result.q,
            result.positions * 1e3,
            result.rotation_vectors,
            result.residual_m * 1e3,
            result.orientation_residual_rad * 1e3,
            np.linalg.norm(result.positions - targets_base, axis=1) * 1e3,
        ]
    )
    columns = dict(zip(target_columns(result.q.shape[1])[:-3], values.T, strict=True))
    columns |= {
        "status": result.status,
        "sigma_min": result.sigma_min,
        "singular_joints": result.singular_joints,
    }
    if measured is not None:
        solved = np.isfinite(result.q).all(axis=1)
        inside = ~measured.outside(np.where(solved[:, None], result.q, 0.0))
        columns[INSIDE_COLUMN] = np.where(solved, inside.astype(int).astype(str), "")
    return write_text(out, frame_text(columns))


def _check_tcps(path, found: urscript.ProgramTargets, tool) -> None:
    """DatasetError for a set_tcp that is not the model's tool point without rotation."""
    expected = np.array([*tool, 0.0, 0.0, 0.0])
    for line, call, values in found.tcps:
        if values is None or np.max(np.abs(values - expected)) > TCP_TOL:
            mm = ", ".join(f"{v * 1e3:g}" for v in tool)
            raise DatasetError(
                path,
                f"line {line}: {call}: the compensation holds for the model's tool point "
                f"({mm} mm, no rotation) only",
            )


def compensate_program(
    model, text: str, path=None, q_seed=None, progress: bool = True
) -> tuple[str, pd.DataFrame]:
    """(rewritten program, side table ``CHANGE_COLUMNS``) of a URScript program's text.

    A target's seed is its get_inverse_kin qnear, else ``q_seed`` (6,) rad; all the
    literals are solved in one vectorised call (``progress`` as in ``compensate_file``).
    """
    import pandas as pd  # the side table of a program only

    found = urscript.find_targets(text, path)
    _check_tcps(path, found, model.robot.tool)
    targets = found.targets
    reasons = [t.reason for t in targets]
    chosen = [k for k, reason in enumerate(reasons) if not reason]
    values = np.array([targets[k].literal.values for k in chosen]).reshape(-1, 6)
    problems = target_problems(values[:, :3], values[:, 3:]) if chosen else []
    for k, problem in zip(chosen, problems, strict=True):
        reasons[k] = problem
    kept = [not problem for problem in problems]
    chosen, values = [k for k, keep in zip(chosen, kept, strict=True) if keep], values[kept]
    _check_count(path, len(chosen), "pose literals")
    table = {
        "line": [t.line for t in targets],
        "target": [t.context for t in targets],
        "old": [t.text for t in targets],
        "new": [""] * len(targets),
        "residual_mm": np.full(len(targets), np.nan),
        "correction_mm": np.full(len(targets), np.nan),
        "status": ["left as written"] * len(targets),
        "reason": reasons,
    }
    changes = []
    if chosen:
        seed = HOME_Q if q_seed is None else np.asarray(q_seed, dtype=float)
        own = [targets[k].seed for k in chosen]  # get_inverse_kin's qnear, or None
        if any(s is not None for s in own):
            seed = np.array([seed if s is None else s for s in own])
        positions, vectors = values[:, :3].copy(), values[:, 3:].copy()  # as a CSV's columns
        result = compensate_targets(model, positions, vectors, seed, progress=progress)
        changes = _changes(table, [targets[k].literal for k in chosen], chosen, values, result)
    return urscript.splice(text, changes), pd.DataFrame(table, columns=CHANGE_COLUMNS)


def _changes(table: dict, literals, rows: list[int], values, result) -> list:
    """Fill the side table's ``rows``, those of the solved ``literals`` (``values`` (N, 6),
    ``result`` of ``compensate_targets``); (literal, new text) of each one rewritten."""
    ok = result.status == OK
    statuses = result.status.tolist()
    done = [k for k, status in zip(rows, statuses, strict=True) if status == OK]
    rewritten = [
        literal for literal, status in zip(literals, statuses, strict=True) if status == OK
    ]
    texts = urscript.rewritten_literals(
        rewritten, np.hstack([result.positions[ok], result.rotation_vectors[ok]])
    )
    table["residual_mm"][rows] = result.residual_m * 1e3
    table["correction_mm"][done] = (
        np.linalg.norm(result.positions[ok] - values[ok, :3], axis=1) * 1e3
    )
    new, status, reason = table["new"], table["status"], table["reason"]
    for k, text in zip(done, texts, strict=True):
        new[k], status[k] = text, "compensated"
    for i, (k, why) in enumerate(zip(rows, statuses, strict=True)):
        if why != OK:
            reason[k] = explained(result, i)
    return list(zip(rewritten, texts, strict=True))


def read_program(path) -> str:
    """A URScript program's text, exactly as stored (UTF-8, any line ends)."""
    path = Path(path)
    if not path.is_file():
        raise DatasetError(path, "program file not found" if not path.exists() else "not a file")
    urscript_syntax.check_size(path, path.stat().st_size)
    try:
        return path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as err:
        raise DatasetError(path, f"not a UTF-8 text file (byte {err.start})") from None


def changes_path(out) -> Path:
    """The side table ``<out>.changes.csv`` of the compensated program ``out``."""
    return Path(f"{Path(out)}.changes.csv")


def is_changes_table(path) -> bool:
    """Whether the file ``path`` starts with the header of a side table (``CHANGE_COLUMNS``)."""
    with open(path, "rb") as lines:
        return lines.readline(256).rstrip(b"\r\n") == ",".join(CHANGE_COLUMNS).encode()


def write_program(out, text: str, table: pd.DataFrame) -> tuple[Path, Path]:
    """Write the program and its side table ``changes_path(out)``; returns both paths."""
    out = Path(out)
    side = changes_path(out)
    write_text(side, table.to_csv(index=False, lineterminator="\n"))
    return write_text(out, text), side
