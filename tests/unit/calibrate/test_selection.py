"""Term selection by grouped CV: it finds the effects a truth has, and only those."""

import numpy as np
import pandas as pd
import pytest
from beyond_data import general_joints, true_robot

from calib_lib.calibrate import harmonic_selection, selection
from calib_lib.calibrate.terms import harmonic_columns
from calib_lib.io import StaticSamples
from calib_lib.robot import kinematics
from calib_lib.robot.geometry import matrix_rotation_vector

NOISE = 15e-6  # m per axis, a laser tracker's order


def _joint_periodic(q, errors):
    """q plus amplitude sin(order q_j + phase) on joint j (rad) per (j, k, amp, phase)."""
    q = np.array(q, dtype=float)
    out = q.copy()
    for joint, order, amplitude, phase in errors:
        out[:, joint - 1] += amplitude * np.sin(order * q[:, joint - 1] + phase)
    return out


def _samples(errors=(), n=400, seed=0, stiffness=0.0):
    """Static samples of a random true UR5 with joint-periodic errors, tracker noise NOISE."""
    robot, truth = true_robot(seed, stiffness=stiffness)
    rng = np.random.default_rng(seed + 100)
    q = general_joints(rng, n)
    xyz = truth.predict(_joint_periodic(q, errors)) + NOISE * rng.standard_normal((n, 3))
    return robot, StaticSamples(q, xyz, np.arange(n))


def test_joint_periodic_errors_are_found_with_their_orders():
    errors = [(1, 13, 60e-6, 0.3), (3, 5, 50e-6, -1.1)]
    robot, samples = _samples(errors)
    chosen = selection.select_terms(samples, robot, kernel=False)
    assert set(chosen.terms.harmonics) == {(1, 13), (3, 5)}
    assert chosen.terms.compliance is False  # the truth has none
    accepted = [s for s in chosen.steps if s["accepted"]]
    assert [s["candidate"] for s in accepted] == ["joint 1 order 13", "joint 3 order 5"]
    assert all(s["error_um"] <= 0.99 * s["before_um"] for s in accepted)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_nothing_is_chosen_when_the_truth_is_geometric(seed):
    robot, samples = _samples(seed=seed)
    chosen = selection.select_terms(samples, robot, kernel=False, seed=seed)
    assert chosen.terms == selection.Terms()
    # the best candidate of each stage was tried and refused
    assert {s["stage"] for s in chosen.steps} == {"switch", "joint-periodic"}
    assert not any(s["accepted"] for s in chosen.steps)


def test_compliance_is_chosen_when_the_arm_bends():
    robot, samples = _samples(stiffness=2e5)  # a soft arm: 0.1 mrad at 20 N m
    chosen = selection.select_terms(samples, robot, kernel=False, allowed=("compliance",))
    assert chosen.terms.compliance is True


def test_harmonic_columns_are_the_derivative_of_the_positions():
    """(d p / d q_j) sin(k q_j) against a central difference of the true positions in a_jk."""
    robot, truth = true_robot(3)
    q = general_joints(np.random.default_rng(4), 20)
    jac = kinematics.jacobian_params(q, truth.params)
    joints = jac[:, :, [5 * j for j in range(6)]]
    columns = harmonic_columns(joints, q, [(2, 7)])
    step = 1e-7
    plus = kinematics.fk_params(_joint_periodic(q, [(2, 7, step, 0.0)]), truth.params)
    minus = kinematics.fk_params(_joint_periodic(q, [(2, 7, -step, 0.0)]), truth.params)
    np.testing.assert_allclose(columns[:, :, 0], (plus - minus) / (2 * step), atol=1e-8)
    plus = kinematics.fk_params(_joint_periodic(q, [(2, 7, step, np.pi / 2)]), truth.params)
    minus = kinematics.fk_params(_joint_periodic(q, [(2, 7, -step, np.pi / 2)]), truth.params)
    np.testing.assert_allclose(columns[:, :, 1], (plus - minus) / (2 * step), atol=1e-8)


