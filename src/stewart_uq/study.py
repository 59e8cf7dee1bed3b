"""The study specification: one typed description of a study, read from TOML or built in Python.

A :class:`Study` names the robot, its controller, the plant simulated by ``stewart-uq simulate``, the reference
trajectory, the simulation settings, the uncertainty, the outputs and the sizes of every study.  Each table of a
study file is a small frozen dataclass below; the allowed keys of a table are the fields of its dataclass (a
misspelt key is an error that suggests the right spelling), values are checked for type and range before any
work starts, and :meth:`Study.to_toml` writes back a file that :func:`load_study` reads to the same study.

.. code-block:: toml

    [robot]              # RobotParameters: every field by its name; phi_p_deg / phi_b_deg in degrees
    [controller]         # ControllerSpec: wr, xi or kp, kd, ki; feedforward, pose, control_period
    [controller.model]   #   fields in which the controller's model differs from [robot]
    [plant]              # for `simulate`: the true robot = [robot] with these fields changed
    [trajectory]         # TrajectorySpec: kind = "circle" | "rotation" | "csv" and its geometry / file
    [simulation]         # SimulationSpec: dt, output_dt, divergence_threshold
    [uncertainty.parameters]  # any RobotParameters field: {dispersion | std | low, high, distribution, mean};
                              #   joint errors b1_x .. p6_z, dq1 .. dq6 and shorthands "b*_xyz", "dq*"
    [outputs]            # OutputsSpec: names of the scalar outputs reported
    [simulate]           # SimulateSpec: speed and seed of `stewart-uq simulate`
    [montecarlo]         # MonteCarloSpec: speeds, samples, seed, sampling, ...
    [convergence]        # ConvergenceSpec: n_max, tol, speed
    [sensitivity]        # SensitivitySpec: speed, samples, scheme, output, bootstrap, confidence
    [reproduce]          # ReproduceSpec: the sizes of `stewart-uq reproduce`
    [run]                # RunSpec: studies, executor, workers, scheduler, chunk_size
    [tolerances]         # TolerancesSpec: output, thresholds, tighten, relax of `stewart-uq tolerances`

Units are SI with angles in radians; keys ending in ``_deg`` take degrees.  ``docs/study-file.md`` lists every
key with its default and unit (generated from these dataclasses by :func:`reference_markdown`).

Precedence: a command-line flag beats the file, which beats the default.  :func:`load_study` takes the
flags as *overrides* (dotted keys such as ``"montecarlo.samples"``) merged into the file's tables before
validation, so there is one place where that rule lives and every error names the key or the flag as the
user wrote it.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import numbers
import tomllib
import typing
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Literal, Self

import numpy as np

from . import _checks, paper
from ._checks import did_you_mean as _suggest
from ._checks import is_integer, is_real
from .outputs import OUTPUTS
from .params import (
    FIELD_RANGES,
    GIVEN_MEMBER_FIELDS,
    LEG_MODELS,
    MODEL_OPTIONS,
    Gains,
    ParameterError,
    RobotParameters,
    _check_field,
    unused_leg_fields,
)
from .simulation import CONTROLLER_POSES, ControllerPose, SimulationOptions, steps_per
from .trajectory import (
    DEFAULT_AMPLITUDE,
    DEFAULT_RADIUS,
    DEFAULT_SETTLE,
    DEFAULT_TILT,
    DEFAULT_Z0,
    Circle,
    CsvTrajectory,
    Rotation,
    Trajectory,
    TrajectoryWarning,
    matched_rotation_speed,
)
from .uncertainty import (
    _PARAM_KEYS,
    SAMPLING_METHODS,
    UncertainParameter,
    UncertaintyModel,
    expand_parameter_names,
    expand_parameter_table,
)
from .uncertainty import Method as SamplingMethod

__all__ = [
    "ControllerSpec",
    "ConvergenceSpec",
    "MonteCarloSpec",
    "OutputsSpec",
    "PlantSpec",
    "ReproduceSpec",
    "RunSpec",
    "SensitivitySpec",
    "SimulateSpec",
    "SimulationSpec",
    "SpecError",
    "Study",
    "TolerancesSpec",
    "TrajectorySpec",
    "check_keys",
    "load_study",
    "parse_speeds",
    "reference_markdown",
    "template_toml",
]

EXECUTORS = ("serial", "threads", "processes", "dask")
STUDIES = ("montecarlo", "convergence", "sensitivity")
MAX_SEED = 2**63 - 1


# ============================================================================================== errors
class SpecError(ValueError):
    """A study specification value that is not allowed (a :class:`ValueError`).

    Attributes
    ----------
    table, key : str
        Where the value is: ``[table] key`` of a study file (``table`` may be dotted, ``controller.model``).
    value : Any
        The value as given.
    reason : str
        What is wrong with it: the allowed range or choices, with the unit.
    label : str
        How the user wrote the key: ``[montecarlo] samples`` or a command-line flag ``--samples``.
    """

    def __init__(self, reason: str, *, table: str = "", key: str = "", value: Any = None,
                 label: str | None = None, source: str | None = None, has_value: bool = True) -> None:
        self.reason, self.table, self.key, self.value = reason, table, key, value
        self.has_value = has_value
        self.source = source
        self.label = label if label is not None else (f"[{table}] {key}" if key else f"[{table}]")
        super().__init__(self._text())

    def _text(self) -> str:
        flag = self.label.startswith("-")
        where = "" if flag or not self.source else f" (in {self.source})"
        if not self.has_value:
            return f"{self.label}{where}: {self.reason}"
        sep = " " if flag else " = "
        return f"{self.label}{sep}{_show(self.value)}{where} {self.reason}"

    def relabel(self, label: str | None, source: str | None) -> SpecError:
        """The same error with the key named as the user wrote it."""
        return SpecError(self.reason, table=self.table, key=self.key, value=self.value,
                         label=label if label is not None else self.label, source=source,
                         has_value=self.has_value)


def _show(value: Any) -> str:
    return repr(value) if not isinstance(value, float) else f"{value!r}"


#: Keys that moved to another table, with where they live now.
_MOVED = {
    ("simulation", "wr"): "[controller] wr", ("simulation", "xi"): "[controller] xi",
    ("simulation", "feedforward"): "[controller] feedforward",
    ("simulation", "controller_pose"): "[controller] pose",
    ("simulation", "control_period"): "[controller] control_period",
    ("uncertainty", "base"): "the [robot] table",
}  # fmt: skip


def check_keys(table: str, data: Mapping[str, Any], allowed: Any) -> None:
    """Refuse unknown keys of ``[table]``, suggesting the closest allowed one.

    Raises
    ------
    SpecError
        The first unknown key, with a suggestion or the list of allowed keys.
    """
    def unknown(key: str, allowed: list[str]) -> SpecError:
        moved = _MOVED.get((table, str(key)))
        hint = (f"; it now lives in {moved}" if moved else _suggest(key, allowed)
                or f"; allowed keys: {', '.join(allowed)}")
        return SpecError(f"is not a key of [{table}]{hint}", table=table, key=str(key), value=data[key],
                         label=f"[{table}] {key}", has_value=False)

    _checks.check_keys(data, allowed, unknown=unknown, not_a_table=lambda: SpecError(
        f"must be a table (key = value lines under [{table}]), got {type(data).__name__}", table=table,
        value=data, label=f"[{table}]"))


# ============================================================================================== values
def parse_speeds(value: Any, where: str = "speeds") -> tuple[float, ...]:
    """Speeds from a list, a number, ``"a,b,c"`` or ``"start:stop:count"`` (inclusive, evenly spaced).

    Raises
    ------
    ValueError
        A text that is not numbers, a count below 1 (the message names ``where``).
    """
    try:
        if isinstance(value, str):
            text = value.strip()
            if ":" in text:
                parts = text.split(":")
                if len(parts) != 3:
                    raise ValueError("expected 'start:stop:count'")
                a, b = float(parts[0]), float(parts[1])
                n = int(parts[2])
                if n < 1:
                    raise ValueError("the count of 'start:stop:count' must be >= 1")
                return tuple(float(x) for x in np.linspace(a, b, n))
            parts = [x.strip() for x in text.split(",")]
            if any(not x for x in parts[:-1]) or (len(parts) > 1 and not parts[-1]):
                raise ValueError("expected numbers (an empty entry between commas)")
            return tuple(float(x) for x in parts if x)
        if isinstance(value, bool):
            raise ValueError("expected numbers")
        if isinstance(value, numbers.Real):
            return (float(value),)
        out = []
        for x in value:
            if not is_real(x):
                raise ValueError("expected numbers")
            out.append(float(x))
        return tuple(out)
    except (TypeError, ValueError) as exc:
        reason = str(exc) if "expected" in str(exc) or "count" in str(exc) else "expected numbers"
        raise ValueError(f"{where} = {value!r}: {reason} (a list, 'a,b,c' or 'start:stop:count')") from None


@dataclass(frozen=True)
class _Meta:
    """What a field of a table allows: unit, description, choices, range."""

    unit: str = ""
    doc: str = ""
    choices: tuple[str, ...] | None = None
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    default_text: str | None = None


def opt(default: Any, *, unit: str = "", doc: str = "", choices: tuple[str, ...] | None = None,
        lo: float | None = None, hi: float | None = None, lo_open: bool = False, hi_open: bool = False,
        default_text: str | None = None) -> Any:
    """A table field with its documentation and allowed values (see :class:`_Meta`)."""
    meta = _Meta(unit, doc, choices, lo, hi, lo_open, hi_open, default_text)
    return field(default=default, metadata={"spec": meta})


def _range_text(m: _Meta) -> str:
    left = "(" if m.lo_open or m.lo is None else "["
    right = ")" if m.hi_open or m.hi is None else "]"
    lo = "-inf" if m.lo is None else f"{m.lo:g}"
    hi = "inf" if m.hi is None else f"{m.hi:g}"
    return f"{left}{lo}, {hi}{right}" + (f" {m.unit}" if m.unit and m.unit != "-" else "")


def _check_range(table: str, key: str, value: float, m: _Meta) -> None:
    bad = False
    if m.lo is not None:
        bad |= value <= m.lo if m.lo_open else value < m.lo
    if m.hi is not None:
        bad |= value >= m.hi if m.hi_open else value > m.hi
    if bad:
        raise SpecError(f"is outside the allowed range {_range_text(m)}", table=table, key=key, value=value)


def _coerce(table: str, key: str, value: Any, tp: Any, m: _Meta) -> Any:
    """Check ``value`` against the annotation ``tp`` and the field's range; return the stored value."""
    args = typing.get_args(tp)
    optional = type(None) in args
    if optional:
        if value is None:
            return None
        rest = [a for a in args if a is not type(None)]
        tp = rest[0]
    origin = typing.get_origin(tp)
    if tp is bool:
        if not isinstance(value, (bool, np.bool_)):
            raise SpecError("must be true or false", table=table, key=key, value=value)
        return bool(value)
    if tp is int:
        if not is_integer(value):
            raise SpecError("must be a whole number" + (f" in {_range_text(m)}" if m.lo is not None else ""),
                            table=table, key=key, value=value)
        v = int(value)
        _check_range(table, key, v, m)
        return v
    if tp is float:
        if not is_real(value):
            raise SpecError("must be a number" + (f" [{m.unit}]" if m.unit and m.unit != "-" else ""),
                            table=table, key=key, value=value)
        fv = float(value)
        if not math.isfinite(fv):
            raise SpecError(f"must be finite, in {_range_text(m)}", table=table, key=key, value=value)
        _check_range(table, key, fv, m)
        return fv
    if tp is str or origin is typing.Literal:  # a Literal's values are the field's choices
        if not isinstance(value, str):
            raise SpecError("must be a string" + (f": one of {', '.join(map(repr, m.choices))}" if m.choices
                                                 else ""), table=table, key=key, value=value)
        if m.choices is not None and value not in m.choices:
            raise SpecError(f"is not one of {', '.join(map(repr, m.choices))}{_suggest(value, m.choices)}",
                            table=table, key=key, value=value)
        return value
    if origin is tuple:
        targs = typing.get_args(tp)
        if targs and targs[-1] is Ellipsis:  # tuple[float, ...] or tuple[str, ...]
            if targs[0] is str:
                items = [value] if isinstance(value, str) else value
                if not isinstance(items, (list, tuple)) or not all(isinstance(x, str) for x in items):
                    raise SpecError("must be a list of names", table=table, key=key, value=value)
                return tuple(items)
            try:
                speeds = parse_speeds(value, f"[{table}] {key}")
            except ValueError as exc:
                raise SpecError("is not a list of numbers: " + str(exc).split(": ", 1)[1], table=table, key=key,
                                value=value) from None
            if not speeds:
                raise SpecError("must hold at least one value", table=table, key=key, value=value)
            for s in speeds:
                if not math.isfinite(s):
                    raise SpecError(f"must hold finite numbers in {_range_text(m)}", table=table, key=key,
                                    value=value)
                _check_range(table, key, s, m)
            return speeds
        n = len(targs)  # tuple[float, float, float]
        if not isinstance(value, (list, tuple)) or len(value) != n or any(
                not is_real(x) or not math.isfinite(x) for x in value):
            raise SpecError(f"must be a list of {n} numbers" + (f" [{m.unit}]" if m.unit else ""),
                            table=table, key=key, value=value)
        return tuple(float(x) for x in value)
    return value  # pragma: no cover - every annotation of a table is handled above


