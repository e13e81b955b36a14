"""Plausibility findings (issue 30): each implausible fitted value named, with its meaning and
what to do; a correct dataset gets none."""

import numpy as np
import pytest
from beyond_data import TOOL, general_joints, measure, true_robot

from calib_lib.calibrate import plausibility_findings as plausible
from calib_lib.calibrate.models.geometric import GeometricModel
from calib_lib.io import StaticSamples
from calib_lib.simulate.truth import compliance_deflection

TOOL_ERROR_M = 0.015  # the declared tool 15 mm short of the true one


@pytest.fixture(scope="module")
def measured():
    """(nominal robot with the true tool, true model, 150 general poses measured)."""
    robot, true_model = true_robot(seed=16)
    return robot, true_model, measure(true_model, general_joints(np.random.default_rng(17), 150))


def test_a_correct_dataset_gets_no_finding(measured):
    robot, _, samples = measured
    assert plausible.findings(GeometricModel.fit(samples, robot)) == []
    assert plausible.findings(GeometricModel.fit(samples, robot, robust="soft_l1")) == []


def test_a_tool_offset_15_mm_off_is_named_with_the_value_to_copy(measured):
    """The fitted tool point is the true one (the truth's tool point, nominal + its error,
    within 0.3 mm); copied into the robot as the message says, the refit has no finding."""
    robot, true_model, samples = measured
    declared = robot.with_tool((TOOL[0], TOOL[1], TOOL[2] - TOOL_ERROR_M))
    (finding,) = plausible.findings(GeometricModel.fit(samples, declared), "geometric")
    assert finding.kind == "tool_offset" and finding.parameters == ("t_x", "t_y", "t_z")
    true_tool = true_model.params[-3:]
    np.testing.assert_allclose(finding.fitted, true_tool, atol=0.3e-3)
    np.testing.assert_allclose(finding.nominal, [0.0, 0.0, 0.1545], atol=1e-12)
    copy = finding.action.split("tool_offset_m: [")[1].split("]")[0]
    copied = [float(v) for v in copy.split(", ")]
    np.testing.assert_allclose(copied, true_tool, atol=0.3e-3)
    message = finding.message()
    assert message.startswith("geometric: tool offset fitted at (")
    assert f"{1e3 * finding.fitted[2]:.2f}" in message and "dataset.yaml" in message
    assert plausible.findings(GeometricModel.fit(samples, robot.with_tool(copied))) == []
    assert finding.to_dict()["message"] == message


def test_positions_in_another_unit_scale_every_link_by_one_factor(measured):
    """Positions 1.1 x too large: a2, a3, d4, d5 all 1.1 x nominal (a units mix-up), named
    before the tool, which scales with them."""
    robot, _, samples = measured
    scaled = StaticSamples(samples.q, 1.1 * samples.xyz, samples.group)
    found = plausible.findings(GeometricModel.fit(scaled, robot))
    assert [f.kind for f in found] == ["units", "tool_offset"]
    assert found[0].parameters == ("a2", "a3", "d4", "d5")
    np.testing.assert_allclose(np.divide(found[0].fitted, found[0].nominal), 1.1, atol=2e-3)


def test_a_tracker_150_m_away_is_a_units_mix_up(measured):
    robot, true_model, samples = measured
    far = type(true_model)(robot, true_model.params, true_model.rotation, np.array([150.0, 20, 1]))
    (finding,) = plausible.findings(GeometricModel.fit(measure(far, samples.q), robot))
    assert finding.kind == "base" and "151.3 m from the tracker" in finding.found
    assert "length_unit" in finding.action


def test_a_negative_compliance_is_named(measured):
    """Measured at q - C tau(q) (the arm bending upwards, 1e-5 rad/(N m)): the compliance
    fit comes out at -1e-5 and is named."""
    robot, true_model, samples = measured
    upwards = samples.q - compliance_deflection(robot, samples.q, 1e5)
    xyz = true_model.predict(upwards)
    model = GeometricModel.fit(StaticSamples(samples.q, xyz, samples.group), robot, compliance=True)
    np.testing.assert_allclose(list(model.named_compliances().values()), -1e-5, rtol=0.05)
    found = plausible.findings(model)
    assert [(f.kind, f.parameters) for f in found] == [
        ("compliance", ("c2",)),
        ("compliance", ("c3",)),
    ]
    assert "negative compliance" in found[0].found


@pytest.mark.parametrize("share, named", [(0.05, False), (0.2, True)])
def test_outliers_over_10_percent_are_a_finding(measured, share, named):
    """2 mm errors on 5 % of the samples are outliers; on 20 % they are named as a model or
    data error, with the count."""
    robot, _, samples = measured
    rng = np.random.default_rng(3)
    xyz = samples.xyz.copy()
    bad = rng.choice(len(xyz), int(share * len(xyz)), replace=False)
    xyz[bad] += rng.normal(0, 2e-3, (len(bad), 3))
    model = GeometricModel.fit(
        StaticSamples(samples.q, xyz, samples.group), robot, robust="soft_l1"
    )
    found = plausible.findings(model)
    assert bool(found) == named
    if named:
        (finding,) = found
        assert finding.kind == "outliers"
        assert finding.fitted == (len(model.outliers) / len(xyz),)
        assert f"{len(model.outliers)} of 150 samples" in finding.found


def test_merge_names_every_model_of_one_finding_once(measured):
    robot, _, samples = measured
    declared = robot.with_tool((0.0, 0.0, TOOL[2] - TOOL_ERROR_M))
    model = GeometricModel.fit(samples, declared)
    merged = plausible.merge(
        {
            "geometric": plausible.findings(model, "geometric"),
            "hybrid": plausible.findings(model, "hybrid"),
        }
    )
    (finding,) = merged
    assert finding.models == ("geometric", "hybrid")
    assert finding.message().startswith("geometric, hybrid: tool offset")
