"""Compiled per-sample kernels: the one implementation of the robot's physics.

Everything here works on one robot at a time with preallocated buffers and is
compiled by numba; the batch drivers (:mod:`stewart_uq._drivers`) and the
closed loop (:mod:`stewart_uq._closedloop`) call these functions in compiled
loops over samples, for :mod:`stewart_uq.kinematics`,
:mod:`stewart_uq.dynamics` and :mod:`stewart_uq.simulation`.  The 6x6 solves
are in :mod:`stewart_uq._linalg`.

Formulation (docs/conventions.md "Formulation of the dynamics"),
assembled analytically.  With ``G_i = [E, -[P_i]x]`` (so that the
acceleration of the platform point is ``a_i = G_i [a; dw] + w x (w x P_i)``)
and ``j_i = G_i^T s_i`` the i-th column of ``J``, the leg equations give the
force the platform needs from leg i as ``Q_i = K_i a_i + Q0_i`` with

    K_i = alpha_i (E - s_i s_i^T) + m2 s_i s_i^T,   alpha_i = I_eq,i / l_i^2,
    I_eq,i = I1 + I2 + m1 c1^2 + m2 (l_i - c2)^2   (transverse inertia about B_i),

so that ``J f = M [a; dw] + eta`` with

    M   = diag(mp E, I_p) + sum_i alpha_i G_i^T G_i + J diag(m2 - alpha_i) J^T,
    eta = [-mp g; w x I_p w - sum_i cs (w_i - w)] + sum_i G_i^T (K_i w x (w x P_i) + Q0_i).

With ``leg_spin = "universal"`` each leg also spins, ``sigma_i = gamma_i . v_i``, and adds
``I_a gamma_i gamma_i^T`` to ``K_i`` and the spin's velocity, friction and axial-moment terms to
``Q0_i`` (docs/conventions.md "Spin of the legs"; :func:`spin_terms`).

See ``docs/validation.md`` for the derivation checks.

Calling convention (performance).  Every kernel takes the packed robot
``pk`` (a row of :func:`stewart_uq._packing.pack`, fields at ``opk + PK_*``)
and one work buffer ``wk`` holding all of a sample's data at integer
offsets, ``f(pk, opk, wk, offsets...)``: a call moves two arrays and creates
no array views (each array argument and each view costs reference
counting), and the kernels load their inputs into locals first so that the
compiler keeps them in registers.  The kernels touch ``wk`` and ``pk`` only
through the primitives of :mod:`stewart_uq._lanes`, and make data-dependent
choices with its ``select``/``swap_slots``/masks, so the same source compiles
for one sample (1-D buffers, float64 values) and for a block of
``LANES`` samples evaluated together in SIMD registers (2-D ``(slots,
LANES)`` buffers), with bit-identical results per sample.  Three tiers keep
the compile time down (numba's front end is most of it): the larger kernels
are ordinary compiled functions, compiled once per argument types and
called; helpers called at several places of one kernel (``legs``,
``rotate_left``, ``factor_jacobian``) are compiled once with
:data:`stewart_uq._lanes.INLINE` and inlined by LLVM at each call; only tiny
wrappers are inlined in numba's IR (``inline="always"``, which compiles each
copy again).  The floating-point operations, and their order, are those of
the formulas as written.

Layouts in ``wk`` (row-major throughout):

* pose: ``p`` (3) at ``opos``, ``R`` (9, ``R[r, c]`` at ``oR + 3 r + c``);
* twist: ``v`` (3) at ``ov``, ``w`` (3) at ``ow``;
* leg block (``LEG_SIZE`` = 48 values at ``ol``): platform points
  ``P_i = R p_i`` at ``ol + LEG_P + 3 i``, unit vectors ``s_i`` at
  ``ol + LEG_S + 3 i``, lengths ``l_i`` at ``ol + LEG_L + i`` and their
  reciprocals at ``ol + LEG_IL + i``;
* 6x6 matrix (36 values at ``o``): ``A[r, c]`` at ``o + 6 r + c``; the
  row permutation of an LU factorisation (6, stored as floats) at its own offset.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._lanes import INLINE, JIT, all_, any_, fma, ld, like, mand, mnot, mor, select, st
from ._linalg import lu_factor6, lu_solve6_t, lu_solve6_t_called
from ._packing import (
    PK_B,
    PK_C1,
    PK_C2,
    PK_CP,
    PK_CS,
    PK_CU,
    PK_G,
    PK_I1,
    PK_I2,
    PK_IA,
    PK_IP,
    PK_M1,
    PK_M2,
    PK_MP,
    PK_P,
    PK_SPIN,
)
from .geometry import U_AXIS
from .status import Status

# ----------------------------------------------------------------------------- status codes
# the integer values of stewart_uq.status.Status (compile-time constants of the kernels)
OK = int(Status.OK)
NOT_CONVERGED = int(Status.NOT_CONVERGED)
SINGULAR = int(Status.SINGULAR)
DIVERGED = int(Status.DIVERGED)
INVALID = int(Status.INVALID)
# the same as lane values (kernels return per-sample codes as floats)
F_OK = 0.0
F_NOT_CONVERGED = 1.0
F_SINGULAR = 2.0
F_DIVERGED = 3.0
F_INVALID = 4.0

#: The first axis ``u`` of the universal joints with ``leg_spin = "universal"`` (compile-time constants).
UX, UY, UZ = U_AXIS

#: ``|a_i x s_i|^2`` (the squared sine of the angle between a leg and the first axis of its universal joint)
#: at or below which the joint is singular (gimbal lock, within 1 mrad of the axis): the spin of
#: ``leg_spin = "universal"`` grows as ``1 / |a_i x s_i|^2`` there, so the sample is flagged SINGULAR.
SPIN_SINGULAR_TOL = 1e-6

# ----------------------------------------------------------------------------- buffer layouts
# leg block (see the module docstring)
LEG_P = 0  # P_i = R p_i (6 x 3)
LEG_S = 18  # s_i (6 x 3)
LEG_L = 36  # l_i (6)
LEG_IL = 42  # 1 / l_i (6): the division done once per leg, for every kernel that needs it
LEG_SIZE = 48

# work area of fk_newton, relative to its base offset ``ow``
FK_LEG = 0  # leg block at the current pose (LEG_SIZE)
FK_LU = FK_LEG + LEG_SIZE  # LU factors of J at the current pose (36)
FK_PIV = FK_LU + 36  # their row permutation (6)
FK_RES = FK_PIV + 6  # residual q - l (6)
FK_DX = FK_RES + 6  # Newton step [dp; dphi] (6)
FK_RTMP = FK_DX + 6  # rotation before the step (9)
FK_RNEW = FK_RTMP + 9  # rotation of a trial step (9)
FK_SIZE = FK_RNEW + 9


# ----------------------------------------------------------------------------- rotations
#: Below this squared angle [rad^2] (0.1 rad) :func:`rotate_left` uses the Taylor series of its coefficients.
ROT_SERIES_TH2 = 0.01
# sin(t)/t = sum_k (-1)^k t^2k / (2k + 1)!,  (1 - cos t)/t^2 = sum_k (-1)^k t^2k / (2k + 2)!,  k = 1 .. 5
_SA1, _SA2, _SA3, _SA4, _SA5 = (float((-1) ** k / math.factorial(2 * k + 1)) for k in range(1, 6))
_SB1, _SB2, _SB3, _SB4, _SB5 = (float((-1) ** k / math.factorial(2 * k + 2)) for k in range(1, 6))


@njit(inline="always", **JIT)
def quat_to_rot(wk, oq, oR):  # type: ignore[no-untyped-def]
    """Rotation matrix (9 at ``oR``) of the quaternion ``(w, x, y, z)`` at ``oq`` (normalised here)."""
    q0 = ld(wk, oq)
    q1 = ld(wk, oq + 1)
    q2 = ld(wk, oq + 2)
    q3 = ld(wk, oq + 3)
    n = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    w, x, y, z = q0 / n, q1 / n, q2 / n, q3 / n
    st(wk, oR + 0, 1.0 - 2.0 * (y * y + z * z))
    st(wk, oR + 1, 2.0 * (x * y - w * z))
    st(wk, oR + 2, 2.0 * (x * z + w * y))
    st(wk, oR + 3, 2.0 * (x * y + w * z))
    st(wk, oR + 4, 1.0 - 2.0 * (x * x + z * z))
    st(wk, oR + 5, 2.0 * (y * z - w * x))
    st(wk, oR + 6, 2.0 * (x * z - w * y))
    st(wk, oR + 7, 2.0 * (y * z + w * x))
    st(wk, oR + 8, 1.0 - 2.0 * (x * x + y * y))


@njit(**INLINE)
def _rotate_left(wk, oR, ophi, oo):  # type: ignore[no-untyped-def]
    """``R_out = exp([phi]x) R`` (rotation vector ``phi`` in the base frame, Rodrigues); ``oo`` may be ``oR``."""
    x, y, z = ld(wk, ophi), ld(wk, ophi + 1), ld(wk, ophi + 2)
    th2 = fma(x, x, fma(y, y, z * z))
    # a = sin(th) / th and b = (1 - cos(th)) / th^2 by their Taylor series in th^2 below ROT_SERIES_TH2 (the
    # first term left out is below 2e-22 there: exact to round-off, and vectorised, where libm's sin and cos
    # run lane by lane); the angles of the warm start and of the Newton steps are ~1e-3 rad
    series = th2 < ROT_SERIES_TH2
    a = fma(th2, fma(th2, fma(th2, fma(th2, fma(th2, _SA5, _SA4), _SA3), _SA2), _SA1), 1.0)
    b = fma(th2, fma(th2, fma(th2, fma(th2, fma(th2, _SB5, _SB4), _SB3), _SB2), _SB1), 0.5)
    if not all_(series):
        th = math.sqrt(th2)
        a = select(series, a, math.sin(th) / th)
        b = select(series, b, (1.0 - math.cos(th)) / th2)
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
        r0, r1, r2 = ld(wk, oR + c), ld(wk, oR + 3 + c), ld(wk, oR + 6 + c)
        st(wk, oo + c, fma(e02, r2, fma(e01, r1, e00 * r0)))
        st(wk, oo + 3 + c, fma(e12, r2, fma(e11, r1, e10 * r0)))
        st(wk, oo + 6 + c, fma(e22, r2, fma(e21, r1, e20 * r0)))


@njit(inline="always", **JIT)
def rotate_left(wk, oR, ophi, oo):  # type: ignore[no-untyped-def]
    """Call :func:`_rotate_left` with its offsets typed int64 (one compiled kernel for every call site)."""
    i8 = np.int64
    _rotate_left(wk, i8(oR), i8(ophi), i8(oo))


# ----------------------------------------------------------------------------- kinematics
@njit(**INLINE)
def _legs(pk, opk, wk, opos, oR, ol):  # type: ignore[no-untyped-def]
    """Leg block at ``ol`` of the pose at (``opos``, ``oR``): points ``P_i = R p_i``, ``s_i``, ``l_i``."""
    r00, r01, r02 = ld(wk, oR), ld(wk, oR + 1), ld(wk, oR + 2)
    r10, r11, r12 = ld(wk, oR + 3), ld(wk, oR + 4), ld(wk, oR + 5)
    r20, r21, r22 = ld(wk, oR + 6), ld(wk, oR + 7), ld(wk, oR + 8)
    p0, p1, p2 = ld(wk, opos), ld(wk, opos + 1), ld(wk, opos + 2)
    for i in range(6):
        px = ld(pk, opk + PK_P + 3 * i)
        py = ld(pk, opk + PK_P + 3 * i + 1)
        pz = ld(pk, opk + PK_P + 3 * i + 2)
        Px = fma(r02, pz, fma(r01, py, r00 * px))
        Py = fma(r12, pz, fma(r11, py, r10 * px))
        Pz = fma(r22, pz, fma(r21, py, r20 * px))
        lx = p0 + Px - ld(pk, opk + PK_B + 3 * i)
        ly = p1 + Py - ld(pk, opk + PK_B + 3 * i + 1)
        lz = p2 + Pz - ld(pk, opk + PK_B + 3 * i + 2)
        ll = math.sqrt(fma(lx, lx, fma(ly, ly, lz * lz)))
        il = 1.0 / ll  # one division per leg, three multiplications (a division costs several)
        st(wk, ol + LEG_P + 3 * i, Px)
        st(wk, ol + LEG_P + 3 * i + 1, Py)
        st(wk, ol + LEG_P + 3 * i + 2, Pz)
        st(wk, ol + LEG_L + i, ll)
        st(wk, ol + LEG_IL + i, il)
        st(wk, ol + LEG_S + 3 * i, lx * il)
        st(wk, ol + LEG_S + 3 * i + 1, ly * il)
        st(wk, ol + LEG_S + 3 * i + 2, lz * il)


@njit(inline="always", **JIT)
def legs(pk, opk, wk, opos, oR, ol):  # type: ignore[no-untyped-def]
    """Call :func:`_legs` with its offsets typed int64 (one compiled kernel for every call site)."""
    i8 = np.int64
    _legs(pk, i8(opk), wk, i8(opos), i8(oR), i8(ol))


@njit(inline="always", **JIT)
def jac(wk, ol, oJ):  # type: ignore[no-untyped-def]
    """The paper's Jacobian ``J = [[s_i], [P_i x s_i]]`` (columns per leg) at ``oJ``, ``qdot = J^T [v; w]``."""
    for i in range(6):
        Px = ld(wk, ol + LEG_P + 3 * i)
        Py = ld(wk, ol + LEG_P + 3 * i + 1)
        Pz = ld(wk, ol + LEG_P + 3 * i + 2)
        sx = ld(wk, ol + LEG_S + 3 * i)
        sy = ld(wk, ol + LEG_S + 3 * i + 1)
        sz = ld(wk, ol + LEG_S + 3 * i + 2)
        st(wk, oJ + i, sx)
        st(wk, oJ + 6 + i, sy)
        st(wk, oJ + 12 + i, sz)
        st(wk, oJ + 18 + i, fma(Py, sz, -(Pz * sy)))
        st(wk, oJ + 24 + i, fma(Pz, sx, -(Px * sz)))
        st(wk, oJ + 30 + i, fma(Px, sy, -(Py * sx)))


