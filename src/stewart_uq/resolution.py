"""Does a fixed RK4 step resolve the motion and the control loop?

A fixed-step integrator gives a wrong number without any sign of trouble
when its step is too coarse for the fastest time scale of the problem.  Two
time scales set the error of :func:`~stewart_uq.simulation.simulate`'s RK4
driver, and both are known before any plant is integrated:

* the **loop**: the fastest pole of the error dynamics
  ``s^3 + kd s^2 + kp s + ki`` (for :meth:`Gains.from_poles` ``(wr, xi)``:
  ``wr (xi + sqrt(xi^2 - 1))`` for ``xi >= 1``, else ``wr``), a rate
  ``lambda`` [rad/s];
* the **motion**: the rate ``omega = max |qddot_d| / max |qdot_d|`` [1/s] of
  the desired leg motion (maxima over legs and the motion time ``[0, T]``):
  ``10.4 / T`` for the circle and ``9.9 / T`` for the rotation of duration
  ``T`` (measured).

The step is *resolved* when

    ``(dt * lambda / LOOP_MAX)^4 + (dt * omega / MOTION_MAX)^4 <= 1``

(RK4's error grows as the fourth power of the step per time scale, and the
contributions add: with both numbers at their bounds the error is 2-5 %,
with one alone at most 0.8 %).  The bounds are calibrated by a dt-halving
study across speeds and gains (``scripts/dt_resolution.py``;
docs/validation.md, "Time-step resolution rule"): inside them the
worst-sample RMSE of the paper's uncertainty model is within about 1 % of
its converged value (0.8 % at most in the calibration);
at the paper's settings (dt = 1 ms, wr = 80 rad/s: ``dt * lambda = 0.08``;
circle Vmax <= 1 m/s or rotation wmax <= 4.1 rad/s: ``dt * omega <= 0.018``)
the measure is 0.063 (the step could be 2x coarser).
The rule depends only on the trajectory, the gains and the step, so it is
the same for every sample of a call: an unresolved call flags every sample
that would otherwise be ``ok`` with status ``unresolved`` (a failure).
"""

from __future__ import annotations

import functools
import math
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from .params import Gains, RobotParameters

if TYPE_CHECKING:
    from .trajectory import Trajectory

__all__ = ["LOOP_MAX", "MOTION_MAX", "Resolution", "UnresolvedStepWarning", "check_resolution", "loop_rate",
           "motion_rate", "trajectory_motion_rate"]

#: Largest ``dt * lambda`` (fastest closed-loop pole) that counts as resolved [-].  Measured worst-sample
#: RMSE error (circle 0.5 m/s, scripts/dt_resolution.py): 0.05 % at 0.08 (the paper: dt = 1 ms,
#: wr = 80 rad/s), 0.17 % at 0.12, 0.76 % at 0.16, 11-33 % at 0.24, 144 % at 0.32.
LOOP_MAX = 0.16
#: Largest ``dt * omega`` (rate of the desired leg motion) that counts as resolved [-].  Measured: 0.16 %
#: at 0.018 (circle Vmax = 1 m/s, rotation wmax = 4.1 rad/s at dt = 1 ms), 0.08-0.33 % at 0.084-0.088,
#: 0.2-1.7 % at 0.17, 20-74 % at 0.34.
MOTION_MAX = 0.1
# relative slack of the comparison: numpy.roots finds a triple pole (xi = 1) only to ~eps^(1/3)
_SLACK = 1e-4


class UnresolvedStepWarning(UserWarning):
    """A simulation whose time step does not resolve the motion or the loop (samples flagged)."""


def loop_rate(gains: Gains) -> float:
    """Fastest pole of the error dynamics ``s^3 + kd s^2 + kp s + ki`` [rad/s].

    Parameters
    ----------
    gains : Gains

    Returns
    -------
    float
        ``max |root|`` [rad/s]; for a PD controller (``ki = 0``) of the
        quadratic ``s^2 + kd s + kp``.
    """
    return _loop_rate(float(gains.kd), float(gains.kp), float(gains.ki))


@functools.lru_cache(maxsize=256)
def _loop_rate(kd: float, kp: float, ki: float) -> float:
    # numpy.roots costs ~50 us, a tenth of a short one-robot simulation; studies reuse a few gains
    coeffs = [1.0, kd, kp, ki] if ki > 0 else [1.0, kd, kp]
    return float(np.max(np.abs(np.roots(coeffs))))


def motion_rate(qdot: NDArray[np.float64], qddot: NDArray[np.float64]) -> float:
    """Rate of a desired leg motion, ``max |qddot| / max |qdot|`` over legs and time [1/s].

    Parameters
    ----------
    qdot : ndarray (n_t, 6)
        Desired leg speeds [m/s].
    qddot : ndarray (n_t, 6)
        Desired leg accelerations [m/s^2].

    Returns
    -------
    float
        0 for a motion at rest (no leg speed above 1e-12 m/s).
    """
    vmax = float(np.max(np.abs(qdot))) if np.size(qdot) else 0.0
    amax = float(np.max(np.abs(qddot))) if np.size(qddot) else 0.0
    if not vmax > 1e-12:
        return 0.0
    return amax / vmax


