"""Exports of a geometric calibration for other tools, each exact.

- ``parameters_json``: every parameter with its value, unit, standard error
  (identified ones) or the reason it was fixed, plus the tool point, the
  robot-base to tracker transform and the compliances as separate fields, and
  ``plausibility``: the implausible values (``plausibility_findings``; empty: none).
- ``ur_deltas`` / ``calibration_conf``: Universal Robots style deltas
  (true = nominal + delta of delta_theta, delta_a, delta_d, delta_alpha) of a
  standard DH chain with the same joint axes, by the common-normal
  construction (as UR's own calibration: nearly parallel axes 2-3-4 give
  common normals far away, so d deltas of metres to hundreds of metres that
  cancel in the FK). The last DH frame is put on the last axis with the nominal
  theta_n, d_n, a_n, alpha_n; the tool point is re-expressed in it. ``robots.load_robot(
  name, calibration=...)`` reads the file back; calibration.conf is written for
  UR-type arms only (it is a UR controller's file).
- ``ros_kinematics``: a ur_description style kinematics YAML, per joint x y
  z roll pitch yaw (URDF fixed-axis rpy, R = Rz(yaw) Ry(pitch) Rx(roll)) of
  the joint frame in the previous one, the joint turning about its z; this
  represents any chain exactly. The tool point (in the wrist_3 frame) and the
  base transform are extra fields beside ``kinematics``.

Each export says which model it holds and, where the caller knows the held-out errors
(``export_notes``, with a run's held-out comparison), what it loses against the recommended
model held out, and where the recommended model has terms that no controller's kinematics
holds, that ``calib compensate`` applies them, and flags implausible DH deltas
(``export_notes``). Standard DH has no other form: for non-parallel
axes the common normal, and so each d, theta, a, alpha, is unique (up to the sign of x),
so the same FK cannot be written with smaller deltas.

A model with the compliance option keeps its compliances as a field, by name
(``compliance_rad_per_nm``: c2, c3 of a UR-type arm, ``terms.compliance_names``): the
exported geometry is the robot's at q + C tau(q) (``calib_lib.robot.gravity``).
The tests check each export with their own FK code, independent of this module.
"""

from __future__ import annotations

import math

import numpy as np
import yaml

from calib_lib.calibrate import plausibility_findings
from calib_lib.calibrate.measurement import unit
from calib_lib.calibrate.terms import SWITCHES
from calib_lib.robot import chain_ik, gravity, kinematics
from calib_lib.robot.geometry import matrix_rotation_vector, matrix_rpy, rotate, translate
from calib_lib.robot.robots import Robot

ROS_LINKS = ("shoulder", "upper_arm", "forearm", "wrist_1", "wrist_2", "wrist_3")
PARALLEL_SINE = 1e-12  # axes closer to parallel than this are treated as parallel
CONF_NOTE = (
    "true = nominal + delta; standard DH, T = Rz(theta + q) Tz(d) Tx(a) Rx(alpha) (m, rad).",
    "Large delta_d of joints 2-4 (metres to hundreds of metres) are expected, as in UR's own",
    "files: axes 2, 3 and 4 are nearly parallel, so the common normals that DH places the",
    "frames on lie far out along the axes, and the d offsets of consecutive joints cancel",
    "in the forward kinematics.",
)  # comment lines of calibration.conf (UR's format takes # comments)


def geometric_part(model):
    """The geometric model of a geometric or hybrid model."""
    return getattr(model, "geometric", model)


