"""Where the kernels' compile time goes: numba's compile events by function, and the size of the code compiled.

Runs ``warm_up(helper=False, single=True)`` (what the install compiles, in one process) on an empty cache (a
temporary ``XDG_CACHE_HOME``; ``NUMBA_CACHE_DIR`` removed) in a child process and prints, per compiled function,
the wall time of its compilations as numba's ``numba:compile`` events report them (inclusive: a function's time
contains that of the callees compiled with it) and their number, then the size of the LLVM IR of every dispatcher
of the package's modules (a measure of the code to compile that does not depend on the machine's load, unlike the
times), then the time of numba's main compiler passes (type inference, lowering to LLVM IR, inlining, ...) and of
LLVM's optimisation and code generation, each without the time of what it calls (numba's ``numba:run_pass`` and
``numba:llvm_lock`` events).

    PYTHONPATH=src python benchmarks/compile_profile.py [--top 25]

``--warm-up`` instead times ``warm_up(single=True)`` (what the install and ``stewart-uq compile`` run) on an
empty cache, with each group's start and end in both of its processes (this one and the helper): whether the
two halves take about as long; then the CPU time of the two (less sensitive than the wall time to how much of
the machine the run gets, though not to the CPU's own speed, which varies on a shared virtual machine).

    PYTHONPATH=src python benchmarks/compile_profile.py --warm-up
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile

_CHILD = r"""
import sys
from collections import defaultdict
from numba.core import event
from numba.core.registry import CPUDispatcher

import time


class Exclusive(event.Listener):
    # time spent in each numba compiler pass and in LLVM, callees' time excluded (events nest per thread)

    def __init__(self):
        self.stack, self.total = [], defaultdict(float)

    def on_start(self, ev):
        kind = "LLVM (optimisation, code generation)" if ev.kind == "numba:llvm_lock" else ev.data["name"].split()[0]
        self.stack.append([kind, time.perf_counter(), 0.0])

    def on_end(self, ev):
        kind, t0, inner = self.stack.pop()
        d = time.perf_counter() - t0
        self.total[kind] += d - inner
        if self.stack:
            self.stack[-1][2] += d


passes = Exclusive()
event.register("numba:run_pass", passes)
event.register("numba:llvm_lock", passes)
with event.install_recorder("numba:compile") as rec:
    from stewart_uq import warmup
    warmup.warm_up(helper=False, single=True)
total, count, starts = defaultdict(float), defaultdict(int), {}
for ts, ev in rec.buffer:
    if "dispatcher" not in ev.data:
        continue
    key = (ev.data["dispatcher"].py_func.__qualname__, str(ev.data.get("args")))
    if ev.is_start:
        starts[key] = ts
    elif key in starts:
        total[key[0]] += ts - starts.pop(key)
        count[key[0]] += 1
top = int(sys.argv[1])
print("compile time [s] (inclusive) | compilations | function")
for name, t in sorted(total.items(), key=lambda x: -x[1])[:top]:
    print(f"{t:28.1f} | {count[name]:12d} | {name}")
chars = sigs = 0
seen = set()
for mod in [m for k, m in list(sys.modules.items()) if k.startswith("stewart_uq")]:
    for obj in list(vars(mod).values()):
        if isinstance(obj, CPUDispatcher) and id(obj) not in seen:
            seen.add(id(obj))
            for ir in obj.inspect_llvm().values():
                chars += len(ir)
                sigs += 1
print(f"LLVM IR of the package's dispatchers: {chars / 1e6:.2f} M characters in {sigs} signatures")
print("exclusive time [s] | numba compiler pass, or LLVM")
for kind, t in sorted(passes.total.items(), key=lambda x: -x[1])[:8]:
    print(f"{t:18.1f} | {kind}")
"""


_WARM_UP = r"""
import os, subprocess, sys, time
from stewart_uq import warmup
t0 = time.monotonic()
compile_group, wait = warmup.compile_group, warmup._wait


def timed_group(name):
    a = time.monotonic() - t0
    compile_group(name)
    print(f"this process: {name:10s} {a:6.1f} -> {time.monotonic() - t0:6.1f} s", flush=True)


def timed_wait(proc):
    a = time.monotonic() - t0
    ok = wait(proc)
    print(f"this process: waits for the helper {a:6.1f} -> {time.monotonic() - t0:6.1f} s", flush=True)
    return ok


def timed_spawn(groups):
    groups = (groups,) if isinstance(groups, str) else groups  # older trees spawn one group
    # the helper's groups, timed from this process's start (the monotonic clock is the system's)
    code = ("import sys, time; t0 = float(sys.argv[1]); from stewart_uq import warmup\n"
            "for g in sys.argv[2:]:\n"
            "    a = time.monotonic() - t0; warmup.compile_group(g)\n"
            "    print(f'helper:       {g:10s} {a:6.1f} -> {time.monotonic() - t0:6.1f} s', flush=True)")
    return subprocess.Popen([sys.executable, "-c", code, repr(t0), *groups])


warmup.compile_group, warmup._wait, warmup._spawn = timed_group, timed_wait, timed_spawn
r = warmup.warm_up(single=True)
print(f"warm_up(single=True): {r.wall_time:.1f} s, cold {r.cold}, helper {r.helper}, helper ok {r.helper_ok}")
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--top", type=int, default=25, help="how many functions to list")
    ap.add_argument("--warm-up", action="store_true", help="time warm_up(single=True)'s groups in its two processes")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="stewart-uq-compile-") as d:
        env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
        env["XDG_CACHE_HOME"] = d
        if args.warm_up:
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            subprocess.run([sys.executable, "-c", _WARM_UP], env=env, check=True)
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
            print(f"CPU time of both processes (user + system): {cpu:.1f} s")
        else:
            subprocess.run([sys.executable, "-c", _CHILD, str(args.top)], env=env, check=True)


if __name__ == "__main__":
    main()
