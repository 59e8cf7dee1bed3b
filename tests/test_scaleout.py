"""Scale-out (issue 7): bitwise determinism across executors and chunk sizes, kill-and-resume, memory.

References: issue 7 ("Scale out and never lose work"): same seed and configuration give identical
results to the bit whatever the executor, the worker count and the chunk size; a run killed by
SIGKILL loses at most the chunks in flight and a resume gives the uninterrupted result; a study
streams (memory independent of the sample count unless ``keep_series``).  The reference of every
comparison is an uninterrupted serial run of the same configuration, compared with
``np.array_equal(..., equal_nan=True)`` and equal dtypes: no tolerance.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Iterator

import numpy as np
import pytest

from stewart_uq import UncertaintyModel
from stewart_uq.montecarlo import MonteCarloConfig, monte_carlo
from stewart_uq.runner import CheckpointError, ChunkStore, ProcessExecutor, SerialExecutor
from stewart_uq.sensitivity import SensitivityConfig, robot_sensitivity
from stewart_uq.study import TrajectorySpec
from stewart_uq.studycore import robot_record

# 2 speeds x 16 samples; chunk sizes 3, 5, 16 give 6, 4 and 1 chunks per speed (last chunk shorter)
MC = MonteCarloConfig(speeds=(0.6, 1.0), n_samples=16, chunk_size=16, n_paths=3, seed=7)
# 3 uncertain parameters, first-and-total scheme: n (k + 2) = 8 x 5 = 40 runs
SENS = SensitivityConfig(speed=1.0, n=8, scheme="first-and-total", chunk_size=40, bootstrap=50, seed=7,
                         uncertainty=UncertaintyModel.paper().subset(["phi_p", "mp", "cs"]))


def assert_datasets_identical(a, b) -> None:  # type: ignore[no-untyped-def]
    """Every data variable and coordinate of two xarray Datasets equal to the bit (NaN == NaN)."""
    assert sorted(a.data_vars) == sorted(b.data_vars)
    assert dict(a.sizes) == dict(b.sizes)
    for name in [*a.data_vars, *a.coords]:
        x, y = a[name].values, b[name].values
        assert x.dtype == y.dtype, name
        if x.dtype.kind == "f":
            assert np.array_equal(x, y, equal_nan=True), f"{name} differs"
        else:
            assert np.array_equal(x, y), f"{name} differs"


class ShuffledExecutor:
    """Runs the tasks serially but hands them back in a scrambled order (worst case for the reducers)."""

    name = "shuffled"

    def run(self, fn, tasks) -> Iterator:  # type: ignore[no-untyped-def]
        results = list(SerialExecutor().run(fn, tasks))
        order = np.random.default_rng(3).permutation(len(results))
        for i in order:
            yield results[i]

    def close(self) -> None:
        return None


@pytest.fixture(scope="module")
def mc_reference():  # type: ignore[no-untyped-def]
    # one chunk per speed, serial: the whole batch in one call
    return monte_carlo(MC).dataset


@pytest.fixture(scope="module")
def processes():  # type: ignore[no-untyped-def]
    ex = ProcessExecutor(workers=2)
    yield ex
    ex.close()


@pytest.fixture(scope="module")
def dask_cluster():  # type: ignore[no-untyped-def]
    pytest.importorskip("distributed")
    from stewart_uq.runner import DaskExecutor

    ex = DaskExecutor(workers=2)  # a LocalCluster of 2 single-threaded worker processes
    yield ex
    ex.close()


# ----------------------------------------------------------------------------- determinism: Monte Carlo
@pytest.mark.parametrize("chunk_size", [3, 5])
def test_mc_chunk_size_does_not_change_a_bit(mc_reference, chunk_size) -> None:  # type: ignore[no-untyped-def]
    # rmse, status, the Welford force envelopes, paths, ...: every variable identical for 3 and 5
    # samples per chunk (reference: the same study in one chunk per speed).
    assert_datasets_identical(monte_carlo(MC.replace(chunk_size=chunk_size)).dataset, mc_reference)


def test_mc_completion_order_does_not_change_a_bit(mc_reference) -> None:  # type: ignore[no-untyped-def]
    # Chunks handed back in a scrambled order (deterministically, unlike a real pool) reduce to the
    # same bits: the force moments are accumulated in sample order (OrderedFeed).
    res = monte_carlo(MC.replace(chunk_size=3), executor=ShuffledExecutor())
    assert_datasets_identical(res.dataset, mc_reference)


def test_mc_processes_two_workers(mc_reference, processes) -> None:  # type: ignore[no-untyped-def]
    # A local pool of 2 worker processes (one numba thread each, chunks finishing out of order).
    res = monte_carlo(MC.replace(chunk_size=5), executor=processes)
    assert res.dataset.attrs["executor"] == "processes"
    assert_datasets_identical(res.dataset, mc_reference)


def test_mc_threads_two_workers(mc_reference) -> None:  # type: ignore[no-untyped-def]
    # A pool of 2 threads of this process (one driver thread each, chunks finishing out of order).
    res = monte_carlo(MC.replace(chunk_size=5), executor="threads")
    assert res.dataset.attrs["executor"] == "threads"
    assert_datasets_identical(res.dataset, mc_reference)


def test_mc_dask_local_cluster_two_workers(mc_reference, dask_cluster) -> None:  # type: ignore[no-untyped-def]
    # A dask.distributed LocalCluster with 2 workers gives the serial numbers (issue 7, item 5).
    res = monte_carlo(MC.replace(chunk_size=3), executor=dask_cluster)
    assert res.dataset.attrs["executor"] == "dask"
    assert_datasets_identical(res.dataset, mc_reference)


def test_mc_kept_series_chunk_independent() -> None:
    # keep_series: the per-sample force and joint-error series are also chunk-size independent,
    # and the streamed envelopes equal min/max of the kept series (reference: numpy on the series).
    cfg = MC.replace(speeds=(1.0,), n_samples=7, keep_series=True)
    a, b = monte_carlo(cfg).dataset, monte_carlo(cfg.replace(chunk_size=3)).dataset
    assert {"forces", "error"} <= set(a.data_vars)
    assert_datasets_identical(a, b)
    assert np.array_equal(a["force_max"].values, a["forces"].values.max(axis=0))


# ----------------------------------------------------------------------------- determinism: Sobol
@pytest.fixture(scope="module")
def sens_reference():  # type: ignore[no-untyped-def]
    return robot_sensitivity(SENS).to_xarray()


@pytest.mark.parametrize("where", ["serial", "threads", "processes", "dask"])
def test_sensitivity_identical_across_executors(sens_reference, where, request) -> None:  # type: ignore[no-untyped-def]
    # Sobol first-order and total indices, their bootstrap intervals, their convergence and every
    # run's outputs: identical with 7 runs per chunk on each executor (reference: one chunk, serial).
    executor = {"serial": None, "threads": "threads", "processes": "processes", "dask": "dask_cluster"}[where]
    if executor not in (None, "threads"):
        executor = request.getfixturevalue(executor)
    res = robot_sensitivity(SENS.replace(chunk_size=7), executor=executor)
    assert res.attrs["chunks_computed"] == 6
    assert_datasets_identical(res.to_xarray(), sens_reference)


# ----------------------------------------------------------------------------- kill and resume
KILL = {"speeds": (1.0,), "n_samples": 40, "chunk_size": 2, "n_paths": 2, "seed": 11}  # 20 chunks
KILL_AFTER = 4  # SIGKILL once this many chunk files exist

_CHILD = (
    "import sys\n"
    "from stewart_uq.montecarlo import MonteCarloConfig, monte_carlo\n"
    f"monte_carlo(MonteCarloConfig(**{KILL!r}), out=sys.argv[1])\n"
)


def _chunk_files(folder) -> list[str]:  # type: ignore[no-untyped-def]
    return sorted(p.stem for p in (folder / "chunks").glob("*.nc")) if (folder / "chunks").exists() else []


@pytest.mark.slow
def test_sigkill_mid_run_then_resume_gives_uninterrupted_result(tmp_path) -> None:  # type: ignore[no-untyped-def]
    # A separate process runs a 20-chunk study into tmp_path and is SIGKILLed once >= 4 chunk files
    # exist.  Then: every *.nc file left verifies (config hash, key, checksum), in-flight temporary
    # files are not *.nc; the resume reads exactly the files present, computes exactly the rest, and
    # equals an uninterrupted run to the bit; a second resume computes nothing.
    cfg = MonteCarloConfig(**KILL)
    n_chunks = 20
    log = (tmp_path / "child.log").open("w")
    proc = subprocess.Popen([sys.executable, "-c", _CHILD, str(tmp_path / "run")], stdout=log,
                            stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 240.0  # a cold numba cache compiles for tens of seconds
        while len(_chunk_files(tmp_path / "run")) < KILL_AFTER:
            assert proc.poll() is None, f"child ended early: {(tmp_path / 'child.log').read_text()}"
            assert time.monotonic() < deadline, "child made no progress"
            time.sleep(0.005)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        log.close()
    assert proc.returncode == -signal.SIGKILL
    present = _chunk_files(tmp_path / "run")
    assert KILL_AFTER <= len(present) < n_chunks
    # nothing trusted is corrupt: ChunkStore.read verifies hash, key and content checksum
    store = ChunkStore(tmp_path / "run", {"monte_carlo": cfg.to_dict(), "nominal": robot_record(cfg.uncertainty.base)})
    for key in present:
        store.read(key)
    leftovers = {p.name for p in (tmp_path / "run" / "chunks").iterdir()} - {f"{k}.nc" for k in present}
    assert all(re.fullmatch(r"study\.json|\..*\.tmp", name) for name in leftovers), leftovers

    resumed = monte_carlo(cfg, out=tmp_path / "run").dataset
    assert resumed.attrs["chunks_resumed"] == len(present)
    assert resumed.attrs["chunks_computed"] == n_chunks - len(present)
    assert resumed.attrs["chunks_recomputed_corrupt"] == 0
    assert_datasets_identical(resumed, monte_carlo(cfg).dataset)
    again = monte_carlo(cfg, out=tmp_path / "run").dataset
    assert (again.attrs["chunks_resumed"], again.attrs["chunks_computed"]) == (n_chunks, 0)
    assert_datasets_identical(again, resumed)

    # another configuration on the same folder: refused naming the folder, unless overwrite
    other = cfg.replace(n_samples=4)
    with pytest.raises(CheckpointError, match=re.escape(str(tmp_path / "run" / "chunks"))):
        monte_carlo(other, out=tmp_path / "run")
    res = monte_carlo(other, out=tmp_path / "run", overwrite=True).dataset
    assert (res.attrs["chunks_resumed"], res.attrs["chunks_computed"]) == (0, 2)
    assert len(_chunk_files(tmp_path / "run")) == 2


def test_sensitivity_resume_reads_every_chunk(tmp_path, sens_reference) -> None:  # type: ignore[no-untyped-def]
    # The Sobol study checkpoints too: a rerun on the same folder computes nothing and gives the
    # same indices (reference: the serial, uncheckpointed run).
    cfg = SENS.replace(chunk_size=20)
    first = robot_sensitivity(cfg, out=tmp_path)
    second = robot_sensitivity(cfg, out=tmp_path)
    assert (first.attrs["chunks_computed"], first.attrs["chunks_resumed"]) == (2, 0)
    assert (second.attrs["chunks_computed"], second.attrs["chunks_resumed"]) == (0, 2)
    assert_datasets_identical(second.to_xarray(), sens_reference)


# ----------------------------------------------------------------------------- memory
# short circle (Vmax = 2 m/s, 20 ms settle: 316 output samples), 25 samples per chunk.  Measured in a
# fresh process: tracemalloc sees every thread of its process, and this module keeps a Dask
# scheduler (LocalCluster) running in the test process.
MEM = {"trajectory": TrajectorySpec(settle=0.02), "speeds": (2.0,), "chunk_size": 25, "n_paths": 2, "seed": 5}

_MEM_CHILD = """
import gc, json, sys, tracemalloc
from stewart_uq.montecarlo import MonteCarloConfig, monte_carlo
from stewart_uq.study import TrajectorySpec
from stewart_uq.studycore import robot_record
kw = dict(trajectory=TrajectorySpec(settle=0.02), speeds=(2.0,), chunk_size=25, n_paths=2, seed=5)
monte_carlo(MonteCarloConfig(**{**kw, "n_samples": 2, "chunk_size": 2}))  # warm-up: kernels loaded
out = []
for n, keep in ((50, False), (300, False), (300, True)):
    gc.collect()
    tracemalloc.start()
    res = monte_carlo(MonteCarloConfig(**kw, n_samples=n, keep_series=keep))
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    ds = res.dataset
    out.append({"n": n, "keep": keep, "peak": peak, "n_t": ds.sizes["time"], "ok": int((ds["status"] == 0).sum())})
    del res, ds
