"""Threads of the compiled batch drivers: how many, and a light pool of helper threads.

A driver (:class:`stewart_uq._drivers.Driver`) is compiled once with the GIL
released; a parallel run calls it at the same time on the calling thread and
on ``get_threads() - 1`` helper threads, which share its work counter.  The
helpers are persistent threads, each started and joined by a pair of locks:
a run costs two lock hand-offs per helper (~20 us on the 2-core VM of
``BENCHMARKS.md``), a third of a ``concurrent.futures`` round trip.

Only one parallel run uses the helpers at a time; a run that finds them busy
(a driver called from several threads at once) runs on its caller's thread
alone, so threads never pile up beyond ``get_threads()``.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from typing import Any

import numba

from ._checks import is_integer

__all__ = ["get_threads", "run_parallel", "set_threads"]


def _default_threads() -> int:
    """``NUMBA_NUM_THREADS``: numba's default, the number of CPUs available (affinity, cgroups)."""
    # numba.config sets its options at import time, so numba's annotations do not list them
    return max(1, int(numba.config.NUMBA_NUM_THREADS))  # type: ignore[attr-defined]


_THREADS = _default_threads()
_LOCAL = threading.local()


def set_threads(n: int, *, this_thread: bool = False) -> None:
    """Set the number of threads the compiled batch drivers run on (1: the calling thread only).

    Parameters
    ----------
    n : int
        Threads, ``1 <= n <= 256``.  The default is ``NUMBA_NUM_THREADS``
        (the number of CPUs available).
    this_thread : bool
        Only for the drivers called from the calling thread (like numba's
        ``set_num_threads``).  The executors' workers use it, so that each
        task run by a pool or Dask worker thread gets one driver thread.
    """
    global _THREADS
    if not is_integer(n) or not 1 <= int(n) <= 256:
        raise ValueError(f"threads = {n!r}: must be an integer in [1, 256]")
    if this_thread:
        _LOCAL.threads = int(n)
    else:
        _THREADS = int(n)


def get_threads() -> int:
    """Number of threads the drivers called from this thread run on (see :func:`set_threads`)."""
    return int(getattr(_LOCAL, "threads", _THREADS))


class _Helper:
    """A persistent daemon thread that runs one job each time its ``start`` lock is released."""

    def __init__(self) -> None:
        self.start = threading.Lock()
        self.done = threading.Lock()
        self.start.acquire()
        self.done.acquire()
        self.job: tuple[Callable[..., Any], tuple[Any, ...]] | None = None
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._loop, name="stewart-uq-driver", daemon=True)
        self.thread.start()

    def _loop(self) -> None:
        while True:
            self.start.acquire()
            assert self.job is not None  # set before start is released
            fn, args = self.job
            try:
                fn(*args)
            except BaseException as exc:  # handed to the caller
                self.error = exc
            self.done.release()


_HELPERS: list[_Helper] = []
_BUSY = threading.Lock()


def _reset_after_fork() -> None:  # a forked child has none of the parent's threads
    global _BUSY
    _HELPERS.clear()
    _BUSY = threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_reset_after_fork)


def run_parallel(fn: Callable[..., Any], args: tuple[Any, ...]) -> None:
    """Call ``fn(*args)`` on this thread and at once on ``get_threads() - 1`` helper threads.

    ``fn`` must release the GIL and share out its work itself (the drivers
    take chunks from a shared counter in ``args``).  The first exception
    raised on any thread is re-raised here, after all have finished.
    """
    n_helpers = get_threads() - 1
    if n_helpers < 1 or not _BUSY.acquire(blocking=False):
        fn(*args)
        return
    try:
        while len(_HELPERS) < n_helpers:
            _HELPERS.append(_Helper())
        used = _HELPERS[:n_helpers]
        for h in used:
            h.job, h.error = (fn, args), None
            h.start.release()
        error: BaseException | None = None
        try:
            fn(*args)
        except BaseException as exc:
            error = exc
        for h in used:
            while True:  # wait for every helper even through a KeyboardInterrupt: they write into args
                try:
                    h.done.acquire()
                    break
                except BaseException as exc:
                    error = error or exc
            h.job = None
            error = error or h.error
        if error is not None:
            raise error
    finally:
        _BUSY.release()
