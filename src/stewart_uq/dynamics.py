"""Closed-form Newton-Euler dynamics of the 6-UPS robot, batched.

``J f = M(x) [a; dw] + eta(x, xdot)`` with the mass matrix ``M`` (symmetric
positive definite) assembled analytically and the bias ``eta`` holding
gravity, Coriolis/centrifugal terms and viscous joint friction (docs/conventions.md).
The joint-space form of the paper's eq. (4) is ``f = A(q) qddot + h(q, qdot)``
with ``A = J^-1 M J^-T`` and ``h = J^-1 [eta - M J^-T u]``.

Conventions as in :mod:`stewart_uq.kinematics`; ``f`` [N] are the actuator
forces, ``f_i > 0`` extends leg i.

References
----------
.. [1] Dasgupta and Mruthyunjaya, Mech. Mach. Theory 33(8), 1998.
.. [2] The paper, eqs. (3)-(4).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _drivers as D
from ._batch import flat_inputs, mark_failed
from .kinematics import forward_kinematics
from .params import RobotParameters
from .status import Status

__all__ = [
    "JointSpaceDynamics",
    "bias",
    "forward_dynamics",
    "inverse_dynamics",
    "joint_space_dynamics",
    "mass_matrix",
    "model_terms",
]

_V3 = (3,)
_M33 = (3, 3)
_V6 = (6,)


def model_terms(
    params: RobotParameters, p: ArrayLike, R: ArrayLike, v: ArrayLike, w: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Mass matrix, bias, ``u`` and Jacobian at a state.

    Returns
    -------
    M : ndarray (..., 6, 6)
        Mass matrix [kg, kg m, kg m^2].
    eta : ndarray (..., 6)
        Bias force and moment [N, N m].
    u : ndarray (..., 6)
        Velocity part of the leg accelerations, ``qddot = J^T [a; dw] + u`` [m/s^2].
    J : ndarray (..., 6, 6)
        Jacobian.

    With ``leg_spin = "universal"``, a state where a universal joint is singular (a leg within 1 mrad of the
    joint's first axis) gives NaN in ``M``, ``eta`` and ``u`` (:func:`joint_space_dynamics` flags it
    ``Status.SINGULAR``).
    """
    return _model_terms(params, p, R, v, w)[:4]


