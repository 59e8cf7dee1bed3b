"""What the studies over chunks of samples share: the chunk, its evaluation, the provenance record.

A study of the robot (:mod:`stewart_uq.montecarlo`, :mod:`stewart_uq.sensitivity`) draws its design once,
splits the rows into chunks and hands each chunk to an executor (:mod:`stewart_uq.runner`).  A chunk is a
:class:`ChunkSpec` (frozen, picklable): the trajectory and its speed, the uncertainty model and the rows of
parameter values, the integrator and controller settings, the controller's robot and, when the study keeps
time series, a :class:`SeriesSpec`.  :func:`evaluate_chunk` turns it into the arrays a study keeps: the
status and every scalar output (:mod:`stewart_uq.outputs`) of every row, and the series asked for.  The task
function is a pure function of its chunk, so the numbers do not depend on the executor, the worker count or
the chunking.

:class:`Provenance` is the record of what a study was and where it ran (configuration and its hash, seed,
design, versions, machine, date) with the chunk counts of the run; it becomes the NetCDF attributes of a
result (:meth:`Provenance.to_attrs`).
"""

from __future__ import annotations

import dataclasses
import json
import platform
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Self

import numpy as np
from numpy.typing import NDArray

from . import __version__
from ._checks import is_integer
from .outputs import OUTPUTS, evaluate
from .params import RobotParameters
from .runner import CheckpointError, ChunkStore, RunStats, config_hash
from .simulation import SimulationResult, simulate
from .status import Status
from .study import ControllerSpec, SimulationSpec, TrajectorySpec
from .uncertainty import Method, UncertaintyModel

__all__ = [
    "SCALAR_OUTPUTS",
    "ChunkSpec",
    "Provenance",
    "SeriesSpec",
    "StudyConfig",
    "check_int",
    "check_study_memory",
    "evaluate_chunk",
    "finished_keys",
    "refuse_lhs_growth",
    "robot_record",
    "software_versions",
    "table_fields",
]

#: Scalar outputs computed for every simulation (:mod:`stewart_uq.outputs`).
SCALAR_OUTPUTS: tuple[str, ...] = tuple(OUTPUTS)


# ----------------------------------------------------------------------------- checks
def check_int(name: str, value: Any, low: int | None) -> None:
    """An integer (not a bool, not a float with an integral value) of at least ``low``.

    Raises
    ------
    ValueError
        Naming ``name``, the value and the allowed range.
    """
    if not is_integer(value):
        raise ValueError(f"{name} = {value!r} must be an integer" + (f" >= {low}" if low is not None else ""))
    if low is not None and value < low:
        raise ValueError(f"{name} = {value!r} is outside the allowed range [{low}, inf)")


def check_study_memory(what: str, nbytes: float) -> None:
    """Refuse a study whose arrays would not fit in memory, with the estimate [B], before any work."""
    from .simulation import _memory_limit

    limit = _memory_limit()
    if nbytes > limit:
        raise ValueError(f"{what}: the study needs about {nbytes / 2**30:.3g} GiB in memory, above the limit of "
                         f"{limit / 2**30:.3g} GiB; use fewer samples (or no keep_series)")


# ----------------------------------------------------------------------------- configurations
class StudyConfig:
    """What the configurations of the studies over chunks share (a base of frozen dataclasses).

    A subclass has the fields ``sampling`` (a design of :mod:`stewart_uq.sampling`), ``uncertainty`` (an
    :class:`~stewart_uq.uncertainty.UncertaintyModel`) and ``controller`` (a
    :class:`~stewart_uq.study.ControllerSpec`).
    """

    sampling: Method
    uncertainty: UncertaintyModel
    controller: ControllerSpec
    #: Every configuration is a dataclass (the fields :func:`dataclasses.replace` sees).
    __dataclass_fields__: ClassVar[dict[str, dataclasses.Field[Any]]]

    @property
    def extendable(self) -> bool:
        """Whether the design nests (``"random"``, ``"sobol"``): the study can grow on its folder."""
        from .growth import EXTENDABLE_SAMPLINGS

        return self.sampling in EXTENDABLE_SAMPLINGS

    @property
    def controller_model(self) -> RobotParameters:
        """The robot the controller's model is built on."""
        return self.controller.model_for(self.uncertainty.base)

    def replace(self, **changes: Any) -> Self:
        """Copy with some fields changed."""
        return dataclasses.replace(self, **changes)


def table_fields(table: object, names: tuple[str, ...]) -> dict[str, Any]:
    """The fields ``names`` that a study table has (a table of an older specification may lack some)."""
    return {name: getattr(table, name) for name in names if hasattr(table, name)}


