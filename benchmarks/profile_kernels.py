"""Where the closed loop's time goes: a `perf` profile of the compiled kernels, by function and by instruction.

Runs ``stewart_uq.simulate(Circle(vmax=0.6), plants, controller_model=paper robot, record_pose=False)`` in a
loop in a child process and samples it with Linux ``perf``.  numba's compiled functions are anonymous to perf,
so the child writes a perf map (``/tmp/perf-PID.map``) of every compiled function of the kernel modules (their
addresses from numba's code libraries, their sizes from ``nm`` of the compiled objects) and dumps their machine
code for ``objdump``.  The child compiles into an empty ``NUMBA_CACHE_DIR`` (code loaded from the cache has no
object to read), so the first ~40 s are compilation, not profiled.

Prints the share of the samples per function and, with ``--annotate NAME``, the hottest instructions of that
function with the three instructions before each (a sample lands on the instruction after the one that held
retirement up: look at the slow instruction just before, a division, a square root, a store).

Needs ``perf`` (``linux-perf``) and ``objdump`` (``binutils``) and permission to profile one's own processes.

    PYTHONPATH=src python benchmarks/profile_kernels.py [--n 1] [--seconds 6] [--serial] [--annotate _model_terms]
        [--sizes]

With ``--sizes`` it also prints the machine-code size of the largest compiled functions (from ``nm``): the
instruction footprint of a stage, against the CPU's instruction cache.
"""

from __future__ import annotations

import argparse
import ctypes
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: the functions the report names (a compiled symbol containing one of these is shown by it)
_NAMES = ("_stage", "_fk_newton", "_model_terms", "simulate_lanes", "_lu_factor6", "_ldl_solve6", "_chol_solve6",
          "_simulate", "init_cache", "_leg_rates", "_legs_rates", "_ldl_factor6")


def _child(n: int, seconds: float, serial: bool, ready: Path) -> None:
    from numba.core.registry import CPUDispatcher

    import stewart_uq as su
    from stewart_uq import _closedloop, _drivers, _kernels, _linalg
    from stewart_uq.trajectory import Circle

    nominal = su.RobotParameters.paper()
    plants = su.sample(su.UncertaintyModel.paper(), max(n, 2), seed=1).params
    p = plants.sample(0) if n == 1 else plants
    kw = {"parallel": False} if serial else {}
    tr = Circle(vmax=0.6)
    su.simulate(tr, p, controller_model=nominal, record_pose=False, **kw)  # compiles
    libs = [c.library for mod in (_closedloop, _kernels, _linalg, _drivers) for obj in vars(mod).values()
            if isinstance(obj, CPUDispatcher) for c in obj.overloads.values()]
    libs += [c.library for c in _closedloop.simulate.jit.overloads.values()]
    lines, seen = [], set()
    with tempfile.TemporaryDirectory() as d:
        for lib in libs:
            if id(lib) in seen:
                continue
            seen.add(id(lib))
            try:
                obj = lib._get_compiled_object()
            except RuntimeError:
                continue
            path = Path(d) / "o.o"
            path.write_bytes(obj)
            nm = subprocess.run(["nm", "-S", "--defined-only", str(path)], capture_output=True, text=True).stdout
            for ln in nm.splitlines():
                parts = ln.split()
                if len(parts) != 4 or parts[2] not in "tT":
                    continue
                name = parts[3]
                try:
                    addr = lib.get_pointer_to_function(name)
                except Exception:
                    continue
                if not addr:
                    continue
                size = int(parts[1], 16)
                short = next((k for k in _NAMES if k in name), name[:60])
                lines.append(f"{addr:x} {size:x} {short}")
                (ready.parent / f"fn_{addr:x}.bin").write_bytes(ctypes.string_at(addr, size))
    # numba's reference counting (an atomic increment or decrement per array argument of a call)
    from numba.core.runtime import rtsys

    for name, size in (("NRT_incref", 16), ("NRT_decref", 32)):
        lines.append(f"{rtsys.library.get_pointer_to_function(name):x} {size:x} {name}")
    Path(f"/tmp/perf-{os.getpid()}.map").write_text("\n".join(lines) + "\n")
    (ready.parent / "map.txt").write_text("\n".join(lines) + "\n")
    ready.write_text(str(os.getpid()))
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds + 120:
        su.simulate(tr, p, controller_model=nominal, record_pose=False, **kw)


