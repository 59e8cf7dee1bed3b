"""Inverse and forward kinematics, Jacobian and leg rates, batched.

Conventions (docs/conventions.md): ``p`` [m] is the platform-frame origin in the base
frame {B}; ``R`` maps {P} vectors to {B}; ``v`` [m/s] and ``w`` [rad/s] are the
platform's velocity and angular velocity in {B}; ``a`` [m/s^2] and ``dw``
[rad/s^2] their time derivatives.  Leg i joins ``b_i`` to ``p + R p_i``.

Every function broadcasts over leading axes of its inputs and over the robot
batch of ``params`` (which acts as a leading axis of length ``n``).

References
----------
.. [1] The paper, eq. (3): ``J = [[s_1 .. s_6], [p_1 x s_1 .. p_6 x s_6]]``.
.. [2] B. Dasgupta, T. S. Mruthyunjaya, "A Newton-Euler formulation for the
   inverse dynamics of the Stewart platform manipulator", Mech. Mach. Theory
   33(8), 1998.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _drivers as D
from . import _kernels as K
from ._batch import flat_inputs
from ._checks import check_range, readonly_view
from .params import RobotParameters
from .status import Status

__all__ = [
    "FKStatus",
    "ForwardKinematicsResult",
    "LegMotion",
    "forward_kinematics",
    "home_pose",
    "jacobian",
    "leg_accelerations",
    "leg_lengths",
    "leg_motion",
    "leg_rates",
]

_V3 = (3,)
_M33 = (3, 3)
_V6 = (6,)


#: Status codes of :func:`forward_kinematics` (per sample): the package's one vocabulary, :class:`Status`.
FKStatus = Status


def home_pose(params: RobotParameters) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Home pose ``p = [0, 0, z0]``, ``R = I`` (batched like ``params.z0``)."""
    z0 = np.asarray(params.z0, dtype=float)
    p = np.zeros((*z0.shape, 3))
    p[..., 2] = z0
    R = np.broadcast_to(np.eye(3), (*z0.shape, 3, 3)).copy()
    return p, R


def leg_lengths(params: RobotParameters, p: ArrayLike, R: ArrayLike) -> NDArray[np.float64]:
    """Leg lengths ``q = |p + R p_i - b_i|`` (inverse kinematics).

    Parameters
    ----------
    params : RobotParameters
        One robot or a batch of ``n``.
    p : array_like (..., 3)
        Platform position in {B} [m].
    R : array_like (..., 3, 3)
        Platform orientation ({P} to {B}).

    Returns
    -------
    ndarray (..., 6)
        Leg lengths [m].
    """
    lead, pk, (pf, Rf) = flat_inputs(params, [("p", p, _V3), ("R", R, _M33)])
    out = np.empty((pf.shape[0], 6))
    D.leg_lengths.run(pf.shape[0], pk, pf, Rf, out)
    return out.reshape((*lead, 6))


def jacobian(params: RobotParameters, p: ArrayLike, R: ArrayLike) -> NDArray[np.float64]:
    """The paper's Jacobian ``J`` (6x6): columns ``[s_i; P_i x s_i]``, ``qdot = J^T [v; w]``.

    Parameters
    ----------
    params : RobotParameters
    p : array_like (..., 3)
        Platform position [m].
    R : array_like (..., 3, 3)
        Platform orientation.

    Returns
    -------
    ndarray (..., 6, 6)
        ``J`` [-, m] (rows 0-2 dimensionless, rows 3-5 in metres).
    """
    lead, pk, (pf, Rf) = flat_inputs(params, [("p", p, _V3), ("R", R, _M33)])
    out = np.empty((pf.shape[0], 6, 6))
    D.jacobian.run(pf.shape[0], pk, pf, Rf, out)
    return out.reshape((*lead, 6, 6))


