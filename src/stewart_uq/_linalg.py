"""6x6 linear algebra of the kernels, in the lanes style: one source for one sample and for a SIMD block.

Pivoting LU factorisation with its two triangular solves (``A x = b`` and
``A^T x = b``) and a symmetric positive definite solve (``L D L^T``), on 6x6 matrices stored row-major in a
work buffer (``A[r, c]`` at ``o + 6 r + c``; the row permutation of the pivoting, as floats, at its
own offset: ``perm[i]``, the row of ``A`` that ended in row ``i``).  The factors keep the reciprocals of their diagonal on it
(``1 / U[k, k]``, ``1 / D[k]``), so that the solves multiply instead of
dividing: a division costs several multiplications and sits on the
solves' dependency chains, as would the six row exchanges of a vector one after the other: the solves
gather ``b`` through the permutation (and scatter ``x``), six independent loads (stores).  They touch the
buffer only through :mod:`stewart_uq._lanes` (``ld``/``st``, ``ld_at``/``st_at``, ``select``, ``swap_slots``,
masks), so each compiles for one
sample (1-D buffer) and for a block of ``LANES`` samples ((slots, LANES)
buffer) with the same bits per sample.  A (near) singular matrix is reported
per sample (false), never raised: its solves stay finite (except a zero matrix's, which have no scale
to replace a tiny pivot by).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._lanes import (
    INLINE,
    JIT,
    all_,
    any_,
    fma,
    ld,
    ld_at,
    like,
    mand,
    mnot,
    mor,
    select,
    st,
    st_at,
    swap_slots,
)

#: Relative pivot size below which a 6x6 matrix is treated as singular.
SINGULAR_TOL = 1e-10

@njit(inline="always", **JIT)
def _exchange_rows(wk, o, opiv, k, p):  # type: ignore[no-untyped-def]
    """Exchange row ``k`` of the matrix at ``o`` and its entry of the permutation at ``opiv`` with row ``p``.

    One branch per candidate row, each exchanging rows at addresses known without ``p``: the pivoting of a
    closed loop's Jacobians repeats from one factorisation to the next, so the processor predicts the branch
    and goes on with the exchange and the elimination while the pivot search that decides it is still running,
    where an exchange at the address ``o + 6 p`` would wait for it.  A block whose lanes pivot differently
    exchanges lane by lane.
    """
    for c in range(k + 1, 6):
        if all_(p == float(c)):
            swap_slots(wk, o + 6 * k, o + 6 * c, 6)
            swap_slots(wk, opiv + k, opiv + c, 1)
            return
    if not all_(p == float(k)):
        swap_slots(wk, o + 6 * k, o + 6 * p, 6)
        swap_slots(wk, opiv + k, opiv + p, 1)


@njit(inline="always", **JIT)
def _lu_step(wk, o, opiv, k, scale):  # type: ignore[no-untyped-def]
    """Column ``k`` of :func:`lu_factor6` (pivot search, row swap, elimination); true where the pivot is fine.

    :func:`_lu_factor6` calls it in a loop over ``k``.
    """
    p = like(wk, float(k))
    big = abs(ld(wk, o + 7 * k))
    for i in range(k + 1, 6):
        v = abs(ld(wk, o + 6 * i + k))
        m = v > big
        big = select(m, v, big)
        p = select(m, float(i), p)
    tiny = mor(big <= SINGULAR_TOL * scale, mnot(big == big))
    _exchange_rows(wk, o, opiv, k, p)  # rows k and p, and their original rows
    pv = ld(wk, o + 7 * k)
    if any_(tiny):
        # a tiny pivot is replaced by +-SINGULAR_TOL * scale (the solves stay finite); a branch, so that the
        # reciprocal of a regular pivot need not wait for the search either
        bigt = SINGULAR_TOL * scale
        pv = select(tiny, select(pv >= 0, bigt, -bigt), pv)
    inv = 1.0 / pv
    st(wk, o + 7 * k, inv)  # the solves multiply by it
    for i in range(k + 1, 6):
        f = ld(wk, o + 6 * i + k) * inv
        st(wk, o + 6 * i + k, f)
        nz = f != 0.0
        if all_(nz):  # the usual case; else some samples skip the update of row i
            for j in range(k + 1, 6):
                st(wk, o + 6 * i + j, fma(-f, ld(wk, o + 6 * k + j), ld(wk, o + 6 * i + j)))
        elif any_(nz):
            for j in range(k + 1, 6):
                aij = ld(wk, o + 6 * i + j)
                st(wk, o + 6 * i + j, select(nz, fma(-f, ld(wk, o + 6 * k + j), aij), aij))
    return mnot(tiny)


@njit(**INLINE)
def _row_max(wk, o):  # type: ignore[no-untyped-def]
    """The largest ``|A[r, c]|`` of the six slots from ``o``, NaN counted as 0, by a pairwise reduction."""
    a0, a1, a2 = abs(ld(wk, o)), abs(ld(wk, o + 1)), abs(ld(wk, o + 2))
    a3, a4, a5 = abs(ld(wk, o + 3)), abs(ld(wk, o + 4)), abs(ld(wk, o + 5))
    # max(a, b) is b if b > a else a (numba's rule, and _lanes' for lanes): max(0, NaN) is 0
    z = like(wk, 0.0)
    return max(max(max(z, a0), max(z, a1)), max(max(max(z, a2), max(z, a3)), max(max(z, a4), max(z, a5))))


@njit(inline="always", **JIT)
def _lu_scale(wk, o):  # type: ignore[no-untyped-def]
    """The largest ``|entry|`` of the 6x6 matrix at ``o`` (NaN counted as 0), by a pairwise reduction.

    6 dependent steps instead of a scan of 36, which the first pivot's test (and so the whole factorisation)
    waited for.  The same value as the scan: a maximum of numbers >= 0 is exact whatever the order, and a NaN
    entry counts as 0 as the scan's ``v > scale`` ignored it.
    """
    r0 = _row_max(wk, o)
    r1 = _row_max(wk, o + 6)
    r2 = _row_max(wk, o + 12)
    r3 = _row_max(wk, o + 18)
    r4 = _row_max(wk, o + 24)
    r5 = _row_max(wk, o + 30)
    return max(max(max(r0, r1), max(r2, r3)), max(r4, r5))


@njit(**JIT)
def _lu_factor6(wk, o, opiv):  # type: ignore[no-untyped-def]
    """In-place LU factorisation with partial pivoting of the 6x6 matrix at ``o``, row permutation at ``opiv``.

    On return: ``L`` (unit diagonal, not stored) below the diagonal, ``U`` above it, and ``1 / U[k, k]`` on it;
    ``P A = L U`` with ``(P b)_i = b[perm_i]``, ``perm`` (6, as floats) at ``opiv``.

    Returns false (per sample) when the matrix is (near) singular: a zero
    matrix, or a pivot below ``SINGULAR_TOL`` times the largest entry.
    The six column steps run in a loop (one inlined copy of :func:`_lu_step`).  Unrolled by hand (six copies)
    they took about 5 s more to compile for each kind, for a block's factorisation 0-6 % faster and one
    sample's about 60 ns (of 250) faster: within the noise of a closed loop (``benchmarks/bench_linalg.py``,
    BENCHMARKS.md "Compile time of the install").  The same operations in the same order either way: the same bits.
    """
    scale = _lu_scale(wk, o)
    ok = scale > 0.0
    for k in range(6):
        st(wk, opiv + k, float(k))
    for k in range(6):
        ok = mand(ok, _lu_step(wk, o, opiv, k, scale))
    return ok


@njit(inline="always", **JIT)
def lu_factor6(wk, o, opiv):  # type: ignore[no-untyped-def]
    """Call :func:`_lu_factor6` with its offsets typed int64 (one compiled kernel for every call site)."""
    return _lu_factor6(wk, np.int64(o), np.int64(opiv))


@njit(**INLINE)
def _lu_solve6(wk, o, opiv, ob, ox):  # type: ignore[no-untyped-def]
    """Solve ``A x = b`` from :func:`lu_factor6` at ``o``; ``b`` at ``ob``, ``x`` at ``ox`` (may be ``ob``)."""
    # P b, (P b)_i = b[perm_i]: six independent loads (all read before any is written: x may be b)
    b0 = ld_at(wk, ob, ld(wk, opiv))
    b1 = ld_at(wk, ob, ld(wk, opiv + 1))
    b2 = ld_at(wk, ob, ld(wk, opiv + 2))
    b3 = ld_at(wk, ob, ld(wk, opiv + 3))
    b4 = ld_at(wk, ob, ld(wk, opiv + 4))
    b5 = ld_at(wk, ob, ld(wk, opiv + 5))
    st(wk, ox, b0)
    st(wk, ox + 1, b1)
    st(wk, ox + 2, b2)
    st(wk, ox + 3, b3)
    st(wk, ox + 4, b4)
    st(wk, ox + 5, b5)
    for i in range(1, 6):
        acc = ld(wk, ox + i)
        for j in range(i):
            acc = fma(-ld(wk, o + 6 * i + j), ld(wk, ox + j), acc)
        st(wk, ox + i, acc)
    for i in range(5, -1, -1):
        acc = ld(wk, ox + i)
        for j in range(i + 1, 6):
            acc = fma(-ld(wk, o + 6 * i + j), ld(wk, ox + j), acc)
        st(wk, ox + i, acc * ld(wk, o + 7 * i))


@njit(inline="always", **JIT)
def lu_solve6(wk, o, opiv, ob, ox):  # type: ignore[no-untyped-def]
    """Call :func:`_lu_solve6` with its offsets typed int64 (one compiled kernel for every call site)."""
    i8 = np.int64
    _lu_solve6(wk, i8(o), i8(opiv), i8(ob), i8(ox))


@njit(**INLINE)
def _lu_solve6_t(wk, o, opiv, ob, ox):  # type: ignore[no-untyped-def]
    """Solve ``A^T x = b`` from :func:`lu_factor6` at ``o``; ``b`` at ``ob``, ``x`` at ``ox`` (may be ``ob``)."""
    for i in range(6):
        st(wk, ox + i, ld(wk, ob + i))
    for i in range(6):  # U^T z = b
        acc = ld(wk, ox + i)
        for j in range(i):
            acc = fma(-ld(wk, o + 6 * j + i), ld(wk, ox + j), acc)
        st(wk, ox + i, acc * ld(wk, o + 7 * i))
    for i in range(5, -1, -1):  # L^T y = z
        acc = ld(wk, ox + i)
        for j in range(i + 1, 6):
            acc = fma(-ld(wk, o + 6 * j + i), ld(wk, ox + j), acc)
        st(wk, ox + i, acc)
    # x = P^T y, x[perm_i] = y_i: six independent stores of the values read before
    y0, y1, y2 = ld(wk, ox), ld(wk, ox + 1), ld(wk, ox + 2)
    y3, y4, y5 = ld(wk, ox + 3), ld(wk, ox + 4), ld(wk, ox + 5)
    st_at(wk, ox, ld(wk, opiv), y0)
    st_at(wk, ox, ld(wk, opiv + 1), y1)
    st_at(wk, ox, ld(wk, opiv + 2), y2)
    st_at(wk, ox, ld(wk, opiv + 3), y3)
    st_at(wk, ox, ld(wk, opiv + 4), y4)
    st_at(wk, ox, ld(wk, opiv + 5), y5)


@njit(inline="always", **JIT)
def lu_solve6_t(wk, o, opiv, ob, ox):  # type: ignore[no-untyped-def]
    """Call :func:`_lu_solve6_t` with its offsets typed int64 (one compiled kernel for every call site)."""
    i8 = np.int64
    _lu_solve6_t(wk, i8(o), i8(opiv), i8(ob), i8(ox))


@njit(**JIT)
def lu_solve6_t_called(wk, o, opiv, ob, ox):  # type: ignore[no-untyped-def]
    """:func:`lu_solve6_t` as a called function that LLVM need not inline, for a rare path (less code).

    Its offsets must be int64 (one compiled kernel for every call site).
    """
    _lu_solve6_t(wk, o, opiv, ob, ox)


@njit(**INLINE)
def _ldl_step(wk, oA, oC, j):  # type: ignore[no-untyped-def]
    """Column ``j`` of :func:`_ldl_factor6`; ``D[j] > 0``?  Once inlined (by LLVM) with a constant
    ``j``, its loops unroll: a block's solve ran 13 % slower as a loop over ``j``.

    ``C`` holds ``W = L D`` below the diagonal, ``L`` itself above it (``L[i, k]`` at ``C[k, i]``) and ``1 / D``
    on it.
    """
    d = ld(wk, oA + 7 * j)
    for k in range(j):
        ljk = ld(wk, oC + 6 * j + k) * ld(wk, oC + 7 * k)  # L[j, k] = W[j, k] / D[k]
        st(wk, oC + 6 * k + j, ljk)
        d = fma(-ld(wk, oC + 6 * j + k), ljk, d)
    st(wk, oC + 7 * j, 1.0 / d)
    for i in range(j + 1, 6):
        acc = ld(wk, oA + 6 * i + j)
        for k in range(j):
            acc = fma(-ld(wk, oC + 6 * i + k), ld(wk, oC + 6 * k + j), acc)
        st(wk, oC + 6 * i + j, acc)
    return d > 0.0


@njit(**JIT)
def _ldl_factor6(wk, oA, oC):  # type: ignore[no-untyped-def]
    """The ``L D L^T`` factors of the symmetric 6x6 ``A`` at ``oA`` (lower triangle read), written at ``oC``
    (layout in :func:`_ldl_step`; ``oC`` may be ``oA``).  Returns false (per sample) if ``A`` is not positive
    definite (a ``D[j] <= 0``, or NaN).  Unlike Cholesky, no square roots: one division per column.
    """
    i8 = np.int64  # one compiled step for the six calls (a literal j would compile one per value)
    ok = _ldl_step(wk, oA, oC, i8(0))
    ok = mand(ok, _ldl_step(wk, oA, oC, i8(1)))
    ok = mand(ok, _ldl_step(wk, oA, oC, i8(2)))
    ok = mand(ok, _ldl_step(wk, oA, oC, i8(3)))
    ok = mand(ok, _ldl_step(wk, oA, oC, i8(4)))
    ok = mand(ok, _ldl_step(wk, oA, oC, i8(5)))
    return ok


@njit(**INLINE)
def _ldl_subst6(wk, oC, ob, ox):  # type: ignore[no-untyped-def]
    """Solve ``A x = b`` from the factors of :func:`_ldl_factor6` at ``oC``; ``b`` at ``ob``, ``x`` at ``ox``."""
    for i in range(6):  # L y = b
        acc = ld(wk, ob + i)
        for k in range(i):
            acc = fma(-ld(wk, oC + 6 * k + i), ld(wk, ox + k), acc)
        st(wk, ox + i, acc)
    for i in range(5, -1, -1):  # L^T x = D^-1 y
        acc = ld(wk, ox + i) * ld(wk, oC + 7 * i)
        for k in range(i + 1, 6):
            acc = fma(-ld(wk, oC + 6 * i + k), ld(wk, ox + k), acc)
        st(wk, ox + i, acc)


@njit(**JIT)
def _ldl_solve6(wk, oA, oC, ob, ox):  # type: ignore[no-untyped-def]
    """Solve ``A x = b`` for symmetric positive definite 6x6 ``A`` by ``A = L D L^T``.

    ``A`` at ``oA`` (lower triangle read), its factors written at ``oC``
    (layout in :func:`_ldl_step`), ``b`` at ``ob``, ``x`` at ``ox``.
    Returns false (per sample) if ``A`` is not positive definite (a
    ``D[j] <= 0``, or NaN; ``x`` is then meaningless): :func:`ldl_factor6`, then :func:`ldl_subst6`.
    """
    ok = _ldl_factor6(wk, oA, oC)
    _ldl_subst6(wk, oC, ob, ox)
    return ok


@njit(inline="always", **JIT)
def ldl_factor6(wk, oA, oC):  # type: ignore[no-untyped-def]
    """Call :func:`_ldl_factor6` with its offsets typed int64 (one compiled kernel for every call site)."""
    return _ldl_factor6(wk, np.int64(oA), np.int64(oC))


@njit(inline="always", **JIT)
def ldl_subst6(wk, oC, ob, ox):  # type: ignore[no-untyped-def]
    """Call :func:`_ldl_subst6` with its offsets typed int64 (one compiled kernel for every call site)."""
    _ldl_subst6(wk, np.int64(oC), np.int64(ob), np.int64(ox))


@njit(inline="always", **JIT)
def ldl_solve6(wk, oA, oC, ob, ox):  # type: ignore[no-untyped-def]
    """Call :func:`_ldl_solve6` with its offsets typed int64 (one compiled kernel for every call site)."""
    return _ldl_solve6(wk, np.int64(oA), np.int64(oC), np.int64(ob), np.int64(ox))
