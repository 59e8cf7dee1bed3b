"""Cold start: a fresh virtual environment, ``pip install``, then the first runs on an empty cache.

For each source tree (this checkout by default; ``--ref REV`` adds a git revision of this repository, exported
with ``git archive``, as the baseline measured in the same run):

1. ``python -m venv`` in a new temporary folder (pip upgraded first, not timed);
2. ``pip install SRC`` (timed; pip's download cache as it is, the user's compile cache an empty
   ``XDG_CACHE_HOME``);
3. the first ``stewart-uq simulate --out DIR`` (timed, the whole process), with another empty
   ``XDG_CACHE_HOME``: only what the install brought counts;
4. the first batched study's compilation, ``warm_up()`` (what ``stewart-uq run``, ``reproduce`` and
   ``model-form`` call first), in a fresh process with another empty ``XDG_CACHE_HOME``: its wall time as it
   reports it, and the whole process;
5. ``pip install --force-reinstall --no-deps SRC`` into the same environment (timed), then ``stewart-uq
   simulate`` again on the cache of step 3 (the cache must stay valid after a reinstall).

``NUMBA_CACHE_DIR`` is removed from the environment of every step.  ``--no-precompile`` also measures this
checkout installed with ``STEWART_UQ_PRECOMPILE=0`` (no compiled kernels in the package: what a machine with
another CPU or other numba/numpy versions sees, where the shipped cache does not apply).

    python benchmarks/bench_coldstart.py [--ref main] [--no-precompile] [--src PATH]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: Targets [s]: the first `stewart-uq simulate` on a fresh install, the first batched study's compilation,
#: and the time the compiled kernels add to the install (over the install without them, or the baseline's).
TARGETS = {"simulate": 10.0, "study compile": 15.0, "install extra": 60.0}

_WARM_UP = "from stewart_uq.warmup import warm_up; r = warm_up(); print(r.wall_time, r.cold)"


def _timed(cmd: list[str], env: dict[str, str], cwd: Path) -> tuple[float, str]:
    t0 = time.perf_counter()
    out = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if out.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{out.stdout[-2000:]}\n{out.stderr[-2000:]}")
    return wall, out.stdout


def measure(src: Path, label: str, work: Path, extra_env: dict[str, str] | None = None) -> dict[str, float]:
    """The cold-start figures of one source tree (see the module docstring)."""
    base = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "PYTHONPATH", "VIRTUAL_ENV")}
    base.update(extra_env or {})
    venv = work / f"venv-{label}"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    py, pip, cli = (str(venv / "bin" / x) for x in ("python", "pip", "stewart-uq"))
    subprocess.run([py, "-m", "pip", "install", "--quiet", "--upgrade", "pip"], check=True, capture_output=True)

    def env(cache: str) -> dict[str, str]:
        folder = work / f"cache-{label}-{cache}"
        folder.mkdir(exist_ok=True)
        return {**base, "XDG_CACHE_HOME": str(folder)}

    res: dict[str, float] = {}
    res["install"], _ = _timed([pip, "install", "--quiet", str(src)], env("install"), work)
    res["simulate"], _ = _timed([cli, "simulate", "--out", str(work / f"sim-{label}")], env("simulate"), work)
    res["study process"], out = _timed([py, "-c", _WARM_UP], env("study"), work)
    res["study compile"] = float(out.split()[-2])
    res["reinstall"], _ = _timed([pip, "install", "--quiet", "--force-reinstall", "--no-deps", str(src)],
                                 env("install"), work)
    res["simulate after reinstall"], _ = _timed([cli, "simulate", "--out", str(work / f"sim2-{label}")],
                                                env("simulate"), work)
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--src", type=Path, default=ROOT, help="source tree to install (default: this checkout)")
    ap.add_argument("--ref", help="also a git revision of this repository (the baseline), e.g. main")
    ap.add_argument("--no-precompile", action="store_true", help="also the checkout without compiled kernels")
    args = ap.parse_args()

    print(f"load average (1, 5, 15 min) at start: {os.getloadavg()}")
    ref_label = f"ref {args.ref}" if args.ref else ""
    bare_label = "this checkout, STEWART_UQ_PRECOMPILE=0"
    with tempfile.TemporaryDirectory(prefix="coldstart-") as tmp:
        work = Path(tmp)
        runs: list[tuple[str, Path, dict[str, str]]] = []
        if ref_label:
            ref = work / "ref-src"
            ref.mkdir()
            archive = subprocess.run(["git", "-C", str(ROOT), "archive", args.ref], check=True,
                                     capture_output=True).stdout
            subprocess.run(["tar", "-x", "-C", str(ref)], input=archive, check=True)
            runs.append((ref_label, ref, {}))
        runs.append(("this checkout", args.src.resolve(), {}))
        if args.no_precompile:
            runs.append((bare_label, args.src.resolve(), {"STEWART_UQ_PRECOMPILE": "0"}))
        results = {}
        for i, (label, src, extra) in enumerate(runs):
            results[label] = measure(src, f"run{i}", work, extra)
            print(f"{label}: " + ", ".join(f"{k} {v:.1f} s" for k, v in results[label].items()), flush=True)
    print(f"load average (1, 5, 15 min) at end: {os.getloadavg()}")

    keys = ["install", "simulate", "study compile", "study process", "reinstall", "simulate after reinstall"]
    print("\n| source | " + " | ".join(f"{k} [s]" for k in keys) + " |")
    print("|---|" + "---:|" * len(keys))
    for label, r in results.items():
        print(f"| {label} | " + " | ".join(f"{r[k]:.1f}" for k in keys) + " |")
    mine = results["this checkout"]
    print(f"\ntarget: first simulate <= {TARGETS['simulate']:.0f} s: {mine['simulate']:.1f} s "
          f"({'met' if mine['simulate'] <= TARGETS['simulate'] else 'NOT met'})")
    print(f"target: first study compile <= {TARGETS['study compile']:.0f} s: {mine['study compile']:.1f} s "
          f"({'met' if mine['study compile'] <= TARGETS['study compile'] else 'NOT met'})")
    # the limit is on the time the compiled kernels add to the install: against the install without them
    # (--no-precompile) when measured, else against the baseline revision's install
    base = bare_label if args.no_precompile else ref_label
    if base:
        extra = mine["install"] - results[base]["install"]
        print(f"target: install at most {TARGETS['install extra']:.0f} s longer than the install of {base}: "
              f"{extra:+.1f} s ({'met' if extra <= TARGETS['install extra'] else 'NOT met'})")
    if ref_label and base != ref_label:
        print(f"(install against {ref_label}'s: {mine['install'] - results[ref_label]['install']:+.1f} s)")


if __name__ == "__main__":
    main()