class _Table:
    """Base of the tables: fields validated from their annotations and metadata; dict and TOML forms."""

    TABLE: ClassVar[str] = ""
    #: ``key_deg`` spellings: ``{"tilt_deg": "tilt"}``.
    DEG: ClassVar[dict[str, str]] = {}
    #: Every table is a dataclass (the fields :func:`dataclasses.fields` and :func:`dataclasses.replace` see).
    __dataclass_fields__: ClassVar[dict[str, dataclasses.Field[Any]]]

    def __post_init__(self) -> None:
        hints = typing.get_type_hints(type(self))
        for f in dataclasses.fields(self):
            meta = f.metadata.get("spec")
            if meta is None:
                continue
            object.__setattr__(self, f.name, _coerce(self.TABLE, f.name, getattr(self, f.name), hints[f.name], meta))
        self._check()

    def _check(self) -> None:
        """Checks across fields (overridden by the tables that have some)."""

    @classmethod
    def keys(cls) -> list[str]:
        """The keys a study file may use in this table."""
        names = [f.name for f in dataclasses.fields(cls) if "spec" in f.metadata]
        return names + list(cls.DEG)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], **extra: Any) -> Self:
        """Build from a parsed table; unknown keys are errors with a suggestion (``extra``: other fields)."""
        check_keys(cls.TABLE, data, cls.keys())
        kw = dict(data)
        for deg, name in cls.DEG.items():
            if deg in kw:
                if name in kw:
                    raise SpecError(f"give {name} [rad] or {deg} [deg], not both", table=cls.TABLE, key=deg,
                                    has_value=False)
                v = kw.pop(deg)
                if not is_real(v):
                    raise SpecError("must be a number [deg]", table=cls.TABLE, key=deg, value=v)
                kw[name] = math.radians(float(v))
        return cls(**kw, **extra)

    def to_dict(self) -> dict[str, Any]:
        """Plain, TOML-ready dict of the fields that are set (``None`` is left out)."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            if "spec" not in f.metadata:
                continue
            v = getattr(self, f.name)
            if v is None:
                continue
            out[f.name] = list(v) if isinstance(v, tuple) else v
        return out

    def replace(self, **changes: Any) -> Self:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)


# ============================================================================================== robot tables
def robot_changes(table: str, data: Mapping[str, Any]) -> dict[str, Any]:
    """The robot fields of a ``[robot]``-like table, in SI units, each checked against its range.

    ``phi_p_deg`` and ``phi_b_deg`` are converted to radians; the model-form options (``legs``) are strings
    among their choices.

    Raises
    ------
    SpecError
        Unknown field (with a suggestion), a value that is not a number (or not an allowed choice), or out of
        range.
    """
    names = RobotParameters.scalar_field_names()
    deg = {"phi_p_deg": "phi_p", "phi_b_deg": "phi_b"}
    check_keys(table, data, [*names, *MODEL_OPTIONS, *deg])
    out: dict[str, Any] = {}
    for key, value in data.items():
        if key in MODEL_OPTIONS:
            choices = MODEL_OPTIONS[key]
            if not isinstance(value, str) or value not in choices:
                raise SpecError(f"is not one of {', '.join(map(repr, choices))}"
                                + (_suggest(value, choices) if isinstance(value, str) else ""),
                                table=table, key=key, value=value)
            out[key] = value
            continue
        name = deg.get(key, key)
        if name in out:
            raise SpecError(f"give {name} [rad] or {name}_deg [deg], not both", table=table, key=key,
                            has_value=False)
        if not is_real(value):
            unit = "deg" if key in deg else FIELD_RANGES[name][4]
            raise SpecError(f"must be a number [{unit}]", table=table, key=key, value=value)
        v = math.radians(float(value)) if key in deg else float(value)
        try:
            _check_field(name, v)
        except ParameterError as exc:
            reason = str(exc).split(" is ", 1)[-1]
            raise SpecError(f"is {reason}" + (f" ({float(value)!r} deg)" if key in deg else ""), table=table,
                            key=key, value=value) from None
        out[name] = v
    return out


def robot_from(table: str, changes: Mapping[str, Any], base: RobotParameters | None = None) -> RobotParameters:
    """``base`` (default the paper's robot) with the checked ``changes`` of ``[table]``; a combination that
    :class:`RobotParameters` refuses (``legs = "hollow"`` without ``leg_wall``) is a :class:`SpecError` of
    that table."""
    try:
        return RobotParameters(**changes) if base is None else base.replace(**changes)
    except ParameterError as exc:
        text = str(exc)
        key = next((k for k in (*GIVEN_MEMBER_FIELDS, "leg_wall") if f"RobotParameters.{k}" in text), "") or next(
            (k for k in changes if f".{k}" in text), "")
        reason = text.split(": ", 1)[-1] if text.startswith(f"RobotParameters.{key}:") else text.replace(
            "RobotParameters.", "")
        raise SpecError(reason, table=table, key=key, has_value=False) from None


def _robot_dict(robot: RobotParameters, base: RobotParameters | None = None) -> dict[str, Any]:
    """The fields of ``robot`` (those that differ from ``base`` if given), TOML-ready."""
    out: dict[str, Any] = {}
    for name, v in robot.recorded_dict().items():
        if v is None:
            continue
        if isinstance(v, str):
            if base is None or getattr(base, name) != v:
                out[name] = v
            continue
        if base is not None:
            b = getattr(base, name)
            if b is not None and float(b) == float(v):
                continue
        out[name] = float(v)
    return out


@dataclass(frozen=True)
class PlantSpec:
    """``[plant]``: the robot that ``stewart-uq simulate`` simulates, ``[robot]`` with some fields changed.

    Attributes
    ----------
    changes : tuple of (name, value)
        The changed fields [SI units, rad]; empty: no ``[plant]`` table (simulate then shows the nominal robot
        and one sample of the uncertainty).
    """

    TABLE: ClassVar[str] = "plant"
    changes: tuple[tuple[str, Any], ...] = ()

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], table: str = "plant") -> PlantSpec:
        """Build from a parsed ``[plant]`` table (keys: RobotParameters fields, ``phi_p_deg``, ``phi_b_deg``)."""
        return cls(tuple(robot_changes(table, data).items()))

    def apply(self, robot: RobotParameters) -> RobotParameters:
        """``robot`` with the changes."""
        return robot_from("plant", dict(self.changes), robot) if self.changes else robot

    def to_dict(self) -> dict[str, Any]:
        """The changes as a TOML-ready table."""
        return {k: v if isinstance(v, str) else float(v) for k, v in self.changes}


# ============================================================================================== controller
@dataclass(frozen=True)
class ControllerSpec(_Table):
    """``[controller]``: the PID computed-torque controller and its model.

    The gains are given either by their poles (``wr``, ``xi``: the error poles at ``(s + wr)(s^2 + 2 xi wr s
    + wr^2)``, the paper's section 2.3) or directly (``kp``, ``kd``, ``ki``, all three).  ``model`` holds the
    fields in which the controller's model differs from ``[robot]`` (``[controller.model]``, a deliberately
    wrong model); by default the controller's model is ``[robot]``.
    """

    TABLE: ClassVar[str] = "controller"
    wr: float | None = opt(None, unit="rad/s", lo=0.0, lo_open=True, default_text=f"{paper.WR:g}",
                           doc="natural frequency of the error poles (Table 1: 80)")
    xi: float | None = opt(None, unit="-", lo=0.0, lo_open=True, default_text=f"{paper.XI:g}",
                           doc="damping ratio of the error poles (Table 1: 1)")
    kp: float | None = opt(None, unit="1/s^2", lo=0.0, doc="proportional gain (instead of wr, xi)")
    kd: float | None = opt(None, unit="1/s", lo=0.0, doc="derivative gain (instead of wr, xi)")
    ki: float | None = opt(None, unit="1/s^3", lo=0.0, doc="integral gain (instead of wr, xi)")
    feedforward: bool = opt(SimulationOptions.feedforward, doc="add the desired joint acceleration to the outer loop (false: the "
                                      "paper's literal eq. (7))")
    pose: ControllerPose = opt(SimulationOptions.controller_pose, choices=CONTROLLER_POSES,
                               doc="pose at which the model is evaluated: forward kinematics of the measured legs "
                                   "with the model's geometry, or the plant's true pose")
    control_period: float | None = opt(None, unit="s", lo=0.0, lo_open=True,
                                       doc="zero-order-hold period, a whole multiple of dt (none: continuous)")
    compensate_friction: bool = opt(True, doc="the model holds [robot]'s joint friction (false: the model's cu, cp, "
                                              "cs are zero, the plant keeps its friction)")
    model_legs: str | None = opt(None, choices=LEG_MODELS, default_text="[robot] legs",
                                 doc="leg members of the controller's model ('massless': a platform-only model); "
                                     "the same as [controller.model] legs")
    model: tuple[tuple[str, Any], ...] = ()

    def _check(self) -> None:
        model = dict(self.model)
        if self.model_legs is not None and "legs" in model and model["legs"] != self.model_legs:
            raise SpecError(f"contradicts [controller.model] legs = {model['legs']!r}; give one of them",
                            table=self.TABLE, key="model_legs", value=self.model_legs)
        if not self.compensate_friction and any(k in model for k in ("cu", "cp", "cs")):
            raise SpecError("false sets the model's cu, cp, cs to zero; [controller.model] also gives "
                            + ", ".join(k for k in ("cu", "cp", "cs") if k in model) + "; give one of them",
                            table=self.TABLE, key="compensate_friction", has_value=False)
        given = [k for k in ("kp", "kd", "ki") if getattr(self, k) is not None]
        if given and len(given) < 3:
            missing = [k for k in ("kp", "kd", "ki") if k not in given]
            raise SpecError(f"give all three of kp, kd, ki (missing {', '.join(missing)}), or wr and xi",
                            table=self.TABLE, key=given[0], has_value=False)
        if given and (self.wr is not None or self.xi is not None):
            raise SpecError("give the gains either as poles (wr, xi) or as kp, kd, ki, not both",
                            table=self.TABLE, key="wr" if self.wr is not None else "xi", has_value=False)
        try:
            self.gains  # noqa: B018 - validates the Routh-Hurwitz condition
        except ValueError as exc:
            raise SpecError(str(exc).replace("Gains: ", "") + " (unstable closed loop)", table=self.TABLE,
                            key="kp" if given else "wr", has_value=False) from None

    @property
    def gains(self) -> Gains:
        """The PID gains [1/s^2, 1/s, 1/s^3]."""
        if self.kp is not None and self.kd is not None and self.ki is not None:
            return Gains(self.kp, self.kd, self.ki)
        return Gains.from_poles(paper.WR if self.wr is None else self.wr, paper.XI if self.xi is None else self.xi)

    def model_changes(self) -> dict[str, Any]:
        """The fields in which the controller's model differs from ``[robot]``: ``[controller.model]``, then
        ``model_legs`` (``legs``) and ``compensate_friction = false`` (``cu = cp = cs = 0``)."""
        changes = dict(self.model)
        if self.model_legs is not None:
            changes["legs"] = self.model_legs
        if not self.compensate_friction:
            changes.update(cu=0.0, cp=0.0, cs=0.0)
        return changes

    def model_for(self, robot: RobotParameters) -> RobotParameters:
        """The controller's model of ``robot``: ``robot`` with :meth:`model_changes` applied.

        A model with another leg model drops the fields of the robot's one that it does not use (``leg_wall``
        of hollow members, the member fields of ``legs = "given"``); a model made hollow by ``model_legs`` takes
        the wall thickness of ``[controller.model] leg_wall``.
        """
        changes = self.model_changes()
        if not changes:
            return robot
        for name, value in unused_leg_fields(robot, changes.get("legs", robot.legs)).items():
            changes.setdefault(name, value)
        return robot_from("controller.model", changes, robot)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], **extra: Any) -> ControllerSpec:
        """Build from a parsed ``[controller]`` table (with an optional ``[controller.model]`` sub-table)."""
        data = dict(data)
        model = data.pop("model", {})
        changes = robot_changes("controller.model", model)
        return super().from_dict(data, model=tuple(changes.items()))

    def to_dict(self) -> dict[str, Any]:
        """TOML-ready dict, with the gains as given (the poles filled in when neither form was given)."""
        out = super().to_dict()
        if self.kp is None:
            out.setdefault("wr", paper.WR)
            out.setdefault("xi", paper.XI)
        if self.compensate_friction:
            del out["compensate_friction"]  # the default is left out: the checkpoints of older studies stay valid
        if self.model:
            out["model"] = {k: v if isinstance(v, str) else float(v) for k, v in self.model}
        return out


# ============================================================================================== trajectory
_CSV_KEYS = ("file", "speed_measure", "angles", "columns", "bc", "derivative_rtol")
_GEOMETRY_KEYS = ("radius", "tilt", "amplitude", "center", "z0", "tilt_deg", "amplitude_deg")


@dataclass(frozen=True)
class TrajectorySpec(_Table):
    """``[trajectory]``: a reference trajectory family, swept over its speed.

    ``kind = "circle"``: a circle of ``radius`` tilted by ``tilt`` about x, the speed is its peak linear speed
    Vmax [m/s].  ``kind = "rotation"``: a rotation about x-y-z of ``amplitude``, the speed is its peak angular
    speed wmax [rad/s].  Both start and end at rest at ``center`` (default the robot's home pose, ``[0, 0, z0]``
    with ``z0`` that of ``[robot]``).  ``kind = "csv"``: a motion read from ``file`` (columns ``t, x, y, z,
    roll, pitch, yaw``, or ``roll_deg, ...``, renamed with ``columns``); its speed rescales the time axis (see
    ``speed_measure``): at speed ``s`` with ``speed_measure = "scale"`` the motion ``p(t)`` of the file is played
    as ``p(s t)``, ``s`` times faster (1 = as recorded; velocities scale by ``s``, accelerations by ``s^2``);
    with ``"vmax"`` (``"wmax"``) the speed is the peak linear [m/s] (angular [rad/s]) speed of the played
    motion, ``s`` = speed / the file's peak.
    """

    TABLE: ClassVar[str] = "trajectory"
    DEG: ClassVar[dict[str, str]] = {"tilt_deg": "tilt", "amplitude_deg": "amplitude"}
    kind: Literal["circle", "rotation", "csv"] = opt("circle", choices=("circle", "rotation", "csv"),
                                                     doc="trajectory family")
    radius: float = opt(DEFAULT_RADIUS, unit="m", lo=0.0, lo_open=True, doc="circle radius")
    tilt: float = opt(DEFAULT_TILT, unit="rad", lo=-math.pi, hi=math.pi,
                      doc="tilt of the circle's plane about the base x axis (or tilt_deg)")
    amplitude: float = opt(DEFAULT_AMPLITUDE, unit="rad", lo=0.0, hi=math.pi / 2, lo_open=True, hi_open=True,
                           doc="amplitude of the rotation's three XYZ angles (or amplitude_deg)")
    center: tuple[float, float, float] | None = opt(None, unit="m", default_text="[0, 0, z0]",
                                                    doc="start, end (and rotation) point of the platform")
    z0: float | None = opt(None, unit="m", lo=0.0, lo_open=True, default_text="[robot] z0",
                           doc="home height the default center uses")
    settle: float = opt(DEFAULT_SETTLE, unit="s", lo=0.0, doc="rest time simulated after the motion")
    file: str | None = opt(None, doc="CSV file of the motion (kind = 'csv'), relative to the study file")
    speed_measure: Literal["scale", "vmax", "wmax"] = opt(
        "scale", choices=("scale", "vmax", "wmax"),
        doc="what a CSV trajectory's speed means: time scale factor [-], peak linear speed [m/s] or peak angular "
            "speed [rad/s]")
    angles: Literal["rad", "deg"] | None = opt(None, choices=("rad", "deg"), default_text="from the column names",
                                               doc="unit of the CSV angle columns")
    columns: tuple[tuple[str, str], ...] = ()
    bc: Literal["not-a-knot", "rest"] = opt("not-a-knot", choices=("not-a-knot", "rest"),
                                            doc="end conditions of the CSV splines")
    derivative_rtol: float = opt(0.25, unit="-", lo=0.0, lo_open=True,
                                 doc="tolerance of the CSV spline check against finite differences")
    _csv: CsvTrajectory | None = field(default=None, compare=False, repr=False)

    def _check(self) -> None:
        if self.kind == "csv":
            if self.file is None:
                raise SpecError("kind = 'csv' needs file = \"path/to/motion.csv\"", table=self.TABLE, key="file",
                                has_value=False)
            if self._csv is None:
                object.__setattr__(self, "_csv", self._read_csv())
        else:
            for key in ("file", "angles"):
                if getattr(self, key) is not None:
                    raise SpecError(f"applies to kind = 'csv' only (kind = {self.kind!r})", table=self.TABLE,
                                    key=key, has_value=False)
            if self.columns:
                raise SpecError(f"applies to kind = 'csv' only (kind = {self.kind!r})", table=self.TABLE,
                                key="columns", has_value=False)
        self.at_speed(1.0)  # validates the geometry

    def _read_csv(self) -> CsvTrajectory:
        assert self.file is not None
        path = Path(self.file)
        if not path.is_file():
            raise SpecError("does not exist or is not a file", table=self.TABLE, key="file", value=self.file)
        try:
            return CsvTrajectory.from_csv(path, angles=self.angles, settle=self.settle,
                                          columns=dict(self.columns), bc=self.bc,
                                          derivative_rtol=self.derivative_rtol)
        except UnicodeDecodeError:
            raise SpecError("is not a text (CSV) file", table=self.TABLE, key="file", value=self.file) from None
        except ValueError as exc:
            raise SpecError(f"cannot be read: {exc}", table=self.TABLE, key="file", value=self.file) from None

    @property
    def csv(self) -> CsvTrajectory | None:
        """The trajectory read from ``file`` (kind ``"csv"``), at its recorded speed."""
        return self._csv

    def at_speed(self, speed: float, robot: RobotParameters | None = None) -> Trajectory:
        """The trajectory at ``speed`` (see the class notes), centred on ``robot``'s home pose by default.

        Parameters
        ----------
        speed : float
            Vmax [m/s] (circle), wmax [rad/s] (rotation), or the CSV speed of ``speed_measure``.
        robot : RobotParameters, optional
            The (single) robot whose ``z0`` places the default centre; default: ``z0`` of this table, else
            the package default 0.5 m.
        """
        z0 = self.z0 if self.z0 is not None else float(robot.z0) if robot is not None else DEFAULT_Z0
        if self.kind == "circle":
            return Circle(vmax=speed, radius=self.radius, tilt=self.tilt, center=self.center, settle=self.settle,
                          z0=z0)
        if self.kind == "rotation":
            return Rotation(wmax=speed, amplitude=self.amplitude, center=self.center, settle=self.settle, z0=z0)
        base = self._csv
        assert base is not None
        if not (math.isfinite(speed) and speed > 0):
            raise ValueError(f"speed = {speed!r} is outside the allowed range (0, inf) {self.speed_unit}")
        peak = {"scale": 1.0, "vmax": base.peak_speed, "wmax": base.peak_angular_speed}[self.speed_measure]
        if not peak > 0:
            raise ValueError(f"[trajectory] speed_measure = {self.speed_measure!r}: the motion of {self.file} has "
                             "no such speed (it is zero); use speed_measure = 'scale'")
        scale = speed / peak
        if scale == 1.0:
            return base
        with warnings.catch_warnings():  # the checks were reported when the file was read
            warnings.simplefilter("ignore", TrajectoryWarning)
            return CsvTrajectory(base.times / scale, base.positions, base.angles, settle=self.settle,
                                 name=base.name, bc=self.bc,
                                 derivative_rtol=self.derivative_rtol, on_check_failure="ignore")

    @property
    def speed_unit(self) -> str:
        """Unit of the speed: ``"m/s"``, ``"rad/s"`` or ``"-"``."""
        if self.kind == "circle" or (self.kind == "csv" and self.speed_measure == "vmax"):
            return "m/s"
        if self.kind == "rotation" or self.speed_measure == "wmax":
            return "rad/s"
        return "-"

    @property
    def speed_name(self) -> str:
        """``"Vmax [m/s]"``, ``"wmax [rad/s]"`` or ``"time scale [-]"``."""
        unit = self.speed_unit
        return {"m/s": "Vmax [m/s]", "rad/s": "wmax [rad/s]"}.get(unit, "time scale [-]")

    def default_speeds(self) -> tuple[float, ...]:
        """Speeds of a sweep when none are given: the paper's circle speeds (Vmax [m/s]), the rotation speeds
        with the same durations, or the CSV motion as recorded."""
        if self.kind == "circle":
            return paper.CIRCLE_SPEEDS
        if self.kind == "rotation":
            return tuple(matched_rotation_speed(v, radius=DEFAULT_RADIUS, amplitude=self.amplitude)
                         for v in paper.CIRCLE_SPEEDS)
        return (self._recorded_speed(),)

    def default_speed(self) -> float:
        """Speed of a single simulation when none is given (the middle of the paper's sweep, or as recorded)."""
        if self.kind == "circle":
            return paper.SIMULATE_CIRCLE_SPEED
        if self.kind == "rotation":
            return matched_rotation_speed(paper.SIMULATE_CIRCLE_SPEED, radius=DEFAULT_RADIUS,
                                                amplitude=self.amplitude)
        return self._recorded_speed()

    def _recorded_speed(self) -> float:
        base = self._csv
        assert base is not None
        return {"scale": 1.0, "vmax": base.peak_speed, "wmax": base.peak_angular_speed}[self.speed_measure]

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], base_dir: str | Path | None = None,
                  **extra: Any) -> TrajectorySpec:
        """Build from a parsed ``[trajectory]`` table; ``file`` is relative to ``base_dir`` (the study file's)."""
        data = dict(data)
        columns = data.pop("columns", {})
        check_keys(cls.TABLE, data, cls.keys())
        kind = data.get("kind", "circle")
        if kind == "csv":
            for key in _GEOMETRY_KEYS:
                if key in data:
                    raise SpecError("applies to kind = 'circle' or 'rotation' only (kind = 'csv')",
                                    table=cls.TABLE, key=key, has_value=False)
        if not isinstance(columns, Mapping):
            raise SpecError("must be a table {t = \"time\", x = \"px\", ...}", table=cls.TABLE, key="columns",
                            value=columns)
        for k, v in columns.items():
            if not isinstance(v, str):
                raise SpecError("must name a column of the file (a string)", table=f"{cls.TABLE}.columns", key=k,
                                value=v)
        if isinstance(data.get("file"), str) and base_dir is not None:
            p = Path(data["file"]).expanduser()
            data["file"] = str(p if p.is_absolute() else (Path(base_dir) / p).resolve())
        return super().from_dict(data, columns=tuple(columns.items()))

    def to_dict(self) -> dict[str, Any]:
        """TOML-ready dict with the keys of this kind (``file`` as an absolute path)."""
        out = super().to_dict()
        drop = _GEOMETRY_KEYS if self.kind == "csv" else _CSV_KEYS
        for key in drop:
            out.pop(key, None)
        if self.kind == "csv" and self.columns:
            out["columns"] = dict(self.columns)
        return out

    def identity(self) -> dict[str, Any]:
        """What defines the trajectory (for checkpoint hashes): :meth:`to_dict`, a CSV file by its content."""
        out = self.to_dict()
        if self.kind == "csv":
            assert self.file is not None
            out.pop("file")
            out["file_sha256"] = hashlib.sha256(Path(self.file).read_bytes()).hexdigest()
        return out


