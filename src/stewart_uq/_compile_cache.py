"""Where numba keeps the compiled kernels, and when they are still valid.

numba's own cache (``cache=True``) stamps each module's compiled functions with
that one file's contents and keeps them next to it (``__pycache__``) or, with
``NUMBA_CACHE_DIR``, under a directory named after the source folder's path.
Two consequences for this package: an edit of ``_lanes.py`` (or of a constant
in ``geometry.py``) left the callers' compiled code in ``_kernels.py`` looking
valid although it had been built from the old source; and every new virtual
environment (a new path) compiled everything again.

This module registers a numba cache locator for the package's compiled
functions.  Its stamp is one content hash of every source file the compiled
code is built from (:data:`KERNEL_SOURCES`) together with the numba, llvmlite,
numpy and Python versions and the SIMD width (``_lanes.LANES``, which
``STEWART_UQ_LANES`` sets: numba's index keys on the argument types, which do
not show it, so kernels compiled for one width would otherwise be loaded by a
process of another): any edit of any of them invalidates every kernel, and
nothing else does (a reinstall, a copy, a new environment).  Where the
compiled code goes:

* ``NUMBA_CACHE_DIR`` set: ``$NUMBA_CACHE_DIR/stewart_uq-<stamp>``, starting
  empty (what the tests and benchmarks use for a cold cache);
* otherwise the user's cache folder (``$XDG_CACHE_HOME/stewart-uq/<stamp>``,
  by default ``~/.cache/stewart-uq/<stamp>``), shared by every environment
  with the same sources and versions, so it survives reinstalls.  A new
  folder starts from the kernels compiled when the package was built
  (``stewart_uq/_precompiled``, written by ``setup.py``), if their stamp is
  the same; the older folders are pruned to the newest :data:`KEEP`;
* if that folder cannot be created or written: numba's own locators.

numba only loads code compiled for the same CPU (its index keys on the CPU
name and features), so a cache built on another machine is skipped and the
kernels are compiled, never run.  The locator is numba internals
(``numba.core.caching``); with a numba that lacks them the package falls back
to numba's own caching.
"""

from __future__ import annotations

import functools
import hashlib
import os
import shutil
import sys
import uuid
from pathlib import Path
from typing import Any

__all__ = ["KERNEL_SOURCES", "cache_dir", "export", "install", "stamp", "stamp_of"]

PACKAGE = Path(__file__).resolve().parent

#: The package's source files the compiled code is built from: the modules defining compiled functions
#: and every package module they import at module level (its constants are frozen into the machine code).
#: ``tests/test_compile_cache.py`` checks the list against the imports.
KERNEL_SOURCES = (
    "_compile_cache.py",
    "_lanes.py",
    "_threads.py",
    "_linalg.py",
    "_packing.py",
    "_kernels.py",
    "_drivers.py",
    "_closedloop.py",
    "geometry.py",
    "status.py",
    "warmup.py",
)

#: Folder of the kernels compiled when the package was built (inside the installed package).
PRECOMPILED = PACKAGE / "_precompiled"

#: Stamp folders kept in the user's cache folder (the most recently used).
KEEP = 6

_FORMAT = "stewart-uq compile cache 1"


@functools.lru_cache(maxsize=1)
def stamp() -> str | None:
    """Hex content hash of :data:`KERNEL_SOURCES` and the compiler's versions (None if a source is unreadable)."""
    return stamp_of(PACKAGE)


def stamp_of(folder: Path) -> str | None:
    """The stamp of the kernel sources in ``folder`` (a copy of the package) with this process's versions."""
    import llvmlite
    import numba
    import numpy

    from ._lanes import LANES  # the SIMD width is frozen into the compiled blocks (STEWART_UQ_LANES)

    h = hashlib.sha256()
    for part in (_FORMAT, numba.__version__, llvmlite.__version__, numpy.__version__, sys.version,
                 getattr(sys, "abiflags", ""), f"lanes {LANES}"):
        h.update(part.encode() + b"\0")
    for name in KERNEL_SOURCES:
        try:
            data = (Path(folder) / name).read_bytes()
        except OSError:  # e.g. the package imported from a zip file
            return None
        h.update(name.encode() + b"\0" + hashlib.sha256(data).digest())
    return h.hexdigest()