@njit(inline="always", **JIT)
def _leg_rate(wk, ol, i, v0, v1, v2, w0, w1, w2):  # type: ignore[no-untyped-def]
    """Leg ``i``'s rate ``ldot_i = s_i . v_i`` [m/s], its point's velocity ``v_i = v + w x P_i`` [m/s] and ``s_i``.

    The operations of :func:`model_terms`, so the same bits.
    """
    Px = ld(wk, ol + LEG_P + 3 * i)
    Py = ld(wk, ol + LEG_P + 3 * i + 1)
    Pz = ld(wk, ol + LEG_P + 3 * i + 2)
    vx = v0 + fma(w1, Pz, -(w2 * Py))
    vy = v1 + fma(w2, Px, -(w0 * Pz))
    vz = v2 + fma(w0, Py, -(w1 * Px))
    sx = ld(wk, ol + LEG_S + 3 * i)
    sy = ld(wk, ol + LEG_S + 3 * i + 1)
    sz = ld(wk, ol + LEG_S + 3 * i + 2)
    return fma(sx, vx, fma(sy, vy, sz * vz)), vx, vy, vz, sx, sy, sz


@njit(**JIT)
def _legs_rates(pk, opk, wk, opos, oR, ol, ov, ow, old):  # type: ignore[no-untyped-def]
    """The leg block (:func:`legs`) and the leg rates ``ldot_i`` (6 at ``old``) of the twist at ``ov``, ``ow``.

    One sample's closed loop calls it on a pair view: the plant's legs and rates beside the controller's guess.
    """
    _legs(pk, opk, wk, opos, oR, ol)
    v0, v1, v2 = ld(wk, ov), ld(wk, ov + 1), ld(wk, ov + 2)
    w0, w1, w2 = ld(wk, ow), ld(wk, ow + 1), ld(wk, ow + 2)
    for i in range(6):
        ldi, _, _, _, _, _, _ = _leg_rate(wk, ol, i, v0, v1, v2, w0, w1, w2)
        st(wk, old + i, ldi)


