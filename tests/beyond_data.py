"""Synthetic static measurements of a known true robot, for the tests beyond the paper."""

import numpy as np

from calib_lib import io
from calib_lib.evaluate.noise_floor import TrueModel
from calib_lib.io import StaticSamples
from calib_lib.robot import kinematics
from calib_lib.robot.robots import load_robot
from calib_lib.simulate import truth

TOOL = (0.0, 0.0, 0.1695)  # the paper's reflector, on the joint-6 axis


def random_rotation(rng) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def general_joints(rng, n: int) -> np.ndarray:
    """Random joint angles (n, 6) over most of a UR5's range, away from the wrist singularity."""
    q = rng.uniform(-np.pi, np.pi, (n, 6))
    q[:, 1] = rng.uniform(-np.pi, 0, n)
    q[:, 4] = np.where(rng.random(n) < 0.5, 1, -1) * rng.uniform(0.3, np.pi - 0.3, n)
    return q


def true_robot(
    seed: int = 0, tool=TOOL, stiffness: float = 0.0, scale: float = 1.0, name: str = "ur5"
):
    """(nominal robot, TrueModel): nominal + random errors (simulator sizes x scale)."""
    rng = np.random.default_rng(seed)
    robot = load_robot(name).with_tool(tool)
    nominal = kinematics.param_vector(robot)
    params = nominal + scale * truth.random_deltas(rng, nominal)
    model = TrueModel(robot, params, random_rotation(rng), rng.uniform(-2, 2, 3), stiffness)
    return robot, model


def measure(model: TrueModel, q, noise: float = 10e-6, seed: int = 1) -> StaticSamples:
    """Static samples: the true positions plus white noise (m), one group per pose."""
    rng = np.random.default_rng(seed)
    xyz = model.predict(q) + noise * rng.standard_normal((len(q), 3))
    return StaticSamples(np.asarray(q), xyz, np.arange(len(q)))


def write_static_dataset(folder, samples: StaticSamples, robot: str, tool, source="simulated"):
    """A static dataset folder of samples: poses.csv (rad, mm, their groups) and a dataset.yaml
    for the robot (a name) with the declared tool point (m); the folder."""
    io.write_poses(folder / "poses.csv", samples.q, samples.xyz, group=samples.group)
    spec = {"name": folder.name, "kind": "static", "robot": robot, "source": source}
    spec |= {"tool_offset_m": list(tool)}
    spec |= {"poses": {"file": "poses.csv", "angle_unit": "rad", "length_unit": "mm"}}
    io.write_dataset_yaml(folder, spec)
    return folder
