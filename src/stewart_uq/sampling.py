"""Seeds and designs of the unit hypercube: one policy for the Monte Carlo and the Sobol layers.

Every random function of the package takes an explicit seed, an ``int >= 0`` or a
:class:`numpy.random.Generator` (``None`` is refused: it would draw unrepeatable numbers).  An int seeds a fresh
generator, :func:`generator` (one stream: a Monte Carlo design), or a :class:`numpy.random.SeedSequence` child per
purpose, :func:`stream` (several independent streams from one seed: a Sobol design and its bootstrap); a
Generator is used, and advanced, as it is.

:func:`unit_points` draws ``n`` points of ``(0, 1)^d``: a Latin hypercube (every one of the ``n`` equal strata of
every column holds one point), independent uniform points, or a scrambled Sobol' sequence.  Values are strictly
inside (0, 1): an exact 0 (probability 2**-53 per value) becomes the smallest positive float, which stays in its
stratum, so that every inverse CDF is finite.
"""

from __future__ import annotations

import difflib
import inspect
import warnings
from typing import Any, Literal, TypeAlias, get_args

import numpy as np
from numpy.typing import NDArray
from scipy.stats import qmc

from ._checks import is_integer

__all__ = ["SAMPLING_METHODS", "Method", "Seed", "check_seed", "generator", "stream", "unit_points"]

#: Designs of the unit hypercube.
Method = Literal["lhs", "random", "sobol"]
SAMPLING_METHODS: tuple[str, ...] = get_args(Method)
Seed: TypeAlias = int | np.integer | np.random.Generator

#: Smallest and largest unit-cube values handed to an inverse CDF.
U_LOW = float(np.nextafter(0.0, 1.0))
U_HIGH = float(np.nextafter(1.0, 0.0))


def check_seed(seed: Any, where: str) -> None:
    """Refuse a missing seed (``None``), one of the wrong type, or a negative one, naming ``where``.

    Raises
    ------
    TypeError
        ``None``, a bool or a non-integer.
    ValueError
        A negative integer.
    """
    if isinstance(seed, np.random.Generator):
        return
    if seed is None:
        raise TypeError(f"{where}: an explicit seed is required (an int >= 0 or a numpy.random.Generator); "
                        "None would draw unrepeatable numbers")
    if not is_integer(seed):
        raise TypeError(f"{where}: seed must be an int >= 0 or a numpy.random.Generator, got seed = {seed!r} "
                        f"of type {type(seed).__name__}")
    if int(seed) < 0:
        raise ValueError(f"{where}: seed = {int(seed)!r} is outside the allowed range [0, inf)")


def generator(seed: Seed, where: str) -> np.random.Generator:
    """One stream: ``numpy.random.default_rng(seed)`` for an int, the Generator itself otherwise."""
    check_seed(seed, where)
    return seed if isinstance(seed, np.random.Generator) else np.random.default_rng(int(seed))


def stream(seed: Seed, purpose: int) -> np.random.Generator:
    """The stream of one ``purpose`` of a seed: a SeedSequence child of an int seed, or the given Generator."""
    if isinstance(seed, np.random.Generator):
        return seed
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(purpose,)))


def qmc_engine(cls: type[qmc.QMCEngine], d: int, rng: np.random.Generator, **kwargs: Any) -> qmc.QMCEngine:
    """A SciPy QMC engine driven by ``rng`` (``rng=`` since SciPy 1.15, ``seed=`` before)."""
    if "rng" in inspect.signature(cls.__init__).parameters:
        return cls(d=d, rng=rng, **kwargs)
    return cls(d=d, seed=rng, **kwargs)  # pragma: no cover - scipy < 1.15


def check_method(method: Any, where: str) -> str:
    """``method`` if it is one of :data:`SAMPLING_METHODS`, else a ValueError with the closest spelling."""
    if method not in SAMPLING_METHODS:
        close = difflib.get_close_matches(str(method), SAMPLING_METHODS, n=1, cutoff=0.5)
        hint = f" Did you mean {close[0]!r}?" if close else ""
        raise ValueError(f"{where}: method = {method!r} is not one of {', '.join(SAMPLING_METHODS)}.{hint}")
    return str(method)


def unit_points(d: int, n: int, method: str, rng: np.random.Generator) -> NDArray[np.float64]:
    """``n`` points of the open unit hypercube ``(0, 1)^d`` [-], shape ``(n, d)``.

    Parameters
    ----------
    d, n : int
        Dimension and number of points (>= 1).
    method : {"lhs", "random", "sobol"}
        Latin hypercube (:class:`scipy.stats.qmc.LatinHypercube`, random positions inside the cells),
        independent uniform points, or a scrambled Sobol' sequence (``random_base2`` when ``n`` is a power of 2,
        the balanced case; the caller warns otherwise).
    rng : numpy.random.Generator
        The stream (advanced).
    """
    if method == "lhs":
        u = qmc_engine(qmc.LatinHypercube, d, rng).random(n)
    elif method == "random":
        u = rng.random((n, d))
    else:
        engine = qmc_engine(qmc.Sobol, d, rng, scramble=True)
        m = n.bit_length() - 1
        if n == 1 << m:
            u = engine.random_base2(m)
        else:
            with warnings.catch_warnings():  # the caller says what an unbalanced size means for its design
                warnings.simplefilter("ignore", UserWarning)
                u = engine.random(n)
    clipped: NDArray[np.float64] = np.clip(np.asarray(u, dtype=float), U_LOW, U_HIGH)
    return clipped