@njit(inline="always", **JIT)
def legs_rates(pk, opk, wk, opos, oR, ol, ov, ow, old):  # type: ignore[no-untyped-def]
    """Call :func:`_legs_rates` with its offsets typed int64 (one compiled kernel for every call site)."""
    i8 = np.int64
    _legs_rates(pk, i8(opk), wk, i8(opos), i8(oR), i8(ol), i8(ov), i8(ow), i8(old))


@njit(**JIT)
def _leg_rates(wk, ol, ov, ow, old, owl):  # type: ignore[no-untyped-def]
    """Leg rates ``ldot_i`` (6 at ``old``) and leg angular velocities ``w_i`` (6 x 3 at ``owl``)."""
    v0, v1, v2 = ld(wk, ov), ld(wk, ov + 1), ld(wk, ov + 2)
    w0, w1, w2 = ld(wk, ow), ld(wk, ow + 1), ld(wk, ow + 2)
    for i in range(6):
        ldi, vx, vy, vz, sx, sy, sz = _leg_rate(wk, ol, i, v0, v1, v2, w0, w1, w2)
        st(wk, old + i, ldi)
        il = ld(wk, ol + LEG_IL + i)
        st(wk, owl + 3 * i, fma(sy, vz, -(sz * vy)) * il)
        st(wk, owl + 3 * i + 1, fma(sz, vx, -(sx * vz)) * il)
        st(wk, owl + 3 * i + 2, fma(sx, vy, -(sy * vx)) * il)


@njit(inline="always", **JIT)
def leg_rates(wk, ol, ov, ow, old, owl):  # type: ignore[no-untyped-def]
    """Call :func:`_leg_rates` with its offsets typed int64 (one compiled kernel for every call site)."""
    return _leg_rates(wk, np.int64(ol), np.int64(ov), np.int64(ow), np.int64(old), np.int64(owl))


@njit(inline="always", **JIT)
def point_accel(wk, oP, w0, w1, w2, a0, a1, a2, d0, d1, d2):  # type: ignore[no-untyped-def]
    """Acceleration ``a_i = a + dw x P_i + w x (w x P_i)`` of the platform point ``P_i`` (3 at ``oP``)."""
    Px = ld(wk, oP)
    Py = ld(wk, oP + 1)
    Pz = ld(wk, oP + 2)
    # w x P
    cx = w1 * Pz - w2 * Py
    cy = w2 * Px - w0 * Pz
    cz = w0 * Py - w1 * Px
    ax = a0 + d1 * Pz - d2 * Py + w1 * cz - w2 * cy
    ay = a1 + d2 * Px - d0 * Pz + w2 * cx - w0 * cz
    az = a2 + d0 * Py - d1 * Px + w0 * cy - w1 * cx
    return ax, ay, az


