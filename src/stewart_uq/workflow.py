"""The studies of a specification, run and written to a folder.

What the commands ``stewart-uq simulate``, ``montecarlo``, ``convergence``, ``sensitivity`` and ``run`` do, as
library functions taking a :class:`~stewart_uq.study.Study`: each writes its results (NetCDF, CSV), figures (PNG
and SVG), a text summary and the complete resolved specification ``study.toml`` into the output folder, so that
``--config OUT/study.toml`` reruns it exactly.  :func:`run_all` runs every study the file defines and writes a
report (``report.md``, ``report.html``) for the user's robot.
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .montecarlo import (
    ConvergenceResult,
    MonteCarloConfig,
    MonteCarloResult,
    convergence_args,
    convergence_study,
)
from .montecarlo import monte_carlo as _monte_carlo
from .runner import Executor, make_executor, write_netcdf_atomic
from .sensitivity import SensitivityConfig, SensitivityResult, robot_sensitivity
from .simulation import SimulationResult
from .study import Study
from .uncertainty import sample

__all__ = [
    "RunResult",
    "SimulationRun",
    "executor_for",
    "output_folder",
    "run_all",
    "run_convergence",
    "run_montecarlo",
    "run_sensitivity",
    "run_simulation",
    "save_figure",
    "write_indices_csv",
]


# ----------------------------------------------------------------------------- files
def output_folder(path: str | Path) -> Path:
    """Create ``path`` (and its parents) and check it is a writable folder, before any work.

    Raises
    ------
    NotADirectoryError, PermissionError
        ``path`` (or a parent) is a file, or the folder is not writable.
    """
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"--out {out}: is a file, not a folder")
    for parent in out.parents:
        if parent.exists() and not parent.is_dir():
            raise NotADirectoryError(f"--out {out}: {parent} is a file, not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".stewart-uq-write-test-{time.time_ns()}"
        probe.write_bytes(b"")
        probe.unlink()
    except PermissionError:
        raise PermissionError(f"--out {out}: the folder is not writable") from None
    return out


def check_reachable(study: Study) -> None:
    """Refuse, before any simulation, a trajectory the robot cannot follow (legs out of range, a singular pose).

    Raises
    ------
    SpecError
        Naming ``[trajectory]`` (its kind and geometry) and ``[robot]``, with what fails and where.
    """
    from .joint_space import WorkspaceError, check_workspace
    from .study import SpecError

    tr = study.trajectory
    try:
        check_workspace(tr.at_speed(tr.default_speed(), study.robot), study.controller_model)
    except WorkspaceError as exc:
        what = {"circle": f"a circle of radius {tr.radius:g} m", "rotation": f"a rotation of amplitude "
                f"{tr.amplitude:g} rad", "csv": f"the motion of {tr.file}"}[tr.kind]
        raise SpecError(f"{what} leaves the workspace of the robot of [robot]: {exc}; change [trajectory] "
                        "(radius, amplitude, center) or [robot] (z0, the joint circles)", table="trajectory",
                        has_value=False) from None


#: Files that mark a folder as holding a study's results (``stewart-uq simulate`` refuses to write over them).
STUDY_MARKERS = ("study.json", "report.md", "montecarlo.nc", "convergence.nc", "tolerances.nc")


def save_figure(fig: Any, out: Path, stem: str) -> list[Path]:
    """Write a figure as ``stem.png`` (130 dpi) and ``stem.svg`` into ``out``; returns the paths."""
    paths = [out / f"{stem}.png", out / f"{stem}.svg"]
    fig.savefig(paths[0], dpi=130)
    fig.savefig(paths[1])
    return paths


def write_indices_csv(res: Any, path: Path) -> None:
    """The indices as CSV: parameter, total, total_conf[, first, first_conf]."""
    r = res.indices if hasattr(res, "indices") else res
    header = "parameter,total,total_conf" + (",first,first_conf" if r.first is not None else "")
    rows = [header]
    for i, name in enumerate(r.names):
        row = f"{name},{r.total[i]:.6g},{r.total_conf[i]:.6g}"
        if r.first is not None and r.first_conf is not None:
            row += f",{r.first[i]:.6g},{r.first_conf[i]:.6g}"
        rows.append(row)
    path.write_text("\n".join(rows) + "\n")


def executor_for(study: Study) -> Executor:
    """The executor of ``[run]`` (executor, workers, scheduler); close it after use."""
    r = study.run
    return make_executor(r.executor, workers=r.workers, scheduler=r.scheduler)


class _Executor:
    """Use the given executor, or build (and close) the one of ``[run]``."""

    def __init__(self, study: Study, executor: Executor | str | None) -> None:
        self.own = executor is None
        self.ex: Executor | str = executor_for(study) if executor is None else executor

    def __enter__(self) -> Executor | str:
        return self.ex

    def __exit__(self, *exc: object) -> None:
        if self.own and not isinstance(self.ex, str):
            self.ex.close()


# ----------------------------------------------------------------------------- simulate
@dataclass(frozen=True, eq=False)
class SimulationRun:
    """What ``stewart-uq simulate`` computed.

    Attributes
    ----------
    result : SimulationResult
        A batch: the nominal robot and one sample of the uncertainty, or the ``[plant]`` alone.
    labels : tuple of str
        Name of each sample (``"nominal"``, ``"perturbed"`` or ``"plant"``).
    speed : float
        Speed of the trajectory [m/s, rad/s or -, ``speed_name``].
    speed_name : str
    files : list of Path
    """

    result: SimulationResult
    labels: tuple[str, ...]
    speed: float
    speed_name: str
    files: list[Path] = field(default_factory=list)

    def summary(self) -> str:
        """Two lines: trajectory, step and the RMSE of each sample with its status."""
        r, traj = self.result, self.result.trajectory
        rm = np.atleast_1d(r.rmse())
        st = r.status_names if isinstance(r.status_names, list) else [r.status_names]
        from .trajectory import speed_text

        lines = [f"{traj.name}: {speed_text(self.speed_name, self.speed)}, duration T = {traj.duration:.4g} s, "
                 f"dt = {r.stats['dt']:g} s"]
        lines += [f"  RMSE {lab} = {v:.4e} m ({s})" for lab, v, s in zip(self.labels, rm, st, strict=True)]
        return "\n".join(lines)


def run_simulation(study: Study, out: str | Path | None = None, *, fmt: str = "netcdf",
                   overwrite: bool = False) -> SimulationRun:
    """Simulate the study's plant against its controller (``stewart-uq simulate``).

    With a ``[plant]`` table: that plant alone against the controller built on ``[robot]`` (with
    ``[controller.model]``).  Without: the nominal robot (a perfect model) and one sample of ``[uncertainty]``
    drawn with ``[simulate] seed``.  The trajectory runs at ``[simulate] speed``.

    Parameters
    ----------
    study : Study
    out : path, optional
        Folder for ``simulation.nc`` (or ``.csv``), ``simulation.png`` and ``study.toml``.
    fmt : {"netcdf", "csv"}
        Format of the time series.
    overwrite : bool
        Write into a folder that holds another study's results (its ``study.toml`` is replaced).

    Returns
    -------
    SimulationRun
    """
    from .params import RobotParameters
    from .plots import plot_simulation
    from .simulation import simulate

    if fmt not in ("netcdf", "csv"):
        raise ValueError(f"--format {fmt!r} is not one of 'netcdf', 'csv'")
    folder = output_folder(out) if out is not None else None
    if folder is not None and not overwrite:
        from .runner import CheckpointError

        held = [m for m in STUDY_MARKERS if (folder / m).exists()] + [p.name for p in folder.glob("sensitivity_*.nc")]
        if held:
            raise CheckpointError(f"--out {folder} holds another study's results ({', '.join(held)}); choose another "
                                  "folder, or pass --overwrite to write the simulation (and its study.toml) there")
    check_reachable(study)
    speed = study.simulate.speed if study.simulate.speed is not None else study.trajectory.default_speed()
    traj = study.trajectory.at_speed(speed, study.robot)
    ctrl = study.controller_model
    if study.plant.changes:
        plants, labels = study.plant_robot.broadcast(1), ("plant",)  # type: tuple[RobotParameters, tuple[str, ...]]
    else:
        perturbed = sample(study.uncertain, 1, seed=study.simulate.seed).params
        plants, labels = RobotParameters.stack([study.robot, perturbed]), ("nominal", "perturbed")
    res = simulate(traj, plants, ctrl, gains=study.controller.gains, options=study.simulation_options)
    run = SimulationRun(res, labels, float(speed), study.trajectory.speed_name)
    if folder is None:
        return run
    files = []
    if fmt == "netcdf":
        ds = res.to_xarray().assign_coords(sample=list(labels))
        ds.attrs["speed"] = float(speed)
        ds.attrs["speed_name"] = study.trajectory.speed_name
        files.append(write_netcdf_atomic(ds, folder / "simulation.nc"))
    else:
        cols, names = [res.time], ["t"]
        for i, label in enumerate(labels):
            for what, arr in (("error", res.error), ("force", res.forces)):
                for leg in range(6):
                    cols.append(arr[i, :, leg])
                    names.append(f"{label}_{what}_{leg + 1}")
        np.savetxt(folder / "simulation.csv", np.column_stack(cols), delimiter=",", header=",".join(names),
                   comments="", fmt="%.10g")
        files.append(folder / "simulation.csv")
    fig = plot_simulation(res, sample=len(labels) - 1)
    files += save_figure(fig, folder, "simulation")[:1]
    files.append(study.write(folder / "study.toml"))
    (folder / "summary.txt").write_text(run.summary() + "\n")
    return dataclasses.replace(run, files=files)


# ----------------------------------------------------------------------------- studies
def run_montecarlo(study: Study, out: str | Path, *, executor: Executor | str | None = None, overwrite: bool = False,
                   progress: bool = False, config: MonteCarloConfig | None = None) -> MonteCarloResult:
    """The ``[montecarlo]`` study: ``montecarlo.nc``, the envelope and path figures, ``summary.txt``.

    Chunks are checkpointed in ``out`` (a rerun resumes); ``config`` replaces the one built from the study.
    """
    folder = output_folder(out)
    check_reachable(study)
    cfg = MonteCarloConfig.from_study(study) if config is None else config
    with _Executor(study, executor) as ex:
        res = _monte_carlo(cfg, executor=ex, out=folder, overwrite=overwrite, progress=progress)
    res.to_netcdf(folder / "montecarlo.nc")
    kind = cfg.trajectory.kind
    save_figure(res.plot_rmse(), folder, f"rmse_envelope_{kind}")
    save_figure(res.plot_forces(), folder, f"force_envelope_{kind}")
    save_figure(res.plot_paths(), folder, f"paths_{kind}")
    (folder / "summary.txt").write_text(res.summary() + "\n")
    study.write(folder / "study.toml")
    return res


def run_convergence(study: Study, out: str | Path, *, executor: Executor | str | None = None, overwrite: bool = False,
                    progress: bool = False) -> ConvergenceResult:
    """The ``[convergence]`` study: ``convergence.nc``, its figure and ``summary.txt``."""
    folder = output_folder(out)
    check_reachable(study)
    args = convergence_args(study)
    with _Executor(study, executor) as ex:
        res = convergence_study(**args, executor=ex, out=folder, overwrite=overwrite,
                                progress="convergence" if progress else False)
    write_netcdf_atomic(res.to_xarray(), folder / "convergence.nc")
    save_figure(res.plot(), folder, f"convergence_{study.trajectory.kind}")
    (folder / "summary.txt").write_text(res.summary() + "\n")
    study.write(folder / "study.toml")
    return res


def run_sensitivity(study: Study, out: str | Path, *, executor: Executor | str | None = None, overwrite: bool = False,
                    progress: bool = False, config: SensitivityConfig | None = None) -> SensitivityResult:
    """The ``[sensitivity]`` study: ``sensitivity_KIND.nc`` and ``.csv``, the index figures, ``summary.txt``."""
    folder = output_folder(out)
    check_reachable(study)
    cfg = SensitivityConfig.from_study(study) if config is None else config
    with _Executor(study, executor) as ex:
        res = robot_sensitivity(cfg, executor=ex, out=folder, overwrite=overwrite, progress=progress)
    kind = cfg.trajectory.kind
    write_netcdf_atomic(res.to_xarray(), folder / f"sensitivity_{kind}.nc")
    write_indices_csv(res, folder / f"sensitivity_{kind}.csv")
    save_figure(res.plot(), folder, f"sobol_{kind}")
    save_figure(res.plot_convergence(), folder, f"sobol_convergence_{kind}")
    if res.along is not None:
        save_figure(res.plot_along(), folder, f"sobol_along_{kind}")
    (folder / "summary.txt").write_text(sensitivity_summary(res) + "\n")
    study.write(folder / "study.toml")
    return res


def sensitivity_summary(res: SensitivityResult) -> str:
    """The table of indices with its header line."""
    from .growth import until_summary

    cfg = res.config
    from .report import notes_text
    from .trajectory import speed_text

    extra = until_summary(res.attrs)
    notes = notes_text(res)
    if notes:
        extra.append(notes)
    if res.along is not None:
        extra.append(along_summary(res))
    return (f"{cfg.trajectory.kind} at {speed_text(cfg.trajectory.speed_name, cfg.speed)}: {cfg.n_runs} runs "
            f"({res.attrs['n_failed_runs']} failed), output {cfg.output}\n" + res.table()
            + "".join("\n" + line for line in extra))


def along_summary(res: SensitivityResult) -> str:
    """One line per parameter: mean and peak (with its time) of its index of the joint-error norm over time."""
    return "" if res.along is None else res.along.summary()


# ----------------------------------------------------------------------------- run
@dataclass(frozen=True, eq=False)
class RunResult:
    """What :func:`run_all` computed and wrote.

    Attributes
    ----------
    study : Study
    results : dict
        ``montecarlo`` (MonteCarloResult), ``convergence`` (ConvergenceResult), ``sensitivity``
        (SensitivityResult), for the studies that ran.
    figures : dict of str to Path
    timings : dict of str to float
        Wall time of each stage [s].
    report : Path
        ``report.md`` (``report.html`` beside it).
    """

    study: Study
    results: dict[str, Any]
    figures: dict[str, Path]
    timings: dict[str, float]
    report: Path


def run_all(study: Study, out: str | Path, *, executor: Executor | str | None = None, overwrite: bool = False,
            progress: bool = False) -> RunResult:
    """Run every study of the specification (``[run] studies``, else the study tables of the file).

    Each study runs in its own sub-folder of ``out`` (``montecarlo/``, ``convergence/``, ``sensitivity/``, with
    their checkpoints); the results, figures and the report (``report.md``, ``report.html``) go into ``out``.

    Raises
    ------
    ValueError
        The specification defines no study.
    """
    from .report import write_study_report
    from .warmup import warm_up

    names = study.studies()
    if not names:
        raise ValueError("the study file defines no study: add a [montecarlo], [convergence] or [sensitivity] "
                         "table, or [run] studies = [\"montecarlo\", ...]")
    folder = output_folder(out)
    check_reachable(study)
    timings: dict[str, float] = {}
    t_all = time.perf_counter()
    t0 = time.perf_counter()
    warm_up()
    timings["compile"] = time.perf_counter() - t0
    results: dict[str, Any] = {}
    figures: dict[str, Path] = {}
    kind = study.trajectory.kind
    with _Executor(study, executor) as ex:
        for name in names:
            t0 = time.perf_counter()
            sub = folder / name
            if name == "montecarlo":
                res: Any = run_montecarlo(study, sub, executor=ex, overwrite=overwrite, progress=progress)
                res.to_netcdf(folder / "montecarlo.nc")
                for stem in (f"rmse_envelope_{kind}", f"force_envelope_{kind}", f"paths_{kind}"):
                    figures[stem] = _copy_figure(sub, folder, stem)
            elif name == "convergence":
                res = run_convergence(study, sub, executor=ex, overwrite=overwrite, progress=progress)
                write_netcdf_atomic(res.to_xarray(), folder / "convergence.nc")
                figures[f"convergence_{kind}"] = _copy_figure(sub, folder, f"convergence_{kind}")
            else:
                res = run_sensitivity(study, sub, executor=ex, overwrite=overwrite, progress=progress)
                write_netcdf_atomic(res.to_xarray(), folder / f"sensitivity_{kind}.nc")
                write_indices_csv(res, folder / f"sensitivity_{kind}.csv")
                stems = [f"sobol_{kind}", f"sobol_convergence_{kind}"]
                if res.along is not None:
                    stems.append(f"sobol_along_{kind}")
                for stem in stems:
                    figures[stem] = _copy_figure(sub, folder, stem)
            results[name] = res
            timings[name] = time.perf_counter() - t0
        workers = getattr(ex, "workers", None)
        ex_text = getattr(ex, "name", type(ex).__name__) + (f" ({workers} workers)" if workers else "")
    timings["total"] = time.perf_counter() - t_all
    study.write(folder / "study.toml")  # after the runs: a folder of another study is refused by its checkpoints first
    md = write_study_report(folder, study, results, figures, timings, executor=ex_text)
    (folder / "timings.json").write_text(json.dumps(timings, indent=1))
    return RunResult(study, results, figures, timings, md)


def _copy_figure(src: Path, dst: Path, stem: str) -> Path:
    import shutil

    for ext in ("png", "svg"):
        shutil.copyfile(src / f"{stem}.{ext}", dst / f"{stem}.{ext}")
    return dst / f"{stem}.png"
