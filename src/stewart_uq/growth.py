"""Studies that grow: nested designs, chunks keyed by sample range, and stopping rules.

Extendable designs
------------------
A design *nests* when its first ``n`` points do not depend on the final size ``N >= n``.  Two of the
designs of :func:`stewart_uq.uncertainty.sample_unit` and :func:`stewart_uq.sobol_indices.sobol_design` do:

- ``"random"``: independent uniforms filled row by row from one :class:`numpy.random.Generator`
  stream, so the rows of ``rng.random((N, k))`` are those of ``rng.random((n, k))`` followed by new ones;
- ``"sobol"``: a scrambled Sobol' sequence whose scrambling is drawn when the engine is built (it depends
  on the dimension and the seed only); the first ``n`` points of the sequence are the same for every
  ``N`` (the balance properties hold at powers of two: grow by doubling).

A Latin hypercube does not nest: the ``N`` strata of every column are different intervals from the ``n``
strata, so a 512-point LHS is not the first half of a 1024-point one.  Growth of an ``"lhs"`` study is
refused with a message naming the nested designs (:func:`check_extendable`).

For a nested design the sample count is left out of the checkpoint hash, and every chunk is keyed by its
sample range (``mc-s000-r0000000-0000065``), so a larger study of the same configuration on the same folder
finds the chunks it already has (:func:`tile_ranges`) and computes only the rest.  The reductions run in
sample order (Monte Carlo) or on the reassembled output vector (Sobol), so a grown study gives the same
bits as a fresh one of its final size.

Stopping rules
--------------
A rule (``until``) is a small expression parsed by :func:`parse_until`::

    rule     := clause { ("," | "and") clause }           every clause must hold
    clause   := quantity "<" limit
    quantity := "ci" | "ci(total)" | "ci(first)"           Sobol: half-width of every index's interval
              | "mean(OUTPUT)" | "std(OUTPUT)"               Monte Carlo: interval of the mean / std
              | "p(OUTPUT > VALUE)"                          Monte Carlo: exceedance probability
    limit    := NUMBER [ "%" ]                               "%": relative to the estimate

Examples: ``"ci<0.02"`` (every total-effect index known to +-0.02), ``"ci(first)<0.05, ci<0.02"``,
``"mean(rmse)<1%"`` (the half-width of the interval of the mean RMSE below 1 % of the mean, at every speed),
``"std(rmse)<5%"``, ``"p(rmse>2e-4)<0.01"``.  A study with a rule doubles its design until the rule holds or
the budget ``max_samples`` is spent, and records the achieved half-widths and the runs at every stage.

Intervals of the Monte Carlo statistics (level ``confidence``, ``z = Phi^-1(1/2 + confidence/2)``):

- mean: ``z s / sqrt(n)``;
- standard deviation: delta method, ``z s sqrt((kappa - (n - 3)/(n - 1)) / (4 n))`` with ``kappa`` the sample
  kurtosis ``m4 / m2^2`` (``z s / sqrt(2 (n - 1))`` for a normal output);
- exceedance probability: Agresti-Coull, ``z sqrt(p~ (1 - p~) / (n + z^2))`` with
  ``p~ = (x + z^2/2) / (n + z^2)`` (never zero, even with no exceedance yet).

These are the intervals of independent samples; for a scrambled Sobol' design they are conservative.

References
----------
.. [1] A. B. Owen, "Scrambling Sobol' and Niederreiter-Xing points", J. Complexity 14 (1998) 466-489.
.. [2] A. Agresti, B. A. Coull, "Approximate is better than 'exact' for interval estimation of binomial
   proportions", The American Statistician 52 (1998) 119-126.
.. [3] ``docs/validation.md``, section "Studies that grow and stop".
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Generic, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import stats

if TYPE_CHECKING:
    from .sobol_indices import SobolResult

__all__ = [
    "EXTENDABLE_SAMPLINGS",
    "Grown",
    "GrowthStage",
    "StopRule",
    "Target",
    "budget_of",
    "check_extendable",
    "grow",
    "grown_sobol",
    "mc_halfwidths",
    "next_size",
    "parse_until",
    "range_key",
    "ranges_in",
    "sobol_achieved",
    "stages_from_attrs",
    "target_met",
    "tile_ranges",
    "until_attrs",
    "until_summary",
]

#: Designs whose first n points do not depend on the final size.
EXTENDABLE_SAMPLINGS: tuple[str, ...] = ("random", "sobol")


def check_extendable(sampling: str, where: str = "sampling") -> None:
    """Raise a :class:`ValueError` if ``sampling`` cannot grow (nest).

    Parameters
    ----------
    sampling : str
        The design (``"lhs"``, ``"random"`` or ``"sobol"``).
    where : str
        How the user wrote the key, for the message (``"[sensitivity] sampling"``).
    """
    if sampling not in EXTENDABLE_SAMPLINGS:
        raise ValueError(
            f"{where} = {sampling!r} cannot grow: a Latin hypercube of n points is not the first part of one of "
            f"2n points (its strata change), so a larger study would recompute every run. Use one of "
            f"{', '.join(map(repr, EXTENDABLE_SAMPLINGS))} ('sobol' with powers of two) to grow a study or stop "
            "it with a rule"
        )


# ----------------------------------------------------------------------------- chunks by range
_RANGE = re.compile(r"-r(\d{7})-(\d{7})$")


def range_key(prefix: str, start: int, stop: int) -> str:
    """The chunk key of samples (or pick-freeze rows) ``[start, stop)``: ``"{prefix}-r0000000-0000065"``."""
    return f"{prefix}-r{int(start):07d}-{int(stop):07d}"


def ranges_in(keys: Iterable[str], prefix: str) -> set[tuple[int, int]]:
    """The ranges of the chunk keys ``range_key(prefix, a, b)`` among ``keys``."""
    out: set[tuple[int, int]] = set()
    for key in keys:
        if key.startswith(prefix + "-r"):
            m = _RANGE.search(key)
            if m is not None and key == range_key(prefix, int(m.group(1)), int(m.group(2))):
                out.add((int(m.group(1)), int(m.group(2))))
    return out


def tile_ranges(n: int, chunk_size: int, existing: Iterable[tuple[int, int]] = ()) -> list[tuple[int, int]]:
    """Cover ``[0, n)`` with consecutive chunks, reusing the existing ones.

    From the start, the longest existing chunk that begins at the current position and ends within ``n``
    is taken; otherwise a new chunk runs to the next multiple of ``chunk_size``, the start of the next
    existing chunk or ``n``, whichever comes first.  Without existing chunks this is the regular split of
    :func:`stewart_uq.runner.chunk_ranges`.

    Parameters
    ----------
    n : int
        Number of samples (rows), >= 1.
    chunk_size : int
        Samples per new chunk, >= 1.
    existing : iterable of (int, int)
        ``[start, stop)`` ranges of finished chunks.

    Returns
    -------
    list of (int, int)
    """
    if int(chunk_size) < 1:
        raise ValueError(f"chunk_size = {chunk_size!r} is outside the allowed range [1, inf)")
    cs = int(chunk_size)
    ends: dict[int, int] = {}
    for a, b in existing:
        if 0 <= a < b <= n:
            ends[a] = max(ends.get(a, b), b)
    starts = sorted(ends)
    out: list[tuple[int, int]] = []
    a = 0
    while a < n:
        if a in ends:
            b = ends[a]
        else:
            later = [s for s in starts if s > a]
            b = min((a // cs + 1) * cs, n, later[0] if later else n)
        out.append((a, b))
        a = b
    return out


def next_size(n: int, max_samples: int) -> int:
    """The next design size of a growing study: ``min(2 n, max_samples)``."""
    return min(2 * int(n), int(max_samples))


# ----------------------------------------------------------------------------- rules
@dataclass(frozen=True)
class Target:
    """One clause of a stopping rule.

    Attributes
    ----------
    quantity : {"ci", "mean", "std", "p"}
        ``"ci"``: the half-width of the interval of every Sobol index (of kind ``index``); ``"mean"``,
        ``"std"``, ``"p"``: the half-width of the interval of the mean, standard deviation or exceedance
        probability of ``output`` (Monte Carlo).
    limit : float
        The half-width must be below this (absolute [output unit, or - for indices and probabilities], or a
        fraction of the estimate when ``relative``).
    relative : bool
        ``limit`` is relative to the estimate (written with ``%``).
    output : str or None
        Output of a Monte Carlo clause.
    index : {"total", "first"}
        Which Sobol indices a ``"ci"`` clause bounds.
    threshold : float or None
        Threshold of ``p(output > threshold)`` [output unit].
    text : str
        The clause as written.
    """

    quantity: str
    limit: float
    relative: bool = False
    output: str | None = None
    index: str = "total"
    threshold: float | None = None
    text: str = ""


@dataclass(frozen=True)
class StopRule:
    """A parsed stopping rule: every target must hold (see :func:`parse_until`)."""

    targets: tuple[Target, ...]
    text: str

    @property
    def kind(self) -> str:
        """``"sobol"`` (``ci`` clauses) or ``"montecarlo"``."""
        return "sobol" if self.targets[0].quantity == "ci" else "montecarlo"


_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_CLAUSE = re.compile(
    rf"^(?P<q>ci|mean|std|p)\s*(?:\(\s*(?P<arg>[^)]*?)\s*\))?\s*<\s*(?P<lim>{_NUMBER})\s*(?P<pct>%?)$"
)
_GRAMMAR = ("'ci<0.02', 'ci(first)<0.05', 'mean(rmse)<1%', 'std(rmse)<5%', 'p(rmse>2e-4)<0.01'; clauses joined "
            "by ',' or 'and'")


def parse_until(text: str, *, kind: str | None = None, outputs: Sequence[str] | None = None,
                where: str = "until") -> StopRule:
    """Parse a stopping rule (grammar in the module notes).

    Parameters
    ----------
    text : str
        The rule, e.g. ``"ci<0.02"`` or ``"mean(rmse)<1%, p(rmse>2e-4)<0.01"``.
    kind : {"sobol", "montecarlo"}, optional
        The study the rule is for: ``ci`` clauses belong to Sobol studies, the others to Monte Carlo studies.
    outputs : sequence of str, optional
        Allowed output names of the Monte Carlo clauses (default :data:`stewart_uq.outputs.OUTPUTS`).
    where : str
        How the user wrote the key (``"[sensitivity] until"``, ``"--until"``), for messages.

    Returns
    -------
    StopRule

    Raises
    ------
    ValueError
        A clause that does not parse, an unknown output, a limit outside ``(0, inf)`` (or ``(0, 100) %``),
        a relative limit of a Sobol index, or a clause of the wrong study kind; the message names ``where``,
        the clause and the grammar.
    """
    try:
        return _parse(text, kind, outputs)
    except _RuleError as exc:
        raise ValueError(f"{where} = {text!r}: {exc}") from None


class _RuleError(ValueError):
    """What is wrong with a rule (without the key and value, which the caller adds)."""


def _parse(text: str, kind: str | None, outputs: Sequence[str] | None) -> StopRule:
    if outputs is None:
        from .outputs import OUTPUTS

        outputs = tuple(OUTPUTS)
    if not isinstance(text, str) or not text.strip():
        raise _RuleError(f"is not a rule; expected e.g. {_GRAMMAR}")
    parts = [p.strip() for p in re.split(r",|\band\b", text) if p.strip()]
    targets: list[Target] = []
    for part in parts:
        lab = f"clause {part!r}: " if len(parts) > 1 else ""
        m = _CLAUSE.match(part)
        if m is None:
            raise _RuleError(f"clause {part!r} does not parse; expected e.g. {_GRAMMAR}")
        q, arg, pct = m.group("q"), m.group("arg"), m.group("pct") == "%"
        lim = float(m.group("lim"))
        if pct:
            lim /= 100.0
            if not 0.0 < lim < 1.0:
                raise _RuleError(f"{lab}the limit is outside the allowed range "
                                 "(0, 100) %")
        elif not (math.isfinite(lim) and lim > 0.0):
            raise _RuleError(f"{lab}the limit is outside the allowed range (0, inf)")
        if q == "ci":
            index = arg or "total"
            if index not in ("total", "first"):
                raise _RuleError(f"{lab}ci({index}) is not ci(total) or ci(first)")
            if pct:
                raise _RuleError(f"{lab}the half-width of a Sobol index is absolute "
                                 "(indices are fractions of the variance, in [0, 1]); write e.g. ci<0.02")
            targets.append(Target("ci", lim, False, None, index, None, part))
            continue
        if not arg:
            raise _RuleError(f"{lab}{part!r} names no output; write {q}(OUTPUT) with OUTPUT one of "
                             f"{', '.join(outputs)}")
        thr: float | None = None
        out = arg
        if q == "p":
            pm = re.match(rf"^(\w+)\s*>\s*({_NUMBER})$", arg)
            if pm is None:
                raise _RuleError(f"{lab}write p(OUTPUT>VALUE), e.g. p(rmse>2e-4)<0.01")
            out, thr = pm.group(1), float(pm.group(2))
        elif ">" in arg:
            raise _RuleError(f"{lab}only p(...) takes a threshold")
        if out not in outputs:
            import difflib

            close = difflib.get_close_matches(out, list(outputs), n=1)
            hint = f" Did you mean {close[0]!r}?" if close else ""
            raise _RuleError(f"{lab}output {out!r} is not one of "
                             f"{', '.join(outputs)}.{hint}")
        targets.append(Target(q, lim, pct, out, "total", thr, part))
    kinds = {"sobol" if t.quantity == "ci" else "montecarlo" for t in targets}
    if len(kinds) > 1:
        raise _RuleError("mixes Sobol clauses (ci) with Monte Carlo clauses (mean, std, p)")
    if kind is not None and kinds != {kind}:
        need = "ci clauses (e.g. ci<0.02)" if kind == "sobol" else "mean/std/p clauses (e.g. mean(rmse)<1%)"
        raise _RuleError(f"a {'Sobol' if kind == 'sobol' else 'Monte Carlo'} study stops on "
                         f"{need}")
    return StopRule(tuple(targets), text.strip())




def _z(confidence: float) -> float:
    return float(stats.norm.ppf(0.5 + confidence / 2.0))


def mc_halfwidths(y: ArrayLike, target: Target, confidence: float = 0.95) -> tuple[float, float]:
    """Estimate and interval half-width of one Monte Carlo target over the finite values of ``y``.

    Parameters
    ----------
    y : array_like, shape (n,)
        Output of every sample [output unit]; NaN (failed runs) are ignored.
    target : Target
        A ``"mean"``, ``"std"`` or ``"p"`` clause.
    confidence : float
        Level of the interval, in (0, 1).

    Returns
    -------
    (float, float)
        The estimate and the half-width (absolute, in the unit of the estimate); NaN with fewer than 3
        finite values.
    """
    v = np.asarray(y, dtype=float)
    v = v[np.isfinite(v)]
    n = v.size
    z = _z(confidence)
    if n < 3:
        return math.nan, math.nan
    if target.quantity == "mean":
        return float(v.mean()), z * float(v.std(ddof=1)) / math.sqrt(n)
    if target.quantity == "std":
        s = float(v.std(ddof=1))
        c = v - v.mean()
        m2 = float(np.mean(c**2))
        kappa = float(np.mean(c**4)) / m2**2 if m2 > 0 else 3.0
        return s, z * s * math.sqrt(max(kappa - (n - 3.0) / (n - 1.0), 0.0) / (4.0 * n))
    if target.quantity == "p":
        assert target.threshold is not None
        x = float(np.count_nonzero(v > target.threshold))
        nt = n + z * z
        pt = (x + z * z / 2.0) / nt
        return x / n, z * math.sqrt(pt * (1.0 - pt) / nt)
    raise ValueError(f"mc_halfwidths: {target.text!r} is not a Monte Carlo clause")


def target_met(estimate: float, halfwidth: float, target: Target) -> tuple[float, bool]:
    """The achieved measure of a target (relative when the target is) and whether it holds."""
    if not math.isfinite(halfwidth):
        return math.nan, False
    achieved = halfwidth / abs(estimate) if target.relative else halfwidth
    if target.relative and estimate == 0.0:
        achieved = math.inf
    return float(achieved), bool(achieved < target.limit)


@dataclass(frozen=True)
class GrowthStage:
    """One stage of a growing study.

    Attributes
    ----------
    n : int
        Design size of the stage (samples per speed, or base samples of a Sobol design).
    runs : int
        Simulations (model evaluations) the design of this size holds.
    achieved : dict of str to float
        Achieved measure of every clause (its half-width, or half-width over estimate for ``%`` clauses; for
        Monte Carlo clauses the worst speed).
    met : bool
        Whether every clause holds.
    """

    n: int
    runs: int
    achieved: dict[str, float] = field(default_factory=dict)
    met: bool = False


def sobol_achieved(result: Any, rule: StopRule) -> tuple[dict[str, float], bool]:
    """The largest half-width of the indices of each ``ci`` clause in a
    :class:`~stewart_uq.sobol_indices.SobolResult` (individual indices and, with groups, the group indices).

    Raises
    ------
    ValueError
        ``ci(first)`` on a result without first-order indices (scheme ``"total"``).
    """
    out: dict[str, float] = {}
    ok = True
    groups = getattr(result, "groups", None) or {}
    for t in rule.targets:
        conf = result.total_conf if t.index == "total" else result.first_conf
        if conf is None:
            raise ValueError(f"until: {t.text!r} needs first-order indices: use scheme = 'first-and-total'")
        key = "total_conf" if t.index == "total" else "first_conf"
        values = np.concatenate([np.asarray(conf, dtype=float).ravel(),
                                 np.array([float(v[key]) for v in groups.values()], dtype=float)])
        worst = float(np.max(values)) if values.size and np.all(np.isfinite(values)) else math.nan
        out[t.text] = worst
        ok &= bool(math.isfinite(worst) and worst < t.limit)
    return out, ok


def grown_sobol(
    model: Callable[[NDArray[np.float64]], ArrayLike],
    uncertainty: Any,
    until: str | StopRule,
    *,
    n_start: int,
    max_samples: int,
    seed: int,
    scheme: str = "total",
    sampling: str = "sobol",
    bootstrap: int = 500,
    confidence: float = 0.95,
) -> tuple[SobolResult, list[GrowthStage]]:
    """Sobol indices of a vectorised model, doubling a nested design until a rule holds.

    Each model evaluation is made once: the rows a larger design shares with the smaller one are reused.
    The result at the final size is the one :func:`stewart_uq.sobol_indices.sobol` gives with that size (same design,
    same outputs, same bootstrap).

    Parameters
    ----------
    model : callable
        ``model(x) -> y``, ``x`` of shape ``(m, k)`` [physical units].
    uncertainty : UncertaintyLike or sequence of frozen scipy.stats distributions
    until : str or StopRule
        ``ci`` clauses (:func:`parse_until`).
    n_start, max_samples : int
        First design size and budget of base samples (``n_start <= max_samples``).
    seed : int
        Seed of the design and of the bootstrap.
    scheme, sampling, bootstrap, confidence
        As in :func:`stewart_uq.sobol_indices.sobol`; ``sampling`` must nest.

    Returns
    -------
    (SobolResult, list of GrowthStage)
    """
    from .sobol_indices import _resolve_uncertainty, analyze, sobol_design

    rule = until if isinstance(until, StopRule) else parse_until(until, kind="sobol")
    check_extendable(sampling)
    if not 2 <= int(n_start) <= int(max_samples):
        raise ValueError(f"n_start = {n_start!r} and max_samples = {max_samples!r}: need 2 <= n_start <= "
                         "max_samples")
    _, names = _resolve_uncertainty(uncertainty, None, "grown_sobol")
    done: list[NDArray[np.float64]] = []  # (rows, n_blocks) outputs of the evaluated pick-freeze rows

    def stage(n: int, folder: str | Path | None, fresh: bool) -> tuple[SobolResult, int, int]:
        design = sobol_design(len(names), n, scheme=scheme, sampling=sampling, seed=seed)
        rows_done = sum(b.shape[0] for b in done)
        if n > rows_done:
            new = design.subset(slice(rows_done, n))
            x = new.physical(uncertainty)
            done.append(np.asarray(model(x), dtype=float).reshape(new.n_blocks, new.n).T)
        y = np.vstack(done)[:n].T.ravel()
        res = analyze(design, y, names=names, bootstrap=bootstrap, confidence=confidence, seed=seed)
        return res, 0, 0

    def judge(res: SobolResult, n: int) -> GrowthStage:
        achieved, ok = sobol_achieved(res, rule)
        return GrowthStage(n, res.n_evaluations, achieved, ok)

    grown = grow(stage, judge, n_start=int(n_start), budget=int(max_samples), out=None, temporary=False)
    return grown.result, list(grown.stages)


R = TypeVar("R")


def budget_of(max_samples: int | None, start: int) -> int:
    """The budget of a growing study: ``max_samples``, by default 16 times the first size."""
    return int(max_samples) if max_samples is not None else 16 * int(start)


@dataclass(frozen=True)
class Grown(Generic[R]):
    """What :func:`grow` did: the result of the last stage, every stage, the chunks computed and resumed.

    Attributes
    ----------
    result : object
        The study at its final size.
    stages : tuple of GrowthStage
        Every stage, in order.
    computed : int
        Chunks computed over all stages.
    resumed : int
        Chunks found in the folder by the first stage (the later ones find those of the earlier stages).
    """

    result: R
    stages: tuple[GrowthStage, ...]
    computed: int
    resumed: int


def grow(
    stage: Callable[[int, str | Path | None, bool], tuple[R, int, int]],
    judge: Callable[[R, int], GrowthStage],
    *,
    n_start: int,
    budget: int,
    out: str | Path | None,
    overwrite: bool = False,
    temporary: bool = True,
) -> Grown[R]:
    """Double a nested design from ``n_start`` until a stopping rule holds or ``budget`` is reached.

    Every stage runs on the same checkpoint folder (``out``, else a temporary one removed at the end), so a
    stage computes only the chunks the previous ones do not hold.

    Parameters
    ----------
    stage : callable
        ``stage(n, folder, overwrite) -> (result, chunks computed, chunks resumed)``: the study of size ``n``
        on ``folder`` (``overwrite`` is true for the first stage only, when asked for).  A stage that keeps
        its earlier evaluations itself gets ``folder = None`` (``out = None, temporary = False``).
    judge : callable
        ``judge(result, n) -> GrowthStage``: the achieved measures of the rule and whether it holds.
    n_start, budget : int
        First size and largest size (:func:`next_size`).
    out : path or None
        Checkpoint folder.
    overwrite : bool
        Discard the checkpoints of another configuration (first stage).
    temporary : bool
        Without ``out``, run the stages on a temporary folder (default) rather than on none.

    Returns
    -------
    Grown
    """
    import tempfile

    tmp = tempfile.TemporaryDirectory(prefix="stewart-uq-grow-") if out is None and temporary else None
    folder = tmp.name if tmp is not None else out
    stages: list[GrowthStage] = []
    computed = resumed = 0
    n = int(n_start)
    try:
        while True:
            res, done, found = stage(n, folder, overwrite)
            overwrite = False
            computed += int(done)
            resumed += int(found) if not stages else 0
            stages.append(judge(res, n))
            if stages[-1].met or n >= budget:
                break
            n = next_size(n, budget)
    finally:
        if tmp is not None:
            tmp.cleanup()
    return Grown(res, tuple(stages), computed, resumed)


def until_attrs(text: str, budget: int, confidence: float, stages: Sequence[GrowthStage]) -> dict[str, Any]:
    """NetCDF attributes of a stopped study: the rule, the budget and every stage as JSON."""
    import json

    last = stages[-1]
    return {
        "until": text, "until_met": int(last.met), "until_budget": int(budget), "until_confidence": confidence,
        "until_samples": int(last.n), "until_runs": int(last.runs),
        "until_achieved": json.dumps(last.achieved),
        "until_stages": json.dumps([{"n": s.n, "runs": s.runs, "achieved": s.achieved, "met": s.met}
                                    for s in stages]),
    }


def stages_from_attrs(attrs: Any) -> list[GrowthStage]:
    """The stages recorded by a stopped study (``attrs["until_stages"]``, JSON); empty without a rule."""
    import json

    text = attrs.get("until_stages") if hasattr(attrs, "get") else None
    if not text:
        return []
    return [GrowthStage(int(s["n"]), int(s["runs"]), {str(k): float(v) for k, v in s["achieved"].items()},
                        bool(s["met"])) for s in json.loads(str(text))]


def until_summary(attrs: Any) -> list[str]:
    """Text lines on the stopping rule of a study: the rule, whether it held, and every stage.

    Returns an empty list for a study without a rule.
    """
    stages = stages_from_attrs(attrs)
    if not stages:
        return []
    last = stages[-1]
    state = "met" if last.met else f"NOT met within the budget of {int(attrs['until_budget'])} samples"
    lines = [f"stopping rule {attrs['until']!r} ({float(attrs['until_confidence']):.0%} intervals): {state} at "
             f"n = {last.n} ({last.runs} runs, none computed twice)"]
    for s in stages:
        ach = ", ".join(f"{k}: {v:.4g}" for k, v in s.achieved.items())
        lines.append(f"  n = {s.n:6d}, {s.runs:7d} runs: {ach}{'  <- met' if s.met else ''}")
    return lines
