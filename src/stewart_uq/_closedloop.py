"""Compiled closed loop: PID computed-torque controller on the nominal model
driving the (possibly perturbed) plant, integrated by classical RK4.

State of one sample, ``y`` (19,): platform position (3), unit quaternion of
``R`` (4, scalar first), velocity (3), angular velocity in {B} (3), and the
PID integral of the joint error (6).  The quaternion obeys
``dq/dt = 1/2 (0, w) * q`` (``w`` in {B}); integrating it with RK4 and
normalising after each step keeps fourth order (the normalisation is a
projection onto the manifold, an O(h^5) change per step).

The controller (docs/conventions.md "Controller"):
    w_c = qddot_d + KP (q_d - q_m) + KD (qdot_d - qdot) + KI z,   z' = q_d - q_m
with the measured leg lengths ``q_m = q + dq - dq_hat`` (the plant's encoder
zero offsets ``dq``, the model's believed offsets ``dq_hat``; both zero by
default, and then ``q_m = q`` to the bit).  The recorded joint error is the
true one, ``e = q_d - q``.
    f_c = J_hat^-1 [M_hat J_hat^-T (w_c - u_hat) + eta_hat]  (= A_hat w_c + h_hat)
with the hatted terms from the nominal robot at the pose it estimates by
forward kinematics of the measured leg lengths (nominal geometry,
Newton-Raphson warm-started from its last estimate advanced by its twist,
its first step a chord step with the LU factors of ``J_hat`` at that last
estimate), and the twist ``J_hat^-T qdot``.

Performance layout: everything one sample needs lives in one flat float64
work buffer ``wk`` (``W_SIZE`` slots, offsets ``W_*`` below), allocated once
per sample; a stage passes the kernels of :mod:`stewart_uq._kernels` that
buffer and offsets into it, so it creates no array views and each call moves
only a couple of arrays.  Batches are integrated ``LANES`` samples at a time
in SIMD registers (:mod:`stewart_uq._lanes`): the same code with a
``(W_SIZE, LANES)`` buffer, one column per sample, each sample's arithmetic
bit-identical to integrating it alone.  The lanes of a block run in step;
a sample that fails stops being recorded and updated in the bookkeeping
(its lane keeps computing, harmlessly, until the block ends).  One sample
alone has no lanes to fill but two models to evaluate at every controlled
stage: the plant's at its state and the controller's at its estimate.  Both
keep their terms in blocks of one layout (``MB_*``), so one call of
``K.model_terms`` on a pair view (:func:`stewart_uq._lanes.pair`) evaluates
the two in the two lanes of one SSE register, each with the bits of its own
call (about a tenth of one plant's time; a block evaluates them one after
the other, each over its ``LANES`` samples).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numba.core import types as nbtypes
from numba.extending import overload

from . import _drivers as D
from . import _kernels as K
from . import _linalg as LA
from ._lanes import JIT, LANES, any_, buffer, lane, ld, like, mand, mnot, pair, put, select, st, width, zeros
from ._packing import PK_DQ, PK_SPIN

# indices into the option vector ``opt``
O_KP, O_KD, O_KI, O_FF, O_TRUE_POSE, O_FK_TOL, O_FK_ITERS, O_ERR_MAX = range(8)
N_OPT = 8

# controller memory (warm start of its forward kinematics), relative to W_CACHE:
# last estimate p (3), R (9), v (3), w (3), its time t (1), and 1.0 where the LU factors of J_hat in the forward
# kinematics' work area are those of a regular Jacobian at the last estimate (its chord start), else 0.0
C_P, C_R, C_V, C_W, C_T, C_LU = 0, 3, 12, 15, 18, 19
N_CACHE = 20

# ----------------------------------------------------------------------------- work buffer layout
# RK4: state y, stage state y_t, the derivative k_s of the stage and the running sum k_1 + 2 k_2 + 2 k_3 + k_4
# (19 each; the sum in that order, so the same bits as adding the four at the end)
W_Y = 0
W_YT = W_Y + 19
W_K = W_YT + 19
W_KS = W_K + 19
# Model blocks: the plant at the stage state and the controller's model at its estimate have the same layout
# (offsets MB_*), so that for one sample one call of K.model_terms evaluates both, as the two lanes of a pair view
MB_M = 0  # mass matrix (36); the plant's is then overwritten by its L D L^T factors
MB_ETA = MB_M + 36  # bias eta (6)
MB_U = MB_ETA + 6  # u (6, not used)
MB_LD = MB_U + 6  # leg rates (6)
MB_P = MB_LD + 6  # position p (3)
MB_R = MB_P + 3  # rotation matrix R (9)
MB_V = MB_R + 9  # velocity v (3)
MB_W = MB_V + 3  # angular velocity w (3)
MB_LEG = MB_W + 3  # leg block (K.LEG_SIZE); the controller's is the first part of its forward-kinematics work area
assert K.FK_LEG == 0
# plant at the stage state
W_PM = W_KS + 19  # its model block (v and w copied from the stage state; p too for one sample, see _stage)
W_R = W_PM + MB_R
W_PV = W_PM + MB_V
W_PW = W_PM + MB_W
W_LEG = W_PM + MB_LEG  # leg block: P_i, s_i, l_i, 1 / l_i (l_i = the measured leg lengths q)
W_M = W_PM + MB_M
W_ETA = W_PM + MB_ETA
W_U = W_PM + MB_U
W_LD = W_PM + MB_LD  # leg rates: the measured qdot
W_RHS = W_LEG + K.LEG_SIZE  # J f - eta (6)
W_ACC = W_RHS + 6  # [a; dw] (6)
# controller
W_CM = W_ACC + 6  # its model block
W_PH = W_CM + MB_P  # estimated pose: p (3) then R (9)
W_TWH = W_CM + MB_V  # estimated twist: v (3) then w (3)
W_FK = W_CM + MB_LEG  # forward-kinematics work area (K.FK_SIZE): leg block and LU of J_hat at the estimate
W_MH = W_CM + MB_M  # nominal mass matrix M_hat (36)
W_ETAH = W_CM + MB_ETA  # eta_hat (6)
W_UH = W_CM + MB_U  # u_hat (6)
W_LDH = W_CM + MB_LD  # leg rates of the estimate (6, not used)
W_DPHI = W_FK + K.FK_SIZE  # rotation of the warm start (3)
W_WC = W_DPHI + 3  # w_c - u_hat, then M_hat xddot_hat + eta_hat (6)
W_XH = W_WC + 6  # xddot_hat = J_hat^-T (w_c - u_hat) (6)
W_CACHE = W_XH + 6  # controller memory (N_CACHE, layout C_*)
# outputs of a stage
W_F = W_CACHE + N_CACHE  # actuator forces f (6), held between control instants
W_ERR = W_F + 6  # joint error q_d - q in the true leg lengths (6): the recorded error
W_QM = W_ERR + 6  # leg lengths the controller measures, q + dq (plant) - dq (model) (6)
W_EC = W_QM + 6  # joint error the controller sees, q_d - (q + dq - dq_hat) (6)
# bookkeeping of a block: 1.0 while the sample runs, 0.0 once it has failed (or is padding)
W_ALIVE = W_EC + 6
W_SIZE = W_ALIVE + 1


@njit(inline="always", **JIT)
def _plant_model(pkp, wk):  # type: ignore[no-untyped-def]
    """The plant's model terms at the stage state, in its model block; the mask of its regular samples."""
    return K.model_terms(pkp, 0, wk, W_R, W_PV, W_PW, W_LEG, W_M, W_ETA, W_U, W_LD)


