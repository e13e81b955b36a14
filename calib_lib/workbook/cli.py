"""The ``calib`` command: one subcommand per stage of the workbook.

Exit status and messages on stderr:

- 2, user input: a DatasetError prints ``error: <file>: <what is wrong>``, a
  UsageError (a bad argument) ``error: <what is wrong>``; argparse's own
  checks print its usage line and exit 2 too;
- 2 too when the system refuses to write an output (a full disk, a
  read-only or protected folder, a name too long, a file where a folder is
  needed): ``error: <output path>: <what>``;
- 130, Ctrl-C: one line; the output being written is removed, none is left
  half-written;
- 1, any other exception: a defect in calib_lib, one line that says so;
- ``--debug`` prints the full traceback before that line.

Every output goes through ``calib_lib.files`` (staged, then renamed) and is
checked to be apart from the command's inputs (``files.check_apart``).
"""

from __future__ import annotations

import argparse
import errno
import math
import re
import sys
import traceback
from pathlib import Path

from calib_lib import __version__
from calib_lib.errors import DatasetError, UsageError
from calib_lib.files import check_apart, name_problem, published_path, staged_folder
from calib_lib.workbook.settings import DEFAULTS, SEARCHES

INTERNAL_ERROR = "calib: internal error (a defect in calib_lib, please report it)"
# calib_lib.evaluate.validation.PROTOCOLS, spelled out so that calib --help imports no SymPy
PROTOCOLS = ("leave-one-group-out", "group-kfold", "split")
INTERRUPTED = "calib: interrupted; the output being written was removed"
EXPORTS_KIND, PLAN_KIND = "exports", "plan"  # .calib-output markers of calib fit --exports, plan
# the system refusing to write an output: a problem of the user's output path, not a defect
OUTPUT_ERRNOS = {
    errno.ENOSPC,
    errno.EDQUOT,
    errno.EROFS,
    errno.EACCES,
    errno.EPERM,
    errno.ENAMETOOLONG,
    errno.EEXIST,
    errno.ENOTDIR,
    errno.EISDIR,
}


def _real_dataset() -> Path:
    """The real UR5 dataset (Jacobi 2025), committed in data/raw/ur5-jacobi2025."""
    from calib_lib import config

    return config.REAL_UR5_DIR


def _settings_options(p) -> None:
    """The options of RunSettings that calib run, report, batch and fit share."""
    p.add_argument("--seed", type=int, default=DEFAULTS.seed, help="seed of the shuffled folds")
    p.add_argument(
        "--search",
        choices=SEARCHES,
        default=DEFAULTS.search,
        help="MLS-SVR hyperparameter search of the paper protocol",
    )
    p.add_argument("--cv", type=int, default=DEFAULTS.cv, help="folds of the searches")
    p.add_argument(
        "--threshold", type=float, default=DEFAULTS.threshold_mm_s, help="static speed (mm/s)"
    )


def _pose_counts(text: str) -> tuple[int, ...]:
    """'10,38,75' -> (10, 38, 75); '' -> () (no pose-count study)."""
    try:
        return tuple(int(n) for n in text.split(",") if n.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected whole numbers separated by commas, got {text!r}"
        ) from None


def _study_options(p) -> None:
    """Notebook 04's optional studies, which calib run and batch can leave out."""
    default = ",".join(str(n) for n in DEFAULTS.pose_counts)
    p.add_argument(
        "--pose-counts",
        type=_pose_counts,
        default=DEFAULTS.pose_counts,
        help=f"waypoint counts of the simulated pose-count study ('' skips it; default {default})",
    )
    p.add_argument(
        "--no-ablation",
        dest="ablation",
        action="store_false",
        help="leave out the ablation of the auto method's error terms",
    )


def _run_options(p) -> None:
    p.add_argument("--out", default="reports", help="output folder; writes OUT/<name>/")
    _settings_options(p)
    _study_options(p)
    p.add_argument(
        "--protocol",
        default="",
        choices=("", *PROTOCOLS),
        help="held-out protocol (default: by dataset kind)",
    )
    p.add_argument(
        "--model",
        default=DEFAULTS.model,
        help="calibrated model JSON: an ISO 9283 test dataset is also evaluated after "
        "calibration with it",
    )


def _settings(args):
    """RunSettings from the parsed options (those the command has)."""
    from calib_lib.workbook.settings import RunSettings

    names = {"seed": "seed", "search": "search", "cv": "cv", "threshold": "threshold_mm_s"}
    names |= {"protocol": "protocol", "model": "model"}
    names |= {"pose_counts": "pose_counts", "ablation": "ablation"}
    values = {field: getattr(args, opt) for opt, field in names.items() if hasattr(args, opt)}
    return RunSettings(**values)


