"""Tests of stewart_uq.plots: pyplot-free figures that never touch the user's backend.

The results are built directly from small synthetic arrays (no simulation, no numba compile), so these
tests take well under a second each.  Checks: every plot function returns a
:class:`matplotlib.figure.Figure`, never selects or switches the backend, never registers a figure with
pyplot, and the figure-level fixes (titles, clipped envelope, zoomed force spread, the rotation's paths,
batch handling of ``SimulationResult.plot``).
"""

from __future__ import annotations

import io

import numpy as np
import pytest

matplotlib = pytest.importorskip("matplotlib")
xr = pytest.importorskip("xarray")

from matplotlib.figure import Figure  # noqa: E402

from stewart_uq import plots  # noqa: E402
from stewart_uq.montecarlo import ConvergenceResult, MonteCarloResult  # noqa: E402
from stewart_uq.simulation import SimulationResult  # noqa: E402
from stewart_uq.sobol_indices import analyze, index_convergence, sobol_design  # noqa: E402
from stewart_uq.trajectory import Circle, Rotation  # noqa: E402

RNG = np.random.default_rng(0)
T = np.linspace(0.0, 1.0, 101)


def _mc(kind: str) -> MonteCarloResult:
    """A Monte Carlo result of 8 samples at 3 speeds, with force moments and 4 paths."""
    n, speeds = 8, np.array([0.2, 0.6, 1.0])
    # skewed RMSE: mean - 2 std < 0 at the first speed
    rmse = np.vstack([np.r_[1e-9 * np.ones(n - 1), 5e-8], 1e-7 + 1e-8 * RNG.random(n), 3e-7 + 1e-8 * RNG.random(n)])
    f = 70.0 + 5.0 * np.sin(2 * np.pi * T)[:, None] + np.zeros((1, 6))
    if kind == "circle":
        traj = Circle(vmax=1.0)
        speed_name = "Vmax [m/s]"
    else:
        traj = Rotation(wmax=4.0)
        speed_name = "wmax [rad/s]"
    ref = traj.evaluate(T).p
    paths = ref[None] + 1e-6 * RNG.standard_normal((4, T.size, 3))
    ds = xr.Dataset(
        {"rmse": (("speed", "sample"), rmse), "status": (("speed", "sample"), np.zeros((3, n), dtype=np.int64)),
         "force_mean": (("time", "leg"), f), "force_std": (("time", "leg"), 0.1 + 0 * f),
         "force_min": (("time", "leg"), f - 0.3), "force_max": (("time", "leg"), f + 0.25),
         "desired_path": (("time", "xyz"), ref), "path": (("path_sample", "time", "xyz"), paths)},
        coords={"speed": speeds, "sample": np.arange(n), "time": T, "leg": np.arange(1, 7), "xyz": list("xyz"),
                "path_sample": np.arange(4)},
        attrs={"trajectory_kind": kind, "speed_name": speed_name, "series_speed_value": 1.0})
    return MonteCarloResult(ds)


def _sim(batch: bool) -> SimulationResult:
    traj = Circle(vmax=0.6)
    t = np.linspace(0.0, 0.3, 31)
    lead = (3,) if batch else ()
    p = traj.evaluate(t).p
    return SimulationResult(
        time=t, q_desired=np.full((t.size, 6), 0.53), error=1e-7 * RNG.standard_normal((*lead, t.size, 6)),
        forces=70.0 + RNG.standard_normal((*lead, t.size, 6)), position=np.broadcast_to(p, (*lead, *p.shape)).copy(),
        quaternion=np.broadcast_to([1.0, 0, 0, 0], (*lead, t.size, 4)).copy(),
        status=np.zeros(lead, dtype=np.int64), fail_time=np.full(lead, np.nan), trajectory=traj)


def _sobol():
    d = sobol_design(3, 32, seed=1, scheme="first-and-total")
    y = np.sum(d.X, axis=1) + 0.1 * RNG.random(d.n_evaluations)
    return analyze(d, y, bootstrap=0, seed=0), index_convergence(d, y, bootstrap=0, seed=0)


def _all_figures():
    mc_c, mc_r = _mc("circle"), _mc("rotation")
    conv = ConvergenceResult(n=np.arange(2, 51), mean=1e-7 + 1e-9 / np.arange(2, 51), std=1e-8 + 0 * np.arange(2, 51),
                             rmse=np.zeros(49), tol=0.01, n_mean=20, n_std=30, n_required=30, speed=1.0,
                             attrs={"trajectory_kind": "circle", "speed_name": "Vmax [m/s]"})
    res, sconv = _sobol()
    return {
        "simulation": _sim(False).plot(), "simulation_batch": _sim(True).plot(sample=1),
        "rmse": mc_c.plot_rmse(), "mc_plot": mc_c.plot(), "forces": mc_c.plot_forces(), "paths_circle": mc_c.plot_paths(),
        "paths_rotation": mc_r.plot_paths(), "convergence": conv.plot(), "sobol": res.plot(),
        "sobol_convergence": sconv.plot(title="circle: S_T of the RMSE"),
    }


