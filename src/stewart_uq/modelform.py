"""The model-form study: the paper's claim table under several readings of its unstated modelling choices.

The paper leaves modelling choices unstated (the leg members, whether the controller's model holds the joint
friction, the unit and so the size of the spherical friction).  :func:`model_form` reruns the reproduction's
claim table (:func:`~stewart_uq.reproduction.reproduce`, at its ``--quick`` or the paper's sizes) under every
*reading*, a combination of the values of a few switches, and writes the claims x readings matrix:

* ``model_form.csv``: one row per claim, one column per reading (first column the claim); each cell ``yes (..)``
  or ``no (..)`` with the deciding number;
* ``model_form.nc``: the same as NetCDF (``holds`` 1 / 0 / -1 for yes / no / not a claim, ``value``,
  ``measured``; the switches as coordinates along ``reading``);
* ``report.md`` / ``report.html``: the matrix, the readings under which the most claims hold, which single
  switch flips each claim, the Sobol indices of each verdict with the switches as discrete uncertain inputs
  (:func:`verdict_indices`), and the force claim (31 % at t = 0.47 s) under every reasonable definition, at the
  paper's circle speeds and the reproduction's, with the reproduction's sample count;
* ``readings/<label>/``: every reading's reproduction (NetCDF results, ``claims.json``, ``study.toml``; with
  ``figures=True`` also its figures and report).

The default readings (:data:`SWITCHES`) are the product of

* ``legs`` in {"solid", "massless"}: steel members of 71 kg in all, or the platform alone (docs/conventions.md,
  "Model options");
* ``compensate_friction`` in {true, false}: the controller's model holds the nominal joint friction, or none;
* ``cs`` in {0.2, 0.002} [N m s/rad]: Table 1's number read as a rotational damping in N m s/rad, or a hundred
  times smaller (the order of 0.2 N s/m acting at a lever arm of 0.1 m, 0.2 x 0.1^2 N m s/rad).

``leg_spin`` in {"none", "universal"} (the legs' spin about their axes; :data:`EXTRA_SWITCHES`) is a switch on
request only: at the paper's sizes it flips no claim.

Runs are shared between readings only where they are the same runs: the kernels compile once, one executor
serves every reading, and a reading equal to another is run once; every switch changes the simulated plant or
its controller, so no simulation is shared beyond that.
"""

from __future__ import annotations

import csv
import itertools
import json
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from . import paper
from .params import LEG_MODELS, MODEL_OPTIONS, RobotParameters, unused_leg_fields
from .runner import Executor
from .study import Study

if TYPE_CHECKING:
    import xarray as xr

__all__ = ["CONTROLLER_SWITCHES", "EXTRA_SWITCHES", "SWITCHES", "ModelFormResult", "force_definitions", "model_form", "readings_of",
           "verdict_indices"]

#: The default switches and their values, the study's reading first: the model-form study runs their product.
SWITCHES: dict[str, tuple[Any, ...]] = {
    "legs": ("solid", "massless"),
    "compensate_friction": (True, False),
    "cs": (paper.ROBOT["cs"], paper.ROBOT["cs"] / 100.0),
}

#: Switches ``--switches`` also accepts, outside the default product: ``leg_spin`` (docs/conventions.md, "Spin of
#: the legs") flips no claim at the paper's sizes (docs/validation.md, "Model-form study"; every deciding number
#: within 2 %), so it would double the default study for nothing; ask for it by name to check another robot.
EXTRA_SWITCHES: dict[str, tuple[Any, ...]] = {"leg_spin": ("none", "universal")}

#: Switches that are options of ``[controller]`` (the others are fields of ``[robot]``).
CONTROLLER_SWITCHES: tuple[str, ...] = ("compensate_friction", "model_legs")

#: A force variation within this band [%] counts as "about 31 %" (the paper's number +- 20 %).
FORCE_BAND: tuple[float, float] = (0.8 * paper.FORCE_CLAIM_PCT, 1.2 * paper.FORCE_CLAIM_PCT)


