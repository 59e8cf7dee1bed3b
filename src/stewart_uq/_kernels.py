"""Compiled per-sample kernels: the one implementation of the robot's physics.

Everything here works on one robot at a time with preallocated buffers and is
compiled by numba; :mod:`stewart_uq.kinematics`, :mod:`stewart_uq.dynamics`
and the closed-loop simulator call these functions from batched drivers that
loop over samples in compiled code (in parallel for large batches).

Formulation (MODEL.md, "Per-leg kinematics" .. "Platform and assembly"),
assembled analytically.  With ``G_i = [E, -[P_i]x]`` (so that the
acceleration of the platform point is ``a_i = G_i [a; dw] + w x (w x P_i)``)
and ``j_i = G_i^T s_i`` the i-th column of ``J``, the leg equations give the
force the platform needs from leg i as ``Q_i = K_i a_i + Q0_i`` with

    K_i = alpha_i (E - s_i s_i^T) + m2 s_i s_i^T,   alpha_i = I_eq,i / l_i^2,
    I_eq,i = I1 + I2 + m1 c1^2 + m2 (l_i - c2)^2   (transverse inertia about B_i),

so that ``J f = M [a; dw] + eta`` with

    M   = diag(mp E, I_p) + sum_i alpha_i G_i^T G_i + J diag(m2 - alpha_i) J^T,
    eta = [-mp g; w x I_p w - sum_i cs (w_i - w)] + sum_i G_i^T (K_i w x (w x P_i) + Q0_i).

See ``docs/validation.md`` for the derivation checks.

Calling convention (performance): the per-sample kernels read and write flat
float64 buffers at integer offsets, ``f(buf, off, ...)``, instead of taking
array views.  A caller keeps all of one sample's data in one work buffer, so
a kernel call passes few distinct arrays and creates no views (each array
argument and each view costs reference counting), and loading the inputs
into scalar locals first lets the compiler keep them in registers (a store
to one buffer could otherwise alias every other array).  The larger kernels
are ordinary compiled functions, compiled once and called; only tiny helpers
are inlined (``inline="always"``: numba's IR inlining is slow to compile).
The floating-point operations, and their order, are those of the formulas as
written, so results do not depend on this layout.

Layouts shared by the kernels (row-major throughout):

* pose: ``p`` (3) at ``opos``, ``R`` (9, ``R[r, c]`` at ``oR + 3 r + c``)
  at ``oR`` (the two need not be adjacent);
* twist: ``v`` (3) at ``ov``, ``w`` (3) at ``ow``;
* leg block (``LEG_SIZE`` = 42 values at ``ol``): platform points
  ``P_i = R p_i`` at ``ol + LEG_P + 3 i``, unit vectors ``s_i`` at
  ``ol + LEG_S + 3 i``, lengths ``l_i`` at ``ol + LEG_L + i``;
* 6x6 matrix (36 values at ``o``): ``A[r, c]`` at ``o + 6 r + c``;
* packed robot: a ``PACK_SIZE`` row of :func:`stewart_uq.geometry.pack` at
  ``opk`` (fields at ``opk + PK_*``).
"""

from __future__ import annotations

import math
import types
from typing import Any, NamedTuple

import numpy as np
from numba import njit, prange
from numba.core import cgutils
from numba.core import types as nbtypes
from numba.extending import intrinsic

from .geometry import (
    PACK_SIZE,
    PK_B,
    PK_C1,
    PK_C2,
    PK_CP,
    PK_CS,
    PK_CU,
    PK_G,
    PK_I1,
    PK_I2,
    PK_IP,
    PK_M1,
    PK_M2,
    PK_MP,
    PK_P,
)

# ----------------------------------------------------------------------------- status codes
OK = 0
NOT_CONVERGED = 1
SINGULAR = 2
DIVERGED = 3
INVALID = 4

#: Relative pivot size below which a 6x6 matrix is treated as singular.
SINGULAR_TOL = 1e-10

#: Options of every compiled function: the on-disk cache, and IEEE semantics
#: for float division (``x / 0`` gives inf or nan instead of raising
#: ZeroDivisionError), which drops a zero test and branch before every
#: division and lets loops vectorise.  Degenerate inputs then show up as
#: non-finite values and failure codes, never as an exception from a kernel.
JIT = {"cache": True, "error_model": "numpy"}


class DriverPair(NamedTuple):
    """A batch driver compiled serial and parallel, and the batch size from which the parallel one pays."""

    serial: Any
    parallel: Any
    parallel_min: int


def make_parallel_pair(py_func, parallel_min):  # type: ignore[no-untyped-def]
    """Compile a batch driver twice: serial (small batches) and parallel.

    The driver's loop over workers uses ``prange``; the serial copy runs it
    as a plain loop.  The copies get distinct qualified names so that numba's
    on-disk cache keeps them apart.  ``parallel_min``: the batch size from
    which :func:`pick` takes the parallel copy (where it beats the serial one
    by a margin, measured on 2 cores: starting the threads costs a few us).
    """
    serial_f = types.FunctionType(py_func.__code__, py_func.__globals__, py_func.__name__ + "_serial")
    serial_f.__qualname__ = py_func.__qualname__ + "_serial"
    par_f = types.FunctionType(py_func.__code__, py_func.__globals__, py_func.__name__ + "_parallel")
    par_f.__qualname__ = py_func.__qualname__ + "_parallel"
    return DriverPair(njit(**JIT)(serial_f), njit(parallel=True, **JIT)(par_f), parallel_min)


def pick(pair, n):  # type: ignore[no-untyped-def]
    """The serial or the parallel compiled driver of a pair, by batch size."""
    return pair.parallel if n >= pair.parallel_min else pair.serial


@intrinsic
def fetch_add(typingctx, counter):  # type: ignore[no-untyped-def]
    """Atomically ``counter[0] += 1`` (int64 array) and return the previous value."""
    if not (isinstance(counter, nbtypes.Array) and counter.dtype == nbtypes.int64):
        return None

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        aryty = signature.args[0]
        ary = context.make_array(aryty)(context, builder, args[0])
        ptr = cgutils.get_item_pointer(context, builder, aryty, ary, [context.get_constant(nbtypes.intp, 0)])
        return builder.atomic_rmw("add", ptr, context.get_constant(nbtypes.int64, 1), "seq_cst")

    return nbtypes.int64(counter), codegen


#: Most workers a driver starts (at least the number of threads).
MAX_WORKERS = 64


