"""Compile the batched closed loop ahead of a study, on two cores when numba's cache is cold.

numba compiles each kernel on its first use and keeps the machine code in its
on-disk cache (:mod:`stewart_uq._compile_cache`), so only a first run pays:
about 30 s on one core for the kernels of a batched study (the rest of the
machine idle), and ~13 s more for the one-sample path.  :func:`warm_up` splits
that work over two processes.  For a study, a helper process compiles the
forward kinematics (the Newton solver and the LU factorisation, ~10 s) while
this process compiles the reference kinematics and the dynamics terms
(~10 s); then this process compiles the closed loop itself, which loads the
helper's kernels from the cache instead of compiling them again.  With the
one-sample path (``single``), the helper compiles the reference kinematics and
then the one-sample path, while this process compiles the SIMD forward
kinematics, dynamics and closed loop (loading the reference kinematics the
helper compiled first).  On a warm cache it only loads (well under a second)
and starts no helper.

Each group compiles through the same calls a study makes, so the compiled
signatures are the production ones; ``tests/test_warmup.py`` checks that after
:func:`warm_up` on an empty cache a batched simulation compiles nothing.

    python -m stewart_uq.warmup [GROUP ...]  # GROUP: fk, dynamics, loop, single (default: as warm_up)
    python -m stewart_uq.warmup --precompile DEST  # warm_up(single=True), then a copy of the cache into DEST

``setup.py`` runs the second form when the package is built (``pip install .``), so that an installed
package brings its kernels compiled (:mod:`stewart_uq._compile_cache`).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit

from . import _closedloop as CL
from . import _compile_cache
from . import _drivers as D
from . import _kernels as K
from . import _linalg as LA
from ._lanes import LANES
from ._packing import PACK_SIZE

__all__ = ["WarmUp", "cache_is_cold", "warm_up"]

#: Longest wait for the helper process [s] (beyond it this process compiles what is missing itself).
HELPER_TIMEOUT = 300.0


@dataclass(frozen=True)
class WarmUp:
    """What :func:`warm_up` did.

    Attributes
    ----------
    cold : bool
        The cache had no compiled closed loop at the start.
    helper : bool
        A helper process compiled part of the kernels.
    helper_ok : bool
        The helper finished without error (False if none ran).
    wall_time : float
        Wall time of :func:`warm_up` [s].
    """

    cold: bool
    helper: bool
    helper_ok: bool
    wall_time: float


def _cached_overloads(dispatcher: Any, blocks: bool | None = None) -> int:
    """Entries in a dispatcher's on-disk cache index (numba internals; -1 if they cannot be read).

    ``blocks``: count only the entries compiled for SIMD blocks (True) or for one sample (False), told by the
    driver's buffer prototype, its next-to-last argument.
    """
    try:
        keys = list(dispatcher._cache._cache_file._load_index())
        if blocks is None:
            return len(keys)
        return sum(1 for sig, *_ in keys if (getattr(sig[-2], "ndim", 1) == 2) == blocks)
    except Exception:  # another numba version, or caching unavailable
        return -1


def cache_is_cold() -> bool:
    """Whether numba's cache holds no compiled batched closed loop (a first run would compile)."""
    return _cached_overloads(CL.simulate.jit, blocks=True) == 0


@njit(cache=True, error_model="numpy")
def _dynamics_terms(pk, wk):  # type: ignore[no-untyped-def]
    # the closed loop's calls of the model terms and the L D L^T solve, with its argument types
    om = 15 + K.LEG_SIZE  # R, v, w, the leg block, then M, its factor, eta, u, ldot
    K.model_terms(pk, 0, wk, 0, 9, 12, 15, om, om + 72, om + 78, om + 84)
    LA.ldl_solve6(wk, om, om + 36, om + 72, om + 90)


def _plants(n: int) -> Any:
    from .uncertainty import UncertaintyModel, sample

    return sample(UncertaintyModel.paper(), n, seed=0).params


