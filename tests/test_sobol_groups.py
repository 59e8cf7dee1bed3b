"""Group Sobol indices (issue 13): closed first-order and total indices of groups of inputs.

References
----------
* Sobol' G function: the partial variance of a subset u is prod_{i in u} V_i, V_i = 1 / (3 (1 + a_i)^2), so the
  closed first-order index of a group is (prod_{i in u} (1 + V_i) - 1) / V and its total index
  1 - (prod_{i not in u} (1 + V_i) - 1) / V, V = prod_i (1 + V_i) - 1 (stewart_uq.testing.sobol_g_group_indices;
  A. Saltelli et al. (2010), Comput. Phys. Commun. 181:259-270).
* SALib 1.4+ (J. Herman, W. Usher (2017), JOSS 2(9):97): ``SALib.sample.sobol.sample`` / ``SALib.analyze.sobol.
  analyze`` with ``problem["groups"]`` and ``calc_second_order=False`` use the same design (one A_B matrix per
  group) and estimators (Saltelli 2010 first order, Jansen total).
"""

from __future__ import annotations

import numpy as np
import pytest

from stewart_uq.sobol_indices import SobolDesign, analyze, check_groups, sobol, sobol_design
from stewart_uq.testing import sobol_g, sobol_g_distributions, sobol_g_group_indices, sobol_g_indices

A_COEF = np.array([0.0, 0.5, 3.0, 9.0, 99.0, 99.0])
NAMES = tuple(f"x{i + 1}" for i in range(6))
GROUPS = {"strong": ["x1", "x2"], "weak": ["x3", "x4", "x5", "x6"], "mixed": ["x2", "x3"]}


def _g(x):
    return sobol_g(x, A_COEF)


def test_group_indices_of_the_g_function_match_the_closed_form():
    res = sobol(_g, sobol_g_distributions(6), 2**13, scheme="first-and-total", seed=7, names=NAMES, groups=GROUPS,
                bootstrap=300)
    assert res.n_evaluations == 2**13 * (6 + 2 + 3)  # n (k + 2 + g)
    assert res.groups is not None and list(res.groups) == list(GROUPS)
    for gname, members in GROUPS.items():
        cols = [NAMES.index(m) for m in members]
        first, total = sobol_g_group_indices(A_COEF, cols)
        got = res.groups[gname]
        assert got["members"] == members
        # within 3 half-widths of the bootstrap interval, and the intervals are tight (so this can fail)
        assert abs(got["first"] - first) < 3 * got["first_conf"] + 1e-3, (gname, got, first)
        assert abs(got["total"] - total) < 3 * got["total_conf"] + 1e-3, (gname, got, total)
        assert got["first_conf"] < 0.05 and got["total_conf"] < 0.05  # measured <= 0.031 at n = 8192
    # closed form sanity: the group {x1, x2} interacts, so its closed first order exceeds S_1 + S_2
    s1, _ = sobol_g_indices(A_COEF)
    assert sobol_g_group_indices(A_COEF, [0, 1])[0] > s1[0] + s1[1] + 0.01
    # the indices of the single inputs are those of a design without groups (the blocks come after)
    plain = sobol(_g, sobol_g_distributions(6), 2**13, scheme="first-and-total", seed=7, names=NAMES, bootstrap=300)
    np.testing.assert_array_equal(res.total, plain.total)
    np.testing.assert_allclose(res.first, plain.first, rtol=0, atol=1e-12)


def test_a_group_of_one_input_is_that_input():
    # A_B^({i}) is A_B^(i): the Jansen total index is the same number (to rounding)
    res = sobol(_g, sobol_g_distributions(6), 512, seed=3, names=NAMES, groups={"one": ["x3"]}, bootstrap=0)
    assert res.groups["one"]["total"] == pytest.approx(res.total[2], rel=1e-12)
    assert np.isnan(res.groups["one"]["first"])  # the scheme "total" has no first-order index


def test_groups_only_costs_n_times_g_plus_2():
    res = sobol(_g, sobol_g_distributions(6), 256, scheme="first-and-total", seed=4, names=NAMES, groups=GROUPS,
                individual=False, bootstrap=100)
    assert res.n_evaluations == 256 * (3 + 2)
    assert res.names == tuple(GROUPS)
    np.testing.assert_array_equal(res.total, [v["total"] for v in res.groups.values()])
    ds = res.to_xarray()
    assert list(ds["group"].values) == list(GROUPS) and "group_total_conf" in ds


