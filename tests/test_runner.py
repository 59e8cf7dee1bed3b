"""Chunked runner (issue 7): checkpoints, configuration hashing, ordering, executors, resume counts.

References: the specification of issue 7 ("Scale out and never lose work": atomic per-chunk
checkpoints stamped with the configuration hash; resume skips finished chunks; a foreign
configuration is refused unless overwrite; a corrupt file is never trusted) and the docstrings
of :mod:`stewart_uq.runner`.  The task function here is a cheap pure function of its payload,
so every expected value is computed independently by calling it directly.
"""

from __future__ import annotations

import json
import os
import re
import shutil

import numpy as np
import pytest

from stewart_uq.runner import (
    CheckpointError,
    ChunkStore,
    OrderedFeed,
    ProcessExecutor,
    SerialExecutor,
    Task,
    ThreadExecutor,
    chunk_ranges,
    config_hash,
    make_executor,
    run_tasks,
)

CFG = {"study": "unit", "n": 7, "x": 0.1}
OTHER = {"study": "unit", "n": 7, "x": 0.2}


def _fn(payload: dict) -> dict[str, np.ndarray]:
    """A pure task function (module level: picklable): a few arrays derived from the payload."""
    i = int(payload["i"])
    x = np.linspace(0.0, 1.0, 11) * (i + 1) + payload["x"]
    return {"x": x, "status": np.full(3, i, dtype=np.int64), "grid": np.outer(x[:4], x[:3])}


def _tasks(n: int = 7, x: float = 0.1) -> list[Task]:
    return [Task(key=f"t-c{i:05d}", payload={"i": i, "x": x}) for i in range(n)]


def _run(store: ChunkStore | None, tasks: list[Task], executor=None):  # type: ignore[no-untyped-def]
    got: dict[str, dict[str, np.ndarray]] = {}
    order: list[str] = []

    def consume(task: Task, res: dict[str, np.ndarray]) -> None:
        assert task.key not in got, "a task was consumed twice"
        got[task.key] = res
        order.append(task.key)

    stats = run_tasks(_fn, tasks, consume, executor=executor, store=store)
    return stats, got, order


