"""Issue 30, points 3 and 4: the report's compensation of measured data stays inside the
measured joint ranges with the recommended model; the simulator's pose-count study and the
paper's Table 3 columns appear only where they belong to the data."""

from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
from beyond_data import general_joints, measure, true_robot

from calib_lib import paper
from calib_lib.calibrate import models
from calib_lib.evaluate import coverage, metrics
from calib_lib.robot import kinematics
from calib_lib.workbook.folder import RunFolder
from calib_lib.workbook.settings import RunSettings
from calib_lib.workbook.steps import studies


@pytest.fixture(scope="module")
def narrow():
    """A geometric and a nominal model fitted to poses in a narrow band of joint ranges."""
    robot, true_model = true_robot(seed=41, scale=3.0)
    q = general_joints(np.random.default_rng(42), 150)
    q = 0.5 * q + np.array([0.0, -0.8, 0.0, 0.0, 0.0, 0.0])  # half of each range
    q[:, [2, 4]] = np.abs(q[:, [2, 4]]) + 0.3  # one elbow and wrist branch, not singular
    samples = measure(true_model, q)
    fitted = {name: models.fit(name, samples, robot) for name in ("nominal", "geometric")}
    return robot, q, fitted


def _holdout(**mean3d):
    return {label: {"mean3d_um": value} for label, value in mean3d.items()}


def test_inside_joints_lie_inside_the_middle_of_the_measured_ranges():
    q = np.random.default_rng(0).uniform([-1, -2, 0, 0.5, -3, 1], [1, -1, 2, 0.6, 3, 1], (40, 6))
    drawn = studies.inside_joints(q, 500, seed=1)
    low, high = q.min(axis=0), q.max(axis=0)
    margin = studies.MARGIN * (high - low)
    assert (drawn >= low + margin - 1e-15).all() and (drawn <= high - margin + 1e-15).all()
    assert not coverage.outside_measured(q, drawn).any()
    # spread over the middle of each range, not one point of it
    assert (drawn.max(axis=0) - drawn.min(axis=0) > 0.7 * (high - low) - 1e-12).all()


def test_the_compensation_model_is_the_recommended_one_with_a_base_frame():
    assert studies.compensation_model(_holdout(nominal=90.0, geometric=30.0, auto=12.0))[0] == (
        "auto"
    )
    label, why = studies.compensation_model(_holdout(nominal=90.0, geometric=30.0, mlssvr=20.0))
    assert label == "geometric" and "recommended mlssvr" in why


def test_measured_compensation_targets_and_joints_stay_inside_the_measured_ranges(narrow, tmp_path):
    robot, q_data, fitted = narrow
    folder = RunFolder(tmp_path)
    settings = RunSettings(compensation_targets=60, seed=3)
    holdout = _holdout(nominal=400.0, geometric=25.0)
    note = studies.measured_compensation(robot, fitted, holdout, folder, settings, q_data)
    q = pd.read_csv(folder.beyond("tables", "compensated_joints.csv")).to_numpy()
    assert q.shape == (60, 6) and np.isfinite(q).all()
    assert not coverage.outside_measured(q_data, q).any()
    # the geometric model puts the tool at the nominal tool poses of the drawn joints
    drawn = studies.inside_joints(q_data, 60, settings.seed + 1)
    nominal = fitted["nominal"]
    reached = fitted["geometric"].predict(q)
    expected = kinematics.fk(robot, drawn) @ nominal.rotation.T + nominal.translation
    assert np.abs(reached - expected).max() < 1e-9
    assert "recommended model (geometric)" in note
    assert "0 of 60 compensated joint sets outside the measured ranges;" in note


def test_the_pose_count_study_belongs_to_simulated_data_or_its_own_robot():
    settings = RunSettings()  # the paper scenario: a UR5
    data = {
        (source, name): SimpleNamespace(source=source, robot=SimpleNamespace(name=name))
        for source in ("simulated", "measured")
        for name in ("ur5", "ur10")
    }
    assert studies.pose_count_robot(data["simulated", "ur5"], settings) == "ur5"
    assert studies.pose_count_robot(data["simulated", "ur10"], settings) == "ur5"
    assert studies.pose_count_robot(data["measured", "ur5"], settings) == "ur5"
    assert studies.pose_count_robot(data["measured", "ur10"], settings) is None
    assert studies.pose_count_robot(data["simulated", "ur5"], RunSettings(pose_counts=())) is None
    assert "simulated ur5" in studies.pose_count_text("ur5", "paper")


def test_table3_sets_the_paper_beside_only_the_paper_robot_and_protocol():
    assert paper.comparable("ur5") and paper.comparable("ur5-paper", "shuffled")
    assert not paper.comparable("ur10") and not paper.comparable("ur5", "grouped")
    stats = {
        "mae_um": {"x": 1.0, "y": 2.0, "z": 3.0, "mean": 2.0},
        "sigma_um": {"x": 1.0, "y": 2.0, "z": 3.0, "mean": 2.2},
    }
    alone = metrics.table3(stats, stats, with_paper=False)
    assert list(alone.columns) == ["calibrated_um", "uncalibrated_um"]
    assert alone.loc[("MAE", "Mean"), "calibrated_um"] == 2.0
    beside = metrics.table3(stats, stats)
    assert beside.loc[("MAE", "Mean"), "paper_calibrated_um"] == 20.9


def test_table3_text_names_the_paper_and_its_scenario_only_where_they_belong():
    from calib_lib.workbook.steps.figures import SIMULATED_PAPER, PaperFigures

    def text(comparable, scenario):
        figures = PaperFigures(None, None, None, None, {}, None, "", {}, comparable, scenario)
        return figures.table3_text()

    assert text(True, "paper").endswith(SIMULATED_PAPER)
    assert text(True, "").startswith("The paper's values (a measured UR5, 209 points) stand")
    assert SIMULATED_PAPER not in text(True, "quick") and "UR5" in text(True, "quick")
    other = text(False, "paper")
    assert "UR5" not in other and other.startswith("The paper's values are not set beside")
