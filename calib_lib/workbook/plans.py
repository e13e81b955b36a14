"""The plans that ``calib plan`` and ``calib iso9283 plan`` write, each as one folder.

``write_plan``: calibration poses that make the model identifiable, as
program.csv (joint angles, rad), program.script (URScript) and plan.json.
``write_iso9283_plan``: the ISO 9283 test cube, P1-P5 and the program of its
cycles, as program.script, commanded.csv and plan.json. The URScript
program.script is written for a UR-type arm only; for another arm the joint
lists (program.csv, commanded.csv) are the program. Each folder is staged
and published by ``calib_lib.files.staged_folder`` (kinds ``plan`` and
``iso9283-plan``: it replaces only an earlier plan of its kind), and never is,
contains or lies inside the robot YAML it reads (``check_apart``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from calib_lib.calibrate import iso9283_plan, line_of_sight, planning
from calib_lib.errors import UsageError
from calib_lib.files import check_apart, staged_folder, write_text
from calib_lib.robot import chain_ik, regions
from calib_lib.robot.iso9283_cube import IsoCube
from calib_lib.robot.robots import BUILTIN, load_robot

PLAN_KIND = "plan"  # the .calib-output marker of write_plan's folder
ISO9283_PLAN_KIND = "iso9283-plan"  # of write_iso9283_plan's


def sight_of(tracker_position, acceptance_deg=None, range_m=None):
    """The LineOfSight of a tracker head at ``tracker_position`` (m, base frame), or None
    without one; an unset acceptance (deg) or range (m) keeps LineOfSight's default."""
    if tracker_position is None:
        return None
    given = {"acceptance_deg": acceptance_deg, "range_m": range_m}
    return line_of_sight.LineOfSight(
        tuple(tracker_position), **{k: v for k, v in given.items() if v is not None}
    )


def _robot(robot: str, tool, out: Path):
    """The robot (built-in name or YAML, checked apart from ``out``) with the tool (m)."""
    if str(robot).lower() not in BUILTIN:
        check_apart(out, [robot])
    loaded = load_robot(robot)
    return loaded if tool is None else loaded.with_tool(tool)


def _region(robot, text: str | None):
    """The region of a ``--region`` text, or the robot's own (``regions.region_for``)."""
    return regions.region_for(robot) if text is None else regions.parse_region(text)


@dataclass(frozen=True)
class WrittenPlan:
    """A plan written by ``write_plan``: chosen of ``candidates`` visible candidates."""

    out: Path
    chosen: planning.Plan
    candidates: int
    orientation: str
    sight_line: str  # what the line-of-sight check rejected; "" without a tracker
    files: tuple[str, ...]

    def summary_line(self) -> str:
        line = (
            f"{len(self.chosen.q)} of {self.candidates} {self.orientation} poses, "
            f"{self.chosen.rank} identifiable parameters, O1 "
            f"{self.chosen.observability['O1']:.4g} -> {self.out}/{', '.join(self.files)}"
        )
        return f"{self.sight_line}\n{line}" if self.sight_line else line


def write_plan(
    out,
    *,
    robot: str,
    tool,
    n: int,
    candidates: int,
    seed: int,
    orientation: str,
    max_tilt_deg: float,
    compliance: bool,
    style: str,
    sight=None,
    region: str | None = None,
) -> WrittenPlan:
    """Choose ``n`` of ``candidates`` random poses (tilted at most ``max_tilt_deg`` from tool
    down, for ``orientation`` general) in ``region`` (a ``--region`` text; None: the robot's
    own, ``regions.region_for``) that the tracker of ``sight`` sees, and write the plan as
    the folder ``out``."""
    if not 1 <= n <= candidates:
        raise UsageError(f"--n {n}: choose between 1 and --candidates ({candidates})")
    out = Path(out)
    robot = _robot(robot, tool, out)
    region = _region(robot, region)
    with staged_folder(out, PLAN_KIND, replace=True) as tmp:
        q = planning.candidate_poses(
            robot,
            candidates,
            seed,
            orientation,
            max_tilt=np.radians(max_tilt_deg),
            region=region,
            aim=None if sight is None else sight.tracker,
        )
        sight_summary, sight_line = None, ""
        if sight is not None:
            q, check = line_of_sight.keep_visible(robot, q, sight)
            sight_summary, sight_line = check.summary(sight), check.describe(sight)
            if len(q) < n:
                raise UsageError(
                    f"{sight_line}: {len(q)} visible candidates, fewer than --n {n}; use "
                    "--orientation general, a wider --acceptance-deg or more --candidates"
                )
        chosen = planning.plan(robot, q, n, compliance=compliance)
        write_text(tmp / "program.csv", planning.joint_csv(chosen.q))
        if chain_ik.is_ur_type(robot):
            write_text(tmp / "program.script", planning.urscript(robot, chosen.q, style=style))
        summary = {
            "robot": robot.name,
            "tool_m": list(robot.tool),
            "poses": n,
            "candidates": candidates,
            "orientation": orientation,
            "region": region.describe(),
            "rank": chosen.rank,
            "identifiable_parameters": list(chosen.parameters),
            "observability": chosen.observability,
            "line_of_sight": sight_summary,
        }
        write_text(tmp / "plan.json", json.dumps(summary, indent=1) + "\n")
    files = ("program.csv", "program.script", "plan.json")
    if not chain_ik.is_ur_type(robot):
        files = ("program.csv", "plan.json")
    return WrittenPlan(out, chosen, len(q), orientation, sight_line, files)


