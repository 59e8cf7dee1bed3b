"""The sub-commands: each maps its flags to dotted keys of the study specification and calls the library."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
from typing import Any

from ..study import (
    ConvergenceSpec,
    MonteCarloSpec,
    ReproduceSpec,
    RunSpec,
    SensitivitySpec,
    SimulateSpec,
    SimulationSpec,
    Study,
    TolerancesSpec,
    load_study,
)


# ----------------------------------------------------------------------------- flags -> overrides
@dataclasses.dataclass(frozen=True)
class Flag:
    """A command-line flag that overrides one key of the specification."""

    flag: str
    key: str  # dotted key of the specification, e.g. "montecarlo.samples"
    kwargs: dict[str, Any]


def _meta_help(table_cls: Any, name: str, text: str | None = None) -> str:
    """``meaning [unit] (default: ...)`` from the field's metadata."""
    f = {f.name: f for f in dataclasses.fields(table_cls)}[name]
    meta = f.metadata["spec"]
    default = meta.default_text if meta.default_text is not None else (
        ",".join(f"{x:g}" for x in f.default) if isinstance(f.default, tuple) else f.default)
    unit = f" [{meta.unit}]" if meta.unit and meta.unit != "-" else ""
    # argparse formats help with %: a literal % (e.g. "ci<1%") must be doubled
    return f"{text or meta.doc}{unit} (default: {default}; study file: [{table_cls.TABLE}] {name})".replace("%", "%%")


def _flag(flag: str, table_cls: Any, name: str, text: str | None = None, **kwargs: Any) -> Flag:
    kwargs.setdefault("help", _meta_help(table_cls, name, text))
    kwargs.setdefault("default", None)
    if kwargs.get("action") != "store_true":
        kwargs.setdefault("metavar", name.upper())
    return Flag(flag, f"{table_cls.TABLE}.{name}", kwargs)


def _dest(flag: str) -> str:
    return flag.lstrip("-").replace("-", "_")


def _add(p: argparse.ArgumentParser, flags: list[Flag]) -> None:
    for f in flags:
        p.add_argument(f.flag, dest=_dest(f.flag), **f.kwargs)
    p.set_defaults(flags=flags)


def overrides_from(args: argparse.Namespace) -> tuple[dict[str, Any], dict[str, str]]:
    """The specification keys the given flags set, and the flag of each (for messages)."""
    over: dict[str, Any] = {}
    origins: dict[str, str] = {}
    for f in getattr(args, "flags", []):
        value = getattr(args, _dest(f.flag), None)
        if value is None or (f.kwargs.get("action") == "store_true" and value is False):
            continue
        over[f.key] = value
        origins[f.key] = f.flag
    traj_file = getattr(args, "trajectory_file", None)
    if traj_file is not None:
        if over.get("trajectory.kind", "csv") != "csv":
            raise ValueError(f"--trajectory-file {traj_file} needs --trajectory csv (or no --trajectory), "
                             f"not --trajectory {over['trajectory.kind']}")
        over["trajectory.kind"] = "csv"
        over["trajectory.file"] = str(Path(traj_file).resolve())
        origins["trajectory.file"] = "--trajectory-file"
        origins.setdefault("trajectory.kind", "--trajectory-file")
    if "run.scheduler" in over and "run.executor" not in over:
        over["run.executor"] = "dask"  # a scheduler address selects Dask
        origins["run.executor"] = "--scheduler"
    return over, origins


def study_from(args: argparse.Namespace) -> Study:
    """The study of ``--config`` with the command's flags applied."""
    over, origins = overrides_from(args)
    return load_study(getattr(args, "config", None), over, origins)


#: Options that take a value which may start with "-" (a negative number or range).
VALUE_OPTIONS = ("--speeds", "--speed", "--seed", "--dt", "--output-dt", "--samples", "--chunk-size", "--workers", "--tol",
                 "--n-max", "--bootstrap", "--max-samples", "--series-stride")


