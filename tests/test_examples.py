"""The examples run headless (as in CI) and produce their figures."""

from __future__ import annotations

import runpy
import sys
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_quickstart_runs(tmp_path, monkeypatch, capsys) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setattr(sys, "argv", ["quickstart.py", str(tmp_path)])
    runpy.run_path(str(EXAMPLES / "quickstart.py"), run_name="__main__")
    out = capsys.readouterr().out
    assert "70.4192" in out  # MODEL.md static check
    assert (tmp_path / "quickstart_rmse.png").stat().st_size > 0
    assert (tmp_path / "quickstart_simulation.png").stat().st_size > 0


def test_example_study_file_is_valid() -> None:
    # examples/study.toml passes the strict study-file validation and names a known executor
    from stewart_uq.config import load_study
    from stewart_uq.runner import make_executor

    study = load_study(str(EXAMPLES / "study.toml"))
    ex = make_executor(study.run["executor"], workers=study.run.get("workers"))
    assert ex.name == study.run["executor"] == "threads"
    ex.close()
