"""ISO 9283 pose accuracy and repeatability: statistics, test plan, program, simulation."""

import json
import math
import re

import numpy as np
import pytest

from calib_lib import io
from calib_lib.calibrate import iso9283_plan, models, planning
from calib_lib.calibrate.line_of_sight import LineOfSight
from calib_lib.errors import DatasetError
from calib_lib.evaluate.iso9283 import IsoTest, evaluate_iso9283, iso_test
from calib_lib.io import StaticSamples
from calib_lib.plots.iso9283 import MAX_POSES, attained_positions
from calib_lib.robot import ik, kinematics
from calib_lib.robot.iso9283_cube import IsoCube, in_region, largest_cube, pose_positions
from calib_lib.robot.robots import load_robot
from calib_lib.robot.workspace import DEFAULT_REGION
from calib_lib.workbook import cli

ROBOT = load_robot("ur5").with_tool((0.0, 0.0, 0.1695))


def reference_statistics(commanded, attained):
    """ISO 9283 AP and RP of one pose written out in plain Python loops (any unit)."""
    n = len(attained)
    bary = [sum(p[k] for p in attained) / n for k in range(3)]
    ap = [bary[k] - commanded[k] for k in range(3)]
    ap_p = math.sqrt(sum(v * v for v in ap))
    dist = [math.sqrt(sum((p[k] - bary[k]) ** 2 for k in range(3))) for p in attained]
    mean = sum(dist) / n
    s_l = math.sqrt(sum((d - mean) ** 2 for d in dist) / (n - 1))
    return {"AP_x": ap[0], "AP_y": ap[1], "AP_z": ap[2], "AP_p": ap_p, "RP_l": mean + 3 * s_l}


def synthetic_test(rng, cycles=(30, 30, 12, 30, 7)):
    """An ISO test of known attained positions: the nominal FK at five poses (base = tracker
    frame, so the nominal registration is near identity) plus offsets and scatter."""
    q_poses = iso9283_plan.plan_test(ROBOT).q
    rows_q, rows_xyz, pose, cycle = [], [], [], []
    for k, (q, n) in enumerate(zip(q_poses, cycles, strict=True)):
        scatter = (10 + 5 * k) * 1e-6 * rng.standard_normal((n, 3)) + rng.normal(0, 50e-6, 3)
        rows_q += [q] * n
        rows_xyz += list(kinematics.fk(ROBOT, q[None])[0] + scatter)
        pose += [f"P{k + 1}"] * n
        cycle += list(range(1, n + 1))
    order = rng.permutation(len(pose))  # rows in any order
    samples = StaticSamples(
        np.array(rows_q)[order], np.array(rows_xyz)[order], np.zeros(len(pose), dtype=int)
    )
    return IsoTest(samples, np.array(pose)[order], np.array(cycle)[order], ROBOT, "synthetic")


def test_ap_and_rp_equal_an_independent_computation(rng):
    test = synthetic_test(rng)
    nominal = models.fit("nominal", test.samples, ROBOT)
    shifted = models.NominalModel(ROBOT, nominal.rotation, nominal.translation + [2e-4, 0, -1e-4])
    result = evaluate_iso9283(test, shifted)
    for stage, model in (("before", nominal), ("after", shifted)):
        table = result.stage(stage)
        for name in ("P1", "P2", "P3", "P4", "P5"):
            rows = [i for i in range(len(test.pose)) if test.pose[i] == name]
            commanded = model.predict(test.samples.q[rows[:1]])[0] * 1e3
            attained = [list(test.samples.xyz[i] * 1e3) for i in rows]
            expected = reference_statistics(list(commanded), attained)
            assert table.loc[name, "n_cycles"] == len(rows)
            for key, value in expected.items():
                assert table.loc[name, key] == pytest.approx(value, abs=1e-9), (stage, name, key)
    # RP is the same before and after; AP moved by the shift of the commanded position
    assert np.allclose(result.stage("after")["RP_l"], result.stage("before")["RP_l"])
    assert result.notes() == ["ISO 9283 asks for 30 cycles per pose; this test has 7, 12, 30."]


