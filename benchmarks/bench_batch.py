"""calib batch on 8 quick simulated datasets with 1 and with 2 workers, in one run.

Goal (issue 8): 2 workers (one numerical thread each) at least 1.6x faster
than 1. Every dataset runs (``force``, fresh output folders); one dataset is
run first, untimed, so that neither timing pays for cold caches.

On a shared machine other processes take cores away from the 2-worker run
more than from the 1-worker run (which leaves a core free), so each phase
also measures the CPU that other processes used (all CPU time of the machine
from /proc/stat minus that of this process and its children). Writes
reports/bench/batch.json.
"""

import os
import resource
import tempfile
import time
from pathlib import Path

from timing import write_result

from calib_lib.workbook.batch import default_workers, run_batch

N_DATASETS = 8
GOAL = 1.6


def machine_cpu_s() -> float | None:
    """CPU seconds all processes of the machine have used since boot (Linux), else None."""
    try:
        with open("/proc/stat") as handle:
            values = [int(v) for v in handle.readline().split()[1:9]]
    except OSError:
        return None
    busy = sum(values) - values[3] - values[4]  # all but idle and iowait
    return busy / os.sysconf("SC_CLK_TCK")


def own_cpu_s() -> float:
    """CPU seconds of this process and its finished children (workers, their kernels)."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def timed_batch(paths, out: Path, workers: int) -> dict:
    machine, own = machine_cpu_s(), own_cpu_s()
    start = time.perf_counter()
    result = run_batch(paths, out, workers=workers, force=True, progress=False)
    elapsed = time.perf_counter() - start
    failed = [f"{r['dataset']}: {r['error']}" for r in result.failed]
    if failed:
        raise SystemExit("benchmark datasets failed: " + "; ".join(failed))
    ours = own_cpu_s() - own
    others = None if machine is None else max(machine_cpu_s() - machine - ours, 0.0)
    return {
        "workers": workers,
        "wall_s": elapsed,
        "mean_dataset_s": sum(r["elapsed_s"] for r in result.rows) / len(result.rows),
        "cpu_s": ours,
        "other_processes_cores": None if others is None else others / elapsed,
    }


def main() -> None:
    # imported here: the workers, spawned, import this module again and should not load numpy
    from calib_lib.simulate.fleet import simulate_fleet

    with tempfile.TemporaryDirectory(prefix="bench-batch-") as tmp:
        root = Path(tmp)
        paths = simulate_fleet(N_DATASETS, seed=8, out=root / "raw", scenario="quick")
        run_batch(paths[:1], root / "warm-up", workers=1, force=True, progress=False)
        one = timed_batch(paths, root / "out-1", workers=1)
        two = timed_batch(paths, root / "out-2", workers=2)
    ratio = one["wall_s"] / two["wall_s"]
    result = {
        "datasets": N_DATASETS,
        "scenario": "quick",
        "cores": default_workers(),
        "one_worker": one,
        "two_workers": two,
        "speedup": ratio,
        "goal_speedup": GOAL,
    }
    write_result("batch", result)

    def others(phase):
        cores = phase["other_processes_cores"]
        return "?" if cores is None else f"{cores:.2f}"

    print(
        f"batch of {N_DATASETS} quick datasets: 1 worker {one['wall_s']:.1f} s, 2 workers "
        f"{two['wall_s']:.1f} s -> {ratio:.2f}x faster (goal >= {GOAL}x); mean per dataset "
        f"{one['mean_dataset_s']:.1f} s / {two['mean_dataset_s']:.1f} s; CPU {one['cpu_s']:.0f} s"
        f" / {two['cpu_s']:.0f} s; other processes used {others(one)} / {others(two)} cores"
    )


if __name__ == "__main__":
    main()