# ============================================================================================== simulation
@dataclass(frozen=True)
class SimulationSpec(_Table):
    """``[simulation]``: integrator settings of every closed-loop simulation.

    The defaults are those of :class:`~stewart_uq.simulation.SimulationOptions`; :meth:`options` gives the
    options :func:`~stewart_uq.simulation.simulate` takes, with the control law of ``[controller]``.
    """

    TABLE: ClassVar[str] = "simulation"
    dt: float = opt(SimulationOptions.dt, unit="s", lo=0.0, lo_open=True, doc="RK4 step")
    output_dt: float = opt(SimulationOptions.output_dt, unit="s", lo=0.0, lo_open=True,
                           doc="output sampling (the RMSE grid), a whole multiple of dt")
    divergence_threshold: float = opt(SimulationOptions.divergence_threshold, unit="m", lo=0.0, lo_open=True,
                                      doc="joint error beyond which a sample is flagged diverged")

    def _check(self) -> None:
        if steps_per(self.output_dt, self.dt) is None:
            if self.dt == SimulationOptions.dt and self.output_dt != SimulationOptions.output_dt:
                # only the output grid was changed: it is the value to fix
                raise SpecError(f"must be a whole multiple of dt = {self.dt!r} s (the RK4 step; give [simulation] "
                                "dt or --dt too)", table=self.TABLE, key="output_dt", value=self.output_dt)
            raise SpecError(f"must divide output_dt = {self.output_dt!r} s (the output grid, a whole multiple of "
                            "dt; give [simulation] output_dt or --output-dt too)", table=self.TABLE, key="dt",
                            value=self.dt)

    def options(self, controller: ControllerSpec | None = None) -> SimulationOptions:
        """The :class:`~stewart_uq.simulation.SimulationOptions` of these settings and of the control law of
        ``controller`` (feed-forward, pose, zero-order hold; default ``ControllerSpec()``)."""
        c = ControllerSpec() if controller is None else controller
        return SimulationOptions(dt=self.dt, output_dt=self.output_dt, divergence_threshold=self.divergence_threshold,
                                 feedforward=c.feedforward, controller_pose=c.pose,
                                 control_period=c.control_period)


