"""Studies that grow and stop (issue 18): nested designs, chunks reused by range, stopping rules.

References: a fresh study of the final size (grown studies must equal it to the bit), the exact indices of the
Ishigami and G functions (stewart_uq.testing, closed forms), and numpy statistics of simulated data.
"""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest
from scipy import stats

from stewart_uq import UncertaintyModel
from stewart_uq.growth import (
    check_extendable,
    grown_sobol,
    mc_halfwidths,
    parse_until,
    range_key,
    ranges_in,
    tile_ranges,
)
from stewart_uq.montecarlo import MonteCarloConfig, monte_carlo
from stewart_uq.runner import CheckpointError, chunk_ranges
from stewart_uq.sensitivity import SensitivityConfig, robot_sensitivity
from stewart_uq.sobol_indices import sobol_design
from stewart_uq.study import SpecError, load_study
from stewart_uq.testing import (
    ishigami,
    ishigami_distributions,
    ishigami_indices,
    sobol_g,
    sobol_g_distributions,
    sobol_g_indices,
)
from stewart_uq.uncertainty import sample_unit

THREE = UncertaintyModel.paper().subset(["phi_p", "mp", "cs"])


def assert_identical(a, b) -> None:  # type: ignore[no-untyped-def]
    """Every data variable and coordinate of two Datasets equal to the bit (NaN == NaN)."""
    assert sorted(a.data_vars) == sorted(b.data_vars)
    assert dict(a.sizes) == dict(b.sizes)
    for name in [*a.data_vars, *a.coords]:
        x, y = a[name].values, b[name].values
        assert x.dtype == y.dtype, name
        assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), f"{name} differs"


def _chunks(folder) -> set[str]:  # type: ignore[no-untyped-def]
    return {p.stem for p in (folder / "chunks").glob("*.nc")}


# ----------------------------------------------------------------------------- designs
@pytest.mark.parametrize("method", ["random", "sobol"])
def test_nested_designs_are_prefixes(method: str) -> None:
    # the property growth relies on: the first n points do not depend on the final size
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # Sobol' at a size that is not a power of 2
        small = sample_unit(4, 24, method=method, seed=5)
    big = sample_unit(4, 64, method=method, seed=5)
    assert np.array_equal(small, big[:24])
    d1 = sobol_design(4, 16, sampling=method, seed=5)
    d2 = sobol_design(4, 32, sampling=method, seed=5)
    assert np.array_equal(d1.A, d2.A[:16]) and np.array_equal(d1.B, d2.B[:16])


def test_lhs_is_not_nested_and_growth_is_refused() -> None:
    # the first 16 points of a 32-point Latin hypercube do not fill the 16 strata of each column
    big = sample_unit(2, 32, method="lhs", seed=5)
    strata = np.floor(big[:16] * 16).astype(int)
    assert any(len(set(strata[:, j])) < 16 for j in range(2))
    with pytest.raises(ValueError, match=r"'lhs' cannot grow.*'random', 'sobol'"):
        check_extendable("lhs", "sampling")
    with pytest.raises(ValueError, match=r"sampling \(with until\) = 'lhs' cannot grow"):
        MonteCarloConfig(sampling="lhs", until="mean(rmse)<1%")


def test_tile_ranges_reuses_existing_chunks() -> None:
    assert tile_ranges(10, 4) == chunk_ranges(10, 4)
    # a finished 8-sample study in chunks of 3, grown to 16: its chunks are kept, new ones end on the grid
    assert tile_ranges(16, 3, {(0, 3), (3, 6), (6, 8)}) == [(0, 3), (3, 6), (6, 8), (8, 9), (9, 12), (12, 15),
                                                           (15, 16)]
    # a new chunk stops at the start of an existing one; chunks beyond n are ignored
    assert tile_ranges(12, 5, {(3, 6), (10, 20)}) == [(0, 3), (3, 6), (6, 10), (10, 12)]
    keys = {range_key("mc-s001", 0, 65), range_key("mc-s000", 65, 130), "mc-s000-c00000", "mc-s000-r12-13"}
    assert ranges_in(keys, "mc-s000") == {(65, 130)}


