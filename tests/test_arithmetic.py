"""The kernels' arithmetic primitives against independent references, in both compiled forms.

* ``_lanes.fma``: a fused multiply-add rounded once, against exact rational arithmetic (``fractions``);
* ``_linalg.ldl_solve6``: the ``L D L^T`` solve of the mass matrix, against ``numpy.linalg.solve`` (LAPACK),
  and its positive-definiteness flag against the eigenvalues;
* ``_linalg.lu_factor6`` with ``lu_solve6`` and ``lu_solve6_t``: the pivoting LU and its two solves, against
  ``numpy.linalg.solve``, and its singularity flag;
* ``_kernels.rotate_left``: ``exp([phi]x) R`` with its Taylor-series coefficients below 0.1 rad and libm's
  ``sin``/``cos`` above, against SciPy's ``Rotation.from_rotvec``;
* ``_drivers.borrowed``: the array views without a reference count that the drivers hand the kernels.

Each also runs as a SIMD block whose lanes take different branches, and must give each lane's one-sample
result bit for bit (the rule of ``tests/test_lanes.py``).
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
from numba import njit
from scipy.spatial.transform import Rotation

from stewart_uq import _kernels as K
from stewart_uq import _linalg as LA
from stewart_uq._drivers import borrowed, keep_alive
from stewart_uq._lanes import LANES, fma, ld, select, st


@njit(error_model="numpy")
def _fma3(wk):  # type: ignore[no-untyped-def]
    st(wk, 3, fma(ld(wk, 0), ld(wk, 1), ld(wk, 2)))
    st(wk, 4, fma(ld(wk, 0), 0.1, -1))  # mixed with numbers (broadcast in a block)


def _exact_fma(a: float, b: float, c: float) -> float:
    # independent of the module's own Python form: the exact value, rounded to nearest-even by float()
    return float(Fraction(a) * Fraction(b) + Fraction(c))


def test_fma_rounds_once_like_exact_arithmetic() -> None:
    rng = np.random.default_rng(11)
    block = np.zeros((5, LANES))
    block[:3] = rng.normal(size=(3, LANES))
    # cancellation: c = -a b rounded, so that a b + c is the rounding error of the product (0 without fusion)
    block[2, :4] = -(block[0, :4] * block[1, :4])
    cols = [np.ascontiguousarray(block[:, k]) for k in range(LANES)]
    _fma3(block)
    for k in range(LANES):
        _fma3(cols[k])
        np.testing.assert_array_equal(block[:, k], cols[k])
        a, b, c = cols[k][:3]
        assert cols[k][3] == _exact_fma(a, b, c) == fma(a, b, c)
        assert cols[k][4] == _exact_fma(a, 0.1, -1.0)
    # the fused result keeps the product's rounding error where the unfused one gives exactly 0
    assert np.all(block[3, :4] != 0.0) and np.all(block[0, :4] * block[1, :4] + block[2, :4] == 0.0)


def _run_as_block_and_samples(kernel, mats, rhs, slots, ob):  # type: ignore[no-untyped-def]
    """``kernel`` on a block of ``LANES`` matrices (at slot 0, right-hand sides at ``ob``) and on each alone.

    Returns the block and the one-sample buffers, after checking that each lane has its one-sample bits.
    """
    block = np.zeros((slots, LANES))
    for k in range(LANES):
        block[:36, k] = mats[k].ravel()
        block[ob:ob + 6, k] = rhs[k]
    cols = [np.ascontiguousarray(block[:, k]) for k in range(LANES)]
    kernel(block)
    for k in range(LANES):
        kernel(cols[k])
        np.testing.assert_array_equal(block[:, k], cols[k])
    return block, cols


@njit(error_model="numpy")
def _ldl(wk):  # type: ignore[no-untyped-def]
    st(wk, 84, select(LA.ldl_solve6(wk, 0, 36, 72, 78), 1.0, 0.0))


def _spd(rng, scale=1.0):  # type: ignore[no-untyped-def]
    B = rng.normal(size=(6, 6))
    return scale * (B @ B.T + 0.5 * np.eye(6))


def test_ldl_solve_against_lapack_and_flags_indefinite() -> None:
    rng = np.random.default_rng(5)
    mats = [_spd(rng, s) for s in np.geomspace(1e-3, 1e3, LANES)]
    mats[3] = mats[3] - 2.0 * abs(np.linalg.eigvalsh(mats[3])).max() * np.outer(np.eye(6)[2], np.eye(6)[2])
    rhs = rng.normal(size=(LANES, 6))
    block, cols = _run_as_block_and_samples(_ldl, mats, rhs, 85, 72)
    for k in range(LANES):
        spd = bool(np.linalg.eigvalsh(mats[k]).min() > 0)
        assert (cols[k][84] == 1.0) == spd
        if spd:
            x = np.linalg.solve(mats[k], rhs[k])
            # LAPACK's LU and this L D L^T agree to the condition number times round-off
            tol = 1e-15 * np.linalg.cond(mats[k]) * 50
            assert np.max(np.abs(cols[k][78:84] - x)) <= tol * np.max(np.abs(x))
    assert not all(cols[k][84] == 1.0 for k in range(LANES))  # the indefinite one is flagged
    # in place (the factors over A, as the closed loop calls it): the same solution bits
    inplace = np.ascontiguousarray(block[:, 0])
    _ldl_inplace(inplace)
    np.testing.assert_array_equal(inplace[78:84], cols[0][78:84])


@njit(error_model="numpy")
def _ldl_inplace(wk):  # type: ignore[no-untyped-def]
    st(wk, 84, select(LA.ldl_solve6(wk, 0, 0, 72, 78), 1.0, 0.0))


@njit(error_model="numpy")
def _lu(wk):  # type: ignore[no-untyped-def]
    # A at 0 (factored in place), its row permutation at 36, b at 42, x = A^-1 b at 48, y = A^-T b at 54, regular? at 60
    ok = LA.lu_factor6(wk, 0, 36)
    LA.lu_solve6(wk, 0, 36, 42, 48)
    LA.lu_solve6_t(wk, 0, 36, 42, 54)
    st(wk, 60, select(ok, 1.0, 0.0))


@njit(error_model="numpy")
def _lu_inplace(wk):  # type: ignore[no-untyped-def]
    # as _lu, each solve in place: x over a copy of b at 48, y over a copy of b at 54
    LA.lu_factor6(wk, 0, 36)
    for i in range(6):
        st(wk, 48 + i, ld(wk, 42 + i))
        st(wk, 54 + i, ld(wk, 42 + i))
    LA.lu_solve6(wk, 0, 36, 48, 48)
    LA.lu_solve6_t(wk, 0, 36, 54, 54)


def test_lu_solves_against_lapack_and_flags_singular() -> None:
    # lanes that pivot differently (a permuted matrix swaps rows at other columns than a random one; a column
    # with zeros below its pivot gives zero multipliers in that lane only: the masked row update), a singular
    # matrix (rank 5) and a zero matrix, which are flagged
    rng = np.random.default_rng(8)
    mats = [rng.normal(size=(6, 6)) * s for s in np.geomspace(1e-2, 1e2, LANES)]
    mats[1] = np.eye(6)[[3, 0, 5, 1, 4, 2]] @ (np.triu(rng.normal(size=(6, 6))) + 4.0 * np.eye(6))
    mats[2][1:, 0] = 0.0  # the first column's multipliers are zero in this lane only
    mats[2][0, 0] = 5.0
    mats[3][:, 4] = mats[3][:, 0] - 2.0 * mats[3][:, 2]
    mats[4] = np.zeros((6, 6))
    rhs = rng.normal(size=(LANES, 6))
    _, cols = _run_as_block_and_samples(_lu, mats, rhs, 61, 42)
    # in place (x over b): the same bits as into another slot (each lane of the block checked against its
    # sample alone by the helper)
    _, cols_in = _run_as_block_and_samples(_lu_inplace, mats, rhs, 61, 42)
    for k in range(LANES):
        np.testing.assert_array_equal(cols_in[k][48:60], cols[k][48:60])
    for k in range(LANES):
        regular = k not in (3, 4)
        assert (cols[k][60] == 1.0) == regular
        if k != 4:  # a singular matrix's solves stay finite (not the zero matrix's: nothing to scale a pivot by)
            assert np.all(np.isfinite(cols[k][48:60]))
        if regular:
            # LAPACK's LU (numpy.linalg.solve) agrees to the condition number times round-off
            tol = 1e-15 * np.linalg.cond(mats[k]) * 50
            x, y = np.linalg.solve(mats[k], rhs[k]), np.linalg.solve(mats[k].T, rhs[k])
            assert np.max(np.abs(cols[k][48:54] - x)) <= tol * np.max(np.abs(x))
            assert np.max(np.abs(cols[k][54:60] - y)) <= tol * np.max(np.abs(y))


@njit(error_model="numpy")
def _rot(wk):  # type: ignore[no-untyped-def]
    K.rotate_left(wk, 0, 9, 12)


def test_rotate_left_both_branches_against_scipy() -> None:
    rng = np.random.default_rng(9)
    # angles on both sides of the series' bound (0.1 rad), down to 0 and up to nearly pi
    angles = np.array([0.0, 1e-12, 1e-6, 1e-3, 0.03, 0.0999, 0.1001, 0.5, 1.0, 2.0, 3.1, 1e-4, 0.07, 0.2, 1e-9,
                       0.09999999])
    angles = np.resize(angles, LANES)
    axes = rng.normal(size=(LANES, 3))
    axes /= np.linalg.norm(axes, axis=1)[:, None]
    phi = axes * angles[:, None]
    R0 = Rotation.random(LANES, random_state=4).as_matrix()
    block = np.zeros((21, LANES))
    block[:9] = R0.reshape(LANES, 9).T
    block[9:12] = phi.T
    cols = [np.ascontiguousarray(block[:, k]) for k in range(LANES)]
    _rot(block)
    for k in range(LANES):
        _rot(cols[k])
        np.testing.assert_array_equal(block[:, k], cols[k])
        want = Rotation.from_rotvec(phi[k]).as_matrix() @ R0[k]
        # the Taylor series (first term left out < 2e-22) and libm agree with SciPy to round-off
        assert np.max(np.abs(cols[k][12:21].reshape(3, 3) - want)) < 2e-15
    # the series branch alone (every lane below 0.1 rad) gives the same bits per lane as the mixed block
    small = np.flatnonzero(angles < 0.1)
    blk2 = np.repeat(block[:, small[:1]], LANES, axis=1)
    _rot(blk2)
    np.testing.assert_array_equal(blk2[:, 0], block[:, small[0]])


@njit
def _borrow_roundtrip(n):  # type: ignore[no-untyped-def]
    own = np.zeros(n)
    view = borrowed(own)
    for i in range(n):
        view[i] = 2.0 * i  # written through the view, seen in the owner
    same = view.ctypes.data == own.ctypes.data and view.shape[0] == n
    keep_alive(own)
    return own, same


def test_borrowed_view_shares_the_data_and_keeps_the_owner() -> None:
    # _drivers.borrowed: the kernels' calls get views without a reference count (no atomic instructions); the data
    # are the owner's, which the driver keeps alive with keep_alive past the last use of the view
    import sys

    own, same = _borrow_roundtrip(1000)
    assert same
    np.testing.assert_array_equal(own, 2.0 * np.arange(1000))
    assert sys.getrefcount(own) == 2  # the returned owner is an ordinary array (this name and getrefcount's argument)

    @njit
    def _no_meminfo(a):  # type: ignore[no-untyped-def]
        return borrowed(a)

    # a borrowed view returned to Python has no owner of its own: numpy sees an array that does not own its data
    b = _no_meminfo(own)
    assert not b.flags.owndata and b.base is None
