"""Robot sensitivity study (issue 5): design size, consistency with the general estimator, failures."""

from __future__ import annotations

import numpy as np
import pytest

from stewart_uq import UncertainParameter, UncertaintyModel
from stewart_uq.sensitivity import SensitivityConfig, robot_sensitivity
from stewart_uq.sobol_indices import analyze, sobol_design

UM = UncertaintyModel.paper().subset(["phi_p", "mp", "cs"])


@pytest.fixture(scope="module")
def small() -> object:
    return robot_sensitivity(SensitivityConfig(speed=1.0, n=8, uncertainty=UM, chunk_size=10, bootstrap=100))


def test_design_size_and_indices_match_estimator(small) -> None:  # type: ignore[no-untyped-def]
    # N = n (k + 1) runs (paper sec. 4); the indices equal stewart_uq.sobol_indices.analyze on the same outputs
    # (reference: the general estimator, itself validated against SALib and Ishigami).
    assert small.outputs["rmse"].shape == (8 * (3 + 1),)
    design = sobol_design(3, 8, scheme="total", sampling="lhs", seed=1)
    ref = analyze(design, small.outputs["rmse"], names=UM.names, bootstrap=100, seed=1)
    np.testing.assert_array_equal(small.indices.total, ref.total)
    assert small.indices.first is None
    assert small.attrs["n_failed_runs"] == 0


def test_other_output_from_same_runs(small) -> None:  # type: ignore[no-untyped-def]
    # indices_for reuses the runs: the same as analysing that column directly.
    ws = small.indices_for("peak_position_error")
    ref = analyze(small.design, small.outputs["peak_position_error"], names=UM.names, bootstrap=100, seed=1)
    np.testing.assert_array_equal(ws.total, ref.total)
    with pytest.raises(ValueError, match="output"):
        small.indices_for("nonsense")


def test_first_and_total_scheme() -> None:
    # first-and-total needs n (k + 2) runs and returns first-order indices too.
    res = robot_sensitivity(SensitivityConfig(speed=1.0, n=6, uncertainty=UM.subset(["mp", "cs"]),
                                              scheme="first-and-total", bootstrap=50))
    assert res.outputs["rmse"].shape == (6 * 4,)
    assert res.indices.first is not None


def test_failed_runs_drop_rows_and_are_reported() -> None:
    # Invalid robots (negative cp from a 150 % dispersion) give NaN outputs; the estimator drops their
    # pick-freeze rows and the result reports the count (policy of stewart_uq.sobol_indices.analyze).
    um = UncertaintyModel((UncertainParameter("cp", dispersion=1.5), UncertainParameter("mp", dispersion=0.02)))
    res = robot_sensitivity(SensitivityConfig(speed=1.0, n=10, uncertainty=um, bootstrap=50, seed=4))
    n_bad = int(np.count_nonzero(res.outputs["status"] != 0))
    assert n_bad > 0
    assert res.attrs["n_failed_runs"] == n_bad
    assert res.indices.n_failed_evaluations == n_bad
    assert res.indices.n_failed_rows >= 1


def test_config_validation() -> None:
    with pytest.raises(ValueError, match="output"):
        SensitivityConfig(output="rsme")
    with pytest.raises(ValueError, match="scheme"):
        SensitivityConfig(scheme="first")
    with pytest.raises(ValueError, match="speed"):
        SensitivityConfig(speed=-1.0)
