"""Tests of the general Sobol' sensitivity estimator :mod:`stewart_uq.sobol_indices`.

References used below:

* exact indices: closed forms of :mod:`stewart_uq.testing` (Ishigami: Homma & Saltelli 1996,
  Saltelli et al. 2008; G function: Saltelli & Sobol' 1995), themselves checked in
  ``tests/test_testing_functions.py``;
* SALib 1.6 (``SALib.analyze.sobol.analyze`` with ``calc_second_order=False``), an independent
  implementation of the same estimators (Saltelli et al. 2010 first order, Jansen 1999 total);
* direct re-implementations in this file (naive loops) for the bootstrap.
"""

from __future__ import annotations

import json
import math
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from stewart_uq.sobol_indices import (
    SAMPLINGS,
    SCHEMES,
    FailedEvaluationWarning,
    SobolConvergence,
    SobolDesign,
    SobolResult,
    UncertaintyLike,
    analyze,
    evaluate_design,
    index_convergence,
    sobol,
    sobol_design,
)
from stewart_uq.testing import (
    ishigami,
    ishigami_distributions,
    ishigami_indices,
    sobol_g,
    sobol_g_distributions,
    sobol_g_indices,
)

SALIB_PROBLEM = {"num_vars": 3, "names": ["x1", "x2", "x3"], "bounds": [[-math.pi, math.pi]] * 3}


def _ishigami_design(n=256, scheme="first-and-total", sampling="lhs", seed=0):
    design = sobol_design(3, n, scheme=scheme, sampling=sampling, seed=seed)
    return design, evaluate_design(ishigami, ishigami_distributions(), design)


class _Uniforms:
    """A minimal object satisfying the UncertaintyLike protocol (names + column-wise ppf)."""

    def __init__(self, names, lo, hi):
        self.names = tuple(names)
        self.lo = np.asarray(lo, dtype=float)
        self.hi = np.asarray(hi, dtype=float)

    def ppf(self, u):
        return self.lo + (self.hi - self.lo) * u


# ====================================================================== design
@pytest.mark.parametrize("scheme", SCHEMES)
def test_design_layout_blocks_and_sizes(scheme):
    # Checks the stacked evaluation matrix against the definition of Saltelli et al. (2010), sec. 3:
    # blocks [A; A_B^(1); ...; A_B^(k)] (+ [B]), A_B^(i) = A with column i taken from B.
    k, n = 4, 16
    d = sobol_design(k, n, scheme=scheme, seed=1)
    n_blocks = k + 1 if scheme == "total" else k + 2
    assert (d.n, d.k, d.n_blocks, d.n_evaluations) == (n, k, n_blocks, n * n_blocks)
    x = d.X
    assert x.shape == (n * n_blocks, k)
    np.testing.assert_array_equal(x[:n], d.A)
    for i in range(k):
        block = x[(i + 1) * n : (i + 2) * n]
        np.testing.assert_array_equal(block[:, i], d.B[:, i])
        np.testing.assert_array_equal(np.delete(block, i, axis=1), np.delete(d.A, i, axis=1))
    if scheme == "first-and-total":
        np.testing.assert_array_equal(x[(k + 1) * n :], d.B)
    assert not x.flags.writeable and not d.A.flags.writeable


def test_design_subset_and_evaluation_indices_are_consistent():
    # Checks that y[evaluation_indices(rows)] lines up with subset(rows).X (definition of the row
    # bookkeeping used by the NaN policy and by index_convergence).
    d = sobol_design(3, 10, scheme="first-and-total", seed=2)
    rows = np.array([7, 0, 3])
    np.testing.assert_array_equal(d.X[d.evaluation_indices(rows)], d.subset(rows).X)
    mask = np.zeros(10, dtype=bool)
    mask[[1, 4]] = True
    np.testing.assert_array_equal(d.X[d.evaluation_indices(mask)], d.subset(mask).X)
    np.testing.assert_array_equal(d.X[d.evaluation_indices(slice(0, 5))], d.subset(slice(0, 5)).X)


