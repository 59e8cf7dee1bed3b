"""Tests of stewart_uq.Gains (PID gains of the computed-torque controller).

References: the paper (docs/paper.md), section 2.3 (eq. 7 and the pole placement
``(s + wr)(s^2 + 2 xi wr s + wr^2) = 0`` with ``kP = (1 + 2 xi) wr^2``,
``kD = (1 + 2 xi) wr``, ``kI = wr^3``) and Table 1 (kP = 19200, kD = 240,
kI = 512000); docs/conventions.md "Controller".  With the loop linearised to
``qddot = w_c`` the joint error obeys ``e''' + kd e'' + kp e' + ki e = 0``,
whose stability is decided by the Routh-Hurwitz criterion for a cubic
``s^3 + a2 s^2 + a1 s + a0``: ``a2, a0 > 0`` and ``a2 a1 > a0``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from stewart_uq import Gains


def char_poly(g: Gains) -> np.ndarray:
    """Coefficients of the closed-loop error polynomial s^3 + kd s^2 + kp s + ki."""
    return np.array([1.0, g.kd, g.kp, g.ki])


# ---------------------------------------------------------------------------- pole placement
@pytest.mark.parametrize(("wr", "xi"), [(80.0, 1.0), (80.0, 0.7), (30.0, 0.3), (150.0, 2.0), (1.0, 1.0)])
def test_from_poles_formulas(wr, xi):
    # Checks kP = (1 + 2 xi) wr^2, kD = (1 + 2 xi) wr, kI = wr^3 (paper sec. 2.3, printed formulas).
    g = Gains.from_poles(wr, xi)
    assert g.kp == pytest.approx((1 + 2 * xi) * wr**2, rel=1e-15)
    assert g.kd == pytest.approx((1 + 2 * xi) * wr, rel=1e-15)
    assert g.ki == pytest.approx(wr**3, rel=1e-15)


@pytest.mark.parametrize(("wr", "xi"), [(80.0, 0.7), (30.0, 0.3), (150.0, 2.0), (5.0, 1.5)])
def test_from_poles_places_the_stated_poles(wr, xi):
    # Checks that the gains really give (s + wr)(s^2 + 2 xi wr s + wr^2) (paper sec. 2.3): the polynomial
    # s^3 + kd s^2 + kp s + ki equals the expanded product, and its roots are -wr and the complex (xi < 1)
    # or real (xi > 1) pair -xi wr +- wr sqrt(xi^2 - 1).  Reference: numpy polynomial algebra.
    g = Gains.from_poles(wr, xi)
    expected = np.polymul([1.0, wr], [1.0, 2 * xi * wr, wr**2])
    np.testing.assert_allclose(char_poly(g), expected, rtol=1e-14)
    roots = np.sort_complex(np.roots(char_poly(g)))
    pair = -xi * wr + wr * np.sqrt(complex(xi * xi - 1.0)) * np.array([1.0, -1.0])
    want = np.sort_complex(np.concatenate([[-wr + 0j], pair]))
    np.testing.assert_allclose(roots, want, rtol=1e-6, atol=1e-6 * wr)


def test_from_poles_critically_damped_triple_pole():
    # Checks xi = 1 gives a triple pole at -wr: (s + wr)^3 = s^3 + 3 wr s^2 + 3 wr^2 s + wr^3
    # (paper sec. 2.3 with Table 1's xi = 1; binomial expansion).
    wr = 80.0
    g = Gains.from_poles(wr, 1.0)
    np.testing.assert_allclose(char_poly(g), [1.0, 3 * wr, 3 * wr**2, wr**3], rtol=1e-15)


def test_paper_gains_table1():
    # Checks Gains.paper() = Table 1 of the paper: kP = 19200, kD = 240, kI = 512000 (i.e. wr = 80 rad/s,
    # xi = 1 in the sec. 2.3 formulas; docs/conventions.md "Controller").
    g = Gains.paper()
    assert (g.kp, g.kd, g.ki) == (19200.0, 240.0, 512000.0)
    assert g == Gains.from_poles(80.0, 1.0)
    assert Gains(19200, 240, 512000) == g


def test_gains_are_floats_and_frozen():
    # Checks the dataclass contract: integer inputs stored as float, the object is immutable.
    g = Gains(kp=100, kd=20, ki=50)
    assert all(isinstance(v, float) for v in (g.kp, g.kd, g.ki))
    with pytest.raises(AttributeError):
        g.kp = 1.0  # type: ignore[misc]


# ---------------------------------------------------------------------------- validation
@pytest.mark.parametrize("name", ["kp", "kd", "ki"])
@pytest.mark.parametrize("bad", [-1.0, -1e-300, math.nan, math.inf, -math.inf])
def test_gains_reject_negative_and_non_finite(name, bad):
    # Checks that negative / NaN / infinite gains are refused with a ValueError naming field and value
    # (the gains of eq. 7 are finite and non-negative).
    kw = {"kp": 19200.0, "kd": 240.0, "ki": 512000.0, name: bad}
    with pytest.raises(ValueError, match=rf"Gains\.{name} = {bad!r}"):
        Gains(**kw)


def test_gains_reject_non_numbers():
    # Checks a non-numeric gain gives a ValueError naming the field (input validation).
    with pytest.raises(ValueError, match=r"Gains\.kd = 'a' is not a number"):
        Gains(kp=1.0, kd="a", ki=0.0)  # type: ignore[arg-type]


@pytest.mark.parametrize(("kp", "kd", "ki"), [(100.0, 10.0, 1000.0), (100.0, 10.0, 2000.0),
                                              (19200.0, 240.0, 19200.0 * 240.0)])
def test_gains_reject_routh_hurwitz_unstable(kp, kd, ki):
    # Checks kd * kp <= ki is refused: by Routh-Hurwitz the cubic s^3 + kd s^2 + kp s + ki has a root with
    # Re >= 0 (equality: a pair on the imaginary axis).  Cross-check with numpy roots.
    assert np.max(np.roots([1.0, kd, kp, ki]).real) >= -1e-9 * kd
    with pytest.raises(ValueError, match="Routh-Hurwitz"):
        Gains(kp=kp, kd=kd, ki=ki)


def test_routh_hurwitz_matches_root_locations():
    # Checks the validator against the roots: for random positive gains, Gains() accepts them iff all roots
    # of s^3 + kd s^2 + kp s + ki lie in the open left half-plane (Routh-Hurwitz; numpy reference).
    rng = np.random.default_rng(12)
    n_ok = n_bad = 0
    for _ in range(400):
        kp, kd, ki = 10.0 ** rng.uniform([0, -1, 0], [5, 3, 7])
        stable = np.max(np.roots([1.0, kd, kp, ki]).real) < 0.0
        if abs(kd * kp - ki) < 1e-6 * ki:
            continue  # too close to the boundary for the root finder
        if stable:
            Gains(kp=kp, kd=kd, ki=ki)
            n_ok += 1
        else:
            with pytest.raises(ValueError, match="Routh-Hurwitz"):
                Gains(kp=kp, kd=kd, ki=ki)
            n_bad += 1
    assert n_ok > 50 and n_bad > 50


def test_pd_gains_without_integral_are_accepted():
    # Checks ki = 0 (a PD controller) is allowed: the error then obeys e'' + kd e' + kp e = 0, stable for
    # kp, kd > 0 (the integral state is absent).
    g = Gains(kp=19200.0, kd=240.0, ki=0.0)
    assert g.ki == 0.0


@pytest.mark.parametrize(("kp", "kd"), [(0.0, 0.0), (0.0, 240.0), (19200.0, 0.0)])
def test_gains_reject_marginal_pd(kp, kd):
    # Checks kd * kp <= ki is refused also for ki = 0: with kp = 0 or kd = 0 the error e'' + kd e' + kp e = 0
    # has a root on the imaginary axis (s = 0 or s = +-i sqrt(kp)) -- not asymptotically stable.  The class
    # docstring states "stable iff all gains are positive and kd * kp > ki".
    with pytest.raises(ValueError, match="Routh-Hurwitz"):
        Gains(kp=kp, kd=kd, ki=0.0)


@pytest.mark.parametrize(("wr", "xi", "field"), [(0.0, 1.0, "wr"), (-80.0, 1.0, "wr"), (math.nan, 1.0, "wr"),
                                                 (math.inf, 1.0, "wr"), (80.0, 0.0, "xi"),
                                                 (80.0, -1.0, "xi"), (80.0, math.nan, "xi")])
def test_from_poles_rejects_invalid(wr, xi, field):
    # Checks wr > 0 and xi > 0 finite are required (sec. 2.3: a natural frequency and a damping ratio; xi = 0
    # would put poles on the imaginary axis), with a ValueError naming the argument and value.
    value = wr if field == "wr" else xi
    with pytest.raises(ValueError, match=rf"from_poles: {field} = {value!r}"):
        Gains.from_poles(wr, xi)
