"""The reproduction report: configuration, figures, index tables and a claim-by-claim comparison.

The claims are the qualitative statements of the paper's sections 5.1-5.2;
each is tested against the measured numbers with a stated criterion, and
the report says whether it holds.
"""

from __future__ import annotations

import base64
import html
import os
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

from . import paper
from .trajectory import speed_text

STRUCTURAL = ("rp", "phi_p", "rb", "phi_b", "s")
FRICTION = ("cu", "cp", "cs")


def _idx(res: Any, names: tuple[str, ...]) -> dict[str, tuple[float, float]]:
    r = res.indices if hasattr(res, "indices") else res
    return {n: (float(r.total[i]), float(r.total_conf[i])) for i, n in enumerate(r.names) if n in names}


def _fmt_idx(d: dict[str, tuple[float, float]]) -> str:
    return ", ".join(f"{k} {v:.3f} +- {c:.3f}" for k, (v, c) in d.items())


def _largest(d: dict[str, float], conf: dict[str, float] | None = None) -> str:
    """``"cs 0.31 +- 0.04"``: the largest entry of ``d`` with its 95 % half-width (``"n/a"`` when empty)."""
    if not d:
        return "n/a"
    k = max(d, key=d.__getitem__)
    return f"{k} {d[k]:.2f}" + (_pm(conf[k]) if conf is not None and k in conf else "")


def _pm(c: float) -> str:
    return f" +- {c:.2f}" if np.isfinite(c) else ""


def _increasing(y: np.ndarray) -> bool:
    return bool(np.all(np.diff(y) > 0))


