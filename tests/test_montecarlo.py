"""Monte Carlo study (issue 4): assembly, statistics, failures, NetCDF round trip, convergence.

References are independent computations: direct calls of :func:`stewart_uq.simulation`
on the same samples, and numpy statistics over the kept time series.
"""

from __future__ import annotations

import numpy as np
import pytest

from stewart_uq import RobotParameters, UncertainParameter, UncertaintyModel, sample, simulate
from stewart_uq.montecarlo import (
    MonteCarloConfig,
    MonteCarloResult,
    convergence_study,
    monte_carlo,
    running_statistics,
    settled_size,
)
from stewart_uq.study import TrajectorySpec

SMALL = MonteCarloConfig(speeds=(0.5, 1.0), n_samples=10, chunk_size=4, n_paths=3, keep_series=True, seed=3)


@pytest.fixture(scope="module")
def small_result() -> MonteCarloResult:
    return monte_carlo(SMALL)


def test_rmse_matches_direct_simulation(small_result: MonteCarloResult) -> None:
    # The chunked study must give the same RMSE as one direct batched simulation of the same
    # LHS samples (reference: stewart_uq.simulation on sample(..., seed=3)).
    smp = sample(SMALL.uncertainty, SMALL.n_samples, seed=SMALL.seed)
    for k, speed in enumerate(SMALL.speeds):
        direct = simulate(SMALL.trajectory.at_speed(speed), smp)
        np.testing.assert_array_equal(small_result.dataset["rmse"].values[k], direct.rmse())
    np.testing.assert_array_equal(small_result.dataset["values"].values, smp.values)


