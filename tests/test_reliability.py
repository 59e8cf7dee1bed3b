"""Reliability: no wrong answer that looks right, no traceback, no lost work (issue 15).

One test (or a few) per class of fault: a time step that does not resolve the motion, memory
exhaustion, Sobol designs too small for their bootstrap, convergence studies whose runs fail, executor
settings, and the runner's faults (disk full, concurrent writers, interrupted and broken pools, dead
parents).  The numbers in the comments come from ``scripts/dt_resolution.py`` and docs/validation.md
("Time-step resolution rule", "Reliability").
"""

from __future__ import annotations

import errno
import importlib
import os
import re
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import stewart_uq as su
from stewart_uq import Gains, Status, runner, simulate
from stewart_uq.montecarlo import MonteCarloConfig, convergence_study, monte_carlo
from stewart_uq.resolution import LOOP_MAX, MOTION_MAX, UnresolvedStepWarning, check_resolution, loop_rate
from stewart_uq.runner import (
    CheckpointError,
    ChunkStore,
    DaskExecutor,
    FolderLocked,
    ProcessExecutor,
    SchedulerUnreachable,
    StudyInterrupted,
    Task,
    ThreadExecutor,
    WorkerLost,
    make_executor,
    run_tasks,
)
from stewart_uq.sobol_indices import (
    MIN_BOOTSTRAP_ROWS,
    DegenerateBootstrapWarning,
    analyze,
    sobol,
    sobol_design,
)
from stewart_uq.testing import ishigami, ishigami_distributions
from stewart_uq.trajectory import Circle, Rotation

simulate_module = importlib.import_module("stewart_uq.simulation")  # the package exports the function
NOMINAL = su.RobotParameters.paper()  # the controller's model: the paper's robot
PLANTS = su.sample(su.UncertaintyModel.paper(), 3, seed=1).params


def _raw_rmse(res: su.SimulationResult) -> np.ndarray:
    """RMSE of the kept series, whatever the status (true RMS of eq. 14)."""
    e = np.asarray(res.error)
    return np.sqrt(np.mean(e * e, axis=-2)).mean(axis=-1)  # type: ignore[no-any-return]


# ====================================================================== time-step resolution
def test_loop_rate_is_the_fastest_pole() -> None:
    # Gains.from_poles(wr, xi) places the poles at (s + wr)(s^2 + 2 xi wr s + wr^2) (paper sec. 2.3):
    # the fastest has |s| = wr for xi <= 1 and wr (xi + sqrt(xi^2 - 1)) for xi > 1.
    assert loop_rate(Gains.paper()) == pytest.approx(80.0, rel=1e-4)  # triple root: numpy.roots to ~eps^(1/3)
    assert loop_rate(Gains.from_poles(100.0, 0.5)) == pytest.approx(100.0, rel=1e-9)
    assert loop_rate(Gains.from_poles(60.0, 1.5)) == pytest.approx(60.0 * (1.5 + 1.25**0.5), rel=1e-9)


def test_paper_settings_are_resolved_and_unchanged() -> None:
    # The paper's fastest cases at the default dt = 1 ms stay 'ok': dt*lambda = 0.08 (wr = 80 rad/s) and
    # dt*omega = 0.0176 / 0.0168 (scripts/dt_resolution.py), measure 0.063 of the bound 1.
    for traj in (Circle(vmax=1.0), Rotation(wmax=4.1)):
        with warnings.catch_warnings():
            warnings.simplefilter("error", UnresolvedStepWarning)
            res = simulate(traj, PLANTS, controller_model=NOMINAL, record_pose=False)
        assert np.all(res.status == Status.OK)
        assert res.stats["resolved"] is True
        assert res.stats["dt_loop"] == pytest.approx(0.08, rel=1e-4)
        assert res.stats["dt_motion"] < 0.02