# ============================================================================================== outputs
@dataclass(frozen=True)
class OutputsSpec(_Table):
    """``[outputs]``: the scalar outputs a study reports (every run computes all of them)."""

    TABLE: ClassVar[str] = "outputs"
    names: tuple[str, ...] = opt(tuple(OUTPUTS), default_text="all",
                                 doc="outputs to report: " + ", ".join(f"{k} [{o.unit}]" for k, o in OUTPUTS.items()))

    def _check(self) -> None:
        for name in self.names:
            if name not in OUTPUTS:
                raise SpecError(f"holds {name!r}, which is not an output{_suggest(name, OUTPUTS)}; outputs: "
                                f"{', '.join(OUTPUTS)}", table=self.TABLE, key="names", has_value=False)
        if not self.names:
            raise SpecError("must name at least one output", table=self.TABLE, key="names", value=[])


# ============================================================================================== study tables
def _seed(doc: str = "seed of the design", default: Any = paper.SEED) -> Any:
    return opt(default, lo=0, hi=MAX_SEED, doc=doc)


def _check_until(table: MonteCarloSpec | SensitivitySpec, kind: Literal["montecarlo", "sobol"]) -> None:
    """Parse the stopping rule of a study table; it needs a nested design and a budget above the start."""
    from .growth import EXTENDABLE_SAMPLINGS, _parse, _RuleError

    if table.max_samples is not None and table.max_samples < table.samples:
        raise SpecError(f"is below samples = {table.samples} (the budget must be at least the first size)",
                        table=table.TABLE, key="max_samples", value=table.max_samples)
    if table.until is None:
        return
    try:
        _parse(table.until, kind, tuple(OUTPUTS))
    except _RuleError as exc:
        raise SpecError(str(exc), table=table.TABLE, key="until", value=table.until) from None
    if table.sampling not in EXTENDABLE_SAMPLINGS:
        raise SpecError(f"needs a design that grows: sampling = {table.sampling!r} is a Latin hypercube, whose "
                        f"strata change with the size; use sampling = 'sobol' or 'random'", table=table.TABLE,
                        key="until", value=table.until)


