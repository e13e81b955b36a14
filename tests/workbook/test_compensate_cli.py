"""calib compensate: targets CSV and URScript programs end to end, and bad input."""

import numpy as np
import pandas as pd
import pytest
from beyond_data import general_joints, measure, true_robot

from calib_lib.calibrate import compensation, models, planning
from calib_lib.io.csv_streams import INSIDE_COLUMN
from calib_lib.robot import kinematics
from calib_lib.robot.geometry import matrix_rotation_vector
from calib_lib.workbook.cli import main


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    """A geometric model file of a simulated robot, its truth, and 30 target poses."""
    folder = tmp_path_factory.mktemp("compensate")
    robot, true_model = true_robot(seed=31, scale=3.0)
    samples = measure(true_model, general_joints(np.random.default_rng(32), 200))
    model = models.fit("geometric", samples, robot)
    models.save(model, folder / "geometric.json")
    models.save(
        models.fit("mlssvr", samples, robot, search="given", gamma=1, lam=1), folder / "m.json"
    )
    poses = kinematics.pose(
        robot, planning.candidate_poses(robot, 30, seed=5, orientation="general")
    )
    vectors = np.array([matrix_rotation_vector(r) for r in poses[:, :3, :3]])
    return folder, model, true_model, poses[:, :3, 3], vectors


def write_targets(path, positions_m, vectors=None, extra=""):
    frame = pd.DataFrame(positions_m * 1e3, columns=["x", "y", "z"])
    if vectors is not None:
        frame[["rx", "ry", "rz"]] = vectors
    path.write_text(frame.to_csv(index=False) + extra)
    return path


def test_targets_in_base_and_tracker_frames(setup, tmp_path, capsys):
    folder, model, true_model, positions, vectors = setup
    far = np.vstack([positions, [[3.0, 0.0, 0.0]]])
    write_targets(tmp_path / "t.csv", far, np.vstack([vectors, vectors[:1]]))
    args = [str(folder / "geometric.json"), "--targets", str(tmp_path / "t.csv")]
    assert main(["compensate", *args, "--out", str(tmp_path / "o.csv")]) == 0
    assert "31 targets:" in capsys.readouterr().out
    out = pd.read_csv(tmp_path / "o.csv", keep_default_na=False)
    assert list(out.columns)[:12] == [
        *(f"q{i}" for i in range(1, 7)),
        "x_cmd",
        "y_cmd",
        "z_cmd",
        "rx",
        "ry",
        "rz",
    ]
    assert out["status"].iloc[-1] == "unreachable" and out.iloc[-1, :15].eq("").all()
    ok = out["status"] == "ok"
    assert ok.sum() >= 28
    q = out.loc[ok, [f"q{i}" for i in range(1, 7)]].to_numpy(float)
    rotation, translation = model.base_transform()
    tracker = positions @ rotation.T + translation
    reached = np.linalg.norm(true_model.predict(q) - tracker[ok[:-1]], axis=1)
    nominal = compensation.compensate_targets(model, positions, vectors).q_nominal[ok[:-1]]
    before = np.linalg.norm(true_model.predict(nominal) - tracker[ok[:-1]], axis=1)
    assert reached.max() < 20e-6 < 1000e-6 < before.mean()  # um: model error against mm
    # the commanded pose is the nominal FK of the joints (what the controller inverts)
    commanded = kinematics.pose(model.robot, q)
    np.testing.assert_allclose(
        out.loc[ok, ["x_cmd", "y_cmd", "z_cmd"]].to_numpy(float),
        commanded[:, :3, 3] * 1e3,
        atol=1e-9,
    )
    # the same targets in the tracker frame give the same joints
    tracker_vectors = [
        matrix_rotation_vector(rotation @ compensation.rotation_vector_matrix(w)) for w in vectors
    ]
    write_targets(tmp_path / "tt.csv", tracker, np.array(tracker_vectors))
    argv = [
        str(folder / "geometric.json"),
        "--targets",
        str(tmp_path / "tt.csv"),
        "--frame",
        "tracker",
    ]
    assert main(["compensate", *argv, "--out", str(tmp_path / "ot.csv")]) == 0
    other = pd.read_csv(tmp_path / "ot.csv")
    np.testing.assert_allclose(
        other.loc[ok[:-1].to_numpy(), "q1":"q6"].to_numpy(float), q, atol=1e-9
    )


