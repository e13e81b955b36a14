"""Reference poses for a re-registration (``calib plan --register N``): N joint vectors inside
a model's measured ranges, their tool points far apart.

A re-registration (``registration``) fits the 6 parameters of a rigid transform to N
measured poses, and its error adds to every later prediction. Two things keep it small:
poses spread so that the rotation is determined, and poses where the model is accurate,
away from the edges of what it was fitted to (there a hybrid's kernel and the
joint-periodic terms are least certain). So the candidates are drawn uniformly in the
middle ``INTERIOR`` share of each measured joint range, and chosen greedily: first the
candidate whose tool point lies farthest from the candidates' centroid, then each the
farthest from those chosen. On simulated sessions (docs/models.md, "Calibrate once, use
later") 6 such poses gave 1.02-1.09 x the model's own held-out error (geometric) and
1.12-1.21 x (hybrid), against 1.19-1.25 x and 1.22-1.45 x for 6 poses spread over the
whole measured ranges.

The joint vectors combine measured ranges, not measured poses: check each for collisions
before running them (the plan says so).
"""

from __future__ import annotations

import numpy as np

from calib_lib.calibrate.models.base import predict_at
from calib_lib.calibrate.registration import MIN_POSES
from calib_lib.errors import UsageError

INTERIOR = 0.6  # share of each measured joint range, about its middle, the poses are drawn in
CANDIDATES = 2000  # random candidates the poses are chosen from


def reference_poses(model, n: int, seed: int = 0) -> np.ndarray:
    """(n, joints) rad: n well-spread reference poses inside the model's measured ranges.

    Raises:
        UsageError: n below ``registration.MIN_POSES``, or a model without measured
            ranges (a file written before they were stored).
    """
    if n < MIN_POSES:
        raise UsageError(f"--register {n}: a re-registration needs at least {MIN_POSES} poses")
    measured = model.domain
    if measured is None:
        raise UsageError(
            "the model file stores no measured joint ranges (written before they were "
            "kept): fit it again, or choose the reference poses by hand"
        )
    rng = np.random.default_rng(seed)
    centre, half = (measured.low + measured.high) / 2, INTERIOR * measured.span / 2
    q = centre + half * rng.uniform(-1.0, 1.0, (CANDIDATES, len(centre)))
    return q[farthest_points(predict_at(model, q), n)]


def farthest_points(points: np.ndarray, n: int) -> np.ndarray:
    """Indices of n rows of points (N, 3): the farthest from the centroid, then each the
    farthest from those chosen (greedy maximin)."""
    first = int(np.argmax(np.linalg.norm(points - points.mean(axis=0), axis=1)))
    rows, nearest = [first], np.linalg.norm(points - points[first], axis=1)
    while len(rows) < n:
        rows.append(int(np.argmax(nearest)))
        nearest = np.minimum(nearest, np.linalg.norm(points - points[rows[-1]], axis=1))
    return np.array(rows)
