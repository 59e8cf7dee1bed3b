"""Scaling of a Monte Carlo study with the executor, the worker count and the chunk size; its memory.

    python benchmarks/bench_scaling.py [--samples 195] [--chunks 16,65,195] [--repeat 3] [--dask]
                                       [--memory 500,2000,8000] [--md benchmarks/_scaling_section.md]

Throughput: the circle at Vmax = 1 m/s (default trajectory settings, 0.79 s simulated per sample), ``--samples``
samples, run serially (one chunk at a time on the drivers' threads), on a pool of 2 threads (one chunk
and one driver thread each) and on a local process pool of 1 and 2 workers (one driver thread each),
for each chunk size; the pool is
started and the kernels loaded before the clock starts.  The ``--repeat`` repeats go round-robin
over all configurations (other jobs' load bursts spread over all of them); reported: the best and
median wall time and the best throughput in simulated seconds per wall second.  Every run's RMSE
is checked to be identical to the bit to the first one.

Memory (``--memory``): a fresh process per sample count runs a short study (Vmax = 2 m/s, 20 ms settle,
316 output samples, chunks of 100) and reports its peak RSS above the warmed-up baseline and the
traced numpy peak; the slope in bytes per sample gives the extrapolation to 100,000 samples.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

_MEMORY_CHILD = r"""
import gc, json, resource, sys, tracemalloc
from stewart_uq.montecarlo import MonteCarloConfig, monte_carlo
from stewart_uq.study import TrajectorySpec
n, chunk = int(sys.argv[1]), int(sys.argv[2])
cfg = MonteCarloConfig(trajectory=TrajectorySpec(settle=0.02), speeds=(2.0,), n_samples=n, chunk_size=chunk,
                       n_paths=2, seed=5)
monte_carlo(cfg.replace(n_samples=chunk))  # warm-up: kernels loaded, one chunk's buffers allocated once
gc.collect()
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
tracemalloc.start()
res = monte_carlo(cfg)
peak_traced = tracemalloc.get_traced_memory()[1]
tracemalloc.stop()
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"n": n, "chunk": chunk, "base_kib": base, "peak_kib": peak, "traced": peak_traced,
                  "n_t": res.dataset.sizes["time"], "ok": int((res.dataset["status"] == 0).sum())}))
