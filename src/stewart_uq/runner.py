"""Chunked execution of studies: executors, checkpoints and resume.

A study is split into *tasks*, each a chunk of samples simulated in one
batched call.  A task is a pure function of its (picklable) specification,
so the numbers do not depend on the executor, the number of workers or the
order in which chunks finish: every random number is drawn once, for the
whole design, before the study is split.

Executors (all with the same small interface, :class:`Executor`):

- :class:`SerialExecutor`: in this process, one chunk at a time (the kernels
  still use all cores).
- :class:`ThreadExecutor`: threads of this process, one chunk and one driver
  thread each (the kernels release the GIL).
- :class:`ProcessExecutor`: a local process pool (one driver thread each).
- :class:`DaskExecutor`: ``dask.distributed``; a local cluster, or an existing
  one given by its scheduler address.

Checkpoints (:class:`ChunkStore`): every finished chunk is written at once to
its own NetCDF file in the output folder (serialised in memory, written with
plain file I/O to a temporary name, then renamed atomically), stamped with
the hash of the study configuration and a checksum of its content.  Running
the same study on the same folder again skips the finished chunks; a killed
run loses only the chunks in flight.  A different configuration on the same
folder is refused unless ``overwrite``.  One process at a time writes to a
folder: it holds an advisory lock (``.stewart-uq.lock``, with its PID).

Faults are library errors that say what is kept: :class:`CheckpointError`
(and its subclasses :class:`FolderLocked`, :class:`WorkerLost`),
:class:`StudyInterrupted` (a :class:`KeyboardInterrupt` with the number of
chunks saved) and :class:`SchedulerUnreachable`.
"""

from __future__ import annotations

import errno
import hashlib
import itertools
import json
import math
import os
import pickle
import shutil
import signal
import sys
import threading
import time
import uuid
from collections.abc import Callable, Iterable, Iterator, Mapping
from concurrent import futures
from concurrent.futures import (
    FIRST_COMPLETED,
    BrokenExecutor,
    Future,
    ProcessPoolExecutor,
    ThreadPoolExecutor,
    wait,
)
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Generic, Protocol, TypeVar

import numpy as np

from ._checks import did_you_mean

if TYPE_CHECKING:
    import xarray as xr

__all__ = [
    "CheckpointError",
    "ChunkStore",
    "DaskExecutor",
    "Executor",
    "FolderLocked",
    "ProcessExecutor",
    "SchedulerUnreachable",
    "SerialExecutor",
    "StudyInterrupted",
    "Task",
    "ThreadExecutor",
    "WorkerLost",
    "config_hash",
    "make_executor",
    "resolve_executor",
    "run_tasks",
]

ChunkResult = dict[str, np.ndarray]


class CheckpointError(RuntimeError):
    """A checkpoint folder that belongs to another study, a corrupt chunk file, or a failed write."""


class FolderLocked(CheckpointError):
    """The output folder is in use by another running study (another process holds its lock).

    Attributes
    ----------
    folder : Path
        The output folder.
    pid : int or None
        PID of the process holding the lock (``None`` if it could not be read).
    """

    def __init__(self, message: str, *, folder: Path, pid: int | None) -> None:
        super().__init__(message)
        self.folder = folder
        self.pid = pid


class WorkerLost(CheckpointError):
    """A worker process died (killed, out of memory, crashed) while computing chunks.

    Attributes
    ----------
    lost : list of str
        Keys of the chunks that were in flight and are lost.
    saved : int
        Chunks of the study saved in the output folder (0 without one).
    total : int
        Chunks of the study.
    """

    def __init__(self, message: str, *, lost: list[str], saved: int = 0, total: int = 0) -> None:
        super().__init__(message)
        self.lost = list(lost)
        self.saved = saved
        self.total = total


class StudyInterrupted(KeyboardInterrupt):
    """Ctrl-C (SIGINT) during :func:`run_tasks`; every chunk finished before it is saved.

    Attributes
    ----------
    saved : int
        Chunks of the study saved in the output folder (0 without one).
    total : int
        Chunks of the study.
    folder : Path or None
        The checkpoint folder (``None`` without one).
    """

    def __init__(self, message: str, *, saved: int, total: int, folder: Path | None) -> None:
        super().__init__(message)
        self.saved = saved
        self.total = total
        self.folder = folder


class SchedulerUnreachable(ConnectionError):
    """No Dask scheduler answered at the given address within the timeout."""


#: The payload of a task: what its task function takes.
P = TypeVar("P")


@dataclass(frozen=True)
class Task(Generic[P]):
    """One chunk of a study.

    Attributes
    ----------
    key : str
        Unique, file-name-safe name of the chunk within the study (``"s03-c0002"``).
    payload : P
        What the task function needs (picklable), e.g. the sample slice and the speed.
    """

    key: str
    payload: P


