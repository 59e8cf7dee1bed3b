"""One command reproduces the paper: convergence study, Figs. 4-9, report.

:func:`reproduce` runs, with fixed and recorded seeds,

1. the convergence study of the RMSE statistics (circle, fastest speed);
2. the Monte Carlo speed sweeps of the circle and the rotation (Figs. 4-7),
   the rotation's speeds matched to the circle's through the same duration T
   (equal peak leg speeds, MODEL.md);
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
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .config import StudyFile, load_study, parse_speeds
from .runner import write_netcdf_atomic
from .study import TrajectorySpec
from .trajectory import Rotation

__all__ = ["ReproduceConfig", "reproduce"]


def rotation_speed_for(circle_speed: float, circle: TrajectorySpec, rotation: TrajectorySpec) -> float:
    """wmax of the rotation with the same duration T as the circle at Vmax = ``circle_speed``."""
    T = circle.at_speed(circle_speed).duration
    wmax = Rotation(duration=T, amplitude=rotation.amplitude, settle=rotation.settle, z0=rotation.z0).wmax
    assert wmax is not None
    return float(wmax)


@dataclass(frozen=True)
class ReproduceConfig:
    """Sizes and seeds of the reproduction (paper sizes by default; :meth:`quick` for tests)."""

    circle_speeds: tuple[float, ...] = (0.2, 0.4, 0.6, 0.8, 1.0)
    rotation_speeds: tuple[float, ...] | None = None
    samples: int = 195
    convergence_n_max: int = 1000
    sensitivity_samples: int = 195
    seed: int = 1
    paths: int = 20
    chunk_size: int = 195
    bootstrap: int = 1000
    study: StudyFile = field(default_factory=StudyFile)

    @classmethod
    def quick(cls, study: StudyFile | None = None) -> ReproduceConfig:
        """The same pipeline at small sizes (well under a minute)."""
        return cls(circle_speeds=(0.5, 1.0), samples=12, convergence_n_max=40, sensitivity_samples=12,
                   paths=4, chunk_size=48, bootstrap=200, study=study or StudyFile())

    @classmethod
    def from_study(cls, study: StudyFile, quick: bool = False) -> ReproduceConfig:
        """Defaults (or quick sizes) overridden by the ``[reproduce]`` table."""
        base = cls.quick(study) if quick else cls(study=study)
        t = dict(study.reproduce)
        kw: dict[str, Any] = {}
        if "circle_speeds" in t:
            kw["circle_speeds"] = parse_speeds(t.pop("circle_speeds"))
        if "rotation_speeds" in t:
            kw["rotation_speeds"] = parse_speeds(t.pop("rotation_speeds"))
        kw.update(t)
        return dataclasses.replace(base, **kw)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (recorded in the report)."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "study"}
        d["circle_speeds"] = list(self.circle_speeds)
        d["rotation_speeds"] = None if self.rotation_speeds is None else list(self.rotation_speeds)
        return d


def _titled(make: Callable[[], Any], title: str) -> Any:
    fig = make()
    fig.axes[0].set_title(title)
    return fig


class _FigureThread:
    """Draws and writes the figures on one background thread while the next stage simulates.

    Drawing is single-threaded Python (matplotlib), the simulations run in compiled code that releases
    the GIL, so the two overlap.  Only this thread touches pyplot while it runs.
    """

    def __init__(self, out: Path) -> None:
        from concurrent.futures import ThreadPoolExecutor

        import matplotlib

        from .plots import _pyplot

        _pyplot()  # selects Agg unless an interactive backend is already running
        self.out = out
        # an interactive (GUI) backend must stay on its own thread: then draw in the caller's
        headless = matplotlib.get_backend().lower() in ("agg", "svg", "pdf", "cairo")
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="stewart-uq-figures") if headless else None
        self._jobs: dict[str, Any] = {}

    def _draw(self, make: Callable[[], Any], stem: str) -> Path:
        from .cli_study import save_figure

        return save_figure(make(), self.out, stem)[0]

    def submit(self, make: Callable[[], Any], stem: str) -> str:
        """Queue ``make()`` (returns a figure) to be written as ``stem``.png/.svg; returns ``stem``."""
        if self._pool is None:
            self._jobs[stem] = self._draw(make, stem)
        else:
            self._jobs[stem] = self._pool.submit(self._draw, make, stem)
        return stem

    def wait(self) -> dict[str, Path]:
        """The PNG path of every figure, once all are written (re-raises a drawing error)."""
        return {stem: job if isinstance(job, Path) else job.result() for stem, job in self._jobs.items()}

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)


def reproduce(
    out: str | Path,
    config: ReproduceConfig | None = None,
    *,
    executor: Any = None,
    overwrite: bool = False,
    progress: bool = False,
) -> dict[str, Any]:
    """Run the whole reproduction into ``out`` and write the report.

    Returns
    -------
    dict
        The results by name (``convergence``, ``mc_circle``, ``mc_rotation``,
        ``sens_circle``, ``sens_rotation``), the ``claims`` table and the
        ``timings`` [s].
    """
    from .cli_study import mc_config, sens_config, write_indices_csv
    from .montecarlo import convergence_study, monte_carlo
    from .report import claims_table, write_report
    from .runner import make_executor
    from .sensitivity import robot_sensitivity
    from .warmup import warm_up

    cfg = ReproduceConfig() if config is None else config
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    timings: dict[str, float] = {}
    study = cfg.study
    circle = dataclasses.replace(study.trajectory, kind="circle")
    rotation = dataclasses.replace(study.trajectory, kind="rotation")
    cs = tuple(cfg.circle_speeds)
    rs = tuple(cfg.rotation_speeds) if cfg.rotation_speeds is not None else tuple(
        rotation_speed_for(v, circle, rotation) for v in cs)
    # compile (first run, on two cores) or load the kernels before the executor's workers need them
    t0 = time.perf_counter()
    warm_up()
    timings["compile"] = time.perf_counter() - t0
    own_ex = executor is None or isinstance(executor, str)
    ex = make_executor(executor or "threads") if own_ex else executor
    results: dict[str, Any] = {}
    stems: dict[str, str] = {}  # figure name -> file stem
    plots = _FigureThread(out)
    try:
        t0 = time.perf_counter()
        mc_c_cfg = mc_config(dataclasses.replace(study, trajectory=circle), None, speeds=cs, n_samples=cfg.samples,
                             seed=cfg.seed, n_paths=cfg.paths, chunk_size=cfg.chunk_size)
        conv = convergence_study(mc_c_cfg, n_max=cfg.convergence_n_max, tol=float(study.convergence.get("tol", 0.01)),
                                 executor=ex, out=out / "work" / "convergence", overwrite=overwrite,
                                 progress=progress)
        write_netcdf_atomic(conv.to_xarray(), out / "convergence.nc")
        stems["convergence"] = plots.submit(conv.plot, "convergence")
        results["convergence"] = conv
        timings["convergence"] = time.perf_counter() - t0
        for name, spec, speeds in (("circle", circle, cs), ("rotation", rotation, rs)):
            t0 = time.perf_counter()
            mcfg = mc_config(dataclasses.replace(study, trajectory=spec), None, speeds=speeds,
                             n_samples=cfg.samples, seed=cfg.seed, n_paths=cfg.paths, chunk_size=cfg.chunk_size)
            mc = monte_carlo(mcfg, executor=ex, out=out / "work" / f"mc_{name}", overwrite=overwrite,
                             progress=progress)
            mc.to_netcdf(out / f"montecarlo_{name}.nc")
            results[f"mc_{name}"] = mc
            stems[f"rmse_{name}"] = plots.submit(mc.plot_rmse, f"rmse_envelope_{name}")
            stems[f"forces_{name}"] = plots.submit(mc.plot_forces, f"force_envelope_{name}")
            stems[f"paths_{name}"] = plots.submit(mc.plot_paths, f"paths_{name}")
            timings[f"montecarlo_{name}"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            scfg = sens_config(dataclasses.replace(study, trajectory=spec), None, speed=float(speeds[-1]),
                               n=cfg.sensitivity_samples, seed=cfg.seed, chunk_size=cfg.chunk_size,
                               bootstrap=cfg.bootstrap)
            sens = robot_sensitivity(scfg, executor=ex, out=out / "work" / f"sens_{name}", overwrite=overwrite,
                                     progress=progress)
            write_netcdf_atomic(sens.to_xarray(), out / f"sensitivity_{name}.nc")
            write_indices_csv(sens, out / f"sensitivity_{name}.csv")
            results[f"sens_{name}"] = sens
            stems[f"sobol_{name}"] = plots.submit(sens.plot, f"sobol_{name}")
            stems[f"sobol_conv_{name}"] = plots.submit(sens.convergence.plot, f"sobol_convergence_{name}")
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
    figures = {k: paths[stem] for k, stem in stems.items()}
    timings["total"] = time.perf_counter() - t_start
    claims = claims_table(results)
    workers = getattr(ex, "workers", None)
    write_report(out, cfg, results, figures, claims, timings,
                 executor=getattr(ex, "name", type(ex).__name__) + (f" ({workers} workers)" if workers else ""))
    (out / "claims.json").write_text(json.dumps(claims, indent=1, default=float))
    (out / "timings.json").write_text(json.dumps(timings, indent=1))
    return {**results, "claims": claims, "timings": timings, "figures": figures}


def load_config(path: str | None, quick: bool) -> ReproduceConfig:
    """ReproduceConfig from an optional study file."""
    return ReproduceConfig.from_study(load_study(path), quick=quick)