def test_a_pose_with_one_cycle_or_mixed_commands_is_a_dataset_error(rng):
    test = synthetic_test(rng, cycles=(30, 30, 30, 30, 1))
    with pytest.raises(DatasetError, match="pose P5: 1 cycle"):
        evaluate_iso9283(test)
    test = synthetic_test(rng)
    pose = test.pose.copy()
    pose[pose == "P2"] = "P1"  # P1's rows now command two positions
    with pytest.raises(DatasetError, match="pose P1: its rows' joint angles command"):
        evaluate_iso9283(IsoTest(test.samples, pose, test.cycle, ROBOT, "x"))


def test_largest_cube_and_the_five_poses():
    cube = largest_cube(DEFAULT_REGION)
    # default region: side s with (s/2)^2 + (0.35 + s)^2 = 0.65^2, s = 0.2843 m
    analytic = (-0.7 + math.sqrt(0.49 + 5 * 0.3)) / 2.5
    assert cube.side == pytest.approx(analytic, abs=2e-3)
    assert cube.side <= analytic + 1e-9
    assert in_region(DEFAULT_REGION, cube.corners()).all()
    p = pose_positions(cube)
    corners = cube.corners()[[0, 1, 6, 7]]
    diagonal = np.linalg.norm(corners[2] - corners[0])  # C1 to C7: the plane's diagonal
    assert diagonal == pytest.approx(math.sqrt(3) * cube.side)
    assert np.allclose(p[0], cube.centre)
    for k in range(4):
        assert np.linalg.norm(p[k + 1] - corners[k]) == pytest.approx(0.1 * diagonal)
    # P1-P5 lie on the plane C1-C2-C7-C8
    normal = np.cross(corners[1] - corners[0], corners[3] - corners[0])
    assert np.allclose((p - corners[0]) @ normal, 0.0, atol=1e-12)


@pytest.mark.parametrize(
    "tracker, acceptance",
    [
        (None, 30),
        ((0.0, -3.0, 0.3), 30),
        ((2.5, -2.0, 1.0), 30),
        ((-2.0, -3.5, -0.4), 30),
        ((0.0, -2.0, 0.3), 5),
    ],  # 5 deg: P2-P5 of the full cube are 6 deg off, the cube shrinks
)
def test_plan_poses_reachable_consistent_and_visible(tracker, acceptance):
    sight = None if tracker is None else LineOfSight(tracker, acceptance, 40.0)
    plan = iso9283_plan.plan_test(ROBOT, sight=sight)
    assert in_region(DEFAULT_REGION, plan.positions).all()
    assert in_region(DEFAULT_REGION, plan.cube.corners()).all()
    poses = kinematics.pose(ROBOT, plan.q)
    assert np.allclose(poses[:, :3, 3], plan.positions, atol=1e-9)  # IK solutions
    assert np.allclose(poses[:, :3, :3], plan.rotation, atol=1e-9)  # one orientation
    solutions, valid = ik.ik_all(ROBOT, poses)
    for k in range(5):  # the same branch at every pose
        assert valid[k, plan.branch]
        assert np.allclose(ik.nearest_turn(solutions[k, plan.branch], plan.q[k]), plan.q[k])
    if sight is not None:
        to_tracker = np.asarray(tracker) - plan.positions
        cosine = np.sum(poses[:, :3, 2] * to_tracker, axis=1) / np.linalg.norm(to_tracker, axis=1)
        assert np.all(np.degrees(np.arccos(cosine)) <= acceptance)
        if acceptance == 5:
            assert plan.rejected["line of sight: facing away"] >= 1
            assert plan.cube.side < largest_cube(DEFAULT_REGION).side


def test_plan_reports_why_it_fails():
    with pytest.raises(ValueError, match="line of sight: beyond the tracker range"):
        iso9283_plan.plan_test(ROBOT, sight=LineOfSight((0.0, -30.0, 0.3), 30.0, 20.0))
    cube = IsoCube((0.0, -0.5, 0.3), 2.0)  # corners out of reach
    with pytest.raises(ValueError, match="no IK branch"):
        iso9283_plan.plan_test(ROBOT, cube=cube)


