"""Dataset folders: ``dataset.yaml`` and the files it names (schema in data/README.md).

Relative file and robot paths resolve against the dataset folder, once, when
it is read: the robot YAML's absolute path is kept (``Dataset.robot_model``)
for the notebooks, which run in notebooks/. The spec is checked as a whole
before any data file is read; every problem is a DatasetError naming
dataset.yaml (or the data file at fault). Last, the data's units are checked
against the nominal robot (``validate.check_units``: a length unit
declared wrongly scales every position).
"""

from __future__ import annotations

import difflib
import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import yaml

from calib_lib.errors import DatasetError
from calib_lib.files import name_problem, write_text
from calib_lib.io.channels import MAX_SIGMA_POS_MM, MAX_SIGMA_ROT_DEG, with_default_sigmas
from calib_lib.io.jacobi import read_jacobi
from calib_lib.io.orientation_forms import form_of
from calib_lib.io.poses import read_poses
from calib_lib.io.records import Dataset
from calib_lib.io.streams import JOINT_FORMATS, TRACKER_FORMATS, read_joints, read_tracker
from calib_lib.io.validate import ANGLE_UNITS, LENGTH_UNITS, check_units
from calib_lib.reading import load_yaml
from calib_lib.robot.robot_yaml import linked_files
from calib_lib.robot.robots import BUILTIN, Robot, builtin_names, load_robot

FILENAME = "dataset.yaml"
KINDS = ("timeseries", "static")
SOURCES = ("simulated", "measured")
TOP_KEYS = (
    "name",
    "kind",
    "robot",
    "tool_offset_m",
    "joints",
    "tracker",
    "poses",
    "source",
    "citation",
)
SIGMA_KEYS = {"sigma_pos_mm": MAX_SIGMA_POS_MM, "sigma_rot_deg": MAX_SIGMA_ROT_DEG}
FILE_KEYS = {
    "joints": ("file", "format", "angle_unit", "topic"),
    "tracker": ("file", "format", "length_unit", *SIGMA_KEYS, "orientation"),
    "poses": ("file", "format", "angle_unit", "length_unit", *SIGMA_KEYS, "orientation"),
}
POSE_READERS = {"csv": read_poses, "jacobi": read_jacobi}
FORMATS = {"joints": JOINT_FORMATS, "tracker": TRACKER_FORMATS, "poses": tuple(POSE_READERS)}
FILES_OF_KIND = {"timeseries": ("joints", "tracker"), "static": ("poses",)}
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")
MAX_TOOL_OFFSET_M = 2.0


def load_dataset(folder) -> Dataset:
    """Read a dataset folder (or its dataset.yaml): spec, robot with tool, data in SI units."""
    folder = Path(folder)
    if folder.is_file() and folder.name == FILENAME:
        folder = folder.parent
    if not folder.is_dir():
        raise DatasetError(folder, "dataset folder not found")
    yaml_path = folder / FILENAME
    if not yaml_path.exists():
        raise DatasetError(
            yaml_path, f"missing {FILENAME}; every dataset folder needs one (see data/README.md)"
        )
    spec = load_yaml(yaml_path, FILENAME)
    check_spec(yaml_path, spec)
    robot, robot_file = _robot(yaml_path, spec)
    files = {key: _resolve(folder, spec[key]["file"]) for key in FILES_OF_KIND[spec["kind"]]}
    data = {"joints": None, "tracker": None, "poses": None}
    if "joints" in files:
        entry = spec["joints"]
        joints = data["joints"] = read_joints(
            files["joints"],
            entry.get("format", "csv"),
            entry.get("angle_unit", "rad"),
            robot.joint_names,
            entry.get("topic", "/joint_states"),
        )
        entry = spec["tracker"]
        tracker = data["tracker"] = _with_sigmas(
            read_tracker(
                files["tracker"],
                entry.get("format", "csv"),
                entry["length_unit"],
                **_orientation(yaml_path, entry, "tracker"),
            ),
            entry,
        )
        check_units(
            files["tracker"], robot, joints.q, tracker.xyz, entry["length_unit"], paired=False
        )
    else:
        entry = spec["poses"]
        poses = data["poses"] = _with_sigmas(
            POSE_READERS[entry.get("format", "csv")](
                files["poses"],
                entry["angle_unit"],
                entry["length_unit"],
                robot.n_joints,
                **_orientation(yaml_path, entry, "poses"),
            ),
            entry,
        )
        check_units(files["poses"], robot, poses.q, poses.xyz, entry["length_unit"])
    robot_files = (robot_file, *linked_files(robot_file)) if robot_file else ()
    inputs = (yaml_path, *robot_files, *files.values())
    return Dataset(
        folder,
        spec["name"],
        spec["kind"],
        robot,
        spec["source"],
        spec.get("citation"),
        spec,
        **data,
        input_files=inputs,
        robot_model=str(robot_file.absolute()) if robot_file else spec["robot"],
    )