def claims_table(results: dict[str, Any]) -> list[dict[str, Any]]:
    """Each qualitative claim of the paper, the measured evidence and whether it holds."""
    claims: list[dict[str, Any]] = []

    def add(section: str, claim: str, measured: str, holds: bool | None, note: str = "", value: str = "") -> None:
        # value: the deciding number in a few characters (the model-form matrix's cells)
        claims.append({"section": section, "claim": claim, "measured": measured,
                       "holds": "yes" if holds else ("no" if holds is not None else "n/a"), "note": note,
                       "value": value})

    conv = results["convergence"]
    pr = conv.precision(paper.NS)
    add("5.1", f"The RMSE statistics converge; ns = {paper.NS} samples suffice.",
        f"with ns = {paper.NS} the 95 % confidence intervals are +-{100 * pr['mean_halfwidth']:.2g} % of the mean RMSE "
        f"and +-{100 * pr['std_halfwidth']:.2g} % of its std; +-{100 * conv.tol:g} % needs n = {pr['n_mean_ci']:.0f} "
        f"(mean) and n = {pr['n_std_ci']:.0f} (std), estimated from the {conv.n[-1]} runs of the design. "
        f"(The running mean stays within {100 * conv.tol:g} % of its final value from n = {conv.n_mean}, the std "
        f"from n = {conv.n_std}: a verdict that depends on the design size.)",
        bool(pr["mean_halfwidth"] <= conv.tol and pr["std_halfwidth"] <= conv.tol),
        f"Criterion: both 95 % half-widths at ns = {paper.NS} within {100 * conv.tol:g} % of the statistic. They follow "
        "from the spread of the RMSE and the sample count alone, not from the size of the convergence design; the "
        "standard deviation's relative standard error is about sqrt((kurtosis - 1) / (4 n)).",
        f"+-{100 * pr['mean_halfwidth']:.2g} % / +-{100 * pr['std_halfwidth']:.2g} %")
    mc_c, mc_r = results["mc_circle"], results["mc_rotation"]
    for name, mc, sec in (("circle", mc_c, "5.1 (Fig. 5)"), ("rotation", mc_r, "5.1 (Fig. 7)")):
        env = mc.rmse_envelope()
        mean = env["mean"].values
        std = env["std"].values
        add(sec, f"{name}: the mean and the dispersion of the random RMSE increase with the speed.",
            "mean RMSE " + ", ".join(f"{m:.3e}" for m in mean) + " m; std " + ", ".join(f"{s:.2e}" for s in std)
            + f" m at speeds {', '.join(f'{s:.3g}' for s in mc.speeds)}; failed runs {int(mc.n_failed().sum())}",
            _increasing(mean) and _increasing(std),
            value=f"std {std[0]:.2e} -> {std[-1]:.2e} m")
    ec, er = mc_c.rmse_envelope(), mc_r.rmse_envelope()
    add("5.1 (Fig. 7)", "The dispersion of the random RMSE is smaller for the rotation than for the circle "
        "(same joint-space speeds).",
        f"std at the fastest speed: circle {float(ec['std'][-1]):.3e} m, rotation {float(er['std'][-1]):.3e} m",
        float(er["std"][-1]) < float(ec["std"][-1]),
        value=f"rotation/circle {float(er['std'][-1]) / float(ec['std'][-1]):.3g}")
    fv = mc_c.force_variation(paper.FORCE_CLAIM_TIME, 1)
    add("5.1 (Fig. 6)", f"The leg forces vary considerably: leg 1 varies by {paper.FORCE_CLAIM_PCT:g} % of its "
        f"mean at t = {paper.FORCE_CLAIM_TIME:g} s.",
        f"leg 1 at t = {fv['time']:.3f} s: mean {fv['mean']:.2f} N, range (max - min) {fv['range_pct']:.2f} %, "
        f"2 sigma {fv['two_sigma_pct']:.2f} % of the mean",
        fv["range_pct"] >= 10.0,
        "The paper states no formula and no trajectory duration, so the instant is not comparable one to one; "
        "with Table 2 dispersions the commanded forces of this model vary by a few per cent at most. "
        "Criterion: range >= 10 %.", f"range {fv['range_pct']:.3g} %")
    ws_dev = None
    if "path" in mc_c.dataset:
        dev = mc_c.dataset["path"].values - mc_c.dataset["desired_path"].values[None]
        ws_dev = float(np.nanmax(np.linalg.norm(dev, axis=-1)))
    add("5.1 (Fig. 4)", "The uncertainties produce a small variation of the trajectory tracked by the platform.",
        f"largest workspace deviation of the plotted paths: {ws_dev * 1e3:.3f} mm" if ws_dev is not None else "n/a",
        ws_dev is not None and ws_dev > 0,
        "Joint-space tracking errors are micrometres; the workspace deviation is dominated by the structural "
        "parameters, which the joint-space controller cannot see.",
        f"{ws_dev * 1e3:.3g} mm" if ws_dev is not None else "n/a")
    sc, sr = results["sens_circle"], results["sens_rotation"]
    tc = dict(zip(sc.indices.names, sc.indices.total, strict=True))
    tr = dict(zip(sr.indices.names, sr.indices.total, strict=True))
    cc = dict(zip(sc.indices.names, sc.indices.total_conf, strict=True))
    cr = dict(zip(sr.indices.names, sr.indices.total_conf, strict=True))
    top_c = max(tc, key=tc.__getitem__)
    add("5.2 (Fig. 8)", "Circle: the position accuracy is most sensitive to the platform mass mp.",
        f"largest S_T: {top_c} ({tc[top_c]:.3f}); mp {tc.get('mp', float('nan')):.3f}", top_c == "mp",
        "With Table 1 the twelve steel leg members (5.93 kg each) outweigh the platform (4.88 kg) by about "
        "15 to 1, so 2 % of the platform mass is a small part of the moving inertia, while a geometry error "
        "makes the nominal model map the large leg inertia forces through a slightly wrong Jacobian.",
        f"{top_c} {tc[top_c]:.2f}{_pm(cc[top_c])}"
        + (f", mp {tc.get('mp', float('nan')):.2f}{_pm(cc.get('mp', float('nan')))}" if top_c != "mp" else ""))
    struct_c = {k: tc[k] for k in STRUCTURAL if k in tc}
    add("5.2 (Fig. 8)", "Circle: the structural parameters exhibit a significant sensitivity.",
        _fmt_idx(_idx(sc, STRUCTURAL)), max(struct_c.values(), default=0.0) >= 0.05,
        "Criterion: some structural S_T >= 0.05.", _largest(struct_c, cc))
    fr_c = {k: tc[k] for k in FRICTION if k in tc}
    add("5.2 (Fig. 8)", "Circle: the friction of the joints has a negligible sensitivity.",
        _fmt_idx(_idx(sc, FRICTION)), max(fr_c.values(), default=0.0) < 0.05,
        "Criterion: every friction S_T < 0.05. cu and cp are negligible; cs is not: the project's conventions make cs a "
        "rotational damping of 0.2 N m s/rad per spherical joint acting on the relative angular velocity of "
        "platform and leg, a torque comparable to the platform's inertial torque, whereas Table 1 prints N s/m.",
        _largest(fr_c, cc))
    top3 = sorted(tr, key=tr.__getitem__, reverse=True)[:3]
    add("5.2 (Fig. 9)", "Rotation: the accuracy is highly sensitive to rb, phi_p and phi_b.",
        f"three largest S_T: {', '.join(f'{k} ({tr[k]:.3f})' for k in top3)}",
        {"rb", "phi_p", "phi_b"} <= set(top3),
        "The joint-space controller tracks the nominal leg lengths; a structural error moves the platform away "
        "from the desired pose without any joint error, so it reaches the joint-space RMSE of eq. (14) only "
        "through the dynamic model. On the workspace position error (rows 'beyond the paper') phi_p, rb and "
        "phi_b are the largest indices, as the paper reports: its 'position accuracy' matches that output.",
        ", ".join(top3))
    fr_r = {k: tr[k] for k in FRICTION if k in tr}
    add("5.2 (Fig. 9)", "Rotation: the friction coefficients are little sensitive.",
        _fmt_idx(_idx(sr, FRICTION)), max(fr_r.values(), default=0.0) < 0.05,
        "Criterion: every friction S_T < 0.05. In the rotation the platform turns at up to 4 rad/s against "
        "the spherical joints: with cs = 0.2 N m s/rad (the conventions' reading of Table 1, docs/conventions.md) that torque and its "
        "10 % uncertainty dominate the joint-space RMSE.", _largest(fr_r, cr))
    add("5.2 (Fig. 9)", "Rotation: the platform mass has a small sensitivity.",
        f"mp {tr.get('mp', float('nan')):.3f}", tr.get("mp", 1.0) < 0.05,
        "Criterion: S_T(mp) < 0.05. mp also scales the platform inertia (docs/conventions.md), which the rotation drives.",
        f"mp {tr.get('mp', float('nan')):.3f}{_pm(cr.get('mp', float('nan')))}")
    for name in ("circle", "rotation"):
        ws = results.get(f"sens_ws_{name}")
        if ws is not None:
            t = dict(zip(ws.names, ws.total, strict=True))
            top = sorted(t, key=t.__getitem__, reverse=True)[:3]
            add("beyond the paper", f"{name}: sensitivity of the peak workspace position error.",
                "three largest S_T: " + ", ".join(f"{k} ({t[k]:.3f})" for k in top),
                None, "The same runs, a workspace output instead of the joint-space RMSE.",
                f"{top[0]} {t[top[0]]:.2f}")
    return claims


