"""The paper's model: the FK regressors Phi fitted to the tracker by MLS-SVR.

Inputs are the regressors (9)-(11) of the nominal robot's structure (40
columns for a UR5), outputs the tracker's x, y, z; the linear-kernel MLS-SVR
gives Pi of eq. (12), so that p = Phi(q) Pi + b in the tracker frame (m).
Hyperparameters come from the toolbox's default grid by shuffled k-fold CV
over all samples (what its GridMLSSVR does, and what the paper's protocol
amounts to), by k-fold CV grouped by waypoint, or are given.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from calib_lib.calibrate.domain import Domain
from calib_lib.calibrate.models import fields
from calib_lib.calibrate.models.base import require_samples
from calib_lib.errors import DatasetError, UsageError
from calib_lib.io import StaticSamples
from calib_lib.mlssvr import MLSSVR, grid_search
from calib_lib.robot import kinematics
from calib_lib.robot.robots import Robot, robot_to_dict

SEARCHES = ("shuffled", "grouped", "given")


def choose_hyperparameters(phi, xyz, groups, search: str, cv: int, seed: int, path=None):
    """(gamma, lam, table): the best grid point by CV MSE; table has every point.

    path: the samples' file, named by the error when too few folds can be formed.
    """
    if search not in ("shuffled", "grouped"):
        raise ValueError(f"search: expected one of {', '.join(SEARCHES)}, got {search!r}")
    if cv < 2:
        raise UsageError(f"cv={cv}: the search needs at least 2 folds")
    folds = min(cv, len(np.unique(groups)) if search == "grouped" else len(phi))
    if folds < 2:
        what = "groups" if search == "grouped" else "samples"
        raise DatasetError(
            path, f"search {search!r}: needs at least 2 folds, the {what} allow {folds}"
        )
    result = grid_search(
        phi,
        xyz,
        kernel="linear",
        cv=folds,
        folds=search,
        groups=groups if search == "grouped" else None,
        seed=seed if search == "shuffled" else None,
        progress=False,
    )
    return result.best["gamma"], result.best["lam"], result.table


@dataclass(frozen=True, eq=False)
class RegressionModel:
    """p = Phi(q) @ coef + bias in the tracker frame (m); coef is the paper's Pi."""

    robot: Robot
    coef: np.ndarray
    bias: np.ndarray
    gamma: float
    lam: float
    search: str
    search_table: pd.DataFrame | None = None
    domain: Domain | None = None  # the fitted samples' joint ranges (None: an older file)
    method = "mlssvr"

    @classmethod
    def fit(
        cls,
        samples: StaticSamples,
        robot: Robot,
        search: str = "shuffled",
        gamma: float | None = None,
        lam: float | None = None,
        cv: int = 10,
        seed: int = 0,
    ) -> RegressionModel:
        """Fit Pi by MLS-SVR; search is shuffled | grouped | given (then gamma, lam)."""
        require_samples(samples, 3, "the MLS-SVR fit")
        phi = kinematics.regressor_matrix(robot, samples.q)
        table = None
        if search == "given":
            if gamma is None or lam is None:
                raise ValueError("search 'given': pass gamma and lam")
        else:
            gamma, lam, table = choose_hyperparameters(
                phi, samples.xyz, samples.group, search, cv, seed, samples.path
            )
        estimator = MLSSVR(gamma=gamma, lam=lam, kernel="linear").fit(phi, samples.xyz)
        return cls(
            robot=robot,
            coef=estimator.coef_,
            bias=estimator.b_,
            gamma=float(gamma),
            lam=float(lam),
            search=search,
            search_table=table,
            domain=Domain.of(samples.q),
        )

    def predict(self, q) -> np.ndarray:
        """Tool positions (N, 3) in m in the tracker frame for q (N, n) in rad."""
        return kinematics.regressor_matrix(self.robot, q) @ self.coef + self.bias

    def coefficients(self) -> pd.DataFrame:
        """Pi with one row per regressor (m) and the bias row."""
        names = kinematics.regressor_names(self.robot) + ["bias b"]
        return pd.DataFrame(
            np.vstack([self.coef, self.bias]), index=names, columns=["x_m", "y_m", "z_m"]
        )

    def to_dict(self) -> dict:
        return {
            "method": self.method,
            "robot": robot_to_dict(self.robot),
            "regressors": kinematics.regressor_names(self.robot),
            "coef_m": self.coef.tolist(),
            "bias_m": self.bias.tolist(),
            "gamma": self.gamma,
            "lam": self.lam,
            "search": self.search,
            **({} if self.domain is None else {"domain": self.domain.to_dict()}),
        }

    @classmethod
    def from_dict(cls, spec: dict) -> RegressionModel:
        """The model of ``to_dict``; ModelFileError for a value it cannot be."""
        robot = fields.robot(spec)
        names = kinematics.regressor_names(robot)
        if fields.value(spec, "regressors") != names:
            raise fields.ModelFileError("regressors: do not match its robot's derivation")
        return cls(
            robot=robot,
            coef=fields.array(spec, "coef_m", (len(names), 3), fields.MAX_POSITION_M),
            bias=fields.array(spec, "bias_m", (3,), fields.MAX_POSITION_M),
            gamma=fields.number(spec, "gamma", 0.0, np.inf),
            lam=fields.number(spec, "lam", 0.0, np.inf),
            search=fields.choice(spec, "search", SEARCHES),
            domain=fields.domain(spec, "domain", robot.n_joints),
        )