# ----------------------------------------------------------------------------- grown = fresh
def test_monte_carlo_grows_bit_for_bit(tmp_path) -> None:  # type: ignore[no-untyped-def]
    cfg = MonteCarloConfig(speeds=(0.5, 1.0), n_samples=8, chunk_size=3, n_paths=3, keep_series=True, seed=3,
                           sampling="sobol", uncertainty=THREE)
    first = monte_carlo(cfg, out=tmp_path).dataset
    assert first.attrs["chunks_computed"] == 6  # 2 speeds x [0,3) [3,6) [6,8)
    grown = monte_carlo(cfg.replace(n_samples=16, chunk_size=5), out=tmp_path, executor="threads").dataset
    assert grown.attrs["chunks_resumed"] == 6
    # only samples 8..15 are simulated: [8,10) [10,15) [15,16) per speed
    assert grown.attrs["chunks_computed"] == 6
    assert {k for k in _chunks(tmp_path) if k.startswith("mc-s000")} == {
        range_key("mc-s000", a, b) for a, b in [(0, 3), (3, 6), (6, 8), (8, 10), (10, 15), (15, 16)]}
    fresh = monte_carlo(cfg.replace(n_samples=16)).dataset
    assert_identical(grown, fresh)
    # the prefix of the grown study is the small study
    np.testing.assert_array_equal(grown["rmse"].values[:, :8], first["rmse"].values)


def test_lhs_growth_on_a_folder_names_the_reason(tmp_path) -> None:  # type: ignore[no-untyped-def]
    cfg = MonteCarloConfig(speeds=(1.0,), n_samples=4, chunk_size=4, n_paths=0, seed=3, uncertainty=THREE)
    monte_carlo(cfg, out=tmp_path)
    with pytest.raises(CheckpointError, match=r"n_samples = 4 \(this one: 8\); sampling = 'lhs' cannot grow"):
        monte_carlo(cfg.replace(n_samples=8), out=tmp_path)


@pytest.fixture(scope="module")
def sens_grown(tmp_path_factory):  # type: ignore[no-untyped-def]
    folder = tmp_path_factory.mktemp("sens")
    cfg = SensitivityConfig(n=8, uncertainty=THREE, sampling="sobol", chunk_size=12, seed=2, bootstrap=50,
                            series=True, series_stride=20, scheme="first-and-total")
    small = robot_sensitivity(cfg, out=folder)
    grown = robot_sensitivity(cfg.replace(n=16), out=folder)
    fresh = robot_sensitivity(cfg.replace(n=16))
    return small, grown, fresh


def test_sensitivity_grows_bit_for_bit(sens_grown) -> None:  # type: ignore[no-untyped-def]
    small, grown, fresh = sens_grown
    # rows per chunk: 12 // (k + 2) = 2 -> 4 chunks of 2 pick-freeze rows, then 4 new ones
    assert (small.attrs["chunks_computed"], grown.attrs["chunks_resumed"], grown.attrs["chunks_computed"]) == (4, 4, 4)
    assert_identical(grown.to_xarray(), fresh.to_xarray())
    np.testing.assert_array_equal(grown.indices.total, fresh.indices.total)


