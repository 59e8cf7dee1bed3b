"""Compile the batched closed loop ahead of a study, on two cores when numba's cache is cold.

numba compiles each kernel on its first use and keeps the machine code in its
on-disk cache (:mod:`stewart_uq._compile_cache`), so only a first run pays:
about a minute on one core for the kernels of a batched study, and about as
much again for the one-sample path.  :func:`warm_up` splits that work over two
processes, each loading from the cache what the other has compiled.  For a
study, a helper process compiles the SIMD forward kinematics (the Newton solver
and the LU factorisation) while this process compiles the reference kinematics
and the dynamics terms; then this process compiles the closed loop itself,
loading the helper's kernels.  With the one-sample path (``single``), the
helper compiles the SIMD dynamics terms, one robot's forward kinematics and its
closed loop, while this process compiles the reference kinematics (which the
helper's closed loop loads), the SIMD forward kinematics and the batched
closed loop (loading the helper's dynamics terms): two halves of about the same
length (BENCHMARKS.md "Compile time of the install").  On a warm cache it only loads (well
under a second) and starts no helper.

Each group compiles through the same calls a study makes, so the compiled
signatures are the production ones; ``tests/test_warmup.py`` checks that after
:func:`warm_up` on an empty cache a batched simulation compiles nothing.

    python -m stewart_uq.warmup [GROUP ...]  # GROUP: one of GROUPS (default: as warm_up)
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

#: How long a cold compile takes, for the progress messages: (the kernels of a study, ``warm_up()``; with the
#: one-sample path too, ``warm_up(single=True)``; one simulation's own compile, one process) on two-core
#: machines from an Intel Xeon (AVX-512) to an AMD EPYC Zen 1 (BENCHMARKS.md "Cold start" and "Compile time of
#: the install").
COLD_COMPILE_TIME = {"study": "20-65 s on two cores", "single": "30-75 s on two cores", "simulate": "25-75 s"}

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


#: The groups of :func:`compile_group`.
GROUPS = ("fk", "reference", "terms", "dynamics", "loop", "single_fk", "single")


def compile_group(name: str) -> None:
    """Compile (or load) one group of kernels.

    ``"fk"``: the SIMD forward kinematics (a study's initial poses); ``"reference"``: the reference
    kinematics and the workspace check; ``"terms"``: the SIMD dynamics terms; ``"dynamics"``: the two
    before; ``"loop"``: the batched closed loop; ``"single_fk"``: the one-sample forward kinematics;
    ``"single"``: the one-sample path (a simulation of fewer than ``_drivers.LANES_MIN`` plants).
    """
    from .kinematics import forward_kinematics, home_pose, leg_lengths
    from .params import RobotParameters, home_leg_length_of
    from .simulation import DEFAULT_DT, _prepare, simulate
    from .trajectory import Circle

    nominal = RobotParameters.paper()

    if name not in GROUPS:
        raise ValueError(f"warm-up group = {name!r} is not one of {', '.join(repr(g) for g in GROUPS)}")
    if name == "fk":
        # SIMD forward kinematics (the plants' initial poses): Newton solver and LU factorisation
        plants = _plants(D.LANES_MIN)
        p, R = home_pose(plants)
        forward_kinematics(plants, np.asarray(leg_lengths(plants, p, R)))
    elif name == "reference":
        # reference and workspace check (leg lengths, Jacobian, leg motion)
        _prepare(Circle(vmax=1.0), nominal, DEFAULT_DT, 4, 2, True)
    elif name == "terms":
        # the dynamics terms and the L D L^T solve of the closed loop, for SIMD blocks
        wk = np.zeros((256, LANES))
        wk[0] = wk[4] = wk[8] = 1.0  # R = I
        _dynamics_terms(np.zeros((PACK_SIZE, LANES)), wk)
    elif name == "dynamics":
        compile_group("reference")
        compile_group("terms")
    elif name == "loop":
        # the batched closed loop itself
        simulate(Circle(vmax=1.0), _plants(LANES), controller_model=nominal, t_end=2 * DEFAULT_DT,
                 workspace_check=False)
    elif name == "single_fk":
        # one robot's forward kinematics (its initial pose; the Newton solver is also the controller's), from
        # its home leg lengths (computed here without a kernel: only the argument types matter)
        l0 = float(home_leg_length_of(nominal.rp, nominal.rb, nominal.phi_p, nominal.phi_b, nominal.z0))
        p, R = home_pose(nominal)
        forward_kinematics(nominal, np.full(6, l0), (p, R), tol=1e-13)
    else:  # "single"
        # the one-sample path (fewer than _drivers.LANES_MIN plants): its own 1-D kernels, and the reference
        # kinematics (loaded when another process has compiled them)
        simulate(Circle(vmax=1.0), nominal, t_end=2 * DEFAULT_DT, workspace_check=False)


def warm_up(*, helper: bool | None = None, single: bool = False, progress: bool = False) -> WarmUp:
    """Compile, or load from numba's cache, the kernels of a batched study.

    Parameters
    ----------
    helper : bool, optional
        Compile part of the kernels in a helper process at the same time: the
        SIMD forward kinematics, or with ``single`` the SIMD dynamics terms and
        the one-sample path.  Default: when the cache is cold and the machine
        has more than one CPU.
    single : bool
        Also the one-sample path (a simulation of fewer than
        ``_drivers.LANES_MIN`` plants, 3 or 6, e.g. ``stewart-uq simulate``): about as much work again on a cold
        cache.
    progress : bool
        On a cold cache, say on stderr that the kernels are being compiled (and how long it took).

    Returns
    -------
    WarmUp
    """
    t0 = time.perf_counter()
    cold = cache_is_cold()
    if cold and progress:
        print(f"stewart-uq: compiling the numba kernels (once per machine and kernel version, "
              f"{COLD_COMPILE_TIME['single' if single else 'study']}) ...", file=sys.stderr, flush=True)
    if helper is None:
        helper = cold and (os.cpu_count() or 1) > 1
    # two processes for two cores, each compiling what the other loads from the cache.  A study: the helper
    # compiles the SIMD forward kinematics, this process the dynamics and then the closed loop.  With the
    # one-sample path: the helper the SIMD dynamics terms, then one robot's forward kinematics and its closed
    # loop; this process the reference kinematics (before the helper's one-sample closed loop needs them), the
    # SIMD forward kinematics and the batched closed loop (after the helper's dynamics terms).  Measured on two
    # cores, the halves take about as long (BENCHMARKS.md "Compile time of the install").
    proc = _spawn(("terms", "single_fk", "single") if single else ("fk",)) if helper else None
    if single:
        compile_group("reference")
        compile_group("fk")
        compile_group("terms")  # loads it (or compiles it if the helper failed)
        compile_group("loop")
        helper_ok = proc is not None and _wait(proc)
        compile_group("single")  # loads it (or compiles it if the helper failed)
    else:
        if proc is None:
            compile_group("fk")
        compile_group("dynamics")
        helper_ok = proc is not None and _wait(proc)
        compile_group("loop")  # loads what the helper compiled (or compiles it if the helper failed)
    wall = time.perf_counter() - t0
    if cold and progress:
        print(f"stewart-uq: kernels compiled in {wall:.1f} s (cached for the next runs)", file=sys.stderr, flush=True)
    return WarmUp(cold=cold, helper=proc is not None, helper_ok=helper_ok, wall_time=wall)


def _spawn(groups: tuple[str, ...]) -> subprocess.Popen[bytes]:
    """A helper process compiling ``groups`` in order, importing this very copy of the package."""
    here = str(Path(__file__).resolve().parents[1])
    path = os.environ.get("PYTHONPATH")
    env = {**os.environ, "PYTHONPATH": here if not path else here + os.pathsep + path}
    return subprocess.Popen([sys.executable, "-m", "stewart_uq.warmup", *groups], env=env,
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
        unknown = [name for name in args if name not in GROUPS]
        if unknown:
            print(f"python -m stewart_uq.warmup: group = {unknown[0]!r} is not one of "
                  f"{', '.join(repr(g) for g in GROUPS)} (or --precompile DEST)", file=sys.stderr)
            return 2
        for name in args:
            compile_group(name)
    else:
        print(warm_up())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
