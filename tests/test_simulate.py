"""Validation of the closed-loop simulator stewart_uq.simulation (PID computed torque, RK4).

References
----------
* The paper (docs/paper.md), section 2.3, eqs. (4)-(7): with a perfect model (A_hat = A, h_hat = h) the feedback
  linearisation reduces every leg to ``qddot = w_c``; with the feed-forward of docs/conventions.md
  (``w_c = qddot_d + KP e + KD e' + KI int e``) the joint error obeys
  ``e''' + kd e'' + kp e' + ki e = 0`` with poles ``(s + wr)(s^2 + 2 xi wr s + wr^2)``; without it (the
  paper's literal eq. 7) the same operator is driven by the desired jerk.
* docs/conventions.md "Controller", "Trajectories" (plant starts at rest with q = q_d(0), PID integral 0; time law
  whose jerk jumps at 0 and T) and "Metric" (RMS and literal forms of eq. 14).
* Classical RK4 is fourth order: halving dt divides a smooth problem's error by ~16.

The integrator's error on a perfect model ("floor") and the numbers quoted in the comments are documented
in docs/validation.md (closed-loop section); the first call of a session compiles the numba kernels.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy import signal
from scipy.linalg import expm
from scipy.spatial.transform import Rotation as SciRotation

import stewart_uq as su
from stewart_uq import Gains, RobotParameters
from stewart_uq import simulate as _simulate
from stewart_uq.joint_space import WorkspaceError, joint_reference
from stewart_uq.rotations import quat_to_matrix
from stewart_uq.trajectory import (
    Circle,
    Rotation,
    Trajectory,
    TrajectorySample,
)


def simulate(trajectory, plant=None, **kwargs):  # type: ignore[no-untyped-def]
    # These tests study the closed loop of the paper's robot: its controller's model is always the paper's
    # robot (given explicitly; simulate() has no silent default), the plant by default that robot too.
    kwargs.setdefault("controller_model", RobotParameters.paper())
    return _simulate(trajectory, kwargs["controller_model"] if plant is None else plant, **kwargs)


P0 = RobotParameters.paper()
MP0 = 4.880  # nominal platform mass [kg] (docs/conventions.md)
WR = 80.0  # Table 1 gains: wr = 80 rad/s, xi = 1


def mp_plant(factor: float) -> RobotParameters:
    return P0.replace(mp=MP0 * factor)


class ConstantTwist(Trajectory):
    """Desired motion at a constant twist from home: p = p0 + v0 t, R = exp([w0] t), zero acceleration.

    Smooth (analytic) for all t, but with a non-zero desired velocity at t = 0.  The simulated plant
    starts *at rest* at q = q_d(0) (docs/conventions.md), so the joint error starts at e(0) = 0 with the rate
    e'(0) = qdot_d(0): an initial-error response without any discontinuity for RK4 to trip on.
    """

    def __init__(self, v0, w0, duration: float = 0.15, z0: float = 0.5) -> None:
        self.v0 = np.asarray(v0, dtype=float)
        self.w0 = np.asarray(w0, dtype=float)
        self.duration = duration
        self.settle = 0.0
        self.p0 = np.array([0.0, 0.0, z0])

    @property
    def name(self) -> str:
        return "constant-twist"

    @property
    def peak_speed(self) -> float:
        return float(np.linalg.norm(self.v0))

    def evaluate(self, t) -> TrajectorySample:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        n = t.size
        zero = np.zeros((n, 3))
        return TrajectorySample(t=t, p=self.p0 + t[:, None] * self.v0,
                                R=SciRotation.from_rotvec(t[:, None] * self.w0).as_matrix(),
                                v=np.broadcast_to(self.v0, (n, 3)), w=np.broadcast_to(self.w0, (n, 3)),
                                a=zero, dw=zero)


RAMP = ConstantTwist([0.02, -0.01, 0.015], [0.1, -0.2, 0.15])  # ~0.05 m/s leg rates, translation + rotation


def linear_error_response(gains: Gains, e0: np.ndarray, ed0: np.ndarray, edd0: np.ndarray,
                          t: np.ndarray) -> np.ndarray:
    """Exact solution of e''' + kd e'' + kp e' + ki e = 0 per leg (matrix exponential of the companion)."""
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-gains.ki, -gains.kp, -gains.kd]])
    x0 = np.vstack([e0, ed0, edd0])  # (3, 6)
    return np.stack([(expm(A * tk) @ x0)[0] for tk in t])


def ramp_initial_conditions(traj: Trajectory, gains: Gains) -> tuple[np.ndarray, ...]:
    # plant at rest at q_d(0), integral 0:  e(0) = 0, e'(0) = qdot_d(0),
    # e''(0) = qddot_d(0) - w_c(0) = -(kp e + kd e' + ki z)(0) = -kd qdot_d(0)
    qd0 = joint_reference(traj, P0, np.linspace(0.0, 0.1, 101)).qdot[0]  # >= 64 times: the compiled batch kernels
    return np.zeros(6), qd0, -gains.kd * qd0


# ---------------------------------------------------------------------------- perfect model
@pytest.fixture(scope="module")
def fast_circle():
    return Circle(vmax=1.0)  # fastest speed of interest, T = 0.589 s


@pytest.fixture(scope="module")
def fast_rotation(fast_circle):
    return Rotation(duration=fast_circle.duration)


@pytest.mark.parametrize("which", ["circle", "rotation"])
def test_perfect_model_error_is_the_integrator_floor(which, fast_circle, fast_rotation):
    # Checks that with plant == controller model the tracking error is only the integration error: in exact
    # arithmetic e == 0 (e(0) = e'(0) = 0, z(0) = 0 and e''' + kd e'' + kp e' + ki e = 0, paper sec. 2.3).
    # Measured at dt = 1 ms: RMSE 1.22e-9 m (circle) / 8.7e-10 m (rotation), peak 3.7e-9 m; a +2 % platform
    # mass (Table 2's largest dispersion) gives 5.5e-7 / 2.8e-7 m, > 300x the floor.
    traj = fast_circle if which == "circle" else fast_rotation
    res = simulate(traj, RobotParameters.stack([P0, mp_plant(1.02)]))
    assert np.all(res.ok)
    floor, mismatch = res.rmse()
    assert floor < 2e-9
    assert res.sample(0).peak_error() < 6e-9
    assert mismatch > 200 * floor
    # the platform pose follows the desired one to the same level (workspace error of the perfect model)
    pos_err, ang_err = res.sample(0).peak_workspace_error()
    assert pos_err < 2e-8 and ang_err < 1e-7
    # the quaternion stays normalised (RK4 step followed by a projection, _closedloop.py)
    np.testing.assert_allclose(np.linalg.norm(res.quaternion, axis=-1), 1.0, atol=1e-14)


