"""calib compensate on large and hostile inputs: time and memory, against the limits.

Goals (issue 26): 20 000 pose literals of a program compensate within 1.5x the time of
the same points given as targets (the reference, run in this process); a 60 MB
program, a 20 000-deep nesting and 1 000 000 targets each finish or are refused with
one line within 60 s and 2 GB. Also: a program at the size limit (16 MB) and a
targets file at the row limit (100 000) finish; the reader's speed (s per MB).
Each command runs as a child process: wall time, peak resident memory, exit status
and its stderr's last line. Writes reports/bench/compensation_inputs.json.
"""

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
from bench_compensate import calibration_samples
from timing import best_time, write_result

from calib_lib.calibrate import compensation_files, models, planning, urscript, urscript_syntax
from calib_lib.robot import kinematics
from calib_lib.robot.geometry import matrix_rotation_vector

N_LITERALS = 20_000
GOAL_RATIO = 1.5
GOAL_S, GOAL_MB = 60.0, 2000.0
JOINT_MOVE = "  movej([-1.5708, -1.5708, -1.5708, -1.5708, 1.5708, 0.{:05d}], a=1.2, v=0.5)\n"


def literal(position, vector) -> str:
    return f"p[{', '.join(repr(float(v)) for v in (*position, *vector))}]"


def write_inputs(folder: Path, positions, vectors) -> dict:
    """The input files of the cases (name -> path)."""
    table = pd.DataFrame(positions * 1e3, columns=["x", "y", "z"])
    table[["rx", "ry", "rz"]] = vectors
    files = {"targets": folder / "targets.csv", "program": folder / "program.script"}
    files["targets"].write_text(table.to_csv(index=False, float_format="%.17g"))
    moves = (
        f"  movel({literal(p, w)}, a=1.2, v=0.25)\n"
        for p, w in zip(positions, vectors, strict=True)
    )
    files["program"].write_text("def cell():\n" + "".join(moves) + "end\n")
    for name, megabytes in (("program_16mb", 15.9), ("program_60mb", 60.0)):
        files[name] = folder / f"{name}.script"
        with open(files[name], "w") as f:
            f.write("def cell():\n")
            size, k = 0, 0
            while size < megabytes * 1e6:
                line = JOINT_MOVE.format(k % 100_000)
                if k % 300 == 0:
                    line += f"  movel({literal(positions[k // 300], vectors[k // 300])})\n"
                size += f.write(line)
                k += 1
            f.write("end\n")
    files["nested"] = folder / "nested.script"
    files["nested"].write_text("movel(" * 20_000 + literal(positions[0], vectors[0]) + ")" * 20_000)
    files["nested_lines"] = folder / "nested_lines.script"
    files["nested_lines"].write_text("movel(\n" * 20_000 + "p[0.1, -0.5, 0.2, 3.14, 0, 0]")
    repeats = {"targets_100k": 5, "targets_1m": 50}
    for name, n in repeats.items():
        files[name] = folder / f"{name}.csv"
        files[name].write_text(pd.concat([table] * n).to_csv(index=False, float_format="%.10g"))
    return files


#: runs the CLI and prints its peak resident memory (VmHWM, kB: ru_maxrss of a child
#: counts its parent's memory at the fork) as the last line of stderr
CHILD = (
    "import atexit, runpy, sys\n"
    "hwm = lambda: open('/proc/self/status').read().split('VmHWM:')[1].split()[0]\n"
    "atexit.register(lambda: print('VmHWM', hwm(), file=sys.stderr))\n"
    "sys.argv[0] = 'calib'\n"
    "runpy.run_module('calib_lib.workbook.cli', run_name='__main__')\n"
)


def nested(depth: int, payload: int = 4000) -> str:
    """A statement of ``depth`` nested moves around a literal and a list of ``payload``."""
    inner = f"p[0.1, -0.5, 0.2, 3.14, 0, 0], [{', '.join(['0'] * payload)}]"
    return "movel(" * depth + inner + ")" * depth + "\n"


