"""Specification compliance: the probability that a scalar output exceeds a threshold, with an interval.

For ``n`` Monte Carlo robots of which ``k`` have ``output > threshold`` the point estimate is ``k / n`` and the
interval is the Wilson score interval (default) or the exact Clopper-Pearson interval at the given confidence.
Failed samples (diverged, kinematics failure, invalid parameters: a NaN output) did not meet the
specification: by default they count as exceeding (``failed="exceed"``, conservative); ``failed="drop"``
leaves them out (then the estimate is conditional on success).

The Monte Carlo design is a Latin hypercube by default: its ``k / n`` is unbiased, and the binomial intervals
are conservative for it (stratification does not increase the variance of a mean of a monotone function).

References
----------
.. [1] E. B. Wilson (1927), "Probable inference, the law of succession, and statistical inference",
   J. Am. Stat. Assoc. 22(158):209-212.
.. [2] C. J. Clopper, E. S. Pearson (1934), "The use of confidence or fiducial limits illustrated in the case
   of the binomial", Biometrika 26(4):404-413.
.. [3] L. D. Brown, T. T. Cai, A. DasGupta (2001), "Interval estimation for a binomial proportion",
   Statistical Science 16(2):101-133 (the Wilson interval is recommended for all n).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal, get_args

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import stats

from ._checks import check_range

if TYPE_CHECKING:
    import xarray as xr

__all__ = ["INTERVALS", "Exceedance", "binomial_interval", "compliance", "exceedance", "exceedance_curve"]

#: Interval methods of :func:`binomial_interval`.
Interval = Literal["wilson", "clopper-pearson"]
INTERVALS: tuple[str, ...] = get_args(Interval)

Failed = Literal["exceed", "drop"]


def binomial_interval(k: ArrayLike, n: ArrayLike, confidence: float = 0.95,
                      method: Interval = "wilson") -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Confidence interval of a binomial proportion ``k / n``.

    Parameters
    ----------
    k, n : array_like of int
        Successes (here: exceedances) and trials, ``0 <= k <= n``, ``n >= 1``; broadcast together.  ``n``
        may be a non-integer effective sample size (:mod:`stewart_uq.whatif`).
    confidence : float
        Confidence level in (0, 1).
    method : {"wilson", "clopper-pearson"}
        Wilson score interval, or the exact (conservative) Clopper-Pearson interval from beta quantiles.

    Returns
    -------
    (low, high) : ndarrays
        Bounds in [0, 1] [-].
    """
    c = check_range("binomial_interval: confidence", confidence, 0.0, 1.0)
    if method not in INTERVALS:
        raise ValueError(f"binomial_interval: method = {method!r} is not one of {', '.join(INTERVALS)}")
    k_arr, n_arr = np.broadcast_arrays(np.asarray(k, dtype=float), np.asarray(n, dtype=float))
    if np.any(n_arr <= 0) or np.any(k_arr < 0) or np.any(k_arr > n_arr + 1e-9):
        raise ValueError("binomial_interval: need 0 <= k <= n and n > 0")
    alpha = 1.0 - c
    if method == "wilson":
        z = float(stats.norm.ppf(1.0 - alpha / 2.0))
        p = k_arr / n_arr
        den = 1.0 + z * z / n_arr
        centre = (p + z * z / (2.0 * n_arr)) / den
        half = z * np.sqrt(p * (1.0 - p) / n_arr + z * z / (4.0 * n_arr * n_arr)) / den
        return np.clip(centre - half, 0.0, 1.0), np.clip(centre + half, 0.0, 1.0)
    low = np.where(k_arr > 0, stats.beta.ppf(alpha / 2.0, k_arr, n_arr - k_arr + 1.0), 0.0)
    high = np.where(k_arr < n_arr, stats.beta.ppf(1.0 - alpha / 2.0, k_arr + 1.0, n_arr - k_arr), 1.0)
    return np.asarray(low, dtype=float), np.asarray(high, dtype=float)


