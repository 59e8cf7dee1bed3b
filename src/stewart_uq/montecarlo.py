"""Monte Carlo uncertainty analysis (paper sections 3 and 5.1, Figs. 4-7).

:func:`monte_carlo` sweeps the peak speed of a reference trajectory and, for
each speed, simulates ``n`` robots drawn from an uncertainty model (Latin
hypercube by default) under the nominal controller.  The samples are drawn
once, for the whole study; the work is split into chunks of samples run by
an executor (:mod:`stewart_uq.runner`) and checkpointed when an output folder
is given.  :func:`convergence_study` finds the number of samples at which the
running mean and standard deviation of the RMSE settle.

References
----------
.. [1] The paper (docs/paper.md), sections 3 and 5.1.
.. [2] M. D. McKay, R. J. Beckman, W. J. Conover, Technometrics 21 (1979).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import paper
from .growth import GrowthStage, StopRule
from .outputs import OUTPUTS
from .params import RobotParameters
from .runner import Executor, RunStats, Task, chunk_ranges, run_study
from .status import Status
from .study import ControllerSpec, SimulationSpec, Study, TrajectorySpec
from .studycore import (
    SCALAR_OUTPUTS,
    ChunkSpec,
    Provenance,
    SeriesSpec,
    StudyConfig,
    check_int,
    check_study_memory,
    evaluate_chunk,
    finished_keys,
    refuse_lhs_growth,
    robot_record,
    table_fields,
)
from .trajectory import speed_text
from .uncertainty import Method, Samples, UncertaintyModel, sample

if TYPE_CHECKING:
    import xarray as xr
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure, SubFigure

__all__ = [
    "ConvergenceResult",
    "MonteCarloConfig",
    "MonteCarloResult",
    "convergence_args",
    "convergence_study",
    "monte_carlo",
    "running_statistics",
]

@dataclass(frozen=True)
class MonteCarloConfig(StudyConfig):
    """Everything that defines a Monte Carlo study (frozen, validated, hashable to a checkpoint key).

    Parameters
    ----------
    trajectory : TrajectorySpec
        Trajectory family (circle, rotation or CSV) and its geometry; centred on the robot's home pose.
    speeds : tuple of float
        Speeds of the sweep (Vmax [m/s], wmax [rad/s] or a CSV time scale, see ``trajectory.speed_name``).
    n_samples : int
        Monte Carlo samples per speed (the paper: 195).
    seed : int
        Seed of the design (drawn once for the whole study).
    uncertainty : UncertaintyModel
        Uncertain parameters around the nominal robot ``uncertainty.base`` (default: Table 2 around the paper's
        robot).
    sampling : {"lhs", "random", "sobol"}
        Design of the unit hypercube.
    simulation : SimulationSpec
        Integrator settings.
    controller : ControllerSpec
        Gains and options of the controller; its model is ``controller.model_for(uncertainty.base)``.
    outputs : tuple of str
        Outputs the summary reports (every output is computed and stored).
    series_speed : int
        Index into ``speeds`` of the speed whose time series (leg forces,
        joint errors, platform path) are kept; default the last (fastest).
    keep_series : bool
        Keep the force and joint-error time series of ``series_speed`` for
        every sample (memory grows with ``n_samples``); by default only their
        running min/max/mean/std are kept (streaming, constant memory).
    n_paths : int
        Number of samples whose platform path is kept for Fig. 4.
    chunk_size : int
        Samples per chunk (one batched simulation each).
    until : str or None
        Stopping rule (:func:`stewart_uq.growth.parse_until`: ``mean(OUTPUT)``, ``std(OUTPUT)`` and
        ``p(OUTPUT>VALUE)`` clauses, e.g. ``"mean(rmse)<1%"``): the design doubles from ``n_samples`` until the
        rule holds at every speed or ``max_samples`` is reached.  Needs a nested ``sampling``.
    max_samples : int or None
        Budget of samples per speed of a study with ``until`` (default ``16 n_samples``).
    confidence : float
        Level of the intervals of the stopping rule, in (0, 1).

    Notes
    -----
    With a nested design (``sampling`` ``"random"`` or ``"sobol"``, see :mod:`stewart_uq.growth`) the sample
    count and the chunk size are left out of the checkpoint hash and the chunks are keyed by their sample
    range: a larger study on the folder of a smaller one computes only the new samples, and gives the same
    bits as a fresh run of its size.  ``until``, ``max_samples`` and ``confidence`` only decide when to stop
    and are not hashed either.
    """

    trajectory: TrajectorySpec = field(default_factory=TrajectorySpec)
    speeds: tuple[float, ...] = paper.CIRCLE_SPEEDS
    n_samples: int = paper.NS
    seed: int = paper.SEED
    uncertainty: UncertaintyModel = field(default_factory=UncertaintyModel.paper)
    sampling: Method = "lhs"
    simulation: SimulationSpec = field(default_factory=SimulationSpec)
    controller: ControllerSpec = field(default_factory=ControllerSpec)
    outputs: tuple[str, ...] = SCALAR_OUTPUTS
    series_speed: int = -1
    keep_series: bool = False
    n_paths: int = paper.N_PATHS
    chunk_size: int = 65
    until: str | None = None
    max_samples: int | None = None
    confidence: float = 0.95

    def __post_init__(self) -> None:
        speeds = tuple(float(s) for s in np.atleast_1d(np.asarray(self.speeds, dtype=float)))
        if not speeds or not all(math.isfinite(s) and s > 0 for s in speeds):
            raise ValueError(f"speeds = {self.speeds!r} must be positive finite numbers")
        object.__setattr__(self, "speeds", speeds)
        for name, low in (("n_samples", 2), ("seed", 0), ("series_speed", None), ("n_paths", 0), ("chunk_size", 1)):
            check_int(name, getattr(self, name), low)
        if not -len(speeds) <= self.series_speed < len(speeds):
            raise ValueError(f"series_speed = {self.series_speed!r} is outside the allowed range "
                             f"[{-len(speeds)}, {len(speeds) - 1}]")
        if not isinstance(self.keep_series, (bool, np.bool_)):
            raise ValueError(f"keep_series = {self.keep_series!r} must be True or False")
        if self.sampling not in ("lhs", "random", "sobol"):
            raise ValueError(f"sampling = {self.sampling!r} is not one of 'lhs', 'random', 'sobol'")
        if not (isinstance(self.confidence, (int, float)) and 0.0 < self.confidence < 1.0):
            raise ValueError(f"confidence = {self.confidence!r} is outside the allowed range (0, 1)")
        if self.until is not None:
            from .growth import check_extendable, parse_until

            parse_until(self.until, kind="montecarlo", where="until")
            check_extendable(self.sampling, "sampling (with until)")
        if self.max_samples is not None and int(self.max_samples) < self.n_samples:
            raise ValueError(f"max_samples = {self.max_samples!r} is outside the allowed range "
                             f"[{self.n_samples}, inf) (at least n_samples)")
        for name in self.outputs:
            if name not in OUTPUTS:
                raise ValueError(f"outputs: {name!r} is not one of {', '.join(OUTPUTS)}")

    def memory_estimate(self) -> int:
        """Bytes the study keeps in memory (design, outputs, series) [B], whatever the chunking."""
        k, n, nspd = self.uncertainty.k, self.n_samples, len(self.speeds)
        n_t = math.ceil(self.trajectory_end(self.speeds[self.series_index]) / self.simulation.output_dt) + 1
        series = 2 * n * n_t * 6 * 8 if self.keep_series else 4 * n_t * 6 * 8
        return 8 * n * (2 * k + 1) + 8 * nspd * n * (len(OUTPUTS) + 1) + series + 8 * self.n_paths * n_t * 3

    def trajectory_end(self, speed: float) -> float:
        """End of the simulated window at ``speed`` [s]."""
        return float(self.trajectory.at_speed(speed, self.uncertainty.base).t_end)

    @property
    def series_index(self) -> int:
        """Non-negative index of the series speed."""
        return self.series_speed % len(self.speeds)

    @property
    def robot(self) -> RobotParameters:
        """The nominal robot (the base of the uncertainty model)."""
        return self.uncertainty.base

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of what defines the runs (hashed for checkpoints; ``outputs`` only selects the report).

        For a nested design (:attr:`extendable`) ``n_samples`` and ``chunk_size`` are left out (the chunks are
        keyed by their sample range) and ``"design": "nested"`` is added.
        """
        d = self._runs_dict()
        if self.extendable:
            del d["n_samples"], d["chunk_size"]
            d["design"] = "nested"
        return d

    def _runs_dict(self) -> dict[str, Any]:
        return {
            "trajectory": self.trajectory.identity(),
            "controller": self.controller.to_dict(),
            "speeds": list(self.speeds),
            "n_samples": self.n_samples,
            "seed": int(self.seed),
            "uncertainty": self.uncertainty.to_dict(),
            "sampling": self.sampling,
            "simulation": self.simulation.to_dict(),
            "series_speed": self.series_speed,
            "keep_series": self.keep_series,
            "n_paths": self.n_paths,
            "chunk_size": self.chunk_size,
        }

    @classmethod
    def from_study(cls, study: Study, **changes: Any) -> MonteCarloConfig:
        """The Monte Carlo study of a specification (``[montecarlo]`` with the tables it uses).

        ``chunk_size`` defaults to ``[run] chunk_size``, else 65; ``changes`` override fields.
        """
        t = study.montecarlo
        kw: dict[str, Any] = {
            "trajectory": study.trajectory, "speeds": study.speeds, "n_samples": t.samples, "seed": t.seed,
            "uncertainty": study.uncertain, "sampling": t.sampling, "simulation": study.simulation,
            "controller": study.controller, "outputs": study.outputs.names, "series_speed": t.series_speed,
            "keep_series": t.keep_series, "n_paths": t.paths,
            "chunk_size": t.chunk_size or study.run.chunk_size or 65,
        }
        kw.update(table_fields(t, ("until", "max_samples", "confidence")))
        kw.update(changes)
        return cls(**kw)


