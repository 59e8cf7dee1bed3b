"""Robot and controller parameters: frozen, validated, batchable.

Every field of :class:`RobotParameters` is a float or a 1-D array of shape
``(n,)``; an array field makes the object a *batch* of ``n`` robots (for
instance ``n`` Monte Carlo samples).  All functions of the package broadcast
over that batch.  Units are SI and angles are radians; the constructors
with a ``_deg`` suffix accept degrees at the edge.

The defaults are the paper's robot (Table 1, :mod:`stewart_uq.paper`); every study can use another robot
(the ``[robot]`` table of a study file, :mod:`stewart_uq.study`).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import paper as _paper

__all__ = ["FIELD_RANGES", "GIVEN_MEMBER_FIELDS", "JOINT_ERRORS", "LEG_MODELS", "LEG_SPIN_MODELS", "MEMBER_MODELS",
           "MODEL_OPTIONS", "OFFSET_FIELDS", "Gains", "ParameterError", "RobotParameters", "home_leg_length_of",
           "unused_leg_fields"]


class ParameterError(ValueError):
    """A parameter value outside its allowed range (a :class:`ValueError`)."""


_TWO_THIRDS_PI = 2.0 * math.pi / 3.0

#: Allowed open/closed range of every field: (low, high, low_open, high_open, unit).
FIELD_RANGES: dict[str, tuple[float, float, bool, bool, str]] = {
    "rp": (0.0, math.inf, True, True, "m"),
    "phi_p": (0.0, _TWO_THIRDS_PI, True, True, "rad"),
    "rb": (0.0, math.inf, True, True, "m"),
    "phi_b": (0.0, _TWO_THIRDS_PI, True, True, "rad"),
    "s": (0.0, 1.0, True, True, "-"),
    "r_leg_u": (0.0, math.inf, True, True, "m"),
    "r_leg_d": (0.0, math.inf, True, True, "m"),
    "rho_p": (0.0, math.inf, True, True, "kg/m^3"),
    "rho_l": (0.0, math.inf, True, True, "kg/m^3"),
    "hp": (0.0, math.inf, True, True, "m"),
    "cu": (0.0, math.inf, False, True, "N m s/rad"),
    "cp": (0.0, math.inf, False, True, "N s/m"),
    "cs": (0.0, math.inf, False, True, "N m s/rad"),
    "z0": (0.0, math.inf, True, True, "m"),
    "g": (0.0, math.inf, False, True, "m/s^2"),
    "mp": (0.0, math.inf, True, True, "kg"),
    "leg_wall": (0.0, math.inf, True, True, "m"),
    "len_lower": (0.0, math.inf, True, True, "m"),
    "len_upper": (0.0, math.inf, True, True, "m"),
    "m_lower": (0.0, math.inf, True, True, "kg"),
    "m_upper": (0.0, math.inf, True, True, "kg"),
    "c_lower": (0.0, math.inf, False, True, "m"),
    "c_upper": (0.0, math.inf, False, True, "m"),
    "i_lower": (0.0, math.inf, False, True, "kg m^2"),
    "i_upper": (0.0, math.inf, False, True, "kg m^2"),
    "ia_lower": (0.0, math.inf, False, True, "kg m^2"),
    "ia_upper": (0.0, math.inf, False, True, "kg m^2"),
}

#: The leg-member models (``RobotParameters.legs``): solid cylinders (the default), hollow tubes of wall
#: thickness ``leg_wall``, massless members (the platform alone carries inertia), or members whose mass, centre
#: of mass and inertias the user gives (:data:`GIVEN_MEMBER_FIELDS`).
LEG_MODELS: tuple[str, ...] = ("solid", "hollow", "massless", "given")

#: The fields of ``legs = "given"``: mass [kg], distance of the centre of mass from the member's joint (``B_i``
#: for the lower member, ``P_i`` for the upper one) [m], transverse and axial moments of inertia about the centre
#: of mass [kg m^2], of the lower and the upper member.  The axial ones are optional (0 when left out) unless
#: ``leg_spin = "universal"``, the only model they enter.
GIVEN_MEMBER_FIELDS: tuple[str, ...] = ("m_lower", "m_upper", "c_lower", "c_upper", "i_lower", "i_upper",
                                        "ia_lower", "ia_upper")

#: The fields each leg model uses beyond the geometry (the others are refused with it).
_LEG_FIELDS: dict[str, tuple[str, ...]] = {"hollow": ("leg_wall",), "given": GIVEN_MEMBER_FIELDS}

#: The spin of the legs about their own axes (``RobotParameters.leg_spin``): none (the default, ``w_i . s_i = 0``),
#: or the spin a universal joint imposes whose first axis is fixed in the base (the base x axis), with which the
#: members' axial inertia enters the dynamics (docs/conventions.md, "Spin of the legs").
LEG_SPIN_MODELS: tuple[str, ...] = ("none", "universal")

#: The model-form options: fields that name a modelling choice (a string shared by a whole batch; never
#: batched, never uncertain) -> their allowed values, the default first.
#: Member lengths (``RobotParameters.members``): cut from each robot's own home leg length (the default), or
#: kept at the nominal robot's (``len_lower``, ``len_upper``, stamped on every sample by the uncertainty model).
MEMBER_MODELS: tuple[str, ...] = ("own", "nominal")

MODEL_OPTIONS: dict[str, tuple[str, ...]] = {"legs": LEG_MODELS, "members": MEMBER_MODELS, "leg_spin": LEG_SPIN_MODELS}
_OPTION_DEFAULTS: dict[str, Any] = {"legs": "solid", "leg_wall": None, "members": "own", "len_lower": None,
                                    "len_upper": None, "leg_spin": "none", **dict.fromkeys(GIVEN_MEMBER_FIELDS)}

#: The fields whose default ``None`` means "not given" (each with its own meaning, see the class docstring).
_OPTIONAL_FIELDS: tuple[str, ...] = ("mp", "leg_wall", "len_lower", "len_upper", *GIVEN_MEMBER_FIELDS)


def unused_leg_fields(robot: RobotParameters, legs: str) -> dict[str, None]:
    """``{field: None}`` for the fields of ``robot``'s leg model that the leg model ``legs`` does not use.

    For switching a robot's leg model: ``robot.replace(legs="massless", **unused_leg_fields(robot, "massless"))``
    drops ``leg_wall`` of a hollow robot, or the member fields of ``legs = "given"``.
    """
    keep = _LEG_FIELDS.get(legs, ())
    return {name: None for name in _LEG_FIELDS.get(robot.legs, ()) if name not in keep and
            getattr(robot, name) is not None}


def home_leg_length_of(rp: float | NDArray[np.float64], rb: float | NDArray[np.float64],
                       phi_p: float | NDArray[np.float64], phi_b: float | NDArray[np.float64],
                       z0: float | NDArray[np.float64]) -> float | NDArray[np.float64]:
    """``l0 = sqrt(z0^2 + rp^2 + rb^2 - 2 rp rb cos((phi_p - phi_b) / 2))`` [m] (``geometry.home_leg_length``)."""
    l0: float | NDArray[np.float64] = np.sqrt(np.square(z0) + np.square(rp) + np.square(rb)
                                              - 2.0 * rp * rb * np.cos(0.5 * (phi_p - phi_b)))
    return l0


#: The per-joint error fields: name -> (shape for one robot, unit).  ``None`` means zeros.
OFFSET_FIELDS: dict[str, tuple[tuple[int, ...], str]] = {
    "base_offsets": ((6, 3), "m"),
    "platform_offsets": ((6, 3), "m"),
    "dq": ((6,), "m"),
}


#: Scalar names of the per-joint errors, in order: ``b1_x`` .. ``b6_z`` (base joint centres, {B}),
#: ``p1_x`` .. ``p6_z`` (platform joint centres, {P}) and ``dq1`` .. ``dq6`` (encoder zero offsets), each
#: mapped to its field and index: ``"b2_z" -> ("base_offsets", (1, 2))``.  All in metres, nominal zero.
JOINT_ERRORS: dict[str, tuple[str, tuple[int, ...]]] = {
    **{f"b{i + 1}_{ax}": ("base_offsets", (i, a)) for i in range(6) for a, ax in enumerate("xyz")},
    **{f"p{i + 1}_{ax}": ("platform_offsets", (i, a)) for i in range(6) for a, ax in enumerate("xyz")},
    **{f"dq{i + 1}": ("dq", (i,)) for i in range(6)},
}


def _check_offsets(name: str, value: Any) -> NDArray[np.float64] | None:
    """Convert a per-joint error field to a read-only float array of shape ``S`` or ``(n, *S)``."""
    if value is None:
        return None
    shape, _ = OFFSET_FIELDS[name]
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"RobotParameters.{name} = {value!r} is not an array of numbers") from None
    if arr.shape != shape and not (arr.ndim == len(shape) + 1 and arr.shape[1:] == shape):
        raise ParameterError(
            f"RobotParameters.{name}: expected an array of shape {shape} (one robot) or (n, {', '.join(map(str, shape))})"
            f" (a batch), got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"RobotParameters.{name}: every value must be finite, got {arr[~np.isfinite(arr)][0]!r}")
    arr.setflags(write=False)
    return arr


def _range_text(name: str) -> str:
    lo, hi, lo_open, hi_open, unit = FIELD_RANGES[name]
    left = "(" if lo_open else "["
    right = ")" if hi_open else "]"
    return f"{left}{lo:g}, {hi:g}{right} {unit}"


def _check_field(name: str, value: Any) -> float | NDArray[np.float64]:
    """Convert ``value`` to float or 1-D float array and check its range."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim > 1:
        raise ParameterError(
            f"RobotParameters.{name}: expected a scalar or a 1-D array of samples, "
            f"got an array of shape {arr.shape}"
        )
    lo, hi, lo_open, hi_open, _ = FIELD_RANGES[name]
    bad = ~np.isfinite(arr)
    bad |= (arr <= lo) if lo_open else (arr < lo)
    bad |= (arr >= hi) if hi_open else (arr > hi)
    if np.any(bad):
        idx = np.flatnonzero(np.atleast_1d(bad))
        bad_val = float(np.atleast_1d(arr)[idx[0]])
        where = "" if arr.ndim == 0 else f" (sample {idx[0]} of {arr.size}; {idx.size} invalid)"
        raise ParameterError(
            f"RobotParameters.{name} = {bad_val!r}{where} is outside the allowed range "
            f"{_range_text(name)}"
        )
    if arr.ndim == 0:
        return float(arr)
    arr = arr.copy()
    arr.setflags(write=False)
    return arr