def test_terms_round_trip_and_reject_damaged_specs():
    from calib_lib.calibrate.models import fields

    terms = selection.Terms(compliance=True, harmonics=((1, 13), (2, 26)), kernel=True)
    assert fields.terms({"terms": terms.to_dict()}, "terms", 6) == terms
    assert terms.label() == "geometric + compliance + 2 joint-periodic + kernel"
    for damage in (
        {"harmonics": [[1]]},
        {"harmonics": [[0, 3]]},
        {"harmonics": [[7, 3]]},
        {"harmonics": [[1, 3], [1, 3]]},
        {"harmonics": [[1, True]]},
        {"kernel": "yes"},
        {"extra": 1},
    ):
        with pytest.raises(fields.ModelFileError):
            fields.terms({"terms": terms.to_dict() | damage}, "terms", 6)


def test_auto_model_recovers_the_truth_and_round_trips(tmp_path):
    import dataclasses

    from calib_lib.calibrate import models
    from calib_lib.calibrate.models.auto import AutoModel

    errors = [(1, 13, 60e-6, 0.3), (3, 5, 50e-6, -1.1)]
    robot, samples = _samples(errors, n=300)
    model = AutoModel.fit(samples, robot, kernel=False)
    assert set(model.terms.harmonics) == {(1, 13), (3, 5)}
    with pytest.raises(dataclasses.FrozenInstanceError):  # a fitted model is not changed
        model.terms = None
    table = model.geometric.parameters()
    for joint, order, amplitude, phase in errors:
        # a sin(k q + phase) = a cos(phase) sin(k q) + a sin(phase) cos(k q)
        for suffix, true in (("s", amplitude * np.cos(phase)), ("c", amplitude * np.sin(phase))):
            row = table.loc[f"h{joint}_{order}{suffix}"]
            assert abs(row["value"] - true) <= 2 * row["std_error"] + 1e-7
    path = models.save(model, tmp_path / "auto.json")
    loaded = models.load(path)
    assert loaded.terms == model.terms
    assert loaded.selection.steps == model.selection.steps and len(model.selection.steps) > 3
    np.testing.assert_allclose(loaded.predict(samples.q), model.predict(samples.q), atol=1e-12)


def test_ablation_rows_are_heldout_figures_of_each_variant():
    from calib_lib.evaluate import ablation
    from calib_lib.folds import random_group_folds

    robot, samples = _samples([(1, 13, 60e-6, 0.3)], n=200)
    folds = random_group_folds(samples.group, 4, 0)
    table, predicted = ablation.ablation(samples, robot, folds, kernel=False)
    assert list(table.index) == [
        "geometric",
        "auto",
        "auto without compliance",
        "geometric + compliance",
        "auto without harmonics",
        "geometric + harmonics",
    ]
    for label, row in table.iterrows():
        norms = np.linalg.norm(predicted[label] - samples.xyz, axis=1) * 1e6
        assert row["mean3d_um"] == pytest.approx(norms.mean(), rel=1e-12)
        per_fold = [norms[f].mean() for f in folds]
        assert row["fold_sd_um"] == pytest.approx(np.std(per_fold, ddof=1), rel=1e-12)
        assert row["p95_um"] == pytest.approx(np.percentile(norms, 95), rel=1e-12)
    noise_mean3d = NOISE * 2 * np.sqrt(2 / np.pi) * 1e6  # mean of a 3D normal's norm
    assert table.loc["auto", "mean3d_um"] < 0.9 * table.loc["geometric", "mean3d_um"]
    assert table.loc["auto", "mean3d_um"] < 1.1 * noise_mean3d
    assert table.loc["auto", "terms"] == "geometric + 1 joint-periodic"
    assert table.loc["auto without harmonics", "mean3d_um"] > table.loc["auto", "mean3d_um"]


