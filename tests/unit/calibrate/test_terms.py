"""Error terms beyond geometry: joint-periodic errors, temperature, base drift, plausibility."""

import numpy as np
import pandas as pd
import pytest
from beyond_data import general_joints, measure, true_robot
from scipy.spatial.transform import Rotation

from calib_lib import io
from calib_lib.calibrate import models
from calib_lib.calibrate.measurement import MeasurementModel
from calib_lib.calibrate.models.geometric import GeometricModel
from calib_lib.calibrate.terms import Terms
from calib_lib.errors import DatasetError, UsageError
from calib_lib.evaluate import validation
from calib_lib.evaluate.pose_count import recording_samples
from calib_lib.io import StaticSamples
from calib_lib.io.channels import mean_by_group
from calib_lib.io.records import Channels
from calib_lib.simulate import simulate, truth
from calib_lib.workbook.cli import main

HARMONICS = ((1, 13), (2, 26))
#: the truth's joint-periodic errors: (joint, order, amplitude rad, phase rad)
TRUE_HARMONICS = ((1, 13, 1e-4, 0.5), (2, 26, 5e-5, -1.0))


def thermal_samples(true_model, q, temperature, time=None, kappa=23e-6, noise=10e-6, seed=1):
    """Measurements of a true robot whose lengths grow by kappa (T - 20 C), plus white noise."""
    base = true_model.base_positions(q) * (1 + kappa * (temperature - 20.0))[:, None]
    xyz = base @ true_model.rotation.T + true_model.translation
    xyz = xyz + noise * np.random.default_rng(seed).standard_normal(xyz.shape)
    return StaticSamples(
        q, xyz, np.arange(len(q)), time=time, channels=Channels(temperature=temperature)
    )


def test_jacobian_of_every_block_equals_central_differences():
    robot, true_model = true_robot(seed=3)
    rng = np.random.default_rng(0)
    q = general_joints(rng, 25)
    model = MeasurementModel(
        robot=robot,
        rotation0=true_model.rotation,
        terms=Terms(
            compliance=True, temperature=True, drift=True, harmonics=((1, 1), (2, 13), (3, 26))
        ),
        reference_temperature=20.0,
        reference_time=5000.0,
    )
    x = model.initial(q, true_model.predict(q))
    x[33:] += rng.normal(0, 1e-3, len(x) - 33)  # away from zero: every block's curvature counts
    temperature, time = rng.normal(20, 3, 25), rng.uniform(-7200, 7200, 25) + 5000.0
    jac = model.jacobian(q, x, temperature, time)
    for k, name in enumerate(model.names[33:], start=33):
        step = np.zeros_like(x)
        step[k] = 1e-6
        numeric = (
            model.predict(q, x + step, temperature, time)
            - model.predict(q, x - step, temperature, time)
        ) / 2e-6
        error = np.abs(jac[:, :, k] - numeric).max() / np.abs(numeric).max()
        assert error < 1e-7, name


def test_joint_periodic_error_is_added_to_the_joint_angle():
    """h1_13s = a moves joint 1 by a sin(13 q1): the same positions as a rotated joint."""
    robot, true_model = true_robot(seed=4)
    q = general_joints(np.random.default_rng(1), 30)
    model = MeasurementModel(robot, true_model.rotation, Terms(harmonics=((1, 13),)))
    x = model.initial(q, true_model.predict(q))
    x[-2:] = 3e-4, -1e-4
    shifted = q.copy()
    shifted[:, 0] += 3e-4 * np.sin(13 * q[:, 0]) - 1e-4 * np.cos(13 * q[:, 0])
    plain = MeasurementModel(robot, true_model.rotation)
    np.testing.assert_allclose(
        model.predict(q, x), plain.predict(shifted, x[:-2]), rtol=0, atol=1e-12
    )


def _dwell_means(samples: StaticSamples) -> StaticSamples:
    """One sample per waypoint (the dwell's mean): independent errors, honest standard errors."""
    ids = np.unique(samples.group)

    def mean(a):
        return np.array([a[samples.group == g].mean(axis=0) for g in ids])

    channels = mean_by_group(samples.channels, samples.group, ids)
    return StaticSamples(mean(samples.q), mean(samples.xyz), ids, None, None, None, channels)


@pytest.fixture(scope="module")
def harmonic_recording(tmp_path_factory):
    """Static samples of a simulated UR5 with joint harmonics and a warming, read from its files."""
    from calib_lib import sync
    from calib_lib.simulate import write_recording

    rec = simulate("quick", 2, waypoints=60, duration=450.0, harmonics=TRUE_HARMONICS, thermal=8.0)
    folder = write_recording(rec, tmp_path_factory.mktemp("sim"))
    dataset = io.load_dataset(folder)
    assert "temperature_c" in (folder / "tracker.csv").read_text().splitlines()[0]
    result = sync.synchronize(dataset.joints, dataset.tracker, dataset.robot)
    return rec, _dwell_means(result.samples())


