"""The domain of validity (issue 29): the measured ranges every model stores, the rows it
flags outside them, and the rule for the terms that extrapolate (``calibrate.domain``).

Truth: a UR5 with random geometric errors and joint-periodic errors of joints 1-3. Training
poses cover joint 1 in [-pi, -pi/4]; the test poses lie in [-2 pi, -pi): every one outside.
"""

import dataclasses
import json

import numpy as np
import pytest
from beyond_data import true_robot

from calib_lib.calibrate import harmonic_selection, models
from calib_lib.calibrate.domain import COVERED_PERIODS, KERNEL_MARGIN, Domain
from calib_lib.calibrate.evidence import MIN_GAIN
from calib_lib.calibrate.models import AutoModel, GeometricModel, HybridModel
from calib_lib.calibrate.terms import harmonic_angles
from calib_lib.errors import DatasetError
from calib_lib.io import StaticSamples
from calib_lib.workbook.cli import main

CENTRE = np.array([0.0, -1.2, 1.2, -1.5, -1.57, 0.0])  # rad
HARMONICS = ((1, 15, 1e-4, 0.2), (2, 2, 3e-4, 0.4), (3, 1, 3e-4, 1.0))  # joint, order, rad, phase
NOISE = 15e-6  # m per axis


def _poses(true_model, rng, n, low, high):
    q = CENTRE + rng.uniform(-0.8, 0.8, (n, 6))
    q[:, 0] = rng.uniform(low, high, n)
    xyz = true_model.predict(q) + NOISE * rng.standard_normal((n, 3))
    return StaticSamples(q, xyz, np.arange(n))


@pytest.fixture(scope="module")
def split():
    robot, true_model = true_robot(0)
    true_model = dataclasses.replace(true_model, harmonics=HARMONICS)
    rng = np.random.default_rng(1)
    train = _poses(true_model, rng, 300, -np.pi, -np.pi / 4)
    test = _poses(true_model, rng, 200, -2 * np.pi, -np.pi - 1e-6)
    fitted = {
        "geometric": GeometricModel.fit(train, robot),
        "hybrid": HybridModel.fit(train, robot),
        "auto": AutoModel.fit(train, robot),
    }
    return robot, train, test, fitted


def _error_um(model, data):
    return 1e6 * np.linalg.norm(model.predict(data.q) - data.xyz, axis=1).mean()


def test_every_model_stores_its_training_ranges_and_flags_the_test_rows(split):
    robot, train, test, fitted = split
    fitted["nominal"] = models.fit("nominal", train, robot)
    fitted["mlssvr"] = models.fit("mlssvr", train, robot, search="given", gamma=1e3, lam=1.0)
    for model in fitted.values():
        np.testing.assert_array_equal(model.domain.low, train.q.min(axis=0))
        np.testing.assert_array_equal(model.domain.high, train.q.max(axis=0))
        assert model.domain.outside(test.q).all()
        assert not model.domain.outside(train.q).any()


def test_the_kernel_and_periodic_terms_do_not_run_away_outside(split):
    """Outside the measured range of joint 1 the hybrid and auto models are no worse than
    the geometric one; the same hybrid with its kernel not faded is (the rule is needed)."""
    _, _, test, fitted = split
    geometric = _error_um(fitted["geometric"], test)
    assert _error_um(fitted["hybrid"], test) <= geometric
    assert _error_um(fitted["auto"], test) <= geometric
    unfaded = dataclasses.replace(
        fitted["hybrid"], geometric=dataclasses.replace(fitted["hybrid"].geometric, domain=None)
    )
    assert _error_um(unfaded, test) > geometric


def test_calib_predict_marks_each_row_and_counts_those_outside(split, tmp_path, capsys):
    _, train, test, fitted = split
    model_file = models.save(fitted["auto"], tmp_path / "auto.json")
    joints = tmp_path / "joints.csv"
    q = np.vstack([train.q[:5], test.q])
    joints.write_text(
        "q1,q2,q3,q4,q5,q6\n" + "".join(",".join(f"{v:.17g}" for v in row) + "\n" for row in q)
    )
    out = tmp_path / "positions.csv"
    assert main(["predict", str(model_file), "--joints", str(joints), "--out", str(out)]) == 0
    lines = out.read_text().splitlines()
    assert lines[0] == "x,y,z,inside_measured_range"
    assert [line.rsplit(",", 1)[1] for line in lines[1:]] == ["1"] * 5 + ["0"] * len(test)
    err = capsys.readouterr().err
    assert f"warning: {len(test)} of {len(q)} rows lie outside" in err
    assert f"(joint 1 {len(test)}," in err


