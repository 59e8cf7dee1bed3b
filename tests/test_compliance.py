"""Specification compliance: P(output > threshold) with binomial intervals (issue 13).

References
----------
* Wilson (1927) and Clopper-Pearson (1934) intervals; the independent reference is SciPy's
  ``scipy.stats.binomtest(k, n).proportion_ci(confidence_level, method="wilson" | "exact")``.
* docs/conventions.md "Joint errors": with encoder offsets dq_i only (perfect model otherwise) the true joint error
  is e_i = +dq_i plus the tracking error of a perfect model (< 0.1 um here, measured 2e-8 to 6e-8 m), so the peak
  joint error is max_i |dq_i| and, for dq_i ~ N(0, s^2) independent, P(peak_error > t) = 1 - (2 Phi(t/s) - 1)^6.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from stewart_uq.compliance import binomial_interval, compliance, exceedance, exceedance_curve
from stewart_uq.montecarlo import MonteCarloConfig, monte_carlo
from stewart_uq.plots import plot_compliance, plot_exceedance_curve
from stewart_uq.study import TrajectorySpec
from stewart_uq.uncertainty import UncertaintyModel


@pytest.mark.parametrize(("k", "n"), [(0, 20), (3, 20), (17, 20), (20, 20), (1, 512), (250, 512)])
@pytest.mark.parametrize("method", ["wilson", "clopper-pearson"])
def test_binomial_intervals_equal_scipy(k, n, method):
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=0.9, method="wilson" if method == "wilson" else "exact")
    low, high = binomial_interval(k, n, 0.9, method)
    assert float(low) == pytest.approx(ci.low, abs=1e-12)
    assert float(high) == pytest.approx(ci.high, abs=1e-12)


def test_exceedance_counts_and_failed_samples():
    v = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, math.nan])
    e = exceedance(v, 7.5)  # 8, 9 and the failed sample exceed
    assert (e.n_exceed, e.n, e.n_failed, e.probability) == (3, 10, 1, 0.3)
    d = exceedance(v, 7.5, failed="drop")
    assert (d.n_exceed, d.n, d.probability) == (2, 9, 2 / 9)
    assert exceedance(v, 9.0).n_exceed == 1  # strictly greater
    assert e.low < 0.3 < e.high and e.compliance == 0.7
    with pytest.raises(ValueError, match="failed = 'ignore' is not one of"):
        exceedance(v, 1.0, failed="ignore")  # type: ignore[arg-type]
    curve = exceedance_curve(v, [0.0, 5.0, 10.0])
    np.testing.assert_array_equal(curve["n_exceed"], [10, 5, 1])
    ds = e.to_xarray()  # the same numbers as the fields
    assert (float(ds["probability"]), float(ds["low"]), float(ds["high"]), int(ds["n_exceed"])) == \
        (e.probability, e.low, e.high, e.n_exceed)
    assert (float(ds["threshold"]), ds.attrs["n"], ds.attrs["n_failed"], ds.attrs["method"]) == (7.5, 10, 1, "wilson")


@pytest.fixture(scope="module")
def encoder_study():
    um = UncertaintyModel.from_dict({"parameters": {"dq*": {"std": 1e-5}}})
    cfg = MonteCarloConfig(trajectory=TrajectorySpec(kind="circle", settle=0.05), speeds=(0.2, 1.0), n_samples=64,
                           uncertainty=um, n_paths=0, seed=13)
    return monte_carlo(cfg)


def test_compliance_of_encoder_offsets_matches_the_analytic_probability(encoder_study):
    s, thresholds = 1e-5, np.array([1.0e-5, 1.5e-5, 2.5e-5])
    table = compliance(encoder_study, "peak_error", thresholds, confidence=0.99)
    exact = 1.0 - (2.0 * stats.norm.cdf(thresholds / s) - 1.0) ** 6  # 0.899, 0.557, 0.072
    assert table["probability"].shape == (2, 3)
    for i in range(2):
        lo, hi = np.asarray(table["low"][i]), np.asarray(table["high"][i])
        assert np.all(lo <= exact) and np.all(exact <= hi), (lo, exact, hi)
    # the intervals are informative (so the check above can fail): half-width < 0.2 at n = 64
    assert float(np.max(table["high"] - table["low"])) < 0.4
    # the peak error is max |dq_i| within the tracking error of the perfect model (< 0.1 um)
    ds = encoder_study.dataset
    approx = np.max(np.abs(ds["values"].values), axis=1)
    assert float(np.max(np.abs(ds["peak_error"].values - approx))) < 1e-7
    with pytest.raises(ValueError, match="output = 'rms' is not in the study"):
        compliance(encoder_study, "rms", 1e-5)


def test_compliance_figures(encoder_study):
    from matplotlib.figure import Figure

    table = compliance(encoder_study, "peak_error", [1e-5, 2e-5])
    fig = plot_compliance(table)
    assert isinstance(fig, Figure) and "speed" in fig.axes[0].get_xlabel()
    assert "n = 64 robots" in fig.axes[0].get_title()
    curve = exceedance_curve(encoder_study.dataset["peak_error"].values[1])
    fig2 = plot_exceedance_curve(curve, output="peak_error", unit="m", threshold=1e-5)
    assert isinstance(fig2, Figure) and "[um]" in fig2.axes[0].get_xlabel()
