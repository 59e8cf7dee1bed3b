"""Figure functions: take a result (and optional matplotlib axes), return the figure.

Nothing here computes physics.  Every function builds a
:class:`matplotlib.figure.Figure` directly, without pyplot: plotting never
selects or switches the matplotlib backend, never opens a window and leaves
the user's open figures alone.  Save a figure with ``fig.savefig(path)``; in a
notebook, a returned figure displays itself.  To show one in a GUI session,
draw into axes of a pyplot figure (``fig, ax = plt.subplots(); plot_...(res,
ax=ax)``).

Every figure has a title naming the trajectory, the output and the sample
size, axis labels with units and legends outside the data.
"""

from __future__ import annotations

import re
from typing import TYPE_CHECKING, Any, Protocol, TypeAlias

import numpy as np
from numpy.typing import NDArray

from . import paper as _paper

if TYPE_CHECKING:
    import xarray as xr
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure, SubFigure
    from matplotlib.legend import Legend

    from .along import TrajectoryIndices
    from .simulation import SimulationResult
    from .sobol_indices import SobolConvergence, SobolResult

__all__ = [
    "plot_compliance",
    "plot_convergence",
    "plot_exceedance_curve",
    "plot_force_envelope",
    "plot_group_indices",
    "plot_indices_along",
    "plot_paths",
    "plot_rmse_envelope",
    "plot_simulation",
    "plot_sobol_convergence",
    "plot_sobol_indices",
]

#: Instant at which the paper reports the spread of the force of leg 1 on the circle [s].
PAPER_FORCE_TIME = _paper.FORCE_CLAIM_TIME
#: Number of Monte Carlo samples the paper's convergence analysis settles on.
PAPER_NS = _paper.NS

#: What a figure function returns: a new :class:`~matplotlib.figure.Figure`, or the figure (or subfigure)
#: of the axes it was given.
FigureOut: TypeAlias = "Figure | SubFigure"
#: Several axes to draw in: a list or tuple of axes, or the array ``Figure.subplots`` returns.
AxesGrid: TypeAlias = "list[Axes] | tuple[Axes, ...] | NDArray[np.object_]"


class MonteCarloSweep(Protocol):
    """What the speed-sweep figures read of a result (:class:`stewart_uq.montecarlo.MonteCarloResult`)."""

    @property
    def dataset(self) -> xr.Dataset: ...
    @property
    def speeds(self) -> NDArray[np.float64]: ...
    def rmse_envelope(self, percentiles: tuple[float, ...] = ...) -> xr.Dataset: ...
    def force_envelope(self) -> xr.Dataset: ...
    def n_failed(self) -> NDArray[np.int64]: ...


class ConvergenceCurves(Protocol):
    """What the convergence figure reads of a result (:class:`stewart_uq.montecarlo.ConvergenceResult`)."""

    @property
    def n(self) -> NDArray[np.int64]: ...
    @property
    def mean(self) -> NDArray[np.float64]: ...
    @property
    def std(self) -> NDArray[np.float64]: ...
    @property
    def tol(self) -> float: ...
    @property
    def n_mean(self) -> int | None: ...
    @property
    def n_std(self) -> int | None: ...
    @property
    def speed(self) -> float: ...


def _pyplot() -> Any:
    """Return :mod:`matplotlib.pyplot` without selecting a backend.

    Kept for callers of earlier versions, which used it to select the Agg
    backend.  The figures of this module no longer need pyplot (they are
    plain :class:`~matplotlib.figure.Figure` objects, saved with their own
    canvas), so nothing needs to select a backend any more.
    """
    import matplotlib.pyplot as plt

    return plt


def _figure(**kw: Any) -> Figure:
    """A new pyplot-free figure with the constrained layout (legends outside fit in)."""
    from matplotlib.figure import Figure

    kw.setdefault("layout", "constrained")
    return Figure(**kw)


def _fig_axes(ax: Axes | AxesGrid | None, nrows: int = 1, ncols: int = 1,
              **kw: Any) -> tuple[FigureOut, Any]:
    """The figure of the given axes, or a new figure with a grid of axes (``Axes`` or an array of them, as
    :meth:`matplotlib.figure.Figure.subplots` returns)."""
    if ax is None:
        sub = {k: kw.pop(k) for k in ("sharex", "sharey") if k in kw}
        fig = _figure(**kw)
        axes = fig.subplots(nrows, ncols, **sub)
        return fig, axes
    first: Axes = np.asarray(ax, dtype=object).ravel()[0] if isinstance(ax, (list, tuple, np.ndarray)) else ax
    return first.figure, ax


