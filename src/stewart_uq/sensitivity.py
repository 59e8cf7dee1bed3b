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
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import paper
from .montecarlo import SCALAR_OUTPUTS, _check_int, _mc_chunk, _robot_dict, _study_attrs, check_study_memory
from .params import RobotParameters
from .runner import Task, chunk_ranges, run_study
from .sobol_indices import (
    SobolConvergence,
    SobolDesign,
    SobolResult,
    analyze,
    index_convergence,
    sobol_design,
)
from .status import Status
from .study import ControllerSpec, SimulationOptions, Study, TrajectorySpec
from .uncertainty import UncertaintyModel

__all__ = ["SensitivityConfig", "SensitivityResult", "robot_sensitivity"]


@dataclass(frozen=True)
class SensitivityConfig:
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
    simulation : SimulationOptions
    controller : ControllerSpec
        Gains and options of the controller; its model is ``controller.model_for(uncertainty.base)``.
    chunk_size : int
        Runs per chunk.
    groups : tuple of (name, tuple of parameter names)
        Groups of inputs whose group indices are wanted (``indices.groups``): one more block of ``n`` runs
        per group (:mod:`stewart_uq.sobol_indices`, "Groups of inputs").  A mapping is accepted.
    individual : bool
        Also the indices of every single input (default); ``False`` with groups: ``n (g + 2)`` runs.

    Notes
    -----
    ``output``, ``bootstrap`` and ``confidence`` only analyse the runs: they are not part of the checkpoint
    hash, so changing them on a finished folder re-analyses the stored runs without simulating again.
    """

    trajectory: TrajectorySpec = field(default_factory=TrajectorySpec)
    speed: float = 1.0
    n: int = paper.NS
    output: str = "rmse"
    scheme: str = "total"
    sampling: str = "lhs"
    seed: int = paper.SEED
    bootstrap: int = paper.BOOTSTRAP
    confidence: float = 0.95
    uncertainty: UncertaintyModel = field(default_factory=UncertaintyModel.paper)
    simulation: SimulationOptions = field(default_factory=SimulationOptions)
    controller: ControllerSpec = field(default_factory=ControllerSpec)
    chunk_size: int = 195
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
            _check_int(name, getattr(self, name), low)
        if isinstance(self.bootstrap, bool) or not isinstance(self.bootstrap, (int, np.integer)) \
                or self.bootstrap < 1:
            raise ValueError(f"bootstrap = {self.bootstrap!r} must be an integer >= 1")
        if not (isinstance(self.confidence, (int, float)) and 0.0 < self.confidence < 1.0):
            raise ValueError(f"confidence = {self.confidence!r} is outside the allowed range (0, 1)")

    @property
    def controller_model(self) -> RobotParameters:
        """The robot the controller's model is built on."""
        return self.controller.model_for(self.uncertainty.base)

    @property
    def n_runs(self) -> int:
        """Number of simulations: ``n (k + 1)`` or ``n (k + 2)``, plus ``n`` per group."""
        k = self.uncertainty.k if self.individual else 0
        return self.n * ((k + 1 if self.scheme == "total" else k + 2) + len(self.groups))

    def runs_dict(self) -> dict[str, Any]:
        """What defines the runs (hashed for checkpoints): everything but the analysis settings."""
        return {
            "trajectory": self.trajectory.identity(), "speed": float(self.speed), "n": int(self.n),
            "scheme": self.scheme, "sampling": self.sampling, "seed": int(self.seed),
            "uncertainty": self.uncertainty.to_dict(), "simulation": self.simulation.to_dict(),
            "controller": self.controller.to_dict(), "chunk_size": int(self.chunk_size),
            # only when used, so that the checkpoints of studies without groups keep their hash
            **({"groups": [[g, list(m)] for g, m in self.groups]} if self.groups else {}),
            **({"individual": False} if not self.individual else {}),
        }

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of the whole configuration (:meth:`runs_dict` and the analysis settings)."""
        return {**self.runs_dict(), "output": self.output, "bootstrap": int(self.bootstrap),
                "confidence": float(self.confidence)}

    def replace(self, **changes: Any) -> SensitivityConfig:
        """Copy with some fields changed."""
        return dataclasses.replace(self, **changes)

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
    """

    indices: SobolResult
    convergence: SobolConvergence
    outputs: dict[str, NDArray[Any]]
    config: SensitivityConfig
    attrs: dict[str, Any]
    design: SobolDesign | None = None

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

    def to_xarray(self) -> Any:
        """Indices (dim ``parameter``), outputs (dim ``run``) and attributes in one Dataset."""

        ds = self.indices.to_xarray()
        for name, v in self.outputs.items():
            ds[f"run_{name}"] = ("run", np.asarray(v))
        conv = self.convergence.to_xarray()
        for name in conv.data_vars:
            ds[f"convergence_{name}"] = conv[name].rename({d: f"convergence_{d}" for d in conv[name].dims
                                                           if d != "parameter"})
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

    def plot(self, ax: Any = None) -> Any:
        """Bar chart of the indices with intervals (Figs. 8 and 9)."""
        fig = self.indices.plot(ax=ax)
        axes = fig.axes
        if axes:
            c = self.config
            axes[0].set_title(f"{self._where()}: Sobol indices of {c.output} (n = {c.n}, N = {c.n_runs} runs)")
        return fig

    def plot_convergence(self, ax: Any = None) -> Any:
        """The indices on nested prefixes of the design against the base sample size."""
        c = self.config
        return self.convergence.plot(ax=ax, title=f"{self._where()}: Sobol indices of {c.output} against n")