def _simulated(seed, **truth):
    """Dwell means of a simulated UR5 with a 6-DoF probe (60 waypoints), read from its files."""
    import tempfile
    from pathlib import Path

    from calib_lib import io, sync
    from calib_lib.io.channels import mean_by_group
    from calib_lib.simulate import simulate, write_recording

    rec = simulate("quick", seed, waypoints=60, duration=450.0, probe="6dof", **truth)
    with tempfile.TemporaryDirectory() as tmp:
        data = io.load_dataset(write_recording(rec, Path(tmp)))
        samples = sync.synchronize(data.joints, data.tracker, data.robot).samples()
    ids = np.unique(samples.group)

    def mean(a):
        return np.array([a[samples.group == g].mean(axis=0) for g in ids])

    channels = mean_by_group(samples.channels, samples.group, ids)
    return rec, StaticSamples(mean(samples.q), mean(samples.xyz), ids, channels=channels)


#: (joint, order, amplitude rad, phase): orders the program can tell from their neighbours
#: (joint 1 spans 110 deg, joint 3 about 90 deg; joint 2 only 45 deg, where orders 26 and
#: 27 differ by an eighth of a cycle and the data cannot tell them apart)
TRUE_TERMS = ((1, 13, 1e-4, 0.5), (3, 7, 6e-5, -1.0))


def test_auto_selects_the_simulated_terms_and_recovers_them():
    """Joint-periodic errors, a warming of 8 K and a 6-DoF probe, on three seeds: auto
    chooses exactly those terms, and the fitted amplitudes and kappa scatter about the
    truth as their standard errors say (|z| < 3 each, RMS of z below 1.5 over 15)."""
    from calib_lib.calibrate.models.auto import AutoModel
    from calib_lib.simulate import truth

    z = []
    for seed in (3, 4, 5):
        rec, samples = _simulated(seed, harmonics=TRUE_TERMS, thermal=8.0)
        assert samples.channels.orientation is not None
        model = AutoModel.fit(samples, rec.robot)
        assert set(model.terms.harmonics) == {(1, 13), (3, 7)}, seed
        assert model.terms.temperature and not (model.terms.compliance or model.terms.kernel)
        table = model.geometric.parameters()
        for joint, order, amplitude, phase in TRUE_TERMS:
            for part, true in (("s", amplitude * np.cos(phase)), ("c", amplitude * np.sin(phase))):
                row = table.loc[f"h{joint}_{order}{part}"]
                z.append((row["value"] - true) / row["std_error"])
        kappa = table.loc["kappa"]
        z.append((kappa["value"] - truth.THERMAL_ALPHA) / kappa["std_error"])
        turn = matrix_rotation_vector(model.geometric.probe_rotation() @ rec.probe_rotation.T)
        # the probe mounting (1.7 mrad off nominal) is found about the axes a tool-down
        # program can see; about the tool axis it trades with the wrist (test_full_pose)
        assert np.linalg.norm(turn[:2]) < 50e-6
    assert np.all(np.abs(z) < 3) and np.sqrt(np.mean(np.square(z))) < 1.5


def test_auto_adds_nothing_when_the_simulated_truth_has_no_such_terms():
    from calib_lib.calibrate.models.auto import AutoModel

    rec, samples = _simulated(2)
    model = AutoModel.fit(samples, rec.robot)
    assert model.terms == selection.Terms() and model.conditions == ()
    kernel = [step for step in model.selection.steps if step["stage"] == "kernel"]
    assert len(kernel) == 1 and not kernel[0]["accepted"]  # tried by default, refused


