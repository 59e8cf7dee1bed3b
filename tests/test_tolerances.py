"""`stewart-uq tolerances` on examples/tolerances/study.toml (per-joint tolerances of the paper's robot), run small.

References
----------
* docs/validation.md "Per-joint tolerances": the method (Monte Carlo, group Sobol, compliance, what-if) and the
  validation of each part (tests/test_joint_errors.py, test_sobol_groups.py, test_compliance.py, test_whatif.py).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from stewart_uq.cli import main
from stewart_uq.study import load_study

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "tolerances" / "study.toml"


def test_example_study_is_the_per_joint_tolerances_of_the_paper():
    study = load_study(EXAMPLE)
    um = study.uncertain
    assert um.k == 42 and um["b3_y"].std == 3.333e-5 and um["dq6"].std == 3.333e-6
    assert [g for g, _ in study.sensitivity.groups][:3] == ["base", "platform", "encoders"]
    assert dict(study.sensitivity.groups)["leg2"] == ("b2_x", "b2_y", "b2_z", "p2_x", "p2_y", "p2_z", "dq2")
    assert study.tolerances.thresholds == (5e-5, 1e-4, 2e-4)


def test_tolerances_command_writes_every_table_and_figure(tmp_path, capsys):
    out = tmp_path / "tol"
    assert main(["tolerances", "--config", str(EXAMPLE), "--out", str(out), "--speeds", "0.6,1.0",
                 "--samples", "8", "--sensitivity-samples", "3", "--quiet"]) == 0
    for name in ("report.md", "report.html", "study.toml", "tolerances.nc", "compliance.csv", "tolerance_table.csv",
                 "group_indices.csv", "compliance_circle.png", "exceedance_circle.svg", "group_indices_circle.png",
                 "montecarlo.nc", "sensitivity.nc", "summary.txt"):
        assert (out / name).stat().st_size > 0, name
    md = (out / "report.md").read_text()
    for section in ("## Specification compliance", "## Group Sobol indices", "## Tolerance table"):
        assert section in md
    with xr.open_dataset(out / "tolerances.nc", engine="h5netcdf") as ds:
        p = ds["compliance_probability"].values
        assert p.shape == (2, 3)
        # P(> t) cannot increase with t
        assert np.all(np.diff(p, axis=1) <= 0)
    groups = (out / "group_indices.csv").read_text().splitlines()
    assert groups[0].startswith("group,first") and len(groups) == 1 + 9
    # the written specification reruns the same study
    again = load_study(out / "study.toml")
    assert again.uncertain.names == load_study(EXAMPLE).uncertain.names
    assert again.sensitivity.groups == load_study(EXAMPLE).sensitivity.groups
    assert "total" in capsys.readouterr().out
