"""The gravity model of any chain: the UR formula unchanged, the lumped masses of another
chain against the potential energy of an independent DH product, the compliance fitted on a
7-joint arm, the masses of a robot file."""

import math

import numpy as np
import pytest
import yaml
from chain_data import ARM7, dh_poses
from scipy.stats import qmc

from calib_lib.calibrate import terms
from calib_lib.calibrate.measurement import MeasurementModel
from calib_lib.calibrate.models.geometric import GeometricModel
from calib_lib.calibrate.terms import Terms
from calib_lib.errors import DatasetError
from calib_lib.io import StaticSamples
from calib_lib.robot import gravity, kinematics
from calib_lib.robot.robots import Robot, load_robot, robot_from_dict, robot_to_dict
from calib_lib.simulate import truth
from calib_lib.simulate.truth import ERROR_SIGMA

G = 9.80665
#: the UR5 masses of the published dynamics (kg): links 2, 3, links 4-6, the reflector
UR5_UPPER, UR5_FOREARM, UR5_WRIST, REFLECTOR = 8.393, 2.275, (1.219, 1.219, 0.1879), 0.170


def old_ur_torque(robot, q):
    """The UR lumped-mass formula as it stood before any other chain had a model."""
    mass = {"upper_arm": 8.393, "forearm": 2.275, "wrist": 1.219 + 1.219 + 0.1879 + 0.170}
    q = np.atleast_2d(np.asarray(q, dtype=float))
    out = np.zeros_like(q)
    a2, a3 = robot.a[1], robot.a[2]
    th2 = q[:, 1] + robot.theta_offset[1]
    th23 = th2 + q[:, 2] + robot.theta_offset[2]
    m2, m3, mw = mass["upper_arm"], mass["forearm"], mass["wrist"]
    du3 = G * (0.5 * m3 + mw) * a3 * np.cos(th23)
    du2 = G * (0.5 * m2 + m3 + mw) * a2 * np.cos(th2) + du3
    out[:, 1] = -du2
    out[:, 2] = -du3
    return out


def ur_torque_by_masses(robot, q):
    """The same model re-derived mass by mass: tau_j = -g sum m dz/dq_j with z of the upper
    arm's middle (a2/2 sin th2), the forearm's middle and the wrist (+ a3 sin th23)."""
    th2 = q[:, 1] + robot.theta_offset[1]
    th23 = th2 + q[:, 2] + robot.theta_offset[2]
    a2, a3 = robot.a[1], robot.a[2]
    wrist = sum(UR5_WRIST) + REFLECTOR
    dz2 = {  # d z / d q2 and d z / d q3 of each mass point
        UR5_UPPER: (a2 / 2 * np.cos(th2), 0.0),
        UR5_FOREARM: (a2 * np.cos(th2) + a3 / 2 * np.cos(th23), a3 / 2 * np.cos(th23)),
        wrist: (a2 * np.cos(th2) + a3 * np.cos(th23), a3 * np.cos(th23)),
    }
    out = np.zeros_like(q)
    for mass, (d2, d3) in dz2.items():
        out[:, 1] -= G * mass * d2
        out[:, 2] -= G * mass * d3
    return out


@pytest.mark.parametrize("name", ["ur5", "ur10e", "ur5-paper"])
def test_a_ur_arm_keeps_its_lumped_mass_formula(name):
    robot = load_robot(name)
    q = np.random.default_rng(0).uniform(-np.pi, np.pi, (200, 6))
    torque = gravity.gravity_torque(robot, q)
    np.testing.assert_array_equal(torque, old_ur_torque(robot, q))  # bit for bit
    np.testing.assert_allclose(torque, ur_torque_by_masses(robot, q), rtol=0, atol=1e-12)
    assert gravity.compliance_joints(robot) == (2, 3)
    assert terms.compliance_names(robot) == ["c2", "c3"]
    deflection = truth.compliance_deflection(robot, q, 2e5)
    np.testing.assert_array_equal(deflection[:, [0, 3, 4, 5]], 0.0)
    np.testing.assert_array_equal(deflection[:, 1:3], old_ur_torque(robot, q)[:, 1:3] / 2e5)