def parse_urscript(text):
    """(joint lists by name, the measured visits in order as (name, cycle), the first move)."""
    joints = {
        m[1]: [float(v) for v in m[2].split(",")]
        for m in re.finditer(r"^\s*(P\d) = \[([^\]]*)\]$", text, re.M)
    }
    moves = re.findall(r"^\s*movej\((P\d),", text, re.M)
    measured = [
        (m[1], int(m[2])) for m in re.finditer(r"sleep\([\d.]+\)\s+# (P\d) cycle (\d+)", text)
    ]
    return joints, moves, measured


def test_urscript_runs_30_cycles_in_the_standards_order():
    plan = iso9283_plan.plan_test(ROBOT)
    joints, moves, measured = parse_urscript(iso9283_plan.urscript(ROBOT, plan))
    names = ["P1", "P2", "P3", "P4", "P5"]
    assert moves[0] == "P5"  # pre-position: P1 is approached from P5 in every cycle
    assert moves[1:] == names * 30
    assert measured == [(n, c) for c in range(1, 31) for n in names]
    for k, name in enumerate(names):
        assert np.allclose(joints[name], plan.q[k], atol=1e-9)
    rows = iso9283_plan.commanded_csv(ROBOT, plan).splitlines()
    assert len(rows) == 151 and rows[1].startswith("P1,1,") and rows[-1].startswith("P5,30,")


def test_pose_cycle_columns_round_trip_and_reject_bad_labels(tmp_path):
    q = np.tile(iso9283_plan.plan_test(ROBOT).q, (2, 1))
    xyz = kinematics.fk(ROBOT, q)
    pose, cycle = np.array(["P1", "P2", "P3", "P4", "P5"] * 2), np.repeat([1, 2], 5)
    path = io.write_poses(tmp_path / "poses.csv", q, xyz, pose=pose, cycle=cycle)
    samples = io.read_poses(path)
    assert samples.group.tolist() == [0, 1, 2, 3, 4] * 2  # the pose is the group
    labels = io.poses.read_pose_labels(path)
    assert labels[0].tolist() == pose.tolist() and labels[1].tolist() == cycle.tolist()
    text = path.read_text().splitlines()
    header = text[0].split(",")

    def edited(line: int, column: str, value: str) -> str:
        lines = list(text)
        fields = lines[line].split(",")
        fields[header.index(column)] = value
        lines[line] = ",".join(fields)
        return "\n".join(lines) + "\n"

    cases = {
        "line 8: pose P2 cycle 1 appears twice (first on line 3)": edited(7, "cycle", "1"),
        "line 2, column 'cycle': cycle 0 is not an integer from 1": edited(1, "cycle", "0"),
        "line 3, column 'cycle': cycle 1.5 is not an integer": edited(2, "cycle", "1.5"),
        "line 4, column 'pose': pose name 'P 1|x'": edited(3, "pose", "P 1|x"),
        "line 2, column 'pose': pose name ''": edited(1, "pose", ""),
    }
    for message, content in cases.items():
        bad = tmp_path / "bad.csv"
        bad.write_text(content)
        with pytest.raises(DatasetError, match=re.escape(message)):
            io.read_poses(bad)
    only_pose = tmp_path / "only_pose.csv"
    keep = [i for i, h in enumerate(header) if h != "cycle"]
    only_pose.write_text(
        "\n".join(",".join(line.split(",")[i] for i in keep) for line in text) + "\n"
    )
    with pytest.raises(DatasetError, match="needs a 'cycle' column"):
        io.read_poses(only_pose)


@pytest.fixture(scope="module")
def simulated(iso9283_simulated):
    return iso9283_simulated  # conftest: shared with tests/e2e/test_iso9283_run.py


def test_simulated_iso_test_recovers_the_repeatability(simulated):
    import yaml

    from calib_lib.io.truth import truth_path

    dataset = io.load_dataset(simulated / "sim-iso9283-seed0")
    test = iso_test(dataset)
    assert test is not None and len(test.pose) == 150
    result = evaluate_iso9283(dataset)
    truth = yaml.safe_load(truth_path(dataset.folder).read_text())["iso9283"]
    sigma = truth["attained_sigma_m"]
    assert truth["repeatability_sigma_m"] == 25e-6 and sigma == pytest.approx(25e-6, rel=0.02)
    # RP_l = sigma sqrt(29/30) (2 sqrt(2/pi) + 3 sqrt(3 - 8/pi)) = 3.5553 sigma for 30 cycles
    expected_mm = 1e3 * sigma * math.sqrt(29 / 30) * 3.61609
    assert truth["expected_RP_l_m"] * 1e3 == pytest.approx(expected_mm, rel=1e-4)
    rp = result.stage("before")["RP_l"]
    assert rp.mean() == pytest.approx(expected_mm, rel=0.10)
    assert np.all(np.abs(rp / expected_mm - 1) < 0.25)  # each pose, 30 cycles only


