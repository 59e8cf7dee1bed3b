"""The command-line interface, run in-process in temporary folders."""

from __future__ import annotations

import re

import numpy as np
import xarray as xr

from stewart_uq.cli import main


def test_info_prints_nominal_robot(capsys) -> None:  # type: ignore[no-untyped-def]
    # docs/conventions.md: static actuator force 70.419 N per leg and home leg length 0.53247 m.
    assert main(["info"]) == 0
    out = capsys.readouterr().out
    assert "70.4192" in out and "0.532467" in out and "4.8804 kg" in out


def test_compile_command_reports_what_it_did(capsys) -> None:  # type: ignore[no-untyped-def]
    # compiles on a cold cache, loads on a warm one; afterwards the closed loop is in the cache index
    from stewart_uq.warmup import cache_is_cold

    assert main(["compile"]) == 0
    out = capsys.readouterr().out
    assert re.fullmatch(r"stewart-uq compile: kernels (loaded|compiled \(cache was empty.*\)) in [0-9.]+ s\n", out)
    assert cache_is_cold() is False


def test_simulate_writes_files(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["simulate", "--trajectory", "rotation", "--out", str(tmp_path)]) == 0
    ds = xr.open_dataset(tmp_path / "simulation.nc", engine="h5netcdf")
    assert list(ds["sample"].values) == ["nominal", "perturbed"]
    # the nominal plant tracks to the integrator floor, the perturbed one does not
    assert float(ds["rmse"][0]) < 1e-8 < float(ds["rmse"][1])
    assert (tmp_path / "simulation.png").stat().st_size > 0


def test_montecarlo_cli_and_resume(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    args = ["montecarlo", "--speeds", "0.5:1.0:2", "--samples", "6", "--chunk-size", "3", "--out", str(tmp_path),
            "--quiet"]
    assert main(args) == 0
    for name in ("montecarlo.nc", "rmse_envelope_circle.png", "rmse_envelope_circle.svg",
                 "force_envelope_circle.png", "paths_circle.png", "summary.txt"):
        assert (tmp_path / name).exists(), name
    with xr.open_dataset(tmp_path / "montecarlo.nc", engine="h5netcdf") as ds:
        first = ds.load()
    assert main(args) == 0  # resumes every chunk from the checkpoints
    with xr.open_dataset(tmp_path / "montecarlo.nc", engine="h5netcdf") as ds:
        second = ds.load()
    assert second.attrs["chunks_resumed"] == 4 and second.attrs["chunks_computed"] == 0
    np.testing.assert_array_equal(first["rmse"].values, second["rmse"].values)
    # another configuration on the same folder is refused with a clear message
    other = ["montecarlo", "--speeds", "0.5:1.0:2", "--samples", "7", "--chunk-size", "3", "--out", str(tmp_path),
             "--quiet"]
    assert main(other) == 2
    assert "different study configuration" in capsys.readouterr().err


def test_study_file_typo_suggests_key(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    cfg = tmp_path / "study.toml"
    cfg.write_text('[montecarlo]\nsampels = 4\n')
    assert main(["montecarlo", "--config", str(cfg), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "sampels" in err and "samples" in err
    cfg.write_text('[trajectroy]\nkind = "circle"\n')
    assert main(["montecarlo", "--config", str(cfg), "--out", str(tmp_path / "o")]) == 2
    assert "trajectory" in capsys.readouterr().err


def test_study_file_drives_run(tmp_path) -> None:  # type: ignore[no-untyped-def]
    cfg = tmp_path / "study.toml"
    cfg.write_text('[trajectory]\nkind = "rotation"\n[montecarlo]\nspeeds = [4.1]\nsamples = 4\n'
                   '[uncertainty.parameters.mp]\ndispersion = 0.02\n')
    assert main(["montecarlo", "--config", str(cfg), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    ds = xr.open_dataset(tmp_path / "o" / "montecarlo.nc", engine="h5netcdf")
    assert ds.attrs["trajectory_kind"] == "rotation"
    assert list(ds["parameter"].values) == ["mp"] and ds.sizes["sample"] == 4


def test_sensitivity_and_convergence_cli(tmp_path) -> None:  # type: ignore[no-untyped-def]
    assert main(["sensitivity", "--samples", "4", "--bootstrap", "50", "--out", str(tmp_path / "s"), "--quiet"]) == 0
    text = (tmp_path / "s" / "sensitivity_circle.csv").read_text().splitlines()
    assert text[0] == "parameter,total,total_conf" and len(text) == 10
    assert main(["convergence", "--n-max", "8", "--out", str(tmp_path / "c"), "--quiet"]) == 0
    assert (tmp_path / "c" / "convergence.nc").exists()


def test_bad_value_is_a_clear_error(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["montecarlo", "--speeds", "-1", "--out", "/tmp/never", "--quiet"]) == 2
    assert "speeds" in capsys.readouterr().err


def test_help_of_every_command_formats() -> None:
    # argparse formats help texts with %: a study-file doc with a literal % (the --until grammar, "ci<1%")
    # crashed `stewart-uq montecarlo --help` with a traceback; every command's help must format.
    import argparse

    from stewart_uq.cli.commands import build_parser

    parser = build_parser()
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    assert subs, "the parser has subcommands"
    names = sorted(subs[0].choices)
    assert {"montecarlo", "run", "simulate", "sensitivity"} <= set(names)
    for name in names:
        text = subs[0].choices[name].format_help()
        assert text.startswith("usage:"), name
    assert "mean(rmse)<1%" in subs[0].choices["montecarlo"].format_help()  # printed as written, once
