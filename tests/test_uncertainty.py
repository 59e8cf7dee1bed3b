"""Tests of stewart_uq.uncertainty: eq. (8) parameters, Table 2, sampling, invalid samples.

References: paper (docs/paper.md) section 3 eq. (8) and Table 2; docs/conventions.md "Uncertainty and
sensitivity" and "Platform" (mp = 4.880 kg); McKay et al. (1979) for the Latin hypercube property.
"""

from __future__ import annotations

import math
import tomllib
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from stewart_uq.params import ParameterError, RobotParameters
from stewart_uq.uncertainty import (
    Samples,
    SupportsPPF,
    UncertainParameter,
    UncertaintyModel,
    sample,
    sample_unit,
)


def _strata_ok(u: np.ndarray) -> bool:
    """Each of the n equal strata [j/n, (j+1)/n) of every column holds exactly one point."""
    n = u.shape[0]
    cells = np.floor(u * n).astype(int)
    return all(np.array_equal(np.sort(cells[:, j]), np.arange(n)) for j in range(u.shape[1]))


# ------------------------------------------------------------------------------------------ LHS
def test_lhs_stratification():
    # Checks the defining LHS property (McKay et al. 1979): one point per stratum per column.
    u = sample_unit(9, 195, method="lhs", seed=2024)
    assert u.shape == (195, 9)
    assert _strata_ok(u)
    assert np.all((u > 0) & (u < 1))


def test_random_and_sobol_are_not_required_stratified_but_in_unit_cube():
    # Checks the other designs stay in the open unit cube; Sobol with n = 2**m draws without warning
    # (scipy.stats.qmc.Sobol.random_base2), other n warn (balance lost, scipy docs).
    for method in ("random", "sobol"):
        u = sample_unit(4, 64, method=method, seed=3)
        assert u.shape == (64, 4)
        assert np.all((u > 0) & (u < 1))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sample_unit(3, 128, method="sobol", seed=1)
    with pytest.warns(UserWarning, match="power of 2"):
        sample_unit(3, 100, method="sobol", seed=1)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(min_value=0, max_value=2**32 - 1),
    n=st.integers(min_value=1, max_value=300),
    k=st.integers(min_value=1, max_value=12),
)
def test_lhs_property(seed, n, k):
    # Property (McKay et al. 1979): for any seed and n, LHS values lie strictly in (0, 1) and are stratified.
    u = sample_unit(k, n, method="lhs", seed=seed)
    assert u.shape == (n, k)
    assert np.all((u > 0.0) & (u < 1.0))
    assert _strata_ok(u)


# ------------------------------------------------------------------------------------------ eq. (8)
def test_ppf_median_and_one_sigma():
    # Eq. (8) with xi ~ N(0, 1): u = 0.5 gives a0, u = Phi(1) gives a0 (1 + delta).
    p = UncertainParameter("rp", mean=0.24, dispersion=0.02)
    assert p.ppf(0.5) == pytest.approx(0.24, rel=1e-15)
    assert p.ppf(stats.norm.cdf(1.0)) == pytest.approx(0.24 * 1.02, rel=1e-12)
    assert p.ppf(stats.norm.cdf(-2.0)) == pytest.approx(0.24 * (1 - 0.04), rel=1e-12)
    # mean=None: the mean must come from the base (or be passed)
    q = UncertainParameter("rp", dispersion=0.02)
    with pytest.raises(ValueError, match="mean"):
        q.ppf(0.5)
    assert q.ppf(0.5, mean=0.3) == pytest.approx(0.3)
    with pytest.raises(ValueError, match=r"\(0, 1\)"):
        p.ppf([0.5, 1.0])


def test_large_sample_moments_normal():
    # Eq. (8): a ~ N(a0, (a0 delta)^2); sample mean/std within 5 standard errors (SE of the mean
    # sigma/sqrt(n), of the std ~ sigma/sqrt(2n)).
    n, a0, delta = 100_000, 0.29, 0.05
    model = UncertaintyModel((UncertainParameter("rb", mean=a0, dispersion=delta),))
    x = model.ppf(sample_unit(1, n, method="random", seed=11))[:, 0]
    sigma = a0 * delta
    assert abs(x.mean() - a0) < 5 * sigma / math.sqrt(n)
    assert abs(x.std(ddof=1) - sigma) < 5 * sigma / math.sqrt(2 * n)