@dataclass(frozen=True)
class SimulateSpec(_Table):
    """``[simulate]``: the single simulation of ``stewart-uq simulate``."""

    TABLE: ClassVar[str] = "simulate"
    speed: float | None = opt(None, lo=0.0, lo_open=True, unit="m/s, rad/s or -",
                              default_text="0.6 m/s (circle), the same duration (rotation), 1 (csv)",
                              doc="peak speed of the trajectory (see [trajectory])")
    seed: int = _seed("seed of the perturbed sample drawn from [uncertainty] (without [plant])")


@dataclass(frozen=True)
class MonteCarloSpec(_Table):
    """``[montecarlo]``: the Monte Carlo speed sweep (the paper's Figs. 4-7)."""

    TABLE: ClassVar[str] = "montecarlo"
    speeds: tuple[float, ...] | None = opt(None, lo=0.0, lo_open=True, unit="m/s, rad/s or -",
                                           default_text="0.2:1.0:5 (circle), same durations (rotation), 1 (csv)",
                                           doc="speeds of the sweep: a list, 'a,b,c' or 'start:stop:count'")
    samples: int = opt(paper.NS, lo=2, doc="samples per speed")
    seed: int = _seed()
    sampling: SamplingMethod = opt("lhs", choices=SAMPLING_METHODS, doc="design of the unit hypercube")
    chunk_size: int | None = opt(None, lo=1, default_text="[run] chunk_size, else 65", doc="samples per chunk")
    series_speed: int = opt(-1, doc="index of the speed whose time series are kept (-1: the fastest)")
    keep_series: bool = opt(False, doc="keep every sample's force and error series (memory grows with samples)")
    paths: int = opt(paper.N_PATHS, lo=0, doc="platform paths kept for the paths figure")
    until: str | None = opt(None, default_text="none (a fixed size)",
                            doc="stopping rule: double samples until e.g. 'mean(rmse)<1%', 'std(rmse)<5%', "
                                "'p(rmse>2e-4)<0.01' holds at every speed (sampling 'random' or 'sobol')")
    max_samples: int | None = opt(None, lo=2, default_text="16 samples",
                                  doc="budget of samples per speed of a study with until")
    confidence: float = opt(0.95, unit="-", lo=0.0, hi=1.0, lo_open=True, hi_open=True,
                            doc="confidence level of the intervals of the stopping rule")

    def _check(self) -> None:
        _check_until(self, "montecarlo")


@dataclass(frozen=True)
class ConvergenceSpec(_Table):
    """``[convergence]``: convergence of the Monte Carlo statistics with the sample count."""

    TABLE: ClassVar[str] = "convergence"
    n_max: int = opt(paper.CONVERGENCE_N_MAX, lo=2, doc="size of the design")
    tol: float = opt(paper.CONVERGENCE_TOL, unit="-", lo=0.0, hi=1.0, lo_open=True, hi_open=True,
                     doc="relative tolerance of the running mean and standard deviation")
    speed: float | None = opt(None, lo=0.0, lo_open=True, unit="m/s, rad/s or -",
                              default_text="the series speed of [montecarlo]", doc="speed of the study")
    seed: int | None = opt(None, lo=0, hi=MAX_SEED, default_text="[montecarlo] seed", doc="seed of the design")
    sampling: SamplingMethod | None = opt(None, choices=SAMPLING_METHODS, default_text="[montecarlo] sampling",
                                          doc="design of the unit hypercube")
    chunk_size: int | None = opt(None, lo=1, default_text="[montecarlo] chunk_size", doc="samples per chunk")


@dataclass(frozen=True)
class SensitivitySpec(_Table):
    """``[sensitivity]``: Sobol indices of one output at one speed (the paper's Figs. 8-9)."""

    TABLE: ClassVar[str] = "sensitivity"
    speed: float | None = opt(None, lo=0.0, lo_open=True, unit="m/s, rad/s or -",
                              default_text="the fastest speed of [montecarlo]", doc="speed of the study")
    samples: int = opt(paper.NS, lo=3, doc="base samples n: n (k + 1) runs ('total') or n (k + 2); at least 3, "
                                           "the smallest design with a bootstrap interval")
    scheme: Literal["total", "first-and-total"] = opt("total", choices=("total", "first-and-total"),
                                                      doc="indices to estimate")
    output: str = opt("rmse", choices=tuple(OUTPUTS), doc="the output analysed")
    sampling: SamplingMethod = opt("lhs", choices=SAMPLING_METHODS, doc="design of the two base matrices")
    seed: int = _seed()
    bootstrap: int = opt(paper.BOOTSTRAP, lo=1, doc="bootstrap resamples of the intervals")
    confidence: float = opt(0.95, unit="-", lo=0.0, hi=1.0, lo_open=True, hi_open=True,
                            doc="confidence level of the intervals")
    chunk_size: int | None = opt(None, lo=1, default_text="[run] chunk_size, else 195", doc="runs per chunk")
    until: str | None = opt(None, default_text="none (a fixed size)",
                            doc="stopping rule: double samples until e.g. 'ci<0.02' (the interval half-width of "
                                "every total index) or 'ci(first)<0.05' holds (sampling 'random' or 'sobol')")
    max_samples: int | None = opt(None, lo=2, default_text="16 samples",
                                  doc="budget of base samples of a study with until")
    series: bool = opt(False, doc="keep the joint-error and leg-force series of every run and compute the "
                                  "indices along the trajectory")
    series_stride: int = opt(10, lo=1, doc="keep every series_stride-th output time of the series (memory: "
                                          "2 x runs x times / stride x 6 floats)")
    individual: bool = opt(True, doc="also the indices of every single input; false (with [sensitivity.groups]): "
                                     "the groups only, n (g + 2) runs for g groups")
    #: ``[sensitivity.groups]``: group name -> parameter names (shorthands expanded), checked against the
    #: uncertain parameters by :class:`Study`.
    groups: tuple[tuple[str, tuple[str, ...]], ...] = ()

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], **extra: Any) -> Self:
        """Build from a parsed table; ``groups`` is the sub-table ``[sensitivity.groups]``."""
        kw = dict(data)
        groups = kw.pop("groups", None)
        if groups is not None:
            extra["groups"] = _groups_from_table(groups)
        return super().from_dict(kw, **extra)

    def _check(self) -> None:
        _check_until(self, "sobol")
        if self.until is not None and self.scheme == "total" and "ci(first" in self.until.replace(" ", ""):
            raise SpecError("bounds first-order indices, which need scheme = 'first-and-total'", table=self.TABLE,
                            key="until", value=self.until)
        if not self.individual and not self.groups:
            raise SpecError("= false needs groups of inputs in [sensitivity.groups] (there would be no index)",
                            table=self.TABLE, key="individual", has_value=False)

    def to_dict(self) -> dict[str, Any]:
        """Plain, TOML-ready dict (``groups`` as a sub-table of name = [parameters])."""
        out = super().to_dict()
        if self.groups:
            out["groups"] = {g: list(members) for g, members in self.groups}
        return out


def _groups_from_table(table: Any) -> tuple[tuple[str, tuple[str, ...]], ...]:
    """``[sensitivity.groups]``: ``name = ["b*_xyz", "dq1", ...]``, shorthands expanded (uncertainty.py)."""
    where = "sensitivity.groups"
    if not isinstance(table, Mapping):
        raise SpecError("must be a table: name = [parameter names or shorthands]", table="sensitivity",
                        key="groups", value=table)
    out = []
    for gname, members in table.items():
        items = [members] if isinstance(members, str) else members
        if not isinstance(items, (list, tuple)) or not items or not all(isinstance(m, str) for m in items):
            raise SpecError("must be a non-empty list of parameter names (shorthands like \"b*_xyz\" allowed)",
                            table=where, key=gname, value=members)
        names: list[str] = []
        for m in items:
            expanded = expand_parameter_names(m)
            if not expanded:
                raise SpecError(f"holds {m!r}, which is neither a parameter name nor a shorthand (b*_xyz, dq*)",
                                table=where, key=gname, has_value=False)
            names += [e for e in expanded if e not in names]
        out.append((str(gname), tuple(names)))
    return tuple(out)


_QUICK = {"circle_speeds": (0.5, 1.0), "samples": 12, "convergence_n_max": 40, "sensitivity_samples": 12,
          "paths": 4, "chunk_size": 48, "bootstrap": 200}
_PAPER_SIZES = {"circle_speeds": paper.CIRCLE_SPEEDS, "samples": paper.NS,
                "convergence_n_max": paper.CONVERGENCE_N_MAX, "sensitivity_samples": paper.NS, "seed": paper.SEED,
                "paths": paper.N_PATHS, "chunk_size": 195, "bootstrap": paper.BOOTSTRAP}


@dataclass(frozen=True)
class ReproduceSpec(_Table):
    """``[reproduce]``: the sizes of ``stewart-uq reproduce`` (the paper's sizes, or small ones with ``quick``).

    A size left out takes the paper's value, or with ``quick = true`` (``--quick``) the small one;
    :meth:`resolved` fills them in.
    """

    TABLE: ClassVar[str] = "reproduce"
    quick: bool = opt(False, doc="the same pipeline at small sizes (seconds): 0.5, 1.0 m/s, 12 samples, ...")
    circle_speeds: tuple[float, ...] | None = opt(None, unit="m/s", lo=0.0, lo_open=True,
                                                  default_text="0.2:1.0:5", doc="circle speeds Vmax")
    rotation_speeds: tuple[float, ...] | None = opt(None, unit="rad/s", lo=0.0, lo_open=True,
                                                    default_text="the circle's durations",
                                                    doc="rotation speeds wmax")
    samples: int | None = opt(None, lo=2, default_text="195", doc="Monte Carlo samples per speed")
    convergence_n_max: int | None = opt(None, lo=2, default_text="1000", doc="size of the convergence design")
    sensitivity_samples: int | None = opt(None, lo=2, default_text="195", doc="base samples of the Sobol designs")
    seed: int | None = opt(None, lo=0, hi=MAX_SEED, default_text="1", doc="seed of every design")
    paths: int | None = opt(None, lo=0, default_text="20", doc="platform paths drawn")
    chunk_size: int | None = opt(None, lo=1, default_text="[run] chunk_size, else 195", doc="runs per chunk")
    bootstrap: int | None = opt(None, lo=1, default_text="1000", doc="bootstrap resamples")

    def resolved(self, run_chunk_size: int | None = None) -> ReproduceSpec:
        """Every size filled in: the given one, else the quick or the paper's (chunk size: ``[run]``'s)."""
        kw: dict[str, Any] = {}
        for name, value in _PAPER_SIZES.items():
            if getattr(self, name) is None:
                if name == "chunk_size" and run_chunk_size is not None:
                    kw[name] = run_chunk_size
                else:
                    kw[name] = _QUICK.get(name, value) if self.quick else value
        return dataclasses.replace(self, **kw)