# ----------------------------------------------------------------------------- executors
class Executor(Protocol):
    """Runs ``fn(payload)`` for many tasks and yields results as they finish."""

    name: str

    def run(self, fn: Callable[[P], ChunkResult],
            tasks: list[Task[P]]) -> Iterator[tuple[Task[P], ChunkResult]]:
        """Yield ``(task, fn(task.payload))`` in completion order."""
        ...

    def close(self) -> None:
        """Release workers."""
        ...


class SerialExecutor:
    """Run the tasks one after another in this process."""

    name = "serial"

    def run(self, fn: Callable[[P], ChunkResult],
            tasks: list[Task[P]]) -> Iterator[tuple[Task[P], ChunkResult]]:
        for task in tasks:
            yield task, fn(task.payload)

    def close(self) -> None:
        return None


def _worker_init() -> None:
    # one driver thread per worker (process or Dask task thread): the executor provides the parallelism
    from . import _threads

    _threads.set_threads(1, this_thread=True)


#: Seconds between two checks of a pool worker that the process that started the study is alive.
PARENT_POLL = 0.5


def _pid_alive(pid: int) -> bool:
    """Whether process ``pid`` exists and is not a zombie."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            return fh.read().rsplit(b")", 1)[1].split()[0] != b"Z"
    except (OSError, IndexError):  # no /proc (macOS): existence is all we know
        return True


def _watch_parent(main_pid: int, ppid: int) -> None:
    while True:
        time.sleep(PARENT_POLL)
        if os.getppid() != ppid or not _pid_alive(main_pid):
            os._exit(70)  # the study's process is gone: nobody will collect this worker's results


def _process_worker_init(main_pid: int) -> None:
    """Initializer of :class:`ProcessExecutor` workers: one driver thread, and exit when the study dies.

    A worker blocks on its task queue, whose pipe stays open while any worker lives, so a kill -9 of
    the study's process would leave the workers (and the forkserver and resource tracker they keep
    alive) behind.  A daemon thread polls every :data:`PARENT_POLL` s that the study's process (and the
    worker's own parent, the forkserver) are alive and ends the worker otherwise.
    """
    _worker_init()
    threading.Thread(target=_watch_parent, args=(main_pid, os.getppid()), name="stewart-uq-parent-watch",
                     daemon=True).start()


def _call(fn_payload: tuple[Callable[[Any], ChunkResult], Any]) -> ChunkResult:
    fn, payload = fn_payload
    _worker_init()
    return fn(payload)


def _run_on_pool(pool: futures.Executor, workers: int, fn: Callable[[P], ChunkResult], tasks: list[Task[P]],
                 pending: dict[Future[ChunkResult], Task[P]] | None = None
                 ) -> Iterator[tuple[Task[P], ChunkResult]]:
    """Submit tasks to a ``concurrent.futures`` pool, at most 2 per worker in flight (bounded memory).

    ``pending`` (filled here) lets the caller see the futures in flight.  A broken pool (a worker
    died) raises :class:`WorkerLost` naming the chunks in flight.
    """
    pending = {} if pending is None else pending
    it = iter(tasks)
    try:
        for task in it:
            pending[pool.submit(fn, task.payload)] = task
            if len(pending) >= 2 * workers:
                break
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                task = pending.pop(fut)
                try:
                    res = fut.result()
                except BrokenExecutor:
                    pending[fut] = task
                    raise
                except (pickle.PicklingError, AttributeError, TypeError) as exc:
                    if not isinstance(exc, pickle.PicklingError) and "pickle" not in str(exc):
                        raise  # the task's own error
                    raise ValueError(f"the task cannot be sent to the worker processes ({exc}): with executor "
                                     "'processes' or 'dask' the model must be a function defined at module level "
                                     "(not a lambda or a nested function) or an instance of such a class; or use "
                                     "executor 'threads'") from None
                yield task, res
                nxt = next(it, None)
                if nxt is not None:
                    pending[pool.submit(fn, nxt.payload)] = nxt
    except BrokenExecutor as exc:
        lost = sorted(t.key for t in pending.values())
        raise WorkerLost(f"a worker process died (killed, out of memory or crashed: {exc}) while computing "
                         f"chunk(s) {', '.join(lost)}", lost=lost) from exc


class _PoolExecutor:
    """An executor on a ``concurrent.futures`` pool of ``workers``, started on first use."""

    name = "pool"

    def __init__(self, workers: int | None = None) -> None:
        self.workers = _check_workers(workers)
        self._pool: futures.Executor | None = None
        self._pending: dict[Future[ChunkResult], Task[Any]] = {}  # the last run's tasks in flight

    def _make_pool(self) -> futures.Executor:
        raise NotImplementedError

    def run(self, fn: Callable[[P], ChunkResult],
            tasks: list[Task[P]]) -> Iterator[tuple[Task[P], ChunkResult]]:
        if self._pool is None:
            self._pool = self._make_pool()
        self._pending = {}
        yield from _run_on_pool(self._pool, self.workers, fn, tasks, self._pending)

    def drain(self) -> list[tuple[Task[Any], ChunkResult]]:
        """Results of the chunks in flight that have already finished (after an interrupt)."""
        out = []
        for fut, task in list(self._pending.items()):
            if fut.done() and not fut.cancelled() and fut.exception() is None:
                out.append((task, fut.result()))
        return out

    def abort(self) -> None:
        """Stop at once: cancel the chunks not started, do not wait for those running."""
        if self._pool is not None:
            for fut in self._pending:
                fut.cancel()
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class ThreadExecutor(_PoolExecutor):
    """A pool of ``workers`` threads of this process, one driver thread each.

    The compiled kernels release the GIL, so the workers simulate chunks in
    parallel while the calling thread writes checkpoints and reduces results
    (work that leaves a core idle with :class:`SerialExecutor`); no process
    start-up, no pickling.  The default for ``workers`` is the number of
    cores.
    """

    name = "threads"

    def _make_pool(self) -> ThreadPoolExecutor:
        return ThreadPoolExecutor(max_workers=self.workers, thread_name_prefix="stewart-uq-task",
                                  initializer=_worker_init)

    def drain(self) -> list[tuple[Task[Any], ChunkResult]]:
        """After an interrupt: cancel the chunks not started and wait for the running ones.

        Threads cannot be stopped and the interpreter waits for them at exit anyway, so their chunks
        are collected (and saved by :func:`run_tasks`); a second Ctrl-C stops the wait.
        """
        for fut in self._pending:
            fut.cancel()
        running = [f for f in self._pending if not f.cancelled()]
        try:
            wait(running)
        except KeyboardInterrupt:
            pass
        return super().drain()


class ProcessExecutor(_PoolExecutor):
    """A local pool of ``workers`` processes (``concurrent.futures``)."""

    name = "processes"

    def _make_pool(self) -> ProcessPoolExecutor:
        import multiprocessing as mp

        ctx = mp.get_context("spawn" if sys.platform == "darwin" else "forkserver")
        return ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx, initializer=_process_worker_init,
                                   initargs=(os.getpid(),))

    def abort(self) -> None:
        """Stop at once: cancel the chunks not started and end the workers (their chunks are lost)."""
        pool = self._pool
        procs = list(getattr(pool, "_processes", {}).values()) if pool is not None else []
        super().abort()
        for proc in procs:
            try:
                proc.terminate()
            except (OSError, AttributeError):  # already gone
                pass


#: Seconds :class:`DaskExecutor` waits for a scheduler given by its address.
DASK_CONNECT_TIMEOUT = 15.0


class DaskExecutor:
    """Run the tasks on a ``dask.distributed`` cluster.

    Parameters
    ----------
    scheduler : str, optional
        Address of an existing scheduler (``"tcp://host:8786"``).  Without it a
        :class:`distributed.LocalCluster` of ``workers`` single-threaded
        worker processes is started (and closed by :meth:`close`).
    workers : int, optional
        Workers of the local cluster (default: the number of cores).
    timeout : float
        Seconds to wait for the scheduler at ``scheduler`` to answer before
        raising :class:`SchedulerUnreachable`.
    """

    name = "dask"

    def __init__(self, scheduler: str | None = None, workers: int | None = None, *,
                 timeout: float = DASK_CONNECT_TIMEOUT) -> None:
        try:
            from distributed import Client, LocalCluster
        except ImportError as exc:  # pragma: no cover - optional dependency
            raise ImportError(
                "the dask executor needs dask.distributed: pip install 'stewart-uq[dask]'"
            ) from exc
        self.scheduler = scheduler
        self.workers = _check_workers(workers)
        self._cluster = None
        if scheduler is None:
            self._cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                         dashboard_address=None)
            self.client = Client(self._cluster)
        else:
            try:
                self.client = Client(scheduler, timeout=timeout)
            except (OSError, TimeoutError, ValueError) as exc:  # refused, timed out, malformed address
                raise SchedulerUnreachable(
                    f"no Dask scheduler answered at scheduler = {scheduler!r} within {timeout:g} s ({exc}); "
                    "check the address (tcp://host:port) and that the scheduler is running"
                ) from exc
        self.client.run(_worker_init)

    def run(self, fn: Callable[[P], ChunkResult],
            tasks: list[Task[P]]) -> Iterator[tuple[Task[P], ChunkResult]]:
        from distributed import as_completed

        # A fresh token per run: keys must never repeat on a scheduler (id(tasks) is reused by
        # CPython and collides across clients of a shared cluster, and Dask hands back the result
        # of a live future with the same key, whatever the payload).  _call sets numba to one
        # thread in the thread that runs the task (client.run only reaches the worker's main thread).
        token = uuid.uuid4().hex
        from distributed import KilledWorker

        # back-pressure, as the pool executors: at most a few tasks per worker in flight, the next one submitted
        # as one finishes, so that a large study neither floods the scheduler nor holds every payload at once
        pending = iter(tasks)
        futures: dict[Any, Task[P]] = {}  # dask futures (untyped) -> their task
        ac = as_completed()

        def submit(n: int) -> None:
            for task in itertools.islice(pending, n):
                fut = self.client.submit(_call, (fn, task.payload), key=f"stewart-uq-{task.key}-{token}", pure=False)
                futures[fut] = task
                ac.add(fut)

        submit(self.in_flight())
        for fut in ac:
            task = futures.pop(fut)
            try:
                result = fut.result()
            except KilledWorker as exc:
                lost = sorted([task.key, *(t.key for t in futures.values())])
                for f in futures:
                    f.cancel()
                raise WorkerLost(f"Dask workers died computing chunk {task.key} ({exc}); chunk(s) lost: "
                                 f"{', '.join(lost)}", lost=lost) from exc
            fut.release()
            submit(1)
            yield task, result

    def in_flight(self) -> int:
        """Tasks submitted at once: two per worker thread of the cluster (at least 2)."""
        try:
            threads = sum(w.get("nthreads", 1) for w in self.client.scheduler_info()["workers"].values())
        except Exception:  # pragma: no cover - a scheduler that does not report its workers
            threads = self.workers
        return max(2, 2 * int(threads or self.workers))

    def close(self) -> None:
        self.client.close()
        if self._cluster is not None:
            self._cluster.close()


def _cgroup_cpus(root: str = "/sys/fs/cgroup") -> float | None:
    """The CPU quota of this process's cgroup (v2 ``cpu.max`` or v1 ``cpu.cfs_quota_us``), or None."""
    try:
        text = Path(root, "cpu.max").read_text().split()
        if text and text[0] != "max":
            return float(text[0]) / float(text[1])
    except (OSError, ValueError, IndexError):
        pass
    try:
        quota = float(Path(root, "cpu", "cpu.cfs_quota_us").read_text())
        period = float(Path(root, "cpu", "cpu.cfs_period_us").read_text())
        if quota > 0 and period > 0:
            return quota / period
    except (OSError, ValueError):
        pass
    return None


