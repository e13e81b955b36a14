"""calib plan and calib iso9283 (plan, evaluate): measurement plans and the ISO 9283 test."""

from __future__ import annotations

import sys

from calib_lib.errors import UsageError
from calib_lib.values import SEED, Number
from calib_lib.workbook.cli.options import the_out

TOOL_M = Number("metres", -2, 2)  # each coordinate, as in a robot YAML (robots.MAX_TOOL_M)
TRACKER_M = Number("metres", -100, 100)  # a tracker sees 100 m at most (io.validate.MAX_POSITION_M)
CUBE_M = Number("metres", -5, 5)  # centre and side: within the 5 m of a robot's links


def _sight(args):
    from calib_lib.workbook.plans import sight_of

    return sight_of(args.tracker_position, args.acceptance_deg, args.tracker_range_m)


def _plan(args) -> None:
    from calib_lib.workbook.plans import write_plan, write_register_plan

    if args.register is not None:
        if args.model is None:
            raise UsageError("--register: name the model to re-register with --model")
        written = write_register_plan(
            args.out, model_file=args.model, n=args.register, seed=args.seed
        )
        print(written.summary_line())
        return
    if args.model is not None:
        raise UsageError("--model: only with --register N (reference poses of a model)")
    written = write_plan(
        args.out,
        robot=args.robot,
        tool=args.tool,
        n=args.n,
        candidates=args.candidates,
        seed=args.seed,
        orientation=args.orientation,
        max_tilt_deg=args.max_tilt_deg,
        compliance=args.compliance,
        style=args.style,
        sight=_sight(args),
        region=args.region,
    )
    print(written.summary_line())


def _iso9283_plan(args) -> None:
    from calib_lib.workbook.plans import write_iso9283_plan

    written = write_iso9283_plan(
        args.out,
        robot=args.robot,
        tool=args.tool,
        cube=args.cube,
        cycles=args.cycles,
        dwell_s=args.dwell,
        sight=_sight(args),
        region=args.region,
    )
    print(written.summary_line())


def _iso9283_evaluate(args) -> None:
    from calib_lib.workbook.steps.iso9283 import evaluate_into

    step = evaluate_into(args.dataset, args.out, args.model)
    for stage in step.result.commanded:
        part = step.result.stage(stage)
        print(
            f"{stage}: AP_p {part['AP_p'].min():.4f}-{part['AP_p'].max():.4f} mm, "
            f"RP_l {part['RP_l'].min():.4f}-{part['RP_l'].max():.4f} mm over {len(part)} poses"
        )
    from calib_lib.evaluate.iso9283 import verdict

    print(verdict(step.result.table))
    for note in step.result.notes():
        print(f"note: {note}")
    for warning in step.warnings():
        print(f"warning: {warning}", file=sys.stderr)
    print(f"-> {args.out}/iso9283.csv, iso9283.md, iso9283.png")


def _robot_options(p) -> None:
    p.add_argument("--robot", default="ur5", help="built-in robot name or robot YAML")
    p.add_argument("--tool", type=TOOL_M, nargs=3, metavar=("X", "Y", "Z"), help="tool point (m)")
    p.add_argument(
        "--region",
        help="where the tool point goes, robot base frame: cylinder:r0,r1,z0,z1[,azimuth_deg,"
        "half_width_deg] or box:x0,x1,y0,y1,z0,z1 (m; default: the robot's measurement region)",
    )


def _sight_options(p) -> None:
    """The line-of-sight options of calib plan and calib iso9283 plan (their defaults are
    LineOfSight's; not imported here, so that building the parser stays cheap)."""
    p.add_argument(
        "--tracker-position",
        type=TRACKER_M,
        nargs=3,
        metavar=("X", "Y", "Z"),
        help="tracker head in the robot base frame (m): reject poses it cannot see",
    )
    p.add_argument(
        "--acceptance-deg",
        type=Number("degrees", 0, 180, above=True),
        help="reflector acceptance half-angle (deg; default 30, for a 1.5 in SMR; 180 for "
        "a 360-degree reflector)",
    )
    p.add_argument(
        "--tracker-range-m",
        type=Number("metres", 0, 1000, above=True),
        help="tracker range (m; default 40)",
    )


def add_plan(sub) -> None:
    p = sub.add_parser("plan", help="choose calibration poses that make the model identifiable")
    _robot_options(p)
    p.add_argument(
        "--n",
        type=Number(low=1, high=10**4, whole=True),
        default=38,
        help="number of poses to choose",
    )
    p.add_argument(
        "--candidates",
        type=Number(low=1, high=10**6, whole=True),
        default=1000,
        help="random candidate poses",
    )
    p.add_argument("--orientation", choices=("general", "tool-down"), default="general")
    p.add_argument(
        "--max-tilt-deg",
        type=Number("degrees", 0, 180),
        default=45.0,
        help="general: tilt from down",
    )
    p.add_argument("--compliance", action="store_true", help="also plan for c2, c3")
    p.add_argument(
        "--register",
        type=Number(low=4, high=1000, whole=True),
        metavar="N",
        help="instead: N well-spread reference poses for calib register, inside the measured "
        "joint ranges of --model (robot and tool from the model)",
    )
    p.add_argument("--model", help="with --register: the model JSON of calib fit")
    p.add_argument("--style", choices=("movel", "movej"), default="movel", help="URScript moves")
    p.add_argument("--seed", type=SEED, default=0)
    p.add_argument("--out", required=True, help="folder for program.csv, program.script, plan.json")
    _sight_options(p)
    p.set_defaults(func=_plan, outputs=the_out)


def add_iso9283(sub) -> None:
    p = sub.add_parser("iso9283", help="ISO 9283 pose accuracy and repeatability test")
    steps = p.add_subparsers(dest="iso9283_command", metavar="STEP", required=True)
    plan = steps.add_parser("plan", help="test cube, P1-P5, URScript program of 30 cycles")
    _robot_options(plan)
    plan.add_argument(
        "--cube",
        type=CUBE_M,
        nargs=4,
        metavar=("X", "Y", "Z", "SIDE"),
        help="test cube centre and side (m, base frame; default: the largest that works)",
    )
    plan.add_argument(
        "--cycles",
        type=Number(low=2, high=1000, whole=True),
        default=30,
        help="cycles (ISO 9283: 30)",
    )
    plan.add_argument(
        "--dwell",
        type=Number("seconds", 0, 3600, above=True),
        default=3.0,
        help="measuring dwell per visit (s)",
    )
    plan.add_argument(
        "--out", required=True, help="folder for program.script, commanded.csv, plan.json"
    )
    _sight_options(plan)
    plan.set_defaults(func=_iso9283_plan, outputs=the_out)
    evaluate = steps.add_parser("evaluate", help="AP and RP per pose, before and after")
    evaluate.add_argument("dataset", help="static dataset with pose and cycle columns")
    evaluate.add_argument("--model", help="calibrated model JSON of calib fit (for 'after')")
    evaluate.add_argument("--out", required=True, help="folder for iso9283.csv, .md, .png")
    evaluate.set_defaults(func=_iso9283_evaluate, outputs=the_out)
