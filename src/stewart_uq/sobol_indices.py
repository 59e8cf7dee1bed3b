"""Variance-based (Sobol') sensitivity analysis of a vectorised model.

This module is independent of the robot: it estimates first-order and
total-effect Sobol' indices of any scalar output ``y = f(x)`` of ``k``
independent uncertain inputs, with bootstrap confidence intervals.

Workflow
--------
The one-call interface is :func:`sobol`.  It is split into three steps that
can be used separately, for instance to evaluate an expensive model in chunks
or on a cluster:

1. :func:`sobol_design` draws the unit-cube pick-freeze design
   (a :class:`SobolDesign`);
2. :meth:`SobolDesign.physical` maps it to physical parameter values through
   the input distributions, and :func:`evaluate_design` calls the model on it;
3. :func:`analyze` computes the indices from the model outputs (a
   :class:`SobolResult`); :func:`index_convergence` repeats the analysis on
   nested prefixes of the design (a :class:`SobolConvergence`).

:func:`evaluate_design` (and :func:`sobol`) run the batches of rows on any
executor of :mod:`stewart_uq.runner` (threads, processes, Dask) and
checkpoint them in a folder (a rerun evaluates only the batches it lacks);
the outputs are the same bits whatever the executor.

Design
------
Two ``(n, k)`` matrices ``A`` and ``B`` of independent unit-cube samples are
drawn (the two halves of one ``2k``-dimensional sample), and ``A_B^(i)`` is
``A`` with its column ``i`` replaced by column ``i`` of ``B`` [1]_.  The model
is evaluated on the stacked matrix ``[A; A_B^(1); ...; A_B^(k)]`` (scheme
``"total"``, ``N = n (k + 1)`` evaluations, as in the paper), with ``B``
appended for the scheme ``"first-and-total"`` (``N = n (k + 2)``).

Estimators
----------
With ``f_A = f(A)``, ``f_B = f(B)``, ``f_i = f(A_B^(i))`` (row-wise):

* total effect, Jansen (1999) [2]_, as recommended in [1]_ (Table 2, f):
  ``S_Ti = mean((f_A - f_i)^2) / (2 V)``;
* first order, Saltelli et al. (2010) [1]_ (Table 2, b):
  ``S_i = mean(f_B (f_i - f_A)) / V``.

``V`` is the (biased, ``ddof = 0``) sample variance of ``f_A`` for the scheme
``"total"`` and of the concatenation ``[f_A, f_B]`` for ``"first-and-total"``.
Before estimation the outputs are centred by the mean of all valid
evaluations; this does not change ``S_Ti`` or ``V`` but reduces the variance
of the first-order estimator for outputs with a large mean.  With these
conventions the indices are identical (to rounding) to those of
``SALib.analyze.sobol.analyze(..., calc_second_order=False)`` [4]_ on the same
evaluations.

Groups of inputs
----------------
``groups={"name": [parameter names]}`` adds, for each group ``u``, the block
``A_B^(u)``: ``A`` with the columns of the *whole group* taken from ``B``.
The same two estimators applied to ``f(A_B^(u))`` give the closed first-order
index ``S_u^c = V_u^c / V`` (the variance of ``E[y | x_u]``, which includes
the interactions within the group) and the total index
``S_Tu = 1 - V_~u^c / V`` of the group.  The cost is ``n`` evaluations per
group: ``n (k + 2 + g)`` with the single inputs, ``n (g + 2)`` for a design
of groups only (``individual=False``), whatever the number ``k`` of inputs
in the groups.  The group indices are in ``result.groups``; a row is dropped
if any of its evaluations (single-input or group blocks) failed.

Confidence intervals
--------------------
The ``n`` rows of the design are resampled with replacement (the same row
index for ``A``, every ``A_B^(i)`` and ``B``, so the pick-freeze pairing is
kept) [3]_.  The reported half-width is ``conf = z * std(bootstrap estimates)``
with ``z = Phi^-1(1/2 + confidence/2)``, the normal-approximation interval
``estimate +- conf`` used by SALib; the bootstrap percentile interval is
also returned.

Failed evaluations
------------------
A non-finite output (NaN or +-inf, for instance a diverged simulation) makes
its whole pick-freeze row ``r`` unusable: row ``r`` of ``A``, of every
``A_B^(i)`` and of ``B`` is dropped for every index, the counts are reported
in the result and a :class:`FailedEvaluationWarning` is issued.  Dropping
rows is unbiased only if failures are independent of the inputs; a large
failure rate should be investigated rather than ignored.

Randomness
----------
No global random state is used.  Every function that draws random numbers
requires an explicit ``seed``: an ``int >= 0`` or a
:class:`numpy.random.Generator`.  An integer seed gives independent streams
for the design (:func:`sobol_design`) and for the bootstrap (:func:`analyze`)
through :class:`numpy.random.SeedSequence` children, so that
``sobol(..., seed=s)`` equals ``analyze(sobol_design(..., seed=s), y, seed=s)``.

References
----------
.. [1] A. Saltelli, P. Annoni, I. Azzini, F. Campolongo, M. Ratto and
   S. Tarantola (2010), "Variance based sensitivity analysis of model output.
   Design and estimator for the total sensitivity index", Computer Physics
   Communications 181(2):259-270, doi:10.1016/j.cpc.2009.09.018.
.. [2] M. J. W. Jansen (1999), "Analysis of variance designs for model
   output", Computer Physics Communications 117(1-2):35-43,
   doi:10.1016/S0010-4655(98)00154-4.
.. [3] G. E. B. Archer, A. Saltelli and I. M. Sobol' (1997), "Sensitivity
   measures, ANOVA-like techniques and the use of bootstrap", Journal of
   Statistical Computation and Simulation 58(2):99-120,
   doi:10.1080/00949659708811825.
.. [4] J. Herman and W. Usher (2017), "SALib: An open-source Python library
   for sensitivity analysis", Journal of Open Source Software 2(9):97,
   doi:10.21105/joss.00097.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, TypeAlias, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import stats

from . import sampling as _sampling
from ._checks import check_range, is_integer, readonly_copy

if TYPE_CHECKING:
    import xarray as xr
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure, SubFigure

    from .runner import Executor

__all__ = [
    "MIN_BOOTSTRAP_ROWS",
    "SAMPLINGS",
    "SCHEMES",
    "DegenerateBootstrapWarning",
    "FailedEvaluationWarning",
    "SobolConvergence",
    "SobolDesign",
    "SobolResult",
    "UncertaintyLike",
    "analyze",
    "check_groups",
    "evaluate_design",
    "index_convergence",
    "sobol",
    "sobol_design",
]

#: Allowed values of ``scheme``.
SCHEMES: tuple[str, ...] = ("total", "first-and-total")
#: Allowed values of ``sampling`` in :func:`sobol_design`.
SAMPLINGS: tuple[str, ...] = _sampling.SAMPLING_METHODS

#: A seed: a non-negative integer or a NumPy random generator.
SeedLike: TypeAlias = _sampling.Seed

_DESIGN_STREAM = 0
_BOOTSTRAP_STREAM = 1
_GROUP_BOOTSTRAP_STREAM = 2
# Largest number of (resample, row) weights held in memory at once by the bootstrap.
_BOOTSTRAP_BLOCK = 2**22


#: Fewest valid pick-freeze rows for which :func:`analyze` reports bootstrap intervals.  With 2 rows the
#: only resample with two distinct rows is the design itself (the others have no variance and are
#: dropped), so every interval would have zero width by construction; from 3 rows on the resamples
#: differ (Ishigami S_T at n = 3, 100 random designs: coverage of the 95 % intervals 0.88-0.98, no
#: zero-width interval; docs/validation.md, "Reliability").
MIN_BOOTSTRAP_ROWS = 3


class DegenerateBootstrapWarning(UserWarning):
    """The design is too small for its bootstrap: the confidence intervals are NaN, not zero-width."""


class FailedEvaluationWarning(UserWarning):
    """Some model evaluations were not finite and their design rows were dropped."""


@runtime_checkable
class UncertaintyLike(Protocol):
    """Joint input distribution given by its names and a column-wise inverse CDF.

    Any object with these two members can be passed as ``uncertainty``
    (for instance the project's ``UncertaintyModel``).  The inputs must be
    independent: column ``j`` of the result depends only on column ``j`` of
    ``u``.
    """

    @property
    def names(self) -> tuple[str, ...]:
        """Names of the ``k`` uncertain parameters, in column order."""
        ...

    def ppf(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        """Map unit-cube samples ``u`` of shape ``(N, k)`` to physical values ``(N, k)``."""
        ...


#: What ``uncertainty`` may be: an :class:`UncertaintyLike` object or a sequence of k
#: frozen :mod:`scipy.stats` distributions (anything with a vectorised ``ppf``).
Uncertainty: TypeAlias = UncertaintyLike | Sequence[Any]


# ====================================================================== validation helpers
def _choice(value: Any, allowed: tuple[str, ...], what: str) -> str:
    if not isinstance(value, str) or value not in allowed:
        raise ValueError(
            f"{what} = {value!r} is not allowed; expected one of {', '.join(map(repr, allowed))}"
        )
    return value


def _integer(value: Any, what: str, low: int) -> int:
    if not is_integer(value):
        raise TypeError(f"{what} must be an integer, got {value!r} of type {type(value).__name__}")
    if value < low:
        raise ValueError(f"{what} = {int(value)!r} is outside the allowed range [{low}, inf)")
    return int(value)


_check_seed = _sampling.check_seed
_stream = _sampling.stream


def _seed_record(seed: SeedLike) -> int | None:
    return None if isinstance(seed, np.random.Generator) else int(seed)


def _check_bootstrap(bootstrap: Any) -> int:
    b = _integer(bootstrap, "bootstrap", 0)
    if b == 1:
        raise ValueError(
            "bootstrap = 1 is not allowed; use 0 (no confidence intervals) or at least 2 resamples"
        )
    return b


def _check_names(names: Any, k: int, where: str) -> tuple[str, ...]:
    if isinstance(names, str):
        raise TypeError(
            f"{where}: names must be a sequence of k = {k} strings, got the single string {names!r}"
        )
    out = tuple(names)
    if len(out) != k:
        raise ValueError(f"{where}: names has {len(out)} entries but there are k = {k} parameters")
    for i, s in enumerate(out):
        if not isinstance(s, str) or not s:
            raise TypeError(f"{where}: names[{i}] = {s!r} is not a non-empty string")
    if len(set(out)) != k:
        dup = sorted({s for s in out if out.count(s) > 1})
        raise ValueError(f"{where}: names must be unique, got duplicates {dup}")
    return out


def _default_names(k: int) -> tuple[str, ...]:
    return tuple(f"x{i + 1}" for i in range(k))


def _resolve_uncertainty(
    uncertainty: Any, names: Sequence[str] | None, where: str
) -> tuple[Callable[[NDArray[np.float64]], NDArray[np.float64]], tuple[str, ...]]:
    """Return the column-wise inverse CDF ``u -> x`` and the parameter names."""
    if isinstance(uncertainty, UncertaintyLike) and not isinstance(uncertainty, Sequence):
        own = _check_names(uncertainty.names, len(tuple(uncertainty.names)), f"{where}: uncertainty")
        if names is not None and _check_names(names, len(own), where) != own:
            raise ValueError(
                f"{where}: names {tuple(names)} differ from the names of the uncertainty model {own}"
            )
        model = uncertainty

        def ppf(u: NDArray[np.float64]) -> NDArray[np.float64]:
            x = np.asarray(model.ppf(u), dtype=float)
            if x.shape != u.shape:
                raise ValueError(
                    f"{where}: uncertainty.ppf returned an array of shape {x.shape}, expected {u.shape}"
                )
            _check_physical(x, u, own, where)
            return x

        return ppf, own

    if isinstance(uncertainty, Sequence) and not isinstance(uncertainty, str):
        dists = list(uncertainty)
        if not dists:
            raise ValueError(
                f"{where}: uncertainty is an empty sequence; at least one distribution is needed"
            )
        for j, d in enumerate(dists):
            if not callable(getattr(d, "ppf", None)):
                raise TypeError(
                    f"{where}: uncertainty[{j}] = {d!r} has no ppf method; expected a frozen "
                    "scipy.stats distribution"
                )
        nm = _default_names(len(dists)) if names is None else _check_names(names, len(dists), where)

        def ppf(u: NDArray[np.float64]) -> NDArray[np.float64]:
            x = np.empty_like(u)
            for j, d in enumerate(dists):
                x[:, j] = np.asarray(d.ppf(u[:, j]), dtype=float)
            _check_physical(x, u, nm, where)
            return x

        return ppf, nm

    raise TypeError(
        f"{where}: uncertainty must be a sequence of k frozen scipy.stats distributions or an object "
        f"with attributes names and ppf(u) (UncertaintyLike), got {type(uncertainty).__name__}"
    )


def _check_physical(
    x: NDArray[np.float64], u: NDArray[np.float64], names: tuple[str, ...], where: str
) -> None:
    bad = ~np.isfinite(x)
    if np.any(bad):
        r, j = (int(i) for i in np.argwhere(bad)[0])
        raise ValueError(
            f"{where}: the inverse CDF of parameter {names[j]!r} gave {float(x[r, j])!r} at u = {float(u[r, j])!r} "
            f"({int(bad.sum())} non-finite values)"
        )


# ====================================================================== design
def _unit_matrix(value: ArrayLike, what: str) -> NDArray[np.float64]:
    arr = np.array(value, dtype=float)  # a copy
    if arr.ndim != 2:
        raise ValueError(f"SobolDesign.{what} must be a 2-D array of shape (n, k), got shape {arr.shape}")
    bad = ~np.isfinite(arr) | (arr <= 0.0) | (arr >= 1.0)
    if np.any(bad):
        r, j = (int(i) for i in np.argwhere(bad)[0])
        raise ValueError(
            f"SobolDesign.{what}[{r}, {j}] = {float(arr[r, j])!r} is outside the allowed range (0, 1) "
            f"({int(bad.sum())} invalid values); values 0 and 1 would map to infinite quantiles "
            "of unbounded distributions and are not clipped silently"
        )
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class SobolDesign:
    """Unit-cube pick-freeze design for first-order and total-effect indices.

    Usually built by :func:`sobol_design`; it can also be built directly from
    any two independent unit-cube samples ``A`` and ``B``.

    Parameters
    ----------
    A, B : array_like of shape (n, k)
        Independent samples of the unit hypercube, strictly inside ``(0, 1)``
        [-].  ``B`` supplies the replaced column of each ``A_B^(i)``; for the
        scheme ``"total"`` ``B`` itself is not evaluated.
    scheme : {"total", "first-and-total"}
        ``"total"``: evaluate ``[A; A_B^(1); ...; A_B^(k)]`` (``n (k + 1)``
        evaluations, total effects only); ``"first-and-total"``: also evaluate
        ``B`` (``n (k + 2)`` evaluations, first-order and total effects).
    sampling : str
        How ``A`` and ``B`` were drawn (``"lhs"``, ``"random"``, ``"sobol"``
        or ``"custom"``); informative only.
    seed : int or None
        Seed the design was drawn with (``None`` if unknown or drawn from a
        caller's Generator); informative only.
    groups : tuple of (name, tuple of column indices), optional
        Groups of inputs whose joint indices are wanted: one more block
        ``A_B^(u)`` per group ``u`` (``A`` with the columns of the whole group
        from ``B``), after the other blocks.  See :func:`check_groups`.
    individual : bool
        Evaluate the per-input blocks ``A_B^(i)`` (default).  ``False`` with
        groups: only ``A``, the group blocks (and ``B``), ``n (g + 1)`` or
        ``n (g + 2)`` evaluations for ``g`` groups, whatever ``k``.

    Raises
    ------
    ValueError
        If the matrices have wrong or different shapes, ``n < 2``, a value is
        not strictly inside ``(0, 1)`` or ``scheme`` is unknown.

    Notes
    -----
    The stacked evaluation matrix :attr:`X` has the blocks, each of ``n``
    rows, in the order ``A, A_B^(1), ..., A_B^(k)`` (then ``B`` for
    ``"first-and-total"``, then ``A_B^(u)`` of every group).  Row ``r`` of
    every block forms pick-freeze row ``r``; :meth:`evaluation_indices` gives
    its positions in :attr:`X`.
    """

    A: NDArray[np.float64]
    B: NDArray[np.float64]
    scheme: str = "total"
    sampling: str = "custom"
    seed: int | None = None
    groups: tuple[tuple[str, tuple[int, ...]], ...] = ()
    individual: bool = True

    def __post_init__(self) -> None:
        _choice(self.scheme, SCHEMES, "SobolDesign.scheme")
        a = _unit_matrix(self.A, "A")
        b = _unit_matrix(self.B, "B")
        if a.shape != b.shape:
            raise ValueError(f"SobolDesign: A and B must have the same shape, got {a.shape} and {b.shape}")
        n, k = a.shape
        if n < 2:
            raise ValueError(f"SobolDesign: n = {n} base samples is outside the allowed range [2, inf)")
        if k < 1:
            raise ValueError("SobolDesign: k = 0 parameters; at least one column is needed")
        object.__setattr__(self, "A", a)
        object.__setattr__(self, "B", b)
        object.__setattr__(self, "groups", check_groups(self.groups, _default_names(k)))
        if not self.individual and not self.groups:
            raise ValueError("SobolDesign: individual = False needs groups (there would be no index to estimate)")

    # ------------------------------------------------------------------ sizes
    @property
    def n(self) -> int:
        """Number of base samples (pick-freeze rows)."""
        return int(self.A.shape[0])

    @property
    def k(self) -> int:
        """Number of uncertain parameters."""
        return int(self.A.shape[1])

    @property
    def k_blocks(self) -> int:
        """Number of per-input blocks ``A_B^(i)``: ``k``, or 0 for a design of groups only."""
        return self.k if self.individual else 0

    @property
    def g(self) -> int:
        """Number of groups (blocks ``A_B^(u)``)."""
        return len(self.groups)

    @property
    def n_blocks(self) -> int:
        """Number of evaluated blocks: ``k + 1`` (total) or ``k + 2`` (first-and-total), plus one per group."""
        return self.k_blocks + (2 if self.scheme == "first-and-total" else 1) + self.g

    @property
    def n_evaluations(self) -> int:
        """Number of model evaluations ``N = n * n_blocks``."""
        return self.n * self.n_blocks

    # ------------------------------------------------------------------ matrices
    @cached_property
    def X(self) -> NDArray[np.float64]:
        """Stacked unit-cube evaluation matrix, shape ``(n_evaluations, k)`` (read-only)."""
        n, k = self.n, self.k_blocks
        x = np.tile(self.A, (self.n_blocks, 1))
        for i in range(k):
            x[(i + 1) * n : (i + 2) * n, i] = self.B[:, i]
        g0 = k + 1
        if self.scheme == "first-and-total":
            x[(k + 1) * n : (k + 2) * n] = self.B
            g0 = k + 2
        for j, (_, cols) in enumerate(self.groups):
            c = list(cols)
            x[(g0 + j) * n : (g0 + j + 1) * n, c] = self.B[:, c]
        x.setflags(write=False)
        return x

    def physical(self, uncertainty: Uncertainty) -> NDArray[np.float64]:
        """Physical parameter values of every evaluation.

        Parameters
        ----------
        uncertainty : UncertaintyLike or sequence of k frozen scipy.stats distributions
            Input distributions; column ``j`` of :attr:`X` is mapped by the
            inverse CDF of parameter ``j``.

        Returns
        -------
        ndarray of shape (n_evaluations, k)
            Parameter values in the units of the distributions.

        Raises
        ------
        ValueError
            If ``uncertainty`` does not have ``k`` parameters or gives a
            non-finite value.
        """
        ppf, names = _resolve_uncertainty(uncertainty, None, "SobolDesign.physical")
        if len(names) != self.k:
            raise ValueError(
                f"SobolDesign.physical: the uncertainty has {len(names)} parameters {names} "
                f"but the design has k = {self.k} columns"
            )
        return ppf(self.X)

    # ------------------------------------------------------------------ rows
    def _rows(self, rows: Any) -> NDArray[np.intp]:
        try:
            r = np.arange(self.n)[rows]
        except IndexError as exc:
            raise ValueError(f"SobolDesign: invalid row selection for n = {self.n} rows: {exc}") from None
        return np.atleast_1d(r)

    def evaluation_indices(self, rows: Any) -> NDArray[np.intp]:
        """Positions in :attr:`X` (and in the output vector) of some pick-freeze rows.

        Parameters
        ----------
        rows : int array, boolean mask or slice
            Pick-freeze rows (indices into ``0 .. n - 1``).

        Returns
        -------
        ndarray of int
            ``[rows of A, rows of A_B^(1), ..., rows of A_B^(k), (rows of B)]``,
            so that ``y[design.evaluation_indices(rows)]`` are the outputs of
            ``design.subset(rows)``.
        """
        r = self._rows(rows)
        return (np.arange(self.n_blocks)[:, None] * self.n + r[None, :]).ravel()

    def subset(self, rows: Any) -> SobolDesign:
        """The design restricted to some pick-freeze rows (same scheme, sampling and seed).

        Parameters
        ----------
        rows : int array, boolean mask or slice
            Rows to keep, in the given order.

        Returns
        -------
        SobolDesign
        """
        r = self._rows(rows)
        return SobolDesign(self.A[r], self.B[r], scheme=self.scheme, sampling=self.sampling, seed=self.seed,
                           groups=self.groups, individual=self.individual)

    def split(
        self, y: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64] | None]:
        """Split stacked outputs into ``f(A)``, ``f(A_B^(i))`` and ``f(B)``.

        Parameters
        ----------
        y : array_like of shape (n_evaluations,)
            Outputs in the order of :attr:`X`.

        Returns
        -------
        f_A : ndarray of shape (n,)
        f_AB : ndarray of shape (n, k)
            Column ``i`` holds ``f(A_B^(i))``.
        f_B : ndarray of shape (n,) or None
            ``None`` for the scheme ``"total"``.
        """
        arr = np.asarray(y, dtype=float)
        if arr.shape != (self.n_evaluations,):
            raise ValueError(
                f"model outputs must have shape ({self.n_evaluations},) = n (k + "
                f"{self.n_blocks - self.k}) for a {self.scheme!r} design with n = {self.n}, "
                f"k = {self.k}; got shape {arr.shape}"
            )
        blocks = arr.reshape(self.n_blocks, self.n)
        k = self.k_blocks
        f_b = blocks[k + 1] if self.scheme == "first-and-total" else None
        return blocks[0], blocks[1 : k + 1].T, f_b

    def split_groups(self, y: ArrayLike) -> NDArray[np.float64]:
        """The outputs of the group blocks ``f(A_B^(u))``, shape ``(n, g)`` (column ``j``: group ``j``)."""
        self.split(y)  # checks the shape
        blocks = np.asarray(y, dtype=float).reshape(self.n_blocks, self.n)
        return blocks[self.n_blocks - self.g :].T


def check_groups(groups: Any, names: Sequence[str]) -> tuple[tuple[str, tuple[int, ...]], ...]:
    """Validate groups of inputs: ``{name: [members]}`` or ``((name, members), ...)``.

    Parameters
    ----------
    groups : mapping or sequence of pairs, or None
        Group name -> its members, each a parameter name of ``names`` or a column index.  A group has at
        least one member and no member twice; groups may overlap (each group's indices are estimated on
        its own block).
    names : sequence of str
        The parameter names, in column order.

    Returns
    -------
    tuple of (str, tuple of int)
        The groups with their members as sorted column indices, in the order given.

    Raises
    ------
    ValueError
        An unknown member (with the closest name), an empty group, a member given twice, or two groups
        with the same name.
    """
    if groups is None:
        return ()
    items = list(groups.items()) if isinstance(groups, dict) or hasattr(groups, "items") else list(groups)
    out: list[tuple[str, tuple[int, ...]]] = []
    seen: set[str] = set()
    names = tuple(names)
    for item in items:
        try:
            gname, members = item
        except (TypeError, ValueError):
            raise ValueError(f"groups: expected (name, members) pairs or a mapping, got {item!r}") from None
        gname = str(gname)
        if gname in seen:
            raise ValueError(f"groups: the group name {gname!r} is given twice")
        seen.add(gname)
        if isinstance(members, str):
            members = [members]
        cols: list[int] = []
        for m in members:
            if isinstance(m, (int, np.integer)) and not isinstance(m, bool):
                if not 0 <= int(m) < len(names):
                    raise ValueError(f"groups.{gname}: column {m!r} is outside the allowed range "
                                     f"[0, {len(names) - 1}]")
                cols.append(int(m))
            elif isinstance(m, str) and m in names:
                cols.append(names.index(m))
            else:
                import difflib

                close = difflib.get_close_matches(str(m), list(names), n=1, cutoff=0.5)
                hint = f" Did you mean {close[0]!r}?" if close else ""
                raise ValueError(f"groups.{gname}: {m!r} is not one of the parameters "
                                 f"({', '.join(names)}).{hint}")
        if not cols:
            raise ValueError(f"groups.{gname}: a group needs at least one parameter")
        if len(set(cols)) != len(cols):
            dup = sorted({names[c] for c in cols if cols.count(c) > 1})
            raise ValueError(f"groups.{gname}: {', '.join(dup)} given twice")
        out.append((gname, tuple(sorted(cols))))
    return tuple(out)


def sobol_design(
    k: int, n: int, *, scheme: str = "total", sampling: str = "lhs", seed: SeedLike,
    groups: Any = None, names: Sequence[str] | None = None, individual: bool = True,
) -> SobolDesign:
    """Draw a unit-cube pick-freeze design.

    Parameters
    ----------
    k : int
        Number of uncertain parameters (>= 1).
    n : int
        Number of base samples (>= 2).  The model is evaluated
        ``n (k + 1)`` (``"total"``) or ``n (k + 2)`` (``"first-and-total"``)
        times.
    scheme : {"total", "first-and-total"}
        Which indices the design supports, see :class:`SobolDesign`.
    sampling : {"lhs", "random", "sobol"}
        How the ``(n, 2k)`` matrix ``[A, B]`` is drawn: a Latin hypercube
        (:class:`scipy.stats.qmc.LatinHypercube`), independent uniforms, or a
        scrambled Sobol' sequence (:class:`scipy.stats.qmc.Sobol`; ``n`` should
        be a power of 2, otherwise SciPy warns).
    seed : int or numpy.random.Generator
        Required.  An integer seed uses its own :class:`numpy.random.SeedSequence`
        child, so the same seed always gives the same design.
    groups : mapping of str to sequence, optional
        Groups of inputs ``{name: [parameter names or column indices]}`` whose
        group indices are wanted (:func:`check_groups`): one more block of
        ``n`` evaluations per group.  ``A`` and ``B`` do not depend on them.
    names : sequence of str, optional
        Parameter names that ``groups`` refers to (default ``x1 .. xk``).
    individual : bool
        Also the per-input blocks (default).  ``False``: groups only,
        ``n (g + 2)`` evaluations for ``"first-and-total"``.

    Returns
    -------
    SobolDesign

    Raises
    ------
    ValueError
        For ``k < 1``, ``n < 2``, an unknown ``scheme`` or ``sampling``, or a
        negative seed.
    TypeError
        If ``seed`` is missing (``None``) or not an int or Generator.

    Notes
    -----
    ``A`` and ``B`` are the first and last ``k`` columns of one
    ``2k``-dimensional sample, so each is a Latin hypercube (or Sobol'
    sample) and they are independent of each other.
    """
    k = _integer(k, "k (number of parameters)", 1)
    n = _integer(n, "n (number of base samples)", 2)
    _choice(scheme, SCHEMES, "scheme")
    _choice(sampling, SAMPLINGS, "sampling")
    _check_seed(seed, "sobol_design")
    u = _sampling.unit_points(2 * k, n, sampling, _stream(seed, _DESIGN_STREAM))
    nm = _default_names(k) if names is None else _check_names(names, k, "sobol_design")
    return SobolDesign(u[:, :k], u[:, k:], scheme=scheme, sampling=sampling, seed=_seed_record(seed),
                       groups=check_groups(groups, nm), individual=individual)


def evaluate_design(
    model: Callable[[NDArray[np.float64]], ArrayLike],
    uncertainty: Uncertainty,
    design: SobolDesign,
    *,
    batch_size: int | None = None,
    executor: Executor | str | None = None,
    out: str | Path | None = None,
    overwrite: bool = False,
    progress: bool | str = False,
) -> NDArray[np.float64]:
    """Evaluate a vectorised model on every row of a design.

    Parameters
    ----------
    model : callable
        ``model(x) -> y`` with ``x`` of shape ``(m, k)`` (physical parameter
        values, one row per evaluation) and ``y`` of shape ``(m,)``.  A failed
        evaluation should return NaN rather than raise.  Must be picklable
        (a module-level function or an instance of a module-level class) for
        the process and Dask executors.
    uncertainty : UncertaintyLike or sequence of k frozen scipy.stats distributions
        Input distributions (see :meth:`SobolDesign.physical`).
    design : SobolDesign
        The design to evaluate.
    batch_size : int, optional
        Evaluate at most this many rows per call of ``model`` (default: all
        rows in one call); with an executor or a folder, each batch is one task.
    executor : Executor or str, optional
        Runs the batches (:mod:`stewart_uq.runner`): ``"serial"``, ``"threads"``,
        ``"processes"``, ``"dask"`` or an executor object (left open).  Default:
        the batches one after the other in this process.
    out : path, optional
        Checkpoint folder: every finished batch is written there at once and a
        rerun on the same folder evaluates only the batches it does not hold.
        The checkpoints are tied to the design and to the model's name
        (module and qualified name): after changing the code of a model, use
        another folder or ``overwrite``.
    overwrite : bool
        Discard the checkpoints of another design or model in ``out``.
    progress : bool or str
        Progress bar on stderr (a string is its label).

    Returns
    -------
    ndarray of shape (design.n_evaluations,)
        Outputs in the order of :attr:`SobolDesign.X`.  The same bits whatever
        the executor, and whatever ``batch_size`` for a model that treats its
        rows independently.

    Raises
    ------
    ValueError
        If the model returns an array of the wrong shape or the uncertainty
        does not have ``design.k`` parameters.
    """
    if batch_size is not None:
        batch_size = _integer(batch_size, "batch_size", 1)
    x = design.physical(uncertainty)
    total = x.shape[0]
    step = total if batch_size is None else batch_size
    y = np.empty(total)
    if executor is None and out is None:
        for start in range(0, total, step):
            stop = min(start + step, total)
            y[start:stop] = _evaluate_rows(_Rows(model, x[start:stop]))["y"]
        return y
    from .runner import Task, run_study

    tasks = [Task(key=f"rows-{a:09d}-{min(a + step, total):09d}", payload=_Rows(model, x[a:min(a + step, total)]))
             for a in range(0, total, step)]
    where = {t.key: (a, a + t.payload.x.shape[0]) for a, t in zip(range(0, total, step), tasks, strict=True)}

    def consume(task: Task[_Rows], r: dict[str, NDArray[Any]]) -> None:
        a, b = where[task.key]
        y[a:b] = r["y"]

    hashed = {"evaluate_design": {"model": _model_name(model), "x": x}}
    run_study(_evaluate_rows, tasks, consume, executor=executor, out=out, overwrite=overwrite, config=hashed,
              progress=progress)
    return y


@dataclass(frozen=True, eq=False)
class _Rows:
    """One task of :func:`evaluate_design`: a model and the rows it is evaluated on."""

    model: Callable[[NDArray[np.float64]], ArrayLike]
    x: NDArray[np.float64]


def _evaluate_rows(rows: _Rows) -> dict[str, NDArray[np.float64]]:
    """Task function of :func:`evaluate_design` (module level: picklable)."""
    m = rows.x.shape[0]
    out = np.asarray(rows.model(rows.x), dtype=float)
    if out.shape != (m,):
        raise ValueError(
            f"model returned an array of shape {out.shape} for an input of shape "
            f"{(m, rows.x.shape[1])}; expected shape ({m},)"
        )
    return {"y": out}


def _model_name(model: Callable[..., Any]) -> str:
    """``module.qualname`` of a function, or of the class of a callable object."""
    named = model if hasattr(model, "__qualname__") else type(model)
    return f"{getattr(named, '__module__', '?')}.{getattr(named, '__qualname__', repr(named))}"


# ====================================================================== results
@dataclass(frozen=True, eq=False)
class SobolResult:
    """First-order and total-effect Sobol' indices with bootstrap confidence intervals.

    Attributes
    ----------
    names : tuple of str
        Parameter names, length ``k``.
    total : ndarray of shape (k,)
        Total-effect indices ``S_Ti`` (Jansen estimator) [-].
    total_conf : ndarray of shape (k,)
        Half-width of the normal-approximation confidence interval,
        ``z * std(bootstrap estimates)`` with ``z = Phi^-1(1/2 + confidence/2)``
        (as SALib's ``ST_conf``) [-]; NaN if ``bootstrap == 0``.
    first, first_conf : ndarray of shape (k,) or None
        First-order indices ``S_i`` (Saltelli 2010 estimator) and their
        half-widths [-]; ``None`` for the scheme ``"total"``.
    total_interval, first_interval : ndarray of shape (k, 2) or None
        Bootstrap percentile intervals (lower, upper) at level ``confidence``
        [-]; NaN if ``bootstrap == 0``, ``first_interval`` is ``None`` for the
        scheme ``"total"``.
    variance : float
        Estimated output variance ``V`` used as denominator [output unit^2].
    n : int
        Number of base samples of the design (including failed rows).
    n_evaluations : int
        Number of model evaluations of the design (including failed ones).
    n_failed_evaluations : int
        Number of non-finite outputs.
    n_failed_rows : int
        Number of pick-freeze rows dropped because one of their outputs was
        not finite.
    scheme : str
        ``"total"`` or ``"first-and-total"``.
    sampling : str
        Sampling of the design (``"lhs"``, ``"random"``, ``"sobol"``, ``"custom"``).
    seed : int or None
        Seed of the bootstrap (``None`` if a Generator was passed).
    confidence : float
        Confidence level of the intervals, in (0, 1).
    bootstrap : int
        Number of bootstrap resamples.
    groups : dict or None
        Group indices, ``{group name: {"first", "first_conf", "total", "total_conf", "members"}}``: the
        closed first-order index ``S_u^c = V_u^c / V`` (NaN for the scheme ``"total"``), the total index
        ``S_Tu = 1 - V_~u^c / V``, their half-widths (as for the single inputs) and the member names;
        ``None`` without groups.  For a design of groups only (``individual=False``) ``names``,
        ``total`` and ``first`` are those of the groups too.
    """

    names: tuple[str, ...]
    total: NDArray[np.float64]
    total_conf: NDArray[np.float64]
    first: NDArray[np.float64] | None
    first_conf: NDArray[np.float64] | None
    n: int
    n_evaluations: int
    n_failed_evaluations: int
    n_failed_rows: int
    scheme: str
    sampling: str
    seed: int | None
    confidence: float
    bootstrap: int
    total_interval: NDArray[np.float64] = field(repr=False)
    first_interval: NDArray[np.float64] | None = field(repr=False)
    variance: float
    groups: dict[str, dict[str, Any]] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "names", tuple(self.names))
        for name in ("total", "total_conf", "first", "first_conf", "total_interval", "first_interval"):
            object.__setattr__(self, name, readonly_copy(getattr(self, name)))

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SobolResult:
        """Rebuild a result from the output of :meth:`to_dict`."""
        return cls(**data)

    @property
    def k(self) -> int:
        """Number of parameters."""
        return len(self.names)

    @property
    def n_valid(self) -> int:
        """Number of pick-freeze rows used in the estimate."""
        return self.n - self.n_failed_rows

    def _columns(self) -> dict[str, NDArray[np.float64]]:
        cols: dict[str, NDArray[np.float64]] = {}
        if self.first is not None and self.first_conf is not None:
            cols["first"] = self.first
            cols["first_conf"] = self.first_conf
        cols["total"] = self.total
        cols["total_conf"] = self.total_conf
        return cols

    def _attrs(self) -> dict[str, Any]:
        attrs: dict[str, Any] = {
            "scheme": self.scheme,
            "sampling": self.sampling,
            "confidence": self.confidence,
            "bootstrap": self.bootstrap,
            "n": self.n,
            "n_evaluations": self.n_evaluations,
            "n_failed_evaluations": self.n_failed_evaluations,
            "n_failed_rows": self.n_failed_rows,
            "variance": self.variance,
        }
        if self.seed is not None:
            attrs["seed"] = self.seed
        return attrs

    def to_dict(self) -> dict[str, Any]:
        """JSON-compatible dictionary (lists and scalars) of all fields.

        Returns
        -------
        dict
            Keys ``names``, ``total``, ``total_conf``, ``first``,
            ``first_conf``, ``total_interval``, ``first_interval`` (``None``
            when absent) and the scalar fields.
        """

        def lst(a: NDArray[np.float64] | None) -> list[Any] | None:
            return None if a is None else a.tolist()

        return {
            "names": list(self.names),
            "total": lst(self.total),
            "total_conf": lst(self.total_conf),
            "first": lst(self.first),
            "first_conf": lst(self.first_conf),
            "total_interval": lst(self.total_interval),
            "first_interval": lst(self.first_interval),
            "variance": self.variance,
            "n": self.n,
            "n_evaluations": self.n_evaluations,
            "n_failed_evaluations": self.n_failed_evaluations,
            "n_failed_rows": self.n_failed_rows,
            "scheme": self.scheme,
            "sampling": self.sampling,
            "seed": self.seed,
            "confidence": self.confidence,
            "bootstrap": self.bootstrap,
            "groups": None if self.groups is None else {g: dict(v) for g, v in self.groups.items()},
        }

    def group_table(self) -> str:
        """Text table of the group indices with their interval half-widths (empty without groups)."""
        if not self.groups:
            return ""
        w = max(5, *(len(g) for g in self.groups))
        lines = [f"{'group':>{w}} {'size':>4} {'S_Tu':>8} {'+-':>7} {'S_u^c':>8} {'+-':>7}"]
        for g, v in self.groups.items():
            lines.append(f"{g:>{w}} {len(v['members']):4d} {v['total']:8.4f} {v['total_conf']:7.4f} "
                         f"{v['first']:8.4f} {v['first_conf']:7.4f}")
        return "\n".join(lines)

    def to_dataframe(self) -> Any:
        """Indices as a :class:`pandas.DataFrame` indexed by parameter name.

        Returns
        -------
        pandas.DataFrame
            Columns ``first``, ``first_conf`` (first-and-total scheme only),
            ``total``, ``total_conf``.

        Raises
        ------
        ImportError
            If pandas is not installed (it is not a dependency of stewart-uq;
            use :meth:`to_xarray` or :meth:`to_dict` instead).
        """
        try:
            import pandas as pd
        except ImportError as exc:
            raise ImportError(
                "SobolResult.to_dataframe requires pandas, which is not a dependency of stewart-uq; "
                "install pandas or use to_xarray() / to_dict()"
            ) from exc
        return pd.DataFrame(self._columns(), index=pd.Index(list(self.names), name="parameter"))

    def to_xarray(self) -> xr.Dataset:
        """Indices as an :class:`xarray.Dataset` with dimension ``parameter``.

        Returns
        -------
        xarray.Dataset
            Variables ``total``, ``total_conf``, ``total_interval`` (dims
            ``parameter``, ``bound``) and, for the first-and-total scheme,
            ``first``, ``first_conf``, ``first_interval``; the scalar fields
            are attributes (``seed`` only when known).
        """
        import xarray as xr

        data: dict[str, Any] = {k: ("parameter", v) for k, v in self._columns().items()}
        data["total_interval"] = (("parameter", "bound"), self.total_interval)
        if self.first_interval is not None:
            data["first_interval"] = (("parameter", "bound"), self.first_interval)
        coords: dict[str, Any] = {"parameter": list(self.names), "bound": ["lower", "upper"]}
        if self.groups:
            coords["group"] = list(self.groups)
            for key in ("first", "first_conf", "total", "total_conf"):
                data[f"group_{key}"] = ("group", np.array([v[key] for v in self.groups.values()], dtype=float))
            data["group_members"] = ("group", [" ".join(v["members"]) for v in self.groups.values()])
        return xr.Dataset(data, coords=coords, attrs=self._attrs())

    def plot(self, ax: Axes | None = None, *, title: str | None = None) -> Figure | SubFigure:
        """Bar chart of the total (and first-order) indices with ``+- conf`` error bars.

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Axes to draw in; a new figure is created if omitted.
        title : str, optional
            Title of the axes (say which model and output).

        Returns
        -------
        matplotlib.figure.Figure
            The figure containing the axes, a plain
            :class:`~matplotlib.figure.Figure` (no pyplot, never shown).
        """
        from .plots import plot_sobol_indices

        return plot_sobol_indices(self, ax=ax, title=title)


@dataclass(frozen=True, eq=False)
class SobolConvergence:
    """Sobol' indices recomputed on nested prefixes of one design.

    Attributes
    ----------
    names : tuple of str
        Parameter names, length ``k``.
    sizes : ndarray of int, shape (m,)
        Base sample sizes (number of leading pick-freeze rows used).
    total, total_conf : ndarray of shape (m, k)
        Total-effect indices and confidence half-widths per size [-].
    first, first_conf : ndarray of shape (m, k) or None
        First-order indices and half-widths (``None`` for the scheme ``"total"``) [-].
    n_failed_rows : ndarray of int, shape (m,)
        Rows dropped within each prefix.
    scheme, sampling : str
        Scheme and sampling of the design.
    seed : int or None
        Bootstrap seed (``None`` if a Generator was passed).
    confidence : float
        Confidence level.
    bootstrap : int
        Number of bootstrap resamples per size.
    """

    names: tuple[str, ...]
    sizes: NDArray[np.int64]
    total: NDArray[np.float64]
    total_conf: NDArray[np.float64]
    first: NDArray[np.float64] | None
    first_conf: NDArray[np.float64] | None
    n_failed_rows: NDArray[np.int64]
    scheme: str
    sampling: str
    seed: int | None
    confidence: float
    bootstrap: int

    def __post_init__(self) -> None:
        for name in ("total", "total_conf", "first", "first_conf"):
            object.__setattr__(self, name, readonly_copy(getattr(self, name)))
        for name in ("sizes", "n_failed_rows"):
            arr = np.array(getattr(self, name), dtype=np.int64)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    def to_xarray(self) -> xr.Dataset:
        """Indices as an :class:`xarray.Dataset` with dimensions ``n`` and ``parameter``.

        Returns
        -------
        xarray.Dataset
            Variables ``total``, ``total_conf`` (and ``first``, ``first_conf``)
            of dims ``(n, parameter)`` and ``n_failed_rows`` of dim ``n``.
        """
        import xarray as xr

        dims = ("n", "parameter")
        data: dict[str, Any] = {}
        if self.first is not None:
            data["first"] = (dims, self.first)
            data["first_conf"] = (dims, self.first_conf)
        data["total"] = (dims, self.total)
        data["total_conf"] = (dims, self.total_conf)
        data["n_failed_rows"] = ("n", self.n_failed_rows)
        attrs: dict[str, Any] = {
            "scheme": self.scheme,
            "sampling": self.sampling,
            "confidence": self.confidence,
            "bootstrap": self.bootstrap,
        }
        if self.seed is not None:
            attrs["seed"] = self.seed
        return xr.Dataset(data, coords={"n": self.sizes, "parameter": list(self.names)}, attrs=attrs)

    def plot(self, ax: Axes | None = None, *, title: str | None = None) -> Figure | SubFigure:
        """Indices versus base sample size, with ``+- conf`` bands.

        Total effects are solid lines, first-order indices dashed; the x axis
        has a tick at every size (the last included).

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Axes to draw in; a new figure is created if omitted.
        title : str, optional
            Title of the axes; name the model and output (the default names
            the scheme and the sizes only).

        Returns
        -------
        matplotlib.figure.Figure
            The figure containing the axes, a plain
            :class:`~matplotlib.figure.Figure` (no pyplot, never shown).
        """
        from .plots import plot_sobol_convergence

        return plot_sobol_convergence(self, ax=ax, title=title)


# ====================================================================== estimation
def _estimate(
    f_a: NDArray[np.float64],
    f_ab: NDArray[np.float64],
    f_b: NDArray[np.float64] | None,
    bootstrap: int,
    confidence: float,
    rng: np.random.Generator,
) -> dict[str, Any]:
    """Point estimates and bootstrap statistics from finite outputs of ``n`` rows."""
    n, k = f_ab.shape
    evaluated = [f_a, f_ab.ravel()] + ([] if f_b is None else [f_b])
    centre = np.mean(np.concatenate(evaluated))
    y_a = f_a - centre
    y_ab = f_ab - centre
    y_b = None if f_b is None else f_b - centre

    variance = float(np.var(y_a if y_b is None else np.concatenate([y_a, y_b])))
    if not variance > 0.0:
        which = "f(A)" if y_b is None else "[f(A), f(B)]"
        raise ValueError(
            f"the model output is constant over {which} ({n} valid rows): its variance is 0 and the "
            "Sobol' indices are undefined"
        )
    t_rows = 0.5 * (y_a[:, None] - y_ab) ** 2  # Jansen (1999)
    out: dict[str, Any] = {"variance": variance, "total": t_rows.mean(axis=0) / variance}
    if y_b is not None:
        f_rows = y_b[:, None] * (y_ab - y_a[:, None])  # Saltelli et al. (2010)
        out["first"] = f_rows.mean(axis=0) / variance

    nan_k = np.full(k, np.nan)
    nan_k2 = np.full((k, 2), np.nan)
    if bootstrap == 0:
        out.update(total_conf=nan_k, total_interval=nan_k2)
        if y_b is not None:
            out.update(first_conf=nan_k.copy(), first_interval=nan_k2.copy())
        return out

    # Every statistic is a mean of per-row quantities, so a resample is a weighted mean
    # with multinomial counts W (resamples x rows): the bootstrap is one matrix product.
    cols = [y_a, y_a**2] + ([] if y_b is None else [y_b, y_b**2])
    q = np.column_stack([*cols, t_rows] + ([] if y_b is None else [f_rows]))
    means = np.empty((bootstrap, q.shape[1]))
    chunk = max(1, min(bootstrap, _BOOTSTRAP_BLOCK // n))
    for start in range(0, bootstrap, chunk):
        c = min(chunk, bootstrap - start)
        idx = rng.integers(0, n, size=(c, n))
        flat = (idx + n * np.arange(c)[:, None]).ravel()
        w = np.bincount(flat, minlength=c * n).reshape(c, n).astype(float)
        means[start : start + c] = (w @ q) / n
    if y_b is None:
        m1, m2 = means[:, 0], means[:, 1]
        off = 2
    else:
        m1 = 0.5 * (means[:, 0] + means[:, 2])
        m2 = 0.5 * (means[:, 1] + means[:, 3])
        off = 4
    v_boot = m2 - m1**2
    # Drop degenerate resamples (constant output, variance lost to rounding).
    ok = v_boot > 64.0 * np.finfo(float).eps * m2
    z = stats.norm.ppf(0.5 + confidence / 2.0)
    q_lo, q_hi = 0.5 - confidence / 2.0, 0.5 + confidence / 2.0

    def summarise(num: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        est = num[ok] / v_boot[ok, None]
        if est.shape[0] < 2:
            return nan_k.copy(), nan_k2.copy()
        conf = z * np.std(est, axis=0, ddof=1)
        interval = np.quantile(est, [q_lo, q_hi], axis=0).T
        # a zero-width interval is certainty only if no resample can change the estimate (an input with
        # exactly no effect: every numerator row 0); otherwise the bootstrap is degenerate: NaN
        flat = ~(np.ptp(est, axis=0) > 0) & np.any(num != 0, axis=0)
        conf[flat] = np.nan
        interval[flat] = np.nan
        return conf, interval

    out["total_conf"], out["total_interval"] = summarise(means[:, off : off + k])
    if y_b is not None:
        out["first_conf"], out["first_interval"] = summarise(means[:, off + k : off + 2 * k])
    return out


def _valid_rows(
    design: SobolDesign, y: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64] | None, NDArray[np.bool_], int]:
    f_a, f_ab, f_b = design.split(y)
    f_u = [design.split_groups(y)] if design.groups else []
    finite: NDArray[np.bool_] = np.isfinite(np.column_stack([f_a, f_ab] + ([] if f_b is None else [f_b]) + f_u))
    return f_a, f_ab, f_b, np.all(finite, axis=1), int(np.count_nonzero(~finite))


def _warn_failed(n_failed_evaluations: int, n_failed_rows: int, n: int) -> None:
    warnings.warn(
        f"{n_failed_evaluations} model evaluations were not finite (NaN or inf); dropping "
        f"{n_failed_rows} of {n} pick-freeze rows from every index estimate",
        FailedEvaluationWarning,
        stacklevel=3,
    )


def _analyze(
    design: SobolDesign,
    y: ArrayLike,
    names: tuple[str, ...],
    bootstrap: int,
    confidence: float,
    seed: SeedLike,
    warn: bool,
) -> SobolResult:
    f_a, f_ab, f_b, valid, n_failed_evaluations = _valid_rows(design, y)
    n_valid = int(valid.sum())
    n_failed_rows = design.n - n_valid
    if n_valid < 2:
        raise ValueError(
            f"only {n_valid} of {design.n} pick-freeze rows have finite outputs for all evaluations "
            f"({n_failed_evaluations} non-finite outputs); at least 2 are needed"
        )
    if n_failed_rows and warn:
        _warn_failed(n_failed_evaluations, n_failed_rows, design.n)
    too_small = bootstrap > 0 and n_valid < MIN_BOOTSTRAP_ROWS

    def blank_if_too_small(e: dict[str, Any]) -> dict[str, Any]:
        # too small for its bootstrap: every resample is the design or has no variance
        if too_small:
            for key in ("total_conf", "total_interval", "first_conf", "first_interval"):
                if e.get(key) is not None:
                    e[key] = np.full_like(e[key], np.nan)
        return e

    groups = None
    if design.groups:
        # group indices: the same estimators on the blocks A_B^(u) (own bootstrap stream)
        est_g = blank_if_too_small(_estimate(f_a[valid], design.split_groups(y)[valid],
                                             None if f_b is None else f_b[valid], bootstrap, confidence,
                                             _stream(seed, _GROUP_BOOTSTRAP_STREAM)))
        nan_g = np.full(design.g, np.nan)
        first_g, first_g_conf = est_g.get("first", nan_g), est_g.get("first_conf", nan_g)
        groups = {gname: {"first": float(first_g[j]), "first_conf": float(first_g_conf[j]),
                          "total": float(est_g["total"][j]), "total_conf": float(est_g["total_conf"][j]),
                          "members": [names[c] for c in cols]}
                  for j, (gname, cols) in enumerate(design.groups)}
        if not design.individual:
            est, names = est_g, tuple(g for g, _ in design.groups)
    if design.individual:
        est = blank_if_too_small(_estimate(
            f_a[valid],
            f_ab[valid],
            None if f_b is None else f_b[valid],
            bootstrap,
            confidence,
            _stream(seed, _BOOTSTRAP_STREAM),
        ))
    degenerate = [key for key in ("total_conf", "first_conf")
                  if est.get(key) is not None and not np.all(np.isfinite(est[key]))]
    if bootstrap > 0 and warn and degenerate:
        why = (f"n = {n_valid} valid pick-freeze rows (of n = {design.n}) is below the minimum {MIN_BOOTSTRAP_ROWS}"
               if too_small else
               f"the resamples of the n = {n_valid} valid rows all give the same estimate")
        warnings.warn(
            f"the design is too small for its bootstrap: {why}; the confidence intervals are NaN (unknown), "
            "not zero-width",
            DegenerateBootstrapWarning,
            stacklevel=3,
        )
    return SobolResult(
        names=names,
        total=est["total"],
        total_conf=est["total_conf"],
        first=est.get("first"),
        first_conf=est.get("first_conf"),
        n=design.n,
        n_evaluations=design.n_evaluations,
        n_failed_evaluations=n_failed_evaluations,
        n_failed_rows=n_failed_rows,
        scheme=design.scheme,
        sampling=design.sampling,
        seed=_seed_record(seed),
        confidence=confidence,
        bootstrap=bootstrap,
        total_interval=est["total_interval"],
        first_interval=est.get("first_interval"),
        variance=est["variance"],
        groups=groups,
    )


def analyze(
    design: SobolDesign,
    y: ArrayLike,
    *,
    names: Sequence[str] | None = None,
    bootstrap: int = 1000,
    confidence: float = 0.95,
    seed: SeedLike,
) -> SobolResult:
    """Sobol' indices from the model outputs of a design.

    Parameters
    ----------
    design : SobolDesign
        The evaluated design.
    y : array_like of shape (design.n_evaluations,)
        Model outputs in the order of :attr:`SobolDesign.X`; non-finite values
        mark failed evaluations.
    names : sequence of str, optional
        Parameter names (default ``x1 .. xk``).
    bootstrap : int
        Number of bootstrap resamples (0 for no confidence intervals, else >= 2).
    confidence : float
        Confidence level of the intervals, in (0, 1).
    seed : int or numpy.random.Generator
        Required; seeds the bootstrap.

    Returns
    -------
    SobolResult
        ``first`` and ``first_conf`` are ``None`` for the scheme ``"total"``.

    Raises
    ------
    ValueError
        If ``y`` has the wrong shape, ``names`` the wrong length, fewer than
        2 rows have finite outputs, the output is constant or an option is
        out of range.
    TypeError
        If ``seed`` is missing or of the wrong type.

    Warns
    -----
    FailedEvaluationWarning
        If some outputs are not finite; their pick-freeze rows are dropped.

    Notes
    -----
    The estimators, the centring of the outputs and the bootstrap are
    described in the module documentation (:mod:`stewart_uq.sobol_indices`).
    """
    if not isinstance(design, SobolDesign):
        raise TypeError(f"analyze: design must be a SobolDesign, got {type(design).__name__}")
    nm = _default_names(design.k) if names is None else _check_names(names, design.k, "analyze")
    b = _check_bootstrap(bootstrap)
    c = check_range("confidence", confidence, 0.0, 1.0)
    _check_seed(seed, "analyze")
    return _analyze(design, y, nm, b, c, seed, warn=True)


def sobol(
    model: Callable[[NDArray[np.float64]], ArrayLike],
    uncertainty: Uncertainty,
    n: int,
    *,
    scheme: str = "total",
    sampling: str = "lhs",
    seed: SeedLike,
    bootstrap: int = 1000,
    confidence: float = 0.95,
    names: Sequence[str] | None = None,
    batch_size: int | None = None,
    groups: Any = None,
    individual: bool = True,
    executor: Executor | str | None = None,
    out: str | Path | None = None,
    overwrite: bool = False,
    progress: bool | str = False,
) -> SobolResult:
    """Variance-based sensitivity analysis of a vectorised model.

    Draws a design (:func:`sobol_design`), evaluates the model on it
    (:func:`evaluate_design`) and estimates the indices (:func:`analyze`).

    Parameters
    ----------
    model : callable
        ``model(x) -> y`` with ``x`` of shape ``(m, k)`` (physical parameter
        values) and ``y`` of shape ``(m,)``; return NaN for a failed evaluation.
    uncertainty : UncertaintyLike or sequence of k frozen scipy.stats distributions
        Independent input distributions; an :class:`UncertaintyLike` object
        provides ``names`` and a column-wise ``ppf``.
    n : int
        Number of base samples (>= 2); the model is evaluated ``n (k + 1)``
        times for ``scheme="total"`` and ``n (k + 2)`` times for
        ``"first-and-total"``.
    scheme : {"total", "first-and-total"}
        Total effects only, or first-order and total effects.
    sampling : {"lhs", "random", "sobol"}
        Sampling of the unit-cube matrices ``A`` and ``B``.
    seed : int or numpy.random.Generator
        Required.  Seeds both the design and the bootstrap (independent
        streams), so the same seed gives the same result.
    bootstrap : int
        Number of bootstrap resamples (0 for none, else >= 2).
    confidence : float
        Confidence level of the intervals, in (0, 1).
    names : sequence of str, optional
        Parameter names; default: ``uncertainty.names`` or ``x1 .. xk``.
    batch_size : int, optional
        Maximum number of rows per model call.
    groups : mapping of str to sequence of str, optional
        Groups of inputs, ``{"base": ["b1_x", ...], ...}``: their closed
        first-order and total indices are reported in ``result.groups``.  The
        pick-freeze design adds one block ``A_B^(u)`` per group (``A`` with
        the columns of the whole group from ``B``): ``n`` more evaluations
        per group.
    individual : bool
        Also the indices of every single input (default).  ``False`` (with
        groups): only the groups, ``n (g + 2)`` evaluations for ``g`` groups
        with ``"first-and-total"`` (``n (g + 1)`` with ``"total"``).
    executor, out, overwrite, progress
        Where the batches of ``batch_size`` rows run and where they are
        checkpointed (resume on rerun), as in :func:`evaluate_design`; the
        indices are the same bits whatever the executor.

    Returns
    -------
    SobolResult

    Raises
    ------
    ValueError
        For an invalid option (checked before the model is evaluated), a
        model output of wrong shape, fewer than 2 valid rows or a constant
        output.
    TypeError
        If ``seed`` is missing or of the wrong type, or ``uncertainty`` is
        not a supported object.

    Warns
    -----
    FailedEvaluationWarning
        If some outputs are not finite; their pick-freeze rows are dropped.

    Examples
    --------
    >>> from stewart_uq.testing import ishigami, ishigami_distributions, ishigami_indices
    >>> res = sobol(ishigami, ishigami_distributions(), 4096, scheme="first-and-total", seed=1)
    >>> res.n_evaluations
    20480
    >>> first, total = ishigami_indices()
    >>> bool(np.all(abs(res.total - total) < 3 * res.total_conf))
    True
    """
    _check_seed(seed, "sobol")
    _, nm = _resolve_uncertainty(uncertainty, names, "sobol")
    b = _check_bootstrap(bootstrap)
    c = check_range("confidence", confidence, 0.0, 1.0)
    if batch_size is not None:
        _integer(batch_size, "batch_size", 1)
    design_seed: SeedLike
    boot_seed: SeedLike
    if isinstance(seed, np.random.Generator):
        design_seed, boot_seed = seed.spawn(2)
    else:
        design_seed = boot_seed = seed
    design = sobol_design(len(nm), n, scheme=scheme, sampling=sampling, seed=design_seed, groups=groups, names=nm,
                          individual=individual)
    y = evaluate_design(model, uncertainty, design, batch_size=batch_size, executor=executor, out=out,
                        overwrite=overwrite, progress=progress)
    return _analyze(design, y, nm, b, c, boot_seed, warn=True)


def index_convergence(
    design: SobolDesign,
    y: ArrayLike,
    *,
    sizes: Sequence[int] | None = None,
    names: Sequence[str] | None = None,
    bootstrap: int = 1000,
    confidence: float = 0.95,
    seed: SeedLike,
) -> SobolConvergence:
    """Recompute the indices on nested prefixes of one design.

    Parameters
    ----------
    design : SobolDesign
        The evaluated design.
    y : array_like of shape (design.n_evaluations,)
        Model outputs in the order of :attr:`SobolDesign.X`.
    sizes : sequence of int, optional
        Prefix lengths (numbers of leading pick-freeze rows), each in
        ``[2, design.n]``.  Default: ``32, 64, 128, ...`` below ``design.n``,
        plus ``design.n``.
    names : sequence of str, optional
        Parameter names (default ``x1 .. xk``).
    bootstrap : int
        Number of bootstrap resamples per size (0 for none, else >= 2).
    confidence : float
        Confidence level, in (0, 1).
    seed : int or numpy.random.Generator
        Required; seeds the bootstrap.  With an integer seed every size uses
        the stream of :func:`analyze`, so the last entry equals
        ``analyze(design, y, seed=seed)``.

    Returns
    -------
    SobolConvergence

    Raises
    ------
    ValueError
        For invalid sizes or options, or a prefix with fewer than 2 valid rows.

    Warns
    -----
    FailedEvaluationWarning
        Once, if some outputs of the used rows are not finite.

    Notes
    -----
    The prefixes of a Latin hypercube are not Latin hypercubes themselves
    (they are still samples of the right distribution, but without the
    stratification, so their error is closer to that of random sampling);
    prefixes of a scrambled Sobol' design keep its balance at powers of 2.
    The estimates at different sizes share rows and are therefore correlated.
    """
    if not isinstance(design, SobolDesign):
        raise TypeError(f"index_convergence: design must be a SobolDesign, got {type(design).__name__}")
    nm = _default_names(design.k) if names is None else _check_names(names, design.k, "index_convergence")
    b = _check_bootstrap(bootstrap)
    c = check_range("confidence", confidence, 0.0, 1.0)
    _check_seed(seed, "index_convergence")
    if sizes is None:
        grid = [32 * 2**i for i in range(max(0, design.n.bit_length())) if 32 * 2**i < design.n]
        size_list = [*grid, design.n]
    else:
        size_list = [_integer(s, "index_convergence: size", 2) for s in sizes]
        if not size_list:
            raise ValueError("index_convergence: sizes is empty")
        too_big = [s for s in size_list if s > design.n]
        if too_big:
            raise ValueError(
                f"index_convergence: sizes {too_big} are outside the allowed range [2, {design.n}] "
                f"(n of the design)"
            )
        size_list = sorted(set(size_list))

    y_arr = np.asarray(y, dtype=float)
    _, _, _, valid, _ = _valid_rows(design, y_arr)  # also checks the shape of y
    m_max = size_list[-1]
    if not valid[:m_max].all():
        n_bad = int((~np.isfinite(y_arr[design.evaluation_indices(slice(0, m_max))])).sum())
        _warn_failed(n_bad, int((~valid[:m_max]).sum()), m_max)

    gens = seed.spawn(len(size_list)) if isinstance(seed, np.random.Generator) else [seed] * len(size_list)
    results = [
        _analyze(
            design.subset(slice(0, m)), y_arr[design.evaluation_indices(slice(0, m))], nm, b, c, g, warn=False
        )
        for m, g in zip(size_list, gens, strict=True)
    ]
    has_first = design.scheme == "first-and-total"
    return SobolConvergence(
        names=results[-1].names,  # the groups' for a design of groups only
        sizes=np.array(size_list),
        total=np.array([r.total for r in results]),
        total_conf=np.array([r.total_conf for r in results]),
        first=np.array([r.first for r in results]) if has_first else None,
        first_conf=np.array([r.first_conf for r in results]) if has_first else None,
        n_failed_rows=np.array([r.n_failed_rows for r in results]),
        scheme=design.scheme,
        sampling=design.sampling,
        seed=_seed_record(seed),
        confidence=c,
        bootstrap=b,
    )
