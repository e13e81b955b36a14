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

from collections.abc import Mapping
from pathlib import Path

from calib_lib.calibrate.models import fields
from calib_lib.calibrate.models.fields import ModelFileError
from calib_lib.errors import DatasetError
from calib_lib.files import write_json
from calib_lib.io import StaticSamples
from calib_lib.lazy import entries
from calib_lib.reading import load_json

#: method name -> (module of this package, model class); each module is imported
#: when its class is first asked for, so a command that uses one method does not
#: import the others (the MLS-SVR brings scikit-learn, ``auto`` its selection)
_CLASSES = {
    "nominal": ("nominal", "NominalModel"),
    "mlssvr": ("regression", "RegressionModel"),
    "geometric": ("geometric", "GeometricModel"),
    "hybrid": ("hybrid", "HybridModel"),
    "auto": ("auto", "AutoModel"),
}
#: the other public names, by the module that holds them
_NAMES = {cls: module for module, cls in _CLASSES.values()} | {
    "predict_at": "base",
    "predict_samples": "base",
}


__getattr__, __dir__ = entries(__name__, {n: f"{__name__}.{m}" for n, m in _NAMES.items()})


class _Methods(Mapping):
    """Method name -> model class, the class imported on first use."""

    def __getitem__(self, method: str):
        return __getattr__(_CLASSES[method][1])

    def __iter__(self):
        return iter(_CLASSES)

    def __len__(self) -> int:
        return len(_CLASSES)

    def __repr__(self) -> str:
        return f"METHODS({', '.join(_CLASSES)})"


METHODS = _Methods()

__all__ = ["METHODS", *_NAMES, "fit", "from_dict", "load", "save"]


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