@njit(inline="always", **JIT)
def n_workers(nchunk):  # type: ignore[no-untyped-def]
    """Workers of a driver: ``min(nchunk, MAX_WORKERS)``.

    The drivers hand out chunks dynamically (:func:`fetch_add` on a shared
    counter) rather than splitting the batch evenly up front (numba's OpenMP
    layer schedules a ``prange`` statically), so a thread that is slowed down
    by other processes on the machine takes fewer chunks.  A worker that
    finds no chunk left exits at once; the first one on each thread does the
    work.
    """
    return min(nchunk, MAX_WORKERS)


# ----------------------------------------------------------------------------- buffer layouts
# leg block (see the module docstring)
LEG_P = 0  # P_i = R p_i (6 x 3)
LEG_S = 18  # s_i (6 x 3)
LEG_L = 36  # l_i (6)
LEG_SIZE = 42

# work buffer of fk_newton, relative to its base offset ``ow``
FK_LEG = 0  # leg block at the current pose (LEG_SIZE)
FK_LU = FK_LEG + LEG_SIZE  # LU factors of J at the current pose (36)
FK_RES = FK_LU + 36  # residual q - l (6)
FK_DX = FK_RES + 6  # Newton step [dp; dphi] (6)
FK_RTMP = FK_DX + 6  # rotation before the step (9)
FK_SIZE = FK_RTMP + 9

#: Number of chunks the batch drivers split a batch into (one work buffer per chunk).
NCHUNK = 64


# ----------------------------------------------------------------------------- rotations
@njit(inline="always", **JIT)
def quat_to_rot(q, oq, R, oR):  # type: ignore[no-untyped-def]
    """Rotation matrix ``R`` (9 at ``oR``) of the quaternion ``(w, x, y, z)`` at ``q[oq:]`` (normalised here)."""
    q0 = q[oq]
    q1 = q[oq + 1]
    q2 = q[oq + 2]
    q3 = q[oq + 3]
    n = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    w, x, y, z = q0 / n, q1 / n, q2 / n, q3 / n
    R[oR + 0] = 1.0 - 2.0 * (y * y + z * z)
    R[oR + 1] = 2.0 * (x * y - w * z)
    R[oR + 2] = 2.0 * (x * z + w * y)
    R[oR + 3] = 2.0 * (x * y + w * z)
    R[oR + 4] = 1.0 - 2.0 * (x * x + z * z)
    R[oR + 5] = 2.0 * (y * z - w * x)
    R[oR + 6] = 2.0 * (x * z - w * y)
    R[oR + 7] = 2.0 * (y * z + w * x)
    R[oR + 8] = 1.0 - 2.0 * (x * x + y * y)


@njit(inline="always", **JIT)
def rot_to_quat(R, oR, q, oq):  # type: ignore[no-untyped-def]
    """Unit quaternion (w >= 0, 4 at ``oq``) of the rotation matrix at ``R[oR:]`` (Shepperd's method)."""
    r00, r01, r02 = R[oR], R[oR + 1], R[oR + 2]
    r10, r11, r12 = R[oR + 3], R[oR + 4], R[oR + 5]
    r20, r21, r22 = R[oR + 6], R[oR + 7], R[oR + 8]
    tr = r00 + r11 + r22
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q0 = 0.25 * s
        q1 = (r21 - r12) / s
        q2 = (r02 - r20) / s
        q3 = (r10 - r01) / s
    elif r00 > r11 and r00 > r22:
        s = 2.0 * math.sqrt(1.0 + r00 - r11 - r22)
        q0 = (r21 - r12) / s
        q1 = 0.25 * s
        q2 = (r01 + r10) / s
        q3 = (r02 + r20) / s
    elif r11 > r22:
        s = 2.0 * math.sqrt(1.0 + r11 - r00 - r22)
        q0 = (r02 - r20) / s
        q1 = (r01 + r10) / s
        q2 = 0.25 * s
        q3 = (r12 + r21) / s
    else:
        s = 2.0 * math.sqrt(1.0 + r22 - r00 - r11)
        q0 = (r10 - r01) / s
        q1 = (r02 + r20) / s
        q2 = (r12 + r21) / s
        q3 = 0.25 * s
    if q0 < 0.0:
        q0, q1, q2, q3 = -q0, -q1, -q2, -q3
    q[oq] = q0
    q[oq + 1] = q1
    q[oq + 2] = q2
    q[oq + 3] = q3


@njit(inline="always", **JIT)
def rotate_left(R, oR, phi, ophi, out, oo):  # type: ignore[no-untyped-def]
    """``out = exp([phi]x) R`` (rotation vector ``phi`` in the base frame, Rodrigues); ``out`` may alias ``R``."""
    x, y, z = phi[ophi], phi[ophi + 1], phi[ophi + 2]
    th2 = x * x + y * y + z * z
    th = math.sqrt(th2)
    if th < 1e-8:
        a = 1.0 - th2 / 6.0
        b = 0.5 - th2 / 24.0
    else:
        a = math.sin(th) / th
        b = (1.0 - math.cos(th)) / th2
    e00 = 1.0 - b * (y * y + z * z)
    e11 = 1.0 - b * (x * x + z * z)
    e22 = 1.0 - b * (x * x + y * y)
    e01 = -a * z + b * x * y
    e10 = a * z + b * x * y
    e02 = a * y + b * x * z
    e20 = -a * y + b * x * z
    e12 = -a * x + b * y * z
    e21 = a * x + b * y * z
    for c in range(3):
        r0, r1, r2 = R[oR + c], R[oR + 3 + c], R[oR + 6 + c]
        out[oo + c] = e00 * r0 + e01 * r1 + e02 * r2
        out[oo + 3 + c] = e10 * r0 + e11 * r1 + e12 * r2
        out[oo + 6 + c] = e20 * r0 + e21 * r1 + e22 * r2


# ----------------------------------------------------------------------------- 6x6 linear algebra
@njit(inline="always", **JIT)
def _lu_step(LU, o, piv, k, scale):  # type: ignore[no-untyped-def]
    """Column ``k`` of :func:`lu_factor6` (pivot search, row swap, elimination); False if the pivot is tiny.

    Called with a literal ``k`` so that, once inlined, every loop bound and
    most offsets are constants and the compiler unrolls the step completely.
    """
    ok = True
    p = k
    big = abs(LU[o + 7 * k])
    for i in range(k + 1, 6):
        v = abs(LU[o + 6 * i + k])
        if v > big:
            big = v
            p = i
    piv[k] = p
    if big <= SINGULAR_TOL * scale or not big == big:
        ok = False
        big = SINGULAR_TOL * scale
        LU[o + 6 * p + k] = big if LU[o + 6 * p + k] >= 0 else -big
    if p != k:
        for j in range(6):
            t = LU[o + 6 * k + j]
            LU[o + 6 * k + j] = LU[o + 6 * p + j]
            LU[o + 6 * p + j] = t
    inv = 1.0 / LU[o + 7 * k]
    for i in range(k + 1, 6):
        f = LU[o + 6 * i + k] * inv
        LU[o + 6 * i + k] = f
        if f != 0.0:
            for j in range(k + 1, 6):
                LU[o + 6 * i + j] -= f * LU[o + 6 * k + j]
    return ok