@dataclass(frozen=True)
class WrittenTest:
    """An ISO 9283 test plan written by ``write_iso9283_plan``."""

    out: Path
    plan: iso9283_plan.IsoPlan
    cycles: int
    files: tuple[str, ...]

    def summary_line(self) -> str:
        plan = self.plan
        sight = "" if plan.sight is None else f"; {plan.sight_check.describe(plan.sight)}"
        branch = "by the numeric IK" if plan.branch is None else f"on IK branch {plan.branch}"
        return (
            f"ISO 9283 test: cube side {plan.cube.side * 1e3:.1f} mm at "
            f"{', '.join(f'{v:.3f}' for v in plan.cube.centre)} m, P1-P5 {branch}, "
            f"{self.cycles} cycles{sight} -> {self.out}/{', '.join(self.files)}"
        )


def write_iso9283_plan(
    out, *, robot: str, tool, cube, cycles: int, dwell_s: float, sight=None, region=None
) -> WrittenTest:
    """The ISO 9283 test in the cube (centre x, y, z and side, m, base frame; None: the
    largest that works in ``region``, a ``--region`` text or None for the robot's own) of
    ``cycles`` cycles with a measuring dwell of ``dwell_s`` (s) per visit, written as the
    folder ``out``."""
    if cube is not None:
        try:
            cube = IsoCube(tuple(cube[:3]), cube[3])
        except ValueError as err:
            raise UsageError(f"--cube: {err}") from None
    out = Path(out)
    robot = _robot(robot, tool, out)
    region = _region(robot, region)
    with staged_folder(out, ISO9283_PLAN_KIND, replace=True) as tmp:
        try:
            plan = iso9283_plan.plan_test(robot, region, cube=cube, sight=sight)
        except ValueError as err:
            raise UsageError(str(err)) from None
        if chain_ik.is_ur_type(robot):
            script = iso9283_plan.urscript(robot, plan, cycles, dwell_s=dwell_s)
            write_text(tmp / "program.script", script)
        write_text(tmp / "commanded.csv", iso9283_plan.commanded_csv(robot, plan, cycles))
        summary = {"robot": robot.name, "tool_m": list(robot.tool), **plan.summary()}
        summary["region"] = region.describe()
        summary["cycles"] = cycles
        write_text(tmp / "plan.json", json.dumps(summary, indent=1) + "\n")
    files = ("commanded.csv", "plan.json")
    if chain_ik.is_ur_type(robot):
        files = ("program.script",) + files
    return WrittenTest(out, plan, cycles, files)


@dataclass(frozen=True)
class WrittenReferencePlan:
    """Reference poses for ``calib register``, written by ``write_register_plan``."""

    out: Path
    q: np.ndarray
    files: tuple[str, ...]

    def summary_line(self) -> str:
        return (
            f"{len(self.q)} reference poses for calib register, inside the model's measured "
            f"joint ranges; check each for collisions before running -> "
            f"{self.out}/{', '.join(self.files)}"
        )


def write_register_plan(out, *, model_file, n: int, seed: int) -> WrittenReferencePlan:
    """``n`` well-spread reference poses for re-registering the model of ``model_file``
    (``registration_plan.reference_poses``), written as the folder ``out``: program.csv
    (rad), plan.json and, for a UR-type arm, program.script (movej moves, a dwell at each)."""
    from calib_lib.calibrate import models, registration_plan

    out = Path(out)
    check_apart(out, [model_file])
    model = models.load(model_file)
    q = registration_plan.reference_poses(model, n, seed)
    robot = model.robot
    files = ("program.csv", "plan.json")
    with staged_folder(out, PLAN_KIND, replace=True) as tmp:
        write_text(tmp / "program.csv", planning.joint_csv(q))
        if chain_ik.is_ur_type(robot):
            script = planning.urscript(robot, q, style="movej", name="calib_register")
            write_text(tmp / "program.script", script)
            files = ("program.csv", "program.script", "plan.json")
        summary = {
            "purpose": "reference poses for calib register",
            "model": str(model_file),
            "robot": robot.name,
            "tool_m": list(robot.tool),
            "poses": n,
            "seed": seed,
            "interior_share": registration_plan.INTERIOR,
            "candidates": registration_plan.CANDIDATES,
            "note": "inside the model's measured joint ranges, combined: check each pose "
            "for collisions before running",
        }
        write_text(tmp / "plan.json", json.dumps(summary, indent=1) + "\n")
    return WrittenReferencePlan(out, q, files)
