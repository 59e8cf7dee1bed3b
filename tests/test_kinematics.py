"""Tests of stewart_uq.geometry and stewart_uq.kinematics.

References: the paper (docs/paper.md) eq. (1) (attachment points), eq. (3) (Jacobian), Table 1
(parameters); docs/conventions.md "Geometry", "Bodies" (home pose, l0 = 0.53247 m,
mp = 4.880 kg, solid cylinders, members from the robot's own l0) and "Per-leg kinematics".
Derivatives are checked against 8th-order central finite differences (FD) of the package's own
position-level outputs, or of the independent leg vectors of tests/_reference_dynamics.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from _reference_dynamics import RefRobot, SinesMotion, expso3, fd8, legs
from stewart_uq import RobotParameters, geometry, kinematics
from stewart_uq.kinematics import FKStatus

PAPER = RobotParameters.paper()
P0 = np.array([0.0, 0.0, 0.5])
E3 = np.eye(3)

# 8th-order central second-derivative weights at offsets -4..4 (Fornberg)
FD8_2 = np.array([-1 / 560, 8 / 315, -1 / 5, 8 / 5, -205 / 72, 8 / 5, -1 / 5, 8 / 315, -1 / 560])


def fd8_2(fun, t0, h):
    return sum(c * np.asarray(fun(t0 + k * h)) for c, k in zip(FD8_2, range(-4, 5), strict=True)) / h**2


def random_poses(rng, n, dp=0.04, dphi=0.15):
    """Workspace poses within dp [m] and a rotation vector of norm < dphi [rad] of home."""
    p = P0 + rng.uniform(-dp, dp, (n, 3))
    phi = rng.normal(size=(n, 3))
    phi *= (dphi * rng.uniform(0, 1, (n, 1)) ** (1 / 3)) / np.linalg.norm(phi, axis=1, keepdims=True)
    return p, expso3(phi)


# ================================================================================== geometry
def test_attachment_angles_table1():
    # Paper eq. (1) with Table 1 (phi_b = 32 deg, phi_p = 110 deg); the angle lists are docs/conventions.md "Geometry".
    b = geometry.base_points(PAPER)
    pp = geometry.platform_points(PAPER)
    psi = np.degrees(np.arctan2(b[:, 1], b[:, 0])) % 360
    Psi = np.degrees(np.arctan2(pp[:, 1], pp[:, 0])) % 360
    np.testing.assert_allclose(psi, [44, 76, 164, 196, 284, 316], atol=1e-12)
    np.testing.assert_allclose(Psi, [5, 115, 125, 235, 245, 355], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(b, axis=1), 0.29, rtol=1e-15)  # rb, Table 1
    np.testing.assert_allclose(np.linalg.norm(pp, axis=1), 0.24, rtol=1e-15)  # rp, Table 1
    assert np.all(b[:, 2] == 0) and np.all(pp[:, 2] == 0)  # coplanar point sets (paper sec. 2.1)


def test_home_leg_length():
    # docs/conventions.md: at p0 = [0, 0, 0.5], R = I all legs are l0 = 0.53247 m.  Independent closed form: the
    # in-plane distance of B_1 (44 deg, r 0.29) and P_1 (5 deg, r 0.24) by the law of cosines.
    l0 = math.sqrt(0.5**2 + 0.24**2 + 0.29**2 - 2 * 0.24 * 0.29 * math.cos(math.radians(39.0)))
    assert round(l0, 5) == 0.53247
    p, R = kinematics.home_pose(PAPER)
    np.testing.assert_array_equal(p, P0)
    np.testing.assert_array_equal(R, E3)
    np.testing.assert_allclose(kinematics.leg_lengths(PAPER, p, R), l0, rtol=1e-14)
    assert geometry.home_leg_length(PAPER) == pytest.approx(l0, rel=1e-14)


def test_platform_mass_and_cylinder_inertias():
    # docs/conventions.md "Bodies": solid cylinder radius rp = 0.24, thickness hp = 0.01, rho_p = 2697 (Table 1):
    # mp = rho_p pi rp^2 hp = 4.880 kg, Ixx = Iyy = mp (3 rp^2 + hp^2) / 12, Izz = mp rp^2 / 2.
    # Members (docs/conventions.md "Formulation of the dynamics"): lengths s l0 and (1 - s) l0, radii 0.03, rho_l = 7874, centre
    # of mass at mid-length, transverse inertia m (3 r^2 + L^2) / 12 about it.
    ip = geometry.inertial_properties(PAPER)
    mp = 2697 * math.pi * 0.24**2 * 0.01
    assert round(mp, 3) == 4.880 and ip.mp == pytest.approx(mp, rel=1e-15)
    np.testing.assert_allclose(
        ip.platform_inertia, [mp * (3 * 0.24**2 + 0.01**2) / 12] * 2 + [mp * 0.24**2 / 2], rtol=1e-15
    )
    l0 = math.sqrt(0.5**2 + 0.24**2 + 0.29**2 - 2 * 0.24 * 0.29 * math.cos(math.radians(39.0)))  # home legs
    L = 0.5 * l0
    m = 7874 * math.pi * 0.03**2 * L
    assert ip.len_lower == pytest.approx(L, rel=1e-14) and ip.len_upper == pytest.approx(L, rel=1e-14)
    assert ip.m_lower == pytest.approx(m, rel=1e-14) and ip.m_upper == pytest.approx(m, rel=1e-14)
    assert round(ip.m_lower, 4) == 5.9272  # kg, each member
    assert ip.c_lower == pytest.approx(L / 2, rel=1e-14) and ip.c_upper == pytest.approx(L / 2, rel=1e-14)
    assert ip.i_lower == pytest.approx(m * (3 * 0.03**2 + L**2) / 12, rel=1e-14)
    assert ip.i_upper == pytest.approx(m * (3 * 0.03**2 + L**2) / 12, rel=1e-14)


def test_inertia_follows_each_robots_own_geometry_and_mp_scaling():
    # docs/conventions.md: a perturbed robot's members come from its own home leg length; a given mp scales the
    # platform inertia by mp / (rho_p pi rp^2 hp).  Reference: the independent RefRobot rebuild.
    batch = RobotParameters(rb=[0.28, 0.29, 0.30], s=[0.4, 0.5, 0.6], phi_p=np.radians([100, 110, 118]),
                            mp=[4.0, 6.0, 8.0])
    ip = geometry.inertial_properties(batch)
    for i in range(3):
        ref = RefRobot.from_params(batch[i])
        np.testing.assert_allclose(
            [ip.mp[i], ip.m_lower[i], ip.c_lower[i], ip.i_lower[i], ip.m_upper[i], ip.c_upper[i], ip.i_upper[i]],
            [ref.mp, ref.m1, ref.c1, ref.I1n, ref.m2, ref.c2, ref.I2n], rtol=1e-13)
        np.testing.assert_allclose(ip.platform_inertia[i], ref.Ip, rtol=1e-13)
    cyl = geometry.inertial_properties(PAPER)
    doubled = geometry.inertial_properties(PAPER.replace(mp=2 * cyl.mp))
    np.testing.assert_allclose(doubled.platform_inertia, 2 * cyl.platform_inertia, rtol=1e-15)


# ================================================================================== inverse kinematics
def test_leg_lengths_against_independent_rebuild():
    # q_i = |p + R p_i - b_i| (docs/conventions.md) against tests/_reference_dynamics.legs built from eq. (1) anew,
    # for a perturbed robot and random poses.
    prm = PAPER.replace(rb=0.3, phi_b=math.radians(30), rp=0.25, phi_p=math.radians(100))
    rob = RefRobot.from_params(prm)
    p, R = random_poses(np.random.default_rng(0), 20)
    q = kinematics.leg_lengths(prm, p, R)
    np.testing.assert_allclose(q, np.array([legs(rob, p[k], R[k])[2] for k in range(20)]), rtol=1e-14)


def test_jacobian_against_finite_differences():
    # qdot = J^T [v; w] (paper eq. 3, docs/conventions.md): column i of J is the gradient of l_i with respect to a
    # translation of p and a base-frame rotation R -> exp([dphi]x) R; 8th-order central FD, h = 1e-3.
    rng = np.random.default_rng(1)
    p, R = random_poses(rng, 10)
    J = kinematics.jacobian(PAPER, p, R)
    worst = 0.0
    for k in range(10):
        Jfd = np.empty((6, 6))
        for j in range(6):
            e = np.zeros(6)
            e[j] = 1.0
            Jfd[j] = fd8(lambda h, e=e, k=k: kinematics.leg_lengths(PAPER, p[k] + h * e[:3],
                                                                     expso3(h * e[3:]) @ R[k]), 0.0, 1e-3)
        worst = max(worst, np.max(np.abs(J[k] - Jfd)))
    assert worst < 1e-11
    # the paper's closed form [s_i; P_i x s_i]
    s = legs(RefRobot.from_params(PAPER), p[0], R[0])[3]
    Pw = (R[0] @ geometry.platform_points(PAPER).T).T
    np.testing.assert_allclose(J[0], np.vstack([s.T, np.cross(Pw, s).T]), atol=1e-15)


# ================================================================================== forward kinematics
@settings(max_examples=60, deadline=None)
@given(
    dp=st.lists(st.floats(-0.04, 0.04), min_size=3, max_size=3),
    phi=st.lists(st.floats(-0.09, 0.09), min_size=3, max_size=3),  # |phi| <= 0.156 rad
)
def test_forward_kinematics_roundtrip(dp, phi):
    # Property: forward_kinematics(leg_lengths(x)) == x for workspace poses within 4 cm and ~0.15 rad
    # of home, from the default home guess (Newton-Raphson, docs/conventions.md "Controller").
    p = P0 + np.array(dp)
    R = expso3(np.array(phi))
    fk = kinematics.forward_kinematics(PAPER, kinematics.leg_lengths(PAPER, p, R))
    assert fk.status == FKStatus.OK and fk.ok
    assert fk.residual <= 1e-12 and fk.iterations <= 8
    np.testing.assert_allclose(fk.p, p, atol=1e-11)
    np.testing.assert_allclose(fk.R, R, atol=1e-11)


def test_forward_kinematics_batch_and_warm_start():
    # The batched FK solves every sample; a warm start at the answer converges in 0 or 1 step
    # (residual already at rounding level).
    rng = np.random.default_rng(2)
    p, R = random_poses(rng, 100)  # SIMD blocks of 8 (threads: tests/test_lanes.py, tests/test_threads.py)
    q = kinematics.leg_lengths(PAPER, p, R)
    fk = kinematics.forward_kinematics(PAPER, q)
    assert fk.p.shape == (100, 3) and fk.R.shape == (100, 3, 3) and fk.status.shape == (100,)
    assert np.all(fk.ok)
    np.testing.assert_allclose(fk.p, p, atol=1e-11)
    np.testing.assert_allclose(fk.R, R, atol=1e-11)
    warm = kinematics.forward_kinematics(PAPER, q, guess=(p, R))
    assert np.all(warm.ok) and np.all(warm.iterations <= 1)


@pytest.mark.parametrize(
    "q",
    [np.full(6, 0.01), np.full(6, 0.05), np.array([0.5] * 5 + [2.0]), np.full(6, -0.5)],
    ids=["all-0.01m", "all-0.05m", "one-leg-2m", "negative"],
)
def test_forward_kinematics_unreachable(q):
    # Failure reporting (kinematics.forward_kinematics docstring): leg lengths no pose can produce (legs
    # shorter than |b_i - P_i| allows, or violating the triangle inequality between legs) give a
    # non-OK status and a NaN pose, never a silently wrong one; raise_on_failure raises.
    fk = kinematics.forward_kinematics(PAPER, q)
    assert fk.status != FKStatus.OK and not fk.ok
    assert np.all(np.isnan(fk.p)) and np.all(np.isnan(fk.R))
    assert fk.residual > 1e-3
    with pytest.raises(RuntimeError, match="forward_kinematics failed for 1 of 1 samples"):
        kinematics.forward_kinematics(PAPER, q, raise_on_failure=True)


def test_forward_kinematics_never_returns_a_wrong_pose():
    # Property over random leg lengths in [0.01, 2] m (most unreachable; all 10 m is reachable by a pure
    # heave to z = sqrt(100 - d^2)): every sample is either OK with leg_lengths(pose) == q, or NaN.
    rng = np.random.default_rng(3)
    q = np.vstack([rng.uniform(0.01, 2.0, (300, 6)), rng.uniform(0.45, 0.6, (100, 6)), np.full((1, 6), 10.0)])
    fk = kinematics.forward_kinematics(PAPER, q)
    ok = fk.ok
    assert np.isnan(fk.p[~ok]).all() and np.isnan(fk.R[~ok]).all()
    np.testing.assert_allclose(kinematics.leg_lengths(PAPER, fk.p[ok], fk.R[ok]), q[ok], atol=1e-11)
    assert ok[-1]  # 10 m: reachable
    d2 = np.sum((geometry.platform_points(PAPER)[0] - geometry.base_points(PAPER)[0]) ** 2)
    np.testing.assert_allclose(fk.p[-1], [0, 0, math.sqrt(100 - d2)], atol=1e-12)


@pytest.mark.parametrize("which", ["all", "one"])
def test_forward_kinematics_nan_leg_lengths_are_flagged(which):
    # Failure reporting: NaN leg lengths cannot be solved and must give a non-OK status and a NaN pose.
    # Regression (fixed in _kernels.fk_newton): `res = max(res, abs(r[k]))` ignored a NaN residual,
    # so q = [nan]*6, or the home lengths with one of them NaN, reported status OK with the home guess.
    q = kinematics.leg_lengths(PAPER, P0, E3)
    q = np.full(6, np.nan) if which == "all" else np.r_[q[:5], np.nan]
    fk = kinematics.forward_kinematics(PAPER, q)
    assert fk.status != FKStatus.OK
    assert np.all(np.isnan(fk.p))


def test_forward_kinematics_argument_validation():
    # tol and max_iter are checked (message names the argument, its value and the range).
    q = kinematics.leg_lengths(PAPER, P0, E3)
    with pytest.raises(ValueError, match=r"tol = 0\.0 is outside the allowed range \(0, inf\)"):
        kinematics.forward_kinematics(PAPER, q, tol=0.0)
    with pytest.raises(ValueError, match=r"max_iter = 0 is outside the allowed range \[1, inf\)"):
        kinematics.forward_kinematics(PAPER, q, max_iter=0)
    with pytest.raises(ValueError, match=r"q: expected trailing shape \(6,\)"):
        kinematics.forward_kinematics(PAPER, q[:5])


# ================================================================================== leg rates and accelerations
@pytest.mark.parametrize("seed", [4, 5])
def test_leg_rates_and_accelerations_against_finite_differences(seed):
    # Along a smooth motion (sums of sines, analytic twist; tests/_reference_dynamics.SinesMotion):
    # ldot = d q/dt and lddot = d^2 q/dt^2 (8th-order FD of leg_lengths, h = 1e-3 s); the leg angular
    # velocity w_i = s_i x ds_i/dt (no spin, docs/conventions.md) and dw_i = s_i x d^2 s_i/dt^2, with s_i(t) from
    # the independent rebuild.  Also ldot = J^T [v; w] and lddot = J^T [a; dw] + u (docs/conventions.md).
    prm = PAPER.replace(rb=0.3, phi_p=math.radians(105))
    rob = RefRobot.from_params(prm)
    mo = SinesMotion(np.random.default_rng(seed), P0, amp_p=0.04, amp_r=0.15)
    t = np.linspace(0.0, 1.0, 21)
    p, R, v, w, a, dw = mo(t)
    lm = kinematics.leg_motion(prm, p, R, v, w, a, dw)

    def q_of(tt):
        return kinematics.leg_lengths(prm, *mo(tt)[:2])

    def s_of(tt):
        pp, RR = mo(tt)[:2]
        return np.stack([legs(rob, pp[k], RR[k])[3] for k in range(pp.shape[0])])

    h = 1e-3
    np.testing.assert_allclose(lm.qdot, fd8(q_of, t, h), atol=1e-11)
    np.testing.assert_allclose(lm.qddot, fd8_2(q_of, t, h), atol=2e-9)
    s = s_of(t)
    np.testing.assert_allclose(lm.w_leg, np.cross(s, fd8(s_of, t, h)), atol=1e-10)
    np.testing.assert_allclose(lm.dw_leg, np.cross(s, fd8_2(s_of, t, h)), atol=5e-9)
    np.testing.assert_allclose(np.sum(lm.w_leg * s, axis=-1), 0.0, atol=1e-15)  # no spin
    # API consistency
    J = kinematics.jacobian(prm, p, R)
    np.testing.assert_allclose(lm.qdot, np.einsum("nji,nj->ni", J, np.hstack([v, w])), atol=1e-14)
    np.testing.assert_array_equal(kinematics.leg_rates(prm, p, R, v, w), lm.qdot)
    np.testing.assert_array_equal(kinematics.leg_accelerations(prm, p, R, v, w, a, dw), lm.qddot)
    rates_only = kinematics.leg_motion(prm, p, R, v, w)
    assert rates_only.qddot is None and rates_only.dw_leg is None
    np.testing.assert_array_equal(rates_only.w_leg, lm.w_leg)


# ================================================================================== batching and shapes
def test_kinematics_shapes_and_broadcasting():
    # Documented shapes (kinematics module docstring, _batch.flat_inputs): one robot and one pose -> (6,);
    # n poses -> (n, 6); a batch of n robots broadcasts as a leading axis (n,), so poses (m, 1, 3)
    # give (m, n, 6); the Jacobian adds (6, 6), leg angular velocities (6, 3).
    batch = RobotParameters(rb=[0.28, 0.29, 0.30, 0.31])
    p, R = random_poses(np.random.default_rng(6), 5)
    assert kinematics.leg_lengths(PAPER, P0, E3).shape == (6,)
    assert kinematics.leg_lengths(PAPER, p, R).shape == (5, 6)
    assert kinematics.leg_lengths(PAPER, p, E3).shape == (5, 6)  # R broadcast
    assert kinematics.leg_lengths(batch, P0, E3).shape == (4, 6)
    out = kinematics.leg_lengths(batch, p[:, None, :], R[:, None])
    assert out.shape == (5, 4, 6)
    assert kinematics.jacobian(batch, p[:, None, :], R[:, None]).shape == (5, 4, 6, 6)
    lm = kinematics.leg_motion(batch, p[:, None, :], R[:, None], np.ones(3), np.ones(3), np.ones(3), np.ones(3))
    assert lm.qdot.shape == (5, 4, 6) and lm.w_leg.shape == (5, 4, 6, 3) and lm.dw_leg.shape == (5, 4, 6, 3)
    fk = kinematics.forward_kinematics(batch, out)
    assert fk.p.shape == (5, 4, 3) and fk.R.shape == (5, 4, 3, 3) and fk.status.shape == (5, 4)
    assert kinematics.leg_lengths(PAPER, np.zeros((0, 3)), E3).shape == (0, 6)
    # per-sample equality: robot j of the batch with pose k
    for j in range(4):
        for k in range(5):
            np.testing.assert_array_equal(out[k, j], kinematics.leg_lengths(batch[j], p[k], R[k]))
    np.testing.assert_allclose(fk.p, np.broadcast_to(p[:, None, :], (5, 4, 3)), atol=1e-11)


def test_kinematics_bad_shapes_raise():
    # Bad trailing shapes and leading shapes that do not broadcast (with each other or the robot batch)
    # raise ValueError naming the argument.
    batch = RobotParameters(rb=[0.28, 0.29, 0.30])
    with pytest.raises(ValueError, match=r"p: expected trailing shape \(3,\)"):
        kinematics.leg_lengths(PAPER, np.zeros(2), E3)
    with pytest.raises(ValueError, match=r"R: expected trailing shape \(3, 3\)"):
        kinematics.leg_lengths(PAPER, P0, np.eye(2))
    with pytest.raises(ValueError, match="robot batch"):
        kinematics.leg_lengths(batch, np.tile(P0, (4, 1)), E3)
    with pytest.raises(ValueError, match="cannot broadcast"):
        kinematics.jacobian(PAPER, np.tile(P0, (2, 1)), np.tile(E3, (3, 1, 1)))
    with pytest.raises(ValueError, match=r"w: expected trailing shape \(3,\)"):
        kinematics.leg_rates(PAPER, P0, E3, np.zeros(3), np.zeros(4))
