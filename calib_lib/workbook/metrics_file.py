"""metrics.json: its schema, its one writer and its one reader.

A run's steps each add their sections; the pipeline adds ``provenance`` last.
Statistics are in micrometres (``calib_lib.evaluate.metrics.error_stats``).

Top-level keys (``SECTIONS``):

- ``dataset``, ``data`` (simulated | measured), ``robot``, ``citation``;
- ``sync`` (recordings): ``offset_s``, ``drift_ppm``, ``static_count``;
- ``table3``: {uncalibrated, calibrated}: {mae_um, sigma_um}: {x, y, z, mean},
  and ``table3_protocol``;
- ``holdout``: {model: error statistics} on held-out samples,
  ``holdout_protocol`` and ``holdout_folds`` (its number of test folds);
- ``hyperparameters``: the paper-protocol MLS-SVR's gamma, lam, search;
- ``beyond``: step 04's extra results (compliance, identifiability,
  compensation, noise floor);
- ``plausibility``: step 04's implausible fitted values, a list of
  ``calibrate.plausibility_findings.Finding.to_dict`` (empty: none);
- ``iso9283`` (ISO 9283 tests): one record per pose and stage (mm), the
  columns of iso9283.csv;
- ``provenance``: ``calib_lib.workbook.provenance.record``.
"""

from __future__ import annotations

import json
from pathlib import Path

from calib_lib.errors import DatasetError
from calib_lib.files import write_text

SECTIONS = (
    "dataset",
    "data",
    "robot",
    "citation",
    "sync",
    "table3",
    "table3_protocol",
    "holdout",
    "holdout_protocol",
    "holdout_folds",
    "hyperparameters",
    "beyond",
    "plausibility",
    "iso9283",
    "provenance",
)
MERGED = ("holdout",)  # sections that steps extend rather than replace


def read(path) -> dict:
    """The content of a metrics.json; DatasetError when missing or not a metrics file."""
    path = Path(path)
    try:
        content = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DatasetError(path, "metrics.json not found (has the run finished?)") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise DatasetError(path, f"not a readable metrics.json ({err})") from None
    if not isinstance(content, dict) or not set(content) <= set(SECTIONS):
        raise DatasetError(path, "not a metrics.json of the workbook (unknown sections)")
    return content


def read_if_present(path) -> dict:
    """``read``, or {} when there is no such file yet."""
    return read(path) if Path(path).is_file() else {}


def update(path, **sections) -> Path:
    """Add sections to metrics.json (``holdout`` entries are merged); keys sorted."""
    unknown = sorted(set(sections) - set(SECTIONS))
    if unknown:
        raise ValueError(f"metrics.json has no section {', '.join(unknown)}")
    content = read_if_present(path)
    for key, value in sections.items():
        if key in MERGED:
            content.setdefault(key, {}).update(value)
        else:
            content[key] = value
    return write_text(path, json.dumps(content, indent=2, sort_keys=True) + "\n")


def compared(metrics: dict) -> dict:
    """{model: held-out statistics} of every model the run compared (um): ``holdout`` and
    step 04's geometric+compliance (in ``beyond``), the candidates of
    ``evaluate.recommendation``."""
    found = dict(metrics.get("holdout") or {})
    extra = (metrics.get("beyond") or {}).get("geometric_compliance_holdout")
    if extra is not None:
        found["geometric+compliance"] = extra
    return found