print(json.dumps(out))
"""


@pytest.mark.slow
def test_memory_streams_independent_of_sample_count() -> None:
    # Peak traced (numpy + Python) memory of a study of 300 samples exceeds that of 50 samples by
    # no more than the reduced per-sample outputs (< 1 kB/sample: 6 scalars, status, the design;
    # measured 0.3-0.5 kB), far below one force time series per sample (15 kB), and stays within a
    # few chunks' working set (5 chunks of simulation buffers; measured ~3).  Positive control:
    # keep_series=True grows by at least the two kept series (forces, errors) per sample.
    import json

    out = subprocess.run([sys.executable, "-c", _MEM_CHILD], capture_output=True, text=True, check=True).stdout
    small, big, kept = json.loads(out.strip().splitlines()[-1])
    assert small["ok"] == 50 and big["ok"] == 300 and kept["ok"] == 300
    n_t = big["n_t"]
    series_bytes = n_t * 6 * 8  # one sample's force series
    chunk_bytes = MEM["chunk_size"] * n_t * (6 + 6 + 7) * 8  # a chunk's simulation buffers
    per_sample = (big["peak"] - small["peak"]) / 250
    assert per_sample < 1024, f"{per_sample:.0f} B per extra sample: the study does not stream"
    assert big["peak"] < 5 * chunk_bytes, (f"peak {big['peak'] / 1e6:.2f} MB > 5 chunks "
                                           f"({5 * chunk_bytes / 1e6:.2f} MB)")
    assert kept["peak"] - big["peak"] > 0.9 * 300 * 2 * series_bytes


# ----------------------------------------------------------------------------- every study command
class _Captured(Exception):
    """Raised by the stand-in study functions: stops the command once its inputs are known."""


def _capture(monkeypatch):  # type: ignore[no-untyped-def]
    """Stand-ins for make_executor and the study functions that record what the CLI passes on."""
    import stewart_uq.montecarlo as mc
    import stewart_uq.reproduction as rp
    import stewart_uq.runner as runner
    import stewart_uq.sensitivity as se
    import stewart_uq.workflow as wf

    seen: dict[str, object] = {}

    def make_executor(kind="serial", *, workers=None, scheduler=None):  # type: ignore[no-untyped-def]
        seen["executor"] = (kind, workers, scheduler)
        return SerialExecutor()

    def study(*args, **kwargs):  # type: ignore[no-untyped-def]
        seen["args"], seen["kwargs"] = args, kwargs
        raise _Captured

    monkeypatch.setattr(runner, "make_executor", make_executor)
    monkeypatch.setattr(wf, "make_executor", make_executor)
    for module, name in ((mc, "monte_carlo"), (mc, "convergence_study"), (se, "robot_sensitivity"),
                         (rp, "reproduce"), (wf, "_monte_carlo"), (wf, "convergence_study"),
                         (wf, "robot_sensitivity")):
        monkeypatch.setattr(module, name, study)
    return seen


@pytest.mark.parametrize("command", ["montecarlo", "convergence", "sensitivity", "reproduce"])
def test_every_study_command_takes_the_scale_out_options(tmp_path, monkeypatch, command) -> None:  # type: ignore[no-untyped-def]
    # Issue 7, item 1: --executor/--workers/--scheduler build the executor, and --chunk-size, --seed
    # and --dt reach the study's configuration, for every study command (reproduce ignored all three
    # before the fix); the same from the study file's [run] table.  Reference: the values given.
    from stewart_uq.cli import main

    seen = _capture(monkeypatch)
    base = [command, "--out", str(tmp_path / "o"), "--quiet"]
    with pytest.raises(_Captured):
        main([*base, "--executor", "dask", "--scheduler", "tcp://10.0.0.1:8786", "--workers", "3",
              "--chunk-size", "7", "--seed", "5", "--dt", "0.0005"])
    if command == "reproduce":  # reproduce(out, study): the sizes are in [reproduce], the executor in [run]
        study = seen["args"][1]  # type: ignore[index]
        assert (study.run.executor, study.run.workers, study.run.scheduler) == ("dask", 3, "tcp://10.0.0.1:8786")
        assert (study.reproduce.chunk_size, study.reproduce.seed, study.simulation.dt) == (7, 5, 0.0005)
    else:
        assert seen["executor"] == ("dask", 3, "tcp://10.0.0.1:8786")
        cfg = seen["kwargs"]["config"] if command == "convergence" else seen["args"][0]  # type: ignore[index]
        assert (cfg.chunk_size, cfg.seed) == (7, 5)
        assert cfg.simulation.dt == 0.0005
    toml = tmp_path / "study.toml"
    toml.write_text('[run]\nexecutor = "processes"\nworkers = 2\nchunk_size = 9\n')
    with pytest.raises(_Captured):
        main([*base, "--config", str(toml)])
    if command == "reproduce":
        study = seen["args"][1]  # type: ignore[index]
        assert (study.run.executor, study.run.workers) == ("processes", 2)
        assert study.reproduce.resolved(study.run.chunk_size).chunk_size == 9
    else:
        assert seen["executor"] == ("processes", 2, None)
        cfg = seen["kwargs"]["config"] if command == "convergence" else seen["args"][0]  # type: ignore[index]
        assert cfg.chunk_size == 9


def test_convergence_table_keys_are_used(tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    # The [convergence] table accepts seed, sampling and chunk_size (stewart_uq.study.ConvergenceSpec):
    # they must reach the study, below the command line and above [montecarlo].
    from stewart_uq.cli import main

    seen = _capture(monkeypatch)
    toml = tmp_path / "study.toml"
    toml.write_text('[montecarlo]\nseed = 2\nchunk_size = 11\n'
                    '[convergence]\nseed = 3\nsampling = "random"\nchunk_size = 13\nn_max = 40\n')
    with pytest.raises(_Captured):
        main(["convergence", "--config", str(toml), "--out", str(tmp_path / "o"), "--quiet"])
    cfg = seen["kwargs"]["config"]  # type: ignore[index]
    assert (cfg.seed, cfg.sampling, cfg.chunk_size, seen["kwargs"]["n_max"]) == (3, "random", 13, 40)  # type: ignore[index]
    with pytest.raises(_Captured):
        main(["convergence", "--config", str(toml), "--out", str(tmp_path / "o"), "--quiet", "--seed", "4",
              "--chunk-size", "5"])
    cfg = seen["kwargs"]["config"]  # type: ignore[index]
    assert (cfg.seed, cfg.chunk_size) == (4, 5)
