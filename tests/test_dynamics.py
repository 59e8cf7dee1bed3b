"""Validation of stewart_uq.dynamics (closed-form Newton-Euler, docs/conventions.md) by independent means.

References
----------
* docs/conventions.md: conventions, bodies (solid cylinders, members from the home leg length, no leg spin),
  viscous friction, "J f = M [a; dw] + eta", joint space "A = J^-1 M J^-T, h = J^-1 [eta - M J^-T u]",
  static check 70.419 N per leg at home.
* The paper (docs/paper.md) eqs. (3)-(4) and Table 1.
* tests/_reference_dynamics.py: an independent rebuild of the robot (no stewart_uq kinematics or
  dynamics) with Kane's equations (principle of virtual power), explicit energies and a Pinocchio tree.
* Pinocchio (optional, PyPI ``pin``): Carpentier et al., "The Pinocchio C++ library", SII 2019.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from _reference_dynamics import (
    RefRobot,
    SinesMotion,
    body_configuration,
    body_inertias,
    body_masses,
    body_velocities,
    build_pinocchio_model,
    energy,
    expso3,
    fd8,
    kane_generalized_force,
    kane_inverse_dynamics,
    partial_velocities,
    pinocchio_generalized_force,
    potential_gradient,
    quadratic_path,
    random_states,
    reference_jacobian,
    rel_err,
    rot_z,
)
from stewart_uq import RobotParameters, dynamics, kinematics

PAPER = RobotParameters.paper()
NO_FRICTION = PAPER.replace(cu=0.0, cp=0.0, cs=0.0)
#: A robot far from Table 1 (geometry, member split, leg radii, given mp, strong friction) so that
#: no term hides behind the symmetry of the nominal robot (s = 0.5, equal members).
PERTURBED = PAPER.replace(rp=0.25, phi_p=math.radians(100), rb=0.31, phi_b=math.radians(40), s=0.3,
                          r_leg_u=0.02, r_leg_d=0.035, mp=7.5, cu=0.5, cp=2.0, cs=0.8, z0=0.55)
P0 = np.array([0.0, 0.0, 0.5])
Z3 = np.zeros(3)
E3 = np.eye(3)


# ================================================================================== internal consistency
@pytest.mark.parametrize("prm", [PAPER, PERTURBED], ids=["paper", "perturbed"])
def test_forward_and_inverse_dynamics_are_inverses(prm):
    # forward_dynamics(inverse_dynamics(x, xdot, acc)) == acc and back, on 200 random states (docs/conventions.md:
    # [a; dw] = M^-1 (J f - eta)); random forces of +-300 N for the f -> acc -> f direction.
    rng = np.random.default_rng(10)
    p, R, v, w, a, dw = random_states(rng, 200, z0=float(prm.z0))
    f = dynamics.inverse_dynamics(prm, p, R, v, w, a, dw)
    a2, dw2 = dynamics.forward_dynamics(prm, p, R, v, w, f)
    assert rel_err(np.hstack([a2, dw2]), np.hstack([a, dw])) < 1e-11
    f_rand = rng.uniform(-300, 300, (200, 6))
    a3, dw3 = dynamics.forward_dynamics(prm, p, R, v, w, f_rand)
    assert rel_err(dynamics.inverse_dynamics(prm, p, R, v, w, a3, dw3), f_rand) < 1e-11


def test_mass_matrix_spd_and_affine_structure():
    # docs/conventions.md: J f = M(x) [a; dw] + eta(x, xdot) with M symmetric positive definite and depending on the
    # pose only; eta = J f at zero acceleration; column k of M = J f(e_k) - eta.
    rng = np.random.default_rng(11)
    p, R, v, w, a, dw = random_states(rng, 50)
    M, eta, _u, J = dynamics.model_terms(PERTURBED.replace(z0=0.5), p, R, v, w)
    prm = PERTURBED.replace(z0=0.5)
    np.testing.assert_array_equal(M, np.swapaxes(M, -1, -2))
    assert np.all(np.linalg.eigvalsh(M) > 0)
    np.testing.assert_allclose(dynamics.mass_matrix(prm, p, R), M, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(dynamics.bias(prm, p, R, v, w), eta, rtol=1e-14, atol=1e-12)
    np.testing.assert_allclose(J, kinematics.jacobian(prm, p, R), atol=0)
    f0 = dynamics.inverse_dynamics(prm, p, R, v, w, Z3, Z3)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", J, f0), eta, rtol=1e-12, atol=1e-10)
    f = dynamics.inverse_dynamics(prm, p, R, v, w, a, dw)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", J, f),
                               np.einsum("nij,nj->ni", M, np.hstack([a, dw])) + eta, rtol=1e-11, atol=1e-9)
    for k in range(6):
        acc = np.zeros(6)
        acc[k] = 1.0
        fk = dynamics.inverse_dynamics(prm, p, R, v, w, acc[:3], acc[3:])
        np.testing.assert_allclose(np.einsum("nij,nj->ni", J, fk) - eta, M[:, :, k], rtol=1e-10, atol=1e-10)


def test_singular_pose_gives_nan_forces():
    # At the Fichter singularity of the symmetric 6-6 platform (home rotated by 90 deg about z, cond(J)
    # ~ 3e16) inverse_dynamics returns NaN (docstring), forward_dynamics stays finite (M is SPD).
    R = rot_z(math.pi / 2)
    assert np.linalg.cond(kinematics.jacobian(PAPER, P0, R)) > 1e14
    assert np.all(np.isnan(dynamics.inverse_dynamics(PAPER, P0, R, Z3, Z3, Z3, Z3)))
    a, dw = dynamics.forward_dynamics(PAPER, P0, R, Z3, Z3, np.full(6, 70.0))
    assert np.all(np.isfinite(a)) and np.all(np.isfinite(dw))


# ================================================================================== statics
def test_statics_at_home_by_virtual_work():
    # docs/conventions.md static check: every actuator force is 70.419 N at home (Table 1).  Derived independently:
    # (1) virtual work: J f = dV/dx with V the gravity potential of the 13 bodies (independent rebuild)
    #     differentiated by complex step w.r.t. translation and base-frame rotation, J by complex step;
    # (2) by hand: a virtual heave dz with all f_i equal (symmetry) gives 6 f s_z = dV/dz,
    #     dV/dz = g [mp + 6 m2 + 6 (m1 c1 - m2 c2)(1 - s_z^2) / l0], s_z = z0 / l0.
    rob = RefRobot.from_params(PAPER)
    f_vw = np.linalg.solve(reference_jacobian(rob, P0, E3), potential_gradient(rob, P0, E3))
    l0 = float(np.linalg.norm(P0 + rob.pp[0] - rob.b[0]))
    sz = 0.5 / l0
    f_hand = rob.g / (6 * sz) * (rob.mp + 6 * rob.m2 + 6 * (rob.m1 * rob.c1 - rob.m2 * rob.c2) * (1 - sz**2) / l0)
    np.testing.assert_allclose(f_vw, f_hand, rtol=1e-13)
    assert round(f_hand, 3) == 70.419
    f = dynamics.inverse_dynamics(PAPER, P0, E3, Z3, Z3, Z3, Z3)
    np.testing.assert_allclose(f, f_vw, rtol=1e-13)
    # the same on a perturbed robot at a tilted, shifted pose (virtual work only)
    rob2 = RefRobot.from_params(PERTURBED)
    p, R = np.array([0.02, -0.01, 0.56]), expso3(np.array([0.05, -0.1, 0.08]))
    f2 = np.linalg.solve(reference_jacobian(rob2, p, R), potential_gradient(rob2, p, R))
    np.testing.assert_allclose(dynamics.inverse_dynamics(PERTURBED, p, R, Z3, Z3, Z3, Z3), f2, rtol=1e-12)


# ================================================================================== power balance
@pytest.mark.parametrize(
    ("prm", "seed"),
    [(PAPER, 20), (NO_FRICTION, 21), (PAPER.replace(cu=2.0, cp=10.0, cs=3.0), 22), (PERTURBED, 23)],
    ids=["table1-friction", "no-friction", "strong-friction", "perturbed"],
)
def test_power_balance_along_smooth_motions(prm, seed):
    # Energy theorem: sum_i f_i ldot_i = d(T + V)/dt + D along p(t), R(t) from sums of sines (1-4 Hz,
    # +-4 cm, +-0.15 rad; analytic twist and acceleration), with f from inverse_dynamics.  T, V and D
    # come from explicit body velocities (tests/_reference_dynamics.energy: platform 1/2 mp |v|^2 +
    # 1/2 w.I_p w, members 1/2 m |v_c|^2 + 1/2 I_n |w_leg|^2, heights of the 13 centres of mass;
    # D = sum cu |w_i|^2 + cp ldot_i^2 + cs |w_i - w|^2); d/dt by an 8th-order central difference
    # (h = 1e-3 s).  Measured residual 2e-13 .. 7e-13 of the peak power.
    rob = RefRobot.from_params(prm)
    mo = SinesMotion(np.random.default_rng(seed), [0.0, 0.0, float(prm.z0)], amp_p=0.04, amp_r=0.15)
    t = np.linspace(0.0, 1.0, 101)
    p, R, v, w, a, dw = mo(t)
    f = dynamics.inverse_dynamics(prm, p, R, v, w, a, dw)
    T, _V, D, ldot = energy(rob, p, R, v, w)
    power = np.sum(f * ldot, axis=-1)

    def total_energy(tt):
        s = mo(tt)
        e = energy(rob, *s[:4])
        return e[0] + e[1]

    residual = power - fd8(total_energy, t, 1e-3) - D
    assert np.max(np.abs(residual)) < 1e-9 * np.max(np.abs(power))
    # the friction forces alone dissipate exactly D: sum (f - f_nofriction) ldot = D
    if prm.cu + prm.cp + prm.cs > 0:
        f0 = dynamics.inverse_dynamics(prm.replace(cu=0.0, cp=0.0, cs=0.0), p, R, v, w, a, dw)
        np.testing.assert_allclose(np.sum((f - f0) * ldot, axis=-1), D, rtol=1e-9, atol=1e-12 * np.max(D))
    # the explicit body velocities agree with the complex-step ones of the reference (T two ways)
    m = body_masses(rob)
    for k in (0, 50, 100):
        path = quadratic_path(p[k], R[k], v[k], w[k], a[k], dw[k])
        vc, om, _ = body_velocities(rob, path, 0.0)
        _, _, s, _ = body_configuration(rob, p[k], R[k])
        Ib = body_inertias(rob, R[k], s)
        T2 = 0.5 * np.sum(m * np.sum(vc * vc, -1)) + 0.5 * np.einsum("bi,bij,bj->", om, Ib, om)
        assert T2 == pytest.approx(T[k], rel=1e-13)


# ================================================================================== independent formulation
@pytest.mark.parametrize("prm", [PAPER, NO_FRICTION, PERTURBED], ids=["paper", "no-friction", "perturbed"])
def test_inverse_dynamics_against_kane_reference(prm):
    # Kane / virtual power (tests/_reference_dynamics.kane_generalized_force): J f = sum over the 13
    # bodies of V_b^T m_b (a_b - g) + Omega_b^T (I_b alpha_b + w_b x I_b w_b) + dD/dnu, with the body
    # kinematics rebuilt from the pose, partial velocities and velocities by complex step and
    # accelerations by an 8th-order FD.  No stewart_uq dynamics is used.  Measured: 1e-14 relative.
    rob = RefRobot.from_params(prm)
    rng = np.random.default_rng(30)
    p, R, v, w, a, dw = random_states(rng, 12, z0=float(prm.z0))
    f = dynamics.inverse_dynamics(prm, p, R, v, w, a, dw)
    f_ref = np.array([kane_inverse_dynamics(rob, p[k], R[k], v[k], w[k], a[k], dw[k]) for k in range(12)])
    assert rel_err(f, f_ref) < 1e-11
    # and the reference Jacobian equals the package's
    _, J_ref = kane_generalized_force(rob, p[0], R[0], v[0], w[0], a[0], dw[0])
    np.testing.assert_allclose(kinematics.jacobian(prm, p[0], R[0]), J_ref, atol=1e-14)


def test_mass_matrix_against_kane_generalized_inertia():
    # Kane's generalised mass matrix M = sum_b m_b V_b^T V_b + Omega_b^T I_b Omega_b from the partial
    # velocities of the independent rebuild (complex step; no finite differences at all) equals
    # mass_matrix.  Measured: ~1e-15 relative.
    for prm in (PAPER, PERTURBED):
        rob = RefRobot.from_params(prm)
        p, R, *_ = random_states(np.random.default_rng(31), 5, z0=float(prm.z0))
        M = dynamics.mass_matrix(prm, p, R)
        for k in range(5):
            V, Om, _ = partial_velocities(rob, p[k], R[k])
            _, _, s, _ = body_configuration(rob, p[k], R[k])
            Ib = body_inertias(rob, R[k], s)
            M_ref = np.einsum("b,kbi,lbi->kl", body_masses(rob), V, V) + np.einsum("kbi,bij,lbj->kl", Om, Ib, Om)
            assert rel_err(M[k], M_ref) < 1e-13


@pytest.mark.parametrize(("axial", "spin"), [(False, "none"), (True, "none"), (True, "universal")],
                         ids=["no-axial-inertia", "axial-inertia", "axial-inertia-leg-spin"])
def test_inverse_dynamics_against_pinocchio(axial, spin):
    # Optional independent engine: Pinocchio's RNEA on an open tree (free-flyer platform; per leg
    # RX-RY universal joint at B_i carrying the lower member, PZ prismatic carrying the upper member),
    # closed by virtual power, J f = Phi^T tau_tree with Phi = dQdot/dnu (friction off: Pinocchio has
    # no joint damping in RNEA).  Modelling difference: the tree's U joint makes the leg spin about its
    # axis (w_leg . s = dt1 s_x != 0) while the package assumes w_i . s_i = 0 (the U-joint reaction
    # absorbs the axial moment).  With zero axial member inertia the two models are identical (measured
    # ~1e-14 relative); with the members' true axial inertia m r^2 / 2 the difference is the spin
    # dynamics the package neglects by default (measured 1.1e-4 relative, 0.03 N).  With leg_spin = "universal"
    # (the U joint's first axis the base x axis, as the tree's RX) the package has that spin: measured 9e-15
    # relative with the true axial inertia.
    pytest.importorskip("pinocchio")
    prm = NO_FRICTION.replace(leg_spin=spin)
    rob = RefRobot.from_params(NO_FRICTION)
    model = build_pinocchio_model(rob, axial_inertia=axial)
    p, R, v, w, a, dw = random_states(np.random.default_rng(32), 10)
    f = dynamics.inverse_dynamics(prm, p, R, v, w, a, dw)
    J = kinematics.jacobian(prm, p, R)
    f_pin = np.array([np.linalg.solve(J[k], pinocchio_generalized_force(model, rob, p[k], R[k], v[k], w[k],
                                                                          a[k], dw[k])) for k in range(10)])
    err = rel_err(f, f_pin)
    if axial and spin == "none":
        assert 1e-6 < err < 2e-3
    else:
        assert err < 1e-12


# ================================================================================== joint space
def test_joint_space_dynamics():
    # Paper eq. (4) / docs/conventions.md: A = J^-1 M J^-T symmetric positive definite; h = J^-1 [eta - M J^-T u];
    # f = A qddot + h equals inverse_dynamics when qddot = J^T [a; dw] + u (leg_accelerations,
    # validated against FD in test_kinematics).  The pose comes from forward kinematics of q and the
    # twist from J^-T qdot.
    prm = PERTURBED
    p, R, v, w, a, dw = random_states(np.random.default_rng(40), 30, z0=float(prm.z0))
    q = kinematics.leg_lengths(prm, p, R)
    qdot = kinematics.leg_rates(prm, p, R, v, w)
    qddot = kinematics.leg_accelerations(prm, p, R, v, w, a, dw)
    js = dynamics.joint_space_dynamics(prm, q, qdot)
    assert np.all(js.status == 0)
    np.testing.assert_allclose(js.p, p, atol=1e-11)
    np.testing.assert_allclose(js.R, R, atol=1e-11)
    np.testing.assert_allclose(np.hstack([js.v, js.w]), np.hstack([v, w]), atol=1e-9)
    assert rel_err(js.A, np.swapaxes(js.A, -1, -2)) < 1e-12
    assert np.all(np.linalg.eigvalsh(0.5 * (js.A + np.swapaxes(js.A, -1, -2))) > 0)
    M, _, u, J = dynamics.model_terms(prm, p, R, v, w)
    Jinv = np.linalg.inv(J)
    assert rel_err(js.A, Jinv @ M @ np.swapaxes(Jinv, -1, -2)) < 1e-9
    np.testing.assert_allclose(qddot, np.einsum("nji,nj->ni", J, np.hstack([a, dw])) + u, atol=1e-12)
    f_js = np.einsum("nij,nj->ni", js.A, qddot) + js.h
    assert rel_err(f_js, dynamics.inverse_dynamics(prm, p, R, v, w, a, dw)) < 1e-9
    # a failed forward kinematics is flagged and gives NaN, not a wrong model
    bad = dynamics.joint_space_dynamics(prm, np.vstack([q[0], np.full(6, 0.01)]), np.zeros((2, 6)))
    assert bad.status[0] == 0 and bad.status[1] != 0
    assert np.all(np.isfinite(bad.A[0])) and np.all(np.isnan(bad.A[1])) and np.all(np.isnan(bad.h[1]))


def test_joint_space_dynamics_flags_nan_leg_lengths():
    # JointSpaceDynamics docstring: A and h are NaN where the forward kinematics failed.  BUG: a NaN leg
    # length passes _kernels.fk_newton as converged (max(0.0, nan) == 0.0), so status is 0 and A, h are
    # the finite home-pose model (h = 70.419 N each) for leg lengths that have no pose.
    q = kinematics.leg_lengths(PAPER, P0, E3)
    q[5] = np.nan
    js = dynamics.joint_space_dynamics(PAPER, q, np.zeros(6))
    assert js.status != 0
    assert np.all(np.isnan(js.A)) and np.all(np.isnan(js.h))


# ================================================================================== batching and shapes
def test_batched_robots_equal_per_sample_calls():
    # A batch of n robots (different rb, phi_b, s, mp, cu, ...) evaluated in one call equals n single
    # calls, bitwise: n = 5 runs one sample at a time, 80 in SIMD blocks, 600 (>= the drivers' parallel_min)
    # in SIMD blocks on several threads.
    for n in (5, 80, 600):
        rng = np.random.default_rng(50 + n)
        batch = RobotParameters(rb=rng.uniform(0.27, 0.31, n), phi_b=np.radians(rng.uniform(28, 36, n)),
                                rp=rng.uniform(0.22, 0.26, n), s=rng.uniform(0.4, 0.6, n),
                                mp=rng.uniform(4.0, 6.0, n), cu=rng.uniform(0.05, 0.15, n))
        p, R, v, w, a, dw = random_states(rng, n)
        f = dynamics.inverse_dynamics(batch, p, R, v, w, a, dw)
        acc = dynamics.forward_dynamics(batch, p, R, v, w, f)
        M, eta, _u, _J = dynamics.model_terms(batch, p, R, v, w)
        for i in range(n):
            one = batch[i]
            np.testing.assert_allclose(f[i], dynamics.inverse_dynamics(one, p[i], R[i], v[i], w[i], a[i], dw[i]),
                                       rtol=1e-13, atol=1e-12)
            ai, dwi = dynamics.forward_dynamics(one, p[i], R[i], v[i], w[i], f[i])
            np.testing.assert_allclose(acc[0][i], ai, rtol=1e-13, atol=1e-12)
            np.testing.assert_allclose(acc[1][i], dwi, rtol=1e-13, atol=1e-12)
            Mi, etai, _ui, _Ji = dynamics.model_terms(one, p[i], R[i], v[i], w[i])
            np.testing.assert_allclose(M[i], Mi, rtol=1e-14, atol=1e-15)
            np.testing.assert_allclose(eta[i], etai, rtol=1e-14, atol=1e-12)
        if n == 5:
            q = kinematics.leg_lengths(batch, p, R)
            qd = kinematics.leg_rates(batch, p, R, v, w)
            js = dynamics.joint_space_dynamics(batch, q, qd)
            for i in range(n):
                jsi = dynamics.joint_space_dynamics(batch[i], q[i], qd[i])
                np.testing.assert_allclose(js.A[i], jsi.A, rtol=1e-12)
                np.testing.assert_allclose(js.h[i], jsi.h, rtol=1e-12, atol=1e-10)


def test_dynamics_shapes_and_broadcasting():
    # Documented shapes (dynamics docstrings, _batch.flat_inputs): one robot, one state -> (6,);
    # n states -> (n, 6); a robot batch of n with states (m, 1, ...) -> (m, n, 6); M -> (..., 6, 6);
    # forward_dynamics -> two (..., 3); shared (unbatched) arguments broadcast.
    batch = RobotParameters(rb=[0.28, 0.29, 0.30])
    p, R, v, w, a, dw = random_states(np.random.default_rng(60), 4)
    assert dynamics.inverse_dynamics(PAPER, P0, E3, Z3, Z3, Z3, Z3).shape == (6,)
    assert dynamics.inverse_dynamics(PAPER, p, R, v, w, a, dw).shape == (4, 6)
    assert dynamics.inverse_dynamics(PAPER, p, E3, Z3, Z3, Z3, Z3).shape == (4, 6)
    assert dynamics.inverse_dynamics(batch, P0, E3, Z3, Z3, Z3, Z3).shape == (3, 6)
    f = dynamics.inverse_dynamics(batch, p[:, None], R[:, None], v[:, None], w[:, None], a[:, None], dw[:, None])
    assert f.shape == (4, 3, 6)
    for k in range(4):
        for j in range(3):
            np.testing.assert_allclose(f[k, j], dynamics.inverse_dynamics(batch[j], p[k], R[k], v[k], w[k], a[k],
                                                                          dw[k]), rtol=1e-14, atol=1e-12)
    acc = dynamics.forward_dynamics(batch, p[:, None], R[:, None], v[:, None], w[:, None], f)
    assert acc[0].shape == (4, 3, 3) and acc[1].shape == (4, 3, 3)
    assert dynamics.mass_matrix(batch, p[:, None], R[:, None]).shape == (4, 3, 6, 6)
    assert dynamics.bias(PAPER, p, R, v, w).shape == (4, 6)
    M, eta, u, J = dynamics.model_terms(PAPER, P0, E3, Z3, Z3)
    assert M.shape == (6, 6) and eta.shape == (6,) and u.shape == (6,) and J.shape == (6, 6)
    js = dynamics.joint_space_dynamics(PAPER, kinematics.leg_lengths(PAPER, p, R), np.zeros(6))
    assert js.A.shape == (4, 6, 6) and js.h.shape == (4, 6) and js.status.shape == (4,)


def test_dynamics_bad_shapes_raise():
    # Wrong trailing shapes and non-broadcasting leading shapes raise ValueError naming the argument.
    batch = RobotParameters(rb=[0.28, 0.29, 0.30])
    with pytest.raises(ValueError, match=r"a: expected trailing shape \(3,\)"):
        dynamics.inverse_dynamics(PAPER, P0, E3, Z3, Z3, np.zeros(2), Z3)
    with pytest.raises(ValueError, match=r"f: expected trailing shape \(6,\)"):
        dynamics.forward_dynamics(PAPER, P0, E3, Z3, Z3, np.zeros(5))
    with pytest.raises(ValueError, match=r"R: expected trailing shape \(3, 3\)"):
        dynamics.mass_matrix(PAPER, P0, np.zeros((3, 2)))
    with pytest.raises(ValueError, match="cannot broadcast"):
        dynamics.inverse_dynamics(PAPER, np.tile(P0, (2, 1)), E3, np.zeros((3, 3)), Z3, Z3, Z3)
    with pytest.raises(ValueError, match="robot batch"):
        dynamics.forward_dynamics(batch, np.tile(P0, (2, 1)), E3, Z3, Z3, np.zeros(6))