@njit(inline="always", **JIT)
def _ctrl_model(pkc, wk):  # type: ignore[no-untyped-def]
    """The controller's model terms at its estimate, in its model block; the mask of its regular samples."""
    return K.model_terms(pkc, 0, wk, W_CM + MB_R, W_CM + MB_V, W_CM + MB_W, W_CM + MB_LEG, W_MH, W_ETAH, W_UH,
                         W_LDH)


def _pairs(pkp, pkc, wk):  # type: ignore[no-untyped-def]
    """Whether the plant's and the controller's model terms go in one call: one sample, the same model."""
    return False


@overload(_pairs)
def _ol_pairs(pkp, pkc, wk):  # type: ignore[no-untyped-def]
    if isinstance(wk, nbtypes.Array) and wk.ndim == 1:
        # the spin terms are for both lanes of a call or for neither
        return lambda pkp, pkc, wk: pkp[PK_SPIN] == pkc[PK_SPIN]
    return lambda pkp, pkc, wk: False


def _model_pair(pkp, pkc, wk):  # type: ignore[no-untyped-def]
    """The plant's and the controller's model terms, in their model blocks; the masks of their regularity."""
    return True, True


@overload(_model_pair)
def _ol_model_pair(pkp, pkc, wk):  # type: ignore[no-untyped-def]
    if isinstance(wk, nbtypes.Array) and wk.ndim == 1:
        def impl_one(pkp, pkc, wk):  # type: ignore[no-untyped-def]
            ok = K.model_terms(pair(pkp, 0, pkc, 0), 0, pair(wk, W_PM, wk, W_CM), MB_R, MB_V, MB_W, MB_LEG, MB_M,
                               MB_ETA, MB_U, MB_LD)
            okf = select(ok, 1.0, 0.0)
            return lane(okf, 0) != 0.0, lane(okf, 1) != 0.0
        return impl_one

    # a block (never paired, _pairs): the two calls
    return lambda pkp, pkc, wk: (_plant_model(pkp, wk), _ctrl_model(pkc, wk))


