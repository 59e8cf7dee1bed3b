"""Analytic test functions with exactly known Sobol' indices.

These functions are used to verify the general variance-based sensitivity
estimator of :mod:`stewart_uq.sobol_indices` independently of the robot model.  All
functions are vectorised over the leading axes of ``x``: an input of shape
``(..., k)`` gives an output of shape ``(...)``; typically ``x`` is an
``(N, k)`` array of ``N`` input samples.

The closed forms are derived from the functional ANOVA (Hoeffding-Sobol')
decomposition ``V = sum_i V_i + sum_{i<j} V_ij + ...`` of the output variance;
the first-order index is ``S_i = V_i / V`` and the total-effect index
``S_Ti = 1 - Var(E[f | x_~i]) / V`` is the sum of all ``V_u / V`` over the
subsets ``u`` that contain ``i``.

References
----------
.. [1] T. Ishigami and T. Homma (1990), "An importance quantification technique
   in uncertainty analysis for computer models", Proc. ISUMA '90, pp. 398-403,
   doi:10.1109/ISUMA.1990.151285.
.. [2] T. Homma and A. Saltelli (1996), "Importance measures in global
   sensitivity analysis of nonlinear models", Reliability Engineering &
   System Safety 52(1):1-17, doi:10.1016/0951-8320(96)00002-6.
.. [3] A. Saltelli, M. Ratto, T. Andres, F. Campolongo, J. Cariboni,
   D. Gatelli, M. Saisana and S. Tarantola (2008), *Global Sensitivity
   Analysis. The Primer*, Wiley, doi:10.1002/9780470725184 (Ishigami: sec. 4.8;
   G function: sec. 3.6 and 4.8).
.. [4] A. Saltelli and I. M. Sobol' (1995), "About the use of rank
   transformation in sensitivity analysis of model output", Reliability
   Engineering & System Safety 50(3):225-239, doi:10.1016/0951-8320(95)00099-2.
.. [5] A. Saltelli, P. Annoni, I. Azzini, F. Campolongo, M. Ratto and
   S. Tarantola (2010), "Variance based sensitivity analysis of model output.
   Design and estimator for the total sensitivity index", Computer Physics
   Communications 181(2):259-270, doi:10.1016/j.cpc.2009.09.018.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import stats

from ._checks import is_integer

__all__ = [
    "ishigami",
    "ishigami_distributions",
    "ishigami_indices",
    "linear_time_distributions",
    "linear_time_indices",
    "linear_time_model",
    "sobol_g",
    "sobol_g_distributions",
    "sobol_g_group_indices",
    "sobol_g_indices",
]


def _inputs(x: ArrayLike, k: int | None, func: str) -> NDArray[np.float64]:
    """Convert ``x`` to a float array of shape ``(..., k)`` or raise a clear error."""
    arr = np.asarray(x, dtype=float)
    if arr.ndim == 0 or (k is not None and arr.shape[-1] != k):
        want = "k" if k is None else str(k)
        raise ValueError(
            f"{func}: x must have shape (N, {want}) (last axis = input parameters), got shape {arr.shape}"
        )
    return arr


# ---------------------------------------------------------------------- Ishigami
def ishigami(x: ArrayLike, a: float = 7.0, b: float = 0.1) -> NDArray[np.float64]:
    """Ishigami function ``f = sin x1 + a sin^2 x2 + b x3^4 sin x1``.

    Parameters
    ----------
    x : array_like of shape (N, 3) or (..., 3)
        Input samples; the three inputs are independent and uniform on
        ``[-pi, pi]`` (see :func:`ishigami_distributions`) [-].
    a, b : float
        Coefficients of the function [-]; the usual values are ``a = 7`` and
        ``b = 0.1`` ([2]_, [3]_).

    Returns
    -------
    ndarray of shape (N,) or (...)
        Function values [-].

    Raises
    ------
    ValueError
        If the last axis of ``x`` does not have length 3.

    References
    ----------
    .. [1] T. Ishigami and T. Homma (1990), Proc. ISUMA '90, pp. 398-403.
    .. [2] T. Homma and A. Saltelli (1996), Reliab. Eng. Syst. Saf. 52(1):1-17.
    .. [3] A. Saltelli et al. (2008), *Global Sensitivity Analysis. The Primer*,
       Wiley, sec. 4.8.
    """
    arr = _inputs(x, 3, "ishigami")
    x1, x2, x3 = arr[..., 0], arr[..., 1], arr[..., 2]
    s1 = np.sin(x1)
    f: NDArray[np.float64] = s1 + a * np.sin(x2) ** 2 + b * x3**4 * s1
    return f


def ishigami_indices(a: float = 7.0, b: float = 0.1) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Exact first-order and total-effect Sobol' indices of :func:`ishigami`.

    Parameters
    ----------
    a, b : float
        Coefficients of the Ishigami function [-].

    Returns
    -------
    first : ndarray of shape (3,)
        First-order indices ``S_i = V_i / V`` [-].
    total : ndarray of shape (3,)
        Total-effect indices ``S_Ti`` [-].

    Notes
    -----
    With ``x_i ~ U(-pi, pi)``: ``E[sin^2 x] = 1/2``, ``E[sin^4 x] = 3/8`` and
    ``E[x^4] = pi^4 / 5``, ``E[x^8] = pi^8 / 9``.  Then ([2]_, [3]_)

    * ``E[f | x1] = sin x1 (1 + b pi^4 / 5) + a / 2``, so
      ``V1 = (1 + b pi^4 / 5)^2 / 2``;
    * ``E[f | x2] = a sin^2 x2 + const``, so
      ``V2 = a^2 (3/8 - 1/4) = a^2 / 8``;
    * ``E[f | x3] = a / 2`` is constant, so ``V3 = 0``;
    * the only interaction is between ``x1`` and ``x3``:
      ``V13 = Var(sin x1 (1 + b x3^4)) - V1
      = (b^2 / 2)(pi^8 / 9 - pi^8 / 25) = b^2 pi^8 (1/18 - 1/50)``;
    * ``V = V1 + V2 + V13 = a^2 / 8 + b pi^4 / 5 + b^2 pi^8 / 18 + 1/2``.

    Hence ``S = (V1, V2, 0) / V`` and ``S_T = (V1 + V13, V2, V13) / V``.  For
    ``a = 7``, ``b = 0.1``: ``S = (0.3139, 0.4424, 0)`` and
    ``S_T = (0.5576, 0.4424, 0.2437)`` ([3]_, and the SALib documentation).

    References
    ----------
    .. [2] T. Homma and A. Saltelli (1996), Reliab. Eng. Syst. Saf. 52(1):1-17,
       doi:10.1016/0951-8320(96)00002-6.
    .. [3] A. Saltelli et al. (2008), *Global Sensitivity Analysis. The Primer*,
       Wiley, sec. 4.8.
    """
    pi4 = math.pi**4
    pi8 = math.pi**8
    v1 = 0.5 * (1.0 + b * pi4 / 5.0) ** 2
    v2 = a**2 / 8.0
    v13 = b**2 * pi8 * (1.0 / 18.0 - 1.0 / 50.0)
    v = a**2 / 8.0 + b * pi4 / 5.0 + b**2 * pi8 / 18.0 + 0.5
    first = np.array([v1, v2, 0.0]) / v
    total = np.array([v1 + v13, v2, v13]) / v
    return first, total


