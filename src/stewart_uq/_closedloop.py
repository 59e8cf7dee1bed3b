"""Compiled closed loop: PID computed-torque controller on the nominal model
driving the (possibly perturbed) plant, integrated by classical RK4.

State of one sample, ``y`` (19,): platform position (3), unit quaternion of
``R`` (4, scalar first), velocity (3), angular velocity in {B} (3), and the
PID integral of the joint error (6).  The quaternion obeys
``dq/dt = 1/2 (0, w) * q`` (``w`` in {B}); integrating it with RK4 and
normalising after each step keeps fourth order (the normalisation is a
projection onto the manifold, an O(h^5) change per step).

The controller (MODEL.md "Controller"):
    w_c = qddot_d + KP (q_d - q) + KD (qdot_d - qdot) + KI z,   z' = q_d - q
    f_c = J_hat^-1 [M_hat J_hat^-T (w_c - u_hat) + eta_hat]  (= A_hat w_c + h_hat)
with the hatted terms from the nominal robot at the pose it estimates by
forward kinematics of the measured leg lengths (nominal geometry,
Newton-Raphson warm-started from its last estimate advanced by its twist),
and the twist ``J_hat^-T qdot``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from . import _kernels as K

# indices into the option vector ``opt``
O_KP, O_KD, O_KI, O_FF, O_TRUE_POSE, O_FK_TOL, O_FK_ITERS, O_ERR_MAX = range(8)
N_OPT = 8

# per-sample buffer of the controller's last estimate: p (3), R (9), v (3), w (3), t (1)
C_P, C_R, C_V, C_W, C_T = 0, 3, 12, 15, 18
N_CACHE = 19


@njit(cache=True)
def _stage(  # type: ignore[no-untyped-def]
    pk_plant, pk_ctrl, opt, t, y, qd, qd_dot, qd_ddot, cache, use_ctrl, f, dy, err,
    R, P, S, L, M, eta, u, ld, Ph, Sh, Lh, Jh, LU, piv, rr, dx, dphi, Rtmp, Rh, ph, vh, wh, rhs, xdd, C,
):
    """One evaluation of the closed loop at time ``t`` and state ``y``.

    If ``use_ctrl`` the controller computes the force ``f`` in place (else
    ``f`` is held, zero-order hold); then ``dy`` receives the state
    derivative and ``err`` the joint error ``q_d - q``.

    Returns
    -------
    int
        ``K.OK`` or the failure code (kinematics failure, singular plant).
    """
    K.quat_to_rot(y[3:7], R)
    pos = y[0:3]
    v = y[7:10]
    w = y[10:13]
    K.legs(pk_plant, pos, R, P, S, L)
    K.model_terms(pk_plant, R, v, w, P, S, L, M, eta, u, ld)
    for i in range(6):
        err[i] = qd[i] - L[i]

    if use_ctrl:
        if opt[O_TRUE_POSE] != 0.0:
            for k in range(3):
                ph[k] = pos[k]
                vh[k] = v[k]
                wh[k] = w[k]
                for m in range(3):
                    Rh[k, m] = R[k, m]
            K.legs(pk_ctrl, ph, Rh, Ph, Sh, Lh)
            K.jac(Ph, Sh, Jh)
            if not K.lu_factor6(Jh, LU, piv):
                return K.SINGULAR
        else:
            # warm start: last estimate advanced by its twist
            tau = t - cache[C_T]
            for k in range(3):
                ph[k] = cache[C_P + k] + tau * cache[C_V + k]
                dphi[k] = tau * cache[C_W + k]
                for m in range(3):
                    Rtmp[k, m] = cache[C_R + 3 * k + m]
            K.rotate_left(Rtmp, dphi, Rh)
            st, _, _ = K.fk_newton(pk_ctrl, L, ph, Rh, Ph, Sh, Lh, Jh, LU, piv, rr, dx, Rtmp,
                                   opt[O_FK_TOL], int(opt[O_FK_ITERS]))
            if st != K.OK:
                return K.NOT_CONVERGED if st == K.NOT_CONVERGED else K.SINGULAR
            K.lu_solve6_t(LU, piv, ld, rr)  # twist estimate J_hat^-T qdot
            for k in range(3):
                vh[k] = rr[k]
                wh[k] = rr[3 + k]
            # remember the estimate for the next warm start
            for k in range(3):
                cache[C_P + k] = ph[k]
                cache[C_V + k] = vh[k]
                cache[C_W + k] = wh[k]
                for m in range(3):
                    cache[C_R + 3 * k + m] = Rh[k, m]
            cache[C_T] = t
        # nominal model at the estimated state (Mh reuses C as storage)
        K.model_terms(pk_ctrl, Rh, vh, wh, Ph, Sh, Lh, C, rhs, xdd, dx)
        kp = opt[O_KP]
        kd = opt[O_KD]
        ki = opt[O_KI]
        ff = opt[O_FF]
        for i in range(6):
            # w_c - u_hat
            rr[i] = (ff * qd_ddot[i] + kp * err[i] + kd * (qd_dot[i] - ld[i]) + ki * y[13 + i]) - xdd[i]
        K.lu_solve6_t(LU, piv, rr, dx)  # xddot_hat = J_hat^-T (w_c - u_hat)
        for r in range(6):
            acc = rhs[r]
            for k in range(6):
                acc += C[r, k] * dx[k]
            rr[r] = acc
        K.lu_solve6(LU, piv, rr, f)  # f = J_hat^-1 (M_hat xddot_hat + eta_hat)

    # plant forward dynamics: M [a; dw] = J f - eta
    for r in range(6):
        rhs[r] = -eta[r]
    for k in range(6):
        Px, Py, Pz = P[k, 0], P[k, 1], P[k, 2]
        sx, sy, sz = S[k, 0], S[k, 1], S[k, 2]
        fk = f[k]
        rhs[0] += sx * fk
        rhs[1] += sy * fk
        rhs[2] += sz * fk
        rhs[3] += (Py * sz - Pz * sy) * fk
        rhs[4] += (Pz * sx - Px * sz) * fk
        rhs[5] += (Px * sy - Py * sx) * fk
    if not K.chol_solve6(M, C, rhs, xdd):
        return K.SINGULAR
    qw, qx, qy, qz = y[3], y[4], y[5], y[6]
    dy[0] = v[0]
    dy[1] = v[1]
    dy[2] = v[2]
    # dq/dt = 1/2 (0, w) * q
    dy[3] = 0.5 * (-w[0] * qx - w[1] * qy - w[2] * qz)
    dy[4] = 0.5 * (w[0] * qw + w[1] * qz - w[2] * qy)
    dy[5] = 0.5 * (w[1] * qw + w[2] * qx - w[0] * qz)
    dy[6] = 0.5 * (w[2] * qw + w[0] * qy - w[1] * qx)
    for k in range(6):
        dy[7 + k] = xdd[k]
        dy[13 + k] = err[k]
    return K.OK


@njit(cache=True)
def new_work():  # type: ignore[no-untyped-def]
    """Work arrays of :func:`_stage`, allocated once per sample."""
    return (np.empty((3, 3)), np.empty((6, 3)), np.empty((6, 3)), np.empty(6), np.empty((6, 6)),
            np.empty(6), np.empty(6), np.empty(6), np.empty((6, 3)), np.empty((6, 3)), np.empty(6),
            np.empty((6, 6)), np.empty((6, 6)), np.empty(6, dtype=np.int64), np.empty(6), np.empty(6),
            np.empty(3), np.empty((3, 3)), np.empty((3, 3)), np.empty(3), np.empty(3), np.empty(3),
            np.empty(6), np.empty(6), np.empty((6, 6)))


@njit(cache=True)
def _init_cache(cache, p0, R0):  # type: ignore[no-untyped-def]
    for k in range(3):
        cache[C_P + k] = p0[k]
        cache[C_V + k] = 0.0
        cache[C_W + k] = 0.0
        for m in range(3):
            cache[C_R + 3 * k + m] = R0[k, m]
    cache[C_T] = 0.0


@njit(cache=True)
def simulate_one(  # type: ignore[no-untyped-def]
    pk_plant, pk_ctrl, opt, y0, ctrl_p0, ctrl_R0, dt, n_steps, rec_every, zoh_every,
    ref_q, ref_qd, ref_qdd, out_err, out_f, out_pose, rec_pose,
):
    """RK4 integration of one sample; returns (status, index of the failing step or -1)."""
    y = y0.copy()
    yt = np.empty(19)
    k1 = np.empty(19)
    k2 = np.empty(19)
    k3 = np.empty(19)
    k4 = np.empty(19)
    f = np.zeros(6)
    err = np.empty(6)
    (R, P, S, L, M, eta, u, ld, Ph, Sh, Lh, Jh, LU, piv, rr, dx, dphi, Rtmp, Rh, ph, vh, wh, rhs, xdd,
     C) = new_work()
    cache = np.empty(N_CACHE)
    _init_cache(cache, ctrl_p0, ctrl_R0)
    h = dt
    zoh = zoh_every > 0
    # continuous control: evaluate at every stage; ZOH: at the first stage of every zoh_every steps
    for step in range(n_steps + 1):
        j = 2 * step
        t = step * h
        ctrl_now = (not zoh) or (step % zoh_every == 0)
        st = _stage(pk_plant, pk_ctrl, opt, t, y, ref_q[j], ref_qd[j], ref_qdd[j], cache, ctrl_now,
                    f, k1, err, R, P, S, L, M, eta, u, ld, Ph, Sh, Lh, Jh, LU, piv, rr, dx, dphi, Rtmp,
                    Rh, ph, vh, wh, rhs, xdd, C)
        if st != K.OK:
            return st, step
        if step % rec_every == 0:
            o = step // rec_every
            for i in range(6):
                out_err[o, i] = err[i]
                out_f[o, i] = f[i]
            if rec_pose:
                for i in range(7):
                    out_pose[o, i] = y[i]
        if step == n_steps:
            break
        emax = 0.0
        for i in range(6):
            emax = max(emax, abs(err[i]))
        if not emax <= opt[O_ERR_MAX]:
            return K.DIVERGED, step
        if zoh:
            # discrete integral: z_{k+1} = z_k + Tc e_k, held between control instants
            for i in range(6):
                k1[13 + i] = 0.0
            if ctrl_now:
                for i in range(6):
                    y[13 + i] += zoh_every * h * err[i]
        cn = not zoh
        for i in range(19):
            yt[i] = y[i] + 0.5 * h * k1[i]
        st = _stage(pk_plant, pk_ctrl, opt, t + 0.5 * h, yt, ref_q[j + 1], ref_qd[j + 1], ref_qdd[j + 1],
                    cache, cn, f, k2, err, R, P, S, L, M, eta, u, ld, Ph, Sh, Lh, Jh, LU, piv, rr, dx,
                    dphi, Rtmp, Rh, ph, vh, wh, rhs, xdd, C)
        if st != K.OK:
            return st, step
        if zoh:
            for i in range(6):
                k2[13 + i] = 0.0
        for i in range(19):
            yt[i] = y[i] + 0.5 * h * k2[i]
        st = _stage(pk_plant, pk_ctrl, opt, t + 0.5 * h, yt, ref_q[j + 1], ref_qd[j + 1], ref_qdd[j + 1],
                    cache, cn, f, k3, err, R, P, S, L, M, eta, u, ld, Ph, Sh, Lh, Jh, LU, piv, rr, dx,
                    dphi, Rtmp, Rh, ph, vh, wh, rhs, xdd, C)
        if st != K.OK:
            return st, step
        if zoh:
            for i in range(6):
                k3[13 + i] = 0.0
        for i in range(19):
            yt[i] = y[i] + h * k3[i]
        st = _stage(pk_plant, pk_ctrl, opt, t + h, yt, ref_q[j + 2], ref_qd[j + 2], ref_qdd[j + 2],
                    cache, cn, f, k4, err, R, P, S, L, M, eta, u, ld, Ph, Sh, Lh, Jh, LU, piv, rr, dx,
                    dphi, Rtmp, Rh, ph, vh, wh, rhs, xdd, C)
        if st != K.OK:
            return st, step
        if zoh:
            for i in range(6):
                k4[13 + i] = 0.0
        for i in range(19):
            y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        nq = math.sqrt(y[3] * y[3] + y[4] * y[4] + y[5] * y[5] + y[6] * y[6])
        for i in range(3, 7):
            y[i] /= nq
        finite = True
        for i in range(19):
            if not math.isfinite(y[i]):
                finite = False
        if not finite:
            return K.DIVERGED, step
    return K.OK, -1


def _simulate_batch(  # type: ignore[no-untyped-def]
    pk_plant, pk_ctrl, opt, y0, ctrl_p0, ctrl_R0, dt, n_steps, rec_every, zoh_every,
    ref_q, ref_qd, ref_qdd, out_err, out_f, out_pose, rec_pose, status, fail_step,
):
    n = y0.shape[0]
    pks = 1 if pk_plant.shape[0] > 1 else 0
    for i in prange(n):
        if status[i] != K.OK:  # failed before the start (initial forward kinematics)
            continue
        st, fs = simulate_one(pk_plant[i * pks], pk_ctrl, opt, y0[i], ctrl_p0, ctrl_R0, dt, n_steps,
                              rec_every, zoh_every, ref_q, ref_qd, ref_qdd, out_err[i], out_f[i],
                              out_pose[i], rec_pose)
        status[i] = st
        fail_step[i] = fs


simulate_batch = K.make_parallel_pair(_simulate_batch)


@njit(cache=True)
def rhs_one(  # type: ignore[no-untyped-def]
    pk_plant, pk_ctrl, opt, t, y, qd, qd_dot, qd_ddot, cache, dy, f, err
):
    """State derivative at (t, y) for an external (adaptive) integrator."""
    (R, P, S, L, M, eta, u, ld, Ph, Sh, Lh, Jh, LU, piv, rr, dx, dphi, Rtmp, Rh, ph, vh, wh, rhs, xdd,
     C) = new_work()
    return _stage(pk_plant, pk_ctrl, opt, t, y, qd, qd_dot, qd_ddot, cache, True, f, dy, err, R, P, S, L, M,
                  eta, u, ld, Ph, Sh, Lh, Jh, LU, piv, rr, dx, dphi, Rtmp, Rh, ph, vh, wh, rhs, xdd, C)


init_cache = _init_cache
