"""What the readers return: immutable streams and datasets in SI units (s, rad, m)."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from calib_lib.robot.robots import Robot


def frozen_array(values, dtype=float) -> np.ndarray:
    """A read-only copy of ``values``, so a stream cannot be changed after reading."""
    array = np.array(values, dtype=dtype)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class Channels:
    """Optional per-sample channels (``calib_lib.io.channels``); None when absent.

    temperature (N,) degrees Celsius; orientation (N, 4) unit quaternions
    (w, x, y, z) of a 6-DoF probe in the tracker frame; sigma_pos (N,) m and
    sigma_rot (N,) rad: 1-sigma per axis of position and orientation; sigma_xyz
    (N, 3) m: 1-sigma of the position along the tracker's x, y and z axes.
    """

    temperature: np.ndarray | None = None
    orientation: np.ndarray | None = None
    sigma_pos: np.ndarray | None = None
    sigma_rot: np.ndarray | None = None
    sigma_xyz: np.ndarray | None = None

    def as_dict(self) -> dict:
        return {
            "temperature": self.temperature,
            "orientation": self.orientation,
            "sigma_pos": self.sigma_pos,
            "sigma_rot": self.sigma_rot,
            "sigma_xyz": self.sigma_xyz,
        }

    def subset(self, index) -> Channels:
        """The channels at an index array or boolean mask."""
        return Channels(
            **{k: None if v is None else frozen_array(v[index]) for k, v in self.as_dict().items()}
        )

    def check_length(self, n: int) -> None:
        """ValueError unless every channel present has n rows."""
        lengths = {k: len(v) for k, v in self.as_dict().items() if v is not None}
        if any(length != n for length in lengths.values()):
            raise ValueError(f"channels {lengths} do not describe the same {n} samples")


NO_CHANNELS = Channels()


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
    """Tracker positions over time: t (N,) in s (tracker clock), xyz (N, 3) in m.

    ``channels``: the optional per-sample channels (temperature, probe
    orientation, uncertainty) of the same N samples.
    """

    t: np.ndarray
    xyz: np.ndarray
    path: Path
    dropped_duplicates: int = 0
    notes: tuple[str, ...] = ()
    channels: Channels = NO_CHANNELS

    def subset(self, index) -> TrackerStream:
        """The samples at an index array or boolean mask (same path and notes)."""
        return replace(
            self, t=self.t[index], xyz=self.xyz[index], channels=self.channels.subset(index)
        )


@dataclass(frozen=True, eq=False)
class StaticSamples:
    """Static samples: q (N, n) rad, xyz (N, 3) m in the tracker frame.

    group (N,) int: the waypoint or pose each sample belongs to (samples of
    one group are never split between fitting and testing); split (N,) str
    "train"/"test" or None; time (N,) s on the tracker clock or None; path:
    the file they were read from, or None; channels: the optional measured
    channels (temperature, probe orientation, uncertainty) of the samples.
    """

    q: np.ndarray
    xyz: np.ndarray
    group: np.ndarray
    split: np.ndarray | None = None
    time: np.ndarray | None = None
    path: Path | None = None
    channels: Channels = NO_CHANNELS

    def __post_init__(self):
        n = len(self.q)
        optional = [a.shape for a in (self.split, self.time) if a is not None]
        if self.xyz.shape != (n, 3) or self.group.shape != (n,) or any(s != (n,) for s in optional):
            raise ValueError(
                f"StaticSamples: q {self.q.shape}, xyz {self.xyz.shape}, group "
                f"{self.group.shape} and split/time {optional} do not describe the same "
                "N samples"
            )
        self.channels.check_length(n)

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
            self.channels.subset(index),
        )


@dataclass(frozen=True, eq=False)
class Dataset:
    """A dataset folder read through its dataset.yaml.

    ``robot`` has the dataset's tool offset applied; ``spec`` is the parsed
    yaml; a timeseries dataset has ``joints`` and ``tracker``, a static one
    ``poses`` (its static samples, ready to fit); ``input_files`` lists
    every file read (yaml, data, robot file). ``robot_model`` is the robot as
    a notebook or another dataset.yaml names it wherever it runs: the built-in
    name, or the robot YAML's absolute path.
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
    robot_model: str