def ishigami_distributions() -> list[stats.rv_continuous]:
    """Input distributions of :func:`ishigami`: three independent ``U(-pi, pi)``.

    Returns
    -------
    list of 3 frozen :func:`scipy.stats.uniform` distributions
        ``uniform(loc=-pi, scale=2 pi)`` for ``x1``, ``x2``, ``x3`` [-].
    """
    return [stats.uniform(loc=-math.pi, scale=2.0 * math.pi) for _ in range(3)]


# ---------------------------------------------------------------------- Sobol' G
def _g_coefficients(a: ArrayLike) -> NDArray[np.float64]:
    arr = np.asarray(a, dtype=float)
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"sobol_g: a must be a non-empty 1-D array of k coefficients, got shape {arr.shape}")
    bad = ~np.isfinite(arr) | (arr < 0.0)
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"sobol_g: a[{i}] = {float(arr[i])!r} is outside the allowed range [0, inf)")
    return arr


def sobol_g(x: ArrayLike, a: ArrayLike) -> NDArray[np.float64]:
    """Sobol' G function ``g = prod_i (|4 x_i - 2| + a_i) / (1 + a_i)``.

    Parameters
    ----------
    x : array_like of shape (N, k) or (..., k)
        Input samples; the inputs are independent and uniform on ``[0, 1]``
        (see :func:`sobol_g_distributions`) [-].
    a : array_like of shape (k,)
        Non-negative coefficients [-]; a small ``a_i`` makes ``x_i`` important,
        a large one makes it unimportant ([4]_, [5]_).

    Returns
    -------
    ndarray of shape (N,) or (...)
        Function values [-] (mean 1).

    Raises
    ------
    ValueError
        If ``a`` is not a 1-D array of finite non-negative numbers or the last
        axis of ``x`` does not have length ``len(a)``.

    References
    ----------
    .. [4] A. Saltelli and I. M. Sobol' (1995), Reliab. Eng. Syst. Saf.
       50(3):225-239, doi:10.1016/0951-8320(95)00099-2.
    .. [5] A. Saltelli et al. (2010), Comput. Phys. Commun. 181(2):259-270,
       doi:10.1016/j.cpc.2009.09.018.
    """
    coef = _g_coefficients(a)
    arr = _inputs(x, coef.size, "sobol_g")
    f: NDArray[np.float64] = np.prod((np.abs(4.0 * arr - 2.0) + coef) / (1.0 + coef), axis=-1)
    return f


