"""Time of one 6x6 factorisation of the kernels (``_linalg``), for one sample and for a SIMD block.

Factorises a fixed matrix (refreshed before each factorisation, as the closed loop refreshes its Jacobian and
mass matrix) many times inside one compiled loop and reports the best of seven repeats in ns per call: the LU
with partial pivoting (``lu_factor6``) of a random matrix and the ``L D L^T`` solve (``ldl_solve6``) of a
symmetric positive definite one.  A block factorises ``LANES`` matrices per call; its buffer is aligned as the
drivers align theirs.

    PYTHONPATH=src python benchmarks/bench_linalg.py [--calls 200000]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from numba import njit

from stewart_uq import _linalg as LA
from stewart_uq._lanes import LANES, _aligned_block, all_, st


@njit
def _loop(wk, a, n, ldl):  # type: ignore[no-untyped-def]
    # n factorisations of the matrix a (refreshed each time): the LU, or with ldl the L D L^T solve of b = 1
    regular = 0
    for r in range(n):
        for i in range(36):
            st(wk, i, a[i] + r * 1e-9)
        if ldl:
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


def _best_ns(wk: np.ndarray, a: np.ndarray, calls: int, ldl: bool) -> float:
    _loop(wk, a, 10, ldl)  # compile
    best = np.inf
    for _ in range(7):
        t0 = time.perf_counter()
        _loop(wk, a, calls, ldl)
        best = min(best, time.perf_counter() - t0)
    return best / calls * 1e9


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--calls", type=int, default=200_000, help="factorisations per repeat")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    lu = rng.standard_normal(36)
    b = rng.standard_normal((6, 6))
    spd = (b @ b.T + 6.0 * np.eye(6)).ravel()
    print(f"ns per call (best of 7 x {args.calls}); a block holds LANES = {LANES} samples")
    for name, a, ldl in (("lu_factor6", lu, False), ("ldl_solve6", spd, True)):
        one = _best_ns(np.zeros(100), a, args.calls, ldl)
        block = _best_ns(_block(100), a, args.calls, ldl)
        print(f"{name}: one sample {one:7.1f} ns, a block {block:7.1f} ns ({block / LANES:6.1f} ns per sample)")


if __name__ == "__main__":
    main()