def _robot_text(study: Any) -> str:
    from .study import _robot_dict

    robot, paper_robot = study.robot, type(study.robot)()
    diff = _robot_dict(robot, paper_robot)
    if not diff and (robot.mp is None) == (paper_robot.mp is None):
        return "Table 1 of the paper"
    return "Table 1 of the paper except " + ", ".join(f"{k} = {_num(v)}" for k, v in diff.items())


def _num(v: Any) -> str:
    """A field value for the report: a number with 6 significant digits, a model option as given."""
    return repr(v) if isinstance(v, str) else f"{v:.6g}"


_MEMBERS = {"solid": "solid cylinders", "massless": "massless members"}


def _members_text(robot: Any) -> str:
    spin = "; the legs spin with their universal joints (leg_spin = 'universal')" if robot.leg_spin == "universal" \
        else ""
    if robot.legs in _MEMBERS:
        return _MEMBERS[robot.legs] + spin
    if robot.legs == "given":
        return (f"members of given mass properties (m_lower = {float(np.mean(robot.m_lower)):.4g} kg, "
                f"m_upper = {float(np.mean(robot.m_upper)):.4g} kg)" + spin)
    return f"hollow tubes of wall {float(np.mean(robot.leg_wall)) * 1e3:g} mm" + spin


def _controller_lines(study: Any) -> list[str]:
    c = study.controller
    g = c.gains
    poles = (f"wr = {paper.WR if c.wr is None else c.wr:g} rad/s, xi = {paper.XI if c.xi is None else c.xi:g}, "
             if c.kp is None else "")
    changes = c.model_changes()
    model = ("the controller's model is the nominal robot" if not changes else
             "the controller's model differs from the nominal robot in "
             + ", ".join(f"{k} = {_num(v)}" for k, v in changes.items())
             + ("" if c.compensate_friction else " (compensate_friction = false)"))
    return [
        f"- Controller: PID computed torque in joint space with feed-forward = {c.feedforward}, {poles}"
        f"kP, kD, kI = {g.kp:g}, {g.kd:g}, {g.ki:g}; model evaluated at the pose {c.pose} "
        + ("(forward kinematics of the measured legs with the model's geometry)" if c.pose == "estimated" else
           "(the plant's true pose)") + "; " + model + "; "
        + (f"zero-order hold {c.control_period} s." if c.control_period else "continuous time."),
    ]


