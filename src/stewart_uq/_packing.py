"""The packed robot: the layout of the per-robot vector the compiled kernels read, and the packing.

Every kernel takes a robot as one row of ``PACK_SIZE`` float64 values (or a ``(PACK_SIZE, LANES)`` block of
them), the fields at the offsets ``PK_*`` below: joint positions, masses, inertias and friction as the
kernels consume them, computed by :mod:`stewart_uq.geometry` from a :class:`~stewart_uq.params.RobotParameters`.
:func:`pack` builds the rows once per parameter object and keeps them (read-only, so that every caller passes
the kernels the same array type: one compiled specialisation) for as long as the object lives; the parameter
object itself knows nothing of it.
"""

from __future__ import annotations

import weakref

import numpy as np
from numpy.typing import NDArray

from .geometry import base_points, inertial_properties, platform_points
from .params import RobotParameters

__all__ = ["PACK_SIZE", "pack"]

PK_B = 0  # 18 values: b_i, row-major (6, 3)
PK_P = 18  # 18 values: p_i in {P}
PK_MP = 36
PK_IP = 37  # 3 values: principal platform inertia in {P}
PK_M1, PK_C1, PK_I1, PK_M2, PK_C2, PK_I2 = 40, 41, 42, 43, 44, 45
PK_CU, PK_CP, PK_CS, PK_G = 46, 47, 48, 49
PK_L0 = 50  # home leg length; z0 at PK_L0 + 1
PK_DQ = 52  # 6 values: encoder zero offsets dq_i (the sensor of leg i reads q_i + dq_i)
PK_SPIN = 58  # 1.0 with leg_spin = "universal", 0.0 without spin
PK_IA = 59  # axial inertia of a leg, ia_lower + ia_upper (both members spin together)
PACK_SIZE = 60

#: Packed rows by ``id`` of the parameter object, with a weak reference to it (a parameter object is frozen, so
#: its rows never change; it compares by value, so it is not hashable).  An entry counts only while its
#: reference still points at the object asked about (an ``id`` is reused after its object is gone); the
#: entries of collected objects are dropped when the map reaches twice its size after the last pruning (at
#: least :data:`_PRUNE_AT`), so pruning costs O(1) per entry.  No weakref callbacks: a Ctrl-C must not land in
#: one (it would be "ignored" and the interrupt lost).
_CACHE: dict[int, tuple[weakref.ref[RobotParameters], NDArray[np.float64]]] = {}
_PRUNE_AT = 64
_next_prune = _PRUNE_AT


def pack(params: RobotParameters, n: int | None = None) -> NDArray[np.float64]:
    """Pack a (batch of) robot(s) into the ``(n, PACK_SIZE)`` array the kernels read.

    Parameters
    ----------
    params : RobotParameters
        One robot or a batch.
    n : int, optional
        Broadcast a single robot to ``n`` rows.

    Returns
    -------
    ndarray of shape (n, PACK_SIZE), read-only
        One row per robot (``n = 1`` for a single robot and no ``n``); kept
        while the (immutable) parameter object lives.
    """
    global _next_prune
    hit = _CACHE.get(id(params))
    if hit is not None and hit[0]() is params:
        out = hit[1]
    else:
        out = _pack(params)
        out.setflags(write=False)
        if len(_CACHE) >= _next_prune:
            for key, (ref, _) in list(_CACHE.items()):  # a snapshot: other threads may pack meanwhile
                if ref() is None:
                    _CACHE.pop(key, None)
            _next_prune = max(_PRUNE_AT, 2 * len(_CACHE))
        _CACHE[id(params)] = (weakref.ref(params), out)
    rows = out.shape[0]
    if n is not None and rows != n:
        if rows != 1:
            raise ValueError(f"cannot broadcast a batch of {rows} robots to {n}")
        out = np.broadcast_to(out, (n, PACK_SIZE))
    return out


def _pack(params: RobotParameters) -> NDArray[np.float64]:
    nb = params.batch_size
    rows = nb if nb is not None else 1
    ip = inertial_properties(params)
    out = np.empty((rows, PACK_SIZE))
    out[:, PK_B : PK_B + 18] = np.broadcast_to(base_points(params), (rows, 6, 3)).reshape(rows, 18)
    out[:, PK_P : PK_P + 18] = np.broadcast_to(platform_points(params), (rows, 6, 3)).reshape(rows, 18)
    out[:, PK_MP] = ip.mp
    out[:, PK_IP : PK_IP + 3] = np.broadcast_to(ip.platform_inertia, (rows, 3))
    out[:, PK_M1] = ip.m_lower
    out[:, PK_C1] = ip.c_lower
    out[:, PK_I1] = ip.i_lower
    out[:, PK_M2] = ip.m_upper
    out[:, PK_C2] = ip.c_upper
    out[:, PK_I2] = ip.i_upper
    out[:, PK_CU] = params.cu
    out[:, PK_CP] = params.cp
    out[:, PK_CS] = params.cs
    out[:, PK_G] = params.g
    out[:, PK_L0] = ip.l0
    out[:, PK_L0 + 1] = params.z0
    out[:, PK_DQ : PK_DQ + 6] = 0.0 if params.dq is None else np.broadcast_to(params.dq, (rows, 6))
    out[:, PK_SPIN] = 1.0 if params.leg_spin == "universal" else 0.0
    out[:, PK_IA] = ip.ia_lower + ip.ia_upper
    return out
