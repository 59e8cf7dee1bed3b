"""Sobol indices along the trajectory: when during the motion each parameter matters.

The Sobol runs of a sensitivity study (:func:`stewart_uq.sensitivity.robot_sensitivity` with
``series=True``) keep the time series of every run, at every ``series_stride``-th output time: the joint
(leg-length) errors ``e_j(t)`` [m] and the leg forces ``F_j(t)`` [N], ``j = 1..6``.  Every output time and
leg is then a scalar output of the same pick-freeze design, and :func:`pointwise_indices` applies the
estimators of :mod:`stewart_uq.sobol_indices` to all of them at once (no new simulation):

- total effect (Jansen 1999): ``S_Ti(t) = mean((f_A - f_i)^2) / (2 V(t))``;
- first order (Saltelli et al. 2010, scheme ``"first-and-total"``): ``S_i(t) = mean(f_B (f_i - f_A)) / V(t)``,

with the outputs centred by the mean of the valid evaluations and ``V(t)`` the ``ddof = 0`` variance of
``f_A`` (or of ``[f_A, f_B]``), exactly as :func:`stewart_uq.sobol_indices.analyze` does for one output.  Three
quantities are analysed: ``error`` (per leg), ``error_norm`` (the Euclidean norm over the six legs,
``|e(t)| = sqrt(sum_j e_j(t)^2)`` [m]) and ``force`` (per leg).  Where the output does not vary across the
runs (``V(t)`` below ``(1e-10 * scale)^2``, e.g. a zero error at the start), the indices are NaN.

No intervals are computed along the trajectory (a bootstrap per time and leg would cost more than the
analysis of the scalar outputs); the bootstrap half-widths of the scalar output bound their precision at
the same sample size.

References
----------
.. [1] ``docs/validation.md``, section "Indices along the trajectory" (validation on the time-dependent
   linear model of :func:`stewart_uq.testing.linear_time_model`).
.. [2] A. Saltelli et al., Comput. Phys. Commun. 181 (2010) 259-270; M. J. W. Jansen, Comput. Phys. Commun.
   117 (1999) 35-43.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    import xarray as xr
    from matplotlib.figure import Figure, SubFigure

    from .sobol_indices import SobolDesign

__all__ = ["QUANTITIES", "TrajectoryIndices", "pointwise_indices", "trajectory_indices"]

#: Quantities analysed along the trajectory, with their unit.
QUANTITIES: dict[str, str] = {"error": "m", "error_norm": "m", "force": "N"}
# Largest number of values of the temporaries of one pass of pointwise_indices.
_BLOCK = 2**22


def pointwise_indices(design: SobolDesign, y: ArrayLike) -> dict[str, Any]:
    """Sobol indices of many outputs of one design at once.

    Parameters
    ----------
    design : SobolDesign
        The evaluated pick-freeze design (with the individual blocks ``A_B^(i)``; group blocks, if any, only
        take part in the choice of valid rows).
    y : array_like, shape (design.n_evaluations, m)
        ``m`` outputs of every evaluation, rows in the order of :attr:`SobolDesign.X`; a non-finite value
        drops its whole pick-freeze row (for every output, so that all outputs use the same rows).

    Returns
    -------
    dict
        ``total`` (m, k), ``first`` (m, k) or ``None`` (scheme ``"total"``), ``variance`` (m,)
        [output unit^2], ``n_valid`` (rows used).
    """
    arr = np.asarray(y, dtype=float)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[0] != design.n_evaluations:
        raise ValueError(f"pointwise_indices: y must have shape ({design.n_evaluations}, m), got {arr.shape}")
    n, k, nb = design.n, design.k, design.n_blocks
    if getattr(design, "k_blocks", k) != k:
        raise ValueError("pointwise_indices: the design has no A_B^(i) block per input (individual = False); the "
                         "indices along the trajectory need the individual indices")
    blocks = arr.reshape(nb, n, arr.shape[1])
    valid = np.all(np.isfinite(blocks), axis=(0, 2))
    if int(valid.sum()) < 2:
        raise ValueError(f"pointwise_indices: only {int(valid.sum())} of {n} pick-freeze rows are finite")
    blocks = blocks[:, valid]
    rows, m = blocks.shape[1], blocks.shape[2]
    first_total = design.scheme == "first-and-total"
    total = np.empty((m, k))
    first = np.empty((m, k)) if first_total else None
    variance = np.empty(m)
    step = max(1, _BLOCK // max(1, nb * rows))  # columns per pass: bounded temporaries
    for c0 in range(0, m, step):
        cols = slice(c0, min(c0 + step, m))
        blk = blocks[:, :, cols]
        evaluated = blk if first_total else blk[: k + 1]
        centre = evaluated.mean(axis=(0, 1))
        y_a = blk[0] - centre
        y_ab = blk[1 : k + 1] - centre  # (k, rows, columns)
        y_b = blk[k + 1] - centre if first_total else None
        base = y_a if y_b is None else np.concatenate([y_a, y_b])
        var = np.var(base, axis=0)
        scale = np.maximum(np.abs(centre), np.sqrt(np.mean(base**2, axis=0)))
        flat = ~(var > (1e-10 * np.maximum(scale, np.finfo(float).tiny)) ** 2)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (0.5 * (y_a[None] - y_ab) ** 2).mean(axis=1).T / var[:, None]
            t[flat] = np.nan
            total[cols] = t
            if first is not None and y_b is not None:
                f = (y_b[None] * (y_ab - y_a[None])).mean(axis=1).T / var[:, None]
                f[flat] = np.nan
                first[cols] = f
        variance[cols] = var
    return {"total": total, "first": first, "variance": variance, "n_valid": int(valid.sum())}


@dataclass(frozen=True, eq=False)
class TrajectoryIndices:
    """Sobol indices of the joint errors and leg forces at every kept output time.

    Attributes
    ----------
    time : ndarray, shape (n_t,)
        Output times [s].
    names : tuple of str
        Parameter names (k).
    total : dict of str to ndarray
        ``"error"`` and ``"force"``: shape (n_t, 6, k); ``"error_norm"``: (n_t, k) [-].
    first : dict of str to ndarray or None
        The same shapes; ``None`` for the scheme ``"total"``.
    variance : dict of str to ndarray
        Output variance, (n_t, 6) or (n_t,) [m^2 or N^2].
    q_desired : ndarray, shape (n_t, 6)
        Reference leg lengths [m].
    desired_path : ndarray, shape (n_t, 3)
        Reference platform position [m].
    n_valid : int
        Pick-freeze rows used (rows with a failed run are dropped).
    stride : int
        Every ``stride``-th output time of the simulation is kept.
    """

    time: NDArray[np.float64]
    names: tuple[str, ...]
    total: dict[str, NDArray[np.float64]]
    first: dict[str, NDArray[np.float64]] | None
    variance: dict[str, NDArray[np.float64]]
    q_desired: NDArray[np.float64]
    desired_path: NDArray[np.float64]
    n_valid: int
    stride: int

    def to_xarray(self) -> xr.Dataset:
        """Variables ``along_{error,error_norm,force}_{total,first,variance}`` on dims ``series_time``, ``leg``,
        ``parameter``, and the reference motion ``along_q_desired`` and ``along_desired_path``."""
        import xarray as xr

        data: dict[str, Any] = {}
        for q, unit in QUANTITIES.items():
            dims = ("series_time", "parameter") if q == "error_norm" else ("series_time", "leg", "parameter")
            data[f"along_{q}_total"] = (dims, self.total[q], {"units": "-", "long_name": f"total-effect index of {q}"})
            if self.first is not None:
                data[f"along_{q}_first"] = (dims, self.first[q], {"units": "-",
                                                                   "long_name": f"first-order index of {q}"})
            data[f"along_{q}_variance"] = (dims[:-1], self.variance[q], {"units": f"{unit}^2"})
        data["along_q_desired"] = (("series_time", "leg"), self.q_desired, {"units": "m"})
        data["along_desired_path"] = (("series_time", "xyz"), self.desired_path, {"units": "m"})
        return xr.Dataset(data, coords={"series_time": self.time, "leg": np.arange(1, 7),
                                        "parameter": list(self.names), "xyz": ["x", "y", "z"]},
                          attrs={"along_n_valid": self.n_valid, "along_stride": self.stride})

    def indices(self, quantity: str = "error_norm", index: str = "total", leg: int | None = None
                ) -> NDArray[np.float64]:
        """Indices of one quantity, shape (n_t, k): ``leg`` (1..6) of ``error``/``force``, or the norm.

        Raises
        ------
        ValueError
            Unknown ``quantity``/``index``, a missing or out-of-range ``leg``, or first-order indices of a
            ``"total"`` design.
        """
        if quantity not in QUANTITIES:
            raise ValueError(f"quantity = {quantity!r} is not one of {', '.join(QUANTITIES)}")
        if index not in ("total", "first"):
            raise ValueError(f"index = {index!r} is not 'total' or 'first'")
        src = self.total if index == "total" else self.first
        if src is None:
            raise ValueError("index = 'first' needs a 'first-and-total' design")
        arr = src[quantity]
        if quantity == "error_norm":
            return arr
        if leg is None or not 1 <= int(leg) <= 6:
            raise ValueError(f"leg = {leg!r} is outside the allowed range [1, 6] (needed for {quantity!r})")
        return arr[:, int(leg) - 1]

    def summary(self) -> str:
        """One line per parameter: mean over time and peak (with its time) of its index of the error norm.

        First-order indices for a ``"first-and-total"`` design, total effects otherwise.
        """
        import warnings

        which = "first" if self.first is not None else "total"
        s = self.indices("error_norm", which)
        name = "first-order" if which == "first" else "total-effect"
        lines = [f"{name} indices of the norm of the joint errors along the motion ({self.time.size} times, every "
                 f"{self.stride}th output): mean over time, peak [at t]"]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            for j, par in enumerate(self.names):
                col = s[:, j]
                if not np.any(np.isfinite(col)):
                    lines.append(f"  {par:>10}: undefined (no variance)")
                    continue
                i = int(np.nanargmax(col))
                lines.append(f"  {par:>10}: {np.nanmean(col):.3f}, peak {col[i]:.3f} at t = {self.time[i]:.3f} s")
        return "\n".join(lines)

    def plot(self, quantity: str = "error_norm", *, index: str = "total", leg: int | None = None,
             title: str | None = None) -> Figure | SubFigure:
        """Stacked indices against time above the reference motion (:func:`stewart_uq.plots.plot_indices_along`)."""
        from .plots import plot_indices_along

        return plot_indices_along(self, quantity=quantity, index=index, leg=leg, title=title)


def trajectory_indices(design: SobolDesign, series: dict[str, NDArray[np.float64]], ok: NDArray[np.bool_],
                       names: tuple[str, ...], stride: int) -> TrajectoryIndices:
    """The indices along the trajectory from the kept series of the Sobol runs.

    Parameters
    ----------
    design : SobolDesign
    series : dict
        ``error`` and ``forces`` of shape (n_evaluations, n_t, 6) [m, N], ``time`` (n_t,) [s], ``q_desired``
        (n_t, 6) [m] and ``desired_path`` (n_t, 3) [m].
    ok : ndarray of bool, shape (n_evaluations,)
        Runs that succeeded (the others drop their pick-freeze row).
    names : tuple of str
    stride : int
    """
    err = np.where(ok[:, None, None], series["error"], np.nan)
    frc = np.where(ok[:, None, None], series["forces"], np.nan)
    n_ev, n_t, _ = err.shape
    norm = np.sqrt(np.sum(err**2, axis=2))
    both = pointwise_indices(design, np.concatenate([err.reshape(n_ev, -1), norm, frc.reshape(n_ev, -1)], axis=1))
    k = design.k
    sl = {"error": slice(0, 6 * n_t), "error_norm": slice(6 * n_t, 7 * n_t), "force": slice(7 * n_t, 13 * n_t)}

    def shape(a: NDArray[np.float64], q: str) -> NDArray[np.float64]:
        part = a[sl[q]]
        return part.reshape(n_t, k) if q == "error_norm" else part.reshape(n_t, 6, k)

    def shape_v(a: NDArray[np.float64], q: str) -> NDArray[np.float64]:
        part = a[sl[q]]
        return part if q == "error_norm" else part.reshape(n_t, 6)

    total = {q: shape(both["total"], q) for q in QUANTITIES}
    first = None if both["first"] is None else {q: shape(both["first"], q) for q in QUANTITIES}
    variance = {q: shape_v(both["variance"], q) for q in QUANTITIES}
    return TrajectoryIndices(time=np.asarray(series["time"], dtype=float), names=tuple(names), total=total,
                             first=first, variance=variance, q_desired=np.asarray(series["q_desired"]),
                             desired_path=np.asarray(series["desired_path"]), n_valid=both["n_valid"],
                             stride=int(stride))