def test_lhs_design_is_stratified():
    # Checks the Latin hypercube property (McKay et al. 1979): every column of A and of B has exactly
    # one point in each of the n strata [j/n, (j+1)/n).
    n = 50
    d = sobol_design(3, n, sampling="lhs", seed=3)
    for m in (d.A, d.B):
        for col in m.T:
            np.testing.assert_array_equal(np.sort(np.floor(col * n)), np.arange(n))


@pytest.mark.parametrize("sampling", SAMPLINGS)
def test_design_values_strictly_inside_unit_cube_and_roughly_uniform(sampling):
    # Checks that every sampling gives values in the open unit cube with mean close to 1/2
    # (uniform distribution: mean 1/2, sd of the mean sqrt(1/12/n)).
    d = sobol_design(2, 1024, sampling=sampling, seed=4)
    for m in (d.A, d.B):
        assert np.all((m > 0) & (m < 1))
        np.testing.assert_allclose(m.mean(axis=0), 0.5, atol=5 * math.sqrt(1 / 12 / 1024))


def test_design_A_and_B_are_independent_halves():
    # Checks that A and B are not correlated (they are the two halves of one 2k-dimensional sample).
    d = sobol_design(2, 4096, sampling="random", seed=5)
    corr = np.corrcoef(np.column_stack([d.A, d.B]).T)
    off = corr[np.triu_indices(4, 1)]
    assert np.all(np.abs(off) < 5 / math.sqrt(4096))


@pytest.mark.parametrize("sampling", SAMPLINGS)
def test_design_reproducible_with_same_seed(sampling):
    # Checks reproducibility: the same int seed (or equally seeded Generators) gives the same design,
    # a different seed a different one.
    a = sobol_design(3, 64, sampling=sampling, seed=11)
    b = sobol_design(3, 64, sampling=sampling, seed=11)
    c = sobol_design(3, 64, sampling=sampling, seed=12)
    np.testing.assert_array_equal(a.X, b.X)
    assert not np.array_equal(a.X, c.X)
    g1 = sobol_design(3, 64, sampling=sampling, seed=np.random.default_rng(11))
    g2 = sobol_design(3, 64, sampling=sampling, seed=np.random.default_rng(11))
    np.testing.assert_array_equal(g1.X, g2.X)
    assert a.seed == 11 and g1.seed is None


def test_custom_design_rejects_zero_and_one():
    # Checks that unit-cube values 0 or 1 (which map to infinite quantiles of unbounded
    # distributions) are rejected with a clear error instead of being clipped silently.
    a = np.full((4, 2), 0.5)
    b = a.copy()
    b[2, 1] = 1.0
    with pytest.raises(
        ValueError, match=r"SobolDesign.B\[2, 1\] = 1.0 is outside the allowed range \(0, 1\)"
    ):
        SobolDesign(a, b)
    a0 = a.copy()
    a0[0, 0] = 0.0
    with pytest.raises(ValueError, match=r"SobolDesign.A\[0, 0\] = 0.0"):
        SobolDesign(a0, a)


# ====================================================================== errors
def test_errors_bad_scheme_and_sampling_name_allowed_values():
    # Checks that an unknown scheme / sampling string gives a ValueError listing the allowed values.
    with pytest.raises(
        ValueError, match=r"scheme = 'first' is not allowed; expected one of 'total', 'first-and-total'"
    ):
        sobol_design(3, 8, scheme="first", seed=0)
    with pytest.raises(ValueError, match=r"sampling = 'halton' .* 'lhs', 'random', 'sobol'"):
        sobol_design(3, 8, sampling="halton", seed=0)
    with pytest.raises(ValueError, match="'total', 'first-and-total'"):
        sobol(ishigami, ishigami_distributions(), 8, scheme="Total", seed=0)


