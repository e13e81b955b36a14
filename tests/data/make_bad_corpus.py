"""Write the corpus of malformed datasets, tests/data/bad/: one folder per case.

Each case folder holds a dataset (dataset.yaml and its files, or the files
without it) and ``expected_error.txt``: a regular expression the one-line
error of ``calib run`` must match, or ``ok`` for a case that must run
(an extra unknown column is allowed). Cases share two small valid bases,
``_base_recording`` (a 40 s simulated run, joints at 25 Hz) and
``_base_static`` (60 static poses), by relative paths.

    python tests/data/make_bad_corpus.py [tests/data/bad]

The output is deterministic (seeded), so the committed corpus can be
regenerated and compared.
"""

from __future__ import annotations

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


def _recording_spec(name: str, **changes) -> dict:
    spec = {
        "name": name,
        "kind": "timeseries",
        "robot": "ur5",
        "tool_offset_m": [0.0, 0.0, 0.1695],
        "joints": {"file": f"{RECORDING}/joints.csv", "format": "csv", "angle_unit": "rad"},
        "tracker": {"file": f"{RECORDING}/tracker.csv", "format": "csv", "length_unit": "mm"},
        "source": "simulated",
    }
    spec.update(changes)
    return spec


def _static_spec(name: str, **changes) -> dict:
    spec = {
        "name": name,
        "kind": "static",
        "robot": "ur5",
        "tool_offset_m": [0.0, 0.0, 0.1695],
        "poses": {"file": f"{STATIC}/poses.csv", "angle_unit": "rad", "length_unit": "mm"},
        "source": "simulated",
    }
    spec.update(changes)
    return spec


def _write_yaml(folder: Path, spec) -> None:
    (folder / "dataset.yaml").write_text(yaml.safe_dump(spec, sort_keys=False))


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

    def case(name: str, expected: str, spec=None, files=None):
        folder = root / name
        folder.mkdir()
        if spec is not None:
            _write_yaml(folder, spec)
        for file, content in (files or {}).items():
            if isinstance(content, bytes):
                (folder / file).write_bytes(content)
            else:
                _lines(folder / file, content)
        (folder / "expected_error.txt").write_text(expected + "\n")

    def own_joints(name, expected, lines, **changes):
        spec = _recording_spec(
            name, joints={"file": "joints.csv", "format": "csv", "angle_unit": "rad"}, **changes
        )
        case(name, expected, spec, {"joints.csv": lines})

    def own_tracker(name, expected, lines, length_unit="mm"):
        spec = _recording_spec(
            name, tracker={"file": "tracker.csv", "format": "csv", "length_unit": length_unit}
        )
        case(name, expected, spec, {"tracker.csv": lines})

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


if __name__ == "__main__":
    build(Path(sys.argv[1]) if len(sys.argv) > 1 else HERE / "bad")
