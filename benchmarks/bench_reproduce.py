"""Wall time of the full reproduction and its speedup over a per-sample SciPy ``solve_ivp`` loop.

    python benchmarks/bench_reproduce.py [--quick] [--cold] [--out DIR]

Runs ``stewart-uq reproduce`` in a fresh subprocess (numba's cache as it is on disk; with ``--cold``, a
first run on an empty cache and then a cached one), reports the wall time per stage, the simulated seconds
and the closed-loop throughput,
then times ``simulate(..., method="scipy")`` (the same closed loop, adaptive DOP853, one sample at a time)
on a few runs of the same study and extrapolates the baseline's wall time for the whole reproduction.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def simulated_seconds(out: Path) -> float:
    """Sum over every simulation of the reproduction of its simulated time [s]."""
    import xarray as xr

    total = 0.0
    conv = xr.open_dataset(out / "convergence.nc", engine="h5netcdf")
    cfg = json.loads(conv.attrs["config"])
    from stewart_uq.study import TrajectorySpec

    spec = TrajectorySpec.from_dict(cfg["trajectory"])
    total += conv.sizes["n"] * spec.at_speed(float(conv.attrs["speed"])).t_end
    for name in ("circle", "rotation"):
        mc = xr.open_dataset(out / f"montecarlo_{name}.nc", engine="h5netcdf")
        spec = TrajectorySpec.from_dict(json.loads(mc.attrs["config"])["trajectory"])
        total += mc.sizes["sample"] * sum(spec.at_speed(float(s)).t_end for s in mc["speed"].values)
        sens = xr.open_dataset(out / f"sensitivity_{name}.nc", engine="h5netcdf")
        scfg = json.loads(sens.attrs["config"])
        spec = TrajectorySpec.from_dict(scfg["trajectory"])
        total += sens.sizes["run"] * spec.at_speed(float(scfg["speed"])).t_end
    return total


def scipy_baseline_rate(n_runs: int = 2) -> float:
    """Simulated seconds per wall second of the per-sample SciPy loop (circle at 1 m/s, Table 2 samples)."""
    import stewart_uq as su

    NOMINAL = su.RobotParameters.paper()  # the controller's model: the paper's robot
    traj = su.Circle(vmax=1.0)
    plants = su.sample(su.UncertaintyModel.paper(), n_runs, seed=1).params
    su.simulate(traj, plants[0:1], controller_model=NOMINAL, method="scipy", t_end=0.01)  # compile
    t = time.perf_counter()
    su.simulate(traj, plants, controller_model=NOMINAL, method="scipy")
    wall = time.perf_counter() - t
    return n_runs * traj.t_end / wall


def run_once(out: Path, quick: bool, env: dict[str, str]) -> tuple[float, dict[str, float]]:
    """Wall time of one ``stewart-uq reproduce`` process [s] and its stage timings (``timings.json``)."""
    cmd = [sys.executable, "-m", "stewart_uq.cli", "reproduce", "--out", str(out), "--quiet"]
    if quick:
        cmd.append("--quick")
    t = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env={**os.environ, "MPLBACKEND": "Agg", **env})
    wall = time.perf_counter() - t
    return wall, json.loads((out / "timings.json").read_text())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default=None)
    ap.add_argument("--cold", action="store_true",
                    help="first run on an empty numba cache (a new NUMBA_CACHE_DIR), then a cached run on it")
    ap.add_argument("--baseline-runs", type=int, default=2)
    args = ap.parse_args()
    out = Path(args.out or tempfile.mkdtemp(prefix="bench_reproduce_"))
    if args.cold:
        cache = tempfile.mkdtemp(prefix="bench_reproduce_numba_")
        runs = [("first run (empty cache)", "first", {"NUMBA_CACHE_DIR": cache}),
                ("cached", "cached", {"NUMBA_CACHE_DIR": cache})]
    else:
        runs = [("cache as it is", "run", {})]
    print(f"machine: {platform.machine()} {platform.processor()}, {os.cpu_count()} cores; "
          f"date {time.strftime('%Y-%m-%d %H:%M')} UTC; load average {os.getloadavg()[0]:.2f}")
    for label, sub, env in runs:
        run_out = out / sub
        if run_out.exists():  # a folder of an earlier run would be resumed from its checkpoints
            raise SystemExit(f"{run_out} exists: give a new --out")
        wall, timings = run_once(run_out, args.quick, env)
        stages = ", ".join(f"{k} {v:.1f}" for k, v in timings.items() if k != "total")
        print(f"reproduce{' --quick' if args.quick else ''}, {label}: wall {wall:.1f} s (process incl. imports); "
              f"report total {timings['total']:.1f} s ({stages}); load average {os.getloadavg()[0]:.2f}")
    claims = json.loads((run_out / "claims.json").read_text())
    sim_s = simulated_seconds(run_out)
    print(f"{sim_s:.0f} simulated seconds, {sim_s / wall:.0f} simulated s per wall s (last run), {len(claims)} claims")
    base = scipy_baseline_rate(args.baseline_runs)
    print(f"SciPy solve_ivp per-sample baseline: {base:.2f} simulated s per wall s -> "
          f"{sim_s / base:.0f} s for the same work; speedup {sim_s / base / wall:.0f}x")


if __name__ == "__main__":
    main()