def _check_switches(switches: Mapping[str, Sequence[Any]]) -> None:
    """Every switch is a ``[robot]`` field or a controller option, with at least one value."""
    robot_keys = (*RobotParameters.scalar_field_names(), *MODEL_OPTIONS)
    allowed = (*robot_keys, *CONTROLLER_SWITCHES)
    for key, values in switches.items():
        if key not in allowed:
            raise ValueError(f"model_form: switch {key!r} is not a [robot] field or a controller option; "
                             f"allowed: {', '.join(allowed)}")
        if isinstance(values, (str, bytes)) or len(values) == 0:
            raise ValueError(f"model_form: switch {key!r} = {values!r} must be a non-empty list of values")
        if key in MODEL_OPTIONS or key == "model_legs":
            choices = LEG_MODELS if key == "model_legs" else MODEL_OPTIONS[key]
            bad = [v for v in values if v not in choices]
            if bad:
                raise ValueError(f"model_form: switch {key!r} has the value {bad[0]!r}, not one of "
                                 f"{', '.join(map(repr, choices))}")
        if key == "compensate_friction" and any(not isinstance(v, bool) for v in values):
            raise ValueError(f"model_form: switch 'compensate_friction' = {list(values)!r} must hold true / false")


def readings_of(switches: Mapping[str, Sequence[Any]] | None = None) -> list[dict[str, Any]]:
    """The readings: the product of the switches' values, in order (the first value of every switch first).

    Parameters
    ----------
    switches : mapping, optional
        Switch name -> values; default :data:`SWITCHES`.

    Returns
    -------
    list of dict
        One ``{switch: value}`` per reading.
    """
    sw = dict(SWITCHES if switches is None else switches)
    _check_switches(sw)
    return [dict(zip(sw, combo, strict=True)) for combo in itertools.product(*sw.values())]


def _value_text(key: str, value: Any) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    return f"{value:g}" if isinstance(value, float) else str(value)


def reading_label(reading: Mapping[str, Any]) -> str:
    """A short column name: ``legs=solid,compensate_friction=yes,cs=0.2``."""
    return ",".join(f"{k}={_value_text(k, v)}" for k, v in reading.items())


def apply_reading(study: Study, reading: Mapping[str, Any]) -> Study:
    """``study`` with the switches of ``reading`` set (the uncertainty follows the changed robot)."""
    robot_changes = {k: v for k, v in reading.items() if k not in CONTROLLER_SWITCHES}
    ctrl_changes = {k: v for k, v in reading.items() if k in CONTROLLER_SWITCHES}
    robot = study.robot
    if robot_changes:
        for name, value in unused_leg_fields(robot, robot_changes.get("legs", robot.legs)).items():
            robot_changes.setdefault(name, value)
        robot = robot.replace(**{k: (float(v) if k not in MODEL_OPTIONS and v is not None else v)
                                 for k, v in robot_changes.items()})
    controller = study.controller.replace(**ctrl_changes) if ctrl_changes else study.controller
    return study.replace(robot=robot, controller=controller)


def _study_value(study: Study, key: str) -> Any:
    return getattr(study.controller, key) if key in CONTROLLER_SWITCHES else getattr(study.robot, key)