def _config_lines(cfg: Any, study: Any, results: dict[str, Any]) -> list[str]:
    from .geometry import inertial_properties

    ip = inertial_properties(study.robot)
    sim = study.simulation
    mc = results["mc_circle"]
    tr = study.trajectory
    z0 = tr.z0 if tr.z0 is not None else float(study.robot.z0)
    return [
        f"- Robot: {_robot_text(study)}; home height z0 = {z0} m, home leg length l0 = {ip.l0:.5f} m; "
        f"members split by s from l0 (lower {float(ip.len_lower):.4f} m, upper {float(ip.len_upper):.4f} m), "
        f"{_members_text(study.robot)}; platform mass {float(ip.mp):.4f} kg from its cylinder (docs/conventions.md).",
        "- Friction: cu and cs act as rotational damping [N m s/rad], cp as linear [N s/m] (docs/conventions.md).",
        *_controller_lines(study),
        f"- Integrator: classical RK4, dt = {sim.dt * 1e3:g} ms (convergence study in docs/validation.md), "
        f"outputs every {sim.output_dt * 1e3:g} ms.",
        f"- Trajectories: circle of radius {tr.radius} m tilted {np.degrees(tr.tilt):g} deg about x, R = I; "
        f"rotation about x-y-z with amplitude {tr.amplitude} rad; quintic time law; {tr.settle} s of settling "
        "simulated after the motion; the rotation's speeds have the same durations T as the circle's "
        "(equal peak leg speeds).",
        f"- Circle speeds Vmax [m/s]: {', '.join(f'{s:.4g}' for s in mc.speeds)}; rotation speeds wmax [rad/s]: "
        f"{', '.join(f'{s:.4g}' for s in results['mc_rotation'].speeds)}.",
        "- RMSE: the true RMS over time of each joint error, averaged over the six legs, "
        "(1/6) sum_i sqrt(mean_t e_i(t)^2), sampled every 1 ms from t = 0 to the end (docs/conventions.md; "
        "the printed eq. (14) has no time normalisation and is kept as rmse_literal).",
        f"- Uncertainty: {_uncertainty_text(study.uncertain)}; Latin hypercube; seed {cfg.seed}.",
        f"- Sizes: ns = {cfg.samples} per speed, convergence design of {cfg.convergence_n_max}, Sobol ns = "
        f"{cfg.sensitivity_samples} with N = ns (k + 1) = {results['sens_circle'].config.n_runs} runs per "
        f"trajectory, {cfg.bootstrap} bootstrap resamples.",
    ]


def _uncertainty_text(um: Any) -> str:
    parts = []
    for p in um.parameters:
        if p.dispersion is not None:
            spread = f"{100 * p.dispersion:g} %"
        elif p.low is not None:
            spread = f"[{p.low:.6g}, {p.high:.6g}] {p.unit}"
        else:
            spread = f"std {p.std:.3g} {p.unit}"
        parts.append(f"{p.name} {spread}" + ("" if p.distribution == "normal" else f" {p.distribution}"))
    return ", ".join(parts) + " (normal unless stated; eq. (8) for the relative spreads)"


def _versions() -> str:
    from .studycore import software_versions

    return ", ".join(f"{name} {v}" for name, v in software_versions().items())


def _indices_md(res: Any, title: str) -> list[str]:
    r = res.indices if hasattr(res, "indices") else res

    def c(v: float) -> str:
        return f"{v:.4f}" if np.isfinite(v) else "unknown"

    lines = [f"**{title}**", "", "| parameter | S_T | +- (95 %) |" + (" S_1 | +- |" if r.first is not None else ""),
             "|---|---|---|" + ("---|---|" if r.first is not None else "")]
    for i, n in enumerate(r.names):
        row = f"| {n} | {r.total[i]:.4f} | {c(r.total_conf[i])} |"
        if r.first is not None and r.first_conf is not None:
            row += f" {r.first[i]:.4f} | {c(r.first_conf[i])} |"
        lines.append(row)
    return [*lines, ""]


