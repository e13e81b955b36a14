"""Whether the measured poses support what a model is asked: regressor rank, workspace.

- ``regressor_rank``: the rank of the paper's FK regressors on the measured
  poses. The MLS-SVR has one coefficient per regressor; the x, y and z blocks
  share functions (the constant 1 in each), so the rank is counted over the
  distinct regressor functions, their columns scaled to unit length, with the
  relative singular-value tolerance of ``calibrate.identifiability``.
  Directions below it are set by the regularisation, not by the data.
- ``outside_measured``: poses with a joint angle outside the range measured
  (``calibrate.domain``'s rule);
- ``ranges_table``: a model's measured joint ranges beside the robot's joint
  limits, and the lowest joint-periodic order each range holds beyond itself.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from calib_lib.calibrate.domain import Domain
from calib_lib.robot import kinematics

if TYPE_CHECKING:
    import pandas as pd

RANK_TOL = 1e-3  # relative singular value, as calibrate.identifiability.DEFAULT_TOL


def regressor_rank(robot, q, tol: float = RANK_TOL) -> tuple[int, int]:
    """(rank, number of distinct regressor functions) of Phi at joint angles q (N, 6) rad."""
    functions = [name.split(":", 1)[1] for name in kinematics.regressor_names(robot)]
    distinct = list(dict.fromkeys(functions))
    columns = kinematics.regressor_matrix(robot, np.atleast_2d(q))[
        :, [functions.index(f) for f in distinct]
    ]
    norms = np.linalg.norm(columns, axis=0)
    scaled = columns / np.where(norms > 0, norms, 1.0)
    singular = np.linalg.svd(scaled, compute_uv=False)
    rank = int((singular > tol * singular[0]).sum()) if singular.size and singular[0] > 0 else 0
    return rank, len(distinct)


def outside_measured(q_measured, q_new) -> np.ndarray:
    """Per row of q_new (M, 6) rad: True when a joint lies outside the measured [min, max]."""
    return Domain.of(q_measured).outside(q_new)


def ranges_table(measured: Domain, robot) -> pd.DataFrame:
    """One row per joint: measured low, high and span (deg), the robot's limits (deg; NaN
    where unknown or unlimited) and the lowest joint-periodic order that holds outside the
    range (``Domain.admits``; 0 for a joint that did not move)."""
    import pandas as pd

    limits = np.full((len(measured.low), 2), np.nan)
    if robot.joint_limits is not None:
        limits = np.array(robot.joint_limits, dtype=float)
        limits[~np.isfinite(limits)] = np.nan
    moved = measured.span > 0
    return pd.DataFrame(
        {
            "measured_low_deg": np.degrees(measured.low),
            "measured_high_deg": np.degrees(measured.high),
            "span_deg": np.degrees(measured.span),
            "limit_low_deg": np.degrees(limits[:, 0]),
            "limit_high_deg": np.degrees(limits[:, 1]),
            "periodic_from_order": [
                measured.lowest_order(j) if m else 0 for j, m in enumerate(moved, start=1)
            ],
        },
        index=pd.Index([f"q{j}" for j in range(1, len(measured.low) + 1)], name="joint"),
    )
