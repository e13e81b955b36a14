"""Issue 28: how the cost of ``calib fit --method auto``, ``calib run`` and ``calib predict`` grows.

Every command runs as a user runs it, in a child process: wall time and peak resident
memory (``/usr/bin/time``). The datasets are written to a temporary folder:

- ``poses``: static datasets of N simulated UR5 poses (a true robot of the simulator's
  error sizes, 20 um tracker noise, random joints over most of the range, one group per
  pose); each auto fit also as a ratio to the geometric fit of the same data in the run;
- ``real``: the real UR5 grid (Jacobi 2025, 1000 poses) as it is and resampled with
  replacement to N rows (each its own group; for timing only: the copies are not new
  measurements); ``calib run`` on 1386 rows (the size of the UR10 dataset of issue 28);
- ``recordings``: simulated ``paper`` recordings of 38, 75 and 150 waypoints (the
  paper's 600 s per 38 waypoints), ``calib fit --method auto`` (synchronisation
  included) and ``calib run`` on 45 waypoints;
- ``default``: ``calib report`` (the job of ``make report``) on the default dataset;
- ``predict``: ``calib predict`` of 2 rows with a geometric, a hybrid and an auto model,
  against ``python -c "import numpy, scipy.optimize"`` timed in the same run (goal 1.5x).

The log-log slope of the auto fit's time against N is fitted from 1000 poses on (goal at
most 1.2). Usage: ``python bench_scaling.py [section ...]`` (default all): the sections
run replace theirs in reports/bench/scaling.json, the others are kept.
"""

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml
from timing import write_result

from calib_lib import config
from calib_lib.evaluate.noise_floor import TrueModel
from calib_lib.robot import kinematics
from calib_lib.robot.geometry import random_rotation
from calib_lib.robot.robots import load_robot
from calib_lib.simulate import truth
from calib_lib.workbook.steps import inputs

SIZES = (250, 1000, 4000, 12000)
REAL_SIZES = (1386, 4000, 12000)
WAYPOINTS = (38, 75, 150)
RUN_WAYPOINTS = 45
RUN_POSES = 1386
SECTIONS = ("predict", "poses", "real", "recordings", "default")
NOISE_M = 20e-6
REAL_FILE = "3D_UR5_uncalibrated_grid_cleaned.csv"
TOOL = (0.0, 0.0, 0.1695)


def write_dataset(folder: Path, n: int, seed: int = 0) -> Path:
    """A static dataset of n simulated poses (q1..q6 rad, x, y, z mm) in folder/."""
    rng = np.random.default_rng(seed)
    robot = load_robot("ur5").with_tool(TOOL)
    nominal = kinematics.param_vector(robot)
    true = TrueModel(
        robot,
        nominal + truth.random_deltas(rng, nominal),
        random_rotation(rng),
        rng.uniform(-2, 2, 3),
    )
    q = rng.uniform(-np.pi, np.pi, (n, 6))
    q[:, 1] = rng.uniform(-np.pi, 0, n)
    q[:, 4] = np.where(rng.random(n) < 0.5, 1, -1) * rng.uniform(0.3, np.pi - 0.3, n)
    xyz = (true.predict(q) + NOISE_M * rng.standard_normal((n, 3))) * 1e3
    folder.mkdir(parents=True)
    rows = ["q1,q2,q3,q4,q5,q6,x,y,z"]
    rows += [",".join(f"{v:.9f}" for v in (*a, *b)) for a, b in zip(q, xyz, strict=True)]
    (folder / "poses.csv").write_text("\n".join(rows) + "\n")
    spec = {
        "name": folder.name,
        "kind": "static",
        "robot": "ur5",
        "tool_offset_m": list(TOOL),
        "source": "simulated",
        "citation": "benchmarks/bench_scaling.py",
        "poses": {"file": "poses.csv", "angle_unit": "rad", "length_unit": "mm"},
    }
    (folder / "dataset.yaml").write_text(yaml.safe_dump(spec, sort_keys=False))
    return folder


# the children as on a user's machine: Python writes and reuses the bytecode of the
# workbook's modules (an environment that forbids it recompiles them at every start, about
# 0.1 s; the reference's numpy and scipy were compiled when installed)
CHILD_ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def timed(args: list[str]) -> tuple[float, float]:
    """(wall time s, peak resident memory MB) of a child process; it must succeed."""
    start = time.perf_counter()
    child = subprocess.run(
        ["/usr/bin/time", "-f", "%M", *args],
        capture_output=True,
        text=True,
        check=False,
        env=CHILD_ENV,
    )
    seconds = time.perf_counter() - start
    if child.returncode:
        raise RuntimeError(f"{' '.join(args)} failed: {child.stderr[-2000:]}")
    return seconds, int(child.stderr.strip().splitlines()[-1]) / 1024


def calib(*args) -> list[str]:
    return [sys.executable, "-m", "calib_lib.workbook.cli", *map(str, args)]


def resample_real(folder: Path, n: int, seed: int = 0) -> Path:
    """The real UR5 grid with n rows drawn with replacement (each its own group)."""
    lines = (config.REAL_UR5_DIR / REAL_FILE).read_text().splitlines()
    rows = np.random.default_rng(seed).choice(len(lines) - 1, n) + 1
    body = [",".join([str(i), *lines[r].split(",")[1:]]) for i, r in enumerate(rows)]
    folder.mkdir(parents=True)
    (folder / REAL_FILE).write_text("\n".join([lines[0], *body]) + "\n")
    spec = yaml.safe_load((config.REAL_UR5_DIR / "dataset.yaml").read_text())
    spec.pop("sha256")
    spec["name"] = folder.name
    (folder / "dataset.yaml").write_text(yaml.safe_dump(spec, sort_keys=False))
    return folder