# ----------------------------------------------------------------------------- result
@dataclass(frozen=True, eq=False)
class MonteCarloResult:
    """Result of :func:`monte_carlo`: an :class:`xarray.Dataset` and figures/statistics on it.

    Attributes
    ----------
    dataset : xarray.Dataset
        Dimensions ``speed``, ``sample``, ``parameter``, ``time``, ``leg``
        (and ``path_sample``, ``xyz``); variables ``rmse(speed, sample)`` and
        the other scalar outputs, ``status(speed, sample)``,
        ``values(sample, parameter)``, ``unit(sample, parameter)``, the force
        moments ``force_mean/std/min/max(time, leg)`` of the series speed and,
        when kept, ``forces(sample, time, leg)`` and ``error(sample, time, leg)``.
        The configuration, seed and versions are attributes.
    """

    dataset: xr.Dataset

    @property
    def speeds(self) -> NDArray[np.float64]:
        """Peak speeds of the sweep."""
        return np.asarray(self.dataset["speed"].values)

    def n_failed(self) -> NDArray[np.int64]:
        """Failed (diverged, kinematics failure, invalid) samples per speed."""
        return np.asarray((self.dataset["status"] != Status.OK).sum("sample").values)

    def rmse_envelope(self, percentiles: tuple[float, ...] = (5.0, 50.0, 95.0)) -> xr.Dataset:
        """RMSE statistics against speed over the valid samples (failed ones excluded and counted).

        Returns
        -------
        xarray.Dataset
            ``min, max, mean, std, lower = mean - 2 std, upper = mean + 2 std``,
            ``p<q>`` for each percentile and ``n_valid``, all along ``speed``.
        """
        import xarray as xr

        r = self.dataset["rmse"]
        out = xr.Dataset({
            "min": r.min("sample"), "max": r.max("sample"), "mean": r.mean("sample"),
            "std": r.std("sample", ddof=1), "n_valid": r.notnull().sum("sample"),
        })
        out["lower"] = out["mean"] - 2 * out["std"]
        out["upper"] = out["mean"] + 2 * out["std"]
        with warnings.catch_warnings():  # a speed whose runs all failed has NaN statistics (n_valid = 0)
            warnings.simplefilter("ignore", RuntimeWarning)
            for q in percentiles:
                out[f"p{q:g}"] = r.quantile(q / 100.0, dim="sample").drop_vars("quantile")
        return out

    def force_envelope(self) -> xr.Dataset:
        """Leg-force statistics over time at the series speed: min, max, mean, std, mean +- 2 std."""
        import xarray as xr

        ds = self.dataset
        out = xr.Dataset({k: ds[f"force_{k}"] for k in ("min", "max", "mean", "std")})
        out["lower"] = out["mean"] - 2 * out["std"]
        out["upper"] = out["mean"] + 2 * out["std"]
        return out

    def force_variation(self, t: float = paper.FORCE_CLAIM_TIME, leg: int = 1) -> dict[str, float]:
        """Spread of one leg's force across samples at one instant, in % of its mean.

        Definitions (the paper reports "a percentage variation of 31 %" for
        leg 1 at t = 0.47 s without a formula): ``range_pct = 100 (max - min) / |mean|``
        and ``two_sigma_pct = 100 * 2 std / |mean|``, over the valid samples at the
        output time nearest ``t``.
        """
        env = self.force_envelope().sel(leg=leg).sel(time=t, method="nearest")
        mean = float(env["mean"])
        return {
            "time": float(env["time"]),
            "leg": leg,
            "mean": mean,
            "min": float(env["min"]),
            "max": float(env["max"]),
            "std": float(env["std"]),
            "range_pct": 100.0 * (float(env["max"]) - float(env["min"])) / abs(mean),
            "two_sigma_pct": 200.0 * float(env["std"]) / abs(mean),
        }

    def to_netcdf(self, path: str | Path) -> Path:
        """Write the dataset (h5netcdf engine; a temporary file renamed into place)."""
        from .runner import write_netcdf_atomic

        return write_netcdf_atomic(self.dataset, path)

    @classmethod
    def from_netcdf(cls, path: str | Path) -> MonteCarloResult:
        """Read a result written by :meth:`to_netcdf`."""
        import xarray as xr

        with xr.open_dataset(path, engine="h5netcdf") as ds:
            return cls(ds.load())

    def summary(self) -> str:
        """A short text summary."""
        env = self.rmse_envelope()
        ds = self.dataset
        lines = [f"Monte Carlo: {ds.attrs['trajectory_kind']}, n = {ds.sizes['sample']} samples "
                 f"({ds.attrs['sampling']}, seed {ds.attrs['seed']}), speeds {ds.attrs['speed_name']}"]
        lines.append(f"{'speed':>8} {'mean RMSE [m]':>14} {'std [m]':>11} {'min':>11} {'max':>11} {'failed':>6}")
        nf = self.n_failed()
        for i, s in enumerate(self.speeds):
            e = env.isel(speed=i)
            lines.append(f"{s:8.4g} {float(e['mean']):14.4e} {float(e['std']):11.3e} {float(e['min']):11.3e} "
                         f"{float(e['max']):11.3e} {int(nf[i]):6d}")
        from .growth import until_summary

        lines += until_summary(ds.attrs)
        others = [o for o in str(ds.attrs.get("outputs", "")).split(",") if o and o != "rmse" and o in ds]
        if others:
            lines.append("other outputs, mean +- std at each speed:")
            for name in others:
                v = ds[name].values
                with warnings.catch_warnings():  # a speed whose runs all failed gives NaN
                    warnings.simplefilter("ignore", RuntimeWarning)
                    m, sd = np.nanmean(v, axis=1), np.nanstd(v, axis=1, ddof=1)
                lines.append(f"  {name} [{OUTPUTS[name].unit}]: " + ", ".join(
                    f"{a:.4g} +- {b:.2g}" for a, b in zip(m, sd, strict=True)))
        if "force_mean" in ds:
            fv = self.force_variation(min(paper.FORCE_CLAIM_TIME, float(ds["time"][-1])), 1)
            lines.append(f"leg 1 force at t = {fv['time']:.3f} s (speed {float(ds.attrs['series_speed_value']):.4g}): "
                         f"mean {fv['mean']:.3f} N, range {fv['range_pct']:.3f} %, 2 sigma {fv['two_sigma_pct']:.3f} %")
        return "\n".join(lines)

    def to_xarray(self) -> xr.Dataset:
        """The study as an :class:`xarray.Dataset` (the :attr:`dataset` itself, see the class docstring)."""
        return self.dataset

    # figures (computed here, drawn in plots)
    def plot(self, ax: Axes | None = None) -> Figure | SubFigure:
        """The main figure of a sweep: the RMSE envelope against the speed (:meth:`plot_rmse`)."""
        return self.plot_rmse(ax=ax)

    def plot_rmse(self, ax: Axes | None = None) -> Figure | SubFigure:
        """Envelope of the RMSE against the peak speed (Figs. 5 and 7)."""
        from .plots import plot_rmse_envelope

        return plot_rmse_envelope(self, ax=ax)

    def plot_forces(self, ax: list[Axes] | tuple[Axes, ...] | NDArray[np.object_] | None = None
                    ) -> Figure | SubFigure:
        """Envelopes of the leg forces over time (Fig. 6)."""
        from .plots import plot_force_envelope

        return plot_force_envelope(self, ax=ax)

    def plot_paths(self, ax: Axes | None = None) -> Figure | SubFigure:
        """Reference and uncertain platform paths in 3-D (Fig. 4)."""
        from .plots import plot_paths

        return plot_paths(self, ax=ax)