def _assert_same(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    assert sorted(a) == sorted(b)
    for name in a:
        assert a[name].dtype == b[name].dtype and a[name].shape == b[name].shape, name
        assert np.ascontiguousarray(a[name]).tobytes() == np.ascontiguousarray(b[name]).tobytes(), name


# ----------------------------------------------------------------------------- ChunkStore
def test_round_trip_is_bitwise(tmp_path) -> None:  # type: ignore[no-untyped-def]
    # Write/read round trip returns the same bytes, dtypes and shapes, including NaN payloads
    # (a negative NaN, as x86 arithmetic produces), infinities, -0.0, subnormals, int64,
    # empty and 0-d arrays (reference: the arrays written).  Nothing but the .nc file is left.
    store = ChunkStore(tmp_path, CFG)
    neg_nan = np.array([0xFFF8000000000001], dtype=np.uint64).view(np.float64)[0]
    arrays = {
        "f": np.array([1.0, np.nan, neg_nan, np.inf, -np.inf, -0.0, 5e-324]),
        "status": np.array([0, 3, 4], dtype=np.int64),
        "empty": np.zeros((0, 6)),
        "scalar": np.array(2.5),
        "cube": np.random.default_rng(0).normal(size=(2, 3, 4)),
    }
    store.write("k-c00000", arrays)
    _assert_same(store.read("k-c00000"), arrays)
    assert store.finished() == {"k-c00000"}
    assert sorted(p.name for p in store.folder.iterdir()) == ["k-c00000.nc", "study.json"]
    manifest = json.loads((store.folder / "study.json").read_text())
    assert manifest["config_hash"] == config_hash(CFG) == store.hash


def test_write_is_atomic(tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    # A write interrupted before its rename (as by SIGKILL) leaves no file under the chunk's name:
    # only a hidden temporary file, which finished() ignores; an earlier good file is untouched.
    store = ChunkStore(tmp_path, CFG)
    good = _fn({"i": 0, "x": 0.1})
    store.write("t-c00000", good)

    class Killed(BaseException):
        pass

    def killed(src, dst):  # type: ignore[no-untyped-def]
        raise Killed("killed before the rename")

    monkeypatch.setattr(os, "replace", killed)
    with pytest.raises(Killed):
        store.write("t-c00001", _fn({"i": 1, "x": 0.1}))
    with pytest.raises(Killed):
        store.write("t-c00000", {"x": np.zeros(2)})
    monkeypatch.undo()
    assert store.finished() == {"t-c00000"}
    assert not store.path("t-c00001").exists()
    assert any(p.name.endswith(".tmp") for p in store.folder.iterdir())
    _assert_same(store.read("t-c00000"), good)


def test_ctrl_c_during_a_write_lets_the_chunk_finish(tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    # A Ctrl-C (SIGINT) that arrives while a chunk is serialised and written is held until the file is
    # complete, then raised: the chunk is saved and readable, no half-built HDF5 object is left to complain
    # when collected, and the SIGINT handler is the one from before.
    import signal
    import time

    import stewart_uq.runner as runner

    store = ChunkStore(tmp_path, CFG)
    arrays = _fn({"i": 2, "x": 0.1})
    serialise = runner._netcdf_bytes

    def interrupted(ds):  # type: ignore[no-untyped-def]
        os.kill(os.getpid(), signal.SIGINT)  # the signal arrives while HDF5 builds the file
        time.sleep(0.05)  # (Python runs a signal handler between bytecodes: here, if it were not held)
        return serialise(ds)

    monkeypatch.setattr(runner, "_netcdf_bytes", interrupted)
    before = signal.getsignal(signal.SIGINT)
    with pytest.raises(KeyboardInterrupt):
        store.write("t-c00002", arrays)
    assert signal.getsignal(signal.SIGINT) is before
    assert store.finished() == {"t-c00002"}
    _assert_same(store.read("t-c00002"), arrays)


def test_ctrl_c_during_a_write_counts_the_chunk_it_held(tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    # run_tasks, Ctrl-C during the 2nd chunk's write: that chunk is finished on disk before the Ctrl-C is
    # raised, so the interruption reports 2 chunks saved, as many as there are files (was 1: the count was
    # taken after the write, which the held Ctrl-C left).
    import signal

    import stewart_uq.runner as runner

    store = ChunkStore(tmp_path, CFG)
    serialise = runner._netcdf_bytes
    calls = []

    def second_interrupted(ds):  # type: ignore[no-untyped-def]
        calls.append(1)
        if len(calls) == 2:
            os.kill(os.getpid(), signal.SIGINT)
        return serialise(ds)

    monkeypatch.setattr(runner, "_netcdf_bytes", second_interrupted)
    with pytest.raises(runner.StudyInterrupted) as err:
        _run(store, _tasks(4))
    assert store.finished() == {"t-c00000", "t-c00001"}
    assert err.value.saved == 2 and "2 of 4 chunks saved" in str(err.value)


def test_foreign_configuration_is_refused_naming_the_folder(tmp_path) -> None:  # type: ignore[no-untyped-def]
    # Another configuration on the same folder: CheckpointError naming the folder and --overwrite;
    # the existing checkpoints are left alone.
    store = ChunkStore(tmp_path, CFG)
    store.write("t-c00000", _fn({"i": 0, "x": 0.1}))
    with pytest.raises(CheckpointError, match=re.escape(str(tmp_path / "chunks"))) as err:
        ChunkStore(tmp_path, OTHER)
    assert "overwrite" in str(err.value) and "different study configuration" in str(err.value)
    assert ChunkStore(tmp_path, CFG).finished() == {"t-c00000"}


def test_overwrite_discards_foreign_checkpoints(tmp_path) -> None:  # type: ignore[no-untyped-def]
    # overwrite=True deletes the other study's chunks and stamps the folder with the new hash.
    ChunkStore(tmp_path, CFG).write("t-c00000", _fn({"i": 0, "x": 0.1}))
    store = ChunkStore(tmp_path, OTHER, overwrite=True)
    assert store.finished() == set()
    assert json.loads((store.folder / "study.json").read_text())["config_hash"] == config_hash(OTHER)
    # the same configuration with overwrite keeps its own chunks (overwrite only discards foreign ones)
    store.write("t-c00001", _fn({"i": 1, "x": 0.2}))
    assert ChunkStore(tmp_path, OTHER, overwrite=True).finished() == {"t-c00001"}


def test_unreadable_manifest_is_refused(tmp_path) -> None:  # type: ignore[no-untyped-def]
    # A damaged study.json is not silently trusted or replaced: CheckpointError, unless overwrite.
    ChunkStore(tmp_path, CFG)
    (tmp_path / "chunks" / "study.json").write_text("{not json")
    with pytest.raises(CheckpointError, match="unreadable"):
        ChunkStore(tmp_path, CFG)
    assert ChunkStore(tmp_path, CFG, overwrite=True).hash == config_hash(CFG)


def _flip_data_byte(path, array: np.ndarray) -> None:  # type: ignore[no-untyped-def]
    """Flip one bit inside the stored bytes of ``array`` (HDF5 stores it contiguous, uncompressed)."""
    raw = bytearray(path.read_bytes())
    at = raw.find(np.ascontiguousarray(array).tobytes())
    assert at >= 0, "array bytes not found in the file: the corruption would not hit the data"
    raw[at + 8 * 5 + 3] ^= 0x10
    path.write_bytes(bytes(raw))


@pytest.mark.parametrize("damage", ["truncate", "flip_data_bit", "empty", "garbage"])
def test_corrupt_chunk_is_detected_and_recomputed(tmp_path, damage) -> None:  # type: ignore[no-untyped-def]
    # A damaged chunk file is never trusted: read() raises CheckpointError (unreadable, or checksum
    # mismatch for a bit flipped inside the data, which HDF5 itself does not notice); run_tasks
    # reports it, recomputes that chunk only and rewrites a good file.  Reference: _fn itself.
    tasks = _tasks()
    store = ChunkStore(tmp_path, CFG)
    _run(store, tasks)
    path = store.path("t-c00003")
    if damage == "truncate":
        path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    elif damage == "flip_data_bit":
        _flip_data_byte(path, _fn(tasks[3].payload)["x"])
    elif damage == "empty":
        path.write_bytes(b"")
    else:
        path.write_bytes(os.urandom(2048))
    with pytest.raises(CheckpointError, match="unreadable" if damage != "flip_data_bit" else "checksum"):
        ChunkStore(tmp_path, CFG).read("t-c00003")
    stats, got, _ = _run(ChunkStore(tmp_path, CFG), tasks)
    assert (stats.resumed, stats.recomputed_corrupt, stats.computed) == (6, 1, 1)
    for t in tasks:
        _assert_same(got[t.key], _fn(t.payload))
    _assert_same(ChunkStore(tmp_path, CFG).read("t-c00003"), _fn(tasks[3].payload))


def test_foreign_or_renamed_chunk_file_is_detected(tmp_path) -> None:  # type: ignore[no-untyped-def]
    # A chunk file of another study dropped into the folder (its config_hash attribute differs), or
    # a file copied onto another chunk's name (its key attribute differs), is refused and recomputed.
    other = ChunkStore(tmp_path / "other", OTHER)
    other.write("t-c00002", _fn({"i": 2, "x": 0.2}))
    store = ChunkStore(tmp_path / "this", CFG)
    tasks = _tasks()
    _run(store, tasks)
    shutil.copyfile(other.path("t-c00002"), store.path("t-c00002"))
    with pytest.raises(CheckpointError, match="another study configuration"):
        store.read("t-c00002")
    shutil.copyfile(store.path("t-c00004"), store.path("t-c00005"))
    with pytest.raises(CheckpointError, match="holds chunk 't-c00004'"):
        store.read("t-c00005")
    stats, got, _ = _run(store, tasks)
    assert (stats.resumed, stats.recomputed_corrupt, stats.computed) == (5, 2, 2)
    for t in tasks:
        _assert_same(got[t.key], _fn(t.payload))


# ----------------------------------------------------------------------------- run_tasks
def test_run_tasks_resume_counts(tmp_path) -> None:  # type: ignore[no-untyped-def]
    # Resume skips finished chunks: a rerun computes nothing; deleting k files recomputes exactly k;
    # checkpointed chunks are consumed first, in task order; every result equals _fn's.
    tasks = _tasks()
    stats, got, _ = _run(ChunkStore(tmp_path, CFG), tasks)
    assert (stats.n_tasks, stats.computed, stats.resumed, stats.recomputed_corrupt) == (7, 7, 0, 0)
    stats, again, order = _run(ChunkStore(tmp_path, CFG), tasks)
    assert (stats.computed, stats.resumed) == (0, 7)
    assert order == [t.key for t in tasks]
    for key in ("t-c00001", "t-c00005"):
        ChunkStore(tmp_path, CFG).path(key).unlink()
    stats, part, order = _run(ChunkStore(tmp_path, CFG), tasks)
    assert (stats.computed, stats.resumed, stats.recomputed_corrupt) == (2, 5, 0)
    assert order[:5] == ["t-c00000", "t-c00002", "t-c00003", "t-c00004", "t-c00006"]
    for t in tasks:
        _assert_same(got[t.key], _fn(t.payload))
        _assert_same(again[t.key], got[t.key])
        _assert_same(part[t.key], got[t.key])


def test_run_tasks_without_store_and_duplicate_keys() -> None:
    # No store: everything computed, nothing resumed; duplicate task keys are refused.
    stats, got, order = _run(None, _tasks(4), executor=SerialExecutor())
    assert (stats.computed, stats.resumed) == (4, 0) and order == [t.key for t in _tasks(4)]
    for t in _tasks(4):
        _assert_same(got[t.key], _fn(t.payload))
    with pytest.raises(ValueError, match="unique"):
        _run(None, [*_tasks(2), Task("t-c00000", {"i": 9, "x": 0.0})])


# ----------------------------------------------------------------------------- hashing
def test_config_hash_is_stable_and_exact() -> None:
    # Same content -> same hash (key order irrelevant, tuple == list, numpy scalars == Python
    # numbers); any change of a float (even 1 ulp), an int/float swap or an array element changes
    # it.  The pinned digest guards the canonical form: changing it orphans every user's checkpoints.
    a = {"study": "pinned", "n": 195, "speeds": [0.2, 1.0], "flag": True, "none": None,
         "nested": {"b": 1.5, "a": "x"}, "arr": np.arange(3.0)}
    b = {"arr": np.arange(3.0), "nested": {"a": "x", "b": np.float64(1.5)}, "none": None, "flag": True,
         "speeds": (0.2, 1.0), "n": np.int64(195), "study": "pinned"}
    assert config_hash(a) == config_hash(b)
    assert config_hash(a) == "2c9e156857a3525c367f901691173aabf5f7f98fffa2b7692041cb0aeaf9b360"
    assert re.fullmatch(r"[0-9a-f]{64}", config_hash(a))
    changed = [
        {**a, "speeds": [0.2, float(np.nextafter(1.0, 2.0))]},
        {**a, "n": 195.0},
        {**a, "arr": np.array([0.0, 1.0, 2.5])},
        {**a, "arr": np.arange(3)},  # same values, other dtype
        {**a, "nested": {"b": 1.5, "a": "y"}},
        {**a, "flag": 1},
        {**a, "extra": None},
    ]
    hashes = {config_hash(c) for c in changed}
    assert len(hashes) == len(changed) and config_hash(a) not in hashes


# ----------------------------------------------------------------------------- ordering, ranges
def test_ordered_feed_flushes_in_index_order() -> None:
    # Early arrivals wait; the sink sees 0, 1, 2, ... exactly once each, whatever the arrival order.
    seen: list[tuple[int, object]] = []
    feed = OrderedFeed(lambda i, r: seen.append((i, r)))
    feed.add(2, "c2")
    feed.add(1, "c1")
    assert seen == [] and sorted(feed.buffer) == [1, 2]
    feed.add(0, "c0")
    assert seen == [(0, "c0"), (1, "c1"), (2, "c2")] and feed.buffer == {}
    for perm in np.random.default_rng(1).permuted(np.tile(np.arange(3, 40), (5, 1)), axis=1):
        seen.clear()
        feed = OrderedFeed(lambda i, r: seen.append((i, r)))
        for i in [0, 1, 2, *perm.tolist()]:
            feed.add(i, f"c{i}")
        assert seen == [(i, f"c{i}") for i in range(40)] and feed.buffer == {}


def test_chunk_ranges() -> None:
    # Consecutive [start, stop) ranges covering range(n) exactly, all of chunk_size but the last.
    assert chunk_ranges(10, 3) == [(0, 3), (3, 6), (6, 9), (9, 10)]
    assert chunk_ranges(6, 3) == [(0, 3), (3, 6)]
    assert chunk_ranges(4, 16) == [(0, 4)]
    assert chunk_ranges(0, 5) == []
    for n, c in [(195, 65), (195, 16), (1, 1), (100, 7)]:
        r = chunk_ranges(n, c)
        assert np.array_equal(np.concatenate([np.arange(a, b) for a, b in r]), np.arange(n))
        assert all(b - a == c for a, b in r[:-1]) and 0 < r[-1][1] - r[-1][0] <= c
    for bad in (0, -3):
        with pytest.raises(ValueError, match="chunk_size"):
            chunk_ranges(10, bad)


# ----------------------------------------------------------------------------- executors
def test_make_executor_names_and_errors() -> None:
    # The four executor names; anything else, or a worker count < 1, is a clear ValueError.
    assert isinstance(make_executor("serial"), SerialExecutor)
    ex = make_executor("processes", workers=2)
    assert isinstance(ex, ProcessExecutor) and ex.workers == 2 and ex.name == "processes"
    ex.close()  # never started: nothing to release
    ex = make_executor("threads", workers=3)
    assert isinstance(ex, ThreadExecutor) and ex.workers == 3 and ex.name == "threads"
    ex.close()
    with pytest.raises(ValueError, match="'serial', 'threads', 'processes', 'dask'"):
        make_executor("thread")
    for bad in (0, -1):
        with pytest.raises(ValueError, match="workers"):
            make_executor("processes", workers=bad)
        with pytest.raises(ValueError, match="workers"):
            make_executor("threads", workers=bad)


def test_thread_executor_runs_each_task_on_one_driver_thread() -> None:
    # The pool's threads limit the drivers to one thread each (the pool provides the parallelism), while
    # the calling thread keeps its own setting; results come back for every task (reference: _fn).
    from stewart_uq import _threads as driver_threads

    ex = make_executor("threads", workers=2)
    try:
        got = {t.key: r for t, r in ex.run(_threads, _tasks(5))}
        assert sorted(got) == sorted(t.key for t in _tasks(5))
        assert all(int(r["n"][0]) == 1 for r in got.values())
        for t, r in ex.run(_fn, _tasks(3, x=0.5)):
            _assert_same(r, _fn(t.payload))
    finally:
        ex.close()
    assert driver_threads.get_threads() == driver_threads._THREADS


def _threads(_payload: object) -> dict[str, np.ndarray]:
    from stewart_uq import _threads as driver_threads

    return {"n": np.array([driver_threads.get_threads()])}


def test_dask_keys_are_unique_per_run_and_single_threaded() -> None:
    # Regression (bug fixed in DaskExecutor.run): task keys were "stewart-uq-<key>-<id(tasks)>".
    # id() values are reused, and Dask returns the result of a live future with the same key
    # whatever the new payload, so a second run could silently get the first run's numbers.  Here
    # the same list object (same id) is run twice while the first run's futures are alive; the
    # second run must see its own payloads (reference: _fn).  Also: tasks run with one driver thread
    # (client.run(_worker_init) reached only the worker's main thread, not its task threads).
    distributed = pytest.importorskip("distributed")
    from stewart_uq.runner import DaskExecutor

    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster:
        ex = DaskExecutor(scheduler=cluster.scheduler_address)
        try:
            tasks = _tasks(4, x=0.1)
            first = ex.run(_fn, tasks)
            task, res = next(first)  # every task of the first run is submitted and held
            _assert_same(res, _fn(task.payload))
            tasks[:] = _tasks(4, x=100.0)
            second = {t.key: r for t, r in ex.run(_fn, tasks)}
            for t in tasks:
                _assert_same(second[t.key], _fn(t.payload))
            first.close()
            assert [int(r["n"][0]) for _, r in ex.run(_threads, _tasks(2))] == [1, 1]
        finally:
            ex.close()


def test_cpu_count_respects_the_cgroup_quota(tmp_path) -> None:  # type: ignore[no-untyped-def]
    # cgroup v2 "cpu.max" = quota period: 150000 / 100000 = 1.5 CPUs -> 2 workers at most; "max" = no quota;
    # cgroup v1 cpu.cfs_quota_us / cpu.cfs_period_us = 100000 / 100000 = 1 CPU.  Reference: the kernel's
    # documentation of the two interfaces.
    from stewart_uq.runner import _cgroup_cpus

    (tmp_path / "cpu.max").write_text("150000 100000\n")
    assert _cgroup_cpus(str(tmp_path)) == 1.5
    (tmp_path / "cpu.max").write_text("max 100000\n")
    assert _cgroup_cpus(str(tmp_path)) is None
    (tmp_path / "cpu.max").unlink()
    (tmp_path / "cpu").mkdir()
    (tmp_path / "cpu" / "cpu.cfs_quota_us").write_text("100000\n")
    (tmp_path / "cpu" / "cpu.cfs_period_us").write_text("100000\n")
    assert _cgroup_cpus(str(tmp_path)) == 1.0
    (tmp_path / "cpu" / "cpu.cfs_quota_us").write_text("-1\n")
    assert _cgroup_cpus(str(tmp_path)) is None
