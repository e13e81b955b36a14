"""The cache rule: a result is reused only when the key file beside it matches.

Unit tests of ``workbook.cache`` and of its three users (the synchronisation,
held-out predictions, step 02's models), and notebooks 02 then 04 run by hand
with other settings for 04.
"""

import json

import numpy as np
import pytest
from beyond_data import general_joints, measure, true_robot

from calib_lib import io, sync
from calib_lib.calibrate import models
from calib_lib.evaluate import validation
from calib_lib.simulate import simulate, write_recording
from calib_lib.workbook import cache, pipeline
from calib_lib.workbook.folder import RunFolder
from calib_lib.workbook.settings import DEFAULTS, RunSettings
from calib_lib.workbook.steps import inputs

KEY = {"settings": {"seed": 0, "cv": 10, "pose_counts": (10, 38)}, "inputs": "ab12"}


def test_a_result_is_reused_only_with_its_own_key(tmp_path):
    result = tmp_path / "models" / "mlssvr.json"
    result.parent.mkdir()
    result.write_text("{}")
    assert not cache.fresh(result, KEY)  # no key file
    path = cache.remember(result, KEY)
    assert path == tmp_path / "models" / "mlssvr.key.json"
    assert json.loads(path.read_text()) == json.loads(json.dumps(KEY))
    assert cache.fresh(result, KEY)
    assert cache.fresh(result, json.loads(json.dumps(KEY)))  # tuples read back as lists
    changed = {**KEY, "settings": {**KEY["settings"], "seed": 1}}
    assert not cache.fresh(result, changed)
    assert not cache.fresh(result, {**KEY, "inputs": "ab13"})
    assert not cache.fresh(result, {"settings": KEY["settings"]})  # a key with less in it
    for garbled in ('{"settings": {"seed": 0', "", "\xff\xfe"):
        path.write_text(garbled, encoding="latin-1")
        assert not cache.fresh(result, KEY)
    cache.remember(result, KEY)
    cache.forget(result)
    assert not path.exists() and result.exists() and not cache.fresh(result, KEY)
    cache.forget(result)  # no key file: nothing to do
    cache.remember(result, KEY)
    result.unlink()
    assert not cache.fresh(result, KEY)  # a key without its result


def test_a_folder_result_has_its_key_beside_it(tmp_path):
    assert cache.key_path(tmp_path / "static") == tmp_path / "static.key.json"
    assert cache.key_path(tmp_path / "heldout" / "a+b.csv") == tmp_path / "heldout/a+b.key.json"


def test_digests_see_every_value_and_no_path(tmp_path):
    samples = measure(true_robot(seed=5)[1], general_joints(np.random.default_rng(6), 12))
    same = io.StaticSamples(samples.q.copy(), samples.xyz.copy(), samples.group.copy())
    moved = io.StaticSamples(samples.q, samples.xyz, samples.group, path=tmp_path / "x.csv")
    assert cache.digest(samples) == cache.digest(same) == cache.digest(moved)
    xyz = samples.xyz.copy()
    xyz[3, 1] += 1e-12  # the smallest change of a measurement
    assert cache.digest(io.StaticSamples(samples.q, xyz, samples.group)) != cache.digest(samples)
    split = np.where(np.arange(12) < 9, "train", "test")
    with_split = io.StaticSamples(samples.q, samples.xyz, samples.group, split=split)
    assert cache.digest(with_split) != cache.digest(samples)
    assert cache.digest([1, 2]) != cache.digest([2, 1]) != cache.digest((1, 2, 0))
    assert cache.digest(1) != cache.digest(1.0) != cache.digest("1")
    with pytest.raises(TypeError, match="cannot digest"):
        cache.digest(object())


