"""What-if without new runs: the effect of changing a tolerance, by reweighting stored Monte Carlo samples.

A Monte Carlo study drew its ``n`` robots ``x_r`` from the densities ``p_j`` of its uncertain parameters.  Scaling
the spread of some of them (one tolerance, or a group such as every base joint) by a factor ``f`` changes their
densities to ``q_j``; any statistic under the new law is a weighted statistic of the *same* runs, with the
likelihood ratios

    w_r = prod_{j changed} q_j(x_rj) / p_j(x_rj)

(importance sampling with the old law as proposal).  The estimates are self-normalised: mean ``sum w y / sum w``,
standard deviation ``sqrt(sum w (y - mean)^2 / sum w)``, exceedance ``sum w [y > t] / sum w``.  Their precision is
that of ``ESS = (sum w)^2 / sum w^2`` independent samples (Kish's effective sample size), reported with every
estimate; below ``min_ess`` the estimate is refused (:class:`LowEffectiveSampleSize`).

Limits (checked, with a message):

- a bounded law (``low``/``high``) cannot be relaxed: the new law has mass where no sample was drawn;
- a normal law relaxed by ``f >= sqrt(2)`` gives weights of infinite variance (``E[w^2] = 1 / (f^2 sqrt(2/f^2 - 1))``
  per parameter is finite only for ``f < sqrt(2)``): refused;
- tightening many parameters at once shrinks the ESS geometrically (``E[w^2]`` multiplies over the parameters:
  halving 6 normal tolerances leaves ESS ~ n / 12): the ESS tells.

References
----------
.. [1] A. B. Owen (2013), "Monte Carlo theory, methods and examples", ch. 9 (importance sampling,
   self-normalised estimates, effective sample size).
.. [2] L. Kish (1965), "Survey sampling", Wiley (effective sample size of weighted samples).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import stats

from .compliance import binomial_interval
from .uncertainty import UncertainParameter, UncertaintyModel, expand_parameter_names

if TYPE_CHECKING:
    import xarray as xr

__all__ = ["MIN_ESS", "LowEffectiveSampleSize", "WhatIf", "effective_sample_size", "log_pdf", "scaled_model",
           "tolerance_table", "weights", "what_if"]

#: Default smallest effective sample size an estimate is given for.
MIN_ESS = 30.0
_SQRT3 = math.sqrt(3.0)
_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)


class LowEffectiveSampleSize(ValueError):
    """A what-if estimate refused: too few effective samples (or an impossible change)."""


def log_pdf(param: UncertainParameter, mean: float, x: ArrayLike) -> NDArray[np.float64]:
    """Log density of an uncertain parameter's law at physical values ``x`` [log of 1 / field unit].

    Parameters
    ----------
    param : UncertainParameter
    mean : float
        Its resolved mean ``a0`` [field unit] (:meth:`UncertaintyModel.means`).
    x : array_like
        Values [field unit].

    Returns
    -------
    ndarray
        ``log p(x)``; ``-inf`` outside the support.  The law is the one :meth:`UncertainParameter.ppf` samples.
    """
    xa = np.asarray(x, dtype=float)
    a0 = float(mean)
    if param.low is not None and param.high is not None:
        lo, hi = param.low, param.high
        if param.distribution == "uniform":
            return np.asarray(stats.uniform(lo, hi - lo).logpdf(xa), dtype=float)
        sd = (param.std if param.std is not None else
              a0 * param.dispersion if param.dispersion is not None else (hi - lo) / (2.0 * float(param.truncation or 3.0)))
        sd = abs(float(sd))
        return np.asarray(stats.truncnorm((lo - a0) / sd, (hi - a0) / sd, loc=a0, scale=sd).logpdf(xa), dtype=float)
    if param.distribution == "lognormal":
        if param.dispersion is not None:
            cv = param.dispersion
        else:
            assert param.std is not None  # one spread is given (checked on construction)
            cv = float(param.std) / a0
        s2 = math.log1p(cv * cv)
        return np.asarray(stats.lognorm(s=math.sqrt(s2), scale=math.exp(math.log(a0) - 0.5 * s2)).logpdf(xa),
                          dtype=float)
    if param.dispersion is not None:
        sd = abs(a0 * param.dispersion)
    else:
        assert param.std is not None  # one spread is given (checked on construction)
        sd = abs(float(param.std))
    if param.distribution == "normal":
        z: NDArray[np.float64] = (xa - a0) / sd
        return -0.5 * z * z - math.log(sd) - _HALF_LOG_2PI  # scipy.stats.norm(a0, sd).logpdf, without its overhead
    if param.distribution == "uniform":
        inside = np.abs(xa - a0) <= _SQRT3 * sd
        return np.where(inside, -math.log(2.0 * _SQRT3 * sd), -np.inf)
    c = float(param.truncation or 3.0)
    return np.asarray(stats.truncnorm(-c, c, loc=a0, scale=sd).logpdf(xa), dtype=float)


def _expand(model: UncertaintyModel, key: str, groups: Mapping[str, Sequence[str]] | None) -> list[str]:
    if groups is not None and key in groups:
        names: list[str] = []
        for m in groups[key]:
            names += [e for e in (expand_parameter_names(m) or (m,)) if e not in names]
    else:
        names = list(expand_parameter_names(key)) or [key]
    missing = [n for n in names if n not in model.names]
    if missing:
        raise ValueError(f"what-if: {key!r} names {', '.join(missing)}, which {'is' if len(missing) == 1 else 'are'} "
                         f"not among the uncertain parameters ({', '.join(model.names)})")
    return names


def _factors(model: UncertaintyModel, changes: Mapping[str, float],
             groups: Mapping[str, Sequence[str]] | None) -> dict[str, float]:
    out: dict[str, float] = {}
    for key, f in changes.items():
        fv = float(f)
        if not (math.isfinite(fv) and fv > 0.0):
            raise ValueError(f"what-if: the factor of {key!r} = {f!r} is outside the allowed range (0, inf)")
        for name in _expand(model, str(key), groups):
            if name in out:
                raise ValueError(f"what-if: {name} is changed twice (by {key!r} and an earlier key)")
            out[name] = fv
    return out


def scaled_model(model: UncertaintyModel, changes: Mapping[str, float],
                 groups: Mapping[str, Sequence[str]] | None = None) -> UncertaintyModel:
    """The model with the spreads of some parameters scaled: what a rerun with the changed tolerances draws from.

    Parameters
    ----------
    model : UncertaintyModel
    changes : mapping
        ``{parameter, shorthand (b*_xyz) or group name: factor}`` [-]; ``0.5`` halves the tolerance.
    groups : mapping, optional
        Named groups of parameters (as ``[sensitivity.groups]``).
    """
    factors = _factors(model, changes, groups)
    params = tuple(p.scaled(factors[p.name]) if p.name in factors else p for p in model.parameters)
    return UncertaintyModel(params, model.base)


def weights(model: UncertaintyModel, values: ArrayLike, changes: Mapping[str, float],
            groups: Mapping[str, Sequence[str]] | None = None) -> NDArray[np.float64]:
    """Likelihood ratios ``w_r = prod_j q_j(x_rj) / p_j(x_rj)`` of the changed parameters.

    Parameters
    ----------
    model : UncertaintyModel
        The law the samples were drawn from.
    values : array_like (n, k)
        The physical values of the samples, columns in ``model.names`` order [field units].
    changes, groups
        As in :func:`scaled_model`.

    Returns
    -------
    ndarray (n,)
        Non-negative weights (mean 1 in expectation).

    Raises
    ------
    LowEffectiveSampleSize
        A change the stored samples cannot represent (relaxing a bounded law, a normal by ``f >= sqrt(2)``).
    """
    x = np.asarray(values, dtype=float)
    if x.ndim != 2 or x.shape[1] != model.k:
        raise ValueError(f"what-if: values must have shape (n, {model.k}), got {x.shape}")
    factors = _factors(model, changes, groups)
    means = model.means
    logw = np.zeros(x.shape[0])
    for j, p in enumerate(model.parameters):
        f = factors.get(p.name)
        if f is None or f == 1.0:
            continue
        if f > 1.0 and p.bounded:
            raise LowEffectiveSampleSize(
                f"what-if: {p.name} has a bounded law [{p.low:g}, {p.high:g}] {p.unit}; relaxing it by {f:g} puts "
                "mass where no sample was drawn: rerun with the wider tolerance")
        if f >= math.sqrt(2.0) and p.distribution in ("normal", "lognormal") and not p.bounded:
            raise LowEffectiveSampleSize(
                f"what-if: relaxing the {p.distribution} law of {p.name} by {f:g} >= sqrt(2) gives likelihood ratios "
                "of infinite variance (no reliable estimate): use a factor below 1.41 or rerun")
        new = p.scaled(f)
        logw += log_pdf(new, means[j], x[:, j]) - log_pdf(p, means[j], x[:, j])
    return np.exp(logw)


def effective_sample_size(w: ArrayLike) -> float:
    """Kish's effective sample size ``(sum w)^2 / sum w^2`` of weights [-]."""
    wa = np.asarray(w, dtype=float)
    s2 = float(np.sum(wa * wa))
    return float(np.sum(wa)) ** 2 / s2 if s2 > 0 else 0.0