def _leg_blocks(pkp, pkc, wk, oy, use_ctrl):  # type: ignore[no-untyped-def]
    """The plant's leg block at its pose (``oy``, ``W_R``) and, with ``use_ctrl``, the controller's at its guess.

    For one sample with ``use_ctrl`` also the plant's leg rates (``W_LD``) of its twist, which must then already
    be at ``W_PV``, ``W_PW`` (and the controller's at ``W_LDH``, not used).
    """


@overload(_leg_blocks)
def _ol_leg_blocks(pkp, pkc, wk, oy, use_ctrl):  # type: ignore[no-untyped-def]
    if isinstance(wk, nbtypes.Array) and wk.ndim == 1:
        # one sample: the two in one call (a pair view), the plant's position copied to its model block's MB_P for
        # the pair's common layout (pose at MB_P, MB_R; leg block at MB_LEG); with the leg rates of their twists
        # (MB_V, MB_W): the plant's are the measured qdot, which the twist estimate needs before the plant's model
        # terms (the controller's, of its last twist estimate, are not used)
        def impl_one(pkp, pkc, wk, oy, use_ctrl):  # type: ignore[no-untyped-def]
            if use_ctrl:
                for k in range(3):
                    st(wk, W_PM + MB_P + k, ld(wk, oy + k))
                K.legs_rates(pair(pkp, 0, pkc, 0), 0, pair(wk, W_PM, wk, W_CM), MB_P, MB_R, MB_LEG, MB_V, MB_W,
                             MB_LD)
            else:
                K.legs(pkp, 0, wk, oy, W_R, W_LEG)
        return impl_one

    def impl_block(pkp, pkc, wk, oy, use_ctrl):  # type: ignore[no-untyped-def]
        K.legs(pkp, 0, wk, oy, W_R, W_LEG)
        if use_ctrl:
            K.legs(pkc, 0, wk, W_PH, W_PH + 3, W_FK + K.FK_LEG)
    return impl_block


@njit(inline="always", **JIT)
def _ctrl_guess(opt, t, oy, wk):  # type: ignore[no-untyped-def]
    """The controller's pose before its leg block: the plant's true pose, or the warm start of its forward
    kinematics (its last estimate advanced by its twist)."""
    if opt[O_TRUE_POSE] != 0.0:
        for k in range(3):
            st(wk, W_PH + k, ld(wk, oy + k))
        for k in range(9):
            st(wk, W_PH + 3 + k, ld(wk, W_R + k))
    else:
        tau = t - ld(wk, W_CACHE + C_T)
        for k in range(3):
            st(wk, W_PH + k, ld(wk, W_CACHE + C_P + k) + tau * ld(wk, W_CACHE + C_V + k))
            st(wk, W_DPHI + k, tau * ld(wk, W_CACHE + C_W + k))
        K.rotate_left(wk, W_CACHE + C_R, W_DPHI, W_PH + 3)


