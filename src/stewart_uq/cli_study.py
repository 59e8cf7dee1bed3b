"""``stewart-uq montecarlo``, ``convergence`` and ``sensitivity``: thin wrappers over the library."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from .config import StudyFile, load_study, parse_speeds
from .runner import write_netcdf_atomic


def pick(cli_value: Any, table: dict[str, Any], key: str, default: Any) -> Any:
    """CLI value if given, else the study file's, else the default."""
    if cli_value is not None:
        return cli_value
    return table.get(key, default)


def study_with_cli(args: argparse.Namespace) -> StudyFile:
    """The study file with ``--trajectory`` applied."""
    study = load_study(getattr(args, "config", None))
    if getattr(args, "trajectory", None) is not None:
        import dataclasses

        study = dataclasses.replace(study, trajectory=dataclasses.replace(study.trajectory, kind=args.trajectory))
    return study


def executor_from(args: argparse.Namespace, study: StudyFile) -> Any:
    """Build the executor named by ``--executor`` / ``[run]``."""
    from .runner import make_executor

    kind = pick(getattr(args, "executor", None), study.run, "executor", "threads")
    workers = pick(getattr(args, "workers", None), study.run, "workers", None)
    scheduler = pick(getattr(args, "scheduler", None), study.run, "scheduler", None)
    return make_executor(kind, workers=workers, scheduler=scheduler)


def save_figure(fig: Any, out: Path, stem: str) -> list[Path]:
    """Write a figure as PNG and SVG; returns the paths."""
    import matplotlib.pyplot as plt

    paths = [out / f"{stem}.png", out / f"{stem}.svg"]
    fig.savefig(paths[0], dpi=130)
    fig.savefig(paths[1])
    plt.close(fig)
    return paths


def mc_config(study: StudyFile, args: argparse.Namespace | None = None, **override: Any) -> Any:
    """MonteCarloConfig from the study file, CLI arguments and explicit overrides."""
    from .montecarlo import MonteCarloConfig

    t = study.montecarlo
    a = args if args is not None else argparse.Namespace()
    speeds = getattr(a, "speeds", None)
    run_chunk = study.run.get("chunk_size")
    kw = {
        "trajectory": study.trajectory,
        "speeds": parse_speeds(speeds if speeds is not None else t.get("speeds", (0.2, 0.4, 0.6, 0.8, 1.0))),
        "n_samples": int(pick(getattr(a, "samples", None), t, "samples", 195)),
        "seed": int(pick(getattr(a, "seed", None), t, "seed", 1)),
        "uncertainty": study.uncertainty,
        "sampling": pick(getattr(a, "sampling", None), t, "sampling", "lhs"),
        "simulation": _sim_with_cli(study, a),
        "series_speed": int(t.get("series_speed", -1)),
        "keep_series": bool(getattr(a, "keep_series", False) or t.get("keep_series", False)),
        "n_paths": int(t.get("paths", 20)),
        "chunk_size": int(pick(getattr(a, "chunk_size", None), t, "chunk_size", run_chunk or 65)),
    }
    kw.update(override)
    return MonteCarloConfig(**kw)


def _sim_with_cli(study: StudyFile, a: argparse.Namespace) -> Any:
    import dataclasses

    sim = study.simulation
    if getattr(a, "dt", None) is not None:
        sim = dataclasses.replace(sim, dt=float(a.dt))
    return sim


