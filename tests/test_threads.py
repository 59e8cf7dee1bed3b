"""Threads of the batch drivers (stewart_uq.set_threads): validation, thread-local override, same bits.

The drivers hand chunks of a batch to Python threads that share an atomic counter; every sample is
computed by the same compiled code whichever thread takes it, so the thread count must not change a bit.
"""

from __future__ import annotations

import threading

import numpy as np
import pytest

import stewart_uq as su


@pytest.fixture
def restore_threads():  # type: ignore[no-untyped-def]
    n = su.get_threads()
    yield
    su.set_threads(n)


@pytest.mark.parametrize("bad", [0, -1, 257, 1.5, True, "2", None])
def test_set_threads_rejects_bad_values(bad, restore_threads) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ValueError, match=r"threads = .* must be an integer in \[1, 256\]"):
        su.set_threads(bad)


def test_thread_count_does_not_change_results(restore_threads) -> None:  # type: ignore[no-untyped-def]
    # forward dynamics of 300 random states (above every driver's parallel_min) and a closed loop of 12
    # plants (SIMD blocks, one padded), on 1, 2 and 3 threads (3 > cores: oversubscribed): exactly equal.
    rng = np.random.default_rng(5)
    n = 300
    plants = su.sample(su.UncertaintyModel.paper(), n, seed=3).params
    p = np.array([0.0, 0.0, 0.5]) + rng.uniform(-0.03, 0.03, (n, 3))
    R = np.broadcast_to(np.eye(3), (n, 3, 3))
    v, w, f = rng.normal(0, 0.2, (n, 3)), rng.normal(0, 0.5, (n, 3)), rng.normal(70, 20, (n, 6))
    traj = su.Circle(vmax=1.0)
    results = []
    for nt in (1, 2, 3):
        su.set_threads(nt)
        assert su.get_threads() == nt
        a, dw = su.forward_dynamics(plants, p, R, v, w, f)
        sim = su.simulate(traj, plants[0:12], controller_model=su.RobotParameters.paper(), t_end=0.05)
        results.append((np.asarray(a), np.asarray(dw), sim.error, sim.forces))
    for other in results[1:]:
        for x, y in zip(results[0], other, strict=True):
            np.testing.assert_array_equal(x, y)


def test_this_thread_override_is_local(restore_threads) -> None:  # type: ignore[no-untyped-def]
    # set_threads(1, this_thread=True) (what the executors' workers call) limits only the calling thread
    su.set_threads(2)
    seen: list[int] = []

    def worker() -> None:
        su.set_threads(1, this_thread=True)
        seen.append(su.get_threads())

    t = threading.Thread(target=worker)
    t.start()
    t.join()
    assert seen == [1]
    assert su.get_threads() == 2


def test_run_parallel_reraises_and_waits_for_every_helper(restore_threads) -> None:  # type: ignore[no-untyped-def]
    # an exception on a helper thread reaches the caller only after all threads finished; the helpers stay
    # usable for the next run; a run that finds the helpers busy runs on its caller's thread alone.
    import time

    from stewart_uq._threads import run_parallel

    su.set_threads(3)
    calls: list[str] = []
    lock = threading.Lock()

    def job(tag: str) -> None:
        name = threading.current_thread().name
        time.sleep(0.02)
        with lock:
            calls.append(name)
        if tag == "boom" and name.startswith("stewart-uq-driver"):
            raise RuntimeError("helper failed")

    with pytest.raises(RuntimeError, match="helper failed"):
        run_parallel(job, ("boom",))
    assert len(calls) == 3  # the caller and both helpers ran to the end
    calls.clear()
    run_parallel(job, ("ok",))
    assert len(calls) == 3 and sum(c.startswith("stewart-uq-driver") for c in calls) == 2

    # nested: a parallel run started while the helpers are busy runs on its caller only
    inner: list[int] = []

    def outer(_tag: str) -> None:
        if threading.current_thread() is threading.main_thread():
            before = len(calls)
            run_parallel(job, ("ok",))
            inner.append(len(calls) - before)

    run_parallel(outer, ("x",))
    assert inner == [1]