@pytest.mark.parametrize("kind", ["circle", "rotation"])
def test_perfect_model_floor_is_fourth_order(kind):
    # Checks that the floor shrinks at RK4's order 4 (error ratio ~16 per halving of dt).  T = 0.6 s puts
    # the jerk jumps of the quintic time law (t = 0 and T, docs/conventions.md) on grid nodes of every dt tested, so no
    # step straddles a kink; measured ratios 17.6 (2 -> 1 ms) and 16.8 (1 -> 0.5 ms).  With T off the grid
    # (e.g. Vmax = 1 m/s, T = 0.58905 s) the step across T loses two orders (Simpson's rule on a kinked
    # integrand, local error ~ jerk jump * dt^2); measured floor ratios then drop to 12 and 4.8 below
    # 1 ms, see docs/validation.md.
    traj = Circle(duration=0.6, settle=0.1) if kind == "circle" else Rotation(duration=0.6, settle=0.1)
    # dt = 2 ms is flagged 'unresolved' (dt * wr = 0.16 plus the motion: stewart_uq.resolution), so its
    # metric is NaN; the order study reads the RMS of the kept series instead
    with pytest.warns(su.resolution.UnresolvedStepWarning):
        runs = [simulate(traj, dt=dt, output_dt=2e-3) for dt in (2e-3, 1e-3, 5e-4)]
    rms = [float(np.sqrt(np.mean(r.error**2, axis=0)).mean()) for r in runs]
    r1, r2 = rms[0] / rms[1], rms[1] / rms[2]
    assert 14.0 < r1 < 20.0 and 14.0 < r2 < 20.0, (rms, r1, r2)


# ---------------------------------------------------------------------------- analytic response
def test_initial_error_response_triple_pole():
    # Checks the closed-loop error against the analytic solution of e''' + kd e'' + kp e' + ki e = 0
    # (paper sec. 2.3) with Table 1's gains, xi = 1: a triple pole at -wr, e(t) = (c0 + c1 t + c2 t^2) e^(-wr t).
    # The desired motion has a constant twist (leg rates ~0.05 m/s) while the plant starts at rest at
    # q_d(0), so e(0) = 0, e'(0) = qdot_d(0) = v, e''(0) = -kd v = -3 wr v, giving c0 = 0, c1 = v,
    # c2 = -wr v / 2:  e(t) = v t (1 - wr t / 2) e^(-wr t).  (A step offset of q_d right after t = 0 would
    # not do: RK4's first stage at t = 0 would see the old value, an O(dt) inconsistency.)  With a perfect
    # model the linearisation is exact in joint space, so no small-amplitude assumption is needed.
    # Measured: peak |e| 1.9e-4 m, max deviation from the closed form 7e-11 m at dt = 0.5 ms.
    res = simulate(RAMP, dt=5e-4, output_dt=1e-3)
    _, v, _ = ramp_initial_conditions(RAMP, Gains.paper())
    t = res.time[:, None]
    analytic = v * t * (1.0 - WR * t / 2.0) * np.exp(-WR * t)
    assert np.abs(res.error).max() > 1e-4
    np.testing.assert_allclose(res.error, analytic, rtol=0, atol=2e-10)