def _run_pipeline(dataset, args) -> None:
    from calib_lib.workbook import metrics_file, pipeline
    from calib_lib.workbook.folder import RunFolder

    folder = RunFolder(pipeline.run(dataset, args.out, _settings(args), progress=True))
    print(f"report written to {folder.report}")
    print(_headline(metrics_file.read(folder.metrics)))


def _headline(metrics: dict) -> str:
    """The held-out mean 3D error of the nominal model and of the best calibrated one, or an
    ISO 9283 test's largest AP_p and RP_l per stage."""
    if "iso9283" in metrics:
        stages = {}
        for row in metrics["iso9283"]:
            ap, rp = stages.get(row["stage"], (0.0, 0.0))
            stages[row["stage"]] = (max(ap, row["AP_p"]), max(rp, row["RP_l"]))
        return "ISO 9283, largest over the poses: " + "; ".join(
            f"{stage} AP_p {ap:.4f} mm, RP_l {rp:.4f} mm" for stage, (ap, rp) in stages.items()
        )
    errors = {method: stats["mean3d_um"] for method, stats in metrics["holdout"].items()}
    nominal = errors.pop("nominal")
    best = min(errors, key=errors.get)
    return (
        f"held-out mean 3D error ({metrics['holdout_protocol']}): nominal {nominal:.1f} um, "
        f"best calibrated model {best} {errors[best]:.1f} um"
    )


def _run(args) -> None:
    _run_pipeline(args.dataset, args)


def _report(args) -> None:
    if args.robot:
        from calib_lib.workbook import pipeline

        out = pipeline.run_kinematics_report(args.robot, Path(args.out))
        print(f"report written to {out}")
        return
    from calib_lib.workbook.steps.inputs import default_dataset

    dataset = args.dataset or (_real_dataset() if args.real else default_dataset())
    _run_pipeline(dataset, args)


def _add_run(sub) -> None:
    p = sub.add_parser("run", help="the whole pipeline (notebooks 00-04) on one dataset")
    p.add_argument("dataset", help="dataset folder (timeseries or static)")
    _run_options(p)
    p.set_defaults(func=_run)


def _add_report(sub) -> None:
    p = sub.add_parser("report", help="calib run on the default, a given or the real dataset")
    which = p.add_mutually_exclusive_group()
    which.add_argument("--dataset", help="dataset folder (default: the paper scenario, seed 0)")
    which.add_argument(
        "--real",
        action="store_true",
        help="the real UR5 dataset of ../shared/datasets/ur5-jacobi2025",
    )
    which.add_argument("--robot", help="only the derivation notebook, for this robot")
    _run_options(p)
    p.set_defaults(func=_report)


def _fit(args) -> None:
    from calib_lib import io
    from calib_lib.calibrate import models
    from calib_lib.workbook.steps import inputs

    dataset = io.load_dataset(args.dataset)
    sources = [dataset.folder, *dataset.input_files]
    check_apart(args.out, sources)
    _check_file_output(Path(args.out), "a model file of calib fit", _is_model)
    if args.exports:
        check_apart(args.exports, sources, "--exports")
        check_apart(args.out, [args.exports], what="the --exports folder")
    samples = inputs.samples_of(dataset, _settings(args))
    samples = samples.subset(inputs.fitting_rows(samples))
    options = {}
    if args.method == "mlssvr":
        options = {"search": args.search, "cv": args.cv, "seed": args.seed}
    elif args.method in ("geometric", "hybrid"):
        options = {"robust": args.robust or False, "compliance": args.compliance}
        if args.method == "hybrid":
            options["seed"] = args.seed
    elif args.method == "auto":
        options = {"seed": args.seed}
    model = models.fit(args.method, samples, dataset.robot, **options)
    written = _write_exports(model, Path(args.exports)) if args.exports else []
    path = models.save(model, args.out)
    print(
        f"{args.method} model of {dataset.name} fitted to {len(samples)} static samples -> {path}"
    )
    geometric = getattr(model, "geometric", model)
    if args.method == "auto":
        print(f"auto chose: {model.terms.label()} (by grouped CV inside the samples)")
    if args.method in ("geometric", "hybrid", "auto"):
        fixed = [n for n, f in zip(geometric.names, geometric.free, strict=True) if not f]
        print(f"{int(geometric.free.sum())} parameters identified; fixed: {', '.join(fixed)}")
        if geometric.robust:
            print(f"{len(geometric.outliers)} outliers flagged: rows {geometric.outliers.tolist()}")
    if written:
        print("exports: " + ", ".join(str(f) for f in written))


