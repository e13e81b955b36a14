"""Hybrid calibration: the geometric model plus an rbf MLS-SVR on its residuals.

The geometric model (``models.geometric``) takes what physics explains; an
rbf-kernel MLS-SVR (``calib_lib.mlssvr``) maps the joint angles (rad) to the
remaining x, y, z residual (m), for the level III errors no parameter
describes (gear transmission errors, elasticity beyond the lumped model,
tracker-frame distortions). Its hyperparameters come from the grouped-CV search
of ``models.kernel_residual``, which also fits it (exact, or through landmarks
for many samples). The residual targets are those of the geometric fit to all
training samples.

A model read from a file predicts with numpy alone (``mlssvr.dual``): the
fitting modules (pandas, scikit-learn) load only when a model is fitted.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from threadpoolctl import threadpool_limits

from calib_lib.calibrate.domain import Domain
from calib_lib.calibrate.models import fields
from calib_lib.calibrate.models.base import StaticSamples, predict_samples, require_samples
from calib_lib.calibrate.models.fields import KERNEL_SCALE as SCALE
from calib_lib.calibrate.models.geometric import GeometricModel
from calib_lib.calibrate.terms import Terms
from calib_lib.mlssvr.dual import DualMLSSVR
from calib_lib.robot.robots import Robot

if TYPE_CHECKING:  # the fits import these; a model read from a file predicts without them
    from calib_lib.calibrate.models.kernel_residual import KernelSearch
    from calib_lib.mlssvr import MLSSVR


@dataclass(frozen=True, eq=False)
class HybridModel:
    """p = geometric(q) + w(q) Q MLS-SVR(q) / 1000 (m, tracker frame; Q = I as fitted).

    w(q) = 1 inside the measured joint ranges, fading to 0 outside them
    (``Domain.kernel_weight``; 1 everywhere for a file without a domain).

    Attributes:
        geometric: the fitted geometric model.
        svr: the fitted rbf MLS-SVR (inputs q in rad, outputs residual in mm), a
            DualMLSSVR when read from a file; ``hyperparameters`` gives its gamma,
            lam and p.
        search: the hyperparameter search (or None when they were given).
        residual_rotation: Q (3, 3), which turns the residual from the tracker
            frame of the fit into that of a later session (``registration``);
            None (the identity) for the fitted model.
    """

    geometric: GeometricModel
    svr: MLSSVR | DualMLSSVR
    search: KernelSearch | None = None
    residual_rotation: np.ndarray | None = None
    method = "hybrid"

    @property
    def robot(self) -> Robot:
        return self.geometric.robot

    @property
    def terms(self) -> Terms:
        """The geometric part's terms, with the kernel residual."""
        return replace(self.geometric.terms, kernel=True)

    @property
    def conditions(self) -> tuple[str, ...]:
        """The sample conditions ``predict`` uses (those of the geometric part)."""
        return self.geometric.conditions

    @property
    def domain(self) -> Domain | None:
        """The measured ranges (those of the geometric part's samples, ``calibrate.domain``)."""
        return self.geometric.domain

    @classmethod
    def fit(
        cls,
        samples: StaticSamples,
        robot: Robot,
        compliance: bool = False,
        robust: bool | str = False,
        cv: int = 3,
        gamma: float | None = None,
        lam: float | None = None,
        p: float | None = None,
        **terms,
    ) -> HybridModel:
        """Fit the geometric model, then the MLS-SVR to its residuals.

        Args:
            compliance, robust: options of the geometric model; ``terms``: its
                error terms (harmonics, temperature, drift).
            cv: grouped CV folds of the hyperparameter search.
            gamma, lam, p: give all three to skip the search.
        """
        require_samples(samples, 10, "the hybrid model")
        # one BLAS thread: the many small eigendecompositions of the search run
        # 10-20x faster than with threads competing for two cores
        with threadpool_limits(1, user_api="blas"):
            geometric = GeometricModel.fit(
                samples, robot, robust=robust, compliance=compliance, **terms
            )
            return cls._fit(geometric, samples, cv, gamma, lam, p)

    @classmethod
    def _fit(cls, geometric, samples, cv, gamma, lam, p) -> HybridModel:
        from calib_lib.calibrate.models import kernel_residual

        inliers = samples.subset(np.setdiff1d(np.arange(len(samples)), geometric.outliers))
        q = inliers.q
        residual_m = inliers.xyz - predict_samples(geometric, inliers)
        search = None
        if gamma is None or lam is None or p is None:
            search = kernel_residual.kernel_search(q, residual_m, inliers.group, cv)
            gamma, lam, p = search.best["gamma"], search.best["lam"], search.best["p"]
        hyperparameters = {"gamma": gamma, "lam": lam, "p": p}
        landmarks = kernel_residual.landmarks_of(q)
        svr = kernel_residual.fit_svr(q, residual_m * SCALE, hyperparameters, landmarks)
        return cls(geometric, svr, search)

    def predict(self, q, temperature=None, time=None) -> np.ndarray:
        """Tool positions (N, 3) in m in the tracker frame for q (N, n) in rad.

        temperature (deg C) and time (s): conditions of the geometric part's terms.
        """
        q = np.atleast_2d(np.asarray(q, dtype=float))
        residual = self.svr.predict(q) / SCALE
        if self.domain is not None:  # the correction fades outside the measured range
            residual *= self.domain.kernel_weight(q)[:, None]
        if self.residual_rotation is not None:
            residual = residual @ self.residual_rotation.T
        return self.geometric.predict(q, temperature, time) + residual

    @property
    def hyperparameters(self) -> dict:
        return {"gamma": self.svr.gamma, "lam": self.svr.lam, "p": self.svr.p}

    def to_dict(self) -> dict:
        """The model's spec; "residual_rotation" only for a re-registered model."""
        spec = {
            "method": self.method,
            "geometric": self.geometric.to_dict(),
            "svr": {
                **self.hyperparameters,
                "kernel": "rbf",
                "residual_unit": "mm",
                "X_fit": self.svr.X_fit_.tolist(),
                "alpha": self.svr.alpha_.tolist(),
                "b": self.svr.b_.tolist(),
            },
        }
        if self.residual_rotation is not None:
            spec["residual_rotation"] = self.residual_rotation.tolist()
        return spec

    @classmethod
    def from_dict(cls, spec: dict) -> HybridModel:
        """The model of ``to_dict``; ModelFileError for a value it cannot be."""
        geometric = GeometricModel.from_dict(fields.value(spec, "geometric"))
        s = fields.value(spec, "svr")
        fields.choice(s, "kernel", ("rbf",))
        fields.choice(s, "residual_unit", ("mm",))
        x_fit = fields.array(s, "X_fit", (None, geometric.robot.n_joints), fields.MAX_ANGLE_RAD)
        svr = DualMLSSVR(
            x_fit,
            fields.array(s, "alpha", (len(x_fit), 3)),
            fields.array(s, "b", (3,), fields.MAX_POSITION_M * SCALE),
            gamma=fields.number(s, "gamma", 0.0, np.inf),
            lam=fields.number(s, "lam", 0.0, np.inf),
            kernel="rbf",
            p=fields.number(s, "p", 0.0, np.inf),
        )
        turned = None
        if spec.get("residual_rotation") is not None:
            turned = fields.rotation(spec, "residual_rotation")
        return cls(geometric, svr, residual_rotation=turned)