def test_seed_joints_choose_the_branch(setup, tmp_path):
    folder, model, _, positions, vectors = setup
    write_targets(tmp_path / "t.csv", positions[:1], vectors[:1])
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = compensation.rotation_vector_matrix(vectors[0]), positions[0]
    branches, valid = compensation.ik.ik_all(model.robot, pose)
    found = set()
    for k in np.flatnonzero(valid)[:4]:
        seed = pd.DataFrame([branches[k]], columns=[f"q{i}" for i in range(1, 7)])
        seed.to_csv(tmp_path / "seed.csv", index=False)
        argv = [str(folder / "geometric.json"), "--targets", str(tmp_path / "t.csv")]
        argv += ["--seed-joints", str(tmp_path / "seed.csv"), "--out", str(tmp_path / "o.csv")]
        assert main(["compensate", *argv]) == 0
        q = pd.read_csv(tmp_path / "o.csv").loc[0, "q1":"q6"].to_numpy(float)
        assert np.abs(q - branches[k]).max() < 0.05
        found.add(tuple(np.round(q, 1)))
    assert len(found) == min(4, valid.sum())


def test_program_round_trip(setup, tmp_path, capsys):
    folder, model, _, positions, vectors = setup
    lines = [
        "def prog():",
        "  # a comment: movel(p[0.1, 0.2, 0.3, 0, 0, 0])",
        "  movej([0, -1.57, 1.57, -1.57, -1.57, 0])",
    ]
    for k in range(5):
        values = ", ".join(f"{v:.6f}" for v in (*positions[k], *vectors[k]))
        if k % 2:
            lines.append(f"  movel(p[{values}], a=0.3, v=0.1)")
        else:
            lines += [f"  target_{k} = p[{values}]", f"  movep(target_{k})"]
    lines += [
        "  movel(pose_trans(get_actual_tcp_pose(), p[0, 0, 0.01, 0, 0, 0]))",
        "end",
        "prog()",
        "",
    ]
    program = tmp_path / "in.script"
    program.write_bytes("\r\n".join(lines).encode())
    out = tmp_path / "out.script"
    assert (
        main(
            [
                "compensate",
                str(folder / "geometric.json"),
                "--program",
                str(program),
                "--out",
                str(out),
            ]
        )
        == 0
    )
    assert "5 pose literals compensated, 1 targets left as written" in capsys.readouterr().out
    table = pd.read_csv(tmp_path / "out.script.changes.csv", keep_default_na=False)
    assert list(table["status"]) == ["compensated"] * 5 + ["left as written"]
    old, new = program.read_bytes().split(b"\r\n"), out.read_bytes().split(b"\r\n")
    changed = [k + 1 for k, (a, b) in enumerate(zip(old, new, strict=True)) if a != b]
    assert changed == list(table["line"][:5])


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("x,y\n100,200\n", "missing column 'z'"),
        ("x,y,z\n100,200,nan\n", "line 2, column 'z': NaN"),
        ("x,y,z,rx\n100,200,300,0\n", "give all of rx, ry, rz or none"),
        ("x [m],y,z\n100,200,300\n", "unit 'm'"),
        ("", "empty file"),
        (
            "x,y,z\n100,200,300\n1e308,0,0\n",
            "line 3: position [1e+308, 0.0, 0.0] mm lies more than 100 m from the origin",
        ),
        ("x,y,z,rx,ry,rz\n100,200,300,180,0,0\n", "longer than 2 pi rad (in degrees?)"),
        ("x,y,z,rx,ry,rz\n100,200,300,1e300,1e300,0\n", "longer than 2 pi rad"),
    ],
)
def test_bad_targets_name_the_file(setup, tmp_path, capsys, content, message):
    folder, *_ = setup
    (tmp_path / "t.csv").write_text(content)
    argv = ["compensate", str(folder / "geometric.json"), "--targets", str(tmp_path / "t.csv")]
    assert main([*argv, "--out", str(tmp_path / "o.csv")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {tmp_path / 't.csv'}: ") and message in err
    assert not (tmp_path / "o.csv").exists()


def test_bad_arguments(setup, tmp_path, capsys):
    folder, _, _, positions, vectors = setup
    targets = write_targets(tmp_path / "t.csv", positions[:3], vectors[:3])
    model = str(folder / "geometric.json")
    (tmp_path / "seed.csv").write_text("q1,q2,q3,q4,q5,q6\n" + "0,0,0,0,0,0\n" * 2)
    (tmp_path / "bad.script").write_bytes(b"movel(p[0.1, -0.5, 0.2, 3.14, 0, 0])\xff\n")
    (tmp_path / "tcp.script").write_text(
        "set_tcp(p[0, 0, 0.3, 0, 0, 0])\nmovel(p[0.1, -0.5, 0.2, 3.14, 0, 0])\n"
    )
    cases = [
        ([model, "--targets", str(targets), "--out", str(targets)], "is the input"),
        ([str(folder / "m.json"), "--targets", str(targets), "--out", "o.csv"], "no base frame"),
        (
            [
                model,
                "--targets",
                str(targets),
                "--seed-joints",
                str(tmp_path / "seed.csv"),
                "--out",
                "o.csv",
            ],
            "2 rows of seed joints",
        ),
        (
            [model, "--program", str(tmp_path / "bad.script"), "--out", "o.script"],
            "not a UTF-8 text file",
        ),
        (
            [model, "--program", str(tmp_path / "tcp.script"), "--out", "o.script"],
            "line 1: set_tcp",
        ),
        (
            [
                model,
                "--program",
                str(tmp_path / "tcp.script"),
                "--frame",
                "tracker",
                "--out",
                "o.script",
            ],
            "--frame tracker",
        ),
        (
            [model, "--program", str(tmp_path / "none.script"), "--out", "o.script"],
            "program file not found",
        ),
    ]
    for argv, message in cases:
        assert main(["compensate", *argv]) == 2, argv
        err = capsys.readouterr().err
        assert err.startswith("error: ") and message in err and "Traceback" not in err
    assert targets.read_text().startswith("x,y,z,rx,ry,rz")  # the input is never overwritten


def test_a_target_at_the_home_singularity_is_singular_with_its_condition(setup, tmp_path, capsys):
    """Issue 30: the UR home pose q = (-pi, -pi/2, 0, -pi/2, 0, 0) was 'unreachable'; the
    CSV says 'singular' with the smallest singular value and the joints, the summary line
    what to do."""
    folder, model, _, positions, vectors = setup
    home = kinematics.pose(model.robot, np.array([[-np.pi, -np.pi / 2, 0, -np.pi / 2, 0, 0]]))
    write_targets(
        tmp_path / "t.csv",
        np.vstack([home[:, :3, 3], positions[:1]]),
        np.vstack([[matrix_rotation_vector(home[0, :3, :3])], vectors[:1]]),
    )
    args = ["compensate", str(folder / "geometric.json"), "--targets", str(tmp_path / "t.csv")]
    assert main([*args, "--out", str(tmp_path / "o.csv")]) == 0
    line = capsys.readouterr().out
    assert "1 singular, 1 ok; target 1 is singular (smallest singular value" in line
    assert "--seed-joints" in line
    out = pd.read_csv(tmp_path / "o.csv", keep_default_na=False)
    assert list(out.columns)[-4:] == ["status", "sigma_min", "singular_joints", INSIDE_COLUMN]
    assert out["status"].tolist() == ["singular", "ok"]
    assert 0 < float(out["sigma_min"][0]) < compensation.SINGULAR
    assert out["q1"][0] == "" and "q4" in out["singular_joints"][0]


def test_an_auto_model_compensates(setup, tmp_path, capsys):
    """The README and the help name auto models (compensation.METHODS): the compensated
    joints put the auto model's own prediction on the targets."""
    folder, model, true_model, positions, vectors = setup
    samples = measure(true_model, general_joints(np.random.default_rng(32), 200))
    auto = models.fit("auto", samples, model.robot)
    models.save(auto, tmp_path / "auto.json")
    write_targets(tmp_path / "t.csv", positions[:5], vectors[:5])
    args = ["compensate", str(tmp_path / "auto.json"), "--targets", str(tmp_path / "t.csv")]
    assert main([*args, "--frame", "base", "--out", str(tmp_path / "o.csv")]) == 0
    capsys.readouterr()
    out = pd.read_csv(tmp_path / "o.csv")
    ok = (out["status"] == "ok").to_numpy()
    assert ok.sum() >= 4
    q = out.loc[ok, [f"q{i}" for i in range(1, 7)]].to_numpy(float)
    rotation, translation = compensation.base_frame(auto)
    reached = (auto.predict(q) - translation) @ rotation
    assert np.abs(reached - positions[:5][ok]).max() < 1e-8  # m