class _Figures:
    """Numbered figures with captions: Markdown lines ``![Figure N: ...](file)`` and an italic caption."""

    def __init__(self) -> None:
        self.count = 0

    def __call__(self, file: str, title: str, caption: str) -> list[str]:
        self.count += 1
        return [f"![Figure {self.count}: {title}]({file})", "", f"*Figure {self.count}. {title}.* {caption}", ""]


def index_notes(res: Any) -> list[str]:
    """A note for numbers a reader will question: indices above 1, totals summing above 1, negative indices."""
    r = res.indices if hasattr(res, "indices") else res
    notes = []
    total = np.asarray(r.total, dtype=float)
    conf = np.asarray(r.total_conf, dtype=float)
    above = [f"{n} {t:.3f} +- {c:.3f}" for n, t, c in zip(r.names, total, conf, strict=True) if t > 1.0]
    if above:
        notes.append(f"S_T above 1 ({', '.join(above)}): an index lies in [0, 1]; the estimate exceeds it by its "
                     "sampling error, which the interval shows. A larger n narrows the interval.")
    if np.nansum(total) > 1.05:
        first = "" if r.first is None else (f" The first-order indices sum to {np.nansum(r.first):.2f}: that much of "
                                            "the variance is additive.")
        notes.append(f"The total indices sum to {np.nansum(total):.2f} > 1: interactions are counted in the total of "
                     f"every parameter they involve.{first}")
    if r.n_valid < 32:
        notes.append(f"n = {r.n_valid} base samples is far too few for reliable indices: the intervals show how "
                     "little is known (a larger n narrows them).")
    if not np.all(np.isfinite(conf)):
        notes.append("Some intervals are unknown: the design is too small for its bootstrap.")
    if r.first is not None and np.nanmin(np.asarray(r.first, dtype=float)) < -0.02:
        notes.append("Negative first-order indices are sampling error around a small index (their intervals "
                     "cover 0).")
    return [f"> Note: {n}" for n in notes] + ([""] if notes else [])


def notes_text(res: Any) -> str:
    """The notes of :func:`index_notes` as plain lines (for a terminal)."""
    return "\n".join(line[2:] for line in index_notes(res) if line)


#: Captions of the figures: what is shown and what to look for.
_CAPTIONS = {
    "convergence": ("Convergence of the RMSE statistics",
                    "Running mean (top) and standard deviation (bottom) of the RMSE over the first n samples of one "
                    "design at the fastest circle speed, with a band of the tolerance around the final value. Look for "
                    "the spread of the curves shrinking like 1/sqrt(n); where they enter the band depends on the "
                    "design size, the confidence half-widths in the text do not."),
    "paths": ("Platform paths",
              "The reference path of the platform centre and the uncertain paths (the paper's Fig. 4); the deviations "
              "are micrometres, so they are drawn magnified (the factor is in the title) or against time. Look for "
              "the size of the deviation: the joint-space controller does not see the structural errors."),
    "rmse": ("RMSE envelope against the speed",
             "Mean, mean +- 2 std (the lower line clipped at 0), 5-95 % percentiles and min-max of the joint-space "
             "RMSE of the samples at each speed (the paper's Figs. 5 and 7). Look for the mean and the spread growing "
             "with the speed."),
    "forces": ("Leg force envelopes",
               "Commanded leg forces over time at the fastest speed: the full scale, then the spread over the samples "
               "(min and max minus the mean, +- 2 std) zoomed for each leg, with the paper's instant t = 0.47 s marked "
               "(the paper's Fig. 6). Look for the size of the spread against the force itself."),
    "sobol": ("Sobol indices",
              "Total-effect (and first-order) indices with 95 % bootstrap intervals (the paper's Figs. 8 and 9). Look "
              "for the largest indices; an interval that covers 0 is indistinguishable from no effect."),
    "sobol_conv": ("Convergence of the Sobol indices",
                   "The indices estimated on nested prefixes of the design against the base sample size n. Look for "
                   "the ranking settling and the intervals narrowing."),
    "sobol_ws": ("Sobol indices of the workspace error",
                 "Total-effect indices of the peak workspace position error of the same runs. Look for the structural "
                 "parameters, which the joint-space RMSE hardly sees."),
}


def _paper_lines() -> list[str]:
    return ["The paper studies a 6-UPS Stewart-Gough robot under a joint-space PID computed-torque controller "
            "whose model is the nominal robot, propagates parameter uncertainty with Monte Carlo simulations (its "
            "section 5.1: Figs. 4-7) and ranks the parameters with Sobol total-effect indices (section 5.2: Figs. 8 "
            "and 9); Table 1 gives the robot and the controller, Table 2 the uncertainties. `docs/paper.md` says "
            "more; `docs/conventions.md` gives the choices the paper leaves open, which this run makes.", ""]


