"""Whether the measured poses support what a model is asked: regressor rank, workspace.

- ``regressor_rank``: the rank of the paper's FK regressors on the measured
  poses. The MLS-SVR has one coefficient per regressor; the x, y and z blocks
  share functions (the constant 1 in each), so the rank is counted over the
  distinct regressor functions, their columns scaled to unit length, with the
  relative singular-value tolerance of ``calibrate.identifiability``.
  Directions below it are set by the regularisation, not by the data.
- ``outside_measured``: poses with a joint angle outside the range measured.
"""

from __future__ import annotations

import numpy as np

from calib_lib.robot import kinematics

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
    q_measured, q_new = np.atleast_2d(q_measured), np.atleast_2d(q_new)
    low, high = q_measured.min(axis=0), q_measured.max(axis=0)
    return ((q_new < low) | (q_new > high)).any(axis=1)