def _writable(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / f".probe-{uuid.uuid4().hex[:12]}"
        probe.write_bytes(b"")
        probe.unlink()
        return True
    except OSError:
        return False


def _user_cache_base() -> Path:
    from numba.misc.appdirs import AppDirs  # honours XDG_CACHE_HOME on Linux

    # numba's internals carry no annotations
    return Path(AppDirs(appname="stewart-uq", appauthor=False).user_cache_dir)  # type: ignore[no-untyped-call]


@functools.lru_cache(maxsize=1)
def cache_dir() -> Path | None:
    """The folder of this process's compiled kernels (None: numba's own locators)."""
    s = stamp()
    if s is None:
        return None
    from numba.core import config

    numba_dir = getattr(config, "CACHE_DIR", "")  # NUMBA_CACHE_DIR
    if numba_dir:
        path = Path(numba_dir) / f"stewart_uq-{s[:16]}"
        return path if _writable(path) else None
    base = _user_cache_base()
    path = base / s[:16]
    new = not path.exists()
    if not _writable(path):
        return None
    if not (path / ".filled").exists():
        _fill_from_build(path, s)
    if new:
        _prune(base, keep=path)
    return path


def _fill_from_build(path: Path, s: str) -> None:
    """Copy the kernels compiled at build time into a new cache folder (if built from the same sources)."""
    try:
        if (PRECOMPILED / "STAMP").read_text().strip() == s:
            for f in PRECOMPILED.iterdir():
                if f.suffix in (".nbi", ".nbc") and not (path / f.name).exists():
                    tmp = path / f"{f.name}.tmp.{uuid.uuid4().hex[:12]}"
                    shutil.copyfile(f, tmp)
                    os.replace(tmp, path / f.name)  # atomic: helper processes may fill it at the same time
    except OSError:  # no kernels compiled at build time (an editable install, a source checkout)
        pass
    try:
        (path / ".filled").touch()
    except OSError:
        pass


def _prune(base: Path, keep: Path) -> None:
    """Remove all but the :data:`KEEP` most recently modified stamp folders of the user's cache folder."""
    try:
        dirs = sorted((d for d in base.iterdir() if d.is_dir() and d != keep and len(d.name) == 16),
                      key=lambda d: d.stat().st_mtime, reverse=True)
        for d in dirs[KEEP - 1:]:
            shutil.rmtree(d, ignore_errors=True)
    except OSError:
        return


def export(dest: str | Path) -> int:
    """Copy this process's compiled kernels and their stamp into ``dest`` (the build step); files copied."""
    src = cache_dir()
    s = stamp()
    if src is None or s is None:
        raise RuntimeError("no stewart-uq kernel cache to export (numba's own locators are in use)")
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    n = 0
    for f in sorted(src.iterdir()):
        if f.suffix in (".nbi", ".nbc"):
            shutil.copyfile(f, dest / f.name)
            n += 1
    (dest / "STAMP").write_text(s + "\n")
    return n


_installed = False


def install() -> None:
    """Register the locator with numba (before the first ``cache=True`` function is defined; idempotent)."""
    global _installed
    if _installed:
        return
    _installed = True
    try:
        from numba.core.caching import CacheImpl, _CacheLocator
    except ImportError:  # another numba: its own caching
        return

    class _KernelLocator(_CacheLocator):
        """numba cache locator of the package's compiled functions (see the module docstring)."""

        def __init__(self, py_func: Any, path: Path) -> None:
            self._lineno = py_func.__code__.co_firstlineno
            self._path = str(path)

        def get_cache_path(self) -> str:
            return self._path

        def get_source_stamp(self) -> Any:
            return stamp()

        def get_disambiguator(self) -> str:
            return str(self._lineno)

        @classmethod
        def from_function(cls, py_func: Any, py_file: str) -> Any:
            try:
                if Path(py_file).resolve().parent != PACKAGE:
                    return None
            except OSError:
                return None
            path = cache_dir()
            return None if path is None else cls(py_func, path)

    CacheImpl._locator_classes.insert(0, _KernelLocator)
    _lock_saves()


def _lock_saves() -> None:
    """Serialise numba's cache writes in the package's cache folder across processes (POSIX file locks).

    numba saves an entry by reading the function's index, adding the entry and its data file, and writing
    the index back.  Two processes compiling two signatures of one function at the same moment (the
    one-sample and the SIMD-block kernels in ``warm_up``'s two processes) could otherwise drop one entry
    or give both the same data file.
    """
    try:
        import fcntl

        from numba.core.caching import IndexDataCacheFile
    except ImportError:  # not POSIX, or another numba
        return
    save = IndexDataCacheFile.save
    if getattr(save, "_stewart_uq_locked", False):
        return

    def locked_save(self: Any, key: Any, data: Any) -> Any:
        index = getattr(self, "_index_path", None)
        root = cache_dir()
        if index is None or root is None or Path(index).parent != root:
            return save(self, key, data)  # type: ignore[no-untyped-call]  # numba's internals: no annotations
        with open(index + ".lock", "wb") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            try:
                return save(self, key, data)  # type: ignore[no-untyped-call]
            finally:
                fcntl.flock(lock, fcntl.LOCK_UN)

    locked_save._stewart_uq_locked = True  # type: ignore[attr-defined]
    IndexDataCacheFile.save = locked_save  # type: ignore[method-assign]


install()