def test_ap_after_calibration_is_lower_than_before(simulated, tmp_path):
    out = tmp_path / "eval"
    args = ["iso9283", "evaluate", str(simulated / "sim-iso9283-seed0")]
    assert cli.main(args + ["--model", str(simulated / "geometric.json"), "--out", str(out)]) == 0
    import pandas as pd

    table = pd.read_csv(out / "iso9283.csv")
    before = table[table.stage == "before"].set_index("pose")
    after = table[table.stage == "after"].set_index("pose")
    assert (after["AP_p"] < before["AP_p"]).all()
    assert after["AP_p"].mean() < 0.25 * before["AP_p"].mean()
    assert (out / "iso9283.png").stat().st_size > 10_000
    assert "| P1 | before | 30 |" in (out / "iso9283.md").read_text()


def test_a_model_of_another_tracker_frame_is_flagged_on_stderr_and_in_the_report(
    simulated, tmp_path, capsys
):
    """A model whose tracker frame is 0.5 m off the test's: AP after exceeds AP before at
    every pose; the evaluation still succeeds (exit 0), warns on stderr, and iso9283.md says
    so; the test's 30 cycles bring no note; the model of the right frame no warning."""
    dataset = io.load_dataset(simulated / "sim-iso9283-seed0")
    fitted = models.load(simulated / "geometric.json")
    moved = models.NominalModel(fitted.robot, np.eye(3), np.array([0.5, 0.0, 0.0]))
    path = models.save(moved, tmp_path / "moved.json")
    out = tmp_path / "eval"
    args = ["iso9283", "evaluate", str(dataset.folder), "--model", str(path), "--out", str(out)]
    assert cli.main(args) == 0
    console = capsys.readouterr()
    assert console.err.startswith("warning: AP after calibration exceeds AP before at every")
    assert "was the tracker moved" in (out / "iso9283.md").read_text()
    assert "was the tracker moved" in _summary_text(out, path)  # the report's summary
    assert "note:" not in console.out and "cycles per pose" not in console.out
    args[4] = str(simulated / "geometric.json")
    assert cli.main(args[:-1] + [str(tmp_path / "right")]) == 0
    # the right frame: no frame warning (the factory program kept joint 5 fixed, so the
    # test's poses lie outside its measured range: test_poses_outside_the_models_...)
    assert "was the tracker moved" not in capsys.readouterr().err


def test_a_registered_model_with_a_residual_far_above_its_own_is_warned_about(
    simulated, tmp_path, capsys
):
    """The registration entry of a model file (calib register's) with a session residual of
    15 x the model's own: calib iso9283 evaluate repeats its warning on stderr (issue 29)."""
    spec = json.loads((simulated / "geometric.json").read_text())
    spec["registration"] = {"dataset": "B/poses.csv", "sigma_um": 300.0}
    spec["registration"]["reference_sigma_um"] = 20.0
    path = tmp_path / "registered.json"
    path.write_text(json.dumps(spec))
    args = ["iso9283", "evaluate", str(simulated / "sim-iso9283-seed0"), "--model", str(path)]
    assert cli.main([*args, "--out", str(tmp_path / "eval")]) == 0
    lines = capsys.readouterr().err.splitlines()
    assert lines[-1] == (
        "warning: B/poses.csv: the registered poses' residual (300.0 um per coordinate) is "
        "15.0 x the model's own fit residual (20.0 um): the robot, the tool or the mounting "
        "changed: recalibrate"
    )
    assert lines[-1].removeprefix("warning: ") in _summary_text(tmp_path / "eval", path)