def _run_mc(args: argparse.Namespace) -> int:
    from .montecarlo import monte_carlo

    study = study_with_cli(args)
    cfg = mc_config(study, args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    ex = executor_from(args, study)
    try:
        res = monte_carlo(cfg, executor=ex, out=out, overwrite=args.overwrite, progress=not args.quiet)
    finally:
        ex.close()
    res.to_netcdf(out / "montecarlo.nc")
    kind = cfg.trajectory.kind
    save_figure(res.plot_rmse(), out, f"rmse_envelope_{kind}")
    save_figure(res.plot_forces(), out, f"force_envelope_{kind}")
    save_figure(res.plot_paths(), out, f"paths_{kind}")
    text = res.summary()
    (out / "summary.txt").write_text(text + "\n")
    print(text)
    print(f"wrote {out}")
    return 0


def _run_conv(args: argparse.Namespace) -> int:
    from .montecarlo import convergence_study

    study = study_with_cli(args)
    t = study.convergence
    # [convergence] seed, sampling, chunk_size: below the command line, above [montecarlo]
    over = {k: t[k] for k in ("seed", "sampling", "chunk_size") if k in t and getattr(args, k, None) is None}
    cfg = mc_config(study, args, **over)
    speed = pick(args.speed, t, "speed", None)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    ex = executor_from(args, study)
    try:
        res = convergence_study(cfg, n_max=int(pick(args.n_max, t, "n_max", 1000)), speed=speed,
                                tol=float(pick(args.tol, t, "tol", 0.01)), executor=ex, out=out,
                                overwrite=args.overwrite, progress=not args.quiet)
    finally:
        ex.close()
    write_netcdf_atomic(res.to_xarray(), out / "convergence.nc")
    save_figure(res.plot(), out, f"convergence_{cfg.trajectory.kind}")
    (out / "summary.txt").write_text(res.summary() + "\n")
    print(res.summary())
    print(f"wrote {out}")
    return 0


def sens_config(study: StudyFile, args: argparse.Namespace | None = None, **override: Any) -> Any:
    """SensitivityConfig from the study file, CLI arguments and explicit overrides."""
    from .sensitivity import SensitivityConfig

    t = study.sensitivity
    a = args if args is not None else argparse.Namespace()
    default_speed = 1.0 if study.trajectory.kind == "circle" else 4.10113
    kw = {
        "trajectory": study.trajectory,
        "speed": float(pick(getattr(a, "speed", None), t, "speed", default_speed)),
        "n": int(pick(getattr(a, "samples", None), t, "samples", 195)),
        "output": pick(getattr(a, "output", None), t, "output", "rmse"),
        "scheme": pick(getattr(a, "scheme", None), t, "scheme", "total"),
        "sampling": pick(getattr(a, "sampling", None), t, "sampling", "lhs"),
        "seed": int(pick(getattr(a, "seed", None), t, "seed", 1)),
        "bootstrap": int(pick(getattr(a, "bootstrap", None), t, "bootstrap", 1000)),
        "confidence": float(t.get("confidence", 0.95)),
        "uncertainty": study.uncertainty,
        "simulation": _sim_with_cli(study, a),
        "chunk_size": int(pick(getattr(a, "chunk_size", None), t, "chunk_size",
                               study.run.get("chunk_size", 195))),
    }
    kw.update(override)
    return SensitivityConfig(**kw)


def _run_sens(args: argparse.Namespace) -> int:
    from .sensitivity import robot_sensitivity

    study = study_with_cli(args)
    cfg = sens_config(study, args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    ex = executor_from(args, study)
    try:
        res = robot_sensitivity(cfg, executor=ex, out=out, overwrite=args.overwrite, progress=not args.quiet)
    finally:
        ex.close()
    kind = cfg.trajectory.kind
    write_netcdf_atomic(res.to_xarray(), out / f"sensitivity_{kind}.nc")
    write_indices_csv(res, out / f"sensitivity_{kind}.csv")
    save_figure(res.plot(), out, f"sobol_{kind}")
    save_figure(res.convergence.plot(), out, f"sobol_convergence_{kind}")
    text = (f"{kind} at {cfg.trajectory.speed_name} = {cfg.speed:.4g}: {cfg.n_runs} runs "
            f"({res.attrs['n_failed_runs']} failed)\n" + res.table())
    (out / "summary.txt").write_text(text + "\n")
    print(text)
    print(f"wrote {out}")
    return 0


def write_indices_csv(res: Any, path: Path) -> None:
    """The indices as CSV: parameter, total, total_conf[, first, first_conf]."""
    r = res.indices
    header = "parameter,total,total_conf" + (",first,first_conf" if r.first is not None else "")
    rows = [header]
    for i, name in enumerate(r.names):
        row = f"{name},{r.total[i]:.6g},{r.total_conf[i]:.6g}"
        if r.first is not None and r.first_conf is not None:
            row += f",{r.first[i]:.6g},{r.first_conf[i]:.6g}"
        rows.append(row)
    path.write_text("\n".join(rows) + "\n")


def add_run_options(p: argparse.ArgumentParser) -> None:
    """Options shared by all study commands."""
    p.add_argument("--config", default=None, help="TOML study file (see stewart_uq.config)")
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--dt", type=float, default=None, help="RK4 step [s]")
    p.add_argument("--executor", choices=["serial", "threads", "processes", "dask"], default=None,
                   help="what runs the chunks (default: threads, one chunk per core)")
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler (tcp://host:port)")
    p.add_argument("--chunk-size", dest="chunk_size", type=int, default=None, help="samples per chunk")
    p.add_argument("--overwrite", action="store_true", help="discard checkpoints of another configuration")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def register(sub: Any) -> None:
    """Add the study commands to the CLI."""
    p = sub.add_parser("montecarlo", help="Monte Carlo speed sweep: RMSE and force envelopes (Figs. 4-7)")
    p.add_argument("--trajectory", choices=["circle", "rotation"], default=None)
    p.add_argument("--speeds", default=None, help="'start:stop:count' or 'a,b,c' [m/s or rad/s]")
    p.add_argument("--samples", type=int, default=None)
    p.add_argument("--sampling", choices=["lhs", "random", "sobol"], default=None)
    p.add_argument("--keep-series", dest="keep_series", action="store_true",
                   help="keep every sample's force and error time series (memory grows with the samples)")
    p.add_argument("--out", default="out/montecarlo")
    add_run_options(p)
    p.set_defaults(func=_run_mc)

    p = sub.add_parser("convergence", help="convergence of the RMSE statistics with the sample count")
    p.add_argument("--trajectory", choices=["circle", "rotation"], default=None)
    p.add_argument("--speed", type=float, default=None)
    p.add_argument("--n-max", dest="n_max", type=int, default=None)
    p.add_argument("--tol", type=float, default=None)
    p.add_argument("--sampling", choices=["lhs", "random", "sobol"], default=None)
    p.add_argument("--out", default="out/convergence")
    add_run_options(p)
    p.set_defaults(func=_run_conv, samples=None, speeds=None)

    p = sub.add_parser("sensitivity", help="Sobol indices of the tracking RMSE (Figs. 8-9)")
    p.add_argument("--trajectory", choices=["circle", "rotation"], default=None)
    p.add_argument("--speed", type=float, default=None)
    p.add_argument("--samples", type=int, default=None)
    p.add_argument("--scheme", choices=["total", "first-and-total"], default=None)
    p.add_argument("--output", default=None, help="rmse, rmse_literal, peak_error, peak_force, "
                   "peak_position_error, peak_orientation_error")
    p.add_argument("--sampling", choices=["lhs", "random", "sobol"], default=None)
    p.add_argument("--bootstrap", type=int, default=None)
    p.add_argument("--out", default="out/sensitivity")
    add_run_options(p)
    p.set_defaults(func=_run_sens)
