"""Desired platform trajectories: circle, rotation and user CSV files.

A trajectory gives, at any time, the desired pose ``(p, R)``, twist
``(v, w)`` and acceleration ``(a, dw)`` of the platform, all analytic (no
finite differences).  The conventions are those of ``docs/conventions.md``: base frame
z up, ``R`` maps platform vectors to base vectors, ``w`` and ``dw`` are in the
base frame with ``dR/dt = [w]x R``, and angles written as fixed-axis XYZ
angles mean ``R = Rz(g) Ry(b) Rx(a)``.  Units are SI, angles radians; the
constructors with a ``_deg`` suffix accept degrees at the edge.

The two trajectories of the paper follow the quintic time law
``theta(t) = 2 pi (10 tau^3 - 15 tau^4 + 6 tau^5)``, ``tau = t / T``, held at
its end value after ``T`` (the platform rests at home), and are simulated
over ``[0, T + settle]``:

* :class:`Circle`: ``p = p0 + Rc [cos theta - 1, sin theta cos beta,
  sin theta sin beta]``, ``R = I``; peak speed ``Vmax = Rc 15 pi / (4 T)``.
* :class:`Rotation`: ``p = p0``, all three XYZ angles equal to
  ``A sin theta``; peak angular speed ``wmax = 2.41577 / T`` for the default
  ``A = 0.11831 rad``.

:class:`CsvTrajectory` interpolates user data with a quintic spline; the file
format (reading, and :func:`~stewart_uq.trajectory_csv.to_csv` for writing any
trajectory) is :mod:`stewart_uq.trajectory_csv`.  The rotation formulas are
:mod:`stewart_uq.rotations`; :mod:`stewart_uq.joint_space` maps a trajectory to
the legs (the reference the controller tracks, the workspace check).

References
----------
.. [1] ``docs/conventions.md``, sections "Frames, units and signs" and "Trajectories" (project
   defaults; the paper does not print its trajectories).
"""

from __future__ import annotations

import abc
import dataclasses
import functools
import math
import os
import re
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Literal, NoReturn, Self

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import make_interp_spline
from scipy.optimize import minimize_scalar

from ._checks import as_times, check_range, readonly_copy
from .params import ParameterError
from .rotations import euler_xyz_from_matrix as euler_xyz_from_matrix
from .rotations import euler_xyz_kinematics
from .trajectory_csv import CSV_COLUMNS as CSV_COLUMNS
from .trajectory_csv import CSV_COLUMNS_DEG as CSV_COLUMNS_DEG
from .trajectory_csv import CsvFormatError, read_csv
from .trajectory_csv import to_csv as to_csv

__all__ = [
    "Circle",
    "CsvTrajectory",
    "Rotation",
    "Trajectory",
    "TrajectorySample",
    "TrajectoryWarning",
    "matched_rotation_speed",
    "quintic_time_law",
    "speed_text",
]

FloatArray = NDArray[np.float64]

#: Names this module held before the leg-space reference and workspace check moved to their own module.
_MOVED = {name: "stewart_uq.joint_space" for name in
          ("JointReference", "WorkspaceError", "WorkspaceSummary", "check_workspace", "joint_reference")}


def __getattr__(name: str) -> NoReturn:
    """Say where a name that moved out of this module lives now (instead of a bare ImportError)."""
    if name in _MOVED:
        raise ImportError(f"stewart_uq.trajectory.{name} moved to {_MOVED[name]}: use `from {_MOVED[name]} import "
                          f"{name}` (or `stewart_uq.{name}`)")
    raise AttributeError(f"module 'stewart_uq.trajectory' has no attribute {name!r}")

#: Default settling time after the motion [s] (docs/conventions.md: simulate [0, T + 0.2 s]).
DEFAULT_SETTLE = 0.2
#: Default home height of the platform frame [m].
DEFAULT_Z0 = 0.5
#: Default circle radius Rc [m].
DEFAULT_RADIUS = 0.05
#: Default circle tilt beta [rad] (45 deg).
DEFAULT_TILT = math.pi / 4.0
#: Default rotation amplitude A [rad] (docs/conventions.md: equal peak leg speeds with the circle).
DEFAULT_AMPLITUDE = 0.11831


class TrajectoryWarning(UserWarning):
    """A usable but suspicious trajectory (e.g. not at rest at its ends)."""