@njit(**JIT)
def _leg_accel(wk, ol, ov, ow, oa, odw, old, owl, oldd, odwl):  # type: ignore[no-untyped-def]
    """:func:`leg_rates` plus accelerations ``lddot_i`` (6 at ``oldd``) and leg angular accelerations (6 x 3)."""
    leg_rates(wk, ol, ov, ow, old, owl)
    w0, w1, w2 = ld(wk, ow), ld(wk, ow + 1), ld(wk, ow + 2)
    a0, a1, a2 = ld(wk, oa), ld(wk, oa + 1), ld(wk, oa + 2)
    d0, d1, d2 = ld(wk, odw), ld(wk, odw + 1), ld(wk, odw + 2)
    for i in range(6):
        ax, ay, az = point_accel(wk, ol + LEG_P + 3 * i, w0, w1, w2, a0, a1, a2, d0, d1, d2)
        sx = ld(wk, ol + LEG_S + 3 * i)
        sy = ld(wk, ol + LEG_S + 3 * i + 1)
        sz = ld(wk, ol + LEG_S + 3 * i + 2)
        wx = ld(wk, owl + 3 * i)
        wy = ld(wk, owl + 3 * i + 1)
        wz = ld(wk, owl + 3 * i + 2)
        l = ld(wk, ol + LEG_L + i)
        ldi = ld(wk, old + i)
        w2l = wx * wx + wy * wy + wz * wz
        st(wk, oldd + i, sx * ax + sy * ay + sz * az + l * w2l)
        il = ld(wk, ol + LEG_IL + i)
        st(wk, odwl + 3 * i, ((sy * az - sz * ay) - 2.0 * ldi * wx) * il)
        st(wk, odwl + 3 * i + 1, ((sz * ax - sx * az) - 2.0 * ldi * wy) * il)
        st(wk, odwl + 3 * i + 2, ((sx * ay - sy * ax) - 2.0 * ldi * wz) * il)


@njit(inline="always", **JIT)
def leg_accel(wk, ol, ov, ow, oa, odw, old, owl, oldd, odwl):  # type: ignore[no-untyped-def]
    """Call :func:`_leg_accel` with its offsets typed int64 (one compiled kernel for every call site)."""
    i8 = np.int64
    return _leg_accel(wk, i8(ol), i8(ov), i8(ow), i8(oa), i8(odw), i8(old), i8(owl), i8(oldd), i8(odwl))


@njit(inline="always", **JIT)
def spin_terms(ux, uy, uz, sx, sy, sz, wx, wy, wz, il, ldi):  # type: ignore[no-untyped-def]
    """Spin of a leg about its axis imposed by a universal joint with first axis ``u`` (docs/conventions.md).

    With ``c = u . s``, ``k = c / |u x s|^2`` and ``w`` the leg's angular velocity without spin (``s x v_i / l``):
    the spin rate ``sigma = k (u . w)``; ``sigma = gamma . v_i`` with ``gamma = k (u x s) / l``; its derivative
    ``dsigma = gamma . a_i + dsigma0`` with ``dsigma0 = (u . w) (k' u . (w x s) - 2 k ldot / l)``,
    ``k' = (1 + c^2) / |u x s|^4``.  Returns ``sigma, gamma (3), dsigma0`` and the mask of the samples whose
    joint is regular (``|u x s|^2 > SPIN_SINGULAR_TOL``); the others get NaN.
    """
    c = ux * sx + uy * sy + uz * sz
    crx = uy * sz - uz * sy
    cry = uz * sx - ux * sz
    crz = ux * sy - uy * sx
    q2 = crx * crx + cry * cry + crz * crz
    ok = q2 > SPIN_SINGULAR_TOL
    k = select(ok, c / q2, math.nan)
    uw = ux * wx + uy * wy + uz * wz
    sig = k * uw
    kl = k * il
    # u . (w x s): the rate of c
    cdot = ux * (wy * sz - wz * sy) + uy * (wz * sx - wx * sz) + uz * (wx * sy - wy * sx)
    kp = (1.0 + c * c) / (q2 * q2)
    sd0 = uw * (kp * cdot - 2.0 * k * ldi * il)
    return sig, kl * crx, kl * cry, kl * crz, sd0, ok


@njit(**JIT)
def _leg_spin(pk, opk, wk, ol, ov, ow, oa, odw, old, owl, osig, odsig):  # type: ignore[no-untyped-def]
    """Spin rates ``sigma_i`` (6 at ``osig``) and their derivatives (6 at ``odsig``) of ``leg_spin = "universal"``.

    Requires :func:`leg_rates` (``ldot`` at ``old``, ``w_i`` at ``owl``) at the same state.  Returns the mask
    of the samples whose six joints are regular.
    """
    w0, w1, w2 = ld(wk, ow), ld(wk, ow + 1), ld(wk, ow + 2)
    a0, a1, a2 = ld(wk, oa), ld(wk, oa + 1), ld(wk, oa + 2)
    d0, d1, d2 = ld(wk, odw), ld(wk, odw + 1), ld(wk, odw + 2)
    ok = like(wk, 0.0) == 0.0
    for i in range(6):
        ax, ay, az = point_accel(wk, ol + LEG_P + 3 * i, w0, w1, w2, a0, a1, a2, d0, d1, d2)
        sig, gx, gy, gz, sd0, oki = spin_terms(
            UX, UY, UZ, ld(wk, ol + LEG_S + 3 * i), ld(wk, ol + LEG_S + 3 * i + 1), ld(wk, ol + LEG_S + 3 * i + 2),
            ld(wk, owl + 3 * i), ld(wk, owl + 3 * i + 1), ld(wk, owl + 3 * i + 2),
            ld(wk, ol + LEG_IL + i), ld(wk, old + i))
        ok = mand(ok, oki)
        st(wk, osig + i, sig)
        st(wk, odsig + i, gx * ax + gy * ay + gz * az + sd0)
    return ok


@njit(inline="always", **JIT)
def leg_spin(pk, opk, wk, ol, ov, ow, oa, odw, old, owl, osig, odsig):  # type: ignore[no-untyped-def]
    """Call :func:`_leg_spin` with its offsets typed int64 (one compiled kernel for every call site)."""
    i8 = np.int64
    return _leg_spin(pk, i8(opk), wk, i8(ol), i8(ov), i8(ow), i8(oa), i8(odw), i8(old), i8(owl), i8(osig),
                     i8(odsig))


