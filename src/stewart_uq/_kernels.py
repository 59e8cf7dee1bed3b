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
"""

from __future__ import annotations

import math
import types

import numpy as np
from numba import njit, prange

from .geometry import (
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


def make_parallel_pair(py_func):  # type: ignore[no-untyped-def]
    """Compile a batch driver twice: serial (small batches) and parallel.

    The driver's loop over samples uses ``prange``; the serial copy runs it
    as a plain loop.  The copies get distinct qualified names so that numba's
    on-disk cache keeps them apart.
    """
    serial_f = types.FunctionType(py_func.__code__, py_func.__globals__, py_func.__name__ + "_serial")
    serial_f.__qualname__ = py_func.__qualname__ + "_serial"
    par_f = types.FunctionType(py_func.__code__, py_func.__globals__, py_func.__name__ + "_parallel")
    par_f.__qualname__ = py_func.__qualname__ + "_parallel"
    return njit(cache=True)(serial_f), njit(cache=True, parallel=True)(par_f)


# ----------------------------------------------------------------------------- small linear algebra
@njit(cache=True, inline="always")
def quat_to_rot(q, R):  # type: ignore[no-untyped-def]
    """Rotation matrix of the unit quaternion ``q = (w, x, y, z)`` (normalised here)."""
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    w, x, y, z = q[0] / n, q[1] / n, q[2] / n, q[3] / n
    R[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    R[0, 1] = 2.0 * (x * y - w * z)
    R[0, 2] = 2.0 * (x * z + w * y)
    R[1, 0] = 2.0 * (x * y + w * z)
    R[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    R[1, 2] = 2.0 * (y * z - w * x)
    R[2, 0] = 2.0 * (x * z - w * y)
    R[2, 1] = 2.0 * (y * z + w * x)
    R[2, 2] = 1.0 - 2.0 * (x * x + y * y)


@njit(cache=True, inline="always")
def rot_to_quat(R, q):  # type: ignore[no-untyped-def]
    """Unit quaternion (w >= 0) of a rotation matrix (Shepperd's method)."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q[0] = 0.25 * s
        q[1] = (R[2, 1] - R[1, 2]) / s
        q[2] = (R[0, 2] - R[2, 0]) / s
        q[3] = (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q[0] = (R[2, 1] - R[1, 2]) / s
        q[1] = 0.25 * s
        q[2] = (R[0, 1] + R[1, 0]) / s
        q[3] = (R[0, 2] + R[2, 0]) / s
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q[0] = (R[0, 2] - R[2, 0]) / s
        q[1] = (R[0, 1] + R[1, 0]) / s
        q[2] = 0.25 * s
        q[3] = (R[1, 2] + R[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q[0] = (R[1, 0] - R[0, 1]) / s
        q[1] = (R[0, 2] + R[2, 0]) / s
        q[2] = (R[1, 2] + R[2, 1]) / s
        q[3] = 0.25 * s
    if q[0] < 0.0:
        for k in range(4):
            q[k] = -q[k]


@njit(cache=True, inline="always")
def rotate_left(R, phi, out):  # type: ignore[no-untyped-def]
    """``out = exp([phi]x) R`` (rotation vector ``phi`` in the base frame, Rodrigues)."""
    th2 = phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2]
    th = math.sqrt(th2)
    if th < 1e-8:
        a = 1.0 - th2 / 6.0
        b = 0.5 - th2 / 24.0
    else:
        a = math.sin(th) / th
        b = (1.0 - math.cos(th)) / th2
    x, y, z = phi[0], phi[1], phi[2]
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
        r0, r1, r2 = R[0, c], R[1, c], R[2, c]
        out[0, c] = e00 * r0 + e01 * r1 + e02 * r2
        out[1, c] = e10 * r0 + e11 * r1 + e12 * r2
        out[2, c] = e20 * r0 + e21 * r1 + e22 * r2


@njit(cache=True, inline="always")
def lu_factor6(A, LU, piv):  # type: ignore[no-untyped-def]
    """LU factorisation with partial pivoting of a 6x6 matrix; False when (near) singular."""
    scale = 0.0
    for i in range(6):
        for j in range(6):
            LU[i, j] = A[i, j]
            v = abs(A[i, j])
            if v > scale:
                scale = v
    if not scale > 0.0:
        return False
    ok = True
    for k in range(6):
        p = k
        big = abs(LU[k, k])
        for i in range(k + 1, 6):
            v = abs(LU[i, k])
            if v > big:
                big = v
                p = i
        piv[k] = p
        if big <= SINGULAR_TOL * scale or not big == big:
            ok = False
            big = SINGULAR_TOL * scale
            LU[p, k] = big if LU[p, k] >= 0 else -big
        if p != k:
            for j in range(6):
                t = LU[k, j]
                LU[k, j] = LU[p, j]
                LU[p, j] = t
        inv = 1.0 / LU[k, k]
        for i in range(k + 1, 6):
            f = LU[i, k] * inv
            LU[i, k] = f
            if f != 0.0:
                for j in range(k + 1, 6):
                    LU[i, j] -= f * LU[k, j]
    return ok


@njit(cache=True, inline="always")
def lu_solve6(LU, piv, b, x):  # type: ignore[no-untyped-def]
    """Solve ``A x = b`` from :func:`lu_factor6` (``x`` may alias ``b``)."""
    for i in range(6):
        x[i] = b[i]
    for k in range(6):
        p = piv[k]
        if p != k:
            t = x[k]
            x[k] = x[p]
            x[p] = t
    for i in range(1, 6):
        acc = x[i]
        for j in range(i):
            acc -= LU[i, j] * x[j]
        x[i] = acc
    for i in range(5, -1, -1):
        acc = x[i]
        for j in range(i + 1, 6):
            acc -= LU[i, j] * x[j]
        x[i] = acc / LU[i, i]


@njit(cache=True, inline="always")
def lu_solve6_t(LU, piv, b, x):  # type: ignore[no-untyped-def]
    """Solve ``A^T x = b`` from :func:`lu_factor6` (``x`` may alias ``b``)."""
    for i in range(6):
        x[i] = b[i]
    for i in range(6):  # U^T z = b
        acc = x[i]
        for j in range(i):
            acc -= LU[j, i] * x[j]
        x[i] = acc / LU[i, i]
    for i in range(5, -1, -1):  # L^T y = z
        acc = x[i]
        for j in range(i + 1, 6):
            acc -= LU[j, i] * x[j]
        x[i] = acc
    for k in range(5, -1, -1):
        p = piv[k]
        if p != k:
            t = x[k]
            x[k] = x[p]
            x[p] = t


@njit(cache=True, inline="always")
def chol_solve6(A, C, b, x):  # type: ignore[no-untyped-def]
    """Solve ``A x = b`` for symmetric positive definite 6x6 ``A``; False if not SPD."""
    for j in range(6):
        d = A[j, j]
        for k in range(j):
            d -= C[j, k] * C[j, k]
        if not d > 0.0:
            return False
        d = math.sqrt(d)
        C[j, j] = d
        inv = 1.0 / d
        for i in range(j + 1, 6):
            acc = A[i, j]
            for k in range(j):
                acc -= C[i, k] * C[j, k]
            C[i, j] = acc * inv
    for i in range(6):
        acc = b[i]
        for k in range(i):
            acc -= C[i, k] * x[k]
        x[i] = acc / C[i, i]
    for i in range(5, -1, -1):
        acc = x[i]
        for k in range(i + 1, 6):
            acc -= C[k, i] * x[k]
        x[i] = acc / C[i, i]
    return True


# ----------------------------------------------------------------------------- kinematics
@njit(cache=True, inline="always")
def legs(pk, pos, R, P, S, L):  # type: ignore[no-untyped-def]
    """Platform points ``P_i = R p_i`` (6,3), leg unit vectors ``s_i`` (6,3), lengths ``l_i`` (6,)."""
    for i in range(6):
        px = pk[PK_P + 3 * i]
        py = pk[PK_P + 3 * i + 1]
        pz = pk[PK_P + 3 * i + 2]
        Px = R[0, 0] * px + R[0, 1] * py + R[0, 2] * pz
        Py = R[1, 0] * px + R[1, 1] * py + R[1, 2] * pz
        Pz = R[2, 0] * px + R[2, 1] * py + R[2, 2] * pz
        P[i, 0] = Px
        P[i, 1] = Py
        P[i, 2] = Pz
        lx = pos[0] + Px - pk[PK_B + 3 * i]
        ly = pos[1] + Py - pk[PK_B + 3 * i + 1]
        lz = pos[2] + Pz - pk[PK_B + 3 * i + 2]
        ll = math.sqrt(lx * lx + ly * ly + lz * lz)
        L[i] = ll
        S[i, 0] = lx / ll
        S[i, 1] = ly / ll
        S[i, 2] = lz / ll


@njit(cache=True, inline="always")
def jac(P, S, J):  # type: ignore[no-untyped-def]
    """The paper's Jacobian ``J = [[s_i], [P_i x s_i]]`` (columns per leg), ``qdot = J^T [v; w]``."""
    for i in range(6):
        sx, sy, sz = S[i, 0], S[i, 1], S[i, 2]
        Px, Py, Pz = P[i, 0], P[i, 1], P[i, 2]
        J[0, i] = sx
        J[1, i] = sy
        J[2, i] = sz
        J[3, i] = Py * sz - Pz * sy
        J[4, i] = Pz * sx - Px * sz
        J[5, i] = Px * sy - Py * sx


@njit(cache=True, inline="always")
def leg_rates_one(P, S, L, v, w, ld, wl):  # type: ignore[no-untyped-def]
    """Leg rates ``ldot_i`` (6,) and leg angular velocities ``w_i`` (6,3)."""
    for i in range(6):
        Px, Py, Pz = P[i, 0], P[i, 1], P[i, 2]
        vx = v[0] + w[1] * Pz - w[2] * Py
        vy = v[1] + w[2] * Px - w[0] * Pz
        vz = v[2] + w[0] * Py - w[1] * Px
        sx, sy, sz = S[i, 0], S[i, 1], S[i, 2]
        ld[i] = sx * vx + sy * vy + sz * vz
        il = 1.0 / L[i]
        wl[i, 0] = (sy * vz - sz * vy) * il
        wl[i, 1] = (sz * vx - sx * vz) * il
        wl[i, 2] = (sx * vy - sy * vx) * il


@njit(cache=True, inline="always")
def leg_accel_one(P, S, L, v, w, a, dw, ld, wl, ldd, dwl):  # type: ignore[no-untyped-def]
    """Leg accelerations ``lddot_i`` (6,) and leg angular accelerations (6,3)."""
    leg_rates_one(P, S, L, v, w, ld, wl)
    for i in range(6):
        Px, Py, Pz = P[i, 0], P[i, 1], P[i, 2]
        # w x P
        cx = w[1] * Pz - w[2] * Py
        cy = w[2] * Px - w[0] * Pz
        cz = w[0] * Py - w[1] * Px
        # a_i = a + dw x P + w x (w x P)
        ax = a[0] + dw[1] * Pz - dw[2] * Py + w[1] * cz - w[2] * cy
        ay = a[1] + dw[2] * Px - dw[0] * Pz + w[2] * cx - w[0] * cz
        az = a[2] + dw[0] * Py - dw[1] * Px + w[0] * cy - w[1] * cx
        sx, sy, sz = S[i, 0], S[i, 1], S[i, 2]
        w2 = wl[i, 0] ** 2 + wl[i, 1] ** 2 + wl[i, 2] ** 2
        ldd[i] = sx * ax + sy * ay + sz * az + L[i] * w2
        il = 1.0 / L[i]
        dwl[i, 0] = ((sy * az - sz * ay) - 2.0 * ld[i] * wl[i, 0]) * il
        dwl[i, 1] = ((sz * ax - sx * az) - 2.0 * ld[i] * wl[i, 1]) * il
        dwl[i, 2] = ((sx * ay - sy * ax) - 2.0 * ld[i] * wl[i, 2]) * il


# ----------------------------------------------------------------------------- dynamics
@njit(cache=True, inline="always")
def model_terms(pk, R, v, w, P, S, L, M, eta, u, ld):  # type: ignore[no-untyped-def]
    """Mass matrix ``M`` (6,6), bias ``eta`` (6,), ``u`` (6,) and leg rates ``ldot`` (6,).

    Requires :func:`legs` at the same pose (``P``, ``S``, ``L``).  With these,
    ``J f = M [a; dw] + eta`` and ``qddot = J^T [a; dw] + u``.
    """
    mp = pk[PK_MP]
    m1 = pk[PK_M1]
    c1 = pk[PK_C1]
    i1 = pk[PK_I1]
    m2 = pk[PK_M2]
    c2 = pk[PK_C2]
    i2 = pk[PK_I2]
    cu = pk[PK_CU]
    cp = pk[PK_CP]
    cs = pk[PK_CS]
    g = pk[PK_G]
    # platform inertia in {B}: I_p = R diag(I) R^T
    I0 = pk[PK_IP]
    I1_ = pk[PK_IP + 1]
    I2_ = pk[PK_IP + 2]
    for r in range(6):
        for c in range(6):
            M[r, c] = 0.0
    for r in range(3):
        for c in range(r, 3):
            val = R[r, 0] * I0 * R[c, 0] + R[r, 1] * I1_ * R[c, 1] + R[r, 2] * I2_ * R[c, 2]
            M[3 + r, 3 + c] = val
    M[0, 0] = mp
    M[1, 1] = mp
    M[2, 2] = mp
    Iw0 = M[3, 3] * w[0] + M[3, 4] * w[1] + M[3, 5] * w[2]
    Iw1 = M[3, 4] * w[0] + M[4, 4] * w[1] + M[4, 5] * w[2]
    Iw2 = M[3, 5] * w[0] + M[4, 5] * w[1] + M[5, 5] * w[2]
    eta[0] = 0.0
    eta[1] = 0.0
    eta[2] = mp * g
    eta[3] = w[1] * Iw2 - w[2] * Iw1
    eta[4] = w[2] * Iw0 - w[0] * Iw2
    eta[5] = w[0] * Iw1 - w[1] * Iw0
    m1c1 = m1 * c1
    i12 = i1 + i2 + m1c1 * c1
    for i in range(6):
        Px, Py, Pz = P[i, 0], P[i, 1], P[i, 2]
        sx, sy, sz = S[i, 0], S[i, 1], S[i, 2]
        l = L[i]
        il = 1.0 / l
        # velocity of the platform point and leg rates
        wPx = w[1] * Pz - w[2] * Py
        wPy = w[2] * Px - w[0] * Pz
        wPz = w[0] * Py - w[1] * Px
        vx = v[0] + wPx
        vy = v[1] + wPy
        vz = v[2] + wPz
        ldi = sx * vx + sy * vy + sz * vz
        ld[i] = ldi
        wx = (sy * vz - sz * vy) * il
        wy = (sz * vx - sx * vz) * il
        wz = (sx * vy - sy * vx) * il
        w2 = wx * wx + wy * wy + wz * wz
        # centripetal acceleration of the platform point c = w x (w x P)
        cx = w[1] * wPz - w[2] * wPy
        cy = w[2] * wPx - w[0] * wPz
        cz = w[0] * wPy - w[1] * wPx
        sc = sx * cx + sy * cy + sz * cz
        u[i] = sc + l * w2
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
        M[0, 0] += alpha + beta * sx * sx
        M[0, 1] += beta * sx * sy
        M[0, 2] += beta * sx * sz
        M[1, 1] += alpha + beta * sy * sy
        M[1, 2] += beta * sy * sz
        M[2, 2] += alpha + beta * sz * sz
        # -alpha [P]x, [P]x = [[0,-Pz,Py],[Pz,0,-Px],[-Py,Px,0]]
        M[0, 3] += beta * sx * jx
        M[0, 4] += alpha * Pz + beta * sx * jy
        M[0, 5] += -alpha * Py + beta * sx * jz
        M[1, 3] += -alpha * Pz + beta * sy * jx
        M[1, 4] += beta * sy * jy
        M[1, 5] += alpha * Px + beta * sy * jz
        M[2, 3] += alpha * Py + beta * sz * jx
        M[2, 4] += -alpha * Px + beta * sz * jy
        M[2, 5] += beta * sz * jz
        # alpha (|P|^2 E - P P^T)
        M[3, 3] += alpha * (PP - Px * Px) + beta * jx * jx
        M[3, 4] += -alpha * Px * Py + beta * jx * jy
        M[3, 5] += -alpha * Px * Pz + beta * jx * jz
        M[4, 4] += alpha * (PP - Py * Py) + beta * jy * jy
        M[4, 5] += -alpha * Py * Pz + beta * jy * jz
        M[5, 5] += alpha * (PP - Pz * Pz) + beta * jz * jz
        # velocity-dependent and gravity part of the leg moment about B_i (a_i = 0):
        # M0 = kg s x gvec + 2 ldot w_i (I1 + I2 + m1 c1^2 - m2 c2 (l - c2)) / l
        #      - cu w_i - cs (w_i - w),   gvec = (0, 0, -g)
        kg = m1c1 + m2 * lc2
        kc = 2.0 * ldi * (i12 - m2 * c2 * lc2) * il
        rx = wx - w[0]
        ry = wy - w[1]
        rz = wz - w[2]
        M0x = -kg * g * sy + kc * wx - cu * wx - cs * rx
        M0y = kg * g * sx + kc * wy - cu * wy - cs * ry
        M0z = kc * wz - cu * wz - cs * rz
        # Q = -F_n0 + s (cp ldot - m2 gvec.s + m2 c2 |w_i|^2) + K_i c,  F_n0 = (M0 x s) / l
        ax_ = cp * ldi + m2 * g * sz + m2 * c2 * w2 + beta * sc
        Qx = (sy * M0z - sz * M0y) * il + sx * ax_ + alpha * cx
        Qy = (sz * M0x - sx * M0z) * il + sy * ax_ + alpha * cy
        Qz = (sx * M0y - sy * M0x) * il + sz * ax_ + alpha * cz
        eta[0] += Qx
        eta[1] += Qy
        eta[2] += Qz
        eta[3] += Py * Qz - Pz * Qy - cs * rx
        eta[4] += Pz * Qx - Px * Qz - cs * ry
        eta[5] += Px * Qy - Py * Qx - cs * rz
    for r in range(6):
        for c in range(r + 1, 6):
            M[c, r] = M[r, c]


@njit(cache=True, inline="always")
def fk_newton(pk, q, pos, R, P, S, L, J, LU, piv, r, dx, Rtmp, tol, max_iter):  # type: ignore[no-untyped-def]
    """Newton-Raphson forward kinematics in place on (``pos``, ``R``).

    Iterates ``J^T dx = q - l(x)``, ``p += dx[:3]``, ``R = exp([dx[3:]]x) R``
    (MODEL.md: ``qdot = J^T [v; w]`` with ``w`` in the base frame), halving a
    step that does not reduce the residual.  On return ``P, S, L, J`` hold the
    legs and Jacobian at the returned pose and ``LU, piv`` its factorisation.

    Returns
    -------
    (status, iterations, residual)
        ``OK``, ``NOT_CONVERGED`` or ``SINGULAR``; the number of Newton steps
        taken; the final max-norm leg-length residual [m].
    """
    legs(pk, pos, R, P, S, L)
    res = 0.0
    for k in range(6):
        r[k] = q[k] - L[k]
        res = max(res, abs(r[k]))
    it = 0
    while True:
        jac(P, S, J)
        ok = lu_factor6(J, LU, piv)
        if res <= tol:
            return (OK if ok else SINGULAR), it, res
        if not ok:
            return SINGULAR, it, res
        if it >= max_iter:
            return NOT_CONVERGED, it, res
        lu_solve6_t(LU, piv, r, dx)
        p0, p1, p2 = pos[0], pos[1], pos[2]
        for c in range(3):
            for d in range(3):
                Rtmp[c, d] = R[c, d]
        new = res
        for _ in range(30):
            pos[0] = p0 + dx[0]
            pos[1] = p1 + dx[1]
            pos[2] = p2 + dx[2]
            rotate_left(Rtmp, dx[3:], R)
            legs(pk, pos, R, P, S, L)
            new = 0.0
            finite = True
            for k in range(6):
                rk = q[k] - L[k]
                if not rk == rk:
                    finite = False
                new = max(new, abs(rk))
            if finite and (new < res or new <= tol):
                break
            for k in range(6):
                dx[k] *= 0.5
        for k in range(6):
            r[k] = q[k] - L[k]
        res = new
        it += 1


def _leg_lengths_batch(pk, pos, R, out):  # type: ignore[no-untyped-def]
    n = pos.shape[0]
    pks = 1 if pk.shape[0] > 1 else 0
    for i in prange(n):
        P = np.empty((6, 3))
        S = np.empty((6, 3))
        legs(pk[i * pks], pos[i], R[i], P, S, out[i])


def _jacobian_batch(pk, pos, R, out):  # type: ignore[no-untyped-def]
    n = pos.shape[0]
    pks = 1 if pk.shape[0] > 1 else 0
    for i in prange(n):
        P = np.empty((6, 3))
        S = np.empty((6, 3))
        L = np.empty(6)
        legs(pk[i * pks], pos[i], R[i], P, S, L)
        jac(P, S, out[i])


def _leg_motion_batch(pk, pos, R, v, w, a, dw, with_acc, ld, wl, ldd, dwl):  # type: ignore[no-untyped-def]
    n = pos.shape[0]
    pks = 1 if pk.shape[0] > 1 else 0
    for i in prange(n):
        P = np.empty((6, 3))
        S = np.empty((6, 3))
        L = np.empty(6)
        legs(pk[i * pks], pos[i], R[i], P, S, L)
        if with_acc:
            leg_accel_one(P, S, L, v[i], w[i], a[i], dw[i], ld[i], wl[i], ldd[i], dwl[i])
        else:
            leg_rates_one(P, S, L, v[i], w[i], ld[i], wl[i])


def _model_terms_batch(pk, pos, R, v, w, Mout, eta, u, Jout):  # type: ignore[no-untyped-def]
    n = pos.shape[0]
    pks = 1 if pk.shape[0] > 1 else 0
    for i in prange(n):
        P = np.empty((6, 3))
        S = np.empty((6, 3))
        L = np.empty(6)
        ld = np.empty(6)
        pki = pk[i * pks]
        legs(pki, pos[i], R[i], P, S, L)
        model_terms(pki, R[i], v[i], w[i], P, S, L, Mout[i], eta[i], u[i], ld)
        jac(P, S, Jout[i])


def _inverse_dynamics_batch(pk, pos, R, v, w, acc, f, status):  # type: ignore[no-untyped-def]
    n = pos.shape[0]
    pks = 1 if pk.shape[0] > 1 else 0
    nchunk = min(n, 8 * 8)
    for c in prange(nchunk):
        P = np.empty((6, 3))
        S = np.empty((6, 3))
        L = np.empty(6)
        ld = np.empty(6)
        M = np.empty((6, 6))
        J = np.empty((6, 6))
        LU = np.empty((6, 6))
        piv = np.empty(6, dtype=np.int64)
        eta = np.empty(6)
        u = np.empty(6)
        rhs = np.empty(6)
        for i in range(c * n // nchunk, (c + 1) * n // nchunk):
            pki = pk[i * pks]
            legs(pki, pos[i], R[i], P, S, L)
            model_terms(pki, R[i], v[i], w[i], P, S, L, M, eta, u, ld)
            jac(P, S, J)
            for r in range(6):
                acc_r = eta[r]
                for k in range(6):
                    acc_r += M[r, k] * acc[i, k]
                rhs[r] = acc_r
            ok = lu_factor6(J, LU, piv)
            lu_solve6(LU, piv, rhs, f[i])
            status[i] = OK if ok else SINGULAR


def _forward_dynamics_batch(pk, pos, R, v, w, f, acc, status):  # type: ignore[no-untyped-def]
    n = pos.shape[0]
    pks = 1 if pk.shape[0] > 1 else 0
    nchunk = min(n, 8 * 8)
    for c in prange(nchunk):
        P = np.empty((6, 3))
        S = np.empty((6, 3))
        L = np.empty(6)
        ld = np.empty(6)
        M = np.empty((6, 6))
        C = np.empty((6, 6))
        eta = np.empty(6)
        u = np.empty(6)
        rhs = np.empty(6)
        for i in range(c * n // nchunk, (c + 1) * n // nchunk):
            pki = pk[i * pks]
            legs(pki, pos[i], R[i], P, S, L)
            model_terms(pki, R[i], v[i], w[i], P, S, L, M, eta, u, ld)
            fi = f[i]
            for r in range(3):
                acc_r = -eta[r]
                acc_t = -eta[r + 3]
                for k in range(6):
                    acc_r += S[k, r] * fi[k]
                rhs[r] = acc_r
                rhs[r + 3] = acc_t
            for k in range(6):  # torque rows: sum_k (P_k x s_k) f_k
                Px, Py, Pz = P[k, 0], P[k, 1], P[k, 2]
                sx, sy, sz = S[k, 0], S[k, 1], S[k, 2]
                rhs[3] += (Py * sz - Pz * sy) * fi[k]
                rhs[4] += (Pz * sx - Px * sz) * fi[k]
                rhs[5] += (Px * sy - Py * sx) * fi[k]
            ok = chol_solve6(M, C, rhs, acc[i])
            status[i] = OK if ok else SINGULAR


def _fk_batch(pk, q, pos, R, tol, max_iter, status, iters, resid):  # type: ignore[no-untyped-def]
    n = q.shape[0]
    pks = 1 if pk.shape[0] > 1 else 0
    for i in prange(n):
        P = np.empty((6, 3))
        S = np.empty((6, 3))
        L = np.empty(6)
        J = np.empty((6, 6))
        LU = np.empty((6, 6))
        piv = np.empty(6, dtype=np.int64)
        r = np.empty(6)
        dx = np.empty(6)
        Rtmp = np.empty((3, 3))
        st, it, res = fk_newton(pk[i * pks], q[i], pos[i], R[i], P, S, L, J, LU, piv, r, dx,
                                Rtmp, tol, max_iter)
        status[i] = st
        iters[i] = it
        resid[i] = res


leg_lengths_batch = make_parallel_pair(_leg_lengths_batch)
jacobian_batch = make_parallel_pair(_jacobian_batch)
leg_motion_batch = make_parallel_pair(_leg_motion_batch)
model_terms_batch = make_parallel_pair(_model_terms_batch)
inverse_dynamics_batch = make_parallel_pair(_inverse_dynamics_batch)
forward_dynamics_batch = make_parallel_pair(_forward_dynamics_batch)
fk_batch = make_parallel_pair(_fk_batch)

#: Batches at least this large run the parallel driver.
PARALLEL_MIN = 64


def pick(pair, n):  # type: ignore[no-untyped-def]
    """The serial or the parallel compiled driver of a pair, by batch size."""
    return pair[1] if n >= PARALLEL_MIN else pair[0]