@dataclass(frozen=True)
class RunSpec(_Table):
    """``[run]``: which studies ``stewart-uq run`` runs and what runs their chunks."""

    TABLE: ClassVar[str] = "run"
    studies: tuple[str, ...] | None = opt(None, default_text="the study tables of the file",
                                          doc="studies of `stewart-uq run`: " + ", ".join(STUDIES))
    executor: str = opt("threads", choices=EXECUTORS, doc="what runs the chunks")
    workers: int | None = opt(None, lo=1, default_text="the CPUs of this process", doc="workers")
    scheduler: str | None = opt(None, doc="address of an existing Dask scheduler (tcp://host:port)")
    chunk_size: int | None = opt(None, lo=1, doc="samples per chunk of every study")

    def _check(self) -> None:
        for s in self.studies or ():
            if s not in STUDIES:
                raise SpecError(f"holds {s!r}, which is not a study{_suggest(s, STUDIES)}; studies: "
                                f"{', '.join(STUDIES)}", table=self.TABLE, key="studies", has_value=False)
        if self.workers is not None and self.executor == "serial":
            raise SpecError("does nothing with executor = 'serial' (one chunk at a time in this process); use "
                            "executor = 'threads', 'processes' or 'dask'", table=self.TABLE, key="workers",
                            value=self.workers)
        if self.scheduler is not None and self.executor != "dask":
            raise SpecError(f"needs executor = 'dask' (executor = {self.executor!r}): a scheduler address runs "
                            "the chunks on that Dask cluster", table=self.TABLE, key="scheduler",
                            value=self.scheduler)


@dataclass(frozen=True)
class TolerancesSpec(_Table):
    """``[tolerances]``: ``stewart-uq tolerances``: compliance with a specification and what-if of the tolerances."""

    TABLE: ClassVar[str] = "tolerances"
    output: str = opt("peak_position_error", choices=tuple(OUTPUTS), doc="the output the specification is on")
    thresholds: tuple[float, ...] = opt((1e-5,), lo=0.0, lo_open=True, unit="output unit",
                                        doc="specifications: P(output > threshold) is estimated for each")
    speed: float | None = opt(None, lo=0.0, lo_open=True, unit="m/s, rad/s or -",
                              default_text="the fastest speed of [montecarlo]",
                              doc="speed of the what-if tolerance table (compliance: every [montecarlo] speed)")
    tighten: float = opt(0.8, lo=0.0, hi=1.0, lo_open=True, hi_open=True, unit="-",
                         doc="factor on a tolerance to tighten it in the tolerance table")
    relax: float = opt(1.2, lo=1.0, hi=1.4142, lo_open=True, hi_open=True, unit="-",
                       doc="factor on a tolerance to relax it (below sqrt 2: reweighting a normal law)")
    min_ess: float = opt(30.0, lo=1.0, unit="-", doc="smallest effective sample size of a what-if estimate")
    confidence: float = opt(0.95, unit="-", lo=0.0, hi=1.0, lo_open=True, hi_open=True,
                            doc="confidence level of the intervals")
    # the choices of compliance (a layer above); mypy checks they are among its choices where they are passed
    interval: Literal["wilson", "clopper-pearson"] = opt("wilson", choices=("wilson", "clopper-pearson"),
                                                         doc="binomial interval of P(exceed)")
    failed: Literal["exceed", "drop"] = opt("exceed", choices=("exceed", "drop"),
                                            doc="failed robots count as exceeding (exceed) or are left out (drop)")


# ============================================================================================== the study
_TABLES: dict[str, type[_Table]] = {
    "controller": ControllerSpec, "trajectory": TrajectorySpec, "simulation": SimulationSpec,
    "outputs": OutputsSpec, "simulate": SimulateSpec, "montecarlo": MonteCarloSpec,
    "convergence": ConvergenceSpec, "sensitivity": SensitivitySpec, "reproduce": ReproduceSpec, "run": RunSpec,
    "tolerances": TolerancesSpec,
}
TOP_KEYS = ("robot", "controller", "plant", "trajectory", "simulation", "uncertainty", "outputs", "simulate",
            "montecarlo", "convergence", "sensitivity", "reproduce", "run", "tolerances")


def _uncertainty_from_table(data: Mapping[str, Any], robot: RobotParameters) -> UncertaintyModel:
    check_keys("uncertainty", data, ["parameters"])
    if "parameters" not in data:
        raise SpecError("needs a [uncertainty.parameters] table (name = { dispersion = ... })",
                        table="uncertainty", has_value=False)
    table = data["parameters"]
    if not isinstance(table, Mapping):
        raise SpecError("must be a table {name = { std = ... }}", table="uncertainty", key="parameters",
                        value=table)
    try:
        # patterns of joint errors (b*_xyz, p135_z, dq*) expand to one entry per name
        table = expand_parameter_table(table, "[uncertainty.parameters]")
    except ValueError as exc:
        raise SpecError(str(exc).split(": ", 1)[-1], table="uncertainty.parameters", has_value=False) from None
    if not table:
        raise SpecError("is empty: name at least one uncertain parameter", table="uncertainty.parameters",
                        has_value=False)
    params = []
    for name, spec in table.items():
        where = f"uncertainty.parameters.{name}"
        if not isinstance(spec, Mapping):
            raise SpecError("must be a table { dispersion = ... }", table="uncertainty.parameters", key=name,
                            value=spec)
        check_keys(where, spec, _PARAM_KEYS)
        try:
            params.append(UncertainParameter(name, **dict(spec)))
        except (TypeError, ValueError) as exc:
            msg = str(exc).replace(f"UncertainParameter({name}).", "").replace(f"UncertainParameter({name}): ", "")
            raise SpecError(msg, table=where, has_value=False, label=f"[{where}]") from None
    try:
        return UncertaintyModel(tuple(params), robot)
    except (TypeError, ValueError) as exc:
        import re

        m = re.match(r"UncertainParameter\((\w+)\): (.*)", str(exc), flags=re.S)
        if m is None:
            raise SpecError(str(exc), table="uncertainty.parameters", has_value=False) from None
        where = f"uncertainty.parameters.{m.group(1)}"
        raise SpecError(m.group(2), table=where, has_value=False, label=f"[{where}]") from None


