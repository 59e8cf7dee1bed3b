"""Shape handling shared by the public batched functions.

A public function takes a :class:`RobotParameters` (one robot, or a batch of
``n``) and state arrays with trailing "core" shapes (``(3,)`` for vectors,
``(3, 3)`` for rotations, ``(6,)`` for leg vectors) and arbitrary leading
shapes.  The robot batch broadcasts like a leading axis of shape ``(n,)``.
The compiled drivers see flat C-contiguous arrays of ``N`` rows.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _kernels as K
from ._checks import readonly_view
from ._packing import pack
from .params import RobotParameters

_F64 = np.dtype(np.float64)


def _fast_flat(
    params: RobotParameters, arrays: list[tuple[str, ArrayLike, tuple[int, ...]]]
) -> tuple[tuple[int, ...], NDArray[np.float64], list[NDArray[np.float64]]] | None:
    """:func:`flat_inputs` for the common exact-shape case, or None.

    Applies when every value is already a C-contiguous float64 ndarray and
    all have the same leading shape: none (one evaluation; the flat arrays
    are ``a[None]`` views) or ``(m,)`` (used as they are), with ``m`` the
    robot batch size if ``params`` is a batch.  This gives exactly the arrays
    of the general path, without its conversions and copies.
    """
    nb = params.batch_size
    _, a0, core0 = arrays[0]
    if type(a0) is not np.ndarray:
        return None
    single = a0.shape == core0
    if single:
        if nb is not None:
            return None
        lead: tuple[int, ...] = ()
    else:
        lead = a0.shape[:1]
        if nb is not None and lead != (nb,):
            return None
    flat = []
    for _, a, core in arrays:
        if type(a) is not np.ndarray or a.dtype is not _F64 or not a.flags.c_contiguous:
            return None
        if single:
            if a.shape != core:
                return None
            v = a[None]  # a new view: made read-only in place (cheaper than _ro's second view)
            v.setflags(write=False)
            flat.append(v)
        else:
            if a.shape[1:] != core or a.shape[:1] != lead:
                return None
            flat.append(readonly_view(a))
    return lead, readonly_view(pack(params)), flat


def flat_inputs(
    params: RobotParameters, arrays: list[tuple[str, ArrayLike, tuple[int, ...]]]
) -> tuple[tuple[int, ...], NDArray[np.float64], list[NDArray[np.float64]]]:
    """Broadcast state arrays and the robot batch to one leading shape and flatten.

    Parameters
    ----------
    params : RobotParameters
    arrays : list of (name, value, core_shape)

    Returns
    -------
    lead : tuple
        The broadcast leading shape (``()`` for a single evaluation).
    pk : ndarray (N, PACK_SIZE) or (1, PACK_SIZE)
        Packed robots, one row per evaluation (or one shared row).
    flat : list of ndarray
        Each array as ``(N,) + core_shape``, float64, C-contiguous.
    """
    fast = _fast_flat(params, arrays)
    if fast is not None:
        return fast
    conv = []
    leads = []
    for name, value, core in arrays:
        a = np.asarray(value, dtype=np.float64)
        nc = len(core)
        if a.ndim < nc or a.shape[a.ndim - nc :] != core:
            raise ValueError(f"{name}: expected trailing shape {core}, got an array of shape {a.shape}")
        conv.append(a)
        leads.append(a.shape[: a.ndim - nc])
    nb = params.batch_size
    if nb is not None:
        leads.append((nb,))
    try:
        lead = np.broadcast_shapes(*leads)
    except ValueError:
        raise ValueError(
            "cannot broadcast the inputs' leading shapes together: "
            + ", ".join(f"{n}: {s}" for (n, _, _), s in zip(arrays, leads, strict=False))
            + (f", robot batch: ({nb},)" if nb is not None else "")
        ) from None
    n = int(np.prod(lead)) if lead else 1
    flat = []
    for a, (_, _, core) in zip(conv, arrays, strict=True):
        if a.shape[: a.ndim - len(core)] != lead:
            a = np.broadcast_to(a, lead + core)
        flat.append(readonly_view(np.ascontiguousarray(a.reshape((n, *core)))))
    pk = pack(params)
    if nb is not None and (len(lead) > 1 or lead != (nb,)):
        pk = np.ascontiguousarray(np.broadcast_to(pk, (*lead, pk.shape[1])).reshape(n, pk.shape[1]))
    return lead, readonly_view(pk), flat


def mark_failed(out: NDArray[np.float64], status: NDArray[np.int64]) -> None:
    """Set the rows of ``out`` whose ``status`` is not OK to NaN (cheap when all are OK)."""
    if status.shape[0] == 1:
        if status[0] != K.OK:
            out[0] = np.nan
    elif status.any():
        out[status != K.OK] = np.nan