# ----------------------------------------------------------------------------- one chunk
@dataclass(frozen=True)
class SeriesSpec:
    """The time series a chunk keeps besides its scalar outputs.

    Attributes
    ----------
    keep_error : bool
        Keep the joint errors ``error(sample, time, leg)`` [m] besides the leg forces ``forces`` [N].
    n_paths : int
        Keep the platform path ``path`` [m] of the first ``n_paths`` rows of the chunk.
    stride : int
        Keep every ``stride``-th output time (>= 1) of every series, ``time``, ``q_desired`` and
        ``desired_path`` included.
    """

    keep_error: bool = False
    n_paths: int = 0
    stride: int = 1


@dataclass(frozen=True, eq=False)
class ChunkSpec:
    """One chunk of a study: rows of uncertain-parameter values simulated in one batched call.

    Attributes
    ----------
    trajectory : TrajectorySpec
        Trajectory family, taken at ``speed`` on the nominal robot ``uncertainty.base``.
    speed : float
        Speed of the trajectory [m/s, rad/s or -, see ``trajectory.speed_name``].
    uncertainty : UncertaintyModel
        Maps the rows of ``values`` to robots.
    values : ndarray (m, k)
        Physical values of the uncertain parameters, one row per simulation.
    simulation : SimulationSpec
        Integrator settings.
    controller : ControllerSpec
        Gains and options of the controller.
    nominal : RobotParameters
        The robot the controller's model is built on.
    series : SeriesSpec or None
        The time series to keep (none by default: only the status and the scalar outputs).
    """

    trajectory: TrajectorySpec
    speed: float
    uncertainty: UncertaintyModel
    values: NDArray[np.float64]
    simulation: SimulationSpec
    controller: ControllerSpec
    nominal: RobotParameters
    series: SeriesSpec | None = None


def _chunk_outputs(res: SimulationResult) -> dict[str, NDArray[Any]]:
    """Reduce a batched :class:`SimulationResult` to what a study keeps: the status and every output."""
    return {"status": np.asarray(res.status).astype(np.int64), **evaluate(res)}


def evaluate_chunk(spec: ChunkSpec) -> dict[str, NDArray[Any]]:
    """Task function of the studies: simulate the rows of one chunk (module level: picklable).

    Parameters
    ----------
    spec : ChunkSpec

    Returns
    -------
    dict of ndarray
        ``status (m,)`` (an invalid row is :attr:`Status.INVALID`) and every scalar output ``(m,)``; with
        ``spec.series``: ``forces (m, n_t, 6)`` [N], ``error (m, n_t, 6)`` [m] when kept, ``path
        (n_paths, n_t, 3)`` [m] when asked for, ``time (n_t,)`` [s], ``q_desired (n_t, 6)`` [m] and
        ``desired_path (n_t, 3)`` [m].
    """
    um = spec.uncertainty
    traj = spec.trajectory.at_speed(spec.speed, um.base)
    plants, valid = um.to_parameters(spec.values, on_invalid="flag")
    res = simulate(traj, plants, controller_model=spec.nominal, gains=spec.controller.gains,
                   options=spec.simulation.options(spec.controller), record_pose=True)
    res = dataclasses.replace(res, status=np.where(valid, res.status, Status.INVALID))
    out = _chunk_outputs(res)
    s = spec.series
    if s is None:
        return out
    out["forces"] = res.forces
    if s.keep_error:
        out["error"] = res.error
    if s.n_paths > 0 and res.position is not None:
        out["path"] = res.position[:s.n_paths]
    out["time"] = res.time
    out["q_desired"] = res.q_desired
    out["desired_path"] = traj.evaluate(res.time).p
    if s.stride > 1:
        for name in ("forces", "error", "path"):
            if name in out:
                out[name] = np.ascontiguousarray(out[name][:, ::s.stride])
        for name in ("time", "q_desired", "desired_path"):
            out[name] = np.ascontiguousarray(out[name][::s.stride])
    return out


# ----------------------------------------------------------------------------- checkpoints
def robot_record(p: RobotParameters) -> dict[str, Any]:
    """The robot as it enters a checkpoint hash: every recorded field, arrays as arrays."""
    return {k: (None if v is None else v if isinstance(v, str) else np.asarray(v))
            for k, v in p.recorded_dict().items()}


def finished_keys(out: str | Path | None, hashed: Mapping[str, Any], overwrite: bool) -> set[str]:
    """Keys of the chunk files a checkpoint folder holds for this configuration (none without ``out``)."""
    if out is None:
        return set()
    with ChunkStore(out, hashed, overwrite=overwrite) as store:
        return store.finished()


