"""Uncertain parameters (paper eq. 8) and sampling of the unit hypercube.

An uncertain parameter follows the multiplicative model of eq. (8) of the paper,

.. math:: a(\\theta) = a_0 \\, (1 + \\delta_a \\, \\xi(\\theta)),

with :math:`a_0` the mean (nominal) value, :math:`\\delta_a` the *dispersion level* (a coefficient of
variation, given as a fraction: 0.1 % is ``0.001``) and :math:`\\xi` a unit random variable.  Samples are
drawn in the unit hypercube ``(0, 1)^k`` (Latin hypercube by default, as in the paper, section 3) and
mapped to physical values through the inverse CDF of :math:`\\xi` (:meth:`UncertaintyModel.ppf`).

The objects of this module are the protocol the Monte Carlo and Sobol layers use: anything with a
``names`` attribute and a ``ppf(u)`` method mapping an ``(N, k)`` array of unit-cube values to physical
values (see :class:`SupportsPPF`).

Reproducibility
---------------
Every random function takes an explicit ``seed`` (an ``int`` or a :class:`numpy.random.Generator`);
there is no global random state and ``seed=None`` is refused.  The samples of a design are drawn *once for
the whole design* (:func:`sample`) and later split into chunks by slicing (``samples.params[i:j]``), so the
chunk size, the executor or a resumed run never change the numbers.  Drawing each chunk with its own call
would break the Latin hypercube stratification and make results depend on the chunking.

References
----------
.. [1] The paper's section 3, eq. (8), and Table 2 (dispersion levels); ``docs/paper.md``.
.. [2] ``docs/conventions.md``, section "Uncertainty and sensitivity".
.. [3] M. D. McKay, R. J. Beckman, W. J. Conover, "A comparison of three methods for selecting values of
   input variables in the analysis of output from a computer code", Technometrics 21 (1979) 239-245.
"""

from __future__ import annotations

import dataclasses
import math
import re
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal, Protocol, overload, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import stats

from . import paper as _paper
from . import sampling as _sampling
from ._checks import check_keys, did_you_mean, is_integer, is_real
from .params import FIELD_RANGES, JOINT_ERRORS, MODEL_OPTIONS, OFFSET_FIELDS, ParameterError, RobotParameters

if TYPE_CHECKING:  # pragma: no cover
    import xarray as xr

__all__ = [
    "DISTRIBUTIONS",
    "SAMPLING_METHODS",
    "Samples",
    "SupportsPPF",
    "UncertainParameter",
    "UncertaintyModel",
    "expand_parameter_names",
    "expand_parameter_table",
    "sample",
    "sample_unit",
]

#: Distributions of the unit variable xi of eq. (8).
DISTRIBUTIONS: tuple[str, ...] = ("normal", "uniform", "truncnormal", "lognormal")
#: Designs of the unit hypercube accepted by :func:`sample_unit`.
SAMPLING_METHODS = _sampling.SAMPLING_METHODS

_SQRT3 = math.sqrt(3.0)

Distribution = Literal["normal", "uniform", "truncnormal", "lognormal"]
Method = _sampling.Method
OnInvalid = Literal["raise", "flag"]
Seed = _sampling.Seed


#: Allowed ranges of every uncertain-parameter name: the robot's scalar fields and the per-joint errors
#: (unbounded, metres; see :data:`~stewart_uq.params.JOINT_ERRORS`).
PARAMETER_RANGES: dict[str, tuple[float, float, bool, bool, str]] = {
    **FIELD_RANGES, **{name: (-math.inf, math.inf, True, True, "m") for name in JOINT_ERRORS}}
_PATTERN = re.compile(r"^(?:([bp])(\*|[1-6]+)(?:_(\*|[xyz]+))?|dq(\*|[1-6]+))$")


# ---------------------------------------------------------------------------------------------- helpers
def expand_parameter_names(key: str) -> tuple[str, ...]:
    """The uncertain-parameter names a key of ``[uncertainty.parameters]`` stands for.

    Besides every single name (``rp``, ``b2_z``, ``dq4``, ...), a key can name several joint errors at once:

    - ``b<legs>_<axes>`` / ``p<legs>_<axes>``: base / platform joint centres, ``<legs>`` ``*`` (all six) or
      leg digits (``135``), ``<axes>`` ``*`` or ``xyz`` or a subset (``xy``); ``b*`` alone is ``b*_xyz``;
    - ``dq<legs>``: encoder zero offsets, ``dq*`` all six.

    Parameters
    ----------
    key : str

    Returns
    -------
    tuple of str
        The names, leg by leg then axis by axis (``b*_xy``: b1_x, b1_y, b2_x, ...); ``(key,)`` for a
        plain name, ``()`` for a key that is neither a name nor a pattern.
    """
    if key in PARAMETER_RANGES:
        return (key,)
    m = _PATTERN.match(key)
    if m is None:
        return ()
    kind, legs, axes, dq_legs = m.groups()
    if dq_legs is not None:
        leg_list = "123456" if dq_legs == "*" else dq_legs
        return tuple(dict.fromkeys(f"dq{leg}" for leg in leg_list))
    leg_list = "123456" if legs == "*" else legs
    ax_list = "xyz" if axes in (None, "*") else axes
    return tuple(dict.fromkeys(f"{kind}{leg}_{ax}" for leg in leg_list for ax in ax_list))