@dataclass(frozen=True, eq=False)
class Study:
    """A complete study specification (every table of a study file), frozen and validated.

    Parameters
    ----------
    robot : RobotParameters
        The nominal robot (a single robot); default the paper's (Table 1).
    controller : ControllerSpec
        Gains and options of the controller; its model is ``robot`` unless ``controller.model`` says otherwise.
    plant : PlantSpec
        The true robot of ``stewart-uq simulate``.
    trajectory : TrajectorySpec
    simulation : SimulationSpec
    uncertainty : UncertaintyModel or None
        The uncertain parameters; their nominal values come from ``robot`` (the model's base is always
        ``robot``).  Default: the paper's Table 2 around ``robot``.
    outputs, simulate, montecarlo, convergence, sensitivity, reproduce, run
        The tables of the same names.
    tables : frozenset of str
        The tables the study file gave (``stewart-uq run`` runs the study tables among them).
    source : str or None
        The file it was read from.
    """

    robot: RobotParameters = field(default_factory=RobotParameters)
    controller: ControllerSpec = field(default_factory=ControllerSpec)
    plant: PlantSpec = field(default_factory=PlantSpec)
    trajectory: TrajectorySpec = field(default_factory=TrajectorySpec)
    simulation: SimulationSpec = field(default_factory=SimulationSpec)
    uncertainty: UncertaintyModel | None = None
    outputs: OutputsSpec = field(default_factory=OutputsSpec)
    simulate: SimulateSpec = field(default_factory=SimulateSpec)
    montecarlo: MonteCarloSpec = field(default_factory=MonteCarloSpec)
    convergence: ConvergenceSpec = field(default_factory=ConvergenceSpec)
    sensitivity: SensitivitySpec = field(default_factory=SensitivitySpec)
    reproduce: ReproduceSpec = field(default_factory=ReproduceSpec)
    run: RunSpec = field(default_factory=RunSpec)
    tolerances: TolerancesSpec = field(default_factory=TolerancesSpec)
    tables: frozenset[str] = frozenset()
    source: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.robot, RobotParameters) or self.robot.is_batch:
            raise TypeError("Study.robot must be a single RobotParameters")
        um = self.uncertainty
        if um is None:
            um = UncertaintyModel.paper(self.robot)
        elif um.base != self.robot:
            um = um.with_base(self.robot)
        object.__setattr__(self, "uncertainty", um)
        object.__setattr__(self, "tables", frozenset(self.tables))
        if not isinstance(self.simulation, SimulationSpec):
            raise TypeError(f"Study.simulation must be a SimulationSpec (the [simulation] table), got "
                            f"{type(self.simulation).__name__}")
        self.series_speed  # noqa: B018 - validates [montecarlo] series_speed against the speeds
        self.controller_model  # noqa: B018 - validates the controller's model options against [robot]
        self.plant_robot  # noqa: B018 - and [plant]
        cp, dt = self.controller.control_period, self.simulation.dt
        if cp is not None:
            if steps_per(cp, dt) is None:
                raise SpecError(f"must be a whole multiple of [simulation] dt = {dt!r} s", table="controller",
                                key="control_period", value=cp)
        uncertain = um.names
        for gname, members in self.sensitivity.groups:
            missing = [m for m in members if m not in uncertain]
            if missing:
                raise SpecError(f"names {', '.join(missing)}, which {'is' if len(missing) == 1 else 'are'} not "
                                f"among the uncertain parameters of [uncertainty.parameters]"
                                f"{_suggest(missing[0], uncertain)}", table="sensitivity.groups", key=gname,
                                has_value=False)
        if self.sensitivity.output not in self.outputs.names:
            raise SpecError(f"is not among the outputs of [outputs] names ({', '.join(self.outputs.names)})",
                            table="sensitivity", key="output", value=self.sensitivity.output)

    # ------------------------------------------------------------------ derived
    @property
    def uncertain(self) -> UncertaintyModel:
        """The uncertainty model around ``robot`` (never None after construction)."""
        assert self.uncertainty is not None
        return self.uncertainty

    @property
    def simulation_options(self) -> SimulationOptions:
        """The options of every :func:`~stewart_uq.simulation.simulate` call of the study: ``[simulation]`` and
        the control law of ``[controller]``."""
        return self.simulation.options(self.controller)

    @property
    def controller_model(self) -> RobotParameters:
        """The robot the controller's model is built on."""
        return self.controller.model_for(self.robot)

    @property
    def plant_robot(self) -> RobotParameters:
        """The true robot of ``stewart-uq simulate`` (``[robot]`` with ``[plant]``)."""
        return self.plant.apply(self.robot)

    @property
    def speeds(self) -> tuple[float, ...]:
        """The Monte Carlo speeds: ``[montecarlo] speeds``, else the default of the trajectory kind."""
        return self.montecarlo.speeds or self.trajectory.default_speeds()

    @property
    def series_speed(self) -> float:
        """The speed whose time series a Monte Carlo study keeps (``[montecarlo] series_speed``)."""
        sp = self.speeds
        i = self.montecarlo.series_speed
        if not -len(sp) <= i < len(sp):
            raise SpecError(f"is outside the allowed range [{-len(sp)}, {len(sp) - 1}] (an index into the "
                            f"{len(sp)} speeds)", table="montecarlo", key="series_speed", value=i)
        return sp[i]

    @property
    def convergence_speed(self) -> float:
        """The speed of the convergence study: ``[convergence] speed``, else the series speed."""
        return self.convergence.speed if self.convergence.speed is not None else self.series_speed

    @property
    def sensitivity_speed(self) -> float:
        """The speed of the Sobol study: ``[sensitivity] speed``, else the fastest Monte Carlo speed."""
        return self.sensitivity.speed if self.sensitivity.speed is not None else max(self.speeds)

    def studies(self) -> tuple[str, ...]:
        """The studies of ``stewart-uq run``: ``[run] studies``, else the study tables of the file."""
        if self.run.studies is not None:
            return self.run.studies
        return tuple(s for s in STUDIES if s in self.tables)

    def replace(self, **changes: Any) -> Study:
        """A copy with some tables changed."""
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------------ dict / TOML
    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str | None = None, base_dir: str | Path | None = None,
                  origins: Mapping[str, str] | None = None) -> Study:
        """Validate a parsed study file.

        Parameters
        ----------
        data : mapping
            The tables (see the module docstring).
        source : str, optional
            The file name, for messages.
        base_dir : path, optional
            Folder that relative paths (a CSV trajectory) are relative to; default the current folder.
        origins : mapping, optional
            ``{"montecarlo.samples": "--samples"}``: values that came from command-line flags, so that an
            error names the flag.

        Raises
        ------
        SpecError
            The first key or value that is not allowed, named as the user wrote it.
        """
        origins = dict(origins or {})
        try:
            return cls._from_dict(data, source, base_dir)
        except SpecError as exc:
            path = f"{exc.table}.{exc.key}" if exc.key else exc.table
            label = origins.get(path)
            raise exc.relabel(label, None if label else source) from None

    @classmethod
    def _from_dict(cls, data: Mapping[str, Any], source: str | None, base_dir: str | Path | None) -> Study:
        if not isinstance(data, Mapping):
            raise SpecError("a study file must hold tables", table="study file", has_value=False)
        for key in data:
            if key not in TOP_KEYS:
                hint = _suggest(key, TOP_KEYS) or f"; tables: {', '.join(TOP_KEYS)}"
                raise SpecError(f"is not a table of a study file{hint}", table=str(key), has_value=False,
                                label=f"[{key}]")
        for key in TOP_KEYS:
            if key in data and not isinstance(data[key], Mapping):
                raise SpecError(f"must be a table, got {type(data[key]).__name__}", table=key, value=data[key],
                                label=key)
        robot = robot_from("robot", robot_changes("robot", data.get("robot", {})))
        kw: dict[str, Any] = {"robot": robot}
        for name, table_cls in _TABLES.items():
            if name in data:
                kw[name] = (TrajectorySpec.from_dict(data[name], base_dir) if table_cls is TrajectorySpec
                            else table_cls.from_dict(data[name]))
        if "plant" in data:
            kw["plant"] = PlantSpec.from_dict(data["plant"])
        if "uncertainty" in data:
            kw["uncertainty"] = _uncertainty_from_table(data["uncertainty"], robot)
        return cls(**kw, tables=frozenset(data), source=source)

    def to_dict(self) -> dict[str, Any]:
        """Every table, resolved (the defaults that depend on other tables filled in), TOML-ready."""
        um = self.uncertain
        out: dict[str, Any] = {
            "robot": _robot_dict(self.robot),
            "controller": self.controller.to_dict(),
        }
        if self.plant.changes:
            out["plant"] = self.plant.to_dict()
        out["trajectory"] = self.trajectory.to_dict()
        out["simulation"] = self.simulation.to_dict()
        out["uncertainty"] = {"parameters": {p.name: p.to_dict() for p in um.parameters}}
        out["outputs"] = self.outputs.to_dict()
        sim = self.simulate.to_dict()
        sim.setdefault("speed", self.trajectory.default_speed())
        out["simulate"] = sim
        mc = self.montecarlo.to_dict()
        mc["speeds"] = list(self.speeds)
        out["montecarlo"] = mc
        conv = self.convergence.to_dict()
        conv["speed"] = self.convergence_speed
        out["convergence"] = conv
        sens = self.sensitivity.to_dict()
        sens["speed"] = self.sensitivity_speed
        out["sensitivity"] = sens
        out["reproduce"] = self.reproduce.to_dict()
        run = self.run.to_dict()
        run["studies"] = list(self.studies())
        out["run"] = run
        if "tolerances" in self.tables:
            out["tolerances"] = self.tolerances.to_dict()
        return out

    def to_toml(self) -> str:
        """The resolved study as a TOML study file (reads back to the same study)."""
        head = ("# stewart-uq study file, resolved: every table with the values used.\n"
                "# Rerun with: stewart-uq run THIS_FILE --out DIR (or any study command with --config).\n")
        return head + dumps_toml(self.to_dict())

    def write(self, path: str | Path) -> Path:
        """Write :meth:`to_toml` to ``path``."""
        p = Path(path)
        p.write_text(self.to_toml())
        return p


