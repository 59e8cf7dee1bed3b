"""Attachment points, home leg length and cylinder inertia (paper eq. 1, docs/conventions.md).

All functions are vectorised over a batch of robots: a field of
:class:`~stewart_uq.params.RobotParameters` that is an array of shape ``(n,)``
gives outputs with a leading axis of length ``n``; a single robot gives
outputs without it.

References
----------
.. [1] The paper, eq. (1) and section 2.2.
.. [2] ``docs/conventions.md``: member lengths fixed by the home leg length.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NoReturn, TypeAlias

import numpy as np
from numpy.typing import NDArray

from .params import RobotParameters, home_leg_length_of

__all__ = [
    "U_AXIS",
    "InertialProperties",
    "attachment_angles",
    "base_points",
    "home_leg_length",
    "inertial_properties",
    "platform_points",
]



def __getattr__(name: str) -> NoReturn:
    """Say where the kernels' packed robot went (instead of a bare ImportError)."""
    if name == "pack" or name == "PACK_SIZE" or name.startswith("PK_"):
        raise ImportError(f"stewart_uq.geometry.{name} moved to stewart_uq._packing (the kernels' private layout)")
    raise AttributeError(f"module 'stewart_uq.geometry' has no attribute {name!r}")


_I = np.arange(1, 7)
_ODD = (_I % 2) == 1


def attachment_angles(phi: NDArray[np.float64] | float) -> NDArray[np.float64]:
    """Angular positions of the six attachment points (paper eq. 1).

    Parameters
    ----------
    phi : float or array of shape (n,)
        Spacing angle [rad].

    Returns
    -------
    ndarray of shape (..., 6)
        ``psi_i = i pi / 3 - phi / 2`` for i = 1, 3, 5 and
        ``psi_i = psi_{i-1} + phi`` for i = 2, 4, 6 [rad].
    """
    phi = np.asarray(phi, dtype=float)[..., None]
    odd_i = np.where(_ODD, _I, _I - 1)  # the odd index each angle derives from
    return odd_i * (math.pi / 3.0) - phi / 2.0 + np.where(_ODD, 0.0, 1.0) * phi


def _circle_points(radius: NDArray[np.float64] | float, phi: NDArray[np.float64] | float) -> NDArray[np.float64]:
    ang = attachment_angles(phi)
    r = np.asarray(radius, dtype=float)[..., None]
    return np.stack([r * np.cos(ang), r * np.sin(ang), np.zeros_like(ang * r)], axis=-1)


def _with_offsets(points: NDArray[np.float64], offsets: NDArray[np.float64] | None) -> NDArray[np.float64]:
    return points if offsets is None else points + offsets


def base_points(params: RobotParameters) -> NDArray[np.float64]:
    """Base joint centres ``b_i`` in {B} [m], shape ``(..., 6, 3)``.

    The nominal points of eq. (1) on the circle of radius ``rb`` plus
    ``params.base_offsets`` (the per-joint errors, zero by default).
    """
    return _with_offsets(_circle_points(params.rb, params.phi_b), params.base_offsets)


def platform_points(params: RobotParameters) -> NDArray[np.float64]:
    """Platform joint centres ``p_i`` in {P} [m], shape ``(..., 6, 3)``.

    The nominal points of eq. (1) on the circle of radius ``rp`` plus
    ``params.platform_offsets`` (zero by default).
    """
    return _with_offsets(_circle_points(params.rp, params.phi_p), params.platform_offsets)


def home_leg_length(params: RobotParameters) -> NDArray[np.float64] | float:
    """Leg length at the home pose ``p = [0, 0, z0]``, ``R = I`` [m].

    By the symmetry of eq. (1) all six legs have the same home length,
    ``l0^2 = z0^2 + rp^2 + rb^2 - 2 rp rb cos((phi_p - phi_b) / 2)``.
    This is the *nominal* home length: the per-joint errors
    (``base_offsets``, ``platform_offsets``) do not enter it, so the member
    lengths, masses and inertias of a robot with joint errors are those of
    its nominal design (docs/conventions.md).
    """
    l0 = home_leg_length_of(params.rp, params.rb, params.phi_p, params.phi_b, params.z0)
    return float(l0) if np.ndim(l0) == 0 else l0


