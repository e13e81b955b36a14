"""calib fit, predict and compensate: a calibration model, its positions, its corrections.

A file output replaces only an earlier output of its own kind
(``files.check_file_output``); ``calib fit`` is ``workbook.fitting.fit_dataset``.
"""

from __future__ import annotations

from pathlib import Path

from calib_lib.errors import UsageError
from calib_lib.files import check_apart, check_file_output
from calib_lib.workbook.cli.options import add_settings, settings_of


def _fit(args) -> None:
    from calib_lib.workbook.fitting import fit_dataset

    fitted = fit_dataset(
        args.dataset,
        args.out,
        args.method,
        settings_of(args),
        robust=args.robust,
        compliance=args.compliance,
        exports_dir=args.exports,
    )
    print(*fitted.summary_lines(), sep="\n")


def add_fit(sub) -> None:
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
    add_settings(p, "fit")
    p.set_defaults(func=_fit)


def _predict(args) -> None:
    from calib_lib import io
    from calib_lib.calibrate import models

    check_apart(args.out, [args.model, args.joints])
    check_file_output(args.out, "a positions CSV of calib predict", _is_positions)
    model = models.load(args.model)
    q = io.read_joint_angles(args.joints, args.angle_unit, model.robot.n_joints)
    conditions = io.read_joint_conditions(args.joints)  # temperature_c, time: for a model's terms
    path = io.write_positions(args.out, models.predict_at(model, q, **conditions), "mm")
    print(f"{len(q)} positions (mm, {model.method} model frame) -> {path}")


def _is_compensated_program(path: Path) -> bool:
    return path.with_name(path.name + ".changes.csv").is_file()


def _is_compensated_targets(path: Path) -> bool:
    with open(path, "rb") as lines:
        return lines.readline(64).startswith(b"q1,q2,q3,q4,q5,q6,")


def _is_positions(path: Path) -> bool:
    with open(path, "rb") as lines:
        return lines.readline(64).rstrip(b"\r\n") == b"x,y,z"


def add_predict(sub) -> None:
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
        check_file_output(args.out, earlier, _is_compensated_program)
    else:
        check_file_output(args.out, "a CSV of calib compensate", _is_compensated_targets)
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


def add_compensate(sub) -> None:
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
