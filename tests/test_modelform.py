"""The model-form study (``stewart-uq model-form``): the claims x readings matrix, its files and its analysis.

References
----------
* ``stewart_uq.modelform`` docstrings: the readings are the product of the switches, the matrix has one row per
  claim and one column per reading (first column the claim), cells ``yes (..)`` / ``no (..)`` / ``n/a (..)``.
* The claim table of the reproduction (``stewart_uq.report.claims_table``): each reading's column is the claim
  table of that reading's reproduction (``readings/<label>/claims.json``).
"""

from __future__ import annotations

import csv
import json
import re
from types import SimpleNamespace

import numpy as np
import pytest
import xarray as xr

from stewart_uq.cli import main
from stewart_uq.modelform import (
    SWITCHES,
    apply_reading,
    force_definitions,
    model_form,
    reading_label,
    readings_of,
)
from stewart_uq.study import ReproduceSpec, Study

#: tiny sizes: the pipeline, not the statistics (the numbers of such a run mean nothing)
TINY = ReproduceSpec(circle_speeds=(0.5, 1.0), samples=3, convergence_n_max=4, sensitivity_samples=3, paths=1,
                     chunk_size=16, bootstrap=10)
TINY_TOML = """
[reproduce]
circle_speeds = [0.5, 1.0]
samples = 3
convergence_n_max = 4
sensitivity_samples = 3
paths = 1
chunk_size = 16
bootstrap = 10
"""


@pytest.fixture(scope="module")
def legs_study(tmp_path_factory):  # type: ignore[no-untyped-def]
    out = tmp_path_factory.mktemp("model_form")
    res = model_form(out, Study(reproduce=TINY), switches={"legs": ("solid", "massless")}, executor="serial")
    return res, out


def test_readings_are_the_product_of_the_switches() -> None:
    rd = readings_of()
    assert len(rd) == 8 and rd[0] == {"legs": "solid", "compensate_friction": True, "cs": 0.2}
    assert rd[-1] == {"legs": "massless", "compensate_friction": False, "cs": 0.002}
    assert SWITCHES["cs"] == (0.2, 0.002)  # Table 1's cs and a hundred times smaller (module docstring)
    assert reading_label(rd[-1]) == "legs=massless,compensate_friction=no,cs=0.002"
    st = apply_reading(Study(), rd[-1])
    assert (st.robot.legs, st.robot.cs, st.controller.compensate_friction) == ("massless", 0.002, False)
    assert st.controller_model.cs == 0.0 and st.uncertain.base.cs == 0.002  # the uncertainty follows the robot
    with pytest.raises(ValueError, match=r"switch 'legz' is not a \[robot\] field or a controller option; "
                                         r"allowed: .*legs.*compensate_friction"):
        readings_of({"legz": ("solid",)})
    with pytest.raises(ValueError, match=r"switch 'legs' has the value 'tube', not one of 'solid', 'hollow'"):
        readings_of({"legs": ("solid", "tube")})
    assert readings_of({"members": ("own", "nominal")})[1] == {"members": "nominal"}
    assert apply_reading(Study(), {"members": "nominal"}).robot.members == "nominal"
    with pytest.raises(ValueError, match=r"switch 'members' has the value 'cut', not one of 'own', 'nominal'"):
        readings_of({"members": ("cut",)})
    with pytest.raises(ValueError, match=r"switch 'cs' = \[\] must be a non-empty list"):
        readings_of({"cs": []})