@dataclass(frozen=True, eq=False)
class ModelFormResult:
    """What :func:`model_form` computed and wrote.

    Attributes
    ----------
    readings : list of dict
        The readings (switch -> value), in column order.
    labels : list of str
        Their column names.
    claims : list of str
        The claims (``"section: claim"``), in row order.
    holds : ndarray of shape (claims, readings)
        ``"yes"``, ``"no"`` or ``"n/a"``.
    values : ndarray of shape (claims, readings)
        The deciding number of each cell, as text.
    measured : ndarray of shape (claims, readings)
        The measured evidence of each cell (the reproduction's "measured" column).
    baseline : int
        The column of the study's own reading (the switches at the study's values), or 0.
    best : list of int
        The columns under which the most claims hold.
    flips : dict of str to list of str
        Per claim, the switches that flip its verdict alone, from the baseline reading (``"cs -> 0.002"``).
    force : dict
        Reading label -> its force-claim definitions (:func:`force_definitions`): the baseline reading and the
        first of the best ones.
    timings : dict of str to float
        Wall time per reading [s] and in total.
    out : Path
        The output folder.
    sizes : ReproduceSpec
        The reproduction's sizes (resolved).
    """

    readings: list[dict[str, Any]]
    labels: list[str]
    claims: list[str]
    holds: np.ndarray
    values: np.ndarray
    measured: np.ndarray
    baseline: int
    best: list[int]
    flips: dict[str, list[str]]
    force: dict[str, Any]
    timings: dict[str, float]
    out: Path
    sizes: Any = None

    def n_hold(self) -> NDArray[np.int64]:
        """Number of claims that hold under each reading."""
        n: NDArray[np.int64] = np.sum(self.holds == "yes", axis=0)
        return n

    def to_xarray(self) -> xr.Dataset:
        """The matrix as an ``xarray.Dataset`` (dims ``claim``, ``reading``; the switches as coordinates)."""
        import xarray as xr

        code = np.where(self.holds == "yes", 1, np.where(self.holds == "no", 0, -1)).astype(np.int8)
        coords: dict[str, Any] = {"claim": list(self.claims), "reading": list(self.labels)}
        for key in self.readings[0]:
            vals = [r[key] for r in self.readings]
            coords[key] = ("reading", np.array([int(v) for v in vals], dtype=np.int8) if isinstance(vals[0], bool)
                           else np.array(vals))
        ds = xr.Dataset(
            {"holds": (("claim", "reading"), code, {"meaning": "1: the claim holds, 0: it does not, -1: not a claim"}),
             "value": (("claim", "reading"), self.values.astype(str)),
             "measured": (("claim", "reading"), self.measured.astype(str)),
             "n_hold": ("reading", self.n_hold().astype(np.int64))},
            coords=coords,
            attrs={"study": "model_form", "baseline": self.labels[self.baseline],
                   "best": json.dumps([self.labels[i] for i in self.best]), "flips": json.dumps(self.flips),
                   "switches": json.dumps({k: [r[k] for r in self.readings] for k in self.readings[0]}),
                   "force": json.dumps(self.force, default=float)},
        )
        keys = list(self.readings[0])
        try:
            indices = verdict_indices(self.readings, self.holds)
        except ValueError:  # not a full product of the switches
            return ds
        s1 = np.full((len(self.claims), len(keys)), np.nan)
        st = np.full_like(s1, np.nan)
        for i, idx in enumerate(indices):
            if idx is not None:
                s1[i] = [idx[k][0] for k in keys]
                st[i] = [idx[k][1] for k in keys]
        ds = ds.assign_coords(switch=keys)
        ds["verdict_s1"] = (("claim", "switch"), s1, {"meaning": "first-order Sobol index of the verdict "
                                                                  "(NaN: the same verdict under every reading)"})
        ds["verdict_st"] = (("claim", "switch"), st, {"meaning": "total-effect Sobol index of the verdict"})
        return ds


