"""The speed of this core at this moment: a fixed pure-Python loop, timed.

The project's 2-core KVM guests run their virtual CPUs at about half speed for seconds at a time (another
guest on the host, presumably): the same compiled closed loop and this loop slow down together, by the same
factor, in the same second.  The loop uses neither stewart-uq nor numpy, so it tells a slow phase of the
machine from a slow kernel; the benchmarks print it beside their timings, and a figure is comparable with
another only at a comparable probe.  Imported by the benchmark scripts of this folder.

Run as a script, it shows that: in one process, rounds of one plant's closed loop (``simulate`` of
``Circle(vmax=1.0)``, the median of six calls) each followed by the probe, printed as pairs.

    PYTHONPATH=src python benchmarks/probe.py [--rounds 16]
"""

from __future__ import annotations

import argparse
import statistics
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=16, help="rounds of (one plant, probe)")
    args = ap.parse_args()

    import stewart_uq as su
    from stewart_uq.trajectory import Circle

    robot = su.RobotParameters.paper()
    traj = Circle(vmax=1.0)
    plant = su.sample(su.UncertaintyModel.paper(), 8, seed=1).params.sample(0)
    su.simulate(traj, plant, controller_model=robot, record_pose=False)  # compile / load the cache

    def one_plant() -> float:
        t0 = time.perf_counter()
        su.simulate(traj, plant, controller_model=robot, record_pose=False)
        return 1e3 * (time.perf_counter() - t0)

    pairs = [(statistics.median(one_plant() for _ in range(6)), machine_probe()) for _ in range(args.rounds)]
    print("one plant [ms] / probe [ms], round by round: " + " ".join(f"{a:.1f}/{b:.1f}" for a, b in pairs))
    print(f"correlation of the two: {statistics.correlation([a for a, _ in pairs], [b for _, b in pairs]):.2f}")


if __name__ == "__main__":
    main()
