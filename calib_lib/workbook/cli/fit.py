"""calib fit, register, predict and compensate: a calibration model, its re-registration to
a later tracker session, its positions, its corrections.

``calib fit`` is ``workbook.fitting.fit_dataset``, ``calib register``
``workbook.registering.register_dataset``; predict and compensate are
``workbook.model_files``'s.
"""

from __future__ import annotations

import sys

from calib_lib.workbook.cli.options import add_settings, settings_of, the_out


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
    for line in fitted.warnings():
        print(line, file=sys.stderr)


def _fit_outputs(args) -> list:
    return [args.out, *filter(None, [args.exports])]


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
        help="geometric/hybrid: write parameters.json, ur_deltas.json, kinematics.yaml "
        "(ROS ur_description style) and, for a UR-type arm, calibration.conf into DIR",
    )
    add_settings(p, "fit")
    p.set_defaults(func=_fit, outputs=_fit_outputs)


def _register(args) -> None:
    from calib_lib.workbook.registering import register_dataset

    registered = register_dataset(args.model, args.dataset, args.out, settings_of(args))
    print(*registered.summary_lines(), sep="\n")
    for line in registered.report.warnings():
        print(line, file=sys.stderr)


def add_register(sub) -> None:
    p = sub.add_parser(
        "register",
        help="re-register a fitted model to a later session's tracker frame",
        description="Fit only the robot-base to tracker transform of MODEL to the static "
        "poses of DATASET (at least 4, spread in space), measured after the tracker was set "
        "up again; every other parameter and error term is kept.",
    )
    p.add_argument("model", help="model JSON of calib fit (or of calib register)")
    p.add_argument(
        "dataset",
        help="dataset folder of the new session; a recording is "
        "synchronised first; with a split column, its train rows",
    )
    p.add_argument("--out", required=True, help="model JSON file to write")
    add_settings(p, "sync")
    p.set_defaults(func=_register, outputs=the_out)


def _predict(args) -> None:
    from calib_lib.workbook.model_files import predict_file

    print(predict_file(args.model, args.joints, args.angle_unit, args.out).summary_line())


def add_predict(sub) -> None:
    p = sub.add_parser("predict", help="tool positions of a fitted model for joint angles")
    p.add_argument("model", help="model JSON of calib fit")
    p.add_argument(
        "--joints",
        required=True,
        help="CSV with columns q1..qn, the robot's joints (optional: time in s, "
        "temperature_c in deg C, used by a model with the drift or temperature term)",
    )
    p.add_argument("--angle-unit", choices=("rad", "deg"), default="rad")
    p.add_argument("--out", required=True, help="CSV to write: x,y,z in mm, one row per input")
    p.set_defaults(func=_predict, outputs=the_out)


def _compensate(args) -> None:
    from calib_lib.workbook import model_files

    if args.program:
        written = model_files.compensate_program(
            args.model, args.program, args.frame, args.seed_joints, args.out
        )
    else:
        written = model_files.compensate_targets(
            args.model, args.targets, args.frame, args.seed_joints, args.out
        )
    print(written.summary_line())


def _compensate_outputs(args) -> list:
    """The output and, for a program, its side table."""
    from calib_lib.calibrate.compensation_files import changes_path

    return [args.out, changes_path(args.out)] if args.program else [args.out]


def add_compensate(sub) -> None:
    p = sub.add_parser("compensate", help="correct targets or a URScript program with a model")
    p.add_argument("model", help="model JSON of calib fit (geometric, hybrid or nominal)")
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--targets", help="CSV x,y,z (mm) and optional rx,ry,rz (rad)")
    what.add_argument("--program", help="URScript program whose pose literals to compensate")
    p.add_argument("--out", required=True, help="CSV or program to write")
    p.add_argument("--frame", choices=("base", "tracker"), default="base", help="targets' frame")
    p.add_argument(
        "--seed-joints", help="CSV q1..qn (rad): IK branch seed, one row or one per target"
    )
    p.set_defaults(func=_compensate, outputs=_compensate_outputs)