def test_a_period_the_range_covers_twice_repeats_outside_a_shorter_one_is_held():
    """harmonic_angles with a domain: order 15 of joint 1 (range 1 rad: 2.4 periods, at least
    COVERED_PERIODS) is evaluated at the reading, order 1 (0.16 periods) at the reading
    clipped into the range."""
    measured = Domain(np.array([-1.0, -2.0]), np.array([0.0, 2.0]), {})
    pairs = ((1, 15), (1, 1), (2, 1))
    coefficients = np.array([1e-4, 2e-4, 3e-4, -1e-4, 5e-5, 6e-5])
    q = np.array([[1.5, 0.3], [-0.5, 3.0]])
    got = harmonic_angles(q, pairs, coefficients, measured)
    held = np.clip(q[:, 0], -1.0, 0.0)
    joint1 = (
        1e-4 * np.sin(15 * q[:, 0])
        + 2e-4 * np.cos(15 * q[:, 0])
        + 3e-4 * np.sin(held)
        - 1e-4 * np.cos(held)
    )
    joint2 = 5e-5 * np.sin(q[:, 1]) + 6e-5 * np.cos(q[:, 1])  # 4 rad: 0.64 periods, held
    joint2_held = 5e-5 * np.sin(np.clip(q[:, 1], -2, 2)) + 6e-5 * np.cos(np.clip(q[:, 1], -2, 2))
    np.testing.assert_allclose(got[:, 0], joint1, rtol=1e-12)
    np.testing.assert_allclose(got[:, 1], joint2_held, rtol=1e-12)
    assert not np.allclose(joint2, joint2_held)
    inside = np.array([[-0.5, 1.0]])
    np.testing.assert_array_equal(
        harmonic_angles(inside, pairs, coefficients, measured),
        harmonic_angles(inside, pairs, coefficients),
    )


def test_the_periodic_order_rule_and_the_kernel_weight():
    measured = Domain(np.array([0.0, -1.0, 0.5]), np.array([2.0, 1.0, 0.5]), {})
    for joint, span in ((1, 2.0), (2, 2.0)):
        lowest = measured.lowest_order(joint)
        assert lowest * span / (2 * np.pi) >= COVERED_PERIODS > (lowest - 1) * span / (2 * np.pi)
        assert measured.admits(joint, lowest) and not measured.admits(joint, lowest - 1)
    assert not measured.admits(3, 40)
    with pytest.raises(ValueError, match="joint 3 did not move"):
        measured.lowest_order(3)
    q = np.array([[1.0, 0.0, 0.5], [2.3, 0.0, 0.5], [-0.1, 1.2, 0.9]])
    distance = np.array([0.0, 0.3, np.sqrt(0.1**2 + 0.2**2 + 0.4**2)])
    np.testing.assert_allclose(measured.distance(q), distance, rtol=1e-12)
    np.testing.assert_allclose(
        measured.kernel_weight(q), np.exp(-0.5 * (distance / KERNEL_MARGIN) ** 2), rtol=1e-12
    )
    assert harmonic_selection.uncovered_orders(measured) == [
        "joint 1: its measured range of 2.000 rad covers fewer than 1.5 periods of orders 1-4: "
        "such a term must lower the error by 5% (not 1%), and outside the range it is held at "
        "its value at the nearest measured reading",
        "joint 2: its measured range of 2.000 rad covers fewer than 1.5 periods of orders 1-4: "
        "such a term must lower the error by 5% (not 1%), and outside the range it is held at "
        "its value at the nearest measured reading",
        "joint 3: did not move: no joint-periodic term of it can be chosen",
    ]
    needed = harmonic_selection.gains_needed([(1, 4), (1, 5), (3, 40)], measured)
    np.testing.assert_array_equal(
        needed, [harmonic_selection.UNCOVERED_GAIN, MIN_GAIN, harmonic_selection.UNCOVERED_GAIN]
    )


