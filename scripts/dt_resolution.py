#!/usr/bin/env python
"""Calibration of the time-step resolution rule (``stewart_uq.resolution``) by dt halving.

For each case (circle speeds, rotation speeds, faster gains) ``--n`` Latin hypercube samples of
``UncertaintyModel.paper()`` are simulated with RK4 at each step of ``--dts`` and at a reference step
``dt_ref = min(--dts) / --refine``; the table gives, next to the two dimensionless numbers of the rule
(``dt * lambda``, the fastest closed-loop pole, and ``dt * omega``, the rate of the desired leg motion), the
worst-sample relative error of the RMSE (true RMS of eq. 14, 1 ms output),
``max_i |RMSE_dt,i - RMSE_ref,i| / RMSE_ref,i``, and the verdict of the rule.  A row is *consistent* when
the rule says resolved and the error is below ``--tol`` or the rule says unresolved (a flag of a case that
would have been accurate enough is conservative, not wrong; the table marks it).  The reference's own
accuracy is checked by the halving ``dt_ref`` -> ``dt_ref / 2`` on each case (column ``ref err``); the errors
are measured against ``dt_ref / 2``.

Example::

    python scripts/dt_resolution.py               # the table of docs/validation.md (about 15 s)
    python scripts/dt_resolution.py --n 4 --dts 1 # quicker
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings

import numpy as np

import stewart_uq as su
from stewart_uq.resolution import LOOP_MAX, MOTION_MAX
from stewart_uq.trajectory import Circle, Rotation


def cases(quick: bool) -> list[tuple[str, object, su.Gains]]:
    g80 = su.Gains.paper()
    out: list[tuple[str, object, su.Gains]] = []
    vs = (0.2, 1.0, 5.0, 20.0, 50.0) if quick else (0.2, 0.5, 1.0, 2.0, 3.0, 5.0, 10.0, 20.0, 30.0, 50.0, 100.0)
    for v in vs:
        out.append((f"circle vmax={v:g}", Circle(vmax=v), g80))
    for v in (0.2, 1.0, 5.0, 20.0, 50.0) if quick else (0.2, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0):
        traj = Rotation(duration=Circle(vmax=v).duration)
        out.append((f"rotation wmax={traj.wmax:.3g}", traj, g80))
    for wr in (160.0, 320.0, 640.0) if quick else (160.0, 240.0, 320.0, 480.0, 640.0, 1000.0):
        out.append((f"circle vmax=0.5 wr={wr:g}", Circle(vmax=0.5), su.Gains.from_poles(wr, 1.0)))
    # both numbers at their bounds at dt = 1 ms (wr = 160 rad/s; dt * omega = 0.1)
    g160 = su.Gains.from_poles(160.0, 1.0)
    out.append(("circle vmax=5.68 wr=160", Circle(vmax=5.68), g160))
    out.append(("rotation wmax=24.4 wr=160", Rotation(wmax=24.4), g160))
    # other damping: complex poles (xi < 1) and a fast real pole (xi > 1)
    out.append(("circle vmax=1 wr=160 xi=0.5", Circle(vmax=1.0), su.Gains.from_poles(160.0, 0.5)))
    out.append(("circle vmax=1 wr=60 xi=1.5", Circle(vmax=1.0), su.Gains.from_poles(60.0, 1.5)))
    return out


def rmse_of(traj, plants, gains, dt):  # type: ignore[no-untyped-def]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = su.simulate(traj, plants, controller_model=su.RobotParameters.paper(), gains=gains, dt=dt, record_pose=False)
    st = np.asarray(res.status)
    e = np.asarray(res.error)
    # the raw RMSE (also of flagged samples): the rule's verdict is what is being calibrated
    r = np.sqrt(np.mean(e * e, axis=-2)).mean(axis=-1)
    r = np.where((st == su.Status.OK) | (st == su.Status.UNRESOLVED), r, np.nan)
    return r, res.stats


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--n", type=int, default=8, help="LHS samples of UncertaintyModel.paper() (default 8)")
    p.add_argument("--seed", type=int, default=1, help="seed of the design (default 1)")
    p.add_argument("--dts", type=lambda s: [float(x) * 1e-3 for x in s.split(",")], default=[1e-3, 5e-4],
                   help="steps [ms], each dividing 1 ms (default 1,0.5)")
    p.add_argument("--refine", type=int, default=8, help="reference step = min(dts) / refine (default 8)")
    p.add_argument("--tol", type=float, default=0.03, help="accuracy the rule promises (default 0.03)")
    p.add_argument("--quick", action="store_true", help="fewer cases")
    args = p.parse_args(argv)
    plants = su.sample(su.UncertaintyModel.paper(), args.n, seed=args.seed).params
    dt_ref = min(args.dts) / args.refine
    print(f"resolution rule: (dt*lambda/{LOOP_MAX:g})^4 + (dt*omega/{MOTION_MAX:g})^4 <= 1; {args.n} LHS samples "
          f"(seed {args.seed}); reference dt = {dt_ref * 1e3:g} ms; tol = {args.tol:g}")
    head = (f"{'case':<28} {'dt[ms]':>6} {'dt*lam':>7} {'dt*omg':>8} {'max rel err':>11} {'ref err':>8} "
            f"{'rule':>10} {'':>12}")
    print(head)
    print("-" * len(head))
    bad = 0
    t0 = time.perf_counter()
    for name, traj, gains in cases(args.quick):
        ref, _ = rmse_of(traj, plants, gains, dt_ref)
        ref2, _ = rmse_of(traj, plants, gains, dt_ref / 2)
        ref_err = float(np.nanmax(np.abs(ref - ref2) / ref2))
        for dt in args.dts:
            x, st = rmse_of(traj, plants, gains, dt)
            err = float(np.nanmax(np.abs(x - ref2) / ref2)) if np.isfinite(x).any() else float("nan")
            resolved = bool(st["resolved"])
            if resolved and not err <= args.tol:
                note = "MISSED"
                bad += 1
            elif not resolved and err <= args.tol:
                note = "conservative"
            else:
                note = ""
            print(f"{name:<28} {dt * 1e3:>6.3g} {st['dt_loop']:>7.3f} {st['dt_motion']:>8.4f} {err:>11.3e} "
                  f"{ref_err:>8.1e} {'resolved' if resolved else 'FLAGGED':>10} {note:>12}", flush=True)
    print(f"{bad} cases resolved by the rule but off by more than {args.tol:g}; "
          f"{time.perf_counter() - t0:.0f} s")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