@dataclass(frozen=True)
class LegMotion:
    """Rates and accelerations of the six legs.

    Attributes
    ----------
    qdot : ndarray (..., 6)
        Leg extension rates [m/s].
    w_leg : ndarray (..., 6, 3)
        Leg angular velocities in {B} [rad/s], their part normal to the leg, ``s_i x ds_i/dt`` (all of it
        without spin about the leg axis).
    qddot : ndarray (..., 6) or None
        Leg extension accelerations [m/s^2].
    dw_leg : ndarray (..., 6, 3) or None
        Derivatives of ``w_leg`` in {B} [rad/s^2].
    spin : ndarray (..., 6) or None
        With ``params.leg_spin = "universal"``: the spin rate ``sigma_i`` of each leg about its axis [rad/s];
        the members' angular velocity is ``w_leg + sigma_i s_i`` (docs/conventions.md, "Spin of the legs").
        NaN where a universal joint is singular.  ``None`` without spin.
    spin_rate : ndarray (..., 6) or None
        Its time derivative ``dsigma_i / dt`` [rad/s^2], given ``a`` and ``dw`` (else ``None``).
    """

    qdot: NDArray[np.float64]
    w_leg: NDArray[np.float64]
    qddot: NDArray[np.float64] | None = None
    dw_leg: NDArray[np.float64] | None = None
    spin: NDArray[np.float64] | None = None
    spin_rate: NDArray[np.float64] | None = None


def leg_motion(
    params: RobotParameters,
    p: ArrayLike,
    R: ArrayLike,
    v: ArrayLike,
    w: ArrayLike,
    a: ArrayLike | None = None,
    dw: ArrayLike | None = None,
) -> LegMotion:
    """Leg rates and angular velocities, and, given ``a`` and ``dw``, accelerations.

    Parameters
    ----------
    params : RobotParameters
    p, R : array_like (..., 3), (..., 3, 3)
        Pose [m].
    v, w : array_like (..., 3)
        Platform velocity [m/s] and angular velocity in {B} [rad/s].
    a, dw : array_like (..., 3), optional
        Platform acceleration [m/s^2] and angular acceleration in {B} [rad/s^2].

    Returns
    -------
    LegMotion
        ``ldot_i = s_i . v_i``, ``w_i = s_i x v_i / l_i``,
        ``lddot_i = s_i . a_i + l_i |w_i|^2``,
        ``dw_i = (s_i x a_i - 2 ldot_i w_i) / l_i`` (docs/conventions.md); with
        ``params.leg_spin = "universal"`` also the spin rates and their derivatives.
    """
    with_acc = a is not None or dw is not None
    zero = np.zeros(3)
    arrs = [("p", p, _V3), ("R", R, _M33), ("v", v, _V3), ("w", w, _V3)]
    if with_acc:
        arrs += [("a", zero if a is None else a, _V3), ("dw", zero if dw is None else dw, _V3)]
    lead, pk, flat = flat_inputs(params, arrs)
    n = flat[0].shape[0]
    if not with_acc:
        flat += [readonly_view(np.zeros((n, 3))), readonly_view(np.zeros((n, 3)))]
    ld = np.empty((n, 6))
    wl = np.empty((n, 6, 3))
    ldd = np.empty((n, 6))
    dwl = np.empty((n, 6, 3))
    D.leg_motion.run(n, pk, *flat, with_acc, ld, wl, ldd, dwl)
    spin: dict[str, NDArray[np.float64] | None] = {}
    if params.leg_spin == "universal":
        sig, dsig, status = np.empty((n, 6)), np.empty((n, 6)), np.empty(n, dtype=np.int64)
        D.leg_spin_batch.run(n, pk, *flat, sig, dsig, status)
        spin = {"spin": sig.reshape((*lead, 6)), "spin_rate": dsig.reshape((*lead, 6)) if with_acc else None}
    if not with_acc:
        return LegMotion(ld.reshape((*lead, 6)), wl.reshape((*lead, 6, 3)), **spin)
    return LegMotion(
        ld.reshape((*lead, 6)), wl.reshape((*lead, 6, 3)), ldd.reshape((*lead, 6)), dwl.reshape((*lead, 6, 3)),
        **spin,
    )


def leg_rates(params: RobotParameters, p: ArrayLike, R: ArrayLike, v: ArrayLike, w: ArrayLike) -> NDArray[np.float64]:
    """Leg extension rates ``qdot = J^T [v; w]`` [m/s], shape ``(..., 6)``."""
    return leg_motion(params, p, R, v, w).qdot


def leg_accelerations(
    params: RobotParameters, p: ArrayLike, R: ArrayLike, v: ArrayLike, w: ArrayLike, a: ArrayLike, dw: ArrayLike
) -> NDArray[np.float64]:
    """Leg extension accelerations ``qddot = J^T [a; dw] + u`` [m/s^2], shape ``(..., 6)``."""
    out = leg_motion(params, p, R, v, w, a, dw).qddot
    assert out is not None
    return out


