"""Study files (TOML): strict parsing into the typed study configurations.

A study file has the tables below; every key is checked, and a misspelt one
is an error that suggests the right spelling.  Values are SI units, angles in
radians, except keys ending in ``_deg``.

.. code-block:: toml

    [trajectory]            # TrajectorySpec: kind, radius, tilt / tilt_deg, amplitude / amplitude_deg, settle, z0
    kind = "circle"

    [simulation]            # SimulationOptions: dt, output_dt, feedforward, controller_pose, control_period, ...
    dt = 1e-3

    [uncertainty]           # UncertaintyModel.from_dict: parameters.<name> = {dispersion, distribution, mean}
    parameters.mp = { dispersion = 0.02 }

    [montecarlo]            # speeds (list or "start:stop:count"), samples, seed, sampling, chunk_size, ...
    [convergence]           # n_max, tol, speed
    [sensitivity]           # speed, samples, scheme, output, sampling, seed, bootstrap, confidence, chunk_size
    [reproduce]             # circle_speeds, rotation_speeds, convergence_n_max, paths
    [run]                   # executor, workers, scheduler
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .study import SimulationOptions, TrajectorySpec, check_keys
from .uncertainty import UncertaintyModel

__all__ = ["StudyFile", "load_study", "parse_speeds"]

TOP_KEYS = ("trajectory", "simulation", "uncertainty", "montecarlo", "convergence", "sensitivity", "reproduce",
            "run")
MC_KEYS = ("speeds", "samples", "seed", "sampling", "chunk_size", "series_speed", "keep_series", "paths")
CONV_KEYS = ("n_max", "tol", "speed", "seed", "sampling", "chunk_size")
SENS_KEYS = ("speed", "samples", "scheme", "output", "sampling", "seed", "bootstrap", "confidence",
             "chunk_size")
REPRO_KEYS = ("circle_speeds", "rotation_speeds", "samples", "convergence_n_max", "sensitivity_samples",
              "seed", "paths", "chunk_size", "bootstrap")
RUN_KEYS = ("executor", "workers", "scheduler", "chunk_size")


def parse_speeds(value: Any) -> tuple[float, ...]:
    """Speeds from a list, a number, ``"a,b,c"`` or ``"start:stop:count"`` (inclusive, evenly spaced)."""
    if isinstance(value, str):
        text = value.strip()
        if ":" in text:
            parts = text.split(":")
            if len(parts) != 3:
                raise ValueError(f"speeds = {value!r}: expected 'start:stop:count'")
            a, b, n = float(parts[0]), float(parts[1]), int(parts[2])
            if n < 1:
                raise ValueError(f"speeds = {value!r}: count must be >= 1")
            return tuple(float(x) for x in np.linspace(a, b, n))
        return tuple(float(x) for x in text.split(",") if x.strip())
    if isinstance(value, (int, float)):
        return (float(value),)
    return tuple(float(x) for x in value)


@dataclass(frozen=True)
class StudyFile:
    """The parsed tables of a study file (empty dicts for absent tables)."""

    trajectory: TrajectorySpec = field(default_factory=TrajectorySpec)
    simulation: SimulationOptions = field(default_factory=SimulationOptions)
    uncertainty: UncertaintyModel = field(default_factory=UncertaintyModel.paper)
    montecarlo: dict[str, Any] = field(default_factory=dict)
    convergence: dict[str, Any] = field(default_factory=dict)
    sensitivity: dict[str, Any] = field(default_factory=dict)
    reproduce: dict[str, Any] = field(default_factory=dict)
    run: dict[str, Any] = field(default_factory=dict)
    source: str | None = None


def study_from_dict(data: Mapping[str, Any], source: str | None = None) -> StudyFile:
    """Validate a parsed study dict (see the module docstring for the tables)."""
    check_keys("study file", data, TOP_KEYS)
    for name, keys in (("montecarlo", MC_KEYS), ("convergence", CONV_KEYS), ("sensitivity", SENS_KEYS),
                       ("reproduce", REPRO_KEYS), ("run", RUN_KEYS)):
        check_keys(f"[{name}]", data.get(name, {}), keys)
    return StudyFile(
        trajectory=TrajectorySpec.from_dict(data.get("trajectory", {})),
        simulation=SimulationOptions.from_dict(data.get("simulation", {})),
        uncertainty=UncertaintyModel.from_dict(data["uncertainty"]) if "uncertainty" in data
        else UncertaintyModel.paper(),
        montecarlo=dict(data.get("montecarlo", {})),
        convergence=dict(data.get("convergence", {})),
        sensitivity=dict(data.get("sensitivity", {})),
        reproduce=dict(data.get("reproduce", {})),
        run=dict(data.get("run", {})),
        source=source,
    )


def load_study(path: str | Path | None) -> StudyFile:
    """Read and validate a TOML study file (``None`` gives all defaults)."""
    if path is None:
        return StudyFile()
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"study file {p} does not exist")
    try:
        data = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"study file {p}: {exc}") from exc
    return study_from_dict(data, source=str(p))
