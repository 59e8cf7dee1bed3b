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
from .geometry import pack
from .params import RobotParameters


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
        flat.append(np.ascontiguousarray(a.reshape((n, *core))))
    pk = pack(params)
    if nb is not None and (len(lead) > 1 or lead != (nb,)):
        pk = np.ascontiguousarray(np.broadcast_to(pk, (*lead, pk.shape[1])).reshape(n, pk.shape[1]))
    return lead, pk, flat


def driver(pair, n: int):  # type: ignore[no-untyped-def]
    """Serial or parallel compiled driver for a batch of ``n``."""
    return K.pick(pair, n)