def _summary_text(out, model) -> str:
    """The text of the report summary (``summary_html``) of an evaluation's iso9283.csv."""
    import pandas as pd
    from bs4 import BeautifulSoup

    from calib_lib.workbook.steps.iso9283 import summary_html

    rows = pd.read_csv(out / "iso9283.csv").to_dict(orient="records")
    return BeautifulSoup(summary_html(rows, "test", str(model)), "html.parser").get_text()


def test_evaluate_rejects_a_dataset_without_pose_cycle(simulated, tmp_path, capsys):
    args = [
        "iso9283",
        "evaluate",
        str(simulated / "sim-factory-seed0"),
        "--out",
        str(tmp_path / "out"),
    ]
    assert cli.main(args) == 2
    assert "not an ISO 9283 test" in capsys.readouterr().err


def test_many_poses_evaluate_linearly_and_the_figure_draws_a_few(rng):
    q = planning.candidate_poses(ROBOT, 400, seed=4)
    rows_q = np.vstack([q, q])
    xyz = kinematics.fk(ROBOT, rows_q) + 20e-6 * rng.standard_normal((len(rows_q), 3))
    names = np.array([f"P{k}" for k in range(400)] * 2)
    order = rng.permutation(len(names))  # rows in any order
    samples = StaticSamples(rows_q[order], xyz[order], np.zeros(len(names), dtype=int))
    test = IsoTest(samples, names[order], np.repeat([1, 2], 400)[order], ROBOT, "many")
    result = evaluate_iso9283(test)
    table = result.stage("before")
    assert list(table.index) == list(dict.fromkeys(names[order].tolist()))
    nominal = models.fit("nominal", samples, ROBOT)
    for name in ("P0", "P123", "P399"):
        rows = np.flatnonzero(names[order] == name)
        commanded = nominal.predict(samples.q[rows]).mean(axis=0)
        expected = reference_statistics(1e3 * commanded, 1e3 * samples.xyz[rows])
        for column, value in expected.items():
            assert table.loc[name, column] == pytest.approx(value, abs=1e-9)
    figure = attained_positions(result)
    assert len(figure.axes) == 2 * MAX_POSES
    assert f"(first {MAX_POSES} of 400 poses)" in figure._suptitle.get_text()


def _many_poses_test(rng, n: int, cycles: int = 3) -> IsoTest:
    """An ISO-style test of n poses (random joints), each visited ``cycles`` times."""
    q = planning.candidate_poses(ROBOT, n, seed=5)
    rows_q = np.repeat(q, cycles, axis=0)
    xyz = kinematics.fk(ROBOT, rows_q) + 20e-6 * rng.standard_normal((len(rows_q), 3))
    names = np.repeat([f"P{k + 1}" for k in range(n)], cycles)
    samples = StaticSamples(rows_q, xyz, np.zeros(len(names), dtype=int))
    return IsoTest(samples, names, np.tile(np.arange(1, cycles + 1), n), ROBOT, f"n{n}")


@pytest.mark.parametrize("n", [5, 9, 20])
def test_the_figure_stays_legible_for_5_to_20_poses(rng, n):
    """Issue 30: a 9-pose figure was squeezed into one row. Every pose is drawn, at most
    5 side by side, each panel the same size (inches) for any count."""
    from calib_lib.plots.iso9283 import PANEL_IN

    figure = attained_positions(evaluate_iso9283(_many_poses_test(rng, n)))
    width, height = figure.get_size_inches()
    assert width <= 5 * PANEL_IN[0] + 1e-9  # a page's width: nothing shrinks it further
    assert height == pytest.approx(2 * PANEL_IN[1] * math.ceil(n / 5))
    assert sorted(ax.get_title() for ax in figure.axes if ax.get_title()) == sorted(
        f"P{k + 1}" for k in range(n)
    )
    assert len(figure.axes) == 2 * n  # no empty panels
    for ax in figure.axes:
        box = ax.get_position()
        assert box.width * width > 1.4 and box.height * height > 1.4  # inches of the plot


