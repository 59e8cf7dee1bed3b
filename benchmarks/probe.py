"""The speed of this core at this moment: a fixed pure-Python loop, timed.

The project's 2-core KVM guests run their virtual CPUs at about half speed for seconds at a time (another
guest on the host, presumably): the same compiled closed loop and this loop slow down together, by the same
factor, in the same second.  The loop uses neither stewart-uq nor numpy, so it tells a slow phase of the
machine from a slow kernel; the benchmarks print it beside their timings, and a figure is comparable with
another only at a comparable probe.  Imported by the benchmark scripts of this folder.
"""

from __future__ import annotations

import time


def machine_probe() -> float:
    """The least of three timings of 100,000 iterations of ``s += i * i`` [ms]."""
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        s = 0
        for i in range(100_000):
            s += i * i
        best = min(best, time.perf_counter() - t0)
    return 1e3 * best