def _merge(data: dict[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    out = {k: (dict(v) if isinstance(v, Mapping) else v) for k, v in data.items()}
    for dotted, value in overrides.items():
        parts = dotted.split(".")
        node = out
        for p in parts[:-1]:
            nxt = node.get(p)
            if not isinstance(nxt, dict):
                nxt = dict(nxt) if isinstance(nxt, Mapping) else {}
                node[p] = nxt
            node = nxt
        node[parts[-1]] = value
    return out


def load_study(path: str | Path | None = None, overrides: Mapping[str, Any] | None = None,
               origins: Mapping[str, str] | None = None) -> Study:
    """Read and validate a TOML study file, with command-line overrides applied first.

    Parameters
    ----------
    path : path, optional
        The study file; ``None``: every default (the paper's study).
    overrides : mapping, optional
        Dotted keys and values that beat the file (``{"montecarlo.samples": 6}``); ``None`` values are
        ignored (a flag not given).
    origins : mapping, optional
        The flag of each override (``{"montecarlo.samples": "--samples"}``), for messages.

    Raises
    ------
    FileNotFoundError
        No such file.
    SpecError
        A file that is not TOML, or a key or value that is not allowed.
    """
    data: dict[str, Any] = {}
    source = None
    base_dir: Path | None = None
    if path is not None:
        p = Path(path)
        source = str(p)
        if p.is_dir():
            raise SpecError("is a folder, not a study file", table="--config", value=str(p), label="--config")
        if not p.exists():
            raise FileNotFoundError(f"study file {p} does not exist")
        try:
            text = p.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            raise SpecError("is not a text (TOML) file", table="--config", value=str(p), label="--config") from None
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise SpecError(f"is not valid TOML: {exc}", table="--config", value=str(p), label="--config") from None
        base_dir = p.resolve().parent
    given = {k: v for k, v in (overrides or {}).items() if v is not None}
    tables = set(data)
    data = _merge(data, given)
    study = Study.from_dict(data, source=source, base_dir=base_dir, origins=origins)
    # tables named only by an override (a flag) do not make a study table "given in the file"
    return study.replace(tables=frozenset(tables | {k.split(".")[0] for k in given
                                                     if k.split(".")[0] not in STUDIES}))


# ============================================================================================== TOML writing
def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        f = float(v)
        if math.isnan(f):
            return "nan"
        if math.isinf(f):
            return "inf" if f > 0 else "-inf"
        return repr(f)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {v!r} to TOML")


def _toml_key(k: str) -> str:
    return k if k.replace("_", "").replace("-", "").isalnum() else _toml_value(k)


def dumps_toml(data: Mapping[str, Any], prefix: str = "") -> str:
    """A small TOML writer for study dicts: tables, sub-tables, and inline tables one level further down."""
    lines: list[str] = []
    subs: list[tuple[str, Mapping[str, Any]]] = []
    for k, v in data.items():
        if isinstance(v, Mapping) and (prefix == "" or any(isinstance(x, Mapping) for x in v.values())
                                       or k in ("model", "columns")):
            subs.append((k, v))
        else:
            lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
    text = "\n".join(lines) + ("\n" if lines else "")
    for k, v in subs:
        name = f"{prefix}.{k}" if prefix else k
        text += f"\n[{name}]\n" + dumps_toml(v, name)
    return text


# ============================================================================================== reference
def _field_rows(cls: Any) -> list[tuple[str, str, str, str]]:
    rows = []
    for f in dataclasses.fields(cls):
        meta = f.metadata.get("spec")
        if meta is None:
            continue
        if meta.default_text is not None:
            default = meta.default_text
        elif isinstance(f.default, tuple):
            default = _toml_value(list(f.default))
        else:
            default = _toml_value(f.default) if f.default is not None else "(none)"
        doc = meta.doc + (f"; one of {', '.join(map(repr, meta.choices))}" if meta.choices and len(meta.choices) < 8
                          else "")
        if meta.lo is not None or meta.hi is not None:
            doc += f"; range {_range_text(meta)}"
        rows.append((f.name, default, meta.unit or "", doc) if f.default is not None else
                    (f.name, default, meta.unit or "", doc + _DERIVED))
    for deg, name in getattr(cls, "DEG", {}).items():
        rows.append((deg, "", "deg", f"{name} in degrees"))
    return rows


_DERIVED = " (derived when not given)"


def _robot_rows() -> list[tuple[str, str, str, str]]:
    docs = {
        "rp": "radius of the platform joint circle", "phi_p": "spacing angle of the platform joints (or phi_p_deg)",
        "rb": "radius of the base joint circle", "phi_b": "spacing angle of the base joints (or phi_b_deg)",
        "s": "share of the home leg length taken by the lower member", "r_leg_u": "radius of the upper member",
        "r_leg_d": "radius of the lower member", "rho_p": "density of the platform", "rho_l": "density of the legs",
        "hp": "thickness of the platform", "cu": "viscous friction of the universal joints",
        "cp": "viscous friction of the prismatic joints", "cs": "viscous friction of the spherical joints",
        "z0": "home height of the platform frame", "g": "gravitational acceleration (along -z)",
        "mp": "platform mass (default: the platform cylinder, rho_p pi rp^2 hp)",
        "leg_wall": "wall thickness of the hollow leg members (legs = 'hollow' only), at most the member radius",
        "len_lower": "length of the lower member (members = 'nominal' only; default: the nominal robot's s l0)",
        "len_upper": "length of the upper member (members = 'nominal' only; default: the nominal robot's (1 - s) l0)",
        "m_lower": "mass of the lower member (legs = 'given' only, then required)",
        "m_upper": "mass of the upper member (legs = 'given' only, then required)",
        "c_lower": "distance of the lower member's centre of mass from its base joint B_i, at most its length "
                   "(legs = 'given' only, then required)",
        "c_upper": "distance of the upper member's centre of mass from its platform joint P_i, at most its length "
                   "(legs = 'given' only, then required)",
        "i_lower": "transverse moment of inertia of the lower member about its centre of mass (legs = 'given' only, "
                   "then required)",
        "i_upper": "transverse moment of inertia of the upper member about its centre of mass (legs = 'given' only, "
                   "then required)",
        "ia_lower": "axial moment of inertia of the lower member, at most 2 i_lower (legs = 'given' only; default 0, "
                    "required with leg_spin = 'universal')",
        "ia_upper": "axial moment of inertia of the upper member, at most 2 i_upper (legs = 'given' only; default 0, "
                    "required with leg_spin = 'universal')",
    }  # fmt: skip
    rows = []
    for name in RobotParameters.scalar_field_names():
        default = paper.ROBOT.get(name)
        text = "cylinder" if name == "mp" else "(none)" if default is None else _toml_value(default)
        rows.append((name, text, FIELD_RANGES[name][4], docs[name]))
    rows.append(("legs", '"solid"', "", "leg members: 'solid' cylinders, 'hollow' tubes (outer radii r_leg_d, "
                 "r_leg_u, wall leg_wall), 'massless' (the platform alone carries inertia) or 'given' (the mass "
                 "properties m_lower .. ia_upper); one value for every sample, never uncertain"))
    rows.append(("leg_spin", '"none"', "", "spin of the legs about their axes: 'none' (w_i . s_i = 0) or "
                 "'universal' (the spin of a universal joint whose first axis is the base x axis; the members' "
                 "axial inertia enters); one value for every sample"))
    rows.append(("members", '"own"', "", "member lengths: 'own' (s l0 and (1 - s) l0 of each robot's own home leg "
                 "length, so a sample with another geometry has other members) or 'nominal' (every sample keeps "
                 "the members of [robot]); one value for every sample"))
    rows += [("phi_p_deg", "110.0", "deg", "phi_p in degrees"), ("phi_b_deg", "32.0", "deg", "phi_b in degrees")]
    return rows


_TABLE_DOCS: list[tuple[str, str, Any]] = [
    ("robot", "The nominal robot; default the paper's (Table 1).", _robot_rows),
    ("controller", "The PID computed-torque controller.", ControllerSpec),
    ("controller.model", "Fields in which the controller's model differs from [robot] (same keys as [robot]); "
                         "default: none, the model is [robot].", None),
    ("plant", "For `stewart-uq simulate`: the true robot, [robot] with these fields changed (same keys as "
              "[robot]); without it simulate shows the nominal robot and one sample of [uncertainty].", None),
    ("trajectory", "The reference trajectory.", TrajectorySpec),
    ("trajectory.columns", "CSV column names of the file, by our name: t, x, y, z, roll, pitch, yaw (or "
                           "roll_deg, ...), e.g. { t = \"time\", x = \"px\" }.", None),
    ("simulation", "Integrator settings.", SimulationSpec),
    ("uncertainty.parameters", "One entry per uncertain field of [robot] (any field), e.g. "
                               "mp = { dispersion = 0.02 }: dispersion [-] (eq. 8, relative) or std [field unit] "
                               "or low/high [field unit]; distribution = normal | uniform | truncnormal | "
                               "lognormal; mean [field unit] (default: [robot]); truncation [-] (truncnormal, "
                               "default 3).  Default: the paper's Table 2.  Per-joint errors [m]: b1_x .. b6_z "
                               "(base joint centres, in {B}), p1_x .. p6_z (platform joint centres, in {P}), "
                               "dq1 .. dq6 (encoder zero offsets), with std or low/high only (a relative "
                               "dispersion is refused around zero).  Shorthand keys name several at once: "
                               "\"b*_xyz\" (every base joint, every axis; \"b*\" is the same), \"p135_z\" "
                               "(legs 1, 3, 5, axis z), \"dq*\" (every encoder), e.g. "
                               "\"b*_xyz\" = { std = 1e-4 }; a plain name (b1_z) overrides a shorthand that "
                               "covers it, two shorthands covering one name are an error.", None),
    ("outputs", "Scalar outputs reported.", OutputsSpec),
    ("simulate", "`stewart-uq simulate`.", SimulateSpec),
    ("montecarlo", "Monte Carlo speed sweep.", MonteCarloSpec),
    ("convergence", "Convergence study.", ConvergenceSpec),
    ("sensitivity", "Sobol sensitivity study.", SensitivitySpec),
    ("sensitivity.groups", "Groups of inputs whose group indices are wanted (closed first order and total, with "
                           "intervals; one more block of n runs per group), name = [parameter names]; the "
                           "shorthands of [uncertainty.parameters] work, e.g. base = [\"b*_xyz\"], "
                           "platform = [\"p*\"], encoders = [\"dq*\"], leg1 = [\"b1\", \"p1\", \"dq1\"].  "
                           "Every member must be an uncertain parameter.", None),
    ("reproduce", "`stewart-uq reproduce`.", ReproduceSpec),
    ("run", "`stewart-uq run` and the executors.", RunSpec),
    ("tolerances", "`stewart-uq tolerances`: a Monte Carlo study ([montecarlo]), group Sobol indices "
                   "([sensitivity], [sensitivity.groups]), the probability of exceeding each threshold with an "
                   "interval at every speed, and the what-if tolerance table (which tolerance or group to tighten, "
                   "which to relax) by reweighting the Monte Carlo samples.", TolerancesSpec),
]


def reference_markdown() -> str:
    """The study-file reference (every table, key, default and unit) as Markdown, from the dataclasses."""
    lines = ["# Study file reference", "",
             "Generated from the dataclasses of `stewart_uq.study` (`python -m stewart_uq.study > "
             "docs/study-file.md`); a test keeps it current.  Units are SI, angles in radians; keys ending in "
             "`_deg` take degrees.  A misspelt key is an error that suggests the right spelling; a command-line "
             "flag beats the file, which beats the default.  `stewart-uq init FILE` writes a commented file with "
             "every table.", ""]
    for name, doc, src in _TABLE_DOCS:
        lines += [f"## [{name}]", "", doc, ""]
        rows = src() if callable(src) and not isinstance(src, type) else _field_rows(src) if src else []
        if rows:
            lines += ["| key | default | unit | meaning |", "|---|---|---|---|"]
            lines += [f"| `{k}` | {d} | {u} | {m.removesuffix(_DERIVED)} |" for k, d, u, m in rows]
            lines.append("")
    return "\n".join(lines)


def _is_toml_value(text: str) -> bool:
    try:
        tomllib.loads(f"x = {text}")
    except tomllib.TOMLDecodeError:
        return False
    return True


def template_toml() -> str:
    """A commented study file with every table, its keys, defaults and units (``stewart-uq init``)."""
    out = ["# stewart-uq study file.  Every key is optional: a missing one takes the default shown.",
           "# Units are SI, angles in radians (keys ending in _deg take degrees).  Unknown keys are errors.",
           "# Run: stewart-uq run THIS_FILE --out DIR  (or montecarlo / sensitivity / simulate --config THIS_FILE)",
           ""]
    for name, doc, src in _TABLE_DOCS:
        out.append(f"[{name}]" if name not in ("controller.model", "plant", "trajectory.columns") else f"# [{name}]")
        out.append(f"# {doc}")
        rows = src() if callable(src) and not isinstance(src, type) else _field_rows(src) if src else []
        for k, d, u, m in rows:
            if k.endswith("_deg") and name != "robot":
                continue
            unit = f" [{u}]" if u and u != "-" else ""
            if name == "robot" and k in ("phi_p", "phi_b"):
                continue
            if name == "robot" and k.endswith("_deg"):
                out.append(f"{k} = {d:<12} # {m}{unit}")
                continue
            derived = m.endswith(_DERIVED)
            m = m.removesuffix(_DERIVED)
            literal = _is_toml_value(d) and not derived
            line = f"{k} = {d}" if literal else f"# {k} = ..."
            out.append(f"{line:<34} # {m}{unit}" + ("" if literal else f" (default: {d})"))
        if name == "uncertainty.parameters":
            for pname, disp in paper.TABLE2:
                out.append(f"{pname} = {{ dispersion = {disp!r} }}")
        out.append("")
    return "\n".join(out)


if __name__ == "__main__":  # pragma: no cover
    print(reference_markdown())