def write_dataset_yaml(folder, spec: dict) -> Path:
    """Check ``spec`` (not the data files) and write it as folder/dataset.yaml; returns the path."""
    path = Path(folder) / FILENAME
    spec = _plain(spec)
    check_spec(path, spec)
    return write_text(path, yaml.safe_dump(spec, sort_keys=False, allow_unicode=True))


def check_spec(path: Path, spec) -> None:
    """DatasetError (naming ``path``) for the first problem in a parsed dataset.yaml."""
    if not isinstance(spec, dict):
        raise DatasetError(
            path, f"expected a mapping of keys (name, kind, robot, ...), got {type(spec).__name__}"
        )
    for key in spec:
        close = difflib.get_close_matches(str(key), TOP_KEYS, n=1, cutoff=0.75)
        if key not in TOP_KEYS and close:
            raise DatasetError(path, f"unknown key {key!r}; did you mean {close[0]!r}?")
    for key in ("name", "kind", "robot", "source"):
        if key not in spec:
            raise DatasetError(path, f"missing key {key!r}")
    name = spec["name"]
    if not isinstance(name, str) or not NAME_PATTERN.fullmatch(name):
        raise DatasetError(
            path, f"name {name!r}: use letters, digits, '.', '_' and '-' (it names output folders)"
        )
    if name_problem(name):  # one path component of bounded length
        raise DatasetError(path, f"name {name!r}: {name_problem(name)} (it names output folders)")
    _one_of(path, "kind", spec["kind"], KINDS)
    _one_of(path, "source", spec["source"], SOURCES)
    if not isinstance(spec["robot"], str) or not spec["robot"]:
        raise DatasetError(path, f"robot {spec['robot']!r}: give a built-in name or a path")
    if "tool_offset_m" in spec:
        _check_tool(path, spec["tool_offset_m"])
    if spec.get("citation") is not None and not isinstance(spec["citation"], str):
        raise DatasetError(path, "citation must be text")
    wanted = FILES_OF_KIND[spec["kind"]]
    for key in FILE_KEYS:
        if key in wanted:
            _check_file_entry(path, key, spec.get(key))
        elif key in spec:
            raise DatasetError(
                path,
                f"key {key!r} does not belong to a {spec['kind']} dataset "
                f"(it takes {' and '.join(wanted)})",
            )


def _one_of(path: Path, key: str, value, allowed) -> None:
    if value not in allowed:
        raise DatasetError(path, f"{key} {value!r} is not one of {', '.join(allowed)}")


def _check_tool(path: Path, tool) -> None:
    ok = (
        isinstance(tool, list | tuple)
        and len(tool) == 3
        and all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
            for v in tool
        )
    )
    if not ok:
        raise DatasetError(path, f"tool_offset_m must be 3 finite numbers in m, got {tool!r}")
    if math.hypot(*tool) > MAX_TOOL_OFFSET_M:
        raise DatasetError(
            path, f"tool_offset_m {list(tool)} is longer than {MAX_TOOL_OFFSET_M:g} m; is it in mm?"
        )


