"""What the readers return: immutable streams and datasets in SI units (s, rad, m)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from calib_lib.robot.robots import Robot


def frozen_array(values, dtype=float) -> np.ndarray:
    """A read-only copy of ``values``, so a stream cannot be changed after reading."""
    array = np.array(values, dtype=dtype)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class JointStream:
    """Joint angles over time: t (N,) in s, q (N, n) in rad, sorted by t without repeats.

    ``dropped_duplicates`` counts rows removed because their time repeated the
    previous row; ``notes`` say what else the reader did (sorting, name prefix).
    """

    t: np.ndarray
    q: np.ndarray
    path: Path
    dropped_duplicates: int = 0
    notes: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False)
class TrackerStream:
    """Tracker positions over time: t (N,) in s (tracker clock), xyz (N, 3) in m."""

    t: np.ndarray
    xyz: np.ndarray
    path: Path
    dropped_duplicates: int = 0
    notes: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False)
class StaticPoses:
    """Static poses in file order: q (N, n) in rad, xyz (N, 3) in m.

    ``group`` (N,) int (e.g. waypoint), ``split`` (N,) str ("train" or "test")
    and ``time`` (N,) s are None when the file has no such column.
    """

    q: np.ndarray
    xyz: np.ndarray
    group: np.ndarray | None
    split: np.ndarray | None
    time: np.ndarray | None
    path: Path


@dataclass(frozen=True, eq=False)
class Dataset:
    """A dataset folder read through its dataset.yaml.

    ``robot`` has the dataset's tool offset applied; ``spec`` is the parsed
    yaml; a timeseries dataset has ``joints`` and ``tracker``, a static one
    ``poses``; ``input_files`` lists every file read (yaml, data, robot file).
    """

    folder: Path
    name: str
    kind: str
    robot: Robot
    source: str
    citation: str | None
    spec: dict
    joints: JointStream | None
    tracker: TrackerStream | None
    poses: StaticPoses | None
    input_files: tuple[Path, ...]
