"""Model files: the geometric spec of version 2 (structure, fit) and the reader of version 1.

tests/data/models holds files of version 1 written by the code before version 2
(commit 395049a), and their predictions at ten joint vectors made by that code.
"""

import copy
import json
from pathlib import Path

import numpy as np
import pytest

from calib_lib.calibrate import models
from calib_lib.calibrate.terms import Terms
from calib_lib.errors import DatasetError

#: tests/data/models, wherever below tests/ this file lives
DATA = next(p / "data/models" for p in Path(__file__).parents if (p / "data/models").is_dir())
RECORD = json.loads((DATA / "predictions-v1.json").read_text())
CONDITIONS = tuple(np.array(RECORD[key]) for key in ("q", "temperature_c", "time_s"))
#: where a key of version 1 lives in version 2
PLACE = {
    "harmonics": ("structure", "terms"),
    "temperature": ("structure", "terms"),
    "reference_temperature_c": ("structure",),
    "reference_time_s": ("structure",),
    "n_fitted": ("fit",),
    "names": ("fit",),
    "values": ("fit",),
    "reasons": ("fit",),
    "std_errors": ("fit",),
}


def _spec(name: str) -> dict:
    return json.loads((DATA / f"{name}-v1.json").read_text())


def _changed(spec: dict, change: dict) -> dict:
    """A copy of a version-2 spec with the keys of ``change`` (named as in version 1) set."""
    spec = copy.deepcopy(spec)
    for key, value in change.items():
        part = spec
        for name in PLACE[key]:
            part = part[name]
        part[key] = value
    return spec


@pytest.mark.parametrize("name", ["plain", "geometric", "hybrid", "auto"])
def test_files_of_version_1_predict_as_before_and_as_their_version_2(name, tmp_path):
    """Read today: the predictions of the code that wrote them (1e-12 m); written again,
    version 2, read back: the same predictions and terms."""
    old = models.load(DATA / f"{name}-v1.json")
    predicted = models.predict_at(old, *CONDITIONS)
    np.testing.assert_allclose(predicted, RECORD[name], rtol=0, atol=1e-12)
    path = models.save(old, tmp_path / "v2.json")
    new = models.load(path)
    np.testing.assert_allclose(models.predict_at(new, *CONDITIONS), predicted, rtol=0, atol=1e-12)
    assert new.terms == old.terms and new.method == old.method
    spec = json.loads(path.read_text())
    geometric = spec.get("model", spec)
    geometric = geometric.get("geometric", geometric)
    assert geometric["version"] == 2 and set(geometric) == {"method", "version", "structure", "fit"}


def test_the_full_geometric_file_of_version_1_keeps_every_part():
    """Terms, references, probe, robust loss, outliers and fixed parameters read from the
    flat keys; its orientations as before; version 2 holds the same values."""
    old = models.load(DATA / "geometric-v1.json")
    spec = _spec("geometric")
    harmonics = ((1, 13), (2, 26))
    assert old.terms == Terms(compliance=True, temperature=True, drift=True, harmonics=harmonics)
    assert old.measurement.reference_temperature == spec["reference_temperature_c"]
    assert old.measurement.reference_time == spec["reference_time_s"]
    assert old.robust == "soft_l1" and old.outliers.tolist() == [15] and old.n_fitted == 39
    assert np.isnan(old.std_errors).sum() == len(old.reasons) == np.count_nonzero(~old.free)
    np.testing.assert_allclose(
        old.predict_orientation(CONDITIONS[0], CONDITIONS[2]),
        RECORD["geometric_orientation"],
        rtol=0,
        atol=1e-12,
    )
    new = models.from_dict(json.loads(json.dumps(old.to_dict())))
    for name in ("values", "free", "std_errors", "outliers"):
        np.testing.assert_array_equal(getattr(new, name), getattr(old, name))
    for name in ("reasons", "sigma_m", "sigma_rad", "n_fitted", "robust", "names"):
        assert getattr(new, name) == getattr(old, name)
    for name in ("rotation0", "probe_rotation0"):
        pair = getattr(new.measurement, name), getattr(old.measurement, name)
        np.testing.assert_array_equal(*pair)