@njit(**JIT)
def _stage(pkp, pkc, opt, t, oy, ody, ref_q, ref_qd, ref_qdd, j, use_ctrl, wk, alive):  # type: ignore[no-untyped-def]
    """One evaluation of the closed loop at time ``t`` and the state at ``oy``.

    ``pkp``, ``pkc``: packed plant (per sample) and nominal robot;
    ``ref_*[j]``: desired leg lengths, rates and accelerations at ``t``.
    If ``use_ctrl`` the controller computes the force ``wk[W_F:]`` (else it
    is held, zero-order hold); then the state derivative goes to ``ody`` and
    the joint error ``q_d - q`` to ``W_ERR``.  ``alive``: the samples to
    solve the controller's forward kinematics for.

    Returns
    -------
    status (per sample, float)
        ``K.F_OK`` or the first failure: kinematics failure, singular plant.
        After a failure the rest of the stage is meaningless for that sample.
    """
    K.quat_to_rot(wk, oy + 3, W_R)
    if use_ctrl:
        # the controller's guess (the true pose, or the warm start of its forward kinematics), so that one sample
        # computes the plant's leg block and the controller's in one call
        _ctrl_guess(opt, t, oy, wk)
    for k in range(3):
        st(wk, W_PV + k, ld(wk, oy + 7 + k))
        st(wk, W_PW + k, ld(wk, oy + 10 + k))
    _leg_blocks(pkp, pkc, wk, oy, use_ctrl)
    # one sample: the plant's model terms wait for the controller's, to be evaluated with them in one call; the
    # twist estimate needs the plant's leg rates before: _leg_blocks computed them, the operations of
    # model_terms so the same bits
    paired = use_ctrl and _pairs(pkp, pkc, wk)
    if paired:
        # placeholders: both are set by the paired model call below (paired implies use_ctrl)
        plant_ok = like(wk, 0.0) == 0.0
        mass_ok = plant_ok
    else:
        # a universal joint at its singularity (leg_spin = "universal") makes the plant singular
        plant_ok = _plant_model(pkp, wk)
        # the L D L^T factors of the plant's mass matrix (over it) as soon as it is known: they do not depend on
        # the controller, so that one sample's processor factorises while the controller's solves wait
        mass_ok = LA.ldl_factor6(wk, W_M, W_M)
    for i in range(6):
        li = ld(wk, W_LEG + K.LEG_L + i)
        st(wk, W_ERR + i, ref_q[j, i] - li)
        # the encoder of leg i reads q_i + dq_i; the controller subtracts the offset its model believes in
        st(wk, W_QM + i, li + ld(pkp, PK_DQ + i) - ld(pkc, PK_DQ + i))
        st(wk, W_EC + i, ref_q[j, i] - ld(wk, W_QM + i))
    # status of the controller (K.F_OK or its first failure), then of the whole stage
    status = like(wk, K.F_OK)

    if use_ctrl:
        if opt[O_TRUE_POSE] != 0.0:
            for k in range(3):
                st(wk, W_TWH + k, ld(wk, oy + 7 + k))
                st(wk, W_TWH + 3 + k, ld(wk, oy + 10 + k))
            ok = K.factor_jacobian(wk, W_FK)
            status = select(mnot(ok), K.F_SINGULAR, status)
        else:
            fks, _, _ = K.fk_newton(pkc, 0, wk, W_QM, W_PH, W_PH + 3, W_FK, opt[O_FK_TOL],
                                    int(opt[O_FK_ITERS]), alive, ld(wk, W_CACHE + C_LU) != 0.0, True)
            status = select(fks != K.F_OK, select(fks == K.F_NOT_CONVERGED, K.F_NOT_CONVERGED, K.F_SINGULAR),
                            status)
            # twist estimate J_hat^-T qdot
            LA.lu_solve6_t(wk, W_FK + K.FK_LU, W_FK + K.FK_PIV, W_LD, W_TWH)
            # remember the estimate for the next warm start
            for k in range(3):
                st(wk, W_CACHE + C_P + k, ld(wk, W_PH + k))
                st(wk, W_CACHE + C_V + k, ld(wk, W_TWH + k))
                st(wk, W_CACHE + C_W + k, ld(wk, W_TWH + 3 + k))
            for k in range(9):
                st(wk, W_CACHE + C_R + k, ld(wk, W_PH + 3 + k))
            st(wk, W_CACHE + C_T, t)
            st(wk, W_CACHE + C_LU, select(fks == K.F_OK, 1.0, 0.0))
        # nominal model at the estimated state
        if paired:
            plant_ok, model_ok = _model_pair(pkp, pkc, wk)
            mass_ok = LA.ldl_factor6(wk, W_M, W_M)
        else:
            model_ok = _ctrl_model(pkc, wk)
        # the order of the failures: the controller's kinematics, the plant, the controller's model
        status = select(status != K.F_OK, status, select(plant_ok, like(wk, K.F_OK), K.F_SINGULAR))
        status = select(mand(status == K.F_OK, mnot(model_ok)), K.F_SINGULAR, status)
        kp = opt[O_KP]
        kd = opt[O_KD]
        ki = opt[O_KI]
        ff = opt[O_FF]
        for i in range(6):
            # w_c - u_hat
            st(wk, W_WC + i, (ff * ref_qdd[j, i] + kp * ld(wk, W_EC + i) + kd * (ref_qd[j, i] - ld(wk, W_LD + i))
                              + ki * ld(wk, oy + 13 + i)) - ld(wk, W_UH + i))
        # xddot_hat = J_hat^-T (w_c - u_hat)
        LA.lu_solve6_t(wk, W_FK + K.FK_LU, W_FK + K.FK_PIV, W_WC, W_XH)
        K.mat_vec_add(wk, W_MH, W_XH, W_ETAH, W_WC)  # M_hat xddot_hat + eta_hat
        # f = J_hat^-1 (M_hat xddot_hat + eta_hat)
        LA.lu_solve6(wk, W_FK + K.FK_LU, W_FK + K.FK_PIV, W_WC, W_F)
    else:
        status = select(plant_ok, like(wk, K.F_OK), K.F_SINGULAR)

    # plant forward dynamics: M [a; dw] = J f - eta
    K.fd_rhs(wk, W_LEG, W_F, W_ETA, W_RHS)
    LA.ldl_subst6(wk, W_M, W_RHS, W_ACC)
    status = select(mand(status == K.F_OK, mnot(mass_ok)), K.F_SINGULAR, status)
    qw, qx, qy, qz = ld(wk, oy + 3), ld(wk, oy + 4), ld(wk, oy + 5), ld(wk, oy + 6)
    w0, w1, w2 = ld(wk, oy + 10), ld(wk, oy + 11), ld(wk, oy + 12)
    st(wk, ody, ld(wk, oy + 7))
    st(wk, ody + 1, ld(wk, oy + 8))
    st(wk, ody + 2, ld(wk, oy + 9))
    # dq/dt = 1/2 (0, w) * q
    st(wk, ody + 3, 0.5 * (-w0 * qx - w1 * qy - w2 * qz))
    st(wk, ody + 4, 0.5 * (w0 * qw + w1 * qz - w2 * qy))
    st(wk, ody + 5, 0.5 * (w1 * qw + w2 * qx - w0 * qz))
    st(wk, ody + 6, 0.5 * (w2 * qw + w0 * qy - w1 * qx))
    for k in range(6):
        st(wk, ody + 7 + k, ld(wk, W_ACC + k))
        st(wk, ody + 13 + k, ld(wk, W_EC + k))
    return status