@njit(**JIT)
def lu_factor6(LU, o, piv):  # type: ignore[no-untyped-def]
    """In-place LU factorisation with partial pivoting of the 6x6 matrix at ``LU[o:]``.

    Returns False when the matrix is (near) singular: a pivot below
    ``SINGULAR_TOL`` times the largest entry (it is then replaced by that
    size so that the solves stay finite).
    """
    scale = 0.0
    for i in range(36):
        v = abs(LU[o + i])
        if v > scale:
            scale = v
    if not scale > 0.0:
        return False
    # the six column steps, unrolled
    ok0 = _lu_step(LU, o, piv, 0, scale)
    ok1 = _lu_step(LU, o, piv, 1, scale)
    ok2 = _lu_step(LU, o, piv, 2, scale)
    ok3 = _lu_step(LU, o, piv, 3, scale)
    ok4 = _lu_step(LU, o, piv, 4, scale)
    ok5 = _lu_step(LU, o, piv, 5, scale)
    return ok0 and ok1 and ok2 and ok3 and ok4 and ok5


@njit(**JIT)
def lu_solve6(wk, o, piv, ob, ox):  # type: ignore[no-untyped-def]
    """Solve ``A x = b`` from :func:`lu_factor6` at ``wk[o:]``, ``b`` at ``ob``, ``x`` at ``ox`` (may alias)."""
    LU = b = x = wk
    for i in range(6):
        x[ox + i] = b[ob + i]
    for k in range(6):
        p = piv[k]
        if p != k:
            t = x[ox + k]
            x[ox + k] = x[ox + p]
            x[ox + p] = t
    for i in range(1, 6):
        acc = x[ox + i]
        for j in range(i):
            acc -= LU[o + 6 * i + j] * x[ox + j]
        x[ox + i] = acc
    for i in range(5, -1, -1):
        acc = x[ox + i]
        for j in range(i + 1, 6):
            acc -= LU[o + 6 * i + j] * x[ox + j]
        x[ox + i] = acc / LU[o + 7 * i]


@njit(**JIT)
def lu_solve6_t(wk, o, piv, ob, ox):  # type: ignore[no-untyped-def]
    """Solve ``A^T x = b`` from :func:`lu_factor6` at ``wk[o:]``, ``b`` at ``ob``, ``x`` at ``ox`` (may alias)."""
    LU = b = x = wk
    for i in range(6):
        x[ox + i] = b[ob + i]
    for i in range(6):  # U^T z = b
        acc = x[ox + i]
        for j in range(i):
            acc -= LU[o + 6 * j + i] * x[ox + j]
        x[ox + i] = acc / LU[o + 7 * i]
    for i in range(5, -1, -1):  # L^T y = z
        acc = x[ox + i]
        for j in range(i + 1, 6):
            acc -= LU[o + 6 * j + i] * x[ox + j]
        x[ox + i] = acc
    for k in range(5, -1, -1):
        p = piv[k]
        if p != k:
            t = x[ox + k]
            x[ox + k] = x[ox + p]
            x[ox + p] = t


@njit(**JIT)
def chol_solve6(wk, oA, oC, ob, ox):  # type: ignore[no-untyped-def]
    """Solve ``A x = b`` for symmetric positive definite 6x6 ``A`` (all at offsets into ``wk``).

    ``A`` at ``oA`` (lower triangle read), its Cholesky factor written at
    ``oC``, ``b`` at ``ob``, ``x`` at ``ox``.  Returns False if ``A`` is not
    positive definite.
    """
    A = C = b = x = wk
    for j in range(6):
        d = A[oA + 7 * j]
        for k in range(j):
            d -= C[oC + 6 * j + k] * C[oC + 6 * j + k]
        if not d > 0.0:
            return False
        d = math.sqrt(d)
        C[oC + 7 * j] = d
        inv = 1.0 / d
        for i in range(j + 1, 6):
            acc = A[oA + 6 * i + j]
            for k in range(j):
                acc -= C[oC + 6 * i + k] * C[oC + 6 * j + k]
            C[oC + 6 * i + j] = acc * inv
    for i in range(6):
        acc = b[ob + i]
        for k in range(i):
            acc -= C[oC + 6 * i + k] * x[ox + k]
        x[ox + i] = acc / C[oC + 7 * i]
    for i in range(5, -1, -1):
        acc = x[ox + i]
        for k in range(i + 1, 6):
            acc -= C[oC + 6 * k + i] * x[ox + k]
        x[ox + i] = acc / C[oC + 7 * i]
    return True


# ----------------------------------------------------------------------------- kinematics
@njit(**JIT)
def legs(pk, opk, wk, opos, oR, ol):  # type: ignore[no-untyped-def]
    """Leg block at ``wk[ol:]`` of the pose at (``opos``, ``oR``): points ``P_i = R p_i``, ``s_i``, ``l_i``."""
    pos = R = lg = wk
    r00, r01, r02 = R[oR], R[oR + 1], R[oR + 2]
    r10, r11, r12 = R[oR + 3], R[oR + 4], R[oR + 5]
    r20, r21, r22 = R[oR + 6], R[oR + 7], R[oR + 8]
    p0, p1, p2 = pos[opos], pos[opos + 1], pos[opos + 2]
    for i in range(6):
        px = pk[opk + PK_P + 3 * i]
        py = pk[opk + PK_P + 3 * i + 1]
        pz = pk[opk + PK_P + 3 * i + 2]
        Px = r00 * px + r01 * py + r02 * pz
        Py = r10 * px + r11 * py + r12 * pz
        Pz = r20 * px + r21 * py + r22 * pz
        lx = p0 + Px - pk[opk + PK_B + 3 * i]
        ly = p1 + Py - pk[opk + PK_B + 3 * i + 1]
        lz = p2 + Pz - pk[opk + PK_B + 3 * i + 2]
        ll = math.sqrt(lx * lx + ly * ly + lz * lz)
        lg[ol + LEG_P + 3 * i] = Px
        lg[ol + LEG_P + 3 * i + 1] = Py
        lg[ol + LEG_P + 3 * i + 2] = Pz
        lg[ol + LEG_L + i] = ll
        lg[ol + LEG_S + 3 * i] = lx / ll
        lg[ol + LEG_S + 3 * i + 1] = ly / ll
        lg[ol + LEG_S + 3 * i + 2] = lz / ll