def _available_cpus() -> int:
    """CPUs this process may use: its affinity mask, capped by the cgroup CPU quota (containers)."""
    try:
        n = max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # macOS, Windows
        n = max(1, os.cpu_count() or 1)
    quota = _cgroup_cpus()
    if quota is not None:
        n = max(1, min(n, math.ceil(quota)))
    return n


def _check_workers(workers: int | None) -> int:
    if workers is None:
        return _available_cpus()
    w = int(workers)
    if w < 1:
        raise ValueError(f"workers = {workers!r} is outside the allowed range [1, inf)")
    return w


def make_executor(kind: str = "serial", *, workers: int | None = None, scheduler: str | None = None) -> Executor:
    """Build an executor by name: ``"serial"``, ``"threads"``, ``"processes"`` or ``"dask"``.

    A ``scheduler`` address is a Dask setting: with any other ``kind`` it is an error (never ignored).
    """
    if scheduler is not None and kind != "dask":
        raise ValueError(f"scheduler = {scheduler!r} is a Dask scheduler address, but executor = {kind!r}: "
                         "use executor 'dask' with a scheduler, or drop the scheduler")
    if kind == "serial":
        return SerialExecutor()
    if kind == "threads":
        return ThreadExecutor(workers)
    if kind == "processes":
        return ProcessExecutor(workers)
    if kind == "dask":
        return DaskExecutor(scheduler, workers)
    raise ValueError(f"executor = {kind!r} is not one of 'serial', 'threads', 'processes', 'dask'"
                     + did_you_mean(kind, ("serial", "threads", "processes", "dask")))


