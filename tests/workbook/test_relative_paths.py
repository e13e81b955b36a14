"""Relative paths are resolved once, before any notebook runs (issue 26).

A robot YAML named relatively in dataset.yaml is taken against the dataset
folder, a relative ``--model`` against the caller's working directory; the
notebooks run in notebooks/, another working directory. The test gives the
notebooks' functions the parameters ``calib run`` passes them, from another
working directory (no kernel: a full run takes a minute).
"""

import shutil
from pathlib import Path

import yaml

from calib_lib import io
from calib_lib.calibrate import models
from calib_lib.robot.robots import load_robot
from calib_lib.workbook import pipeline
from calib_lib.workbook.cli import build_parser
from calib_lib.workbook.cli.options import settings_of
from calib_lib.workbook.settings import DEFAULTS
from calib_lib.workbook.steps import inputs
from calib_lib.workbook.steps.iso9283 import load_model

BAD = Path(__file__).parents[1] / "data" / "bad"
ROBOT = {
    "name": "my-ur5",
    "joint_names": [f"j{i}" for i in range(1, 7)],
    "dh": [
        {"d": 0.089159, "alpha": 1.5707963267948966},
        {"a": -0.425},
        {"a": -0.39225},
        {"d": 0.10915, "alpha": 1.5707963267948966},
        {"d": 0.09465, "alpha": -1.5707963267948966},
        {"d": 0.0823},
    ],
}


def _spec(robot: str, **files) -> dict:
    return {
        "name": "rel",
        "robot": robot,
        "tool_offset_m": [0, 0, 0.1695],
        "source": "simulated",
    } | files


def _layout(root: Path) -> Path:
    """root/work/{static,recording}/ naming ../robots/my.yaml and robot.yaml; returns work."""
    work = root / "work"
    (work / "robots").mkdir(parents=True)
    (work / "robots" / "my.yaml").write_text(yaml.safe_dump(ROBOT))
    static = work / "static"
    static.mkdir()
    shutil.copy(BAD / "_base_static" / "poses.csv", static / "poses.csv")
    poses = {"file": "poses.csv", "angle_unit": "rad", "length_unit": "mm"}
    spec = _spec("../robots/my.yaml", kind="static", poses=poses)
    (static / "dataset.yaml").write_text(yaml.safe_dump(spec))
    recording = work / "recording"
    recording.mkdir()
    for name in ("joints.csv", "tracker.csv"):
        shutil.copy(BAD / "_base_recording" / name, recording / name)
    (recording / "robot.yaml").write_text(yaml.safe_dump(ROBOT))
    streams = {
        "joints": {"file": "joints.csv", "angle_unit": "rad"},
        "tracker": {"file": "tracker.csv", "length_unit": "mm"},
    }
    (recording / "dataset.yaml").write_text(
        yaml.safe_dump(_spec("robot.yaml", kind="timeseries", **streams))
    )
    return work


def test_a_relative_robot_file_reaches_the_notebooks_from_another_directory(tmp_path, monkeypatch):
    work = _layout(tmp_path)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(work)  # the caller's working directory: relative arguments
    static = io.load_dataset("static")
    recording = io.load_dataset("recording")
    values = {
        name: pipeline.notebook_values(data, DEFAULTS, Path(f"out-{name}"))
        for name, data in (("static", static), ("recording", recording))
    }
    monkeypatch.chdir(elsewhere)  # the notebooks' working directory
    for name in values:
        assert load_robot(values[name]["robot"]).name == "my-ur5"  # notebook 00
        data, folder = inputs.open_run(values[name]["dataset"], values[name]["output_dir"])
        assert data.robot.name == "my-ur5"  # notebooks 01-04
        _, samples = inputs.static_samples(data, folder, DEFAULTS)  # a recording syncs
        assert len(samples) >= inputs.MIN_STATIC
    assert Path(values["recording"]["output_dir"]) == work / "out-recording"
    static_spec = yaml.safe_load((work / "out-recording" / "static" / "dataset.yaml").read_text())
    assert Path(static_spec["robot"]).resolve() == (work / "recording" / "robot.yaml").resolve()


def test_a_relative_model_reaches_the_notebooks_from_another_directory(tmp_path, monkeypatch):
    work = _layout(tmp_path)
    data = io.load_dataset(work / "static")
    models.save(models.fit("nominal", data.poses, data.robot), work / "model.json")
    monkeypatch.chdir(work)
    args = build_parser().parse_args(["run", "static", "--model", "model.json"])
    values = pipeline.notebook_values(data, settings_of(args), work / "out")
    monkeypatch.chdir(tmp_path)
    assert values["model"] == str(work / "model.json")
    assert load_model(values["model"], data).robot.n_joints == 6  # notebook 05's step