def test_errors_sizes_and_seed():
    # Checks the clear errors for n < 2, k < 1, a missing (None) seed, a negative seed and a float seed.
    with pytest.raises(
        ValueError, match=r"n \(number of base samples\) = 1 is outside the allowed range \[2, inf\)"
    ):
        sobol_design(3, 1, seed=0)
    with pytest.raises(ValueError, match=r"n \(number of base samples\) = 1"):
        sobol(ishigami, ishigami_distributions(), 1, seed=0)
    with pytest.raises(ValueError, match=r"k \(number of parameters\) = 0"):
        sobol_design(0, 8, seed=0)
    with pytest.raises(TypeError, match="explicit seed is required"):
        sobol_design(3, 8, seed=None)
    with pytest.raises(TypeError, match="explicit seed is required"):
        sobol(ishigami, ishigami_distributions(), 8, seed=None)
    with pytest.raises(ValueError, match=r"seed = -1 is outside the allowed range \[0, inf\)"):
        sobol_design(3, 8, seed=-1)
    with pytest.raises(TypeError, match="seed must be an int"):
        sobol_design(3, 8, seed=1.5)


def test_errors_k_mismatch():
    # Checks the clear errors when the number of parameters disagrees between the design, the
    # uncertainty, the names and the protocol object.
    d, y = _ishigami_design(n=16)
    with pytest.raises(ValueError, match="names has 2 entries but there are k = 3 parameters"):
        analyze(d, y, names=["a", "b"], seed=0)
    with pytest.raises(ValueError, match=r"the uncertainty has 4 parameters .* k = 3 columns"):
        evaluate_design(lambda x: x[:, 0], sobol_g_distributions(4), d)
    with pytest.raises(ValueError, match="names has 2 entries but there are k = 3 parameters"):
        sobol(ishigami, ishigami_distributions(), 16, names=["a", "b"], seed=0)
    unc = _Uniforms(["p", "q", "r"], [0, 0, 0], [1, 1, 1])
    with pytest.raises(ValueError, match="differ from the names of the uncertainty model"):
        sobol(ishigami, unc, 16, names=["a", "b", "c"], seed=0)


def test_errors_outputs_and_options():
    # Checks the clear errors for outputs of wrong length or shape, out-of-range options, a model
    # returning the wrong shape, a constant output and unsupported uncertainty objects.
    d, y = _ishigami_design(n=16)
    with pytest.raises(ValueError, match=r"shape \(80,\) = n \(k \+ 2\)"):
        analyze(d, y[:-1], seed=0)
    with pytest.raises(ValueError, match=r"confidence = 1.5 is outside the allowed range \(0, 1\)"):
        analyze(d, y, confidence=1.5, seed=0)
    with pytest.raises(ValueError, match="bootstrap = 1 is not allowed"):
        analyze(d, y, bootstrap=1, seed=0)
    with pytest.raises(ValueError, match=r"bootstrap = -3 is outside the allowed range \[0, inf\)"):
        analyze(d, y, bootstrap=-3, seed=0)
    with pytest.raises(ValueError, match=r"expected shape \(80,\)"):
        evaluate_design(lambda x: x, ishigami_distributions(), d)
    with pytest.raises(ValueError, match="constant"):
        analyze(d, np.ones_like(y), seed=0)
    with pytest.raises(TypeError, match="has no ppf method"):
        sobol(ishigami, [stats.norm(), "x", stats.norm()], 8, seed=0)
    with pytest.raises(TypeError, match="uncertainty must be a sequence"):
        sobol(ishigami, stats.norm(), 8, seed=0)


def test_error_non_finite_quantile():
    # Checks that an inverse CDF returning a non-finite value is reported, naming the parameter.
    class Bad(_Uniforms):
        def ppf(self, u):
            x = super().ppf(u)
            x[3, 1] = np.inf
            return x

    d = sobol_design(2, 8, seed=0)
    with pytest.raises(ValueError, match="inverse CDF of parameter 'q' gave inf"):
        d.physical(Bad(["p", "q"], [0, 0], [1, 1]))