@dataclass(frozen=True)
class Exceedance:
    """``P(output > threshold)`` from ``n`` samples.

    Attributes
    ----------
    threshold : float
        [output unit].
    probability : float
        Point estimate ``n_exceed / n`` [-].
    low, high : float
        Confidence interval [-].
    n_exceed, n, n_failed : int
        Exceeding samples (failed ones included with ``failed="exceed"``), samples used, failed samples.
    confidence : float
    method : str
    """

    threshold: float
    probability: float
    low: float
    high: float
    n_exceed: int
    n: int
    n_failed: int
    confidence: float
    method: Interval

    @property
    def compliance(self) -> float:
        """Share of robots meeting the specification, ``1 - probability`` [-]."""
        return 1.0 - self.probability

    def to_xarray(self) -> xr.Dataset:
        """As an :class:`xarray.Dataset`: ``probability``, ``low``, ``high``, ``n_exceed`` at the coordinate
        ``threshold``; attributes ``n``, ``n_failed``, ``confidence``, ``method``."""
        import xarray as xr

        return xr.Dataset({"probability": self.probability, "low": self.low, "high": self.high,
                           "n_exceed": self.n_exceed}, coords={"threshold": self.threshold},
                          attrs={"n": self.n, "n_failed": self.n_failed, "confidence": self.confidence,
                                 "method": self.method})

    def __str__(self) -> str:
        pct = 100.0 * self.confidence
        return (f"P(> {self.threshold:.4g}) = {self.probability:.4f} [{self.low:.4f}, {self.high:.4f}] "
                f"({pct:g} % {self.method}; {self.n_exceed} of {self.n}, {self.n_failed} failed)")


def _counts(values: NDArray[np.float64], thresholds: NDArray[np.float64], failed: str
            ) -> tuple[NDArray[np.int64], int, int]:
    ok = np.isfinite(values)
    n_failed = int(np.count_nonzero(~ok))
    good = np.sort(values[ok])
    # number of valid samples strictly above each threshold
    above = good.size - np.searchsorted(good, thresholds, side="right")
    if failed == "exceed":
        return (above + n_failed).astype(np.int64), int(values.size), n_failed
    return above.astype(np.int64), int(good.size), n_failed


def _check_failed(failed: str, where: str) -> None:
    if failed not in ("exceed", "drop"):
        raise ValueError(f"{where}: failed = {failed!r} is not one of 'exceed', 'drop'")


def exceedance(values: ArrayLike, threshold: float, *, confidence: float = 0.95, method: Interval = "wilson",
               failed: Failed = "exceed") -> Exceedance:
    """``P(output > threshold)`` with a confidence interval from Monte Carlo values of one output.

    Parameters
    ----------
    values : array_like (n,)
        One output per sample [output unit]; NaN marks a failed sample.
    threshold : float
        The specification [output unit], e.g. ``1e-5`` for 10 um.
    confidence : float
        Confidence level of the interval.
    method : {"wilson", "clopper-pearson"}
        See :func:`binomial_interval`.
    failed : {"exceed", "drop"}
        Count failed samples as exceeding (default) or leave them out.

    Returns
    -------
    Exceedance
    """
    _check_failed(failed, "exceedance")
    v = np.asarray(values, dtype=float).ravel()
    t = float(threshold)
    if not math.isfinite(t):
        raise ValueError(f"exceedance: threshold = {threshold!r} must be finite")
    k, n, n_failed = _counts(v, np.array([t]), failed)
    if n == 0:
        raise ValueError("exceedance: no sample to estimate from (every sample failed and failed = 'drop')")
    low, high = binomial_interval(k, n, confidence, method)
    return Exceedance(t, float(k[0] / n), float(low[0]), float(high[0]), int(k[0]), n, n_failed,
                      float(confidence), method)


