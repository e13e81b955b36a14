"""Shared by the output tests (issues 13 and 26): a world of inputs and snapshots of it."""

import hashlib
import os
from pathlib import Path

import numpy as np
import yaml

from calib_lib import io
from calib_lib.robot.robots import load_robot
from calib_lib.simulate import simulate, write_recording
from calib_lib.workbook.cli import main


def snapshot(root: Path) -> dict:
    """Every path under root: None for a folder, (size, sha256) for a file, target for a link."""
    tree = {}
    for folder, names, filenames in os.walk(root):
        for name in names + filenames:
            path = Path(folder) / name
            key = str(path.relative_to(root))
            if path.is_symlink():
                tree[key] = ("link", os.readlink(path))
            elif path.is_dir():
                tree[key] = None
            else:
                tree[key] = (path.stat().st_size, hashlib.sha256(path.read_bytes()).hexdigest())
    return tree


def outside(tree: dict, out: Path, root: Path) -> dict:
    """The snapshot without the output ``out`` (and its staging names)."""
    prefix = str(out.relative_to(root))
    return {
        k: v
        for k, v in tree.items()
        if not (k == prefix or k.startswith(prefix + "/") or k.startswith(f".{out.name}."))
    }


def build_world(root: Path) -> Path:
    """Inputs of every command in ``root``: a recording DATA/raw/x, a user's static dataset
    DATA/raw/s, a model m.json, joints j.csv, a robot robots/r.yaml, a file afile and a
    link to DATA/raw; returns root."""
    raw = root / "DATA" / "raw"
    write_recording(simulate("quick", seed=1, name="x"), raw)
    static = raw / "s"
    rng = np.random.default_rng(2)
    robot = load_robot("ur5")
    from calib_lib.robot import kinematics

    q = rng.uniform(-2.5, 2.5, (40, 6))
    io.write_poses(static / "poses.csv", q, kinematics.fk(robot, q), group=np.arange(40) // 4)
    io.write_dataset_yaml(
        static,
        {
            "name": "s",
            "kind": "static",
            "robot": "ur5",
            "poses": {"file": "poses.csv", "angle_unit": "rad", "length_unit": "mm"},
            "source": "measured",
        },
    )
    assert main(["fit", str(static), "--method", "geometric", "--out", str(root / "m.json")]) == 0
    (root / "j.csv").write_text("q1,q2,q3,q4,q5,q6\n0.1,-1,1,0,1,0\n")
    (root / "robots").mkdir()
    dh = [
        {"d": d, "a": a, "alpha": alpha, "theta_offset": 0.0}
        for d, a, alpha in zip(robot.d, robot.a, robot.alpha, strict=True)
    ]
    spec = {"name": "r", "joint_names": list(robot.joint_names), "dh": dh}
    (root / "robots" / "r.yaml").write_text(yaml.safe_dump(spec))
    (root / "afile").write_text("a file, not a folder\n")
    (root / "link").symlink_to(raw)
    return root