def test_along_indices_equal_the_scalar_estimator(sens_grown) -> None:  # type: ignore[no-untyped-def]
    # reference: stewart_uq.sobol_indices.analyze on the series of one leg at one time (no bootstrap)
    from stewart_uq.along import pointwise_indices
    from stewart_uq.sobol_indices import analyze

    _, _, res = sens_grown
    ds = res.to_xarray()
    assert ds["along_force_total"].dims == ("series_time", "leg", "parameter")
    assert ds["along_error_norm_first"].dims == ("series_time", "parameter")
    a = res.along
    # the vectorised estimator of the series is the scalar one, column by column
    direct = pointwise_indices(res.design, np.column_stack([res.outputs["rmse"]]))
    scalar = analyze(res.design, res.outputs["rmse"], bootstrap=0, seed=0)
    np.testing.assert_allclose(direct["total"][0], scalar.total, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(direct["first"][0], scalar.first, rtol=1e-12, atol=1e-14)
    assert np.all(np.isfinite(a.total["force"][1:]))
    assert a.time.size == ds.sizes["series_time"] and a.stride == 20
    fig = res.plot_along("force", leg=2)
    assert len(fig.axes) == 2 and "force of leg 2" in fig.axes[0].figure.get_suptitle()


# ----------------------------------------------------------------------------- rules
def test_parse_until_grammar() -> None:
    r = parse_until("ci<0.02")
    assert (r.kind, r.targets[0].quantity, r.targets[0].index, r.targets[0].limit) == ("sobol", "ci", "total", 0.02)
    r = parse_until("mean(rmse) < 1%, std(rmse)<5 % and p(rmse>2e-4)<0.01")
    assert [(t.quantity, t.output, t.limit, t.relative, t.threshold) for t in r.targets] == [
        ("mean", "rmse", 0.01, True, None), ("std", "rmse", 0.05, True, None), ("p", "rmse", 0.01, False, 2e-4)]
    assert parse_until("ci(first)<0.05, ci<0.02").targets[0].index == "first"


@pytest.mark.parametrize("text, message", [
    ("ci<", "clause 'ci<' does not parse; expected e.g. 'ci<0.02'"),
    ("ci<5%", "the half-width of a Sobol index is absolute"),
    ("ci<0", r"the limit is outside the allowed range \(0, inf\)"),
    ("mean(rmse)<150%", r"outside the allowed range \(0, 100\) %"),
    ("mean(rsme)<1%", "output 'rsme' is not one of .* Did you mean 'rmse'"),
    ("mean<1%", "names no output"),
    ("ci<0.1, mean(rmse)<1%", "mixes Sobol clauses"),
    ("ci<0.1, ci(first)<x", "clause 'ci\\(first\\)<x' does not parse"),
    ("ci(second)<0.1", r"ci\(second\) is not ci\(total\) or ci\(first\)"),
])
def test_parse_until_errors_name_the_key(text: str, message: str) -> None:
    with pytest.raises(ValueError, match=re.escape(f"--until = {text!r}: ") + ".*" + message):
        parse_until(text, where="--until")


def test_rules_in_the_specification() -> None:
    study = load_study(None, {"sensitivity.until": "ci<0.05", "sensitivity.sampling": "sobol",
                              "sensitivity.max_samples": 1024})
    cfg = SensitivityConfig.from_study(study)
    assert (cfg.until, cfg.max_samples) == ("ci<0.05", 1024)
    with pytest.raises(SpecError, match=r"--until 'ci<5%' the half-width of a Sobol index is absolute"):
        load_study(None, {"sensitivity.until": "ci<5%", "sensitivity.sampling": "sobol"},
                   {"sensitivity.until": "--until"})
    with pytest.raises(SpecError, match=r"\[montecarlo\] until = 'mean\(rmse\)<1%' needs a design that grows"):
        load_study(None, {"montecarlo.until": "mean(rmse)<1%"})
    with pytest.raises(SpecError, match=r"\[montecarlo\] until = 'ci<0.1' .*Monte Carlo study stops on mean/std/p"):
        load_study(None, {"montecarlo.until": "ci<0.1", "montecarlo.sampling": "random"})
    with pytest.raises(SpecError, match=r"\[sensitivity\] max_samples = 100 is below samples = 195"):
        load_study(None, {"sensitivity.max_samples": 100})
    with pytest.raises(SpecError, match=r"bounds first-order indices, which need scheme = 'first-and-total'"):
        load_study(None, {"sensitivity.until": "ci(first)<0.1", "sensitivity.sampling": "sobol"})


def test_monte_carlo_intervals_cover_at_the_stated_level() -> None:
    # 400 normal samples of size 50, mean 1, sd 2: the 95 % intervals of the mean, std and of p(y > 2)
    # must hold the truth (1, 2, 1 - Phi(0.5) = 0.3085) in about 95 % of the repetitions (binomial sd 1.1 %).
    rng = np.random.default_rng(11)
    truth = {"mean": 1.0, "std": 2.0, "p": float(stats.norm.sf(0.5))}
    rules = {q: parse_until(text).targets[0] for q, text in
             [("mean", "mean(rmse)<1"), ("std", "std(rmse)<1"), ("p", "p(rmse>2)<1")]}
    hits = {q: 0 for q in truth}
    for _ in range(400):
        y = rng.normal(1.0, 2.0, 50)
        for q, t in rules.items():
            est, hw = mc_halfwidths(y, t, 0.95)
            hits[q] += abs(est - truth[q]) <= hw
    for q in truth:
        assert 0.91 <= hits[q] / 400 <= 0.99, (q, hits[q])
    # normal output: the std half-width is close to z s / sqrt(2 (n - 1)) (delta method, kurtosis 3)
    y = rng.normal(0.0, 1.0, 20000)
    est, hw = mc_halfwidths(y, rules["std"], 0.95)
    assert hw == pytest.approx(1.959964 * est / np.sqrt(2 * 19999), rel=0.03)


def test_monte_carlo_study_stops_on_a_rule(tmp_path) -> None:  # type: ignore[no-untyped-def]
    cfg = MonteCarloConfig(speeds=(1.0,), n_samples=4, chunk_size=4, n_paths=0, seed=3, uncertainty=THREE,
                           sampling="random", until="mean(rmse)<20%", max_samples=32)
    res = monte_carlo(cfg, out=tmp_path)
    ds = res.dataset
    n = ds.sizes["sample"]
    assert ds.attrs["until_met"] == 1 and ds.attrs["until_samples"] == n <= 32
    y = ds["rmse"].values[0]
    half = 1.959964 * y.std(ddof=1) / np.sqrt(n)  # the rule's definition, by hand
    assert half / y.mean() < 0.2
    if n > 4:  # the stage before did not meet it
        y0 = y[: n // 2]
        assert 1.959964 * y0.std(ddof=1) / np.sqrt(n // 2) / y0.mean() >= 0.2
    assert_identical(ds, monte_carlo(cfg.replace(n_samples=n, until=None, max_samples=None)).dataset)
    assert "stopping rule 'mean(rmse)<20%'" in res.summary()


def _coverage(model, dists, first, total, target, seeds, sampling):  # type: ignore[no-untyped-def]
    hw_hits, target_hits, met = [], [], []
    for seed in range(seeds):
        res, stages = grown_sobol(model, dists, f"ci<{target}", n_start=64, max_samples=2**14, seed=seed,
                                  sampling=sampling, bootstrap=200, scheme="first-and-total")
        err = np.abs(res.total - total)
        hw_hits.append(err <= res.total_conf)
        target_hits.append(err <= target)
        met.append(stages[-1].met)
        # every stage but the last missed the target; only new rows were evaluated
        assert all(not s.met for s in stages[:-1])
    return np.mean(hw_hits), np.mean(target_hits), np.mean(met)


def test_stopping_rule_on_ishigami_meets_the_target_at_the_stated_confidence() -> None:
    # exact total indices: Ishigami and Homma (1990), stewart_uq.testing.ishigami_indices.  Each stopped
    # estimate must be within its achieved 95 % half-width of the truth about 95 % of the time (90 estimates:
    # binomial sd 2.3 % without the correlation of the 3 indices of a seed; optional stopping lowers it a
    # little: 0.958 over 200 seeds at target 0.05, docs/validation.md), hence within the target at least as often.
    first, total = ishigami_indices()
    cov_hw, cov_target, met = _coverage(ishigami, ishigami_distributions(), first, total, 0.1, 30, "random")
    assert met == 1.0
    assert cov_hw >= 0.85 and cov_target >= 0.9


def test_stopping_rule_on_the_g_function() -> None:
    # exact indices of the G function (Saltelli and Sobol' 1995), stewart_uq.testing.sobol_g_indices
    a = np.array([0.0, 1.0, 4.5, 9.0, 99.0])
    first, total = sobol_g_indices(a)
    cov_hw, cov_target, met = _coverage(lambda x: sobol_g(x, a), sobol_g_distributions(5), first, total, 0.1, 16,
                                        "random")
    assert met == 1.0
    assert cov_hw >= 0.85 and cov_target >= 0.9


def test_a_ci_rule_also_bounds_the_group_indices() -> None:
    # the achieved measure is the largest half-width over the individual and the group indices
    from stewart_uq.growth import sobol_achieved
    from stewart_uq.sobol_indices import sobol

    r = sobol(ishigami, ishigami_distributions(), 256, seed=1, groups={"a": ["x1", "x2"]}, bootstrap=50)
    achieved, ok = sobol_achieved(r, parse_until("ci<1"))
    assert achieved["ci<1"] == max(float(r.total_conf.max()), r.groups["a"]["total_conf"]) and ok


def test_grown_sobol_equals_a_fresh_design_of_the_final_size() -> None:
    from stewart_uq.sobol_indices import sobol

    res, stages = grown_sobol(ishigami, ishigami_distributions(), "ci<0.2", n_start=32, max_samples=1024, seed=4,
                              bootstrap=100)
    fresh = sobol(ishigami, ishigami_distributions(), stages[-1].n, sampling="sobol", seed=4, bootstrap=100)
    np.testing.assert_array_equal(res.total, fresh.total)
    np.testing.assert_array_equal(res.total_conf, fresh.total_conf)
    assert [s.n for s in stages] == [32 * 2**i for i in range(len(stages))]


def test_along_indices_of_a_time_dependent_linear_model() -> None:
    # Y(t) = cos(2 pi t) X1 + sin(2 pi t) X2 + 0 X3, X1 ~ N(0, 1), X2 ~ N(0, 4): exact
    # S_1(t) = a^2 / (a^2 + 4 b^2), S_2 = 1 - S_1, S_3 = 0, first = total (additive model);
    # stewart_uq.testing.linear_time_indices.  Tolerance: the Monte Carlo error at n = 2^12 Sobol' rows,
    # measured 1.2e-3 (first) and 4e-4 (total) at most over 41 times; 5e-3 leaves a margin.
    from stewart_uq.along import pointwise_indices
    from stewart_uq.testing import linear_time_distributions, linear_time_indices, linear_time_model

    t = np.linspace(0.0, 1.0, 41)
    d = sobol_design(3, 4096, scheme="first-and-total", sampling="sobol", seed=1)
    y = linear_time_model(d.physical(linear_time_distributions()), t)
    r = pointwise_indices(d, y)
    exact = linear_time_indices(t)
    np.testing.assert_allclose(r["first"], exact, atol=5e-3)
    np.testing.assert_allclose(r["total"], exact, atol=5e-3)
    assert np.all(r["total"][:, 2] == 0.0)  # the dummy input never changes the output: exactly 0
    # the index follows the time dependence: X1 dominates at t = 0 and 0.5, X2 at t = 0.25 and 0.75
    assert r["first"][0, 0] > 0.99 and r["first"][10, 1] > 0.99
    # a constant output gives NaN indices, not a division by zero
    flat = pointwise_indices(d, np.ones((d.n_evaluations, 2)))
    assert np.all(np.isnan(flat["total"]))


# ----------------------------------------------------------------------------- command line and report
STUDY = """
[uncertainty.parameters]
phi_p = { dispersion = 0.01 }
mp = { dispersion = 0.1 }
cs = { dispersion = 0.2 }

[montecarlo]
speeds = [1.0]
samples = 4
sampling = "sobol"
chunk_size = 4
paths = 0

[sensitivity]
speed = 1.0
samples = 4
sampling = "sobol"
bootstrap = 50
chunk_size = 8
"""


def test_cli_grows_a_finished_study(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    import xarray as xr

    from stewart_uq.cli import main

    study = tmp_path / "study.toml"
    study.write_text(STUDY)
    # the 4-sample study of the file (through the library, to spare the figures), then 8 through the CLI
    small = monte_carlo(MonteCarloConfig.from_study(load_study(study)), out=tmp_path / "mc").dataset
    assert main(["montecarlo", "--config", str(study), "--out", str(tmp_path / "mc"), "--quiet", "--samples",
                 "8"]) == 0
    with xr.open_dataset(tmp_path / "mc" / "montecarlo.nc", engine="h5netcdf") as ds:
        grown = ds.load()
    assert (grown.attrs["chunks_resumed"], grown.attrs["chunks_computed"], grown.sizes["sample"]) == (1, 1, 8)
    np.testing.assert_array_equal(grown["rmse"].values[:, :4], small["rmse"].values)


def test_cli_stops_on_a_rule_and_keeps_the_series(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    import xarray as xr

    from stewart_uq.cli import main

    study = tmp_path / "study.toml"
    study.write_text(STUDY)
    # a rule with a budget: stops at 8 or 16 base samples, the summary reports the stages
    sens = ["sensitivity", "--config", str(study), "--out", str(tmp_path / "s"), "--quiet", "--until", "ci<0.5",
            "--max-samples", "16", "--series", "--series-stride", "50"]
    assert main(sens) == 0
    out = capsys.readouterr().out
    assert "stopping rule 'ci<0.5'" in out and "along the motion" in out
    with xr.open_dataset(tmp_path / "s" / "sensitivity_circle.nc", engine="h5netcdf") as ds:
        assert ds.attrs["until"] == "ci<0.5" and "along_error_norm_total" in ds
        assert float(ds["total_conf"].max()) < 0.5 or ds.attrs["until_samples"] == 16
    assert (tmp_path / "s" / "sobol_along_circle.png").stat().st_size > 0
    # a Latin hypercube cannot stop on a rule: the flag is named
    assert main(["sensitivity", "--out", str(tmp_path / "x"), "--until", "ci<0.1", "--quiet"]) == 2
    assert "--until 'ci<0.1' needs a design that grows" in capsys.readouterr().err


def test_report_has_a_section_for_the_rule_and_the_trajectory_indices(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from stewart_uq.workflow import run_all

    study = tmp_path / "study.toml"
    study.write_text(STUDY.replace('chunk_size = 8\n', 'chunk_size = 8\nuntil = "ci<0.6"\nmax_samples = 8\n'
                                   'series = true\nseries_stride = 50\n')
                     .replace('paths = 0\n', 'paths = 0\nuntil = "mean(rmse)<50%"\nmax_samples = 8\n'))
    res = run_all(load_study(study), tmp_path / "run")
    md = res.report.read_text()
    assert "### Stopping rule of the Monte Carlo study" in md and "`mean(rmse)<50%`" in md
    assert "### Stopping rule of the Sobol study" in md and "| n | runs | `ci<0.6` | met |" in md
    assert "### Indices along the trajectory" in md and "sobol_along_circle.png" in md
    assert (tmp_path / "run" / "sobol_along_circle.png").exists()


def test_existing_settings_keep_their_checkpoint_hash() -> None:
    # Latin-hypercube studies without the new options hash exactly the keys they hashed before this change
    # (the keys of MonteCarloConfig.to_dict and SensitivityConfig.runs_dict at commit 093211f), so their
    # checkpoint folders still resume; the analysis-only options are never hashed.
    mc = MonteCarloConfig()
    assert list(mc.to_dict()) == ["trajectory", "controller", "speeds", "n_samples", "seed", "uncertainty",
                                  "sampling", "simulation", "series_speed", "keep_series", "n_paths", "chunk_size"]
    assert mc.replace(until=None, confidence=0.9).to_dict() == mc.to_dict()
    sc = SensitivityConfig()
    assert list(sc.runs_dict()) == ["trajectory", "speed", "n", "scheme", "sampling", "seed", "uncertainty",
                                    "simulation", "controller", "chunk_size"]
    nested = sc.replace(sampling="sobol")
    assert "n" not in nested.runs_dict() and nested.runs_dict() == nested.replace(n=1024, chunk_size=7).runs_dict()
    assert nested.replace(until="ci<0.1", max_samples=4096).runs_dict() == nested.runs_dict()
    assert nested.replace(series=True).runs_dict()["series_stride"] == 10


def test_series_with_a_latin_hypercube_and_the_run_flags() -> None:
    from stewart_uq.cli.commands import build_parser, overrides_from

    res = robot_sensitivity(SensitivityConfig(n=4, uncertainty=THREE, chunk_size=7, seed=2, bootstrap=20,
                                              series=True, series_stride=40))
    assert res.along is not None and res.along.first is None  # scheme "total": total effects only
    assert res.along.total["error"].shape == (res.along.time.size, 6, 3)
    with pytest.raises(ValueError, match="index = 'first' needs a 'first-and-total' design"):
        res.along.indices("error_norm", "first")
    with pytest.raises(ValueError, match=r"leg = 7 is outside the allowed range \[1, 6\]"):
        res.along.indices("force", "total", 7)
    args = build_parser().parse_args(["run", "s.toml", "--montecarlo-until", "mean(rmse)<1%", "--sensitivity-until",
                                      "ci<0.05", "--series"])
    over, origins = overrides_from(args)
    assert over == {"montecarlo.until": "mean(rmse)<1%", "sensitivity.until": "ci<0.05", "sensitivity.series": True}
    assert origins["sensitivity.until"] == "--sensitivity-until"


def test_sensitivity_with_groups_grows_bit_for_bit(tmp_path) -> None:  # type: ignore[no-untyped-def]
    # the group blocks are part of every pick-freeze row: a grown study with groups equals a fresh one
    cfg = SensitivityConfig(n=4, uncertainty=THREE, sampling="random", chunk_size=10, seed=5, bootstrap=20,
                            groups=(("geometry_and_mass", ("phi_p", "mp")),))
    robot_sensitivity(cfg, out=tmp_path)
    grown = robot_sensitivity(cfg.replace(n=8), out=tmp_path)
    fresh = robot_sensitivity(cfg.replace(n=8))
    assert grown.attrs["chunks_resumed"] == 2 and grown.attrs["chunks_computed"] == 2  # 2 rows of 5 runs a chunk
    assert_identical(grown.to_xarray(), fresh.to_xarray())