# ----------------------------------------------------------------------------- dynamics
@njit(**JIT)
def _model_terms(pk, opk, wk, oR, ov, ow, ol, oM, oeta, ou, old):  # type: ignore[no-untyped-def]
    """Mass matrix ``M`` (6x6 at ``oM``), bias ``eta``, ``u`` and leg rates ``ldot`` (6 each).

    Requires the leg block :func:`legs` (at ``ol``) at the same pose.  With
    these, ``J f = M [a; dw] + eta`` and ``qddot = J^T [a; dw] + u``.  The 21
    independent entries of ``M`` are accumulated in locals and stored (both
    triangles) at the end.

    With ``leg_spin = "universal"`` (``PK_SPIN``) each leg adds the terms of its
    spin (docs/conventions.md, "Spin of the legs"); returns the mask of the
    samples whose universal joints are regular (always true without spin).
    """
    mp = ld(pk, opk + PK_MP)
    m1 = ld(pk, opk + PK_M1)
    c1 = ld(pk, opk + PK_C1)
    i1 = ld(pk, opk + PK_I1)
    m2 = ld(pk, opk + PK_M2)
    c2 = ld(pk, opk + PK_C2)
    i2 = ld(pk, opk + PK_I2)
    cu = ld(pk, opk + PK_CU)
    cp = ld(pk, opk + PK_CP)
    cs = ld(pk, opk + PK_CS)
    g = ld(pk, opk + PK_G)
    # platform inertia in {B}: I_p = R diag(I) R^T
    I0 = ld(pk, opk + PK_IP)
    I1_ = ld(pk, opk + PK_IP + 1)
    I2_ = ld(pk, opk + PK_IP + 2)
    r00, r01, r02 = ld(wk, oR), ld(wk, oR + 1), ld(wk, oR + 2)
    r10, r11, r12 = ld(wk, oR + 3), ld(wk, oR + 4), ld(wk, oR + 5)
    r20, r21, r22 = ld(wk, oR + 6), ld(wk, oR + 7), ld(wk, oR + 8)
    v0, v1, v2 = ld(wk, ov), ld(wk, ov + 1), ld(wk, ov + 2)
    w0, w1, w2 = ld(wk, ow), ld(wk, ow + 1), ld(wk, ow + 2)
    a00, a01, a02 = r00 * I0, r01 * I1_, r02 * I2_
    a10, a11, a12 = r10 * I0, r11 * I1_, r12 * I2_
    a20, a21, a22 = r20 * I0, r21 * I1_, r22 * I2_
    m33 = fma(a02, r02, fma(a01, r01, a00 * r00))
    m34 = fma(a02, r12, fma(a01, r11, a00 * r10))
    m35 = fma(a02, r22, fma(a01, r21, a00 * r20))
    m44 = fma(a12, r12, fma(a11, r11, a10 * r10))
    m45 = fma(a12, r22, fma(a11, r21, a10 * r20))
    m55 = fma(a22, r22, fma(a21, r21, a20 * r20))
    # accumulators start as values of wk's kind (mp may be shared by all lanes)
    m00 = like(wk, mp)
    m11 = like(wk, mp)
    m22 = like(wk, mp)
    m01 = m02 = m12 = like(wk, 0.0)
    m03 = m04 = m05 = m13 = m14 = m15 = m23 = m24 = m25 = like(wk, 0.0)
    Iw0 = m33 * w0 + m34 * w1 + m35 * w2
    Iw1 = m34 * w0 + m44 * w1 + m45 * w2
    Iw2 = m35 * w0 + m45 * w1 + m55 * w2
    e0 = like(wk, 0.0)
    e1 = like(wk, 0.0)
    e2 = like(wk, mp * g)
    e3 = w1 * Iw2 - w2 * Iw1
    e4 = w2 * Iw0 - w0 * Iw2
    e5 = w0 * Iw1 - w1 * Iw0
    m1c1 = m1 * c1
    i12 = i1 + i2 + m1c1 * c1
    m2c2 = m2 * c2
    m2g = m2 * g
    spin = any_(ld(pk, opk + PK_SPIN) != 0.0)  # one model for a whole batch
    ia = ld(pk, opk + PK_IA)
    cucs = cu + cs
    ok = like(wk, 0.0) == 0.0
    for i in range(6):
        Px = ld(wk, ol + LEG_P + 3 * i)
        Py = ld(wk, ol + LEG_P + 3 * i + 1)
        Pz = ld(wk, ol + LEG_P + 3 * i + 2)
        sx = ld(wk, ol + LEG_S + 3 * i)
        sy = ld(wk, ol + LEG_S + 3 * i + 1)
        sz = ld(wk, ol + LEG_S + 3 * i + 2)
        l = ld(wk, ol + LEG_L + i)
        il = ld(wk, ol + LEG_IL + i)
        # velocity of the platform point and leg rates (a b - c d written fma(a, b, -(c d)): one rounding less,
        # one instruction less; docs/conventions.md "Formulation of the dynamics")
        wPx = fma(w1, Pz, -(w2 * Py))
        wPy = fma(w2, Px, -(w0 * Pz))
        wPz = fma(w0, Py, -(w1 * Px))
        vx = v0 + wPx
        vy = v1 + wPy
        vz = v2 + wPz
        ldi = fma(sx, vx, fma(sy, vy, sz * vz))
        st(wk, old + i, ldi)
        wx = fma(sy, vz, -(sz * vy)) * il
        wy = fma(sz, vx, -(sx * vz)) * il
        wz = fma(sx, vy, -(sy * vx)) * il
        w2l = fma(wx, wx, fma(wy, wy, wz * wz))
        # centripetal acceleration of the platform point c = w x (w x P)
        cx = fma(w1, wPz, -(w2 * wPy))
        cy = fma(w2, wPx, -(w0 * wPz))
        cz = fma(w0, wPy, -(w1 * wPx))
        sc = fma(sx, cx, fma(sy, cy, sz * cz))
        st(wk, ou + i, fma(l, w2l, sc))
        lc2 = l - c2
        ieq = fma(m2 * lc2, lc2, i12)
        alpha = ieq * il * il
        beta = m2 - alpha
        # Jacobian column j = [s; P x s]
        jx = fma(Py, sz, -(Pz * sy))
        jy = fma(Pz, sx, -(Px * sz))
        jz = fma(Px, sy, -(Py * sx))
        # M += alpha G^T G + beta j j^T   (upper triangle)
        bsx = beta * sx
        bsy = beta * sy
        bsz = beta * sz
        bjx = beta * jx
        bjy = beta * jy
        bjz = beta * jz
        aPx = alpha * Px
        aPy = alpha * Py
        aPz = alpha * Pz
        m00 = fma(bsx, sx, m00 + alpha)
        m01 = fma(bsx, sy, m01)
        m02 = fma(bsx, sz, m02)
        m11 = fma(bsy, sy, m11 + alpha)
        m12 = fma(bsy, sz, m12)
        m22 = fma(bsz, sz, m22 + alpha)
        # -alpha [P]x, [P]x = [[0,-Pz,Py],[Pz,0,-Px],[-Py,Px,0]]
        m03 = fma(bsx, jx, m03)
        m04 = fma(bsx, jy, m04 + aPz)
        m05 = fma(bsx, jz, m05 - aPy)
        m13 = fma(bsy, jx, m13 - aPz)
        m14 = fma(bsy, jy, m14)
        m15 = fma(bsy, jz, m15 + aPx)
        m23 = fma(bsz, jx, m23 + aPy)
        m24 = fma(bsz, jy, m24 - aPx)
        m25 = fma(bsz, jz, m25)
        # alpha (|P|^2 E - P P^T)
        m33 = fma(bjx, jx, fma(aPy, Py, fma(aPz, Pz, m33)))
        m34 = fma(bjx, jy, fma(-aPx, Py, m34))
        m35 = fma(bjx, jz, fma(-aPx, Pz, m35))
        m44 = fma(bjy, jy, fma(aPx, Px, fma(aPz, Pz, m44)))
        m45 = fma(bjy, jz, fma(-aPy, Pz, m45))
        m55 = fma(bjz, jz, fma(aPx, Px, fma(aPy, Py, m55)))
        # velocity-dependent and gravity part of the leg moment about B_i (a_i = 0):
        # M0 = kg s x gvec + 2 ldot w_i (I1 + I2 + m1 c1^2 - m2 c2 (l - c2)) / l
        #      - cu w_i - cs (w_i - w),   gvec = (0, 0, -g)
        kgg = fma(m2, lc2, m1c1) * g
        kcu = 2.0 * ldi * fma(-m2c2, lc2, i12) * il - cu
        rx = wx - w0
        ry = wy - w1
        rz = wz - w2
        M0x = fma(kcu, wx, fma(-kgg, sy, -(cs * rx)))
        M0y = fma(kcu, wy, fma(kgg, sx, -(cs * ry)))
        M0z = fma(kcu, wz, -(cs * rz))
        # Q = -F_n0 + s (cp ldot - m2 gvec.s + m2 c2 |w_i|^2) + K_i c,  F_n0 = (M0 x s) / l
        ax_ = fma(cp, ldi, fma(m2g, sz, fma(m2c2, w2l, beta * sc)))
        Qx = fma(fma(sy, M0z, -(sz * M0y)), il, fma(sx, ax_, alpha * cx))
        Qy = fma(fma(sz, M0x, -(sx * M0z)), il, fma(sy, ax_, alpha * cy))
        Qz = fma(fma(sx, M0y, -(sy * M0x)), il, fma(sz, ax_, alpha * cz))
        e0 += Qx
        e1 += Qy
        e2 += Qz
        e3 = fma(-cs, rx, e3 + fma(Py, Qz, -(Pz * Qy)))
        e4 = fma(-cs, ry, e4 + fma(Pz, Qx, -(Px * Qz)))
        e5 = fma(-cs, rz, e5 + fma(Px, Qy, -(Py * Qx)))
    if spin:
        # the spin of the universal joints, leg by leg after the legs' other terms (docs/conventions.md, "Spin of
        # the legs"): the members' angular velocity is w_i + sigma s, sigma = gamma . v_i
        for i in range(6):
            Px = ld(wk, ol + LEG_P + 3 * i)
            Py = ld(wk, ol + LEG_P + 3 * i + 1)
            Pz = ld(wk, ol + LEG_P + 3 * i + 2)
            sx = ld(wk, ol + LEG_S + 3 * i)
            sy = ld(wk, ol + LEG_S + 3 * i + 1)
            sz = ld(wk, ol + LEG_S + 3 * i + 2)
            il = ld(wk, ol + LEG_IL + i)
            # the first loop's v_i, ldot_i, w_i and c, the same operations
            wPx = fma(w1, Pz, -(w2 * Py))
            wPy = fma(w2, Px, -(w0 * Pz))
            wPz = fma(w0, Py, -(w1 * Px))
            vx = v0 + wPx
            vy = v1 + wPy
            vz = v2 + wPz
            ldi = fma(sx, vx, fma(sy, vy, sz * vz))
            wx = fma(sy, vz, -(sz * vy)) * il
            wy = fma(sz, vx, -(sx * vz)) * il
            wz = fma(sx, vy, -(sy * vx)) * il
            cx = fma(w1, wPz, -(w2 * wPy))
            cy = fma(w2, wPx, -(w0 * wPz))
            cz = fma(w0, wPy, -(w1 * wPx))
            sig, gx, gy, gz, sd0, oki = spin_terms(UX, UY, UZ, sx, sy, sz, wx, wy, wz, il, ldi)
            ok = mand(ok, oki)
            # dQ = ia gamma gamma^T a_i - ia sigma w_i / l + (ia dsigma0 + (cu + cs) sigma - M0 . s) gamma: the
            # spin's inertia, the joint friction of the spin, and the axial moment of the leg equation, carried by
            # the joint's reaction torque (normal to both of its axes); M0 . s = cs (w . s), the other terms of
            # the leg's moment being normal to s
            M0s = cs * (w0 * sx + w1 * sy + w2 * sz)
            kq = ia * (sd0 + gx * cx + gy * cy + gz * cz) + cucs * sig - M0s
            k1 = ia * sig * il
            dQx = kq * gx - k1 * wx
            dQy = kq * gy - k1 * wy
            dQz = kq * gz - k1 * wz
            e0 += dQx
            e1 += dQy
            e2 += dQz
            # the platform side of the spherical friction's spin part, -cs sigma s
            e3 += Py * dQz - Pz * dQy - cs * sig * sx
            e4 += Pz * dQx - Px * dQz - cs * sig * sy
            e5 += Px * dQy - Py * dQx - cs * sig * sz
            # M += ia h h^T, h = G^T gamma = [gamma; P x gamma]
            hx = Py * gz - Pz * gy
            hy = Pz * gx - Px * gz
            hz = Px * gy - Py * gx
            m00 += ia * gx * gx
            m01 += ia * gx * gy
            m02 += ia * gx * gz
            m11 += ia * gy * gy
            m12 += ia * gy * gz
            m22 += ia * gz * gz
            m03 += ia * gx * hx
            m04 += ia * gx * hy
            m05 += ia * gx * hz
            m13 += ia * gy * hx
            m14 += ia * gy * hy
            m15 += ia * gy * hz
            m23 += ia * gz * hx
            m24 += ia * gz * hy
            m25 += ia * gz * hz
            m33 += ia * hx * hx
            m34 += ia * hx * hy
            m35 += ia * hx * hz
            m44 += ia * hy * hy
            m45 += ia * hy * hz
            m55 += ia * hz * hz
    st(wk, oM + 0, m00)
    st(wk, oM + 1, m01)
    st(wk, oM + 6, m01)
    st(wk, oM + 2, m02)
    st(wk, oM + 12, m02)
    st(wk, oM + 3, m03)
    st(wk, oM + 18, m03)
    st(wk, oM + 4, m04)
    st(wk, oM + 24, m04)
    st(wk, oM + 5, m05)
    st(wk, oM + 30, m05)
    st(wk, oM + 7, m11)
    st(wk, oM + 8, m12)
    st(wk, oM + 13, m12)
    st(wk, oM + 9, m13)
    st(wk, oM + 19, m13)
    st(wk, oM + 10, m14)
    st(wk, oM + 25, m14)
    st(wk, oM + 11, m15)
    st(wk, oM + 31, m15)
    st(wk, oM + 14, m22)
    st(wk, oM + 15, m23)
    st(wk, oM + 20, m23)
    st(wk, oM + 16, m24)
    st(wk, oM + 26, m24)
    st(wk, oM + 17, m25)
    st(wk, oM + 32, m25)
    st(wk, oM + 21, m33)
    st(wk, oM + 22, m34)
    st(wk, oM + 27, m34)
    st(wk, oM + 23, m35)
    st(wk, oM + 33, m35)
    st(wk, oM + 28, m44)
    st(wk, oM + 29, m45)
    st(wk, oM + 34, m45)
    st(wk, oM + 35, m55)
    st(wk, oeta, e0)
    st(wk, oeta + 1, e1)
    st(wk, oeta + 2, e2)
    st(wk, oeta + 3, e3)
    st(wk, oeta + 4, e4)
    st(wk, oeta + 5, e5)
    return ok


