"""Figure functions: take a result (and an optional matplotlib ``ax``), return the figure.

Nothing here computes physics; matplotlib is imported lazily with the
non-interactive Agg backend when no figure exists yet.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def _pyplot() -> Any:
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "svg", "pdf", "cairo"):
        try:
            matplotlib.use("Agg")
        except Exception:  # pragma: no cover - backend already in use
            pass
    import matplotlib.pyplot as plt

    return plt


def _fig_axes(ax: Any, nrows: int = 1, ncols: int = 1, **kw: Any) -> tuple[Any, Any]:
    plt = _pyplot()
    if ax is None:
        fig, ax = plt.subplots(nrows, ncols, **kw)
        return fig, ax
    fig = ax[0].figure if hasattr(ax, "__len__") else ax.figure
    return fig, ax


def plot_simulation(result: Any, sample: int | None = None, ax: Any = None) -> Any:
    """Desired vs actual platform position, joint errors and commanded forces of a simulation.

    Parameters
    ----------
    result : SimulationResult
    sample : int, optional
        Which sample of a batch (default 0).
    ax : sequence of three matplotlib Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, axes = _fig_axes(ax, 3, 1, figsize=(7, 8), sharex=True)
    r = result.sample(sample or 0) if result.is_batch else result
    t = r.time
    desired = r.trajectory.evaluate(t).p
    for k, name in enumerate("xyz"):
        axes[0].plot(t, 1e3 * desired[:, k], f"C{k}--", lw=1, label=f"{name} desired")
        if r.position is not None:
            axes[0].plot(t, 1e3 * r.position[:, k], f"C{k}-", lw=1, alpha=0.7, label=f"{name} actual")
    axes[0].set_ylabel("platform position [mm]")
    axes[0].legend(ncol=3, fontsize=7)
    for leg in range(6):
        axes[1].plot(t, 1e6 * r.error[:, leg], lw=1, label=f"leg {leg + 1}")
        axes[2].plot(t, r.forces[:, leg], lw=1)
    axes[1].set_ylabel("joint error q_d - q [um]")
    axes[1].legend(ncol=3, fontsize=7)
    axes[2].set_ylabel("commanded force [N]")
    axes[2].set_xlabel("time [s]")
    axes[0].set_title(f"{r.trajectory.name}: status {r.status_names}, RMSE {r.rmse():.3e} m")
    fig.tight_layout()
    return fig


def plot_rmse_envelope(result: Any, ax: Any = None) -> Any:
    """Envelopes of the random RMSE against the peak speed (paper Figs. 5 and 7).

    Shows min-max, mean +- 2 std (which may dip below zero for a skewed RMSE), the 5 % and 95 %
    percentiles and the mean, with the count of failed samples.
    """
    fig, ax = _fig_axes(ax, figsize=(6.4, 4.2))
    env = result.rmse_envelope()
    s = result.speeds
    ax.fill_between(s, 1e6 * env["min"], 1e6 * env["max"], color="C0", alpha=0.2, label="min-max")
    ax.plot(s, 1e6 * env["lower"], "C0--", lw=1, label="mean +- 2 std")
    ax.plot(s, 1e6 * env["upper"], "C0--", lw=1)
    ax.plot(s, 1e6 * env["p5"], "C1:", lw=1, label="5 % / 95 % percentiles")
    ax.plot(s, 1e6 * env["p95"], "C1:", lw=1)
    ax.plot(s, 1e6 * env["mean"], "C0-o", ms=3, label="mean")
    ds = result.dataset
    ax.set_xlabel(ds.attrs.get("speed_name", "speed"))
    ax.set_ylabel("RMSE [um]")
    nf = int(result.n_failed().sum())
    ax.set_title(f"{ds.attrs.get('trajectory_kind', '')}: RMSE envelope, n = {ds.sizes['sample']}"
                 + (f" ({nf} failed runs excluded)" if nf else ""))
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def plot_force_envelope(result: Any, ax: Any = None) -> Any:
    """Envelopes of the six leg forces over time at the series speed (paper Fig. 6)."""
    fig, axes = _fig_axes(ax, 3, 2, figsize=(9, 7), sharex=True)
    env = result.force_envelope()
    t = env["time"].values
    flat = np.ravel(axes)
    for leg in range(6):
        a = flat[leg]
        e = env.isel(leg=leg)
        a.fill_between(t, e["min"], e["max"], color="C1", alpha=0.3, label="min-max")
        a.plot(t, e["mean"], "C1-", lw=1, label="mean")
        a.set_ylabel(f"f{leg + 1} [N]")
        a.grid(alpha=0.3)
    flat[4].set_xlabel("time [s]")
    flat[5].set_xlabel("time [s]")
    flat[0].legend(fontsize=7)
    ds = result.dataset
    fig.suptitle(f"{ds.attrs.get('trajectory_kind', '')}: leg forces at "
                 f"{ds.attrs.get('speed_name', 'speed')} = {float(ds.attrs.get('series_speed_value', np.nan)):.3g}")
    fig.tight_layout()
    return fig


