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

Performance layout: everything one sample needs lives in one flat float64
work buffer ``wk`` (``W_SIZE`` values, offsets ``W_*`` below) plus a pivot
array, allocated once per sample.  A stage passes the kernels of
:mod:`stewart_uq._kernels` that buffer and offsets into it, so it creates no
array views and each call moves only a couple of arrays.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from . import _kernels as K

# indices into the option vector ``opt``
O_KP, O_KD, O_KI, O_FF, O_TRUE_POSE, O_FK_TOL, O_FK_ITERS, O_ERR_MAX = range(8)
N_OPT = 8

# controller memory (warm start of its forward kinematics), relative to W_CACHE:
# last estimate p (3), R (9), v (3), w (3) and its time t (1)
C_P, C_R, C_V, C_W, C_T = 0, 3, 12, 15, 18
N_CACHE = 19

# ----------------------------------------------------------------------------- work buffer layout
# RK4: state y, stage state y_t and the four stage derivatives k_1..k_4 (19 each)
W_Y = 0
W_YT = W_Y + 19
W_K = W_YT + 19  # k_s at W_K + 19 (s - 1)
# plant at the stage state
W_R = W_K + 4 * 19  # rotation matrix (9)
W_LEG = W_R + 9  # leg block (K.LEG_SIZE): P_i, s_i, l_i (l_i = the measured leg lengths q)
W_M = W_LEG + K.LEG_SIZE  # mass matrix (36)
W_CH = W_M + 36  # its Cholesky factor (36)
W_ETA = W_CH + 36  # bias eta (6)
W_U = W_ETA + 6  # u (6, not used)
W_LD = W_U + 6  # leg rates (6, the measured qdot)
W_RHS = W_LD + 6  # J f - eta (6)
W_ACC = W_RHS + 6  # [a; dw] (6)
# controller
W_PH = W_ACC + 6  # estimated pose: p (3) then R (9)
W_TWH = W_PH + 12  # estimated twist: v (3) then w (3)
W_FK = W_TWH + 6  # forward-kinematics work area (K.FK_SIZE): leg block and LU of J_hat at the estimate
W_MH = W_FK + K.FK_SIZE  # nominal mass matrix M_hat (36)
W_ETAH = W_MH + 36  # eta_hat (6)
W_UH = W_ETAH + 6  # u_hat (6)
W_LDH = W_UH + 6  # leg rates of the estimate (6, not used)
W_DPHI = W_LDH + 6  # rotation of the warm start (3)
W_WC = W_DPHI + 3  # w_c - u_hat, then M_hat xddot_hat + eta_hat (6)
W_XH = W_WC + 6  # xddot_hat = J_hat^-T (w_c - u_hat) (6)
W_CACHE = W_XH + 6  # controller memory (N_CACHE, layout C_*)
# outputs of a stage
W_F = W_CACHE + N_CACHE  # actuator forces f (6), held between control instants
W_ERR = W_F + 6  # joint error q_d - q (6)
W_SIZE = W_ERR + 6


