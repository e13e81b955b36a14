"""Immutable robot models: a standard DH table, joint names and a tool point.

The link transform is the paper's eq. (1), T_i = Rz(theta_i + q_i) Tz(d_i)
Tx(a_i) Rx(alpha_i), lengths in m and angles in rad; the tool point is a fixed
offset in the flange (last link) frame. Built-in models carry the published
nominal values of Universal Robots (listed in
data/reference/ur-factory-calibrations/ur-factory-calibrations.yaml) and the paper's eq. (6)-(8).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from calib_lib.errors import DatasetError
from calib_lib.files import name_problem
from calib_lib.reading import MAX_CONFIG_BYTES, load_yaml, read_text

UR_JOINT_NAMES = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
#: plausible ranges of a robot file's values: links of any industrial arm (m),
#: a tool point (m, flange frame), DH angles (rad)
MAX_LINK_M = 5.0
MAX_TOOL_M = 2.0
MAX_DH_ANGLE_RAD = 2 * math.pi
DH_LIMITS = {
    "d": (MAX_LINK_M, "m"),
    "a": (MAX_LINK_M, "m"),
    "alpha": (MAX_DH_ANGLE_RAD, "rad"),
    "theta_offset": (MAX_DH_ANGLE_RAD, "rad"),
}
_HALF_PI = math.pi / 2
_UR_ALPHA = (_HALF_PI, 0.0, 0.0, _HALF_PI, -_HALF_PI, 0.0)


@dataclass(frozen=True)
class Robot:
    """A serial robot of revolute joints described by a standard DH table.

    Attributes:
        name: model name, e.g. ``"ur5"``.
        d, a, alpha, theta_offset: DH rows per joint (m, m, rad, rad).
        joint_names: one name per joint, in chain order.
        tool: tool point in the flange frame (m).
        source: where the values come from (free text, printed in reports).
        file: the robot YAML file it was read from (None for built-in models).
    """

    name: str
    d: tuple[float, ...]
    a: tuple[float, ...]
    alpha: tuple[float, ...]
    theta_offset: tuple[float, ...]
    joint_names: tuple[str, ...]
    tool: tuple[float, float, float] = (0.0, 0.0, 0.0)
    source: str = field(default="", compare=False)
    file: Path | None = field(default=None, compare=False)

    def __post_init__(self):
        n = len(self.d)
        for label in ("a", "alpha", "theta_offset", "joint_names"):
            if len(getattr(self, label)) != n:
                raise ValueError(
                    f"robot {self.name!r}: {label} has {len(getattr(self, label))} "
                    f"entries, d has {n}"
                )
        if len(self.tool) != 3:
            raise ValueError(f"robot {self.name!r}: tool needs 3 coordinates, got {len(self.tool)}")
        values = [*self.d, *self.a, *self.alpha, *self.theta_offset, *self.tool]
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"robot {self.name!r}: DH values and tool must be finite numbers")
        for label in ("d", "a", "alpha", "theta_offset", "tool"):
            object.__setattr__(self, label, tuple(float(v) for v in getattr(self, label)))
        object.__setattr__(self, "joint_names", tuple(str(v) for v in self.joint_names))

    @property
    def n_joints(self) -> int:
        return len(self.d)

    def dh_table(self) -> np.ndarray:
        """DH table as an (n, 4) array with columns theta_offset, d, a, alpha."""
        return np.column_stack([self.theta_offset, self.d, self.a, self.alpha])

    def with_tool(self, tool) -> Robot:
        """The same robot with another tool point (m, flange frame)."""
        return replace(self, tool=tuple(float(v) for v in tool))

    def with_deltas(
        self,
        delta_theta=None,
        delta_a=None,
        delta_d=None,
        delta_alpha=None,
        name: str | None = None,
        source: str = "",
    ) -> Robot:
        """The robot with DH deltas added (true = nominal + delta, UR convention)."""

        def add(values, delta):
            return values if delta is None else tuple(np.add(values, delta).tolist())

        return replace(
            self,
            name=name or self.name,
            theta_offset=add(self.theta_offset, delta_theta),
            a=add(self.a, delta_a),
            d=add(self.d, delta_d),
            alpha=add(self.alpha, delta_alpha),
            source=source or self.source,
        )


def _ur(name: str, d, a, source: str) -> Robot:
    return Robot(name, tuple(d), tuple(a), _UR_ALPHA, (0.0,) * 6, UR_JOINT_NAMES, source=source)


_UR_SOURCE = "Universal Robots, published nominal DH parameters"
BUILTIN = {
    "ur3": _ur(
        "ur3",
        [0.1519, 0, 0, 0.11235, 0.08535, 0.0819],
        [0, -0.24365, -0.21325, 0, 0, 0],
        _UR_SOURCE,
    ),
    "ur5": _ur(
        "ur5",
        [0.089159, 0, 0, 0.10915, 0.09465, 0.0823],
        [0, -0.425, -0.39225, 0, 0, 0],
        _UR_SOURCE,
    ),
    "ur10": _ur(
        "ur10", [0.1273, 0, 0, 0.163941, 0.1157, 0.0922], [0, -0.612, -0.5723, 0, 0, 0], _UR_SOURCE
    ),
    "ur3e": _ur(
        "ur3e",
        [0.15185, 0, 0, 0.13105, 0.08535, 0.0921],
        [0, -0.24355, -0.2132, 0, 0, 0],
        _UR_SOURCE,
    ),
    "ur5e": _ur(
        "ur5e", [0.1625, 0, 0, 0.1333, 0.0997, 0.0996], [0, -0.425, -0.3922, 0, 0, 0], _UR_SOURCE
    ),
    "ur10e": _ur(
        "ur10e",
        [0.1807, 0, 0, 0.17415, 0.11985, 0.11655],
        [0, -0.6127, -0.57155, 0, 0, 0],
        _UR_SOURCE,
    ),
    # The paper's eq. (6)-(8): d6 = 0.0823 + 0.1695 m already reaches the
    # retroreflector centre, so the tool offset is zero.
    "ur5-paper": _ur(
        "ur5-paper",
        [0.08916, 0, 0, 0.1092, 0.0947, 0.0823 + 0.1695],
        [0, -0.425, -0.392, 0, 0, 0],
        "Khanesar et al., eq. (6)-(8): UR5 nominal values, d6 including the "
        "0.1695 m retroreflector distance",
    ),
}


def builtin_names() -> list[str]:
    """Names of the built-in robot models."""
    return sorted(BUILTIN)


def load_robot(name_or_path: str | Path | Robot, calibration: str | Path | None = None) -> Robot:
    """A built-in model by name, or a 6R robot from a YAML file.

    Args:
        name_or_path: a built-in name (``builtin_names()``), a path to a robot
            YAML file (schema in the README), or a Robot (returned as is).
        calibration: optional path to a Universal Robots controller
            ``calibration.conf`` whose [DH] deltas are added to the model.
    """
    if isinstance(name_or_path, Robot):
        robot = name_or_path
    elif str(name_or_path).lower() in BUILTIN:
        robot = BUILTIN[str(name_or_path).lower()]
    else:
        path = Path(name_or_path)
        if path.suffix.lower() not in (".yaml", ".yml") and not path.exists():
            raise DatasetError(
                path,
                f"unknown robot {str(name_or_path)!r}; built-in models are "
                f"{', '.join(builtin_names())}, or give a path to a robot YAML file",
            )
        robot = _robot_from_yaml(path)
    if calibration is not None:
        robot = apply_calibration_conf(robot, calibration)
    return robot


def _is_number(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def value_problem(key: str, value) -> str | None:
    """What is wrong with one DH value (``DH_LIMITS``) or tool coordinate (m), or None."""
    limit, unit = DH_LIMITS.get(key, (MAX_TOOL_M, "m"))
    if not _is_number(value):
        return f"not a number ({value!r})"
    if not math.isfinite(value):
        return f"{value} is not finite"
    if abs(value) > limit:
        hint = "is it in mm?" if unit == "m" else "is it in degrees?"
        return f"{value:g} {unit} lies beyond +-{limit:g} {unit}; {hint}"
    return None


def _joint_names_problem(names, n: int) -> str | None:
    if not isinstance(names, list | tuple) or len(names) != n:
        return f"'joint_names' must list {n} names, one per dh row"
    if not all(isinstance(name, str) and name for name in names):
        return f"'joint_names' must be non-empty text, got {names!r}"
    if len(set(names)) != n:
        return f"'joint_names' repeats a name: {list(names)}"
    return None


def _robot_from_yaml(path: Path) -> Robot:
    spec = load_yaml(path, "robot YAML file")
    if not isinstance(spec, dict):
        raise DatasetError(path, "expected a mapping with name, joint_names, dh, tool_offset_m")
    rows = spec.get("dh")
    if not isinstance(rows, list) or not rows:
        raise DatasetError(path, "'dh' must be a list of rows {d, a, alpha, theta_offset}")
    if len(rows) != 6:
        raise DatasetError(
            path, f"the workbook handles 6-joint robots; this one has {len(rows)} dh rows"
        )
    columns = {"d": [], "a": [], "alpha": [], "theta_offset": []}
    for i, row in enumerate(rows, start=1):
        if not isinstance(row, dict):
            raise DatasetError(path, f"dh row {i}: expected a mapping, got {row!r}")
        unknown = set(row) - set(columns)
        if unknown:
            raise DatasetError(path, f"dh row {i}: unknown keys {sorted(unknown)}")
        for key, values in columns.items():
            value = row.get(key, 0.0)
            problem = value_problem(key, value)
            if problem:
                raise DatasetError(path, f"dh row {i}, {key}: {problem}")
            values.append(float(value))
    n = len(rows)
    names = spec.get("joint_names", [f"joint_{i}" for i in range(1, n + 1)])
    problem = _joint_names_problem(names, n)
    if problem:
        raise DatasetError(path, problem)
    tool = spec.get("tool_offset_m", [0.0, 0.0, 0.0])
    if not (isinstance(tool, list) and len(tool) == 3):
        raise DatasetError(path, f"'tool_offset_m' must be 3 numbers in m, got {tool!r}")
    for axis, value in zip("xyz", tool, strict=True):
        problem = value_problem("tool", value)
        if problem:
            raise DatasetError(path, f"tool_offset_m, {axis}: {problem}")
    name = spec.get("name", path.stem)
    if name_problem(name):
        raise DatasetError(path, f"name {name!r}: {name_problem(name)} (it names output folders)")
    try:
        robot = Robot(
            name,
            joint_names=tuple(names),
            tool=tuple(tool),
            source=str(spec.get("source", path)),
            file=path,
            **columns,
        )
    except ValueError as err:
        raise DatasetError(path, str(err)) from None
    return robot


_CONF_KEY = re.compile(r"^\s*(delta_theta|delta_a|delta_d|delta_alpha)\s*=?\s*\[(.*)\]\s*$")


def read_calibration_conf(path: str | Path) -> dict[str, list[float]]:
    """The [DH] deltas of a UR controller calibration.conf (m and rad)."""
    path = Path(path)
    deltas, section = {}, None
    text = read_text(path, "calibration.conf file", MAX_CONFIG_BYTES)
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if stripped.startswith("[") and stripped.endswith("]") and "=" not in stripped:
            section = stripped[1:-1].strip()
            continue
        match = _CONF_KEY.match(line)
        if section == "DH" and match:
            try:
                values = [float(v) for v in re.split(r"[,\s]+", match.group(2).strip()) if v]
            except ValueError:
                raise DatasetError(
                    path, f"line {number}: {match.group(1)} holds a value that is not a number"
                ) from None
            if len(values) != 6 or not all(math.isfinite(v) for v in values):
                raise DatasetError(
                    path,
                    f"line {number}: {match.group(1)} needs 6 finite numbers, got {len(values)}",
                )
            deltas[match.group(1)] = values
    missing = {"delta_theta", "delta_a", "delta_d", "delta_alpha"} - set(deltas)
    if missing:
        raise DatasetError(path, f"[DH] section lacks {', '.join(sorted(missing))}")
    return deltas


def apply_calibration_conf(robot: Robot, path: str | Path) -> Robot:
    """The robot with a UR calibration.conf applied: true = nominal + delta."""
    deltas = read_calibration_conf(path)
    return robot.with_deltas(
        **deltas,
        name=f"{robot.name}-calibrated",
        source=f"{robot.source}; factory calibration {Path(path).name}",
    )


def robot_to_dict(robot: Robot) -> dict:
    """A JSON-ready description of the robot (m and rad), for model files."""
    return {
        "name": robot.name,
        "joint_names": list(robot.joint_names),
        "d": list(robot.d),
        "a": list(robot.a),
        "alpha": list(robot.alpha),
        "theta_offset": list(robot.theta_offset),
        "tool": list(robot.tool),
        "source": robot.source,
    }


def robot_from_dict(spec: dict) -> Robot:
    """The robot of ``robot_to_dict``; ValueError saying what is missing or implausible."""
    if not isinstance(spec, dict):
        raise ValueError(f"robot: expected an object, got {type(spec).__name__}")
    missing = [k for k in ("name", *DH_LIMITS, "joint_names", "tool") if k not in spec]
    if missing:
        raise ValueError(f"robot: missing key {missing[0]!r}")
    if not isinstance(spec["name"], str) or not isinstance(spec.get("source", ""), str):
        raise ValueError("robot: name and source must be text")
    names = spec["joint_names"]
    problem = _joint_names_problem(names, len(names) if isinstance(names, list) else -1)
    if problem:
        raise ValueError(f"robot: {problem}")
    for key in (*DH_LIMITS, "tool"):
        values = spec[key]
        size = 3 if key == "tool" else len(names)
        if not isinstance(values, list) or len(values) != size:
            raise ValueError(f"robot: {key} must list {size} numbers")
        for i, value in enumerate(values, start=1):
            problem = value_problem(key, value)
            if problem:
                raise ValueError(f"robot: {key} {i}: {problem}")
    return Robot(
        spec["name"],
        tuple(spec["d"]),
        tuple(spec["a"]),
        tuple(spec["alpha"]),
        tuple(spec["theta_offset"]),
        tuple(names),
        tuple(spec["tool"]),
        spec.get("source", ""),
    )