def _check_file_entry(path: Path, key: str, entry) -> None:
    if entry is None:
        raise DatasetError(path, f"missing key {key!r}")
    if not isinstance(entry, dict):
        raise DatasetError(path, f"{key}: expected a mapping {{file: ..., ...}}, got {entry!r}")
    unknown = sorted(set(entry) - set(FILE_KEYS[key]))
    if unknown:
        raise DatasetError(
            path, f"{key}: unknown key {unknown[0]!r}; allowed: {', '.join(FILE_KEYS[key])}"
        )
    if not isinstance(entry.get("file"), str) or not entry["file"]:
        raise DatasetError(path, f"{key}: missing key 'file'")
    fmt = entry.get("format", "csv")
    _one_of(path, f"{key}.format", fmt, FORMATS[key])
    if "orientation" in entry:
        if fmt != "csv":
            raise DatasetError(path, f"{key}.orientation applies to the csv format, not {fmt}")
        form_of(path, entry["orientation"], f"{key}.orientation")
    if "topic" in entry and not fmt.startswith("rosbag"):
        raise DatasetError(path, f"{key}.topic applies to rosbag formats, not {fmt}")
    if "angle_unit" in FILE_KEYS[key]:
        declared = key == "poses" or fmt == "csv"  # else the format stores rad
        if "angle_unit" not in entry and declared:
            raise DatasetError(path, f"{key}: missing key 'angle_unit' (rad or deg)")
        unit = entry.get("angle_unit", "rad")
        _one_of(path, f"{key}.angle_unit", unit, ANGLE_UNITS if declared else ("rad",))
    if "length_unit" in FILE_KEYS[key]:
        if "length_unit" not in entry:
            raise DatasetError(path, f"{key}: missing key 'length_unit' (m or mm)")
        _one_of(path, f"{key}.length_unit", entry["length_unit"], LENGTH_UNITS)
    for name, high in SIGMA_KEYS.items():
        value = entry.get(name, 1.0)
        number = isinstance(value, int | float) and not isinstance(value, bool)
        if not (number and math.isfinite(value) and 0 < value <= high):
            raise DatasetError(
                path,
                f"{key}.{name}: {value!r} is not a 1-sigma uncertainty "
                f"(a number above 0, at most {high:g})",
            )


def _with_sigmas(record, entry: dict):
    """A stream or static samples with dataset.yaml's sigma_pos_mm / sigma_rot_deg where
    the file has no such column (the file's own columns win)."""
    if not any(name in entry for name in SIGMA_KEYS):
        return record
    channels = with_default_sigmas(
        record.channels, len(record.xyz), entry.get("sigma_pos_mm"), entry.get("sigma_rot_deg")
    )
    return replace(record, channels=channels)


def _orientation(yaml_path: Path, entry: dict, key: str) -> dict:
    """The reader's ``orientation`` keyword for a file entry that declares one, else none
    (a jacobi or sa reader takes none; the spec check refused the key for them)."""
    if "orientation" not in entry:
        return {}
    return {"orientation": form_of(yaml_path, entry["orientation"], f"{key}.orientation")}


def _robot(yaml_path: Path, spec: dict) -> tuple[Robot, Path | None]:
    """The robot (tool offset applied) and its YAML file, if it is not built in."""
    name = spec["robot"]
    robot_file = None
    if name.lower() in BUILTIN:
        robot = load_robot(name)
    else:
        robot_file = _resolve(yaml_path.parent, name)
        if not robot_file.exists():
            raise DatasetError(
                yaml_path,
                f"robot {name!r} is neither a built-in model "
                f"({', '.join(builtin_names())}) nor a file ({robot_file})",
            )
        robot = load_robot(robot_file)
    if "tool_offset_m" in spec:
        robot = robot.with_tool(spec["tool_offset_m"])
    return robot, robot_file


def _resolve(folder: Path, name: str) -> Path:
    path = Path(name).expanduser()
    return path if path.is_absolute() else folder / path


def _plain(value):
    """Numpy scalars and arrays as plain Python, so the spec can be written as YAML."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple | np.ndarray):
        return [_plain(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    return value.item() if isinstance(value, np.generic) else value