@njit(**K.JIT)
def _stage(pkp, pkc, opt, t, oy, ody, ref_q, ref_qd, ref_qdd, j, use_ctrl, wk, piv):  # type: ignore[no-untyped-def]
    """One evaluation of the closed loop at time ``t`` and the state ``wk[oy:oy + 19]``.

    ``pkp``, ``pkc``: packed plant and nominal robot (one row each);
    ``ref_*[j]``: desired leg lengths, rates and accelerations at ``t``.
    If ``use_ctrl`` the controller computes the force ``wk[W_F:]`` (else it
    is held, zero-order hold); then ``wk[ody:ody + 19]`` receives the state
    derivative and ``wk[W_ERR:]`` the joint error ``q_d - q``.

    Returns
    -------
    int
        ``K.OK`` or the failure code (kinematics failure, singular plant).
    """
    K.quat_to_rot(wk, oy + 3, wk, W_R)
    K.legs(pkp, 0, wk, oy, W_R, W_LEG)
    K.model_terms(pkp, 0, wk, W_R, oy + 7, oy + 10, W_LEG, W_M, W_ETA, W_U, W_LD)
    for i in range(6):
        wk[W_ERR + i] = ref_q[j, i] - wk[W_LEG + K.LEG_L + i]

    if use_ctrl:
        if opt[O_TRUE_POSE] != 0.0:
            for k in range(3):
                wk[W_PH + k] = wk[oy + k]
                wk[W_TWH + k] = wk[oy + 7 + k]
                wk[W_TWH + 3 + k] = wk[oy + 10 + k]
            for k in range(9):
                wk[W_PH + 3 + k] = wk[W_R + k]
            K.legs(pkc, 0, wk, W_PH, W_PH + 3, W_FK + K.FK_LEG)
            K.jac(wk, W_FK + K.FK_LEG, wk, W_FK + K.FK_LU)
            if not K.lu_factor6(wk, W_FK + K.FK_LU, piv):
                return K.SINGULAR
        else:
            # warm start: last estimate advanced by its twist
            tau = t - wk[W_CACHE + C_T]
            for k in range(3):
                wk[W_PH + k] = wk[W_CACHE + C_P + k] + tau * wk[W_CACHE + C_V + k]
                wk[W_DPHI + k] = tau * wk[W_CACHE + C_W + k]
            K.rotate_left(wk, W_CACHE + C_R, wk, W_DPHI, wk, W_PH + 3)
            st, _, _ = K.fk_newton(pkc, 0, wk, W_LEG + K.LEG_L, W_PH, W_PH + 3, W_FK, piv,
                                   opt[O_FK_TOL], int(opt[O_FK_ITERS]))
            if st != K.OK:
                return K.NOT_CONVERGED if st == K.NOT_CONVERGED else K.SINGULAR
            # twist estimate J_hat^-T qdot
            K.lu_solve6_t(wk, W_FK + K.FK_LU, piv, W_LD, W_TWH)
            # remember the estimate for the next warm start
            for k in range(3):
                wk[W_CACHE + C_P + k] = wk[W_PH + k]
                wk[W_CACHE + C_V + k] = wk[W_TWH + k]
                wk[W_CACHE + C_W + k] = wk[W_TWH + 3 + k]
            for k in range(9):
                wk[W_CACHE + C_R + k] = wk[W_PH + 3 + k]
            wk[W_CACHE + C_T] = t
        # nominal model at the estimated state
        K.model_terms(pkc, 0, wk, W_PH + 3, W_TWH, W_TWH + 3, W_FK + K.FK_LEG, W_MH, W_ETAH, W_UH, W_LDH)
        kp = opt[O_KP]
        kd = opt[O_KD]
        ki = opt[O_KI]
        ff = opt[O_FF]
        for i in range(6):
            # w_c - u_hat
            wk[W_WC + i] = (ff * ref_qdd[j, i] + kp * wk[W_ERR + i] + kd * (ref_qd[j, i] - wk[W_LD + i])
                            + ki * wk[oy + 13 + i]) - wk[W_UH + i]
        K.lu_solve6_t(wk, W_FK + K.FK_LU, piv, W_WC, W_XH)  # xddot_hat = J_hat^-T (w_c - u_hat)
        for r in range(6):
            acc = wk[W_ETAH + r]
            for k in range(6):
                acc += wk[W_MH + 6 * r + k] * wk[W_XH + k]
            wk[W_WC + r] = acc
        K.lu_solve6(wk, W_FK + K.FK_LU, piv, W_WC, W_F)  # f = J_hat^-1 (M_hat xddot_hat + eta_hat)

    # plant forward dynamics: M [a; dw] = J f - eta
    K.fd_rhs(wk, W_LEG, W_F, W_ETA, W_RHS)
    if not K.chol_solve6(wk, W_M, W_CH, W_RHS, W_ACC):
        return K.SINGULAR
    qw, qx, qy, qz = wk[oy + 3], wk[oy + 4], wk[oy + 5], wk[oy + 6]
    w0, w1, w2 = wk[oy + 10], wk[oy + 11], wk[oy + 12]
    wk[ody] = wk[oy + 7]
    wk[ody + 1] = wk[oy + 8]
    wk[ody + 2] = wk[oy + 9]
    # dq/dt = 1/2 (0, w) * q
    wk[ody + 3] = 0.5 * (-w0 * qx - w1 * qy - w2 * qz)
    wk[ody + 4] = 0.5 * (w0 * qw + w1 * qz - w2 * qy)
    wk[ody + 5] = 0.5 * (w1 * qw + w2 * qx - w0 * qz)
    wk[ody + 6] = 0.5 * (w2 * qw + w0 * qy - w1 * qx)
    for k in range(6):
        wk[ody + 7 + k] = wk[W_ACC + k]
        wk[ody + 13 + k] = wk[W_ERR + k]
    return K.OK


@njit(**K.JIT)
def new_work():  # type: ignore[no-untyped-def]
    """Work buffer of :func:`_stage` and its pivot array, allocated once per sample."""
    wk = np.zeros(W_SIZE)
    piv = np.zeros(6, dtype=np.int64)
    return wk, piv


@njit(**K.JIT)
def init_cache(wk, p0, R0):  # type: ignore[no-untyped-def]
    """Start the controller's memory at the pose (``p0``, ``R0``) at rest, ``t = 0``."""
    for k in range(3):
        wk[W_CACHE + C_P + k] = p0[k]
        wk[W_CACHE + C_V + k] = 0.0
        wk[W_CACHE + C_W + k] = 0.0
        for m in range(3):
            wk[W_CACHE + C_R + 3 * k + m] = R0[k, m]
    wk[W_CACHE + C_T] = 0.0