def expand_parameter_table(table: Mapping[str, Any], where: str = "parameters") -> dict[str, Any]:
    """Expand the pattern keys of a ``{name or pattern: spec}`` table into one entry per name.

    A plain name given besides a pattern that covers it overrides the pattern for that name (a common
    tolerance for ``b*_xyz`` and a tighter one for ``b1_z``, say); two patterns covering the same name are
    an error.  See :func:`expand_parameter_names`.

    Raises
    ------
    ValueError
        A key that is neither a parameter name nor a pattern (with the closest name), or two patterns
        naming the same parameter.
    """
    out: dict[str, Any] = {}
    origin: dict[str, str] = {}
    explicit: dict[str, Any] = {}
    for key, spec in table.items():
        names = expand_parameter_names(str(key))
        if not names and key in MODEL_OPTIONS:
            raise ValueError(
                f"{where}: {key!r} is a model option (one of {', '.join(map(repr, MODEL_OPTIONS[key]))}), not a "
                f"number: set it for the robot ([robot] {key} = ...) and compare readings with `stewart-uq "
                "model-form`; it cannot be uncertain")
        if not names:
            raise ValueError(
                f"{where}: unknown parameter {key!r}.{_suggest(key, PARAMETER_RANGES)} Valid names: the robot "
                f"fields {', '.join(FIELD_RANGES)}, the joint errors b1_x .. b6_z, p1_x .. p6_z, dq1 .. dq6, "
                "and patterns of them (b*_xyz, p135_z, dq*)")
        if names == (key,):
            explicit[key] = spec
            out.setdefault(key, spec)
            continue
        for n in names:
            if n in origin:
                raise ValueError(f"{where}: {n} is named by both {origin[n]!r} and {key!r}; give it once "
                                 "(a plain name may override a pattern)")
            origin[n] = str(key)
            out.setdefault(n, spec)
    out.update(explicit)
    return out


def _suggest(word: str, choices: Iterable[str]) -> str:
    """A ``" Did you mean 'x'?"`` hint, or an empty string."""
    return did_you_mean(word, choices, form=" Did you mean {!r}?")


def _range_text(name: str) -> str:
    lo, hi, lo_open, hi_open, unit = PARAMETER_RANGES[name]
    return f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'} {unit}"