def _write_exports(model, folder: Path) -> list[Path]:
    """The exports of a geometric or hybrid model, published as ``folder``; their paths."""
    from calib_lib.calibrate import exports

    with staged_folder(folder, EXPORTS_KIND, replace=True) as tmp:
        names = [path.name for path in exports.write_all(model, tmp).values()]
    return [folder / name for name in names]


def _add_fit(sub) -> None:
    p = sub.add_parser("fit", help="fit one calibration model to a dataset")
    p.add_argument("dataset", help="dataset folder; a recording is synchronised first")
    p.add_argument(
        "--method",
        choices=("nominal", "mlssvr", "geometric", "hybrid", "auto"),
        required=True,
        help="auto: the error terms (compliance, thermal growth, drift, joint-periodic "
        "errors, kernel residual) chosen by grouped CV inside the samples",
    )
    p.add_argument("--out", required=True, help="model JSON file to write")
    p.add_argument(
        "--robust",
        nargs="?",
        const="soft_l1",
        choices=("soft_l1", "huber"),
        help="geometric/hybrid: robust loss and outlier flagging (bare flag: soft_l1)",
    )
    p.add_argument(
        "--compliance",
        action="store_true",
        help="geometric/hybrid: also fit the gravity compliance of joints 2 and 3",
    )
    p.add_argument(
        "--exports",
        metavar="DIR",
        help="geometric/hybrid: write parameters.json, ur_deltas.json, calibration.conf "
        "and kinematics.yaml (ROS ur_description style) into DIR",
    )
    _settings_options(p)
    p.set_defaults(func=_fit)


def _predict(args) -> None:
    from calib_lib import io
    from calib_lib.calibrate import models

    check_apart(args.out, [args.model, args.joints])
    _check_file_output(Path(args.out), "a positions CSV of calib predict", _is_positions)
    model = models.load(args.model)
    q = io.read_joint_angles(args.joints, args.angle_unit, model.robot.n_joints)
    conditions = io.read_joint_conditions(args.joints)  # temperature_c, time: for a model's terms
    path = io.write_positions(args.out, models.predict_at(model, q, **conditions), "mm")
    print(f"{len(q)} positions (mm, {model.method} model frame) -> {path}")


def _check_file_output(path: Path, kind: str, is_earlier) -> None:
    """UsageError when the file ``path`` exists and is not an earlier output of this kind."""
    if path.is_file() and not is_earlier(path):
        raise UsageError(
            f"--out {path}: exists and is not {kind}; it is not replaced: "
            "move it away or choose another name"
        )


def _is_model(path: Path) -> bool:
    from calib_lib.calibrate import models

    try:
        models.load(path)
    except DatasetError:
        return False
    return True


def _is_compensated_program(path: Path) -> bool:
    return path.with_name(path.name + ".changes.csv").is_file()


def _is_compensated_targets(path: Path) -> bool:
    with open(path, "rb") as lines:
        return lines.readline(64).startswith(b"q1,q2,q3,q4,q5,q6,")


def _is_positions(path: Path) -> bool:
    with open(path, "rb") as lines:
        return lines.readline(64).rstrip(b"\r\n") == b"x,y,z"


def _add_predict(sub) -> None:
    p = sub.add_parser("predict", help="tool positions of a fitted model for joint angles")
    p.add_argument("model", help="model JSON of calib fit")
    p.add_argument(
        "--joints",
        required=True,
        help="CSV with columns q1..q6 (optional: time in s, temperature_c in deg C, used by a "
        "model with the drift or temperature term)",
    )
    p.add_argument("--angle-unit", choices=("rad", "deg"), default="rad")
    p.add_argument("--out", required=True, help="CSV to write: x,y,z in mm, one row per input")
    p.set_defaults(func=_predict)


def _compensate(args) -> None:
    from collections import Counter

    from calib_lib.calibrate import compensation_files, models

    inputs = [args.model, args.targets or args.program, *filter(None, [args.seed_joints])]
    check_apart(args.out, inputs)
    if args.program:
        earlier = "a program written by calib compensate (with its .changes.csv)"
        _check_file_output(Path(args.out), earlier, _is_compensated_program)
    else:
        _check_file_output(Path(args.out), "a CSV of calib compensate", _is_compensated_targets)
    model = models.load(args.model)
    if args.program:
        if args.frame != "base":
            raise UsageError("--frame tracker: a URScript program's poses are in the base frame")
        seed = (
            None
            if args.seed_joints is None
            else compensation_files.read_seed(args.seed_joints, None)
        )
        text = compensation_files.read_program(args.program)
        new, table = compensation_files.compensate_program(model, text, args.program, seed)
        out, side = compensation_files.write_program(args.out, new, table)
        counts = Counter(table["status"])
        print(
            f"{counts['compensated']} pose literals compensated, {counts['left as written']} "
            f"targets left as written (reasons in {side}) -> {out}"
        )
        return
    targets, result = compensation_files.compensate_file(
        model, args.targets, args.frame, args.seed_joints
    )
    path = compensation_files.write_targets(args.out, result, targets)
    counts = ", ".join(f"{n} {status}" for status, n in Counter(result.status).items())
    print(f"{len(targets)} targets: {counts} -> {path}")