@njit(inline="always", **JIT)
def jac(lg, ol, J, oJ):  # type: ignore[no-untyped-def]
    """The paper's Jacobian ``J = [[s_i], [P_i x s_i]]`` (columns per leg) at ``J[oJ:]``, ``qdot = J^T [v; w]``."""
    for i in range(6):
        Px = lg[ol + LEG_P + 3 * i]
        Py = lg[ol + LEG_P + 3 * i + 1]
        Pz = lg[ol + LEG_P + 3 * i + 2]
        sx = lg[ol + LEG_S + 3 * i]
        sy = lg[ol + LEG_S + 3 * i + 1]
        sz = lg[ol + LEG_S + 3 * i + 2]
        J[oJ + i] = sx
        J[oJ + 6 + i] = sy
        J[oJ + 12 + i] = sz
        J[oJ + 18 + i] = Py * sz - Pz * sy
        J[oJ + 24 + i] = Pz * sx - Px * sz
        J[oJ + 30 + i] = Px * sy - Py * sx


@njit(**JIT)
def leg_rates(wk, ol, ov, ow, old, owl):  # type: ignore[no-untyped-def]
    """Leg rates ``ldot_i`` (6 at ``old``) and leg angular velocities ``w_i`` (6 x 3 at ``owl``)."""
    lg = v = w = ld = wl = wk
    v0, v1, v2 = v[ov], v[ov + 1], v[ov + 2]
    w0, w1, w2 = w[ow], w[ow + 1], w[ow + 2]
    for i in range(6):
        Px = lg[ol + LEG_P + 3 * i]
        Py = lg[ol + LEG_P + 3 * i + 1]
        Pz = lg[ol + LEG_P + 3 * i + 2]
        vx = v0 + w1 * Pz - w2 * Py
        vy = v1 + w2 * Px - w0 * Pz
        vz = v2 + w0 * Py - w1 * Px
        sx = lg[ol + LEG_S + 3 * i]
        sy = lg[ol + LEG_S + 3 * i + 1]
        sz = lg[ol + LEG_S + 3 * i + 2]
        ld[old + i] = sx * vx + sy * vy + sz * vz
        il = 1.0 / lg[ol + LEG_L + i]
        wl[owl + 3 * i] = (sy * vz - sz * vy) * il
        wl[owl + 3 * i + 1] = (sz * vx - sx * vz) * il
        wl[owl + 3 * i + 2] = (sx * vy - sy * vx) * il


@njit(**JIT)
def leg_accel(wk, ol, ov, ow, oa, odw, old, owl, oldd, odwl):  # type: ignore[no-untyped-def]
    """:func:`leg_rates` plus accelerations ``lddot_i`` (6) and leg angular accelerations (6 x 3)."""
    lg = w = a = dw = ld = wl = ldd = dwl = wk
    leg_rates(wk, ol, ov, ow, old, owl)
    w0, w1, w2 = w[ow], w[ow + 1], w[ow + 2]
    a0, a1, a2 = a[oa], a[oa + 1], a[oa + 2]
    d0, d1, d2 = dw[odw], dw[odw + 1], dw[odw + 2]
    for i in range(6):
        Px = lg[ol + LEG_P + 3 * i]
        Py = lg[ol + LEG_P + 3 * i + 1]
        Pz = lg[ol + LEG_P + 3 * i + 2]
        # w x P
        cx = w1 * Pz - w2 * Py
        cy = w2 * Px - w0 * Pz
        cz = w0 * Py - w1 * Px
        # a_i = a + dw x P + w x (w x P)
        ax = a0 + d1 * Pz - d2 * Py + w1 * cz - w2 * cy
        ay = a1 + d2 * Px - d0 * Pz + w2 * cx - w0 * cz
        az = a2 + d0 * Py - d1 * Px + w0 * cy - w1 * cx
        sx = lg[ol + LEG_S + 3 * i]
        sy = lg[ol + LEG_S + 3 * i + 1]
        sz = lg[ol + LEG_S + 3 * i + 2]
        wx = wl[owl + 3 * i]
        wy = wl[owl + 3 * i + 1]
        wz = wl[owl + 3 * i + 2]
        l = lg[ol + LEG_L + i]
        ldi = ld[old + i]
        w2l = wx**2 + wy**2 + wz**2
        ldd[oldd + i] = sx * ax + sy * ay + sz * az + l * w2l
        il = 1.0 / l
        dwl[odwl + 3 * i] = ((sy * az - sz * ay) - 2.0 * ldi * wx) * il
        dwl[odwl + 3 * i + 1] = ((sz * ax - sx * az) - 2.0 * ldi * wy) * il
        dwl[odwl + 3 * i + 2] = ((sx * ay - sy * ax) - 2.0 * ldi * wz) * il


