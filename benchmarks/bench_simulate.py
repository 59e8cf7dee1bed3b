"""Closed-loop throughput: simulated seconds per wall-clock second.

``stewart_uq.simulate(Circle(vmax=0.6), plants, record_pose=False)`` with
``plants`` drawn from the paper's uncertainty model (``seed=1``), default
RK4 step dt = 1 ms over [0, T + 0.2 s], for n = 1, 195 and 1950 plants.
Throughput = ``stats['simulated_seconds'] / wall`` (wall time of the whole
``simulate`` call, Python preparation included), best of several repeats.

Also reported:

* compile time: the first ``simulate`` call in a fresh process with an
  empty numba cache (``NUMBA_CACHE_DIR`` pointed at a new temporary
  directory, so no one else's cache is touched) against the first call in a
  fresh process with that cache populated;
* with ``--python-part``: the Python part of one plant's call (the same call
  with the compiled closed loop replaced by a no-op), and the time of taking one
  plant out of the design (``Samples.sample(0)``), which the timings leave out;
* a baseline: a plain per-sample loop over SciPy's ``solve_ivp`` (DOP853,
  ``simulate(..., method="scipy")``) for a couple of samples, extrapolated
  per simulated second, and the speedup of the compiled RK4 over it;
* the machine probe of ``probe.py`` before and after each size's timings: a slow phase of a shared machine
  shows there, not only in the throughput.

    PYTHONPATH=src python benchmarks/bench_simulate.py [--quick] [--no-compile] [--no-scipy] [--sizes N ...]
        [--serial] [--python-part]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

TARGETS = {1: 250.0, 1950: 500.0}  # simulated s per wall s

_FIRST_CALL = r"""
import time
t0 = time.perf_counter()
import stewart_uq as su
from stewart_uq.trajectory import Circle
t1 = time.perf_counter()
plants = su.sample(su.UncertaintyModel.paper(), 8, seed=1).params
NOMINAL = su.RobotParameters.paper()
t2 = time.perf_counter()
su.simulate(Circle(vmax=0.6), plants, controller_model=NOMINAL, record_pose=False)  # batch: SIMD blocks, parallel
t3 = time.perf_counter()
su.simulate(Circle(vmax=0.6), plants.sample(0), controller_model=NOMINAL, record_pose=False)  # one sample
t4 = time.perf_counter()
print(t1 - t0, t3 - t2, t4 - t3)
"""


def compile_times() -> tuple[list[float], list[float]]:
    """(import, first batch simulate, first single simulate) seconds: cold cache, then warm."""
    with tempfile.TemporaryDirectory(prefix="numba-cache-") as d:
        env = dict(os.environ, NUMBA_CACHE_DIR=d)
        out = []
        for _ in range(2):
            r = subprocess.run([sys.executable, "-c", _FIRST_CALL], env=env, capture_output=True, text=True,
                               check=True)
            out.append([float(x) for x in r.stdout.split()])
    return out[0], out[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fewer repeats, skip n = 1950 repeats")
    ap.add_argument("--sizes", type=int, nargs="*", default=[1, 195, 1950])
    ap.add_argument("--no-compile", action="store_true", help="skip the compile-time measurement")
    ap.add_argument("--no-scipy", action="store_true", help="skip the SciPy baseline")
    ap.add_argument("--scipy-samples", type=int, default=2)
    ap.add_argument("--serial", action="store_true",
                    help="run every size on one thread (parallel=False) and report CPU time per sample too: "
                         "the cost of a SIMD block against one sample (sizes 1 and 8, say)")
    ap.add_argument("--python-part", action="store_true",
                    help="also time the Python part of one plant's call: the same call with the compiled closed "
                         "loop replaced by a no-op (the preparation, the initial state, the result)")
    args = ap.parse_args()

    import numpy as np

    import stewart_uq as su
    from probe import machine_probe  # this folder's probe.py
    from stewart_uq.trajectory import Circle

    NOMINAL = su.RobotParameters.paper()  # the controller's model: the paper's robot

    print(f"load average (1, 5, 15 min) at start: {os.getloadavg()}")
    traj = Circle(vmax=0.6)
    allp = su.sample(su.UncertaintyModel.paper(), max(args.sizes), seed=1).params
    su.simulate(traj, allp[:2], controller_model=NOMINAL, record_pose=False)  # compile / load the cache
    su.simulate(traj, allp.sample(0), controller_model=NOMINAL, record_pose=False)

    rows = []
    for n in args.sizes:
        plants = allp.sample(0) if n == 1 else allp[:n]
        reps = (3 if args.quick else 7) if n < 1000 else (2 if args.quick else 4)
        par = False if args.serial else None
        su.simulate(traj, plants, controller_model=NOMINAL, record_pose=False, parallel=par)  # this path's kernels
        best = cpu = float("inf")
        sim_s = 0.0
        probe = machine_probe()
        for _ in range(reps):
            t0, c0 = time.perf_counter(), time.thread_time()
            r = su.simulate(traj, plants, controller_model=NOMINAL, record_pose=False, parallel=par)
            wall = time.perf_counter() - t0
            cpu = min(cpu, time.thread_time() - c0)
            sim_s = r.stats["simulated_seconds"]
            best = min(best, wall)
            assert np.all(np.asarray(r.status) == 0)
        rows.append((n, sim_s, best, cpu, probe, machine_probe()))
    print(f"load average after the runs: {os.getloadavg()}")
    print()
    print(f"Circle(vmax=0.6), T = {traj.duration:.4f} s + {traj.settle} s settle, dt = 1 ms, RK4")
    print(f"{'n':>6} | {'simulated s':>11} | {'wall s':>8} | {'sim s / wall s':>14} | {'target':>7}"
          + " | probe before/after [ms]" + (" | CPU ms per sample (one thread)" if args.serial else ""))
    print("-" * 62)
    for n, sim_s, wall, cpu, p0, p1 in rows:
        tgt = TARGETS.get(n)
        rate = sim_s / wall
        ts = "" if tgt is None else f">= {tgt:g}" + (" ok" if rate >= tgt else " NOT MET")
        print(f"{n:6d} | {sim_s:11.1f} | {wall:8.4f} | {rate:14.1f} | {ts} | {p0:.1f}/{p1:.1f}"
              + (f" | {1e3 * cpu / n:.2f}" if args.serial else ""))

    if args.python_part:
        from stewart_uq import _closedloop

        plant = allp.sample(0)
        compiled = _closedloop.simulate.run
        _closedloop.simulate.run = lambda *a, **k: None  # the compiled loop skipped: outputs left unwritten
        try:
            per_call = []
            for _ in range(7):
                t0 = time.perf_counter()
                for _ in range(50):
                    su.simulate(traj, plant, controller_model=NOMINAL, record_pose=False)
                per_call.append((time.perf_counter() - t0) / 50)
        finally:
            _closedloop.simulate.run = compiled
        print()
        print(f"Python part of one plant's call (the compiled loop skipped), best of 7 x 50: "
              f"{1e6 * min(per_call):.0f} us")
        per_take = []
        for _ in range(7):
            t0 = time.perf_counter()
            for _ in range(50):
                allp.sample(0)
            per_take.append((time.perf_counter() - t0) / 50)
        print(f"taking one plant out of the design of {len(allp)} (Samples.sample(0), not timed above), "
              f"best of 7 x 50: {1e6 * min(per_take):.0f} us")

    if not args.no_scipy:
        ns = args.scipy_samples
        t0 = time.perf_counter()
        r = su.simulate(traj, allp[:ns], controller_model=NOMINAL, method="scipy", record_pose=False)
        wall = time.perf_counter() - t0
        sim_s = ns * (r.time[-1] - r.time[0])
        scipy_rate = sim_s / wall
        print()
        print(f"baseline: per-sample loop over scipy solve_ivp (DOP853, rtol 1e-10, atol 1e-12), {ns} samples:")
        print(f"  {wall:.2f} s wall for {sim_s:.2f} simulated s -> {scipy_rate:.3g} sim s / wall s "
              f"({wall / ns:.2f} s per sample; extrapolated to n = 1950: {1950 * wall / ns / 3600:.2f} h)")
        for n, s, w, *_ in rows:
            print(f"  speedup of compiled RK4 at n = {n}: {s / w / scipy_rate:.0f}x")

    if not args.no_compile:
        cold, warm = compile_times()
        print()
        print("first simulate() calls in a fresh process (batch of 8, then one sample; each compiles its own path)")
        print("                                    import [s]  first batch call [s]  first single call [s]")
        print(f"  empty numba cache (compile)       {cold[0]:10.2f}  {cold[1]:20.2f}  {cold[2]:21.2f}")
        print(f"  populated cache (load)            {warm[0]:10.2f}  {warm[1]:20.2f}  {warm[2]:21.2f}")


if __name__ == "__main__":
    main()