# ====================================================================== estimates vs exact
@pytest.mark.parametrize("sampling", ["lhs", "random"])
def test_ishigami_estimates_close_to_exact(sampling):
    # Checks the estimates at n = 2**14 against the exact Ishigami indices (Homma & Saltelli 1996):
    # within 3 bootstrap half-widths (the half-widths are ~0.01-0.02 here).
    first, total = ishigami_indices()
    res = sobol(
        ishigami,
        ishigami_distributions(),
        2**14,
        scheme="first-and-total",
        sampling=sampling,
        seed=2024,
        bootstrap=200,
    )
    assert res.names == ("x1", "x2", "x3")
    assert np.all(res.first_conf < 0.03) and np.all(res.total_conf < 0.03)
    assert np.all(np.abs(res.first - first) <= 3 * res.first_conf)
    assert np.all(np.abs(res.total - total) <= 3 * res.total_conf)


def test_sobol_g_total_scheme_close_to_exact():
    # Checks the total-only scheme on the G function with k = 6 (Saltelli et al. 2010 test case
    # a = (0, 0.5, 3, 9, 99, 99)) against the closed form, within 3 half-widths + 0.005.
    a = [0.0, 0.5, 3.0, 9.0, 99.0, 99.0]
    _, total = sobol_g_indices(a)
    res = sobol(
        lambda x: sobol_g(x, a), sobol_g_distributions(6), 4096, sampling="sobol", seed=7, bootstrap=200
    )
    assert res.first is None and res.first_conf is None and res.first_interval is None
    assert res.n_evaluations == 4096 * 7
    assert np.all(np.abs(res.total - total) <= 3 * res.total_conf + 0.005)


# ====================================================================== SALib equivalence
def _salib_ordered(design, y):
    """SALib's sample ordering without second order: per base row, [A, AB_1 .. AB_k, B]."""
    f_a, f_ab, f_b = design.split(y)
    return np.column_stack([f_a, f_ab, f_b]).ravel()