@dataclass(frozen=True)
class WhatIf:
    """The estimated effect of a tolerance change on one output.

    Attributes
    ----------
    changes : dict
        ``{parameter: factor}`` applied (groups and shorthands expanded).
    mean, std : float
        Output mean and standard deviation under the changed law [output unit] (finite outputs).
    mean_se : float
        Standard error of ``mean`` (delta method of the self-normalised estimate,
        ``sqrt(sum w^2 (y - mean)^2) / sum w``) [output unit].
    base_mean, base_std : float
        The same for the stored law (unweighted).
    thresholds : ndarray
        [output unit].
    probability, low, high : ndarray
        ``P(output > t)`` under the changed law; the interval is the wider of the Wilson interval on ``ess``
        samples and the delta-method normal interval of the self-normalised estimate [-].
    base_probability : ndarray
        Under the stored law [-].
    ess : float
        Effective sample size; ``n``: stored samples; ``n_failed``: failed ones (counted as exceeding).
    """

    changes: dict[str, float]
    mean: float
    std: float
    mean_se: float
    base_mean: float
    base_std: float
    thresholds: NDArray[np.float64]
    probability: NDArray[np.float64]
    low: NDArray[np.float64]
    high: NDArray[np.float64]
    base_probability: NDArray[np.float64]
    ess: float
    n: int
    n_failed: int

    def to_xarray(self) -> xr.Dataset:
        """As an :class:`xarray.Dataset`: ``probability``, ``low``, ``high``, ``base_probability`` along
        ``threshold``; the moments, ``ess``, ``n``, ``n_failed`` and the changes (``factor_<parameter>``) as
        attributes."""
        import xarray as xr

        th = ("threshold",)
        return xr.Dataset(
            {"probability": (th, self.probability), "low": (th, self.low), "high": (th, self.high),
             "base_probability": (th, self.base_probability)}, coords={"threshold": self.thresholds},
            attrs={"mean": self.mean, "std": self.std, "mean_se": self.mean_se, "base_mean": self.base_mean,
                   "base_std": self.base_std, "ess": self.ess, "n": self.n, "n_failed": self.n_failed,
                   **{f"factor_{k}": float(v) for k, v in self.changes.items()}})