# ============================================================================================== the force claim
def force_definitions(mc_results: Sequence[Any], durations: Sequence[float], t: float = paper.FORCE_CLAIM_TIME,
                      leg: int = 1) -> dict[str, Any]:
    """The paper's force claim (leg 1 varies by 31 % of its mean at t = 0.47 s) under every reasonable definition.

    Parameters
    ----------
    mc_results : sequence of MonteCarloResult
        One circle Monte Carlo result per speed, each with the force envelopes of that speed (its last speed).
    durations : sequence of float
        The motion time ``T`` of each [s] (the envelopes also cover the rest after it).
    t : float
        The instant [s] (the paper's 0.47 s).
    leg : int
        The leg (1-based).

    Returns
    -------
    dict
        ``rows``: per speed, the duration ``T`` [s], ``t / T``, the mean force at ``t`` [N], its peak over the
        motion ``max |mean|`` [N], and the spreads at ``t`` in % -- ``range/mean`` (max - min over the
        samples), ``2sigma/mean``, ``4sigma/mean`` (the width of the +-2 sigma band), ``range/peak``,
        ``2sigma/peak`` -- and the largest ``range/mean`` over the motion with its time; ``matches``: the
        (speed, definition) pairs within :data:`FORCE_BAND`; ``band``.  The forces are the commanded ones, which
        are the actuator forces (no actuator dynamics), so "commanded or actual" is one definition here.
    """
    rows = []
    defs = ("range/mean", "2sigma/mean", "4sigma/mean", "range/peak", "2sigma/peak")
    matches = []
    for mc, duration in zip(mc_results, durations, strict=True):
        env = mc.force_envelope().sel(leg=leg)
        speed = float(mc.speeds[-1])
        times = env["time"].values
        mean = env["mean"].values
        spread = env["max"].values - env["min"].values
        std = env["std"].values
        k = int(np.argmin(np.abs(times - t)))
        in_motion = times <= duration
        peak = float(np.nanmax(np.abs(mean[in_motion])))
        rel = 100.0 * spread / np.abs(mean)
        j = int(np.nanargmax(np.where(in_motion, rel, -np.inf)))
        row = {"speed": speed, "duration": duration, "t": float(times[k]), "t_over_T": float(times[k]) / duration,
               "mean": float(mean[k]), "peak": peak,
               "range/mean": float(rel[k]), "2sigma/mean": float(200.0 * std[k] / abs(mean[k])),
               "4sigma/mean": float(400.0 * std[k] / abs(mean[k])), "range/peak": float(100.0 * spread[k] / peak),
               "2sigma/peak": float(200.0 * std[k] / peak),
               "max range/mean": float(rel[j]), "at": float(times[j])}
        rows.append(row)
        matches += [{"speed": speed, "definition": d, "pct": row[d]} for d in defs
                    if FORCE_BAND[0] <= row[d] <= FORCE_BAND[1]]
    return {"time": t, "leg": leg, "definitions": list(defs), "rows": rows, "matches": matches,
            "band": list(FORCE_BAND)}


def _force_runs(study: Study, speeds: Sequence[float], cfg: Any, executor: Executor | str, out: Path,
                overwrite: bool) -> tuple[list[Any], list[float]]:
    """One circle Monte Carlo per speed (each keeps its own force envelopes), at the reproduction's sizes; and
    the motion time of each [s]."""
    import dataclasses

    from .montecarlo import MonteCarloConfig, monte_carlo

    circle = study.replace(trajectory=dataclasses.replace(study.trajectory, kind="circle"))
    results, durations = [], []
    for v in speeds:
        mcfg = MonteCarloConfig.from_study(circle, speeds=(float(v),), n_samples=cfg.samples, seed=cfg.seed,
                                           n_paths=0, chunk_size=cfg.chunk_size, until=None, max_samples=None)
        mc = monte_carlo(mcfg, executor=executor, out=out / f"v{float(v):g}", overwrite=overwrite)
        durations.append(float(circle.trajectory.at_speed(float(v), circle.robot).duration))
        results.append(mc)
    return results, durations


# ============================================================================================== the study
def verdict_indices(readings: Sequence[Mapping[str, Any]], holds: np.ndarray) -> list[dict[str, tuple[float, float]] | None]:
    """Sobol indices of each claim's verdict over the readings, the switches as discrete uncertain inputs.

    The readings must be the full product of the switches' values (:func:`readings_of`); every reading is taken
    as equally likely, so the expectations are exact averages over the product (no sampling).  With ``Y`` the
    verdict (1: holds, 0: does not), ``S_1(k) = Var(E[Y | X_k]) / Var(Y)`` and
    ``S_T(k) = E[Var(Y | X_~k)] / Var(Y)``.

    Parameters
    ----------
    readings : sequence of dict
        The readings, in the order of :func:`readings_of`.
    holds : ndarray of shape (claims, readings)
        ``"yes"``, ``"no"``, ``"n/a"``.

    Returns
    -------
    list
        Per claim, ``{switch: (S_1, S_T)}``; ``None`` when the verdict is the same under every reading (no
        variance) or the row is not a claim.
    """
    keys = list(readings[0])
    levels = [list(dict.fromkeys(r[k] for r in readings)) for k in keys]
    shape = tuple(len(lv) for lv in levels)
    if int(np.prod(shape)) != len(readings) or any(
            [r[k] for k in keys] != [levels[i][idx] for i, idx in enumerate(multi)]
            for r, multi in zip(readings, np.ndindex(*shape), strict=True)):
        raise ValueError("verdict_indices: the readings are not the product of the switches' values in order")
    out: list[dict[str, tuple[float, float]] | None] = []
    for row in holds:
        if np.any(row == "n/a"):
            out.append(None)
            continue
        y = (row == "yes").astype(float).reshape(shape)
        v = float(np.var(y))
        if v == 0.0:
            out.append(None)
            continue
        idx: dict[str, tuple[float, float]] = {}
        for a, k in enumerate(keys):
            others = tuple(b for b in range(len(keys)) if b != a)
            s1 = float(np.var(y.mean(axis=others) if others else y)) / v
            st = float(np.mean(np.var(y, axis=a))) / v
            idx[k] = (s1, st)
        out.append(idx)
    return out