def test_matrix_files(legs_study) -> None:  # type: ignore[no-untyped-def]
    res, out = legs_study
    rows = list(csv.reader((out / "model_form.csv").open()))
    assert rows[0] == ["claim", "legs=solid", "legs=massless"]
    assert len(rows) == 1 + len(res.claims) and all(len(r) == 3 for r in rows)
    for j, label in enumerate(res.labels):
        folder = out / "readings" / label.replace("=", "-")
        claims = json.loads((folder / "claims.json").read_text())
        assert [f"{c['section']}: {c['claim']}" for c in claims] == [r[0] for r in rows[1:]]
        for c, r in zip(claims, rows[1:], strict=True):
            assert re.fullmatch(r"(yes|no|n/a) \(.+\)", r[j + 1])
            assert r[j + 1] == f"{c['holds']} ({c['value']})"
        # the reading is recorded in its outputs: study.toml and the NetCDF configuration
        assert f'legs = "{res.readings[j]["legs"]}"' in (folder / "study.toml").read_text() or j == 0
        mc = xr.open_dataset(folder / "montecarlo_circle.nc", engine="h5netcdf")
        base = json.loads(mc.attrs["config"])["uncertainty"]["base"]
        assert base.get("legs", "solid") == res.readings[j]["legs"]
    ds = xr.open_dataset(out / "model_form.nc", engine="h5netcdf")
    assert ds["holds"].shape == (len(res.claims), 2) and list(ds["legs"].values) == ["solid", "massless"]
    code = {"yes": 1, "no": 0, "n/a": -1}
    for i in range(len(res.claims)):
        for j in range(2):
            assert int(ds["holds"][i, j]) == code[rows[i + 1][j + 1].split(" ")[0]]
    assert list(ds["n_hold"].values) == [sum(r[j + 1].startswith("yes") for r in rows[1:]) for j in range(2)]
    # the verdict's indices with one switch: S_1 = S_T = 1 where the verdict differs between the readings
    differ = [res.holds[i, 0] != res.holds[i, 1] and "n/a" not in res.holds[i] for i in range(len(res.claims))]
    np.testing.assert_array_equal(ds["verdict_st"].values[:, 0], np.where(differ, 1.0, np.nan))


def test_analysis_best_readings_and_flips(legs_study) -> None:  # type: ignore[no-untyped-def]
    res, out = legs_study
    n = res.n_hold()
    assert res.best == [j for j in range(2) if n[j] == n.max()] and res.baseline == 0
    for i, claim in enumerate(res.claims):
        differ = res.holds[i, 0] != res.holds[i, 1] and "n/a" not in res.holds[i]
        assert res.flips[claim] == (["legs -> massless"] if differ else [])
    md = (out / "report.md").read_text()
    assert "## Claims x readings" in md and "## Which single switch flips each claim" in md
    assert f"The most claims, {int(n.max())} of" in md
    assert "## The force claim: which definition gives 31 %" in md
    html = (out / "report.html").read_text()
    assert "<table" in html and "src=\"http" not in html
    # the force section: one row per circle speed of the paper and of the reproduction; the duration of a
    # circle at constant radius is inversely proportional to Vmax
    assert list(res.force) == list(dict.fromkeys([res.labels[0], res.labels[res.best[0]]]))
    rows = res.force[res.labels[0]]["rows"]
    assert [r["speed"] for r in rows] == [0.2, 0.4, 0.5, 0.6, 0.8, 1.0]
    assert rows[0]["duration"] == pytest.approx(5 * rows[-1]["duration"], rel=1e-12)


def _fake_mc(speed, times, mean, fmin, fmax, std):  # type: ignore[no-untyped-def]
    env = xr.Dataset({k: (("time", "leg"), np.stack([v, v], axis=1)) for k, v in
                      (("mean", mean), ("min", fmin), ("max", fmax), ("std", std))},
                     coords={"time": times, "leg": [1, 2]})
    return SimpleNamespace(speeds=np.array([speed]), force_envelope=lambda: env)


def test_force_definitions_by_hand() -> None:
    # At t = 0.47 s: mean 50 N, samples between 45 and 60 N, std 4 N; the mean's peak over the motion
    # (t <= T = 0.6 s) is 100 N (the 400 N after T is the rest phase and does not count).  By hand:
    # range/mean = 15/50 = 30 %, 2 sigma/mean = 16 %, 4 sigma/mean = 32 %, range/peak = 15 %, 2 sigma/peak = 8 %.
    times = np.array([0.0, 0.2, 0.47, 0.6, 0.8])
    mean = np.array([100.0, 10.0, 50.0, -80.0, 400.0])
    fmin = mean - np.array([1.0, 2.0, 5.0, 1.0, 1.0])
    fmax = mean + np.array([1.0, 2.0, 10.0, 1.0, 1.0])
    std = np.array([0.5, 0.5, 4.0, 0.5, 0.5])
    f = force_definitions([_fake_mc(1.0, times, mean, fmin, fmax, std)], [0.6])
    r = f["rows"][0]
    assert (r["t"], r["t_over_T"], r["mean"], r["peak"]) == (0.47, pytest.approx(0.47 / 0.6), 50.0, 100.0)
    assert r["range/mean"] == pytest.approx(30.0) and r["2sigma/mean"] == pytest.approx(16.0)
    assert r["4sigma/mean"] == pytest.approx(32.0) and r["range/peak"] == pytest.approx(15.0)
    assert r["2sigma/peak"] == pytest.approx(8.0)
    # the largest range / mean over the motion: 4 / 10 = 40 % at t = 0.2 s (near the mean's zero crossing)
    assert (r["max range/mean"], r["at"]) == (pytest.approx(40.0), 0.2)
    # within 31 % +- 20 % (24.8 .. 37.2 %): range/mean and 4 sigma/mean
    assert [m["definition"] for m in f["matches"]] == ["range/mean", "4sigma/mean"]


