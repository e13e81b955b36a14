"""Peak memory of synchronising the default recording, and of the same with one absurd stamp.

Goal (issue 13): one lone wrong joint time stamp (3e6 s in a recording of
minutes) is dropped as an outlier, so the peak RSS stays within 1.5x of the
clean recording's (before, the correlation grid spanned the absurd stamp:
GiBs). Each case runs in its own process (peak RSS is a per-process high-water
mark). Writes reports/bench/memory.json.
"""

import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import yaml
from timing import write_result

from calib_lib.workbook.steps.inputs import default_dataset

GOAL_RATIO = 1.5
ABSURD_STAMP_S = "3000000.0"
CHILD = """
import resource, sys
from calib_lib import io, sync
data = io.load_dataset(sys.argv[1])
result = sync.synchronize(data.joints, data.tracker, data.robot)
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, result.counts["joints_outliers"])
"""


def peak_rss(folder: Path) -> tuple[float, int]:
    """(peak RSS in MiB, joint outliers dropped) of synchronising a dataset folder."""
    out = subprocess.run(
        [sys.executable, "-c", CHILD, str(folder)], capture_output=True, text=True, check=True
    )
    kib, outliers = out.stdout.split()
    return int(kib) / 1024, int(outliers)


def with_absurd_stamp(source: Path, target: Path) -> Path:
    """A copy of a csv-joints dataset with the time of one joint sample set to 3e6 s."""
    shutil.copytree(source, target)
    spec = yaml.safe_load((target / "dataset.yaml").read_text())
    if spec["joints"].get("format", "csv") != "csv":
        raise SystemExit("bench_memory: the default dataset's joints must be csv")
    joints = target / spec["joints"]["file"]
    lines = joints.read_text().splitlines()
    row = len(lines) // 2
    lines[row] = ",".join([ABSURD_STAMP_S, *lines[row].split(",")[1:]])
    joints.write_text("\n".join(lines) + "\n")
    return target


def main() -> None:
    clean = default_dataset()
    with tempfile.TemporaryDirectory() as tmp:
        damaged = with_absurd_stamp(clean, Path(tmp) / clean.name)
        clean_mib, clean_outliers = peak_rss(clean)
        damaged_mib, damaged_outliers = peak_rss(damaged)
    result = {
        "dataset": clean.name,
        "clean_peak_rss_mib": clean_mib,
        "absurd_stamp_peak_rss_mib": damaged_mib,
        "ratio": damaged_mib / clean_mib,
        "goal_ratio": GOAL_RATIO,
        "joints_outliers": {"clean": clean_outliers, "absurd_stamp": damaged_outliers},
    }
    write_result("memory", result)
    print(json.dumps(result, indent=2))
    if result["ratio"] > GOAL_RATIO:
        raise SystemExit(f"peak RSS ratio {result['ratio']:.2f} > {GOAL_RATIO}")


if __name__ == "__main__":
    main()