def test_initial_error_response_general_poles():
    # Checks the same response with other poles (wr = 50 rad/s, xi = 0.6: a real pole and a complex pair)
    # against the exact solution of the linear ODE (matrix exponential of its companion matrix, scipy).
    # Measured deviation 3e-13 m for a 3.9e-4 m peak at dt = 0.25 ms.
    g = Gains.from_poles(50.0, 0.6)
    res = simulate(RAMP, gains=g, dt=2.5e-4, output_dt=2e-3)
    ref = linear_error_response(g, *ramp_initial_conditions(RAMP, g), res.time)
    assert np.abs(res.error).max() > 2e-4
    np.testing.assert_allclose(res.error, ref, rtol=0, atol=5e-12)


def test_rk4_fourth_order_against_analytic_and_reference():
    # Checks RK4's order on the smooth constant-twist problem (translation and rotation, so the quaternion
    # update is included): (a) perfect model vs the closed form above; (b) mismatched plant (+2 % mp,
    # +0.1 % rb) vs a fine reference at dt = 1/16 ms.  Error ratios per halving should be ~16.
    # Measured (a) and (b): 4 -> 2 ms 19.4, 2 -> 1 ms 17.6, 1 -> 0.5 ms 16.8 (the asymptotic 16 from above).
    dts = (4e-3, 2e-3, 1e-3, 5e-4)
    _, v, _ = ramp_initial_conditions(RAMP, Gains.paper())
    runs = [simulate(RAMP, dt=dt, output_dt=4e-3) for dt in dts]
    t = runs[0].time[:, None]
    analytic = v * t * (1.0 - WR * t / 2.0) * np.exp(-WR * t)
    err_a = [np.abs(r.error - analytic).max() for r in runs]
    plant = P0.replace(mp=MP0 * 1.02, rb=0.29 * 1.001)
    ref = simulate(RAMP, plant, dt=1e-3 / 16, output_dt=4e-3).error
    err_b = [np.abs(simulate(RAMP, plant, dt=dt, output_dt=4e-3).error - ref).max() for dt in dts]
    for err in (err_a, err_b):
        ratios = np.array(err[:-1]) / np.array(err[1:])
        assert np.all(ratios > 14.0) and np.all(ratios < 22.0), (err, ratios)
        assert abs(math.log2(ratios[-1]) - 4.0) < 0.2


# ---------------------------------------------------------------------------- mismatched plants
@pytest.mark.parametrize("kind", ["circle", "rotation"])
def test_mismatch_error_grows_with_speed(kind):
    # Checks that a plant that differs from the controller model (+2 % platform mass; 0.1 % larger base
    # radius rb, Table 2's dispersions) gives an error well above the perfect-model floor that grows with
    # speed (paper sec. 5: RMSE vs velocity).  Measured circle RMSE, mp / rb: 1.1e-7 / 1.2e-8 m at
    # 0.25 m/s, 1.7e-7 / 3.5e-8 at 0.5 m/s, 5.5e-7 / 1.9e-7 at 1 m/s (perfect model: 8e-11, 3e-10, 1.2e-9);
    # rotation at the same T: 1.1e-7 / 1.1e-8, 1.5e-7 / 2.2e-8, 2.8e-7 / 1.0e-7 m.
    plants = RobotParameters.stack([mp_plant(1.02), P0.replace(rb=0.29 * 1.001)])
    rmse = []
    for vmax in (0.25, 0.5, 1.0):
        c = Circle(vmax=vmax)
        traj = c if kind == "circle" else Rotation(duration=c.duration)
        res = simulate(traj, plants)
        assert np.all(res.ok)
        rmse.append(res.rmse())
    rmse = np.array(rmse)  # (speed, plant)
    assert np.all(np.diff(rmse, axis=0) > 0), rmse
    assert np.all(rmse > 1e-8), rmse  # >> floor (<= 1.3e-9 m at these speeds)


def test_batch_equals_single_runs_and_parallel_equals_serial(fast_circle):
    # Checks that a batch of n plants gives bitwise the same outputs as n single simulations, and that the
    # parallel (numba prange) driver equals the serial one (no shared state between samples).
    plants = su.sample(su.UncertaintyModel.paper(), 4, seed=1).params
    kw = dict(t_end=0.3)
    par = simulate(fast_circle, plants, parallel=True, **kw)
    ser = simulate(fast_circle, plants, parallel=False, **kw)
    for name in ("error", "forces", "position", "quaternion", "status"):
        np.testing.assert_array_equal(getattr(par, name), getattr(ser, name))
    for i in range(len(plants)):
        one = simulate(fast_circle, plants.sample(i), **kw)
        np.testing.assert_array_equal(one.error, par.error[i])
        np.testing.assert_array_equal(one.forces, par.forces[i])
        np.testing.assert_array_equal(one.position, par.position[i])
        np.testing.assert_array_equal(one.quaternion, par.quaternion[i])