def _model_terms(
    params: RobotParameters, p: ArrayLike, R: ArrayLike, v: ArrayLike, w: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    """:func:`model_terms` and the status of each state (``Status.SINGULAR``: a singular universal joint)."""
    lead, pk, flat = flat_inputs(params, [("p", p, _V3), ("R", R, _M33), ("v", v, _V3), ("w", w, _V3)])
    n = flat[0].shape[0]
    M = np.empty((n, 6, 6))
    eta = np.empty((n, 6))
    u = np.empty((n, 6))
    J = np.empty((n, 6, 6))
    status = np.empty(n, dtype=np.int64)
    D.model_terms_batch.run(n, pk, *flat, M, eta, u, J, status)
    return (M.reshape((*lead, 6, 6)), eta.reshape((*lead, 6)), u.reshape((*lead, 6)), J.reshape((*lead, 6, 6)),
            status.reshape(lead))


def mass_matrix(params: RobotParameters, p: ArrayLike, R: ArrayLike) -> NDArray[np.float64]:
    """Mass matrix ``M(x)`` (..., 6, 6) of ``J f = M [a; dw] + eta``; depends on the pose only."""
    z = np.zeros(3)
    return model_terms(params, p, R, z, z)[0]


def bias(params: RobotParameters, p: ArrayLike, R: ArrayLike, v: ArrayLike, w: ArrayLike) -> NDArray[np.float64]:
    """Bias ``eta(x, xdot)`` (..., 6) [N, N m]: ``J f`` at zero acceleration."""
    return model_terms(params, p, R, v, w)[1]


def inverse_dynamics(
    params: RobotParameters,
    p: ArrayLike,
    R: ArrayLike,
    v: ArrayLike,
    w: ArrayLike,
    a: ArrayLike,
    dw: ArrayLike,
) -> NDArray[np.float64]:
    """Actuator forces that produce a given platform motion.

    Parameters
    ----------
    params : RobotParameters
        One robot or a batch of ``n``.
    p, R : array_like (..., 3), (..., 3, 3)
        Pose [m].
    v, w : array_like (..., 3)
        Velocity [m/s] and angular velocity in {B} [rad/s].
    a, dw : array_like (..., 3)
        Acceleration [m/s^2] and angular acceleration in {B} [rad/s^2].

    Returns
    -------
    ndarray (..., 6)
        Actuator forces ``f`` [N] (NaN at a singular pose).
    """
    lead, pk, (pf, Rf, vf, wf, af, dwf) = flat_inputs(
        params, [("p", p, _V3), ("R", R, _M33), ("v", v, _V3), ("w", w, _V3), ("a", a, _V3), ("dw", dw, _V3)]
    )
    n = pf.shape[0]
    acc = np.empty((n, 6))
    acc[:, :3] = af
    acc[:, 3:] = dwf
    f = np.empty((n, 6))
    status = np.empty(n, dtype=np.int64)
    D.inverse_dynamics.run(n, pk, pf, Rf, vf, wf, acc, f, status)
    mark_failed(f, status)
    return f.reshape((*lead, 6))


def forward_dynamics(
    params: RobotParameters, p: ArrayLike, R: ArrayLike, v: ArrayLike, w: ArrayLike, f: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Platform acceleration under given actuator forces, ``[a; dw] = M^-1 (J f - eta)``.

    Parameters
    ----------
    params : RobotParameters
    p, R : array_like (..., 3), (..., 3, 3)
        Pose [m].
    v, w : array_like (..., 3)
        Velocity [m/s] and angular velocity in {B} [rad/s].
    f : array_like (..., 6)
        Actuator forces [N].

    Returns
    -------
    a : ndarray (..., 3)
        Acceleration [m/s^2].
    dw : ndarray (..., 3)
        Angular acceleration in {B} [rad/s^2].
    """
    lead, pk, (pf, Rf, vf, wf, ff) = flat_inputs(
        params, [("p", p, _V3), ("R", R, _M33), ("v", v, _V3), ("w", w, _V3), ("f", f, _V6)]
    )
    n = pf.shape[0]
    acc = np.empty((n, 6))
    status = np.empty(n, dtype=np.int64)
    D.forward_dynamics.run(n, pk, pf, Rf, vf, wf, ff, acc, status)
    mark_failed(acc, status)
    if not lead:  # one evaluation (the cheaper indexing matters at ~20 us a call)
        return acc[0, :3], acc[0, 3:]
    acc = acc.reshape((*lead, 6))
    return acc[..., :3], acc[..., 3:]


@dataclass(frozen=True)
class JointSpaceDynamics:
    """Joint-space model of eq. (4), ``f = A(q) qddot + h(q, qdot)``.

    Attributes
    ----------
    A : ndarray (..., 6, 6)
        Joint-space inertia ``J^-1 M J^-T`` [kg].
    h : ndarray (..., 6)
        ``J^-1 [eta - M J^-T u]`` [N].
    p, R, v, w : ndarray
        The pose and twist the model was evaluated at (from forward kinematics).
    status : ndarray of int
        :class:`~stewart_uq.status.Status` code (0 ok): the forward kinematics' status, or
        ``SINGULAR`` at a pose where a universal joint is singular (``leg_spin = "universal"``);
        A and h are NaN wherever it is not 0.
    """

    A: NDArray[np.float64]
    h: NDArray[np.float64]
    p: NDArray[np.float64]
    R: NDArray[np.float64]
    v: NDArray[np.float64]
    w: NDArray[np.float64]
    status: NDArray[np.int64]


def joint_space_dynamics(
    params: RobotParameters,
    q: ArrayLike,
    qdot: ArrayLike,
    guess: tuple[ArrayLike, ArrayLike] | None = None,
) -> JointSpaceDynamics:
    """``A(q)`` and ``h(q, qdot)`` of the paper's eq. (4).

    The pose comes from :func:`~stewart_uq.kinematics.forward_kinematics` of
    ``q`` and the twist from ``J^-T qdot``.

    Parameters
    ----------
    params : RobotParameters
    q : array_like (..., 6)
        Leg lengths [m].
    qdot : array_like (..., 6)
        Leg rates [m/s].
    guess : (p, R), optional
        Initial pose for the forward kinematics.

    Returns
    -------
    JointSpaceDynamics
    """
    fk = forward_kinematics(params, q, guess)
    qdot = np.asarray(qdot, dtype=float)
    p, R = fk.p, fk.R
    z = np.zeros(3)
    J0 = model_terms(params, p, R, z, z)[3]
    twist = np.linalg.solve(np.swapaxes(J0, -1, -2), qdot[..., None])[..., 0] if fk.ok.all() else _masked_solve_t(J0, qdot)
    v, w = twist[..., :3], twist[..., 3:]
    M, eta, u, J, mstatus = _model_terms(params, p, R, v, w)
    Jinv = np.linalg.inv(J)
    A = Jinv @ M @ np.swapaxes(Jinv, -1, -2)
    h = (Jinv @ (eta - (M @ (np.swapaxes(Jinv, -1, -2) @ u[..., None]))[..., 0])[..., None])[..., 0]
    # a pose the forward kinematics found, where a universal joint is singular (leg_spin = "universal")
    status = np.where((fk.status == Status.OK) & (mstatus != Status.OK), int(Status.SINGULAR), fk.status)
    return JointSpaceDynamics(A, h, p, R, v, w, status)


def _masked_solve_t(J: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    out = np.full((*np.broadcast_shapes(J.shape[:-2], b.shape[:-1]), 6), np.nan)
    ok = np.all(np.isfinite(J), axis=(-2, -1))
    Jb = np.broadcast_to(J, (*out.shape[:-1], 6, 6))
    bb = np.broadcast_to(b, out.shape)
    out[ok] = np.linalg.solve(np.swapaxes(Jb[ok], -1, -2), bb[ok][..., None])[..., 0]
    return out
