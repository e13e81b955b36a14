"""What every calibration model shares: it is fitted to static samples.

A model is fitted with ``fit(samples, robot, **options)`` to the static
samples of ``calib_lib.io.StaticSamples`` and predicts tool positions in the
tracker frame with ``predict(q)``; ``to_dict()`` gives a JSON-ready
description from which ``calib_lib.calibrate.models.from_dict`` rebuilds it.
"""

from __future__ import annotations

from calib_lib.errors import DatasetError
from calib_lib.io import StaticSamples


def require_samples(samples: StaticSamples, needed: int, what: str) -> None:
    """DatasetError naming the samples' file when there are fewer than ``needed`` for ``what``."""
    if len(samples) < needed:
        raise DatasetError(
            samples.path, f"{what} needs at least {needed} static samples, got {len(samples)}"
        )
