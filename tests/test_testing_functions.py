"""Tests of the analytic test functions of :mod:`stewart_uq.testing`.

The closed-form indices are checked against published values and against an
independent brute-force computation of the variance decomposition by
tensor-product Gauss-Legendre quadrature (exact up to rounding for the
piecewise-linear G function, spectrally accurate for the smooth Ishigami
function).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stewart_uq.testing import (
    ishigami,
    ishigami_distributions,
    ishigami_indices,
    sobol_g,
    sobol_g_distributions,
    sobol_g_indices,
)


def _gauss_legendre(
    lo: float, hi: float, m: int, breaks: tuple[float, ...] = ()
) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and probability weights of the uniform distribution on [lo, hi], split at ``breaks``."""
    edges = [lo, *breaks, hi]
    t, w = np.polynomial.legendre.leggauss(m)
    nodes, weights = [], []
    for a, b in itertools.pairwise(edges):
        nodes.append(0.5 * (b - a) * t + 0.5 * (a + b))
        weights.append(0.5 * (b - a) * w / (hi - lo))
    return np.concatenate(nodes), np.concatenate(weights)


def _brute_force_indices(f, nodes: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First-order and total indices of a 3-input function from a tensor quadrature grid.

    Uses the definitions S_i = Var(E[f | x_i]) / V and S_Ti = 1 - Var(E[f | x_~i]) / V,
    evaluated by summing the grid with the quadrature weights (no closed form involved).
    """
    g = np.stack(np.meshgrid(nodes, nodes, nodes, indexing="ij"), axis=-1)
    fv = f(g.reshape(-1, 3)).reshape(g.shape[:3])
    w3 = weights[:, None, None] * weights[None, :, None] * weights[None, None, :]
    mean = np.sum(w3 * fv)
    var = np.sum(w3 * (fv - mean) ** 2)
    w2 = np.outer(weights, weights)
    first, total = np.empty(3), np.empty(3)
    for i in range(3):
        fi = np.moveaxis(fv, i, 0)  # axis 0 is x_i, axes 1, 2 are the two other inputs
        # E[f | x_i]: integrate out the two other inputs.
        cond_i = np.tensordot(fi, w2, axes=([1, 2], [0, 1]))
        first[i] = np.sum(weights * (cond_i - mean) ** 2) / var
        # E[f | x_~i]: integrate out x_i only.
        cond_not_i = np.tensordot(weights, fi, axes=(0, 0))
        total[i] = 1.0 - np.sum(w2 * (cond_not_i - mean) ** 2) / var
    return first, total


# ---------------------------------------------------------------------- Ishigami
def test_ishigami_indices_published_values():
    # Checks the closed form against the published 4-digit values for a = 7, b = 0.1:
    # S = (0.3139, 0.4424, 0), S_T = (0.5576, 0.4424, 0.2437); Saltelli et al. (2008), The Primer,
    # sec. 4.8, and the SALib documentation (Ishigami example).
    first, total = ishigami_indices()
    np.testing.assert_allclose(first, [0.3139, 0.4424, 0.0], atol=5e-5)
    np.testing.assert_allclose(total, [0.5576, 0.4424, 0.2437], atol=5e-5)


@pytest.mark.parametrize(("a", "b"), [(7.0, 0.1), (5.0, 0.3), (1.0, 0.0)])
def test_ishigami_indices_match_brute_force_quadrature(a, b):
    # Checks the closed form (derived in the docstring) against a brute-force quadrature of the
    # variance decomposition (independent computation, 48-point Gauss-Legendre per axis).
    nodes, weights = _gauss_legendre(-math.pi, math.pi, 48)
    first_q, total_q = _brute_force_indices(lambda x: ishigami(x, a, b), nodes, weights)
    first, total = ishigami_indices(a, b)
    np.testing.assert_allclose(first, first_q, atol=1e-10)
    np.testing.assert_allclose(total, total_q, atol=1e-10)


def test_ishigami_values_at_known_points():
    # Checks the function definition f = sin x1 + a sin^2 x2 + b x3^4 sin x1 at hand-computed points
    # (Ishigami & Homma 1990).
    x = np.array([[0.0, 0.0, 0.0], [math.pi / 2, math.pi / 2, 1.0], [math.pi / 2, 0.0, 2.0]])
    np.testing.assert_allclose(ishigami(x), [0.0, 1.0 + 7.0 + 0.1, 1.0 + 0.1 * 16.0], atol=1e-14)
    np.testing.assert_allclose(ishigami(x, a=2.0, b=0.0), [0.0, 3.0, 1.0], atol=1e-14)
    # Vectorised over leading axes.
    assert ishigami(x.reshape(1, 3, 3)).shape == (1, 3)


def test_ishigami_distributions_are_uniform_on_minus_pi_pi():
    # Checks the input distributions of the Ishigami function: U(-pi, pi) (Homma & Saltelli 1996).
    dists = ishigami_distributions()
    assert len(dists) == 3
    for d in dists:
        assert d.ppf(0.0) == pytest.approx(-math.pi)
        assert d.ppf(1.0) == pytest.approx(math.pi)
        assert d.mean() == pytest.approx(0.0)


def test_ishigami_rejects_wrong_number_of_inputs():
    # Checks the error message for an input matrix with the wrong number of columns.
    with pytest.raises(ValueError, match=r"shape \(N, 3\)"):
        ishigami(np.zeros((4, 2)))


# ---------------------------------------------------------------------- Sobol' G
@pytest.mark.parametrize("a", [[0.0, 1.0, 4.5], [0.0, 0.0, 0.0], [2.0, 9.0, 99.0]])
def test_sobol_g_indices_match_brute_force_quadrature(a):
    # Checks the closed form V_i = 1/(3 (1 + a_i)^2), S_Ti = V_i prod_{j != i}(1 + V_j) / V
    # (Saltelli & Sobol' 1995) against a brute-force quadrature of the variance decomposition for
    # k = 3 (independent computation; Gauss-Legendre split at the kink x = 1/2 is exact here).
    nodes, weights = _gauss_legendre(0.0, 1.0, 6, breaks=(0.5,))
    first_q, total_q = _brute_force_indices(lambda x: sobol_g(x, a), nodes, weights)
    first, total = sobol_g_indices(a)
    np.testing.assert_allclose(first, first_q, atol=1e-12)
    np.testing.assert_allclose(total, total_q, atol=1e-12)


def test_sobol_g_published_values_for_a_equal_zero_one():
    # Checks a hand computation: for a = (0, 1), V_1 = 1/3, V_2 = 1/12, V = (4/3)(13/12) - 1 = 4/9,
    # so S = (3/4, 3/16) and S_T = (V_1 (1 + V_2), V_2 (1 + V_1)) / V = (13/16, 1/4).
    first, total = sobol_g_indices([0.0, 1.0])
    np.testing.assert_allclose(first, [0.75, 0.1875], rtol=1e-14)
    np.testing.assert_allclose(total, [13 / 16, 0.25], rtol=1e-14)


def test_sobol_g_values_and_mean():
    # Checks the definition g = prod (|4x - 2| + a_i) / (1 + a_i) at hand-computed points, and that
    # every factor has mean 1 (Saltelli & Sobol' 1995), by a midpoint rule on a fine grid.
    a = np.array([0.0, 1.0])
    x = np.array([[0.5, 0.5], [0.0, 1.0], [0.25, 0.75]])
    np.testing.assert_allclose(sobol_g(x, a), [0.0, 2.0 * 1.5, 1.0 * 1.0], atol=1e-14)
    u = (np.arange(10_000) + 0.5) / 10_000
    assert sobol_g(np.column_stack([u, u]), [3.0, 3.0]).shape == (10_000,)
    assert np.mean(sobol_g(u[:, None], [3.0])) == pytest.approx(1.0, abs=1e-12)


def test_sobol_g_errors():
    # Checks the clear error messages: negative coefficient, and x with a column count differing from len(a).
    with pytest.raises(ValueError, match=r"a\[1\] = -0.5 is outside the allowed range \[0, inf\)"):
        sobol_g(np.full((2, 2), 0.5), [1.0, -0.5])
    with pytest.raises(ValueError, match=r"shape \(N, 2\)"):
        sobol_g(np.full((2, 3), 0.5), [1.0, 2.0])
    with pytest.raises(ValueError, match="non-empty 1-D"):
        sobol_g_indices([])
    with pytest.raises(ValueError, match="k = 0"):
        sobol_g_distributions(0)


def test_sobol_g_distributions():
    # Checks the input distributions of the G function: k independent U(0, 1).
    dists = sobol_g_distributions(4)
    assert len(dists) == 4
    assert all(d.ppf(0.0) == 0.0 and d.ppf(1.0) == 1.0 for d in dists)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(min_value=0.0, max_value=100.0), min_size=1, max_size=8))
def test_sobol_g_index_inequalities(a):
    # Checks general properties of Sobol' indices (Saltelli et al. 2008, ch. 4): 0 <= S_i <= S_Ti <= 1,
    # sum S_i <= 1 <= sum S_Ti, with equality for a single input.
    first, total = sobol_g_indices(a)
    assert np.all(first >= 0.0)
    assert np.all(first <= total + 1e-12)
    assert np.all(total <= 1.0 + 1e-12)
    assert first.sum() <= 1.0 + 1e-12 <= total.sum() + 2e-12
    if len(a) == 1:
        assert first[0] == pytest.approx(1.0) and total[0] == pytest.approx(1.0)