def _flips(readings: list[dict[str, Any]], holds: np.ndarray, baseline: int) -> list[list[str]]:
    """Per claim, the single switches (``"key -> value"``) whose change alone, from the baseline, flips it."""
    base = readings[baseline]
    out: list[list[str]] = []
    for c in range(holds.shape[0]):
        flips = []
        for j, r in enumerate(readings):
            diff = [k for k in r if r[k] != base[k]]
            if len(diff) == 1 and holds[c, j] != holds[c, baseline] and "n/a" not in (holds[c, j], holds[c, baseline]):
                flips.append(f"{diff[0]} -> {_value_text(diff[0], r[diff[0]])}")
        out.append(flips)
    return out


def _pair_flips(readings: list[dict[str, Any]], holds: np.ndarray, c: int) -> dict[str, tuple[int, int]]:
    """For claim ``c``, per switch: (pairs of readings differing in that switch alone whose verdicts differ,
    all such pairs)."""
    out: dict[str, tuple[int, int]] = {}
    for key in readings[0]:
        n = flipped = 0
        for i, j in itertools.combinations(range(len(readings)), 2):
            diff = [k for k in readings[i] if readings[i][k] != readings[j][k]]
            if diff == [key]:
                n += 1
                flipped += int(holds[c, i] != holds[c, j])
        out[key] = (flipped, n)
    return out