def test_harmonics_and_thermal_coefficient_are_recovered(harmonic_recording):
    """Amplitudes, phases (as sine and cosine parts) and kappa within 2 SE of the truth."""
    rec, samples = harmonic_recording
    model = GeometricModel.fit(samples, rec.robot, harmonics=HARMONICS, temperature=True)
    table = model.parameters()
    for joint, order, amplitude, phase in TRUE_HARMONICS:
        expected = {"s": amplitude * np.cos(phase), "c": amplitude * np.sin(phase)}
        for part, value in expected.items():
            row = table.loc[f"h{joint}_{order}{part}"]
            assert row.identified and row.std_error < 0.15 * amplitude
            assert abs(row.value - value) < 2 * row.std_error, (joint, order, part)
    kappa = table.loc["kappa"]
    assert abs(kappa.value - truth.THERMAL_ALPHA) < 2 * kappa.std_error < 8e-6
    reference = model.measurement.reference_temperature
    assert abs(reference - samples.channels.temperature.mean()) < 1e-12
    growth = model.thermal_growth()
    assert growth.loc["a2", "growth_um_per_k"] == pytest.approx(kappa.value * 0.425e6)
    assert not table.flag.any()


def test_amplitudes_are_zero_without_harmonics_in_the_truth():
    rec = simulate("quick", 2, waypoints=60, duration=450.0)
    samples = _dwell_means(recording_samples(rec))
    table = GeometricModel.fit(samples, rec.robot, harmonics=HARMONICS).parameters()
    rows = table.loc[[n for n in table.index if n.startswith("h")]]
    assert len(rows) == 4 and np.all(rows.std_error < 10e-6)
    assert np.all(np.abs(rows.value) < 2.5 * rows.std_error)


def test_base_drift_is_recovered():
    """A base that turns by 20 urad/h and moves by (30, -20, 10) um/h over 2 h of measurements."""
    robot, true_model = true_robot(seed=5)
    rng = np.random.default_rng(6)
    q = general_joints(rng, 200)
    time = np.sort(rng.uniform(0, 7200, 200)) + 1.7e9
    rate, velocity = np.array([12e-6, -10e-6, 12e-6]), np.array([30e-6, -20e-6, 10e-6])
    hours = (time - time[0]) / 3600
    centred = true_model.predict(q) - true_model.translation
    turned = Rotation.from_rotvec(rate * hours[:, None]).apply(centred)
    xyz = turned + true_model.translation + velocity * hours[:, None]
    xyz += 10e-6 * rng.standard_normal(xyz.shape)
    samples = StaticSamples(q, xyz, np.arange(200), time=time)
    model = GeometricModel.fit(samples, robot, drift=True)
    table = model.parameters()
    for name, value in zip(table.index[-6:], [*rate, *velocity], strict=True):
        row = table.loc[name]
        assert row.std_error < 0.3 * np.abs([*rate, *velocity]).max()
        assert abs(row.value - value) < 2 * row.std_error, name
    still = GeometricModel.fit(samples, robot)
    assert still.sigma_m > 1.5 * model.sigma_m


def test_terms_need_their_channels():
    robot, true_model = true_robot(seed=7)
    samples = measure(true_model, general_joints(np.random.default_rng(2), 40))
    needs = r"the temperature term needs the samples' temperature \(a temperature_c column\)$"
    with pytest.raises(DatasetError, match=needs):
        GeometricModel.fit(samples, robot, temperature=True)
    with pytest.raises(
        DatasetError, match=r"the drift term needs the samples' time \(a time column\)$"
    ):
        GeometricModel.fit(samples, robot, drift=True)
    plain = GeometricModel.fit(samples, robot)
    with pytest.raises(ValueError, match=r"^thermal_growth: the model has no temperature term$"):
        plain.thermal_growth()
    structure = plain.measurement
    assert structure.reference_temperature == 0.0 == structure.reference_time  # none: 0
    for bad in (((7, 1),), ((1, 0),), ((1, 2), (1, 2)), ((1.5, 2),), "13"):
        with pytest.raises(UsageError, match="harmonics"):
            GeometricModel.fit(samples, robot, harmonics=bad)


@pytest.fixture(scope="module")
def full_model():
    """A geometric model with every term, and samples with temperature and time."""
    robot, true_model = true_robot(seed=12, stiffness=2e5)
    rng = np.random.default_rng(13)
    q = general_joints(rng, 150)
    samples = thermal_samples(
        true_model, q, rng.normal(22, 2, 150), time=np.sort(rng.uniform(0, 3600, 150))
    )
    options = {"compliance": True, "harmonics": HARMONICS, "temperature": True, "drift": True}
    return GeometricModel.fit(samples, robot, **options), samples