def what_if(model: UncertaintyModel, values: ArrayLike, y: ArrayLike, changes: Mapping[str, float], *,
            thresholds: float | Sequence[float] = (), groups: Mapping[str, Sequence[str]] | None = None,
            min_ess: float = MIN_ESS, confidence: float = 0.95) -> WhatIf:
    """Mean, spread and exceedance probability of an output after changing tolerances, without new runs.

    Parameters
    ----------
    model : UncertaintyModel
        The law the Monte Carlo samples were drawn from.
    values : array_like (n, k)
        Their physical values (a Monte Carlo dataset's ``values``) [field units].
    y : array_like (n,)
        The output of every sample (NaN: failed; it counts as exceeding every threshold) [output unit].
    changes : mapping
        ``{parameter, shorthand or group: factor}``; 0.5 halves a tolerance, 1.2 relaxes it by 20 %.
    thresholds : float or sequence
        Specifications for the exceedance probability [output unit].
    groups : mapping, optional
        Named groups usable in ``changes``.
    min_ess : float
        Refuse below this effective sample size (default 30).
    confidence : float
        Of the Wilson intervals.

    Returns
    -------
    WhatIf

    Raises
    ------
    LowEffectiveSampleSize
        ``ess < min_ess`` or a change the samples cannot represent.
    """
    w = weights(model, values, changes, groups)
    ya = np.asarray(y, dtype=float).ravel()
    if ya.shape[0] != w.shape[0]:
        raise ValueError(f"what-if: y has {ya.shape[0]} values for {w.shape[0]} samples")
    ess = effective_sample_size(w)
    desc = ", ".join(f"{k} x {float(v):g}" for k, v in changes.items())
    if not ess >= min_ess:
        raise LowEffectiveSampleSize(
            f"what-if ({desc}): effective sample size {ess:.1f} of {w.size} samples is below min_ess = {min_ess:g}; "
            "the stored samples cannot represent this change: use a factor closer to 1, fewer parameters, or rerun")
    ok = np.isfinite(ya)
    wo = w[ok]
    m = float(np.sum(wo * ya[ok]) / np.sum(wo))
    sd = float(np.sqrt(np.sum(wo * (ya[ok] - m) ** 2) / np.sum(wo)))
    # delta-method standard error of a self-normalised estimate: sqrt(sum w^2 (y - m)^2) / sum w (Owen, 9.2)
    mean_se = float(np.sqrt(np.sum(wo * wo * (ya[ok] - m) ** 2)) / np.sum(wo))
    t = np.atleast_1d(np.asarray(thresholds, dtype=float))
    exceed = (~ok)[:, None] | (np.where(ok, ya, -np.inf)[:, None] > t[None, :])
    sw = float(np.sum(w))
    p = (w @ exceed) / sw
    base_p = exceed.mean(axis=0)
    if t.size:
        # the wider of the Wilson interval on ESS samples and the delta-method normal interval
        low, high = binomial_interval(np.clip(p, 0.0, 1.0) * ess, ess, confidence, "wilson")
        se_p = np.sqrt(np.sum((w * w)[:, None] * (exceed - p[None, :]) ** 2, axis=0)) / sw
        z = float(stats.norm.ppf(0.5 + confidence / 2.0))
        low = np.clip(np.minimum(low, p - z * se_p), 0.0, 1.0)
        high = np.clip(np.maximum(high, p + z * se_p), 0.0, 1.0)
    else:
        low = high = np.empty(0)
    return WhatIf(changes=_factors(model, changes, groups), mean=m, std=sd, mean_se=mean_se,
                  base_mean=float(np.mean(ya[ok])), base_std=float(np.std(ya[ok])), thresholds=t,
                  probability=np.asarray(p, dtype=float), low=np.asarray(low), high=np.asarray(high),
                  base_probability=np.asarray(base_p, dtype=float), ess=ess, n=int(w.size),
                  n_failed=int(np.count_nonzero(~ok)))