def test_initial_pose_is_the_forward_kinematics_and_an_unreachable_start_is_flagged(fast_circle):
    # Checks the start of a batch: each plant starts at the pose stewart_uq.forward_kinematics gives for its
    # initial leg lengths (simulate's tolerance 1e-13 m and 50 steps, from the controller's start pose), bit
    # for bit, and a plant whose start cannot be reached (an encoder offset of 1 m on leg 1: the leg would have
    # to be 1 m shorter than its home length) is flagged "not converged" from t = 0 with NaN outputs, while the
    # others run as alone.
    good = su.sample(su.UncertaintyModel.paper(), 3, seed=2).params
    dq = np.zeros((3, 6))
    dq[1, 0] = 1.0
    plants = good.replace(dq=dq)
    kw = dict(t_end=0.05)
    r = simulate(fast_circle, plants, **kw)
    assert r.status.tolist() == [su.Status.OK, su.Status.NOT_CONVERGED, su.Status.OK]
    assert r.fail_time[1] == 0.0 and np.isnan(r.error[1]).all() and np.isnan(r.position[1]).all()
    q0 = r.q_desired[0] - dq  # the true leg lengths of a homed robot (its encoders read q_d(0))
    d0 = fast_circle.evaluate(np.array([0.0]))
    for i in (0, 2):
        fk = su.forward_kinematics(plants.sample(i), q0[i], (d0.p[0], d0.R[0]), tol=1e-13, max_iter=50)
        np.testing.assert_array_equal(r.position[i, 0], fk.p)
        one = simulate(fast_circle, plants.sample(i), **kw)
        np.testing.assert_array_equal(one.error, r.error[i])
        np.testing.assert_array_equal(one.quaternion, r.quaternion[i])
    lone = simulate(fast_circle, plants.sample(1), **kw)  # one plant (its own path) with the unreachable start
    assert lone.status == su.Status.NOT_CONVERGED and lone.fail_time == 0.0 and np.isnan(lone.error).all()


def test_scipy_dop853_agrees_with_rk4(fast_circle):
    # Checks the compiled RK4 against an independent integrator, SciPy's adaptive DOP853 (rtol 1e-10,
    # atol 1e-12, the same right-hand side), on a mismatched plant (+2 % mp, +0.1 % rb) over 0.1 s of the
    # 1 m/s circle.  Measured max |e_rk4 - e_dop853|: 1.0e-9 m at dt = 1 ms, 3.7e-12 m at 0.25 ms, for a
    # 1.2e-6 m error.
    plant = P0.replace(mp=MP0 * 1.02, rb=0.29 * 1.001)
    sc = simulate(fast_circle, plant, method="scipy", t_end=0.1)
    assert sc.ok
    assert np.abs(sc.error).max() > 1e-6
    rk1 = simulate(fast_circle, plant, t_end=0.1)
    rk4 = simulate(fast_circle, plant, t_end=0.1, dt=2.5e-4)
    np.testing.assert_allclose(rk1.error, sc.error, rtol=0, atol=3e-9)
    np.testing.assert_allclose(rk4.error, sc.error, rtol=0, atol=2e-11)
    np.testing.assert_allclose(rk4.q_desired, sc.q_desired, rtol=0, atol=1e-15)


# ---------------------------------------------------------------------------- options
def test_feedforward_false_is_the_literal_eq7(fast_circle):
    # Checks feedforward=False (the paper's literal eq. 7, no qddot_d in w_c).  With a perfect model the
    # error then obeys e''' + kd e'' + kp e' + ki e = qddot_d' (the desired jerk), i.e.
    # E(s) = s / (s^3 + kd s^2 + kp s + ki) Qdd_d(s) from rest (qddot_d(0) = 0 for the quintic): compared with
    # scipy.signal.lsim of that transfer function on a 0.1 ms grid (measured max deviation 4e-10 m at
    # dt = 0.25 ms for a 6.8e-4 m peak).  It is far larger than with feed-forward (RMSE 1.9e-4 m vs 1.2e-9 m)
    # and than the +2 % mp effect (5.5e-7 m).
    g = Gains.paper()
    lit = simulate(fast_circle, feedforward=False, dt=2.5e-4)
    t = np.arange(0.0, lit.time[-1] + 1e-12, 1e-4)
    qdd = joint_reference(fast_circle, P0, t).qddot
    lti = signal.lti([1.0, 0.0], [1.0, g.kd, g.kp, g.ki])
    e_lin = np.stack([np.interp(lit.time, t, signal.lsim(lti, qdd[:, i], t)[1]) for i in range(6)], axis=1)
    assert np.abs(lit.error).max() > 5e-4
    np.testing.assert_allclose(lit.error, e_lin, rtol=0, atol=2e-9)
    ff = simulate(fast_circle)
    assert lit.rmse() > 1e4 * ff.rmse()
    assert lit.rmse() > 50 * simulate(fast_circle, mp_plant(1.02)).rmse()


