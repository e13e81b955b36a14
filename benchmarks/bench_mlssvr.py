"""MLS-SVR: the fast exact solver against the literal toolbox algorithm, in one run.

Goals (issue 5), every ratio measured here against calib_lib.mlssvr.solve_reference:

- linear kernel, d = 40, m = 3, N = 6000: fast >= 1000x faster, predictions equal
  to 1e-9 relative;
- rbf kernel, m = 3, N = 3000: a single fit >= 10x faster;
- the toolbox's default grid (1210 points) with 10 folds on polymer: < 1 s and
  >= 100x faster than looping the reference solver over the grid;
- a single rbf fit at N = 20,000 peaks under 8 GB (in a child process).

Writes reports/bench/mlssvr.json (about 3 minutes on 2 cores).
"""

import json
import os
import resource
import subprocess
import sys
import time

import numpy as np

from calib_lib import config
from calib_lib.mlssvr import (
    MLSSVR,
    grid_search,
    grid_search_reference,
    make_folds,
    predict_dual,
    solve_reference,
)

GB = 1e9
MEMORY_N = 20_000


def timed(function, repeats: int = 1):
    """(result of the last call, shortest wall time of ``repeats`` calls in s)."""
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        result = function()
        best = min(best, time.perf_counter() - start)
    return result, best


def relative_difference(a, b) -> float:
    """max |a - b| / max |b|."""
    return float(np.abs(a - b).max() / np.abs(b).max())


def problem(n: int, d: int, m: int, seed: int = 0):
    """Smooth outputs of standard normal inputs, with noise: X (n, d), Y (n, m)."""
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n + 500, d))
    Y = np.sin(X @ rng.normal(size=(d, m)) / np.sqrt(d)) + 0.05 * rng.normal(size=(n + 500, m))
    return X[:n], Y[:n], X[n:]


def bench_single_fit(kernel: str, n: int, d: int, m: int, p: float = 1.0) -> dict:
    """One fit with each solver; predictions on 500 new inputs compared."""
    X, Y, X_test = problem(n, d, m)
    gamma, lam = 1.0, 1.0
    (alpha, b), reference_s = timed(lambda: solve_reference(X, Y, gamma, lam, kernel, p))
    reference = predict_dual(X_test, X, alpha, b, lam, kernel, p)
    model = MLSSVR(gamma=gamma, lam=lam, kernel=kernel, p=p)
    _, fast_s = timed(lambda: model.fit(X, Y), repeats=3)
    return {
        "kernel": kernel,
        "n": n,
        "d": d,
        "m": m,
        "reference_s": reference_s,
        "fast_s": fast_s,
        "speedup": reference_s / fast_s,
        "prediction_relative_difference": relative_difference(model.predict(X_test), reference),
        "reference_H_gb": (m * n) ** 2 * 8 / GB,
    }


def bench_grid() -> dict:
    """The default 1210-point grid, 10 contiguous folds, on the toolbox's polymer data."""
    folder = config.MLSSVR_POLYMER_DIR
    X, Y = (np.loadtxt(folder / name, delimiter=",") for name in ("trnX.csv", "trnY.csv"))
    result, fast_s = timed(lambda: grid_search(X, Y, "rbf", cv=10), repeats=3)
    reference, loop_s = timed(lambda: grid_search_reference(X, Y, make_folds(len(X), 10)))
    mse = result.table["mse"].to_numpy()
    return {
        "grid_points": len(mse),
        "folds": 10,
        "fast_s": fast_s,
        "reference_loop_s": loop_s,
        "speedup": loop_s / fast_s,
        "max_relative_difference_mse": float(np.max(np.abs(mse - reference) / reference)),
        "same_best_point": int(np.argmin(mse)) == int(np.argmin(reference)),
        "best": result.best,
        "octave_toolbox_s": 62.0,
    }


def memory_child(n: int) -> None:
    """In a fresh process: one rbf fit at N = n; print its time and peak RSS as JSON."""
    X, Y, _ = problem(n, 10, 3)
    model, fit_s = timed(lambda: MLSSVR(gamma=1.0, lam=1.0, kernel="rbf", p=0.1).fit(X, Y))
    peak_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
    finite = bool(np.isfinite(model.alpha_).all())
    print(json.dumps({"fit_s": fit_s, "peak_rss_gb": peak_kib * 1024 / GB, "finite": finite}))


def bench_memory(n: int) -> dict:
    """Peak memory of a single rbf fit, measured in a child process."""
    run = subprocess.run(
        [sys.executable, __file__, "--memory-child", str(n)],
        capture_output=True,
        text=True,
        check=True,
    )
    child = json.loads(run.stdout.strip().splitlines()[-1])
    return {"n": n, "d": 10, "m": 3, **child, "reference_H_gb": (3 * n) ** 2 * 8 / GB}


def write_atomically(path, text: str) -> None:
    """Write to a temporary name and rename, so a failed run never looks finished."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def main() -> None:
    linear = bench_single_fit("linear", n=6000, d=40, m=3)
    print(
        f"linear N=6000 d=40 m=3: reference {linear['reference_s']:.1f} s, "
        f"fast {linear['fast_s'] * 1e3:.2f} ms -> {linear['speedup']:.0f}x (goal >= 1000x); "
        f"predictions differ by {linear['prediction_relative_difference']:.1e} (goal <= 1e-9)"
    )
    rbf = bench_single_fit("rbf", n=3000, d=10, m=3, p=0.1)
    print(
        f"rbf N=3000 m=3 single fit: reference {rbf['reference_s']:.2f} s, "
        f"fast {rbf['fast_s']:.3f} s -> {rbf['speedup']:.1f}x (goal >= 10x); "
        f"predictions differ by {rbf['prediction_relative_difference']:.1e}"
    )
    grid = bench_grid()
    print(
        f"grid 1210 points x 10 folds on polymer: fast {grid['fast_s'] * 1e3:.0f} ms "
        f"(goal < 1 s; Octave toolbox ~62 s), reference loop {grid['reference_loop_s']:.1f} s "
        f"-> {grid['speedup']:.0f}x (goal >= 100x); max relative mse difference "
        f"{grid['max_relative_difference_mse']:.1e}, same best point: {grid['same_best_point']}"
    )
    memory = bench_memory(MEMORY_N)
    print(
        f"rbf N={MEMORY_N} single fit: {memory['fit_s']:.0f} s, peak RSS "
        f"{memory['peak_rss_gb']:.2f} GB (goal < 8 GB; the reference's H alone "
        f"{memory['reference_H_gb']:.1f} GB)"
    )
    goals = {
        "linear_speedup_ge_1000": linear["speedup"] >= 1000,
        "linear_predictions_le_1e-9": linear["prediction_relative_difference"] <= 1e-9,
        "rbf_speedup_ge_10": rbf["speedup"] >= 10,
        "grid_under_1s": grid["fast_s"] < 1.0,
        "grid_speedup_ge_100": grid["speedup"] >= 100,
        "memory_under_8gb": memory["peak_rss_gb"] < 8.0,
    }
    report = {
        "cpu_count": os.cpu_count(),
        "numpy": np.__version__,
        "linear": linear,
        "rbf": rbf,
        "grid": grid,
        "memory": memory,
        "goals_met": goals,
    }
    write_atomically(
        config.REPORTS_DIR / "bench" / "mlssvr.json", json.dumps(report, indent=2) + "\n"
    )
    print("goals met:", ", ".join(f"{k}={v}" for k, v in goals.items()))


if __name__ == "__main__":
    if sys.argv[1:2] == ["--memory-child"]:
        memory_child(int(sys.argv[2]))
    else:
        main()