@dataclass(frozen=True)
class InertialProperties:
    """Masses, centres of mass and inertias of the moving bodies.

    Attributes
    ----------
    mp : float or ndarray
        Platform mass [kg].
    platform_inertia : ndarray (..., 3)
        Principal moments ``(Ixx, Iyy, Izz)`` of the platform about its centre
        of mass, in {P} [kg m^2].
    m_lower, m_upper : float or ndarray
        Masses of the lower (base side) and upper (platform side) members [kg].
    len_lower, len_upper : float or ndarray
        Member lengths ``s l0`` and ``(1 - s) l0`` [m].
    c_lower : float or ndarray
        Distance of the lower member's centre of mass from ``B_i`` [m].
    c_upper : float or ndarray
        Distance of the upper member's centre of mass from ``P_i`` [m].
    i_lower, i_upper : float or ndarray
        Transverse moments of inertia of the members about their own centres
        of mass [kg m^2].
    ia_lower, ia_upper : float or ndarray
        Axial moments of inertia of the members about their axes [kg m^2]; they
        enter the dynamics only with ``leg_spin = "universal"`` (without it the
        legs do not spin about their axes).
    l0 : float or ndarray
        Home leg length [m].
    """

    mp: NDArray[np.float64] | float
    platform_inertia: NDArray[np.float64]
    m_lower: NDArray[np.float64] | float
    m_upper: NDArray[np.float64] | float
    len_lower: NDArray[np.float64] | float
    len_upper: NDArray[np.float64] | float
    c_lower: NDArray[np.float64] | float
    c_upper: NDArray[np.float64] | float
    i_lower: NDArray[np.float64] | float
    i_upper: NDArray[np.float64] | float
    ia_lower: NDArray[np.float64] | float
    ia_upper: NDArray[np.float64] | float
    l0: NDArray[np.float64] | float


#: A quantity of one robot (a float) or of a batch of robots (an array along the batch axis).
_Value: TypeAlias = float | NDArray[np.float64]


def _cylinder(radius: _Value, length: _Value, density: _Value) -> tuple[_Value, _Value, _Value]:
    """Mass [kg], transverse and axial inertia about the centre of mass [kg m^2] of a solid cylinder.

    ``m = rho pi r^2 L``, ``I = m (3 r^2 + L^2) / 12`` across and ``m r^2 / 2`` along the axis.
    """
    r2 = np.square(radius)
    m = density * math.pi * r2 * length
    i_t = m * (3.0 * r2 + np.square(length)) / 12.0
    return m, i_t, m * r2 / 2.0


def _tube(radius: _Value, wall: _Value, length: _Value, density: _Value) -> tuple[_Value, _Value, _Value]:
    """Mass [kg], transverse and axial inertia [kg m^2] of a hollow tube of outer ``radius`` and ``wall`` thickness.

    ``m = rho pi (r^2 - ri^2) L``, ``I = m (3 (r^2 + ri^2) + L^2) / 12`` and ``I_axial = m (r^2 + ri^2) / 2``
    with ``ri = r - wall``.
    """
    r2 = np.square(radius)
    ri2 = np.square(np.asarray(radius) - wall)
    m = density * math.pi * (r2 - ri2) * length
    i_t = m * (3.0 * (r2 + ri2) + np.square(length)) / 12.0
    return m, i_t, m * (r2 + ri2) / 2.0


def _members(params: RobotParameters, len_lower: _Value, len_upper: _Value) -> tuple[_Value, ...]:
    """``m_lower, i_lower, ia_lower, m_upper, i_upper, ia_upper`` of the leg model ``params.legs`` [kg, kg m^2]."""
    if params.legs == "massless":
        z = np.zeros_like(np.asarray(len_lower * params.rho_l * params.r_leg_d, dtype=float))
        zero = float(z) if z.ndim == 0 else z
        return zero, zero, zero, zero, zero, zero
    if params.legs == "hollow":
        assert params.leg_wall is not None  # hollow legs need it (checked on construction)
        return (*_tube(params.r_leg_d, params.leg_wall, len_lower, params.rho_l),
                *_tube(params.r_leg_u, params.leg_wall, len_upper, params.rho_l))
    return (*_cylinder(params.r_leg_d, len_lower, params.rho_l), *_cylinder(params.r_leg_u, len_upper, params.rho_l))


