"""Batch drivers of the compiled kernels: each open-loop computation written once, run serially or in threads.

A driver takes C-contiguous arrays with a leading sample axis of length ``n``
(``pk`` has ``n`` rows or one shared row) and computes every sample
independently with the kernels of :mod:`stewart_uq._kernels`.  Its source is
written once in the lanes style (:mod:`stewart_uq._lanes`) and compiled for
two kinds of work buffer, chosen by the ``proto`` argument: one sample at a
time (a 1-D buffer) or SIMD blocks of ``LANES`` samples (a ``(slots, LANES)``
buffer; the last block repeats its last sample in the unused lanes).  Each
sample's arithmetic is the same either way, so both give the same bits
(``tests/test_lanes.py``).

:class:`Driver` is the one place that decides, by batch size, between one
sample at a time and SIMD blocks, and between the calling thread and all
threads (:mod:`stewart_uq._threads`).  The closed loop's driver
(:mod:`stewart_uq._closedloop`) is a :class:`Driver` too.

Work buffer of the open-loop drivers: layout ``D_*`` below (one per worker).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit
from numba.core import cgutils
from numba.core import types as nbtypes
from numba.extending import intrinsic, overload

from ._kernels import (
    FK_SIZE,
    LEG_L,
    LEG_SIZE,
    OK,
    SINGULAR,
    fd_rhs,
    fk_newton,
    jac,
    leg_accel,
    leg_rates,
    leg_spin,
    legs,
    mat_vec_add,
    model_terms,
)
from ._lanes import INLINE, JIT, LANES, buffer, get, lane, like, mand, put, select, width
from ._linalg import ldl_solve6, lu_factor6, lu_solve6
from ._packing import PACK_SIZE
from ._threads import get_threads, run_parallel

#: Number of chunks a driver splits a batch into (workers take them one at a time).
NCHUNK = 64

def _has_avx512() -> bool:
    """Whether the CPU numba compiles for has AVX-512 (a block of 8 lanes is then one register per value)."""
    import llvmlite.binding as ll
    from numba.core import config

    features = config.CPU_FEATURES or ll.get_host_cpu_features().flatten()
    return "+avx512f" in features.split(",")


#: Batches from this size run the closed loop in SIMD blocks, and the forward kinematics of their initial poses
#: too, so that it uses the Newton kernel compiled for the controller.  A block of 8 costs about 1.7 single
#: samples on a 2-core AVX-512 Xeon and about 3 on a Zen 1 CPU (AVX2; ``bench_simulate.py --serial``), so on 2
#: cores blocks win from 3 samples on with AVX-512 and from 6 without.  Either way the same bits.
LANES_MIN = 3 if _has_avx512() else 6

#: Buffer prototypes: the kind of work buffer a driver is compiled for (no data).
ONE = np.empty(0)
BLOCK = np.empty((0, LANES))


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


@intrinsic
def borrowed(typingctx, a):  # type: ignore[no-untyped-def]
    """The array ``a`` without its reference count: the same data, shape and type, no owner.

    Numba increments and decrements the reference count of every array argument of every call of a compiled
    function that is not inlined: an atomic instruction each (``lock inc``/``lock dec``), and one that moves the
    count's cache line between cores when threads share an array.  In the closed loop that was about a quarter
    of one plant's time (``benchmarks/profile_kernels.py``).  A borrowed view has no meminfo, so those calls do nothing.  Its data stays valid only as
    long as ``a``'s owner does: a driver borrows the arrays its caller passed (alive for the whole call) and the
    buffers it allocated itself, which it then keeps alive with :func:`keep_alive` after their last use.
    """
    if not isinstance(a, nbtypes.Array):
        return None

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        view = context.make_array(signature.args[0])(context, builder, value=args[0])
        view.meminfo = cgutils.get_null_value(view.meminfo.type)
        view.parent = cgutils.get_null_value(view.parent.type)
        return view._getvalue()

    return a(a), codegen


@intrinsic
def keep_alive(typingctx, a):  # type: ignore[no-untyped-def]
    """A use of ``a`` that does nothing: its owner is not released before this point (see :func:`borrowed`)."""

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        return context.get_dummy_value()

    return nbtypes.none(a), codegen


class Driver:
    """A batch driver, compiled once per buffer kind (GIL released), run on one or several threads.

    ``py_func(*args, proto, counter)`` is a worker: it takes chunks of the
    batch by :func:`fetch_add` on the shared int64 ``counter`` until none is
    left, with work buffers of ``proto``'s kind (:data:`ONE` or
    :data:`BLOCK`).  :meth:`run` picks, by the batch size ``n``, SIMD
    blocks (from ``block_min``; never if ``block_min`` is None) and the
    parallel run (from ``parallel_min``): :func:`get_threads` workers at once
    (the calling thread and pool threads), which balance the load
    dynamically, so a thread slowed down by other processes takes fewer
    chunks.  Each sample is computed the same way whichever thread or
    buffer kind takes it: all choices give the same bits.

    Python threads (:mod:`stewart_uq._threads`) rather than numba's
    ``parallel=True``: a parallel copy of a driver costs seconds of extra
    compilation (its gufunc wrapper and threading layer), which dominated a
    first run; starting the helper threads costs ~20 us instead of ~4 us,
    hence the thresholds.
    """

    def __init__(self, py_func: Any, parallel_min: int, block_min: int | None = None) -> None:
        self.jit = njit(nogil=True, **JIT)(py_func)
        self.parallel_min = parallel_min
        self.block_min = block_min

    def blocks(self, n: int) -> bool:
        """Whether a batch of ``n`` runs in SIMD blocks."""
        return self.block_min is not None and n >= self.block_min

    def run(self, n: int, *args: Any, blocks: bool | None = None, parallel: bool | None = None) -> None:
        """Run the driver on a batch of ``n``; ``blocks``, ``parallel``: force a choice (tests, benchmarks)."""
        if blocks is None:
            blocks = self.blocks(n)
        proto = BLOCK if blocks else ONE
        if parallel is None:
            parallel = n >= self.parallel_min and get_threads() > 1
        full = (*args, proto, np.zeros(1, dtype=np.int64))
        if parallel:
            run_parallel(self.jit, full)
        else:
            self.jit(*full)


# ----------------------------------------------------------------------------- work buffer
D_P = 0  # position p (3)
D_R = D_P + 3  # rotation R (9)
D_V = D_R + 9  # velocity v (3)
D_W = D_V + 3  # angular velocity w (3)
D_ACC = D_W + 3  # [a; dw] (6)
D_F = D_ACC + 6  # actuator forces f (6)
D_Q = D_F + 6  # leg lengths q (6)
D_LEG = D_Q + 6  # leg block (LEG_SIZE)
D_M = D_LEG + LEG_SIZE  # mass matrix (36)
D_LU = D_M + 36  # Jacobian, LU factors of J, or L D L^T factors of M (36)
D_PIV = D_LU + 36  # the LU's row permutation (6)
D_ETA = D_PIV + 6  # eta (6)
D_U = D_ETA + 6  # u (6)
D_LD = D_U + 6  # leg rates (6)
D_WL = D_LD + 6  # leg angular velocities (18)
D_LDD = D_WL + 18  # leg accelerations (6)
D_DWL = D_LDD + 6  # leg angular accelerations (18)
D_RHS = D_DWL + 18  # right-hand side (6)
D_X = D_RHS + 6  # solution (6)
D_FK = D_X + 6  # forward-kinematics work area (FK_SIZE)
D_SIZE = D_FK + FK_SIZE


# ----------------------------------------------------------------------------- plumbing of a unit
# A unit is the samples i0 .. i0 + width - 1 of one buffer (one sample, or a block; beyond n the block
# repeats sample n - 1).
def robot(wk, pkf, pks, i0, n, pkb):  # type: ignore[no-untyped-def]
    """The packed robot of a unit and its offset: the flat row itself (one sample), or copied into the block ``pkb``."""
    return pkf, i0 * pks


@overload(robot)
def _ol_robot(wk, pkf, pks, i0, n, pkb):  # type: ignore[no-untyped-def]
    if isinstance(wk, nbtypes.Array) and wk.ndim == 2:
        def impl_b(wk, pkf, pks, i0, n, pkb):  # type: ignore[no-untyped-def]
            for l in range(LANES):
                i = min(i0 + l, n - 1)
                for k in range(PACK_SIZE):
                    pkb[k, l] = pkf[i * pks + k]
            return pkb, 0
        return impl_b
    return lambda wk, pkf, pks, i0, n, pkb: (pkf, i0 * pks)


@njit(**INLINE)
def _load(src, m, wk, o, i0, n):  # type: ignore[no-untyped-def]
    for l in range(width(wk)):
        i = min(i0 + l, n - 1)
        for k in range(m):
            put(wk, o + k, l, src[m * i + k])


@njit(inline="always", **JIT)
def load(src, m, wk, o, i0, n):  # type: ignore[no-untyped-def]
    """Copy the ``m`` values of each sample of the unit from the flat ``src`` to slots ``o ..``."""
    i8 = np.int64  # one compiled copy for every call site (literal counts and offsets would compile one each)
    _load(src, i8(m), wk, i8(o), i0, n)


@njit(**INLINE)
def _store(wk, o, m, dst, i0, n):  # type: ignore[no-untyped-def]
    for l in range(width(wk)):
        i = i0 + l
        if i < n:
            for k in range(m):
                dst[m * i + k] = get(wk, o + k, l)


@njit(inline="always", **JIT)
def store(wk, o, m, dst, i0, n):  # type: ignore[no-untyped-def]
    """Copy slots ``o .. o + m - 1`` of each sample of the unit to the flat ``dst``."""
    i8 = np.int64
    _store(wk, i8(o), i8(m), dst, i0, n)


@njit(inline="always", **JIT)
def store_status(ok, wk, status, i0, n):  # type: ignore[no-untyped-def]
    """``status[i]``: OK where ``ok`` (per sample), else SINGULAR."""
    for l in range(width(wk)):
        i = i0 + l
        if i < n:
            status[i] = OK if lane(select(ok, 1.0, 0.0), l) != 0.0 else SINGULAR


@njit(inline="always", **JIT)
def units(n, wk):  # type: ignore[no-untyped-def]
    """(number of units, number of chunks) of a batch of ``n``."""
    nu = (n + width(wk) - 1) // width(wk)
    return nu, min(nu, NCHUNK)


# ----------------------------------------------------------------------------- the open-loop recipes
@njit(inline="always", **JIT)
def inverse_dynamics_one(pk, opk, wk):  # type: ignore[no-untyped-def]
    """``f = J^-1 (M [a; dw] + eta)`` at the state in ``D_P ..``, ``D_ACC``; forces at ``D_X``; false if singular.

    Singular: the Jacobian, or a universal joint in gimbal lock (``leg_spin = "universal"``).
    """
    legs(pk, opk, wk, D_P, D_R, D_LEG)
    mok = model_terms(pk, opk, wk, D_R, D_V, D_W, D_LEG, D_M, D_ETA, D_U, D_LD)
    mat_vec_add(wk, D_M, D_ACC, D_ETA, D_RHS)  # M [a; dw] + eta
    jac(wk, D_LEG, D_LU)
    ok = mand(lu_factor6(wk, D_LU, D_PIV), mok)
    lu_solve6(wk, D_LU, D_PIV, D_RHS, D_X)
    return ok


@njit(inline="always", **JIT)
def forward_dynamics_one(pk, opk, wk):  # type: ignore[no-untyped-def]
    """``M [a; dw] = J f - eta`` at the state in ``D_P ..``, forces ``D_F``; acceleration at ``D_X``."""
    legs(pk, opk, wk, D_P, D_R, D_LEG)
    mok = model_terms(pk, opk, wk, D_R, D_V, D_W, D_LEG, D_M, D_ETA, D_U, D_LD)
    fd_rhs(wk, D_LEG, D_F, D_ETA, D_RHS)
    return mand(ldl_solve6(wk, D_M, D_LU, D_RHS, D_X), mok)


# ----------------------------------------------------------------------------- drivers
@njit(inline="always", **JIT)
def each_unit(recipe, pk, n, io, proto, counter):  # type: ignore[no-untyped-def]
    """The worker loop of every open-loop driver: ``recipe(pk, opk, wk, io, i0, n)`` on each unit.

    Takes chunks of the batch of ``n`` by :func:`fetch_add` on ``counter``; a unit is one sample (1-D
    ``proto``) or a block of ``LANES``; the recipe loads the unit's inputs from the flat arrays of the tuple
    ``io``, computes and stores its outputs there.
    """
    pks = PACK_SIZE if pk.shape[0] > 1 else 0
    pkf = borrowed(pk.reshape(pk.size))  # the caller keeps pk alive
    nu, nchunk = units(n, proto)
    c = fetch_add(counter)
    if c < nchunk:
        wk_own = buffer(proto, D_SIZE)
        pkb_own = buffer(proto, PACK_SIZE)
        # borrowed views: the kernels' calls do no reference counting (see borrowed)
        wk = borrowed(wk_own)
        pkb = borrowed(pkb_own)
        while c < nchunk:
            for u in range(c * nu // nchunk, (c + 1) * nu // nchunk):
                i0 = u * width(wk)
                pku, opk = robot(wk, pkf, pks, i0, n, pkb)
                recipe(pku, opk, wk, io, i0, n)
            c = fetch_add(counter)
        keep_alive(wk_own)
        keep_alive(pkb_own)


@njit(inline="always", **JIT)
def _flat(a):  # type: ignore[no-untyped-def]
    return a.reshape(a.size)


@njit(inline="always", **JIT)
def _load_pose(posf, Rf, wk, i0, n):  # type: ignore[no-untyped-def]
    load(posf, 3, wk, D_P, i0, n)
    load(Rf, 9, wk, D_R, i0, n)


@njit(inline="always", **JIT)
def _load_state(posf, Rf, vf, wf, wk, i0, n):  # type: ignore[no-untyped-def]
    _load_pose(posf, Rf, wk, i0, n)
    load(vf, 3, wk, D_V, i0, n)
    load(wf, 3, wk, D_W, i0, n)


@njit(inline="always", **JIT)
def _leg_lengths_unit(pk, opk, wk, io, i0, n):  # type: ignore[no-untyped-def]
    posf, Rf, outf = io
    _load_pose(posf, Rf, wk, i0, n)
    legs(pk, opk, wk, D_P, D_R, D_LEG)
    store(wk, D_LEG + LEG_L, 6, outf, i0, n)


def _leg_lengths(pk, pos, R, out, proto, counter):  # type: ignore[no-untyped-def]
    each_unit(_leg_lengths_unit, pk, pos.shape[0], (_flat(pos), _flat(R), _flat(out)), proto, counter)


@njit(inline="always", **JIT)
def _jacobian_unit(pk, opk, wk, io, i0, n):  # type: ignore[no-untyped-def]
    posf, Rf, outf = io
    _load_pose(posf, Rf, wk, i0, n)
    legs(pk, opk, wk, D_P, D_R, D_LEG)
    jac(wk, D_LEG, D_LU)
    store(wk, D_LU, 36, outf, i0, n)


def _jacobian(pk, pos, R, out, proto, counter):  # type: ignore[no-untyped-def]
    each_unit(_jacobian_unit, pk, pos.shape[0], (_flat(pos), _flat(R), _flat(out)), proto, counter)


@njit(inline="always", **JIT)
def _leg_motion_unit(pk, opk, wk, io, i0, n):  # type: ignore[no-untyped-def]
    posf, Rf, vf, wf, af, dwf, with_acc, ldf, wlf, lddf, dwlf = io
    _load_state(posf, Rf, vf, wf, wk, i0, n)
    legs(pk, opk, wk, D_P, D_R, D_LEG)
    if with_acc:
        load(af, 3, wk, D_ACC, i0, n)
        load(dwf, 3, wk, D_ACC + 3, i0, n)
        leg_accel(wk, D_LEG, D_V, D_W, D_ACC, D_ACC + 3, D_LD, D_WL, D_LDD, D_DWL)
        store(wk, D_LDD, 6, lddf, i0, n)
        store(wk, D_DWL, 18, dwlf, i0, n)
    else:
        leg_rates(wk, D_LEG, D_V, D_W, D_LD, D_WL)
    store(wk, D_LD, 6, ldf, i0, n)
    store(wk, D_WL, 18, wlf, i0, n)


def _leg_motion(pk, pos, R, v, w, a, dw, with_acc, ld_, wl, ldd, dwl, proto, counter):  # type: ignore[no-untyped-def]
    io = (_flat(pos), _flat(R), _flat(v), _flat(w), _flat(a), _flat(dw), with_acc, _flat(ld_), _flat(wl),
          _flat(ldd), _flat(dwl))
    each_unit(_leg_motion_unit, pk, pos.shape[0], io, proto, counter)


@njit(inline="always", **JIT)
def _leg_spin_unit(pk, opk, wk, io, i0, n):  # type: ignore[no-untyped-def]
    posf, Rf, vf, wf, af, dwf, sigf, dsigf, status = io
    _load_state(posf, Rf, vf, wf, wk, i0, n)
    load(af, 3, wk, D_ACC, i0, n)
    load(dwf, 3, wk, D_ACC + 3, i0, n)
    legs(pk, opk, wk, D_P, D_R, D_LEG)
    leg_rates(wk, D_LEG, D_V, D_W, D_LD, D_WL)
    ok = leg_spin(pk, opk, wk, D_LEG, D_V, D_W, D_ACC, D_ACC + 3, D_LD, D_WL, D_LDD, D_RHS)
    store(wk, D_LDD, 6, sigf, i0, n)
    store(wk, D_RHS, 6, dsigf, i0, n)
    store_status(ok, wk, status, i0, n)


def _leg_spin(pk, pos, R, v, w, a, dw, sig, dsig, status, proto, counter):  # type: ignore[no-untyped-def]
    io = (_flat(pos), _flat(R), _flat(v), _flat(w), _flat(a), _flat(dw), _flat(sig), _flat(dsig), status)
    each_unit(_leg_spin_unit, pk, pos.shape[0], io, proto, counter)


@njit(inline="always", **JIT)
def _model_terms_unit(pk, opk, wk, io, i0, n):  # type: ignore[no-untyped-def]
    posf, Rf, vf, wf, Mf, etaf, uf, Jf, status = io
    _load_state(posf, Rf, vf, wf, wk, i0, n)
    legs(pk, opk, wk, D_P, D_R, D_LEG)
    ok = model_terms(pk, opk, wk, D_R, D_V, D_W, D_LEG, D_M, D_ETA, D_U, D_LD)
    jac(wk, D_LEG, D_LU)
    store_status(ok, wk, status, i0, n)
    store(wk, D_LU, 36, Jf, i0, n)
    store(wk, D_M, 36, Mf, i0, n)
    store(wk, D_ETA, 6, etaf, i0, n)
    store(wk, D_U, 6, uf, i0, n)


def _model_terms(pk, pos, R, v, w, Mout, eta, u, Jout, status, proto, counter):  # type: ignore[no-untyped-def]
    io = (_flat(pos), _flat(R), _flat(v), _flat(w), _flat(Mout), _flat(eta), _flat(u), _flat(Jout), status)
    each_unit(_model_terms_unit, pk, pos.shape[0], io, proto, counter)


@njit(inline="always", **JIT)
def _inverse_dynamics_unit(pk, opk, wk, io, i0, n):  # type: ignore[no-untyped-def]
    posf, Rf, vf, wf, accf, ff, status = io
    _load_state(posf, Rf, vf, wf, wk, i0, n)
    load(accf, 6, wk, D_ACC, i0, n)
    ok = inverse_dynamics_one(pk, opk, wk)
    store(wk, D_X, 6, ff, i0, n)
    store_status(ok, wk, status, i0, n)


def _inverse_dynamics(pk, pos, R, v, w, acc, f, status, proto, counter):  # type: ignore[no-untyped-def]
    io = (_flat(pos), _flat(R), _flat(v), _flat(w), _flat(acc), _flat(f), status)
    each_unit(_inverse_dynamics_unit, pk, pos.shape[0], io, proto, counter)


@njit(inline="always", **JIT)
def _forward_dynamics_unit(pk, opk, wk, io, i0, n):  # type: ignore[no-untyped-def]
    posf, Rf, vf, wf, ff, accf, status = io
    _load_state(posf, Rf, vf, wf, wk, i0, n)
    load(ff, 6, wk, D_F, i0, n)
    ok = forward_dynamics_one(pk, opk, wk)
    store(wk, D_X, 6, accf, i0, n)
    store_status(ok, wk, status, i0, n)


def _forward_dynamics(pk, pos, R, v, w, f, acc, status, proto, counter):  # type: ignore[no-untyped-def]
    io = (_flat(pos), _flat(R), _flat(v), _flat(w), _flat(f), _flat(acc), status)
    each_unit(_forward_dynamics_unit, pk, pos.shape[0], io, proto, counter)


@njit(inline="always", **JIT)
def _forward_kinematics_unit(pk, opk, wk, io, i0, n):  # type: ignore[no-untyped-def]
    qf, posf, Rf, tol, max_iter, status, iters, resid = io
    load(qf, 6, wk, D_Q, i0, n)
    _load_pose(posf, Rf, wk, i0, n)
    # every lane solved (the padding lanes repeat the last sample); with the argument types of the closed
    # loop's call, so one compiled Newton kernel serves both
    st_, it, res = fk_newton(pk, opk, wk, D_Q, D_P, D_R, D_FK, tol, max_iter, like(wk, 0.0) == 0.0,
                             like(wk, 0.0) != 0.0, False)
    store(wk, D_P, 3, posf, i0, n)
    store(wk, D_R, 9, Rf, i0, n)
    for l in range(width(wk)):
        i = i0 + l
        if i < n:
            status[i] = int(lane(st_, l))
            iters[i] = int(lane(it, l))
            resid[i] = lane(res, l)


def _forward_kinematics(pk, q, pos, R, tol, max_iter, status, iters, resid, proto, counter):  # type: ignore[no-untyped-def]
    io = (_flat(q), _flat(pos), _flat(R), tol, max_iter, status, iters, resid)
    each_unit(_forward_kinematics_unit, pk, q.shape[0], io, proto, counter)


# Thresholds from serial/parallel and one-sample/block timings on 2 cores (BENCHMARKS.md; a parallel run costs
# ~20 us to start and end, two lock hand-offs): the dynamics and the forward kinematics gain from threads at
# ~400 evaluations, the cheap kinematics (0.05 us per evaluation) not below a few thousand; SIMD blocks pay
# for the dynamics from 16 evaluations, and for the forward kinematics from LANES_MIN.
leg_lengths = Driver(_leg_lengths, 4096)
jacobian = Driver(_jacobian, 4096)
leg_motion = Driver(_leg_motion, 2048)
leg_spin_batch = Driver(_leg_spin, 2048)
model_terms_batch = Driver(_model_terms, 512)
inverse_dynamics = Driver(_inverse_dynamics, 512, block_min=16)
forward_dynamics = Driver(_forward_dynamics, 512, block_min=16)
forward_kinematics = Driver(_forward_kinematics, 512, block_min=LANES_MIN)
