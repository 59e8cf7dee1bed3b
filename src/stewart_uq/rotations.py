"""Rotation math of the platform: fixed-axis XYZ angles, unit quaternions and rotation matrices.

The conventions are those of ``docs/conventions.md`` ("Frames, units and signs"): ``R`` maps platform vectors to
base vectors, angular velocities are in the base frame with ``dR/dt = [w]x R``, fixed-axis XYZ angles
``(a, b, g)`` (roll, pitch, yaw) mean ``R = Rz(g) Ry(b) Rx(a)`` (scipy's ``Rotation.from_euler("xyz", ...)``), and
quaternions are unit and scalar first, ``(w, x, y, z)``.  Everything here is vectorised NumPy over any leading
axes; angles are in radians.

The compiled kernels integrate the platform's orientation as a quaternion and carry the one formula they need
in the lanes form of :mod:`stewart_uq._lanes` (one sample or a SIMD block per call, on preallocated buffers):
``_kernels.quat_to_rot`` is :func:`quat_to_matrix`, operation for operation (``_kernels.rotate_left``, the
warm start of the controller's forward kinematics, is a rotation by a rotation vector and has no counterpart
here).  ``tests/test_rotations.py`` checks that the two forms agree bit for bit on random inputs, so that
neither can change alone.  The initial quaternions of a simulation come from :func:`matrix_to_quat`.

References
----------
.. [1] ``docs/conventions.md``, "Frames, units and signs".
.. [2] S. W. Shepperd, "Quaternion from rotation matrix", J. Guidance and Control 1 (3), 1978, p. 223 (the
   branch on the largest of the trace and the diagonal, used by :func:`matrix_to_quat`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "euler_xyz_from_matrix",
    "euler_xyz_kinematics",
    "matrix_to_quat",
    "quat_to_matrix",
    "relative_angle",
]

FloatArray = NDArray[np.float64]


def euler_xyz_kinematics(
    angles: ArrayLike, rates: ArrayLike | None = None, accs: ArrayLike | None = None
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Rotation, angular velocity and acceleration from fixed-axis XYZ angles.

    Parameters
    ----------
    angles : array_like, shape (..., 3)
        Angles ``(a, b, g)`` [rad] with ``R = Rz(g) Ry(b) Rx(a)`` (rotation
        about the base x axis by ``a``, then base y by ``b``, then base z by
        ``g``; scipy's ``Rotation.from_euler("xyz", ...)``).
    rates : array_like, shape (..., 3), optional
        Angle rates ``(a', b', g')`` [rad/s]; zero if omitted.
    accs : array_like, shape (..., 3), optional
        Angle accelerations ``(a'', b'', g'')`` [rad/s^2]; zero if omitted.

    Returns
    -------
    R : ndarray, shape (..., 3, 3)
        Rotation matrix mapping platform vectors to base vectors.
    w : ndarray, shape (..., 3)
        Angular velocity in the base frame [rad/s],
        ``w = g' e_z + b' u_y + a' u_x`` with ``u_y = Rz(g) e_y`` and
        ``u_x = Rz(g) Ry(b) e_x``, so that ``dR/dt = [w]x R``.
    dw : ndarray, shape (..., 3)
        Its exact time derivative in the base frame [rad/s^2],
        ``dw = g'' e_z + b'' u_y + a'' u_x + b' g' (e_z x u_y)
        + a' (g' e_z + b' u_y) x u_x``
        (from ``du_y/dt = g' e_z x u_y`` and
        ``du_x/dt = (g' e_z + b' u_y) x u_x``).
    """
    ang = np.asarray(angles, dtype=float)
    if ang.shape[-1:] != (3,):
        raise ValueError(f"angles must have shape (..., 3), got {ang.shape}")
    rat = np.zeros_like(ang) if rates is None else np.broadcast_to(np.asarray(rates, dtype=float), ang.shape)
    acc = np.zeros_like(ang) if accs is None else np.broadcast_to(np.asarray(accs, dtype=float), ang.shape)
    ca, cb, cg = np.cos(ang[..., 0]), np.cos(ang[..., 1]), np.cos(ang[..., 2])
    sa, sb, sg = np.sin(ang[..., 0]), np.sin(ang[..., 1]), np.sin(ang[..., 2])

    R = np.empty((*ang.shape[:-1], 3, 3))
    R[..., 0, 0] = cg * cb
    R[..., 0, 1] = cg * sb * sa - sg * ca
    R[..., 0, 2] = cg * sb * ca + sg * sa
    R[..., 1, 0] = sg * cb
    R[..., 1, 1] = sg * sb * sa + cg * ca
    R[..., 1, 2] = sg * sb * ca - cg * sa
    R[..., 2, 0] = -sb
    R[..., 2, 1] = cb * sa
    R[..., 2, 2] = cb * ca

    zeros = np.zeros_like(ca)
    u_z = np.stack([zeros, zeros, np.ones_like(ca)], axis=-1)
    u_y = np.stack([-sg, cg, zeros], axis=-1)
    u_x = np.stack([cg * cb, sg * cb, -sb], axis=-1)
    da, db, dg = rat[..., 0:1], rat[..., 1:2], rat[..., 2:3]
    dda, ddb, ddg = acc[..., 0:1], acc[..., 1:2], acc[..., 2:3]

    w = dg * u_z + db * u_y + da * u_x
    dw = (
        ddg * u_z
        + ddb * u_y
        + dda * u_x
        + db * dg * np.cross(u_z, u_y)
        + da * np.cross(dg * u_z + db * u_y, u_x)
    )
    return R, w, dw