def _add_compensate(sub) -> None:
    p = sub.add_parser("compensate", help="correct targets or a URScript program with a model")
    p.add_argument("model", help="model JSON of calib fit (geometric, hybrid or nominal)")
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--targets", help="CSV x,y,z (mm) and optional rx,ry,rz (rad)")
    what.add_argument("--program", help="URScript program whose pose literals to compensate")
    p.add_argument("--out", required=True, help="CSV or program to write")
    p.add_argument("--frame", choices=("base", "tracker"), default="base", help="targets' frame")
    p.add_argument(
        "--seed-joints", help="CSV q1..q6 (rad): IK branch seed, one row or one per target"
    )
    p.set_defaults(func=_compensate)


def _sync(args) -> None:
    from calib_lib import io, sync

    dataset = io.load_dataset(args.dataset)
    check_apart(args.out, [dataset.folder, *dataset.input_files])
    if dataset.kind != "timeseries":
        raise DatasetError(
            dataset.folder / "dataset.yaml",
            "calib sync needs a timeseries "
            f"dataset (joints and tracker streams); this one is {dataset.kind}",
        )
    settings = sync.SyncSettings(
        speed_threshold_mm_s=args.threshold,
        min_static=args.min_static,
        estimate_drift=not args.no_drift,
        average_dwells=args.average_dwells,
    )
    for stream in (dataset.joints, dataset.tracker):
        for note in stream.notes:
            print(f"{stream.path.name}: {note}")
    result = sync.synchronize(dataset.joints, dataset.tracker, dataset.robot, settings)
    out = sync.save(result, dataset, Path(args.out) / dataset.name)
    c = result.counts
    print(
        f"offset {result.clock.offset_s:.4f} s, drift {result.clock.drift_ppm:.2f} ppm, "
        f"peak ratio {result.clock.peak_ratio:.2f}; {c['matched']} of {c['tracker_read']} "
        f"tracker samples matched ({c['dropped']} dropped), {c['static']} static in "
        f"{result.groups} groups -> {out}"
    )


def _add_sync(sub) -> None:
    p = sub.add_parser("sync", help="synchronise a recording and extract its static points")
    p.add_argument("dataset", help="timeseries dataset folder")
    p.add_argument("--out", required=True, help="output folder; writes OUT/<name>/")
    p.add_argument(
        "--threshold", type=float, default=DEFAULTS.threshold_mm_s, help="static speed (mm/s)"
    )
    p.add_argument("--min-static", type=int, default=0, help="fewer static points is an error")
    p.add_argument("--no-drift", action="store_true", help="fit the clock offset only")
    p.add_argument("--average-dwells", action="store_true", help="one mean sample per dwell")
    p.set_defaults(func=_sync)


def _simulate(args) -> None:
    from calib_lib import simulate
    from calib_lib.io.truth import truth_path

    overrides = {
        "waypoints": args.waypoints,
        "duration": args.duration,
        "dwell": args.dwell,
        "offset_s": args.offset,
        "drift_ppm": args.drift_ppm,
        "dropout": args.dropout,
        "outliers": args.outliers,
        "noise": args.noise,
        "tracker_frame": args.tracker_frame,
        "geometry": args.geometry,
        "compliance": args.compliance,
        "thermal": args.thermal,
        "repeatability": None if args.repeatability_um is None else args.repeatability_um * 1e-6,
        "stop": args.stop,
        "probe": args.probe,
        "probe_sigma_rot": None
        if args.probe_sigma_deg is None
        else math.radians(args.probe_sigma_deg),
    }
    rec = simulate.simulate(args.scenario, args.seed, name=args.name, **overrides)
    if rec.config.program == "iso9283":
        _iso9283_simulate(rec, args)
        return
    try:
        folder = simulate.write_recording(
            rec,
            Path(args.out),
            args.joints_format,
            args.tracker_format,
            angle_unit=args.angle_unit,
            length_unit=args.length_unit,
            overwrite=args.overwrite,
        )
    except FileExistsError as err:
        raise UsageError(str(err)) from None
    print(
        f"{len(rec.joint_t)} joint and {len(rec.tracker_t)} tracker samples, "
        f"{rec.static_count()} static, {len(rec.program.waypoints)} waypoints -> {folder} "
        f"(truth: {truth_path(folder)})"
    )