"""


def machine() -> dict[str, str]:
    """CPU model, cores, RAM, load and date of this machine."""
    model = platform.processor() or platform.machine()
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        model = next(line.split(":", 1)[1].strip() for line in out.splitlines() if line.startswith("Model name"))
    except Exception:
        pass
    ram = ""
    try:
        kib = int(next(line.split()[1] for line in Path("/proc/meminfo").read_text().splitlines()
                       if line.startswith("MemTotal")))
        ram = f"{kib / 2**20:.1f} GiB"
    except Exception:
        pass
    load = " ".join(f"{x:.2f}" for x in os.getloadavg()) if hasattr(os, "getloadavg") else "?"
    return {"model": model, "cores": str(os.cpu_count()), "ram": ram, "load": load,
            "date": time.strftime("%Y-%m-%d %H:%M %Z"), "python": platform.python_version()}


def cpu_seconds() -> tuple[float, float]:
    """(busy CPU seconds of the whole machine, CPU seconds of this process and its children).

    Needs psutil (optional); without it both are NaN.  Their difference over a run is the CPU the
    machine's other jobs took from it, which explains throughputs below the core count.
    """
    try:
        import psutil
    except ImportError:
        return float("nan"), float("nan")
    t = psutil.cpu_times()
    busy = sum(t) - t.idle - getattr(t, "iowait", 0.0)
    me = psutil.Process()
    ours = 0.0
    for p in [me, *me.children(recursive=True)]:
        try:
            c = p.cpu_times()
            ours += c.user + c.system
        except psutil.Error:
            pass
    return busy, ours


def throughput(samples: int, chunks: list[int], repeat: int, dask: bool) -> list[dict[str, object]]:
    """Best wall time and throughput per (executor, workers, chunk size).

    Every executor is started and warmed up first; the repeats then go round-robin over all the
    configurations, so that a burst of load from other jobs does not hit one configuration only.
    """
    import numpy as np

    from stewart_uq.montecarlo import MonteCarloConfig, monte_carlo
    from stewart_uq.runner import ProcessExecutor, SerialExecutor, ThreadExecutor

    base = MonteCarloConfig(speeds=(1.0,), n_samples=samples, n_paths=0, seed=1)
    setups: list[tuple[str, int, object]] = [("serial", os.cpu_count() or 1, SerialExecutor()),
                                             ("threads", 2, ThreadExecutor(2)),
                                             ("processes", 1, ProcessExecutor(1)),
                                             ("processes", 2, ProcessExecutor(2))]
    if dask:
        from stewart_uq.runner import DaskExecutor

        setups.append(("dask", 2, DaskExecutor(workers=2)))
    for _, workers, ex in setups:
        # warm-up: start the workers, load the kernels (one-sample and SIMD-block paths) in each
        monte_carlo(base.replace(n_samples=max(2 * workers, 2), chunk_size=1), executor=ex)
        monte_carlo(base.replace(n_samples=64 * workers, chunk_size=64), executor=ex)
    walls: dict[tuple[int, int], list[float]] = {}
    loads: dict[tuple[int, int], list[float]] = {}
    reference = None
    sim_s = 0.0
    for rep in range(repeat):
        for i, (name, workers, ex) in enumerate(setups):
            for chunk in chunks:
                busy0, ours0 = cpu_seconds()
                t = time.perf_counter()
                res = monte_carlo(base.replace(chunk_size=chunk), executor=ex)
                wall = time.perf_counter() - t
                busy1, ours1 = cpu_seconds()
                others = max(0.0, (busy1 - busy0) - (ours1 - ours0)) / wall  # cores used by other jobs
                walls.setdefault((i, chunk), []).append(wall)
                loads.setdefault((i, chunk), []).append(others)
                rmse = res.dataset["rmse"].values
                reference = rmse if reference is None else reference
                assert np.array_equal(rmse, reference, equal_nan=True), "results differ between runs"
                sim_s = samples * float(res.dataset["time"].values[-1])
                print(f"[{rep + 1}/{repeat}] {name:>9} x{workers} chunk {chunk:4d}: {wall:7.2f} s  "
                      f"{sim_s / wall:7.1f} sim-s/s  (other jobs: {others:.2f} cores)", flush=True)
    rows: list[dict[str, object]] = []
    for i, (name, workers, ex) in enumerate(setups):
        for chunk in chunks:
            w = walls[(i, chunk)]
            best = int(np.argmin(w))
            wall = w[best]
            rows.append({"executor": name, "workers": workers, "chunk": chunk,
                         "chunks": -(-samples // chunk), "wall": wall, "median": float(np.median(w)),
                         "sims_per_s": samples / wall, "throughput": sim_s / wall,
                         "others_best": loads[(i, chunk)][best], "others_mean": float(np.mean(loads[(i, chunk)]))})
        ex.close()  # type: ignore[attr-defined]
    return rows


def memory(counts: list[int], chunk: int) -> list[dict[str, float]]:
    """Peak RSS growth and traced peak of a fresh process per sample count."""
    rows = []
    for n in counts:
        out = subprocess.run([sys.executable, "-c", _MEMORY_CHILD, str(n), str(chunk)], capture_output=True,
                             text=True, check=True).stdout
        r = json.loads(out.strip().splitlines()[-1])
        rows.append(r)
        print(f"memory n = {n:6d}: RSS baseline {r['base_kib'] / 1024:7.1f} MiB, peak {r['peak_kib'] / 1024:7.1f} "
              f"MiB (+{(r['peak_kib'] - r['base_kib']) / 1024:.1f}), traced peak {r['traced'] / 2**20:.2f} MiB",
              flush=True)
    return rows


def markdown(info: dict[str, str], cmd: str, tp: list[dict[str, object]], mem: list[dict[str, float]],
             load_after: str, samples: int) -> str:
    """The BENCHMARKS.md section."""
    lines = ["## Scaling: executors, workers, chunk size", "",
             f"Command: `{cmd}`", "",
             f"Machine: {info['model']}, {info['cores']} cores, {info['ram']} RAM, Python {info['python']}; "
             f"{info['date']}.  Load average (1, 5, 15 min) {info['load']} before, {load_after} after: other "
             "CPU-heavy jobs were running on this machine, so absolute figures are pessimistic and noisy "
             "(compare the best times).", ""]
    if tp:
        lines += [f"Monte Carlo, circle at Vmax = 1 m/s, {samples} samples (one speed, 0.79 s simulated each); "
                  "throughput in simulated seconds per wall second.  *serial*: this process, one chunk at a "
                  "time on the drivers' threads (parallel from 2 samples per chunk); *threads*: a pool of "
                  "threads of this process, one chunk and one driver thread each; *processes*: a local pool, "
                  "one driver thread per worker.  Repeats go round-robin over the configurations; best and median of "
                  "the repeats.  Every run's RMSE is identical to the bit.", "",
                  "| executor | workers | chunk size | chunks | best wall [s] | median [s] | runs/s | "
                  "sim-s / wall-s | other jobs' CPU, best run / mean [cores] |",
                  "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for r in tp:
            w = "all cores" if r["executor"] == "serial" else str(r["workers"])
            lines.append(f"| {r['executor']} | {w} | {r['chunk']} | {r['chunks']} | {r['wall']:.2f} | "
                         f"{r['median']:.2f} | {r['sims_per_s']:.1f} | {r['throughput']:.1f} | "
                         f"{r['others_best']:.2f} / {r['others_mean']:.2f} |")
        lines.append("")
    if mem:
        lines += ["Memory: one fresh process per sample count, short circle (Vmax = 2 m/s, 20 ms settle, "
                  f"{mem[0]['n_t']} output samples), chunks of {mem[0]['chunk']}, default reduced outputs.", "",
                  "| samples | RSS after warm-up [MiB] | peak RSS [MiB] | growth [MiB] | traced numpy peak [MiB] |",
                  "|---:|---:|---:|---:|---:|"]
        for r in mem:
            lines.append(f"| {r['n']} | {r['base_kib'] / 1024:.1f} | {r['peak_kib'] / 1024:.1f} | "
                         f"{(r['peak_kib'] - r['base_kib']) / 1024:.1f} | {r['traced'] / 2**20:.2f} |")
        if len(mem) >= 2:
            a, b = mem[0], mem[-1]
            slope = (b["traced"] - a["traced"]) / (b["n"] - a["n"])
            at_100k = a["traced"] + slope * (100_000 - a["n"])
            lines += ["", f"Slope of the traced peak: {slope:.0f} bytes per sample (the reduced outputs: six "
                      "scalars and a status per sample and speed, the design's values and unit coordinates); "
                      f"extrapolated traced peak at 100,000 samples: {at_100k / 2**20:.0f} MiB, of which "
                      f"{a['traced'] / 2**20:.1f} MiB is the fixed working set of a few chunks."]
        lines.append("")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--samples", type=int, default=195)
    ap.add_argument("--chunks", default="16,65,195")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--dask", action="store_true", help="also a dask LocalCluster of 2 workers")
    ap.add_argument("--memory", default="", help="sample counts of the memory runs, e.g. 500,2000,8000")
    ap.add_argument("--memory-chunk", type=int, default=100)
    ap.add_argument("--no-throughput", action="store_true")
    ap.add_argument("--md", default=None, help="write the Markdown section to this file")
    args = ap.parse_args()
    info = machine()
    print(f"machine: {info['model']}, {info['cores']} cores, {info['ram']}, load {info['load']}, {info['date']}")
    tp = [] if args.no_throughput else throughput(args.samples, [int(c) for c in args.chunks.split(",")],
                                                  args.repeat, args.dask)
    mem = memory([int(n) for n in args.memory.split(",")], args.memory_chunk) if args.memory else []
    load_after = " ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"load after: {load_after}")
    cmd = "python benchmarks/bench_scaling.py " + " ".join(sys.argv[1:])
    text = markdown(info, cmd.strip(), tp, mem, load_after, args.samples)
    if args.md:
        Path(args.md).write_text(text)
        print(f"wrote {args.md}")
    else:
        print(text)


if __name__ == "__main__":
    main()