@pytest.mark.parametrize(("traj", "gains"), [
    # numbers: worst of 8 paper samples, scripts/dt_resolution.py (issue 15 quotes 92x for the first case)
    (Circle(vmax=100.0), None),          # 6 RK4 steps per motion (dt*omega = 1.76): RMSE off by 172x
    (Rotation(wmax=205.0), None),        # dt*omega = 0.84: RMSE off by 28x
    (Circle(vmax=0.5), Gains.from_poles(320.0, 1.0)),  # dt*lambda = 0.32: RMSE off by 144 %
])
def test_unresolved_step_is_flagged_as_a_failure(traj, gains) -> None:  # type: ignore[no-untyped-def]
    with pytest.warns(UnresolvedStepWarning, match="does not resolve"):
        res = simulate(traj, PLANTS, controller_model=NOMINAL, gains=gains, record_pose=False)
    assert np.all(res.status == Status.UNRESOLVED)
    assert Status.names[Status.UNRESOLVED] == "time step does not resolve the motion"
    assert not np.any(res.ok)
    assert np.all(np.isnan(res.rmse())) and np.all(np.isnan(res.peak_error()))
    assert res.stats["resolved"] is False and res.stats["n_failed"] == 3
    # a single plant too
    with pytest.warns(UnresolvedStepWarning):
        one = simulate(traj, PLANTS.sample(0), controller_model=NOMINAL, gains=gains, record_pose=False)
    assert one.ok is False and one.status_names == "time step does not resolve the motion"


def test_rule_agrees_with_dt_halving() -> None:
    # The class check: the rule's verdict matches the RMSE error measured against a 10x finer step.
    # Resolved near the bound (circle 5 m/s: dt*omega = 0.088, error 7.7e-4 in scripts/dt_resolution.py)
    # must be accurate to 3 %; unresolved (circle 30 m/s: dt*omega = 0.53, error 37 %) must be off by more.
    for vmax, expect_resolved in ((5.0, True), (30.0, False)):
        traj = Circle(vmax=vmax, settle=0.05)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UnresolvedStepWarning)
            coarse = simulate(traj, PLANTS, controller_model=NOMINAL, record_pose=False)
            fine = simulate(traj, PLANTS, controller_model=NOMINAL, dt=1e-4, record_pose=False)
        assert bool(coarse.stats["resolved"]) is expect_resolved
        assert bool(fine.stats["resolved"])
        err = np.max(np.abs(_raw_rmse(coarse) - fine.rmse()) / fine.rmse())
        assert bool(err <= 0.03) is expect_resolved, (vmax, err)


def test_resolution_verdict_and_message() -> None:
    # The verdict combines the two numbers: (z_loop/LOOP_MAX)^4 + (z_motion/MOTION_MAX)^4 <= 1.
    g = Gains.paper()
    ok = check_resolution(1e-3, g, 0.0, warn=False)
    assert ok.resolved and ok.message() == ""
    at_both_bounds = check_resolution(1e-3, Gains.from_poles(LOOP_MAX / 1e-3, 1.0), MOTION_MAX / 1e-3, warn=False)
    assert not at_both_bounds.resolved and at_both_bounds.measure == pytest.approx(2.0, rel=1e-3)
    bad = check_resolution(1e-3, g, 1760.0, warn=False)  # circle at 100 m/s
    assert not bad.resolved
    assert bad.dt_max == pytest.approx(1e-3 / bad.measure**0.25)
    assert check_resolution(bad.dt_max * 0.999, g, 1760.0, warn=False).resolved
    assert "dt = 0.001 s" in bad.message() and "use dt <=" in bad.message()


