"""The ``auto`` method: error terms chosen by grouped CV, then fitted on all samples.

``calib_lib.calibrate.selection.select_terms`` chooses the terms on the
training samples only; the model with them is a ``GeometricModel`` or, when
the kernel residual earns its place, a ``HybridModel``. Scored by an outer
cross-validation (``evaluate.validation``), the whole procedure is repeated
inside every training part, so the held-out figure of ``auto`` is honest.

``selection`` imports the models' modules, so this module only uses it at
call time (the two import each other).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits

from calib_lib.calibrate import selection
from calib_lib.calibrate.domain import Domain
from calib_lib.calibrate.models import fields
from calib_lib.calibrate.models.base import require_samples
from calib_lib.calibrate.models.geometric import GeometricModel
from calib_lib.calibrate.models.hybrid import HybridModel
from calib_lib.calibrate.terms import Terms
from calib_lib.errors import DatasetError
from calib_lib.io import StaticSamples
from calib_lib.robot.robots import Robot


@dataclass(frozen=True, eq=False)
class AutoModel:
    """The model of the chosen terms, with the evidence of the choice.

    Attributes:
        selection: the chosen terms and every candidate's inner-CV score.
        model: the fitted GeometricModel or HybridModel of those terms.
    """

    selection: selection.Selection
    model: GeometricModel | HybridModel
    method = "auto"

    @property
    def robot(self) -> Robot:
        return self.model.robot

    @property
    def geometric(self) -> GeometricModel:
        return getattr(self.model, "geometric", self.model)

    @property
    def domain(self) -> Domain | None:
        """The measured ranges of the fitted samples (``calibrate.domain``)."""
        return self.model.domain

    @property
    def terms(self) -> Terms:
        return self.selection.terms

    @property
    def conditions(self) -> tuple[str, ...]:
        """The sample conditions ``predict`` uses (those of the chosen terms)."""
        return self.model.conditions

    @classmethod
    def fit(
        cls,
        samples: StaticSamples,
        robot: Robot,
        seed: int = 0,
        inner_folds: int | None = None,
        kernel: bool = True,
        allowed=None,
    ) -> AutoModel:
        """Choose the terms by grouped CV on ``samples``, then fit them to all of them.

        Args:
            seed, inner_folds: the inner grouped folds of the choice
                (default ``selection.INNER_FOLDS``; at most one per group: fewer
                groups, e.g. the training part of an outer fold, give fewer folds).
            kernel: consider the kernel residual.
            allowed: the term families that may be chosen (default all of
                ``selection.FAMILIES``).
        """
        groups = len(np.unique(samples.group))
        if groups < 2:
            raise DatasetError(
                samples.path, f"the auto method needs at least 2 groups of samples, got {groups}"
            )
        inner_folds = min(inner_folds or selection.INNER_FOLDS, groups)
        require_samples(samples, 3 * inner_folds, "the auto method")
        with threadpool_limits(1, user_api="blas"):  # many small solves: threads only compete
            return cls._fit(samples, robot, seed, inner_folds, kernel, allowed)

    @classmethod
    def _fit(cls, samples, robot, seed, inner_folds, kernel, allowed) -> AutoModel:
        chosen = selection.select_terms(
            samples,
            robot,
            seed,
            inner_folds,
            kernel=kernel,
            allowed=selection.FAMILIES if allowed is None else tuple(allowed),
        )
        return cls(chosen, fit_terms(samples, robot, chosen.terms, chosen.kernel))

    def predict(self, q, temperature=None, time=None) -> np.ndarray:
        """Tool positions (N, 3) in m in the tracker frame for q (N, n) in rad.

        temperature (deg C) and time (s): conditions of the chosen terms.
        """
        return self.model.predict(q, temperature, time)

    def to_dict(self) -> dict:
        return {
            "method": self.method,
            "terms": self.terms.to_dict(),
            "steps": self.selection.steps,
            "model": self.model.to_dict(),
        }

    @classmethod
    def from_dict(cls, spec: dict) -> AutoModel:
        """The model of ``to_dict``; ModelFileError for a value it cannot be."""
        inner = fields.value(spec, "model")
        kind = fields.choice(inner, "method", ("geometric", "hybrid"))
        model = (GeometricModel if kind == "geometric" else HybridModel).from_dict(inner)
        terms = fields.terms(spec, "terms", model.robot.n_joints)
        if terms != model.terms:
            raise fields.ModelFileError("terms: do not match the fitted model's terms")
        steps = spec.get("steps", [])
        if not isinstance(steps, list) or not all(isinstance(s, dict) for s in steps):
            raise fields.ModelFileError("steps: expected a list of objects")
        return cls(selection.Selection(terms, steps), model)


def fit_terms(samples: StaticSamples, robot: Robot, terms: Terms, kernel=None):
    """The GeometricModel (or HybridModel with the kernel) of ``terms`` fitted to samples.

    kernel: the kernel residual's gamma, lam and p (None: searched here).
    """
    options = terms.geometric_options()
    if terms.kernel:
        return HybridModel.fit(samples, robot, **(kernel or {}), **options)
    return GeometricModel.fit(samples, robot, **options)