def euler_xyz_from_matrix(R: ArrayLike) -> FloatArray:
    """Fixed-axis XYZ angles of rotation matrices (inverse of :func:`euler_xyz_kinematics`).

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)
        Rotation matrices.

    Returns
    -------
    ndarray, shape (..., 3)
        ``(a, b, g)`` [rad] with ``R = Rz(g) Ry(b) Rx(a)``, ``a, g`` in
        ``(-pi, pi]`` and ``b`` in ``[-pi/2, pi/2]``.  Not unwrapped; near
        ``|b| = pi/2`` (gimbal lock) ``a`` and ``g`` are ill-conditioned.
    """
    M = np.asarray(R, dtype=float)
    if M.shape[-2:] != (3, 3):
        raise ValueError(f"R must have shape (..., 3, 3), got {M.shape}")
    a = np.arctan2(M[..., 2, 1], M[..., 2, 2])
    b = np.arctan2(-M[..., 2, 0], np.hypot(M[..., 2, 1], M[..., 2, 2]))
    g = np.arctan2(M[..., 1, 0], M[..., 0, 0])
    return np.stack([a, b, g], axis=-1)


def quat_to_matrix(q: ArrayLike) -> FloatArray:
    """Rotation matrices of quaternions, normalised first.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Quaternions ``(w, x, y, z)``, scalar first, of any nonzero norm.

    Returns
    -------
    ndarray, shape (..., 3, 3)
        ``R`` of the unit quaternion ``q / |q|`` (``_kernels.quat_to_rot``, the same operations).
    """
    q = np.asarray(q, dtype=float)
    if q.shape[-1:] != (4,):
        raise ValueError(f"q must have shape (..., 4), got {q.shape}")
    q0, q1, q2, q3 = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    n = np.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    w, x, y, z = q0 / n, q1 / n, q2 / n, q3 / n
    R = np.empty((*q.shape[:-1], 3, 3))
    R[..., 0, 0] = 1.0 - 2.0 * (y * y + z * z)
    R[..., 0, 1] = 2.0 * (x * y - w * z)
    R[..., 0, 2] = 2.0 * (x * z + w * y)
    R[..., 1, 0] = 2.0 * (x * y + w * z)
    R[..., 1, 1] = 1.0 - 2.0 * (x * x + z * z)
    R[..., 1, 2] = 2.0 * (y * z - w * x)
    R[..., 2, 0] = 2.0 * (x * z - w * y)
    R[..., 2, 1] = 2.0 * (y * z + w * x)
    R[..., 2, 2] = 1.0 - 2.0 * (x * x + y * y)
    return R


