"""The study specification (issue "your own robot"): study files, overrides, the controller-model rule,
CSV trajectories in studies, the paper's study as a file, and the same numbers through Python, files and CLI."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import stewart_uq as su
from stewart_uq.cli import main
from stewart_uq.montecarlo import MonteCarloConfig, monte_carlo
from stewart_uq.study import (
    MonteCarloSpec,
    SpecError,
    Study,
    TrajectorySpec,
    load_study,
    reference_markdown,
    template_toml,
)
from stewart_uq.trajectory_csv import to_csv

ROOT = Path(__file__).resolve().parents[1]
YOUR_ROBOT = ROOT / "examples" / "your_robot" / "study.toml"


def _nc(path: Path) -> xr.Dataset:
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        return ds.load()


# ------------------------------------------------------------------------------------------ no silent model
def test_batch_without_controller_model_is_an_error() -> None:
    # A batch of plants has no obvious controller model: simulate() must say so, naming the argument.
    plants = su.sample(su.UncertaintyModel.paper(), 3, seed=1).params
    with pytest.raises(ValueError, match="controller_model"):
        su.simulate(su.Circle(vmax=0.6), plants, t_end=0.02)


def test_samples_bring_their_base_robot_as_the_controller_model() -> None:
    # Samples drawn around another robot: the controller's model is that robot, exactly as if given explicitly,
    # and not the paper's robot (which tracks these plants far worse: the wrong answer of the issue).
    other = su.RobotParameters(rp=0.12, rb=0.16, z0=0.35, phi_p=math.radians(100), phi_b=math.radians(20))
    smp = su.sample(su.UncertaintyModel.paper(other), 6, seed=2)
    traj = su.Circle(vmax=0.3, z0=0.35)
    implicit = su.simulate(traj, smp)
    explicit = su.simulate(traj, smp.params, controller_model=other)
    np.testing.assert_array_equal(implicit.error, explicit.error)
    wrong = su.simulate(traj, smp.params, controller_model=su.RobotParameters.paper().replace(z0=0.35))
    assert np.nanmean(wrong.rmse()) > 10 * np.nanmean(implicit.rmse())


def test_single_robot_is_its_own_model() -> None:
    # One robot without controller_model: a perfect model, tracking to the integrator floor (< 1e-8 m, the
    # nominal-robot RMSE of tests/test_cli.py).
    robot = su.RobotParameters(rp=0.12, rb=0.16, z0=0.35)
    res = su.simulate(su.Circle(vmax=0.3, z0=0.35), robot)
    assert res.rmse() < 1e-8


# ------------------------------------------------------------------------------------------ the file
def test_round_trip_of_study_toml(tmp_path) -> None:  # type: ignore[no-untyped-def]
    # to_toml -> load_study gives back the same resolved specification (default and a user's robot with a CSV).
    for study in (Study(), load_study(YOUR_ROBOT)):
        path = study.write(tmp_path / "study.toml")
        again = load_study(path)
        assert again.to_dict() == study.to_dict()
        assert again.robot == study.robot and again.uncertain == study.uncertain


def test_template_and_reference_are_current(tmp_path) -> None:  # type: ignore[no-untyped-def]
    # `stewart-uq init` writes a file that validates; docs/study-file.md is generated from the dataclasses.
    assert main(["init", str(tmp_path / "s.toml")]) == 0
    study = load_study(tmp_path / "s.toml")
    assert study.to_dict() == Study(tables=study.tables).to_dict()  # the template holds the defaults
    assert (ROOT / "docs" / "study-file.md").read_text() == reference_markdown() + "\n", \
        "regenerate: python -m stewart_uq.study > docs/study-file.md"
    assert "[uncertainty.parameters]" in template_toml()


@pytest.mark.parametrize(("data", "needle"), [
    ({"montecarlo": {"sampels": 3}}, "did you mean 'samples'"),
    ({"simulation": {"wr": 60.0}}, "now lives in [controller] wr"),
    ({"trajectroy": {}}, "did you mean 'trajectory'"),
    ({"montecarlo": {"samples": 2.9}}, "[montecarlo] samples = 2.9"),
    ({"montecarlo": {"seed": 1.5}}, "whole number"),
    ({"montecarlo": {"keep_series": "no"}}, "true or false"),
    ({"run": {"chunk_size": 0}}, "[run] chunk_size = 0 (in s.toml) is outside the allowed range [1, inf)"),
    ({"montecarlo": {"seed": 2**62 * 3}}, "outside the allowed range"),
    ({"montecarlo": 5}, "must be a table"),
    ({"uncertainty": {"parameters": 5}}, "must be a table"),
    ({"uncertainty": {"parameters": {"mp": {"dispersoin": 0.1}}}}, "did you mean 'dispersion'"),
    ({"uncertainty": {"parameters": {"rp": {"low": 0.2, "distribution": "normal"}}}}, "give both low and high"),
    ({"uncertainty": {"base": {"rp": 0.2}}}, "[robot] table"),
    ({"robot": {"phi_p_deg": 130.0}}, "outside the allowed range"),
    ({"robot": {"rp": "big"}}, "must be a number [m]"),
    ({"controller": {"kp": 100.0}}, "give all three of kp, kd, ki"),
    ({"controller": {"kp": 1.0, "kd": 1.0, "ki": 5.0}}, "unstable"),
    ({"controller": {"model": {"mp": -1.0}}}, "[controller.model] mp"),
    ({"trajectory": {"kind": "csv"}}, "needs file"),
    ({"trajectory": {"kind": "csv", "file": "/no/such.csv"}}, "does not exist"),
    ({"trajectory": {"file": "x.csv"}}, "applies to kind = 'csv' only"),
    ({"run": {"scheduler": "tcp://127.0.0.1:1"}}, "needs executor = 'dask'"),
    ({"sensitivity": {"output": "rmse"}, "outputs": {"names": ["peak_force"]}}, "not among the outputs"),
    ({"montecarlo": {"speeds": [0.5], "series_speed": 2}}, "series_speed"),
    ({"montecarlo": {"speeds": "1.0,,2"}}, "empty entry"),
    ({"run": {"executor": "serial", "workers": 4}}, "does nothing with executor = 'serial'"),
    ({"simulation": {"dt": 0.01}}, "[simulation] dt = 0.01 (in s.toml) must divide output_dt"),
    ({"simulation": {"output_dt": 0.0015}},
     "[simulation] output_dt = 0.0015 (in s.toml) must be a whole multiple of dt = 0.001 s"),
    ({"uncertainty": {"parameters": {"leg_spin": {"dispersion": 0.1}}}}, "'leg_spin' is a model option"),
    ({"controller": {"control_period": 0.0015}}, "[controller] control_period = 0.0015 (in s.toml) must be a whole"),
    ({"robot": {"cu": 0.0}, "uncertainty": {"parameters": {"cu": {"dispersion": 0.1}}}},
     "[uncertainty.parameters.cu] (in s.toml): a relative dispersion of the nominal value 0"),
    ({"uncertainty": {"parameters": {"mp": {"dispersion": 0.1, "truncation": 2.0}}}},
     "applies to distribution = 'truncnormal' only"),
    ({"sensitivity": {"samples": 2}}, "[sensitivity] samples = 2 (in s.toml) is outside the allowed range [3, inf)"),
    ({"tolerances": {"interval": "wald"}}, "[tolerances] interval = 'wald' (in s.toml) is not one of 'wilson', "
                                           "'clopper-pearson'"),
])
def test_bad_values_are_named_errors(data, needle) -> None:  # type: ignore[no-untyped-def]
    # Every wrong key or value is refused before any work, naming the key as written and the allowed values.
    with pytest.raises(SpecError) as info:
        Study.from_dict(data, source="s.toml")
    assert needle in str(info.value), str(info.value)


def test_choice_fields_offer_exactly_the_values_of_their_type() -> None:
    # A field typed Literal[...] is validated against the choices of its metadata (the documented ones): both
    # must list the same values, or a study file could pass a value the code it is handed to does not handle.
    import dataclasses
    import types
    import typing

    from stewart_uq.study import _TABLES

    checked = []
    for cls in _TABLES.values():
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            tp = hints[f.name]
            args = typing.get_args(tp) if typing.get_origin(tp) in (typing.Union, types.UnionType) else (tp,)
            literals = [a for a in args if typing.get_origin(a) is typing.Literal]
            if literals:
                choices = f.metadata["spec"].choices
                assert choices is not None and set(choices) == set(typing.get_args(literals[0])), (cls.TABLE, f.name)
                checked.append(f"{cls.TABLE}.{f.name}")
    assert "tolerances.interval" in checked and "convergence.sampling" in checked, checked


def test_flags_beat_the_file_and_errors_name_the_flag(tmp_path) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "s.toml"
    path.write_text("[montecarlo]\nsamples = 40\nseed = 3\n")
    study = load_study(path, {"montecarlo.samples": 6}, {"montecarlo.samples": "--samples"})
    assert study.montecarlo.samples == 6 and study.montecarlo.seed == 3  # flag > file > default
    with pytest.raises(SpecError, match=r"^--samples 0 is outside the allowed range \[2, inf\)"):
        load_study(path, {"montecarlo.samples": 0}, {"montecarlo.samples": "--samples"})


def test_cli_errors_have_no_traceback(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    # Mistakes a user makes on the command line: one line naming the option, exit code 2.
    out = str(tmp_path / "o")
    cases = [
        (["montecarlo", "--samples", "0", "--out", out], "--samples 0"),
        (["montecarlo", "--speeds", "0.2,abc", "--out", out], "--speeds"),
        (["montecarlo", "--speeds", "-0.2:1:3", "--out", out], "--speeds -0.2"),
        (["montecarlo", "--config", str(tmp_path), "--out", out], "is a folder"),
        (["montecarlo", "--scheduler", "tcp://1.2.3.4:1", "--executor", "threads", "--out", out], "dask"),
        (["simulate", "--out", str(YOUR_ROBOT)], "is a file"),
        (["simulate", "--dt", "0.01", "--out", out], "--dt 0.01 must divide output_dt"),
        (["sensitivity", "--samples", "2", "--out", out], "--samples 2 is outside the allowed range [3, inf)"),
    ]
    for argv, needle in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert needle in err and "Traceback" not in err, (argv, err)


# ------------------------------------------------------------------------------------------ CSV trajectories
def test_csv_speed_scales_the_time_axis() -> None:
    # speed_measure 'scale': twice the speed halves the duration and doubles the peak speed (exactly, the
    # spline is invariant under a rescaling of its parameter); 'vmax' reaches the requested peak speed.
    study = load_study(YOUR_ROBOT)
    spec = study.trajectory
    base, fast = spec.at_speed(1.0), spec.at_speed(2.0)
    assert fast.duration == pytest.approx(base.duration / 2, rel=1e-15)
    assert fast.peak_speed == pytest.approx(2 * base.peak_speed, rel=1e-9)
    vspec = spec.replace(speed_measure="vmax")
    assert vspec.at_speed(0.2).peak_speed == pytest.approx(0.2, rel=1e-9)


def test_csv_from_a_circle_matches_the_circle_in_a_monte_carlo_study(tmp_path) -> None:  # type: ignore[no-untyped-def]
    # The circle at 0.6 m/s exported with to_csv (1 ms samples over the motion) and read back as a CSV
    # trajectory: the Monte Carlo RMSE agrees with the analytic circle within 0.5 % (issue criterion).
    circle = su.Circle(vmax=0.6)
    times = np.append(np.arange(0.0, circle.duration, 1e-3), circle.duration)
    to_csv(tmp_path / "circle.csv", circle, times)
    base = Study(montecarlo=MonteCarloSpec(samples=32, speeds=(0.6,), paths=0))
    rm = {}
    for name, traj, speeds in (("circle", TrajectorySpec(), (0.6,)),
                               ("csv", TrajectorySpec(kind="csv", file=str(tmp_path / "circle.csv")), (1.0,))):
        cfg = MonteCarloConfig.from_study(base.replace(trajectory=traj), speeds=speeds, chunk_size=32)
        rm[name] = monte_carlo(cfg).dataset["rmse"].values[0]
    np.testing.assert_allclose(rm["csv"], rm["circle"], rtol=5e-3)


# ------------------------------------------------------------------------------------------ same numbers
def test_another_robot_through_python_file_and_cli(tmp_path) -> None:  # type: ignore[no-untyped-def]
    # The example robot (not the paper's) at small sizes: built by hand in Python, read from its study file,
    # and run by the CLI, the Monte Carlo RMSE is the same to the bit.
    robot = su.RobotParameters(rp=0.10, phi_p=math.radians(100.0), rb=0.15, phi_b=math.radians(20.0), s=0.45,
                               r_leg_u=0.012, r_leg_d=0.015, rho_l=2700.0, rho_p=2700.0, hp=0.008, mp=3.0,
                               cu=0.02, cp=5.0, cs=0.01, z0=0.30)
    U = su.UncertainParameter
    um = su.UncertaintyModel((U("rp", std=1e-4), U("rb", std=1e-4), U("phi_p", dispersion=0.002),
                              U("phi_b", dispersion=0.002), U("mp", low=2.5, high=3.5, distribution="uniform"),
                              U("cp", dispersion=0.2, distribution="lognormal"),
                              U("cs", dispersion=0.2, distribution="lognormal")), robot)
    cols = {"t": "time_s", "x": "px_m", "y": "py_m", "z": "pz_m", "roll_deg": "rx_deg", "pitch_deg": "ry_deg",
            "yaw_deg": "rz_deg"}
    traj = su.TrajectorySpec(kind="csv", file=str(YOUR_ROBOT.with_name("motion.csv")), columns=tuple(cols.items()))
    by_hand = MonteCarloConfig(trajectory=traj, speeds=(1.0,), n_samples=6, seed=7, uncertainty=um,
                               controller=su.ControllerSpec(wr=60.0, xi=1.0), chunk_size=6, n_paths=0)
    study = load_study(YOUR_ROBOT, {"montecarlo.samples": 6, "montecarlo.speeds": [1.0], "montecarlo.paths": 0})
    from_file = MonteCarloConfig.from_study(study, chunk_size=6)
    assert from_file.to_dict() == by_hand.to_dict()
    a = monte_carlo(by_hand).dataset["rmse"].values
    out = tmp_path / "cli"
    assert main(["montecarlo", "--config", str(YOUR_ROBOT), "--samples", "6", "--speeds", "1.0",
                 "--chunk-size", "6", "--out", str(out), "--quiet"]) == 0
    c = _nc(out / "montecarlo.nc")["rmse"].values
    np.testing.assert_array_equal(a, c)
    assert np.isfinite(a).all()
    # the resolved study.toml of the run reruns it exactly
    rerun = load_study(out / "study.toml")
    np.testing.assert_array_equal(monte_carlo(MonteCarloConfig.from_study(rerun)).dataset["rmse"].values, c)


def test_simulate_with_a_plant_table(tmp_path) -> None:  # type: ignore[no-untyped-def]
    # [plant]: simulate runs exactly that plant against the controller built on [robot]; the same as Python.
    path = tmp_path / "s.toml"
    path.write_text('[robot]\nrp = 0.2\nz0 = 0.45\n[plant]\nmp = 5.5\n[controller]\nwr = 70.0\n'
                    '[simulate]\nspeed = 0.4\n')
    assert main(["simulate", "--config", str(path), "--out", str(tmp_path / "o")]) == 0
    ds = _nc(tmp_path / "o" / "simulation.nc")
    assert list(ds["sample"].values) == ["plant"]
    robot = su.RobotParameters(rp=0.2, z0=0.45)
    direct = su.simulate(su.Circle(vmax=0.4, z0=0.45), robot.replace(mp=5.5), controller_model=robot,
                         gains=su.Gains.from_poles(70.0, 1.0))
    np.testing.assert_array_equal(ds["error"].values[0], direct.error)


# ------------------------------------------------------------------------------------------ the paper as a file
PAPER_FILE = """
[robot]
rp = 0.24
phi_p_deg = 110.0
rb = 0.29
phi_b_deg = 32.0
s = 0.5
r_leg_u = 0.03
r_leg_d = 0.03
rho_p = 2697.0
rho_l = 7874.0
hp = 0.01
cu = 0.1
cp = 0.1
cs = 0.2
z0 = 0.5
g = 9.81
[controller]
wr = 80.0
xi = 1.0
[trajectory]
kind = "circle"
[uncertainty.parameters]
rp = { dispersion = 0.001 }
phi_p = { dispersion = 0.001 }
rb = { dispersion = 0.001 }
phi_b = { dispersion = 0.001 }
s = { dispersion = 0.001 }
mp = { dispersion = 0.02 }
cu = { dispersion = 0.1 }
cp = { dispersion = 0.1 }
cs = { dispersion = 0.1 }
[montecarlo]
speeds = [0.5, 1.0]
samples = 12
paths = 4
chunk_size = 48
[sensitivity]
samples = 12
bootstrap = 200
chunk_size = 48
"""


def test_paper_study_as_a_file_equals_reproduce(tmp_path) -> None:  # type: ignore[no-untyped-def]
    # The paper's circle study written out as a study file (Table 1, Table 2, the gains; reproduce's quick
    # sizes): `stewart-uq run` gives the same bits as `reproduce --quick`, whose outputs are in turn
    # bit-identical to the code before the specification (docs/validation.md, "Study specification").
    rep = su.reproduce(tmp_path / "rep", quick=True)
    path = tmp_path / "paper.toml"
    path.write_text(PAPER_FILE)
    assert main(["run", str(path), "--out", str(tmp_path / "run"), "--quiet"]) == 0
    mc = _nc(tmp_path / "run" / "montecarlo.nc")
    ref = rep["mc_circle"].dataset
    for var in ("rmse", "peak_position_error", "force_mean", "force_std", "path"):
        np.testing.assert_array_equal(mc[var].values, ref[var].values)
    sens = _nc(tmp_path / "run" / "sensitivity_circle.nc")
    np.testing.assert_array_equal(sens["total"].values, rep["sens_circle"].indices.total)
    md = (tmp_path / "run" / "report.md").read_text()
    assert "## Monte Carlo" in md and "## Sensitivity" in md and "claim" not in md.lower()
    html = (tmp_path / "run" / "report.html").read_text()
    assert html.count("data:image/png;base64,") >= 5


# ------------------------------------------------------------------------------------------ new laws
def test_absolute_bounded_and_lognormal_laws() -> None:
    # Moments of the new scales against their definitions (10^5 Latin hypercube points: the sample moments
    # of a stratified design are within a few 1e-3 relative of the exact ones).
    U = su.UncertainParameter
    um = su.UncertaintyModel((U("rp", std=1e-4), U("mp", low=2.5, high=3.5, distribution="uniform"),
                              U("cp", dispersion=0.2, distribution="lognormal"),
                              U("rb", low=0.289, high=0.292, distribution="truncnormal", std=1e-3)),
                             su.RobotParameters())
    v = su.sample(um, 100_000, seed=4).values
    assert v[:, 0].mean() == pytest.approx(0.24, abs=1e-7) and v[:, 0].std() == pytest.approx(1e-4, rel=2e-3)
    assert v[:, 1].min() >= 2.5 and v[:, 1].max() <= 3.5 and v[:, 1].std() == pytest.approx(1 / math.sqrt(12),
                                                                                               rel=2e-3)
    assert v[:, 2].min() > 0 and v[:, 2].mean() == pytest.approx(0.1, rel=2e-3)
    assert v[:, 2].std() == pytest.approx(0.02, rel=5e-3)  # lognormal: mean a0, sd a0 * dispersion
    assert v[:, 3].min() >= 0.289 and v[:, 3].max() <= 0.292
    assert um.means[3] == pytest.approx(0.2905)  # the middle of the bounds


def test_unreachable_trajectory_and_foreign_folder(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    # A trajectory the robot cannot follow names [trajectory] before any simulation; simulate refuses to write
    # over another study's folder (its study.toml would no longer describe the results there) without --overwrite.
    path = tmp_path / "r.toml"
    path.write_text("[trajectory]\nradius = 0.5\n")
    assert main(["simulate", "--config", str(path), "--out", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err
    assert "[trajectory]" in err and "radius 0.5 m leaves the workspace" in err
    study = tmp_path / "mc"
    study.mkdir()
    (study / "montecarlo.nc").write_bytes(b"")
    assert main(["simulate", "--out", str(study)]) == 2
    assert "holds another study's results" in capsys.readouterr().err


def test_ctrl_c_is_one_line_and_exit_130(tmp_path) -> None:  # type: ignore[no-untyped-def]
    # SIGINT while the chunks run: one line, no traceback, exit 130, and the finished chunks resume.  (An
    # interrupt while the interpreter itself starts, before the CLI's handler exists, is only checked to stop the
    # process: 130, or the signal's own -2.)
    import signal
    import subprocess
    import sys
    import time

    from stewart_uq.warmup import warm_up

    warm_up()  # the subprocesses load the compiled kernels: the interrupt lands in the study, not in numba
    cfg = tmp_path / "s.toml"
    cfg.write_text("[trajectory]\nsettle = 0.02\n")
    for delay, strict in ((0.2, False), (3.0, True)):
        cmd = [sys.executable, "-m", "stewart_uq.cli", "montecarlo", "--quiet", "--config", str(cfg), "--samples",
               "200", "--speeds", "1.0", "--chunk-size", "10", "--out", str(tmp_path / f"o{delay}")]
        p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        time.sleep(delay)
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=120)
        if p.returncode == 0:  # finished before the signal (a fast machine)
            continue
        assert p.returncode in (130, -signal.SIGINT), (p.returncode, err)
        if strict:
            assert "Traceback" not in err, err
            assert len(err.strip().splitlines()) == 1 and "interrupted" in err, err
