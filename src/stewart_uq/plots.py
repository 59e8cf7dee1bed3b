"""Figure functions: take a result (and an optional matplotlib ``ax``), return the figure.

Nothing here computes physics; matplotlib is imported lazily with the
non-interactive Agg backend when no figure exists yet.
"""

from __future__ import annotations

from typing import Any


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
    """Joint errors and commanded forces of a :class:`~stewart_uq.simulate.SimulationResult`.

    Parameters
    ----------
    result : SimulationResult
    sample : int, optional
        Which sample of a batch (default 0).
    ax : sequence of two matplotlib Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, axes = _fig_axes(ax, 2, 1, figsize=(7, 6), sharex=True)
    r = result.sample(sample or 0) if result.is_batch else result
    t = r.time
    for leg in range(6):
        axes[0].plot(t, 1e6 * r.error[:, leg], lw=1, label=f"leg {leg + 1}")
        axes[1].plot(t, r.forces[:, leg], lw=1)
    axes[0].set_ylabel("joint error q_d - q [um]")
    axes[0].legend(ncol=3, fontsize=7)
    axes[1].set_ylabel("commanded force [N]")
    axes[1].set_xlabel("time [s]")
    axes[0].set_title(f"{r.trajectory.name}: status {r.status_names}, RMSE {r.rmse():.3e} m")
    fig.tight_layout()
    return fig