def test_a_ur_arm_with_stated_masses_uses_them_in_the_same_formula():
    """Links 2 and 3 as the upper arm and forearm, links 4-6 and the payload at the wrist."""
    links = (3.7, 10.0, 3.0, 1.0, 1.0, 0.5)
    robot = load_robot("ur5")
    stated = robot_from_dict(robot_to_dict(robot) | {"link_masses_kg": list(links)})
    heavy = robot_from_dict(robot_to_dict(stated) | {"payload_kg": 2.0})
    q = np.random.default_rng(1).uniform(-np.pi, np.pi, (50, 6))
    th2 = q[:, 1] + robot.theta_offset[1]
    th23 = th2 + q[:, 2]
    a2, a3 = robot.a[1], robot.a[2]
    for arm, payload in ((stated, REFLECTOR), (heavy, 2.0)):
        wrist = 2.5 + payload
        tau3 = -G * (0.5 * 3.0 + wrist) * a3 * np.cos(th23)
        tau2 = -G * (0.5 * 10.0 + 3.0 + wrist) * a2 * np.cos(th2) + tau3
        torque = gravity.gravity_torque(arm, q)
        np.testing.assert_allclose(torque[:, 1:3], np.column_stack([tau2, tau3]), atol=1e-12)
        assert gravity.compliance_joints(arm) == (2, 3)


def reference_potential(robot, q, masses) -> np.ndarray:
    """U (N,) J = g sum m z of masses (n + 1,) kg at the middles of DH origins i-1, i and
    at the tool point, the frames from the suite's own DH product (``dh_poses`` of the
    first i joints), z along the base frame's z."""
    dh = (robot.theta_offset, robot.d, robot.a, robot.alpha)
    base = robot.base_matrix()
    n = robot.n_joints
    origins = [np.broadcast_to(base[:3, 3], (len(q), 3))]
    for i in range(1, n + 1):
        frames = dh_poses(q[:, :i], *(values[:i] for values in dh), tool=(0.0, 0.0, 0.0))
        origins.append(frames[:, :3, 3] @ base[:3, :3].T + base[:3, 3])
    tool = dh_poses(q, *dh, tool=robot.tool)[:, :3, 3] @ base[:3, :3].T + base[:3, 3]
    heights = [(origins[i][:, 2] + origins[i + 1][:, 2]) / 2 for i in range(n)] + [tool[:, 2]]
    return G * np.column_stack(heights) @ masses


def reference_torque(robot, q, masses, step=1e-6) -> np.ndarray:
    """-dU/dq (N, n) N m by central differences of ``reference_potential``."""
    out = np.empty_like(q)
    for j in range(robot.n_joints):
        dq = np.zeros(robot.n_joints)
        dq[j] = step
        up = reference_potential(robot, q + dq, masses)
        down = reference_potential(robot, q - dq, masses)
        out[:, j] = -(up - down) / (2 * step)
    return out


def panda_masses():
    return np.append([4.970684, 0.646926, 3.228604, 3.587895, 1.225946, 1.666555, 0.735522], 0.17)


def arm7_masses():
    """The default rule written out: 20 kg per metre of sqrt(a^2 + d^2), 170 g payload."""
    return np.append([20.0 * math.hypot(a, d) for a, d in zip(ARM7.a, ARM7.d, strict=True)], 0.17)


@pytest.mark.parametrize(
    "robot, masses",
    [
        (load_robot("panda").with_tool((0.0, 0.05, 0.1)), panda_masses()),
        (ARM7, arm7_masses()),
        (load_robot("irb140"), None),
        (load_robot("kr6-r900"), None),  # DH frame 0 turned from the base: gravity via base
    ],
    ids=["panda", "arm7", "irb140", "kr6"],
)
def test_the_lumped_masses_of_any_chain_give_minus_the_potentials_gradient(robot, masses):
    if masses is None:
        masses = np.append(20.0 * np.hypot(robot.a, robot.d), 0.17)
    np.testing.assert_allclose(gravity.point_masses(robot), masses, rtol=1e-15)
    lower, upper = robot.limit_arrays()
    q = np.random.default_rng(2).uniform(
        np.maximum(lower, -3), np.minimum(upper, 3), (40, robot.n_joints)
    )
    torque = gravity.gravity_torque(robot, q)
    reference = reference_torque(robot, q, masses)
    scale = np.abs(reference).max()
    assert scale > 5.0  # N m: the masses load the arm
    np.testing.assert_allclose(torque, reference, rtol=0, atol=1e-6 * scale)
    np.testing.assert_allclose(torque[:, 0], 0.0, atol=1e-12)  # joint 1 is vertical in all