def test_uniform_and_truncnormal_moments_and_support():
    # Uniform xi on [-sqrt3, sqrt3]: a ~ U[a0(1 - sqrt3 d), a0(1 + sqrt3 d)] (closed form, scipy.stats.uniform),
    # so delta is the coefficient of variation.  Truncnormal at c sigma: std a0 d truncnorm(-c, c).std().
    n, a0, d = 100_000, 0.1, 0.1
    u = sample_unit(1, n, method="random", seed=5)[:, 0]
    uni = UncertainParameter("cp", mean=a0, dispersion=d, distribution="uniform").ppf(u)
    ref = stats.uniform(loc=a0 * (1 - math.sqrt(3) * d), scale=2 * math.sqrt(3) * a0 * d)
    assert ref.std() == pytest.approx(a0 * d, rel=1e-12)
    assert abs(uni.mean() - ref.mean()) < 5 * ref.std() / math.sqrt(n)
    assert uni.std() == pytest.approx(ref.std(), rel=0.01)
    assert uni.min() >= ref.ppf(0.0) and uni.max() <= ref.ppf(1.0)

    for c in (3.0, 1.5):
        tn = UncertainParameter("cp", mean=a0, dispersion=d, distribution="truncnormal", truncation=c).ppf(u)
        sd = a0 * d * stats.truncnorm(-c, c).std()
        assert abs(tn.mean() - a0) < 5 * sd / math.sqrt(n)
        assert tn.std() == pytest.approx(sd, rel=0.01)
        assert tn.min() >= a0 * (1 - c * d) and tn.max() <= a0 * (1 + c * d)
    # the documented std factor for c = 3
    assert stats.truncnorm(-3, 3).std() == pytest.approx(0.9866, abs=1e-4)


# ------------------------------------------------------------------------------------------ Table 2
def test_table2_values():
    # Table 2 of the paper: rp, phi_p, rb, phi_b, s 0.1 %; mp 2 %; cu, cp, cs 10 %; all normal.
    m = UncertaintyModel.paper()
    assert m.names == ("rp", "phi_p", "rb", "phi_b", "s", "mp", "cu", "cp", "cs")
    assert m.k == 9
    expected = [0.001] * 5 + [0.02] + [0.1] * 3
    np.testing.assert_array_equal(m.dispersions, expected)
    assert all(p.distribution == "normal" for p in m.parameters)
    # means from Table 1 (angles in rad)
    np.testing.assert_allclose(
        m.means,
        [0.24, math.radians(110), 0.29, math.radians(32), 0.5, m.means[5], 0.1, 0.1, 0.2],
        rtol=1e-15,
    )
    assert isinstance(m, SupportsPPF)


def test_mp_nominal_is_platform_cylinder():
    # docs/conventions.md "Platform": mp = rho_p pi rp^2 hp = 4.880 kg with Table 1 values.
    m = UncertaintyModel.paper()
    mp = m.means[m.names.index("mp")]
    assert mp == pytest.approx(2697.0 * math.pi * 0.24**2 * 0.01, rel=1e-15)
    assert round(mp, 3) == 4.880
    # an explicit base.mp is used as the nominal instead
    assert UncertaintyModel.paper(RobotParameters(mp=6.0)).means[5] == 6.0


# ------------------------------------------------------------------------------------------ reproducibility
def test_reproducibility():
    # Explicit seeds: same seed -> same numbers; another seed differs; an int s and a fresh
    # default_rng(s) give the same design; seed=None is refused (no global random state).
    m = UncertaintyModel.paper()
    for method in ("lhs", "random", "sobol"):
        a = sample(m, 32, method=method, seed=7)
        b = sample(m, 32, method=method, seed=7)
        c = sample(m, 32, method=method, seed=8)
        g = sample(m, 32, method=method, seed=np.random.default_rng(7))
        np.testing.assert_array_equal(a.unit, b.unit)
        np.testing.assert_array_equal(a.values, b.values)
        np.testing.assert_array_equal(a.unit, g.unit)
        assert not np.array_equal(a.unit, c.unit)
    with pytest.raises(TypeError, match="seed"):
        sample_unit(3, 10, seed=None)
    with pytest.raises(TypeError, match="seed"):
        sample(m, 10, seed=None)
    with pytest.raises(TypeError):
        sample_unit(3, 10, seed=1.5)


