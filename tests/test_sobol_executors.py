"""sobol() and evaluate_design on the runner's executors and checkpoints: the same bits everywhere, resume."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from stewart_uq.runner import CheckpointError, ProcessExecutor, StudyInterrupted, ThreadExecutor
from stewart_uq.sobol_indices import SobolResult, evaluate_design, sobol, sobol_design
from stewart_uq.testing import ishigami, ishigami_distributions

# 64 base samples, first-and-total: 64 (3 + 2) = 320 evaluations; batches of 37 give 9 tasks, the last short
N, BATCH = 64, 37
N_EVAL = N * 5
N_TASKS = -(-N_EVAL // BATCH)


class Counting:
    """Ishigami that counts its calls and, from call ``fail_at`` on, raises as a Ctrl-C would."""

    def __init__(self, fail_at: int | None = None) -> None:
        self.calls = 0
        self.fail_at = fail_at

    def __call__(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        self.calls += 1
        if self.fail_at is not None and self.calls >= self.fail_at:
            raise KeyboardInterrupt
        return ishigami(x)


def _run(**kw: object) -> SobolResult:
    return sobol(ishigami, ishigami_distributions(), N, scheme="first-and-total", seed=3, bootstrap=200,
                 **kw)  # type: ignore[arg-type]


def _same_bits(a: SobolResult, b: SobolResult) -> None:
    assert a.first is not None and b.first is not None
    for name in ("total", "total_conf", "first", "first_conf"):
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name


@pytest.fixture(scope="module")
def reference() -> SobolResult:
    """The plain serial call of before executors existed: every row in one model call."""
    return _run()


@pytest.mark.parametrize("how", ["serial", "serial-chunked", "threads", "processes", "executor-object"])
def test_sobol_gives_the_same_bits_on_every_executor(reference: SobolResult, how: str, tmp_path: Path) -> None:
    if how == "serial":
        res = _run(executor="serial")
    elif how == "serial-chunked":
        res = _run(batch_size=BATCH)
    elif how == "threads":
        res = _run(batch_size=BATCH, executor=ThreadExecutor(2))
    elif how == "processes":
        ex = ProcessExecutor(2)
        try:
            res = _run(batch_size=BATCH, executor=ex, out=tmp_path / "run")
        finally:
            ex.close()
        assert len(list((tmp_path / "run" / "chunks").glob("rows-*.nc"))) == N_TASKS
    else:
        res = _run(batch_size=BATCH, executor=ThreadExecutor(1), out=tmp_path / "run")
    assert res.n_evaluations == N_EVAL
    _same_bits(res, reference)


def test_evaluate_design_resumes_after_an_interruption(reference: SobolResult, tmp_path: Path) -> None:
    dists = ishigami_distributions()
    design = sobol_design(3, N, scheme="first-and-total", seed=3)
    fresh = evaluate_design(ishigami, dists, design)
    folder = tmp_path / "run"
    failing = Counting(fail_at=4)  # three batches finish, the fourth is interrupted
    with pytest.raises(StudyInterrupted) as info:
        evaluate_design(failing, dists, design, batch_size=BATCH, executor="serial", out=folder)
    assert info.value.saved == 3
    assert len(list((folder / "chunks").glob("rows-*.nc"))) == 3
    model = Counting()
    y = evaluate_design(model, dists, design, batch_size=BATCH, out=folder)
    assert model.calls == N_TASKS - 3  # only the batches the folder does not hold
    assert np.array_equal(y, fresh)
    again = Counting()
    assert np.array_equal(evaluate_design(again, dists, design, batch_size=BATCH, out=folder), fresh)
    assert again.calls == 0


def test_a_folder_of_another_design_is_refused_unless_overwrite(tmp_path: Path) -> None:
    dists = ishigami_distributions()
    folder = tmp_path / "run"
    evaluate_design(ishigami, dists, sobol_design(3, 8, seed=1), out=folder)
    other = sobol_design(3, 8, seed=2)
    with pytest.raises(CheckpointError, match="different"):
        evaluate_design(ishigami, dists, other, out=folder)
    y = evaluate_design(ishigami, dists, other, out=folder, overwrite=True)
    assert np.array_equal(y, evaluate_design(ishigami, dists, other))


def test_a_model_of_the_wrong_shape_is_named_on_every_path(tmp_path: Path) -> None:
    def flat(x: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.zeros((x.shape[0], 2))

    design = sobol_design(3, 8, seed=1)
    for kw in ({}, {"executor": "threads"}, {"out": tmp_path / "run"}):
        with pytest.raises(ValueError, match=r"expected shape \(32,\)"):
            evaluate_design(flat, ishigami_distributions(), design, **kw)  # type: ignore[arg-type]


def test_misspelt_executor_and_a_model_processes_cannot_receive() -> None:
    # runner.make_executor's message names the value and suggests the closest executor; a lambda cannot be
    # pickled for worker processes: one ValueError saying what to use instead, not pickle's traceback.
    with pytest.raises(ValueError, match=r"executor = 'proceses' is not one of .*; did you mean 'processes'\?"):
        _run(executor="proceses")
    with pytest.raises(ValueError, match=r"cannot be sent to the worker processes .* function defined at module "
                                         r"level .* or use executor 'threads'"):
        sobol(lambda x: ishigami(x), ishigami_distributions(), 16, seed=3, executor=ProcessExecutor(1))
