"""Bad input: the corpus of tests/data/bad, random damage beyond it, numerical guards."""

import hashlib
import json
import re
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from calib_lib import io
from calib_lib.calibrate import models
from calib_lib.errors import DatasetError
from calib_lib.evaluate import metrics
from calib_lib.io import StaticSamples
from calib_lib.robot import kinematics
from calib_lib.workbook import pipeline
from calib_lib.workbook.cli import main
from calib_lib.workbook.folder import RunFolder
from calib_lib.workbook.settings import RunSettings

BAD = Path(__file__).parents[1] / "data" / "bad"
CASES = sorted(p.name for p in BAD.iterdir() if p.is_dir() and not p.name.startswith("_"))
CORPUS_SIZE = 54  # docs/reliability.md
# a case expected to succeed is a whole calib run: an end-to-end test (make test-fast skips it)
RUNS = [c for c in CASES if (BAD / c / "expected_error.txt").read_text().strip() == "ok"]


def _tree_hashes(root: Path) -> dict[str, str]:
    """sha256 of every file below root, by path relative to root."""
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def test_corpus_is_large_and_matches_its_generator(tmp_path):
    assert len(CASES) == CORPUS_SIZE
    sys.path.insert(0, str(BAD.parent))
    try:
        import make_bad_corpus
    finally:
        sys.path.pop(0)
    make_bad_corpus.build(tmp_path / "bad")
    assert _tree_hashes(tmp_path / "bad") == _tree_hashes(BAD)


@pytest.mark.parametrize(
    "case", [pytest.param(c, marks=pytest.mark.e2e) if c in RUNS else c for c in CASES]
)
def test_calib_run_on_the_corpus(case, tmp_path, capsys):
    folder = BAD / case
    expected = (folder / "expected_error.txt").read_text().strip()
    before = _tree_hashes(BAD)
    command = ["run", str(folder), "--out", str(tmp_path), "--cv", "5"]
    if expected == "ok":  # the whole run, without the simulated studies that ignore the data
        command += ["--protocol", "group-kfold", "--pose-counts", "", "--no-ablation"]
    if expected == "sync-ok":
        command = ["sync", str(folder), "--out", str(tmp_path)]
    code = main(command)
    err = capsys.readouterr().err
    if expected == "sync-ok":  # single outliers: dropped and counted
        assert code == 0, err
        counts = json.loads((tmp_path / case / "sync.json").read_text())["counts"]
        wanted = json.loads((folder / "expected_counts.json").read_text())
        assert {k: counts[k] for k in wanted} == wanted
        assert counts["static"] >= 10
    elif expected == "ok":
        assert code == 0, err
        assert (tmp_path / "extra-unknown-column" / "metrics.json").is_file()
    else:
        lines = [line for line in err.splitlines() if not line.startswith("[IPKernelApp]")]
        assert code == 2 and len(lines) == 1, err
        assert lines[0].startswith("error: ")
        assert re.search(expected, lines[0]), lines[0]
        assert not list(tmp_path.iterdir())  # nothing that looks like output
    assert _tree_hashes(BAD) == before  # raw inputs are only read


def test_debug_shows_the_traceback(capsys):
    assert main(["--debug", "run", str(BAD / "unknown-robot"), "--out", "unused"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("Traceback (most recent call last):") and "DatasetError" in err
    assert re.match("error: .*(unknown robot|neither a built-in)", err.splitlines()[-1])


DAMAGE = ["", "x", "nan", "-inf", "1e999", "--", "0x1F", "12,5", "\u0661\u0662", "1.0.0", " "]


def _damaged(rng, text: str) -> str:
    """The text with one random fault: a bad cell, a lost or doubled line, a cut."""
    lines = text.splitlines()
    kind = rng.integers(5)
    row = int(rng.integers(len(lines)))
    if kind == 0:
        cells = lines[row].split(",")
        cells[int(rng.integers(len(cells)))] = DAMAGE[int(rng.integers(len(DAMAGE)))]
        lines[row] = ",".join(cells)
    elif kind == 1:
        del lines[row]
    elif kind == 2:
        lines.insert(row, lines[row])
    elif kind == 3:
        return text[: int(rng.integers(len(text)))]
    else:
        lines[row] = lines[row][::-1]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize(
    "base, file",
    [
        ("_base_static", "poses.csv"),
        ("_base_recording", "tracker.csv"),
        ("_base_recording", "joints.csv"),
    ],
)
def test_random_damage_beyond_the_corpus_gives_clear_errors(base, file, tmp_path):
    """Faults nobody listed: the checks are general rules, not a list of files."""
    rng = np.random.default_rng(sum(map(ord, file)))
    source = (BAD / base / file).read_text()
    kind = "static" if base == "_base_static" else "timeseries"
    outcomes = {"error": 0, "ok": 0}
    for trial in range(12):
        folder = tmp_path / f"t{trial}"
        shutil.copytree(BAD / base, folder)
        (folder / file).write_text(_damaged(rng, source))
        spec = {
            "name": f"t{trial}",
            "kind": kind,
            "robot": "ur5",
            "tool_offset_m": [0, 0, 0.1695],
            "source": "simulated",
        }
        if kind == "static":
            spec["poses"] = {"file": "poses.csv", "angle_unit": "rad", "length_unit": "mm"}
        else:
            spec["joints"] = {"file": "joints.csv", "format": "csv", "angle_unit": "rad"}
            spec["tracker"] = {"file": "tracker.csv", "format": "csv", "length_unit": "mm"}
        io.write_dataset_yaml(folder, spec)
        try:
            pipeline.preflight(
                io.load_dataset(folder), RunFolder(tmp_path / f"run{trial}"), RunSettings(cv=5)
            )
            outcomes["ok"] += 1
        except DatasetError as err:
            assert str(err).startswith(str(folder)), err  # names the file
            assert "\n" not in str(err)
            outcomes["error"] += 1
    assert outcomes["error"] >= 3


def test_rank_deficient_phi_is_regularised_not_nan():
    """Joints 4-6 never move: many regressors are constant; MLS-SVR stays finite."""
    rng = np.random.default_rng(5)
    q = np.column_stack([rng.uniform(-1, 1, (80, 3)), np.tile([-1.6, -1.6, 0.3], (80, 1))])
    robot = io.load_dataset(BAD / "extra-unknown-column").robot
    phi = kinematics.regressor_matrix(robot, q)
    assert np.linalg.matrix_rank(phi) < phi.shape[1] // 2
    xyz = kinematics.fk(robot, q) + rng.normal(0, 1e-5, (80, 3))
    samples = StaticSamples(q, xyz, np.arange(80))
    model = models.fit("mlssvr", samples, robot, search="shuffled", cv=5)
    predicted = model.predict(q)
    stats = metrics.axis_stats(predicted, xyz)
    assert np.all(np.isfinite(predicted)) and np.all(np.isfinite(model.coef))
    assert stats["mae_um"]["mean"] < 20.0
    assert not metrics.table3(stats, stats).isna().any().any()


def test_too_few_points_and_one_place_are_errors_not_nan():
    robot = io.load_dataset(BAD / "extra-unknown-column").robot
    q = np.tile([0.1, -1.2, 1.0, -1.4, -1.6, 0.2], (10, 1))
    samples = StaticSamples(q, kinematics.fk(robot, q), np.arange(10))
    with pytest.raises(DatasetError, match="lie at one place"):
        models.fit("nominal", samples, robot)
    with pytest.raises(DatasetError, match="at least 3 static samples"):
        models.fit("mlssvr", samples.subset([0, 1]), robot)