@pytest.mark.parametrize(("sampling", "shift"), [("lhs", 0.0), ("random", 100.0), ("sobol", -3.0)])
def test_indices_equal_salib_on_same_evaluations(sampling, shift):
    # Checks S1 and ST against SALib 1.6 SALib.analyze.sobol.analyze(calc_second_order=False), an
    # independent implementation (Saltelli 2010 first order, Jansen total, V = var([f(A), f(B)])),
    # on exactly the same evaluations reordered to SALib's layout; agreement to 1e-12.  The shifted
    # output checks that the centring matches SALib's normalisation.
    salib_sobol = pytest.importorskip("SALib.analyze.sobol")
    d, y = _ishigami_design(n=512, sampling=sampling, seed=9)
    y = y + shift
    ours = analyze(d, y, bootstrap=100, seed=0)
    theirs = salib_sobol.analyze(
        SALIB_PROBLEM, _salib_ordered(d, y), calc_second_order=False, num_resamples=100, seed=1
    )
    np.testing.assert_allclose(ours.first, theirs["S1"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(ours.total, theirs["ST"], rtol=0, atol=1e-12)
    # Different bootstrap draws: the half-widths agree only statistically (within 40 %).
    np.testing.assert_allclose(ours.first_conf, theirs["S1_conf"], rtol=0.4)
    np.testing.assert_allclose(ours.total_conf, theirs["ST_conf"], rtol=0.4)


def test_total_scheme_agrees_with_first_and_total_scheme():
    # Checks that the two schemes give the same total effects from the same A and A_B^(i): the Jansen
    # numerators are identical, so S_T(total) * var(f_A) == S_T(first-and-total) * var([f_A, f_B])
    # to rounding, and the indices themselves agree within the bootstrap half-widths.
    d_ft, y_ft = _ishigami_design(n=2048, seed=13)
    d_t = SobolDesign(d_ft.A, d_ft.B, scheme="total")
    y_t = y_ft[: d_t.n_evaluations]  # B is the last block, so the total design is a prefix
    np.testing.assert_array_equal(d_t.X, d_ft.X[: d_t.n_evaluations])
    r_ft = analyze(d_ft, y_ft, bootstrap=200, seed=1)
    r_t = analyze(d_t, y_t, bootstrap=200, seed=1)
    f_a, _, f_b = d_ft.split(y_ft)
    assert r_t.variance == pytest.approx(np.var(f_a), rel=1e-12)
    assert r_ft.variance == pytest.approx(np.var(np.concatenate([f_a, f_b])), rel=1e-12)
    np.testing.assert_allclose(r_t.total * r_t.variance, r_ft.total * r_ft.variance, rtol=1e-12)
    assert np.all(np.abs(r_t.total - r_ft.total) <= r_t.total_conf + r_ft.total_conf)


# ====================================================================== bootstrap
def test_bootstrap_equals_naive_resampling_loop():
    # Checks the vectorised (weight-matrix) bootstrap against a naive loop that resamples the rows
    # explicitly and recomputes the estimators as in SALib; same row indices (the documented
    # SeedSequence child (seed, spawn_key=(1,)) of the bootstrap), so agreement to rounding.
    d, y = _ishigami_design(n=64, seed=21)
    n_boot, seed, conf = 50, 5, 0.9
    res = analyze(d, y, bootstrap=n_boot, confidence=conf, seed=seed)
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(1,)))
    idx = rng.integers(0, d.n, size=(n_boot, d.n))
    f_a, f_ab, f_b = d.split(y)
    centre = np.mean(y)
    f_a, f_ab, f_b = f_a - centre, f_ab - centre, f_b - centre
    s1, st = np.empty((n_boot, 3)), np.empty((n_boot, 3))
    for b in range(n_boot):
        r = idx[b]
        v = np.var(np.concatenate([f_a[r], f_b[r]]))
        for i in range(3):
            s1[b, i] = np.mean(f_b[r] * (f_ab[r, i] - f_a[r])) / v
            st[b, i] = 0.5 * np.mean((f_a[r] - f_ab[r, i]) ** 2) / v
    z = stats.norm.ppf(0.5 + conf / 2)
    np.testing.assert_allclose(res.first_conf, z * s1.std(axis=0, ddof=1), rtol=1e-10)
    np.testing.assert_allclose(res.total_conf, z * st.std(axis=0, ddof=1), rtol=1e-10)
    np.testing.assert_allclose(res.total_interval, np.quantile(st, [0.05, 0.95], axis=0).T, rtol=1e-10)
    np.testing.assert_allclose(res.first_interval, np.quantile(s1, [0.05, 0.95], axis=0).T, rtol=1e-10)


def test_bootstrap_zero_gives_nan_intervals():
    # Checks that bootstrap=0 skips the confidence intervals (NaN) but keeps the estimates.
    d, y = _ishigami_design(n=64)
    res = analyze(d, y, bootstrap=0, seed=0)
    assert np.all(np.isfinite(res.total)) and np.all(np.isnan(res.total_conf))
    assert np.all(np.isnan(res.first_conf)) and np.all(np.isnan(res.total_interval))


@pytest.mark.slow
def test_bootstrap_coverage_on_ishigami():
    # Checks the frequentist coverage of the +-conf intervals (nominal 95 %) over 100 independent
    # repetitions at n = 512 with random sampling: for each of the 6 indices the number of intervals
    # containing the exact value (Homma & Saltelli 1996) must lie in the central 99.9 % range of a
    # Binomial(100, 0.95), and the pooled coverage must be within 0.90-0.99.
    first, total = ishigami_indices()
    reps = 100
    hits = np.zeros((reps, 6), dtype=bool)
    for rep in range(reps):
        r = sobol(
            ishigami,
            ishigami_distributions(),
            512,
            scheme="first-and-total",
            sampling="random",
            seed=1000 + rep,
            bootstrap=400,
        )
        hits[rep, :3] = np.abs(r.first - first) <= r.first_conf
        hits[rep, 3:] = np.abs(r.total - total) <= r.total_conf
    lo, hi = stats.binom.ppf(0.0005, reps, 0.95), stats.binom.isf(0.0005, reps, 0.95)
    counts = hits.sum(axis=0)
    assert np.all((counts >= lo) & (counts <= hi)), counts
    assert 0.90 <= hits.mean() <= 0.99