def model_form(
    out: str | Path,
    study: Study | None = None,
    *,
    switches: Mapping[str, Sequence[Any]] | None = None,
    quick: bool = False,
    executor: Executor | str | None = None,
    overwrite: bool = False,
    progress: bool = False,
    figures: bool = False,
) -> ModelFormResult:
    """Rerun the paper's claim table under every reading and write the claims x readings matrix.

    Parameters
    ----------
    out : path
        Output folder: ``model_form.csv``, ``model_form.nc``, ``report.md``, ``report.html``,
        ``readings/<label>/`` (each reading's reproduction) and ``work/`` (checkpoints: a rerun resumes).
    study : Study, optional
        The base specification (robot, controller, trajectories, uncertainty, ``[reproduce]`` sizes); default
        the paper's.
    switches : mapping, optional
        Switch -> values (``[robot]`` fields, ``legs``, ``compensate_friction``, ``model_legs``); default
        :data:`SWITCHES`.  The readings are their product.
    quick : bool
        The reproduction's small sizes (``[reproduce] quick``).
    executor : Executor or str, optional
        Default the ``[run]`` executor; one executor serves every reading.
    overwrite : bool
        Discard checkpoints of another configuration.
    progress : bool
        Progress bars on stderr.
    figures : bool
        Also draw every reading's figures and write its reproduction report (slower: the figures take most of
        a quick reading's time).

    Returns
    -------
    ModelFormResult
    """
    from .reproduction import reproduce
    from .runner import resolve_executor, write_netcdf_atomic
    from .warmup import warm_up
    from .workflow import output_folder

    study = Study() if study is None else study
    readings = readings_of(switches)
    out = output_folder(out)
    t_start = time.perf_counter()
    warm_up(progress=progress)
    r = study.run
    ex, own_ex = resolve_executor(executor, r.executor, workers=r.workers, scheduler=r.scheduler)
    labels = [reading_label(rd) for rd in readings]
    claims_by: dict[str, list[dict[str, Any]]] = {}
    timings: dict[str, float] = {}
    try:
        done: dict[str, str] = {}  # resolved configuration -> the label that ran it
        for rd, label in zip(readings, labels, strict=True):
            t0 = time.perf_counter()
            st = apply_reading(study, rd)
            key = st.to_toml()
            if key in done:
                claims_by[label] = claims_by[done[key]]
                continue
            res = reproduce(out / "readings" / _folder(label), st, quick=quick,
                            executor=ex, overwrite=overwrite, progress=progress, figures=figures)
            claims_by[label] = res.claims
            done[key] = label
            timings[label] = time.perf_counter() - t0
        # the force claim, at the paper's circle speeds and the reproduction's (each with its own force
        # envelopes), under the study's own reading and the first of those under which the most claims hold
        cfg = (study.reproduce.replace(quick=True) if quick else study.reproduce).resolved(study.run.chunk_size)
        baseline = next((j for j, rd in enumerate(readings)
                         if all(_values_equal(_study_value(study, k), v) for k, v in rd.items())), 0)
        holds_of = {lb: [c["holds"] for c in claims_by[lb]] for lb in labels}
        n_yes = [holds_of[lb].count("yes") for lb in labels]
        best = [j for j, n in enumerate(n_yes) if n == max(n_yes)]
        t0 = time.perf_counter()
        assert cfg.circle_speeds is not None
        speeds = sorted({*paper.CIRCLE_SPEEDS, *cfg.circle_speeds})
        force: dict[str, Any] = {}
        for j in dict.fromkeys([baseline, best[0]]):
            runs = _force_runs(apply_reading(study, readings[j]), speeds, cfg, ex,
                               out / "work" / f"force_{_folder(labels[j])}", overwrite)
            force[labels[j]] = force_definitions(*runs)
        timings["force"] = time.perf_counter() - t0
    finally:
        if own_ex:
            ex.close()
    first = claims_by[labels[0]]
    claims = [f"{c['section']}: {c['claim']}" for c in first]
    shape = (len(claims), len(labels))
    holds = np.empty(shape, dtype=object)
    values = np.empty(shape, dtype=object)
    measured = np.empty(shape, dtype=object)
    for j, label in enumerate(labels):
        for i, c in enumerate(claims_by[label]):
            holds[i, j], values[i, j], measured[i, j] = c["holds"], c.get("value", ""), c["measured"]
    flips = dict(zip(claims, _flips(readings, holds, baseline), strict=True))
    timings["total"] = time.perf_counter() - t_start
    result = ModelFormResult(readings, labels, claims, holds, values, measured, baseline, best, flips, force,
                             timings, out, cfg)
    _write_csv(result, out / "model_form.csv")
    write_netcdf_atomic(result.to_xarray(), out / "model_form.nc")
    write_model_form_report(result, quick=quick)
    (out / "timings.json").write_text(json.dumps(timings, indent=1))
    study.write(out / "study.toml")
    return result


def _folder(label: str) -> str:
    """The folder name of a reading: ``legs-solid_cs-0.2``."""
    return label.replace(",", "_").replace("=", "-")


def _values_equal(a: Any, b: Any) -> bool:
    if isinstance(a, str) or isinstance(b, str) or isinstance(a, bool) or isinstance(b, bool):
        return bool(a == b)
    return bool(float(a) == float(b))


def _cell(holds: str, value: str) -> str:
    return f"{holds} ({value})" if value else holds


def _write_csv(res: ModelFormResult, path: Path) -> None:
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["claim", *res.labels])
        for i, claim in enumerate(res.claims):
            w.writerow([claim, *(_cell(res.holds[i, j], res.values[i, j]) for j in range(len(res.labels)))])


# ============================================================================================== the report
def _md_cell(text: str) -> str:
    return text.replace("|", "\\|")


