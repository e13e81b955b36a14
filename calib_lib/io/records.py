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
class StaticSamples:
    """Static samples: q (N, n) rad, xyz (N, 3) m in the tracker frame.

    group (N,) int: the waypoint or pose each sample belongs to (samples of
    one group are never split between fitting and testing); split (N,) str
    "train"/"test" or None; time (N,) s on the tracker clock or None; path:
    the file they were read from, or None.
    """

    q: np.ndarray
    xyz: np.ndarray
    group: np.ndarray
    split: np.ndarray | None = None
    time: np.ndarray | None = None
    path: Path | None = None

    def __post_init__(self):
        n = len(self.q)
        optional = [a.shape for a in (self.split, self.time) if a is not None]
        if self.xyz.shape != (n, 3) or self.group.shape != (n,) or any(s != (n,) for s in optional):
            raise ValueError(
                f"StaticSamples: q {self.q.shape}, xyz {self.xyz.shape}, group "
                f"{self.group.shape} and split/time {optional} do not describe the same "
                "N samples"
            )

    def __len__(self) -> int:
        return len(self.q)

    def subset(self, index) -> StaticSamples:
        """The samples at an index array or boolean mask (same path)."""

        def pick(a):
            return None if a is None else a[index]

        return StaticSamples(
            self.q[index],
            self.xyz[index],
            self.group[index],
            pick(self.split),
            pick(self.time),
            self.path,
        )


@dataclass(frozen=True, eq=False)
class Dataset:
    """A dataset folder read through its dataset.yaml.

    ``robot`` has the dataset's tool offset applied; ``spec`` is the parsed
    yaml; a timeseries dataset has ``joints`` and ``tracker``, a static one
    ``poses`` (its static samples, ready to fit); ``input_files`` lists
    every file read (yaml, data, robot file).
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
    poses: StaticSamples | None
    input_files: tuple[Path, ...]
