"""Variance-based sensitivity of the robot's tracking accuracy (paper sections 4 and 5.2, Figs. 8-9).

:func:`robot_sensitivity` evaluates a pick-freeze (Saltelli) design of the
uncertain parameters with closed-loop simulations at one speed and returns
total-effect (and optionally first-order) Sobol indices with bootstrap
intervals, plus their convergence on nested prefixes of the design.  The
general estimator lives in :mod:`stewart_uq.sobol_indices`; the chunked, checkpointed
execution in :mod:`stewart_uq.runner`.

References
----------
.. [1] The paper (docs/paper.md), section 4 and eq. (13).
.. [2] A. Saltelli et al., "Variance based sensitivity analysis of model output.
   Design and estimator for the total sensitivity index", Comput. Phys. Commun.
   181 (2010) 259-270.
.. [3] M. J. W. Jansen, "Analysis of variance designs for model output",
   Comput. Phys. Commun. 117 (1999) 35-43.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from . import paper
from ._checks import is_integer
from .along import TrajectoryIndices, trajectory_indices
from .growth import GrowthStage
from .params import RobotParameters
from .runner import Executor, RunStats, Task, chunk_ranges, run_study
from .sobol_indices import (
    SobolConvergence,
    SobolDesign,
    SobolResult,
    analyze,
    index_convergence,
    sobol_design,
)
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
from .uncertainty import Method, UncertaintyModel

if TYPE_CHECKING:
    import xarray as xr
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure, SubFigure

__all__ = ["SensitivityConfig", "SensitivityResult", "robot_sensitivity"]


@dataclass(frozen=True)
class SensitivityConfig(StudyConfig):
    """A robot sensitivity study (frozen, validated).

    Parameters
    ----------
    trajectory : TrajectorySpec
        Trajectory family.
    speed : float
        Speed of the study (the paper: the maximum of the sweep) [m/s, rad/s or -, see
        ``trajectory.speed_name``].
    n : int
        Base samples ns (the paper: 195, giving N = ns (k + 1) = 1950 runs for k = 9).
    output : str
        Scalar output analysed, one of :data:`stewart_uq.outputs.OUTPUTS` (default ``rmse``); the indices of
        the others come from the same runs (:meth:`SensitivityResult.indices_for`).
    scheme : {"total", "first-and-total"}
        ``"total"``: A and A_B^(i), ``n (k + 1)`` runs, Jansen total effects (the paper).
        ``"first-and-total"``: adds B, ``n (k + 2)`` runs, Saltelli (2010) first-order indices.
    sampling : {"lhs", "random", "sobol"}
    seed : int
    bootstrap : int
        Bootstrap resamples of the confidence intervals.
    confidence : float
        Confidence level of the intervals.
    uncertainty : UncertaintyModel
        Uncertain parameters around the nominal robot ``uncertainty.base``.
    simulation : SimulationSpec
    controller : ControllerSpec
        Gains and options of the controller; its model is ``controller.model_for(uncertainty.base)``.
    chunk_size : int
        Runs per chunk (with a nested ``sampling``: whole pick-freeze rows, ``max(1, chunk_size // (k + 1))``
        rows of ``k + 1`` (or ``k + 2``) runs each).
    until : str or None
        Stopping rule of ``ci`` clauses (:func:`stewart_uq.growth.parse_until`, e.g. ``"ci<0.02"``: the
        half-width of the interval of every total index below 0.02): ``n`` doubles until the rule holds or
        ``max_samples`` is reached.  Needs a nested ``sampling`` (``"random"`` or ``"sobol"``).
    max_samples : int or None
        Budget of base samples of a study with ``until`` (default ``16 n``).
    series : bool
        Keep the time series of the joint errors and leg forces of every run (every ``series_stride``-th
        output time) and compute the indices along the trajectory (:mod:`stewart_uq.along`); memory
        ``2 x n_runs x n_t / series_stride x 6`` floats.
    series_stride : int
        Keep every ``series_stride``-th output time of the series (>= 1).
        Runs per chunk.
    groups : tuple of (name, tuple of parameter names)
        Groups of inputs whose group indices are wanted (``indices.groups``): one more block of ``n`` runs
        per group (:mod:`stewart_uq.sobol_indices`, "Groups of inputs").  A mapping is accepted.
    individual : bool
        Also the indices of every single input (default); ``False`` with groups: ``n (g + 2)`` runs.

    Notes
    -----
    ``output``, ``bootstrap``, ``confidence``, ``until`` and ``max_samples`` only analyse the runs: they are
    not part of the checkpoint hash, so changing them on a finished folder re-analyses the stored runs without
    simulating again.  With a nested ``sampling`` (:mod:`stewart_uq.growth`) ``n`` and ``chunk_size`` are not
    hashed either and the chunks are keyed by their pick-freeze rows: a larger ``n`` on the folder of a
    finished study computes only the new rows and gives the same bits as a fresh run of that size.
    """

    trajectory: TrajectorySpec = field(default_factory=TrajectorySpec)
    speed: float = 1.0
    n: int = paper.NS
    output: str = "rmse"
    scheme: str = "total"
    sampling: Method = "lhs"
    seed: int = paper.SEED
    bootstrap: int = paper.BOOTSTRAP
    confidence: float = 0.95
    uncertainty: UncertaintyModel = field(default_factory=UncertaintyModel.paper)
    simulation: SimulationSpec = field(default_factory=SimulationSpec)
    controller: ControllerSpec = field(default_factory=ControllerSpec)
    chunk_size: int = 195
    until: str | None = None
    max_samples: int | None = None
    series: bool = False
    series_stride: int = 10
    groups: Any = ()
    individual: bool = True

    def __post_init__(self) -> None:
        from .sobol_indices import check_groups

        groups = self.groups.items() if hasattr(self.groups, "items") else self.groups
        groups = tuple((str(g), tuple(str(m) for m in ([ms] if isinstance(ms, str) else ms))) for g, ms in groups)
        check_groups(groups, self.uncertainty.names)  # names the group and member of an error
        object.__setattr__(self, "groups", groups)
        if not self.individual and not groups:
            raise ValueError("individual = False needs groups (there would be no index to estimate)")
        if self.output not in SCALAR_OUTPUTS:
            raise ValueError(f"output = {self.output!r} is not one of {', '.join(SCALAR_OUTPUTS)}")
        if self.scheme not in ("total", "first-and-total"):
            raise ValueError(f"scheme = {self.scheme!r} is not one of 'total', 'first-and-total'")
        if not (float(self.speed) > 0 and np.isfinite(self.speed)):
            raise ValueError(f"speed = {self.speed!r} is outside the allowed range (0, inf)")
        from .sobol_indices import MIN_BOOTSTRAP_ROWS

        for name, low in (("n", MIN_BOOTSTRAP_ROWS), ("chunk_size", 1), ("seed", 0)):
            check_int(name, getattr(self, name), low)
        if not is_integer(self.bootstrap) \
                or self.bootstrap < 1:
            raise ValueError(f"bootstrap = {self.bootstrap!r} must be an integer >= 1")
        if not (isinstance(self.confidence, (int, float)) and 0.0 < self.confidence < 1.0):
            raise ValueError(f"confidence = {self.confidence!r} is outside the allowed range (0, 1)")
        if not is_integer(self.series_stride) \
                or self.series_stride < 1:
            raise ValueError(f"series_stride = {self.series_stride!r} is outside the allowed range [1, inf)")
        if self.series and not self.individual:
            raise ValueError("series = True needs individual = True: the indices along the trajectory are those of "
                             "every single input")
        if self.until is not None:
            from .growth import check_extendable, parse_until

            rule = parse_until(self.until, kind="sobol", where="until")
            if self.scheme == "total" and any(t.index == "first" for t in rule.targets):
                raise ValueError(f"until = {self.until!r} bounds first-order indices: use scheme = "
                                 "'first-and-total'")
            check_extendable(self.sampling, "sampling (with until)")
        if self.max_samples is not None and int(self.max_samples) < int(self.n):
            raise ValueError(f"max_samples = {self.max_samples!r} is outside the allowed range [{self.n}, inf) "
                             "(at least n)")

    def memory_estimate(self) -> int:
        """Bytes the study keeps in memory [B]: the design and outputs of every run and, with ``series``,
        the joint-error and force series (every ``series_stride``-th output time) and their analysis."""
        base = 8 * self.n_runs * (self.uncertainty.k + len(SCALAR_OUTPUTS) + 2)
        if not self.series:
            return base
        t_end = float(self.trajectory.at_speed(self.speed, self.uncertainty.base).t_end)
        n_t = math.ceil((math.ceil(t_end / self.simulation.output_dt) + 1) / int(self.series_stride))
        return base + 8 * self.n_runs * n_t * 6 * 3  # two series and the reshaped copy of the analysis

    @property
    def n_runs(self) -> int:
        """Number of simulations: ``n (k + 1)`` or ``n (k + 2)``, plus ``n`` per group."""
        k = self.uncertainty.k if self.individual else 0
        return self.n * ((k + 1 if self.scheme == "total" else k + 2) + len(self.groups))

    def runs_dict(self) -> dict[str, Any]:
        """What defines the runs (hashed for checkpoints): everything but the analysis settings.

        With a nested design (:attr:`extendable`) ``n`` and ``chunk_size`` are left out and
        ``"design": "nested-rows"`` is added; with ``series``, ``series_stride`` is added.
        """
        d: dict[str, Any] = {
            "trajectory": self.trajectory.identity(), "speed": float(self.speed), "n": int(self.n),
            "scheme": self.scheme, "sampling": self.sampling, "seed": int(self.seed),
            "uncertainty": self.uncertainty.to_dict(), "simulation": self.simulation.to_dict(),
            "controller": self.controller.to_dict(), "chunk_size": int(self.chunk_size),
            # only when used, so that the checkpoints of studies without groups keep their hash
            **({"groups": [[g, list(m)] for g, m in self.groups]} if self.groups else {}),
            **({"individual": False} if not self.individual else {}),
        }
        if self.extendable:
            del d["n"], d["chunk_size"]
            d["design"] = "nested-rows"
        if self.series:
            d["series_stride"] = int(self.series_stride)
        return d

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of the whole configuration (:meth:`runs_dict` and the analysis settings)."""
        d = {**self.runs_dict(), "n": int(self.n), "chunk_size": int(self.chunk_size), "output": self.output,
             "bootstrap": int(self.bootstrap), "confidence": float(self.confidence)}
        if self.until is not None:
            d["until"] = self.until
            d["max_samples"] = int(self.max_samples) if self.max_samples is not None else 16 * int(self.n)
        return d

    @classmethod
    def from_study(cls, study: Study, **changes: Any) -> SensitivityConfig:
        """The Sobol study of a specification (``[sensitivity]`` with the tables it uses).

        ``speed`` defaults to the fastest Monte Carlo speed, ``chunk_size`` to ``[run] chunk_size``, else 195.
        """
        t = study.sensitivity
        kw: dict[str, Any] = {
            "trajectory": study.trajectory, "speed": study.sensitivity_speed, "n": t.samples, "output": t.output,
            "scheme": t.scheme, "sampling": t.sampling, "seed": t.seed, "bootstrap": t.bootstrap,
            "confidence": t.confidence, "uncertainty": study.uncertain, "simulation": study.simulation,
            "controller": study.controller, "chunk_size": t.chunk_size or study.run.chunk_size or 195,
            "groups": t.groups, "individual": t.individual,
        }
        kw.update(table_fields(t, ("until", "max_samples", "series", "series_stride")))
        kw.update(changes)
        return cls(**kw)


@dataclass(frozen=True, eq=False)
class SensitivityResult:
    """Indices, their convergence and the raw outputs of a robot sensitivity study.

    Attributes
    ----------
    indices : SobolResult
        Total-effect (and first-order) indices with intervals.
    convergence : SobolConvergence
        Indices on nested prefixes of the design (n = 32, 64, ..., n).
    outputs : dict of ndarray (N,)
        Every scalar output of every run, in design order, and ``status``.
    config : SensitivityConfig
    attrs : dict
        Seed, versions, counts.
    design : SobolDesign
        The evaluated pick-freeze design.
    along : TrajectoryIndices or None
        Indices of the joint errors and leg forces at every kept output time (``config.series``).
    """

    indices: SobolResult
    convergence: SobolConvergence
    outputs: dict[str, NDArray[Any]]
    config: SensitivityConfig
    attrs: dict[str, Any]
    design: SobolDesign | None = None
    along: TrajectoryIndices | None = None

    def indices_for(self, output: str) -> SobolResult:
        """Indices of another scalar output of the same runs (no new simulation)."""
        if self.design is None:
            raise ValueError("indices_for needs the design")
        if output not in self.outputs or output == "status":
            raise ValueError(f"output = {output!r} is not one of {', '.join(SCALAR_OUTPUTS)}")
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return analyze(self.design, self.outputs[output], names=self.config.uncertainty.names,
                           bootstrap=self.config.bootstrap, confidence=self.config.confidence,
                           seed=self.config.seed)

    def to_xarray(self) -> xr.Dataset:
        """Indices (dim ``parameter``), outputs (dim ``run``) and attributes in one Dataset."""

        ds = self.indices.to_xarray()
        for name, v in self.outputs.items():
            ds[f"run_{name}"] = ("run", np.asarray(v))
        conv = self.convergence.to_xarray()
        for var in conv.data_vars:
            ds[f"convergence_{var}"] = conv[var].rename({d: f"convergence_{d}" for d in conv[var].dims
                                                         if d != "parameter"})
        if self.along is not None:
            ds = ds.merge(self.along.to_xarray(), combine_attrs="no_conflicts")
        ds.attrs.update({k: (v if isinstance(v, (int, float, str)) else str(v)) for k, v in self.attrs.items()})
        return ds

    def dominant(self, threshold: float = 0.1) -> list[str]:
        """Parameters whose total-effect index is at least ``threshold``, largest first."""
        order = np.argsort(-np.asarray(self.indices.total))
        return [self.indices.names[i] for i in order if self.indices.total[i] >= threshold]

    def table(self) -> str:
        """Text table of the indices with their interval half-widths."""
        r = self.indices
        lines = [f"{'parameter':>10} {'S_T':>8} {'+-':>7}" + (f" {'S_1':>8} {'+-':>7}" if r.first is not None else "")]
        def conf(v: float) -> str:  # an interval the bootstrap could not give is unknown, never zero
            return f"{v:7.4f}" if np.isfinite(v) else f"{'unknown':>7}"

        for i, name in enumerate(r.names):
            line = f"{name:>10} {r.total[i]:8.4f} {conf(r.total_conf[i])}"
            if r.first is not None and r.first_conf is not None:
                line += f" {r.first[i]:8.4f} {conf(r.first_conf[i])}"
            lines.append(line)
        if r.n_valid < 32:
            lines.append(f"(n = {r.n_valid} base samples: far too few for reliable indices; the intervals show how "
                         "little is known; use n >= 64)")
        if r.groups:
            lines += ["", r.group_table()]
        return "\n".join(lines)

    def _where(self) -> str:
        from .trajectory import speed_text

        c = self.config
        return f"{c.trajectory.kind} at {speed_text(c.trajectory.speed_name, c.speed)}"

    def plot(self, ax: Axes | None = None) -> Figure | SubFigure:
        """Bar chart of the indices with intervals (Figs. 8 and 9)."""
        fig = self.indices.plot(ax=ax)
        axes = fig.axes
        if axes:
            c = self.config
            axes[0].set_title(f"{self._where()}: Sobol indices of {c.output} (n = {c.n}, N = {c.n_runs} runs)")
        return fig

    def plot_along(self, quantity: str = "error_norm", *, index: str | None = None,
                   leg: int | None = None) -> Figure | SubFigure:
        """Stacked indices of the joint error (norm or one leg) or a leg force against time, above the motion.

        ``index`` defaults to ``"first"`` for a ``"first-and-total"`` design, else ``"total"``.

        Raises
        ------
        ValueError
            The study kept no series (``series = false``).
        """
        if self.along is None:
            raise ValueError("plot_along: the study kept no time series; run it with series = true (--series)")
        c = self.config
        which = index or ("first" if c.scheme == "first-and-total" else "total")
        what = {"error_norm": "norm of the joint errors", "error": f"joint error of leg {leg}",
                "force": f"force of leg {leg}"}.get(quantity, quantity)
        return self.along.plot(quantity, index=which, leg=leg,
                               title=f"{self._where()}: {which} Sobol indices of the {what} along the motion "
                                     f"(n = {c.n})")

    def plot_convergence(self, ax: Axes | None = None) -> Figure | SubFigure:
        """The indices on nested prefixes of the design against the base sample size."""
        c = self.config
        return self.convergence.plot(ax=ax, title=f"{self._where()}: Sobol indices of {c.output} against n")


def robot_sensitivity(
    config: SensitivityConfig | None = None,
    *,
    controller_model: RobotParameters | None = None,
    executor: Executor | str | None = None,
    out: str | Path | None = None,
    overwrite: bool = False,
    progress: bool | str = False,
) -> SensitivityResult:
    """Sobol indices of a scalar closed-loop output to the uncertain parameters.

    Failed runs (diverged, kinematics failure, invalid sample) give NaN
    outputs; :func:`stewart_uq.sobol_indices.analyze` then drops the whole
    pick-freeze row of each (for every index) and reports the count.

    Parameters
    ----------
    config : SensitivityConfig, optional
        Default: the circle at Vmax = 1 m/s, ns = 195, total effects of the RMSE.  With ``config.until`` the
        design doubles until the rule holds (the stages are in ``attrs["until_stages"]``); with
        ``config.series`` the indices along the trajectory are in :attr:`SensitivityResult.along`.
    controller_model : RobotParameters, optional
        The robot the controller's model is built on; default ``config.controller_model``.
    executor : Executor or str, optional
        ``"serial"`` (default), ``"threads"``, ``"processes"``, ``"dask"`` or an executor object.
    out : path, optional
        Checkpoint folder (resume on rerun; a nested design grows on it).
    overwrite : bool
    progress : bool

    Returns
    -------
    SensitivityResult
    """
    import json

    from .growth import budget_of, grow, parse_until, sobol_achieved, until_attrs

    cfg = SensitivityConfig() if config is None else config
    largest = cfg if cfg.until is None else cfg.replace(n=budget_of(cfg.max_samples, cfg.n), until=None,
                                                         max_samples=None)
    check_study_memory("robot_sensitivity", largest.memory_estimate())  # a growing study: at its budget
    nominal = cfg.controller_model if controller_model is None else controller_model
    label = (progress if isinstance(progress, str) else "sensitivity") if progress else False
    if cfg.until is None:
        return _sensitivity_fixed(cfg, nominal, executor, out, overwrite, label)[0]
    rule = parse_until(cfg.until, kind="sobol", where="until")
    budget = budget_of(cfg.max_samples, cfg.n)

    def stage(n: int, folder: str | Path | None, fresh: bool) -> tuple[SensitivityResult, int, int]:
        res, stats = _sensitivity_fixed(cfg.replace(n=n, until=None, max_samples=None), nominal, executor,
                                        folder, fresh, label)
        return res, stats.computed, stats.resumed

    def judge(res: SensitivityResult, n: int) -> GrowthStage:
        achieved, ok = sobol_achieved(res.indices, rule)
        return GrowthStage(n, res.config.n_runs, achieved, ok)

    grown = grow(stage, judge, n_start=int(cfg.n), budget=budget, out=out, overwrite=overwrite)
    res = grown.result
    final = cfg.replace(n=grown.stages[-1].n, max_samples=budget)
    attrs = {**res.attrs, **until_attrs(rule.text, budget, cfg.confidence, grown.stages),
             "chunks_computed": grown.computed, "chunks_resumed": grown.resumed}
    attrs["config"] = json.dumps(final.to_dict())
    return dataclasses.replace(res, config=final, attrs=attrs)


def _sensitivity_fixed(cfg: SensitivityConfig, nominal: RobotParameters, executor: Executor | str | None,
                       out: str | Path | None, overwrite: bool,
                       progress: bool | str) -> tuple[SensitivityResult, RunStats]:
    """One Sobol study of ``cfg.n`` base samples, and what its run did."""
    from .growth import range_key, ranges_in, tile_ranges

    um = cfg.uncertainty
    design = sobol_design(um.k, cfg.n, scheme=cfg.scheme, sampling=cfg.sampling, seed=cfg.seed,
                          groups=cfg.groups or None, names=um.names, individual=cfg.individual)
    X = design.physical(um)
    n_runs = X.shape[0]
    hashed = {"sensitivity": cfg.runs_dict(), "nominal": robot_record(nominal)}
    if cfg.extendable:  # whole pick-freeze rows per chunk, keyed by their row range
        rows = max(1, int(cfg.chunk_size) // design.n_blocks)
        have = finished_keys(out, hashed, overwrite)
        row_ranges = tile_ranges(design.n, rows, ranges_in(have, "sobol"))
        where = [design.evaluation_indices(slice(a, b)) for a, b in row_ranges]
        keys = [range_key("sobol", a, b) for a, b in row_ranges]
    else:
        refuse_lhs_growth(out, hashed, overwrite, "sensitivity", "n")
        ranges = chunk_ranges(n_runs, cfg.chunk_size)
        where = [np.arange(a, b) for a, b in ranges]
        keys = [f"sobol-c{c:05d}" for c in range(len(ranges))]
    stride = int(cfg.series_stride) if cfg.series else 0
    series = SeriesSpec(keep_error=True, n_paths=0, stride=stride) if stride else None
    tasks = [Task(key=keys[c], payload=ChunkSpec(
        trajectory=cfg.trajectory, speed=float(cfg.speed), uncertainty=um, values=np.asarray(X[idx]),
        simulation=cfg.simulation, controller=cfg.controller, nominal=nominal, series=series))
        for c, idx in enumerate(where)]
    rows_of = {keys[c]: idx for c, idx in enumerate(where)}
    outputs: dict[str, NDArray[Any]] = {name: np.full(n_runs, np.nan) for name in SCALAR_OUTPUTS}
    outputs["status"] = np.zeros(n_runs, dtype=np.int64)
    kept: dict[str, NDArray[Any]] = {}

    def consume(task: Task[ChunkSpec], r: dict[str, NDArray[Any]]) -> None:
        idx = rows_of[task.key]
        for name in outputs:
            if name in r:
                outputs[name][idx] = r[name]
        if stride:
            if not kept:
                kept.update({name: r[name] for name in ("time", "q_desired", "desired_path")})
                for name in ("forces", "error"):
                    kept[name] = np.full((n_runs, *r[name].shape[1:]), np.nan)
            for name in ("forces", "error"):
                kept[name][idx] = r[name]

    stats, ex_name = run_study(evaluate_chunk, tasks, consume, executor=executor, out=out, overwrite=overwrite,
                               config=hashed, progress=progress)
    y = outputs[cfg.output]
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the failure count is reported in the result
        indices = analyze(design, y, names=um.names, bootstrap=cfg.bootstrap, confidence=cfg.confidence,
                          seed=cfg.seed)
        conv = index_convergence(design, y, names=um.names, bootstrap=min(cfg.bootstrap, 300),
                                 confidence=cfg.confidence, seed=cfg.seed)
    along = None
    if stride:
        along = trajectory_indices(design, kept, outputs["status"] == Status.OK, um.names, stride)
    record = Provenance(
        study="sensitivity", trajectory=cfg.trajectory, seed=int(cfg.seed), sampling=cfg.sampling,
        n_samples=max(int(cfg.n), 2), outputs=SCALAR_OUTPUTS, config=cfg.to_dict(), hashed=cfg.runs_dict(),
        extra={"scheme": cfg.scheme, "output": cfg.output, "n_runs": n_runs,
               "n_failed_runs": int(np.count_nonzero(outputs["status"] != Status.OK))})
    attrs = record.to_attrs(stats, ex_name, corrupt=False)
    return SensitivityResult(indices=indices, convergence=conv, outputs=outputs, config=cfg, attrs=attrs,
                             design=design, along=along), stats