def write_report(out: Path, cfg: Any, study: Any, results: dict[str, Any], figures: dict[str, Path],
                 claims: list[dict[str, Any]], timings: dict[str, float], executor: str = "") -> tuple[Path, Path]:
    """Write ``report.md`` and a self-contained ``report.html`` of the reproduction into ``out``.

    The claim table comes first, then the configuration, the convergence study, the Monte Carlo sweeps and the
    Sobol studies, with numbered figures and captions.  ``cfg`` is the resolved
    :class:`~stewart_uq.study.ReproduceSpec`, ``study`` the specification, ``executor`` describes the run.
    """
    conv = results["convergence"]
    fig = _Figures()
    md: list[str] = [
        "# stewart-uq: reproduction of the uncertainty and sensitivity analysis of a 6-UPS robot",
        "",
        *_paper_lines(),
        f"Generated {time.strftime('%Y-%m-%d %H:%M:%S %Z')} on {platform.node()} ({platform.machine()}, "
        f"{platform.processor() or 'cpu'}, {os.cpu_count()} CPUs), {_versions()}.",
        f"Total run time {timings['total']:.1f} s (" + ", ".join(f"{k} {v:.1f} s" for k, v in timings.items()
                                                           if k != "total") + ")"
        + (f"; executor {executor}." if executor else "."),
        "",
        "[[TOC]]",
        "",
        "## Claims of the paper and what this run measured",
        "",
        "| section | claim | measured | holds | note |",
        "|---|---|---|---|---|",
        *[f"| {c['section']} | {c['claim']} | {c['measured']} | {c['holds']} | {c['note']} |" for c in claims],
        "",
        "## Configuration and the defaults the paper does not state",
        "",
        *_config_lines(cfg, study, results),
        "",
        "## Convergence of the Monte Carlo statistics",
        "",
        conv.summary(),
        "",
        *fig("convergence.png", *_CAPTIONS["convergence"]),
    ]
    for name in ("circle", "rotation"):
        mc = results[f"mc_{name}"]
        md += [f"## Monte Carlo: {name}", "", "```", mc.summary(), "```", ""]
        for key, stem in (("paths", "paths"), ("rmse", "rmse_envelope"), ("forces", "force_envelope")):
            title, caption = _CAPTIONS[key]
            md += fig(f"{stem}_{name}.png", f"{title}, {name}", caption)
    for name, fig_no in (("circle", "8"), ("rotation", "9")):
        s = results[f"sens_{name}"]
        md += [f"## Sensitivity: {name} (the paper's Fig. {fig_no})", "",
               f"{s.config.n_runs} runs at {speed_text(s.config.trajectory.speed_name, s.config.speed)}, "
               f"{s.attrs['n_failed_runs']} failed; output {s.config.output}.", "",
               *_indices_md(s, f"Total-effect indices of the RMSE ({name})"), *index_notes(s)]
        for key, stem in (("sobol", "sobol"), ("sobol_conv", "sobol_convergence")):
            title, caption = _CAPTIONS[key]
            md += fig(f"{stem}_{name}.png", f"{title}, {name}", caption)
        ws = results[f"sens_ws_{name}"]
        md += [*_indices_md(ws, f"Indices of the peak workspace position error ({name})"), *index_notes(ws)]
        title, caption = _CAPTIONS["sobol_ws"]
        md += fig(f"sobol_workspace_{name}.png", f"{title}, {name}", caption)
    md += ["## Files", "", "convergence.nc, montecarlo_circle.nc, montecarlo_rotation.nc, sensitivity_circle.nc, "
           "sensitivity_rotation.nc (and .csv), the figures as PNG and SVG, claims.json, timings.json (stage wall "
           "times [s]), study.toml (the resolved specification); checkpoints in work/.", ""]
    return _write(out, md, "stewart-uq reproduction")


def _write(out: Path, md: list[str], title: str) -> tuple[Path, Path]:
    """``report.md`` (the table of contents as a list of links) and ``report.html`` from the Markdown lines."""
    heads = [line[3:] for line in md if line.startswith("## ")]
    toc = ["**Contents**", "", *[f"- [{h}](#{_slug(h)})" for h in heads]]
    lines: list[str] = []
    for line in md:
        lines += toc if line == "[[TOC]]" else [line]
    md_text = "\n".join(lines)
    md_path = out / "report.md"
    md_path.write_text(md_text)
    html_path = out / "report.html"
    html_path.write_text(_to_html(md_text, out, title))
    return md_path, html_path