def test_a_relative_robot_of_calib_report_is_the_callers(tmp_path, monkeypatch):
    work = _layout(tmp_path)
    monkeypatch.chdir(work)
    seen = {}

    def execute(name, out_dir, parameters, progress=False):  # no kernel: what it is given
        seen.update(parameters)
        raise SystemExit(0)

    monkeypatch.setattr(pipeline, "execute_notebook", execute)
    try:
        pipeline.run_kinematics_report("robots/my.yaml", tmp_path / "reports")
    except SystemExit:
        pass
    assert seen["robot"] == str(work / "robots" / "my.yaml")


def _commands(parser, prefix=""):
    """(command name as in paths.PATHS, its parser) of every leaf command."""
    for action in parser._actions:
        if action.__class__.__name__ == "_SubParsersAction":
            for name, sub in action.choices.items():
                full = f"{prefix} {name}".strip()
                yield from _commands(sub, full) or ()
                if not any(a.__class__.__name__ == "_SubParsersAction" for a in sub._actions):
                    yield full, sub


def _text_arguments(parser) -> set[str]:
    """The dests of the arguments that take free text (no type, no choices, a value)."""
    return {
        a.dest
        for a in parser._actions
        if a.type in (None, str)
        and a.choices is None
        and a.nargs != 0
        and a.dest != "help"
        and a.__class__.__name__ not in ("_SubParsersAction", "_VersionAction")
    }


def test_every_text_argument_of_every_command_is_a_path_or_named_as_none():
    """Issue 30 (point 6), the kind: a path argument no notebook can misread. Every
    command's free-text argument is in paths.PATHS (made absolute) or paths.NOT_PATHS,
    and every listed one exists."""
    from calib_lib.workbook.cli import paths

    commands = dict(_commands(build_parser()))
    assert set(commands) == set(paths.PATHS)
    for name, parser in commands.items():
        listed = set(paths.PATHS[name]) | set(paths.NOT_PATHS.get(name, ()))
        assert _text_arguments(parser) == listed, name


def test_every_path_argument_is_absolute_before_the_command_runs(tmp_path, monkeypatch):
    """Each command parsed from another directory with every path argument relative: after
    ``paths.make_absolute`` (what main does before any handler), each is the caller's
    directory joined to it; a built-in robot name stays a name."""
    from calib_lib.workbook.cli import paths

    monkeypatch.chdir(tmp_path)
    (tmp_path / "my.yaml").write_text("")
    lines = {
        "run": "run data/d --out o --model m.json",
        "report": "report --dataset data/d --out o --model m.json",
        "batch": "batch a b --glob 'data/*' --out o --model m.json",
        "fit": "fit data/d --method geometric --out m.json --exports ex",
        "register": "register m.json data/d --out m2.json",
        "predict": "predict m.json --joints j.csv --out p.csv",
        "compensate": "compensate m.json --targets t.csv --out c.csv --seed-joints s.csv",
        "sync": "sync data/d --out o",
        "check": "check data/d",
        "simulate": "simulate --out o",
        "plan": "plan --robot my.yaml --out o --register 6 --model m.json",
        "simulate-fleet": "simulate-fleet --n 2 --out o",
        "iso9283 plan": "iso9283 plan --robot ur5 --out o",
        "iso9283 evaluate": "iso9283 evaluate data/d --model m.json --out o",
    }
    assert set(lines) == set(paths.PATHS)
    for name, line in lines.items():
        args = build_parser().parse_args(line.replace("'", "").split())
        given = {dest: getattr(args, dest) for dest in paths.PATHS[name]}
        paths.make_absolute(args)
        for dest, value in given.items():
            if not value:
                continue
            now = getattr(args, dest)
            if value == "ur5":
                assert now == "ur5"
                continue
            pairs = zip(*[v if isinstance(v, list) else [v] for v in (value, now)], strict=True)
            for before, after in pairs:
                assert after == str(tmp_path / before), (name, dest)
    compensate = build_parser().parse_args(
        ["compensate", "m.json", "--program", "p.script", "--out", "o.script"]
    )
    paths.make_absolute(compensate)
    assert compensate.program == str(tmp_path / "p.script") and compensate.targets is None