def plot_paths(result: Any, ax: Any = None, magnify: float | None = None) -> Any:
    """Reference and uncertain platform paths in 3-D (paper Fig. 4).

    The deviations are micrometres on a centimetre path, so they are drawn
    magnified about the reference by ``magnify`` (chosen automatically so the
    largest deviation shows as about 10 % of the path size; the factor is in
    the title).
    """
    plt = _pyplot()
    ds = result.dataset
    if ax is None:
        fig = plt.figure(figsize=(6.4, 5.2))
        ax = fig.add_subplot(projection="3d")
    else:
        fig = ax.figure
    ref = ds["desired_path"].values
    ax.plot(ref[:, 0], ref[:, 1], ref[:, 2], "k-", lw=1.5, label="reference")
    if "path" in ds:
        paths = ds["path"].values
        dev = paths - ref[None]
        size = float(np.ptp(ref, axis=0).max()) or 1.0
        peak = float(np.nanmax(np.abs(dev))) or 1.0
        mag = magnify if magnify is not None else 10 ** np.floor(np.log10(0.1 * size / peak))
        for i in range(paths.shape[0]):
            d = ref + mag * dev[i]
            ax.plot(d[:, 0], d[:, 1], d[:, 2], lw=0.6, alpha=0.6, color="C0",
                    label=f"uncertain (deviation x {mag:.0e})" if i == 0 else None)
        ax.set_title(f"{ds.attrs.get('trajectory_kind', '')}: {paths.shape[0]} uncertain paths, "
                     f"deviations magnified x{mag:.0e}")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend(fontsize=7)
    return fig


def plot_convergence(result: Any, ax: Any = None) -> Any:
    """Running mean and standard deviation of the RMSE against the number of samples."""
    fig, axes = _fig_axes(ax, 2, 1, figsize=(6.4, 5.2), sharex=True)
    n = result.n
    for a, y, name, nreq in ((axes[0], result.mean, "running mean", result.n_mean),
                             (axes[1], result.std, "running std", result.n_std)):
        a.plot(n, 1e6 * y, "C0-", lw=1)
        final = y[-1]
        a.axhspan(1e6 * final * (1 - result.tol), 1e6 * final * (1 + result.tol), color="C2", alpha=0.2,
                  label=f"final +- {100 * result.tol:g} %")
        if nreq is not None:  # None: not converged (undefined final value)
            a.axvline(nreq, color="C3", ls="--", lw=1, label=f"settled at n = {nreq}")
        a.axvline(195, color="0.5", ls=":", lw=1, label="paper: ns = 195")
        a.set_ylabel(f"{name} of RMSE [um]")
        a.legend(fontsize=7)
        a.grid(alpha=0.3)
    axes[1].set_xlabel("number of samples n")
    axes[0].set_title(f"convergence of the RMSE statistics (n required = {result.n_required})")
    fig.tight_layout()
    return fig
