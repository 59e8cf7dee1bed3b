#!/usr/bin/env python
"""Time-step convergence of the tracking RMSE (paper eq. 14) under parameter uncertainty.

For the circle and the rotation at the fastest speed of interest (circle Vmax = 1.0 m/s by default;
the rotation at the same motion time T), ``--n`` Latin hypercube samples of
``UncertaintyModel.paper()`` (Table 2) are simulated with the fixed-step RK4 integrator at each
``--dts`` and at a fine reference step ``--ref-dt``.  For every step the script reports, over the
samples, the largest relative deviation of the RMSE from the reference,
``max_i |RMSE_dt,i - RMSE_ref,i| / RMSE_ref,i``, next to the spread of the reference RMSE across the
samples (its standard deviation, absolute and relative to the mean): an integration error well below the
spread cannot change the uncertainty or sensitivity results.

Two RMSE grids are reported:

* ``metric``: the RMSE of docs/conventions.md (output every 1 ms over ``[0, T + settle]``).  It needs
  ``output_dt = 1 ms`` to be a multiple of ``dt``, so it exists only for ``dt <= 1 ms`` (dt dividing 1 ms).
* ``common``: the RMSE on a 4 ms grid shared by every step (default ``--common-dt``; each run records
  every 1 ms, or every step when dt does not divide 1 ms, and is subsampled), which isolates the integration error for the coarse steps
  (2 and 4 ms) that cannot record every 1 ms.

The reference itself is checked against SciPy's adaptive DOP853 (``method="scipy"``, rtol 1e-11,
atol 1e-13) on the first ``--check-scipy`` samples.  The perfect-model floor (plant == controller model) at each dt is printed too.  Every run is integrated
up to a common end time (``T + settle`` rounded up to the common grid); the metric uses the samples up to
the default end ``T + settle`` only, so it is exactly the metric of ``simulate`` with default arguments.

The script writes nothing unless ``--out`` is given (a CSV file of the table).

Example::

    python scripts/dt_convergence.py                  # the study of docs/validation.md
    python scripts/dt_convergence.py --n 50 --seed 7 --out dt_convergence.csv
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np

import stewart_uq as su
from stewart_uq.resolution import UnresolvedStepWarning
from stewart_uq.trajectory import Circle, Rotation

NOMINAL = su.RobotParameters.paper()  # the controller's model: the paper's robot

METRIC_DT = 1e-3  # output interval of the metric (docs/conventions.md) [s]


def rmse_rows(error: np.ndarray) -> np.ndarray:
    """RMSE of docs/conventions.md, (1/6) sum_i sqrt(mean_t e_i^2), of errors (n, n_t, 6) -> (n,)."""
    return np.sqrt(np.mean(error * error, axis=-2)).mean(axis=-1)


def run(traj, plants, dt: float, t_end: float, common_dt: float, n_metric: int) -> dict:
    """Simulate at step ``dt``; RMSE on the metric grid (if dt divides 1 ms) and on the common grid."""
    k_out = round(METRIC_DT / dt)
    # record every 1 ms when dt divides 1 ms, else every step (dt = 2, 4 ms)
    out_dt = METRIC_DT if k_out >= 1 and abs(k_out * dt - METRIC_DT) <= 1e-9 * METRIC_DT else dt
    t0 = time.perf_counter()
    with warnings.catch_warnings():  # the coarse steps are flagged 'unresolved' on purpose: measured here
        warnings.simplefilter("ignore", UnresolvedStepWarning)
        res = su.simulate(traj, plants, controller_model=NOMINAL, dt=dt, output_dt=out_dt, t_end=t_end)
    wall = time.perf_counter() - t0
    if not np.all((res.status == su.Status.OK) | (res.status == su.Status.UNRESOLVED)):
        raise RuntimeError(f"{traj.name}: dt = {dt} s: samples failed: {res.status_names}")
    err = np.asarray(res.error)
    if err.ndim == 2:
        err = err[None]
    sub = round(common_dt / out_dt)
    if abs(sub * out_dt - common_dt) > 1e-12:
        raise ValueError(f"--common-dt = {common_dt} s must be a multiple of the output step {out_dt} s")
    out = {"common": rmse_rows(err[:, ::sub]), "wall": wall}
    metric_ok = abs(out_dt - METRIC_DT) < 1e-15
    out["metric"] = rmse_rows(err[:, :n_metric]) if metric_ok else None
    return out


def study(args: argparse.Namespace) -> list[dict]:
    circle = Circle(vmax=args.vmax)
    rotation = Rotation(duration=circle.duration)
    model = su.UncertaintyModel.paper()
    plants = su.sample(model, args.n, seed=args.seed).params
    nominal = su.RobotParameters.paper()
    rows: list[dict] = []
    for traj in (circle, rotation):
        if args.trajectory not in ("both", traj.name):
            continue
        t_default = traj.t_end
        n_metric = math.ceil(t_default / METRIC_DT - 1e-9) + 1  # as simulate() does
        t_end = args.common_dt * math.ceil(t_default / args.common_dt - 1e-9)
        ref = run(traj, plants, args.ref_dt, t_end, args.common_dt, n_metric)
        ref_floor = run(traj, nominal, args.ref_dt, t_end, args.common_dt, n_metric)
        # independent check of the reference: adaptive DOP853 (tight tolerances) on a few samples
        for i in range(min(args.check_scipy, args.n)):
            sc = su.simulate(traj, plants.sample(i), controller_model=NOMINAL, method="scipy", rtol=1e-11, atol=1e-13)
            if not sc.ok:
                raise RuntimeError(f"{traj.name}: DOP853 failed on sample {i}: {sc.status_names}")
            rel = abs(sc.rmse() - ref["metric"][i]) / ref["metric"][i]
            print(f"# {traj.name}: sample {i}: |RMSE(DOP853) - RMSE(RK4, {args.ref_dt * 1e3:g} ms)| / RMSE "
                  f"= {rel:.2e}", flush=True)
        for grid in ("metric", "common"):
            r = ref[grid]
            rows.append({
                "trajectory": traj.name, "grid": grid, "dt_ms": args.ref_dt * 1e3, "reference": True,
                "max_rel_err": 0.0, "mean_rel_err": 0.0, "max_abs_err": 0.0,
                "mean_rmse": float(r.mean()), "std_rmse": float(r.std(ddof=1)),
                "rel_std": float(r.std(ddof=1) / r.mean()), "floor": float(ref_floor[grid][0]),
                "wall_s": ref["wall"],
            })
        for dt in args.dts:
            res = run(traj, plants, dt, t_end, args.common_dt, n_metric)
            floor = run(traj, nominal, dt, t_end, args.common_dt, n_metric)
            for grid in ("metric", "common"):
                if res[grid] is None:
                    continue
                x, r = res[grid], ref[grid]
                d = np.abs(x - r)
                rows.append({
                    "trajectory": traj.name, "grid": grid, "dt_ms": dt * 1e3, "reference": False,
                    "max_rel_err": float(np.max(d / r)), "mean_rel_err": float(np.mean(d / r)),
                    "max_abs_err": float(np.max(d)), "mean_rmse": float(x.mean()),
                    "std_rmse": float(x.std(ddof=1)), "rel_std": float(x.std(ddof=1) / x.mean()),
                    "floor": float(floor[grid][0]), "wall_s": res["wall"],
                })
    return rows


def print_table(rows: list[dict], args: argparse.Namespace) -> None:
    circle = Circle(vmax=args.vmax)
    print(f"dt convergence of the RMSE: {args.n} LHS samples of UncertaintyModel.paper() (seed {args.seed}), "
          f"circle Vmax = {args.vmax} m/s and rotation wmax = {Rotation(duration=circle.duration).wmax:.4g} "
          f"rad/s (T = {circle.duration:.4f} s), reference dt = {args.ref_dt * 1e3:g} ms")
    print("grid 'metric': 1 ms output (docs/conventions.md), dt <= 1 ms only; grid 'common': "
          f"{args.common_dt * 1e3:g} ms output shared by all dt")
    head = (f"{'trajectory':<9} {'grid':<6} {'dt[ms]':>7} {'max rel err':>11} {'mean rel':>9} "
            f"{'max abs [m]':>11} {'mean RMSE [m]':>13} {'std RMSE [m]':>12} {'std/mean':>8} "
            f"{'floor [m]':>9} {'err/std':>8} {'wall[s]':>7}")
    print(head)
    print("-" * len(head))
    stds = {(r["trajectory"], r["grid"]): r["std_rmse"] for r in rows if r["reference"]}
    for r in rows:
        ratio = r["max_abs_err"] / stds[(r["trajectory"], r["grid"])]
        tag = " (ref)" if r["reference"] else ""
        print(f"{r['trajectory']:<9} {r['grid']:<6} {r['dt_ms']:>7.4g} {r['max_rel_err']:>11.3e} "
              f"{r['mean_rel_err']:>9.2e} {r['max_abs_err']:>11.3e} {r['mean_rmse']:>13.5e} "
              f"{r['std_rmse']:>12.4e} {r['rel_std']:>8.3f} {r['floor']:>9.2e} {ratio:>8.1e} "
              f"{r['wall_s']:>7.2f}{tag}")
    print("max rel err = max over samples of |RMSE_dt - RMSE_ref| / RMSE_ref; err/std = max abs err / std of "
          "the reference RMSE across samples; floor = RMSE of the perfect model (plant = controller model).")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--n", type=int, default=20, help="number of LHS samples (default 20)")
    p.add_argument("--seed", type=int, default=1, help="seed of the LHS design (default 1)")
    p.add_argument("--vmax", type=float, default=1.0, help="circle peak speed [m/s] (default 1.0)")
    p.add_argument("--dts", type=lambda s: [float(x) * 1e-3 for x in s.split(",")],
                   default=[4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4],
                   help="comma-separated steps [ms] (default 4,2,1,0.5,0.25)")
    p.add_argument("--ref-dt", type=lambda s: float(s) * 1e-3, default=1.25e-4,
                   help="reference step [ms] (default 0.125)")
    p.add_argument("--common-dt", type=lambda s: float(s) * 1e-3, default=4e-3,
                   help="output step of the grid shared by all dt [ms] (default 4)")
    p.add_argument("--check-scipy", type=int, default=2, metavar="K",
                   help="check the reference against adaptive DOP853 on the first K samples (default 2; "
                        "about 4 s each)")
    p.add_argument("--trajectory", choices=("both", "circle", "rotation"), default="both")
    p.add_argument("--out", type=Path, default=None, help="write the table to this CSV file")
    args = p.parse_args(argv)
    if args.n < 2:
        p.error(f"--n = {args.n} must be >= 2 (the spread needs two samples)")
    for dt in [*args.dts, args.ref_dt, args.common_dt]:
        if not (math.isfinite(dt) and dt > 0):
            p.error(f"time steps must be > 0, got {dt * 1e3:g} ms")
    for dt in args.dts:
        if dt <= args.ref_dt:
            p.error(f"--dts: {dt * 1e3:g} ms is not coarser than --ref-dt = {args.ref_dt * 1e3:g} ms")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    rows = study(args)
    print_table(rows, args)
    if args.out is not None:
        with open(args.out, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