def test_group_indices_equal_salib_groups():
    salib_sample = pytest.importorskip("SALib.sample.sobol")
    salib_analyze = pytest.importorskip("SALib.analyze.sobol")
    members = {"g1": [0, 1], "g2": [2, 3, 4, 5]}
    problem = {"num_vars": 6, "names": list(NAMES), "bounds": [[0.0, 1.0]] * 6,
               "groups": ["g1", "g1", "g2", "g2", "g2", "g2"]}
    n, g = 1024, 2
    X = salib_sample.sample(problem, n, calc_second_order=False, seed=11)
    Y = _g(X)
    si = salib_analyze.analyze(problem, Y, calc_second_order=False, num_resamples=100, seed=1)
    # SALib's rows come per base sample as A, A_B^(g1), A_B^(g2), B
    A, B = X[0 :: g + 2], X[g + 1 :: g + 2]
    np.testing.assert_array_equal(X[1 :: g + 2][:, 2:], A[:, 2:])
    design = SobolDesign(A, B, scheme="first-and-total", groups=tuple((k, tuple(v)) for k, v in members.items()),
                         individual=False)
    y = _g(design.X)
    res = analyze(design, y, names=NAMES, bootstrap=100, seed=1)
    names = list(si["names"]) if "names" in si else ["g1", "g2"]
    for j, gname in enumerate(names):
        assert res.groups[gname]["first"] == pytest.approx(si["S1"][j], rel=1e-10)
        assert res.groups[gname]["total"] == pytest.approx(si["ST"][j], rel=1e-10)


def test_group_errors_name_the_group_and_member():
    with pytest.raises(ValueError, match=r"groups.base: 'b1_q' is not one of the parameters \(b1_x, b1_y\). Did you mean"):
        check_groups({"base": ["b1_x", "b1_q"]}, ["b1_x", "b1_y"])
    with pytest.raises(ValueError, match=r"groups\.e: a group needs at least one parameter"):
        check_groups({"e": []}, ["a"])
    with pytest.raises(ValueError, match=r"groups\.d: a given twice"):
        check_groups({"d": ["a", "a"]}, ["a"])
    with pytest.raises(ValueError, match="individual = False needs groups"):
        sobol_design(2, 4, seed=1, individual=False)


# ------------------------------------------------------------------------------------------ robot study
STUDY = '''
[trajectory]
kind = "circle"
settle = 0.05

[uncertainty.parameters]
"b*_xyz" = { std = 1e-4 }
"p*_xyz" = { std = 1e-4 }
"dq*" = { std = 1e-5 }

[sensitivity]
speed = 1.0
samples = 8
scheme = "first-and-total"
bootstrap = 50

[sensitivity.groups]
base = ["b*"]
platform = ["p*"]
encoders = ["dq*"]
'''


def test_robot_sensitivity_with_groups_from_a_study_file(tmp_path):
    from stewart_uq.sensitivity import SensitivityConfig, robot_sensitivity
    from stewart_uq.study import SpecError, load_study

    path = tmp_path / "s.toml"
    path.write_text(STUDY)
    study = load_study(path)
    assert [g for g, _ in study.sensitivity.groups] == ["base", "platform", "encoders"]
    cfg = SensitivityConfig.from_study(study, individual=False, output="rmse")
    assert cfg.n_runs == 8 * (3 + 2)  # groups only: n (g + 2), whatever k = 42
    res = robot_sensitivity(cfg)
    g = res.indices.groups
    assert list(g) == ["base", "platform", "encoders"]
    # The RMSE measures the true joint error; an encoder offset dq_i leaves e_i = +dq_i while joint-centre errors
    # are tracked out by the loop (tests/test_joint_errors.py): the encoders carry nearly all the variance.
    assert g["encoders"]["total"] > 0.9 and g["base"]["total"] < 0.1 and g["platform"]["total"] < 0.1
    # the same runs analysed for the platform position: there the joint centres matter
    pos = res.indices_for("peak_position_error").groups
    assert pos["base"]["total"] + pos["platform"]["total"] > 0.5
    # with the single inputs too: n (k + 2 + g)
    assert SensitivityConfig.from_study(study).n_runs == 8 * (42 + 2 + 3)
    path.write_text(STUDY + 'legs = ["b7"]\n')
    with pytest.raises(SpecError, match=r"\[sensitivity.groups\] legs.*holds 'b7'"):
        load_study(path)
    path.write_text(STUDY.replace('encoders = ["dq*"]', 'encoders = ["dq*", "rp"]'))
    with pytest.raises(SpecError, match=r"\[sensitivity.groups\] encoders.*names rp, which is not among"):
        load_study(path)