@njit(**JIT)
def init_cache(pkc, wk, p0, R0):  # type: ignore[no-untyped-def]
    """Start the controller's memory at the pose (``p0``, ``R0``) at rest, ``t = 0``, with its Jacobian's LU."""
    for k in range(3):
        st(wk, W_CACHE + C_P + k, p0[k])
        st(wk, W_CACHE + C_V + k, 0.0)
        st(wk, W_CACHE + C_W + k, 0.0)
        for m in range(3):
            st(wk, W_CACHE + C_R + 3 * k + m, R0[k, m])
    st(wk, W_CACHE + C_T, 0.0)
    K.legs(pkc, 0, wk, W_CACHE + C_P, W_CACHE + C_R, W_FK + K.FK_LEG)
    ok = K.factor_jacobian(wk, W_FK)
    st(wk, W_CACHE + C_LU, select(ok, 1.0, 0.0))


@njit(**JIT)
def new_work():  # type: ignore[no-untyped-def]
    """Work buffer of one sample (zeros; the sample alive)."""
    wk = np.zeros(W_SIZE)
    wk[W_ALIVE] = 1.0
    return wk


@njit(inline="always", **JIT)
def _fail(wk, failed, code, nl, samples, step, status, fail_step):  # type: ignore[no-untyped-def]
    """Record the failure ``code`` at ``step`` for the samples in ``failed`` and stop them."""
    for l in range(nl):
        if lane(select(failed, 1.0, 0.0), l) != 0.0:
            status[samples[l]] = int(lane(code, l))
            fail_step[samples[l]] = step
    st(wk, W_ALIVE, select(failed, 0.0, ld(wk, W_ALIVE)))