def test_design_drawn_once_slices_equal_chunks():
    # Module notes: a design is drawn once; chunks are slices, so chunking never changes the numbers.
    s = sample(UncertaintyModel.paper(), 20, seed=3)
    chunk = s.params[5:10]
    np.testing.assert_array_equal(chunk.rp, s.values[5:10, 0])
    assert not s.unit.flags.writeable and not s.values.flags.writeable


# ------------------------------------------------------------------------------------------ validation
def test_unknown_name_suggests_closest():
    # Names must be RobotParameters fields; difflib suggests the closest one.
    with pytest.raises(ValueError, match="Did you mean 'phi_p'"):
        UncertainParameter("phip", dispersion=0.001)
    with pytest.raises(ValueError, match="Did you mean 'truncnormal'"):
        UncertainParameter("rp", dispersion=0.001, distribution="trunc_normal")
    with pytest.raises(ValueError, match="Did you mean 'lhs'"):
        sample_unit(2, 4, method="lsh", seed=0)
    with pytest.raises(KeyError, match="Did you mean 'rb'"):
        UncertaintyModel.paper().subset(["rbb"])


def test_negative_or_nonfinite_dispersion():
    # Dispersion is a fraction >= 0: the message names field, value and range.
    with pytest.raises(ValueError, match=r"rp\)\.dispersion = -0\.1 is outside the allowed range \[0, inf\)"):
        UncertainParameter("rp", dispersion=-0.1)
    with pytest.raises(ValueError, match="dispersion = nan"):
        UncertainParameter("rp", dispersion=float("nan"))
    with pytest.raises(TypeError, match="required"):
        UncertainParameter("rp")
    with pytest.raises(ParameterError, match="mean = -1"):
        UncertainParameter("rp", mean=-1.0, dispersion=0.1)
    with pytest.raises(ValueError, match="truncation"):
        UncertainParameter("rp", dispersion=0.1, distribution="truncnormal", truncation=0.0)
    assert UncertainParameter("rp", dispersion=0).ppf(0.9, mean=0.2) == 0.2  # zero dispersion: constant


def test_duplicate_names_and_batch_base_rejected():
    # A model lists each parameter once and is built around a single robot.
    p = UncertainParameter("rp", dispersion=0.001)
    with pytest.raises(ValueError, match="duplicate"):
        UncertaintyModel((p, p))
    with pytest.raises(ValueError, match="single robot"):
        UncertaintyModel((p,), RobotParameters(rp=np.array([0.2, 0.3])))


def test_invalid_sample_raise_and_flag():
    # Invalid robots are never clipped: "raise" names sample index, field and value; "flag" replaces the
    # row by the nominal values and returns valid=False for it.
    m = UncertaintyModel(
        (UncertainParameter("rp", dispersion=0.001), UncertainParameter("cu", dispersion=0.1))
    )
    values = np.array([[0.24, 0.1], [-0.1, 0.1], [0.25, 0.12], [0.26, -0.5]])
    with pytest.raises(
        ParameterError, match=r"sample 1 .*rp = -0\.1 is outside the allowed range \(0, inf\) m"
    ):
        m.to_parameters(values)
    params, valid = m.to_parameters(values, on_invalid="flag")
    np.testing.assert_array_equal(valid, [True, False, True, False])
    np.testing.assert_array_equal(params.rp, [0.24, 0.24, 0.25, 0.24])
    np.testing.assert_array_equal(params.cu, [0.1, 0.1, 0.12, 0.1])
    # a wide normal drawn through sample(): some rows invalid, flagged, params still valid robots
    wide = UncertaintyModel((UncertainParameter("rb", dispersion=1.0),))
    with pytest.raises(ParameterError, match=r"sample \d+ .*rb = -"):
        sample(wide, 200, seed=0)
    s = sample(wide, 200, seed=0, on_invalid="flag")
    assert 0 < (~s.valid).sum() < 200
    np.testing.assert_array_equal(s.values[~s.valid, 0] <= 0, True)  # drawn values kept as drawn
    np.testing.assert_array_equal(s.params.rb[~s.valid], 0.29)
    assert s.to_xarray().attrs["n_invalid"] == (~s.valid).sum()