def join_negative_values(argv: list[str]) -> list[str]:
    """``--speeds -0.2:1:3`` -> ``--speeds=-0.2:1:3``, so that argparse does not take the value for a flag."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        a = argv[i]
        if a in VALUE_OPTIONS and i + 1 < len(argv) and argv[i + 1].startswith("-") and \
                not argv[i + 1].startswith("--") and len(argv[i + 1]) > 1:
            out.append(f"{a}={argv[i + 1]}")
            i += 2
            continue
        out.append(a)
        i += 1
    return out


# ----------------------------------------------------------------------------- shared options
def _run_flags(seed_table: Any, chunk_table: Any) -> list[Flag]:
    flags = [
        _flag("--dt", SimulationSpec, "dt", type=float),
        _flag("--output-dt", SimulationSpec, "output_dt", type=float),
        _flag("--executor", RunSpec, "executor", choices=["serial", "threads", "processes", "dask"], metavar=None),
        _flag("--workers", RunSpec, "workers", type=int),
        _flag("--scheduler", RunSpec, "scheduler", metavar="ADDRESS",
              text="address of an existing Dask scheduler, tcp://HOST:PORT (selects --executor dask)"),
    ]
    if seed_table is not None:
        flags.append(_flag("--seed", seed_table, "seed", type=int))
    if chunk_table is not None:
        flags.append(_flag("--chunk-size", chunk_table, "chunk_size", type=int))
    return flags


def _common(p: argparse.ArgumentParser, *, config: bool = True, out: str, study: bool = True) -> None:
    if config:
        p.add_argument("--config", default=None, metavar="FILE",
                       help="TOML study file (see docs/study-file.md; `stewart-uq init FILE` writes one)")
    p.add_argument("--out", default=out, metavar="DIR", help=f"output folder (default: {out})")
    if study:
        p.add_argument("--overwrite", action="store_true",
                       help="discard checkpoints of another study configuration in --out")
        p.add_argument("--quiet", action="store_true", help="no progress bars")


def _trajectory_flags(p: argparse.ArgumentParser) -> list[Flag]:
    p.add_argument("--trajectory-file", dest="trajectory_file", default=None, metavar="CSV",
                   help="CSV trajectory (columns t,x,y,z,roll,pitch,yaw [s, m, rad]); sets --trajectory csv")
    from ..study import TrajectorySpec

    return [_flag("--trajectory", TrajectorySpec, "kind", choices=["circle", "rotation", "csv"], metavar=None)]


# ----------------------------------------------------------------------------- commands
def _cmd_info(args: argparse.Namespace) -> int:
    from ..info import robot_summary

    study = load_study(args.config)
    print(robot_summary(study))
    return 0


def _cmd_compile(args: argparse.Namespace) -> int:
    from ..warmup import warm_up

    r = warm_up(single=True, progress=True)
    state = "compiled (cache was empty" + (", helper process" if r.helper else "") + ")" if r.cold else "loaded"
    print(f"stewart-uq compile: kernels {state} in {r.wall_time:.1f} s")
    return 0


def _cmd_init(args: argparse.Namespace) -> int:
    from ..study import template_toml

    path = Path(args.file)
    if path.exists() and not args.force:
        raise ValueError(f"{path} exists; use --force to overwrite it")
    if path.is_dir():
        raise ValueError(f"{path} is a folder")
    path.write_text(template_toml())
    load_study(path)  # the template is a valid study file
    print(f"wrote {path}: every table with its defaults and units; edit it, then "
          f"`stewart-uq run {path} --out DIR`")
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    from ..warmup import COLD_COMPILE_TIME, cache_is_cold
    from ..workflow import output_folder, run_simulation

    study = study_from(args)
    out = output_folder(args.out)
    if cache_is_cold():
        import sys

        print("stewart-uq: compiling the numba kernels on first use (once per machine and kernel version, "
              f"{COLD_COMPILE_TIME['simulate']}) ...", file=sys.stderr, flush=True)
    run = run_simulation(study, out, fmt=args.format, overwrite=args.overwrite)
    print(run.summary())
    print(f"  wrote {out}")
    return 0


def _progress(args: argparse.Namespace) -> bool:
    return not args.quiet


def _study_command(runner: str, summary: str | None = None) -> Any:
    """A command that runs one study of :mod:`stewart_uq.workflow` into ``--out`` and prints its summary."""

    def command(args: argparse.Namespace) -> int:
        from .. import workflow

        study = study_from(args)
        out = workflow.output_folder(args.out)
        res = getattr(workflow, runner)(study, out, overwrite=args.overwrite, progress=_progress(args))
        print(getattr(workflow, summary)(res) if summary else res.summary())
        print(f"wrote {out}")
        return 0

    return command


_cmd_montecarlo = _study_command("run_montecarlo")
_cmd_convergence = _study_command("run_convergence")
_cmd_sensitivity = _study_command("run_sensitivity", "sensitivity_summary")


def _cmd_tolerances(args: argparse.Namespace) -> int:
    from ..tolerances import run_tolerances
    from ..workflow import output_folder

    study = study_from(args)
    out = output_folder(args.out)
    res = run_tolerances(study, out, overwrite=args.overwrite, progress=_progress(args))
    print(res.summary())
    print(f"total {res.timings['total']:.1f} s; report: {out}/report.html and report.md")
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from ..workflow import output_folder, run_all

    args.config = args.file
    study = study_from(args)
    out = output_folder(args.out)
    res = run_all(study, out, overwrite=args.overwrite, progress=_progress(args))
    for name, r in res.results.items():
        print(f"== {name}")
        print(r.summary() if hasattr(r, "summary") else r.table())
    print(f"total {res.timings['total']:.1f} s; report: {out}/report.html and report.md")
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from ..reproduction import reproduce
    from ..workflow import output_folder

    study = study_from(args)
    out = output_folder(args.out)
    res = reproduce(out, study, progress=_progress(args), overwrite=args.overwrite)
    for c in res.claims:
        print(f"[{c['holds']:>3}] {c['section']}: {c['claim']}\n       {c['measured']}")
    print(f"total {res.timings['total']:.1f} s; report: {out}/report.html and report.md")
    return 0


def _cmd_model_form(args: argparse.Namespace) -> int:
    from ..modelform import EXTRA_SWITCHES, SWITCHES, model_form
    from ..workflow import output_folder

    switches = None
    if args.switches is not None:
        known = {**SWITCHES, **EXTRA_SWITCHES}
        names = [n.strip() for n in args.switches.split(",") if n.strip()]
        bad = [n for n in names if n not in known]
        if bad or not names:
            raise ValueError(f"--switches {args.switches}: {bad[0] if bad else 'no name'} is not a switch; "
                             f"allowed: {', '.join(known)}")
        switches = {n: known[n] for n in names}
    study = study_from(args)
    out = output_folder(args.out)
    res = model_form(out, study, switches=switches, progress=_progress(args), overwrite=args.overwrite,
                     figures=args.figures)
    n_hold = res.n_hold()
    for j, label in enumerate(res.labels):
        mark = " (the study's own)" if j == res.baseline else ""
        print(f"R{j + 1} {label}: {int(n_hold[j])} claims hold{mark}")
    print("most claims hold under " + ", ".join(f"R{j + 1}" for j in res.best))
    print(f"total {res.timings['total']:.1f} s; matrix: {out}/model_form.csv; report: {out}/report.html and report.md")
    return 0


# ----------------------------------------------------------------------------- parser
def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``stewart-uq``."""
    from .. import __version__

    parser = argparse.ArgumentParser(
        prog="stewart-uq",
        description="Dynamics, control and uncertainty analysis of 6-UPS Stewart-Gough robots. Every study "
                    "command reads a study file (--config; `stewart-uq init FILE` writes one) and its flags "
                    "override the file.",
    )
    parser.add_argument("--version", action="version", version=f"stewart-uq {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("info", help="print the nominal robot (of --config, default the paper's)")
    p.add_argument("--config", default=None, metavar="FILE", help="TOML study file")
    p.set_defaults(func=_cmd_info, flags=[])

    p = sub.add_parser("compile", help="compile every kernel into numba's cache (a first run does it by itself)")
    p.set_defaults(func=_cmd_compile, flags=[])

    p = sub.add_parser("init", help="write a commented study file with every table, default and unit")
    p.add_argument("file", metavar="FILE", help="the study file to write (e.g. my_robot.toml)")
    p.add_argument("--force", action="store_true", help="overwrite FILE if it exists")
    p.set_defaults(func=_cmd_init, flags=[])

    p = sub.add_parser("simulate", help="simulate [plant] (or the nominal robot and one uncertain sample) "
                                        "against the controller")
    _common(p, out="out/simulate", study=False)
    flags = _trajectory_flags(p)
    flags += [_flag("--speed", SimulateSpec, "speed", type=float,
                    text="peak speed: Vmax [m/s] (circle), wmax [rad/s] (rotation), or the CSV speed"),
              _flag("--seed", SimulateSpec, "seed", type=int), _flag("--dt", SimulationSpec, "dt", type=float),
              _flag("--output-dt", SimulationSpec, "output_dt", type=float)]
    p.add_argument("--format", choices=["netcdf", "csv"], default="netcdf",
                   help="format of the time series (default: netcdf)")
    p.add_argument("--overwrite", action="store_true", help="write into a folder that holds another study's results")
    _add(p, flags)
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser("montecarlo", help="Monte Carlo speed sweep: RMSE and force envelopes (Figs. 4-7)")
    _common(p, out="out/montecarlo")
    flags = _trajectory_flags(p)
    flags += [_flag("--speeds", MonteCarloSpec, "speeds", text="speeds: 'start:stop:count' or 'a,b,c'"),
              _flag("--samples", MonteCarloSpec, "samples", type=int),
              _flag("--sampling", MonteCarloSpec, "sampling", choices=["lhs", "random", "sobol"], metavar=None),
              _flag("--keep-series", MonteCarloSpec, "keep_series", action="store_true"),
              _flag("--until", MonteCarloSpec, "until", metavar="RULE"),
              _flag("--max-samples", MonteCarloSpec, "max_samples", type=int),
              _flag("--confidence", MonteCarloSpec, "confidence", type=float),
              *_run_flags(MonteCarloSpec, MonteCarloSpec)]
    _add(p, flags)
    p.set_defaults(func=_cmd_montecarlo)

    p = sub.add_parser("convergence", help="convergence of the RMSE statistics with the sample count")
    _common(p, out="out/convergence")
    flags = _trajectory_flags(p)
    flags += [_flag("--speed", ConvergenceSpec, "speed", type=float),
              _flag("--n-max", ConvergenceSpec, "n_max", type=int),
              _flag("--tol", ConvergenceSpec, "tol", type=float),
              _flag("--sampling", ConvergenceSpec, "sampling", choices=["lhs", "random", "sobol"], metavar=None),
              *_run_flags(ConvergenceSpec, ConvergenceSpec)]
    _add(p, flags)
    p.set_defaults(func=_cmd_convergence)

    p = sub.add_parser("sensitivity", help="Sobol indices of an output (Figs. 8-9)")
    _common(p, out="out/sensitivity")
    flags = _trajectory_flags(p)
    flags += [_flag("--speed", SensitivitySpec, "speed", type=float),
              _flag("--samples", SensitivitySpec, "samples", type=int),
              _flag("--scheme", SensitivitySpec, "scheme", choices=["total", "first-and-total"], metavar=None),
              _flag("--output", SensitivitySpec, "output", metavar="NAME"),
              _flag("--sampling", SensitivitySpec, "sampling", choices=["lhs", "random", "sobol"], metavar=None),
              _flag("--bootstrap", SensitivitySpec, "bootstrap", type=int),
              _flag("--until", SensitivitySpec, "until", metavar="RULE"),
              _flag("--max-samples", SensitivitySpec, "max_samples", type=int),
              _flag("--series", SensitivitySpec, "series", action="store_true"),
              _flag("--series-stride", SensitivitySpec, "series_stride", type=int),
              *_run_flags(SensitivitySpec, SensitivitySpec)]
    _add(p, flags)
    p.set_defaults(func=_cmd_sensitivity)

    p = sub.add_parser("tolerances", help="per-joint tolerances: Monte Carlo, group Sobol indices, the probability "
                                          "of exceeding the specification and which tolerance to change")
    _common(p, out="out/tolerances")
    flags = [_flag("--output", TolerancesSpec, "output", metavar="NAME"),
             _flag("--thresholds", TolerancesSpec, "thresholds", text="specifications: 'a,b,c' [output unit]"),
             _flag("--speeds", MonteCarloSpec, "speeds", text="speeds: 'start:stop:count' or 'a,b,c'"),
             _flag("--samples", MonteCarloSpec, "samples", type=int),
             _flag("--sensitivity-samples", SensitivitySpec, "samples", type=int),
             *_run_flags(None, RunSpec)]
    _add(p, flags)
    p.set_defaults(func=_cmd_tolerances)

    p = sub.add_parser("run", help="run every study a study file defines and write a report")
    p.add_argument("file", metavar="FILE", help="the study file")
    _common(p, config=False, out="out/run")
    _add(p, [*_run_flags(None, RunSpec),
             _flag("--montecarlo-until", MonteCarloSpec, "until", metavar="RULE"),
             _flag("--sensitivity-until", SensitivitySpec, "until", metavar="RULE"),
             _flag("--series", SensitivitySpec, "series", action="store_true")])
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("reproduce", help="reproduce the paper (convergence, Figs. 4-9) and write a report")
    _common(p, out="out/reproduce")
    flags = [_flag("--quick", ReproduceSpec, "quick", action="store_true"), *_run_flags(ReproduceSpec, ReproduceSpec)]
    _add(p, flags)
    p.set_defaults(func=_cmd_reproduce)

    p = sub.add_parser("model-form", help="the paper's claim table under every reading of its unstated modelling "
                                          "choices (leg members, friction in the controller's model, cs): a "
                                          "claims x readings matrix and a report")
    _common(p, out="out/model-form")
    p.add_argument("--figures", action="store_true",
                   help="also draw every reading's figures and write its reproduction report (slower)")
    p.add_argument("--switches", default=None, metavar="NAMES",
                   help="comma-separated subset of the switches legs, compensate_friction, cs (default: all three; "
                        "the readings are the product of their values), or leg_spin (none, universal; on request "
                        "only)")
    flags = [_flag("--quick", ReproduceSpec, "quick", action="store_true"), *_run_flags(ReproduceSpec, ReproduceSpec)]
    _add(p, flags)
    p.set_defaults(func=_cmd_model_form)
    return parser