# ----------------------------------------------------------------------------- dynamics
@njit(**JIT)
def model_terms(pk, opk, wk, oR, ov, ow, ol, oM, oeta, ou, old):  # type: ignore[no-untyped-def]
    """Mass matrix ``M`` (6x6 at ``oM``), bias ``eta``, ``u`` and leg rates ``ldot`` (6 each).

    Requires the leg block :func:`legs` at the same pose.  With these,
    ``J f = M [a; dw] + eta`` and ``qddot = J^T [a; dw] + u``.  The 21
    independent entries of ``M`` are accumulated in locals and stored (both
    triangles) at the end.
    """
    R = v = w = lg = M = eta = u = ld = wk
    mp = pk[opk + PK_MP]
    m1 = pk[opk + PK_M1]
    c1 = pk[opk + PK_C1]
    i1 = pk[opk + PK_I1]
    m2 = pk[opk + PK_M2]
    c2 = pk[opk + PK_C2]
    i2 = pk[opk + PK_I2]
    cu = pk[opk + PK_CU]
    cp = pk[opk + PK_CP]
    cs = pk[opk + PK_CS]
    g = pk[opk + PK_G]
    # platform inertia in {B}: I_p = R diag(I) R^T
    I0 = pk[opk + PK_IP]
    I1_ = pk[opk + PK_IP + 1]
    I2_ = pk[opk + PK_IP + 2]
    r00, r01, r02 = R[oR], R[oR + 1], R[oR + 2]
    r10, r11, r12 = R[oR + 3], R[oR + 4], R[oR + 5]
    r20, r21, r22 = R[oR + 6], R[oR + 7], R[oR + 8]
    v0, v1, v2 = v[ov], v[ov + 1], v[ov + 2]
    w0, w1, w2 = w[ow], w[ow + 1], w[ow + 2]
    m33 = r00 * I0 * r00 + r01 * I1_ * r01 + r02 * I2_ * r02
    m34 = r00 * I0 * r10 + r01 * I1_ * r11 + r02 * I2_ * r12
    m35 = r00 * I0 * r20 + r01 * I1_ * r21 + r02 * I2_ * r22
    m44 = r10 * I0 * r10 + r11 * I1_ * r11 + r12 * I2_ * r12
    m45 = r10 * I0 * r20 + r11 * I1_ * r21 + r12 * I2_ * r22
    m55 = r20 * I0 * r20 + r21 * I1_ * r21 + r22 * I2_ * r22
    m00 = mp
    m11 = mp
    m22 = mp
    m01 = m02 = m12 = 0.0
    m03 = m04 = m05 = m13 = m14 = m15 = m23 = m24 = m25 = 0.0
    Iw0 = m33 * w0 + m34 * w1 + m35 * w2
    Iw1 = m34 * w0 + m44 * w1 + m45 * w2
    Iw2 = m35 * w0 + m45 * w1 + m55 * w2
    e0 = 0.0
    e1 = 0.0
    e2 = mp * g
    e3 = w1 * Iw2 - w2 * Iw1
    e4 = w2 * Iw0 - w0 * Iw2
    e5 = w0 * Iw1 - w1 * Iw0
    m1c1 = m1 * c1
    i12 = i1 + i2 + m1c1 * c1
    for i in range(6):
        Px = lg[ol + LEG_P + 3 * i]
        Py = lg[ol + LEG_P + 3 * i + 1]
        Pz = lg[ol + LEG_P + 3 * i + 2]
        sx = lg[ol + LEG_S + 3 * i]
        sy = lg[ol + LEG_S + 3 * i + 1]
        sz = lg[ol + LEG_S + 3 * i + 2]
        l = lg[ol + LEG_L + i]
        il = 1.0 / l
        # velocity of the platform point and leg rates
        wPx = w1 * Pz - w2 * Py
        wPy = w2 * Px - w0 * Pz
        wPz = w0 * Py - w1 * Px
        vx = v0 + wPx
        vy = v1 + wPy
        vz = v2 + wPz
        ldi = sx * vx + sy * vy + sz * vz
        ld[old + i] = ldi
        wx = (sy * vz - sz * vy) * il
        wy = (sz * vx - sx * vz) * il
        wz = (sx * vy - sy * vx) * il
        w2l = wx * wx + wy * wy + wz * wz
        # centripetal acceleration of the platform point c = w x (w x P)
        cx = w1 * wPz - w2 * wPy
        cy = w2 * wPx - w0 * wPz
        cz = w0 * wPy - w1 * wPx
        sc = sx * cx + sy * cy + sz * cz
        u[ou + i] = sc + l * w2l
        lc2 = l - c2
        ieq = i12 + m2 * lc2 * lc2
        alpha = ieq * il * il
        beta = m2 - alpha
        # Jacobian column j = [s; P x s]
        jx = Py * sz - Pz * sy
        jy = Pz * sx - Px * sz
        jz = Px * sy - Py * sx
        # M += alpha G^T G + beta j j^T   (upper triangle)
        PP = Px * Px + Py * Py + Pz * Pz
        m00 += alpha + beta * sx * sx
        m01 += beta * sx * sy
        m02 += beta * sx * sz
        m11 += alpha + beta * sy * sy
        m12 += beta * sy * sz
        m22 += alpha + beta * sz * sz
        # -alpha [P]x, [P]x = [[0,-Pz,Py],[Pz,0,-Px],[-Py,Px,0]]
        m03 += beta * sx * jx
        m04 += alpha * Pz + beta * sx * jy
        m05 += -alpha * Py + beta * sx * jz
        m13 += -alpha * Pz + beta * sy * jx
        m14 += beta * sy * jy
        m15 += alpha * Px + beta * sy * jz
        m23 += alpha * Py + beta * sz * jx
        m24 += -alpha * Px + beta * sz * jy
        m25 += beta * sz * jz
        # alpha (|P|^2 E - P P^T)
        m33 += alpha * (PP - Px * Px) + beta * jx * jx
        m34 += -alpha * Px * Py + beta * jx * jy
        m35 += -alpha * Px * Pz + beta * jx * jz
        m44 += alpha * (PP - Py * Py) + beta * jy * jy
        m45 += -alpha * Py * Pz + beta * jy * jz
        m55 += alpha * (PP - Pz * Pz) + beta * jz * jz
        # velocity-dependent and gravity part of the leg moment about B_i (a_i = 0):
        # M0 = kg s x gvec + 2 ldot w_i (I1 + I2 + m1 c1^2 - m2 c2 (l - c2)) / l
        #      - cu w_i - cs (w_i - w),   gvec = (0, 0, -g)
        kg = m1c1 + m2 * lc2
        kc = 2.0 * ldi * (i12 - m2 * c2 * lc2) * il
        rx = wx - w0
        ry = wy - w1
        rz = wz - w2
        M0x = -kg * g * sy + kc * wx - cu * wx - cs * rx
        M0y = kg * g * sx + kc * wy - cu * wy - cs * ry
        M0z = kc * wz - cu * wz - cs * rz
        # Q = -F_n0 + s (cp ldot - m2 gvec.s + m2 c2 |w_i|^2) + K_i c,  F_n0 = (M0 x s) / l
        ax_ = cp * ldi + m2 * g * sz + m2 * c2 * w2l + beta * sc
        Qx = (sy * M0z - sz * M0y) * il + sx * ax_ + alpha * cx
        Qy = (sz * M0x - sx * M0z) * il + sy * ax_ + alpha * cy
        Qz = (sx * M0y - sy * M0x) * il + sz * ax_ + alpha * cz
        e0 += Qx
        e1 += Qy
        e2 += Qz
        e3 += Py * Qz - Pz * Qy - cs * rx
        e4 += Pz * Qx - Px * Qz - cs * ry
        e5 += Px * Qy - Py * Qx - cs * rz
    M[oM + 0] = m00
    M[oM + 1] = M[oM + 6] = m01
    M[oM + 2] = M[oM + 12] = m02
    M[oM + 3] = M[oM + 18] = m03
    M[oM + 4] = M[oM + 24] = m04
    M[oM + 5] = M[oM + 30] = m05
    M[oM + 7] = m11
    M[oM + 8] = M[oM + 13] = m12
    M[oM + 9] = M[oM + 19] = m13
    M[oM + 10] = M[oM + 25] = m14
    M[oM + 11] = M[oM + 31] = m15
    M[oM + 14] = m22
    M[oM + 15] = M[oM + 20] = m23
    M[oM + 16] = M[oM + 26] = m24
    M[oM + 17] = M[oM + 32] = m25
    M[oM + 21] = m33
    M[oM + 22] = M[oM + 27] = m34
    M[oM + 23] = M[oM + 33] = m35
    M[oM + 28] = m44
    M[oM + 29] = M[oM + 34] = m45
    M[oM + 35] = m55
    eta[oeta] = e0
    eta[oeta + 1] = e1
    eta[oeta + 2] = e2
    eta[oeta + 3] = e3
    eta[oeta + 4] = e4
    eta[oeta + 5] = e5