# ====================================================================== reproducibility
def test_sobol_reproducible_and_equal_to_split_workflow():
    # Checks that the same seed gives identical results, a different seed different ones, and that
    # sobol(seed=s) equals analyze(sobol_design(seed=s), evaluate_design(...), seed=s) (documented).
    kw = {"scheme": "first-and-total", "bootstrap": 100}
    r1 = sobol(ishigami, ishigami_distributions(), 128, seed=3, **kw)
    r2 = sobol(ishigami, ishigami_distributions(), 128, seed=3, **kw)
    r3 = sobol(ishigami, ishigami_distributions(), 128, seed=4, **kw)
    for name in ("first", "first_conf", "total", "total_conf", "total_interval"):
        np.testing.assert_array_equal(getattr(r1, name), getattr(r2, name))
    assert not np.array_equal(r1.total, r3.total)
    d = sobol_design(3, 128, scheme="first-and-total", seed=3)
    r4 = analyze(d, evaluate_design(ishigami, ishigami_distributions(), d), bootstrap=100, seed=3)
    np.testing.assert_array_equal(r1.total, r4.total)
    np.testing.assert_array_equal(r1.total_conf, r4.total_conf)
    assert r1.seed == 3


def test_sobol_reproducible_with_generator_seed():
    # Checks that two Generators in the same state give identical results and that the bootstrap of
    # analyze depends on its seed while the point estimates do not.
    r1 = sobol(ishigami, ishigami_distributions(), 64, seed=np.random.default_rng(8), bootstrap=50)
    r2 = sobol(ishigami, ishigami_distributions(), 64, seed=np.random.default_rng(8), bootstrap=50)
    np.testing.assert_array_equal(r1.total, r2.total)
    np.testing.assert_array_equal(r1.total_conf, r2.total_conf)
    assert r1.seed is None
    d, y = _ishigami_design(n=64)
    a, b = analyze(d, y, bootstrap=50, seed=1), analyze(d, y, bootstrap=50, seed=2)
    np.testing.assert_array_equal(a.total, b.total)
    assert not np.array_equal(a.total_conf, b.total_conf)


def test_no_global_random_state_used():
    # Checks that the module neither reads nor changes NumPy's legacy global random state.
    state = np.random.get_state()  # noqa: NPY002 (inspects the legacy state on purpose)
    sobol(ishigami, ishigami_distributions(), 32, sampling="random", seed=0, bootstrap=20)
    after = np.random.get_state()  # noqa: NPY002
    assert state[0] == after[0] and np.array_equal(state[1], after[1]) and state[2:] == after[2:]


@settings(max_examples=20, deadline=None)
@given(
    scale=st.floats(min_value=1e-3, max_value=1e3).flatmap(lambda s: st.sampled_from([s, -s])),
    shift=st.floats(min_value=-1e4, max_value=1e4),
)
def test_indices_invariant_under_affine_output_transform(scale, shift):
    # Checks the invariance of Sobol' indices under y -> scale * y + shift (definition: ratios of
    # variances); with the centring of the outputs this holds for the estimates too, to rounding.
    d, y = _ishigami_design(n=64, seed=17)
    r0 = analyze(d, y, bootstrap=0, seed=0)
    r1 = analyze(d, scale * y + shift, bootstrap=0, seed=0)
    np.testing.assert_allclose(r1.total, r0.total, atol=1e-9)
    np.testing.assert_allclose(r1.first, r0.first, atol=1e-9)


