"""What the benchmarks share: the shortest wall time of repeated calls, and where results go."""

import json
import time
from pathlib import Path

from calib_lib import config


def best_time(function, repeats: int) -> float:
    """Shortest wall time of several calls (s)."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)


def write_result(name: str, result: dict, indent: int = 2) -> Path:
    """Write a benchmark's result as reports/bench/<name>.json; returns the path."""
    out = config.REPORTS_DIR / "bench" / f"{name}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=indent) + "\n")
    return out