@pytest.mark.parametrize("version", [1, 2])
@pytest.mark.parametrize(
    "change, message",
    [
        ({"harmonics": [[7, 13]]}, "joint 7"),
        ({"harmonics": [[1, 13, 2]]}, "pair"),
        ({"harmonics": "13"}, "pair"),
        ({"harmonics": [[1, 13]]}, "names"),
        ({"temperature": "yes"}, "temperature"),
        ({"reference_temperature_c": None}, "reference_temperature_c"),
        ({"reference_temperature_c": 10000.5}, r"10000\.5 is not within \[-273\.15, 10000\]"),
        ({"reference_time_s": -1.5e12}, r"-1\.5e\+12 is not within \[-1e\+12, 1e\+12\]"),
        ({"n_fitted": 10**9 + 1}, r"n_fitted: expected whole numbers in \[0, 1000000000\]"),
        ({"names": ["d1"]}, r"names: do not match the geometric model's parameters\)$"),
    ],
)
def test_damaged_model_files_are_one_line_errors(tmp_path, version, change, message):
    spec = _spec("geometric") | change
    if version == 2:
        spec = _changed(models.load(DATA / "geometric-v1.json").to_dict(), change)
    path = tmp_path / "damaged.json"
    path.write_text(json.dumps(spec))
    with pytest.raises(DatasetError, match=message) as err:
        models.load(path)
    assert "\n" not in str(err.value)


def test_a_file_of_version_1_before_the_terms_and_the_optional_keys():
    """Written before the error terms (no harmonics, temperature, drift, references) and
    without the keys of later options (outliers, sigma_rad, robust, probe_rotation0,
    reasons): the model without terms, no outliers, NaN, no robust loss, no probe."""
    later = ("harmonics", "temperature", "drift", "reference_temperature_c", "reference_time_s")
    later += ("outliers", "sigma_rad", "robust", "probe_rotation0", "reasons")
    spec = {key: value for key, value in _spec("plain").items() if key not in later}
    again = models.from_dict(spec)
    assert again.terms == Terms() and again.conditions == ()
    assert again.outliers.size == 0 and np.isnan(again.sigma_rad) and again.reasons == {}
    assert again.robust == "" and again.measurement.probe_rotation0 is None
    np.testing.assert_allclose(again.predict(CONDITIONS[0]), RECORD["plain"], rtol=0, atol=1e-12)


def test_damaged_values_of_version_2():
    """Every key of version 2 is needed; a fixed parameter's standard error is null, a
    negative one refused; reasons are texts; a geometric model has no kernel residual;
    versions are 1 and 2."""
    spec = models.load(DATA / "plain-v1.json").to_dict()
    errors = list(spec["fit"]["std_errors"])
    errors[next(i for i, v in enumerate(errors) if v is not None)] = -1e-6
    values = list(spec["fit"]["values"])
    values[0] = float("nan")
    kernel = copy.deepcopy(spec)
    kernel["structure"]["terms"]["kernel"] = True
    without = copy.deepcopy(spec)
    del without["fit"]["outliers"]
    for damaged, message in (
        (_changed(spec, {"values": values}), r"^values: holds a value that is not finite$"),
        (_changed(spec, {"reasons": {"d1": 3}}), r"^reasons: expected an object of texts$"),
        (_changed(spec, {"std_errors": errors}), r"^std_errors: a standard error is negative$"),
        (kernel, r"^terms: a geometric model has no kernel residual$"),
        (without, r"^missing key 'outliers'$"),
        (spec | {"version": 3}, r"^version: 3 is not one of 1, 2$"),
        ({k: v for k, v in spec.items() if k != "fit"}, r"^missing key 'fit'$"),
    ):
        with pytest.raises(models.ModelFileError, match=message):
            models.from_dict(damaged)
