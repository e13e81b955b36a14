"""Joint and tracker streams in any supported format: one entry point each way.

Joints: csv | rtde | rosbag1 | rosbag2. Tracker: csv | sa. Readers return SI
streams (s, rad, m) sorted by time; writers take SI arrays and write the file's
units.
"""

from __future__ import annotations

from pathlib import Path

from calib_lib.errors import DatasetError
from calib_lib.io import csv_streams, rosbag, rtde, spatial_analyzer
from calib_lib.io.orientation_forms import QUATERNION_FORM, OrientationForm
from calib_lib.io.records import NO_CHANNELS, Channels, JointStream, TrackerStream
from calib_lib.robot.robots import UR_JOINT_NAMES

JOINT_FORMATS = ("csv", "rtde", "rosbag1", "rosbag2")
TRACKER_FORMATS = ("csv", "sa")
BAG_VERSIONS = {"rosbag1": 1, "rosbag2": 2}


def check_format(path: Path, fmt: str, formats: tuple[str, ...], what: str) -> None:
    if fmt not in formats:
        raise DatasetError(
            path, f"unknown {what} format {fmt!r}; expected one of {', '.join(formats)}"
        )


def check_rad(path: Path, fmt: str, angle_unit: str) -> None:
    if fmt != "csv" and angle_unit != "rad":
        raise DatasetError(path, f"format {fmt} stores angles in rad, not {angle_unit}")


def read_joints(
    path, fmt: str = "csv", angle_unit: str = "rad", joint_names=None, topic: str = "/joint_states"
) -> JointStream:
    """Joint stream t (N,) s, q (N, n) rad from a file of the given format.

    ``joint_names`` (chain order; default the UR names) sets the joint count and,
    for bags, which names to match; ``topic`` is the bags' JointState topic.
    """
    path = Path(path)
    names = tuple(joint_names or UR_JOINT_NAMES)
    check_format(path, fmt, JOINT_FORMATS, "joints")
    check_rad(path, fmt, angle_unit)
    if fmt == "csv":
        return csv_streams.read_joints_csv(path, angle_unit, len(names))
    if fmt == "rtde":
        return rtde.read_rtde(path, len(names))
    return rosbag.read_bag(path, names, topic, BAG_VERSIONS[fmt])


def read_tracker(
    path, fmt: str = "csv", length_unit: str = "mm", orientation: OrientationForm = QUATERNION_FORM
) -> TrackerStream:
    """Tracker stream t (N,) s (tracker clock), xyz (N, 3) m from a csv or SA file; a csv's
    probe orientation in the columns of ``orientation`` (``calib_lib.io.orientation_forms``)."""
    path = Path(path)
    check_format(path, fmt, TRACKER_FORMATS, "tracker")
    if fmt == "csv":
        return csv_streams.read_tracker_csv(path, length_unit, orientation)
    return spatial_analyzer.read_sa(path, length_unit)


def write_joints(
    path,
    t,
    q,
    fmt: str = "csv",
    angle_unit: str = "rad",
    joint_names=UR_JOINT_NAMES,
    topic: str = "/joint_states",
    rtde_delimiter: str = " ",
) -> Path:
    """Write t (N,) s and q (N, n) rad (chain order of ``joint_names``); returns the path.

    csv converts q to angle_unit; rtde writes ``rtde_delimiter``-separated text;
    bags publish ``joint_names`` (prefixed if you like) in alphabetical order.
    """
    path = Path(path)
    check_format(path, fmt, JOINT_FORMATS, "joints")
    check_rad(path, fmt, angle_unit)
    names = tuple(joint_names)
    if fmt == "csv":
        return csv_streams.write_joints_csv(path, t, q, angle_unit, len(names))
    if fmt == "rtde":
        return rtde.write_rtde(path, t, q, len(names), rtde_delimiter)
    return rosbag.write_bag(path, t, q, names, topic, BAG_VERSIONS[fmt])


def write_tracker(
    path, t, xyz, fmt: str = "csv", length_unit: str = "mm", channels: Channels = NO_CHANNELS
) -> Path:
    """Write t (N,) s and xyz (N, 3) m as csv or a Spatial Analyzer export; returns the path.

    ``channels`` (temperature, probe orientation, uncertainty) need the csv format.
    """
    path = Path(path)
    check_format(path, fmt, TRACKER_FORMATS, "tracker")
    if fmt == "csv":
        return csv_streams.write_tracker_csv(path, t, xyz, length_unit, channels)
    if any(v is not None for v in channels.as_dict().values()):
        raise DatasetError(path, f"the {fmt} format holds positions only; write channels as csv")
    return spatial_analyzer.write_sa(path, t, xyz, length_unit)