# ----------------------------------------------------------------------------- driver
def _provenance(cfg: MonteCarloConfig, kind: str, **extra: Any) -> Provenance:
    """The provenance record of a Monte Carlo study (``extra``: further attributes)."""
    return Provenance(study=kind, trajectory=cfg.trajectory, seed=int(cfg.seed), sampling=cfg.sampling,
                      n_samples=cfg.n_samples, outputs=cfg.outputs, config=cfg.to_dict(), hashed=cfg.to_dict(),
                      extra=extra)


def monte_carlo(
    config: MonteCarloConfig | None = None,
    *,
    controller_model: RobotParameters | None = None,
    executor: Executor | str | None = None,
    out: str | Path | None = None,
    overwrite: bool = False,
    progress: bool | str = False,
) -> MonteCarloResult:
    """Run a Monte Carlo speed sweep.

    Parameters
    ----------
    config : MonteCarloConfig, optional
        The study; default the paper's circle sweep with ns = 195.
    controller_model : RobotParameters, optional
        The robot the controller's model is built on; default ``config.controller_model`` (the nominal robot
        ``config.uncertainty.base`` with the ``[controller.model]`` changes).
    executor : Executor or str, optional
        ``"serial"`` (default), ``"threads"``, ``"processes"``, ``"dask"`` or an executor object.
    out : path, optional
        Checkpoint folder: finished chunks are written there as they complete
        and a rerun resumes from them.
    overwrite : bool
        Discard checkpoints of a different configuration in ``out``.
    progress : bool or str
        Progress bar on stderr (a string is its label; default "monte carlo").

    Returns
    -------
    MonteCarloResult
    """
    from .growth import budget_of

    cfg = MonteCarloConfig() if config is None else config
    largest = cfg if cfg.until is None else cfg.replace(n_samples=budget_of(cfg.max_samples, cfg.n_samples),
                                                         until=None, max_samples=None)
    check_study_memory("monte_carlo", largest.memory_estimate())  # a growing study: at its budget
    nominal = cfg.controller_model if controller_model is None else controller_model
    label = (progress if isinstance(progress, str) else "monte carlo") if progress else False
    if cfg.until is not None:
        return _monte_carlo_until(cfg, nominal, executor, out, overwrite, label)
    return _monte_carlo_fixed(cfg, nominal, executor, out, overwrite, label)[0]