def _add_simulate(sub) -> None:
    # choices spelled out so that building the parser does not import the simulator
    p = sub.add_parser("simulate", help="simulate a robot + laser-tracker recording")
    p.add_argument("--scenario", default="paper", choices=["paper", "quick", "factory", "iso9283"])
    p.add_argument("--seed", type=int, default=0, help="seed of every random draw")
    p.add_argument("--out", required=True, help="writes OUT/<name>/ and OUT/<name>.truth.yaml")
    p.add_argument("--name", help="dataset name (default sim-<scenario>-seed<seed>)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing dataset")
    p.add_argument("--waypoints", type=int, help="number of waypoints")
    p.add_argument("--duration", type=float, help="program and tracker recording length (s)")
    p.add_argument("--dwell", type=float, help="stop at each waypoint (s)")
    p.add_argument("--offset", type=float, help="tracker clock offset (s; default from seed)")
    p.add_argument("--drift-ppm", type=float, help="tracker clock drift (ppm)")
    p.add_argument("--joints-format", default="csv", choices=["csv", "rtde", "rosbag1", "rosbag2"])
    p.add_argument("--tracker-format", default="csv", choices=["csv", "sa"])
    p.add_argument("--angle-unit", default="rad", choices=["rad", "deg"], help="csv joints")
    p.add_argument("--length-unit", default="mm", choices=["mm", "m"], help="tracker file")
    p.add_argument("--dropout", type=float, help="fraction of tracker samples lost in bursts")
    p.add_argument("--outliers", type=float, help="fraction of gross tracker outliers")
    p.add_argument("--noise", choices=["typical", "mpe"], help="AT960 noise model")
    p.add_argument("--tracker-frame", choices=["aligned", "arbitrary"])
    p.add_argument("--geometry", choices=["paper", "random", "factory", "nominal"])
    p.add_argument(
        "--compliance",
        type=float,
        nargs="?",
        const=2e5,
        help="joint stiffness (N m/rad) of the gravity compliance (bare flag: 2e5)",
    )
    p.add_argument("--thermal", type=float, help="final warming of the links (K)")
    p.add_argument("--repeatability-um", type=float, help="1-sigma per axis per visit (um)")
    p.add_argument("--stop", type=float, help="a robot stop (s) in the middle of the program")
    p.add_argument(
        "--probe",
        choices=["reflector", "6dof"],
        help="6dof: a 6-DoF probe, the tracker file also carries its orientation qw,qx,qy,qz",
    )
    p.add_argument("--probe-sigma-deg", type=float, help="6-DoF probe orientation noise (deg)")
    p.set_defaults(func=_simulate)


def _batch(args) -> None:
    from calib_lib.workbook import batch

    result = batch.run_batch(
        args.datasets,
        args.out,
        glob=args.glob,
        workers=args.workers,
        scheduler=args.scheduler,
        force=args.force,
        progress=not args.no_progress,
        settings=_settings(args),
    )
    for r in result.failed:
        print(f"failed: {r['dataset']}: {r['error']}", file=sys.stderr)
    c = result.counts
    print(
        f"{len(result.rows)} dataset(s): {c['ok']} ok, {c['skipped']} skipped (up to date), "
        f"{c['failed']} failed in {result.elapsed_s:.0f} s -> {result.summary_html}"
    )
    if result.exit_status:
        raise SystemExit(result.exit_status)  # 1: some dataset failed


def _add_batch(sub) -> None:
    p = sub.add_parser("batch", help="calib run on many datasets, with a summary")
    p.add_argument("datasets", nargs="*", metavar="DATASET", help="dataset folders")
    p.add_argument(
        "--glob",
        action="append",
        default=[],
        metavar="PATTERN",
        help="also the dataset folders matching a quoted pattern, e.g. 'data/raw/*' (repeatable)",
    )
    p.add_argument("--workers", type=int, help="datasets at a time (default: number of cores)")
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on Dask: 'local' (a LocalCluster of --workers processes) or the address "
        "of a running scheduler, tcp://host:8786 (needs pip install calib_lib[dask])",
    )
    p.add_argument("--force", action="store_true", help="run up-to-date datasets again")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    _run_options(p)
    p.set_defaults(func=_batch)


def _simulate_fleet(args) -> None:
    from calib_lib.simulate.fleet import simulate_fleet

    try:
        folders = simulate_fleet(args.n, args.seed, args.out, args.scenario, args.overwrite)
    except FileExistsError as err:
        raise UsageError(str(err)) from None
    print(f"{len(folders)} simulated robots ({args.scenario}) -> {Path(args.out)}:")
    for folder in folders:
        print(f"  {folder.name}")