def _show_value(value: Any) -> str:
    if isinstance(value, np.ndarray):
        return f"array(n={value.size})"
    return repr(value)


def _check_option(name: str, value: Any) -> None:
    """A model-form option must be one of its allowed strings, one for the whole batch."""
    allowed = MODEL_OPTIONS[name]
    if isinstance(value, (np.ndarray, list, tuple)):
        raise ParameterError(f"RobotParameters.{name} = {_show_value(value)}: a model option cannot be batched "
                             f"(one value for the whole batch, one of {', '.join(map(repr, allowed))}); run one "
                             f"batch per {name}")
    if value not in allowed:
        raise ParameterError(f"RobotParameters.{name} = {value!r} is not one of {', '.join(map(repr, allowed))}")


@dataclass(frozen=True, eq=False)
class RobotParameters:
    """Parameters of a 6-UPS Stewart-Gough robot (one robot or a batch).

    Parameters
    ----------
    rp : float or array of shape (n,)
        Radius of the platform attachment circle [m].
    phi_p : float or array
        Spacing angle of the platform attachment points [rad], in (0, 2 pi / 3).
    rb : float or array
        Radius of the base attachment circle [m].
    phi_b : float or array
        Spacing angle of the base attachment points [rad], in (0, 2 pi / 3).
    s : float or array
        Fraction of the home leg length taken by the lower member (at the base) [-].
    r_leg_u, r_leg_d : float or array
        Radii of the upper (platform side) and lower (base side) leg members [m].
    rho_p, rho_l : float or array
        Densities of the platform and of the leg members [kg/m^3].
    hp : float or array
        Thickness of the platform cylinder [m].
    cu, cp, cs : float or array
        Viscous friction of the universal [N m s/rad], prismatic [N s/m] and
        spherical [N m s/rad] joints.
    z0 : float or array
        Home height of the platform frame above the base [m].
    g : float or array
        Gravitational acceleration [m/s^2], acting along -z of the base frame.
    mp : float, array or None
        Platform mass [kg].  ``None`` takes the mass of the platform cylinder,
        ``rho_p * pi * rp**2 * hp``; a given value scales the platform inertia
        by ``mp / (rho_p * pi * rp**2 * hp)``.
    legs : {"solid", "hollow", "massless", "given"}
        Model of the leg members (a modelling choice shared by a whole batch, never an array):
        solid cylinders of radius ``r_leg_d`` / ``r_leg_u`` (the default), hollow tubes of those outer
        radii and wall thickness ``leg_wall``, massless members (mass and inertia zero; the joint
        friction stays), or the members' mass properties as given by ``m_lower`` .. ``ia_upper`` (the
        radii and ``rho_l`` then play no part).  See docs/conventions.md.
    leg_wall : float, array or None
        Wall thickness of the hollow members [m], in (0, min(r_leg_u, r_leg_d)]; required with
        ``legs = "hollow"`` and refused with the other leg models.
    members : {"own", "nominal"}
        Member lengths: ``s l0`` and ``(1 - s) l0`` from the robot's own home leg length ``l0`` (the default), or
        ``len_lower``, ``len_upper`` (a robot of a batch keeps the members of the nominal design; the
        uncertainty model sets them to its nominal robot's, docs/conventions.md).  One value per batch.
    len_lower, len_upper : float, array or None
        Lengths of the lower and upper members [m] with ``members = "nominal"``; ``None``: the robot's own
        ``s l0``, ``(1 - s) l0``.  Refused with ``members = "own"``.
    leg_spin : {"none", "universal"}
        Spin of the legs about their axes: none (the default, ``w_i . s_i = 0``) or the spin imposed by a
        universal joint at ``B_i`` whose first axis is the base x axis (fixed in the base) and whose second axis
        is fixed in the lower member, normal to the first axis and to the leg; the members' axial inertia then
        enters the dynamics (docs/conventions.md, "Spin of the legs").  One value per batch.
    m_lower, m_upper : float, array or None
        With ``legs = "given"`` (required there, refused otherwise): masses of the lower (base side) and upper
        (platform side) members [kg], > 0, the same for the six legs.
    c_lower, c_upper : float, array or None
        With ``legs = "given"``: distance of the lower member's centre of mass from ``B_i`` and of the upper
        member's from ``P_i``, along the leg [m], within the member (at most ``len_lower`` / ``len_upper``, by
        default ``s l0`` / ``(1 - s) l0``).
    i_lower, i_upper : float, array or None
        With ``legs = "given"``: transverse moments of inertia of the members about their centres of mass
        [kg m^2], >= 0.
    ia_lower, ia_upper : float, array or None
        With ``legs = "given"``: axial moments of inertia of the members about their axes [kg m^2], in
        ``[0, 2 i_lower]`` (resp. ``2 i_upper``; the triangle inequality of a rotationally symmetric body).
        Optional (``None``: 0) unless ``leg_spin = "universal"``.

    Notes
    -----
    The object is immutable; use :meth:`replace` to derive a modified copy.
    Fields that are arrays must all have the same length ``n``; scalars are
    shared by the whole batch.
    """

    rp: float | NDArray[np.float64] = _paper.ROBOT["rp"]
    phi_p: float | NDArray[np.float64] = _paper.ROBOT["phi_p"]
    rb: float | NDArray[np.float64] = _paper.ROBOT["rb"]
    phi_b: float | NDArray[np.float64] = _paper.ROBOT["phi_b"]
    s: float | NDArray[np.float64] = _paper.ROBOT["s"]
    r_leg_u: float | NDArray[np.float64] = _paper.ROBOT["r_leg_u"]
    r_leg_d: float | NDArray[np.float64] = _paper.ROBOT["r_leg_d"]
    rho_p: float | NDArray[np.float64] = _paper.ROBOT["rho_p"]
    rho_l: float | NDArray[np.float64] = _paper.ROBOT["rho_l"]
    hp: float | NDArray[np.float64] = _paper.ROBOT["hp"]
    cu: float | NDArray[np.float64] = _paper.ROBOT["cu"]
    cp: float | NDArray[np.float64] = _paper.ROBOT["cp"]
    cs: float | NDArray[np.float64] = _paper.ROBOT["cs"]
    z0: float | NDArray[np.float64] = _paper.ROBOT["z0"]
    g: float | NDArray[np.float64] = _paper.ROBOT["g"]
    mp: float | NDArray[np.float64] | None = None
    legs: str = "solid"
    leg_wall: float | NDArray[np.float64] | None = None
    members: str = "own"
    len_lower: float | NDArray[np.float64] | None = None
    len_upper: float | NDArray[np.float64] | None = None
    leg_spin: str = "none"
    m_lower: float | NDArray[np.float64] | None = None
    m_upper: float | NDArray[np.float64] | None = None
    c_lower: float | NDArray[np.float64] | None = None
    c_upper: float | NDArray[np.float64] | None = None
    i_lower: float | NDArray[np.float64] | None = None
    i_upper: float | NDArray[np.float64] | None = None
    ia_lower: float | NDArray[np.float64] | None = None
    ia_upper: float | NDArray[np.float64] | None = None
    base_offsets: NDArray[np.float64] | None = None
    platform_offsets: NDArray[np.float64] | None = None
    dq: NDArray[np.float64] | None = None
    _n: int | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        sizes: dict[str, int] = {}
        for f in dataclasses.fields(self):
            if f.name.startswith("_"):
                continue
            value = getattr(self, f.name)
            if f.name in OFFSET_FIELDS:
                off = _check_offsets(f.name, value)
                object.__setattr__(self, f.name, off)
                if off is not None and off.ndim > len(OFFSET_FIELDS[f.name][0]):
                    sizes[f.name] = off.shape[0]
                continue
            if f.name in MODEL_OPTIONS:
                _check_option(f.name, value)
                continue
            if f.name in _OPTIONAL_FIELDS and value is None:
                continue
            checked = _check_field(f.name, value)
            object.__setattr__(self, f.name, checked)
            if isinstance(checked, np.ndarray):
                sizes[f.name] = checked.shape[0]
        if len(set(sizes.values())) > 1:
            raise ParameterError(
                "RobotParameters: batched fields must all have the same length, got "
                + ", ".join(f"{k}: {v}" for k, v in sizes.items())
            )
        object.__setattr__(self, "_n", next(iter(sizes.values())) if sizes else None)
        self._check_legs()
        if self.members == "own":
            for name in ("len_lower", "len_upper"):
                if getattr(self, name) is not None:
                    raise ParameterError(f"RobotParameters.{name} = {_show_value(getattr(self, name))} is only used "
                                         "with members = 'nominal'; leave it out")
        elif (self.len_lower is None) != (self.len_upper is None):
            raise ParameterError("RobotParameters.len_lower, len_upper: give both member lengths [m] or neither")
        self._check_given()

    def _check_given(self) -> None:
        """The member fields of ``legs = "given"``: all required but the axial inertias (those too with
        ``leg_spin = "universal"``), an admissible inertia, the centre of mass within the member."""
        if self.legs != "given":
            return
        required = [n for n in GIVEN_MEMBER_FIELDS if not n.startswith("ia_") or self.leg_spin == "universal"]
        missing = [n for n in required if getattr(self, n) is None]
        if missing:
            why = " (leg_spin = 'universal' needs the axial inertias)" if all(n.startswith("ia_") for n in missing) \
                else ""
            raise ParameterError(f"RobotParameters.{missing[0]}: legs = 'given' needs {', '.join(missing)}{why}; "
                                 "see the RobotParameters docstring for units and ranges")
        if self.members == "nominal" and self.len_lower is not None:
            lengths = {"lower": self.len_lower, "upper": self.len_upper}
        else:
            l0 = home_leg_length_of(self.rp, self.rb, self.phi_p, self.phi_b, self.z0)
            lengths = {"lower": self.s * l0, "upper": (1.0 - self.s) * l0}
        for member in ("lower", "upper"):
            ia = getattr(self, f"ia_{member}")
            checks = [(f"c_{member}", getattr(self, f"c_{member}"), lengths[member],
                       f"longer than the {member} member, {{limit!r}} m; allowed [0, {{limit!r}}] m")]
            if ia is not None:
                checks.append((f"ia_{member}", ia, 2.0 * np.asarray(getattr(self, f"i_{member}")),
                               f"more than twice the transverse inertia i_{member} (2 i_{member} = {{limit!r}} "
                               "kg m^2), which no rigid body of revolution has; allowed [0, {limit!r}] kg m^2"))
            for name, value_, limit_, text in checks:
                value = np.asarray(value_, dtype=float)
                limit = np.asarray(limit_, dtype=float)
                bad = value > limit
                if np.any(bad):
                    i = int(np.flatnonzero(np.atleast_1d(bad))[0])
                    v = float(np.atleast_1d(value)[i % value.size])
                    lim = float(np.atleast_1d(limit)[i % limit.size])
                    where = "" if not bad.ndim else f" (sample {i})"
                    raise ParameterError(f"RobotParameters.{name} = {v!r}{where} is " + text.format(limit=lim))

    def _check_legs(self) -> None:
        for legs, names in _LEG_FIELDS.items():
            if self.legs == legs:
                continue
            for name in names:
                if getattr(self, name) is not None:
                    raise ParameterError(f"RobotParameters.{name} = {_show_value(getattr(self, name))} is only "
                                         f"used with legs = {legs!r} (legs = {self.legs!r}); leave it out")
        if self.legs != "hollow":
            return
        if self.leg_wall is None:
            raise ParameterError("RobotParameters.leg_wall: legs = 'hollow' needs the wall thickness leg_wall [m], "
                                 "in (0, min(r_leg_u, r_leg_d)]")
        too_thick = np.asarray(self.leg_wall) > np.minimum(self.r_leg_u, self.r_leg_d)
        if np.any(too_thick):
            i = int(np.flatnonzero(np.atleast_1d(too_thick))[0])
            w = float(np.atleast_1d(self.leg_wall)[i % np.size(self.leg_wall)])
            r = float(np.atleast_1d(np.minimum(self.r_leg_u, self.r_leg_d))[
                i % np.size(np.minimum(self.r_leg_u, self.r_leg_d))])
            where = "" if not too_thick.ndim else f" (sample {i})"
            raise ParameterError(f"RobotParameters.leg_wall = {w!r}{where} is thicker than the member radius "
                                 f"min(r_leg_u, r_leg_d) = {r!r} m; allowed (0, {r!r}] m")

    # ------------------------------------------------------------------ constructors
    @classmethod
    def paper(cls) -> RobotParameters:
        """The paper's robot: its Table 1, with the project's home height and gravity.

        Returns
        -------
        RobotParameters
            rp = 0.24 m, phi_p = 110 deg, rb = 0.29 m, phi_b = 32 deg, s = 0.5,
            leg radii 0.03 m, rho_p = 2697 kg/m^3, rho_l = 7874 kg/m^3,
            hp = 0.01 m, cu = 0.1, cp = 0.1, cs = 0.2, z0 = 0.5 m, g = 9.81 m/s^2.
        """
        return cls()

    @classmethod
    def from_degrees(cls, *, phi_p_deg: ArrayLike, phi_b_deg: ArrayLike, **kwargs: Any) -> RobotParameters:
        """Build from spacing angles in degrees [deg]; other fields as in the constructor."""
        return cls(phi_p=np.radians(phi_p_deg), phi_b=np.radians(phi_b_deg), **kwargs)

    def replace(self, **changes: Any) -> RobotParameters:
        """Return a copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    # ------------------------------------------------------------------ batching
    @property
    def batch_size(self) -> int | None:
        """Number of robots in the batch, or ``None`` for a single robot."""
        return self._n

    @property
    def is_batch(self) -> bool:
        """Whether any field is an array of samples."""
        return self._n is not None

    def __len__(self) -> int:
        if self._n is None:
            raise TypeError("a single RobotParameters has no len(); check .is_batch")
        return self._n

    def __getitem__(self, index: int | slice | NDArray[np.integer] | NDArray[np.bool_]) -> RobotParameters:
        """Select samples of a batch: an int gives a single robot, a slice or array a batch."""
        if self._n is None:
            raise TypeError("a single RobotParameters cannot be indexed")
        out: dict[str, Any] = {}
        for name in self.field_names():
            value = getattr(self, name)
            if name in OFFSET_FIELDS and value is not None and value.ndim == len(OFFSET_FIELDS[name][0]):
                out[name] = value  # shared by the batch
            else:
                out[name] = value[index] if isinstance(value, np.ndarray) else value
        return RobotParameters(**out)

    def sample(self, i: int) -> RobotParameters:
        """The i-th robot of a batch as a single robot."""
        return self[int(i)]

    @staticmethod
    def field_names() -> tuple[str, ...]:
        """Names of the public fields, in order (the scalar fields, then the per-joint error fields)."""
        return tuple(f.name for f in dataclasses.fields(RobotParameters) if not f.name.startswith("_"))

    @staticmethod
    def scalar_field_names() -> tuple[str, ...]:
        """Names of the fields that are a number per robot (those of ``FIELD_RANGES``), in order."""
        return tuple(n for n in RobotParameters.field_names() if n not in OFFSET_FIELDS and n not in MODEL_OPTIONS)

    def model_options(self) -> dict[str, str]:
        """The model-form options (:data:`MODEL_OPTIONS`) of this robot: ``{"legs": "solid"}``."""
        return {name: getattr(self, name) for name in MODEL_OPTIONS}

    @property
    def has_joint_errors(self) -> bool:
        """Whether any per-joint error field (``base_offsets``, ``platform_offsets``, ``dq``) is given."""
        return any(getattr(self, n) is not None for n in OFFSET_FIELDS)

    def joint_error(self, name: str) -> float | NDArray[np.float64]:
        """The value of one per-joint error by its scalar name (``"b2_z"``, ``"dq4"``, :data:`JOINT_ERRORS`) [m].

        A float for a single robot (or errors shared by a batch), an array ``(n,)`` for a batch.
        """
        if name not in JOINT_ERRORS:
            raise KeyError(f"{name!r} is not a joint-error name (b1_x .. b6_z, p1_x .. p6_z, dq1 .. dq6)")
        fname, idx = JOINT_ERRORS[name]
        arr = getattr(self, fname)
        if arr is None:
            return 0.0
        nd = len(OFFSET_FIELDS[fname][0])
        return float(arr[idx]) if arr.ndim == nd else np.array(arr[(slice(None), *idx)])

    def as_dict(self) -> dict[str, Any]:
        """The public fields as a plain dict (arrays are kept)."""
        return {name: getattr(self, name) for name in self.field_names()}

    def recorded_dict(self) -> dict[str, Any]:
        """:meth:`as_dict` without the model-form fields that are at their defaults (``legs = "solid"``, no
        ``leg_wall``): what outputs record and checkpoints hash, unchanged for robots that use no model option."""
        def default(k: str, v: Any) -> bool:
            if k not in _OPTION_DEFAULTS:
                return False
            d = _OPTION_DEFAULTS[k]
            return v is None if d is None else isinstance(v, str) and v == d

        return {k: v for k, v in self.as_dict().items() if not default(k, v)}

    def broadcast(self, n: int) -> RobotParameters:
        """A batch of ``n`` robots: scalar fields repeated, batched fields checked."""
        if self._n is not None and self._n != n:
            raise ValueError(f"cannot broadcast a batch of {self._n} robots to {n}")
        out: dict[str, Any] = {}
        for name, value in self.as_dict().items():
            if value is None or name in MODEL_OPTIONS:
                out[name] = value
            elif name in OFFSET_FIELDS:
                out[name] = np.broadcast_to(value, (n, *OFFSET_FIELDS[name][0])).copy()
            else:
                out[name] = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
        return RobotParameters(**out)

    @staticmethod
    def stack(items: list[RobotParameters]) -> RobotParameters:
        """Concatenate single robots or batches into one batch."""
        if not items:
            raise ValueError("stack needs at least one RobotParameters")
        names = RobotParameters.field_names()
        has_mp = [it.mp is not None for it in items]
        if any(has_mp) and not all(has_mp):
            items = [it if it.mp is not None else it.replace(mp=it.platform_cylinder_mass()) for it in items]
        out: dict[str, Any] = {}
        for name in names:
            vals = [getattr(it, name) for it in items]
            if name in MODEL_OPTIONS:
                if len(set(vals)) > 1:
                    raise ParameterError(f"RobotParameters.stack: {name} differs between the robots "
                                         f"({', '.join(sorted(set(map(repr, vals))))}); a batch shares one {name}")
                out[name] = vals[0]
                continue
            if name in _OPTIONAL_FIELDS and name != "mp" and any(v is None for v in vals):
                if not all(v is None for v in vals):
                    raise ParameterError(f"RobotParameters.stack: {name} is given for some robots only")
                out[name] = None
                continue
            if name in OFFSET_FIELDS:
                shape = OFFSET_FIELDS[name][0]
                out[name] = None if all(v is None for v in vals) else np.concatenate(
                    [np.broadcast_to(np.zeros(shape) if v is None else v, (it.batch_size or 1, *shape))
                     for v, it in zip(vals, items, strict=True)])
                continue
            if vals[0] is None:
                out[name] = None
                continue
            out[name] = np.concatenate([np.atleast_1d(np.asarray(v, dtype=float)) *
                                        np.ones(it.batch_size or 1) for v, it in zip(vals, items, strict=True)])
        return RobotParameters(**out)

    def platform_cylinder_mass(self) -> float | NDArray[np.float64]:
        """Mass of the platform cylinder ``rho_p pi rp^2 hp`` [kg]."""
        return self.rho_p * math.pi * np.square(self.rp) * self.hp

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, RobotParameters):
            return NotImplemented
        for name in self.field_names():
            a, b = getattr(self, name), getattr(other, name)
            if name in OFFSET_FIELDS:
                # None means zeros
                za = np.zeros(OFFSET_FIELDS[name][0]) if a is None else a
                zb = np.zeros(OFFSET_FIELDS[name][0]) if b is None else b
                if za.shape != zb.shape or not np.array_equal(za, zb):
                    return False
                continue
            if (a is None) != (b is None):
                return False
            if a is not None and not np.array_equal(np.asarray(a), np.asarray(b)):
                return False
        return True

    # unhashable (equality is by value of arrays); the data model's spelling, which mypy types as a method
    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        def show(v: Any) -> str:
            if isinstance(v, np.ndarray):
                return f"array(n={v.size}, mean={float(np.mean(v)):.6g})"
            return f"{v!r}"

        parts = [f"{name}={show(getattr(self, name))}" for name in self.field_names()
                 if name != "mp" and not (name in _OPTIONAL_FIELDS and getattr(self, name) is None)]
        if self.mp is None:
            mass = self.platform_cylinder_mass()
            parts.append(f"mp={show(mass)} (the platform cylinder)")
        else:
            parts.append(f"mp={show(self.mp)}")
        head = "RobotParameters" + (f"[batch of {self._n}]" if self._n is not None else "")
        return f"{head}({', '.join(parts)})"



@dataclass(frozen=True)
class Gains:
    """Diagonal PID gains of the joint-space computed-torque controller.

    Parameters
    ----------
    kp : float
        Proportional gain [1/s^2].
    kd : float
        Derivative gain [1/s].
    ki : float
        Integral gain [1/s^3].

    Notes
    -----
    With the loop linearised to ``qddot = w_c`` the error obeys
    ``e''' + kd e'' + kp e' + ki e = 0``; it is stable (Routh-Hurwitz) iff all
    gains are positive and ``kd * kp > ki``.
    """

    kp: float
    kd: float
    ki: float

    def __post_init__(self) -> None:
        for name in ("kp", "kd", "ki"):
            value = getattr(self, name)
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"Gains.{name} = {value!r} is not a number") from None
            if not math.isfinite(value) or value < 0.0:
                raise ValueError(f"Gains.{name} = {value!r} is outside the allowed range [0, inf)")
            object.__setattr__(self, name, value)
        if not self.kd * self.kp > self.ki:
            raise ValueError(
                f"Gains: kd * kp = {self.kd * self.kp:g} must exceed ki = {self.ki:g} "
                "for a stable closed loop (Routh-Hurwitz)"
            )

    @classmethod
    def from_poles(cls, wr: float, xi: float) -> Gains:
        """Gains placing the error poles at ``(s + wr)(s^2 + 2 xi wr s + wr^2) = 0``.

        Parameters
        ----------
        wr : float
            Natural frequency [rad/s], > 0.
        xi : float
            Damping ratio [-], > 0.

        Returns
        -------
        Gains
            ``kp = (1 + 2 xi) wr^2``, ``kd = (1 + 2 xi) wr``, ``ki = wr^3`` (paper, sec. 2.3).
        """
        if not (math.isfinite(wr) and wr > 0):
            raise ValueError(f"Gains.from_poles: wr = {wr!r} is outside the allowed range (0, inf) rad/s")
        if not (math.isfinite(xi) and xi > 0):
            raise ValueError(f"Gains.from_poles: xi = {xi!r} is outside the allowed range (0, inf)")
        return cls(kp=(1 + 2 * xi) * wr**2, kd=(1 + 2 * xi) * wr, ki=wr**3)

    @classmethod
    @functools.cache
    def paper(cls) -> Gains:
        """The paper's Table 1: ``wr = 80 rad/s``, ``xi = 1``, i.e. kp = 19200, kd = 240, ki = 512000.

        Built once (a frozen value; ``simulate`` asks for it on every call without gains).
        """
        return cls.from_poles(_paper.WR, _paper.XI)