def test_the_report_opens_with_a_title_and_a_summary_with_units(rng):
    """Issue 30: iso9283.md opens with its title, the verdict and the caveats (the cycle
    count, the frame mismatch) before any table; every number column names its unit."""
    from calib_lib.evaluate import iso9283

    test = synthetic_test(rng)
    nominal = models.fit("nominal", test.samples, ROBOT)
    shifted = models.NominalModel(ROBOT, nominal.rotation, nominal.translation + [2e-4, 0, 0])
    result = evaluate_iso9283(test, shifted)  # a model in another frame: AP after is worse
    text = result.markdown()
    lines = text.splitlines()
    assert lines[0] == "# ISO 9283 pose accuracy and repeatability: synthetic"
    first_table = next(k for k, line in enumerate(lines) if line.startswith("|"))
    top = "\n".join(lines[:first_table])
    assert "this test has 7, 12, 30" in top and "exceeds AP before at every pose" in top
    before, after = result.stage("before")["AP_p"], result.stage("after")["AP_p"]
    lower = int((after < before).sum())
    assert f"lowered AP_p at {lower} of 5 poses" in top
    assert f"mean {before.mean():.4f} mm before, {after.mean():.4f} mm after" in top
    for line in lines:
        if line.startswith("| pose"):
            headers = [h.strip() for h in line.strip("|").split("|")]
            assert all(h.endswith("(mm)") for h in headers if h not in ("pose", "stage", "cycles"))
    summary = iso9283.per_pose(result.table)
    assert list(summary["AP_p after (mm)"]) == list(after)
    assert list(summary["RP_l (mm)"]) == list(result.stage("before")["RP_l"])


def test_the_report_page_summary_is_the_tables_values(rng):
    """The HTML at the top of a run's report of an ISO test (from metrics.json's rows)."""
    from bs4 import BeautifulSoup

    from calib_lib.workbook.steps.iso9283 import summary_html

    result = evaluate_iso9283(synthetic_test(rng))
    rows = result.table.to_dict(orient="records")
    page = BeautifulSoup(summary_html(rows, "<b>x</b>", ""), "html.parser")
    assert page.find("h1").get_text() == "ISO 9283 test: <b>x</b>"  # escaped
    headers = [th.get_text() for th in page.find_all("th")]
    assert headers == ["pose", "cycles", "AP_p before (mm)", "RP_l (mm)"]
    cells = [[td.get_text() for td in tr.find_all("td")] for tr in page.find_all("tr")[1:]]
    before = result.stage("before")
    assert [c[0] for c in cells] == list(before.index)
    assert [float(c[2]) for c in cells] == pytest.approx(list(before["AP_p"]), abs=5e-5)
    assert "Before calibration only" in page.get_text()
    assert "this test has 7, 12, 30" in page.find("ul").get_text()


def test_poses_outside_the_models_measured_range_are_marked_and_warned_about(
    simulated, tmp_path, capsys
):
    """Issue 29: each pose is marked inside or outside the model's measured joint ranges (a
    column of iso9283.csv), and those outside are named on stderr and in iso9283.md; a model
    file without ranges (written before them) gets no column."""
    import dataclasses

    import pandas as pd

    from calib_lib.calibrate.domain import Domain

    dataset = io.load_dataset(simulated / "sim-iso9283-seed0")
    fitted = models.load(simulated / "geometric.json")
    test = iso_test(dataset)
    q1 = test.samples.q[test.rows["P1"]]
    narrow = Domain(q1.min(axis=0), q1.max(axis=0), {})  # holds P1's joints only
    path = models.save(dataclasses.replace(fitted, domain=narrow), tmp_path / "narrow.json")
    out = tmp_path / "eval"
    args = ["iso9283", "evaluate", str(dataset.folder), "--model", str(path), "--out", str(out)]
    assert cli.main(args) == 0
    table = pd.read_csv(out / "iso9283.csv")
    flags = table[table.stage == "after"].set_index("pose")["inside_measured_range"]
    assert flags.to_dict() == {"P1": 1, "P2": 0, "P3": 0, "P4": 0, "P5": 0}
    line = "4 of 5 poses (P2, P3, P4, P5) lie outside the model's measured range"
    assert line in capsys.readouterr().err
    assert line in (out / "iso9283.md").read_text()
    spec = json.loads(path.read_text())
    del spec["domain"]
    path.write_text(json.dumps(spec))
    assert cli.main(args[:-1] + [str(tmp_path / "old")]) == 0
    assert "inside_measured_range" not in (tmp_path / "old" / "iso9283.csv").read_text()