def _add_simulate_fleet(sub) -> None:
    p = sub.add_parser("simulate-fleet", help="simulate K varied robots, for trying calib batch")
    p.add_argument("--n", type=int, required=True, help="number of robots K")
    p.add_argument("--seed", type=int, default=0, help="seed of the fleet")
    p.add_argument("--out", required=True, help="writes OUT/fleet-<seed>-<k>/ and truth files")
    p.add_argument("--scenario", default="quick", choices=["quick", "paper"])
    p.add_argument("--overwrite", action="store_true", help="replace existing datasets")
    p.set_defaults(func=_simulate_fleet)


def _plan(args) -> None:
    from calib_lib.robot.robots import BUILTIN

    out = Path(args.out)
    if args.robot.lower() not in BUILTIN:
        check_apart(out, [args.robot])
    with staged_folder(out, PLAN_KIND, replace=True) as tmp:
        chosen, candidates = _write_plan(args, tmp)
    print(
        f"{args.n} of {candidates} {args.orientation} poses, {chosen.rank} identifiable "
        f"parameters, O1 {chosen.observability['O1']:.4g} -> {out}/program.csv, program.script"
    )


def _write_plan(args, folder: Path):
    """The plan's program.csv, program.script and plan.json into folder; returns the plan
    and the number of candidates it chose from (those the tracker sees)."""
    import json

    import numpy as np

    from calib_lib.calibrate import planning
    from calib_lib.files import write_text
    from calib_lib.robot.robots import load_robot

    robot = load_robot(args.robot)
    if args.tool is not None:
        robot = robot.with_tool(args.tool)
    sight = _iso9283_sight(args)
    candidates = planning.candidate_poses(
        robot,
        args.candidates,
        args.seed,
        args.orientation,
        max_tilt=np.radians(args.max_tilt_deg),
        aim=None if sight is None else sight.tracker,
    )
    sight_summary = None
    if sight is not None:
        from calib_lib.calibrate import line_of_sight

        candidates, check = line_of_sight.keep_visible(robot, candidates, sight)
        sight_summary = check.summary(sight)
        if len(candidates) < args.n:
            raise UsageError(
                f"{check.describe(sight)}: {len(candidates)} visible candidates, fewer than "
                f"--n {args.n}; use --orientation general, a wider --acceptance-deg or "
                "more --candidates"
            )
    chosen = planning.plan(robot, candidates, args.n, compliance=args.compliance)
    if sight is not None:
        print(check.describe(sight))
    write_text(folder / "program.csv", planning.joint_csv(chosen.q))
    write_text(folder / "program.script", planning.urscript(robot, chosen.q, style=args.style))
    summary = {
        "robot": robot.name,
        "tool_m": list(robot.tool),
        "poses": args.n,
        "candidates": args.candidates,
        "orientation": args.orientation,
        "rank": chosen.rank,
        "identifiable_parameters": list(chosen.parameters),
        "observability": chosen.observability,
        "line_of_sight": sight_summary,
    }
    write_text(folder / "plan.json", json.dumps(summary, indent=1) + "\n")
    return chosen, len(candidates)


def _add_plan(sub) -> None:
    p = sub.add_parser("plan", help="choose calibration poses that make the model identifiable")
    p.add_argument("--robot", default="ur5", help="built-in robot name or robot YAML")
    p.add_argument("--tool", type=float, nargs=3, metavar=("X", "Y", "Z"), help="tool point (m)")
    p.add_argument("--n", type=int, default=38, help="number of poses to choose")
    p.add_argument("--candidates", type=int, default=1000, help="random candidate poses")
    p.add_argument("--orientation", choices=("general", "tool-down"), default="general")
    p.add_argument("--max-tilt-deg", type=float, default=45.0, help="general: tilt from down")
    p.add_argument("--compliance", action="store_true", help="also plan for c2, c3")
    p.add_argument("--style", choices=("movel", "movej"), default="movel", help="URScript moves")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True, help="folder for program.csv, program.script, plan.json")
    _iso9283_sight_options(p)
    p.set_defaults(func=_plan)


def _iso9283_sight_options(p) -> None:
    """The line-of-sight options of calib plan and calib iso9283 plan (their defaults are
    LineOfSight's; not imported here, so that building the parser stays cheap)."""
    p.add_argument(
        "--tracker-position",
        type=float,
        nargs=3,
        metavar=("X", "Y", "Z"),
        help="tracker head in the robot base frame (m): reject poses it cannot see",
    )
    p.add_argument(
        "--acceptance-deg",
        type=float,
        help="reflector acceptance half-angle (deg; default 30, for a 1.5 in SMR; 180 for "
        "a 360-degree reflector)",
    )
    p.add_argument("--tracker-range-m", type=float, help="tracker range (m; default 40)")