def test_cli_model_form(tmp_path) -> None:  # type: ignore[no-untyped-def]
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY_TOML + '\n[robot]\nlegs = "massless"\n[run]\nexecutor = "serial"\n')
    out = tmp_path / "mf"
    assert main(["model-form", "--config", str(cfg), "--out", str(out), "--quiet", "--switches", "legs,cs"]) == 0
    rows = list(csv.reader((out / "model_form.csv").open()))
    assert rows[0] == ["claim", "legs=solid,cs=0.2", "legs=solid,cs=0.002", "legs=massless,cs=0.2",
                       "legs=massless,cs=0.002"]
    # the study's own reading (massless legs, cs 0.2) is marked as the baseline
    ds = xr.open_dataset(out / "model_form.nc", engine="h5netcdf")
    assert ds.attrs["baseline"] == "legs=massless,cs=0.2"
    assert main(["model-form", "--config", str(tmp_path / "missing.toml"), "--out", str(out)]) == 2
    assert main(["model-form", "--out", str(out), "--switches", "legs,mass"]) == 2


def test_cli_model_form_leg_spin_on_request(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    # leg_spin is a switch on request only (modelform.EXTRA_SWITCHES): the default product keeps its three switches,
    # --switches accepts leg_spin, and an unknown name lists it among the allowed ones.
    from stewart_uq.modelform import EXTRA_SWITCHES, SWITCHES

    assert "leg_spin" not in SWITCHES and EXTRA_SWITCHES["leg_spin"] == ("none", "universal")
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY_TOML + '\n[run]\nexecutor = "serial"\n')
    out = tmp_path / "mf"
    assert main(["model-form", "--config", str(cfg), "--out", str(out), "--quiet", "--switches", "leg_spin"]) == 0
    rows = list(csv.reader((out / "model_form.csv").open()))
    assert rows[0] == ["claim", "leg_spin=none", "leg_spin=universal"]
    assert main(["model-form", "--out", str(out), "--switches", "leg_spin,mass"]) == 2
    assert "allowed: legs, compensate_friction, cs, leg_spin" in capsys.readouterr().err


def test_verdict_indices_by_hand() -> None:
    # Two binary switches a, b (readings in product order (a0 b0), (a0 b1), (a1 b0), (a1 b1)):
    # Y = a (holds exactly when a is its second value): S_1(a) = S_T(a) = 1, b has none.
    # Y = a AND b (1 only at (a1, b1)): Var Y = 3/16; E[Y | a] = (0, 1/2), Var = 1/16 -> S_1 = 1/3 for both;
    # E[Var(Y | b)] over a: Var(Y | a0) = 0, Var(Y | a1) = 1/4 -> S_T(b) = (1/8) / (3/16) = 2/3 for both.
    from stewart_uq.modelform import verdict_indices

    readings = readings_of({"legs": ("solid", "massless"), "cs": (0.2, 0.002)})
    holds = np.array([["no", "no", "yes", "yes"], ["no", "no", "no", "yes"], ["yes"] * 4, ["n/a"] * 4])
    idx = verdict_indices(readings, holds)
    assert idx[0] == {"legs": (1.0, 1.0), "cs": (0.0, 0.0)}
    assert idx[1]["legs"] == pytest.approx((1 / 3, 2 / 3)) and idx[1]["cs"] == pytest.approx((1 / 3, 2 / 3))
    assert idx[2] is None and idx[3] is None  # no variance; not a claim
    with pytest.raises(ValueError, match="not the product"):
        verdict_indices([readings[0], readings[2], readings[1], readings[3]], holds)
