"""``stewart-uq simulate``: the nominal robot and one perturbed sample along a trajectory."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from .runner import write_netcdf_atomic


def make_trajectory(kind: str, speed: float | None) -> Any:
    """Circle (speed = Vmax [m/s]) or rotation (speed = wmax [rad/s]) with the MODEL.md defaults."""
    from .trajectory import Circle, Rotation

    if kind == "circle":
        return Circle(vmax=0.6 if speed is None else speed)
    if kind == "rotation":
        return Rotation(wmax=2.41577 / 0.98175 if speed is None else speed)
    raise ValueError(f"--trajectory {kind!r} is not one of 'circle', 'rotation'")


def _run(args: argparse.Namespace) -> int:
    from .params import RobotParameters
    from .simulate import simulate
    from .uncertainty import UncertaintyModel, sample

    traj = make_trajectory(args.trajectory, args.speed)
    nominal = RobotParameters.paper()
    perturbed = sample(UncertaintyModel.paper(), 1, seed=args.seed).params
    plants = RobotParameters.stack([nominal, perturbed])
    res = simulate(traj, plants, dt=args.dt)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    ds = res.to_xarray()
    ds = ds.assign_coords(sample=["nominal", "perturbed"])
    if args.format == "netcdf":
        write_netcdf_atomic(ds, out / "simulation.nc")
    else:
        rows = [res.time]
        names = ["t"]
        for i, label in enumerate(("nominal", "perturbed")):
            for leg in range(6):
                rows.append(res.error[i, :, leg])
                names.append(f"{label}_error_{leg + 1}")
            for leg in range(6):
                rows.append(res.forces[i, :, leg])
                names.append(f"{label}_force_{leg + 1}")
        np.savetxt(out / "simulation.csv", np.column_stack(rows), delimiter=",", header=",".join(names),
                   comments="", fmt="%.10g")
    from .plots import plot_simulation

    fig = plot_simulation(res, sample=1)
    fig.savefig(out / "simulation.png", dpi=120)
    rm = np.atleast_1d(res.rmse())
    print(f"{traj.name}: peak speed {traj.peak_speed:.4g}, T = {traj.duration:.4g} s, dt = {args.dt:g} s")
    print(f"  RMSE nominal = {rm[0]:.4e} m, perturbed = {rm[1]:.4e} m; status {res.status_names}")
    print(f"  wrote {out}")
    return 0


def register(sub: Any) -> None:
    """Add ``simulate`` to the CLI."""
    from .simulate import DEFAULT_DT

    p = sub.add_parser("simulate", help="simulate the nominal robot and one perturbed sample")
    p.add_argument("--trajectory", choices=["circle", "rotation"], default="circle")
    p.add_argument("--speed", type=float, default=None,
                   help="peak speed: Vmax [m/s] for the circle, wmax [rad/s] for the rotation")
    p.add_argument("--dt", type=float, default=DEFAULT_DT, help="RK4 step [s]")
    p.add_argument("--seed", type=int, default=1, help="seed of the perturbed sample")
    p.add_argument("--format", choices=["netcdf", "csv"], default="netcdf")
    p.add_argument("--out", default="out/simulate")
    p.set_defaults(func=_run)