@njit(**JIT)
def simulate_lanes(  # type: ignore[no-untyped-def]
    pk_plant, pk_ctrl, opt, wk, nl, samples, dt, n_steps, rec_every, zoh_every,
    ref_q, ref_qd, ref_qdd, out_err, out_f, out_pose, rec_pose, status, fail_step,
):
    """RK4 integration of one sample (1-D ``wk``) or of a block of ``LANES`` ((W_SIZE, LANES) ``wk``).

    The caller fills, per sample, the initial state at ``W_Y``, the
    controller's memory (:func:`init_cache`) and ``W_ALIVE``; ``pk_plant``
    is the plant's packed row (one sample) or its ``(PACK_SIZE, LANES)``
    block.  Lane ``l < nl`` is sample ``samples[l]``: its outputs go to
    ``out_*[samples[l]]``, and a failure sets ``status`` and ``fail_step``.
    ``ref_*`` are on the half-step grid: row ``2 step + {0, 1, 2}`` is the
    time ``t``, ``t + h/2``, ``t + h`` of a step.
    """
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
                for i in range(19):
                    st(wk, W_YT + i, ld(wk, W_Y + i) + c * ld(wk, W_K + i))
                oy = W_YT
                ts = t + 0.5 * h if s < 3 else t + h
                js = j + 1 if s < 3 else j + 2
                cn = not zoh
            alive = ld(wk, W_ALIVE) > 0.5
            stc = _stage(pk_plant, pk_ctrl, opt, ts, oy, W_K, ref_q, ref_qd, ref_qdd, js, cn, wk, alive)
            failed = mand(alive, stc != K.F_OK)
            if any_(failed):
                _fail(wk, failed, stc, nl, samples, step, status, fail_step)
                alive = ld(wk, W_ALIVE) > 0.5
                if not any_(alive):
                    return
            if s == 0:
                if step % rec_every == 0:
                    o = step // rec_every
                    for l in range(nl):
                        if lane(select(alive, 1.0, 0.0), l) != 0.0:
                            smp = samples[l]
                            for i in range(6):
                                out_err[smp, o, i] = lane(ld(wk, W_ERR + i), l)
                                out_f[smp, o, i] = lane(ld(wk, W_F + i), l)
                            if rec_pose:
                                for i in range(7):
                                    out_pose[smp, o, i] = lane(ld(wk, W_Y + i), l)
                if step == n_steps:
                    return
                emax = like(wk, 0.0)
                for i in range(6):
                    ei = abs(ld(wk, W_ERR + i))
                    # NaN-safe: a NaN error makes emax NaN, which fails the test below
                    emax = select(mnot(ei <= emax), ei, emax)
                failed = mand(alive, mnot(emax <= opt[O_ERR_MAX]))
                if any_(failed):
                    _fail(wk, failed, like(wk, K.F_DIVERGED), nl, samples, step, status, fail_step)
                    if not any_(ld(wk, W_ALIVE) > 0.5):
                        return
                if zoh:
                    # discrete integral: z_{k+1} = z_k + Tc e_k, held between control instants
                    for i in range(6):
                        st(wk, W_K + 13 + i, 0.0)
                    if ctrl_now:
                        for i in range(6):
                            st(wk, W_Y + 13 + i, ld(wk, W_Y + 13 + i) + zoh_every * h * ld(wk, W_EC + i))
            elif zoh:
                for i in range(6):
                    st(wk, W_K + 13 + i, 0.0)
            # k_1 + 2 k_2 + 2 k_3 + k_4, summed left to right as the stages come
            if s == 0:
                for i in range(19):
                    st(wk, W_KS + i, ld(wk, W_K + i))
            elif s < 3:
                for i in range(19):
                    st(wk, W_KS + i, ld(wk, W_KS + i) + 2.0 * ld(wk, W_K + i))
            else:
                for i in range(19):
                    st(wk, W_KS + i, ld(wk, W_KS + i) + ld(wk, W_K + i))
        for i in range(19):
            st(wk, W_Y + i, ld(wk, W_Y + i) + h / 6.0 * ld(wk, W_KS + i))
        q0, q1, q2, q3 = ld(wk, W_Y + 3), ld(wk, W_Y + 4), ld(wk, W_Y + 5), ld(wk, W_Y + 6)
        nq = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
        for i in range(3, 7):
            st(wk, W_Y + i, ld(wk, W_Y + i) / nq)
        finite = like(wk, 0.0) == 0.0
        for i in range(19):
            yi = ld(wk, W_Y + i)
            finite = mand(finite, (yi - yi) == 0.0)  # false for inf and nan
        failed = mand(ld(wk, W_ALIVE) > 0.5, mnot(finite))
        if any_(failed):
            _fail(wk, failed, like(wk, K.F_DIVERGED), nl, samples, step, status, fail_step)
            if not any_(ld(wk, W_ALIVE) > 0.5):
                return