def test_envelopes_equal_numpy_statistics(small_result: MonteCarloResult) -> None:
    # Reference: numpy statistics over the kept per-sample arrays.
    ds = small_result.dataset
    env = small_result.rmse_envelope()
    r = ds["rmse"].values
    np.testing.assert_allclose(env["mean"].values, r.mean(axis=1), rtol=1e-14)
    np.testing.assert_allclose(env["std"].values, r.std(axis=1, ddof=1), rtol=1e-12)
    np.testing.assert_allclose(env["upper"].values, r.mean(axis=1) + 2 * r.std(axis=1, ddof=1), rtol=1e-12)
    np.testing.assert_allclose(env["p50"].values, np.median(r, axis=1), rtol=1e-14)
    f = ds["forces"].values
    fe = small_result.force_envelope()
    np.testing.assert_allclose(fe["mean"].values, f.mean(axis=0), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(fe["std"].values, f.std(axis=0, ddof=1), rtol=1e-7, atol=1e-10)
    np.testing.assert_array_equal(fe["min"].values, f.min(axis=0))
    np.testing.assert_array_equal(fe["max"].values, f.max(axis=0))


def test_force_variation_definition(small_result: MonteCarloResult) -> None:
    # range_pct = 100 (max - min) / |mean| at the nearest output time (documented definition).
    fv = small_result.force_variation(0.47, 1)
    f = small_result.dataset["forces"].sel(leg=1).sel(time=0.47, method="nearest").values
    assert fv["range_pct"] == pytest.approx(100 * (f.max() - f.min()) / abs(f.mean()), rel=1e-10)
    assert fv["two_sigma_pct"] == pytest.approx(200 * f.std(ddof=1) / abs(f.mean()), rel=1e-6)


def test_rmse_grows_with_speed(small_result: MonteCarloResult) -> None:
    # Paper Fig. 5: the mean RMSE increases with Vmax (here 0.5 -> 1.0 m/s).
    env = small_result.rmse_envelope()
    assert env["mean"].values[1] > env["mean"].values[0] > 0


def test_netcdf_round_trip(small_result: MonteCarloResult, tmp_path) -> None:  # type: ignore[no-untyped-def]
    # Writing and reading the NetCDF file keeps every variable and the attributes.
    path = small_result.to_netcdf(tmp_path / "mc.nc")
    back = MonteCarloResult.from_netcdf(path)
    for name in small_result.dataset.data_vars:
        np.testing.assert_array_equal(back.dataset[name].values, small_result.dataset[name].values)
    assert back.dataset.attrs["seed"] == SMALL.seed
    assert back.dataset.attrs["config_hash"] == small_result.dataset.attrs["config_hash"]


def test_reproducible_and_seed_dependent() -> None:
    # Same seed -> identical numbers; another seed -> different samples.
    cfg = SMALL.replace(speeds=(1.0,), n_samples=4, keep_series=False)
    a, b = monte_carlo(cfg), monte_carlo(cfg)
    np.testing.assert_array_equal(a.dataset["rmse"].values, b.dataset["rmse"].values)
    c = monte_carlo(cfg.replace(seed=4))
    assert not np.array_equal(a.dataset["rmse"].values, c.dataset["rmse"].values)


def test_invalid_samples_are_flagged_and_counted() -> None:
    # A 150 % dispersion of cp gives negative friction in some samples: they must be flagged
    # "invalid parameters" (status 4), their RMSE NaN, and excluded from the envelope with a count.
    um = UncertaintyModel((UncertainParameter("cp", dispersion=1.5), UncertainParameter("mp", dispersion=0.02)))
    cfg = MonteCarloConfig(speeds=(1.0,), n_samples=12, chunk_size=6, uncertainty=um, seed=2)
    res = monte_carlo(cfg)
    status = res.dataset["status"].values[0]
    values = res.dataset["values"].sel(parameter="cp").values
    np.testing.assert_array_equal(status == 4, values < 0)
    assert (values < 0).any()
    assert np.all(np.isnan(res.dataset["rmse"].values[0][values < 0]))
    assert int(res.n_failed()[0]) == int((values < 0).sum())
    assert int(res.rmse_envelope()["n_valid"].values[0]) == 12 - int((values < 0).sum())


def test_config_validation() -> None:
    # Clear errors naming the field and the allowed range.
    with pytest.raises(ValueError, match="speeds"):
        MonteCarloConfig(speeds=(0.5, -1.0))
    with pytest.raises(ValueError, match="n_samples"):
        MonteCarloConfig(n_samples=1)
    with pytest.raises(ValueError, match="series_speed"):
        MonteCarloConfig(speeds=(1.0,), series_speed=3)
    with pytest.raises(ValueError, match="sampling"):
        MonteCarloConfig(sampling="grid")
    with pytest.raises(ValueError, match="kind"):
        TrajectorySpec(kind="square")  # type: ignore[arg-type]


def test_running_statistics_equal_prefix_statistics() -> None:
    # Reference: numpy mean/std of every prefix.
    y = np.random.default_rng(0).normal(3.0, 0.5, 50)
    mean, std = running_statistics(y)
    for m in (2, 7, 50):
        assert mean[m - 1] == pytest.approx(y[:m].mean(), rel=1e-13)
        assert std[m - 1] == pytest.approx(y[:m].std(ddof=1), rel=1e-10)
    assert np.isnan(std[0])


def test_settled_size() -> None:
    # The smallest n after which every value stays within tol of the final one.
    v = np.array([2.0, 0.5, 1.05, 0.98, 1.001, 1.0])
    assert settled_size(v, 0.06) == 3
    assert settled_size(v, 0.01) == 5
    assert settled_size(np.ones(4), 0.01) == 1


def test_convergence_study_uses_prefixes() -> None:
    # The convergence curve is the running statistics of one design (reference: running_statistics).
    cfg = MonteCarloConfig(speeds=(1.0,), n_samples=2, seed=5)
    res = convergence_study(cfg, n_max=24, tol=0.05)
    mean, _ = running_statistics(res.rmse)
    np.testing.assert_array_equal(res.mean, mean)
    assert 1 <= res.n_required <= 24
    assert res.n_required == max(res.n_mean, res.n_std)
    ds = res.to_xarray()
    assert ds.sizes["n"] == 24


def test_nominal_plant_has_only_floor_error() -> None:
    # Zero dispersion: every sample is the nominal robot, so the RMSE is the integrator's floor
    # (far below the micrometre errors the paper's uncertainties cause).
    um = UncertaintyModel((UncertainParameter("mp", dispersion=0.0),), base=RobotParameters.paper())
    res = monte_carlo(MonteCarloConfig(speeds=(1.0,), n_samples=3, uncertainty=um))
    assert np.all(res.dataset["rmse"].values < 1e-8)