def test_the_compliance_joints_of_other_chains():
    """Joints loaded to at least 0.2 of the largest RMS torque: the Panda's shoulder (2),
    upper arm (3, 0.36: the 82.5 mm elbow offset) and elbow (4, 0.33); its wrist joints
    stay under 0.04. The IRB 140's 2 and 3."""
    panda = load_robot("panda")
    assert gravity.compliance_joints(panda) == (2, 3, 4)
    assert terms.compliance_names(panda) == ["c2", "c3", "c4"]
    assert gravity.compliance_joints(load_robot("irb140")) == (2, 3)
    q = gravity.sample_configurations(panda)
    assert q.shape == (gravity.SAMPLE_SIZE, 7) and np.all(panda.within_limits(q))
    rms = np.sqrt(np.mean(reference_torque(panda, q, panda_masses()) ** 2, axis=0))
    ratio = rms / rms.max()
    assert np.flatnonzero(ratio >= 0.2).tolist() == [1, 2, 3]
    assert ratio[[0, 4, 5, 6]].max() < 0.05
    halton = qmc.Halton(7, scramble=False).random(gravity.SAMPLE_SIZE + 1)[1:]
    lower, upper = panda.limit_arrays()
    upper = np.minimum(upper, np.pi)  # joint 6 reaches 3.75 rad: one turn is enough
    np.testing.assert_allclose(q, lower + halton * (upper - lower), rtol=0, atol=1e-12)


def test_an_arm_whose_axes_all_stand_vertical_gets_no_compliance():
    scara = Robot("scara", (0.3, 0, 0, 0.1), (0.4, 0.3, 0, 0), (0, 0, np.pi, 0), (0,) * 4, "abcd")
    assert gravity.compliance_joints(scara) == () and terms.compliance_names(scara) == []
    q = gravity.sample_configurations(scara)[:5]
    np.testing.assert_array_equal(truth.compliance_deflection(scara, q, 1e5), 0.0)


def test_the_simulators_compliance_deflects_the_same_joints():
    panda = load_robot("panda")
    q = gravity.sample_configurations(panda)[:30]
    deflection = truth.compliance_deflection(panda, q, 1e5)
    tau = reference_torque(panda, q, panda_masses())
    np.testing.assert_allclose(deflection[:, 1:4], tau[:, 1:4] / 1e5, rtol=0, atol=1e-11)
    np.testing.assert_array_equal(deflection[:, [0, 4, 5, 6]], 0.0)


PANDA = load_robot("panda").with_tool((0.0, 0.05, 0.1))
NOISE_M = 10e-6
TRUE_C = np.array([5e-6, 8e-6, 3e-6])  # rad/(N m) of joints 2, 3, 4


def panda_joints(rng, n):
    lower, upper = PANDA.limit_arrays()
    return rng.uniform(lower, upper, (n, 7))


def test_the_compliance_jacobian_of_a_seven_joint_arm_equals_central_differences():
    q = panda_joints(np.random.default_rng(3), 20)
    model = MeasurementModel(PANDA, np.eye(3), Terms(compliance=True))
    assert model.names[-3:] == ["c2", "c3", "c4"]
    x = model.initial(q, kinematics.fk(PANDA, q))
    x[-3:] = TRUE_C
    jac = model.jacobian(q, x)
    for k in range(len(x) - 3, len(x)):
        step = np.zeros_like(x)
        step[k] = 1e-8
        numeric = (model.predict(q, x + step) - model.predict(q, x - step)) / 2e-8
        assert np.abs(jac[:, :, k] - numeric).max() < 1e-6 * np.abs(numeric).max()