def trajectory_motion_rate(trajectory: Trajectory, controller_model: RobotParameters, dt: float) -> float:
    """Rate :func:`motion_rate` of a trajectory's desired leg motion over its whole motion ``[0, T]`` [1/s].

    The maxima are taken over the motion time ``T = trajectory.duration``,
    not over the simulated window: a window that stops early (``t_end < T``)
    would see only the start from rest, where ``qdot ~ t^2`` and
    ``qddot ~ t`` make the ratio meaningless.  The grid spacing is
    ``min(dt / 2, T / 2000)`` (at most 200 001 points).

    Parameters
    ----------
    trajectory : Trajectory
    controller_model : RobotParameters
        The nominal robot (its inverse kinematics gives the leg motion).
    dt : float
        RK4 step [s].

    Returns
    -------
    float
        0 for a trajectory at rest or without a positive finite ``duration``.
    """
    from .joint_space import joint_reference

    T = float(getattr(trajectory, "duration", 0.0) or 0.0)
    if not (math.isfinite(T) and T > 0):
        return 0.0
    n = min(200_001, max(2001, math.ceil(2.0 * T / dt) + 1))
    ref = joint_reference(trajectory, controller_model, np.linspace(0.0, T, n))
    return motion_rate(ref.qdot, ref.qddot)


@dataclass(frozen=True)
class Resolution:
    """Verdict of :func:`check_resolution`.

    Attributes
    ----------
    dt : float
        RK4 step [s].
    loop_rate : float
        Fastest closed-loop pole ``lambda`` [rad/s].
    motion_rate : float
        Rate ``omega`` of the desired leg motion [1/s].
    """

    dt: float
    loop_rate: float
    motion_rate: float

    @property
    def z_loop(self) -> float:
        """``dt * lambda`` [-]."""
        return self.dt * self.loop_rate

    @property
    def z_motion(self) -> float:
        """``dt * omega`` [-]."""
        return self.dt * self.motion_rate

    @property
    def resolved(self) -> bool:
        """Whether both bounds hold."""
        return self.measure <= 1.0 + _SLACK

    @property
    def measure(self) -> float:
        """``(dt lambda / LOOP_MAX)^4 + (dt omega / MOTION_MAX)^4``; resolved when <= 1 [-]."""
        return float((self.z_loop / LOOP_MAX) ** 4 + (self.z_motion / MOTION_MAX) ** 4)

    @property
    def dt_max(self) -> float:
        """Largest step that resolves both time scales [s]."""
        m = self.measure
        return self.dt / m**0.25 if m > 0 else math.inf

    def message(self) -> str:
        """Why the step is not resolved (empty when it is)."""
        if self.resolved:
            return ""
        loop_term = (self.z_loop / LOOP_MAX) ** 4
        motion_term = (self.z_motion / MOTION_MAX) ** 4
        what = ("the motion and the loop" if (loop_term >= 1) == (motion_term >= 1)
                else "the loop" if loop_term >= 1 else "the motion")
        return (f"the time step dt = {self.dt:.4g} s does not resolve {what}: "
                f"dt * (fastest closed-loop pole {self.loop_rate:.4g} rad/s) = {self.z_loop:.3g} (bound {LOOP_MAX:g}), "
                f"dt * (rate of the desired leg motion {self.motion_rate:.4g} 1/s) = {self.z_motion:.3g} (bound "
                f"{MOTION_MAX:g}), (z_loop/{LOOP_MAX:g})^4 + (z_motion/{MOTION_MAX:g})^4 = {self.measure:.3g} > 1: the "
                f"RK4 results would be wrong; use dt <= {self.dt_max:.3g} s (output_dt a multiple of it), a slower "
                "trajectory or slower gains")


def check_resolution(dt: float, gains: Gains, motion: float, *, warn: bool = True) -> Resolution:
    """Check whether an RK4 step ``dt`` resolves the loop and the desired motion.

    Parameters
    ----------
    dt : float
        RK4 step [s].
    gains : Gains
        PID gains of the loop.
    motion : float
        Rate of the desired leg motion [1/s], from :func:`motion_rate`.
    warn : bool
        Emit an :class:`UnresolvedStepWarning` when the step is not resolved.

    Returns
    -------
    Resolution
    """
    res = Resolution(float(dt), loop_rate(gains), float(motion))
    if warn and not res.resolved:
        warnings.warn(f"simulate: {res.message()}; the samples are flagged 'unresolved'", UnresolvedStepWarning,
                      stacklevel=3)
    return res
