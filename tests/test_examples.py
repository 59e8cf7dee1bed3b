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
    assert "70.4192" in out  # docs/conventions.md static check
    assert (tmp_path / "quickstart_rmse.png").stat().st_size > 0
    assert (tmp_path / "quickstart_simulation.png").stat().st_size > 0


def test_example_study_file_is_valid() -> None:
    # examples/study.toml and examples/your_robot/study.toml pass the strict study-file validation and name a
    # known executor
    from stewart_uq.study import load_study
    from stewart_uq.workflow import executor_for

    for path in (EXAMPLES / "study.toml", EXAMPLES / "your_robot" / "study.toml"):
        study = load_study(path)
        ex = executor_for(study)
        assert ex.name == study.run.executor == "threads"
        ex.close()


def test_your_robot_example_runs(tmp_path) -> None:  # type: ignore[no-untyped-def]
    # The study of docs/your-robot.md at small sizes, as a user runs it: Monte Carlo and Sobol of a robot that is
    # not the paper's, with a CSV trajectory, through `stewart-uq run`.
    from stewart_uq.cli import main

    out = tmp_path / "yr"
    assert main(["run", str(EXAMPLES / "your_robot" / "study.toml"), "--out", str(out), "--quiet"]) == 0
    for name in ("report.md", "report.html", "study.toml", "montecarlo.nc", "sensitivity_csv.nc",
                 "rmse_envelope_csv.png", "force_envelope_csv.png", "sobol_csv.png"):
        assert (out / name).stat().st_size > 0, name
    md = (out / "report.md").read_text()
    assert "rp = 0.1" in md and "## Sensitivity" in md