@dataclass(frozen=True)
class ForwardKinematicsResult:
    """Result of :func:`forward_kinematics`.

    Attributes
    ----------
    p : ndarray (..., 3)
        Platform position [m] (NaN where ``status != 0``).
    R : ndarray (..., 3, 3)
        Platform orientation (NaN where ``status != 0``).
    status : ndarray (...,) of int
        0 ok, 1 not converged, 2 singular pose, 4 non-finite input (see :class:`FKStatus`).
    iterations : ndarray (...,) of int
        Newton steps taken.
    residual : ndarray (...,)
        Final max-norm leg-length residual [m].
    """

    p: NDArray[np.float64]
    R: NDArray[np.float64]
    status: NDArray[np.int64]
    iterations: NDArray[np.int64]
    residual: NDArray[np.float64]

    @property
    def ok(self) -> NDArray[np.bool_]:
        """Boolean mask of the samples that converged."""
        return np.asarray(self.status == K.OK)


def solve_forward_kinematics(
    pk: NDArray[np.float64], qf: NDArray[np.float64], pf: NDArray[np.float64], Rf: NDArray[np.float64],
    tol: float, max_iter: int,
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
    """The compiled forward kinematics of :func:`forward_kinematics` on checked, flat arrays (no checks).

    ``pk`` the packed robots (1 or n rows), ``qf`` (n, 6) leg lengths [m], ``pf`` (n, 3) and ``Rf`` (n, 3, 3) the
    guesses, overwritten with the poses.  Pass ``pk`` and ``qf`` read-only, as :func:`forward_kinematics` does:
    numba compiles one signature per flag, and the warm-up compiles that one.  Returns per sample the status
    (``FKStatus``), the Newton steps taken and the final max-norm residual [m].
    """
    n = qf.shape[0]
    status = np.empty(n, dtype=np.int64)
    iters = np.empty(n, dtype=np.int64)
    resid = np.empty(n)
    D.forward_kinematics.run(n, pk, qf, pf, Rf, tol, max_iter, status, iters, resid)
    return status, iters, resid


def forward_kinematics(
    params: RobotParameters,
    q: ArrayLike,
    guess: tuple[ArrayLike, ArrayLike] | None = None,
    *,
    tol: float = 1e-12,
    max_iter: int = 50,
    raise_on_failure: bool = False,
) -> ForwardKinematicsResult:
    """Platform pose from leg lengths by Newton-Raphson (damped by step halving).

    Parameters
    ----------
    params : RobotParameters
    q : array_like (..., 6)
        Leg lengths [m].
    guess : (p, R), optional
        Initial pose, ``(..., 3)`` and ``(..., 3, 3)``; the home pose by default.
    tol : float
        Convergence tolerance on the max-norm leg-length residual [m].
    max_iter : int
        Maximum number of Newton steps.
    raise_on_failure : bool
        Raise ``RuntimeError`` when any sample fails instead of flagging it.

    Returns
    -------
    ForwardKinematicsResult
        Poses and per-sample status; samples that did not converge or met a
        singular Jacobian have NaN poses, never a silently wrong one.

    Notes
    -----
    Newton's method finds the assembly mode nearest the guess; a 6-6 platform
    has several, so give a guess near the intended one.
    """
    tol = check_range("forward_kinematics: tol", tol, 0.0, math.inf, unit="m")
    if int(max_iter) < 1:
        raise ValueError(f"forward_kinematics: max_iter = {max_iter!r} is outside the allowed range [1, inf)")
    if guess is None:
        guess = home_pose(params)
    lead, pk, (qf, pf, Rf) = flat_inputs(params, [("q", q, _V6), ("p", guess[0], _V3), ("R", guess[1], _M33)])
    n = qf.shape[0]
    pf = pf.copy()
    Rf = Rf.copy()
    status, iters, resid = solve_forward_kinematics(pk, qf, pf, Rf, float(tol), int(max_iter))
    bad = status != K.OK
    if np.any(bad):
        pf[bad] = np.nan
        Rf[bad] = np.nan
        if raise_on_failure:
            idx = np.flatnonzero(bad)
            raise RuntimeError(
                f"forward_kinematics failed for {idx.size} of {n} samples (first: sample {idx[0]}, "
                f"{FKStatus.names[int(status[idx[0]])]}, residual {resid[idx[0]]:.3g} m)"
            )
    return ForwardKinematicsResult(
        pf.reshape((*lead, 3)),
        Rf.reshape((*lead, 3, 3)),
        status.reshape(lead),
        iters.reshape(lead),
        resid.reshape(lead),
    )