def test_to_parameters_batch_fields_equal_columns():
    # to_parameters: base with the uncertain fields replaced by the columns; other fields stay as base.
    m = UncertaintyModel.paper()
    s = sample(m, 16, seed=42)
    p = s.params
    assert p.batch_size == 16
    for j, name in enumerate(m.names):
        np.testing.assert_array_equal(getattr(p, name), s.values[:, j])
    base = RobotParameters.paper()
    for name in set(base.field_names()) - set(m.names):
        assert getattr(p, name) == getattr(base, name)


def test_with_base_subset_scaled():
    # Derived models: means follow a new base (mean=None), subset keeps the given order, scaled multiplies delta.
    m = UncertaintyModel.paper()
    m2 = m.with_base(RobotParameters(rp=0.3))
    assert m2.means[0] == 0.3
    assert m2.means[5] == pytest.approx(2697.0 * math.pi * 0.3**2 * 0.01)
    sub = m.subset(["mp", "rp"])
    assert sub.names == ("mp", "rp")
    np.testing.assert_allclose(m.scaled(2.0).dispersions, 2.0 * m.dispersions)
    with pytest.raises(ValueError, match="factor"):
        m.scaled(-1.0)
    with pytest.raises(ValueError, match=r"shape \(N, 9\)"):
        m.ppf(np.full((4, 3), 0.5))


# ------------------------------------------------------------------------------------------ dict / TOML
def _to_toml(d: dict, prefix: str = "") -> str:
    """Minimal TOML writer for nested tables of floats/strings (test helper)."""
    scalars = {k: v for k, v in d.items() if not isinstance(v, dict)}
    tables = {k: v for k, v in d.items() if isinstance(v, dict)}
    lines = [f"[{prefix}]"] if prefix and scalars else []
    lines += [f"{k} = {v!r}" if isinstance(v, float) else f'{k} = "{v}"' for k, v in scalars.items()]
    for k, v in tables.items():
        lines.append(_to_toml(v, f"{prefix}.{k}" if prefix else k))
    return "\n".join(lines) + "\n"


def test_dict_and_toml_round_trip():
    # to_dict -> (TOML text -> tomllib) -> from_dict gives an equal model.
    m = UncertaintyModel(
        (
            UncertainParameter("rp", dispersion=0.001),
            UncertainParameter("mp", mean=5.5, dispersion=0.02, distribution="uniform"),
            UncertainParameter("cs", dispersion=0.1, distribution="truncnormal", truncation=2.5),
        ),
        RobotParameters(z0=0.45),
    )
    d = m.to_dict()
    assert UncertaintyModel.from_dict(d) == m
    assert UncertaintyModel.from_dict(tomllib.loads(_to_toml(d))) == m
    assert UncertaintyModel.from_dict(UncertaintyModel.paper().to_dict()) == UncertaintyModel.paper()
    # base is optional and partial
    assert UncertaintyModel.from_dict({"parameters": {"rp": {"dispersion": 0.001}}}).base == RobotParameters()


def test_from_dict_misspelt_keys():
    # A misspelt key is an error suggesting the right key (top level, parameter entry, base field, name).
    with pytest.raises(ValueError, match="Did you mean 'parameters'"):
        UncertaintyModel.from_dict({"parameter": {}})
    with pytest.raises(ValueError, match="Did you mean 'dispersion'"):
        UncertaintyModel.from_dict({"parameters": {"rp": {"dispersoin": 0.1}}})
    with pytest.raises(ValueError, match="Did you mean 'phi_b'"):
        UncertaintyModel.from_dict({"parameters": {"rp": {"dispersion": 0.1}}, "base": {"phib": 0.5}})
    with pytest.raises(ValueError, match="Did you mean 'cs'"):
        UncertaintyModel.from_dict({"parameters": {"css": {"dispersion": 0.1}}})


def test_samples_to_xarray():
    # Samples.to_xarray: Dataset with dims (sample, parameter), names as coordinate, method/seed attrs.
    s = sample(UncertaintyModel.paper(), 10, seed=1)
    assert isinstance(s, Samples) and len(s) == 10 and s.k == 9
    ds = s.to_xarray()
    assert ds["values"].dims == ("sample", "parameter")
    assert list(ds["parameter"].values) == list(s.names)
    np.testing.assert_array_equal(ds["unit"].values, s.unit)
    assert ds.attrs["method"] == "lhs" and ds.attrs["seed"] == 1
    np.testing.assert_allclose(ds["mean"].values, UncertaintyModel.paper().means)