def _legend_outside(ax: Axes, **kw: Any) -> Legend:
    """A legend to the right of the axes, outside the data."""
    kw.setdefault("fontsize", "small")
    return ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, **kw)


def _speed_parts(attrs: dict[str, Any]) -> tuple[str, str]:
    """``("Vmax", "m/s")`` from a ``speed_name`` attribute ``"Vmax [m/s]"``."""
    name = str(attrs.get("speed_name", "speed"))
    m = re.fullmatch(r"\s*(.*?)\s*\[(.*)\]\s*", name)
    return (m.group(1), m.group(2)) if m else (name, "")


def _speed_text(attrs: dict[str, Any], value: float) -> str:
    """``"Vmax = 1.2 m/s"``."""
    from .trajectory import speed_text

    return speed_text(str(attrs.get("speed_name", "speed")), value)


def _magnification_text(mag: float) -> str:
    """``"1,000x"`` (a plain number, never ``x1e+03``)."""
    return f"{mag:,.0f}x" if mag >= 1 else f"{mag:.3g}x"


# ============================================================================ one simulation
def plot_simulation(result: SimulationResult, sample: int | None = None,
                    ax: AxesGrid | None = None) -> FigureOut:
    """Platform position, joint errors and commanded leg forces of one simulated robot.

    Three panels over time: the desired (dashed) and actual (solid) platform
    position x, y, z relative to the desired start point ``p_d(0)`` [mm]
    (only when the pose was recorded); the joint errors
    ``e = q_d - q`` of the six legs [um]; the commanded actuator forces [N].

    Parameters
    ----------
    result : SimulationResult
        A single result, or a batch together with ``sample``.
    sample : int, optional
        Which sample of a batch to draw; required for a batch (a batch is
        never reduced silently to one of its samples).  Must be omitted or 0
        for a single result.
    ax : sequence of three matplotlib.axes.Axes, optional
        Axes to draw the three panels in; a new figure is created if omitted.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (never shown; save it with ``fig.savefig``).

    Raises
    ------
    ValueError
        For a batch without ``sample``, or a ``sample`` out of range.
    """
    if result.is_batch:
        n = int(np.shape(result.status)[0])
        if sample is None:
            raise ValueError(f"plot: this result holds a batch of {n} simulated robots; "
                             f"pass sample=i (0 <= i < {n}) to choose the one to draw")
        if not -n <= int(sample) < n:
            raise ValueError(f"plot: sample = {sample!r} is outside the batch (0 <= sample < {n})")
        r = result.sample(int(sample) % n)
        which = f"sample {int(sample) % n} of {n}"
    else:
        if sample not in (None, 0):
            raise ValueError(f"plot: sample = {sample!r} given for a single result (not a batch)")
        r = result
        which = "one robot"
    fig, axes = _fig_axes(ax, 3, 1, figsize=(8.0, 8.0), sharex=True)
    t = r.time
    if r.position is not None:
        desired = r.trajectory.evaluate(t).p
        start = desired[0]
        for k, name in enumerate("xyz"):
            axes[0].plot(t, 1e3 * (desired[:, k] - start[k]), f"C{k}--", lw=1.2, label=f"{name} desired")
            axes[0].plot(t, 1e3 * (r.position[:, k] - start[k]), f"C{k}-", lw=0.8, alpha=0.8,
                         label=f"{name} actual")
        axes[0].set_ylabel("position - $p_d(0)$ [mm]")
        _legend_outside(axes[0], ncol=1)
    else:
        axes[0].text(0.5, 0.5, "platform pose not recorded (simulate with record_pose=True)",
                     ha="center", va="center", transform=axes[0].transAxes)
        axes[0].set_ylabel("position - $p_d(0)$ [mm]")
    for leg in range(6):
        axes[1].plot(t, 1e6 * r.error[:, leg], lw=1, color=f"C{leg}", label=f"leg {leg + 1}")
        axes[2].plot(t, r.forces[:, leg], lw=1, color=f"C{leg}", label=f"leg {leg + 1}")
    axes[1].set_ylabel("joint error $q_d - q$ [um]")
    _legend_outside(axes[1])
    axes[2].set_ylabel("commanded force [N]")
    _legend_outside(axes[2])
    axes[2].set_xlabel("time [s]")
    for a in axes:
        a.grid(alpha=0.3)
    rmse = float(r.rmse())
    status = r.status_names
    axes[0].set_title(f"{r.trajectory.name}, {which}: RMSE {1e6 * rmse:.4g} um"
                      + ("" if status == "ok" else f", status {status}"))
    return fig