def _monte_carlo_fixed(cfg: MonteCarloConfig, nominal: RobotParameters, executor: Executor | str | None,
                       out: str | Path | None, overwrite: bool,
                       progress: bool | str) -> tuple[MonteCarloResult, RunStats]:
    """One Monte Carlo study of ``cfg.n_samples`` samples per speed, and what its run did."""
    from .growth import range_key, ranges_in, tile_ranges

    smp = sample(cfg.uncertainty, cfg.n_samples, method=cfg.sampling, seed=cfg.seed, on_invalid="flag")
    si = cfg.series_index
    hashed = {"monte_carlo": cfg.to_dict(), "nominal": robot_record(nominal)}
    if cfg.extendable:  # chunks keyed by sample range, reused by a larger study of the same configuration
        have = finished_keys(out, hashed, overwrite)
        by_speed = [tile_ranges(cfg.n_samples, cfg.chunk_size, ranges_in(have, f"mc-s{k:03d}"))
                    for k in range(len(cfg.speeds))]
        keys = [[range_key(f"mc-s{k:03d}", a, b) for a, b in rr] for k, rr in enumerate(by_speed)]
    else:
        refuse_lhs_growth(out, hashed, overwrite, "monte_carlo", "n_samples")
        ranges = chunk_ranges(cfg.n_samples, cfg.chunk_size)
        by_speed = [ranges] * len(cfg.speeds)
        keys = [[f"mc-s{k:03d}-c{c:05d}" for c in range(len(ranges))] for k in range(len(cfg.speeds))]
    tasks = []
    where: dict[str, tuple[int, int]] = {}  # task key -> (speed index, chunk index)
    for k, speed in enumerate(cfg.speeds):
        for c, (a, b) in enumerate(by_speed[k]):
            series = SeriesSpec(keep_error=cfg.keep_series, n_paths=max(0, min(cfg.n_paths, b) - a)) \
                if k == si else None
            tasks.append(Task(key=keys[k][c], payload=ChunkSpec(
                trajectory=cfg.trajectory, speed=speed, uncertainty=cfg.uncertainty,
                values=np.asarray(smp.values[a:b]), simulation=cfg.simulation, controller=cfg.controller,
                nominal=nominal, series=series)))
            where[keys[k][c]] = (k, c)
    acc = _Accumulator(cfg, smp, by_speed, where)
    stats, ex_name = run_study(evaluate_chunk, tasks, acc.add, executor=executor, out=out, overwrite=overwrite,
                               config=hashed, progress=progress)
    ds = acc.dataset()
    ds.attrs.update(_provenance(cfg, "monte_carlo", series_speed_value=cfg.speeds[si]).to_attrs(stats, ex_name))
    return MonteCarloResult(ds), stats


