"""``stewart-uq reproduce``: every result of the paper and the report, in one command."""

from __future__ import annotations

import argparse
from typing import Any


def _run(args: argparse.Namespace) -> int:
    from .cli_study import executor_from
    from .config import load_study
    from .reproduce import ReproduceConfig, reproduce

    study = load_study(args.config)
    cfg = reproduce_config(ReproduceConfig.from_study(study, quick=args.quick), study, args)
    ex = executor_from(args, study)
    try:
        res = reproduce(args.out, cfg, executor=ex, overwrite=args.overwrite, progress=not args.quiet)
    finally:
        ex.close()
    for c in res["claims"]:
        print(f"[{c['holds']:>3}] {c['section']}: {c['claim']}\n       {c['measured']}")
    print(f"total {res['timings']['total']:.1f} s; report: {args.out}/report.html and report.md")
    return 0


def reproduce_config(cfg: Any, study: Any, args: argparse.Namespace) -> Any:
    """Apply the shared run options (``--seed``, ``--dt``, ``--chunk-size``, ``[run] chunk_size``)."""
    import dataclasses

    changes: dict[str, Any] = {}
    if getattr(args, "seed", None) is not None:
        changes["seed"] = int(args.seed)
    if getattr(args, "chunk_size", None) is not None:
        changes["chunk_size"] = int(args.chunk_size)
    elif "chunk_size" not in study.reproduce and "chunk_size" in study.run:
        changes["chunk_size"] = int(study.run["chunk_size"])
    if getattr(args, "dt", None) is not None:
        sim = dataclasses.replace(cfg.study.simulation, dt=float(args.dt))
        changes["study"] = dataclasses.replace(cfg.study, simulation=sim)
    return dataclasses.replace(cfg, **changes)


def register(sub: Any) -> None:
    """Add ``reproduce`` to the CLI."""
    from .cli_study import add_run_options

    p = sub.add_parser("reproduce", help="reproduce the paper (convergence, Figs. 4-9) and write a report")
    p.add_argument("--out", default="out/reproduce")
    p.add_argument("--quick", action="store_true", help="the same pipeline at small sizes")
    add_run_options(p)
    p.set_defaults(func=_run)