def _annotate(work: Path, ips: dict[int, int], name: str, top: int) -> None:
    entries = [ln.split() for ln in (work / "map.txt").read_text().splitlines() if ln.split()[2] == name]
    if not entries:
        print(f"no compiled function named {name!r}; names: {', '.join(_NAMES)}")
        return

    def count(e: list[str]) -> int:
        a, s = int(e[0], 16), int(e[1], 16)
        return sum(c for ip, c in ips.items() if a <= ip < a + s)

    e = max(entries, key=count)  # the overload that ran
    a0, size, total = int(e[0], 16), int(e[1], 16), count(e)
    dis = subprocess.run(["objdump", "-D", "-b", "binary", "-m", "i386:x86-64", f"--adjust-vma={a0:#x}",
                          str(work / f"fn_{a0:x}.bin")], capture_output=True, text=True).stdout
    order, text = [], {}
    for ln in dis.splitlines():
        # "address:<TAB>bytes<TAB>instruction"; a long instruction's last bytes continue on a line without one
        parts = ln.split("\t")
        m = re.match(r"\s*([0-9a-f]+):$", parts[0])
        if m and len(parts) >= 3 and parts[2].strip():
            a = int(m.group(1), 16)
            order.append(a)
            text[a] = parts[2].strip()
    index = {a: i for i, a in enumerate(order)}
    print(f"\n{name}: {total} samples; hottest instructions (with the three before each):")
    for c, ip in sorted(((c, ip) for ip, c in ips.items() if a0 <= ip < a0 + size), reverse=True)[:top]:
        i = index.get(ip)
        ctx = " | ".join(text[order[j]][:44] for j in range(max(0, i - 3), i + 1)) if i is not None else "?"
        print(f"{100 * c / max(total, 1):5.1f} % +{ip - a0:#7x}  {ctx}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=1, help="plants per simulate call (1: the one-sample path)")
    ap.add_argument("--seconds", type=float, default=6.0, help="seconds of profile")
    ap.add_argument("--serial", action="store_true", help="one thread (parallel=False)")
    ap.add_argument("--annotate", action="append", default=[], help="a function to show instruction by instruction")
    ap.add_argument("--top", type=int, default=10)
    ap.add_argument("--sizes", action="store_true", help="also the code size of the largest compiled functions")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        _child(args.n, args.seconds, args.serial, Path(args.child))
        return
    with tempfile.TemporaryDirectory(prefix="profile-kernels-") as d:
        work = Path(d)
        ready = work / "ready"
        env = dict(os.environ, NUMBA_CACHE_DIR=str(work / "numba-cache"))
        cmd = [sys.executable, __file__, "--n", str(args.n), "--seconds", str(args.seconds), "--child", str(ready)]
        child = subprocess.Popen(cmd + (["--serial"] if args.serial else []), env=env)
        try:
            while not ready.exists():
                if child.poll() is not None:
                    raise SystemExit("the profiled process ended before it was ready")
                time.sleep(0.5)
            time.sleep(1.0)
            data = work / "perf.data"
            subprocess.run(["perf", "record", "-q", "-o", str(data), "-p", str(child.pid), "--", "sleep",
                            str(args.seconds)], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        finally:
            child.kill()
            child.wait()
        report = subprocess.run(["perf", "report", "-i", str(data), "--stdio", "--sort", "sym"],
                                capture_output=True, text=True).stdout
        print(f"n = {args.n}{', one thread' if args.serial else ''}; share of the samples by function:")
        print("\n".join([ln for ln in report.splitlines() if ln.strip() and not ln.startswith("#")][:14]))
        script = subprocess.run(["perf", "script", "-i", str(data), "-F", "ip"], capture_output=True, text=True)
        ips: dict[int, int] = {}
        for ln in script.stdout.split():
            ip = int(ln, 16)
            ips[ip] = ips.get(ip, 0) + 1
        for name in args.annotate:
            _annotate(work, ips, name, args.top)
        if args.sizes:
            entries = [ln.split() for ln in (work / "map.txt").read_text().splitlines() if ln.split()]
            biggest = sorted(((int(e[1], 16), e[2]) for e in entries), reverse=True)[:args.top]
            print("largest compiled functions (machine code, bytes; a name may show once per compiled kind):")
            print("\n".join(f"  {size:8d}  {name}" for size, name in biggest))
        Path(f"/tmp/perf-{child.pid}.map").unlink(missing_ok=True)


if __name__ == "__main__":
    main()