def refuse_lhs_growth(out: str | Path | None, hashed: Mapping[str, Any], overwrite: bool, section: str,
                      size_key: str) -> None:
    """A clear message when a Latin-hypercube study is rerun larger on its folder (it cannot grow).

    Raises
    ------
    CheckpointError
        The folder holds the same study but for its size (``section[size_key]``), with a design that does
        not nest.
    """
    from .growth import check_extendable
    from .runner import _canonical

    if out is None or overwrite:
        return
    manifest = Path(out) / "chunks" / "study.json"
    try:
        old = json.loads(manifest.read_text())
        old_cfg = old["config"]
    except (OSError, ValueError, KeyError, TypeError):
        return
    if old.get("config_hash") == config_hash(hashed):
        return
    new_cfg = _canonical(hashed)
    try:
        same = {k: v for k, v in old_cfg[section].items() if k not in (size_key, "chunk_size")} == \
            {k: v for k, v in new_cfg[section].items() if k not in (size_key, "chunk_size")} and \
            old_cfg.get("nominal") == new_cfg.get("nominal")
    except (AttributeError, KeyError, TypeError):
        return
    if same:
        try:
            check_extendable(str(new_cfg[section].get("sampling")), "sampling")
        except ValueError as exc:
            raise CheckpointError(
                f"{Path(out) / 'chunks'} holds checkpoints of a different study configuration: the same study "
                f"with {size_key} = {old_cfg[section].get(size_key)} (this one: {new_cfg[section].get(size_key)}); "
                f"{exc}. Use another output folder, or --overwrite to discard them") from None


# ----------------------------------------------------------------------------- provenance
def software_versions() -> dict[str, str]:
    """Versions of this package, Python and the numerical libraries, by name (``stewart-uq``, ``Python``,
    ``numpy``, ``scipy``, ``numba``, ``xarray``)."""
    import numba
    import scipy
    import xarray

    return {"stewart-uq": __version__, "Python": platform.python_version(), "numpy": np.__version__,
            "scipy": scipy.__version__, "numba": numba.__version__, "xarray": xarray.__version__}


@dataclass(frozen=True)
class Provenance:
    """What a study was and where it ran: the record written into a result's attributes.

    Attributes
    ----------
    study : str
        ``"monte_carlo"``, ``"sensitivity"``, ...
    trajectory : TrajectorySpec
        The trajectory family (its kind and the name of its speed are recorded).
    seed : int
        Seed of the design.
    sampling : str
        Design of the unit hypercube.
    n_samples : int
        Samples of the design (per speed for Monte Carlo).
    outputs : tuple of str
        Outputs the study reports.
    config : dict
        The whole configuration (recorded as JSON).
    hashed : dict
        What defines the runs (its hash is recorded as ``config_hash``).
    extra : dict
        Further study-specific attributes, recorded after the common ones.
    created : str
        Local time of the record (ISO 8601).
    """

    study: str
    trajectory: TrajectorySpec
    seed: int
    sampling: str
    n_samples: int
    outputs: tuple[str, ...]
    config: Mapping[str, Any]
    hashed: Mapping[str, Any]
    extra: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    created: str = dataclasses.field(default_factory=lambda: time.strftime("%Y-%m-%dT%H:%M:%S%z"))

    def to_attrs(self, stats: RunStats | None = None, executor: str | None = None, *,
                 corrupt: bool = True) -> dict[str, Any]:
        """The NetCDF attributes: the record, the versions, the machine and, given ``stats``, the run.

        ``corrupt`` records ``chunks_recomputed_corrupt`` with the other chunk counts.
        """
        v = software_versions()
        attrs: dict[str, Any] = {
            "study": self.study,
            "trajectory_kind": self.trajectory.kind,
            "speed_name": self.trajectory.speed_name,
            "seed": int(self.seed),
            "sampling": self.sampling,
            "n_samples": int(self.n_samples),
            "outputs": ",".join(self.outputs),
            "config": json.dumps(dict(self.config)),
            "config_hash": config_hash(self.hashed),
            "stewart_uq_version": v["stewart-uq"],
            "numpy_version": v["numpy"],
            "scipy_version": v["scipy"],
            "numba_version": v["numba"],
            "python_version": v["Python"],
            "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
            "created": self.created,
            **self.extra,
        }
        if stats is not None:
            attrs["chunks_computed"] = stats.computed
            attrs["chunks_resumed"] = stats.resumed
            if corrupt:
                attrs["chunks_recomputed_corrupt"] = stats.recomputed_corrupt
            attrs["wall_time"] = stats.wall_time
            attrs["executor"] = executor
        return attrs
