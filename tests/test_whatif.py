"""What-if by likelihood-ratio reweighting of stored Monte Carlo samples (issue 13).

References
----------
* Importance sampling with the stored law as proposal, self-normalised estimates and Kish's effective sample size
  (A. B. Owen (2013), "Monte Carlo theory, methods and examples", ch. 9).
* Exact values: for y = x1 + x2 with independent x_i ~ N(0, 1), scaling the spread of x1 by f gives
  y ~ N(0, 1 + f^2), P(y > t) = 1 - Phi(t / sqrt(1 + f^2)).
* For a normal law scaled by f the per-parameter second moment of the weights is 1 / (f^2 sqrt(2 / f^2 - 1))
  (integrate q^2 / p), so ESS -> n / prod_j of it.
* docs/conventions.md "Joint errors": with encoder offsets only, the true joint error is +dq_i, so the
  RMSE is ~ (1/6) sum_i |dq_i| and reweighting the encoder tolerance is checked against a rerun.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from stewart_uq.montecarlo import MonteCarloConfig, monte_carlo
from stewart_uq.study import TrajectorySpec
from stewart_uq.uncertainty import UncertainParameter, UncertaintyModel
from stewart_uq.whatif import (
    LowEffectiveSampleSize,
    effective_sample_size,
    scaled_model,
    tolerance_table,
    weights,
    what_if,
)

TOY = UncertaintyModel((UncertainParameter("dq1", std=1.0), UncertainParameter("dq2", std=1.0)))


def _toy(n, seed):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, 2))
    return x, x.sum(axis=1)


@pytest.mark.parametrize("f", [0.6, 0.8, 1.2])
def test_reweighting_matches_the_exact_changed_law(f):
    x, y = _toy(40000, 1)
    # 99 % intervals: 6 interval checks in this test (this seed's base sample is itself 2.3 sigma low at t = 1)
    r = what_if(TOY, x, y, {"dq1": f}, thresholds=[1.0, 2.0], confidence=0.99)
    sd = math.sqrt(1.0 + f * f)
    assert abs(r.mean) < 4 * r.mean_se
    assert r.std == pytest.approx(sd, rel=0.03)
    exact = 1.0 - stats.norm.cdf(np.array([1.0, 2.0]) / sd)
    assert np.all(r.low <= exact) and np.all(exact <= r.high), (r.low, exact, r.high)
    # ESS against the theory n / E[w^2], E[w^2] = 1 / (f^2 sqrt(2 / f^2 - 1))
    assert r.ess == pytest.approx(40000 * f * f * math.sqrt(2 / f**2 - 1), rel=0.05)
    # the unchanged law gives the plain sample statistics
    base = what_if(TOY, x, y, {}, thresholds=[1.0])
    assert base.mean == pytest.approx(np.mean(y), rel=1e-12) and base.ess == pytest.approx(40000)
    ds = r.to_xarray()  # the same numbers as the fields
    for name in ("probability", "low", "high", "base_probability"):
        np.testing.assert_array_equal(ds[name].values, getattr(r, name))
    np.testing.assert_array_equal(ds["threshold"].values, [1.0, 2.0])
    assert (ds.attrs["mean"], ds.attrs["ess"], ds.attrs["factor_dq1"]) == (r.mean, r.ess, f)


def test_uniform_tightening_weights_and_refusals():
    m = UncertaintyModel((UncertainParameter("b1_x", low=-1e-4, high=1e-4, distribution="uniform"),
                          UncertainParameter("dq1", std=1e-5)))
    x = np.array([[-0.9e-4, 0.0], [-0.2e-4, 0.0], [0.4e-4, 0.0], [0.6e-4, 0.0]])
    w = weights(m, x, {"b1_x": 0.5})  # new law U[-0.5e-4, 0.5e-4]: density ratio 2 inside, 0 outside
    np.testing.assert_allclose(w, [0.0, 2.0, 2.0, 0.0])
    assert effective_sample_size(w) == pytest.approx(2.0)
    with pytest.raises(LowEffectiveSampleSize, match=r"b1_x has a bounded law .* relaxing it by 1.5"):
        weights(m, x, {"b1_x": 1.5})
    with pytest.raises(LowEffectiveSampleSize, match=r"dq1 by 1.5 >= sqrt\(2\)"):
        weights(m, x, {"dq1": 1.5})
    with pytest.raises(ValueError, match="names p1_x, which is not among the uncertain parameters"):
        weights(m, x, {"p1_x": 0.5})
    # many tolerances halved at once: the ESS collapses (n / 1.51^42) and the estimate is refused
    big = UncertaintyModel.from_dict({"parameters": {"b*": {"std": 1e-4}, "p*": {"std": 1e-4}, "dq*": {"std": 1e-5}}})
    xs = big.ppf(np.random.default_rng(2).random((500, 42)))
    with pytest.raises(LowEffectiveSampleSize, match=r"effective sample size .* of 500 samples is below min_ess = 30"):
        what_if(big, xs, xs[:, 0], {"b*": 0.5, "p*": 0.5, "dq*": 0.5})
    assert scaled_model(big, {"dq*": 0.5})["dq3"].std == 5e-6


@pytest.fixture(scope="module")
def encoder_runs():
    um = UncertaintyModel.from_dict({"parameters": {"dq*": {"std": 1e-5}, "b1_z": {"std": 1e-4}}})
    traj = TrajectorySpec(kind="circle", settle=0.05)
    base = monte_carlo(MonteCarloConfig(trajectory=traj, speeds=(1.0,), n_samples=256, uncertainty=um, n_paths=0,
                                        seed=21))
    changed = scaled_model(um, {"dq*": 0.8})
    rerun = monte_carlo(MonteCarloConfig(trajectory=traj, speeds=(1.0,), n_samples=256, uncertainty=changed,
                                         n_paths=0, seed=22))
    return um, base.dataset, rerun.dataset


def test_reweighting_a_robot_study_matches_a_rerun(encoder_runs):
    um, base, rerun = encoder_runs
    y = base["rmse"].values[0]
    r = what_if(um, base["values"].values, y, {"dq*": 0.8}, thresholds=[1e-5])
    y_new = rerun["rmse"].values[0]
    se = math.sqrt(r.mean_se**2 + np.var(y_new) / y_new.size)
    assert abs(r.mean - np.mean(y_new)) < 3 * se, (r.mean, np.mean(y_new), se)
    assert r.std == pytest.approx(np.std(y_new), rel=0.25)
    # the tightened tolerance really lowers the spread (so the comparison above can fail): 0.8 x within noise
    assert r.mean < 0.9 * r.base_mean
    p_rerun = float(np.mean(rerun["peak_error"].values[0] > 1.5e-5))
    rp = what_if(um, base["values"].values, base["peak_error"].values[0], {"dq*": 0.8}, thresholds=[1.5e-5],
                 confidence=0.99)
    assert rp.low[0] - 0.05 <= p_rerun <= rp.high[0] + 0.05, (rp.low, p_rerun, rp.high)


def test_tolerance_table_ranks_the_encoders_first(encoder_runs):
    um, base, _ = encoder_runs
    table = tolerance_table(um, base["values"].values, base["peak_error"].values[0], 1.5e-5,
                            {"encoders": ["dq*"], "base joint 1 z": ["b1_z"]})
    assert list(table["candidate"].values) == ["encoders", "base joint 1 z"]
    # the peak joint error is max |dq_i|: tightening the encoders helps, the base joint does not
    assert int(table["rank_tighten"].sel(candidate="encoders")) == 1
    assert float(table["gain"].sel(candidate="encoders")) > 0.1
    assert abs(float(table["gain"].sel(candidate="base joint 1 z"))) < 0.05
    # and relaxing the base joint costs least
    assert int(table["rank_relax"].sel(candidate="base joint 1 z")) == 1


def test_log_pdf_equals_scipy():
    # the closed forms of whatif.log_pdf against scipy.stats (normal, uniform around a mean, bounded laws)
    from stewart_uq.whatif import log_pdf

    x = np.linspace(-2.97e-4, 2.93e-4, 14)  # no point on a support boundary
    cases = [
        (UncertainParameter("b1_x", std=1e-4), stats.norm(0.0, 1e-4)),
        (UncertainParameter("b1_x", std=1e-4, distribution="uniform"), stats.uniform(-math.sqrt(3) * 1e-4,
                                                                                      2 * math.sqrt(3) * 1e-4)),
        (UncertainParameter("b1_x", low=-1e-4, high=2e-4, distribution="uniform"), stats.uniform(-1e-4, 3e-4)),
        (UncertainParameter("b1_x", std=1e-4, distribution="truncnormal"), stats.truncnorm(-3, 3, 0.0, 1e-4)),
    ]
    for p, ref in cases:
        np.testing.assert_allclose(log_pdf(p, 0.0, x), ref.logpdf(x), rtol=1e-12, atol=1e-9)