def run_cli(args) -> dict:
    """Wall time (s), peak resident memory (MB), exit status and last stderr line."""
    start = time.perf_counter()
    child = subprocess.run(
        [sys.executable, "-c", CHILD, *map(str, args)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env=os.environ | {"PYTHONPATH": str(Path(__file__).resolve().parents[1])},
    )
    seconds = time.perf_counter() - start
    lines = [line.rsplit("\r", 1)[-1] for line in child.stderr.splitlines() if line.strip()]
    peak_kb = float(lines.pop().split()[1])
    return {
        "seconds": seconds,
        "peak_mb": peak_kb / 1024,
        "exit": child.returncode,
        "stderr_last": (lines[-1] if lines else "")[:200],
    }


def main() -> None:
    robot, samples = calibration_samples(np.random.default_rng(31))
    model = models.fit("geometric", samples, robot)
    poses = kinematics.pose(
        robot, planning.candidate_poses(robot, N_LITERALS, seed=33, orientation="general")
    )
    positions = poses[:, :3, 3]
    vectors = np.array([matrix_rotation_vector(r) for r in poses[:, :3, :3]])
    result = {"n_literals": N_LITERALS, "goal_ratio": GOAL_RATIO, "goal_s": GOAL_S}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        files = write_inputs(folder, positions, vectors)
        models.save(model, folder / "geometric.json")
        text = files["program"].read_text()
        compensation_files.compensate_file(model, files["targets"], progress=False)  # warm
        targets_s = best_time(
            lambda: compensation_files.compensate_file(model, files["targets"], progress=False), 2
        )
        program_s = best_time(
            lambda: compensation_files.compensate_program(model, text, progress=False), 2
        )
        result["targets_s"], result["program_s"] = targets_s, program_s
        result["ratio"] = program_s / targets_s
        print(
            f"{N_LITERALS} targets {targets_s:.2f} s, the same as pose literals "
            f"{program_s:.2f} s -> {program_s / targets_s:.2f}x (goal < {GOAL_RATIO:g}x)"
        )
        big = files["program_16mb"].read_text()
        start = time.perf_counter()
        urscript.find_targets(big)
        read_s = time.perf_counter() - start
        result["reader_s_per_mb"] = read_s / (len(big) / 1e6)
        print(f"reader: {len(big) / 1e6:.1f} MB in {read_s:.1f} s")
        deep, flat = (nested(depth) for depth in (urscript_syntax.MAX_DEPTH - 1, 1))
        result["nesting_ratio"] = best_time(lambda: urscript.find_targets(deep), 3) / best_time(
            lambda: urscript.find_targets(flat), 3
        )  # a reader that rescans each call's arguments: about depth x (100x)
        print(f"nesting at the limit: {result['nesting_ratio']:.2f}x a flat statement's time")
        model_file = folder / "geometric.json"
        cases = {
            "program_60mb": ["--program", files["program_60mb"]],
            "nested_one_line": ["--program", files["nested"]],
            "nested_lines": ["--program", files["nested_lines"]],
            "targets_1m": ["--targets", files["targets_1m"]],
            "program_16mb": ["--program", files["program_16mb"]],
            "targets_100k": ["--targets", files["targets_100k"]],
        }
        for name, args in cases.items():
            out = folder / f"out_{name}{'.csv' if args[0] == '--targets' else '.script'}"
            case = run_cli(["compensate", model_file, *args, "--out", out])
            case["within_goal"] = case["seconds"] < GOAL_S and case["peak_mb"] < GOAL_MB
            result[name] = case
            print(
                f"{name}: exit {case['exit']} in {case['seconds']:.1f} s, "
                f"{case['peak_mb']:.0f} MB peak: {case['stderr_last'] or '(no stderr)'}"
            )
    result["load_average"] = os.getloadavg()
    write_result("compensation_inputs", result)


if __name__ == "__main__":
    main()