# ====================================================================== failed evaluations
def test_nan_policy_drops_whole_rows_and_matches_reduced_design():
    # Checks the NaN policy: NaNs in A, in an A_B^(i) and in B (two in the same row) drop exactly the
    # affected pick-freeze rows for every index; counts are reported, a warning is issued, and the
    # result (including the bootstrap) equals the analysis of the design with those rows removed.
    d, y = _ishigami_design(n=200, seed=31)
    y = y.copy()
    n = d.n
    y[5] = np.nan  # row 5 of A
    y[2 * n + 17] = np.nan  # row 17 of A_B^(2)
    y[4 * n + 17] = np.nan  # row 17 of B (same row, second failure)
    y[3 * n + 99] = np.inf  # row 99 of A_B^(3): inf also counts as a failed evaluation
    with pytest.warns(FailedEvaluationWarning, match="4 model evaluations were not finite.*3 of 200"):
        res = analyze(d, y, bootstrap=100, seed=4)
    assert (res.n_failed_evaluations, res.n_failed_rows, res.n_valid) == (4, 3, 197)
    assert (res.n, res.n_evaluations) == (200, 1000)
    keep = np.setdiff1d(np.arange(n), [5, 17, 99])
    ref = analyze(d.subset(keep), y[d.evaluation_indices(keep)], bootstrap=100, seed=4)
    for name in ("first", "first_conf", "total", "total_conf"):
        np.testing.assert_array_equal(getattr(res, name), getattr(ref, name))
    assert ref.n_failed_rows == 0


def test_nan_policy_through_sobol_and_too_few_rows():
    # Checks failures produced by the model itself (NaN for x3 > 3, i.e. |x3| near pi) are counted,
    # and that fewer than 2 valid rows raise a ValueError.
    def model(x):
        out = ishigami(x)
        out[x[:, 2] > 3.0] = np.nan
        return out

    with pytest.warns(FailedEvaluationWarning):
        res = sobol(model, ishigami_distributions(), 256, seed=2, bootstrap=20)
    assert res.n_failed_evaluations > 0 and res.n_failed_rows > 0
    assert res.n_failed_rows <= res.n_failed_evaluations
    d, y = _ishigami_design(n=8, scheme="total")
    y = y.copy()
    y[1:8] = np.nan  # rows 1..7 of A fail: one valid row left
    with pytest.raises(ValueError, match="only 1 of 8 pick-freeze rows"):
        analyze(d, y, seed=0)


# ====================================================================== evaluation
def test_batch_size_and_protocol_uncertainty():
    # Checks that batching the model calls does not change the outputs, that no call exceeds
    # batch_size rows, and that an UncertaintyLike object (names + ppf) is accepted with its names.
    calls = []

    def model(x):
        calls.append(len(x))
        return ishigami(x)

    unc = _Uniforms(["p", "q", "r"], [-math.pi] * 3, [math.pi] * 3)
    assert isinstance(unc, UncertaintyLike)
    d = sobol_design(3, 50, seed=1)
    y_all = evaluate_design(model, unc, d)
    assert calls == [200]
    calls.clear()
    y_batched = evaluate_design(model, unc, d, batch_size=64)
    assert calls == [64, 64, 64, 8]
    np.testing.assert_array_equal(y_all, y_batched)
    # Same physical values as the equivalent frozen distributions.
    np.testing.assert_allclose(d.physical(unc), d.physical(ishigami_distributions()), rtol=1e-14, atol=1e-14)
    res = sobol(ishigami, unc, 50, seed=1, bootstrap=10, batch_size=64)
    assert res.names == ("p", "q", "r")