def _mc_achieved(res: MonteCarloResult, rule: StopRule, confidence: float) -> tuple[dict[str, float], bool]:
    """The worst achieved measure over the speeds of every clause of a Monte Carlo rule."""
    from .growth import mc_halfwidths, target_met

    achieved: dict[str, float] = {}
    ok_all = True
    ds = res.dataset
    for t in rule.targets:
        worst, ok_t = -math.inf, True
        for i in range(ds.sizes["speed"]):
            est, hw = mc_halfwidths(ds[t.output].values[i], t, confidence)
            a, ok = target_met(est, hw, t)
            worst = max(worst, a) if math.isfinite(a) else math.inf
            ok_t &= ok
        achieved[t.text] = worst
        ok_all &= ok_t
    return achieved, ok_all


def _monte_carlo_until(cfg: MonteCarloConfig, nominal: RobotParameters, executor: Executor | str | None,
                       out: str | Path | None, overwrite: bool, progress: bool | str) -> MonteCarloResult:
    """Double the design from ``cfg.n_samples`` until ``cfg.until`` holds or ``cfg.max_samples`` is reached."""
    import json

    from .growth import budget_of, grow, parse_until, until_attrs

    rule = parse_until(str(cfg.until), kind="montecarlo", where="until")
    budget = budget_of(cfg.max_samples, cfg.n_samples)

    def stage(n: int, folder: str | Path | None, fresh: bool) -> tuple[MonteCarloResult, int, int]:
        res, stats = _monte_carlo_fixed(cfg.replace(n_samples=n, until=None, max_samples=None), nominal, executor,
                                        folder, fresh, progress)
        return res, stats.computed, stats.resumed

    def judge(res: MonteCarloResult, n: int) -> GrowthStage:
        achieved, ok = _mc_achieved(res, rule, cfg.confidence)
        return GrowthStage(n, n * len(cfg.speeds), achieved, ok)

    grown = grow(stage, judge, n_start=cfg.n_samples, budget=budget, out=out, overwrite=overwrite)
    res = grown.result
    ds = res.dataset
    ds.attrs.update(until_attrs(rule.text, budget, cfg.confidence, grown.stages))
    ds.attrs["chunks_computed"] = grown.computed
    ds.attrs["chunks_resumed"] = grown.resumed
    ds.attrs["config"] = json.dumps({**json.loads(ds.attrs["config"]), "until": rule.text, "max_samples": budget})
    return res