def _given(params: RobotParameters, like: _Value) -> dict[str, _Value]:
    """The member fields of ``legs = "given"`` as floats or arrays shaped like ``like`` (axial inertias 0 if left out)."""
    ones = np.ones_like(np.asarray(like, dtype=float))
    out: dict[str, _Value] = {}
    for name in ("m_lower", "m_upper", "c_lower", "c_upper", "i_lower", "i_upper", "ia_lower", "ia_upper"):
        value = getattr(params, name)
        arr = (0.0 if value is None else np.asarray(value, dtype=float)) * ones
        out[name] = float(arr) if arr.ndim == 0 else arr
    return out


def inertial_properties(params: RobotParameters) -> InertialProperties:
    """Inertial properties of platform and legs from geometry and density (docs/conventions.md).

    The platform is a solid cylinder of radius ``rp`` and thickness ``hp``
    (``Ixx = Iyy = mp (3 rp^2 + hp^2) / 12``, ``Izz = mp rp^2 / 2``), scaled by
    ``mp / (rho_p pi rp^2 hp)`` when ``mp`` is given.  Each leg has a lower
    member of length ``s l0`` and radius ``r_leg_d`` and an upper member of
    length ``(1 - s) l0`` and radius ``r_leg_u``, solid cylinders of density
    ``rho_l`` with the centre of mass at mid-length; ``l0`` is the robot's own
    home leg length.  ``params.legs`` chooses the members: ``"solid"`` (the
    above), ``"hollow"`` (tubes of outer radii ``r_leg_d``, ``r_leg_u`` and wall
    ``leg_wall``: ``m = rho_l pi (r^2 - ri^2) L``, ``I = m (3 (r^2 + ri^2) + L^2) / 12``,
    ``ri = r - leg_wall``), ``"massless"`` (masses and inertias zero) or ``"given"``
    (the fields ``m_lower`` .. ``ia_upper`` as they are).  The axial inertias are
    ``m r^2 / 2`` (solid) and ``m (r^2 + ri^2) / 2`` (tube).  With
    ``params.members = "nominal"`` and given ``len_lower``, ``len_upper`` the members
    have those lengths instead of ``s l0`` and ``(1 - s) l0``.
    """
    m_cyl = params.platform_cylinder_mass()
    mp = m_cyl if params.mp is None else np.asarray(params.mp, dtype=float) * np.ones_like(m_cyl)
    rp2 = np.square(params.rp)
    ixx = mp * (3.0 * rp2 + np.square(params.hp)) / 12.0
    izz = mp * rp2 / 2.0
    platform_inertia = np.stack(np.broadcast_arrays(ixx, ixx, izz), axis=-1)
    l0 = home_leg_length(params)
    if params.len_lower is not None:  # members = "nominal": the lengths of the nominal design
        len_lower = params.len_lower * np.ones_like(l0)
        len_upper = params.len_upper * np.ones_like(l0)
    else:
        len_lower = params.s * l0
        len_upper = (1.0 - params.s) * l0
    if params.legs == "given":
        return InertialProperties(mp=mp, platform_inertia=platform_inertia, len_lower=len_lower,
                                  len_upper=len_upper, l0=l0, **_given(params, l0))
    m_lower, i_lower, ia_lower, m_upper, i_upper, ia_upper = _members(params, len_lower, len_upper)
    return InertialProperties(
        mp=mp,
        platform_inertia=platform_inertia,
        m_lower=m_lower,
        m_upper=m_upper,
        len_lower=len_lower,
        len_upper=len_upper,
        c_lower=0.5 * len_lower,
        c_upper=0.5 * len_upper,
        i_lower=i_lower,
        i_upper=i_upper,
        ia_lower=ia_lower,
        ia_upper=ia_upper,
        l0=l0,
    )


#: The first axis of every universal joint with ``leg_spin = "universal"``: the base x axis, a unit vector in {B}
#: (docs/conventions.md, "Spin of the legs"); a constant of the kernels.
U_AXIS = (1.0, 0.0, 0.0)
