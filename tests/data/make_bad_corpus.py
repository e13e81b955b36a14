"""Write the corpus of malformed datasets, tests/data/bad/: one folder per case.

Each case folder holds a dataset (dataset.yaml and its files, or the files
without it) and ``expected_error.txt``: a regular expression the one-line
error of ``calib run`` must match, ``ok`` for a case that must run (an extra
unknown column is allowed), or ``sync-ok`` for a recording with single
outliers that ``calib sync`` must drop and count: ``expected_counts.json``
holds the counts of sync.json it must give. Cases share two small valid bases,
``_base_recording`` (a 40 s simulated run, joints at 25 Hz) and
``_base_static`` (60 static poses), by relative paths.

    python tests/data/make_bad_corpus.py [tests/data/bad]

The output is deterministic (seeded), so the committed corpus can be
regenerated and compared.
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import numpy as np
import yaml

from calib_lib import io
from calib_lib.simulate import simulate

HERE = Path(__file__).resolve().parent
RECORDING = "../_base_recording"
STATIC = "../_base_static"


def _spec(name: str, kind: str, files: dict, changes: dict) -> dict:
    """A dataset.yaml of the simulated UR5 with its stream or pose files, then the changes."""
    spec = {"name": name, "kind": kind, "robot": "ur5", "tool_offset_m": [0.0, 0.0, 0.1695]}
    return spec | files | {"source": "simulated"} | changes


def _recording_spec(name: str, **changes) -> dict:
    files = {
        "joints": {"file": f"{RECORDING}/joints.csv", "format": "csv", "angle_unit": "rad"},
        "tracker": {"file": f"{RECORDING}/tracker.csv", "format": "csv", "length_unit": "mm"},
    }
    return _spec(name, "timeseries", files, changes)


def _static_spec(name: str, **changes) -> dict:
    poses = {"file": f"{STATIC}/poses.csv", "angle_unit": "rad", "length_unit": "mm"}
    return _spec(name, "static", {"poses": poses}, changes)


def _write_yaml(folder: Path, spec) -> None:
    (folder / "dataset.yaml").write_text(yaml.safe_dump(spec, sort_keys=False))


def _yaml_text(spec) -> list[str]:
    return yaml.safe_dump(spec, sort_keys=False).splitlines()


def _robot_yaml(d1: float = 0.089159, **changes) -> list[str]:
    """A UR5 robot YAML (m, rad) with another d1 (m) or top-level keys changed."""
    d, a = [d1, 0, 0, 0.10915, 0.09465, 0.0823], [0, -0.425, -0.39225, 0, 0, 0]
    alpha = [1.5707963267948966, 0, 0, 1.5707963267948966, -1.5707963267948966, 0]
    spec = {
        "name": "my-ur5",
        "joint_names": [f"joint_{i}" for i in range(1, 7)],
        "dh": [{"d": d[i], "a": a[i], "alpha": alpha[i]} for i in range(6)],
    }
    spec.update(changes)
    return _yaml_text(spec)


def _alias_bomb() -> list[str]:
    """Nine levels of nine aliases each: 387 million values once expanded."""
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{k}: &a{k} [{', '.join([f'*a{k - 1}'] * 9)}]" for k in range(1, 9)]
    return lines + ["name: bomb"]


def _bases(root: Path):
    """The two valid bases; returns (joints table lines, tracker lines, poses lines)."""
    rec = simulate("quick", seed=21, waypoints=6, duration=40.0)
    t, q = rec.joint_t[::5], rec.joint_q[::5]  # 25 Hz keeps the files small
    base = root / "_base_recording"
    base.mkdir(parents=True)
    io.write_joints(base / "joints.csv", t, np.round(q, 7))
    io.write_tracker(base / "tracker.csv", rec.tracker_t, np.round(rec.tracker_xyz, 7))
    io.write_joints(base / "joints.bag", t[:300], q[:300], fmt="rosbag1")
    static = root / "_base_static"
    static.mkdir()
    mask = rec.static_mask()
    pick = np.flatnonzero(mask)[:60]
    io.write_poses(
        static / "poses.csv",
        np.round(rec.tracker_q[pick], 7),
        np.round(rec.tracker_xyz[pick], 7),
        group=np.arange(len(pick)),
    )
    other = simulate("quick", seed=22, waypoints=6, duration=40.0)
    io.write_tracker(
        base / "tracker_other_run.csv", other.tracker_t, np.round(other.tracker_xyz, 7)
    )
    moving = simulate("quick", seed=23, waypoints=6, duration=40.0, dwell=0.0)
    io.write_joints(
        base / "joints_no_dwell.csv", moving.joint_t[::5], np.round(moving.joint_q[::5], 7)
    )
    io.write_tracker(
        base / "tracker_no_dwell.csv", moving.tracker_t, np.round(moving.tracker_xyz, 7)
    )
    return (
        (base / "joints.csv").read_text().splitlines(),
        (base / "tracker.csv").read_text().splitlines(),
        (static / "poses.csv").read_text().splitlines(),
    )


def _lines(path: Path, lines) -> None:
    path.write_text("\n".join(lines) + "\n")


def _cell(lines, row: int, column: int, value: str) -> list[str]:
    """Lines with one cell replaced (row counts data rows from 1)."""
    out = list(lines)
    cells = out[row].split(",")
    cells[column] = value
    out[row] = ",".join(cells)
    return out


def build(root: Path) -> None:
    """Write every case below root (removing an old corpus first)."""
    if root.exists():
        shutil.rmtree(root)
    joints, tracker, poses = _bases(root)
    head = joints[:301]  # reader checks need no whole recording

    def case(name: str, expected: str, spec=None, files=None, counts=None):
        folder = root / name
        folder.mkdir()
        if spec is not None:
            _write_yaml(folder, spec)
        if counts is not None:
            (folder / "expected_counts.json").write_text(json.dumps(counts, indent=1) + "\n")
        for file, content in (files or {}).items():
            if file.endswith("/"):
                (folder / file).mkdir()
                (folder / file / "README.txt").write_text("a folder, not a file\n")
            elif isinstance(content, bytes):
                (folder / file).write_bytes(content)
            else:
                _lines(folder / file, content)
        (folder / "expected_error.txt").write_text(expected + "\n")

    def own_joints(name, expected, lines, counts=None, **changes):
        spec = _recording_spec(
            name, joints={"file": "joints.csv", "format": "csv", "angle_unit": "rad"}, **changes
        )
        case(name, expected, spec, {"joints.csv": lines}, counts)

    def own_tracker(name, expected, lines, length_unit="mm", counts=None):
        spec = _recording_spec(
            name, tracker={"file": "tracker.csv", "format": "csv", "length_unit": length_unit}
        )
        case(name, expected, spec, {"tracker.csv": lines}, counts)

    def own_yaml(name, expected, lines):
        case(name, expected, files={"dataset.yaml": lines})

    def own_robot(name, expected, lines):
        case(name, expected, _recording_spec(name, robot="robot.yaml"), {"robot.yaml": lines})

    def own_poses(name, expected, lines):
        spec = _static_spec(
            name, poses={"file": "poses.csv", "angle_unit": "rad", "length_unit": "mm"}
        )
        case(name, expected, spec, {"poses.csv": lines})

    case(
        "missing-dataset-yaml",
        r"dataset\.yaml: missing dataset\.yaml",
        files={"joints.csv": joints[:5]},
    )
    case("yaml-not-a-mapping", r"dataset\.yaml: expected a mapping", ["a", "b"])
    case(
        "missing-name",
        r"dataset\.yaml: .*name",
        {k: v for k, v in _recording_spec("x").items() if k != "name"},
    )
    case("unknown-kind", r"dataset\.yaml: .*kind", _recording_spec("unknown-kind", kind="movie"))
    case(
        "unknown-source",
        r"dataset\.yaml: .*source",
        _recording_spec("unknown-source", source="guessed"),
    )
    case(
        "unknown-robot",
        r"dataset\.yaml: robot 'ur7' is neither a built-in model",
        _recording_spec("unknown-robot", robot="ur7"),
    )
    case(
        "unknown-format",
        r"dataset\.yaml: joints\.format 'xlsx' is not one of",
        _recording_spec(
            "unknown-format",
            joints={"file": f"{RECORDING}/joints.csv", "format": "xlsx", "angle_unit": "rad"},
        ),
    )
    case(
        "misspelt-key",
        r"did you mean 'tool_offset_m'",
        {
            **{k: v for k, v in _recording_spec("misspelt-key").items() if k != "tool_offset_m"},
            "tool_offset": [0.0, 0.0, 0.1695],
        },
    )
    case(
        "tool-offset-in-mm",
        r"tool_offset_m.*mm",
        _recording_spec("tool-offset-in-mm", tool_offset_m=[0.0, 0.0, 169.5]),
    )
    case(
        "missing-file",
        r"nothere\.csv: .*not found",
        _recording_spec(
            "missing-file", joints={"file": "nothere.csv", "format": "csv", "angle_unit": "rad"}
        ),
    )
    own_joints("empty-file", r"joints\.csv: .*empty", [])
    own_tracker("header-only", r"tracker\.csv: .*(no data|header only|at least)", tracker[:1])
    own_joints(
        "missing-column",
        r"joints\.csv: 5 joint columns \(q1, q2, q4, q5, q6\)",
        [",".join(c for i, c in enumerate(line.split(",")) if i != 3) for line in head],
    )
    own_joints(
        "extra-unknown-column",
        "ok",
        [f"{line},{'temperature' if i == 0 else '21.5'}" for i, line in enumerate(joints)],
    )
    own_joints(
        "non-numeric-cell",
        r"joints\.csv: line 11, column 'q2'.*not a number",
        _cell(head, 10, 2, "abc"),
    )
    own_joints("nan-cell", r"joints\.csv: line 21, column 'q4'.*NaN", _cell(head, 20, 4, "nan"))
    own_tracker("inf-cell", r"tracker\.csv: line 31, column 'y'.*inf", _cell(tracker, 30, 2, "inf"))
    backwards = [head[0]] + head[1:][::-1]
    own_joints("time-runs-backwards", r"joints\.csv: time runs backwards", backwards)
    degrees = [head[0]] + [
        ",".join([c.split(",")[0]] + [f"{np.degrees(float(v)):.5f}" for v in c.split(",")[1:]])
        for c in head[1:]
    ]
    own_joints("degrees-declared-rad", r"joints\.csv: .*are the angles in degrees", degrees)
    metres = [tracker[0]] + [
        ",".join([r.split(",")[0]] + [f"{float(v) / 1000:.7f}" for v in r.split(",")[1:]])
        for r in tracker[1:]
    ]
    own_tracker("metres-declared-mm", r"tracker\.csv: positions span only .* are they in m", metres)
    centimetres = [tracker[0]] + [
        ",".join([r.split(",")[0]] + [f"{float(v) / 10:.7f}" for v in r.split(",")[1:]])
        for r in tracker[1:]
    ]
    own_tracker(
        "centimetres-declared-mm",
        r"tracker\.csv: positions look .*x too small for ur5 .*recorded in cm but declared mm\?",
        centimetres,
    )
    own_poses(
        "poses-centimetres-declared-mm",
        r"poses\.csv: positions look .*x too small for ur5 .*recorded in cm but declared mm\?",
        [poses[0]]
        + [
            ",".join(
                c.split(",")[:6]
                + [f"{float(v) / 10:.7f}" for v in c.split(",")[6:9]]
                + c.split(",")[9:]
            )
            for c in poses[1:]
        ],
    )
    own_joints(
        "five-joints", r"joints\.csv: .*q6", [",".join(line.split(",")[:6]) for line in head]
    )
    own_joints(
        "truncated-row",
        r"joints\.csv: line \d+: .*fields",
        head[:-1] + [head[-1][: len(head[-1]) // 2]],
    )
    bag = (root / "_base_recording" / "joints.bag").read_bytes()
    case(
        "truncated-bag",
        r"joints\.bag: .*(truncated|corrupt)",
        _recording_spec("truncated-bag", joints={"file": "joints.bag", "format": "rosbag1"}),
        {"joints.bag": bag[: len(bag) // 2]},
    )
    rec = simulate("quick", seed=21, waypoints=6, duration=40.0)
    wrong = root / "bag-wrong-joint-names"
    wrong.mkdir()
    io.write_joints(
        wrong / "joints.bag",
        rec.joint_t[::25],
        rec.joint_q[::25],
        fmt="rosbag1",
        joint_names=[f"axis_{i}" for i in range(1, 7)],
    )
    _write_yaml(
        wrong,
        _recording_spec(
            "bag-wrong-joint-names", joints={"file": "joints.bag", "format": "rosbag1"}
        ),
    )
    (wrong / "expected_error.txt").write_text(r"joints\.bag: .*shoulder_pan_joint" + "\n")
    case(
        "sa-no-time-column",
        r"tracker\.txt: .*time",
        _recording_spec(
            "sa-no-time-column",
            tracker={"file": "tracker.txt", "format": "sa", "length_unit": "mm"},
        ),
        {
            "tracker.txt": [
                "// Spatial Analyzer point export",
                "// Collection, Group, Target, X, Y, Z",
            ]
            + [
                f"A,Tracker,P{k:04d},{r.split(',')[1]},{r.split(',')[2]},{r.split(',')[3]}"
                for k, r in enumerate(tracker[1:])
            ]
        },
    )
    case(
        "rtde-missing-joint",
        r"joints\.txt: .*actual_q_5",
        _recording_spec("rtde-missing-joint", joints={"file": "joints.txt", "format": "rtde"}),
        {
            "joints.txt": [" ".join(["timestamp"] + [f"actual_q_{i}" for i in range(5)])]
            + [" ".join(line.split(",")[:6]) for line in head[1:]]
        },
    )
    case(
        "streams-do-not-overlap",
        r"tracker_other_run\.csv: .*do not overlap in time",
        _recording_spec(
            "streams-do-not-overlap",
            tracker={
                "file": f"{RECORDING}/tracker_other_run.csv",
                "format": "csv",
                "length_unit": "mm",
            },
        ),
    )
    case(
        "no-static-points",
        r"tracker_no_dwell\.csv: found \d+ static points .* 10 are needed",
        _recording_spec(
            "no-static-points",
            joints={
                "file": f"{RECORDING}/joints_no_dwell.csv",
                "format": "csv",
                "angle_unit": "rad",
            },
            tracker={
                "file": f"{RECORDING}/tracker_no_dwell.csv",
                "format": "csv",
                "length_unit": "mm",
            },
        ),
    )
    own_poses(
        "fewer-static-than-parameters",
        r"poses\.csv: 6 static poses, fewer than the 10",
        poses[:7],
    )
    same = [poses[0]] + [poses[1]] * 50
    same = [same[0]] + [",".join(row.split(",")[:-1] + [str(k)]) for k, row in enumerate(same[1:])]
    own_poses("all-points-at-one-pose", r"poses\.csv: the static points lie at one place", same)
    own_poses(
        "group-not-integer",
        r"poses\.csv: line 4, column 'group'.*not an integer",
        _cell(poses, 3, -1, "2.5"),
    )
    own_poses("nan-in-positions", r"poses\.csv: line 6, column 'x'.*NaN", _cell(poses, 5, 6, "nan"))
    sigmas = [poses[0] + ",sigma_x_mm,sigma_y_mm,sigma_z_mm"]
    sigmas += [f"{row},0.01,{0 if k == 3 else 0.02},0.05" for k, row in enumerate(poses[1:])]
    own_poses(
        "per-axis-sigma-not-positive",
        r"poses\.csv: line 5, column 'sigma_y_mm': 0 mm is not a 1-sigma uncertainty",
        sigmas,
    )
    euler = [poses[0] + ",angle1,angle2,angle3"] + [f"{row},10,20,30" for row in poses[1:]]
    poses_entry = {"file": "poses.csv", "angle_unit": "rad", "length_unit": "mm"}
    convention = {"form": "euler", "sequence": "xyz", "unit": "deg"}  # no axes
    name = "orientation-convention-incomplete"
    spec = _static_spec(name, poses=poses_entry | {"orientation": convention})
    case(
        name,
        r"dataset\.yaml: poses\.orientation: form euler needs key 'axes'",
        spec,
        {"poses.csv": euler},
    )
    _hostile_cases(
        case, own_joints, own_tracker, own_poses, own_yaml, own_robot, joints, tracker, poses
    )
    _outlier_cases(own_joints, own_tracker, joints, tracker)


def _hostile_cases(
    case, own_joints, own_tracker, own_poses, own_yaml, own_robot, joints, tracker, poses
):
    """Hostile and careless files: unsafe YAML, absurd values, folders for files."""
    spec = _yaml_text(_recording_spec("yaml"))
    own_yaml(
        "yaml-python-tag",
        r"dataset\.yaml: not valid YAML \(line 1, column 7: could not determine a constructor "
        r"for the tag .*python/object/apply:os\.system",
        ["name: !!python/object/apply:os.system [echo owned]"] + spec[1:],
    )
    own_yaml(
        "yaml-syntax-error",
        r"dataset\.yaml: not valid YAML \(line \d+, column \d+: ",
        spec[:2] + ["robot: [ur5"] + spec[3:],
    )
    own_yaml("yaml-alias-bomb", r"dataset\.yaml: .*aliases expand to more than", _alias_bomb())
    own_yaml(
        "yaml-duplicate-key",
        r"dataset\.yaml: not valid YAML \(line \d+, column 1: duplicate key 'source' "
        r"\(first on line \d+\)",
        spec + ["source: measured"],
    )
    own_yaml("yaml-nested-too-deep", r"dataset\.yaml: .*nested too deeply", ["[" * 5000])
    case(
        "yaml-not-utf8", r"dataset\.yaml: not a text file", files={"dataset.yaml": b"\xff\xfe\x00"}
    )
    own_robot(
        "robot-link-in-mm",
        r"robot\.yaml: dh row 1, d: 89\.159 m lies beyond \+-5 m; is it in mm\?",
        _robot_yaml(d1=89.159),
    )
    own_robot(
        "robot-infinite-value",
        r"robot\.yaml: tool_offset_m, z: inf is not finite",
        _robot_yaml() + ["tool_offset_m: [0, 0, .inf]"],
    )
    own_robot(
        "robot-duplicate-key",
        r"robot\.yaml: not valid YAML \(.*duplicate key 'name'",
        _robot_yaml() + ["name: other"],
    )
    own_robot(
        "robot-joint-names-not-text",
        r"robot\.yaml: 'joint_names' must be non-empty text",
        _robot_yaml(joint_names=[[1], 2, 3, 4, 5, 6]),
    )
    own_tracker(
        "absurd-time-stamp",
        r"tracker\.csv: line 11: time 1e\+300 s lies beyond",
        _cell(tracker, 10, 0, "1e300"),
    )
    own_tracker(
        "tracker-blunder-absurd-size",
        r"tracker\.csv: line 21: position .* mm lies more than 100 m from the origin",
        _cell(tracker, 20, 1, "1e298"),
    )
    own_poses(
        "poses-absurd-position",
        r"poses\.csv: line 8: position .* mm lies more than 100 m from the origin",
        _cell(poses, 7, 7, "-4e5"),
    )
    spread = [joints[0]] + [
        ",".join([f"{1000.0 * k:.1f}"] + line.split(",")[1:]) for k, line in enumerate(joints[1:])
    ]
    own_joints("stream-spans-days", r"joints\.csv: the stream spans .* more than 86400 s", spread)
    case(
        "data-file-is-a-folder",
        r"joints\.csv: is a folder, expected a text file",
        _recording_spec(
            "data-file-is-a-folder",
            joints={"file": "joints.csv", "format": "csv", "angle_unit": "rad"},
        ),
        {"joints.csv/": None},
    )


def _outlier_cases(own_joints, own_tracker, joints, tracker):
    """Single outliers in good recordings: dropped and counted by calib sync."""
    n_joints, n_tracker = len(joints) - 1, len(tracker) - 1
    own_tracker(
        "lone-zero-tracker-sample",
        "sync-ok",
        [tracker[0]]
        + tracker[1:201]
        + ["{},0,0,0".format(tracker[201].split(",")[0])]
        + tracker[202:],
        counts={"tracker_read": n_tracker, "tracker_outliers": 1, "joints_outliers": 0},
    )
    own_tracker(
        "lone-tracker-stamp-jump",
        "sync-ok",
        _cell(tracker, 150, 0, "98765.4"),
        counts={"tracker_read": n_tracker, "tracker_outliers": 1, "joints_outliers": 0},
    )
    own_joints(
        "lone-joint-stamp-jump",
        "sync-ok",
        _cell(joints, 400, 0, "3000000.0"),
        counts={"joints_read": n_joints, "joints_outliers": 1, "tracker_outliers": 0},
    )


if __name__ == "__main__":
    build(Path(sys.argv[1]) if len(sys.argv) > 1 else HERE / "bad")