class _Accumulator:
    """Reduce chunk results as they arrive, in constant memory (unless time series are kept).

    Scalar outputs go straight to their (speed, sample) slots.  The force
    envelopes of the series speed are Welford running moments and min/max
    updated sample by sample in sample order (chunks arriving early wait in an
    :class:`~stewart_uq.runner.OrderedFeed`), so every number is the same to
    the bit whatever the executor, the worker count or the chunk size.
    """

    def __init__(self, cfg: MonteCarloConfig, smp: Samples, ranges: list[list[tuple[int, int]]],
                 where: dict[str, tuple[int, int]]) -> None:
        from .runner import OrderedFeed

        self.cfg, self.smp, self.by_speed, self.where = cfg, smp, ranges, where
        self.ranges = ranges[cfg.series_index]
        ns, nspd = cfg.n_samples, len(cfg.speeds)
        self.scal = {name: np.full((nspd, ns), np.nan) for name in SCALAR_OUTPUTS}
        self.status = np.zeros((nspd, ns), dtype=np.int64)
        self.feed = OrderedFeed(self._series)
        self.common: dict[str, NDArray[Any]] = {}
        self.count = 0.0
        self.mean: NDArray[np.float64] | None = None
        self.m2: NDArray[np.float64] | None = None
        self.fmin: NDArray[np.float64] | None = None
        self.fmax: NDArray[np.float64] | None = None
        self.forces: NDArray[np.float64] | None = None
        self.error: NDArray[np.float64] | None = None
        self.paths: list[NDArray[np.float64]] = []

    def add(self, task: Task[ChunkSpec], r: dict[str, NDArray[Any]]) -> None:
        k, c = self.where[task.key]
        a, b = self.by_speed[k][c]
        self.status[k, a:b] = r["status"]
        for name in SCALAR_OUTPUTS:
            if name in r:
                self.scal[name][k, a:b] = r[name]
        if k == self.cfg.series_index:
            self.feed.add(c, r)

    def _series(self, c: int, r: dict[str, NDArray[Any]]) -> None:
        a, b = self.ranges[c]
        f = r["forces"]
        if self.mean is None:
            self.common = {"time": r["time"], "q_desired": r["q_desired"], "desired_path": r["desired_path"]}
            shape = f.shape[1:]
            self.mean = np.zeros(shape)
            self.m2 = np.zeros(shape)
            self.fmin = np.full(shape, np.inf)
            self.fmax = np.full(shape, -np.inf)
            if self.cfg.keep_series:
                self.forces = np.full((self.cfg.n_samples, *shape), np.nan)
                self.error = np.full((self.cfg.n_samples, *shape), np.nan)
        assert self.mean is not None and self.m2 is not None and self.fmin is not None and self.fmax is not None
        ok = r["status"] == Status.OK
        for i in range(f.shape[0]):  # Welford, sample by sample, in sample order
            if not ok[i]:
                continue
            self.count += 1.0
            delta = f[i] - self.mean
            self.mean += delta / self.count
            self.m2 += delta * (f[i] - self.mean)
            np.minimum(self.fmin, f[i], out=self.fmin)
            np.maximum(self.fmax, f[i], out=self.fmax)
        if self.forces is not None and self.error is not None:
            self.forces[a:b] = f
            self.error[a:b] = r["error"]
        if "path" in r:
            self.paths.append(r["path"])

    def dataset(self) -> xr.Dataset:
        import xarray as xr

        cfg, smp = self.cfg, self.smp
        data: dict[str, Any] = {name: (("speed", "sample"), v, {"units": OUTPUTS[name].unit,
                                                                "long_name": OUTPUTS[name].description})
                                for name, v in self.scal.items()}
        data["status"] = (("speed", "sample"), self.status,
                          {"meaning": Status.meaning()})
        data["values"] = (("sample", "parameter"), np.asarray(smp.values))
        data["unit"] = (("sample", "parameter"), np.asarray(smp.unit))
        coords: dict[str, Any] = {"speed": np.asarray(cfg.speeds), "sample": np.arange(cfg.n_samples),
                                  "parameter": list(smp.names), "leg": np.arange(1, 7), "xyz": ["x", "y", "z"]}
        if self.mean is not None and self.m2 is not None:
            cnt = float(self.count)
            var = self.m2 / max(cnt - 1.0, 1.0) if cnt > 1 else np.full_like(self.mean, np.nan)
            coords["time"] = self.common["time"]
            tl = ("time", "leg")
            data["force_mean"] = (tl, self.mean if cnt > 0 else np.full_like(self.mean, np.nan), {"units": "N"})
            data["force_std"] = (tl, np.sqrt(var), {"units": "N"})
            data["force_min"] = (tl, self.fmin, {"units": "N"})
            data["force_max"] = (tl, self.fmax, {"units": "N"})
            data["force_count"] = ((), int(cnt))
            data["q_desired"] = (tl, self.common["q_desired"], {"units": "m"})
            data["desired_path"] = (("time", "xyz"), self.common["desired_path"], {"units": "m"})
            if self.forces is not None and self.error is not None:
                data["forces"] = (("sample", "time", "leg"), self.forces, {"units": "N"})
                data["error"] = (("sample", "time", "leg"), self.error, {"units": "m"})
            if self.paths:
                p = np.concatenate(self.paths)
                data["path"] = (("path_sample", "time", "xyz"), p, {"units": "m"})
                coords["path_sample"] = np.arange(p.shape[0])
        return xr.Dataset(data, coords=coords)