def test_controller_pose_true_vs_estimated(fast_circle, fast_rotation):
    # Checks controller_pose: with a perfect model the controller's forward kinematics recovers the true pose
    # (to fk_tol = 1e-12 m), so "true" and "estimated" agree to rounding; with a perturbed geometry
    # (+0.1 % rb and phi_p) the nominal forward kinematics of the measured legs is a different pose from the
    # true one, and the two options give different, same-sized errors (docs/conventions.md "Controller": the default
    # evaluates the model at the pose it believes).  Measured circle RMSE: estimated 9.3e-7 m, true
    # 9.1e-7 m, max difference of the errors 2.4e-7 m; perfect model: max difference 4e-16 m.
    for traj in (fast_circle, fast_rotation):
        e = simulate(traj, controller_pose="estimated")
        t = simulate(traj, controller_pose="true")
        np.testing.assert_allclose(e.error, t.error, rtol=0, atol=1e-14)
        np.testing.assert_allclose(e.forces, t.forces, rtol=0, atol=1e-8)  # forces ~100 N
        assert t.stats["controller_pose"] == "true"
    plant = P0.replace(rb=0.29 * 1.001, phi_p=math.radians(110.0) * 1.001)
    e = simulate(fast_circle, plant, controller_pose="estimated")
    t = simulate(fast_circle, plant, controller_pose="true")
    assert np.abs(e.error - t.error).max() > 1e-8
    assert 0.5 < e.rmse() / t.rmse() < 2.0


def test_zero_order_hold_control_period(fast_circle):
    # Checks control_period (zero-order hold, discrete integral): with Tc = 2 dt the loop runs and the error
    # is larger than in continuous time (the hold adds ~Tc/2 of delay); the ZOH error is first order in Tc
    # and independent of the integration step at fixed Tc.  Measured on the perfect model at 1 m/s:
    # RMSE 2.31e-6 (Tc = 1 ms), 4.47e-6 (2 ms), 8.30e-6 m (4 ms) vs 1.2e-9 m continuous.
    cont = simulate(fast_circle)
    z2 = simulate(fast_circle, control_period=2e-3)  # dt = 1 ms
    assert z2.ok and z2.stats["control_period"] == 2e-3
    assert z2.rmse() > 100 * cont.rmse()
    z1 = simulate(fast_circle, control_period=1e-3)
    assert 1.7 < z2.rmse() / z1.rmse() < 2.3
    z2_fine = simulate(fast_circle, control_period=2e-3, dt=2.5e-4)
    assert abs(z2_fine.rmse() / z2.rmse() - 1.0) < 1e-6


def _replay_open_loop(plant, forces, x0, dt):  # type: ignore[no-untyped-def]
    # RK4 of the public forward_dynamics with forces[k] held over step k, the quaternion renormalised after each step
    # (the integrator of docs/conventions.md), written out here: the platform positions at the steps; the rotation by
    # the package's quat_to_matrix (checked against SciPy in test_rotations)
    def deriv(x, fk):  # type: ignore[no-untyped-def]
        a, dw = su.forward_dynamics(plant, x[:3], quat_to_matrix(x[3:7]), x[7:10], x[10:], fk)
        w, q = x[10:], x[3:7]
        qd = 0.5 * np.array([-w @ q[1:], w[0] * q[0] + w[1] * q[3] - w[2] * q[2],
                             w[1] * q[0] + w[2] * q[1] - w[0] * q[3], w[2] * q[0] + w[0] * q[2] - w[1] * q[1]])
        return np.concatenate([x[7:10], qd, a, dw])

    x = np.array(x0, dtype=float)
    path = [x[:3]]
    for fk in forces:
        k1 = deriv(x, fk)
        k2 = deriv(x + 0.5 * dt * k1, fk)
        k3 = deriv(x + 0.5 * dt * k2, fk)
        k4 = deriv(x + dt * k3, fk)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        x[3:7] /= np.linalg.norm(x[3:7])
        path.append(x[:3])
    return np.array(path)


