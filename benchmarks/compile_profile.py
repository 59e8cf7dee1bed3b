"""Where the kernels' compile time goes: numba's compile events by function, and the size of the code compiled.

Runs ``python -m stewart_uq.warmup fk dynamics loop single`` (what the install compiles, in one process) on an
empty cache (a temporary ``XDG_CACHE_HOME``; ``NUMBA_CACHE_DIR`` removed) in a child process and prints, per
compiled function, the wall time of its compilations as numba's ``numba:compile`` events report them
(inclusive: a function's time contains that of the callees compiled with it) and their number, then the size
of the LLVM IR of every dispatcher of the package's modules (a measure of the code to compile that does not
depend on the machine's load, unlike the times).

    PYTHONPATH=src python benchmarks/compile_profile.py [--top 25]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile

_CHILD = r"""
import sys
from collections import defaultdict
from numba.core import event
from numba.core.registry import CPUDispatcher

with event.install_recorder("numba:compile") as rec:
    from stewart_uq import warmup
    warmup.main(["fk", "dynamics", "loop", "single"])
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
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--top", type=int, default=25, help="how many functions to list")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="stewart-uq-compile-") as d:
        env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
        env["XDG_CACHE_HOME"] = d
        subprocess.run([sys.executable, "-c", _CHILD, str(args.top)], env=env, check=True)


if __name__ == "__main__":
    main()