@njit(**JIT)
def fd_rhs(wk, ol, of, oeta, orhs):  # type: ignore[no-untyped-def]
    """Right-hand side ``J f - eta`` (6 at ``orhs``) of the forward dynamics ``M [a; dw] = J f - eta``."""
    lg = f = eta = rhs = wk
    r0 = -eta[oeta]
    r1 = -eta[oeta + 1]
    r2 = -eta[oeta + 2]
    r3 = -eta[oeta + 3]
    r4 = -eta[oeta + 4]
    r5 = -eta[oeta + 5]
    for k in range(6):
        Px = lg[ol + LEG_P + 3 * k]
        Py = lg[ol + LEG_P + 3 * k + 1]
        Pz = lg[ol + LEG_P + 3 * k + 2]
        sx = lg[ol + LEG_S + 3 * k]
        sy = lg[ol + LEG_S + 3 * k + 1]
        sz = lg[ol + LEG_S + 3 * k + 2]
        fk = f[of + k]
        r0 += sx * fk
        r1 += sy * fk
        r2 += sz * fk
        r3 += (Py * sz - Pz * sy) * fk
        r4 += (Pz * sx - Px * sz) * fk
        r5 += (Px * sy - Py * sx) * fk
    rhs[orhs] = r0
    rhs[orhs + 1] = r1
    rhs[orhs + 2] = r2
    rhs[orhs + 3] = r3
    rhs[orhs + 4] = r4
    rhs[orhs + 5] = r5


@njit(**JIT)
def fk_newton(pk, opk, wk, oq, opos, oR, ow, piv, tol, max_iter):  # type: ignore[no-untyped-def]
    """Newton-Raphson forward kinematics of the leg lengths at ``oq``, in place on the pose (``opos``, ``oR``).

    Iterates ``J^T dx = q - l(x)``, ``p += dx[:3]``, ``R = exp([dx[3:]]x) R``
    (MODEL.md: ``qdot = J^T [v; w]`` with ``w`` in the base frame), halving a
    step that does not reduce the residual.  ``wk[ow:ow + FK_SIZE]`` is the
    work area (layout ``FK_*``); on return it holds the leg block at the
    returned pose (``ow + FK_LEG``) and the LU factors of its Jacobian
    (``ow + FK_LU``, pivots in ``piv``).

    Returns
    -------
    (status, iterations, residual)
        ``OK``, ``NOT_CONVERGED``, ``SINGULAR`` or ``INVALID`` (non-finite leg
        lengths or guess); the number of Newton steps taken; the final
        max-norm leg-length residual [m].
    """
    oleg = ow + FK_LEG
    olu = ow + FK_LU
    ores = ow + FK_RES
    odx = ow + FK_DX
    ortmp = ow + FK_RTMP
    q = pos = R = wk
    legs(pk, opk, wk, opos, oR, oleg)
    res = 0.0
    for k in range(6):
        rk = q[oq + k] - wk[oleg + LEG_L + k]
        wk[ores + k] = rk
        ak = abs(rk)
        if not ak < math.inf:  # NaN or inf in q or in the guess (max() would drop a NaN)
            return INVALID, 0, math.inf
        res = max(res, ak)
    it = 0
    while True:
        jac(wk, oleg, wk, olu)
        ok = lu_factor6(wk, olu, piv)
        if res <= tol:
            return (OK if ok else SINGULAR), it, res
        if not ok:
            return SINGULAR, it, res
        if it >= max_iter:
            return NOT_CONVERGED, it, res
        lu_solve6_t(wk, olu, piv, ores, odx)
        p0, p1, p2 = pos[opos], pos[opos + 1], pos[opos + 2]
        for c in range(9):
            wk[ortmp + c] = R[oR + c]
        new = res
        for _ in range(30):
            pos[opos] = p0 + wk[odx]
            pos[opos + 1] = p1 + wk[odx + 1]
            pos[opos + 2] = p2 + wk[odx + 2]
            rotate_left(wk, ortmp, wk, odx + 3, R, oR)
            legs(pk, opk, wk, opos, oR, oleg)
            new = 0.0
            finite = True
            for k in range(6):
                rk = q[oq + k] - wk[oleg + LEG_L + k]
                if not rk == rk:
                    finite = False
                new = max(new, abs(rk))
            if finite and (new < res or new <= tol):
                break
            for k in range(6):
                wk[odx + k] *= 0.5
        for k in range(6):
            wk[ores + k] = q[oq + k] - wk[oleg + LEG_L + k]
        res = new
        it += 1


# ----------------------------------------------------------------------------- batch drivers
# Each driver takes C-contiguous arrays with a leading sample axis of length n
# (pk has n rows or one shared row), views them flat, and loops over NCHUNK
# chunks of samples (prange in the parallel copy).  A chunk has one work
# buffer (layout D_*): each sample's inputs are copied in, the kernels run on
# the buffer, and the outputs are copied out.
D_P = 0  # position p (3)
D_R = D_P + 3  # rotation R (9)
D_V = D_R + 9  # velocity v (3)
D_W = D_V + 3  # angular velocity w (3)
D_ACC = D_W + 3  # [a; dw] (6)
D_F = D_ACC + 6  # actuator forces f (6)
D_Q = D_F + 6  # leg lengths q (6)
D_LEG = D_Q + 6  # leg block (LEG_SIZE)
D_M = D_LEG + LEG_SIZE  # mass matrix (36)
D_LU = D_M + 36  # Jacobian, LU factors of J, or Cholesky factor of M (36)
D_ETA = D_LU + 36  # eta (6)
D_U = D_ETA + 6  # u (6)
D_LD = D_U + 6  # leg rates (6)
D_WL = D_LD + 6  # leg angular velocities (18)
D_LDD = D_WL + 18  # leg accelerations (6)
D_DWL = D_LDD + 6  # leg angular accelerations (18)
D_RHS = D_DWL + 18  # right-hand side (6)
D_X = D_RHS + 6  # solution (6)
D_FK = D_X + 6  # forward-kinematics work area (FK_SIZE)
D_SIZE = D_FK + FK_SIZE