@pytest.mark.parametrize("period", [1e-3, 2e-3, None])
def test_zero_order_hold_replayed_open_loop(fast_circle, period):
    # Checks that a zero-order hold holds: the forces the closed loop records are constant between control instants
    # (a real test at Tc = 2 dt; at Tc = dt every step is an instant), and the plant's motion under them is an
    # open-loop RK4 of the public forward_dynamics with each step's recorded force held over the step
    # (_replay_open_loop).  Measured on x86-64: difference exactly 0 at Tc = 1 and 2 ms (the same operations), on an
    # 8.2 mm motion; the tolerance of 1e-12 m only allows another platform's libm, far below the control's drift.
    # The control (period None, the controller at every RK4 stage):
    # its forces change within a step, and the same replay drifts by 0.11 mm in these 100 ms (measured here).
    plant = P0.replace(rb=P0.rb * 1.001, mp=MP0 * 1.02)
    dt, n = 1e-3, 100
    r = simulate(fast_circle, plant, control_period=period, dt=dt, t_end=n * dt)
    assert r.ok
    f = r.forces[:n]
    if period is not None:
        k = round(period / dt)
        assert np.array_equal(f, np.repeat(f[::k], k, axis=0)[:n])  # held between control instants
    # the closed loop starts at rest (docs/conventions.md), at its recorded pose
    path = _replay_open_loop(plant, f, np.concatenate([r.position[0], r.quaternion[0], np.zeros(6)]), dt)
    assert np.abs(r.position[: n + 1] - r.position[0]).max() > 5e-3
    diff = np.abs(path - r.position[: n + 1]).max()
    if period is None:
        assert 5e-5 < diff < 5e-4
    else:
        assert diff < 1e-12


def test_rmse_forms_and_result_shapes(fast_circle):
    # Checks eq. (14): the literal form (1/6) sum_i sqrt(e_i^T e_i) equals the RMS form
    # (1/6) sum_i sqrt(mean_t e_i^2) times sqrt(n_t) (docs/conventions.md "Metric"), both recomputed here from the
    # error array; and the shapes of single vs batch results (SimulationResult docstring).
    single = simulate(fast_circle, mp_plant(1.02), t_end=0.2)
    batch = simulate(fast_circle, RobotParameters.stack([mp_plant(1.02), P0]), t_end=0.2)
    n_t = single.time.size
    assert n_t == 201 and single.time[0] == 0.0 and single.time[-1] == pytest.approx(0.2)
    e = single.error
    rms = np.mean(np.sqrt(np.mean(e**2, axis=0)))
    assert single.rmse() == pytest.approx(rms, rel=1e-14)
    assert single.rmse("literal") == pytest.approx(np.mean(np.sqrt(np.sum(e**2, axis=0))), rel=1e-14)
    assert single.rmse("literal") == pytest.approx(single.rmse() * math.sqrt(n_t), rel=1e-13)
    np.testing.assert_allclose(batch.rmse("literal"), batch.rmse() * math.sqrt(n_t), rtol=1e-13)
    with pytest.raises(ValueError, match="form = 'mean'"):
        single.rmse("mean")  # type: ignore[arg-type]
    # shapes
    assert not single.is_batch and batch.is_batch
    assert single.q_desired.shape == batch.q_desired.shape == (n_t, 6)
    assert single.error.shape == single.forces.shape == (n_t, 6)
    assert single.position.shape == (n_t, 3) and single.quaternion.shape == (n_t, 4)
    assert single.status.shape == () and isinstance(single.rmse(), float) and single.ok is True
    assert batch.error.shape == batch.forces.shape == (2, n_t, 6)
    assert batch.position.shape == (2, n_t, 3) and batch.quaternion.shape == (2, n_t, 4)
    assert batch.status.shape == batch.fail_time.shape == batch.rmse().shape == (2,)
    np.testing.assert_array_equal(batch.sample(0).error, single.error)
    np.testing.assert_allclose(single.q, single.q_desired - single.error, rtol=0, atol=0)
    nopose = simulate(fast_circle, t_end=0.2, record_pose=False)
    assert nopose.position is None and nopose.quaternion is None
    with pytest.raises(ValueError, match="record_pose"):
        nopose.workspace_error()


def test_to_xarray_netcdf_round_trip(fast_circle, tmp_path):
    # Checks to_xarray's content (dims sample/time/leg, values equal to the arrays) and that it survives a
    # NetCDF round trip with the h5netcdf engine unchanged, for a batch (including the NaN tail of a
    # diverged sample) and a single result.  Regression test: before commit 8cca5fd the bool attribute
    # stats["feedforward"] made h5netcdf raise CompatibilityError (bools are now stored as int).
    xr = pytest.importorskip("xarray")
    plants = RobotParameters.stack([mp_plant(1.02), mp_plant(200.0)])
    res = simulate(fast_circle, plants)
    ds = res.to_xarray()
    assert ds["error"].dims == ("sample", "time", "leg")
    np.testing.assert_array_equal(ds["error"].values, res.error)
    np.testing.assert_array_equal(ds["rmse"].values, res.rmse())
    np.testing.assert_array_equal(ds["time"].values, res.time)
    path = tmp_path / "sim.nc"
    ds.to_netcdf(path, engine="h5netcdf")
    back = xr.load_dataset(path, engine="h5netcdf")
    xr.testing.assert_identical(back, ds)
    assert back.attrs["feedforward"] == 1 and back.attrs["method"] == "rk4"
    single = simulate(fast_circle, t_end=0.05, feedforward=False).to_xarray()
    assert single["error"].dims == ("time", "leg") and single["status"].dims == ()
    single.to_netcdf(tmp_path / "one.nc", engine="h5netcdf")
    xr.testing.assert_identical(xr.load_dataset(tmp_path / "one.nc", engine="h5netcdf"), single)


