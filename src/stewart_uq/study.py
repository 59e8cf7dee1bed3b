"""Typed, frozen configuration shared by the studies (Monte Carlo, convergence, Sobol).

A study names its trajectory by kind and speed (:class:`TrajectorySpec`),
its simulation settings (:class:`SimulationOptions`) and its uncertainty
(:class:`~stewart_uq.uncertainty.UncertaintyModel`); all are frozen,
validated and convertible to plain dicts (TOML, hashing for checkpoints).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

from .params import Gains, RobotParameters
from .simulate import DEFAULT_DT
from .trajectory import Circle, Rotation, Trajectory

__all__ = ["SimulationOptions", "TrajectorySpec", "check_keys"]


def check_keys(where: str, data: Mapping[str, Any], allowed: tuple[str, ...] | list[str]) -> None:
    """Refuse unknown keys, suggesting the closest allowed one."""
    for key in data:
        if key not in allowed:
            close = difflib.get_close_matches(str(key), list(allowed), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else f"; allowed keys: {', '.join(allowed)}"
            raise ValueError(f"{where}: unknown key {key!r}{hint}")


@dataclass(frozen=True)
class TrajectorySpec:
    """A reference trajectory family, swept over its peak speed.

    Parameters
    ----------
    kind : {"circle", "rotation"}
        Circle in x-y-z (speed = Vmax [m/s]) or rotation about x-y-z (speed = wmax [rad/s]).
    radius : float
        Circle radius [m] (MODEL.md: 0.05).
    tilt : float
        Tilt of the circle's plane about x [rad] (MODEL.md: 45 deg).
    amplitude : float
        Rotation amplitude [rad] (MODEL.md: 0.11831).
    settle : float
        Rest time simulated after the motion [s] (MODEL.md: 0.2).
    z0 : float
        Home height [m].
    """

    kind: Literal["circle", "rotation"] = "circle"
    radius: float = 0.05
    tilt: float = math.pi / 4
    amplitude: float = 0.11831
    settle: float = 0.2
    z0: float = 0.5

    def __post_init__(self) -> None:
        if self.kind not in ("circle", "rotation"):
            raise ValueError(f"trajectory kind = {self.kind!r} is not one of 'circle', 'rotation'")
        # build once to validate the geometry fields
        self.at_speed(1.0)

    def at_speed(self, speed: float) -> Trajectory:
        """The trajectory at peak speed ``speed`` (Vmax [m/s] or wmax [rad/s])."""
        if self.kind == "circle":
            return Circle(vmax=speed, radius=self.radius, tilt=self.tilt, settle=self.settle, z0=self.z0)
        return Rotation(wmax=speed, amplitude=self.amplitude, settle=self.settle, z0=self.z0)

    @property
    def speed_name(self) -> str:
        """``"Vmax [m/s]"`` or ``"wmax [rad/s]"``."""
        return "Vmax [m/s]" if self.kind == "circle" else "wmax [rad/s]"

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (for TOML and hashing)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TrajectorySpec:
        """Build from a dict; unknown keys are errors with a suggestion (``tilt_deg``, ``amplitude_deg`` accepted)."""
        data = dict(data)
        check_keys("[trajectory]", data, [f.name for f in dataclasses.fields(cls)] + ["tilt_deg", "amplitude_deg"])
        if "tilt_deg" in data:
            data["tilt"] = math.radians(float(data.pop("tilt_deg")))
        if "amplitude_deg" in data:
            data["amplitude"] = math.radians(float(data.pop("amplitude_deg")))
        return cls(**data)


@dataclass(frozen=True)
class SimulationOptions:
    """Settings of the closed-loop simulations of a study (see :func:`~stewart_uq.simulate.simulate`).

    Parameters
    ----------
    dt : float
        RK4 step [s].
    output_dt : float
        Output sampling [s] (RMSE grid, MODEL.md: 1 ms).
    feedforward : bool
        Include ``qddot_d`` in the controller (MODEL.md default).
    controller_pose : {"estimated", "true"}
        Pose at which the controller evaluates its model.
    control_period : float or None
        Zero-order-hold period [s], or None for continuous control.
    divergence_threshold : float
        Joint error [m] beyond which a sample is flagged diverged.
    wr, xi : float
        Controller poles: natural frequency [rad/s] and damping [-] (Table 1: 80, 1).
    """

    dt: float = DEFAULT_DT
    output_dt: float = 1e-3
    feedforward: bool = True
    controller_pose: Literal["estimated", "true"] = "estimated"
    control_period: float | None = None
    divergence_threshold: float = 0.05
    wr: float = 80.0
    xi: float = 1.0

    def __post_init__(self) -> None:
        for name in ("dt", "output_dt", "divergence_threshold", "wr", "xi"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"[simulation] {name} = {v!r} is outside the allowed range (0, inf)")
        if self.controller_pose not in ("estimated", "true"):
            raise ValueError(f"[simulation] controller_pose = {self.controller_pose!r} is not one of "
                             "'estimated', 'true'")

    @property
    def gains(self) -> Gains:
        """PID gains from the poles."""
        return Gains.from_poles(self.wr, self.xi)

    def simulate_kwargs(self) -> dict[str, Any]:
        """Keyword arguments for :func:`~stewart_uq.simulate.simulate`."""
        return {
            "gains": self.gains,
            "dt": self.dt,
            "output_dt": self.output_dt,
            "feedforward": self.feedforward,
            "controller_pose": self.controller_pose,
            "control_period": self.control_period,
            "divergence_threshold": self.divergence_threshold,
        }

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (``control_period`` omitted when None, for TOML)."""
        d = dataclasses.asdict(self)
        if d["control_period"] is None:
            del d["control_period"]
        return d

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SimulationOptions:
        """Build from a dict; unknown keys are errors with a suggestion."""
        check_keys("[simulation]", data, [f.name for f in dataclasses.fields(cls)])
        return cls(**dict(data))


def nominal_robot() -> RobotParameters:
    """The nominal robot of the studies: Table 1 with the MODEL.md defaults."""
    return RobotParameters.paper()