def _slug(text: str) -> str:
    """The anchor of a heading: lower case, runs of other characters as one hyphen."""
    import re

    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")


def _to_html(md_text: str, folder: Path, title: str = "stewart-uq report") -> str:
    """Markdown to a self-contained HTML page (markdown-it-py, CommonMark with tables; images embedded)."""
    import re

    from markdown_it import MarkdownIt

    body = MarkdownIt("commonmark", {"html": False}).enable("table").render(md_text)

    def heading(m: re.Match[str]) -> str:
        inner = m.group(2)
        plain = html.unescape(re.sub(r"<[^>]+>", "", inner))
        return f'<h{m.group(1)} id="{_slug(plain)}">{inner}</h{m.group(1)}>'

    body = re.sub(r"<h([1-3])>(.*?)</h\1>", heading, body)

    def image(m: re.Match[str]) -> str:
        src, alt = html.unescape(m.group(1)), m.group(2)
        p = folder / src
        if not p.is_file():
            return f'<p class="missing">[missing figure {html.escape(src)}]</p>'
        data = base64.b64encode(p.read_bytes()).decode()
        return f'<img src="data:image/png;base64,{data}" alt="{alt}">'

    body = re.sub(r'<img src="([^"]+)" alt="([^"]*)"\s*/?>', image, body)
    style = ("body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em;line-height:1.4}"
             "table{border-collapse:collapse;font-size:90%;margin:1em 0}td,th{border:1px solid #ccc;padding:4px;"
             "vertical-align:top}img{max-width:100%}blockquote{border-left:4px solid #e0b000;margin:0;padding:0 1em;"
             "background:#fff8e0}pre{background:#f6f6f6;padding:0.5em;overflow-x:auto}")
    return (f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
            f"<style>{style}</style></head><body>\n{body}</body></html>\n")


# ----------------------------------------------------------------------------- a user's study
def _study_config_lines(study: Any) -> list[str]:
    from .geometry import inertial_properties
    from .study import _robot_dict

    ip = inertial_properties(study.robot)
    tr = study.trajectory
    sim = study.simulation
    robot = ", ".join(f"{k} = {_num(v)}" for k, v in _robot_dict(study.robot).items())
    if tr.kind == "csv":
        traj = (f"CSV motion {tr.file} ({tr.csv.duration:.4g} s as recorded), speeds as {tr.speed_name} "
                "(the time axis scaled)")
    elif tr.kind == "circle":
        traj = f"circle of radius {tr.radius:g} m tilted {np.degrees(tr.tilt):g} deg about x, speeds Vmax [m/s]"
    else:
        traj = f"rotation about x-y-z of amplitude {tr.amplitude:g} rad, speeds wmax [rad/s]"
    return [
        f"- Robot (SI units, rad): {robot}; platform mass {float(ip.mp):.4g} kg, home leg length {ip.l0:.5f} m, "
        f"member masses {float(ip.m_lower):.4g} kg (lower) and {float(ip.m_upper):.4g} kg (upper).",
        *_controller_lines(study),
        f"- Trajectory: {traj}; {tr.settle:g} s of settling simulated after the motion.",
        f"- Integrator: classical RK4, dt = {sim.dt * 1e3:g} ms, outputs every {sim.output_dt * 1e3:g} ms.",
        f"- Uncertainty: {_uncertainty_text(study.uncertain)}.",
        "- The complete specification is `study.toml` in this folder: `stewart-uq run study.toml --out DIR` "
        "reruns it.",
    ]


def _growth_md(attrs: Any, what: str) -> list[str]:
    """The stopping-rule section of a study: the rule, whether it held, the achieved half-widths per stage."""
    from .growth import stages_from_attrs

    stages = stages_from_attrs(attrs)
    if not stages:
        return []
    last = stages[-1]
    clauses = list(last.achieved)
    state = "held" if last.met else f"did **not** hold within the budget of {int(attrs['until_budget'])} samples"
    md = [f"### Stopping rule of the {what} study", "",
          f"Rule `{attrs['until']}` ({float(attrs['until_confidence']):.0%} intervals; a `%` limit is relative to "
          f"the estimate): it {state} at n = {last.n}, after {last.runs} runs. The design doubled from "
          f"n = {stages[0].n}; every stage reused the runs of the one before (docs/validation.md, "
          "\"Studies that grow and stop\").", "",
          "| n | runs | " + " | ".join(f"`{c}`" for c in clauses) + " | met |",
          "|---:|---:|" + "---:|" * len(clauses) + ":---:|"]
    for s in stages:
        md.append(f"| {s.n} | {s.runs} | " + " | ".join(f"{s.achieved.get(c, float('nan')):.4g}" for c in clauses)
                  + f" | {'yes' if s.met else 'no'} |")
    return [*md, ""]