@pytest.fixture(scope="module")
def panda_fit():
    """Positions of a Panda with geometric errors whose joints 2-4 turn by c_j tau_j (the
    torque of the suite's own potential energy), 10 um noise; the fits with and without
    compliance."""
    rng = np.random.default_rng(4)
    deltas = np.zeros((7, 5))
    for k, name in enumerate(("theta", "d", "a", "alpha")):
        deltas[:, k] = ERROR_SIGMA[name] * rng.standard_normal(7)
    params = kinematics.param_vector(PANDA) + np.append(deltas.ravel(), np.zeros(3))
    q = panda_joints(rng, 400)
    arm = q.copy()
    arm[:, 1:4] += TRUE_C * reference_torque(PANDA, q, panda_masses())[:, 1:4]
    xyz = kinematics.fk_params(arm, params) + np.array([1.2, -0.4, 0.2])
    samples = StaticSamples(q, xyz + NOISE_M * rng.standard_normal(xyz.shape), np.arange(len(q)))
    return GeometricModel.fit(samples, PANDA, compliance=True), GeometricModel.fit(samples, PANDA)


def test_a_seven_joint_arms_compliances_are_recovered(panda_fit):
    """Each c_j within 3 standard errors (measured: 4.97 +- 0.04, 7.95 +- 0.14, 3.11 +- 0.19
    e-6 for 5, 8, 3 e-6), and the rigid fit clearly worse (43 um against 10 um)."""
    model, rigid = panda_fit
    names = model.names[-3:]
    assert names == ["c2", "c3", "c4"] and all(model.free[-3:])
    errors = model.std_errors[-3:]
    assert np.all(np.abs(model.compliances - TRUE_C) < 3 * errors), (model.compliances, errors)
    assert np.all(errors < 0.5e-6)
    assert model.named_compliances() == dict(zip(names, model.compliances.tolist(), strict=True))
    assert rigid.sigma_m > 1.5 * model.sigma_m
    table = model.parameters()
    assert list(table.loc[names, "unit"]) == ["rad/(N m)"] * 3
    assert not any(table.loc[names, "flag"])


def test_a_seven_joint_arms_compliance_model_is_saved_and_exported(panda_fit, tmp_path):
    from calib_lib.calibrate import exports, models

    model, _ = panda_fit
    models.save(model, tmp_path / "model.json")
    back = models.load(tmp_path / "model.json")
    assert back.names == model.names and back.robot.link_masses_kg == PANDA.link_masses_kg
    q = panda_joints(np.random.default_rng(6), 20)
    np.testing.assert_array_equal(back.predict(q), model.predict(q))
    spec = exports.parameters_json(model)
    assert spec["compliance_rad_per_nm"] == model.named_compliances()
    assert spec["parameters"]["c4"]["unit"] == "rad/(N m)"


def _robot_file(path, **extra):
    spec = {
        "name": "arm7",
        "dh": [
            {"d": d, "a": a, "alpha": al, "theta_offset": th}
            for d, a, al, th in zip(ARM7.d, ARM7.a, ARM7.alpha, ARM7.theta_offset, strict=True)
        ],
        "tool_offset_m": list(ARM7.tool),
    } | extra
    path.write_text(yaml.safe_dump(spec))
    return path


def test_a_robot_files_masses_are_read_and_round_trip(tmp_path):
    masses = [3.0, 2.5, 2.0, 1.5, 1.0, 0.5, 0.25]
    robot = load_robot(_robot_file(tmp_path / "arm.yaml", link_masses_kg=masses, payload_kg=1))
    assert robot.link_masses_kg == tuple(masses) and robot.payload_kg == 1.0
    back = robot_from_dict(robot_to_dict(robot))
    assert back == robot and back.link_masses_kg == tuple(masses) and back.payload_kg == 1.0
    q = np.random.default_rng(5).uniform(-2, 2, (10, 7))
    reference = reference_torque(robot, q, np.append(masses, 1.0))
    np.testing.assert_allclose(gravity.gravity_torque(back, q), reference, atol=1e-6)
    plain = load_robot(_robot_file(tmp_path / "plain.yaml"))
    assert "link_masses_kg" not in robot_to_dict(plain) and plain.link_masses_kg is None