def test_figures_are_pyplot_free_and_backend_unchanged(monkeypatch):
    # The backend in use before plotting is the backend after it; matplotlib.use / switch_backend are never
    # called; no figure is registered with pyplot (a GUI session's open figures are left alone).
    before = matplotlib.get_backend()

    def forbidden(*args, **kwargs):
        raise AssertionError("plotting must not select a matplotlib backend")

    monkeypatch.setattr(matplotlib, "use", forbidden)
    import matplotlib.pyplot as plt

    monkeypatch.setattr(plt, "switch_backend", forbidden)
    open_before = plt.get_fignums()
    figs = _all_figures()
    assert matplotlib.get_backend() == before
    assert plt.get_fignums() == open_before
    for name, fig in figs.items():
        assert type(fig) is Figure, name
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=40)  # saves with its own canvas, no pyplot
        assert buf.getvalue()[:4] == b"\x89PNG", name
        titles = [a.get_title() for a in fig.axes] + [fig._suptitle.get_text() if fig._suptitle else ""]
        assert any(titles), f"{name} has no title"
        assert not any("magnified x" in s or "e+0" in s for s in titles), (name, titles)


def test_a_monte_carlo_result_follows_the_result_convention():
    # to_xarray is the dataset itself; plot() is the RMSE envelope (the same axes content as plot_rmse)
    mc = _mc("circle")
    assert mc.to_xarray() is mc.dataset
    a, b = mc.plot(), mc.plot_rmse()
    assert [ax.get_title() for ax in a.axes] == [ax.get_title() for ax in b.axes]
    assert [len(ax.lines) for ax in a.axes] == [len(ax.lines) for ax in b.axes]


def test_pyplot_helper_kept_and_switches_nothing(monkeypatch):
    monkeypatch.setattr(matplotlib, "use", lambda *a, **k: (_ for _ in ()).throw(AssertionError("use")))
    assert plots._pyplot().__name__ == "matplotlib.pyplot"


def test_given_axes_are_used():
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    try:
        assert _mc("circle").plot_rmse(ax=ax) is fig
    finally:
        plt.close(fig)


def test_rmse_envelope_lower_line_clipped_at_zero():
    fig = _mc("circle").plot_rmse()
    ax = fig.axes[0]
    line = next(ln for ln in ax.get_lines() if "2 std" in str(ln.get_label()))
    assert np.min(line.get_ydata()) >= 0.0 and "clipped at 0" in line.get_label()
    assert ax.get_ylim()[0] == 0.0
    assert "[m/s]" in ax.get_xlabel() and "[um]" in ax.get_ylabel()


def test_force_envelope_has_zoomed_spread_panels():
    fig = _mc("circle").plot_forces()
    assert len(fig.axes) == 7  # full scale + six zoomed panels
    zoom = fig.axes[1]
    lo, hi = zoom.get_ylim()
    assert hi - lo < 2.0  # the +-0.3 N spread fills the zoomed panel (full scale spans > 10 N)
    assert "mean [N]" in zoom.get_ylabel()
    assert "Vmax = 1 m/s" in fig._suptitle.get_text() and "n = 8" in fig._suptitle.get_text()


def test_paths_of_a_pure_rotation_are_deviations_from_the_fixed_centre():
    fig = _mc("rotation").plot_paths()
    assert len(fig.axes) == 3 and not any(hasattr(a, "zaxis") for a in fig.axes)
    assert all("[um]" in a.get_ylabel() for a in fig.axes)
    assert "orientation not plotted" in fig._suptitle.get_text()
    labels = [str(ln.get_label()) for ln in fig.axes[0].get_lines()]
    assert any(lbl.startswith("reference") for lbl in labels)


def test_paths_of_the_circle_in_3d_with_a_plain_magnification():
    fig = _mc("circle").plot_paths()
    ax3 = next(a for a in fig.axes if hasattr(a, "zaxis"))
    label = next(str(ln.get_label()) for ln in ax3.get_lines() if "uncertain" in str(ln.get_label()))
    assert "e+" not in label and "x" in label


def test_sobol_convergence_title_and_last_tick():
    _, sconv = _sobol()
    fig = sconv.plot(title="rotation: S_T of the RMSE")
    ax = fig.axes[0]
    assert ax.get_title() == "rotation: S_T of the RMSE"
    assert int(sconv.sizes[-1]) in [round(x) for x in ax.get_xticks()]
    assert ax.get_legend() is not None and ax.get_legend().get_bbox_to_anchor().x0 > ax.bbox.x1 - 1


def test_simulation_plot_of_a_batch_needs_a_sample():
    res = _sim(True)
    with pytest.raises(ValueError, match="batch of 3"):
        res.plot()
    with pytest.raises(ValueError, match="outside the batch"):
        res.plot(sample=3)
    fig = res.plot(sample=2)
    assert "sample 2 of 3" in fig.axes[0].get_title()
    assert fig.axes[0].get_ylabel() == "position - $p_d(0)$ [mm]"
    with pytest.raises(ValueError, match="single result"):
        _sim(False).plot(sample=1)