def test_kernel_search_extends_gamma_and_lambda_past_their_edges_but_not_the_width():
    from calib_lib.calibrate.models import kernel_residual

    rng = np.random.default_rng(7)
    q = rng.uniform(-1, 1, (150, 6))
    residual = 1e-4 * np.stack([np.sin(q[:, 0]), np.cos(q[:, 1]), q[:, 2] ** 2], axis=1)
    search = kernel_residual.kernel_search(q, residual, np.arange(150))  # noise-free: the less
    # regularisation the better, so the best point sits on the grid's corner
    assert search.extended == (
        "grid extended past its edge: gamma to 2^15, lam to 2^-14, gamma to 2^19, lam to 2^-18"
    )
    assert (search.best["gamma"], search.best["lam"]) == (2.0**19, 2.0**-18)
    assert search.table["log2_p"].max() == 5  # the width keeps its reduced grid
    assert set(search.table["log2_gamma"]) == {-9, -5, -1, 3, 7, 11, 15, 19}
    assert set(search.table["log2_lam"]) == {-18, -14, -10, -6, -2, 2, 6, 10}
    smooth = 1e-4 * np.sin(q[:, :3])
    noisy = smooth + 1e-4 * rng.standard_normal((150, 3))
    assert kernel_residual.kernel_search(q, noisy, np.arange(150)).extended == ""


def test_auto_model_file_whose_terms_disagree_with_its_model_is_refused(tmp_path):
    import dataclasses
    import json

    from calib_lib.calibrate import models
    from calib_lib.calibrate.models.auto import AutoModel
    from calib_lib.errors import DatasetError

    robot, samples = _samples([(1, 13, 60e-6, 0.3)], n=150)
    model = AutoModel.fit(samples, robot, kernel=False)
    twin = dataclasses.replace(model)  # compares and hashes by identity, as every model
    assert model == model and model != twin and len({model, twin, model}) == 2
    path = models.save(model, tmp_path / "auto.json")
    spec = json.loads(path.read_text())
    assert spec["terms"]["harmonics"] == [[1, 13]]
    spec["terms"]["harmonics"] = [[1, 14]]
    path.write_text(json.dumps(spec))
    with pytest.raises(DatasetError, match=r"\(terms: do not match the fitted model's terms\)$"):
        models.load(path)


def test_exports_of_an_auto_model_name_what_the_dh_files_leave_out():
    from calib_lib.calibrate import exports
    from calib_lib.calibrate.models.auto import AutoModel

    robot, samples = _samples([(1, 13, 60e-6, 0.3)], n=150)
    spec = exports.parameters_json(AutoModel.fit(samples, robot, kernel=False))
    assert spec["model"] == "auto"
    assert spec["parameters"]["h1_13s"]["unit"] == "rad"
    assert spec["note"] == (
        "calibration.conf and kinematics.yaml hold the chain only, not the joint-periodic "
        "terms (their values are here; calib compensate applies them)"
    )