def test_synchronisation_is_recomputed_for_changed_inputs_or_a_garbled_key(tmp_path, monkeypatch):
    raw = write_recording(simulate("quick", seed=3), tmp_path / "raw")
    data = io.load_dataset(raw)
    folder = RunFolder(tmp_path / "run")
    inputs.synchronised(data, folder, DEFAULTS)
    key = tmp_path / "run" / "static.key.json"
    assert json.loads(key.read_text())["sync"]["threshold_mm_s"] == DEFAULTS.threshold_mm_s
    calls = []
    real = sync.synchronize
    monkeypatch.setattr(sync, "synchronize", lambda *a, **k: calls.append(1) or real(*a, **k))
    inputs.synchronised(data, folder, DEFAULTS)
    assert calls == []  # the same inputs and settings: reused
    key.write_text("not json")
    inputs.synchronised(data, folder, DEFAULTS)
    assert calls == [1]  # a garbled key: synchronised again
    tracker = data.tracker.path
    lines = tracker.read_text().splitlines()
    tracker.write_text("\n".join(lines[:-1]) + "\n")  # one tracker sample fewer
    shorter = io.load_dataset(raw)
    inputs.synchronised(shorter, folder, DEFAULTS)
    assert calls == [1, 1]  # changed inputs: synchronised again


def _poses(rng_seed: int, n: int):
    robot, true_model = true_robot(seed=5)
    return robot, measure(true_model, general_joints(np.random.default_rng(rng_seed), n))


def test_heldout_predictions_are_recomputed_when_their_folds_or_options_change(
    tmp_path, monkeypatch
):
    robot, samples = _poses(7, 24)
    folder = RunFolder(tmp_path / "run")
    calls = []
    real = validation.heldout_predictions
    monkeypatch.setattr(
        validation, "heldout_predictions", lambda *a, **k: calls.append(a[0]) or real(*a, **k)
    )

    def predicted(label, settings):
        folds = validation.folds_for(samples, "group-kfold", settings.cv, settings.seed)
        return inputs.heldout_predictions(label, samples, robot, folds, folder, settings)

    first = predicted("nominal", RunSettings(cv=3))
    want = real("nominal", samples, robot, validation.folds_for(samples, "group-kfold", 3, 0))
    np.testing.assert_array_equal(first, want)
    assert calls == ["nominal"]
    np.testing.assert_array_equal(predicted("nominal", RunSettings(cv=3)), first)
    assert calls == ["nominal"]  # the same folds and options: read back
    predicted("nominal", RunSettings(cv=4))
    assert calls == ["nominal"] * 2  # other folds
    key = json.loads((tmp_path / "run" / "heldout" / "nominal.key.json").read_text())
    assert key["label"] == "nominal" and key["options"] == {}
    # one fold of every sample (leave one group out): folds that do not change with the
    # seed, while the auto method's own inner folds do
    loo = validation.leave_one_group_out(samples.group)[:2]
    for seed in (0, 0, 1):
        inputs.heldout_predictions("auto", samples, robot, loo, folder, RunSettings(seed=seed))
    assert calls == ["nominal"] * 2 + ["auto"] * 2


def _static_dataset(folder, robot, samples, name):
    io.write_poses(folder / "poses.csv", samples.q, samples.xyz, group=samples.group)
    spec = {"name": name, "kind": "static", "robot": "ur5", "source": "simulated"}
    spec |= {"tool_offset_m": list(robot.tool)}
    spec["poses"] = {"file": "poses.csv", "angle_unit": "rad", "length_unit": "mm"}
    io.write_dataset_yaml(folder, spec)
    return folder