def resolve_executor(executor: Executor | str | None, default: str = "serial", *, workers: int | None = None,
                     scheduler: str | None = None) -> tuple[Executor, bool]:
    """An executor object, and whether it was built here (the caller then closes it).

    An object is returned as it is; a name (or ``None``: ``default``) is built by :func:`make_executor` with
    ``workers`` and ``scheduler``.
    """
    if executor is None or isinstance(executor, str):
        return make_executor(executor or default, workers=workers, scheduler=scheduler), True
    return executor, False


# ----------------------------------------------------------------------------- checkpoints
def _canonical(obj: Any) -> Any:
    if isinstance(obj, Mapping):
        return {str(k): _canonical(v) for k, v in sorted(obj.items(), key=lambda kv: str(kv[0]))}
    if isinstance(obj, (list, tuple)):
        return [_canonical(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return {"__array__": obj.dtype.str, "shape": list(obj.shape),
                "sha256": hashlib.sha256(np.ascontiguousarray(obj).tobytes()).hexdigest()}
    if isinstance(obj, (np.floating, float)):
        return float(obj).hex()
    if isinstance(obj, (np.integer, int, bool, str)) or obj is None:
        return obj if not isinstance(obj, np.integer) else int(obj)
    return repr(obj)


def config_hash(config: Mapping[str, Any]) -> str:
    """SHA-256 of a canonical JSON form of a study configuration (floats hashed exactly)."""
    text = json.dumps(_canonical(config), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _content_checksum(arrays: Mapping[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(name.encode())
        h.update(a.dtype.str.encode())
        h.update(repr(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


@contextmanager
def _ctrl_c_after() -> Iterator[None]:
    """Hold a Ctrl-C (SIGINT) that arrives inside the block until the block has finished, then deliver it.

    Serialising and writing a file takes milliseconds; interrupted half-way, HDF5's objects are left half
    built (and report errors when collected) and the finished chunk would be lost.  Only in the main thread
    and only when SIGINT has a Python handler (a signal handler can be set nowhere else); otherwise the block
    runs as it is.  A block that raises raises its own error, and a Ctrl-C held during it is dropped (the run
    stops either way).
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    handler = signal.getsignal(signal.SIGINT)
    if not callable(handler):  # ignored, or the default action: nothing to hold
        yield
        return
    held: list[Any] = []
    signal.signal(signal.SIGINT, lambda signum, frame: held.append(frame))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, handler)
    if held:
        handler(signal.SIGINT, held[0])  # the handler the block interrupted would have run (KeyboardInterrupt)


def _write_file(path: Path, data: bytes | memoryview) -> None:
    """Write ``data`` to a new file ``path`` with plain file I/O, fsync'd (raises OSError, e.g. ENOSPC)."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    try:
        view = memoryview(data).cast("B")
        while view:
            n = os.write(fd, view)
            view = view[n:]
        os.fsync(fd)
    finally:
        os.close(fd)


def _netcdf_bytes(ds: xr.Dataset) -> memoryview:
    """A Dataset serialised to NetCDF-4 in memory (HDF5 never touches the disk, so a full disk is an
    ordinary ``OSError`` of the plain write that follows, not a crash inside HDF5)."""
    if "distributed" in sys.modules:
        # with a Dask client in this process xarray would take a distributed lock named after the
        # in-memory target, which the scheduler does not know: serialise with dask's local scheduler
        import dask

        with dask.config.set(scheduler="synchronous"):
            return memoryview(ds.to_netcdf(engine="h5netcdf"))
    return memoryview(ds.to_netcdf(engine="h5netcdf"))


def _write_atomic(path: Path, data: bytes | memoryview) -> None:
    """Write through a hidden temporary file in the same folder and an atomic rename; no partial file
    is left under either name if the write fails."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        _write_file(tmp, data)
    except OSError:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise
    os.replace(tmp, path)


# ----------------------------------------------------------------------------- folder lock
_LOCK_NAME = ".stewart-uq.lock"
_HELD: dict[str, list[Any]] = {}  # lock path -> [open file, reference count] held by this process
_HELD_LOCK = threading.Lock()


def _read_pid(path: Path) -> int | None:
    try:
        return int(path.read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return None


def _acquire_folder_lock(folder: Path) -> str:
    """Take the advisory lock of an output folder for this process (re-entrant within a process).

    With ``fcntl`` (POSIX) the lock is an ``flock`` on ``folder/.stewart-uq.lock``, released by the
    kernel when the process ends however it ends, so the lock of a dead process is free; without it,
    the file is created exclusively and a file naming a dead PID is taken over.  The file holds the
    owner's PID for the message of :class:`FolderLocked`.
    """
    try:
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / _LOCK_NAME
        key = str(path.resolve())
        return _lock(folder, path, key)
    except OSError as exc:  # a file, below a file, read-only, ...
        raise CheckpointError(f"cannot use the output folder {folder}: {exc.strerror or exc}") from exc


def _lock(folder: Path, path: Path, key: str) -> str:
    with _HELD_LOCK:
        if key in _HELD:
            _HELD[key][1] += 1
            return key
        try:
            import fcntl
        except ImportError:  # pragma: no cover - Windows
            _HELD[key] = [_exclusive_lock_file(path), 1, True]
            return key
        else:
            fh = open(path, "a+")  # held open for the life of the lock
            try:
                fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                fh.close()
                if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    raise
                pid = _read_pid(path)
                raise FolderLocked(
                    f"{folder} is in use by another stewart-uq run (PID {pid if pid is not None else 'unknown'}); "
                    "wait for it to finish or stop it, or use another output folder", folder=folder, pid=pid,
                ) from None
            fh.seek(0)
            fh.truncate()
            fh.write(f"{os.getpid()}\n")
            fh.flush()
        _HELD[key] = [fh, 1, False]
    return key


def _exclusive_lock_file(path: Path) -> Any:  # pragma: no cover - platforms without fcntl
    for _ in range(2):
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            pid = _read_pid(path)
            if pid is not None and pid != os.getpid() and _pid_alive(pid):
                raise FolderLocked(f"{path.parent} is in use by another stewart-uq run (PID {pid}); wait for it "
                                   "to finish or stop it, or use another output folder",
                                   folder=path.parent, pid=pid) from None
            path.unlink(missing_ok=True)  # stale: its owner is dead
            continue
        os.write(fd, f"{os.getpid()}\n".encode())
        return os.fdopen(fd, "w")
    raise FolderLocked(f"could not take the lock {path}", folder=path.parent, pid=_read_pid(path))


def _release_folder_lock(key: str) -> None:
    with _HELD_LOCK:
        held = _HELD.get(key)
        if held is None:
            return
        held[1] -= 1
        if held[1] > 0:
            return
        del _HELD[key]
        fh, _, remove = held
        try:
            if remove:  # pragma: no cover - exclusive-file lock: remove it (an flock needs no cleanup)
                Path(key).unlink(missing_ok=True)
        finally:
            fh.close()


class ChunkStore:
    """One folder of per-chunk NetCDF checkpoints of one study.

    Parameters
    ----------
    folder : path
        Output folder; ``folder/chunks/`` holds the chunk files and
        ``folder/chunks/study.json`` the configuration and its hash.
    config : mapping
        The study configuration (JSON-able; hashed with :func:`config_hash`).
    overwrite : bool
        Discard checkpoints of a different configuration instead of refusing.

    Raises
    ------
    FolderLocked
        Another process is writing to ``folder`` (it holds its lock).

    Notes
    -----
    The store holds the folder's lock (``folder/.stewart-uq.lock``) until
    :meth:`close` (also as a context manager, and when the process ends).
    """

    def __init__(self, folder: str | Path, config: Mapping[str, Any], *, overwrite: bool = False) -> None:
        self.folder = Path(folder) / "chunks"
        self.hash = config_hash(config)
        self._lock: str | None = _acquire_folder_lock(Path(folder))
        try:
            self._open(config, overwrite)
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        """Release the folder's lock (the checkpoints stay)."""
        if self._lock is not None:
            _release_folder_lock(self._lock)
            self._lock = None

    def __enter__(self) -> ChunkStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # interpreter shutdown
            pass

    def _open(self, config: Mapping[str, Any], overwrite: bool) -> None:
        manifest = self.folder / "study.json"
        if manifest.exists():
            try:
                old = json.loads(manifest.read_text())
                old_hash = old["config_hash"]
            except (ValueError, KeyError) as exc:
                if not overwrite:
                    raise CheckpointError(f"{manifest} is unreadable ({exc}); use overwrite to start afresh") from exc
                old_hash = None
            if old_hash != self.hash:
                if not overwrite:
                    raise CheckpointError(
                        f"{self.folder} holds checkpoints of a different study configuration "
                        f"(hash {str(old_hash)[:12]}..., this one {self.hash[:12]}...); use another output "
                        "folder, or --overwrite to discard them"
                    )
                shutil.rmtree(self.folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        if not manifest.exists():
            text = json.dumps({"config_hash": self.hash, "config": _canonical(config)}, indent=1)
            try:
                _write_atomic(manifest, text.encode())
            except OSError as exc:
                raise CheckpointError(f"cannot write {manifest}: {exc}") from exc

    def path(self, key: str) -> Path:
        """File of a chunk."""
        return self.folder / f"{key}.nc"

    def write(self, key: str, arrays: Mapping[str, np.ndarray]) -> None:
        """Write a finished chunk atomically (serialised in memory; temporary file, fsync, rename).

        Raises
        ------
        CheckpointError
            The file could not be written (disk full, read-only, ...); the
            message says that the chunks already written are kept.
        """
        import xarray as xr

        ds = xr.Dataset({name: (tuple(f"{name}_d{i}" for i in range(np.ndim(a))), np.asarray(a))
                         for name, a in arrays.items()})
        ds.attrs["config_hash"] = self.hash
        ds.attrs["checksum"] = _content_checksum({k: np.asarray(v) for k, v in arrays.items()})
        ds.attrs["key"] = key
        try:
            with _ctrl_c_after():  # a Ctrl-C lets the chunk finish writing
                _write_atomic(self.path(key), _netcdf_bytes(ds))
        except OSError as exc:
            n = len(self.finished())
            full = " (disk full)" if exc.errno in (errno.ENOSPC, errno.EDQUOT) else ""
            raise CheckpointError(
                f"cannot write checkpoint {self.path(key)}{full}: {exc.strerror or exc}; the {n} chunk(s) already "
                f"written in {self.folder} are kept: free space (or fix the folder) and rerun the same command "
                "to resume"
            ) from exc

    def read(self, key: str) -> ChunkResult:
        """Read and verify a chunk; raises :class:`CheckpointError` if foreign or corrupt."""
        import xarray as xr

        path = self.path(key)
        try:
            with xr.open_dataset(path, engine="h5netcdf") as ds:
                arrays = {str(name): ds[name].values.copy() for name in ds.data_vars}
                attrs = dict(ds.attrs)
        except Exception as exc:
            raise CheckpointError(f"checkpoint {path} is unreadable: {exc}") from exc
        if attrs.get("config_hash") != self.hash:
            raise CheckpointError(f"checkpoint {path} belongs to another study configuration")
        if attrs.get("key") != key:  # e.g. a file copied or renamed onto another chunk's name
            raise CheckpointError(f"checkpoint {path} holds chunk {attrs.get('key')!r}, not {key!r}")
        if attrs.get("checksum") != _content_checksum(arrays):
            raise CheckpointError(f"checkpoint {path} is corrupt (checksum mismatch)")
        return arrays

    def finished(self) -> set[str]:
        """Keys of the chunk files present (not yet verified)."""
        return {p.stem for p in self.folder.glob("*.nc")}


# ----------------------------------------------------------------------------- driver
@dataclass
class RunStats:
    """What :func:`run_tasks` did."""

    n_tasks: int = 0
    computed: int = 0
    resumed: int = 0
    recomputed_corrupt: int = 0
    wall_time: float = 0.0


def run_tasks(
    fn: Callable[[P], ChunkResult],
    tasks: Iterable[Task[P]],
    consume: Callable[[Task[P], ChunkResult], None],
    *,
    executor: Executor | None = None,
    store: ChunkStore | None = None,
    progress: bool | str = False,
) -> RunStats:
    """Run tasks, skipping those already checkpointed, and hand every chunk result to ``consume``.

    Results are not retained here: ``consume`` reduces them as they come
    (checkpointed chunks first, in task order, then the computed ones in
    completion order), so memory stays at a few chunks.

    Parameters
    ----------
    fn : callable
        ``fn(payload) -> dict of arrays``; must be picklable for process and
        Dask executors (a module-level function).
    tasks : iterable of Task
    consume : callable
        ``consume(task, result)``, called once per task.
    executor : Executor, optional
        Default :class:`SerialExecutor`.
    store : ChunkStore, optional
        Checkpoints: finished chunks are read from it and new ones written
        to it as soon as they complete.  A corrupt or foreign chunk file is
        reported on stderr and recomputed.
    progress : bool or str
        Show a progress bar (tqdm) on stderr; a string is its label.

    Returns
    -------
    RunStats

    Raises
    ------
    StudyInterrupted
        On Ctrl-C (``KeyboardInterrupt``): the chunks finished before it
        (including those finished in the pool but not yet collected) are
        saved first; ``.saved`` and ``.total`` count them.
    WorkerLost
        A pool worker died; names the chunks lost and counts those saved.
    CheckpointError
        A checkpoint could not be written (e.g. disk full); the chunks
        already written are kept.
    """
    t0 = time.perf_counter()
    tasks = list(tasks)
    keys = [t.key for t in tasks]
    if len(set(keys)) != len(keys):
        raise ValueError("run_tasks: task keys must be unique")
    executor = SerialExecutor() if executor is None else executor
    stats = RunStats(n_tasks=len(tasks))
    todo: list[Task[P]] = []
    if store is not None:
        have = store.finished()
        for t in tasks:
            if t.key in have:
                try:
                    res = store.read(t.key)
                except CheckpointError as exc:
                    print(f"stewart-uq: {exc}; recomputing it", file=sys.stderr)
                    stats.recomputed_corrupt += 1
                else:
                    consume(t, res)
                    stats.resumed += 1
                    continue
            todo.append(t)
    else:
        todo = tasks
    bar = None
    if progress and todo:
        from tqdm import tqdm

        bar = tqdm(total=len(tasks), initial=len(tasks) - len(todo), unit="chunk",
                   desc=progress if isinstance(progress, str) else None, file=sys.stderr, leave=False)
    written: set[str] = set()

    def saved() -> int:
        return 0 if store is None else stats.resumed + len(written)

    def write(key: str, res: ChunkResult) -> None:
        # a Ctrl-C held during the write (ChunkStore.write) is raised once the chunk is on disk: count it then
        assert store is not None
        try:
            store.write(key, res)
        finally:
            if store.path(key).exists():
                written.add(key)

    try:
        for task, res in executor.run(fn, todo):
            res = {k: np.asarray(v) for k, v in res.items()}
            if store is not None:
                write(task.key, res)
            consume(task, res)
            stats.computed += 1
            if bar is not None:
                bar.update(1)
    except KeyboardInterrupt as exc:
        if isinstance(exc, StudyInterrupted):
            raise
        # keep what is finished: chunks done in the pool but not yet collected are written too
        if store is not None:
            drain = getattr(executor, "drain", None)
            for task, res in (drain() if drain is not None else []):
                if task.key not in written:
                    write(task.key, {k: np.asarray(v) for k, v in res.items()})
        abort = getattr(executor, "abort", None)
        if abort is not None:
            abort()
        where = "" if store is None else f" in {store.folder}"
        raise StudyInterrupted(
            f"interrupted; {saved()} of {len(tasks)} chunks saved{where}"
            + ("; rerun the same command to resume" if store is not None else " (no output folder: nothing kept)"),
            saved=saved(), total=len(tasks), folder=None if store is None else store.folder,
        ) from exc
    except WorkerLost as exc:
        abort = getattr(executor, "abort", None)
        if abort is not None:
            abort()
        where = (f"{saved()} of {len(tasks)} chunks are saved in {store.folder}; rerun the same command to resume"
                 if store is not None else "no output folder: nothing is saved")
        raise WorkerLost(f"{exc}; {where}", lost=exc.lost, saved=saved(), total=len(tasks)) from exc
    finally:
        if bar is not None:
            bar.close()
    stats.wall_time = time.perf_counter() - t0
    return stats


def run_study(
    fn: Callable[[P], ChunkResult],
    tasks: Iterable[Task[P]],
    consume: Callable[[Task[P], ChunkResult], None],
    *,
    config: Mapping[str, Any],
    executor: Executor | str | None = None,
    out: str | Path | None = None,
    overwrite: bool = False,
    progress: bool | str = False,
) -> tuple[RunStats, str]:
    """:func:`run_tasks` with the study's checkpoint store and executor set up (and closed if built here).

    ``executor`` is an executor object (left open) or a name for :func:`make_executor` (default
    ``"serial"``); with ``out``, chunks are checkpointed in a :class:`ChunkStore` of ``config``.
    Returns the run statistics and the executor's name.
    """
    store = ChunkStore(out, config, overwrite=overwrite) if out is not None else None
    try:
        ex, own = resolve_executor(executor)
        try:
            stats = run_tasks(fn, tasks, consume, executor=ex, store=store, progress=progress)
        finally:
            if own:
                ex.close()
    finally:
        if store is not None:
            store.close()
    return stats, getattr(ex, "name", type(ex).__name__)


class OrderedFeed:
    """Feed chunk results to ``sink`` in chunk-index order, buffering early arrivals.

    Reductions whose floating-point result depends on the order of the
    additions (sums, Welford moments) then give the same bits whatever the
    executor or the completion order.
    """

    def __init__(self, sink: Callable[[int, ChunkResult], None]) -> None:
        self.sink = sink
        self.next = 0
        self.buffer: dict[int, ChunkResult] = {}

    def add(self, index: int, result: ChunkResult) -> None:
        """Accept chunk ``index``; flush every chunk that is now in order."""
        self.buffer[index] = result
        while self.next in self.buffer:
            self.sink(self.next, self.buffer.pop(self.next))
            self.next += 1


def write_netcdf_atomic(ds: xr.Dataset, path: str | Path) -> Path:
    """Write an xarray Dataset to ``path`` through a temporary file and an atomic rename.

    Raises
    ------
    CheckpointError
        The file could not be written (disk full, read-only folder, ...).
    """
    path = Path(path)
    try:
        with _ctrl_c_after():  # a Ctrl-C lets the file finish writing
            # in memory first: a full disk is an OSError of the plain write, not a crash in HDF5
            _write_atomic(path, _netcdf_bytes(ds))
    except OSError as exc:
        full = " (disk full)" if exc.errno in (errno.ENOSPC, errno.EDQUOT) else ""
        raise CheckpointError(
            f"cannot write {path}{full}: {exc.strerror or exc}; no partial file is left, and the checkpoints of "
            "a study are kept: free space (or fix the folder) and rerun the same command"
        ) from exc
    return path


def chunk_ranges(n: int, chunk_size: int) -> list[tuple[int, int]]:
    """Split ``range(n)`` into consecutive ``[start, stop)`` chunks of ``chunk_size``."""
    if int(chunk_size) < 1:
        raise ValueError(f"chunk_size = {chunk_size!r} is outside the allowed range [1, inf)")
    return [(a, min(a + int(chunk_size), n)) for a in range(0, n, int(chunk_size))]