def test_the_kernel_residual_of_given_hyperparameters_and_its_heldout_folds():
    """fit_terms keeps the kernel it is given; kernel_heldout predicts a smooth residual
    held out (to 20 % of its size; 13 % measured) on the folds of kernel_search, whose table it
    reproduces (the best point's CV mean squared error, within 1 %)."""
    from calib_lib.calibrate import models
    from calib_lib.calibrate.models import hybrid, kernel_residual
    from calib_lib.calibrate.models.auto import AutoModel, fit_terms

    rng = np.random.default_rng(7)
    q = rng.uniform(-1, 1, (150, 6))
    residual = 1e-4 * np.sin(q[:, :3])
    search = kernel_residual.kernel_search(q, residual, np.arange(150) // 3)
    assert list(search.table.columns) == ["log2_gamma", "log2_lam", "log2_p", "mse"]
    assert list(search.table.index) == list(range(len(search.table)))
    best = {k: search.best[k] for k in ("gamma", "lam", "p")}
    predicted = kernel_residual.kernel_heldout(q, residual, np.arange(150) // 3, best)
    assert np.abs(predicted - residual).mean() < 0.2 * np.abs(residual).mean()
    mse = np.mean(((predicted - residual) * hybrid.SCALE) ** 2)
    assert mse == pytest.approx(search.table["mse"].min(), rel=0.01)
    robot, samples = _samples(n=60)
    given = {"gamma": 2.0**3, "lam": 2.0**-2, "p": 2.0**1}
    model = fit_terms(samples, robot, selection.Terms(kernel=True), kernel=given)
    assert model.search is None and model.hyperparameters == given
    auto = AutoModel(selection.Selection(selection.Terms(), []), model.geometric)
    assert auto.robot is model.geometric.robot and auto.geometric is model.geometric
    hybrid_auto = AutoModel(selection.Selection(selection.Terms(kernel=True), []), model)
    assert hybrid_auto.geometric is model.geometric  # the geometric part of its hybrid
    spec = hybrid_auto.to_dict()
    del spec["steps"]  # a file written before the choice's evidence was kept
    again = models.from_dict(spec)
    assert isinstance(again.model, hybrid.HybridModel) and again.selection.steps == []
    for steps in ([1], 5):
        with pytest.raises(models.ModelFileError, match=r"^steps: expected a list of objects$"):
            models.from_dict(spec | {"steps": steps})
    np.testing.assert_allclose(again.predict(samples.q), model.predict(samples.q), atol=1e-12)


def test_kernel_grid_edges_and_a_frozen_hybrid_model():
    """``kernel_residual._edges``: a best value on a grid's first or last point is an edge, never
    on a grid of one value; a hybrid model cannot be changed after its fit."""
    import dataclasses

    from calib_lib.calibrate import models
    from calib_lib.calibrate.models import hybrid, kernel_residual

    grids = {"gamma": np.array([1.0, 2.0]), "lam": np.array([1.0, 2.0, 4.0]), "p": np.array([3.0])}
    assert kernel_residual._edges(grids, {"gamma": 2.0, "lam": 1.0, "p": 3.0}) == [
        ("gamma", 1),
        ("lam", -1),
    ]
    assert kernel_residual._edges(grids, {"gamma": 1.0, "lam": 2.0, "p": 3.0}) == [("gamma", -1)]
    one = grids | {"gamma": np.array([2.0])}
    assert kernel_residual._edges(one, {"gamma": 2.0, "lam": 2.0, "p": 3.0}) == []
    robot, samples = _samples(n=60)
    model = hybrid.HybridModel.fit(samples, robot, gamma=8.0, lam=0.25, p=2.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        model.search = None
    assert model.search is None and not model.geometric.terms.compliance  # given, and the default
    again = models.from_dict(model.to_dict())
    assert again.search is None and again.hyperparameters == model.hyperparameters
    partial = hybrid.HybridModel.fit(samples, robot, gamma=8.0, p=2.0)  # lam missing: searched
    assert partial.search is not None


@pytest.mark.parametrize(
    "method, options",
    [
        ("nominal", {}),
        ("geometric", {}),
        ("mlssvr", {"search": "given", "gamma": 1.0, "lam": 1.0}),
        ("hybrid", {"gamma": 8.0, "lam": 0.25, "p": 2.0}),
    ],
)
def test_fitted_models_compare_and_hash_by_identity(method, options):
    """A fitted model equals only itself and hashes (a dict key, a set member): comparing
    two models field by field would compare their arrays, which has no one answer. It
    cannot be changed after its fit. An unknown method is an error naming the five."""
    import dataclasses

    from calib_lib.calibrate import models

    robot, samples = _samples(n=60)
    message = r"^method: expected one of nominal, mlssvr, geometric, hybrid, auto, got 'x'$"
    with pytest.raises(ValueError, match=message):
        models.fit("x", samples, robot)
    model = models.fit(method, samples, robot, **options)
    twin = dataclasses.replace(model)
    assert model == model and model != twin and len({model, twin, model}) == 2
    with pytest.raises(dataclasses.FrozenInstanceError):  # a fitted model is not changed
        model.robot = None


def test_auto_needs_three_samples_per_inner_fold(monkeypatch):
    """The auto method's guard: 3 samples per inner fold (15 for the default 5 folds, 12
    for 4); one fewer is an error that says so. The choice itself is not run here."""
    from calib_lib.calibrate.models.auto import AutoModel
    from calib_lib.errors import DatasetError

    monkeypatch.setattr(AutoModel, "_fit", classmethod(lambda cls, *args: "chosen"))
    robot, samples = _samples(n=15)
    assert selection.INNER_FOLDS == 5
    assert AutoModel.fit(samples, robot) == "chosen"
    assert AutoModel.fit(samples.subset(np.arange(12)), robot, inner_folds=4) == "chosen"
    with pytest.raises(
        DatasetError, match=r"the auto method needs at least 15 static samples, got 14$"
    ):
        AutoModel.fit(samples.subset(np.arange(14)), robot)


def test_auto_folds_at_most_one_inner_fold_per_group(monkeypatch):
    """Fewer groups than INNER_FOLDS (the training part of an outer fold of a small dataset):
    one inner fold per group; one group is an error naming the samples' file."""
    from calib_lib.calibrate.models.auto import AutoModel
    from calib_lib.errors import DatasetError

    seen = []
    monkeypatch.setattr(AutoModel, "_fit", classmethod(lambda cls, *args: seen.append(args[3])))
    robot, samples = _samples(n=40)
    four = StaticSamples(samples.q, samples.xyz, np.arange(40) % 4)
    AutoModel.fit(four, robot)
    AutoModel.fit(samples, robot)
    assert seen == [4, selection.INNER_FOLDS]
    with pytest.raises(DatasetError, match=r"the auto method needs at least 2 groups of samples"):
        AutoModel.fit(StaticSamples(samples.q, samples.xyz, np.zeros(40, int)), robot)


def test_the_hybrids_search_is_the_kernel_search_of_its_geometric_residuals(capsys):
    """HybridModel.fit without hyperparameters: its search is ``kernel_search`` on the
    residuals (m) of its geometric part, called here directly (the same table, in mm^2,
    and choice), and its kernel an rbf MLS-SVR of them in mm; two groups are the fewest
    the search folds, one is an error, and so are 2 folds the fewest asked for; the search
    prints nothing; a file whose kernel is not rbf on residuals in mm, or whose samples'
    angles lie beyond 100 rad, is refused; 10 samples are the fewest it fits."""
    import dataclasses

    from calib_lib.calibrate import models
    from calib_lib.calibrate.models import hybrid, kernel_residual
    from calib_lib.errors import DatasetError, UsageError
    from calib_lib.mlssvr import MLSSVR

    robot, samples = _samples(n=60)
    model = hybrid.HybridModel.fit(samples, robot)
    residual_m = samples.xyz - model.geometric.predict(samples.q)
    direct = kernel_residual.kernel_search(samples.q, residual_m, samples.group)
    pd.testing.assert_frame_equal(model.search.table, direct.table)
    grid = {  # hybrid.py's reduced grid: 2^(-9:4:11), 2^(-10:4:10), 2^(-1:2:5)
        (g, lam, p) for g in range(-9, 12, 4) for lam in range(-10, 11, 4) for p in (-1, 1, 3, 5)
    }
    searched = set(direct.table[["log2_gamma", "log2_lam", "log2_p"]].itertuples(index=False))
    assert grid <= searched and len(grid) == 144
    assert model.hyperparameters == {k: direct.best[k] for k in ("gamma", "lam", "p")}
    svr = MLSSVR(kernel="rbf", **model.hyperparameters).fit(samples.q, residual_m * 1e3)
    expected = model.geometric.predict(samples.q) + svr.predict(samples.q) / 1e3  # mm to m
    np.testing.assert_allclose(model.predict(samples.q), expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(model.svr.alpha_, svr.alpha_, rtol=1e-9)  # in mm, as filed
    np.testing.assert_allclose(model.svr.b_, svr.b_, rtol=1e-9)
    with pytest.raises(dataclasses.FrozenInstanceError):
        direct.extended = "changed"
    two = kernel_residual.kernel_search(samples.q, residual_m, np.arange(60) % 2)
    assert set(two.best) >= {"gamma", "lam", "p"}
    capsys.readouterr()
    two_folds = kernel_residual.kernel_search(samples.q, residual_m, samples.group, cv=2)
    assert capsys.readouterr() == ("", "") and not two_folds.table.equals(direct.table)
    with pytest.raises(UsageError, match=r"^cv=1: the hybrid model's search needs at least 2 f"):
        kernel_residual.kernel_search(samples.q, residual_m, samples.group, cv=1)
    with pytest.raises(DatasetError, match=r"needs samples of at least 2 groups, got 1$"):
        kernel_residual.kernel_search(samples.q, residual_m, np.zeros(60))
    spec = model.to_dict()
    for key, value, allowed in (("residual_unit", "m", "'mm'"), ("kernel", "linear", "'rbf'")):
        svr = spec["svr"] | {key: value}
        with pytest.raises(
            models.ModelFileError, match=rf"^{key}: '{value}' is not one of {allowed}$"
        ):
            models.from_dict(spec | {"svr": svr})
    x_fit = np.array(spec["svr"]["X_fit"])
    x_fit[0, 0] = 100.0  # joint angles of the kernel's samples within +-100 rad
    again = models.from_dict(spec | {"svr": spec["svr"] | {"X_fit": x_fit.tolist()}})
    assert again.svr.X_fit_[0, 0] == 100.0
    x_fit[0, 0] = 100.5
    with pytest.raises(models.ModelFileError, match=r"^X_fit: 100\.5 lies beyond \+-100$"):
        models.from_dict(spec | {"svr": spec["svr"] | {"X_fit": x_fit.tolist()}})
    small = {"gamma": 0.5, "lam": 0.25, "p": 0.125, "b": [1.0, -2.0, 1e5]}  # b in mm: 100 m
    again = models.from_dict(spec | {"svr": spec["svr"] | small})
    assert (again.svr.gamma, again.svr.lam, again.svr.p) == (0.5, 0.25, 0.125)
    assert again.svr.b_.tolist() == [1.0, -2.0, 1e5]
    with pytest.raises(models.ModelFileError, match=r"^b: 100001 lies beyond \+-100000$"):
        models.from_dict(spec | {"svr": spec["svr"] | {"b": [0.0, 0.0, 100001.0]}})
    assert model.geometric.robust == ""  # the default: no robust loss
    given = {"gamma": 8.0, "lam": 0.25, "p": 2.0}
    assert hybrid.HybridModel.fit(samples.subset(np.arange(10)), robot, **given).svr
    message = r"the hybrid model needs at least 10 static samples, got 9$"
    with pytest.raises(DatasetError, match=message):
        hybrid.HybridModel.fit(samples.subset(np.arange(9)), robot, **given)


def test_a_hybrid_of_many_samples_fits_its_kernel_through_landmarks(monkeypatch):
    """Above MAX_EXACT samples the kernel residual is the Nystrom MLS-SVR: the search says
    so, the model keeps LANDMARKS of the samples' joints and predicts the features' ridge
    fit on them (``nystrom``'s primal, computed here directly); kernel_heldout on the same
    landmarks reproduces the search's best CV error (within 1 %); the file round-trips."""
    from calib_lib.calibrate import models
    from calib_lib.calibrate.models import hybrid, kernel_residual
    from calib_lib.mlssvr import nystrom

    robot, samples = _samples([(1, 3, 40e-6, 0.2)], n=150)
    exact = hybrid.HybridModel.fit(samples, robot)
    assert exact.search.approximation == "" and len(exact.svr.X_fit_) == 150
    monkeypatch.setattr(kernel_residual, "MAX_EXACT", 100)
    monkeypatch.setattr(kernel_residual, "LANDMARKS", 60)
    model = hybrid.HybridModel.fit(samples, robot)
    assert model.search.approximation == "Nystrom, 60 landmarks"
    landmarks = model.svr.X_fit_
    rows = [np.flatnonzero((samples.q == row).all(axis=1)) for row in landmarks]
    assert len(landmarks) == 60 and all(len(r) == 1 for r in rows)
    residual_mm = (samples.xyz - model.geometric.predict(samples.q)) * 1e3
    hp = model.hyperparameters
    Phi, _ = nystrom.features(samples.q, landmarks, hp["p"])
    W, b = nystrom.fit_primal(Phi, residual_mm, hp["gamma"], hp["lam"])
    q = model.domain.nearest(samples.q[:20] + 0.05)  # inside: the kernel is not faded
    direct = model.geometric.predict(q) + (nystrom.features(q, landmarks, hp["p"])[0] @ W + b) / 1e3
    np.testing.assert_allclose(model.predict(q), direct, rtol=0, atol=1e-12)
    predicted = kernel_residual.kernel_heldout(samples.q, residual_mm / 1e3, samples.group, hp)
    mse = np.mean((predicted * 1e3 - residual_mm) ** 2)
    assert mse == pytest.approx(model.search.table["mse"].min(), rel=0.01)
    again = models.from_dict(model.to_dict())
    np.testing.assert_allclose(again.predict(q), model.predict(q), rtol=0, atol=1e-15)


def test_a_search_of_the_same_inputs_is_made_once_per_process(monkeypatch):
    """kernel_search returns the search it made for the same joints, residuals and folds
    (the ablation's "geometric + kernel" is auto's kernel stage); other residuals, other
    folds or other landmarks are searched anew, and the memo keeps MEMO_SIZE searches."""
    from calib_lib.calibrate.models import kernel_residual

    calls = []
    search = kernel_residual._search
    monkeypatch.setattr(kernel_residual, "_search", lambda *a: calls.append(1) or search(*a))
    monkeypatch.setattr(kernel_residual, "_searches", type(kernel_residual._searches)())
    rng = np.random.default_rng(2)
    q = rng.uniform(-1, 1, (40, 6))
    residual = 1e-5 * np.sin(q[:, :3])
    groups = np.arange(40) // 2
    first = kernel_residual.kernel_search(q, residual, groups)
    assert kernel_residual.kernel_search(q.copy(), residual.copy(), groups + 7) is first
    assert len(calls) == 1  # relabelled groups: the same folds
    kernel_residual.kernel_search(q, residual * 1.01, groups)
    kernel_residual.kernel_search(q, residual, np.arange(40) % 2)
    monkeypatch.setattr(kernel_residual, "MAX_EXACT", 10)
    kernel_residual.kernel_search(q, residual, groups)
    assert len(calls) == 4
    monkeypatch.setattr(kernel_residual, "MEMO_SIZE", 2)
    kernel_residual.kernel_search(q, residual * 2, groups)
    assert len(kernel_residual._searches) == 2


def test_all_candidates_at_once_score_as_each_one_solved_alone():
    """_LinearFold.candidate_errors (block elimination) equals ``error`` (the augmented
    system solved directly) for every candidate, with and without chosen pairs."""
    from calib_lib.folds import random_group_folds

    robot, samples = _samples([(1, 13, 60e-6, 0.3)], n=120)
    fits = selection._InnerFits(samples, robot, random_group_folds(samples.group, 4, 0))
    pairs = harmonic_selection.harmonic_candidates(robot.n_joints, max_order=8)
    fold = harmonic_selection._linear_folds(fits, selection.Terms(), pairs)[1]
    for chosen in ([], [3], [3, 20, 41]):
        untried = [c for c in range(len(pairs)) if c not in chosen]
        direct = np.stack([fold.error(chosen + [c]) for c in untried], axis=1)
        np.testing.assert_allclose(fold.candidate_errors(chosen, untried), direct, rtol=1e-9)