def model_form_markdown(res: ModelFormResult, quick: bool = False) -> list[str]:
    """The report's Markdown lines: readings, matrix, best readings, flipping switches, the force claim."""
    n_hold = res.n_hold()
    n_claims = int(np.sum(np.any(res.holds != "n/a", axis=1)))
    cols = [f"R{j + 1}" for j in range(len(res.labels))]
    switch_names = list(res.readings[0])
    md = ["# Model-form study: which unstated modelling choice decides each claim", "",
          f"The paper's claim table rerun under {len(res.readings)} readings of its unstated modelling choices "
          f"({_sizes_text(res.sizes, quick)}; every reading's results are in `readings/`).  The switches are described in docs/conventions.md (\"Model options\") and in "
          "`stewart_uq.modelform`.", "", "[[TOC]]", "",
          "## Readings", "",
          "| reading | " + " | ".join(switch_names) + " | claims that hold |",
          "|---|" + "---|" * len(switch_names) + "---|"]
    for j, rd in enumerate(res.readings):
        mark = " (the study's own)" if j == res.baseline else ""
        md.append(f"| {cols[j]}{mark} | " + " | ".join(_value_text(k, rd[k]) for k in switch_names)
                  + f" | {int(n_hold[j])} of {n_claims} |")
    md += ["", "## Claims x readings", "",
           "Each cell: whether the claim holds under the reading, with the deciding number (the criterion of each "
           "claim is that of the reproduction report).", "",
           "| claim | " + " | ".join(cols) + " |", "|---|" + "---|" * len(cols)]
    for i, claim in enumerate(res.claims):
        md.append(f"| {_md_cell(claim)} | "
                  + " | ".join(_md_cell(_cell(res.holds[i, j], res.values[i, j])) for j in range(len(cols))) + " |")
    best = ", ".join(f"{cols[j]} ({res.labels[j]})" for j in res.best)
    md += ["", "## Where the most claims hold", "",
           f"The most claims, {int(n_hold.max())} of {n_claims}, hold under {best}; under the study's own reading "
           f"{cols[res.baseline]} ({res.labels[res.baseline]}) {int(n_hold[res.baseline])} hold.", "",
           "## Which single switch flips each claim", "",
           f"From the study's own reading {cols[res.baseline]}: the switches whose change alone turns the verdict; "
           "in brackets, over all pairs of readings that differ in that switch alone, how many pairs differ in the "
           "verdict.", "",
           "| claim | verdict | flipped alone by | pairs flipped per switch |", "|---|---|---|---|"]
    for i, claim in enumerate(res.claims):
        if np.all(res.holds[i] == "n/a"):
            continue
        pairs = _pair_flips(res.readings, res.holds, i)
        flips = res.flips[claim]
        md.append(f"| {_md_cell(claim)} | {res.holds[i, res.baseline]} | "
                  + (", ".join(flips) if flips else "none") + " | "
                  + ", ".join(f"{k} {a}/{b}" for k, (a, b) in pairs.items()) + " |")
    md += _verdict_md(res)
    md += _force_md(res.force)
    md += ["", "## Files", "",
           "model_form.csv (one row per claim, one column per reading), model_form.nc (the same; `holds` 1 / 0 / -1, "
           "`value`, `measured`, the switches as coordinates), readings/ (each reading's reproduction), "
           "timings.json, study.toml (the base study)."]
    return md


def _verdict_md(res: ModelFormResult) -> list[str]:
    md = ["", "## The switches as discrete uncertain inputs", "",
          "Sobol indices of each claim's verdict (1: holds, 0: does not) with the switches as discrete uncertain "
          "inputs, every reading equally likely: exact averages over the product of the switches, no sampling "
          "(`stewart_uq.modelform.verdict_indices`).  They say how much of the uncertainty about a verdict each "
          "unstated choice carries, alone (S_1) and with its interactions (S_T), if the readings were equally "
          "plausible; the paper gives no probabilities for them, so read the indices as a summary of the matrix, "
          "not as a probability statement.  Claims whose verdict is the same under every reading are left out.",
          ""]
    try:
        indices = verdict_indices(res.readings, res.holds)
    except ValueError:
        return [*md, "The readings are not a full product of the switches: no indices."]
    keys = list(res.readings[0])
    md += ["| claim | " + " | ".join(f"{k} S_1 / S_T" for k in keys) + " |", "|---|" + "---|" * len(keys)]
    for claim, idx in zip(res.claims, indices, strict=True):
        if idx is not None:
            md.append(f"| {_md_cell(claim)} | " + " | ".join(f"{idx[k][0]:.2f} / {idx[k][1]:.2f}" for k in keys) + " |")
    return md