# ============================================================================ Monte Carlo
def plot_rmse_envelope(result: MonteCarloSweep, ax: Axes | None = None) -> FigureOut:
    """Envelopes of the random RMSE against the peak speed (the paper's Figs. 5 and 7).

    Shows the min-max band, the 5 % and 95 % percentiles, the mean and the
    mean +- 2 std.  The RMSE is positive and skewed, so mean - 2 std can be
    negative: that line is clipped at 0 (and the legend says so); the
    percentiles are the distribution-free band.

    Parameters
    ----------
    result : MonteCarloResult
        A speed sweep.
    ax : matplotlib.axes.Axes, optional
        Axes to draw in; a new figure is created if omitted.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = _fig_axes(ax, figsize=(7.6, 4.4))
    env = result.rmse_envelope()
    s = np.asarray(result.speeds, dtype=float)
    um = 1e6
    lower = np.asarray(env["lower"], dtype=float)
    clipped = bool(np.any(lower < 0))
    ax.fill_between(s, um * env["min"], um * env["max"], color="C0", alpha=0.18, label="min-max")
    ax.plot(s, um * env["p5"], "C1:", lw=1.2, label="5 % / 95 % percentiles")
    ax.plot(s, um * env["p95"], "C1:", lw=1.2)
    ax.plot(s, um * np.maximum(lower, 0.0), "C0--", lw=1,
            label="mean +- 2 std" + (" (lower clipped at 0)" if clipped else ""))
    ax.plot(s, um * env["upper"], "C0--", lw=1)
    ax.plot(s, um * env["mean"], "C0-o", ms=3, label="mean")
    ax.set_ylim(bottom=0.0)
    ds = result.dataset
    name, unit = _speed_parts(ds.attrs)
    ax.set_xlabel(f"peak speed {name} [{unit}]" if unit else name)
    ax.set_ylabel("RMSE of the joint error [um]")
    nf = int(np.sum(result.n_failed()))
    ax.set_title(f"{ds.attrs.get('trajectory_kind', '')}: RMSE envelope, n = {ds.sizes['sample']} samples "
                 f"per speed" + (f" ({nf} failed runs excluded)" if nf else ""))
    _legend_outside(ax)
    ax.grid(alpha=0.3)
    return fig


def plot_force_envelope(result: MonteCarloSweep, ax: AxesGrid | None = None) -> FigureOut:
    """Envelopes of the six commanded leg forces over time at the series speed (the paper's Fig. 6).

    The spread across samples is a few newtons on forces of tens of newtons,
    invisible at full scale, so the figure has two parts: the mean force of
    every leg at full scale (with its min-max band), and, per leg, the zoomed
    spread: min - mean and max - mean (band) and +- 2 std (dashed) [N].  On the
    circle, the instant at which the paper quotes the spread of leg 1
    (t = 0.47 s) is marked.

    Parameters
    ----------
    result : MonteCarloResult
        A sweep that kept the force series (``keep_series``).
    ax : sequence of six matplotlib.axes.Axes, optional
        Axes for the six zoomed per-leg panels only; a new figure with both
        parts is created if omitted.

    Returns
    -------
    matplotlib.figure.Figure
    """
    env = result.force_envelope()
    t = np.asarray(env["time"].values, dtype=float)
    ds = result.dataset
    kind = ds.attrs.get("trajectory_kind", "")
    mark = PAPER_FORCE_TIME if kind == "circle" and t[0] <= PAPER_FORCE_TIME <= t[-1] else None
    fig: FigureOut
    if ax is None:
        fig = _figure(figsize=(10.0, 9.0))
        gs = fig.add_gridspec(4, 2, height_ratios=[1.5, 1.0, 1.0, 1.0])
        top = fig.add_subplot(gs[0, :])
        flat = [fig.add_subplot(gs[1 + i // 2, i % 2]) for i in range(6)]
        for a in flat[1:]:
            a.sharex(flat[0])
        for leg in range(6):
            e = env.isel(leg=leg)
            top.fill_between(t, e["min"], e["max"], color=f"C{leg}", alpha=0.3, lw=0)
            top.plot(t, e["mean"], color=f"C{leg}", lw=1, label=f"leg {leg + 1}")
        top.set_xlabel("time [s]")
        top.set_ylabel("commanded force [N]")
        top.grid(alpha=0.3)
        _legend_outside(top, title="mean, min-max band")
        top.set_title("full scale (the spread is too small to see here; zoomed below)", fontsize="medium")
        if mark is not None:
            top.axvline(mark, color="0.4", ls=":", lw=1)
    else:
        fig, axes = _fig_axes(ax)
        flat = list(np.ravel(axes))
        if len(flat) != 6:
            raise ValueError(f"plot_forces: ax must hold six axes (one per leg), got {len(flat)}")
    for leg in range(6):
        a = flat[leg]
        e = env.isel(leg=leg)
        mean = np.asarray(e["mean"], dtype=float)
        a.fill_between(t, np.asarray(e["min"]) - mean, np.asarray(e["max"]) - mean, color=f"C{leg}", alpha=0.35,
                       lw=0, label="min - mean .. max - mean")
        sd = np.asarray(e["std"], dtype=float)
        a.plot(t, 2 * sd, "k--", lw=0.8, label="+- 2 std")
        a.plot(t, -2 * sd, "k--", lw=0.8)
        a.axhline(0.0, color="0.3", lw=0.6)
        if mark is not None and leg == 0:
            a.axvline(mark, color="0.4", ls=":", lw=1, label=f"t = {mark} s (paper)")
        a.set_ylabel(f"leg {leg + 1}: f - mean [N]")
        a.grid(alpha=0.3)
        if leg >= 4:
            a.set_xlabel("time [s]")
    handles, labels = flat[0].get_legend_handles_labels()  # the band, +- 2 std and (circle) the paper's instant
    _legend_outside(flat[1], handles=handles, labels=labels)
    n = ds.sizes.get("sample", "?")
    fig.suptitle(f"{kind}: commanded leg forces at {_speed_text(ds.attrs, float(ds.attrs.get('series_speed_value', np.nan)))}, "
                 f"n = {n} samples")
    return fig


def _rotation_like(ref: np.ndarray) -> bool:
    """True when the reference centre path is (numerically) a point, as for a pure rotation."""
    return float(np.ptp(ref, axis=0).max()) < 1e-9


def plot_paths(result: MonteCarloSweep, ax: Axes | None = None, magnify: float | None = None) -> FigureOut:
    """Reference and uncertain platform paths (the paper's Fig. 4).

    For a path that moves (the circle): the reference and the uncertain paths
    in 3-D, their deviations from the reference drawn magnified by ``magnify``
    (by default a power of ten making the largest deviation about 10 % of the
    path size; the factor is in the legend), and beside it the deviation
    ``|p - p_d|`` of every uncertain path over time [um], unmagnified.

    For a pure rotation the reference centre path is a single point (the
    platform turns about its fixed centre), so a 3-D path says nothing: the
    figure shows the deviation of the platform centre from that point, per
    axis, over time [um].  The orientation itself is not stored by the Monte
    Carlo study; the orientation error is its ``peak_orientation_error`` output.

    Parameters
    ----------
    result : MonteCarloResult
        A sweep that kept some paths (``n_paths > 0``).
    ax : matplotlib.axes.Axes, optional
        One axes to draw the main panel in (3-D axes for a moving path); a new
        figure is created if omitted.
    magnify : float, optional
        Magnification of the deviations in the 3-D view.

    Returns
    -------
    matplotlib.figure.Figure
    """
    ds = result.dataset
    kind = ds.attrs.get("trajectory_kind", "")
    ref = np.asarray(ds["desired_path"].values, dtype=float)
    t = np.asarray(ds["time"].values, dtype=float)
    paths = np.asarray(ds["path"].values, dtype=float) if "path" in ds else None
    n_paths = 0 if paths is None else paths.shape[0]
    speed = _speed_text(ds.attrs, float(ds.attrs.get("series_speed_value", np.nan)))
    if _rotation_like(ref):
        fig, axes = _fig_axes(None if ax is None else [ax], 3 if ax is None else 1, 1,
                              figsize=(8.0, 6.4), sharex=True)
        axes = list(np.ravel(axes))
        centre = ref[0]
        for k, name in enumerate("xyz"):
            a = axes[k] if len(axes) == 3 else axes[0]
            if paths is not None:
                for i in range(n_paths):
                    a.plot(t, 1e6 * (paths[i, :, k] - ref[:, k]), lw=0.6, alpha=0.6, color=f"C{k}",
                           label=f"{name}, uncertain paths" if i == 0 else None)
            a.axhline(0.0, color="k", lw=1.5, label=f"reference, fixed at {name} = {centre[k]:g} m")
            a.set_ylabel(f"{name} - {name}_d [um]" if len(axes) == 3 else "centre deviation [um]")
            a.grid(alpha=0.3)
            _legend_outside(a)
        axes[-1].set_xlabel("time [s]")
        fig.suptitle(f"{kind} at {speed}: {n_paths} uncertain paths of the platform centre\n"
                     f"(a pure rotation: the reference centre stays at [{centre[0]:g}, {centre[1]:g}, "
                     f"{centre[2]:g}] m; orientation not plotted)", fontsize="medium")
        return fig

    if ax is None:
        fig = _figure(figsize=(11.0, 4.8))
        gs = fig.add_gridspec(1, 2, width_ratios=[1.2, 1.0])
        ax3 = fig.add_subplot(gs[0, 0], projection="3d")
        ax_dev = fig.add_subplot(gs[0, 1])
    else:
        fig, ax3, ax_dev = ax.figure, ax, None
    ax3.plot(ref[:, 0], ref[:, 1], ref[:, 2], "k-", lw=1.8, label="reference")
    if paths is not None:
        dev = paths - ref[None]
        size = float(np.ptp(ref, axis=0).max()) or 1.0
        peak = float(np.nanmax(np.abs(dev))) or 1.0
        mag = magnify if magnify is not None else float(10 ** np.floor(np.log10(0.1 * size / peak)))
        for i in range(n_paths):
            d = ref + mag * dev[i]
            ax3.plot(d[:, 0], d[:, 1], d[:, 2], lw=0.6, alpha=0.6, color="C0",
                     label=f"uncertain, deviation drawn {_magnification_text(mag)}" if i == 0 else None)
            if ax_dev is not None:
                ax_dev.plot(t, 1e6 * np.linalg.norm(dev[i], axis=-1), lw=0.6, alpha=0.7, color="C0",
                            label="uncertain paths" if i == 0 else None)
    ax3.set_xlabel("x [m]")
    ax3.set_ylabel("y [m]")
    ax3.set_zlabel("z [m]")
    ax3.locator_params(nbins=4)
    ax3.legend(fontsize="small", loc="upper left", bbox_to_anchor=(0.0, 1.0))
    title = f"{kind} at {speed}: reference and {n_paths} uncertain platform paths"
    if ax_dev is not None:
        ax_dev.set_xlabel("time [s]")
        ax_dev.set_ylabel("position deviation $|p - p_d|$ [um]")
        ax_dev.set_title("deviation from the reference (not magnified)", fontsize="medium")
        ax_dev.grid(alpha=0.3)
        fig.suptitle(title)
    else:
        ax3.set_title(title, fontsize="medium")
    return fig


def plot_convergence(result: ConvergenceCurves, ax: AxesGrid | None = None) -> FigureOut:
    """Running mean and standard deviation of the RMSE against the number of samples.

    Parameters
    ----------
    result : ConvergenceResult
        A convergence study (one design of ``n_max`` samples).
    ax : sequence of two matplotlib.axes.Axes, optional
        Axes for the mean and the std; a new figure is created if omitted.

    Returns
    -------
    matplotlib.figure.Figure

    Notes
    -----
    The band is +- ``tol`` about the statistic's value on the whole design and
    the dashed line the first n after which the running statistic stays in
    it: both depend on the size of this design, so the figure says "of this
    design" rather than presenting that n as a property of the robot.
    """
    fig, axes = _fig_axes(ax, 2, 1, figsize=(7.8, 5.6), sharex=True)
    n = np.asarray(result.n)
    for a, y, name, nreq in ((axes[0], result.mean, "running mean", result.n_mean),
                             (axes[1], result.std, "running std", result.n_std)):
        a.plot(n, 1e6 * np.asarray(y), "C0-", lw=1, label=name)
        final = float(np.asarray(y)[-1])
        a.axhspan(1e6 * final * (1 - result.tol), 1e6 * final * (1 + result.tol), color="C2", alpha=0.2,
                  label=f"final value +- {100 * result.tol:g} %")
        if nreq is not None:  # None: not converged (undefined final value)
            a.axvline(nreq, color="C3", ls="--", lw=1, label=f"stays in the band from n = {nreq}")
        if n[0] <= PAPER_NS <= n[-1]:
            a.axvline(PAPER_NS, color="0.5", ls=":", lw=1, label=f"paper: ns = {PAPER_NS}")
        a.set_ylabel(f"{name} of RMSE [um]")
        _legend_outside(a)
        a.grid(alpha=0.3)
    axes[1].set_xlabel("number of samples n [-]")
    attrs = dict(getattr(result, "attrs", {}) or {})
    kind = attrs.get("trajectory_kind", "")
    speed = _speed_text(attrs, float(result.speed)) if "speed_name" in attrs else f"speed {result.speed:.3g}"
    axes[0].set_title(f"{kind + ': ' if kind else ''}convergence of the RMSE statistics at {speed}\n"
                      f"(one design of n = {int(n[-1])} samples)", fontsize="medium")
    return fig


# ============================================================================ Sobol indices
def plot_sobol_indices(result: SobolResult, ax: Axes | None = None, title: str | None = None) -> FigureOut:
    """Bar chart of the total-effect (and first-order) Sobol indices with ``+- conf`` error bars.

    Parameters
    ----------
    result : SobolResult
        Indices of one scalar output.
    ax : matplotlib.axes.Axes, optional
        Axes to draw in; a new figure is created if omitted.
    title : str, optional
        Title of the axes (say which trajectory and output).

    Returns
    -------
    matplotlib.figure.Figure
    """
    k = len(result.names)
    fig, ax = _fig_axes(ax, figsize=(max(5.0, 0.9 * k + 3.5), 3.8))
    x = np.arange(k)

    def err(c: Any) -> Any:
        return None if c is None or not np.any(np.isfinite(c)) else c

    if result.first is not None:
        w = 0.38
        ax.bar(x - w / 2, result.first, w, yerr=err(result.first_conf), capsize=3, label="first order $S_i$")
        ax.bar(x + w / 2, result.total, w, yerr=err(result.total_conf), capsize=3, label="total effect $S_{Ti}$")
    else:
        ax.bar(x, result.total, 0.6, yerr=err(result.total_conf), capsize=3, label="total effect $S_{Ti}$")
    ax.axhline(0.0, color="black", linewidth=0.8)
    ax.set_xticks(x, list(result.names))
    ax.set_xlabel("uncertain parameter")
    ax.set_ylabel("Sobol' index [-]")
    _legend_outside(ax, title=f"n = {result.n_valid}, {result.confidence:.0%} CI")
    ax.set_title(title if title is not None else f"Sobol' indices, n = {result.n_valid} base samples",
                 fontsize="medium")
    return fig


def plot_sobol_convergence(result: SobolConvergence, ax: Axes | None = None,
                           title: str | None = None) -> FigureOut:
    """Sobol indices against the base sample size, with ``+- conf`` bands.

    Total effects are solid lines with markers, first-order indices dashed;
    the x axis (log 2) has a tick at every size computed, the last included.

    Parameters
    ----------
    result : SobolConvergence
        Indices on nested prefixes of one design.
    ax : matplotlib.axes.Axes, optional
        Axes to draw in; a new figure is created if omitted.
    title : str, optional
        Title of the axes; name the trajectory and the output (the default
        can only name the scheme and the sizes).

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = _fig_axes(ax, figsize=(8.0, 4.4))
    sizes = np.asarray(result.sizes)
    for j, name in enumerate(result.names):
        (line,) = ax.plot(sizes, result.total[:, j], marker="o", markersize=3, label=f"$S_T$ {name}")
        color = line.get_color()
        ax.fill_between(sizes, result.total[:, j] - result.total_conf[:, j],
                        result.total[:, j] + result.total_conf[:, j], color=color, alpha=0.15, linewidth=0)
        if result.first is not None:
            ax.plot(sizes, result.first[:, j], linestyle="--", color=color, label=f"$S$ {name}")
    ax.set_xscale("log", base=2)
    ticks = [int(s) for s in sizes]
    if len(ticks) > 10:  # keep the labels apart: every other size, always the last
        ticks = ticks[-1::-2][::-1]
    ax.set_xticks(ticks, [str(s) for s in ticks])
    ax.minorticks_off()
    ax.set_xlabel("base sample size n [-]")
    ax.set_ylabel("Sobol' index [-]")
    _legend_outside(ax, ncol=2 if result.first is not None else 1,
                    title=f"{result.confidence:.0%} CI bands")
    ax.grid(alpha=0.3)
    ax.set_title(title if title is not None else
                 f"convergence of the Sobol' indices ({result.scheme}), n = "
                 + (f"{int(sizes[0])} .. {int(sizes[-1])}" if len(sizes) > 1 else f"{int(sizes[-1])}"),
                 fontsize="medium")
    return fig


# ============================================================================ specification compliance
def _scale(unit: str, values: Any) -> tuple[float, str]:
    """Display factor and unit: metres as um, radians as mrad, others as given."""
    if unit == "m":
        return 1e6, "um"
    if unit == "rad":
        return 1e3, "mrad"
    return 1.0, unit


def plot_exceedance_curve(curve: xr.Dataset, ax: Axes | None = None, *, output: str = "output",
                          unit: str = "", threshold: float | None = None, title: str | None = None) -> FigureOut:
    """Exceedance curve ``P(output > t)`` against the threshold ``t``, with its confidence band.

    Parameters
    ----------
    curve : xarray.Dataset
        From :func:`stewart_uq.compliance.exceedance_curve`.
    ax : matplotlib.axes.Axes, optional
    output, unit : str
        Name and SI unit of the output (metres are shown in um).
    threshold : float, optional
        A specification to mark [output unit].
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = _fig_axes(ax, figsize=(7.2, 4.2))
    f, shown = _scale(unit, None)
    t = f * np.asarray(curve["threshold"], dtype=float)
    pct = 100.0 * float(curve.attrs.get("confidence", 0.95))
    ax.fill_between(t, curve["low"], curve["high"], color="C0", alpha=0.25, step="post",
                    label=f"{pct:g} % {curve.attrs.get('method', '')} interval")
    ax.step(t, curve["probability"], "C0-", where="post", lw=1.5, label="P(output > t)")
    if threshold is not None:
        ax.axvline(f * threshold, color="C3", ls="--", lw=1, label=f"specification {f * threshold:.4g} {shown}")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel(f"threshold t on {output} [{shown}]" if shown else f"threshold t on {output}")
    ax.set_ylabel("probability of exceeding [-]")
    n, nf = curve.attrs.get("n", "?"), curve.attrs.get("n_failed", 0)
    ax.set_title(title or f"exceedance curve of {output}, n = {n} robots"
                 + (f" ({nf} failed, counted as exceeding)" if nf and curve.attrs.get("failed") == "exceed" else ""))
    _legend_outside(ax)
    ax.grid(alpha=0.3)
    return fig


def plot_compliance(table: xr.Dataset, ax: Axes | None = None, title: str | None = None) -> FigureOut:
    """``P(output > threshold)`` against speed, one line per threshold, with confidence bars.

    Parameters
    ----------
    table : xarray.Dataset
        From :func:`stewart_uq.compliance.compliance`.
    ax : matplotlib.axes.Axes, optional
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = _fig_axes(ax, figsize=(7.2, 4.2))
    s = np.asarray(table["speed"], dtype=float)
    unit = str(table.attrs.get("unit", ""))
    f, shown = _scale(unit, None)
    for j, thr in enumerate(np.asarray(table["threshold"], dtype=float)):
        p = np.asarray(table["probability"][:, j], dtype=float)
        lo = np.asarray(table["low"][:, j], dtype=float)
        hi = np.asarray(table["high"][:, j], dtype=float)
        ax.errorbar(s, p, yerr=[p - lo, hi - p], fmt="-o", ms=3, capsize=3, color=f"C{j}",
                    label=f"t = {f * thr:.4g} {shown}")
    name, sunit = _speed_parts(table.attrs)
    ax.set_xlabel(f"peak speed {name} [{sunit}]" if sunit else name)
    ax.set_ylabel(f"P({table.attrs.get('output', 'output')} > t) [-]")
    ax.set_ylim(-0.02, 1.02)
    pct = 100.0 * float(table.attrs.get("confidence", 0.95))
    ax.set_title(title or f"{table.attrs.get('trajectory_kind', '')}: probability of exceeding the specification\n"
                 f"n = {table.attrs.get('n_samples', '?')} robots per speed ({pct:g} % intervals)")
    _legend_outside(ax)
    ax.grid(alpha=0.3)
    return fig


def plot_group_indices(result: SobolResult, ax: Axes | None = None, title: str | None = None) -> FigureOut:
    """Bar chart of the group indices (total and closed first order) with ``+- conf`` error bars.

    Parameters
    ----------
    result : SobolResult
        With ``groups`` (:func:`stewart_uq.sobol_indices.sobol` with ``groups=...``).
    ax : matplotlib.axes.Axes, optional
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    if not result.groups:
        raise ValueError("plot_group_indices: the result has no group indices (sobol(..., groups=...))")
    fig, ax = _fig_axes(ax, figsize=(7.6, 4.2))
    names = list(result.groups)
    g = result.groups
    x = np.arange(len(names))
    has_first = all(np.isfinite(g[n]["first"]) for n in names)
    w = 0.38 if has_first else 0.6
    ax.bar(x - (w / 2 if has_first else 0), [g[n]["total"] for n in names], w,
           yerr=[g[n]["total_conf"] for n in names], capsize=3, color="C0", label="total S_Tu")
    if has_first:
        ax.bar(x + w / 2, [g[n]["first"] for n in names], w, yerr=[g[n]["first_conf"] for n in names], capsize=3,
               color="C1", label="closed first order S_u^c")
    ax.set_xticks(x, [f"{n}\n({len(g[n]['members'])})" for n in names], fontsize="small")
    ax.set_ylabel("Sobol index of the group [-]")
    ax.set_xlabel("group (number of inputs)")
    pct = 100.0 * float(result.confidence)
    ax.set_title(title or f"group Sobol indices, n = {result.n} ({pct:g} % bootstrap intervals)")
    ax.axhline(0.0, color="k", lw=0.6)
    _legend_outside(ax)
    ax.grid(alpha=0.3, axis="y")
    return fig


def plot_indices_along(result: TrajectoryIndices, quantity: str = "error_norm", *, index: str = "total",
                       leg: int | None = None, title: str | None = None) -> FigureOut:
    """Stacked Sobol indices against time, above the reference motion.

    Top: the indices of the ``k`` parameters stacked (their sum is 1 for first-order indices of an additive
    output; total effects sum to 1 or more, the excess measuring interactions).  Bottom: the reference
    platform position (x, y, z) against time, so that each rise of an index can be read against the motion.

    Parameters
    ----------
    result : TrajectoryIndices
        Indices along the trajectory (:mod:`stewart_uq.along`).
    quantity : {"error_norm", "error", "force"}
        Norm of the joint errors, the joint error of ``leg`` or the force of ``leg``.
    index : {"total", "first"}
    leg : int, optional
        Leg 1..6 (for ``"error"`` and ``"force"``).
    title : str, optional
        Title of the figure (name the trajectory, speed and output).

    Returns
    -------
    matplotlib.figure.Figure
        A plain :class:`~matplotlib.figure.Figure` (no pyplot, never shown).
    """
    s = result.indices(quantity, index, leg)
    t = np.asarray(result.time)
    fig = _figure(figsize=(8.5, 5.6))
    ax, ax2 = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [2.2, 1.0]})
    vals = np.where(np.isfinite(s), np.clip(s, 0.0, None), 0.0).T
    sym = "S" if index == "first" else "S_T"
    ax.stackplot(t, vals, labels=[f"${sym}$ {n}" for n in result.names], alpha=0.85)
    ax.axhline(1.0, color="black", linewidth=0.8, linestyle=":")
    ax.set_ylabel(f"stacked {'first-order' if index == 'first' else 'total-effect'} index [-]")
    ax.set_ylim(0.0, max(1.05, float(np.nanmax(vals.sum(axis=0))) * 1.05 if vals.size else 1.05))
    _legend_outside(ax, title=f"n = {result.n_valid} rows")
    ax.grid(alpha=0.3)
    p = np.asarray(result.desired_path)
    for j, name in enumerate("xyz"):
        ax2.plot(t, p[:, j], label=name)
    ax2.set_xlabel("time t [s]")
    ax2.set_ylabel("reference position [m]")
    _legend_outside(ax2, title="platform")
    ax2.grid(alpha=0.3)
    what = {"error_norm": "norm of the joint errors", "error": f"joint error of leg {leg}",
            "force": f"force of leg {leg}"}[quantity]
    fig.suptitle(title if title is not None else f"Sobol' indices of the {what} along the trajectory",
                 fontsize="medium")
    return fig
