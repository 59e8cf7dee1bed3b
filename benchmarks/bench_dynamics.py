"""Throughput of the public batched dynamics: forward and inverse dynamics.

Sample-evaluations per second (one evaluation = one robot at one state) of
``stewart_uq.forward_dynamics`` and ``stewart_uq.inverse_dynamics`` at batch
sizes 1, 100 and 2000, called through the public API (Python wrapper
included), each figure the best of several repeats.  A batch of robots
(sampled from the paper's uncertainty model) and random states near home.

    PYTHONPATH=src python benchmarks/bench_dynamics.py [--quick]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

import stewart_uq as su

TARGET_BATCH_RATE = 2.0e6  # sample-evaluations/s at batch 2000 (forward dynamics)
TARGET_SINGLE_US = 20.0  # microseconds for one evaluation at batch 1 (forward dynamics)


def _states(n: int, seed: int = 0):  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(seed)
    p = np.array([0.0, 0.0, 0.5]) + rng.uniform(-0.05, 0.05, (n, 3))
    th = rng.uniform(-0.1, 0.1, (n, 3))
    R = np.empty((n, 3, 3))
    for i, (a, b, c) in enumerate(th):
        ca, sa, cb, sb, cc, sc = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(c), np.sin(c)
        R[i] = (np.array([[cc, -sc, 0], [sc, cc, 0], [0, 0, 1]]) @ np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
                @ np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]]))
    v = rng.normal(0, 0.3, (n, 3))
    w = rng.normal(0, 1.0, (n, 3))
    a = rng.normal(0, 3.0, (n, 3))
    dw = rng.normal(0, 10.0, (n, 3))
    f = rng.normal(70, 30, (n, 6))
    return p, R, v, w, a, dw, f


def _call_times(fn, min_time: float, repeats: int) -> tuple[float, float]:  # type: ignore[no-untyped-def]
    """(best, median) wall time of one call, over ``repeats`` rounds of at least ``min_time`` s.

    Calls are timed one by one: on a shared machine a parallel call can stall
    for a scheduler tick (~4 ms) when another process holds a core, which a
    round average would fold into every call.  The best call is the machine's
    speed; the median shows what the load did.
    """
    fn()
    times = []
    for _ in range(repeats):
        t_round = time.perf_counter()
        while True:
            t0 = time.perf_counter()
            fn()
            t1 = time.perf_counter()
            times.append(t1 - t0)
            if t1 - t_round >= min_time:
                break
    return float(np.min(times)), float(np.median(times))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="shorter rounds, fewer repeats")
    ap.add_argument("--sizes", type=int, nargs="*", default=[1, 100, 2000])
    args = ap.parse_args()
    min_time, repeats = (0.05, 3) if args.quick else (0.3, 7)

    print(f"load average (1, 5, 15 min): {os.getloadavg()}")
    nmax = max(args.sizes)
    p, R, v, w, a, dw, f = _states(nmax)
    plants = su.sample(su.UncertaintyModel.paper(), nmax, seed=1).params
    nominal = su.RobotParameters.paper()
    rows = []
    for n in args.sizes:
        if n == 1:  # one robot, one state: the exact-shape single evaluation
            prm = nominal
            args_fd = (p[0], R[0], v[0], w[0], f[0])
            args_id = (p[0], R[0], v[0], w[0], a[0], dw[0])
        else:  # a batch of n robots, each at its own state
            prm = plants[:n]
            args_fd = (p[:n], R[:n], v[:n], w[:n], f[:n])
            args_id = (p[:n], R[:n], v[:n], w[:n], a[:n], dw[:n])
        t_fd, m_fd = _call_times(lambda: su.forward_dynamics(prm, *args_fd), min_time, repeats)  # noqa: B023
        t_id, m_id = _call_times(lambda: su.inverse_dynamics(prm, *args_id), min_time, repeats)  # noqa: B023
        rows.append((n, t_fd, t_id, m_fd, m_id))
    print(f"load average after the runs: {os.getloadavg()}")

    print()
    print("best call (median call in brackets)")
    print(f"{'batch':>6} | {'forward: evals/s':>22} {'us/call':>18} | {'inverse: evals/s':>22} {'us/call':>18}")
    print("-" * 96)
    for n, t_fd, t_id, m_fd, m_id in rows:
        print(f"{n:6d} | {n / t_fd:9.3g} ({n / m_fd:9.3g}) {t_fd * 1e6:8.2f} ({m_fd * 1e6:8.2f})"
              f" | {n / t_id:9.3g} ({n / m_id:9.3g}) {t_id * 1e6:8.2f} ({m_id * 1e6:8.2f})")
    print()
    for n, t_fd, _, _, _ in rows:
        if n == 1:
            ok = t_fd * 1e6 <= TARGET_SINGLE_US
            print(f"target: forward dynamics batch 1 <= {TARGET_SINGLE_US:g} us: "
                  f"{t_fd * 1e6:.2f} us -> {'met' if ok else 'NOT met'}")
        if n == 2000:
            ok = n / t_fd >= TARGET_BATCH_RATE
            print(f"target: forward dynamics batch 2000 >= {TARGET_BATCH_RATE:.3g} evals/s: "
                  f"{n / t_fd:.3g} -> {'met' if ok else 'NOT met'}")


if __name__ == "__main__":
    main()