@pytest.mark.parametrize(
    "extra, message",
    [
        ({"link_masses_kg": [1.0] * 6}, "'link_masses_kg' must list 7 masses in kg"),
        ({"link_masses_kg": [1.0, -2.0] + [1.0] * 5}, "link 2: expected a non-negative"),
        ({"link_masses_kg": ["heavy"] * 7}, "link 1: expected a non-negative finite number"),
        ({"link_masses_kg": [float("inf")] * 7}, "link 1: expected a non-negative finite"),
        ({"payload_kg": -0.1}, "'payload_kg' expected a non-negative finite number"),
        ({"link_mases_kg": [1.0] * 7}, "did you mean 'link_masses_kg'"),
    ],
)
def test_bad_masses_in_a_robot_file_give_one_line_naming_it(tmp_path, extra, message):
    path = _robot_file(tmp_path / "arm.yaml", **extra)
    with pytest.raises(DatasetError, match=message) as err:
        load_robot(path)
    assert str(err.value).startswith(str(path)) and "\n" not in str(err.value)


def test_bad_masses_in_a_model_file_robot_are_refused():
    spec = robot_to_dict(load_robot("panda"))
    assert spec["link_masses_kg"][0] == 4.970684
    with pytest.raises(ValueError, match="robot: link_masses_kg must list 7"):
        robot_from_dict(spec | {"link_masses_kg": [1.0]})
    with pytest.raises(ValueError, match="robot: payload_kg expected"):
        robot_from_dict(spec | {"payload_kg": "none"})


def test_the_compliance_of_any_joint_is_checked_for_plausibility():
    from calib_lib.calibrate import plausibility

    names = ["c4", "c7", "c12", "d4"]
    flags = plausibility.flags(names, [-1e-5, 2e-4, 1e-6, 0.1], [np.nan] * 3 + [0.1], [1e-7] * 4)
    assert flags[0].startswith("negative compliance") and flags[1].startswith("compliance over")
    assert flags[2:] == ["", ""]
    assert [terms.is_compliance(n) for n in ("c4", "c12", "c0", "c", "kappa", "t_x")] == [
        True, True, False, False, False, False
    ]  # fmt: skip


def test_the_exports_and_reports_name_the_gravity_model(panda_fit):
    from calib_lib.calibrate import exports

    model, rigid = panda_fit
    text = exports.parameters_json(model)["gravity_model"]
    assert text.startswith("point masses at the link middles (stated link masses; 4.97, 0.647")
    assert text.endswith("0.17 kg payload at the tool point; compliance joints 2, 3, 4")
    assert exports.parameters_json(rigid)["gravity_model"] is None
    ur = gravity.model_description(load_robot("ur5"))
    assert ur.startswith("UR lumped masses (UR5 published, 170 g reflector): upper arm 8.393 kg")
    other = gravity.model_description(load_robot("ur10"))  # the UR5's masses, said as not its own
    assert other.startswith(
        "UR lumped masses (a UR5's published, 170 g reflector: none stated for this ur10): upper"
    )
    arm = gravity.model_description(ARM7)
    assert "default 20 kg per m of link length; 6.8, 0.2, 8," in arm


def test_a_robot_file_naming_a_urdf_states_masses_too(tmp_path):
    from calib_lib import config

    urdf = config.PROJECT_ROOT / "data" / "robots" / "panda.urdf"
    spec = {"urdf": str(urdf), "link_masses_kg": panda_masses()[:7].tolist(), "payload_kg": 0.5}
    (tmp_path / "panda.yaml").write_text(yaml.safe_dump(spec))
    robot = load_robot(tmp_path / "panda.yaml")
    assert robot.link_masses_kg == tuple(panda_masses()[:7]) and robot.payload_kg == 0.5
    (tmp_path / "bad.yaml").write_text(yaml.safe_dump(spec | {"link_masses_kg": [1.0] * 6}))
    with pytest.raises(DatasetError, match="'link_masses_kg' must list 7 masses"):
        load_robot(tmp_path / "bad.yaml")
