"""calib check, sync, simulate and simulate-fleet: datasets checked, recordings synchronised
or simulated."""

from __future__ import annotations

import math
from pathlib import Path

from calib_lib.errors import UsageError
from calib_lib.values import SEED, Number
from calib_lib.workbook.cli.options import add_settings, settings_of, the_out

SECONDS = Number("seconds", 0, 3600)  # a dwell or a stop: up to an hour
FRACTION = Number("", 0, 1)  # of the tracker samples (the simulator wants below 1)


def _sync(args) -> None:
    from calib_lib.workbook.steps import synchronise_into

    step = synchronise_into(args.dataset, args.out, settings_of(args))
    print(*step.stream_notes, sep="\n")
    print(f"{step.summary_line()} -> {step.static}")


def add_sync(sub) -> None:
    p = sub.add_parser("sync", help="synchronise a recording and extract its static points")
    p.add_argument("dataset", help="timeseries dataset folder")
    p.add_argument("--out", required=True, help="output folder; writes OUT/<name>/")
    add_settings(p, "sync")
    p.set_defaults(func=_sync, outputs=the_out)


def _check(args) -> None:
    from calib_lib.workbook.checking import check_dataset

    print(*check_dataset(args.dataset, settings_of(args)), sep="\n")


def add_check(sub) -> None:
    p = sub.add_parser(
        "check", help="validate a dataset (recording or static) and say what it holds"
    )
    p.add_argument("dataset", help="dataset folder (or its dataset.yaml)")
    add_settings(p, "check")
    p.set_defaults(func=_check)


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
        "robot": args.robot,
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


def add_simulate(sub) -> None:
    # choices spelled out so that building the parser does not import the simulator
    p = sub.add_parser("simulate", help="simulate a robot + laser-tracker recording")
    p.add_argument("--scenario", default="paper", choices=["paper", "quick", "factory", "iso9283"])
    p.add_argument("--seed", type=SEED, default=0, help="seed of every random draw")
    p.add_argument("--out", required=True, help="writes OUT/<name>/ and OUT/<name>.truth.yaml")
    p.add_argument("--name", help="dataset name (default sim-<scenario>[-<robot>]-seed<seed>)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing dataset")
    p.add_argument(
        "--waypoints", type=Number(low=2, high=10**5, whole=True), help="number of waypoints"
    )
    p.add_argument(
        "--duration",
        type=Number("seconds", 0, 1e6, above=True),
        help="program and tracker recording length (s)",
    )
    p.add_argument("--dwell", type=SECONDS, help="stop at each waypoint (s)")
    p.add_argument(
        "--offset",
        type=Number("seconds", -1e9, 1e9),
        help="tracker clock offset (s; default from seed)",
    )
    p.add_argument("--drift-ppm", type=Number("ppm", -1e4, 1e4), help="tracker clock drift (ppm)")
    p.add_argument("--joints-format", default="csv", choices=["csv", "rtde", "rosbag1", "rosbag2"])
    p.add_argument("--tracker-format", default="csv", choices=["csv", "sa"])
    p.add_argument("--angle-unit", default="rad", choices=["rad", "deg"], help="csv joints")
    p.add_argument("--length-unit", default="mm", choices=["mm", "m"], help="tracker file")
    p.add_argument("--dropout", type=FRACTION, help="fraction of tracker samples lost in bursts")
    p.add_argument("--outliers", type=FRACTION, help="fraction of gross tracker outliers")
    p.add_argument("--noise", choices=["typical", "mpe"], help="AT960 noise model")
    p.add_argument("--tracker-frame", choices=["aligned", "arbitrary"])
    p.add_argument("--geometry", choices=["paper", "random", "factory", "nominal"])
    p.add_argument("--robot", help="the built-in robot model the controller uses (default ur5)")
    p.add_argument(
        "--compliance",
        type=Number("N m/rad", 0, 1e12),
        nargs="?",
        const=2e5,
        help="joint stiffness (N m/rad) of the gravity compliance (bare flag: 2e5)",
    )
    p.add_argument(
        "--thermal", type=Number("kelvin", -100, 100), help="final warming of the links (K)"
    )
    p.add_argument(
        "--repeatability-um",
        type=Number("micrometres", 0, 1e4),
        help="1-sigma per axis per visit (um)",
    )
    p.add_argument("--stop", type=SECONDS, help="a robot stop (s) in the middle of the program")
    p.add_argument(
        "--probe",
        choices=["reflector", "6dof"],
        help="6dof: a 6-DoF probe, the tracker file also carries its orientation qw,qx,qy,qz",
    )
    p.add_argument(
        "--probe-sigma-deg",
        type=Number("degrees", 0, 5),
        help="6-DoF probe orientation noise (deg)",
    )
    p.set_defaults(func=_simulate, outputs=the_out)


def _simulate_fleet(args) -> None:
    from calib_lib.simulate.fleet import simulate_fleet

    try:
        folders = simulate_fleet(args.n, args.seed, args.out, args.scenario, args.overwrite)
    except FileExistsError as err:
        raise UsageError(str(err)) from None
    print(f"{len(folders)} simulated robots ({args.scenario}) -> {Path(args.out)}:")
    for folder in folders:
        print(f"  {folder.name}")


def add_simulate_fleet(sub) -> None:
    p = sub.add_parser("simulate-fleet", help="simulate K varied robots, for trying calib batch")
    p.add_argument(
        "--n", type=Number(low=1, high=1000, whole=True), required=True, help="number of robots K"
    )
    p.add_argument("--seed", type=SEED, default=0, help="seed of the fleet")
    p.add_argument("--out", required=True, help="writes OUT/fleet-<seed>-<k>/ and truth files")
    p.add_argument("--scenario", default="quick", choices=["quick", "paper"])
    p.add_argument("--overwrite", action="store_true", help="replace existing datasets")
    p.set_defaults(func=_simulate_fleet, outputs=the_out)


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