# ====================================================================== convergence
def test_index_convergence_prefixes():
    # Checks index_convergence: default sizes 32, 64, ... plus n; the full-size entry equals analyze
    # on the whole design and every entry equals analyze on the corresponding prefix.
    d, y = _ishigami_design(n=300, seed=41)
    conv = index_convergence(d, y, bootstrap=50, seed=6)
    assert isinstance(conv, SobolConvergence)
    np.testing.assert_array_equal(conv.sizes, [32, 64, 128, 256, 300])
    full = analyze(d, y, bootstrap=50, seed=6)
    np.testing.assert_array_equal(conv.total[-1], full.total)
    np.testing.assert_array_equal(conv.first_conf[-1], full.first_conf)
    pre = analyze(d.subset(slice(0, 64)), y[d.evaluation_indices(slice(0, 64))], bootstrap=50, seed=6)
    np.testing.assert_array_equal(conv.first[1], pre.first)
    ds = conv.to_xarray()
    assert ds["total"].dims == ("n", "parameter") and list(ds["n"].values) == [32, 64, 128, 256, 300]
    conv2 = index_convergence(d, y, sizes=[300, 10, 10], bootstrap=0, seed=0)
    np.testing.assert_array_equal(conv2.sizes, [10, 300])
    with pytest.raises(ValueError, match=r"sizes \[301\] are outside the allowed range \[2, 300\]"):
        index_convergence(d, y, sizes=[301], seed=0)


def test_index_convergence_warns_once_for_failed_rows():
    # Checks that index_convergence reports failed rows once and records them per size.
    d, y = _ishigami_design(n=64, scheme="total", seed=42)
    y = y.copy()
    y[40] = np.nan
    with pytest.warns(FailedEvaluationWarning) as rec:
        conv = index_convergence(d, y, bootstrap=0, seed=0)
    assert len(rec) == 1
    np.testing.assert_array_equal(conv.n_failed_rows, [0, 1])
    assert conv.first is None


# ====================================================================== output formats
def test_result_conversions():
    # Checks to_dict (JSON-serialisable, round trip), to_xarray (dim "parameter") and to_dataframe.
    d, y = _ishigami_design(n=64)
    res = analyze(d, y, names=["a", "b", "c"], bootstrap=20, seed=0)
    dct = res.to_dict()
    json.dumps(dct)
    back = SobolResult.from_dict(dct)
    np.testing.assert_array_equal(back.total, res.total)
    assert back.names == res.names
    ds = res.to_xarray()
    assert ds["total"].dims == ("parameter",) and list(ds["parameter"].values) == ["a", "b", "c"]
    assert ds["first_interval"].dims == ("parameter", "bound")
    assert ds.attrs["scheme"] == "first-and-total" and ds.attrs["seed"] == 0
    pd = pytest.importorskip("pandas")
    df = res.to_dataframe()
    assert isinstance(df, pd.DataFrame)
    assert list(df.columns) == ["first", "first_conf", "total", "total_conf"]
    assert list(df.index) == ["a", "b", "c"]
    total_only = analyze(SobolDesign(d.A, d.B, scheme="total"), y[: 4 * 64], bootstrap=0, seed=0)
    assert "first" not in total_only.to_xarray() and total_only.to_dict()["first"] is None


def test_to_dataframe_without_pandas(monkeypatch):
    # Checks that to_dataframe raises an ImportError with a helpful message when pandas is missing
    # (pandas is not a dependency of stewart-uq).
    d, y = _ishigami_design(n=16)
    res = analyze(d, y, bootstrap=0, seed=0)
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(ImportError, match="requires pandas"):
        res.to_dataframe()


def test_plots_return_figure_and_never_show(monkeypatch):
    # Checks that the plots return a matplotlib Figure (new, or the one of a given axes) and never
    # call plt.show.
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure

    def no_show(*args, **kwargs):
        raise AssertionError("plt.show must not be called")

    monkeypatch.setattr(plt, "show", no_show)
    d, y = _ishigami_design(n=64)
    res = analyze(d, y, bootstrap=20, seed=0)
    fig = res.plot()
    assert isinstance(fig, Figure) and len(fig.axes[0].patches) == 6
    conv = index_convergence(d, y, bootstrap=0, seed=0)
    fig2, ax = plt.subplots()
    assert conv.plot(ax=ax) is fig2
    total_only = analyze(SobolDesign(d.A, d.B, scheme="total"), y[: 4 * 64], bootstrap=0, seed=0)
    assert isinstance(total_only.plot(), Figure)
    plt.close("all")