def test_unresolved_counts_as_failure_in_monte_carlo_and_convergence() -> None:
    # A study at an unresolved speed: every run fails; Monte Carlo counts them, the convergence study
    # gives no verdict (before: "within 1 % from n = 9 (of 8)" and "final mean nan").
    cfg = MonteCarloConfig(speeds=(100.0,), n_samples=8, chunk_size=8, n_paths=0, seed=3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnresolvedStepWarning)
        mc = monte_carlo(cfg)
        conv = convergence_study(cfg, n_max=8, tol=0.01)
    assert mc.n_failed().tolist() == [8]
    assert np.all(mc.dataset["status"].values == Status.UNRESOLVED)
    assert "5 time step does not resolve the motion" in mc.dataset["status"].attrs["meaning"]
    assert conv.n_failed == 8 and conv.n_required is None and conv.n_mean is None and conv.n_std is None
    assert not conv.converged
    text = conv.summary()
    assert "8 of 8 runs failed" in text and "time step does not resolve" in text and "not converged" in text
    assert "n = 9" not in text
    ds = conv.to_xarray()
    assert ds.attrs["n_required"] == -1 and ds.attrs["converged"] == 0 and ds.attrs["n_failed"] == 8


def test_convergence_with_some_failures_counts_them() -> None:
    # 2 of 6 runs fail (a divergence threshold between the samples' peak errors): they are counted and
    # excluded, the verdict is on the 4 others.
    base = MonteCarloConfig(speeds=(1.0,), n_samples=6, chunk_size=6, n_paths=0, seed=3)
    peak = np.asarray(monte_carlo(base).dataset["peak_error"].values[0])
    thr = float(np.sort(peak)[3] * 1.0001)  # the 2 largest exceed it
    cfg = base.replace(simulation=su.study.SimulationSpec(divergence_threshold=thr))
    conv = convergence_study(cfg, n_max=6, tol=0.05)
    assert conv.n_failed == 2 and "2 diverged" in conv.attrs["failures"]
    assert "2 of 6 runs failed (2 diverged)" in conv.summary()
    assert conv.converged and conv.n_required is not None and conv.n_required <= 6


# ====================================================================== memory estimate
@pytest.mark.parametrize("kwargs", [
    {"dt": 1e-12, "output_dt": 1e-9},              # 3e12 half steps
    {"t_end": 1e9},                                  # settle = 1e9 s: 1e12 output times
])
def test_absurd_sizes_are_refused_with_the_estimate(kwargs) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ValueError, match=r"needs about [0-9.e+]+ [KMGTP]iB .*above the limit"):
        simulate(Circle(vmax=1.0), PLANTS, controller_model=NOMINAL, **kwargs)


def test_memory_limit_counts_samples(monkeypatch: pytest.MonkeyPatch) -> None:
    # 3 samples x 791 outputs x 19 floats x 8 B = 0.36 MB of outputs + 64 floats x 8 B x 1581 half steps
    # = 0.81 MB of reference: 1.17 MB > 1 MB.  At t_end = 0.3 s without the pose: 0.09 + 0.31 MB, fits.
    monkeypatch.setattr(simulate_module, "MAX_MEMORY", 1_000_000)
    with pytest.raises(ValueError, match="3 samples x 791 output times"):
        simulate(Circle(vmax=1.0), PLANTS, controller_model=NOMINAL)
    simulate(Circle(vmax=1.0), PLANTS, controller_model=NOMINAL, record_pose=False, t_end=0.3)


# ====================================================================== Sobol bootstrap
def test_sobol_design_too_small_for_its_bootstrap_gives_nan_intervals() -> None:
    # n = 2: the only non-degenerate resample is the design itself, so every interval had zero width
    # (Ishigami S_T = [0.67, 3.53, 4.51] +- 0 before).  Now NaN and a warning naming n and the minimum.
    with pytest.warns(DegenerateBootstrapWarning, match=rf"n = 2 valid .* minimum {MIN_BOOTSTRAP_ROWS}"):
        r = sobol(ishigami, ishigami_distributions(), 2, seed=0, scheme="first-and-total")
    assert np.all(np.isnan(r.total_conf)) and np.all(np.isnan(r.total_interval))
    assert r.first_conf is not None and np.all(np.isnan(r.first_conf))
    # n = 3: resamples differ; intervals of positive width, no warning
    with warnings.catch_warnings():
        warnings.simplefilter("error", DegenerateBootstrapWarning)
        r3 = sobol(ishigami, ishigami_distributions(), 3, seed=0)
    assert np.all(r3.total_conf > 0)
    # bootstrap = 0 asks for no intervals: no warning
    with warnings.catch_warnings():
        warnings.simplefilter("error", DegenerateBootstrapWarning)
        sobol(ishigami, ishigami_distributions(), 2, seed=0, bootstrap=0)