# ---------------------------------------------------------------------------- validation helpers
def _check_center(owner: str, center: Any, z0: float) -> tuple[float, float, float]:
    if center is None:
        return (0.0, 0.0, z0)
    arr = np.asarray(center, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ParameterError(f"{owner}.center = {center!r} must be 3 finite coordinates [m] (or None for home)")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


# ---------------------------------------------------------------------------- time law
def quintic_time_law(t: ArrayLike, T: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Quintic rest-to-rest time law over one turn and its derivatives.

    Parameters
    ----------
    t : array_like
        Times [s], any shape.
    T : float
        Motion time [s], > 0.

    Returns
    -------
    theta, theta_dot, theta_ddot : ndarray
        ``theta = 2 pi (10 tau^3 - 15 tau^4 + 6 tau^5)`` [rad] with
        ``tau = t / T`` clipped to ``[0, 1]``, and its first [rad/s] and second
        [rad/s^2] time derivatives; same shape as ``t``.  Outside ``[0, T]`` the
        angle is held (0 before, ``2 pi`` after) and the derivatives are 0.

    Notes
    -----
    ``theta_dot`` peaks at ``tau = 1/2`` with ``15 pi / (4 T)``; the jerk jumps
    at 0 and ``T``.
    """
    T = check_range("quintic_time_law.T", T, 0.0, math.inf, unit="s", error=ParameterError)
    tau = np.clip(np.asarray(t, dtype=float) / T, 0.0, 1.0)
    two_pi = 2.0 * math.pi
    theta = two_pi * tau**3 * (10.0 + tau * (-15.0 + 6.0 * tau))
    theta_dot = two_pi * 30.0 * tau**2 * (1.0 - tau) ** 2 / T
    theta_ddot = two_pi * 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / T**2
    return theta, theta_dot, theta_ddot


# ---------------------------------------------------------------------------- samples and base class
@dataclass(frozen=True, eq=False)
class TrajectorySample:
    """Desired pose, twist and acceleration at ``n_t`` times (read-only arrays).

    Attributes
    ----------
    t : ndarray, shape (n_t,)
        Times [s].
    p : ndarray, shape (n_t, 3)
        Platform position in the base frame [m].
    R : ndarray, shape (n_t, 3, 3)
        Platform orientation (platform to base).
    v : ndarray, shape (n_t, 3)
        Linear velocity ``dp/dt`` [m/s].
    w : ndarray, shape (n_t, 3)
        Angular velocity in the base frame [rad/s].
    a : ndarray, shape (n_t, 3)
        Linear acceleration [m/s^2].
    dw : ndarray, shape (n_t, 3)
        Angular acceleration in the base frame [rad/s^2].
    """

    t: FloatArray
    p: FloatArray
    R: FloatArray
    v: FloatArray
    w: FloatArray
    a: FloatArray
    dw: FloatArray

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, readonly_copy(getattr(self, f.name)))
        n = self.t.shape[0]
        for f in dataclasses.fields(self):
            shape = getattr(self, f.name).shape
            want = (n,) if f.name == "t" else ((n, 3, 3) if f.name == "R" else (n, 3))
            if shape != want:
                raise ValueError(f"TrajectorySample.{f.name}: expected shape {want}, got {shape}")

    def __len__(self) -> int:
        return int(self.t.shape[0])


class Trajectory(abc.ABC):
    """Base class of desired platform trajectories.

    Subclasses provide the attributes ``duration`` (motion time ``T`` [s]) and
    ``settle`` (rest time after the motion [s]), the properties ``name`` and
    ``peak_speed``, and :meth:`evaluate`.  After ``duration`` the platform
    rests at its final pose.
    """

    duration: float
    settle: float

    @property
    @abc.abstractmethod
    def name(self) -> str:
        """Short name of the trajectory (``"circle"``, ``"rotation"``, ...)."""

    @property
    @abc.abstractmethod
    def peak_speed(self) -> float:
        """Characteristic peak speed: [m/s] for translations, [rad/s] for rotations."""

    @abc.abstractmethod
    def evaluate(self, t: ArrayLike) -> TrajectorySample:
        """Desired pose, twist and acceleration at times ``t`` [s], shape (n_t,)."""

    @property
    def t_end(self) -> float:
        """End of the simulated window ``duration + settle`` [s]."""
        return self.duration + self.settle

    def time_grid(self, dt: float = 1e-3) -> FloatArray:
        """Uniform times ``k dt`` [s] from 0 (included) up to ``t_end``.

        ``t_end`` itself is included when it is a multiple of ``dt`` (to a
        relative 1e-9); otherwise the grid stops at the last multiple below it.
        """
        dt = check_range(f"{type(self).__name__}.time_grid.dt", dt, 0.0, math.inf, unit="s",
                         error=ParameterError)
        n = math.floor(self.t_end / dt * (1.0 + 1e-9) + 1e-9) + 1
        return dt * np.arange(n, dtype=float)


# ---------------------------------------------------------------------------- peak speed or duration
class _QuinticTrajectory(Trajectory):
    """A trajectory on the quintic time law given by its peak speed or by its duration (:class:`Circle`,
    :class:`Rotation`): ``speed = c / T`` with ``c`` the trajectory's peak constant, the peak of
    ``T |velocity|`` over the motion."""

    #: Name and unit of the peak-speed field (``("vmax", "m/s")``).
    SPEED: ClassVar[tuple[str, str]]
    #: Every subclass is a dataclass (the fields :func:`dataclasses.replace` sees).
    __dataclass_fields__: ClassVar[dict[str, dataclasses.Field[Any]]]

    def _speed_and_duration(self, c: float) -> tuple[float, float]:
        """The peak speed and the duration [s] from the one of them that was given (both only if they agree)."""
        own = type(self).__name__
        name, unit = self.SPEED
        speed, duration = getattr(self, name), self.duration
        if speed is None and duration is None:
            raise ParameterError(f"{own}: give exactly one of {name} [{unit}] or duration [s], got neither")
        if duration is None:
            speed = check_range(f"{own}.{name}", speed, 0.0, math.inf, unit=unit, error=ParameterError)
            return speed, c / speed
        duration = check_range(f"{own}.duration", duration, 0.0, math.inf, unit="s", error=ParameterError)
        implied = c / duration
        if speed is not None:
            speed = check_range(f"{own}.{name}", speed, 0.0, math.inf, unit=unit, error=ParameterError)
            if not math.isclose(speed, implied, rel_tol=1e-12):
                raise ParameterError(
                    f"{own}: give exactly one of {name} [{unit}] or duration [s]; got {name} = {speed!r} "
                    f"and duration = {duration!r}, which implies {name} = {implied!r}"
                )
        return implied, duration

    def replace(self, **changes: Any) -> Self:
        """A copy with some fields changed; keeps ``duration`` unless the peak speed (``vmax`` of a circle,
        ``wmax`` of a rotation) is given."""
        name = self.SPEED[0]
        if name in changes and "duration" not in changes:
            changes["duration"] = None
        elif name not in changes:
            changes[name] = None
        return dataclasses.replace(self, **changes)


# ---------------------------------------------------------------------------- circle
_CIRCLE_PEAK = 15.0 * math.pi / 4.0  # max of theta_dot * T


@dataclass(frozen=True)
class Circle(_QuinticTrajectory):
    """Circle of radius ``Rc`` in a plane tilted by ``beta`` about the x axis, ``R = I``.

    ``p(t) = p0 + Rc [cos theta - 1, sin theta cos beta, sin theta sin beta]``
    with the quintic time law, so the platform starts and ends at rest at
    ``p0`` (docs/conventions.md "Trajectories").

    Parameters
    ----------
    vmax : float, optional
        Peak linear speed [m/s], ``Rc 15 pi / (4 T)``.  Give exactly one of
        ``vmax`` and ``duration`` (both are accepted only if they agree).
    duration : float, optional
        Motion time ``T`` [s].
    radius : float
        Circle radius ``Rc`` [m], > 0 (default 0.05).
    tilt : float
        Tilt ``beta`` of the circle plane about the base x axis [rad], in
        ``[-pi, pi]`` (default ``pi/4``); see :meth:`from_degrees`.
    center : array_like of 3 floats, optional
        Start and end point ``p0`` [m]; ``None`` is home ``[0, 0, z0]``.  After
        construction it is always a tuple.
    z0 : float
        Home height [m], > 0, used only when ``center`` is ``None``.
    settle : float
        Rest time after the motion [s], >= 0 (default 0.2).

    Notes
    -----
    After construction both ``vmax`` and ``duration`` hold their values.  Use
    :meth:`replace` (not :func:`dataclasses.replace`) to derive a modified
    copy: it keeps ``duration`` unless ``vmax`` is given.
    """

    SPEED: ClassVar[tuple[str, str]] = ("vmax", "m/s")

    # a field holds its value after construction; the default None means "not given" (derived in __post_init__)
    vmax: float = None  # type: ignore[assignment]
    duration: float = None  # type: ignore[assignment]
    radius: float = DEFAULT_RADIUS
    tilt: float = DEFAULT_TILT
    center: Any = None
    z0: float = DEFAULT_Z0
    settle: float = DEFAULT_SETTLE

    def __post_init__(self) -> None:
        own = "Circle"
        radius = check_range(f"{own}.radius", self.radius, 0.0, math.inf, unit="m", error=ParameterError)
        tilt = check_range(f"{own}.tilt", self.tilt, -math.pi, math.pi, lo_open=False, hi_open=False,
                           unit="rad", error=ParameterError)
        z0 = check_range(f"{own}.z0", self.z0, 0.0, math.inf, unit="m", error=ParameterError)
        settle = check_range(f"{own}.settle", self.settle, 0.0, math.inf, lo_open=False, unit="s",
                             error=ParameterError)
        center = _check_center(own, self.center, z0)
        vmax, duration = self._speed_and_duration(radius * _CIRCLE_PEAK)
        for name, value in (("vmax", vmax), ("duration", duration), ("radius", radius), ("tilt", tilt),
                            ("center", center), ("z0", z0), ("settle", settle)):
            object.__setattr__(self, name, value)

    @classmethod
    def from_degrees(cls, *, tilt_deg: float = 45.0, **kwargs: Any) -> Circle:
        """Build with the tilt in degrees [deg]; other fields as in the constructor."""
        return cls(tilt=math.radians(float(tilt_deg)), **kwargs)

    @property
    def name(self) -> str:
        return "circle"

    @property
    def peak_speed(self) -> float:
        """Peak linear speed ``vmax`` [m/s]."""
        return float(self.vmax)

    @property
    def tilt_deg(self) -> float:
        """Tilt ``beta`` [deg]."""
        return math.degrees(self.tilt)

    def evaluate(self, t: ArrayLike) -> TrajectorySample:
        """Pose, twist and acceleration at times ``t`` [s] (analytic), shape (n_t,)."""
        t = as_times(t)
        th, thd, thdd = quintic_time_law(t, self.duration)
        c, s = np.cos(th)[:, None], np.sin(th)[:, None]
        cb, sb = math.cos(self.tilt), math.sin(self.tilt)
        Rc = self.radius
        e_r = np.hstack([c, s * cb, s * sb])  # radial direction (from the centre of the circle)
        e_t = np.hstack([-s, c * cb, c * sb])  # tangent, d e_r / d theta
        p = np.asarray(self.center) + Rc * (e_r - np.array([1.0, 0.0, 0.0]))
        v = Rc * thd[:, None] * e_t
        a = Rc * (thdd[:, None] * e_t - (thd**2)[:, None] * e_r)
        n = t.shape[0]
        zeros = np.zeros((n, 3))
        return TrajectorySample(t=t, p=p, R=np.broadcast_to(np.eye(3), (n, 3, 3)), v=v, w=zeros, a=a,
                                dw=zeros)


# ---------------------------------------------------------------------------- rotation
def _rotation_speed_profile(tau: FloatArray, amplitude: float) -> FloatArray:
    """``T |w|`` as a function of ``tau = t/T`` for the rotation of amplitude ``A``.

    With all three angles equal to ``phi = A sin theta`` the unit vectors of
    :func:`~stewart_uq.rotations.euler_xyz_kinematics` satisfy ``u_x . u_y = u_y . e_z = 0`` and
    ``u_x . e_z = -sin(phi)``, so ``|w| = |phi'| sqrt(3 - 2 sin phi)``.
    """
    theta = 2.0 * math.pi * tau**3 * (10.0 + tau * (-15.0 + 6.0 * tau))
    theta_dot_T = 60.0 * math.pi * tau**2 * (1.0 - tau) ** 2
    phi = amplitude * np.sin(theta)
    return amplitude * np.abs(np.cos(theta)) * theta_dot_T * np.sqrt(3.0 - 2.0 * np.sin(phi))


@functools.lru_cache(maxsize=64)
def _rotation_peak_constant(amplitude: float) -> float:
    """``wmax * T`` [rad] of the rotation: max over tau of ``T |w|`` (grid + bounded Brent)."""
    tau = np.linspace(0.0, 1.0, 4001)
    f = _rotation_speed_profile(tau, amplitude)
    i = int(np.argmax(f))
    h = tau[1] - tau[0]
    res = minimize_scalar(lambda x: -float(_rotation_speed_profile(np.array(x), amplitude)),
                          bounds=(max(tau[i] - h, 0.0), min(tau[i] + h, 1.0)), method="bounded",
                          options={"xatol": 1e-13})
    return max(float(-res.fun), float(f[i]))


@dataclass(frozen=True)
class Rotation(_QuinticTrajectory):
    """Pure rotation at fixed position: all XYZ angles equal ``A sin theta(t)``.

    ``p = p0``, ``R = Rz(phi) Ry(phi) Rx(phi)`` with ``phi = A sin theta`` and
    the quintic time law (docs/conventions.md "Trajectories").

    Parameters
    ----------
    wmax : float, optional
        Peak norm of the angular velocity [rad/s].  Give exactly one of
        ``wmax`` and ``duration`` (both are accepted only if they agree).
    duration : float, optional
        Motion time ``T`` [s].
    amplitude : float
        Angle amplitude ``A`` [rad], in ``(0, pi/2)`` (default 0.11831, chosen
        in docs/conventions.md so the peak leg speed equals the circle's at the same T).
    center : array_like of 3 floats, optional
        Fixed position ``p0`` [m]; ``None`` is home ``[0, 0, z0]``.
    z0 : float
        Home height [m], > 0, used only when ``center`` is ``None``.
    settle : float
        Rest time after the motion [s], >= 0 (default 0.2).

    Notes
    -----
    ``wmax = c(A) / T`` where ``c(A)`` is the maximum over ``tau`` of
    ``A |cos theta| 60 pi tau^2 (1 - tau)^2 sqrt(3 - 2 sin(A sin theta))``,
    computed numerically (grid and Brent refinement, relative accuracy about
    1e-12); ``c(0.11831) = 2.41577`` to the digits of docs/conventions.md.
    """

    SPEED: ClassVar[tuple[str, str]] = ("wmax", "rad/s")

    # a field holds its value after construction; the default None means "not given" (derived in __post_init__)
    wmax: float = None  # type: ignore[assignment]
    duration: float = None  # type: ignore[assignment]
    amplitude: float = DEFAULT_AMPLITUDE
    center: Any = None
    z0: float = DEFAULT_Z0
    settle: float = DEFAULT_SETTLE

    def __post_init__(self) -> None:
        own = "Rotation"
        amplitude = check_range(f"{own}.amplitude", self.amplitude, 0.0, math.pi / 2.0, unit="rad",
                                error=ParameterError)
        z0 = check_range(f"{own}.z0", self.z0, 0.0, math.inf, unit="m", error=ParameterError)
        settle = check_range(f"{own}.settle", self.settle, 0.0, math.inf, lo_open=False, unit="s",
                             error=ParameterError)
        center = _check_center(own, self.center, z0)
        wmax, duration = self._speed_and_duration(_rotation_peak_constant(amplitude))
        for name, value in (("wmax", wmax), ("duration", duration), ("amplitude", amplitude),
                            ("center", center), ("z0", z0), ("settle", settle)):
            object.__setattr__(self, name, value)

    @classmethod
    def from_degrees(cls, *, amplitude_deg: float, **kwargs: Any) -> Rotation:
        """Build with the amplitude in degrees [deg]; other fields as in the constructor."""
        return cls(amplitude=math.radians(float(amplitude_deg)), **kwargs)

    @property
    def name(self) -> str:
        return "rotation"

    @property
    def peak_speed(self) -> float:
        """Peak angular speed ``wmax`` [rad/s]."""
        return float(self.wmax)

    @property
    def peak_rate_constant(self) -> float:
        """``wmax * T`` [rad], independent of ``T``."""
        return _rotation_peak_constant(self.amplitude)

    def evaluate(self, t: ArrayLike) -> TrajectorySample:
        """Pose, twist and acceleration at times ``t`` [s] (analytic), shape (n_t,)."""
        t = as_times(t)
        th, thd, thdd = quintic_time_law(t, self.duration)
        A = self.amplitude
        phi = A * np.sin(th)
        dphi = A * np.cos(th) * thd
        ddphi = A * (np.cos(th) * thdd - np.sin(th) * thd**2)
        ones = np.ones((1, 3))
        R, w, dw = euler_xyz_kinematics(phi[:, None] * ones, dphi[:, None] * ones, ddphi[:, None] * ones)
        n = t.shape[0]
        zeros = np.zeros((n, 3))
        p = np.broadcast_to(np.asarray(self.center), (n, 3))
        return TrajectorySample(t=t, p=p, R=R, v=zeros, w=w, a=zeros, dw=dw)


# ---------------------------------------------------------------------------- speeds
def speed_text(speed_name: str, value: float) -> str:
    """``"Vmax = 1.2 m/s"`` from a speed name ``"Vmax [m/s]"`` and a value (``"time scale = 2"`` for ``[-]``)."""
    m = re.fullmatch(r"\s*(.*?)\s*\[(.*)\]\s*", str(speed_name))
    name, unit = (m.group(1), m.group(2)) if m else (str(speed_name), "")
    return f"{name} = {value:.4g} {unit if unit != '-' else ''}".rstrip()


def matched_rotation_speed(circle_speed: float, *, radius: float = DEFAULT_RADIUS,
                           amplitude: float = DEFAULT_AMPLITUDE) -> float:
    """wmax [rad/s] of the rotation with the same duration T as the circle at ``circle_speed`` [m/s].

    The paper compares the circle and the rotation at the same joint-space speeds; with the default rotation
    amplitude the peak leg speeds are equal when the durations are (``docs/conventions.md``).

    Parameters
    ----------
    circle_speed : float
        Peak speed Vmax of the circle [m/s].
    radius : float
        Circle radius [m].
    amplitude : float
        Rotation amplitude [rad].

    Returns
    -------
    float
        ``wmax = c(A) / T`` with ``T = 15 pi radius / (4 Vmax)`` [rad/s].
    """
    T = Circle(vmax=circle_speed, radius=radius).duration
    wmax = Rotation(duration=T, amplitude=amplitude).wmax
    assert wmax is not None
    return float(wmax)


# ---------------------------------------------------------------------------- CSV trajectories
def _fd_derivatives(t: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Three-point first and second derivatives of ``y (n, m)`` at the interior points of ``t``."""
    h1 = (t[1:-1] - t[:-2])[:, None]
    h2 = (t[2:] - t[1:-1])[:, None]
    y0, y1, y2 = y[:-2], y[1:-1], y[2:]
    d1 = -h2 / (h1 * (h1 + h2)) * y0 + (h2 - h1) / (h1 * h2) * y1 + h1 / (h2 * (h1 + h2)) * y2
    d2 = 2.0 * (y0 / (h1 * (h1 + h2)) - y1 / (h1 * h2) + y2 / (h2 * (h1 + h2)))
    return d1, d2


class CsvTrajectory(Trajectory):
    """A user trajectory interpolated by quintic splines of position and XYZ angles.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times [s]: at least 6, finite, strictly increasing, starting at 0.
    p : array_like, shape (n, 3)
        Positions [m].
    angles : array_like, shape (n, 3)
        Fixed-axis XYZ angles (roll, pitch, yaw) = ``(a, b, g)`` [rad],
        ``R = Rz(g) Ry(b) Rx(a)``.  They are unwrapped (2 pi jumps removed)
        before interpolation, which does not change ``R``.
    settle : float
        Rest time after the last sample [s], >= 0 (default 0.2).
    name : str
        Name of the trajectory (default ``"csv"``).
    bc : {"not-a-knot", "rest"}
        End conditions of the splines: ``"not-a-knot"`` (default) or
        ``"rest"`` (zero first and second derivatives at both ends).
    derivative_rtol : float
        Tolerance of the spline check (default 0.25), see Notes.
    on_check_failure : {"raise", "warn", "ignore"}
        What to do when the spline check fails (default ``"raise"``).

    Notes
    -----
    The interpolant is :func:`scipy.interpolate.make_interp_spline` with
    ``k = 5`` (C4 splines); velocity and acceleration are its analytic
    derivatives, and ``w``, ``dw`` follow from the angle derivatives with
    :func:`~stewart_uq.rotations.euler_xyz_kinematics`.  Outside ``[0, t[-1]]`` the pose is held at
    the end value and the twist and acceleration are zero, so ``duration`` is
    ``t[-1]``; a :class:`TrajectoryWarning` is issued when the spline is not
    at rest at an end (speed above ``1e-3`` of its peak, plus 1e-9).

    *Spline check.*  An interpolating spline through noisy or kinked data
    rings: its derivatives oscillate between the samples.  The velocity and
    acceleration of the spline are compared with finite differences of the
    data: at interior samples with the three-point formulas (velocity and
    acceleration), at the midpoints of the intervals with the secant slope
    (velocity).  Per group (positions, angles) the check fails when
    ``max |spline - fd| > derivative_rtol * max |fd| + atol`` with
    ``atol = 1e-6`` [m/s or rad/s] for velocity and 1e-3 [m/s^2 or rad/s^2]
    for acceleration.  Smooth data sampled finely passes with a wide margin
    (the finite-difference error is O(h^2)); data too coarse for its
    curvature may fail too: resample it more finely, or relax the check.
    """

    def __init__(
        self,
        t: ArrayLike,
        p: ArrayLike,
        angles: ArrayLike,
        *,
        settle: float = DEFAULT_SETTLE,
        name: str = "csv",
        bc: Literal["not-a-knot", "rest"] = "not-a-knot",
        derivative_rtol: float = 0.25,
        on_check_failure: Literal["raise", "warn", "ignore"] = "raise",
    ) -> None:
        own = "CsvTrajectory"
        t_arr = np.asarray(t, dtype=float)
        p_arr = np.asarray(p, dtype=float)
        ang = np.asarray(angles, dtype=float)
        if t_arr.ndim != 1:
            raise CsvFormatError(f"{own}: t must be 1-D, got shape {t_arr.shape}")
        n = t_arr.shape[0]
        for label, arr in (("p", p_arr), ("angles", ang)):
            if arr.shape != (n, 3):
                raise CsvFormatError(f"{own}: {label} must have shape ({n}, 3), got {arr.shape}")
        if n < 6:
            raise CsvFormatError(f"{own}: a quintic spline needs at least 6 samples, got {n}")
        for label, arr in (("t", t_arr), ("p", p_arr), ("angles", ang)):
            bad = ~np.isfinite(arr)
            if np.any(bad):
                row = int(np.flatnonzero(bad.reshape(n, -1).any(axis=1))[0])
                raise CsvFormatError(f"{own}: {label} has a NaN or infinite value in sample {row}")
        if t_arr[0] != 0.0:
            raise CsvFormatError(
                f"{own}: the first time must be 0 s, got {float(t_arr[0])!r} s; subtract it from the time column "
                "(simulations start at t = 0 with the robot at the first pose)"
            )
        steps = np.diff(t_arr)
        if np.any(steps <= 0.0):
            k = int(np.flatnonzero(steps <= 0.0)[0])
            raise CsvFormatError(
                f"{own}: times must be strictly increasing; sample {k + 1} (t = {float(t_arr[k + 1])!r} s) "
                f"follows t = {float(t_arr[k])!r} s"
            )
        if bc not in ("not-a-knot", "rest"):
            raise ValueError(f"{own}.bc = {bc!r} must be 'not-a-knot' or 'rest'")
        if on_check_failure not in ("raise", "warn", "ignore"):
            raise ValueError(f"{own}.on_check_failure = {on_check_failure!r} must be 'raise', 'warn' or 'ignore'")
        self.settle = check_range(f"{own}.settle", settle, 0.0, math.inf, lo_open=False, unit="s",
                                  error=ParameterError)
        self.derivative_rtol = check_range(f"{own}.derivative_rtol", derivative_rtol, 0.0, math.inf,
                                           unit="-", error=ParameterError)
        self.duration = float(t_arr[-1])
        self.bc = bc
        self._name = str(name)
        ang = np.unwrap(ang, axis=0)
        self._t = readonly_copy(t_arr)
        self._p = readonly_copy(p_arr)
        self._angles = readonly_copy(ang)
        bc_type: Any = None
        if bc == "rest":
            zero = [(1, np.zeros(3)), (2, np.zeros(3))]
            bc_type = (zero, zero)
        self._spline_p = make_interp_spline(t_arr, p_arr, k=5, bc_type=bc_type)
        self._spline_a = make_interp_spline(t_arr, ang, k=5, bc_type=bc_type)
        problems = self._check_spline()
        if problems and on_check_failure != "ignore":
            msg = (f"{own} '{self._name}': the quintic spline disagrees with finite differences of the "
                   f"data ({'; '.join(problems)}); the data are probably noisy, kinked or too coarse. "
                   "Smooth or resample them, or pass derivative_rtol / on_check_failure")
            if on_check_failure == "raise":
                raise CsvFormatError(msg)
            warnings.warn(msg, TrajectoryWarning, stacklevel=2)
        self._peak, self._peak_w = self._dense_peak_speeds()
        self._check_rest_ends()

    # ---------------------------------------------------------------- construction from / checks
    @classmethod
    def from_csv(
        cls,
        path: str | os.PathLike[str],
        *,
        angles: Literal["deg", "rad"] | None = None,
        settle: float = DEFAULT_SETTLE,
        columns: Mapping[str, str] | None = None,
        **kwargs: Any,
    ) -> CsvTrajectory:
        """Read a trajectory from a CSV file with a header row.

        Parameters
        ----------
        path : str or path-like
            CSV file with the header ``t,x,y,z,roll,pitch,yaw`` (any column
            order; ``t`` [s], ``x, y, z`` [m], roll/pitch/yaw the fixed-axis
            XYZ angles ``a, b, g``), or ``t,x,y,z,roll_deg,pitch_deg,yaw_deg``.
            Columns are named exactly; unknown or missing names are errors.
        angles : {"deg", "rad"}, optional
            Unit of ``roll, pitch, yaw``.  Default: radians for the plain
            names, degrees for the ``_deg`` names (``"rad"`` with ``_deg``
            names is an error).
        settle : float
            Rest time after the last sample [s], >= 0 (default 0.2).
        columns : mapping, optional
            The file's names of our columns, ``{"t": "time", "x": "px", ...}`` (those not given keep their
            names), for files exported by other tools.
        **kwargs
            ``bc``, ``derivative_rtol``, ``on_check_failure``, ``name``: as in
            :class:`CsvTrajectory` (``name`` defaults to the file stem).

        Returns
        -------
        CsvTrajectory

        Raises
        ------
        CsvFormatError
            Missing, misspelt, duplicated or unknown columns (with the closest
            valid name), fewer than 6 rows, non-numeric / NaN / infinite values
            (with the line number), a first time other than 0, non-increasing
            times, or a spline that fails the derivative check.
        """
        path = Path(path)
        t, p, ang = read_csv(path, angles=angles, columns=columns)
        kwargs.setdefault("name", path.stem)
        try:
            return cls(t, p, ang, settle=settle, **kwargs)
        except CsvFormatError as exc:
            raise CsvFormatError(f"{path}: {exc}") from None

    def _check_spline(self) -> list[str]:
        t = self._t
        problems = []
        mid = 0.5 * (t[1:] + t[:-1])
        for label, y, spl, unit in (("position", self._p, self._spline_p, "m"),
                                    ("angles", self._angles, self._spline_a, "rad")):
            d1, d2 = _fd_derivatives(t, y)
            secant = np.diff(y, axis=0) / np.diff(t)[:, None]
            v_ref = np.concatenate([d1, secant])
            v_spl = np.concatenate([spl(t[1:-1], 1), spl(mid, 1)])
            a_spl = spl(t[1:-1], 2)
            err_v = float(np.max(np.abs(v_spl - v_ref)))
            err_a = float(np.max(np.abs(a_spl - d2)))
            tol_v = self.derivative_rtol * float(np.max(np.abs(v_ref))) + 1e-6
            tol_a = self.derivative_rtol * float(np.max(np.abs(d2))) + 1e-3
            if err_v > tol_v:
                problems.append(f"{label} velocity off by {err_v:.3g} {unit}/s > {tol_v:.3g}")
            if err_a > tol_a:
                problems.append(f"{label} acceleration off by {err_a:.3g} {unit}/s^2 > {tol_a:.3g}")
        return problems

    def _dense_peak_speeds(self) -> tuple[float, float]:
        t = self._t
        fine = np.linspace(t[:-1], t[1:], 5, endpoint=False, axis=1).ravel()
        fine = np.append(fine, t[-1])
        v = np.linalg.norm(self._spline_p(fine, 1), axis=1)
        w = np.linalg.norm(euler_xyz_kinematics(self._spline_a(fine), self._spline_a(fine, 1))[1], axis=1)
        return float(np.max(v)), float(np.max(w))

    def _check_rest_ends(self) -> None:
        ends = np.array([0.0, self.duration])
        v = np.linalg.norm(self._spline_p(ends, 1), axis=1)
        w = np.linalg.norm(euler_xyz_kinematics(self._spline_a(ends), self._spline_a(ends, 1))[1], axis=1)
        w_peak = self._peak_w
        for k, where in enumerate(("start", "end")):
            if v[k] > 1e-3 * self._peak + 1e-9 or w[k] > 1e-3 * w_peak + 1e-9:
                warnings.warn(
                    f"CsvTrajectory '{self._name}': not at rest at the {where} (|v| = {v[k]:.3g} m/s, "
                    f"|w| = {w[k]:.3g} rad/s); the desired twist jumps there, since the robot starts at "
                    "rest and the pose is held after the last sample",
                    TrajectoryWarning,
                    stacklevel=3,
                )

    # ---------------------------------------------------------------- Trajectory interface
    @property
    def name(self) -> str:
        return self._name

    @property
    def peak_speed(self) -> float:
        """Peak linear speed [m/s] of the spline (5 points per data interval)."""
        return self._peak

    @property
    def peak_angular_speed(self) -> float:
        """Peak angular speed [rad/s] of the spline (5 points per data interval)."""
        return self._peak_w

    @property
    def times(self) -> FloatArray:
        """Sample times of the data [s]."""
        return self._t

    @property
    def positions(self) -> FloatArray:
        """Sampled positions [m], shape (n, 3)."""
        return self._p

    @property
    def angles(self) -> FloatArray:
        """Sampled XYZ angles (unwrapped) [rad], shape (n, 3)."""
        return self._angles

    def evaluate(self, t: ArrayLike) -> TrajectorySample:
        """Pose, twist and acceleration from the splines at times ``t`` [s], shape (n_t,)."""
        t = as_times(t)
        tc = np.clip(t, 0.0, self.duration)
        inside = ((t >= 0.0) & (t <= self.duration))[:, None]
        p = self._spline_p(tc)
        v = np.where(inside, self._spline_p(tc, 1), 0.0)
        a = np.where(inside, self._spline_p(tc, 2), 0.0)
        ang = self._spline_a(tc)
        rates = np.where(inside, self._spline_a(tc, 1), 0.0)
        accs = np.where(inside, self._spline_a(tc, 2), 0.0)
        R, w, dw = euler_xyz_kinematics(ang, rates, accs)
        return TrajectorySample(t=t, p=p, R=R, v=v, w=w, a=a, dw=dw)
