"""What the benchmarks share: the shortest wall time of repeated calls."""

import time


def best_time(function, repeats: int) -> float:
    """Shortest wall time of several calls (s)."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)