@njit(inline="always", **JIT)
def _copy(src, osrc, dst, odst, m):  # type: ignore[no-untyped-def]
    for k in range(m):
        dst[odst + k] = src[osrc + k]


def _leg_lengths_batch(pk, pos, R, out):  # type: ignore[no-untyped-def]
    n = pos.shape[0]
    pks = PACK_SIZE if pk.shape[0] > 1 else 0
    pkf = pk.reshape(pk.size)
    posf = pos.reshape(pos.size)
    Rf = R.reshape(R.size)
    outf = out.reshape(out.size)
    nchunk = min(n, NCHUNK)
    counter = np.zeros(1, dtype=np.int64)
    for _ in prange(n_workers(nchunk)):
        c = fetch_add(counter)
        if c < nchunk:
            wk = np.empty(D_SIZE)
            while c < nchunk:
                for i in range(c * n // nchunk, (c + 1) * n // nchunk):
                    _copy(posf, 3 * i, wk, D_P, 3)
                    _copy(Rf, 9 * i, wk, D_R, 9)
                    legs(pkf, i * pks, wk, D_P, D_R, D_LEG)
                    _copy(wk, D_LEG + LEG_L, outf, 6 * i, 6)
                c = fetch_add(counter)


def _jacobian_batch(pk, pos, R, out):  # type: ignore[no-untyped-def]
    n = pos.shape[0]
    pks = PACK_SIZE if pk.shape[0] > 1 else 0
    pkf = pk.reshape(pk.size)
    posf = pos.reshape(pos.size)
    Rf = R.reshape(R.size)
    outf = out.reshape(out.size)
    nchunk = min(n, NCHUNK)
    counter = np.zeros(1, dtype=np.int64)
    for _ in prange(n_workers(nchunk)):
        c = fetch_add(counter)
        if c < nchunk:
            wk = np.empty(D_SIZE)
            while c < nchunk:
                for i in range(c * n // nchunk, (c + 1) * n // nchunk):
                    _copy(posf, 3 * i, wk, D_P, 3)
                    _copy(Rf, 9 * i, wk, D_R, 9)
                    legs(pkf, i * pks, wk, D_P, D_R, D_LEG)
                    jac(wk, D_LEG, outf, 36 * i)
                c = fetch_add(counter)


def _leg_motion_batch(pk, pos, R, v, w, a, dw, with_acc, ld, wl, ldd, dwl):  # type: ignore[no-untyped-def]
    n = pos.shape[0]
    pks = PACK_SIZE if pk.shape[0] > 1 else 0
    pkf = pk.reshape(pk.size)
    posf = pos.reshape(pos.size)
    Rf = R.reshape(R.size)
    vf = v.reshape(v.size)
    wf = w.reshape(w.size)
    af = a.reshape(a.size)
    dwf = dw.reshape(dw.size)
    ldf = ld.reshape(ld.size)
    wlf = wl.reshape(wl.size)
    lddf = ldd.reshape(ldd.size)
    dwlf = dwl.reshape(dwl.size)
    nchunk = min(n, NCHUNK)
    counter = np.zeros(1, dtype=np.int64)
    for _ in prange(n_workers(nchunk)):
        c = fetch_add(counter)
        if c < nchunk:
            wk = np.empty(D_SIZE)
            while c < nchunk:
                for i in range(c * n // nchunk, (c + 1) * n // nchunk):
                    _copy(posf, 3 * i, wk, D_P, 3)
                    _copy(Rf, 9 * i, wk, D_R, 9)
                    _copy(vf, 3 * i, wk, D_V, 3)
                    _copy(wf, 3 * i, wk, D_W, 3)
                    legs(pkf, i * pks, wk, D_P, D_R, D_LEG)
                    if with_acc:
                        _copy(af, 3 * i, wk, D_ACC, 3)
                        _copy(dwf, 3 * i, wk, D_ACC + 3, 3)
                        leg_accel(wk, D_LEG, D_V, D_W, D_ACC, D_ACC + 3, D_LD, D_WL, D_LDD, D_DWL)
                        _copy(wk, D_LDD, lddf, 6 * i, 6)
                        _copy(wk, D_DWL, dwlf, 18 * i, 18)
                    else:
                        leg_rates(wk, D_LEG, D_V, D_W, D_LD, D_WL)
                    _copy(wk, D_LD, ldf, 6 * i, 6)
                    _copy(wk, D_WL, wlf, 18 * i, 18)
                c = fetch_add(counter)


@njit(inline="always", **JIT)
def _load_state(posf, Rf, vf, wf, i, wk):  # type: ignore[no-untyped-def]
    _copy(posf, 3 * i, wk, D_P, 3)
    _copy(Rf, 9 * i, wk, D_R, 9)
    _copy(vf, 3 * i, wk, D_V, 3)
    _copy(wf, 3 * i, wk, D_W, 3)


def _model_terms_batch(pk, pos, R, v, w, Mout, eta, u, Jout):  # type: ignore[no-untyped-def]
    n = pos.shape[0]
    pks = PACK_SIZE if pk.shape[0] > 1 else 0
    pkf = pk.reshape(pk.size)
    posf = pos.reshape(pos.size)
    Rf = R.reshape(R.size)
    vf = v.reshape(v.size)
    wf = w.reshape(w.size)
    Mf = Mout.reshape(Mout.size)
    etaf = eta.reshape(eta.size)
    uf = u.reshape(u.size)
    Jf = Jout.reshape(Jout.size)
    nchunk = min(n, NCHUNK)
    counter = np.zeros(1, dtype=np.int64)
    for _ in prange(n_workers(nchunk)):
        c = fetch_add(counter)
        if c < nchunk:
            wk = np.empty(D_SIZE)
            while c < nchunk:
                for i in range(c * n // nchunk, (c + 1) * n // nchunk):
                    _load_state(posf, Rf, vf, wf, i, wk)
                    legs(pkf, i * pks, wk, D_P, D_R, D_LEG)
                    model_terms(pkf, i * pks, wk, D_R, D_V, D_W, D_LEG, D_M, D_ETA, D_U, D_LD)
                    jac(wk, D_LEG, Jf, 36 * i)
                    _copy(wk, D_M, Mf, 36 * i, 36)
                    _copy(wk, D_ETA, etaf, 6 * i, 6)
                    _copy(wk, D_U, uf, 6 * i, 6)
                c = fetch_add(counter)


def _inverse_dynamics_batch(pk, pos, R, v, w, acc, f, status):  # type: ignore[no-untyped-def]
    n = pos.shape[0]
    pks = PACK_SIZE if pk.shape[0] > 1 else 0
    pkf = pk.reshape(pk.size)
    posf = pos.reshape(pos.size)
    Rf = R.reshape(R.size)
    vf = v.reshape(v.size)
    wf = w.reshape(w.size)
    accf = acc.reshape(acc.size)
    ff = f.reshape(f.size)
    nchunk = min(n, NCHUNK)
    counter = np.zeros(1, dtype=np.int64)
    for _ in prange(n_workers(nchunk)):
        c = fetch_add(counter)
        if c < nchunk:
            wk = np.empty(D_SIZE)
            piv = np.empty(6, dtype=np.int64)
            while c < nchunk:
                for i in range(c * n // nchunk, (c + 1) * n // nchunk):
                    _load_state(posf, Rf, vf, wf, i, wk)
                    _copy(accf, 6 * i, wk, D_ACC, 6)
                    legs(pkf, i * pks, wk, D_P, D_R, D_LEG)
                    model_terms(pkf, i * pks, wk, D_R, D_V, D_W, D_LEG, D_M, D_ETA, D_U, D_LD)
                    for r in range(6):  # M [a; dw] + eta
                        acc_r = wk[D_ETA + r]
                        for k in range(6):
                            acc_r += wk[D_M + 6 * r + k] * wk[D_ACC + k]
                        wk[D_RHS + r] = acc_r
                    jac(wk, D_LEG, wk, D_LU)
                    ok = lu_factor6(wk, D_LU, piv)
                    lu_solve6(wk, D_LU, piv, D_RHS, D_X)
                    _copy(wk, D_X, ff, 6 * i, 6)
                    status[i] = OK if ok else SINGULAR
                c = fetch_add(counter)


def _forward_dynamics_batch(pk, pos, R, v, w, f, acc, status):  # type: ignore[no-untyped-def]
    n = pos.shape[0]
    pks = PACK_SIZE if pk.shape[0] > 1 else 0
    pkf = pk.reshape(pk.size)
    posf = pos.reshape(pos.size)
    Rf = R.reshape(R.size)
    vf = v.reshape(v.size)
    wf = w.reshape(w.size)
    ff = f.reshape(f.size)
    accf = acc.reshape(acc.size)
    nchunk = min(n, NCHUNK)
    counter = np.zeros(1, dtype=np.int64)
    for _ in prange(n_workers(nchunk)):
        c = fetch_add(counter)
        if c < nchunk:
            wk = np.empty(D_SIZE)
            while c < nchunk:
                for i in range(c * n // nchunk, (c + 1) * n // nchunk):
                    _load_state(posf, Rf, vf, wf, i, wk)
                    _copy(ff, 6 * i, wk, D_F, 6)
                    legs(pkf, i * pks, wk, D_P, D_R, D_LEG)
                    model_terms(pkf, i * pks, wk, D_R, D_V, D_W, D_LEG, D_M, D_ETA, D_U, D_LD)
                    fd_rhs(wk, D_LEG, D_F, D_ETA, D_RHS)
                    ok = chol_solve6(wk, D_M, D_LU, D_RHS, D_X)
                    _copy(wk, D_X, accf, 6 * i, 6)
                    status[i] = OK if ok else SINGULAR
                c = fetch_add(counter)


def _fk_batch(pk, q, pos, R, tol, max_iter, status, iters, resid):  # type: ignore[no-untyped-def]
    n = q.shape[0]
    pks = PACK_SIZE if pk.shape[0] > 1 else 0
    pkf = pk.reshape(pk.size)
    qf = q.reshape(q.size)
    posf = pos.reshape(pos.size)
    Rf = R.reshape(R.size)
    nchunk = min(n, NCHUNK)
    counter = np.zeros(1, dtype=np.int64)
    for _ in prange(n_workers(nchunk)):
        c = fetch_add(counter)
        if c < nchunk:
            wk = np.empty(D_SIZE)
            piv = np.empty(6, dtype=np.int64)
            while c < nchunk:
                for i in range(c * n // nchunk, (c + 1) * n // nchunk):
                    _copy(qf, 6 * i, wk, D_Q, 6)
                    _copy(posf, 3 * i, wk, D_P, 3)
                    _copy(Rf, 9 * i, wk, D_R, 9)
                    st, it, res = fk_newton(pkf, i * pks, wk, D_Q, D_P, D_R, D_FK, piv, tol, max_iter)
                    _copy(wk, D_P, posf, 3 * i, 3)
                    _copy(wk, D_R, Rf, 9 * i, 9)
                    status[i] = st
                    iters[i] = it
                    resid[i] = res
                c = fetch_add(counter)


@njit(**JIT)
def rot_to_quat_batch(R, q):  # type: ignore[no-untyped-def]
    """Unit quaternions ``q`` (n, 4) of the rotation matrices ``R`` (n, 3, 3), C-contiguous."""
    Rf = R.reshape(R.size)
    qf = q.reshape(q.size)
    for i in range(R.shape[0]):
        rot_to_quat(Rf, 9 * i, qf, 4 * i)


# parallel_min from serial/parallel timings on 2 cores (parallel start-up ~3-4 us): the
# parallel copy wins from ~16 evaluations of the dynamics and the forward kinematics
# (0.5-0.7 us each) and ~64 of the cheap kinematics (0.1 us); twice that for margin.
leg_lengths_batch = make_parallel_pair(_leg_lengths_batch, 128)
jacobian_batch = make_parallel_pair(_jacobian_batch, 128)
leg_motion_batch = make_parallel_pair(_leg_motion_batch, 64)
model_terms_batch = make_parallel_pair(_model_terms_batch, 32)
inverse_dynamics_batch = make_parallel_pair(_inverse_dynamics_batch, 32)
forward_dynamics_batch = make_parallel_pair(_forward_dynamics_batch, 32)
fk_batch = make_parallel_pair(_fk_batch, 32)

#: Default batch size from which drivers run in parallel (see ``DriverPair.parallel_min``).
PARALLEL_MIN = 32
