"""Calibration models with one interface: fit, predict, to_dict / from_dict.

- ``nominal``: nominal FK with the dataset's tool offset plus the best-fit
  rigid transform from robot base to tracker (the "Uncalibrated" column);
- ``mlssvr``: the paper's MLS-SVR on the FK regressors;
- ``geometric``: identifiable geometric parameters (chain, base transform,
  tool point, optional joint compliance and error terms: joint-periodic,
  temperature, base drift) by nonlinear least squares;
- ``hybrid``: the geometric model plus an rbf MLS-SVR on its residuals;
- ``auto``: the error terms (compliance, thermal growth, drift, joint-periodic
  errors, the kernel residual) chosen by grouped CV inside the training data.

Files: ``save`` writes a model's ``to_dict`` as JSON, a geometric part as
version 2 of ``geometric_file`` (its structure and its fit apart); ``load``
also reads the files of version 1 (``tests/data/models``).
"""

from __future__ import annotations

from pathlib import Path

from calib_lib.calibrate.models import fields
from calib_lib.calibrate.models.auto import AutoModel
from calib_lib.calibrate.models.base import predict_at, predict_samples
from calib_lib.calibrate.models.fields import ModelFileError
from calib_lib.calibrate.models.geometric import GeometricModel
from calib_lib.calibrate.models.hybrid import HybridModel
from calib_lib.calibrate.models.nominal import NominalModel
from calib_lib.calibrate.models.regression import RegressionModel
from calib_lib.errors import DatasetError
from calib_lib.files import write_json
from calib_lib.io import StaticSamples
from calib_lib.reading import load_json

METHODS = {
    "nominal": NominalModel,
    "mlssvr": RegressionModel,
    "geometric": GeometricModel,
    "hybrid": HybridModel,
    "auto": AutoModel,
}

__all__ = ["METHODS", "fit", "from_dict", "load", "predict_at", "predict_samples", "save"]


def fit(method: str, samples: StaticSamples, robot, **options):
    """Fit a model of the given method to static samples of a robot."""
    if method not in METHODS:
        raise ValueError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
    return METHODS[method].fit(samples, robot, **options)


def from_dict(spec: dict):
    """Rebuild a model from its ``to_dict()``; ModelFileError for content it cannot be."""
    method = fields.choice(spec, "method", tuple(METHODS))
    return METHODS[method].from_dict(spec)


def save(model, path) -> Path:
    """Write a model as JSON (staged, then renamed: ``calib_lib.files.write_json``)."""
    return write_json(path, model.to_dict(), indent=1, sort_keys=False)


def load(path):
    """A model from a JSON file of ``save``; DatasetError naming the file when it is not one."""
    path = Path(path)
    spec = load_json(path, "model file")
    try:
        return from_dict(spec)
    except ModelFileError as err:
        raise DatasetError(path, f"not a model file of calib fit ({err})") from None
