"""A trajectory in leg space: the desired leg lengths, rates and accelerations, and the workspace check.

:func:`joint_reference` maps a desired platform motion (:mod:`stewart_uq.trajectory`) to the legs with the inverse
kinematics of :mod:`stewart_uq.kinematics` (the reference the controller tracks); :func:`check_workspace` refuses a
motion that takes a leg out of its range or passes near a singular pose, naming the first time and the leg.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._checks import as_times, check_range, readonly_copy
from .kinematics import jacobian, leg_accelerations, leg_lengths
from .params import ParameterError, RobotParameters
from .trajectory import Trajectory

__all__ = ["JointReference", "WorkspaceError", "WorkspaceSummary", "check_workspace", "joint_reference"]

FloatArray = NDArray[np.float64]


class WorkspaceError(ValueError):
    """A trajectory leaving the workspace or passing near a singular pose.

    Attributes
    ----------
    time : float
        First time [s] of the violation.
    leg : int or None
        Leg (1-based) whose length leaves the allowed range, or ``None`` for a
        singular pose.
    kind : {"leg_length", "singular"}
        What was violated.
    value : float
        The leg length [m] or the condition number [-] at that time.
    """

    def __init__(self, message: str, *, time: float, leg: int | None, kind: str, value: float) -> None:
        super().__init__(message)
        self.time = time
        self.leg = leg
        self.kind = kind
        self.value = value


@dataclass(frozen=True, eq=False)
class JointReference:
    """Desired leg lengths and their derivatives.

    Attributes
    ----------
    t : ndarray, shape (n_t,)
        Times [s].
    q, qdot, qddot : ndarray, shape (n_t, 6) for a single robot
        Leg lengths [m], rates [m/s] and accelerations [m/s^2] (a batch of
        robots adds the axes of :mod:`stewart_uq.kinematics`).
    """

    t: FloatArray
    q: FloatArray
    qdot: FloatArray
    qddot: FloatArray


def joint_reference(
    trajectory: Trajectory, params: RobotParameters, t: ArrayLike | None = None
) -> JointReference:
    """Desired leg lengths, rates and accelerations of a trajectory (inverse kinematics).

    Parameters
    ----------
    trajectory : Trajectory
        Desired platform motion.
    params : RobotParameters
        Geometry used for the inverse kinematics (normally the nominal one).
    t : array_like, shape (n_t,), optional
        Times [s]; default ``trajectory.time_grid(1e-3)``.

    Returns
    -------
    JointReference
        ``q = leg_lengths(p, R)``, ``qdot = J^T [v; w]`` and ``qddot`` from
        :func:`stewart_uq.kinematics.leg_accelerations`.
    """
    t_arr = trajectory.time_grid(1e-3) if t is None else as_times(t)
    s = trajectory.evaluate(t_arr)
    q = np.asarray(leg_lengths(params, s.p, s.R))
    J = np.asarray(jacobian(params, s.p, s.R))
    twist = np.concatenate([s.v, s.w], axis=-1)
    qdot = np.einsum("...ji,...j->...i", J, twist)
    qddot = np.asarray(leg_accelerations(params, s.p, s.R, s.v, s.w, s.a, s.dw))
    return JointReference(t=readonly_copy(t_arr), q=readonly_copy(q), qdot=readonly_copy(qdot),
                          qddot=readonly_copy(qddot))


@dataclass(frozen=True, eq=False)
class WorkspaceSummary:
    """Result of a passed :func:`check_workspace`.

    Attributes
    ----------
    leg_range : ndarray, shape (6, 2)
        Allowed ``[min, max]`` length of each leg [m].
    q_min, q_max : ndarray, shape (6,)
        Extreme leg lengths over the grid [m].
    max_condition : float
        Largest condition number of the Jacobian over the grid [-].
    t_max_condition : float
        Time of ``max_condition`` [s].
    """

    leg_range: FloatArray
    q_min: FloatArray
    q_max: FloatArray
    max_condition: float
    t_max_condition: float


def check_workspace(
    trajectory: Trajectory,
    params: RobotParameters,
    t: ArrayLike | None = None,
    *,
    leg_range: tuple[ArrayLike, ArrayLike] | None = None,
    max_condition: float = 1e4,
) -> WorkspaceSummary:
    """Check that a trajectory keeps the legs in range and away from singular poses.

    Parameters
    ----------
    trajectory : Trajectory
        Desired platform motion.
    params : RobotParameters
        A single robot (not a batch).
    t : array_like, shape (n_t,), optional
        Times [s]; default ``trajectory.time_grid(1e-3)`` (1 ms over ``[0, t_end]``).
    leg_range : (low, high), optional
        Allowed leg lengths [m], scalars or arrays of 6 (one per leg).  Default
        ``(0.6 l_home, 1.4 l_home)`` with ``l_home`` the leg lengths of
        ``params`` at its home pose ``p = [0, 0, params.z0]``, ``R = I``
        (0.53247 m for :meth:`RobotParameters.paper`).
    max_condition : float
        Largest allowed 2-norm condition number of the Jacobian
        ``J = [[s_i], [P_i x s_i]]`` (default 1e4).  ``J`` mixes unitless and
        [m] rows, so this number depends on the unit of length.

    Returns
    -------
    WorkspaceSummary
        Extreme leg lengths and the worst condition number.

    Raises
    ------
    WorkspaceError
        At the first time of the grid where a leg length leaves ``leg_range``
        (naming that time [s] and the leg, 1-based) or the condition number
        exceeds ``max_condition``; a leg-length violation is reported first
        when both happen at the same time.
    """
    if params.is_batch:
        raise ValueError("check_workspace takes a single robot; loop over params.sample(i) for a batch")
    max_condition = check_range("check_workspace.max_condition", max_condition, 1.0, math.inf,
                                lo_open=False, error=ParameterError)
    if leg_range is None:
        l_home = np.asarray(leg_lengths(params, np.array([0.0, 0.0, float(params.z0)]), np.eye(3)),
                            dtype=float).reshape(6)
        lo, hi = 0.6 * l_home, 1.4 * l_home
    else:
        lo = np.broadcast_to(np.asarray(leg_range[0], dtype=float), (6,))
        hi = np.broadcast_to(np.asarray(leg_range[1], dtype=float), (6,))
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo >= 0.0)
                and np.all(lo < hi)):
            raise ValueError(f"check_workspace: leg_range = {leg_range!r} must satisfy 0 <= low < high [m]")
    t_arr = trajectory.time_grid(1e-3) if t is None else as_times(t)
    s = trajectory.evaluate(t_arr)
    q = np.asarray(leg_lengths(params, s.p, s.R), dtype=float).reshape(-1, 6)
    J = np.asarray(jacobian(params, s.p, s.R), dtype=float).reshape(-1, 6, 6)
    sv = np.linalg.svd(J, compute_uv=False)
    with np.errstate(divide="ignore", invalid="ignore"):
        cond = np.where(sv[:, -1] > 0.0, sv[:, 0] / sv[:, -1], np.inf)
    out_of_range = (q < lo) | (q > hi) | ~np.isfinite(q)
    singular = ~(cond <= max_condition)
    bad_len = np.flatnonzero(out_of_range.any(axis=1))
    bad_sing = np.flatnonzero(singular)
    k_len = int(bad_len[0]) if bad_len.size else None
    k_sing = int(bad_sing[0]) if bad_sing.size else None
    if k_len is not None and (k_sing is None or k_len <= k_sing):
        leg = int(np.flatnonzero(out_of_range[k_len])[0])
        raise WorkspaceError(
            f"{trajectory.name}: leg {leg + 1} is {q[k_len, leg]:.6g} m long at t = {t_arr[k_len]:.6g} s, "
            f"outside the allowed range [{lo[leg]:.6g}, {hi[leg]:.6g}] m",
            time=float(t_arr[k_len]), leg=leg + 1, kind="leg_length", value=float(q[k_len, leg]),
        )
    if k_sing is not None:
        raise WorkspaceError(
            f"{trajectory.name}: near-singular pose at t = {t_arr[k_sing]:.6g} s, condition number of the "
            f"Jacobian {cond[k_sing]:.6g} > max_condition = {max_condition:g}",
            time=float(t_arr[k_sing]), leg=None, kind="singular", value=float(cond[k_sing]),
        )
    k = int(np.argmax(cond))
    return WorkspaceSummary(
        leg_range=readonly_copy(np.stack([lo, hi], axis=1)),
        q_min=readonly_copy(q.min(axis=0)),
        q_max=readonly_copy(q.max(axis=0)),
        max_condition=float(cond[k]),
        t_max_condition=float(t_arr[k]),
    )
