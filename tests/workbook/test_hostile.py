"""Hostile input: special files in every slot, tampered models, random damage (hypothesis).

The contract: ``calib`` exits 2 with one line ``error: <file>: <what>`` naming
a file, or succeeds with finite results; inputs are byte-identical afterwards.
"""

import contextlib
import hashlib
import io as stdio
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

from calib_lib import io
from calib_lib.calibrate import models
from calib_lib.workbook.cli import main

BAD = Path(__file__).parents[1] / "data" / "bad"
HANG_GUARD_S = 120  # generous: each command finishes in seconds
UR5_YAML = """name: my-ur5
joint_names: [j1, j2, j3, j4, j5, j6]
dh:
  - {d: 0.089159, alpha: 1.5707963267948966}
  - {a: -0.425}
  - {a: -0.39225}
  - {d: 0.10915, alpha: 1.5707963267948966}
  - {d: 0.09465, alpha: -1.5707963267948966}
  - {d: 0.0823}
"""


def _hashes(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def _static_dataset(folder: Path, robot: str = "ur5") -> Path:
    """A copy of the corpus's 60 static poses as a dataset folder."""
    folder.mkdir(parents=True)
    shutil.copy(BAD / "_base_static" / "poses.csv", folder / "poses.csv")
    io.write_dataset_yaml(
        folder,
        {
            "name": "static",
            "kind": "static",
            "robot": robot,
            "tool_offset_m": [0, 0, 0.1695],
            "poses": {"file": "poses.csv", "angle_unit": "rad", "length_unit": "mm"},
            "source": "simulated",
        },
    )
    return folder


def _recording(folder: Path, joints_format: str = "csv", robot: str = "ur5") -> Path:
    """A copy of the corpus's 40 s recording as a dataset folder (joints csv or rosbag2)."""
    folder.mkdir(parents=True)
    shutil.copy(BAD / "_base_recording" / "tracker.csv", folder / "tracker.csv")
    joints = {"file": "joints.csv", "format": "csv", "angle_unit": "rad"}
    if joints_format == "csv":
        shutil.copy(BAD / "_base_recording" / "joints.csv", folder / "joints.csv")
    else:
        stream = io.read_joints(BAD / "_base_recording" / "joints.csv")
        io.write_joints(folder / "joints_bag", stream.t, stream.q, fmt="rosbag2")
        joints = {"file": "joints_bag", "format": "rosbag2"}
    io.write_dataset_yaml(
        folder,
        {
            "name": "rec",
            "kind": "timeseries",
            "robot": robot,
            "tool_offset_m": [0, 0, 0.1695],
            "joints": joints,
            "tracker": {"file": "tracker.csv", "format": "csv", "length_unit": "mm"},
            "source": "simulated",
        },
    )
    return folder


def _fifo(path: Path) -> Path:
    """Replace path (a file) by a FIFO of the same name."""
    path.unlink()
    os.mkfifo(path)
    return path


def _model_file(folder: Path, method: str = "nominal") -> Path:
    data = io.load_dataset(_static_dataset(folder / f"data-{method}"))
    options = {"search": "given", "gamma": 1.0, "lam": 1e-3} if method == "mlssvr" else {}
    model = models.fit(method, data.poses, data.robot, **options)
    return models.save(model, folder / f"{method}.json")


def _slots(tmp: Path) -> dict[str, tuple[list[str], Path]]:
    """Per input slot: the calib command and the FIFO it must name."""
    joints_csv = tmp / "q.csv"
    shutil.copy(BAD / "_base_static" / "poses.csv", joints_csv)
    slots = {}
    for name in ("dataset.yaml", "joints.csv", "tracker.csv"):
        folder = _recording(tmp / f"rec-{name}")
        slots[name] = (["sync", str(folder)], _fifo(folder / name))
    folder = _static_dataset(tmp / "static-poses")
    slots["poses"] = (["fit", str(folder), "--method", "nominal"], _fifo(folder / "poses.csv"))
    folder = _static_dataset(tmp / "static-robot", robot="robot.yaml")
    slots["robot YAML"] = (["fit", str(folder), "--method", "nominal"], folder / "robot.yaml")
    os.mkfifo(folder / "robot.yaml")
    folder = _recording(tmp / "rec-bag", joints_format="rosbag2")
    storage = next(p for p in (folder / "joints_bag").iterdir() if p.name != "metadata.yaml")
    slots["ROS 2 bag storage"] = (["sync", str(folder)], _fifo(storage))
    model = _model_file(tmp)
    fifo_model = tmp / "fifo-model.json"
    os.mkfifo(fifo_model)
    slots["model file"] = (["predict", str(fifo_model), "--joints", str(joints_csv)], fifo_model)
    fifo_joints = tmp / "joints-fifo.csv"
    os.mkfifo(fifo_joints)
    slots["--joints"] = (["predict", str(model), "--joints", str(fifo_joints)], fifo_joints)
    return slots


def test_a_fifo_in_every_input_slot_gives_one_line_and_no_hang(tmp_path):
    slots = _slots(tmp_path)
    script = "import sys; from calib_lib.workbook.cli import main; sys.exit(main(sys.argv[1:]))"
    for slot, (command, fifo) in slots.items():
        out = tmp_path / f"out-{slot.replace(' ', '_')}"
        result = subprocess.run(
            [sys.executable, "-c", script, *command, "--out", str(out)],
            capture_output=True,
            text=True,
            timeout=HANG_GUARD_S,
            env=os.environ | {"PYTHONPATH": str(Path(__file__).parents[2])},
        )
        lines = result.stderr.splitlines()
        assert result.returncode == 2 and len(lines) == 1, (slot, result.stderr)
        assert lines[0].startswith(f"error: {fifo}: not a regular file"), (slot, lines[0])
        assert not out.exists(), slot


def _tampered(model: Path, folder: Path, change) -> Path:
    spec = json.loads(model.read_text())
    change(spec)
    path = folder / f"tampered-{len(list(folder.iterdir()))}.json"
    path.write_text(json.dumps(spec))
    return path


def _set(key, value):
    def change(spec):
        spec[key] = value

    return change


def test_model_values_within_the_limits_are_read(tmp_path):
    """The other side of the tampered table's edges: a translation of 99.5 m and a
    rotation 8e-10 from orthonormal (tolerance 1e-9) are read as written."""
    spec = json.loads(_model_file(tmp_path).read_text())
    spec |= {"translation_m": [0, 99.5, 0], "rotation": [[1, 0, 0], [0, 1, 0], [0, 0, 1 + 4e-10]]}
    model = models.from_dict(spec)
    assert model.translation[1] == 99.5 and model.rotation[2, 2] == 1 + 4e-10


@pytest.mark.parametrize(
    "method, change, message",
    [
        ("nominal", _set("rotation", [[0.0] * 3] * 3), r"rotation: not a proper rotation"),
        (
            "nominal",
            _set("rotation", [[1, 0, 0], [0, 1, 0], [0, 0, -1]]),
            r"rotation: not a proper rotation \(.*det -1\)",
        ),
        (
            "nominal",
            _set("rotation", [[1, 0, 0], [0, 1, 0], [0, 0, 1 + 1e-6]]),
            r"rotation: not a proper rotation",
        ),
        ("nominal", _set("translation_m", [0, "1", 0]), r"translation_m: expected numbers"),
        ("nominal", _set("translation_m", [0, 1e300, 0]), r"translation_m: 1e\+300 lies beyond"),
        (
            "nominal",
            _set("translation_m", [0, 100.5, 0]),
            r"translation_m: 100\.5 lies beyond \+-100\)$",
        ),
        (
            "nominal",
            _set("rotation", [[1, 0, 0], [0, 1, 0], [0, 0, 1 + 7.5e-10]]),
            r"rotation: not a proper rotation \(\|R'R - I\| = 1\.5e-09, det 1\)\)$",
        ),
        (
            "nominal",
            _set("rotation", [[2.5, 0, 0], [0, 1, 0], [0, 0, 1]]),
            r"rotation: 2\.5 lies beyond \+-2\)$",
        ),
        (
            "nominal",
            _set("rotation", [[[[1]]]]),
            r"rotation: expected numbers of shape \(3, 3\), got \[\[\[\[1\]\]\]\]\)$",
        ),
        ("nominal", lambda s: s["robot"].update(d=[0.1] * 5), r"robot: d must list 6 numbers"),
        ("nominal", lambda s: s["robot"].update(a=[0, -425, 0, 0, 0, 0]), r"robot: a 2: -425 m"),
        (
            "nominal",
            _set("method", "magic"),
            r"method: 'magic' is not one of 'nominal', 'mlssvr', 'geometric', 'hybrid', 'auto'\)$",
        ),
        ("mlssvr", lambda s: s.update(coef_m=s["coef_m"][:-1]), r"coef_m: expected numbers"),
        ("mlssvr", _set("gamma", -1.0), r"gamma: -1 is not within \[.*\]\)$"),
        ("mlssvr", _set("search", None), r"search: None is not one of"),
    ],
)
def test_a_tampered_model_names_its_file(method, change, message, tmp_path, capsys):
    model = _model_file(tmp_path, method)
    tampered = _tampered(model, tmp_path, change)
    joints = tmp_path / f"data-{method}" / "poses.csv"
    out = tmp_path / "p.csv"
    code = main(["predict", str(tampered), "--joints", str(joints), "--out", str(out)])
    err = capsys.readouterr().err.splitlines()
    assert code == 2 and len(err) == 1, err
    assert err[0].startswith(f"error: {tampered}: not a model file of calib fit ("), err[0]
    assert re.search(r"of calib fit \(" + message, err[0]), err[0]  # the message right after "("
    assert not out.exists()


@pytest.mark.parametrize(
    "text, message",
    [
        ('{"method": "nominal", "rotation": NaN}', r"not valid JSON \(NaN is not a number"),
        ('{"method": "nominal", "rotation": -Infinity}', r"not valid JSON \(-Infinity is not"),
        ("[" * 100000 + "]" * 100000, r"not valid JSON \(nested too deeply\)"),
        ('{"method": "nominal",', r"not valid JSON \(line 1, column 22: "),
        ('"nominal"', r"not a model file of calib fit \(expected an object with key 'method'"),
        ("", r"not valid JSON \(line 1, column 1: "),
    ],
)
def test_an_unreadable_model_file_gives_one_line(text, message, tmp_path, capsys):
    model = tmp_path / "model.json"
    model.write_text(text)
    joints = BAD / "_base_static" / "poses.csv"
    code = main(["predict", str(model), "--joints", str(joints), "--out", str(tmp_path / "p")])
    err = capsys.readouterr().err.splitlines()
    assert code == 2 and len(err) == 1, err
    assert err[0].startswith(f"error: {model}: ") and re.search(message, err[0]), err[0]


def test_a_model_that_is_a_folder_gives_one_line(tmp_path, capsys):
    joints, model = BAD / "_base_static" / "poses.csv", tmp_path / "model.json"
    model.mkdir()
    code = main(["predict", str(model), "--joints", str(joints), "--out", str(tmp_path / "p")])
    assert code == 2
    assert capsys.readouterr().err == f"error: {model}: is a folder, expected a model file\n"


def test_a_robot_that_is_not_ur_type_plans_by_the_numeric_ik(tmp_path, capsys):
    robot = tmp_path / "robot.yaml"
    robot.write_text(UR5_YAML.replace("{a: -0.39225}", "{a: -0.39225, alpha: 0.2}"))
    plan = ["plan", "--robot", str(robot), "--candidates", "50", "--n", "10"]
    assert main([*plan, "--out", str(tmp_path / "plan")]) == 0, capsys.readouterr().err


def test_an_unreachable_tool_point_ends_the_plan_with_one_line(tmp_path, capsys):
    code = main(["plan", "--tool", "0", "0", "1.9", "--out", str(tmp_path / "plan")])
    err = capsys.readouterr().err.splitlines()
    assert code == 2 and len(err) == 1, err
    expected = r"error: robot 'ur5' with tool point \[0.0, 0.0, 1.9\] m reaches only 0 of"
    assert re.match(expected, err[0]), err[0]


# --- random damage (hypothesis) -----------------------------------------------

TOKENS = [
    b"nan",
    b"-inf",
    b"1e308",
    b"1e999",
    b"-0",
    b"0,0,0",
    b"\x00",
    b"\xff",
    b",",
    b";",
    b":",
    b"\n",
    b"[",
    b"{",
    b"- ",
    b"&a [*a, *a]",
    b"*a",
    b"!!python/object:os.system",
    b"<<: *a",
    b"source: measured\n",
    b"'",
    b'"',
    b"~",
    b"9" * 40,
    b"1e5",
    b"3000000.0",
]
DIGITS = [b"0", b"1", b"7", b"9", b"00", b"5e3"]  # edits inside a number keep the format
TARGETS = ("tracker.csv", "joints.csv", "dataset.yaml", "robot.yaml", "model.json")


@st.composite
def damage(draw):
    """(target file, [(offset, bytes cut, bytes inserted)]): a few random edits."""
    target = draw(st.sampled_from(TARGETS))
    edits = draw(
        st.lists(
            st.tuples(
                st.integers(0, 2**32),
                st.integers(0, 2),
                st.one_of(st.sampled_from(TOKENS), st.sampled_from(DIGITS), st.binary(max_size=4)),
            ),
            min_size=1,
            max_size=3,
        )
    )
    return target, edits


def _apply(data: bytes, edits) -> bytes:
    for where, cut, insert in edits:
        at = where % (len(data) + 1)
        data = data[:at] + insert + data[at + cut :]
    return data


def _inputs(root: Path) -> dict[str, tuple[Path, list[str]]]:
    """Valid inputs below root: per target, the file and the command that reads it."""
    recording = _recording(root / "rec")
    static = _static_dataset(root / "static", robot="robot.yaml")
    (static / "robot.yaml").write_text(UR5_YAML)
    model = _model_file(root)
    joints = BAD / "_base_static" / "poses.csv"
    return {
        "tracker.csv": (recording / "tracker.csv", ["sync", str(recording)]),
        "joints.csv": (recording / "joints.csv", ["sync", str(recording)]),
        "dataset.yaml": (static / "dataset.yaml", ["fit", str(static), "--method", "nominal"]),
        "robot.yaml": (static / "robot.yaml", ["fit", str(static), "--method", "nominal"]),
        "model.json": (model, ["predict", str(model), "--joints", str(joints)]),
    }


def _finite_results(out: Path) -> bool:
    """Whether every number of the command's output files is finite."""
    for path in [out] if out.is_file() else sorted(out.rglob("*")):
        if path.suffix == ".csv":
            values = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        elif path.suffix == ".json":
            values = np.array(_numbers(json.loads(path.read_text())), dtype=float)
        else:
            continue
        if not np.all(np.isfinite(values)):
            return False
    return True


def _numbers(value) -> list[float]:
    if isinstance(value, dict):
        return [x for v in value.values() for x in _numbers(v)]
    if isinstance(value, list):
        return [x for v in value for x in _numbers(v)]
    is_number = isinstance(value, int | float) and not isinstance(value, bool)
    return [value] if is_number else []


@settings(max_examples=60, derandomize=True, deadline=None, database=None)
@given(case=damage())
def test_random_damage_gives_one_line_naming_a_file_or_finite_results(case):
    target, edits = case
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        path, command = _inputs(root / "in")[target]
        path.write_bytes(_apply(path.read_bytes(), edits))
        before = _hashes(root / "in")
        out = root / "out"
        err = stdio.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(stdio.StringIO()):
            code = main([*command, "--out", str(out)])
        lines = err.getvalue().splitlines()
        event(f"{target}: exit {code}")
        assert _hashes(root / "in") == before
        if code == 0:
            assert _finite_results(out), (target, edits)
        else:
            assert code == 2 and len(lines) == 1, (target, edits, lines)
            assert lines[0].startswith(f"error: {root / 'in'}"), (target, edits, lines)


def test_non_finite_predictions_are_an_error_not_a_table(tmp_path):
    path = tmp_path / "p.csv"
    with pytest.raises(io.DatasetError, match=r"p\.csv: t or xyz: contains NaN or inf"):
        io.write_positions(path, [[0.1, 0.2, 0.3], [np.nan, 0.0, 0.0]])
    assert not path.exists()
    io.write_positions(path, [[0.1, 0.2, 0.3]])
    assert path.read_text() == "x,y,z\n100.000000,200.000000,300.000000\n"


def test_whole_numbers_of_a_model_file_at_their_bounds():
    """``fields.integers``: the bounds themselves are accepted, one beyond is refused."""
    from calib_lib.calibrate.models import fields

    got = fields.integers({"k": [0, 3, 5]}, "k", (None,), 0, 5)
    assert got.tolist() == [0, 3, 5] and got.dtype == np.int64
    for wrong in ([-1, 3], [3, 6], [2.5]):
        with pytest.raises(fields.ModelFileError, match=r"^k: expected whole numbers in \[0, 5\]$"):
            fields.integers({"k": wrong}, "k", (None,), 0, 5)


def test_numbers_flags_and_shapes_of_a_model_file_at_their_edges():
    """``fields``: a limit and a range's ends are accepted themselves, and the messages
    name the key, the expected shape (N for any length) and what was found."""
    from calib_lib.calibrate.models import fields

    assert fields.array({"v": [-100.0, 100.0]}, "v", (2,), 100.0).tolist() == [-100.0, 100.0]
    assert fields.number({"x": 0.0}, "x", 0.0, 1.0) == 0.0
    assert fields.number({"x": 1.0}, "x", 0.0, 1.0) == 1.0
    for wrong, message in (
        (
            [[1.0, 2.0], [3.0]],
            r"^v: expected numbers of shape \(N, 2\), got \[\[1\.0, 2\.0\], \[3\.0\]\]$",
        ),
        ([1.0, 2.0], r"^v: expected numbers of shape \(N, 2\), got \[1\.0, 2\.0\]$"),
    ):
        with pytest.raises(fields.ModelFileError, match=message):
            fields.array({"v": wrong}, "v", (None, 2))
    assert fields.flags({"f": [True, False, True]}, "f", 3).tolist() == [True, False, True]
    for wrong in ([True, False], [True, False, 1], "yes"):
        with pytest.raises(fields.ModelFileError, match=r"^f: expected 3 true/false values$"):
            fields.flags({"f": wrong}, "f", 3)
    with pytest.raises(fields.ModelFileError, match=r"^f: expected true or false, got 'yes'$"):
        fields.flag({"f": "yes"}, "f")
    with pytest.raises(fields.ModelFileError, match=r"^missing key 'f'$"):
        fields.flag({"g": True}, "f")