def _shepperd(branch: int, r: Any, sqrt: Any) -> tuple[Any, Any, Any, Any]:
    """``(w, x, y, z)`` by one branch of Shepperd's method (0: trace, 1-3: the diagonal entry), unnormalised sign.

    ``r``: the nine entries, row by row, as numbers (with ``math.sqrt``) or arrays (with ``np.sqrt``): the same
    operations, so the same bits either way.
    """
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
    if branch == 0:
        s = 2.0 * sqrt(r00 + r11 + r22 + 1.0)
        return 0.25 * s, (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s
    if branch == 1:
        s = 2.0 * sqrt(1.0 + r00 - r11 - r22)
        return (r21 - r12) / s, 0.25 * s, (r01 + r10) / s, (r02 + r20) / s
    if branch == 2:
        s = 2.0 * sqrt(1.0 + r11 - r00 - r22)
        return (r02 - r20) / s, (r01 + r10) / s, 0.25 * s, (r12 + r21) / s
    s = 2.0 * sqrt(1.0 + r22 - r00 - r11)
    return (r10 - r01) / s, (r02 + r20) / s, (r12 + r21) / s, 0.25 * s


def matrix_to_quat(R: ArrayLike) -> FloatArray:
    """Unit quaternions of rotation matrices (Shepperd's method).

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)
        Rotation matrices.

    Returns
    -------
    ndarray, shape (..., 4)
        ``(w, x, y, z)``, scalar first, with ``w >= 0``.  The branch is chosen on the largest of the trace and
        the diagonal entries, so that the square root is of a number of at least 1.
    """
    M = np.asarray(R, dtype=float)
    if M.shape[-2:] != (3, 3):
        raise ValueError(f"R must have shape (..., 3, 3), got {M.shape}")
    if M.size == 9:
        # one matrix (a simulation's start): its own branch on plain numbers, without numpy's cost per call
        r = [float(x) for x in M.ravel()]
        tr = r[0] + r[4] + r[8]
        branch = 0 if tr > 0.0 else 1 if r[0] > r[4] and r[0] > r[8] else 2 if r[4] > r[8] else 3
        q1 = _shepperd(branch, r, math.sqrt)
        return np.array([-c for c in q1] if q1[0] < 0.0 else q1).reshape(*M.shape[:-2], 4)
    entries = [M[..., i, j] for i in range(3) for j in range(3)]
    r00, r11, r22 = entries[0], entries[4], entries[8]
    tr = r00 + r11 + r22
    m_tr = tr > 0.0
    m_x = ~m_tr & (r00 > r11) & (r00 > r22)
    m_y = ~m_tr & ~m_x & (r11 > r22)
    # every branch is evaluated and one is kept: the others may take square roots of negative numbers
    with np.errstate(invalid="ignore", divide="ignore"):
        q = np.stack(_shepperd(3, entries, np.sqrt), axis=-1)
        for branch, mask in ((2, m_y), (1, m_x), (0, m_tr)):
            q = np.where(mask[..., None], np.stack(_shepperd(branch, entries, np.sqrt), axis=-1), q)
    return np.where(q[..., 0:1] < 0.0, -q, q)


def relative_angle(q_ref: ArrayLike, q: ArrayLike) -> FloatArray:
    """Angle of the rotation from unit quaternions ``q_ref`` to ``q`` (any sign of either).

    Parameters
    ----------
    q_ref : array_like, shape (..., 4)
        Unit quaternions ``(w, x, y, z)`` of the reference orientations.
    q : array_like, shape (..., 4)
        Quaternions of the orientations compared, normalised here; broadcast against ``q_ref``.

    Returns
    -------
    ndarray
        ``2 atan2(|r_vec|, |r_w|)`` [rad] of ``r = conj(q_ref) q``, in ``[0, pi]``; accurate near zero (unlike
        an arccos of the scalar part).
    """
    qd = np.asarray(q_ref, dtype=float)
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    wd, vd = qd[..., 0], qd[..., 1:]
    w, v = q[..., 0], q[..., 1:]
    r_w = wd * w + np.sum(vd * v, axis=-1)
    r_v = wd[..., None] * v - w[..., None] * vd - np.cross(vd, v)
    angle: FloatArray = 2.0 * np.arctan2(np.linalg.norm(r_v, axis=-1), np.abs(r_w))
    return angle