def test_sobol_failures_leaving_two_rows_flag_the_bootstrap() -> None:
    d = sobol_design(3, 8, seed=1, scheme="total")
    y = ishigami(d.physical(ishigami_distributions()))
    y[2:8] = np.nan  # rows 2..7 of A fail: 2 valid rows
    with pytest.warns(DegenerateBootstrapWarning, match=r"n = 2 valid pick-freeze rows \(of n = 8\)"):
        r = analyze(d, y, seed=0)
    assert np.all(np.isnan(r.total_conf))


def test_sobol_input_without_effect_keeps_exact_zero() -> None:
    # An input the model ignores has every Jansen numerator row exactly 0: S_T = 0 +- 0 is certain.
    with warnings.catch_warnings():
        warnings.simplefilter("error", DegenerateBootstrapWarning)
        r = sobol(lambda x: x[:, 0] + x[:, 1] ** 2, ishigami_distributions(), 16, seed=0)
    assert r.total[2] == 0.0 and r.total_conf[2] == 0.0
    assert np.all(r.total_conf[:2] > 0)


# ====================================================================== executors and runner faults
CFG = {"study": "reliability", "n": 5}


def _chunk(payload: dict) -> dict[str, np.ndarray]:
    """A cheap pure task function (module level: picklable)."""
    return {"x": np.arange(4.0) + payload["i"]}


def _chunk_or_die(payload: dict) -> dict[str, np.ndarray]:
    """Like _chunk, but the worker process dies (as from kill -9 or the OOM killer) on payload 'die'."""
    if payload.get("die"):
        time.sleep(0.3)  # let the other chunks finish first
        os._exit(9)
    return _chunk(payload)


def _tasks(n: int = 5) -> list[Task]:
    return [Task(key=f"r-c{i:03d}", payload={"i": i}) for i in range(n)]


def test_scheduler_without_dask_is_an_error() -> None:
    # A scheduler address with another executor was ignored (the study ran locally): now an error naming both.
    for kind in ("serial", "threads", "processes"):
        with pytest.raises(ValueError, match=rf"scheduler = 'tcp://10.0.0.1:8786'.*executor = '{kind}'"):
            make_executor(kind, scheduler="tcp://10.0.0.1:8786")


def test_unreachable_scheduler_is_a_clear_error_after_the_timeout() -> None:
    pytest.importorskip("distributed")
    t0 = time.perf_counter()
    with pytest.raises(SchedulerUnreachable, match=r"no Dask scheduler answered at scheduler = 'tcp://127.0.0.1:9'"):
        DaskExecutor("tcp://127.0.0.1:9", timeout=2.0)  # port 9 (discard): nothing listens
    assert time.perf_counter() - t0 < 15.0