def write_study_report(out: Path, study: Any, results: dict[str, Any], figures: dict[str, Path],
                       timings: dict[str, float], executor: str = "") -> Path:
    """Write ``report.md`` and a self-contained ``report.html`` of a user's study (``stewart-uq run``).

    Parameters
    ----------
    out : Path
        The output folder (the figures are there).
    study : Study
    results : dict
        ``montecarlo``, ``convergence``, ``sensitivity`` results, for the studies that ran.
    figures : dict of str to Path
        PNG of each figure, by file stem.
    timings : dict of str to float
        Wall time of each stage [s].
    executor : str
        Description of the executor.

    Returns
    -------
    Path
        ``report.md``.
    """
    kind = study.trajectory.kind
    title = Path(study.source).stem if study.source else "study"
    md: list[str] = [
        f"# stewart-uq: {title}",
        "",
        f"Generated {time.strftime('%Y-%m-%d %H:%M:%S %Z')} on {platform.node()} ({platform.machine()}, "
        f"{os.cpu_count()} CPUs), {_versions()}.",
        f"Total run time {timings.get('total', float('nan')):.1f} s (" + ", ".join(
            f"{k} {v:.1f} s" for k, v in timings.items() if k != "total") + ")"
        + (f"; executor {executor}." if executor else "."),
        "",
        "[[TOC]]",
        "",
        "## Configuration",
        "",
        *_study_config_lines(study),
        "",
    ]
    fig = _Figures()
    if "convergence" in results:
        conv = results["convergence"]
        md += ["## Convergence of the Monte Carlo statistics", "", conv.summary(), "",
               *fig(f"convergence_{kind}.png", *_CAPTIONS["convergence"])]
    if "montecarlo" in results:
        mc = results["montecarlo"]
        md += ["## Monte Carlo", "", "```", mc.summary(), "```", ""]
        for key, stem in (("paths", "paths"), ("rmse", "rmse_envelope"), ("forces", "force_envelope")):
            md += fig(f"{stem}_{kind}.png", *_CAPTIONS[key])
        md += _growth_md(mc.dataset.attrs, "Monte Carlo")
    if "sensitivity" in results:
        s = results["sensitivity"]
        c = s.config
        md += ["## Sensitivity", "",
               f"{c.n_runs} runs at {speed_text(c.trajectory.speed_name, c.speed)}, {s.attrs['n_failed_runs']} failed; "
               f"output {c.output}.", "",
               *_indices_md(s, f"Sobol indices of {c.output}"), *index_notes(s),
               *fig(f"sobol_{kind}.png", *_CAPTIONS["sobol"]),
               *fig(f"sobol_convergence_{kind}.png", *_CAPTIONS["sobol_conv"])]
        for other in study.outputs.names:
            if other != c.output:
                other_idx = s.indices_for(other)
                md += [*_indices_md(other_idx, f"Sobol indices of {other} (same runs)"), *index_notes(other_idx)]
        md += _growth_md(s.attrs, "Sobol")
        if s.along is not None:
            md += ["### Indices along the trajectory", "",
                   "Sobol indices of the joint errors and leg forces at every kept output time, from the same runs "
                   "(variables along_* of the NetCDF file; method and validation: docs/validation.md, "
                   "\"Indices along the trajectory\").", "", "```", s.along.summary(), "```", "",
                   *fig(f"sobol_along_{kind}.png", "Sobol indices along the trajectory",
                        "The indices of the norm of the joint errors stacked against time (top) above the reference "
                        "platform position (bottom): where a colour band widens, that parameter drives the error "
                        "at that moment of the motion.")]
    md += ["## Files", "", "study.toml (the resolved specification), "
           + ", ".join(f for f in ("montecarlo.nc", "convergence.nc", f"sensitivity_{kind}.nc") if (out / f).exists())
           + ", the figures as PNG and SVG, timings.json; each study's checkpoints in its sub-folder.", ""]
    return _write(out, md, f"stewart-uq: {title}")[0]