def _simulate(  # type: ignore[no-untyped-def]
    pk_plant, pk_ctrl, opt, y0, ctrl_p0, ctrl_R0, dt, n_steps, rec_every, zoh_every,
    ref_q, ref_qd, ref_qdd, out_err, out_f, out_pose, rec_pose, status, fail_step, proto, counter,
):
    """Integrate n samples one at a time (1-D ``proto``) or in SIMD blocks of LANES (the last one padded).

    Units (a sample or a block) are handed out one at a time to the workers (dynamic load balancing).
    """
    n = y0.shape[0]
    nw = width(proto)
    pks = 1 if pk_plant.shape[0] > 1 else 0
    nu = (n + nw - 1) // nw
    # a block's nominal robot is a block too: the controller's kernels (model terms, forward kinematics)
    # then have the plant's argument types and are compiled once for both (the values are the same bits)
    pkc_own = _ctrl_robot(proto, pk_ctrl)
    pkb = buffer(proto, pk_plant.shape[1])
    # the kernels get borrowed views (no reference counting per call, see _drivers.borrowed); the caller keeps
    # its arrays alive, keep_alive below the buffers allocated here
    pkc = D.borrowed(pkc_own)
    opt, ref_q, ref_qd, ref_qdd = D.borrowed(opt), D.borrowed(ref_q), D.borrowed(ref_qd), D.borrowed(ref_qdd)
    out_err, out_f, out_pose = D.borrowed(out_err), D.borrowed(out_f), D.borrowed(out_pose)
    status, fail_step = D.borrowed(status), D.borrowed(fail_step)
    u = D.fetch_add(counter)
    while u < nu:
        samples = np.arange(u * nw, min(n, (u + 1) * nw))
        nl = samples.shape[0]
        wk = zeros(proto, W_SIZE)
        any_alive = False
        for l in range(nw):
            # padding lanes repeat the block's first sample and are not alive
            i = samples[l] if l < nl else samples[0]
            alive = l < nl and status[i] == K.OK  # else failed before the start
            any_alive = any_alive or alive
            for k in range(19):
                put(wk, W_Y + k, l, y0[i, k])
            put(wk, W_ALIVE, l, 1.0 if alive else 0.0)
        if any_alive:
            init_cache(pkc, wk, ctrl_p0, ctrl_R0)
            pku = D.borrowed(_plant_robot(wk, pk_plant, pks, samples, pkb))
            simulate_lanes(pku, pkc, opt, D.borrowed(wk), nl, D.borrowed(samples), dt, n_steps, rec_every,
                           zoh_every, ref_q, ref_qd, ref_qdd, out_err, out_f, out_pose, rec_pose, status, fail_step)
        D.keep_alive(wk)
        D.keep_alive(samples)
        u = D.fetch_add(counter)
    D.keep_alive(pkb)
    D.keep_alive(pkc_own)