def compile_group(name: str) -> None:
    """Compile (or load) one group of kernels: ``"fk"``, ``"dynamics"`` or ``"loop"``."""
    from .kinematics import forward_kinematics, home_pose, leg_lengths
    from .params import RobotParameters
    from .simulation import DEFAULT_DT, _prepare, simulate
    from .trajectory import Circle

    nominal = RobotParameters.paper()

    if name == "fk":
        # SIMD forward kinematics (the plants' initial poses): Newton solver and LU factorisation
        plants = _plants(D.LANES_MIN)
        p, R = home_pose(plants)
        forward_kinematics(plants, np.asarray(leg_lengths(plants, p, R)))
    elif name == "dynamics":
        # reference and workspace check (leg lengths, Jacobian, leg motion), the dynamics terms
        _prepare(Circle(vmax=1.0), nominal, DEFAULT_DT, 4, 2, True)
        wk = np.zeros((256, LANES))
        wk[0] = wk[4] = wk[8] = 1.0  # R = I
        _dynamics_terms(np.zeros((PACK_SIZE, LANES)), wk)
    elif name == "loop":
        # the batched closed loop itself
        simulate(Circle(vmax=1.0), _plants(LANES), controller_model=nominal, t_end=2 * DEFAULT_DT,
                 workspace_check=False)
    elif name == "single":
        # the reference kinematics first (the batched path loads them from the cache when this runs in a
        # helper), then the one-sample path (fewer than _drivers.LANES_MIN plants): its own 1-D kernels
        _prepare(Circle(vmax=1.0), nominal, DEFAULT_DT, 4, 2, True)
        simulate(Circle(vmax=1.0), nominal, t_end=2 * DEFAULT_DT, workspace_check=False)
    else:
        raise ValueError(f"warm-up group = {name!r} is not one of 'fk', 'dynamics', 'loop', 'single'")


def warm_up(*, helper: bool | None = None, single: bool = False, progress: bool = False) -> WarmUp:
    """Compile, or load from numba's cache, the kernels of a batched study.

    Parameters
    ----------
    helper : bool, optional
        Compile part of the kernels in a helper process at the same time: the
        forward kinematics, or with ``single`` the reference kinematics and the
        one-sample path.  Default: when the cache is cold and the machine has
        more than one CPU.
    single : bool
        Also the one-sample path (a simulation of fewer than
        ``_drivers.LANES_MIN`` plants, 3 or 6, e.g. ``stewart-uq simulate``): ~13 s more work on a cold cache.
    progress : bool
        On a cold cache, say on stderr that the kernels are being compiled (and how long it took).

    Returns
    -------
    WarmUp
    """
    t0 = time.perf_counter()
    cold = cache_is_cold()
    if cold and progress:
        print(f"stewart-uq: compiling the numba kernels (once per machine and kernel version, about "
              f"{35 if single else 30} s on two cores) ...", file=sys.stderr, flush=True)
    if helper is None:
        helper = cold and (os.cpu_count() or 1) > 1
    # two processes for two cores: the helper compiles the forward kinematics (a study) or the reference
    # kinematics and the one-sample path (single); this process the rest, loading the helper's kernels
    proc = _spawn("single" if single else "fk") if helper else None
    if proc is None or single:
        compile_group("fk")
    compile_group("dynamics")
    if not single:
        helper_ok = proc is not None and _wait(proc)
    compile_group("loop")  # loads what the helper compiled (or compiles it if the helper failed)
    if single:
        helper_ok = proc is not None and _wait(proc)
        compile_group("single")  # loads it (or compiles it if the helper failed)
    wall = time.perf_counter() - t0
    if cold and progress:
        print(f"stewart-uq: kernels compiled in {wall:.1f} s (cached for the next runs)", file=sys.stderr, flush=True)
    return WarmUp(cold=cold, helper=proc is not None, helper_ok=helper_ok, wall_time=wall)


def _spawn(group: str) -> subprocess.Popen[bytes]:
    """A helper process compiling ``group``, importing this very copy of the package."""
    here = str(Path(__file__).resolve().parents[1])
    path = os.environ.get("PYTHONPATH")
    env = {**os.environ, "PYTHONPATH": here if not path else here + os.pathsep + path}
    return subprocess.Popen([sys.executable, "-m", "stewart_uq.warmup", group], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _wait(proc: subprocess.Popen[bytes]) -> bool:
    """Whether a helper finished without error (killed after HELPER_TIMEOUT)."""
    try:
        return proc.wait(timeout=HELPER_TIMEOUT) == 0
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        return False


def main(argv: list[str] | None = None) -> int:
    """``python -m stewart_uq.warmup [GROUP ...]``, or ``--precompile DEST`` (the build step of ``setup.py``)."""
    args = sys.argv[1:] if argv is None else argv
    if args[:1] == ["--precompile"] and len(args) == 2:
        # everything `stewart-uq compile` compiles, then a copy of the cache into the package being built
        r = warm_up(single=True)
        n = _compile_cache.export(args[1])
        print(f"stewart-uq: {n} kernel cache files into {args[1]} "
              f"({'compiled' if r.cold else 'loaded'} in {r.wall_time:.1f} s)")
    elif args:
        for name in args:
            compile_group(name)
    else:
        print(warm_up())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