@njit(inline="always", **JIT)
def model_terms(pk, opk, wk, oR, ov, ow, ol, oM, oeta, ou, old):  # type: ignore[no-untyped-def]
    """Call :func:`_model_terms` with its offsets typed int64 (one compiled kernel for every call site)."""
    i8 = np.int64
    return _model_terms(pk, i8(opk), wk, i8(oR), i8(ov), i8(ow), i8(ol), i8(oM), i8(oeta), i8(ou), i8(old))


@njit(inline="always", **JIT)
def mat_vec_add(wk, oA, ox, oc, oy):  # type: ignore[no-untyped-def]
    """``y = A x + c`` for the 6x6 ``A`` at ``oA`` (row-major), each row summed from ``c_r`` in column order."""
    for r in range(6):
        acc = ld(wk, oc + r)
        for k in range(6):
            acc = fma(ld(wk, oA + 6 * r + k), ld(wk, ox + k), acc)
        st(wk, oy + r, acc)


@njit(inline="always", **JIT)
def fd_rhs(wk, ol, of, oeta, orhs):  # type: ignore[no-untyped-def]
    """Right-hand side ``J f - eta`` (6 at ``orhs``) of the forward dynamics ``M [a; dw] = J f - eta``."""
    r0 = -ld(wk, oeta)
    r1 = -ld(wk, oeta + 1)
    r2 = -ld(wk, oeta + 2)
    r3 = -ld(wk, oeta + 3)
    r4 = -ld(wk, oeta + 4)
    r5 = -ld(wk, oeta + 5)
    for k in range(6):
        Px = ld(wk, ol + LEG_P + 3 * k)
        Py = ld(wk, ol + LEG_P + 3 * k + 1)
        Pz = ld(wk, ol + LEG_P + 3 * k + 2)
        sx = ld(wk, ol + LEG_S + 3 * k)
        sy = ld(wk, ol + LEG_S + 3 * k + 1)
        sz = ld(wk, ol + LEG_S + 3 * k + 2)
        fk = ld(wk, of + k)
        r0 = fma(sx, fk, r0)
        r1 = fma(sy, fk, r1)
        r2 = fma(sz, fk, r2)
        r3 = fma(fma(Py, sz, -(Pz * sy)), fk, r3)
        r4 = fma(fma(Pz, sx, -(Px * sz)), fk, r4)
        r5 = fma(fma(Px, sy, -(Py * sx)), fk, r5)
    st(wk, orhs, r0)
    st(wk, orhs + 1, r1)
    st(wk, orhs + 2, r2)
    st(wk, orhs + 3, r3)
    st(wk, orhs + 4, r4)
    st(wk, orhs + 5, r5)