def _ctrl_robot(proto, pk_ctrl):  # type: ignore[no-untyped-def]
    """The controller's packed robot for ``proto``'s kind: the row itself, or broadcast to a block."""
    return pk_ctrl


@overload(_ctrl_robot)
def _ol_ctrl_robot(proto, pk_ctrl):  # type: ignore[no-untyped-def]
    if isinstance(proto, nbtypes.Array) and proto.ndim == 2:
        def impl_b(proto, pk_ctrl):  # type: ignore[no-untyped-def]
            pkc = buffer(proto, pk_ctrl.shape[0])
            for l in range(LANES):
                for k in range(pk_ctrl.shape[0]):
                    pkc[k, l] = pk_ctrl[k]
            return pkc
        return impl_b
    return lambda proto, pk_ctrl: pk_ctrl


def _plant_robot(wk, pk_plant, pks, samples, pkb):  # type: ignore[no-untyped-def]
    """The plant's packed robot of a unit: its row of ``pk_plant``, or the block ``pkb`` filled with the rows."""
    return pk_plant[samples[0] * pks]


@overload(_plant_robot)
def _ol_plant_robot(wk, pk_plant, pks, samples, pkb):  # type: ignore[no-untyped-def]
    if isinstance(wk, nbtypes.Array) and wk.ndim == 2:
        def impl_b(wk, pk_plant, pks, samples, pkb):  # type: ignore[no-untyped-def]
            nl = samples.shape[0]
            for l in range(LANES):
                i = samples[l] if l < nl else samples[0]
                for k in range(pk_plant.shape[1]):
                    pkb[k, l] = pk_plant[i * pks, k]
            return pkb
        return impl_b
    return lambda wk, pk_plant, pks, samples, pkb: pk_plant[samples[0] * pks]


# One sample is ~5-10 ms of work: two samples already pay for the threads.
#: The closed loop over a batch: one sample at a time, SIMD blocks from ``_drivers.LANES_MIN`` samples.
simulate = D.Driver(_simulate, 2, block_min=D.LANES_MIN)


@njit(**JIT)
def rhs_one(pk_plant, pk_ctrl, opt, t, y, qd, qd_dot, qd_ddot, wk, dy, f, err):  # type: ignore[no-untyped-def]
    """State derivative at (t, y) for an external (adaptive) integrator.

    ``qd, qd_dot, qd_ddot`` (1, 6): the reference at ``t``; ``wk`` from
    :func:`new_work`, kept across calls (it holds the controller's memory,
    start it with :func:`init_cache`).
    """
    for i in range(19):
        wk[W_Y + i] = y[i]
    stc = _stage(pk_plant, pk_ctrl, opt, t, W_Y, W_K, qd, qd_dot, qd_ddot, 0, True, wk, True)
    for i in range(19):
        dy[i] = wk[W_K + i]
    for i in range(6):
        f[i] = wk[W_F + i]
        err[i] = wk[W_ERR + i]
    return int(stc)