# ---------------------------------------------------------------------------- failures
def test_diverged_sample_is_flagged_and_isolated(fast_circle):
    # Checks the failure flags: a plant with a platform 200x heavier than the controller believes loses
    # stability (an inertia underestimated by a factor a scales the loop to s^3 + (kd s^2 + kp s + ki)/a,
    # unstable for a > kd kp / ki = 9 by Routh-Hurwitz; measured: mp x50 stays 'ok', x100 diverges at
    # 0.667 s, x200 at 0.297 s).  Its error passes divergence_threshold = 0.05 m; it is flagged 'diverged'
    # with NaN outputs from fail_time on and finite errors (<= threshold) before, while the other samples
    # of the batch are bitwise equal to running them alone.
    plants = RobotParameters.stack([mp_plant(1.02), mp_plant(200.0), P0.replace(rb=0.29 * 1.001)])
    res = simulate(fast_circle, plants)
    assert res.status_names == ["ok", "diverged", "ok"]
    assert res.status[1] == su.Status.DIVERGED
    ft = res.fail_time[1]
    assert 0.0 < ft < fast_circle.t_end
    assert np.isnan(res.fail_time[[0, 2]]).all()
    after = res.time >= ft - 1e-12
    for arr in (res.error, res.forces, res.position, res.quaternion):
        assert np.isnan(arr[1, after]).all()
        assert np.isfinite(arr[1, ~after]).all()
    assert np.abs(res.error[1, ~after]).max() <= 0.05
    assert np.abs(res.error[1, ~after]).max() > 0.03  # it was heading out when flagged
    assert np.isnan(res.rmse()[1]) and np.isnan(res.peak_error()[1])
    assert res.stats["n_failed"] == 1
    for i in (0, 2):
        alone = simulate(fast_circle, plants.sample(i))
        np.testing.assert_array_equal(alone.error, res.error[i])
        np.testing.assert_array_equal(alone.forces, res.forces[i])


def test_divergence_threshold_is_applied(fast_circle):
    # Checks divergence_threshold is what flags a sample: the +2 % mp plant (peak error 1.8e-6 m) is 'ok'
    # with the default 0.05 m and 'diverged' with a threshold of 1e-6 m, its outputs NaN from then on.
    plant = mp_plant(1.02)
    assert simulate(fast_circle, plant).ok
    res = simulate(fast_circle, plant, divergence_threshold=1e-6)
    assert res.status_names == "diverged"
    k = int(np.argmax(res.time >= res.fail_time - 1e-12))
    assert np.isnan(res.error[k:]).all() and np.isfinite(res.error[:k]).all()
    assert np.abs(res.error[:k]).max() <= 1e-6


def test_scipy_flags_divergence_like_rk4(fast_circle):
    # Checks method="scipy" honours divergence_threshold as RK4 does (the docstring of simulate: "a sample
    # whose joint error exceeds this [m] is flagged diverged").  The 200x-mass plant exceeds 0.05 m at
    # t = 0.297 s with RK4; with DOP853 its error reaches 0.11 m by t = 0.45 s but status stays 'ok'.
    plant = mp_plant(200.0)
    rk = simulate(fast_circle, plant, t_end=0.45)
    assert rk.status_names == "diverged"
    sc = simulate(fast_circle, plant, t_end=0.45, method="scipy")
    assert sc.status_names == "diverged"
    assert abs(sc.fail_time - rk.fail_time) < 2e-3


@pytest.mark.parametrize(("kwargs", "pattern"), [
    ({"dt": 0.0}, r"dt = 0\.0 "),
    ({"dt": -1e-3}, r"dt = -0\.001 "),
    ({"dt": math.nan}, r"dt = nan "),
    ({"output_dt": 1.5e-3}, r"output_dt = 0\.0015 s must be a whole multiple of dt = 0\.001"),
    ({"output_dt": 5e-4}, r"output_dt = 0\.0005 s must be a whole multiple of dt = 0\.001"),
    ({"dt": 3e-4}, r"output_dt = 0\.001 s must be a whole multiple of dt = 0\.0003"),
    ({"controller_model": RobotParameters.stack([P0, P0])}, r"controller_model must be a single robot"),
    ({"t_end": -1.0}, r"t_end = -1\.0 "),
    ({"control_period": 1.5e-3}, r"control_period = 0\.0015 s must be a whole multiple of dt"),
    ({"divergence_threshold": 0.0}, r"divergence_threshold = 0\.0 "),
    ({"method": "euler"}, r"method = 'euler'"),
    ({"controller_pose": "measured"}, r"controller_pose = 'measured'"),
    ({"method": "scipy", "control_period": 2e-3}, r"control_period .* needs method='rk4'"),
])
def test_invalid_inputs_raise_naming_field_and_value(kwargs, pattern, fast_circle):
    # Checks input validation of simulate (its docstring): a ValueError whose message names the field and the
    # offending value (for a batch controller_model: the field and why).
    with pytest.raises(ValueError, match=pattern):
        simulate(fast_circle, **kwargs)