def slope(sizes, seconds) -> float:
    """Log-log slope of seconds against sizes (least squares)."""
    return float(np.polyfit(np.log(sizes), np.log(seconds), 1)[0])


def fits(data: Path, root: Path, label: str) -> dict:
    """The geometric and the auto fit of one dataset: seconds, ratio, peak MB."""
    geometric = timed(calib("fit", data, "--method", "geometric", "--out", root / "g.json"))
    auto = timed(calib("fit", data, "--method", "auto", "--out", root / f"{label}.json"))
    row = {
        "geometric_s": geometric[0],
        "auto_s": auto[0],
        "auto_over_geometric": auto[0] / geometric[0],
        "auto_peak_mb": auto[1],
    }
    print(
        f"{label:>18}: auto {auto[0]:6.1f} s ({row['auto_over_geometric']:.1f}x the geometric "
        f"fit, {geometric[0]:.1f} s), peak {auto[1]:.0f} MB",
        flush=True,
    )
    return row


def run(data, root: Path, label: str, command: str = "run") -> dict:
    """``calib run`` (or ``report --dataset``) of one dataset: seconds and peak MB."""
    args = [command, data] if command == "run" else [command, "--dataset", data]
    seconds, peak = timed(calib(*args, "--out", root / f"out-{label}"))
    print(f"{label:>18}: calib {command} {seconds:6.1f} s, peak {peak:.0f} MB", flush=True)
    return {"seconds": seconds, "peak_mb": peak}


def poses_section(root: Path) -> dict:
    rows = {n: fits(write_dataset(root / f"ur5-{n}", n), root, f"sim {n} poses") for n in SIZES}
    large = [n for n in SIZES if n >= 1000]
    return {"fits": rows, "auto_loglog_slope": slope(large, [rows[n]["auto_s"] for n in large])}


def real_section(root: Path) -> dict:
    rows = {1000: fits(config.REAL_UR5_DIR, root, "real 1000 poses")}
    for n in REAL_SIZES:
        rows[n] = fits(resample_real(root / f"real-{n}", n), root, f"real {n} rows")
    sizes = sorted(rows)
    return {
        "fits": rows,
        "auto_loglog_slope": slope(sizes, [rows[n]["auto_s"] for n in sizes]),
        "run_1386": run(root / f"real-{RUN_POSES}", root, f"real {RUN_POSES} rows"),
    }


def recording(root: Path, waypoints: int) -> Path:
    name = f"paper-{waypoints}"
    duration = 600.0 * waypoints / 38
    args = ["simulate", "--scenario", "paper", "--waypoints", waypoints, "--duration", duration]
    subprocess.run(calib(*args, "--name", name, "--out", root), check=True, capture_output=True)
    return root / name


def recordings_section(root: Path) -> dict:
    rows = {w: fits(recording(root, w), root, f"{w} waypoints") for w in WAYPOINTS}
    rows["run_45"] = run(recording(root, RUN_WAYPOINTS), root, f"{RUN_WAYPOINTS} waypoints")
    return rows


def predict_section(root: Path) -> dict:
    joints = root / "two.csv"
    joints.write_text("q1,q2,q3,q4,q5,q6\n0,-1.5,1.5,-1.5,-1.5,0\n0.1,-1.4,1.4,-1.6,-1.5,0.1\n")
    reference = min(
        timed([sys.executable, "-c", "import numpy, scipy.optimize"])[0] for _ in range(5)
    )
    out = {"reference_s": reference}
    for method in ("geometric", "hybrid", "auto"):
        model = root / f"predict-{method}.json"
        subprocess.run(
            calib("fit", config.REAL_UR5_DIR, "--method", method, "--out", model),
            check=True,
            capture_output=True,
        )
        seconds = min(
            timed(calib("predict", model, "--joints", joints, "--out", root / "p.csv"))[0]
            for _ in range(5)
        )
        out[method] = {"seconds": seconds, "ratio": seconds / reference}
        print(
            f"calib predict of 2 rows ({method} model): {seconds:.2f} s, "
            f"{seconds / reference:.2f}x `import numpy, scipy.optimize` ({reference:.2f} s)",
            flush=True,
        )
    return out


def main() -> None:
    sections = sys.argv[1:] or list(SECTIONS)
    unknown = set(sections) - set(SECTIONS)
    if unknown:
        raise SystemExit(f"unknown sections {sorted(unknown)}; expected some of {SECTIONS}")
    chosen = {
        "predict": predict_section,
        "poses": poses_section,
        "real": real_section,
        "recordings": recordings_section,
        "default": lambda root: run(inputs.default_dataset(), root, "default", "report"),
    }
    saved = config.REPORTS_DIR / "bench" / "scaling.json"
    result = json.loads(saved.read_text()) if saved.is_file() else {}  # the other sections'
    with tempfile.TemporaryDirectory() as tmp:
        for name in sections:
            folder = Path(tmp) / name
            folder.mkdir()
            result[name] = chosen[name](folder)
    print(f"-> {write_result('scaling', result, indent=1)}")


if __name__ == "__main__":
    main()