def test_step_02_models_are_refitted_for_other_settings_or_samples(tmp_path, monkeypatch):
    from calib_lib.workbook.steps import fit

    robot, samples = _poses(9, 45)  # MLS-SVR needs 40
    raw = _static_dataset(tmp_path / "raw", robot, samples, "models")
    folder = RunFolder(tmp_path / "run")
    calls = []
    real = fit.fit_paper_models
    monkeypatch.setattr(fit, "fit_paper_models", lambda *a: calls.append(a[2].cv) or real(*a))
    three = fit.paper_models(io.load_dataset(raw), folder, RunSettings(cv=3))
    assert calls == [3]  # nothing saved yet
    again = fit.paper_models(io.load_dataset(raw), folder, RunSettings(cv=3))
    assert calls == [3]  # the same samples and settings: loaded
    q = samples.q
    np.testing.assert_allclose(again["mlssvr"].predict(q), three["mlssvr"].predict(q), atol=1e-12)
    assert fit.paper_models(io.load_dataset(raw), folder, RunSettings(cv=3, ablation=False))
    assert calls == [3]  # a setting the models do not depend on
    four = fit.paper_models(io.load_dataset(raw), folder, RunSettings(cv=4))
    assert calls == [3, 4]  # another search: fitted again
    assert (three["mlssvr"].gamma, three["mlssvr"].lam) != (
        four["mlssvr"].gamma,
        four["mlssvr"].lam,
    )
    xyz = samples.xyz.copy()
    xyz[0] += 1e-6
    moved = io.StaticSamples(samples.q, xyz, samples.group)
    _static_dataset(raw, robot, moved, "models")
    fit.paper_models(io.load_dataset(raw), folder, RunSettings(cv=4))
    assert calls == [3, 4, 4]  # other measurements: fitted again
    (tmp_path / "run" / "models" / "nominal.key.json").write_text("[")
    fit.paper_models(io.load_dataset(raw), folder, RunSettings(cv=4))
    assert calls == [3, 4, 4, 4]  # a garbled key


@pytest.fixture(scope="module")
def by_hand(tmp_path_factory):
    """Notebook 02 (seed 0, 3 folds), then notebook 04 by hand with seed 1 and 4 folds, on
    45 static poses (MLS-SVR needs 40): the run folder after each, and the dataset."""
    root = tmp_path_factory.mktemp("by-hand")
    raw = _static_dataset(root / "raw", *_poses(9, 45), "by-hand")
    run = root / "run"
    common = {"dataset": str(raw), "output_dir": str(run)}
    pipeline.execute_notebook("02_fit_mlssvr", root / "nb", common | {"seed": 0, "cv": 3})
    after_02 = {p.name: p.read_bytes() for p in (run / "models").iterdir()}
    light = {"pose_counts": [], "candidates": 60, "compensation_targets": 3, "ablation": False}
    pipeline.execute_notebook(
        "04_beyond_the_paper", root / "nb", common | light | {"seed": 1, "cv": 4}
    )
    return raw, run, after_02


@pytest.mark.e2e  # two notebooks run
def test_notebook_04_by_hand_with_other_settings_refits_step_02s_models(by_hand):
    raw, run, after_02 = by_hand
    data = io.load_dataset(raw)
    saved = models.load(run / "models" / "mlssvr.json")
    refit = models.fit("mlssvr", data.poses, data.robot, search=DEFAULTS.search, cv=4, seed=1)
    first = models.fit("mlssvr", data.poses, data.robot, search=DEFAULTS.search, cv=3, seed=0)
    assert (first.gamma, first.lam) != (refit.gamma, refit.lam)  # the settings matter here
    assert (saved.gamma, saved.lam) == (refit.gamma, refit.lam)
    assert (run / "models" / "mlssvr.json").read_bytes() != after_02["mlssvr.json"]
    q = data.poses.q
    np.testing.assert_allclose(saved.predict(q), refit.predict(q), rtol=0, atol=1e-12)
    key = json.loads((run / "models" / "mlssvr.key.json").read_text())
    assert key["options"] == {"search": DEFAULTS.search, "cv": 4, "seed": 1}
    # the nominal model depends on neither seed nor cv: 04 kept 02's key
    nominal_key = json.loads((run / "models" / "nominal.key.json").read_text())
    assert nominal_key == json.loads(after_02["nominal.key.json"])
