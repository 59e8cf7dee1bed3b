"""Time of one call of the model terms (``_kernels.model_terms``: mass matrix, bias, u, leg rates) alone.

At a state near home (the paper's robot, a twist of about 0.1 m/s and 0.2 rad/s), many calls inside one
compiled loop, best of seven repeats in ns per call: a SIMD block of ``LANES`` samples, a pair view (one
sample's plant and controller model side by side, as the closed loop calls it) and one sample alone.  The
machine probe of ``probe.py`` is printed before and after.

With ``--asm``, also the machine code of the compiled ``_kernels._model_terms`` for each of the three kinds,
counted by mnemonic (numba's ``inspect_asm``; static counts: the loop over the legs appears once): all
instructions, the floating-point arithmetic, and those that load from or store to the stack (register spills).
That compiles the kernels anew into a temporary ``NUMBA_CACHE_DIR`` in a child process (about a minute), as code
loaded from the cache has no assembly to show.

    PYTHONPATH=src python benchmarks/bench_terms.py [--calls 200000] [--asm]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
from numba import njit

from probe import machine_probe  # this folder's probe.py
from stewart_uq import RobotParameters
from stewart_uq import _kernels as K
from stewart_uq._lanes import LANES, _aligned_block, pair
from stewart_uq._packing import PACK_SIZE, pack

# slots of the work buffer: pose p, R, then v, w, the leg block, M, eta, u, ldot
OP, OR, OV, OW, OL = 0, 3, 12, 15, 18
OM = OL + K.LEG_SIZE
OE, OU, OLD = OM + 36, OM + 42, OM + 48
SLOTS = OLD + 6


@njit
def _loop(pk, wk, n):  # type: ignore[no-untyped-def]
    # n calls of one sample at a velocity nudged each time (so that no call can be skipped)
    acc = 0.0
    for r in range(n):
        wk[OV] = 0.1 + r * 1e-12
        K.model_terms(pk, 0, wk, OR, OV, OW, OL, OM, OE, OU, OLD)
        acc += wk[OM]
    return acc


@njit
def _loop_block(pk, wk, n):  # type: ignore[no-untyped-def]
    acc = 0.0
    for r in range(n):
        for lane in range(wk.shape[1]):
            wk[OV, lane] = 0.1 + r * 1e-12
        K.model_terms(pk, 0, wk, OR, OV, OW, OL, OM, OE, OU, OLD)
        acc += wk[OM, 0]
    return acc


@njit
def _loop_pair(pk, wk, wk2, n):  # type: ignore[no-untyped-def]
    acc = 0.0
    for r in range(n):
        wk[OV] = 0.1 + r * 1e-12
        K.model_terms(pair(pk, 0, pk, 0), 0, pair(wk, 0, wk2, 0), OR, OV, OW, OL, OM, OE, OU, OLD)
        acc += wk[OM]
    return acc


@njit
def _legs(pk, wk):  # type: ignore[no-untyped-def]
    K.legs(pk, 0, wk, OP, OR, OL)


def _best_ns(f, args, n: int) -> float:  # type: ignore[no-untyped-def]
    f(*args, 10)  # compile
    best = np.inf
    for _ in range(7):
        t0 = time.perf_counter()
        f(*args, n)
        best = min(best, time.perf_counter() - t0)
    return best / n * 1e9


_ASM = r"""
import re
import stewart_uq as su
from stewart_uq import _kernels as K
from stewart_uq.trajectory import Circle
nominal = su.RobotParameters.paper()
plants = su.sample(su.UncertaintyModel.paper(), 16, seed=1).params
su.simulate(Circle(vmax=0.6), plants, controller_model=nominal, record_pose=False, parallel=False)  # a block
su.simulate(Circle(vmax=0.6), plants.sample(0), controller_model=nominal, record_pose=False)  # one, a pair
for sig in K._model_terms.signatures:
    lines = [x.strip() for x in K._model_terms.inspect_asm(sig).splitlines()]
    lines = [x for x in lines if x and not x.startswith((".", "#")) and not x.endswith(":")]
    def n(pat):
        return sum(1 for x in lines if re.match(pat, x))
    kind = "pair" if str(sig[0]).startswith("Tuple") else ("block" if "2d" in str(sig[2]) else "one sample")
    print(f"{kind:10s}: {len(lines)} instructions; FMA {n(r'vf(n)?m(add|sub)')}, multiplications {n(r'vmul')}, "
          f"additions/subtractions {n(r'v(add|sub)[ps]d')}, divisions {n(r'vdiv')}; on the stack "
          f"{sum(1 for x in lines if '(%rsp)' in x)}")
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--calls", type=int, default=200_000, help="calls per repeat")
    ap.add_argument("--asm", action="store_true", help="also count the compiled machine code (about a minute)")
    args = ap.parse_args()
    pk = np.ascontiguousarray(pack(RobotParameters.paper())[0])
    wk = np.zeros(SLOTS)
    wk[OP:OP + 3] = [0.01, -0.02, 0.5]
    wk[OR:OR + 9] = np.eye(3).ravel()
    wk[OV:OV + 3] = [0.1, 0.05, -0.02]
    wk[OW:OW + 3] = [0.2, -0.1, 0.05]
    _legs(pk, wk)
    pkb = _aligned_block(PACK_SIZE)
    pkb[:] = pk[:, None]
    wkb = _aligned_block(SLOTS)
    wkb[:] = wk[:, None]
    before = machine_probe()
    block = _best_ns(_loop_block, (pkb, wkb), args.calls)
    two = _best_ns(_loop_pair, (pk, wk.copy(), wk.copy()), args.calls)
    one = _best_ns(_loop, (pk, wk.copy()), args.calls)
    print(f"ns per call of model_terms (best of 7 x {args.calls}); probe before/after {before:.1f}/"
          f"{machine_probe():.1f} ms")
    print(f"a block of {LANES}: {block:7.1f} ns ({block / LANES:6.1f} ns per sample)")
    print(f"a pair:       {two:7.1f} ns ({two / 2:6.1f} ns per sample)")
    print(f"one sample:   {one:7.1f} ns")
    if args.asm:
        with tempfile.TemporaryDirectory(prefix="numba-cache-") as d:
            r = subprocess.run([sys.executable, "-c", _ASM], env=dict(os.environ, NUMBA_CACHE_DIR=d),
                               capture_output=True, text=True, check=True)
        print("machine code of _kernels._model_terms (static counts):")
        print(r.stdout.rstrip())


if __name__ == "__main__":
    main()