def test_conditions_outside_their_range_are_counted_beside_the_joints():
    measured = Domain.of(
        np.zeros((3, 2)) + [[0.0, 0.0], [1.0, 1.0], [0.5, 0.5]],
        temperature=np.array([20.0, 22.0, 21.0]),
        time=np.array([0.0, 10.0, 5.0]),
        used=("temperature",),
    )
    assert measured.conditions == {"temperature": (20.0, 22.0)}
    q = np.array([[0.5, 0.5], [1.5, 0.5], [0.5, 0.5]])
    flags = measured.outside_by(q, temperature=np.array([21.0, 21.0, 23.0]), time=[99.0] * 3)
    assert set(flags) == {"joint 1", "joint 2", "temperature"}
    np.testing.assert_array_equal(flags["temperature"], [False, False, True])
    assert measured.summary(q, temperature=np.array([21.0, 21.0, 23.0]), what="targets") == (
        "2 of 3 targets lie outside the model's measured range (joint 1 1, temperature 1): "
        "the model extrapolates there"
    )
    assert measured.summary(q[:1]) == ""


def test_model_files_keep_the_domain_and_older_files_have_none(split, tmp_path):
    robot, train, _, fitted = split
    for method, model in fitted.items():
        back = models.load(models.save(model, tmp_path / f"{method}.json"))
        np.testing.assert_array_equal(back.domain.low, model.domain.low)
        np.testing.assert_array_equal(back.domain.high, model.domain.high)
    spec = fitted["geometric"].to_dict()
    del spec["domain"]
    assert GeometricModel.from_dict(spec).domain is None


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"joint_low_rad": [0.0] * 5}, "domain: joint_low_rad: expected numbers of shape (6)"),
        ({"joint_high_rad": [-9.0] * 6}, "domain: a range's low end lies above its high end"),
        ({"joint_low_rad": ["a"] * 6}, "domain: joint_low_rad: expected numbers of shape (6)"),
        ({"extra": 1}, "domain: expected an object with keys"),
    ],
)
def test_a_damaged_domain_is_named(split, tmp_path, change, message):
    spec = split[3]["geometric"].to_dict()
    spec["domain"] |= change
    path = tmp_path / "model.json"
    path.write_text(json.dumps(spec))
    with pytest.raises(DatasetError, match="model.json") as err:
        models.load(path)
    assert message in str(err.value)


def test_predictions_inside_the_range_are_those_without_a_domain(split):
    """The rule changes nothing where the model was measured: bit for bit."""
    _, train, _, fitted = split
    for model in (fitted["hybrid"], fitted["auto"]):
        inner = getattr(model, "model", model)
        geometric = getattr(inner, "geometric", inner)
        plain_geometric = dataclasses.replace(geometric, domain=None)
        plain = (
            dataclasses.replace(inner, geometric=plain_geometric)
            if inner is not geometric
            else plain_geometric
        )
        np.testing.assert_array_equal(model.predict(train.q), plain.predict(train.q))


def test_auto_asks_more_of_a_periodic_term_whose_period_its_range_does_not_cover(split):
    """Every joint-periodic step records the gain its pair needed (5 % where the joint's
    measured range covers fewer than 1.5 periods, else 1 %) and was accepted only above it;
    the truth's joint 2 order 2 and joint 3 order 1 (ranges of 1.6 rad: 0.5 and 0.25
    periods) pass the higher bar and are chosen."""
    _, train, _, fitted = split
    auto = fitted["auto"]
    measured = Domain.of(train.q)
    periodic = [s for s in auto.selection.steps if s["stage"] == "joint-periodic"]
    for step in periodic:
        joint, order = (int(w) for w in step["candidate"].split()[1::2])
        assert step["gain_needed"] == harmonic_selection.gains_needed([(joint, order)], measured)[0]
        assert step["accepted"] == (
            step["gain"] >= step["gain_needed"] and step["z"] >= step["z_needed"]
        )
    assert {(2, 2), (3, 1)} <= set(auto.terms.harmonics)
    assert any(
        s["gain_needed"] == harmonic_selection.UNCOVERED_GAIN and s["accepted"] for s in periodic
    )


def test_a_reading_rounded_through_degrees_is_inside_a_millionth_of_a_radian_is_not():
    measured = Domain(np.array([-1.0]), np.array([1.0]), {})
    edge = np.radians(np.degrees(np.array([[1.0], [-1.0]])) * (1 + 1e-15))
    assert not measured.outside(edge).any()
    assert measured.outside(np.array([[1.0 + 1e-6], [-1.0 - 1e-6]])).all()
