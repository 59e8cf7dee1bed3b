"""End-to-end: ``stewart-uq reproduce --quick`` writes the report, figures and results, and the
numbers in the report are those of the NetCDF results (issue 6)."""

from __future__ import annotations

import re

import numpy as np
import pytest
import xarray as xr

from stewart_uq.cli import main


@pytest.fixture(scope="module")
def run(tmp_path_factory):  # type: ignore[no-untyped-def]
    out = tmp_path_factory.mktemp("reproduce")
    assert main(["reproduce", "--quick", "--out", str(out), "--quiet"]) == 0
    return out


def test_report_and_figures_exist(run) -> None:  # type: ignore[no-untyped-def]
    for name in ("report.md", "report.html", "claims.json", "convergence.nc", "montecarlo_circle.nc",
                 "montecarlo_rotation.nc", "sensitivity_circle.nc", "sensitivity_rotation.nc",
                 "sensitivity_circle.csv", "convergence.png", "paths_circle.png", "rmse_envelope_circle.png",
                 "rmse_envelope_rotation.png", "force_envelope_circle.png", "sobol_circle.png",
                 "sobol_rotation.png", "sobol_convergence_circle.png"):
        assert (run / name).stat().st_size > 0, name
    html = (run / "report.html").read_text()
    assert html.count("data:image/png;base64,") >= 10  # self-contained
    assert "src=\"http" not in html


def test_report_numbers_match_netcdf(run) -> None:  # type: ignore[no-untyped-def]
    md = (run / "report.md").read_text()
    mc = xr.open_dataset(run / "montecarlo_circle.nc", engine="h5netcdf")
    mean = mc["rmse"].mean("sample").values
    for m in mean:
        assert f"{m:.4e}" in md  # the summary table of the circle sweep
    sens = xr.open_dataset(run / "sensitivity_rotation.nc", engine="h5netcdf")
    total = sens["total"].values
    names = [str(n) for n in sens["parameter"].values]
    for n, t in zip(names, total, strict=True):
        assert re.search(rf"\| {n} \| {t:.4f} \|", md), n
    conv = xr.open_dataset(run / "convergence.nc", engine="h5netcdf")
    assert f"n = {int(conv.attrs['n_required'])}" in md
    assert np.isfinite(mean).all()


def test_claim_table_is_complete(run) -> None:  # type: ignore[no-untyped-def]
    import json

    claims = json.loads((run / "claims.json").read_text())
    sections = {c["section"] for c in claims}
    assert {"5.1", "5.1 (Fig. 5)", "5.1 (Fig. 6)", "5.1 (Fig. 7)", "5.2 (Fig. 8)", "5.2 (Fig. 9)"} <= sections
    assert all(c["holds"] in ("yes", "no", "n/a") for c in claims)
    # the stage wall times, also in the report (compile: loading the cached kernels, or compiling them)
    timings = json.loads((run / "timings.json").read_text())
    assert set(timings) == {"compile", "convergence", "montecarlo_circle", "sensitivity_circle",
                            "montecarlo_rotation", "sensitivity_rotation", "figures", "total"}
    assert timings["total"] >= sum(v for k, v in timings.items() if k != "total") > 0
    md = (run / "report.md").read_text()
    for key in ("home height", "RMSE", "dt = 1 ms", "seed 1", "executor threads (", " CPUs)"):
        assert key in md, key
