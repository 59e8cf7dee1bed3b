"""SIMD lanes (stewart_uq._lanes): a block of samples gives bit-identical results to one sample at a time.

The kernels are compiled for one sample (1-D work buffer) and for blocks of LANES samples (2-D buffer,
one column per sample).  Every lane must run exactly the IEEE operations of the one-sample code, so the
comparisons here are exact (assert_array_equal), not approximate.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

import stewart_uq as su
from stewart_uq import _drivers as D
from stewart_uq import _kernels as K
from stewart_uq._batch import flat_inputs
from stewart_uq._lanes import (
    LANES,
    PAIR,
    all_,
    any_,
    fma,
    lane,
    ld,
    ld_at,
    like,
    mand,
    mnot,
    mor,
    pair,
    select,
    st,
    st_at,
    swap_slots,
    width,
)
from stewart_uq._packing import pack
from stewart_uq.trajectory import Circle


@njit(inline="always", error_model="numpy")
def _ops(wk):  # type: ignore[no-untyped-def]
    # the primitives a kernel uses, on values of wk's kind (one sample, a block, a pair)
    a = ld(wk, 0)
    b = ld(wk, 1)
    m = a > b
    st(wk, 2, select(m, a, b))
    st(wk, 3, max(a, b))
    st(wk, 4, math.sqrt(abs(a - b)) + math.sin(a) * math.cos(b) - (-a) / 3 + 2 * b + like(wk, 0.5))
    st(wk, 5, select(mor(mand(m, mnot(b > 0.5)), a == 3.0), 1.0, 0.0))
    return a, m


@njit(error_model="numpy")
def _primitives(wk):  # type: ignore[no-untyped-def]
    a, m = _ops(wk)
    swap_slots(wk, 6, 6 + ld(wk, 8), 2)  # exchange slots 6, 7 with 6 + j, 7 + j
    swap_slots(wk, 10, 11, 1)  # and at an integer offset (the same for every lane)
    return any_(m), all_(m), lane(a, 0)


def test_primitives_lane_by_lane_equal_scalar() -> None:
    rng = np.random.default_rng(3)
    block = np.zeros((12, LANES))
    block[0:2] = rng.normal(size=(2, LANES))
    block[0, 0] = 3.0
    block[6:8] = rng.normal(size=(2, LANES))
    block[8] = rng.integers(0, 3, size=LANES)  # per-lane swap partner (0: none)
    block[9:12] = rng.normal(size=(3, LANES))
    cols = [np.ascontiguousarray(block[:, k]) for k in range(LANES)]
    gt = block[0] > block[1]
    before = block.copy()
    anym, allm, a0 = _primitives(block)
    np.testing.assert_array_equal(block[[10, 11]], before[[11, 10]])  # the integer-offset exchange
    for k in range(LANES):
        _primitives(cols[k])
        np.testing.assert_array_equal(block[:, k], cols[k])
    assert anym == bool(gt.any()) and allm == bool(gt.all())
    assert a0 == block[0, 0]
    # uniform swap partner (all lanes agree) takes the whole-vector path
    block[8] = 2.0
    cols = [np.ascontiguousarray(block[:, k]) for k in range(LANES)]
    _primitives(block)
    for k in range(LANES):
        _primitives(cols[k])
        np.testing.assert_array_equal(block[:, k], cols[k])


@njit(error_model="numpy")
def _gather_scatter(wk):  # type: ignore[no-untyped-def]
    # slot 12 + j of each sample (j at slot 8) to slot 10, then slot 9 to slot 13 + j
    st(wk, 10, ld_at(wk, 12, ld(wk, 8)))
    st_at(wk, 13, ld(wk, 8), ld(wk, 9))


def test_gather_scatter_lane_by_lane_equal_scalar() -> None:
    # ld_at / st_at (the LU solves' row permutation): per-lane offsets, and all lanes agreeing (the vector path);
    # expected: numpy indexing of the same slots
    rng = np.random.default_rng(5)
    # offsets that differ between neighbouring lanes (any LANES >= 2), and all lanes agreeing
    for j in (np.arange(LANES) % 3.0, np.full(LANES, 2.0)):
        block = rng.normal(size=(16, LANES))
        block[8] = j
        expect = block.copy()
        lanes = np.arange(LANES)
        expect[10] = block[12 + j.astype(int), lanes]
        expect[13 + j.astype(int), lanes] = block[9]
        cols = [np.ascontiguousarray(block[:, k]) for k in range(LANES)]
        _gather_scatter(block)
        np.testing.assert_array_equal(block, expect)
        for k in range(LANES):
            _gather_scatter(cols[k])
            np.testing.assert_array_equal(cols[k], expect[:, k])


@njit(error_model="numpy")
def _arith(wk):  # type: ignore[no-untyped-def]
    # the primitives of _ops and fma, on one sample or a pair of them
    a, m = _ops(wk)
    st(wk, 6, fma(a, ld(wk, 1), ld(wk, 7)))
    st(wk, 7, 1.5)  # a scalar goes to both members of a pair
    return select(m, 1.0, 0.0), any_(m), all_(m), width(wk)


@njit(error_model="numpy")
def _arith_pair(x, y):  # type: ignore[no-untyped-def]
    # x's slots from 3, y's from 5 (any bases)
    m, anym, allm, nw = _arith(pair(x, 3, y, 5))
    return lane(m, 0), lane(m, 1), anym, allm, nw


def test_pair_view_equals_two_single_samples() -> None:
    # a pair view evaluates two one-sample buffers at once: each member gets the bits of its one-sample call
    rng = np.random.default_rng(5)
    for trial in range(6):
        x0, y0 = rng.normal(size=11), rng.normal(size=13)
        if trial == 1:
            x0[3] = 3.0  # the a == 3 branch in the first member only
        if trial == 2:
            y0[5:7] = x0[3:5]  # the same values in both members
        x, y = x0.copy(), y0.copy()
        m0, m1, anym, allm, nw = _arith_pair(x, y)
        xs, ys = np.ascontiguousarray(x0[3:]), np.ascontiguousarray(y0[5:])
        ms0, _, _, w1 = _arith(xs)
        ms1, _, _, _ = _arith(ys)
        np.testing.assert_array_equal(x[3:], xs)
        np.testing.assert_array_equal(y[5:], ys)
        np.testing.assert_array_equal(x[:3], x0[:3])  # slots before the bases untouched
        np.testing.assert_array_equal(y[:5], y0[:5])
        assert (m0, m1) == (ms0, ms1)
        assert anym == bool(ms0 or ms1) and allm == bool(ms0 and ms1)
        assert nw == PAIR == 2 and w1 == 1


@njit(error_model="numpy")
def _model_terms_pair(pk0, pk1, wk0, wk1):  # type: ignore[no-untyped-def]
    # the closed loop's layout: R at 0, v at 9, w at 12, leg block at 15, then M, eta, u, ldot
    o = 15 + K.LEG_SIZE
    ok = K.model_terms(pair(pk0, 0, pk1, 0), 0, pair(wk0, 0, wk1, 0), 0, 9, 12, 15, o, o + 36, o + 42, o + 48)
    okf = select(ok, 1.0, 0.0)
    return lane(okf, 0), lane(okf, 1)


@njit(error_model="numpy")
def _model_terms_one(pk, wk, p):  # type: ignore[no-untyped-def]
    K.legs(pk, 0, wk, p, 0, 15)
    o = 15 + K.LEG_SIZE
    return K.model_terms(pk, 0, wk, 0, 9, 12, 15, o, o + 36, o + 42, o + 48)


def test_model_terms_of_a_pair_equal_two_single_calls() -> None:
    # the plant and the controller's model in one call (the closed loop's one-sample path): M, eta, u, ldot
    # and the regularity mask of each member are those of its own call, bit for bit, with and without the
    # spin of the legs and for members of given mass properties
    rng = np.random.default_rng(21)
    p, R, v, w, *_ = _states(rng, 2)
    for base in _BASES:
        plants = su.sample(su.UncertaintyModel.paper(base), 2, seed=3).params
        pk = pack(plants)
        ones, wks = [], []
        for i in range(2):
            wk = np.zeros(15 + K.LEG_SIZE + 54 + 3)
            wk[0:9], wk[9:12], wk[12:15] = R[i].ravel(), v[i], w[i]
            wk[-3:] = p[i]
            ones.append(_model_terms_one(np.ascontiguousarray(pk[i]), wk, wk.size - 3))
            wks.append(wk)
        paired = [wk.copy() for wk in wks]
        for wk in paired:
            wk[15 + K.LEG_SIZE:-3] = np.nan  # outputs written by the pair call, not left from the single ones
        oks = _model_terms_pair(np.ascontiguousarray(pk[0]), np.ascontiguousarray(pk[1]), *paired)
        for i in range(2):
            np.testing.assert_array_equal(paired[i], wks[i])
            assert oks[i] == (1.0 if ones[i] else 0.0)


def _states(rng, n):  # type: ignore[no-untyped-def]
    p = np.array([0.0, 0.0, 0.5]) + rng.uniform(-0.05, 0.05, (n, 3))
    R = np.empty((n, 3, 3))
    for i, (x, y, z) in enumerate(rng.uniform(-0.1, 0.1, (n, 3))):
        cx, sx, cy, sy, cz, sz = math.cos(x), math.sin(x), math.cos(y), math.sin(y), math.cos(z), math.sin(z)
        R[i] = (np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]]) @ np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
                @ np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]]))
    return (p, R, rng.normal(0, 0.3, (n, 3)), rng.normal(0, 1, (n, 3)), rng.normal(0, 3, (n, 3)),
            rng.normal(0, 10, (n, 3)), rng.normal(70, 30, (n, 6)))


#: the model options whose kernels take other branches: the spin of the legs, members of given mass properties
_GIVEN = su.RobotParameters(legs="given", leg_spin="universal", m_lower=3.2, m_upper=1.7, c_lower=0.11,
                            c_upper=0.05, i_lower=0.021, i_upper=0.008, ia_lower=0.03, ia_upper=0.002)
_BASES = [su.RobotParameters.paper(), su.RobotParameters(leg_spin="universal"), _GIVEN]
_BASE_IDS = ["default", "leg-spin", "given-members-leg-spin"]


@pytest.mark.parametrize("base", _BASES, ids=_BASE_IDS)
def test_dynamics_blocks_equal_one_sample_drivers(base) -> None:  # type: ignore[no-untyped-def]
    # n not a multiple of LANES: the last block is padded
    n = 3 * LANES + 3
    rng = np.random.default_rng(11)
    p, R, v, w, a, dw, f = _states(rng, n)
    plants = su.sample(su.UncertaintyModel.paper(base), n, seed=2).params
    _, pk, (pf, Rf, vf, wf, ff) = flat_inputs(plants, [("p", p, (3,)), ("R", R, (3, 3)), ("v", v, (3,)),
                                                       ("w", w, (3,)), ("f", f, (6,))])
    acc = np.ascontiguousarray(np.concatenate([a, dw], axis=1))
    for drv, args in (
        (D.forward_dynamics, (pk, pf, Rf, vf, wf, ff)),
        (D.inverse_dynamics, (pk, pf, Rf, vf, wf, acc)),
    ):
        out1, st1 = np.empty((n, 6)), np.empty(n, dtype=np.int64)
        drv.run(n, *args, out1, st1, blocks=False, parallel=False)
        for par in (False, True):
            out2, st2 = np.empty((n, 6)), np.empty(n, dtype=np.int64)
            drv.run(n, *args, out2, st2, blocks=True, parallel=par)
            np.testing.assert_array_equal(out2, out1)
            np.testing.assert_array_equal(st2, st1)


def test_fk_blocks_equal_one_sample_driver() -> None:
    # forward kinematics of legs of random poses from the home guess, one plant per sample: the lanes of a
    # block iterate together (a converged lane keeps its pose), so poses, status, iteration counts and
    # residuals must equal one sample at a time exactly.  Two samples get non-finite leg lengths (INVALID)
    # and one a max_iter too small to converge for the larger poses.
    n = 2 * LANES + 5
    rng = np.random.default_rng(12)
    p, R, *_ = _states(rng, n)
    plants = su.sample(su.UncertaintyModel.paper(), n, seed=4).params
    q = np.asarray(su.leg_lengths(plants, p, R))
    q[3, 2] = np.nan
    q[LANES + 1, 0] = np.inf
    home_p, home_R = su.home_pose(plants)
    _, pk, (qf, pf, Rf) = flat_inputs(plants, [("q", q, (6,)), ("p", home_p, (3,)), ("R", home_R, (3, 3))])
    for max_iter in (50, 3):
        outs = []
        for blocks, par in ((False, False), (True, False), (True, True), (False, True)):
            pos, rot = pf.copy(), Rf.copy()
            status, iters, resid = np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n)
            D.forward_kinematics.run(n, pk, qf, pos, rot, 1e-12, max_iter, status, iters, resid, blocks=blocks,
                                     parallel=par)
            outs.append((pos, rot, status, iters, resid))
        for other in outs[1:]:
            for x, y in zip(outs[0], other, strict=True):
                np.testing.assert_array_equal(x, y)
        status = outs[0][2]
        assert status[3] == K.INVALID and status[LANES + 1] == K.INVALID
        if max_iter == 50:
            assert np.count_nonzero(status == K.OK) == n - 2
        else:
            assert np.any(status == K.NOT_CONVERGED)


@pytest.mark.parametrize("base", _BASES, ids=_BASE_IDS)
def test_simulate_blocks_equal_single_samples(base) -> None:  # type: ignore[no-untyped-def]
    # a batch of LANES + 3 plants runs as SIMD blocks (one padded); each plant alone runs one at a time.
    # A low divergence threshold makes some samples of a block fail at different steps.
    n = LANES + 3
    plants = su.sample(su.UncertaintyModel.paper(base), n, seed=1).params
    traj = Circle(vmax=0.6)
    # the true-pose controller pairs the plant's leg block with the controller's at the true pose (one sample)
    for kwargs in ({}, {"divergence_threshold": 1.2e-6}, {"controller_pose": "true"}):
        batch = su.simulate(traj, plants, record_pose=True, controller_model=base, **kwargs)
        assert batch.stats["n_samples"] == n
        for i in range(n):
            one = su.simulate(traj, plants.sample(i), record_pose=True, controller_model=base, **kwargs)
            assert int(one.status) == int(batch.status[i])
            np.testing.assert_array_equal(one.error, batch.error[i])
            np.testing.assert_array_equal(one.forces, batch.forces[i])
            np.testing.assert_array_equal(one.position, batch.position[i])
            np.testing.assert_array_equal(one.fail_time, batch.fail_time[i])
        if "divergence_threshold" in kwargs:
            assert np.any(batch.status != 0) and np.any(batch.status == 0)
        else:
            assert np.all(batch.status == 0)


@pytest.mark.parametrize(("plant_base", "model"), [(_BASES[1], _BASES[0]), (_BASES[0], _GIVEN)],
                         ids=["spin-plant-plain-model", "plain-plant-spin-model"])
def test_simulate_mixed_models_blocks_equal_single_samples(plant_base, model) -> None:  # type: ignore[no-untyped-def]
    # the plant with the spin of the legs and the controller's model without, or the reverse: one sample at a
    # time evaluates the two models in separate calls (a pair call has the spin terms for both or neither),
    # a block as always; the same bits
    n = LANES + 1
    plants = su.sample(su.UncertaintyModel.paper(plant_base), n, seed=6).params
    traj = Circle(vmax=0.6)
    batch = su.simulate(traj, plants, controller_model=model, record_pose=False)
    for i in (0, n - 1):
        one = su.simulate(traj, plants.sample(i), controller_model=model, record_pose=False)
        assert int(one.status) == int(batch.status[i]) == 0
        np.testing.assert_array_equal(one.error, batch.error[i])
        np.testing.assert_array_equal(one.forces, batch.forces[i])


def test_singular_universal_joint_in_one_lane() -> None:
    # leg_spin = "universal": one plant of a block has leg 1 along the first axis of its universal joint (the base
    # x axis; B_1 moved to P_1 - 0.45 m e_x at home), the others not: the block flags that lane alone (SINGULAR),
    # with the same bits and status as one sample at a time.
    from stewart_uq import geometry

    spin = su.RobotParameters(leg_spin="universal")
    off = np.zeros((6, 3))
    off[0] = np.array([0.0, 0.0, 0.5]) + geometry.platform_points(spin)[0] - [0.45, 0.0, 0.0] - \
        geometry.base_points(spin)[0]
    n = LANES + 2
    robots = [spin.replace(base_offsets=off if i == 3 else np.zeros((6, 3))) for i in range(n)]
    plants = su.RobotParameters.stack(robots)
    rng = np.random.default_rng(13)
    _, _, v, w, a, dw, f = _states(rng, n)
    p = np.tile([0.0, 0.0, 0.5], (n, 1))
    R = np.tile(np.eye(3), (n, 1, 1))
    _, pk, (pf, Rf, vf, wf, ff) = flat_inputs(plants, [("p", p, (3,)), ("R", R, (3, 3)), ("v", v, (3,)),
                                                       ("w", w, (3,)), ("f", f, (6,))])
    acc = np.ascontiguousarray(np.concatenate([a, dw], axis=1))
    for drv, args in (
        (D.forward_dynamics, (pk, pf, Rf, vf, wf, ff)),
        (D.inverse_dynamics, (pk, pf, Rf, vf, wf, acc)),
    ):
        out1, st1 = np.empty((n, 6)), np.empty(n, dtype=np.int64)
        drv.run(n, *args, out1, st1, blocks=False, parallel=False)
        assert st1[3] == K.SINGULAR and np.count_nonzero(st1 == K.OK) == n - 1
        out2, st2 = np.empty((n, 6)), np.empty(n, dtype=np.int64)
        drv.run(n, *args, out2, st2, blocks=True, parallel=False)
        np.testing.assert_array_equal(out2, out1)
        np.testing.assert_array_equal(st2, st1)


def test_lanes_default_and_the_override_is_checked():
    # 8 lanes unless STEWART_UQ_LANES says otherwise; a value that is not a power of two from 2 to 64 is named in
    # a warning and ignored (no traceback at import)
    import os
    import subprocess
    import sys

    code = "import warnings; warnings.simplefilter('always'); from stewart_uq._lanes import LANES; print(LANES)"
    for env, want, warned in (("", 8, False), ("4", 4, False), ("7", 8, True)):
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                           env={**os.environ, "STEWART_UQ_LANES": env})
        assert int(r.stdout.split()[-1]) == want
        assert ("STEWART_UQ_LANES = '7' ignored" in r.stderr) == warned


def test_values_of_two_widths_are_a_typing_error() -> None:
    # a pair's value where a block's is expected: numba rejects it at typing (no assertion inside the lowering)
    from numba.core.errors import TypingError

    @njit(error_model="numpy")
    def select_widths(b, x, y):  # type: ignore[no-untyped-def]
        p = pair(x, 0, y, 0)
        return select(ld(p, 0) > 0.0, ld(b, 0), ld(p, 1))

    @njit(error_model="numpy")
    def like_widths(b, x, y):  # type: ignore[no-untyped-def]
        return like(b, ld(pair(x, 0, y, 0), 0))

    @njit(error_model="numpy")
    def store_widths(b, x, y):  # type: ignore[no-untyped-def]
        st(b, 0, ld(pair(x, 0, y, 0), 0))

    for fn in (select_widths, like_widths, store_widths):
        with pytest.raises(TypingError):
            fn(np.zeros((2, LANES)), np.zeros(2), np.zeros(2))


# fk_newton with a chord start, on one sample or a block: leg lengths at 0, the guess (p at 6, R at 9), the pose
# whose Jacobian's LU the work area holds at the start (p at 18, R at 21), the chord flag at 30, then the outputs
# (status, steps, residual) at 31 and the work area at 34
_FK_W = 34 + K.FK_SIZE


@njit(error_model="numpy")
def _fk_chord(pk, wk):  # type: ignore[no-untyped-def]
    K.legs(pk, 0, wk, 18, 21, 34 + K.FK_LEG)
    K.factor_jacobian(wk, 34)
    s, it, res = K.fk_newton(pk, 0, wk, 0, 6, 9, 34, 1e-12, 20, like(wk, 0.0) == 0.0, ld(wk, 30) != 0.0,
                             False)
    st(wk, 31, s)
    st(wk, 32, it)
    st(wk, 33, res)


@njit(error_model="numpy")
def _lu_at(pk, wk):  # type: ignore[no-untyped-def]
    # the LU factors of the Jacobian at the pose at (6, 9), as fk_newton computes them, in a work area at 34
    K.legs(pk, 0, wk, 6, 9, 34 + K.FK_LEG)
    K.factor_jacobian(wk, 34)


def test_fk_chord_start_blocks_equal_one_sample() -> None:
    # the closed loop's forward kinematics starts with a chord step (the LU factors already in the work area, of
    # a nearby pose) where its flag is set and the guess is off by more than tol.  A block whose lanes differ
    # (a chord start; a guess already within tol; no flag; a guess far enough off for Newton steps after the
    # chord step) gives each lane the bits of its one-sample call, and every lane returns the LU factors at the
    # returned pose (those the controller then solves with), never the start's
    n = 2 * LANES
    rng = np.random.default_rng(17)
    p, R, *_ = _states(rng, n)
    plants = su.sample(su.UncertaintyModel.paper(), n, seed=5).params
    q = np.asarray(su.leg_lengths(plants, p, R))
    pk = pack(plants)
    kind = rng.permutation(np.arange(n) % 4)  # 0 chord, 1 guess within tol, 2 no flag, 3 far guess
    off = {0: 1e-7, 1: 0.0, 2: 1e-7, 3: 2e-3}

    def turned(Ri, dphi):  # type: ignore[no-untyped-def]
        from scipy.spatial.transform import Rotation

        return Rotation.from_rotvec(dphi).as_matrix() @ Ri

    wks = np.zeros((n, _FK_W))
    for i in range(n):
        d = off[int(kind[i])]
        wks[i, 0:6] = q[i]
        wks[i, 6:9] = p[i] + d * rng.normal(size=3)
        wks[i, 9:18] = (turned(R[i], d * rng.normal(size=3)) if d else R[i]).ravel()
        wks[i, 18:21] = p[i] + 3e-4 * rng.normal(size=3)
        wks[i, 21:30] = turned(R[i], 3e-4 * rng.normal(size=3)).ravel()
        wks[i, 30] = 0.0 if kind[i] == 2 else 1.0
    ones = wks.copy()
    for i in range(n):
        _fk_chord(np.ascontiguousarray(pk[i]), ones[i])
    for b in range(n // LANES):
        sl = slice(b * LANES, (b + 1) * LANES)
        block = np.ascontiguousarray(wks[sl].T)
        _fk_chord(np.ascontiguousarray(pk[sl].T), block)
        # all but the scratch of the Newton steps and trial rotations (where a block's finished lanes idle)
        np.testing.assert_array_equal(block.T[:, :34 + K.FK_DX], ones[sl, :34 + K.FK_DX])
    assert np.all(ones[:, 31] == K.OK) and np.all(ones[:, 33] <= 1e-12)
    np.testing.assert_allclose(ones[:, 6:9], p, rtol=0, atol=1e-11)
    assert np.all(ones[kind == 1, 32] == 0) and np.all(ones[kind == 3, 32] >= 2)
    for i in range(n):
        fresh = ones[i].copy()
        _lu_at(np.ascontiguousarray(pk[i]), fresh)
        np.testing.assert_array_equal(ones[i, 34:34 + K.FK_SIZE][K.FK_LU:K.FK_PIV + 6],
                                      fresh[34:34 + K.FK_SIZE][K.FK_LU:K.FK_PIV + 6])
