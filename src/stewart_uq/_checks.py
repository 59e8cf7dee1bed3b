"""The small validation helpers every layer uses: ranges, read-only arrays, unknown keys, suggestions.

Each check is written once here; the messages follow the project's style (the field as the user wrote it, its
value, the allowed range or choices), and every caller keeps its own wording of *where* (``Circle.radius``,
``simulate: t_end``, ``[montecarlo] samples``).  Nothing here knows the robot.
"""

from __future__ import annotations

import difflib
import math
import numbers
from collections.abc import Callable, Iterable, Mapping
from typing import Any, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "as_times",
    "check_keys",
    "check_range",
    "did_you_mean",
    "is_integer",
    "is_real",
    "range_text",
    "readonly_contiguous",
    "readonly_copy",
    "readonly_view",
]


def is_integer(value: object) -> bool:
    """Whether ``value`` is an integer (Python or NumPy), a bool not counting as one."""
    return isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))


def is_real(value: object) -> bool:
    """Whether ``value`` is a real number (Python or NumPy), a bool not counting as one."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def range_text(lo: float, hi: float, *, lo_open: bool = True, hi_open: bool = True, unit: str = "") -> str:
    """``"(0, inf) s"``: an interval as the error messages write it."""
    left = "(" if lo_open else "["
    right = ")" if hi_open else "]"
    return f"{left}{lo:g}, {hi:g}{right}" + (f" {unit}" if unit else "")


def check_range(label: str, value: Any, lo: float, hi: float, *, lo_open: bool = True, hi_open: bool = True,
                unit: str = "", error: type[ValueError] = ValueError) -> float:
    """Return ``value`` as a float, or raise ``error`` naming ``label``, the value and the allowed range.

    Parameters
    ----------
    label : str
        The field as the user wrote it, with where it is: ``"Circle.radius"``, ``"simulate: t_end"``.
    value : Any
        The value given; it must convert to a finite float inside the range.
    lo, hi : float
        Bounds of the range (``math.inf`` for none).
    lo_open, hi_open : bool
        Whether the bounds are excluded (default: both).
    unit : str
        Unit printed after the range.
    error : type
        The exception raised (a :class:`ValueError`; e.g. :class:`~stewart_uq.params.ParameterError`).
    """
    allowed = range_text(lo, hi, lo_open=lo_open, hi_open=hi_open, unit=unit)
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise error(f"{label} = {value!r} is not a number; allowed range {allowed}") from None
    ok = math.isfinite(x)
    ok = ok and ((x > lo) if lo_open else (x >= lo))
    ok = ok and ((x < hi) if hi_open else (x <= hi))
    if not ok:
        raise error(f"{label} = {value!r} is outside the allowed range {allowed}")
    return x


def as_times(t: ArrayLike) -> NDArray[np.float64]:
    """Times [s] as a finite 1-D float array (a scalar becomes one time); a ValueError otherwise."""
    arr = np.asarray(t, dtype=float)
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim != 1:
        raise ValueError(f"times must be a 1-D array of shape (n_t,), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("times must be finite (found NaN or inf)")
    return arr


@overload
def readonly_copy(a: None) -> None: ...
@overload
def readonly_copy(a: ArrayLike) -> NDArray[np.float64]: ...
def readonly_copy(a: ArrayLike | None) -> NDArray[np.float64] | None:
    """A read-only float copy of ``a`` (``None`` stays ``None``): results that no caller can change."""
    if a is None:
        return None
    out = np.array(a, dtype=float)
    out.setflags(write=False)
    return out


def readonly_contiguous(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """``a`` as a read-only C-contiguous array, copied only when it is writeable (cached inputs of kernels)."""
    a = np.ascontiguousarray(a)
    if a.flags.writeable:
        a = a.copy()
        a.setflags(write=False)
    return a


def readonly_view(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """A read-only view of ``a`` (no copy).

    The compiled drivers then see one array type (read-only inputs) whatever the caller passed, so numba
    compiles one specialisation per driver instead of two or three.
    """
    if a.flags.writeable:
        a = a.view()
        a.setflags(write=False)  # cheaper than assigning flags.writeable
    return a


def did_you_mean(word: object, choices: Iterable[str], *, form: str = "; did you mean {!r}?") -> str:
    """``form`` filled with the closest of ``choices`` to ``word``, or ``""`` when none is close."""
    close = difflib.get_close_matches(str(word), list(choices), n=1, cutoff=0.5)
    return form.format(close[0]) if close else ""


def check_keys(data: object, allowed: Iterable[str], *, not_a_table: Callable[[], Exception],
               unknown: Callable[[str, list[str]], Exception]) -> None:
    """Refuse a table that is not a mapping, or that holds a key not in ``allowed`` (the first one).

    Parameters
    ----------
    data : object
        The table given.
    allowed : iterable of str
        Its allowed keys.
    not_a_table : callable
        ``not_a_table()`` is the exception raised when ``data`` is not a mapping.
    unknown : callable
        ``unknown(key, allowed)`` is the exception raised for the first unknown key (callers word it and add
        :func:`did_you_mean`).
    """
    if not isinstance(data, Mapping):
        raise not_a_table()
    allowed = list(allowed)
    for key in data:
        if key not in allowed:
            raise unknown(key, allowed)