def tolerance_table(model: UncertaintyModel, values: ArrayLike, y: ArrayLike, threshold: float,
                    candidates: Mapping[str, Sequence[str]] | Sequence[str], *, tighten: float = 0.8,
                    relax: float = 1.2, min_ess: float = MIN_ESS, confidence: float = 0.95) -> xr.Dataset:
    """Which tolerance to tighten for the largest gain, and which to relax at the smallest cost.

    For every candidate (a parameter, shorthand or named group) the exceedance probability of ``threshold`` is
    re-estimated with its tolerance scaled by ``tighten`` and by ``relax`` (:func:`what_if`).

    Parameters
    ----------
    model, values, y
        As in :func:`what_if`.
    threshold : float
        The specification [output unit].
    candidates : mapping of name to members, or sequence of names / shorthands
        The tolerances to try, e.g. ``{"base": ["b*"], "platform": ["p*"], "encoders": ["dq*"]}``.
    tighten, relax : float
        The factors tried (default 0.8 and 1.2: a group of ``m`` normal tolerances scaled by ``f`` keeps
        ``ESS ~ n / (f^2 sqrt(2 / f^2 - 1))^-m``, about ``n / 1.07^m`` at 0.8 and ``n / 1.11^m`` at 1.2).
    min_ess, confidence
        As in :func:`what_if`; a refused estimate is NaN with its ESS reported.

    Returns
    -------
    xarray.Dataset
        Along ``candidate``: ``p_tighten``, ``p_tighten_low``, ``p_tighten_high``, ``ess_tighten``, ``std_tighten``,
        ``gain`` (= base - p_tighten), the same for ``relax`` and ``cost`` (= p_relax - base), and ``rank_tighten``
        (1 = the largest gain) and ``rank_relax`` (1 = the smallest cost), 0 for a refused estimate; attributes ``base_probability``,
        ``base_std``, ``threshold``, ``tighten``, ``relax``, ``n``, ``min_ess``.
    """
    import xarray as xr

    groups = dict(candidates) if isinstance(candidates, Mapping) else {str(c): [str(c)] for c in candidates}
    names = list(groups)
    cols: dict[str, list[float]] = {k: [] for k in (
        "p_tighten", "p_tighten_low", "p_tighten_high", "ess_tighten", "std_tighten",
        "p_relax", "p_relax_low", "p_relax_high", "ess_relax", "std_relax")}
    ya = np.asarray(y, dtype=float)
    base = what_if(model, values, ya, {}, thresholds=[threshold], min_ess=0.0)
    for name in names:
        for tag, f in (("tighten", tighten), ("relax", relax)):
            try:
                r = what_if(model, values, ya, {name: f}, thresholds=[threshold], groups=groups, min_ess=min_ess,
                            confidence=confidence)
                vals = [float(r.probability[0]), float(r.low[0]), float(r.high[0]), r.ess, r.std]
            except LowEffectiveSampleSize:
                w = None
                try:
                    w = weights(model, values, {name: f}, groups)
                except LowEffectiveSampleSize:
                    pass
                ess = effective_sample_size(w) if w is not None else float("nan")
                vals = [math.nan, math.nan, math.nan, ess, math.nan]
            for key, v in zip(("p", "p_low", "p_high", "ess", "std"), vals, strict=True):
                cols[key.replace("p", f"p_{tag}", 1) if key.startswith("p") else f"{key}_{tag}"].append(v)
    base_p = float(base.probability[0])
    gain = base_p - np.asarray(cols["p_tighten"])
    cost = np.asarray(cols["p_relax"]) - base_p

    def rank(v: NDArray[np.float64], descending: bool) -> NDArray[np.int64]:
        # 1 = best; 0 for a refused (NaN) estimate
        key = np.where(np.isfinite(v), -v if descending else v, np.inf)
        order = np.argsort(key, kind="stable")
        out = np.empty(v.size, dtype=np.int64)
        out[order] = np.arange(1, v.size + 1)
        return np.where(np.isfinite(v), out, 0)

    data: dict[str, Any] = {k: ("candidate", np.asarray(v, dtype=float)) for k, v in cols.items()}
    data["gain"] = ("candidate", gain)
    data["cost"] = ("candidate", cost)
    data["rank_tighten"] = ("candidate", rank(gain, True))
    data["rank_relax"] = ("candidate", rank(cost, False))
    data["members"] = ("candidate", [" ".join(_expand(model, n, groups)) for n in names])
    return xr.Dataset(data, coords={"candidate": names},
                      attrs={"base_probability": base_p, "base_std": base.base_std, "base_mean": base.base_mean,
                             "threshold": float(threshold), "tighten": float(tighten), "relax": float(relax),
                             "n": base.n, "n_failed": base.n_failed, "min_ess": float(min_ess),
                             "confidence": float(confidence)})