def test_full_disk_is_an_ordinary_error_and_keeps_the_chunks(tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    # A real ENOSPC from the plain write (/dev/full): an OSError, no crash in HDF5.
    if os.path.exists("/dev/full"):
        with pytest.raises(OSError) as err:
            runner._write_file(Path("/dev/full"), b"x" * 4096)
        assert err.value.errno == errno.ENOSPC
    # The store: chunk 0 written; chunk 1 hits a full disk -> CheckpointError saying what is kept.
    store = ChunkStore(tmp_path, CFG)
    store.write("r-c000", _chunk({"i": 0}))

    def full(path, data):  # type: ignore[no-untyped-def]
        with open(path, "wb") as fh:
            fh.write(bytes(data)[:100])  # a partial file, as a disk filling up leaves
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(runner, "_write_file", full)
    with pytest.raises(CheckpointError, match=r"\(disk full\).*the 1 chunk\(s\) already written .* are kept"):
        run_tasks(_chunk, _tasks(), lambda t, r: None, store=store)
    monkeypatch.undo()
    assert store.finished() == {"r-c000"}
    assert not [p for p in store.folder.iterdir() if p.name.endswith(".tmp")]  # no partial file left
    store.close()
    # a result file on a full disk: the same kind of error, naming the file, no partial file left
    monkeypatch.setattr(runner, "_write_file", full)
    with pytest.raises(CheckpointError, match=r"cannot write .*result\.nc \(disk full\)"):
        runner.write_netcdf_atomic(xr.Dataset({"a": ("x", np.arange(3.0))}), tmp_path / "result.nc")
    monkeypatch.undo()
    assert sorted(p.name for p in tmp_path.iterdir()) == [".stewart-uq.lock", "chunks"]
    # rerunning resumes: chunk 0 read back, the rest computed
    with ChunkStore(tmp_path, CFG) as again:
        stats = run_tasks(_chunk, _tasks(), lambda t, r: None, store=again)
    assert (stats.resumed, stats.computed) == (1, 4)


def test_second_writer_is_refused_and_a_dead_owner_is_taken_over(tmp_path) -> None:  # type: ignore[no-untyped-def]
    # Another process holds the folder: a FolderLocked naming the folder and its PID.  When it is
    # killed (-9) its lock is free (the kernel drops an flock with its owner) and the folder is taken.
    code = ("import sys, time; from stewart_uq.runner import ChunkStore; "
            f"s = ChunkStore(sys.argv[1], {CFG!r}); print('locked', flush=True); time.sleep(60)")
    owner = subprocess.Popen([sys.executable, "-c", code, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    try:
        assert owner.stdout is not None and owner.stdout.readline().strip() == "locked"
        with pytest.raises(FolderLocked, match=rf"{re.escape(str(tmp_path))} is in use .*PID {owner.pid}") as err:
            ChunkStore(tmp_path, CFG)
        assert err.value.pid == owner.pid
    finally:
        owner.kill()
        owner.wait()
    with ChunkStore(tmp_path, CFG) as store:  # stale lock of a dead process: taken over
        assert (tmp_path / ".stewart-uq.lock").read_text().strip() == str(os.getpid())
        with ChunkStore(tmp_path, CFG):  # the same process may open it again (re-entrant)
            pass
        assert store.finished() == set()


def test_ctrl_c_saves_finished_chunks_and_says_how_many(tmp_path) -> None:  # type: ignore[no-untyped-def]
    calls = []

    def interrupted(payload: dict) -> dict[str, np.ndarray]:
        calls.append(payload["i"])
        if payload["i"] == 2:
            raise KeyboardInterrupt
        return _chunk(payload)

    with ChunkStore(tmp_path, CFG) as store:
        with pytest.raises(StudyInterrupted, match=r"interrupted; 2 of 5 chunks saved .*rerun the same command") as e:
            run_tasks(interrupted, _tasks(), lambda t, r: None, store=store)
        assert isinstance(e.value, KeyboardInterrupt)  # still an interrupt for code that catches those
        assert (e.value.saved, e.value.total) == (2, 5)
        stats = run_tasks(_chunk, _tasks(), lambda t, r: None, store=store)
    assert (stats.resumed, stats.computed) == (2, 3)


def test_killed_pool_worker_names_the_lost_chunk(tmp_path) -> None:  # type: ignore[no-untyped-def]
    tasks = [*_tasks(3), Task(key="r-c003", payload={"i": 3, "die": True})]
    ex = ProcessExecutor(2)
    try:
        with ChunkStore(tmp_path, CFG) as store:
            with pytest.raises(WorkerLost, match=r"chunk\(s\) [^;]*r-c003.*chunks are saved in .*rerun the same") as e:
                run_tasks(_chunk_or_die, tasks, lambda t, r: None, executor=ex, store=store)
            assert "r-c003" in e.value.lost and e.value.total == 4
            assert e.value.saved == len(store.finished()) and e.value.saved >= 1
    finally:
        ex.close()
    assert isinstance(e.value, CheckpointError)


_ORPHAN = """
import os, sys, time
import multiprocessing.forkserver as fs
from stewart_uq.runner import ProcessExecutor, Task
sys.path.insert(0, sys.argv[1])
from test_reliability import _pid_chunk
ex = ProcessExecutor(2)
pids = set()
for _, r in ex.run(_pid_chunk, [Task(f"k{i}", i) for i in range(4)]):
    pids.add(int(r["pid"][0]))
print(" ".join(map(str, sorted(pids))), fs._forkserver._forkserver_pid, flush=True)
time.sleep(60)
"""


def _pid_chunk(payload: int) -> dict[str, np.ndarray]:
    time.sleep(0.2)
    return {"pid": np.array([os.getpid()])}


def test_pool_workers_exit_when_the_study_process_is_killed() -> None:
    # kill -9 of the study's process: its pool workers (and the forkserver) must not linger.
    proc = subprocess.Popen([sys.executable, "-c", _ORPHAN, str(Path(__file__).parent)], stdout=subprocess.PIPE,
                            text=True)
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline().split()
        pids = [int(p) for p in line]
        assert len(pids) >= 2, line
    finally:
        proc.kill()
        proc.wait()
    deadline = time.monotonic() + 5.0  # the watchdog polls every 0.5 s
    alive = pids
    while alive and time.monotonic() < deadline:
        time.sleep(0.1)
        alive = [p for p in pids if runner._pid_alive(p)]
    assert not alive, f"processes {alive} outlived the study's process"


def test_output_folder_that_is_a_file_is_a_checkpoint_error(tmp_path) -> None:  # type: ignore[no-untyped-def]
    # --out naming a file, or a folder below a file: a CheckpointError naming the folder, not an OSError.
    f = tmp_path / "a_file"
    f.write_text("x")
    for out in (f, f / "below"):
        with pytest.raises(CheckpointError, match=rf"cannot use the output folder {re.escape(str(out))}"):
            ChunkStore(out, CFG)


def _slow_chunk(payload: dict) -> dict[str, np.ndarray]:
    time.sleep(0.5 if payload["i"] % 2 else 0.05)
    return _chunk(payload)


def test_ctrl_c_with_threads_saves_the_running_chunks(tmp_path) -> None:  # type: ignore[no-untyped-def]
    # Ctrl-C arrives while the main thread handles the first result (simulated by consume raising): the
    # chunks still running on the 2 threads finish and are saved too; those not started are cancelled.
    def consume(task: Task, res: dict) -> None:
        raise KeyboardInterrupt

    ex = ThreadExecutor(2)
    list(ex.run(_chunk, _tasks(4)))  # start (and initialise) both threads first: the timings below hold
    with ChunkStore(tmp_path / "warm-up", CFG) as warm:  # first write imports xarray and h5netcdf (~0.5 s)
        warm.write("w", _chunk({"i": 0}))
    with ChunkStore(tmp_path, CFG) as store:
        with pytest.raises(StudyInterrupted) as e:
            run_tasks(_slow_chunk, _tasks(8), consume, executor=ex, store=store)
        # chunk 0 (0.05 s) triggers the interrupt while chunk 1 (0.5 s) still runs: it is waited for and saved
        assert "r-c001" in store.finished()
        assert e.value.saved == len(store.finished()) >= 2
        assert e.value.saved < 8 and e.value.total == 8
        for key in store.finished():
            store.read(key)  # every saved chunk verifies
    ex.close()