def _iso9283_sight(args):
    """The LineOfSight of the options, or None without --tracker-position."""
    if args.tracker_position is None:
        return None
    from calib_lib.calibrate.line_of_sight import LineOfSight

    given = {"acceptance_deg": args.acceptance_deg, "range_m": args.tracker_range_m}
    return LineOfSight(
        tuple(args.tracker_position), **{k: v for k, v in given.items() if v is not None}
    )


def _iso9283_simulate(rec, args) -> None:
    """calib simulate --scenario iso9283: the test as a static dataset with pose/cycle."""
    from calib_lib.io.truth import truth_path
    from calib_lib.simulate.iso9283 import visits, write_iso_test

    try:
        folder = write_iso_test(rec, Path(args.out), overwrite=args.overwrite)
    except FileExistsError as err:
        raise UsageError(str(err)) from None
    print(
        f"ISO 9283 test: {len(visits(rec)['pose'])} visits of P1-P5, repeatability "
        f"{rec.config.repeatability * 1e6:g} um (1 sigma per axis) -> {folder} "
        f"(truth: {truth_path(folder)})"
    )


def _iso9283_plan(args) -> None:
    import json

    from calib_lib.calibrate import iso9283_plan
    from calib_lib.files import write_text
    from calib_lib.robot.iso9283_cube import IsoCube
    from calib_lib.robot.robots import load_robot

    robot = load_robot(args.robot)
    if args.tool is not None:
        robot = robot.with_tool(args.tool)
    cube = None
    if args.cube is not None:
        try:
            cube = IsoCube(tuple(args.cube[:3]), args.cube[3])
        except ValueError as err:
            raise UsageError(f"--cube: {err}") from None
    if not 2 <= args.cycles <= 1000:
        raise UsageError(f"--cycles {args.cycles}: give 2 to 1000 (ISO 9283: 30)")
    if not args.dwell > 0:
        raise UsageError(f"--dwell {args.dwell:g}: give a positive dwell (s)")
    try:
        plan = iso9283_plan.plan_test(robot, cube=cube, sight=_iso9283_sight(args))
    except ValueError as err:
        raise UsageError(str(err)) from None
    out = Path(args.out)
    script = iso9283_plan.urscript(robot, plan, args.cycles, dwell_s=args.dwell)
    write_text(out / "program.script", script)
    write_text(out / "commanded.csv", iso9283_plan.commanded_csv(robot, plan, args.cycles))
    summary = {"robot": robot.name, "tool_m": list(robot.tool), **plan.summary()}
    summary["cycles"] = args.cycles
    write_text(out / "plan.json", json.dumps(summary, indent=1) + "\n")
    sight = "" if plan.sight is None else f"; {plan.sight_check.describe(plan.sight)}"
    print(
        f"ISO 9283 test: cube side {plan.cube.side * 1e3:.1f} mm at "
        f"{', '.join(f'{v:.3f}' for v in plan.cube.centre)} m, P1-P5 on IK branch "
        f"{plan.branch}, {args.cycles} cycles{sight} -> {out}/program.script, commanded.csv, "
        "plan.json"
    )


def _iso9283_evaluate(args) -> None:
    from calib_lib import io
    from calib_lib.workbook.folder import RunFolder
    from calib_lib.workbook.steps import iso9283

    dataset = io.load_dataset(args.dataset)
    check_apart(args.out, [dataset.folder, *dataset.input_files, *filter(None, [args.model])])
    step = iso9283(dataset, RunFolder(Path(args.out)), args.model or "")
    for stage in step.result.commanded:
        part = step.result.stage(stage)
        print(
            f"{stage}: AP_p {part['AP_p'].min():.4f}-{part['AP_p'].max():.4f} mm, "
            f"RP_l {part['RP_l'].min():.4f}-{part['RP_l'].max():.4f} mm over {len(part)} poses"
        )
    print(f"-> {args.out}/iso9283.csv, iso9283.md, iso9283.png")


