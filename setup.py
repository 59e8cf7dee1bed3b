"""Build step: the wheel brings the numba kernels compiled for this machine (``stewart_uq/_precompiled``).

After copying the sources, ``build_py`` runs ``python -m stewart_uq.warmup --precompile`` on the copy, which
compiles what ``stewart-uq compile`` compiles (or loads it from the user's cache, if the same sources were
compiled before) and copies numba's cache files into the package.  The cache is stamped with the content of
the kernel sources and the numba/numpy versions (``stewart_uq._compile_cache``): where they differ at run time,
or on another CPU, it is not used and the kernels compile on first use, as without it.  Any failure here
(numba missing from the build environment, a timeout) only leaves the cache out.  ``STEWART_UQ_PRECOMPILE=0``
builds without it (a wheel for other machines); editable installs never precompile.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

TIMEOUT = 900  # [s]


class BuildPyPrecompiled(build_py):
    """``build_py``, then the package's compiled kernels into the build tree."""

    def run(self) -> None:
        super().run()
        lib = Path(self.build_lib).resolve()
        dest = lib / "stewart_uq" / "_precompiled"
        shutil.rmtree(dest, ignore_errors=True)  # never a stale one from an earlier build in this tree
        if getattr(self, "editable_mode", False) or os.environ.get("STEWART_UQ_PRECOMPILE", "1") == "0":
            return
        path = os.environ.get("PYTHONPATH")
        env = {**os.environ, "PYTHONPATH": str(lib) if not path else str(lib) + os.pathsep + path}
        print("stewart-uq: compiling the numba kernels into the package (once per install, see setup.py)",
              flush=True)
        try:
            out = subprocess.run([sys.executable, "-m", "stewart_uq.warmup", "--precompile", str(dest)], env=env,
                                 capture_output=True, text=True, timeout=TIMEOUT)
        except (OSError, subprocess.TimeoutExpired) as exc:
            print(f"stewart-uq: kernels not precompiled ({exc}); they compile on first use", flush=True)
            return
        if out.returncode != 0:
            last = (out.stderr.strip().splitlines() or ["?"])[-1]
            print(f"stewart-uq: kernels not precompiled ({last}); they compile on first use", flush=True)
            return
        print(out.stdout.strip(), flush=True)


setup(cmdclass={"build_py": BuildPyPrecompiled})