def _sens_chunk(payload: dict[str, Any]) -> dict[str, NDArray[Any]]:
    return _mc_chunk(payload)


def robot_sensitivity(
    config: SensitivityConfig | None = None,
    *,
    controller_model: RobotParameters | None = None,
    executor: Any = None,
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
        Default: the circle at Vmax = 1 m/s, ns = 195, total effects of the RMSE.
    controller_model : RobotParameters, optional
        The robot the controller's model is built on; default ``config.controller_model``.
    executor : Executor or str, optional
        ``"serial"`` (default), ``"threads"``, ``"processes"``, ``"dask"`` or an executor object.
    out : path, optional
        Checkpoint folder (resume on rerun).
    overwrite : bool
    progress : bool

    Returns
    -------
    SensitivityResult
    """
    cfg = SensitivityConfig() if config is None else config
    check_study_memory("robot_sensitivity", 8.0 * cfg.n_runs * (cfg.uncertainty.k + len(SCALAR_OUTPUTS) + 2))
    um = cfg.uncertainty
    nominal = cfg.controller_model if controller_model is None else controller_model
    design = sobol_design(um.k, cfg.n, scheme=cfg.scheme, sampling=cfg.sampling, seed=cfg.seed,
                          groups=cfg.groups or None, names=um.names, individual=cfg.individual)
    X = design.physical(um)
    n_runs = X.shape[0]
    ranges = chunk_ranges(n_runs, cfg.chunk_size)
    tasks = [
        Task(key=f"sobol-c{c:05d}", payload={
            "chunk_index": c, "trajectory": cfg.trajectory, "speed": float(cfg.speed), "uncertainty": um,
            "values": np.asarray(X[a:b]), "simulation": cfg.simulation, "nominal": nominal,
            "controller": cfg.controller, "series": False, "keep_series": False, "n_paths": 0,
        })
        for c, (a, b) in enumerate(ranges)
    ]
    outputs: dict[str, NDArray[Any]] = {name: np.full(n_runs, np.nan) for name in SCALAR_OUTPUTS}
    outputs["status"] = np.zeros(n_runs, dtype=np.int64)

    def consume(task: Task, r: dict[str, NDArray[Any]]) -> None:
        a, b = ranges[task.payload["chunk_index"]]
        for name in outputs:
            if name in r:
                outputs[name][a:b] = r[name]

    stats, ex_name = run_study(_sens_chunk, tasks, consume, executor=executor, out=out, overwrite=overwrite,
                               config={"sensitivity": cfg.runs_dict(), "nominal": _robot_dict(nominal)},
                               progress=(progress if isinstance(progress, str) else "sensitivity") if progress
                               else False)
    y = outputs[cfg.output]
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the failure count is reported in the result
        indices = analyze(design, y, names=um.names, bootstrap=cfg.bootstrap, confidence=cfg.confidence,
                          seed=cfg.seed)
        conv = index_convergence(design, y, names=um.names, bootstrap=min(cfg.bootstrap, 300),
                                 confidence=cfg.confidence, seed=cfg.seed)
    mc_like = _study_attrs_sens(cfg)
    mc_like.update({"n_runs": n_runs, "n_failed_runs": int(np.count_nonzero(outputs["status"] != Status.OK)),
                    "chunks_computed": stats.computed, "chunks_resumed": stats.resumed,
                    "wall_time": stats.wall_time, "executor": ex_name})
    return SensitivityResult(indices=indices, convergence=conv, outputs=outputs, config=cfg, attrs=mc_like,
                             design=design)


def _study_attrs_sens(cfg: SensitivityConfig) -> dict[str, Any]:
    from .montecarlo import MonteCarloConfig

    base = _study_attrs(MonteCarloConfig(trajectory=cfg.trajectory, speeds=(cfg.speed,), n_samples=max(cfg.n, 2),
                                         seed=cfg.seed, uncertainty=cfg.uncertainty, sampling=cfg.sampling,
                                         simulation=cfg.simulation, controller=cfg.controller), "sensitivity")
    import json

    from .runner import config_hash

    base["config"] = json.dumps(cfg.to_dict())
    base["config_hash"] = config_hash(cfg.runs_dict())
    base["scheme"] = cfg.scheme
    base["output"] = cfg.output
    return base