def _sizes_text(cfg: Any, quick: bool) -> str:
    if cfg is None:
        return "quick sizes" if quick else "the [reproduce] sizes"
    return (("quick sizes: " if quick else "") + f"circle speeds {', '.join(f'{v:g}' for v in cfg.circle_speeds)} m/s, "
            f"{cfg.samples} Monte Carlo samples per speed, a convergence design of {cfg.convergence_n_max}, "
            f"{cfg.sensitivity_samples} Sobol base samples, seed {cfg.seed}")


def _force_md(by_reading: Mapping[str, Mapping[str, Any]]) -> list[str]:
    some = next(iter(by_reading.values()))
    md = ["", "## The force claim: which definition gives 31 %", "",
          f"The paper: leg {some['leg']}'s force varies by {paper.FORCE_CLAIM_PCT:g} % of its mean at "
          f"t = {some['time']:g} s, with no formula and no trajectory duration.  Every reasonable definition, at "
          f"every circle speed (the duration T decides where {some['time']:g} s falls), under the study's own "
          "reading and under the first reading where the most claims hold: the spread "
          "over the samples at that instant as the range (max - min), 2 sigma, or the width of the +-2 sigma band "
          "(4 sigma), relative to the mean force at that instant or to the peak of the mean force over the motion; "
          "and the largest range / mean over the motion.  The forces are the commanded ones, which are the "
          "actuator forces (no actuator dynamics): commanded and actual are the same here."]
    for label, force in by_reading.items():
        md += _force_table(label, force)
    return md


def _force_table(label: str, force: Mapping[str, Any]) -> list[str]:
    defs = force["definitions"]
    md = ["", f"**Reading {label}**", "",
          "| Vmax [m/s] | T [s] | t / T | mean [N] | peak [N] | " + " | ".join(f"{d} [%]" for d in defs)
          + " | largest range/mean [%] (at t [s]) |",
          "|---|---|---|---|---|" + "---|" * len(defs) + "---|"]
    for r in force["rows"]:
        md.append(f"| {r['speed']:g} | {r['duration']:.3f} | {r['t_over_T']:.2f} | {r['mean']:.2f} | "
                  f"{r['peak']:.2f} | " + " | ".join(f"{r[d]:.2f}" for d in defs)
                  + f" | {r['max range/mean']:.3g} ({r['at']:.3f}) |")
    lo, hi = force["band"]
    if force["matches"]:
        hits = "; ".join(f"{m['definition']} at {m['speed']:g} m/s ({m['pct']:.1f} %)" for m in force["matches"])
        md += ["", f"Within {lo:g} .. {hi:g} % (31 % +- 20 %): {hits}."]
    else:
        best = max(force["rows"], key=lambda r: max(r[d] for d in defs))
        d_best = max(defs, key=lambda d: best[d])
        md += ["", f"No definition at any speed gives {lo:g} .. {hi:g} % (31 % +- 20 %): the largest is "
               f"{d_best} = {best[d_best]:.2f} % at {best['speed']:g} m/s.  A relative spread that large needs a "
               "mean force near zero (the largest range / mean over the motion, last column, is reached where the "
               "mean force crosses zero) or dispersions much larger than Table 2's."]
    return md


def write_model_form_report(res: ModelFormResult, quick: bool = False) -> tuple[Path, Path]:
    """``report.md`` and ``report.html`` (self-contained) of a model-form study in ``res.out``."""
    from .report import _write

    return _write(res.out, model_form_markdown(res, quick=quick), "stewart-uq model-form study")
