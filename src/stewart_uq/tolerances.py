"""``stewart-uq tolerances``: which tolerances drive the error, how many robots meet the specification, and
which tolerance to change.

One call of :func:`run_tolerances` on a :class:`~stewart_uq.study.Study`:

1. the Monte Carlo study of ``[montecarlo]`` (every speed), checkpointed in ``OUT/montecarlo``;
2. the Sobol study of ``[sensitivity]`` on ``[tolerances] output``, with the group indices of
   ``[sensitivity.groups]`` (``[sensitivity] individual = false``: the groups only, ``n (g + 2)`` runs),
   checkpointed in ``OUT/sensitivity``;
3. the probability of exceeding every ``[tolerances] thresholds`` with an interval at every speed
   (:func:`stewart_uq.compliance.compliance`) and the exceedance curve at the what-if speed;
4. the tolerance table at that speed (:func:`stewart_uq.whatif.tolerance_table`): every group of
   ``[sensitivity.groups]`` (else every uncertain parameter) tightened by ``tighten`` and relaxed by ``relax``,
   by reweighting the stored Monte Carlo samples (no new run);

and writes ``tolerances.nc``, ``compliance.csv``, ``tolerance_table.csv``, ``group_indices.csv``, the figures
(PNG, SVG), ``summary.txt``, ``report.md`` / ``report.html`` and the resolved ``study.toml``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .compliance import compliance, exceedance_curve
from .montecarlo import MonteCarloConfig, MonteCarloResult
from .runner import Executor
from .sensitivity import SensitivityConfig, SensitivityResult
from .study import SpecError, Study
from .whatif import tolerance_table

__all__ = ["TolerancesResult", "run_tolerances", "tolerances_section"]


@dataclass(frozen=True, eq=False)
class TolerancesResult:
    """What :func:`run_tolerances` computed.

    Attributes
    ----------
    study : Study
    montecarlo : MonteCarloResult
    sensitivity : SensitivityResult
        Its ``indices.groups`` holds the group indices.
    compliance : xarray.Dataset
        ``P(output > threshold)`` along ``(speed, threshold)`` (:func:`stewart_uq.compliance.compliance`).
    table : xarray.Dataset
        The tolerance table for the first threshold at ``speed`` (:func:`stewart_uq.whatif.tolerance_table`).
    speed : float
        Speed of the tolerance table and the exceedance curve.
    timings : dict
    files : list of Path
    """

    study: Study
    montecarlo: MonteCarloResult
    sensitivity: SensitivityResult
    compliance: Any
    table: Any
    speed: float
    timings: dict[str, float] = field(default_factory=dict)
    files: list[Path] = field(default_factory=list)

    def summary(self) -> str:
        """Text: compliance at every speed, group indices, the tolerance table."""
        return "\n".join(tolerances_section(self, markdown=False))


def _speed_index(study: Study, speeds: np.ndarray) -> int:
    want = study.tolerances.speed
    if want is None:
        return int(np.argmax(speeds))
    hit = np.flatnonzero(np.isclose(speeds, want, rtol=1e-9, atol=0.0))
    if hit.size == 0:
        raise SpecError(f"is not one of the speeds of [montecarlo] ({', '.join(f'{s:g}' for s in speeds)})",
                        table="tolerances", key="speed", value=want)
    return int(hit[0])


def _fmt(v: float, unit: str) -> str:
    if unit == "m":
        return f"{v * 1e6:.4g} um"
    if unit == "rad":
        return f"{v * 1e3:.4g} mrad"
    return f"{v:.4g} {unit}".rstrip()


def tolerances_section(res: TolerancesResult, markdown: bool = True) -> list[str]:
    """The report section of a tolerance study (Markdown, or plain text with ``markdown=False``)."""
    tol = res.study.tolerances
    comp, table = res.compliance, res.table
    unit = str(comp.attrs.get("unit", ""))
    sname = res.montecarlo.dataset.attrs.get("speed_name", "speed")
    pct = 100.0 * tol.confidence
    h = "## " if markdown else "== "
    lines = [f"{h}Specification compliance: P({tol.output} > threshold)", ""]
    head = "| " + str(sname) + " | " + " | ".join(f"t = {_fmt(t, unit)}" for t in comp["threshold"].values) + " |"
    lines += [f"{pct:g} % {tol.interval} intervals; n = {int(comp['n'].values[0])} robots per speed; failed robots "
              + ("count as exceeding." if tol.failed == "exceed" else "are left out."), "", head,
              "|" + "---|" * (1 + comp.sizes["threshold"])]
    for i, s in enumerate(comp["speed"].values):
        cells = [f"{float(comp['probability'][i, j]):.3f} [{float(comp['low'][i, j]):.3f}, "
                 f"{float(comp['high'][i, j]):.3f}]" for j in range(comp.sizes["threshold"])]
        lines.append(f"| {s:.4g} | " + " | ".join(cells) + " |")
    lines.append("")
    g = res.sensitivity.indices.groups
    c = res.sensitivity.config
    if g:
        lines += [f"{h}Group Sobol indices of {c.output} at {c.trajectory.speed_name} = {c.speed:.4g}", "",
                  f"{c.n_runs} runs (n = {c.n}); closed first order S_u^c and total S_Tu with {pct:g} % bootstrap "
                  "half-widths.", "", "| group | members | S_Tu | +- | S_u^c | +- |", "|---|---|---|---|---|---|"]
        for name, v in g.items():
            members = v["members"]
            mtext = " ".join(members) if len(members) <= 6 else f"{len(members)} inputs"
            lines.append(f"| {name} | {mtext} | {v['total']:.3f} | {v['total_conf']:.3f} | {v['first']:.3f} | "
                         f"{v['first_conf']:.3f} |")
        lines.append("")
    t0 = float(table.attrs["threshold"])
    lines += [f"{h}Tolerance table: P({tol.output} > {_fmt(t0, unit)}) at {sname} = {res.speed:.4g}", "",
              f"Baseline {table.attrs['base_probability']:.3f}; each tolerance scaled by {tol.tighten:g} (tighten) and "
              f"{tol.relax:g} (relax) by reweighting the {table.attrs['n']} Monte Carlo robots (no new run); "
              f"ESS = effective sample size, estimates below {tol.min_ess:g} are refused (NaN).", "",
              "| rank (tighten) | tolerance | P tightened | gain | ESS | P relaxed | cost | ESS | rank (relax) |",
              "|---|---|---|---|---|---|---|---|---|"]
    rt = np.asarray(table["rank_tighten"])
    order = np.argsort(np.where(rt > 0, rt, rt.size + 1), kind="stable")

    def num(v: Any, fmt: str) -> str:
        return "refused" if not np.isfinite(float(v)) else format(float(v), fmt)

    for i in order:
        r = table.isel(candidate=int(i))
        rk_t, rk_r = int(r["rank_tighten"]), int(r["rank_relax"])
        lines.append(f"| {rk_t or '-'} | {r['candidate'].item()} | {num(r['p_tighten'], '.3f')} | "
                     f"{num(r['gain'], '+.3f')} | {float(r['ess_tighten']):.0f} | {num(r['p_relax'], '.3f')} | "
                     f"{num(r['cost'], '+.3f')} | {float(r['ess_relax']):.0f} | {rk_r or '-'} |")
    lines.append("")
    if markdown:
        kind = res.study.trajectory.kind
        lines += [f"![compliance against speed](compliance_{kind}.png)", "",
                  f"![exceedance curve](exceedance_{kind}.png)", ""]
        if g:
            lines += [f"![group indices](group_indices_{kind}.png)", ""]
    return lines


def _csv_compliance(comp: Any, path: Path) -> None:
    rows = ["speed,threshold,probability,low,high,n_exceed,n,n_failed"]
    for i, s in enumerate(comp["speed"].values):
        for j, t in enumerate(comp["threshold"].values):
            rows.append(f"{s:.6g},{t:.6g},{float(comp['probability'][i, j]):.6g},{float(comp['low'][i, j]):.6g},"
                        f"{float(comp['high'][i, j]):.6g},{int(comp['n_exceed'][i, j])},{int(comp['n'][i])},"
                        f"{int(comp['n_failed'][i])}")
    path.write_text("\n".join(rows) + "\n")


def _csv_table(table: Any, path: Path) -> None:
    keys = [k for k in table.data_vars if k != "members"]
    rows = ["candidate," + ",".join(keys) + ",members"]
    for i in range(table.sizes["candidate"]):
        r = table.isel(candidate=i)
        rows.append(f"{r['candidate'].item()}," + ",".join(f"{float(r[k]):.6g}" for k in keys)
                    + f",{r['members'].item()}")
    path.write_text("\n".join(rows) + "\n")


def _csv_groups(res: SensitivityResult, path: Path) -> None:
    rows = ["group,first,first_conf,total,total_conf,members"]
    for name, v in (res.indices.groups or {}).items():
        rows.append(f"{name},{v['first']:.6g},{v['first_conf']:.6g},{v['total']:.6g},{v['total_conf']:.6g},"
                    + " ".join(v["members"]))
    path.write_text("\n".join(rows) + "\n")


def run_tolerances(study: Study, out: str | Path, *, executor: Executor | str | None = None, overwrite: bool = False,
                   progress: bool = False) -> TolerancesResult:
    """Monte Carlo, group Sobol indices, compliance and what-if of a tolerance study, written to ``out``.

    Parameters
    ----------
    study : Study
        ``[uncertainty.parameters]`` (per-joint tolerances, e.g. ``"b*_xyz" = { std = 1e-4 }``),
        ``[montecarlo]``, ``[sensitivity]`` with ``[sensitivity.groups]`` and ``[tolerances]``.
    out : path
        Output folder; each study checkpoints in its sub-folder (a rerun resumes).
    executor : Executor or str, optional
        An executor (or its name); default the one of ``[run]``.
    overwrite, progress : bool

    Returns
    -------
    TolerancesResult
    """
    import xarray as xr

    from .montecarlo import monte_carlo
    from .plots import plot_compliance, plot_exceedance_curve, plot_group_indices
    from .report import _to_html
    from .runner import write_netcdf_atomic
    from .sensitivity import robot_sensitivity
    from .workflow import _Executor, output_folder, save_figure, write_indices_csv

    tol = study.tolerances
    folder = output_folder(out)
    study.write(folder / "study.toml")
    timings: dict[str, float] = {}
    t_all = time.perf_counter()
    mc_cfg = MonteCarloConfig.from_study(study)
    if tol.output not in mc_cfg.outputs:
        raise SpecError(f"is not among the outputs of [outputs] names ({', '.join(mc_cfg.outputs)})",
                        table="tolerances", key="output", value=tol.output)
    sens_cfg = SensitivityConfig.from_study(study, output=tol.output)
    with _Executor(study, executor) as ex:
        t0 = time.perf_counter()
        # the studies' own figures (paths, 42-input index charts) are left out: the tables and figures below
        # are those of a tolerance study
        mc = monte_carlo(mc_cfg, executor=ex, out=output_folder(folder / "montecarlo"), overwrite=overwrite,
                         progress=progress)
        mc.to_netcdf(folder / "montecarlo.nc")
        timings["montecarlo"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        sens = robot_sensitivity(sens_cfg, executor=ex, out=output_folder(folder / "sensitivity"),
                                 overwrite=overwrite, progress=progress)
        write_netcdf_atomic(sens.to_xarray(), folder / "sensitivity.nc")
        write_indices_csv(sens, folder / "sensitivity.csv")
        timings["sensitivity"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    ds = mc.dataset
    comp = compliance(mc, tol.output, tol.thresholds, confidence=tol.confidence, method=tol.interval,
                      failed=tol.failed)
    si = _speed_index(study, np.asarray(ds["speed"].values))
    speed = float(ds["speed"].values[si])
    um = mc_cfg.uncertainty
    groups = dict(sens_cfg.groups) if sens_cfg.groups else {n: [n] for n in um.names}
    y = np.asarray(ds[tol.output].values[si], dtype=float)  # NaN for failed robots
    table = tolerance_table(um, np.asarray(ds["values"].values), y, tol.thresholds[0], groups,
                            tighten=tol.tighten, relax=tol.relax, min_ess=tol.min_ess, confidence=tol.confidence)
    curve = exceedance_curve(y, confidence=tol.confidence, method=tol.interval, failed=tol.failed)
    timings["analysis"] = time.perf_counter() - t0
    kind = study.trajectory.kind
    files = [folder / "tolerances.nc", folder / "compliance.csv", folder / "tolerance_table.csv",
             folder / "group_indices.csv"]
    combined = xr.merge([comp.rename({k: f"compliance_{k}" for k in comp.data_vars}),
                         table.rename({k: f"table_{k}" for k in table.data_vars})], combine_attrs="drop")
    combined.attrs.update({"output": tol.output, "speed": speed, "unit": comp.attrs["unit"],
                           "base_probability": table.attrs["base_probability"]})
    write_netcdf_atomic(combined, files[0])
    _csv_compliance(comp, files[1])
    _csv_table(table, files[2])
    _csv_groups(sens, files[3])
    unit = comp.attrs["unit"]
    files += save_figure(plot_compliance(comp), folder, f"compliance_{kind}")
    if sens.indices.groups:
        c = sens.config
        files += save_figure(plot_group_indices(
            sens.indices, title=f"{kind} at {c.trajectory.speed_name} = {c.speed:.4g}: group indices of {c.output}\n"
                                f"n = {c.n}, N = {c.n_runs} runs"), folder, f"group_indices_{kind}")
    files += save_figure(plot_exceedance_curve(
        curve, output=tol.output, unit=unit, threshold=tol.thresholds[0],
        title=f"{kind} at {ds.attrs.get('speed_name', 'speed')} = {speed:.4g}: exceedance curve of {tol.output}\n"
              f"n = {curve.attrs['n']} robots"), folder, f"exceedance_{kind}")
    timings["total"] = time.perf_counter() - t_all
    res = TolerancesResult(study, mc, sens, comp, table, speed, timings, files)
    (folder / "summary.txt").write_text(res.summary() + "\n")
    title = Path(study.source).stem if study.source else "study"
    md = [f"# stewart-uq tolerances: {title}", "",
          f"Total run time {timings['total']:.1f} s (" + ", ".join(f"{k} {v:.1f} s" for k, v in timings.items()
                                                                  if k != "total") + ").", "",
          *tolerances_section(res),
          "## Files", "", "tolerances.nc, compliance.csv, tolerance_table.csv, group_indices.csv, montecarlo.nc, "
          "sensitivity.nc and .csv (every index), the figures (PNG, SVG), study.toml; montecarlo/ and sensitivity/ "
          "hold the checkpoints.", ""]
    text = "\n".join(md)
    (folder / "report.md").write_text(text)
    (folder / "report.html").write_text(_to_html(text, folder))
    files += [folder / "summary.txt", folder / "report.md", folder / "report.html"]
    return res