@njit(**INLINE)
def _factor_jacobian(wk, ow):  # type: ignore[no-untyped-def]
    """The Jacobian at the leg block of the forward-kinematics work area at ``ow`` (``ow + FK_LEG``), LU-factored
    in place there (``ow + FK_LU``, row permutation at ``ow + FK_PIV``); true per sample where it is regular."""
    jac(wk, ow + FK_LEG, ow + FK_LU)
    return lu_factor6(wk, ow + FK_LU, ow + FK_PIV)


@njit(inline="always", **JIT)
def factor_jacobian(wk, ow):  # type: ignore[no-untyped-def]
    """Call :func:`_factor_jacobian` with its offset typed int64 (one compiled kernel for every call site)."""
    return _factor_jacobian(wk, np.int64(ow))


@njit(**JIT)
def _fk_newton(pk, opk, wk, oq, opos, oR, ow, tol, max_iter, alive, chord, guess_legs):  # type: ignore[no-untyped-def]
    """Newton-Raphson forward kinematics of the leg lengths at ``oq``, in place on the pose (``opos``, ``oR``).

    Iterates ``J^T dx = q - l(x)``, ``p += dx[:3]``, ``R = exp([dx[3:]]x) R``
    (docs/conventions.md: ``qdot = J^T [v; w]`` with ``w`` in the base frame), halving a
    step that does not reduce the residual.  ``wk[ow:ow + FK_SIZE]`` is the
    work area (layout ``FK_*``); on return it holds the leg block at the
    returned pose (``ow + FK_LEG``) and the LU factors of its Jacobian
    (``ow + FK_LU``, row permutation at ``ow + FK_PIV``).  Only the samples where
    ``alive`` holds are solved (a block's lanes iterate together; a lane
    that has finished keeps its pose while the others go on).

    Where ``chord`` holds, the work area already holds the LU factors of a
    nearby pose's Jacobian (the closed loop's last estimate), and a guess
    off by more than ``tol`` takes its first step with them (a chord step)
    instead of factorising the Jacobian at the guess: from a warm start one
    chord step nearly always reaches ``tol``, so a solve factorises once
    (at the returned pose) instead of twice.  The returned factors are
    always those at the returned pose.  With ``guess_legs`` nonzero the caller
    has already put the leg block of the guess at ``ow + FK_LEG``.

    Returns
    -------
    (status, iterations, residual)
        Per sample, as floats: ``OK``, ``NOT_CONVERGED``, ``SINGULAR`` or ``INVALID``
        (non-finite leg lengths or guess); the number of Newton steps taken; the
        final max-norm leg-length residual [m].
    """
    oleg = ow + FK_LEG
    olu = ow + FK_LU
    opiv = ow + FK_PIV
    ores = ow + FK_RES
    odx = ow + FK_DX
    ortmp = ow + FK_RTMP
    ornew = ow + FK_RNEW
    if guess_legs == 0:
        legs(pk, opk, wk, opos, oR, oleg)
    res = like(wk, 0.0)
    invalid = like(wk, 0.0) != 0.0
    for k in range(6):
        rk = ld(wk, oq + k) - ld(wk, oleg + LEG_L + k)
        st(wk, ores + k, rk)
        ak = abs(rk)
        # NaN or inf in q or in the guess (max() would drop a NaN)
        invalid = mor(invalid, mnot(ak < math.inf))
        res = max(res, ak)
    it = like(wk, 0.0)
    status = select(invalid, F_INVALID, like(wk, F_OK))
    res = select(invalid, math.inf, res)
    done = mor(mnot(alive), invalid)
    if all_(done):
        return status, it, res
    # chord start: the first step of the samples in `chord` still off by more than tol solves with the LU
    # factors already in the work area (a nearby pose's), before they are overwritten; the factors at the
    # guess are then only needed where it is already within tol (there they are the returned ones)
    first = mand(chord, mand(mnot(done), mnot(res <= tol)))
    if any_(first):
        lu_solve6_t(wk, olu, opiv, ores, odx)
    while True:
        fresh = mnot(first)
        if any_(mand(mnot(done), fresh)):
            ok = mor(factor_jacobian(wk, ow), first)
        else:
            ok = like(wk, 0.0) == 0.0
        # the tests of one Newton iteration, in order, for the samples still going
        stop = mand(mnot(done), res <= tol)
        status = select(stop, select(ok, F_OK, F_SINGULAR), status)
        done = mor(done, stop)
        stop = mand(mnot(done), mnot(ok))
        status = select(stop, F_SINGULAR, status)
        done = mor(done, stop)
        stop = mand(mnot(done), it >= max_iter)
        status = select(stop, F_NOT_CONVERGED, status)
        done = mor(done, stop)
        if all_(done):
            return status, it, res
        step = mand(mnot(done), fresh)
        if all_(mor(done, fresh)):
            lu_solve6_t(wk, olu, opiv, ores, odx)
        elif any_(step):
            # a block's samples of both kinds (rare: a called solve, not one more inlined copy to compile): the
            # chord step kept where it was taken
            lu_solve6_t_called(wk, olu, opiv, ores, ornew)
            for k in range(6):
                st(wk, odx + k, select(step, ld(wk, ornew + k), ld(wk, odx + k)))
        first = like(wk, 0.0) != 0.0
        p0, p1, p2 = ld(wk, opos), ld(wk, opos + 1), ld(wk, opos + 2)
        for c in range(9):
            st(wk, ortmp + c, ld(wk, oR + c))
        new = res
        search = mnot(done)
        for _ in range(30):
            # trial step (the samples still searching); line search by halving
            st(wk, opos, select(search, p0 + ld(wk, odx), ld(wk, opos)))
            st(wk, opos + 1, select(search, p1 + ld(wk, odx + 1), ld(wk, opos + 1)))
            st(wk, opos + 2, select(search, p2 + ld(wk, odx + 2), ld(wk, opos + 2)))
            rotate_left(wk, ortmp, odx + 3, ornew)
            for c in range(9):
                st(wk, oR + c, select(search, ld(wk, ornew + c), ld(wk, oR + c)))
            legs(pk, opk, wk, opos, oR, oleg)
            trial = like(wk, 0.0)
            finite = like(wk, 0.0) == 0.0
            for k in range(6):
                rk = ld(wk, oq + k) - ld(wk, oleg + LEG_L + k)
                finite = mand(finite, rk == rk)
                trial = max(trial, abs(rk))
            new = select(search, trial, new)
            accept = mand(search, mand(finite, mor(trial < res, trial <= tol)))
            search = mand(search, mnot(accept))
            if not any_(search):
                break
            for k in range(6):
                dk = ld(wk, odx + k)
                st(wk, odx + k, select(search, dk * 0.5, dk))
        for k in range(6):
            st(wk, ores + k, ld(wk, oq + k) - ld(wk, oleg + LEG_L + k))
        going = mnot(done)
        res = select(going, new, res)
        it = select(going, it + 1.0, it)


@njit(inline="always", **JIT)
def fk_newton(pk, opk, wk, oq, opos, oR, ow, tol, max_iter, alive, chord, guess_legs):  # type: ignore[no-untyped-def]
    """Call :func:`_fk_newton` with its offsets and ``guess_legs`` typed int64 (one compiled kernel for every call
    site: a literal bool would compile one per value)."""
    i8 = np.int64
    return _fk_newton(pk, i8(opk), wk, i8(oq), i8(opos), i8(oR), i8(ow), tol, i8(max_iter), alive, chord,
                      i8(guess_legs))