# ----------------------------------------------------------------------------- convergence
def running_statistics(y: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Running mean and sample standard deviation of ``y[:m]`` for m = 1..len(y) (NaN ignored)."""
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(y)
    cnt = np.cumsum(ok)
    s1 = np.cumsum(np.where(ok, y, 0.0))
    mean = s1 / np.maximum(cnt, 1)
    # Welford-free but stable enough: centre on the final mean first
    c = np.nanmean(y) if ok.any() else 0.0
    s2 = np.cumsum(np.where(ok, (y - c) ** 2, 0.0))
    var = (s2 - cnt * (mean - c) ** 2) / np.maximum(cnt - 1, 1)
    std = np.sqrt(np.maximum(var, 0.0))
    std[cnt < 2] = np.nan
    mean[cnt < 1] = np.nan
    return mean, std


def settled_size(values: ArrayLike, tol: float) -> int:
    """Smallest m such that ``|values[j] - values[-1]| <= tol |values[-1]|`` for every j >= m - 1."""
    v = np.asarray(values, dtype=float)
    final = v[-1]
    bad = ~(np.abs(v - final) <= tol * abs(final))
    idx = np.flatnonzero(bad)
    return 1 if idx.size == 0 else int(idx[-1]) + 2


@dataclass(frozen=True, eq=False)
class ConvergenceResult:
    """Running mean and standard deviation of the RMSE against the number of samples.

    Attributes
    ----------
    n : ndarray (N,)
        Number of samples 1..N.
    mean, std : ndarray (N,)
        Running mean and standard deviation of the RMSE [m].
    rmse : ndarray (N,)
        The RMSE of each sample, in design order [m].
    tol : float
        Relative tolerance.
    n_mean, n_std, n_required : int or None
        Smallest n at which the mean, the std, and both, stay within ``tol`` of
        their final values for the rest of the run; ``None`` (not converged)
        when the final value is undefined (NaN: every run failed, or fewer than
        two runs succeeded for the std).
    speed : float
        Peak speed of the study.
    attrs : dict
        Configuration, seed, versions; ``n_failed`` and ``failures`` (counts by
        status).
    n_failed : int
        Runs that failed (NaN RMSE, excluded from the statistics).
    """

    n: NDArray[np.int64]
    mean: NDArray[np.float64]
    std: NDArray[np.float64]
    rmse: NDArray[np.float64]
    tol: float
    n_mean: int | None
    n_std: int | None
    n_required: int | None
    speed: float
    attrs: dict[str, Any]
    n_failed: int = 0

    @property
    def converged(self) -> bool:
        """Whether both the running mean and std have a convergence verdict (``n_required`` is not None)."""
        return self.n_required is not None

    def to_xarray(self) -> xr.Dataset:
        """As an :class:`xarray.Dataset` (dim ``n``)."""
        import xarray as xr

        attrs = dict(self.attrs)
        # NetCDF attributes cannot be None: -1 stands for "not converged" (see ``converged``)
        def num(v: int | None) -> int:
            return -1 if v is None else int(v)

        attrs.update({"tol": self.tol, "n_mean": num(self.n_mean), "n_std": num(self.n_std),
                      "n_required": num(self.n_required), "speed": self.speed, "converged": int(self.converged),
                      "n_failed": int(self.n_failed)})
        return xr.Dataset({"running_mean": ("n", self.mean, {"units": "m"}),
                           "running_std": ("n", self.std, {"units": "m"}),
                           "rmse": ("n", self.rmse, {"units": "m"})}, coords={"n": self.n}, attrs=attrs)

    def summary(self) -> str:
        """One-paragraph summary (failures counted; no verdict on undefined statistics)."""
        n_total = int(self.n[-1]) if self.n.size else 0
        head = f"convergence at {speed_text(str(self.attrs.get('speed_name', 'speed')), self.speed)}: "
        failed = ""
        if self.n_failed:
            kinds = self.attrs.get("failures", "")
            failed = (f"{self.n_failed} of {n_total} runs failed{f' ({kinds})' if kinds else ''} and are excluded. ")
        if self.n_failed >= n_total:
            return head + failed + "not converged: no run succeeded, the mean and std are undefined."

        def at(v: int | None) -> str:
            return "not converged" if v is None else f"n = {v}"

        end = " (only at the end of the design: not settled)" if self.n_required == n_total and n_total > 1 else ""
        std = f"{self.std[-1]:.3e} m" if np.isfinite(self.std[-1]) else "undefined (fewer than 2 valid runs)"
        pr = self.precision()
        ci = ""
        if np.isfinite(pr["mean_halfwidth"]):
            ci = (f" With ns = {paper.NS} samples the 95 % intervals are +-{100 * pr['mean_halfwidth']:.2g} % of the "
                  f"mean and +-{100 * pr['std_halfwidth']:.2g} % of the std; +-{100 * self.tol:g} % needs about "
                  f"n = {pr['n_mean_ci']:.0f} (mean) and n = {pr['n_std_ci']:.0f} (std), whatever the design size.")
        return (head + failed + f"running mean within {100 * self.tol:g} % of its final value from "
                f"{at(self.n_mean)}, std from {at(self.n_std)}; both: {at(self.n_required)}{end} (of {n_total}; "
                f"the paper found ns = {paper.NS}). Final mean {self.mean[-1]:.4e} m, std {std}." + ci)

    def precision(self, n: int | None = None, confidence: float = 0.95) -> dict[str, float]:
        """Relative half-widths of the confidence intervals of the mean and the std of the RMSE at ``n`` samples.

        A criterion that does not depend on the size of the design: the half-widths follow from the spread of the
        RMSE, estimated from every valid run, and from ``n`` alone,

        - mean: ``z sigma / (sqrt(n) |mu|)``;
        - std: ``z sqrt((kappa - 1) / (4 n))`` (the delta method on the sample variance, with the kurtosis
          ``kappa`` of the RMSE; ``z / sqrt(2 n)`` for a normal law),

        and the sizes at which they reach ``tol``, ``n_mean_ci = (z sigma / (tol mu))^2`` and ``n_std_ci = z^2
        (kappa - 1) / (4 tol^2)``.

        Parameters
        ----------
        n : int, optional
            Number of samples (default: the paper's ns).
        confidence : float
            Confidence level of the intervals [-].

        Returns
        -------
        dict
            ``n``, ``confidence``, ``mean_halfwidth``, ``std_halfwidth`` (relative [-]), ``n_mean_ci``,
            ``n_std_ci`` (samples needed for ``tol``), ``kurtosis``; NaN when fewer than 4 runs succeeded.
        """
        from scipy import stats

        n = paper.NS if n is None else int(n)
        y = self.rmse[np.isfinite(self.rmse)]
        z = float(stats.norm.ppf(0.5 + confidence / 2))
        out = {"n": float(n), "confidence": confidence}
        if y.size < 4 or not np.std(y) > 0:
            nan = float("nan")
            return {**out, "mean_halfwidth": nan, "std_halfwidth": nan, "n_mean_ci": nan, "n_std_ci": nan,
                    "kurtosis": nan}
        mu, sigma = float(np.mean(y)), float(np.std(y, ddof=1))
        kappa = float(stats.kurtosis(y, fisher=False, bias=False))
        k1 = max(kappa - 1.0, 0.0)
        return {**out, "mean_halfwidth": z * sigma / (np.sqrt(n) * abs(mu)),
                "std_halfwidth": z * np.sqrt(k1 / (4.0 * n)),
                "n_mean_ci": (z * sigma / (self.tol * abs(mu))) ** 2, "n_std_ci": z * z * k1 / (4.0 * self.tol**2),
                "kurtosis": kappa}

    def plot(self, ax: list[Axes] | tuple[Axes, ...] | NDArray[np.object_] | None = None
             ) -> Figure | SubFigure:
        """Running mean and std against n."""
        from .plots import plot_convergence

        return plot_convergence(self, ax=ax)


def convergence_study(
    config: MonteCarloConfig | None = None,
    *,
    n_max: int = 1000,
    speed: float | None = None,
    tol: float = 0.01,
    controller_model: RobotParameters | None = None,
    executor: Executor | str | None = None,
    out: str | Path | None = None,
    overwrite: bool = False,
    progress: bool | str = False,
) -> ConvergenceResult:
    """Convergence of the RMSE statistics with the number of Monte Carlo samples.

    One design of ``n_max`` samples is simulated at one speed (default the
    configuration's series speed); the running mean and standard deviation
    of the RMSE over its first ``n`` samples are computed for every ``n``.
    Prefixes of a Latin hypercube are not Latin hypercubes, but its rows
    come in random order, so each prefix is a random subsample.

    Parameters
    ----------
    config : MonteCarloConfig, optional
        Trajectory, uncertainty, sampling, seed and simulation settings.
    n_max : int
        Size of the design.
    speed : float, optional
        Peak speed; default ``config.speeds[config.series_speed]``.
    tol : float
        Relative tolerance (default 1 %).

    Returns
    -------
    ConvergenceResult
    """
    cfg = MonteCarloConfig() if config is None else config
    if not (0 < tol < 1):
        raise ValueError(f"tol = {tol!r} is outside the allowed range (0, 1)")
    spd = cfg.speeds[cfg.series_index] if speed is None else float(speed)
    sub = cfg.replace(speeds=(spd,), n_samples=n_max, series_speed=0, keep_series=False, n_paths=0,
                      until=None, max_samples=None)
    res = monte_carlo(sub, controller_model=controller_model, executor=executor, out=out, overwrite=overwrite,
                      progress=progress)
    y = np.asarray(res.dataset["rmse"].values[0])
    mean, std = running_statistics(y)

    def verdict(v: NDArray[np.float64]) -> int | None:
        # no verdict on an undefined final value (NaN: all runs failed, or < 2 valid runs for the std)
        return settled_size(v, tol) if v.size and np.isfinite(v[-1]) else None

    n_mean = verdict(mean)
    n_std = verdict(std)
    attrs = {k: v for k, v in res.dataset.attrs.items()}
    n_failed = int(np.count_nonzero(~np.isfinite(y)))
    attrs["n_failed"] = n_failed
    status = np.asarray(res.dataset["status"].values[0])
    codes, counts = np.unique(status[status != Status.OK], return_counts=True)
    attrs["failures"] = ", ".join(f"{c} {Status.text(k)}"
                                  for k, c in zip(codes, counts, strict=True))
    return ConvergenceResult(
        n=np.arange(1, y.size + 1), mean=mean, std=std, rmse=y, tol=float(tol), n_mean=n_mean, n_std=n_std,
        n_required=None if n_mean is None or n_std is None else max(n_mean, n_std), speed=spd, attrs=attrs,
        n_failed=n_failed,
    )


def convergence_args(study: Study) -> dict[str, Any]:
    """Keyword arguments of :func:`convergence_study` for a specification's ``[convergence]`` table.

    ``seed``, ``sampling`` and ``chunk_size`` default to those of ``[montecarlo]``; the speed to the series speed.
    """
    t = study.convergence
    mc = study.montecarlo
    over: dict[str, Any] = {"seed": mc.seed if t.seed is None else t.seed,
                            "sampling": mc.sampling if t.sampling is None else t.sampling,
                            "until": None, "max_samples": None}  # the stopping rule is [montecarlo]'s own
    chunk = t.chunk_size or mc.chunk_size or study.run.chunk_size
    if chunk is not None:
        over["chunk_size"] = chunk
    return {"config": MonteCarloConfig.from_study(study, **over), "n_max": t.n_max, "speed": study.convergence_speed,
            "tol": t.tol}
