"""One command reproduces the paper: convergence study, Figs. 4-9, report.

:func:`reproduce` runs, with fixed and recorded seeds,

1. the convergence study of the RMSE statistics (circle, fastest speed);
2. the Monte Carlo speed sweeps of the circle and the rotation (Figs. 4-7),
   the rotation's speeds matched to the circle's through the same duration T
   (equal peak leg speeds, ``docs/conventions.md``);
3. the Sobol total-effect indices for both trajectories at their fastest
   speed (Figs. 8-9), N = ns (k + 1) runs each;

writes every result as NetCDF, every figure as PNG and SVG, and a report
(``report.md`` and a self-contained ``report.html``) with a claim-by-claim
comparison with the paper.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .runner import Executor, write_netcdf_atomic
from .study import ReproduceSpec, Study
from .trajectory import matched_rotation_speed
from .workflow import output_folder, save_figure, write_indices_csv

__all__ = ["ReproduceResult", "reproduce"]


@dataclass(frozen=True, eq=False)
class ReproduceResult:
    """What :func:`reproduce` computed and wrote.

    Attributes
    ----------
    results : dict
        ``convergence`` (ConvergenceResult), ``mc_circle``, ``mc_rotation`` (MonteCarloResult),
        ``sens_circle``, ``sens_rotation`` (SensitivityResult), ``sens_ws_circle``, ``sens_ws_rotation``
        (SobolResult of the peak workspace position error).
    claims : list of dict
        The claim table: section, claim, measured, holds (``"yes"``, ``"no"``, ``"n/a"``), note.
    timings : dict of str to float
        Wall time of each stage [s].
    figures : dict of str to Path
        The PNG of each figure.
    sizes : ReproduceSpec
        The sizes used (every field resolved).
    out : Path
        The output folder (``report.md``, ``report.html``, ``claims.json``, ``timings.json``, NetCDF, figures).
    """

    results: dict[str, Any]
    claims: list[dict[str, Any]]
    timings: dict[str, float]
    figures: dict[str, Path]
    sizes: ReproduceSpec
    out: Path

    def __getitem__(self, name: str) -> Any:
        """A result by name (``res["mc_circle"]``), or ``"claims"``, ``"timings"``, ``"figures"``."""
        if name in ("claims", "timings", "figures"):
            return getattr(self, name)
        return self.results[name]


def _titled(make: Callable[[], Any], title: str) -> Any:
    fig = make()
    fig.axes[0].set_title(title)
    return fig


class _FigureThread:
    """Draws and writes the figures on one background thread while the next stage simulates.

    Drawing is single-threaded Python (matplotlib), the simulations run in compiled code that releases
    the GIL, so the two overlap.  The figures are plain ``Figure`` objects (no pyplot state, no backend),
    so drawing them on another thread is safe whatever backend the caller uses.
    """

    def __init__(self, out: Path) -> None:
        from concurrent.futures import ThreadPoolExecutor

        self.out = out
        self._pool: Any = ThreadPoolExecutor(max_workers=1, thread_name_prefix="stewart-uq-figures")
        self._jobs: dict[str, Any] = {}

    def _draw(self, make: Callable[[], Any], stem: str) -> Path:
        return save_figure(make(), self.out, stem)[0]

    def submit(self, make: Callable[[], Any], stem: str) -> str:
        """Queue ``make()`` (returns a figure) to be written as ``stem``.png/.svg; returns ``stem``."""
        self._jobs[stem] = self._pool.submit(self._draw, make, stem)
        return stem

    def wait(self) -> dict[str, Path]:
        """The PNG path of every figure, once all are written (re-raises a drawing error)."""
        return {stem: job.result() for stem, job in self._jobs.items()}

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


class _NoFigures(_FigureThread):
    """Draws nothing (``reproduce(figures=False)``)."""

    def __init__(self, out: Path) -> None:
        self.out = out
        self._jobs = {}

    def submit(self, make: Callable[[], Any], stem: str) -> str:
        return stem

    def wait(self) -> dict[str, Path]:
        return {}

    def close(self) -> None:
        pass


def reproduce(
    out: str | Path,
    study: Study | None = None,
    *,
    quick: bool = False,
    executor: Executor | str | None = None,
    overwrite: bool = False,
    progress: bool = False,
    figures: bool = True,
) -> ReproduceResult:
    """Run the whole reproduction into ``out`` and write the report.

    Parameters
    ----------
    out : path
        Output folder (checkpoints in ``out/work``: a rerun resumes).
    study : Study, optional
        The specification: robot, controller, trajectory geometry, uncertainty and the ``[reproduce]`` sizes;
        default the paper's study.
    quick : bool
        The same pipeline at small sizes (as ``[reproduce] quick = true``).
    executor : Executor or str, optional
        Default the ``[run]`` executor (threads).
    overwrite : bool
        Discard checkpoints of another configuration.
    progress : bool
        Progress bars on stderr.
    figures : bool
        Draw the figures and write the report (``report.md``, ``report.html``); false: the results, the claim
        table (``claims.json``) and ``study.toml`` only (the model-form study's readings).

    Returns
    -------
    ReproduceResult
    """
    from .montecarlo import MonteCarloConfig, convergence_study, monte_carlo
    from .report import claims_table, write_report
    from .runner import resolve_executor
    from .sensitivity import SensitivityConfig, robot_sensitivity
    from .warmup import warm_up

    study = Study() if study is None else study
    spec = study.reproduce.replace(quick=True) if quick else study.reproduce
    cfg = spec.resolved(study.run.chunk_size)
    assert cfg.circle_speeds is not None and cfg.samples is not None and cfg.seed is not None
    assert cfg.convergence_n_max is not None and cfg.sensitivity_samples is not None
    out = output_folder(out)
    t_start = time.perf_counter()
    timings: dict[str, float] = {}
    circle = dataclasses.replace(study.trajectory, kind="circle")
    rotation = dataclasses.replace(study.trajectory, kind="rotation")
    cs = tuple(cfg.circle_speeds)
    rs = tuple(cfg.rotation_speeds) if cfg.rotation_speeds is not None else tuple(
        matched_rotation_speed(v, radius=circle.radius, amplitude=rotation.amplitude) for v in cs)
    # compile (first run, on two cores) or load the kernels before the executor's workers need them
    t0 = time.perf_counter()
    warm_up(progress=progress)
    timings["compile"] = time.perf_counter() - t0
    r = study.run
    ex, own_ex = resolve_executor(executor, r.executor, workers=r.workers, scheduler=r.scheduler)
    sizes = {"n_samples": cfg.samples, "seed": cfg.seed, "n_paths": cfg.paths, "chunk_size": cfg.chunk_size,
             "until": None, "max_samples": None}  # the paper's fixed sizes: no stopping rule of the study file
    results: dict[str, Any] = {}
    stems: dict[str, str] = {}  # figure name -> file stem
    plots = _FigureThread(out) if figures else _NoFigures(out)
    try:
        t0 = time.perf_counter()
        on_circle = study.replace(trajectory=circle)
        mc_c_cfg = MonteCarloConfig.from_study(on_circle, speeds=cs, **sizes)
        conv = convergence_study(mc_c_cfg, n_max=cfg.convergence_n_max, tol=study.convergence.tol,
                                 executor=ex, out=out / "work" / "convergence", overwrite=overwrite,
                                 progress="convergence" if progress else False)
        write_netcdf_atomic(conv.to_xarray(), out / "convergence.nc")
        stems["convergence"] = plots.submit(conv.plot, "convergence")
        results["convergence"] = conv
        timings["convergence"] = time.perf_counter() - t0
        for name, traj, speeds in (("circle", circle, cs), ("rotation", rotation, rs)):
            t0 = time.perf_counter()
            on = study.replace(trajectory=traj)
            mc = monte_carlo(MonteCarloConfig.from_study(on, speeds=speeds, **sizes), executor=ex,
                             out=out / "work" / f"mc_{name}", overwrite=overwrite,
                             progress=f"monte carlo {name}" if progress else False)
            mc.to_netcdf(out / f"montecarlo_{name}.nc")
            results[f"mc_{name}"] = mc
            stems[f"rmse_{name}"] = plots.submit(mc.plot_rmse, f"rmse_envelope_{name}")
            stems[f"forces_{name}"] = plots.submit(mc.plot_forces, f"force_envelope_{name}")
            stems[f"paths_{name}"] = plots.submit(mc.plot_paths, f"paths_{name}")
            timings[f"montecarlo_{name}"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            scfg = SensitivityConfig.from_study(on, speed=float(speeds[-1]), n=cfg.sensitivity_samples,
                                                seed=cfg.seed, chunk_size=cfg.chunk_size, bootstrap=cfg.bootstrap,
                                                until=None, max_samples=None, series=False)
            sens = robot_sensitivity(scfg, executor=ex, out=out / "work" / f"sens_{name}", overwrite=overwrite,
                                     progress=f"sensitivity {name}" if progress else False)
            write_netcdf_atomic(sens.to_xarray(), out / f"sensitivity_{name}.nc")
            write_indices_csv(sens, out / f"sensitivity_{name}.csv")
            results[f"sens_{name}"] = sens
            stems[f"sobol_{name}"] = plots.submit(sens.plot, f"sobol_{name}")
            stems[f"sobol_conv_{name}"] = plots.submit(sens.plot_convergence, f"sobol_convergence_{name}")
            ws = sens.indices_for("peak_position_error")
            stems[f"sobol_ws_{name}"] = plots.submit(
                functools.partial(_titled, ws.plot, f"{name}: Sobol indices of the peak workspace position error"),
                f"sobol_workspace_{name}")
            results[f"sens_ws_{name}"] = ws
            timings[f"sensitivity_{name}"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        paths = plots.wait()
        timings["figures"] = time.perf_counter() - t0
    finally:
        plots.close()
        if own_ex:
            ex.close()
    figure_paths = {k: paths[stem] for k, stem in stems.items() if stem in paths}
    timings["total"] = time.perf_counter() - t_start
    claims = claims_table(results)
    workers = getattr(ex, "workers", None)
    if figures:
        write_report(out, cfg, study, results, figure_paths, claims, timings,
                     executor=getattr(ex, "name", type(ex).__name__) + (f" ({workers} workers)" if workers else ""))
    (out / "claims.json").write_text(json.dumps(claims, indent=1, default=float))
    (out / "timings.json").write_text(json.dumps(timings, indent=1))
    study.replace(reproduce=cfg).write(out / "study.toml")
    return ReproduceResult(results, claims, timings, figure_paths, cfg, out)