@njit(**K.JIT)
def simulate_one(  # type: ignore[no-untyped-def]
    pk_plant, pk_ctrl, opt, y0, ctrl_p0, ctrl_R0, dt, n_steps, rec_every, zoh_every,
    ref_q, ref_qd, ref_qdd, out_err, out_f, out_pose, rec_pose,
):
    """RK4 integration of one sample; returns (status, index of the failing step or -1).

    ``ref_*`` are on the half-step grid: row ``2 step + {0, 1, 2}`` is the
    time ``t``, ``t + h/2``, ``t + h`` of a step.
    """
    wk, piv = new_work()
    for i in range(19):
        wk[W_Y + i] = y0[i]
    init_cache(wk, ctrl_p0, ctrl_R0)
    h = dt
    zoh = zoh_every > 0
    # continuous control: evaluate at every stage; ZOH: at the first stage of every zoh_every steps
    for step in range(n_steps + 1):
        j = 2 * step
        t = step * h
        ctrl_now = (not zoh) or (step % zoh_every == 0)
        for s in range(4):
            # stage s + 1 of RK4 at (ts, yt = y + c k_s)
            if s == 0:
                oy = W_Y
                ts = t
                js = j
                cn = ctrl_now
            else:
                c = 0.5 * h if s < 3 else h
                okp = W_K + 19 * (s - 1)
                for i in range(19):
                    wk[W_YT + i] = wk[W_Y + i] + c * wk[okp + i]
                oy = W_YT
                ts = t + 0.5 * h if s < 3 else t + h
                js = j + 1 if s < 3 else j + 2
                cn = not zoh
            ok_s = W_K + 19 * s
            st = _stage(pk_plant, pk_ctrl, opt, ts, oy, ok_s, ref_q, ref_qd, ref_qdd, js, cn, wk, piv)
            if st != K.OK:
                return st, step
            if s == 0:
                if step % rec_every == 0:
                    o = step // rec_every
                    for i in range(6):
                        out_err[o, i] = wk[W_ERR + i]
                        out_f[o, i] = wk[W_F + i]
                    if rec_pose:
                        for i in range(7):
                            out_pose[o, i] = wk[W_Y + i]
                if step == n_steps:
                    return K.OK, -1
                emax = 0.0
                for i in range(6):
                    ei = abs(wk[W_ERR + i])
                    if not ei <= emax:  # NaN-safe: a NaN error makes emax NaN, which fails the test below
                        emax = ei
                if not emax <= opt[O_ERR_MAX]:
                    return K.DIVERGED, step
                if zoh:
                    # discrete integral: z_{k+1} = z_k + Tc e_k, held between control instants
                    for i in range(6):
                        wk[W_K + 13 + i] = 0.0
                    if ctrl_now:
                        for i in range(6):
                            wk[W_Y + 13 + i] += zoh_every * h * wk[W_ERR + i]
            elif zoh:
                for i in range(6):
                    wk[ok_s + 13 + i] = 0.0
        k1 = W_K
        k2 = W_K + 19
        k3 = W_K + 38
        k4 = W_K + 57
        for i in range(19):
            wk[W_Y + i] += h / 6.0 * (wk[k1 + i] + 2.0 * wk[k2 + i] + 2.0 * wk[k3 + i] + wk[k4 + i])
        nq = math.sqrt(wk[W_Y + 3] * wk[W_Y + 3] + wk[W_Y + 4] * wk[W_Y + 4] + wk[W_Y + 5] * wk[W_Y + 5]
                       + wk[W_Y + 6] * wk[W_Y + 6])
        for i in range(3, 7):
            wk[W_Y + i] /= nq
        finite = True
        for i in range(19):
            if not math.isfinite(wk[W_Y + i]):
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
    # samples are handed out one at a time to the workers (dynamic load balancing)
    counter = np.zeros(1, dtype=np.int64)
    for _ in prange(K.n_workers(n)):
        i = K.fetch_add(counter)
        while i < n:
            if status[i] == K.OK:  # else failed before the start (initial forward kinematics)
                st, fs = simulate_one(pk_plant[i * pks], pk_ctrl, opt, y0[i], ctrl_p0, ctrl_R0, dt, n_steps,
                                      rec_every, zoh_every, ref_q, ref_qd, ref_qdd, out_err[i], out_f[i],
                                      out_pose[i], rec_pose)
                status[i] = st
                fail_step[i] = fs
            i = K.fetch_add(counter)


#: One sample is ~5-10 ms of work: two samples already pay for the threads.
simulate_batch = K.make_parallel_pair(_simulate_batch, 2)


@njit(**K.JIT)
def rhs_one(pk_plant, pk_ctrl, opt, t, y, qd, qd_dot, qd_ddot, wk, piv, dy, f, err):  # type: ignore[no-untyped-def]
    """State derivative at (t, y) for an external (adaptive) integrator.

    ``qd, qd_dot, qd_ddot`` (1, 6): the reference at ``t``; ``wk, piv`` from
    :func:`new_work`, kept across calls (they hold the controller's memory,
    start it with :func:`init_cache`).
    """
    for i in range(19):
        wk[W_Y + i] = y[i]
    st = _stage(pk_plant, pk_ctrl, opt, t, W_Y, W_K, qd, qd_dot, qd_ddot, 0, True, wk, piv)
    for i in range(19):
        dy[i] = wk[W_K + i]
    for i in range(6):
        f[i] = wk[W_F + i]
        err[i] = wk[W_ERR + i]
    return st
