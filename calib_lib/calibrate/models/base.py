"""What every calibration model shares: the static samples it is fitted to.

A model is fitted with ``fit(samples, robot, **options)`` and predicts tool
positions in the tracker frame with ``predict(q)``; ``to_dict()`` gives a
JSON-ready description from which ``calib_lib.calibrate.models.from_dict`` rebuilds it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from calib_lib.errors import DatasetError


@dataclass(frozen=True, eq=False)
class StaticSamples:
    """Static samples: q (N, n) rad, xyz (N, 3) m in the tracker frame.

    group (N,) int: the waypoint or pose each sample belongs to (samples of one
    group are never split between fitting and testing); split (N,) str of
    "train"/"test" or None; time (N,) s on the tracker clock or None.
    """

    q: np.ndarray
    xyz: np.ndarray
    group: np.ndarray
    split: np.ndarray | None = None
    time: np.ndarray | None = None

    def __post_init__(self):
        n = len(self.q)
        if self.xyz.shape != (n, 3) or self.group.shape != (n,):
            raise ValueError(
                f"StaticSamples: q {self.q.shape}, xyz {self.xyz.shape} and group "
                f"{self.group.shape} do not describe the same N samples"
            )

    def __len__(self) -> int:
        return len(self.q)

    def subset(self, index) -> StaticSamples:
        """The samples at an index array or boolean mask."""

        def pick(a):
            return None if a is None else a[index]

        return StaticSamples(
            self.q[index], self.xyz[index], self.group[index], pick(self.split), pick(self.time)
        )

    @classmethod
    def from_poses(cls, poses) -> StaticSamples:
        """From a static dataset's poses; without a group column each pose is its own group."""
        group = poses.group if poses.group is not None else np.arange(len(poses.q))
        return cls(
            np.asarray(poses.q),
            np.asarray(poses.xyz),
            np.asarray(group, dtype=int),
            None if poses.split is None else np.asarray(poses.split),
            None if poses.time is None else np.asarray(poses.time),
        )


def require_samples(samples: StaticSamples, needed: int, what: str, path=None) -> None:
    """DatasetError when there are fewer than ``needed`` samples for ``what``."""
    if len(samples) < needed:
        raise DatasetError(
            path, f"{what} needs at least {needed} static samples, got {len(samples)}"
        )
