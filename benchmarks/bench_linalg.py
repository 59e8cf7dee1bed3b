"""Time of one 6x6 factorisation of the kernels (``_linalg``), for one sample and for a SIMD block.

Factorises a fixed matrix (refreshed before each factorisation, as the closed loop refreshes its Jacobian and
mass matrix) many times inside one compiled loop and reports the best of seven repeats in ns per call: the LU
with partial pivoting (``lu_factor6``) of a random matrix and the ``L D L^T`` solve (``ldl_solve6``) of a
symmetric positive definite one; the LU also chained (each refreshed matrix waits for the factorisation
before, as the closed loop's solves wait for it: its latency, where the unchained loop lets the processor
overlap one factorisation with the next).  Also the LU's two triangular solves (``lu_solve6_t`` then ``lu_solve6``, as
the controller's twist and force solves follow each other), chained: each solve starts from the previous one's
result, so the figure is their latency, which is what a closed-loop stage waits for (of an orthogonal matrix:
the chained vector keeps its norm).  A block works on ``LANES`` matrices per call; its buffer is aligned as the
drivers align theirs.  The machine probe of ``probe.py`` is printed before and after each line's timings.

    PYTHONPATH=src python benchmarks/bench_linalg.py [--calls 200000]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from numba import njit

from probe import machine_probe  # this folder's probe.py
from stewart_uq import _linalg as LA
from stewart_uq._lanes import LANES, _aligned_block, all_, ld, st

LU, LDL, SOLVES, LU_CHAINED = 0, 1, 2, 3


@njit
def _loop(wk, a, n, kind):  # type: ignore[no-untyped-def]
    # n factorisations of the matrix a (refreshed each time): the LU, or the L D L^T solve of b = 1; or n pairs
    # of chained LU solves of the matrix a factored once
    regular = 0
    if kind == SOLVES:
        for i in range(36):
            st(wk, i, a[i])
        regular += all_(LA.lu_factor6(wk, 0, 40))
        for i in range(6):
            st(wk, 80 + i, 1.0 + i)
        for _ in range(n):
            LA.lu_solve6_t(wk, 0, 40, 80, 90)
            LA.lu_solve6(wk, 0, 40, 90, 80)
        return regular
    for r in range(n):
        if kind == LU_CHAINED:
            # the refreshed matrix waits for the last reciprocal pivot of the factorisation before (times 0)
            dep = 0.0 * ld(wk, 35)
            for i in range(36):
                st(wk, i, a[i] + r * 1e-9 + dep)
        else:
            for i in range(36):
                st(wk, i, a[i] + r * 1e-9)
        if kind == LDL:
            for i in range(6):
                st(wk, 80 + i, 1.0)
            ok = all_(LA.ldl_solve6(wk, 0, 40, 80, 90))
        else:
            ok = all_(LA.lu_factor6(wk, 0, 40))
        regular += ok
    return regular


def _block(slots: int) -> np.ndarray:
    """A zero ``(slots, LANES)`` block, aligned as the drivers align theirs (``_lanes._aligned_block``)."""
    blk = _aligned_block(slots)
    blk[:] = 0.0
    return blk


def _best_ns(wk: np.ndarray, a: np.ndarray, calls: int, kind: int) -> float:
    _loop(wk, a, 10, kind)  # compile
    best = np.inf
    for _ in range(7):
        t0 = time.perf_counter()
        _loop(wk, a, calls, kind)
        best = min(best, time.perf_counter() - t0)
    return best / calls * 1e9


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--calls", type=int, default=200_000, help="factorisations (pairs of solves) per repeat")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    lu = rng.standard_normal(36)
    b = rng.standard_normal((6, 6))
    spd = (b @ b.T + 6.0 * np.eye(6)).ravel()
    orth = np.linalg.qr(rng.standard_normal((6, 6)))[0].ravel()
    print(f"ns per call (best of 7 x {args.calls}); a block holds LANES = {LANES} samples")
    for name, a, kind in (("lu_factor6", lu, LU), ("lu_factor6, chained", lu, LU_CHAINED),
                          ("ldl_solve6", spd, LDL), ("lu_solve6_t + lu_solve6, chained", orth, SOLVES)):
        before = machine_probe()
        one = _best_ns(np.zeros(100), a, args.calls, kind)
        block = _best_ns(_block(100), a, args.calls, kind)
        print(f"{name}: one sample {one:7.1f} ns, a block {block:7.1f} ns ({block / LANES:6.1f} ns per sample); "
              f"probe before/after {before:.1f}/{machine_probe():.1f} ms")


if __name__ == "__main__":
    main()