def test_model_with_every_term_round_trips(full_model, tmp_path):
    model, samples = full_model
    again = models.load(models.save(model, tmp_path / "model.json"))
    assert again.terms == Terms(compliance=True, temperature=True, drift=True, harmonics=HARMONICS)
    temperature, time = samples.channels.temperature, samples.time
    assert again.domain.conditions == {
        "temperature": (temperature.min(), temperature.max()),
        "time": (time.min(), time.max()),
    }
    for name in ("reference_temperature", "reference_time"):
        assert getattr(again.measurement, name) == getattr(model.measurement, name)
    np.testing.assert_array_equal(
        models.predict_samples(again, samples), models.predict_samples(model, samples)
    )
    hybrid = models.fit("hybrid", samples, model.robot, temperature=True, harmonics=HARMONICS)
    assert hybrid.conditions == ("temperature",)
    back = models.load(models.save(hybrid, tmp_path / "hybrid.json"))
    np.testing.assert_allclose(
        models.predict_samples(back, samples), models.predict_samples(hybrid, samples), atol=1e-12
    )


def test_heldout_predictions_use_the_heldout_temperature():
    """Held-out error at the noise level; predicted at T_ref it would be ~70 um."""
    robot, true_model = true_robot(seed=14)
    rng = np.random.default_rng(15)
    q = general_joints(rng, 120)
    temperature = np.where(np.arange(120) % 2 == 0, 16.0, 26.0) + rng.normal(0, 0.5, 120)
    samples = thermal_samples(true_model, q, temperature, noise=5e-6)
    folds = validation.random_group_folds(samples.group, 5, 0)
    predicted = validation.heldout_predictions("geometric", samples, robot, folds, temperature=True)
    error = np.linalg.norm(predicted - samples.xyz, axis=1).mean()
    assert error < 15e-6
    model = GeometricModel.fit(samples, robot, temperature=True)
    at_reference = np.linalg.norm(model.predict(samples.q) - samples.xyz, axis=1).mean()
    assert at_reference > 4 * error


def test_calib_predict_reads_temperature_and_time(full_model, tmp_path, capsys):
    model, samples = full_model
    path = models.save(model, tmp_path / "model.json")
    columns = {f"q{i + 1}": samples.q[:, i] for i in range(6)}
    columns |= {"time": samples.time, "temperature_c": samples.channels.temperature}
    pd.DataFrame(columns).to_csv(tmp_path / "joints.csv", index=False)
    out = tmp_path / "xyz.csv"
    assert (
        main(["predict", str(path), "--joints", str(tmp_path / "joints.csv"), "--out", str(out)])
        == 0
    )
    table = pd.read_csv(out)
    written = table[["x", "y", "z"]].to_numpy() * 1e-3
    assert (table["inside_measured_range"] == 1).all()  # the fitted samples' own conditions
    expected = model.predict(samples.q, samples.channels.temperature, samples.time)
    np.testing.assert_allclose(written, expected, atol=1e-9)
    assert np.abs(written - model.predict(samples.q)).max() > 20e-6  # the conditions matter


def test_plausibility_flags_a_planted_length_error():
    robot, true_model = true_robot(seed=16)
    samples = measure(true_model, general_joints(np.random.default_rng(17), 150))
    assert not GeometricModel.fit(samples, robot).parameters().flag.any()
    params = true_model.params.copy()
    params[7] += 10e-3  # a2 (index 5 * 1 + 2) 10 mm longer than nominal
    planted = type(true_model)(robot, params, true_model.rotation, true_model.translation)
    table = GeometricModel.fit(measure(planted, samples.q), robot).parameters()
    assert list(table.index[table.flag != ""]) == ["a2"]
    assert table.loc["a2", "delta"] == pytest.approx(10e-3, abs=0.2e-3)
    assert "over 5 mm" in table.loc["a2", "flag"]


def test_standard_errors_of_a_recording_count_dwells_not_samples():
    """All samples of the dwells against one mean per dwell: the same standard errors
    (within 35 %), where sigma^2 (J'J)^-1 on all samples would be about sqrt(10) smaller."""
    from calib_lib.calibrate import identifiability

    rec = simulate("quick", 3, waypoints=40, duration=300.0)
    samples = recording_samples(rec)
    assert len(samples) > 5 * len(np.unique(samples.group))
    every = GeometricModel.fit(samples, rec.robot)
    means = GeometricModel.fit(_dwell_means(samples), rec.robot)
    assert np.array_equal(every.free, means.free)
    ratio = every.std_errors[every.free] / means.std_errors[means.free]
    assert 0.65 < np.median(ratio) < 1.35
    naive, _ = identifiability.standard_errors(
        every.measurement.jacobian(samples.q, every.values)[:, :, every.free],
        every.predict(samples.q) - samples.xyz,
    )
    assert np.median(naive / means.std_errors[means.free]) < 0.6