@pytest.mark.parametrize(("kwargs", "pattern"), [
    ({"dt": 0.0}, r"^SimulationOptions\.dt = 0\.0 is outside the allowed range \(0, inf\) s$"),
    ({"rtol": -1.0}, r"^SimulationOptions\.rtol = -1\.0 is outside the allowed range \(0, inf\)$"),
    ({"fk_tol": "tiny"}, r"^SimulationOptions\.fk_tol = 'tiny' is not a number; allowed range \(0, inf\) m$"),
    ({"output_dt": 1.5e-3}, r"^SimulationOptions\.output_dt = 0\.0015 s must be a whole multiple of dt = 0\.001 s$"),
    ({"method": "euler"}, r"^SimulationOptions\.method = 'euler' is not one of 'rk4', 'scipy'$"),
    ({"controller_pose": "measured"}, r"^SimulationOptions\.controller_pose = 'measured' is not one of 'estimated', 'true'$"),
    ({"feedforward": "yes"}, r"^SimulationOptions\.feedforward = 'yes' must be True or False$"),
    ({"control_period": 1.5e-3}, r"^SimulationOptions\.control_period = 0\.0015 s must be a whole multiple of dt"),
    ({"method": "scipy", "control_period": 2e-3}, r"control_period \(zero-order hold\) needs method='rk4'"),
])
def test_options_are_validated_at_construction(kwargs, pattern):
    # Checks SimulationOptions' docstring: a field outside its range is refused when the options are built
    # (before any simulation), naming the field as written, the value and the allowed range or choices.
    with pytest.raises(ValueError, match=pattern):
        su.SimulationOptions(**kwargs)


def test_keyword_shorthand_is_the_options_object(fast_circle):
    # Checks simulate's docstring: fields given as keywords are SimulationOptions fields (alone, or changing the
    # options passed), bit for bit the same run; any other keyword is a TypeError that suggests the field.
    plant = mp_plant(1.02)
    opts = su.SimulationOptions(dt=5e-4, output_dt=2e-3, feedforward=False)
    a = simulate(fast_circle, plant, t_end=0.1, options=opts)
    b = simulate(fast_circle, plant, t_end=0.1, dt=5e-4, output_dt=2e-3, feedforward=False)
    c = simulate(fast_circle, plant, t_end=0.1, options=su.SimulationOptions(dt=5e-4, feedforward=False),
                 output_dt=2e-3)
    for other in (b, c):
        np.testing.assert_array_equal(other.error, a.error)
        np.testing.assert_array_equal(other.forces, a.forces)
    assert a.stats["dt"] == 5e-4 and a.stats["output_dt"] == 2e-3 and a.stats["feedforward"] is False
    with pytest.raises(TypeError, match=r"SimulationOptions has no field 'dtt'; did you mean 'dt'\?"):
        simulate(fast_circle, plant, dtt=1e-3)
    with pytest.raises(TypeError, match=r"options must be a SimulationOptions, got dict"):
        simulate(fast_circle, plant, options={"dt": 1e-3})


def test_one_home_of_the_simulation_defaults():
    # Checks that a study's defaults ([simulation] and the control law of [controller]) are SimulationOptions'
    # defaults, which are simulate's (DEFAULT_DT, docs/conventions.md "Integration and output": dt = 1 ms).
    assert su.Study().simulation_options == su.SimulationOptions()
    assert su.SimulationOptions().dt == su.DEFAULT_DT == 1e-3


def test_workspace_violation_refused_before_simulating(monkeypatch):
    # Checks that a trajectory leaving the nominal workspace (a 0.4 m circle: leg 6 exceeds 1.4 x the home
    # length 0.53247 m, the default range of check_workspace) raises WorkspaceError naming the time and the
    # leg, before the integrator is called (the compiled driver is replaced by a trap).
    from stewart_uq import _closedloop

    def trap(*args, **kwargs):
        raise AssertionError("the integrator ran")

    monkeypatch.setattr(_closedloop, "simulate", SimpleNamespace(run=trap))
    big = Circle(vmax=1.0, radius=0.4)
    with pytest.raises(WorkspaceError, match=r"leg \d is .* m long at t = .* s") as info:
        simulate(big)
    assert info.value.kind == "leg_length" and info.value.leg in range(1, 7)
    assert 0.0 < info.value.time < big.duration
    # the same violation as check_workspace on the nominal robot reports
    with pytest.raises(WorkspaceError) as direct:
        su.check_workspace(big, P0, np.linspace(0.0, big.t_end, 2001))
    assert direct.value.leg == info.value.leg
    assert abs(direct.value.time - info.value.time) < 2e-3