def link_parts(chain) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per joint (Rz(theta) Tz(d), Tx(a) Rx(alpha) Ry(beta)) of the parametric chain."""
    rows = np.asarray(chain, dtype=float)[:-3].reshape(-1, 5)
    return [
        (rotate("z", th) @ translate(z=d), translate(x=a) @ rotate("x", al) @ rotate("y", be))
        for th, d, a, al, be in rows
    ]


# --------------------------------------------------------------------------- JSON


def parameters_json(model) -> dict:
    """The identified parameters with uncertainties (m, rad; compliances rad/(N m))."""
    geo = geometric_part(model)
    nominal = geo.nominal_values()
    rows = {}
    for k, name in enumerate(geo.names):
        entry = {"value": float(geo.values[k]), "unit": unit(name), "identified": bool(geo.free[k])}
        if k < geo.measurement.n_chain:
            entry["nominal"] = float(nominal[k])
        if geo.free[k]:
            entry["std_error"] = float(geo.std_errors[k])
        else:
            entry["fixed_because"] = geo.reasons.get(name, "")
        rows[name] = entry
    rotation, translation = geo.base_transform()
    return {
        "model": model.method,
        "robot": geo.robot.name,
        "convention": "per joint T = Rz(q + theta) Tz(d) Tx(a) Rx(alpha) Ry(beta); tool point "
        "in the flange frame; p_tracker = R p_base + t",
        "parameters": rows,
        "tool_point_m": geo.chain[-3:].tolist(),
        "tracker_from_base": {
            "R": rotation.tolist(),
            "t_m": translation.tolist(),
            "rotation_vector_rad": matrix_rotation_vector(rotation).tolist(),
        },
        "compliance_rad_per_nm": geo.named_compliances() if geo.terms.compliance else None,
        "gravity_model": gravity.model_description(geo.robot) if geo.terms.compliance else None,
        "flange_from_probe": None  # a 6-DoF probe: R_flange_probe
        if geo.measurement.probe_rotation0 is None
        else geo.probe_rotation().tolist(),
        "residual_sigma_m": geo.sigma_m,
        "plausibility": [f.to_dict() for f in plausibility_findings.findings(model)],
        "note": _note(model, geo),
    }


def _note(model, geo) -> str:
    """What the DH and ROS exports leave out of this model (they hold the chain only)."""
    parts = []
    if hasattr(model, "svr") or hasattr(getattr(model, "model", None), "svr"):
        parts.append("geometric part of a hybrid model: the MLS-SVR residual map is not exported")
    extra = [n for n in SWITCHES if getattr(geo.terms, n)]
    extra += ["joint-periodic"] if geo.terms.harmonics else []
    if extra:
        parts.append(
            "calibration.conf and kinematics.yaml hold the chain only, not the "
            f"{', '.join(extra)} terms (their values are here; calib compensate applies them)"
        )
    return "; ".join(parts)


# --------------------------------------------------------------------------- DH / UR


def _closest(o, u, p, v):
    """Parameters (s, t) of the closest points o + s u and p + t v of two lines (unit u, v)."""
    w = o - p
    b, d, e = u @ v, u @ w, v @ w
    denom = 1.0 - b * b
    s = (b * e - d) / denom
    return s, e + s * b


def _signed_angle(a, b, axis) -> float:
    """Angle from a to b about axis (all unit, a and b perpendicular to axis)."""
    return math.atan2(float(np.cross(a, b) @ axis), float(a @ b))


def dh_chain(chain, nominal: Robot) -> tuple[np.ndarray, np.ndarray]:
    """(DH table (n, 4): theta, d, a, alpha, tool point in the last DH frame (3,)).

    The standard DH chain with the joint axes of the parametric chain at q = 0,
    frame 0 the chain's base frame (z0 on axis 1). For each link the common
    normal of axes i and i+1 gives x_i (its sign the one nearer the chain's
    own x_i, i.e. the smaller theta change); exactly parallel axes take the
    normal at the nominal d_i. The last frame sits on axis n at the nominal
    theta_n, d_n, a_n, alpha_n (zero deltas: any frame turning with joint n is exact) and
    the tool point is re-expressed in it.
    """
    parts = link_parts(chain)
    joints = len(parts)
    frames = [np.eye(4)]  # F_k: frame after joint k at q = 0 (joint k+1 turns about its z)
    for rz, rest in parts:
        frames.append(frames[-1] @ rz @ rest)
    table = np.zeros((joints, 4))
    dh = np.eye(4)
    for i in range(joints - 1):
        o, x_prev, z_prev = dh[:3, 3], dh[:3, 0], dh[:3, 2]
        p, z = frames[i + 1][:3, 3], frames[i + 1][:3, 2]
        reference = frames[i + 1][:3, 0]
        n = np.cross(z_prev, z)
        if np.linalg.norm(n) > PARALLEL_SINE:
            s, t = _closest(o, z_prev, p, z)
            foot_a, foot_b = o + s * z_prev, p + t * z
            x = n / np.linalg.norm(n)
        else:
            s = nominal.d[i]
            foot_a = o + s * z_prev
            offset = p - foot_a
            offset -= (offset @ z_prev) * z_prev
            size = np.linalg.norm(offset)
            x = offset / size if size > 0 else reference - (reference @ z_prev) * z_prev
            x /= np.linalg.norm(x)
            foot_b = foot_a + offset
        if x @ reference < 0:
            x = -x
        a = float((foot_b - foot_a) @ x)
        theta = _signed_angle(x_prev, x, z_prev)
        alpha = _signed_angle(z_prev, z, x)
        table[i] = (theta, s, a, alpha)
        dh = dh @ rotate("z", theta) @ translate(z=s) @ translate(x=a) @ rotate("x", alpha)
        dh[:3, 3] = foot_a + a * x  # the same point, without accumulated rounding
    table[-1] = (nominal.theta_offset[-1], nominal.d[-1], nominal.a[-1], nominal.alpha[-1])
    dh = dh @ rotate("z", table[-1, 0]) @ translate(z=table[-1, 1])
    dh = dh @ translate(x=table[-1, 2]) @ rotate("x", table[-1, 3])
    tool_world = frames[joints] @ np.append(np.asarray(chain)[-3:], 1.0)
    tool = np.linalg.solve(dh, tool_world)[:3]
    return table, tool


def _wrap(angle):
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def ur_deltas(model) -> dict:
    """UR style DH deltas (true = nominal + delta), the tool point and the base transform."""
    geo = geometric_part(model)
    nominal = geo.robot
    table, tool = dh_chain(geo.chain, nominal)
    rotation, translation = geo.base_transform()
    return {
        "delta_theta": _wrap(table[:, 0] - np.array(nominal.theta_offset)).tolist(),
        "delta_d": (table[:, 1] - np.array(nominal.d)).tolist(),
        "delta_a": (table[:, 2] - np.array(nominal.a)).tolist(),
        "delta_alpha": _wrap(table[:, 3] - np.array(nominal.alpha)).tolist(),
        "nominal_robot": nominal.name,
        "tool_point_m": tool.tolist(),
        "tracker_from_base": {"R": rotation.tolist(), "t_m": translation.tolist()},
        "compliance_rad_per_nm": geo.named_compliances() if geo.terms.compliance else None,
    }


def _comment(text: str, prefix: str) -> list[str]:
    """Comment lines of at most 96 characters of text, each starting with prefix."""
    import textwrap

    return [prefix + line for line in textwrap.wrap(text, 96 - len(prefix))]


def calibration_conf(deltas: dict, notes=()) -> str:
    """The [DH] section of a UR controller calibration.conf for ``ur_deltas``, with the
    ``export_notes`` as comments."""
    lines = ["[DH]", *(f"  # {line}" for line in CONF_NOTE)]
    for note in notes:
        lines += _comment(note, "  # ")
    for key in ("delta_theta", "delta_a", "delta_d", "delta_alpha"):
        lines.append(f"  {key} = [" + ", ".join(repr(float(v)) for v in deltas[key]) + "]")
    return "\n".join(lines) + "\n"


def robot_from_deltas(nominal: Robot, deltas: dict) -> Robot:
    """The DH robot of ``ur_deltas`` with its tool point."""
    return nominal.with_deltas(
        deltas["delta_theta"], deltas["delta_a"], deltas["delta_d"], deltas["delta_alpha"]
    ).with_tool(deltas["tool_point_m"])


def fk_from_deltas(nominal: Robot, deltas: dict, q) -> np.ndarray:
    """Tracker-frame positions (N, 3) of ``ur_deltas`` by the plain DH FK."""
    robot = robot_from_deltas(nominal, deltas)
    frame = deltas["tracker_from_base"]
    return kinematics.fk(robot, q) @ np.array(frame["R"]).T + np.array(frame["t_m"])


# --------------------------------------------------------------------------- ROS


def ros_kinematics(model, hash_name: str = "calib_lib") -> dict:
    """ur_description style kinematics (joint origins), plus tool point and base transform.

    The links are named as in ur_description for a 6-joint UR-type arm, by the robot's
    joint names otherwise.
    """
    geo = geometric_part(model)
    parts = link_parts(geo.chain)
    links = ROS_LINKS if chain_ik.is_ur_type(geo.robot) else geo.robot.joint_names
    kin = {}
    previous = geo.robot.base_matrix() if geo.robot.has_base else np.eye(4)  # DH frame 0
    for name, (rz, rest) in zip(links, parts, strict=True):
        origin = previous @ rz
        roll, pitch, yaw = matrix_rpy(origin[:3, :3])
        x, y, z = origin[:3, 3]
        kin[name] = {
            "x": float(x),
            "y": float(y),
            "z": float(z),
            "roll": roll,
            "pitch": pitch,
            "yaw": yaw,
        }
        previous = rest
    kin["hash"] = hash_name
    tool = previous @ np.append(geo.chain[-3:], 1.0)
    rotation, translation = geo.base_transform()
    return {
        "kinematics": kin,
        "calib_lib": {
            f"tool_point_in_{links[-1]}_m": tool[:3].tolist(),
            "tracker_from_base": {"R": rotation.tolist(), "t_m": translation.tolist()},
            "compliance_rad_per_nm": geo.named_compliances() if geo.terms.compliance else None,
            "convention": "joint i: origin (x y z roll pitch yaw) in the previous joint's "
            "frame, then a rotation q_i about z; URDF rpy R = Rz(yaw) Ry(pitch) Rx(roll)",
        },
    }


def ros_yaml(spec: dict) -> str:
    return yaml.safe_dump(spec, sort_keys=False, default_flow_style=False)


def write_all(model, folder, notes: tuple[str, str]) -> dict:
    """parameters.json, ur_deltas.json, kinematics.yaml and, for a UR-type arm, the controller's
    calibration.conf into folder. ``notes`` (``export_notes.export_notes``): every file
    says the first (a field "export" of the JSON files, comments of the others), the DH
    files (ur_deltas.json, calibration.conf) also the second, a warning of their values."""
    import json
    from pathlib import Path

    from calib_lib.files import write_text

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    held, warning = notes
    deltas = ur_deltas(model)
    dh = [n for n in (held, warning) if n]  # the DH files get the warning of their values
    comments = "".join(line + "\n" for line in _comment(held, "# "))
    files = {
        "parameters.json": json.dumps(parameters_json(model) | {"export": [held]}, indent=1) + "\n",
        "ur_deltas.json": json.dumps(deltas | {"export": dh}, indent=1) + "\n",
        "calibration.conf": calibration_conf(deltas, dh),
        "kinematics.yaml": comments + ros_yaml(ros_kinematics(model)),
    }
    if not chain_ik.is_ur_type(geometric_part(model).robot):
        del files["calibration.conf"]  # a UR controller's file
    return {name: write_text(folder / name, text) for name, text in files.items()}
