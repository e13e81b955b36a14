"""The geometric model's spec in a model file: version 2, and the reader of version 1.

Version 2 (``to_dict``) holds the structure and the fit apart, as the model
does::

    {"method": "geometric", "version": 2,
     "structure": {"robot", "rotation0", "terms" (``Terms.to_dict``),
                   "reference_temperature_c", "reference_time_s",
                   "probe_rotation0" (null: positions only)},
     "fit": {"names", "values", "free", "std_errors" (null: a fixed parameter),
             "reasons", "sigma_m" (m), "sigma_rad" (rad; null: positions only),
             "n_fitted", "outliers", "robust"},
     "domain": the joint ranges and conditions of the fitted samples
               (``Domain.to_dict``; absent from files written before it)}

Version 1 (no "version" key: the files written before it) has the same
values side by side at the top, the terms as the keys compliance,
harmonics, temperature and drift; the keys added during its life
(outliers, robust, probe_rotation0, sigma_rad, the terms but compliance,
the references, reasons) may be absent: none of their kind. ``upgraded``
puts such a spec in the layout of version 2; one reader (``read``) then
checks every value, the terms through ``Terms.from_dict`` as the ``auto``
model's do.
"""

from __future__ import annotations

import numpy as np

from calib_lib.calibrate.measurement import MeasurementModel
from calib_lib.calibrate.models import fields
from calib_lib.calibrate.residuals import LOSSES
from calib_lib.calibrate.terms import SWITCHES
from calib_lib.robot.robots import robot_to_dict

VERSION = 2
STRUCTURE = ("robot", "rotation0", "reference_temperature_c", "reference_time_s", "probe_rotation0")
FIT = (
    "names", "values", "free", "std_errors", "reasons", "sigma_m", "sigma_rad", "n_fitted",
    "outliers", "robust",
)  # fmt: skip
#: version 1: the value of a key that a file written before it was added lacks
ABSENT = {
    "outliers": [],
    "robust": "",
    "probe_rotation0": None,
    "sigma_rad": None,
    "harmonics": [],
    "temperature": False,
    "drift": False,
    "reference_temperature_c": 0.0,
    "reference_time_s": 0.0,
    "reasons": {},
}


def to_dict(model) -> dict:
    """The spec (version 2) of a GeometricModel."""
    structure = model.measurement
    probe = structure.probe_rotation0
    return {
        "method": "geometric",
        "version": VERSION,
        "structure": {
            "robot": robot_to_dict(structure.robot),
            "rotation0": structure.rotation0.tolist(),
            "terms": structure.terms.to_dict(),
            "reference_temperature_c": structure.reference_temperature,
            "reference_time_s": structure.reference_time,
            "probe_rotation0": None if probe is None else probe.tolist(),
        },
        "fit": {
            "names": model.names,
            "values": model.values.tolist(),
            "free": model.free.tolist(),
            "std_errors": [None if np.isnan(v) else float(v) for v in model.std_errors],
            "reasons": model.reasons,
            "sigma_m": model.sigma_m,
            "sigma_rad": None if np.isnan(model.sigma_rad) else model.sigma_rad,
            "n_fitted": model.n_fitted,
            "outliers": model.outliers.tolist(),
            "robust": model.robust,
        },
        **({} if model.domain is None else {"domain": model.domain.to_dict()}),
    }


def upgraded(spec: dict) -> dict:
    """A version-1 spec in the layout of version 2 (its absent keys: ``ABSENT``)."""
    old = {key: value for key, value in ABSENT.items() if key not in spec} | spec
    structure = {key: old[key] for key in STRUCTURE if key in old}
    terms = {key: old[key] for key in (*SWITCHES, "harmonics") if key in old}
    structure["terms"] = terms | {"kernel": False}
    fit = {key: old[key] for key in FIT if key in old}
    return {"method": "geometric", "version": VERSION, "structure": structure, "fit": fit}


def read(spec) -> dict:
    """The fields of a GeometricModel from a spec of version 1 or 2; ModelFileError for a value
    it cannot be."""
    fields.choice(spec, "method", ("geometric",))
    if fields.choice({"version": 1} | spec, "version", (1, VERSION)) == 1:
        spec = upgraded(spec)
    structure = _structure(fields.value(spec, "structure"))
    return {
        "measurement": structure,
        **_fit(fields.value(spec, "fit"), structure.names),
        "domain": fields.domain(spec, "domain", structure.robot.n_joints),
    }


def _structure(spec) -> MeasurementModel:
    robot = fields.robot(spec)
    rotation0 = fields.rotation(spec, "rotation0")
    terms = fields.terms(spec, "terms", robot.n_joints)
    if terms.kernel:
        raise fields.ModelFileError("terms: a geometric model has no kernel residual")
    probe = None
    if fields.value(spec, "probe_rotation0") is not None:
        probe = fields.rotation(spec, "probe_rotation0")
    return MeasurementModel(
        robot=robot,
        rotation0=rotation0,
        terms=terms,
        reference_temperature=fields.number(spec, "reference_temperature_c", -273.15, 1e4),
        reference_time=fields.number(spec, "reference_time_s", -1e12, 1e12),
        probe_rotation0=probe,
    )


def _fit(spec, names: list[str]) -> dict:
    if fields.value(spec, "names") != names:
        raise fields.ModelFileError("names: do not match the geometric model's parameters")
    errors = fields.value(spec, "std_errors")
    fixed = False
    if isinstance(errors, list):  # None: a fixed parameter
        fixed = [v is None for v in errors]
        errors = [0.0 if v is None else v for v in errors]
    std_errors = fields.array({"std_errors": errors}, "std_errors", (len(names),))
    if np.any(std_errors < 0):
        raise fields.ModelFileError("std_errors: a standard error is negative")
    reasons = fields.value(spec, "reasons")
    if not isinstance(reasons, dict) or not all(isinstance(v, str) for v in reasons.values()):
        raise fields.ModelFileError("reasons: expected an object of texts")
    n_fitted = int(fields.integers(spec, "n_fitted", (), 0, 10**9))
    flagged = fields.value(spec, "outliers")  # indices into the n_fitted + len(flagged) samples
    fitting = n_fitted + (len(flagged) if isinstance(flagged, list) else 0)
    sigma_rad = float("nan")
    if fields.value(spec, "sigma_rad") is not None:
        sigma_rad = fields.number(spec, "sigma_rad", 0.0, np.pi)
    return {
        "values": fields.array(spec, "values", (len(names),), fields.MAX_POSITION_M),
        "free": fields.flags(spec, "free", len(names)),
        "std_errors": np.where(fixed, np.nan, std_errors),
        "reasons": dict(reasons),
        "sigma_m": fields.number(spec, "sigma_m", 0.0, fields.MAX_POSITION_M),
        "sigma_rad": sigma_rad,
        "n_fitted": n_fitted,
        "outliers": fields.integers(spec, "outliers", (None,), 0, fitting - 1),
        "robust": fields.choice(spec, "robust", ("", *LOSSES)),
    }