def _add_iso9283(sub) -> None:
    p = sub.add_parser("iso9283", help="ISO 9283 pose accuracy and repeatability test")
    steps = p.add_subparsers(dest="iso9283_command", metavar="STEP", required=True)
    plan = steps.add_parser("plan", help="test cube, P1-P5, URScript program of 30 cycles")
    plan.add_argument("--robot", default="ur5", help="built-in robot name or robot YAML")
    plan.add_argument("--tool", type=float, nargs=3, metavar=("X", "Y", "Z"), help="tool (m)")
    plan.add_argument(
        "--cube",
        type=float,
        nargs=4,
        metavar=("X", "Y", "Z", "SIDE"),
        help="test cube centre and side (m, base frame; default: the largest that works)",
    )
    plan.add_argument("--cycles", type=int, default=30, help="cycles (ISO 9283: 30)")
    plan.add_argument("--dwell", type=float, default=3.0, help="measuring dwell per visit (s)")
    plan.add_argument("--out", required=True, help="folder for program.script, commanded.csv")
    _iso9283_sight_options(plan)
    plan.set_defaults(func=_iso9283_plan)
    evaluate = steps.add_parser("evaluate", help="AP and RP per pose, before and after")
    evaluate.add_argument("dataset", help="static dataset with pose and cycle columns")
    evaluate.add_argument("--model", help="calibrated model JSON of calib fit (for 'after')")
    evaluate.add_argument("--out", required=True, help="folder for iso9283.csv, .md, .png")
    evaluate.set_defaults(func=_iso9283_evaluate)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="calib",
        description="Calibrate robot forward kinematics from laser-tracker measurements.",
    )
    parser.add_argument("--version", action="version", version=f"calib {__version__}")
    parser.add_argument("--debug", action="store_true", help="show full tracebacks on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for add in (
        _add_run,
        _add_report,
        _add_fit,
        _add_predict,
        _add_compensate,
        _add_sync,
        _add_simulate,
        _add_plan,
        _add_batch,
        _add_simulate_fleet,
        _add_iso9283,
    ):
        add(sub)
    return parser


def _check_args(args) -> None:
    """UsageError for option values that no dataset can satisfy."""
    if getattr(args, "workers", None) is not None and args.workers < 1:
        raise UsageError(f"--workers {args.workers}: give at least 1")
    if args.command == "batch" and not args.datasets and not args.glob:
        raise UsageError("no datasets: give dataset folders or --glob PATTERN")
    if args.command == "simulate-fleet" and args.n < 1:
        raise UsageError(f"--n {args.n}: simulate at least 1 robot")
    if args.command == "plan" and not 1 <= args.n <= args.candidates:
        raise UsageError(f"--n {args.n}: choose between 1 and --candidates ({args.candidates})")
    if args.command == "simulate" and args.name is not None and name_problem(args.name):
        raise UsageError(f"--name {args.name!r}: {name_problem(args.name)}")
    if args.command == "fit" and args.exports and args.method not in ("geometric", "hybrid"):
        raise UsageError("--exports: only geometric and hybrid models have parameters")


def _one_line(err: BaseException) -> str:
    """The exception's message on one line; a failed notebook cell's own error only."""
    if hasattr(err, "ename") and hasattr(err, "evalue"):  # papermill's PapermillExecutionError
        return f"in a notebook cell: {err.ename}: {' '.join(str(err.evalue).split())}"
    return " ".join(str(err).split())


def _refused_write(err: BaseException) -> str:
    """``<output path>: <what>`` when the system refused to write an output, else ""."""
    if isinstance(err, OSError):
        number, what, path = err.errno, err.strerror or _one_line(err), err.filename
        if number is None and not path:  # raised by calib_lib.files with its own message
            return _one_line(err)
    else:  # an OSError in a notebook cell: papermill's ename and evalue
        found = re.match(r"\[Errno (\d+)\] ([^:]+)(?:: '(.*)')?", str(getattr(err, "evalue", "")))
        if getattr(err, "ename", None) is None or found is None:
            return ""
        number, what, path = int(found[1]), found[2], found[3]
        if number not in OUTPUT_ERRNOS:
            return ""
    return f"{published_path(path)}: {what}" if path else what


def _interrupted(err: BaseException) -> bool:
    """Ctrl-C, in this process or in a notebook's kernel."""
    return isinstance(err, KeyboardInterrupt) or getattr(err, "ename", "") == "KeyboardInterrupt"


def main(argv: list[str] | None = None) -> int:
    """Run one ``calib`` command; returns the exit status (0, 2 bad input, 130 Ctrl-C, 1 defect)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        _check_args(args)
        args.func(args)
    except (DatasetError, UsageError) as err:
        if args.debug:
            traceback.print_exc()
        print(f"error: {_one_line(err)}", file=sys.stderr)
        return 2
    except BaseException as err:
        if isinstance(err, SystemExit):
            raise
        if args.debug:
            traceback.print_exc()
        if _interrupted(err):
            import logging

            # the interrupted kernel's pending tasks, reported at exit, are not news
            logging.getLogger("asyncio").setLevel(logging.CRITICAL)
            print(INTERRUPTED, file=sys.stderr)
            return 130
        refused = _refused_write(err)
        if refused:  # a path of the user's that the system refuses (full, read-only, too long)
            print(f"error: {refused}", file=sys.stderr)
            return 2
        hint = "" if args.debug else "; run with --debug for the traceback"
        print(f"{INTERNAL_ERROR}: {type(err).__name__}: {_one_line(err)}{hint}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