def exceedance_curve(values: ArrayLike, thresholds: ArrayLike | None = None, *, confidence: float = 0.95,
                     method: Interval = "wilson", failed: Failed = "exceed", n_points: int = 200) -> xr.Dataset:
    """``P(output > t)`` for many thresholds ``t`` (an exceedance curve, 1 - the empirical CDF).

    Parameters
    ----------
    values : array_like (n,)
    thresholds : array_like, optional
        Default: ``n_points`` values spanning the valid samples.
    confidence, method, failed
        As in :func:`exceedance`.
    n_points : int

    Returns
    -------
    xarray.Dataset
        ``probability``, ``low``, ``high``, ``n_exceed`` along ``threshold``; attributes ``n``, ``n_failed``,
        ``confidence``, ``method``, ``failed``.
    """
    import xarray as xr

    _check_failed(failed, "exceedance_curve")
    v = np.asarray(values, dtype=float).ravel()
    if thresholds is None:
        good = v[np.isfinite(v)]
        if good.size == 0:
            raise ValueError("exceedance_curve: every sample failed; give the thresholds")
        lo, hi = float(good.min()), float(good.max())
        pad = 0.05 * (hi - lo) if hi > lo else 0.05 * abs(hi) + 1e-300
        t = np.linspace(lo - pad, hi + pad, int(n_points))
    else:
        t = np.asarray(thresholds, dtype=float).ravel()
    k, n, n_failed = _counts(v, t, failed)
    if n == 0:
        raise ValueError("exceedance_curve: no sample to estimate from")
    low, high = binomial_interval(k, n, confidence, method)
    return xr.Dataset({"probability": ("threshold", k / n), "low": ("threshold", low), "high": ("threshold", high),
                       "n_exceed": ("threshold", k)}, coords={"threshold": t},
                      attrs={"n": n, "n_failed": n_failed, "confidence": float(confidence), "method": method,
                             "failed": failed})


def compliance(result: Any, output: str, thresholds: float | Sequence[float], *, confidence: float = 0.95,
               method: Interval = "wilson", failed: Failed = "exceed") -> xr.Dataset:
    """``P(output > threshold)`` with intervals at every speed of a Monte Carlo study.

    Parameters
    ----------
    result : MonteCarloResult or xarray.Dataset
        A Monte Carlo study (:func:`stewart_uq.montecarlo.monte_carlo`); ``output`` must be one of its
        scalar outputs (variables of dims ``(speed, sample)``).
    output : str
        E.g. ``"peak_position_error"``.
    thresholds : float or sequence of float
        Specifications [output unit].
    confidence, method, failed
        As in :func:`exceedance`.

    Returns
    -------
    xarray.Dataset
        ``probability``, ``low``, ``high``, ``n_exceed`` of dims ``(speed, threshold)``, ``n`` and ``n_failed``
        along ``speed``; attributes ``output``, ``unit``, ``confidence``, ``method``, ``failed`` and the
        study's ``speed_name``.
    """
    import xarray as xr

    from .outputs import OUTPUTS

    _check_failed(failed, "compliance")
    ds = getattr(result, "dataset", result)
    if output not in ds:
        have = [n for n in OUTPUTS if n in ds]
        raise ValueError(f"compliance: output = {output!r} is not in the study; its outputs: {', '.join(have)}")
    t = np.atleast_1d(np.asarray(thresholds, dtype=float))
    if t.ndim != 1 or t.size == 0 or not np.all(np.isfinite(t)):
        raise ValueError(f"compliance: thresholds = {thresholds!r} must be one or more finite numbers")
    speeds = np.asarray(ds["speed"].values)
    vals = np.asarray(ds[output].transpose("speed", "sample").values, dtype=float)
    prob = np.empty((speeds.size, t.size))
    low, high = np.empty_like(prob), np.empty_like(prob)
    kk = np.empty(prob.shape, dtype=np.int64)
    n_used = np.empty(speeds.size, dtype=np.int64)
    n_fail = np.empty(speeds.size, dtype=np.int64)
    for i in range(speeds.size):
        k, n, nf = _counts(vals[i], t, failed)
        if n == 0:
            raise ValueError(f"compliance: every sample failed at speed {speeds[i]:g} (failed = 'drop')")
        lo, hi = binomial_interval(k, n, confidence, method)
        prob[i], low[i], high[i], kk[i], n_used[i], n_fail[i] = k / n, lo, hi, k, n, nf
    dims = ("speed", "threshold")
    unit = OUTPUTS[output].unit if output in OUTPUTS else ""
    return xr.Dataset(
        {"probability": (dims, prob), "low": (dims, low), "high": (dims, high), "n_exceed": (dims, kk),
         "n": ("speed", n_used), "n_failed": ("speed", n_fail)},
        coords={"speed": speeds, "threshold": t},
        attrs={"output": output, "unit": unit, "confidence": float(confidence), "method": method, "failed": failed,
               "speed_name": str(ds.attrs.get("speed_name", "speed")),
               "trajectory_kind": str(ds.attrs.get("trajectory_kind", "")), "n_samples": int(ds.sizes["sample"])},
    )