def _in_range(name: str, arr: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Element-wise: is ``arr`` finite and inside ``PARAMETER_RANGES[name]``?"""
    lo, hi, lo_open, hi_open, _ = PARAMETER_RANGES[name]
    ok = np.isfinite(arr)
    ok &= (arr > lo) if lo_open else (arr >= lo)
    ok &= (arr < hi) if hi_open else (arr <= hi)
    return ok


def _as_float(owner: str, name: str, value: Any) -> float:
    if not is_real(value):
        raise TypeError(f"{owner}.{name} = {value!r} is not a real number")
    return float(value)


def _check_unit(u: ArrayLike, what: str) -> NDArray[np.float64]:
    arr = np.asarray(u, dtype=float)
    bad = ~((arr > 0.0) & (arr < 1.0))
    if np.any(bad):
        flat = np.flatnonzero(bad)
        raise ValueError(
            f"{what}: unit-cube value {float(arr.ravel()[flat[0]])!r} (flat index {flat[0]}; {flat.size} invalid) "
            "is outside the open interval (0, 1)"
        )
    return arr


@runtime_checkable
class SupportsPPF(Protocol):
    """What the Monte Carlo and Sobol layers need of an input model.

    Attributes
    ----------
    names : tuple of str
        Names of the ``k`` inputs, in column order.
    """

    @property
    def names(self) -> tuple[str, ...]: ...

    def ppf(self, u: ArrayLike) -> NDArray[np.float64]:
        """Map unit-cube values of shape ``(N, k)`` to physical values of shape ``(N, k)``."""
        ...


# ---------------------------------------------------------------------------------------------- parameter
@dataclass(frozen=True)
class UncertainParameter:
    """One uncertain parameter: a field of the robot with a probability law.

    The law is given by its *scale*, exactly one of

    - ``dispersion`` ``delta``: the paper's eq. (8), ``a = a0 (1 + delta xi)``, a relative spread;
    - ``std``: an absolute standard deviation ``sigma`` [field unit], ``a = a0 + sigma xi`` (for
      tolerances around zero, where a relative spread means nothing);
    - ``low`` and ``high``: bounds [field unit] (``"uniform"``: ``a ~ U[low, high]``; ``"truncnormal"``:
      the truncation bounds, see below),

    and its ``distribution``.

    Parameters
    ----------
    name : str
        Field of :class:`~stewart_uq.params.RobotParameters` (``rp``, ``phi_p``, ``rb``, ``phi_b``, ``s``,
        ``r_leg_u``, ``r_leg_d``, ``rho_p``, ``rho_l``, ``hp``, ``cu``, ``cp``, ``cs``, ``z0``, ``g``, ``mp``).
    mean : float or None, optional
        Mean (nominal) value ``a0`` in the SI unit of the field [field unit; angles in rad].  ``None``
        (default) takes it from the base robot when the parameter is used in an :class:`UncertaintyModel`
        (for ``mp`` with ``base.mp is None``: the platform-cylinder mass ``base.platform_cylinder_mass()``);
        with ``low``/``high`` and no ``mean``, the middle of the bounds.
    dispersion : float, optional
        Dispersion level ``delta`` [-] as a fraction (0.1 % is ``0.001``), >= 0: the coefficient of
        variation of ``a`` (standard deviation ``a0 * delta``), except for ``"truncnormal"`` where it is
        that of the parent normal (see Notes).
    distribution : {"normal", "uniform", "truncnormal", "lognormal"}, optional
        ``"normal"`` (default, the paper): ``xi ~ N(0, 1)``.  ``"uniform"``: ``xi ~ U[-sqrt(3), sqrt(3)]``
        (zero mean, unit variance), or ``U[low, high]`` with bounds.  ``"truncnormal"``: a normal truncated to
        ``[-truncation, truncation]`` standard deviations, or to ``[low, high]`` with bounds (then the parent
        normal has mean ``mean`` (default the middle) and standard deviation ``std``, or ``dispersion * a0``,
        or by default ``(high - low) / (2 truncation)``).  ``"lognormal"``: ``a = exp(mu + s z)``, ``z ~ N(0,
        1)``, with mean ``a0`` and standard deviation ``a0 delta`` (or ``std``): ``s^2 = ln(1 + (sd/a0)^2)``,
        ``mu = ln a0 - s^2 / 2``; always positive.
    truncation : float, optional
        Truncation half-width of ``"truncnormal"`` in standard deviations of the parent normal [-], > 0;
        default 3.  Refused for the other distributions (it would do nothing).
    std : float, optional
        Absolute standard deviation [field unit], >= 0 (instead of ``dispersion``).
    low, high : float, optional
        Bounds [field unit], ``low < high`` (``"uniform"`` and ``"truncnormal"`` only).

    Raises
    ------
    ValueError
        Unknown ``name`` or ``distribution`` (with the closest valid spelling), no scale or two scales,
        negative or non-finite values, bounds for a law that has none; :class:`~stewart_uq.params.ParameterError`
        (a ``ValueError``) for a ``mean`` outside the range of the field.

    Notes
    -----
    For ``"truncnormal"`` with ``dispersion`` the standard deviation of ``xi`` is not 1 but
    ``sqrt(1 - 2 c phi(c) / (2 Phi(c) - 1))`` with ``c = truncation`` (0.9866 for ``c = 3``), so the
    coefficient of variation of ``a`` is ``delta`` times that factor; ``delta`` keeps the meaning of the
    paper's normal model, and the tails beyond ``c`` sigma (0.27 % of the mass for ``c = 3``) are cut, which
    keeps wide dispersions away from non-physical values.
    """

    name: str
    mean: float | None = None
    dispersion: float | None = None
    distribution: Distribution = "normal"
    truncation: float | None = None
    std: float | None = None
    low: float | None = None
    high: float | None = None

    def __post_init__(self) -> None:
        owner = "UncertainParameter"
        if not isinstance(self.name, str):
            raise TypeError(f"{owner}.name = {self.name!r} must be a str")
        if self.name not in PARAMETER_RANGES:
            raise ValueError(
                f"{owner}.name = {self.name!r} is not a field of RobotParameters nor a joint error."
                f"{_suggest(self.name, PARAMETER_RANGES)} Valid names: {', '.join(FIELD_RANGES)}, "
                "b1_x .. b6_z, p1_x .. p6_z, dq1 .. dq6"
            )
        me = f"{owner}({self.name})"
        if self.distribution not in DISTRIBUTIONS:
            raise ValueError(
                f"{me}.distribution = {self.distribution!r} is not one of "
                f"{', '.join(DISTRIBUTIONS)}.{_suggest(self.distribution, DISTRIBUTIONS)}"
            )
        for key in ("dispersion", "std", "low", "high", "mean"):
            value = getattr(self, key)
            if value is not None:
                v = _as_float(me, key, value)
                if not math.isfinite(v):
                    raise ValueError(f"{me}.{key} = {value!r} is not a finite number")
                object.__setattr__(self, key, v)
        for key in ("dispersion", "std"):
            value = getattr(self, key)
            if value is not None and value < 0.0:
                unit = "(a fraction: 0.1 % is 0.001)" if key == "dispersion" else self.unit
                raise ValueError(f"{me}.{key} = {value!r} is outside the allowed range [0, inf) {unit}")
        bounds = (self.low is not None, self.high is not None)
        if any(bounds) and not all(bounds):
            raise ValueError(f"{me}: give both low and high [{self.unit}], got only "
                             f"{'low' if bounds[0] else 'high'}")
        has_bounds = all(bounds)
        if has_bounds:
            assert self.low is not None and self.high is not None
            if not self.low < self.high:
                raise ValueError(f"{me}: low = {self.low!r} must be below high = {self.high!r} [{self.unit}]")
            if self.distribution not in ("uniform", "truncnormal"):
                raise ValueError(
                    f"{me}: low/high bound the law, but a {self.distribution!r} law is unbounded; use "
                    "distribution = 'uniform' or 'truncnormal' with low/high, or give dispersion or std")
        scales = [k for k in ("dispersion", "std") if getattr(self, k) is not None]
        if len(scales) > 1:
            raise ValueError(f"{me}: give one of dispersion [-] or std [{self.unit}], got both")
        if not scales and not has_bounds:
            raise TypeError(f"{me}: the spread is required: dispersion (a fraction: 0.1 % is 0.001), "
                            f"std [{self.unit}] or low/high [{self.unit}]")
        if has_bounds and self.distribution == "uniform":
            if scales:
                raise ValueError(f"{me}: a uniform law on [low, high] takes no {scales[0]}")
            if self.mean is not None:
                raise ValueError(f"{me}: a uniform law on [low, high] has its mean in the middle; give no mean")
        if self.truncation is not None and self.distribution != "truncnormal":
            raise ValueError(f"{me}: truncation = {self.truncation!r} applies to distribution = 'truncnormal' "
                             f"only (distribution = {self.distribution!r})")
        trunc = _as_float(me, "truncation", 3.0 if self.truncation is None else self.truncation)
        if not (math.isfinite(trunc) and trunc > 0.0):
            raise ValueError(
                f"{me}.truncation = {self.truncation!r} is outside the allowed range (0, inf) standard deviations"
            )
        object.__setattr__(self, "truncation", trunc if self.distribution == "truncnormal" else None)
        if self.mean is not None and not _in_range(self.name, np.asarray(self.mean)):
            raise ParameterError(
                f"{me}.mean = {self.mean!r} is outside the allowed range {_range_text(self.name)}"
            )
        if has_bounds and self.mean is not None:
            assert self.low is not None and self.high is not None
            if not self.low <= self.mean <= self.high:
                raise ValueError(f"{me}: mean = {self.mean!r} is outside [low, high] = "
                                 f"[{self.low!r}, {self.high!r}] {self.unit}")
        if self.is_joint_error and self.dispersion is not None:
            raise ValueError(
                f"{me}.dispersion = {self.dispersion!r}: a relative dispersion (eq. 8) means nothing for a "
                f"joint error, whose nominal value is 0 m; give an absolute std [m] or low/high [m] "
                f"(e.g. std = 1e-4 for 0.1 mm)")
        if self.is_joint_error and self.distribution == "lognormal":
            raise ValueError(f"{me}.distribution = 'lognormal' needs a positive mean; a joint error is centred "
                             "on 0 m: use 'normal', 'uniform' or 'truncnormal'")
        if self.distribution == "lognormal" and self.mean is not None and self.mean <= 0.0:
            raise ValueError(f"{me}: a lognormal law needs a positive mean, got {self.mean!r} {self.unit}")

    @property
    def unit(self) -> str:
        """SI unit of the parameter (from ``FIELD_RANGES``; metres for a joint error)."""
        return PARAMETER_RANGES[self.name][4]

    @property
    def is_joint_error(self) -> bool:
        """Whether the parameter is a per-joint error (``b1_x`` .. ``dq6``, :data:`~stewart_uq.params.JOINT_ERRORS`)."""
        return self.name in JOINT_ERRORS

    @property
    def bounded(self) -> bool:
        """Whether the law is given by ``low``/``high``."""
        return self.low is not None

    def resolve_mean(self, base: RobotParameters) -> float:
        """The mean ``a0`` [field unit]: ``self.mean``, the middle of the bounds, else the value of ``base``.

        Parameters
        ----------
        base : RobotParameters
            A single robot providing the nominal values.

        Returns
        -------
        float
            ``self.mean`` if given; with bounds the middle ``(low + high) / 2``; otherwise
            ``getattr(base, name)``, or for ``mp`` with ``base.mp is None`` the platform-cylinder mass
            ``rho_p pi rp^2 hp`` [kg].
        """
        if self.mean is not None:
            return self.mean
        if self.low is not None and self.high is not None:
            return 0.5 * (self.low + self.high)
        if base.is_batch:
            raise ValueError(
                f"UncertainParameter({self.name}): the base robot must be a single robot, "
                f"got a batch of {base.batch_size}"
            )
        if self.is_joint_error:
            return float(base.joint_error(self.name))
        value = getattr(base, self.name)
        if value is None and self.name == "mp":  # mp = None: the platform cylinder
            value = base.platform_cylinder_mass()
        if value is None:  # leg_wall, len_lower, m_lower, ...: a field of a model option the base does not use
            raise ParameterError(
                f"UncertainParameter({self.name}): the base robot does not set {self.name} (it belongs to a model "
                "option the base robot does not use, e.g. legs = 'given' for m_lower, legs = 'hollow' for "
                "leg_wall); set it on the robot or give the parameter a mean"
            )
        return float(value)

    def xi(self, u: ArrayLike) -> NDArray[np.float64]:
        """Inverse CDF of the unit variable ``xi`` [-] at unit-cube values ``u`` in (0, 1).

        For ``"lognormal"`` and bounded laws this is the standard normal (resp. the unit interval) variable
        that :meth:`ppf` maps; ``xi`` has zero mean and unit variance for ``"normal"`` and ``"uniform"``.
        """
        arr = _check_unit(u, f"UncertainParameter({self.name}).xi")
        if self.distribution in ("normal", "lognormal"):
            return np.asarray(stats.norm.ppf(arr), dtype=float)
        if self.distribution == "uniform":
            return _SQRT3 * (2.0 * arr - 1.0)
        assert self.truncation is not None  # set for truncnormal (checked on construction)
        c = float(self.truncation)
        return np.asarray(stats.truncnorm.ppf(arr, -c, c), dtype=float)

    def ppf(self, u: ArrayLike, mean: float | None = None) -> NDArray[np.float64]:
        """Physical values at unit-cube values ``u`` [field unit].

        Parameters
        ----------
        u : array_like
            Values in the open interval (0, 1), any shape.
        mean : float, optional
            Mean ``a0`` [field unit]; defaults to ``self.mean`` (or the middle of the bounds) and is required
            when that is ``None``.

        Returns
        -------
        ndarray
            Same shape as ``u``: ``a0 (1 + delta xi(u))`` for a dispersion (eq. 8), ``a0 + std xi(u)`` for an
            absolute spread, the bounded or lognormal law otherwise.  No clipping: an extreme ``u`` with a
            wide spread can give a non-physical value, which :meth:`UncertaintyModel.to_parameters` reports.
        """
        a0 = self.mean if mean is None else float(mean)
        if a0 is None and self.low is not None and self.high is not None:
            a0 = 0.5 * (self.low + self.high)
        if a0 is None:
            raise ValueError(
                f"UncertainParameter({self.name}).ppf: the mean is taken from the base robot; "
                "pass mean=... or use UncertaintyModel.ppf"
            )
        if self.low is not None and self.high is not None:
            lo, hi = self.low, self.high
            arr = _check_unit(u, f"UncertainParameter({self.name}).ppf")
            if self.distribution == "uniform":
                return lo + (hi - lo) * arr
            if self.std is not None:
                sd = self.std
            elif self.dispersion is not None:
                sd = a0 * self.dispersion
            else:
                assert self.truncation is not None  # set for truncnormal (checked on construction)
                sd = (hi - lo) / (2.0 * float(self.truncation))
            if not sd > 0.0:
                return np.full(arr.shape, a0)
            z: NDArray[np.float64] = np.asarray(stats.truncnorm.ppf(arr, (lo - a0) / sd, (hi - a0) / sd), dtype=float)
            return a0 + sd * z
        if self.distribution == "lognormal":
            if not a0 > 0.0:
                raise ValueError(f"UncertainParameter({self.name}): a lognormal law needs a positive mean, "
                                 f"got {a0!r} {self.unit}")
            if self.dispersion is not None:
                cv = self.dispersion
            else:
                assert self.std is not None  # one spread is given (checked on construction)
                cv = float(self.std) / a0
            s2 = math.log1p(cv * cv)
            return np.exp(math.log(a0) - 0.5 * s2 + math.sqrt(s2) * self.xi(u))
        if self.dispersion is not None:
            return a0 * (1.0 + self.dispersion * self.xi(u))
        assert self.std is not None  # one spread is given (checked on construction)
        return a0 + float(self.std) * self.xi(u)

    def with_dispersion(self, dispersion: float) -> UncertainParameter:
        """A copy with another dispersion level [-] (replacing an absolute ``std``)."""
        return dataclasses.replace(self, dispersion=dispersion, std=None)

    def scaled(self, factor: float) -> UncertainParameter:
        """A copy with the spread multiplied by ``factor`` [-] (bounds about their middle)."""
        if self.low is not None and self.high is not None:
            mid, half = 0.5 * (self.low + self.high), 0.5 * (self.high - self.low) * factor
            changes: dict[str, Any] = {"low": mid - half, "high": mid + half}
            if self.std is not None:
                changes["std"] = self.std * factor
            return dataclasses.replace(self, **changes)
        if self.dispersion is not None:
            return dataclasses.replace(self, dispersion=self.dispersion * factor)
        assert self.std is not None  # one spread is given (checked on construction)
        return dataclasses.replace(self, std=float(self.std) * factor)

    def to_dict(self) -> dict[str, Any]:
        """Plain, TOML-ready dict (no ``None``; ``truncation`` only for ``"truncnormal"``), without the name."""
        out: dict[str, Any] = {}
        for key in ("mean", "dispersion", "std", "low", "high"):
            value = getattr(self, key)
            if value is not None:
                out[key] = float(value)
        out["distribution"] = self.distribution
        if self.distribution == "truncnormal":
            assert self.truncation is not None  # set for truncnormal (checked on construction)
            out["truncation"] = float(self.truncation)
        return out

    @classmethod
    def from_dict(cls, name: str, data: Mapping[str, Any], where: str | None = None) -> UncertainParameter:
        """Build from a table ``{dispersion | std | low, high, distribution, mean, truncation}``.

        Parameters
        ----------
        name : str
            The field name.
        data : mapping
            The keys of :meth:`to_dict`; unknown keys are errors with the closest valid spelling.
        where : str, optional
            How the table is named in error messages (default ``parameters.<name>``).
        """
        where = where or f"parameters.{name}"
        _check_keys(where, data, _PARAM_KEYS)
        return cls(name, **dict(data))


_PARAM_KEYS = ("mean", "dispersion", "std", "low", "high", "distribution", "truncation")
_MODEL_KEYS = ("parameters", "base")


def _check_keys(where: str, data: Mapping[str, Any], allowed: Sequence[str]) -> None:
    check_keys(data, allowed, not_a_table=lambda: TypeError(
        f"{where}: expected a table (mapping), got {type(data).__name__}"), unknown=lambda key, allowed: ValueError(
        f"{where}: unknown key {key!r}.{_suggest(key, allowed)} Valid keys: {', '.join(allowed)}"))


# ---------------------------------------------------------------------------------------------- model
@dataclass(frozen=True)
class UncertaintyModel:
    """A set of uncertain parameters around a base robot.

    Parameters
    ----------
    parameters : tuple of UncertainParameter
        The ``k`` uncertain parameters; their order is the column order of every ``(N, k)`` array.
        Names must be distinct.
    base : RobotParameters, optional
        A single robot giving the nominal values of the parameters with ``mean=None`` and the values of
        every field that is not uncertain.  Default: :meth:`RobotParameters.paper` (Table 1).

    Notes
    -----
    The model satisfies :class:`SupportsPPF` (``names`` and ``ppf``), the protocol of the Sobol estimator.
    Instances are immutable and compare by value; they are not hashable (a
    :class:`~stewart_uq.params.RobotParameters` is not).

    Examples
    --------
    >>> model = UncertaintyModel.paper()
    >>> model.names
    ('rp', 'phi_p', 'rb', 'phi_b', 's', 'mp', 'cu', 'cp', 'cs')
    """

    parameters: tuple[UncertainParameter, ...]
    base: RobotParameters = field(default_factory=RobotParameters.paper)

    def __post_init__(self) -> None:
        params = tuple(self.parameters)
        for p in params:
            if not isinstance(p, UncertainParameter):
                raise TypeError(f"UncertaintyModel.parameters: expected UncertainParameter, got {p!r}")
        if not params:
            raise ValueError("UncertaintyModel.parameters: at least one uncertain parameter is needed")
        names = [p.name for p in params]
        dups = sorted({n for n in names if names.count(n) > 1})
        if dups:
            raise ValueError(f"UncertaintyModel.parameters: duplicate names {', '.join(dups)}")
        if not isinstance(self.base, RobotParameters):
            raise TypeError(f"UncertaintyModel.base: expected RobotParameters, got {type(self.base).__name__}")
        if self.base.is_batch:
            raise ValueError(
                f"UncertaintyModel.base must be a single robot, got a batch of {self.base.batch_size}"
            )
        object.__setattr__(self, "parameters", params)
        for p in params:
            if p.dispersion is not None and p.dispersion > 0 and p.resolve_mean(self.base) == 0.0:
                raise ValueError(
                    f"UncertainParameter({p.name}): a relative dispersion of the nominal value 0 {p.unit} is no "
                    f"spread at all; give an absolute std [{p.unit}] or low/high bounds"
                )

    # ------------------------------------------------------------------ constructors
    @classmethod
    def paper(cls, base: RobotParameters | None = None) -> UncertaintyModel:
        """Table 2 of the paper: normal laws, k = 9.

        Parameters
        ----------
        base : RobotParameters, optional
            Nominal robot; default :meth:`RobotParameters.paper` (Table 1).

        Returns
        -------
        UncertaintyModel
            ``rp, phi_p, rb, phi_b, s`` at 0.1 % (0.001), ``mp`` at 2 % (0.02; mean 4.880 kg, the platform
            cylinder), ``cu, cp, cs`` at 10 % (0.1), in that order.
        """
        params = tuple(UncertainParameter(name, dispersion=d) for name, d in _paper.TABLE2)
        return cls(params, RobotParameters.paper() if base is None else base)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> UncertaintyModel:
        """Build from the plain dict of :meth:`to_dict` (e.g. a parsed TOML table).

        Parameters
        ----------
        data : mapping
            ``{"parameters": {name: {"dispersion": ..., "distribution": ..., "mean": ..., "truncation":
            ...}}, "base": {field: value}}``; ``base`` is optional (default Table 1) and may list only some
            fields (the others keep their Table 1 values).  Values are SI, angles in rad.

        Raises
        ------
        ValueError
            A misspelt key (with the closest valid key), an unknown parameter name or an invalid value.
        """
        _check_keys("UncertaintyModel.from_dict", data, _MODEL_KEYS)
        if "parameters" not in data:
            raise ValueError("UncertaintyModel.from_dict: missing key 'parameters'")
        table = data["parameters"]
        if not isinstance(table, Mapping):
            raise TypeError("UncertaintyModel.from_dict: 'parameters' must be a table {name: {...}}")
        table = expand_parameter_table(table, "UncertaintyModel.from_dict: parameters")
        params = [UncertainParameter.from_dict(name, spec, f"UncertaintyModel.from_dict: parameters.{name}")
                  for name, spec in table.items()]
        base_spec = data.get("base", {})
        _check_keys("UncertaintyModel.from_dict: base", base_spec, RobotParameters.field_names())
        return cls(tuple(params), RobotParameters(**dict(base_spec)))

    def to_dict(self) -> dict[str, Any]:
        """Plain, TOML-ready dict (floats and strings only, no ``None``) that :meth:`from_dict` reads back.

        Returns
        -------
        dict
            ``{"parameters": {name: {...}}, "base": {field: value}}``; ``base.mp`` is left out when it is
            ``None`` (the platform cylinder).  Values are SI, angles in rad.
        """
        base = {k: (np.asarray(v).tolist() if k in OFFSET_FIELDS else v if isinstance(v, str) else float(v))
                for k, v in self.base.recorded_dict().items() if v is not None}
        return {"parameters": {p.name: p.to_dict() for p in self.parameters}, "base": base}

    # ------------------------------------------------------------------ properties
    @property
    def names(self) -> tuple[str, ...]:
        """Names of the uncertain parameters, in column order."""
        return tuple(p.name for p in self.parameters)

    @property
    def k(self) -> int:
        """Number of uncertain parameters."""
        return len(self.parameters)

    @property
    def means(self) -> NDArray[np.float64]:
        """Means ``a0`` resolved against ``base``, shape ``(k,)`` [field units]."""
        out = np.array([p.resolve_mean(self.base) for p in self.parameters], dtype=float)
        out.setflags(write=False)
        return out

    @property
    def dispersions(self) -> NDArray[np.float64]:
        """Dispersion levels ``delta``, shape ``(k,)`` [-] (NaN for a parameter given by ``std`` or bounds)."""
        out = np.array([p.dispersion for p in self.parameters], dtype=float)
        out.setflags(write=False)
        return out

    @property
    def units(self) -> tuple[str, ...]:
        """SI units of the parameters, in column order."""
        return tuple(p.unit for p in self.parameters)

    def __getitem__(self, name: str) -> UncertainParameter:
        """The parameter called ``name``."""
        for p in self.parameters:
            if p.name == name:
                return p
        raise KeyError(f"{name!r} is not an uncertain parameter of this model.{_suggest(name, self.names)}")

    def __len__(self) -> int:
        return self.k

    # ------------------------------------------------------------------ derived models
    def with_base(self, base: RobotParameters) -> UncertaintyModel:
        """The same parameters around another (single) base robot; ``mean=None`` follows the new base."""
        return dataclasses.replace(self, base=base)

    def subset(self, names: Iterable[str]) -> UncertaintyModel:
        """A model with only the parameters ``names``, in the order given."""
        names = [names] if isinstance(names, str) else list(names)
        return dataclasses.replace(self, parameters=tuple(self[n] for n in names))

    def scaled(self, factor: float) -> UncertaintyModel:
        """A model with every dispersion multiplied by ``factor`` [-] (>= 0)."""
        f = _as_float("UncertaintyModel.scaled", "factor", factor)
        if not (math.isfinite(f) and f >= 0.0):
            raise ValueError(f"UncertaintyModel.scaled: factor = {factor!r} is outside the allowed range [0, inf)")
        return dataclasses.replace(
            self, parameters=tuple(p.scaled(f) for p in self.parameters)
        )

    # ------------------------------------------------------------------ mapping
    def _check_2d(self, arr: NDArray[np.float64], what: str) -> None:
        if arr.ndim != 2 or arr.shape[1] != self.k or arr.shape[0] < 1:
            raise ValueError(
                f"UncertaintyModel.{what}: expected an array of shape (N, {self.k}) with N >= 1 "
                f"(columns {', '.join(self.names)}), got shape {arr.shape}"
            )

    def ppf(self, u: ArrayLike) -> NDArray[np.float64]:
        """Map unit-cube values to physical values, column by column (eq. 8).

        Parameters
        ----------
        u : array_like, shape (N, k)
            Values in the open interval (0, 1); column ``j`` belongs to ``names[j]``.

        Returns
        -------
        ndarray, shape (N, k)
            ``means[j] * (1 + dispersions[j] * xi_j(u[:, j]))`` [field units, angles in rad].
        """
        arr = np.asarray(u, dtype=float)
        self._check_2d(arr, "ppf")
        means = self.means
        out = np.empty_like(arr)
        for j, p in enumerate(self.parameters):
            out[:, j] = p.ppf(arr[:, j], mean=means[j])
        return out

    def check_values(self, values: ArrayLike) -> NDArray[np.bool_]:
        """Which rows of ``values`` (shape ``(N, k)``) are valid robots (every column in its field range)."""
        arr = np.asarray(values, dtype=float)
        self._check_2d(arr, "check_values")
        ok = np.ones(arr.shape[0], dtype=bool)
        for j, name in enumerate(self.names):
            ok &= _in_range(name, arr[:, j])
        return ok

    @overload
    def to_parameters(self, values: ArrayLike, on_invalid: Literal["raise"] = ...) -> RobotParameters: ...

    @overload
    def to_parameters(
        self, values: ArrayLike, on_invalid: Literal["flag"]
    ) -> tuple[RobotParameters, NDArray[np.bool_]]: ...

    def to_parameters(
        self, values: ArrayLike, on_invalid: OnInvalid = "raise"
    ) -> RobotParameters | tuple[RobotParameters, NDArray[np.bool_]]:
        """A batch of ``N`` robots: ``base`` with the uncertain fields replaced by the columns.

        Parameters
        ----------
        values : array_like, shape (N, k)
            Physical values [field units, angles in rad], e.g. from :meth:`ppf`.
        on_invalid : {"raise", "flag"}, optional
            What to do with rows outside the field ranges (a negative radius from a wide normal, say).
            ``"raise"`` (default): raise :class:`~stewart_uq.params.ParameterError` naming the first
            invalid sample index, field and value.  ``"flag"``: replace the whole invalid rows by the
            nominal values :attr:`means` and also return a mask, ``False`` for them, so the caller can
            mark those samples failed.  Values are never clipped.

        Returns
        -------
        RobotParameters or (RobotParameters, ndarray of bool, shape (N,))
            A batch of ``N`` robots (fields not uncertain stay scalars from ``base``); with ``"flag"``
            also the valid mask.
        """
        if on_invalid not in ("raise", "flag"):
            raise ValueError(
                f"UncertaintyModel.to_parameters: on_invalid = {on_invalid!r} is not 'raise' or 'flag'."
                f"{_suggest(on_invalid, ('raise', 'flag'))}"
            )
        arr = np.array(values, dtype=float)  # a copy: invalid rows may be overwritten
        self._check_2d(arr, "to_parameters")
        n = arr.shape[0]
        ok = np.column_stack([_in_range(name, arr[:, j]) for j, name in enumerate(self.names)])
        valid: NDArray[np.bool_] = np.asarray(ok.all(axis=1))
        if on_invalid == "raise" and not valid.all():
            bad = np.flatnonzero(~valid)
            i = int(bad[0])
            j = int(np.flatnonzero(~ok[i])[0])
            name = self.names[j]
            raise ParameterError(
                f"UncertaintyModel.to_parameters: sample {i} (of {n}; {bad.size} invalid): "
                f"{name} = {float(arr[i, j])!r} is outside the allowed range {_range_text(name)}; "
                "use on_invalid='flag' to mark such samples failed"
            )
        if not valid.all():
            arr[~valid] = self.means
        changes: dict[str, Any] = {name: arr[:, j] for j, name in enumerate(self.names) if name not in JOINT_ERRORS}
        joint = [(j, name) for j, name in enumerate(self.names) if name in JOINT_ERRORS]
        if joint:
            # the joint-error columns fill the offset arrays (n, 6, 3) / (n, 6), the rest from the base robot
            for fname in {JOINT_ERRORS[name][0] for _, name in joint}:
                shape = (6, 3) if fname != "dq" else (6,)
                cur = getattr(self.base, fname)
                changes[fname] = np.array(np.broadcast_to(np.zeros(shape) if cur is None else cur, (n, *shape)))
            for j, name in joint:
                fname, idx = JOINT_ERRORS[name]
                changes[fname][(slice(None), *idx)] = arr[:, j]
        if self.base.members == "nominal" and self.base.len_lower is None:
            # the samples keep the members of the nominal design (docs/conventions.md, "Model options")
            from .geometry import inertial_properties

            ip = inertial_properties(self.base)
            changes.update(len_lower=float(ip.len_lower), len_upper=float(ip.len_upper))
        params = self.base.replace(**changes)
        if on_invalid == "flag":
            valid.setflags(write=False)
            return params, valid
        return params


# ---------------------------------------------------------------------------------------------- sampling
def sample_unit(k: int, n: int, *, method: Method = "lhs", seed: Seed) -> NDArray[np.float64]:
    """Points in the open unit hypercube ``(0, 1)^k``.

    Parameters
    ----------
    k : int
        Dimension (number of uncertain parameters), >= 1.
    n : int
        Number of points, >= 1.
    method : {"lhs", "random", "sobol"}, optional
        ``"lhs"`` (default, the paper): Latin hypercube, :class:`scipy.stats.qmc.LatinHypercube` with
        random positions inside the cells, so that every one of the ``n`` equal strata of every column
        holds exactly one point.  ``"random"``: independent uniform points.  ``"sobol"``: scrambled Sobol'
        sequence (:class:`scipy.stats.qmc.Sobol`, ``scramble=True``), drawn with ``random_base2`` when
        ``n`` is a power of 2; otherwise a :class:`UserWarning` is issued, because the balance properties
        of the sequence hold only for powers of 2.
    seed : int or numpy.random.Generator
        Required.  An int seeds a fresh :func:`numpy.random.default_rng`; a Generator is used (and
        advanced) as is, so ``seed=np.random.default_rng(s)`` gives the same points as ``seed=s``.

    Returns
    -------
    ndarray, shape (n, k)
        Values strictly inside (0, 1): an exact 0 (probability 2**-53 per value for ``"lhs"`` and
        ``"random"``) is replaced by the smallest positive float, which stays in its stratum.

    Raises
    ------
    TypeError
        ``seed`` is ``None`` or not an int / Generator.
    ValueError
        Unknown ``method`` (with the closest spelling), ``k < 1`` or ``n < 1``.
    """
    for name, value in (("k", k), ("n", n)):
        if not is_integer(value) or value < 1:
            raise ValueError(f"sample_unit: {name} = {value!r} must be an integer >= 1")
    k, n = int(k), int(n)
    if method not in SAMPLING_METHODS:
        raise ValueError(
            f"sample_unit: method = {method!r} is not one of {', '.join(SAMPLING_METHODS)}."
            f"{_suggest(method, SAMPLING_METHODS)}"
        )
    rng = _sampling.generator(seed, "sample_unit")
    m = n.bit_length() - 1
    if method == "sobol" and n != 1 << m:
        warnings.warn(
            f"sample_unit: n = {n} is not a power of 2; the balance properties of the Sobol' "
            "sequence are lost (use n = 2**m)",
            UserWarning,
            stacklevel=2,
        )
    return _sampling.unit_points(k, n, method, rng)


@dataclass(frozen=True, eq=False)
class Samples:
    """A Monte Carlo design: unit-cube points, physical values and the batch of robots.

    Attributes
    ----------
    unit : ndarray, shape (n, k)
        Points in the open unit hypercube [-].
    values : ndarray, shape (n, k)
        Physical values ``model.ppf(unit)`` [field units, angles in rad]; invalid rows are kept as drawn.
    names : tuple of str
        Parameter names, the column order.
    params : RobotParameters
        Batch of ``n`` robots; invalid rows (``valid`` False) hold the nominal values.
    valid : ndarray of bool, shape (n,)
        Whether each sample is a valid robot.
    method : str
        Sampling method (``"lhs"``, ``"random"`` or ``"sobol"``).
    seed : int or numpy.random.Generator
        The seed given to :func:`sample`.
    model : UncertaintyModel or None
        The model the samples were drawn from.

    Notes
    -----
    Draw a design once and split it for evaluation (``samples.params[i:j]``); see the module notes.
    """

    unit: NDArray[np.float64]
    values: NDArray[np.float64]
    names: tuple[str, ...]
    params: RobotParameters
    valid: NDArray[np.bool_]
    method: str
    seed: Any
    model: UncertaintyModel | None = None

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.unit.shape[0])

    @property
    def k(self) -> int:
        """Number of uncertain parameters."""
        return int(self.unit.shape[1])

    def __len__(self) -> int:
        return self.n

    def to_xarray(self) -> xr.Dataset:
        """The design as an :class:`xarray.Dataset` with dims ``sample`` and ``parameter``.

        Returns
        -------
        xarray.Dataset
            Variables ``unit`` and ``values`` (sample, parameter) and ``valid`` (sample); coordinates
            ``parameter`` (names), ``unit_of`` (SI units) and, when the model is known, ``mean`` and
            ``dispersion``; attributes ``method`` and ``seed``.
        """
        import xarray as xr

        coords: dict[str, Any] = {
            "sample": np.arange(self.n),
            "parameter": list(self.names),
            "unit_of": ("parameter", [PARAMETER_RANGES[nm][4] for nm in self.names]),
        }
        if self.model is not None:
            coords["mean"] = ("parameter", np.asarray(self.model.means))
            coords["dispersion"] = ("parameter", np.asarray(self.model.dispersions))
            coords["distribution"] = ("parameter", [p.distribution for p in self.model.parameters])
        seed_attr: Any = (
            "numpy.random.Generator (state not recorded)"
            if isinstance(self.seed, np.random.Generator)
            else int(self.seed)
        )
        return xr.Dataset(
            {
                "unit": (("sample", "parameter"), np.array(self.unit)),
                "values": (("sample", "parameter"), np.array(self.values)),
                "valid": ("sample", np.array(self.valid)),
            },
            coords=coords,
            attrs={"method": self.method, "seed": seed_attr, "n_invalid": int((~self.valid).sum())},
        )


def sample(
    uncertainty: UncertaintyModel,
    n: int,
    *,
    method: Method = "lhs",
    seed: Seed,
    on_invalid: OnInvalid = "raise",
) -> Samples:
    """Draw ``n`` robots from an uncertainty model, once for the whole design.

    Parameters
    ----------
    uncertainty : UncertaintyModel
        The uncertain parameters and base robot.
    n : int
        Number of samples, >= 1 (the paper uses ns = 195).
    method : {"lhs", "random", "sobol"}, optional
        Design of the unit hypercube, see :func:`sample_unit`; default ``"lhs"`` (the paper).
    seed : int or numpy.random.Generator
        Required; the same seed gives the same numbers.
    on_invalid : {"raise", "flag"}, optional
        Handling of samples that are not valid robots, see :meth:`UncertaintyModel.to_parameters`.

    Returns
    -------
    Samples
        Read-only arrays; ``valid`` is all True with ``on_invalid="raise"``.
    """
    if not isinstance(uncertainty, UncertaintyModel):
        raise TypeError(f"sample: expected an UncertaintyModel, got {type(uncertainty).__name__}")
    if on_invalid not in ("raise", "flag"):
        raise ValueError(
            f"sample: on_invalid = {on_invalid!r} is not 'raise' or 'flag'.{_suggest(on_invalid, ('raise', 'flag'))}"
        )
    unit = sample_unit(uncertainty.k, n, method=method, seed=seed)
    values = uncertainty.ppf(unit)
    if on_invalid == "flag":
        params, valid = uncertainty.to_parameters(values, on_invalid="flag")
    else:
        params = uncertainty.to_parameters(values, on_invalid="raise")
        valid = np.ones(unit.shape[0], dtype=bool)
    for arr in (unit, values, valid):
        arr.setflags(write=False)
    return Samples(
        unit=unit,
        values=values,
        names=uncertainty.names,
        params=params,
        valid=valid,
        method=method,
        seed=seed,
        model=uncertainty,
    )