def sobol_g_indices(a: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Exact first-order and total-effect Sobol' indices of :func:`sobol_g`.

    Parameters
    ----------
    a : array_like of shape (k,)
        Non-negative coefficients of the G function [-].

    Returns
    -------
    first : ndarray of shape (k,)
        First-order indices ``S_i = V_i / V`` [-].
    total : ndarray of shape (k,)
        Total-effect indices ``S_Ti = V_i prod_{j != i} (1 + V_j) / V`` [-].

    Notes
    -----
    Each factor ``g_i = (|4 x_i - 2| + a_i) / (1 + a_i)`` has mean 1 and
    variance ``V_i = 1 / (3 (1 + a_i)^2)`` (since ``E|4x - 2| = 1`` and
    ``E|4x - 2|^2 = 4/3``).  The factors are independent with unit mean, so
    the partial variance of a subset ``u`` of inputs is ``prod_{i in u} V_i``
    and ``V = prod_i (1 + V_i) - 1`` ([4]_, [5]_).

    References
    ----------
    .. [4] A. Saltelli and I. M. Sobol' (1995), Reliab. Eng. Syst. Saf.
       50(3):225-239.
    .. [5] A. Saltelli et al. (2010), Comput. Phys. Commun. 181(2):259-270.
    """
    coef = _g_coefficients(a)
    vi = 1.0 / (3.0 * (1.0 + coef) ** 2)
    log_prod = np.sum(np.log1p(vi))  # log prod_j (1 + V_j)
    v = np.expm1(log_prod)  # prod_j (1 + V_j) - 1 without cancellation for small V_j
    first = vi / v
    # prod_{j != i}(1 + V_j) = exp(log_prod - log(1 + V_i))
    total = vi * np.exp(log_prod - np.log1p(vi)) / v
    return first, total


def sobol_g_group_indices(a: ArrayLike, group: Sequence[int]) -> tuple[float, float]:
    """Exact closed first-order and total indices of a group of inputs of :func:`sobol_g`.

    Parameters
    ----------
    a : array_like of shape (k,)
        Non-negative coefficients of the G function [-].
    group : sequence of int
        Column indices of the group ``u``.

    Returns
    -------
    first : float
        Closed first-order index ``S_u^c = V_u^c / V`` with ``V_u^c = prod_{i in u} (1 + V_i) - 1`` [-].
    total : float
        Total index ``S_Tu = 1 - V_~u^c / V`` [-].

    Notes
    -----
    ``E[g | x_u] = prod_{i in u} g_i`` (the other factors have mean 1), whose variance is
    ``prod_{i in u} (1 + V_i) - 1``; ``V_i`` and ``V`` as in :func:`sobol_g_indices`.
    """
    coef = _g_coefficients(a)
    vi = 1.0 / (3.0 * (1.0 + coef) ** 2)
    mask = np.zeros(coef.size, dtype=bool)
    mask[list(group)] = True
    v = float(np.expm1(np.sum(np.log1p(vi))))
    v_u = float(np.expm1(np.sum(np.log1p(vi[mask]))))
    v_not_u = float(np.expm1(np.sum(np.log1p(vi[~mask]))))
    return v_u / v, 1.0 - v_not_u / v


def sobol_g_distributions(k: int) -> list[stats.rv_continuous]:
    """Input distributions of :func:`sobol_g`: ``k`` independent ``U(0, 1)``.

    Parameters
    ----------
    k : int
        Number of inputs (>= 1).

    Returns
    -------
    list of k frozen :func:`scipy.stats.uniform` distributions
        ``uniform(loc=0, scale=1)`` [-].
    """
    if not is_integer(k) or k < 1:
        raise ValueError(f"sobol_g_distributions: k = {k!r} is outside the allowed range [1, inf) (integer)")
    return [stats.uniform(loc=0.0, scale=1.0) for _ in range(int(k))]


# ---------------------------------------------------------------------------------------------- along time
def linear_time_model(x: ArrayLike, t: ArrayLike) -> NDArray[np.float64]:
    """A time-dependent linear model ``Y(t) = a(t) X1 + b(t) X2 (+ 0 X3)`` with exact Sobol indices.

    ``a(t) = cos(2 pi t)`` and ``b(t) = sin(2 pi t)``; the third input has no effect (a dummy whose indices
    must be 0).  Use with :func:`linear_time_distributions` and :func:`linear_time_indices`.

    Parameters
    ----------
    x : array_like, shape (m, 3)
        Inputs.
    t : array_like, shape (n_t,)
        Times [s].

    Returns
    -------
    ndarray, shape (m, n_t)
    """
    xx = np.asarray(x, dtype=float)
    tt = np.asarray(t, dtype=float)
    f: NDArray[np.float64] = np.outer(xx[:, 0], np.cos(2 * np.pi * tt)) + np.outer(xx[:, 1], np.sin(2 * np.pi * tt))
    return f


def linear_time_distributions() -> list[Any]:
    """The inputs of :func:`linear_time_model`: X1 ~ N(0, 1), X2 ~ N(0, 2^2), X3 ~ U(0, 1), independent."""
    return [stats.norm(0.0, 1.0), stats.norm(0.0, 2.0), stats.uniform(0.0, 1.0)]


def linear_time_indices(t: ArrayLike) -> NDArray[np.float64]:
    """Exact first-order (= total, the model is additive) indices of :func:`linear_time_model`, shape (n_t, 3).

    With independent inputs ``V(t) = a^2 var1 + b^2 var2`` and ``S_1 = a^2 var1 / V``, ``S_2 = b^2 var2 / V``,
    ``S_3 = 0`` (var1 = 1, var2 = 4).
    """
    tt = np.asarray(t, dtype=float)
    a2 = np.cos(2 * np.pi * tt) ** 2 * 1.0
    b2 = np.sin(2 * np.pi * tt) ** 2 * 4.0
    v = a2 + b2
    return np.column_stack([a2 / v, b2 / v, np.zeros_like(tt)])
