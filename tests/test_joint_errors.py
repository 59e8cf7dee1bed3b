"""Per-joint geometric errors and encoder zero offsets (issue 13, docs/conventions.md "Joint errors").

References
----------
* docs/conventions.md "Joint errors": leg i joins ``b_i + db_i`` (in {B}) to ``p + R (p_i + dp_i)``; the member
  lengths, masses and inertias are those of the nominal home leg length; the encoder of leg i reads
  ``q_i + dq_i`` and the recorded joint error is the true one, ``e = q_d - q``.
* The independent rebuild of the dynamics (tests/_reference_dynamics.py, Kane / virtual power) with the offsets
  added to its joint centres.
* Steady state of a PID loop: the integral drives the error the controller sees, ``q_d - (q + dq)``, to zero,
  so the true error tends to ``+dq`` (e = q_d - q = dq).
"""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from _reference_dynamics import RefRobot, expso3, kane_inverse_dynamics
from stewart_uq import RobotParameters, _packing, dynamics, geometry, kinematics
from stewart_uq import simulate as _simulate
from stewart_uq.params import ParameterError
from stewart_uq.trajectory import Circle

PAPER = RobotParameters.paper()
RNG = np.random.default_rng(1313)
DB = RNG.uniform(-5e-3, 5e-3, (6, 3))  # 5 mm joint errors: large, so that every effect is visible
DP = RNG.uniform(-5e-3, 5e-3, (6, 3))
WITH_ERRORS = PAPER.replace(base_offsets=DB, platform_offsets=DP)


def test_zero_offsets_equal_none_and_batching():
    # None means zeros: equal robots, the same pack to the bit
    z = PAPER.replace(base_offsets=np.zeros((6, 3)), platform_offsets=np.zeros((6, 3)), dq=np.zeros(6))
    assert z == PAPER
    np.testing.assert_array_equal(_packing.pack(z), _packing.pack(PAPER))
    assert not PAPER.has_joint_errors and z.has_joint_errors
    # a batch along the first axis: indexing, stacking, broadcasting, pickling
    b = np.stack([DB, 2 * DB, 3 * DB])
    batch = PAPER.replace(base_offsets=b)
    assert batch.batch_size == 3
    assert batch[1] == PAPER.replace(base_offsets=2 * DB)
    st = RobotParameters.stack([PAPER, batch[2]])
    np.testing.assert_array_equal(st.base_offsets, np.stack([0 * DB, 3 * DB]))
    assert st.platform_offsets is None and st.batch_size == 2
    assert RobotParameters.stack([batch[0], batch[1], batch[2]]) == batch.broadcast(3)
    assert pickle.loads(pickle.dumps(batch)) == batch
    assert WITH_ERRORS.broadcast(2)[1] == WITH_ERRORS
    # shared (6, 3) offsets in a batch of other fields stay shared
    shared = PAPER.replace(rp=np.array([0.24, 0.25]), dq=np.arange(6) * 1e-5)
    np.testing.assert_array_equal(shared[1].dq, np.arange(6) * 1e-5)
    np.testing.assert_array_equal(_packing.pack(shared)[:, _packing.PK_DQ:_packing.PK_DQ + 6],
                                  np.tile(np.arange(6) * 1e-5, (2, 1)))


def test_offsets_are_validated():
    with pytest.raises(ParameterError, match=r"base_offsets: expected an array of shape \(6, 3\)"):
        PAPER.replace(base_offsets=np.zeros((6, 2)))
    with pytest.raises(ParameterError, match="dq: every value must be finite"):
        PAPER.replace(dq=[0, 0, 0, 0, 0, math.nan])
    with pytest.raises(ParameterError, match="same length"):
        PAPER.replace(rp=np.array([0.24, 0.25]), dq=np.zeros((3, 6)))


def test_inverse_kinematics_against_direct_construction():
    # q_i = |p + R (p_i + dp_i) - (b_i + db_i)| with the nominal points of eq. (1) built here by hand
    def circle(r, phi):
        ang = []
        for i in range(1, 7):
            ang.append(i * math.pi / 3 - phi / 2 if i % 2 == 1 else ang[-1] + phi)
        a = np.array(ang)
        return np.stack([r * np.cos(a), r * np.sin(a), np.zeros(6)], axis=1)

    b = circle(PAPER.rb, PAPER.phi_b) + DB
    pp = circle(PAPER.rp, PAPER.phi_p) + DP
    p = np.array([0.01, -0.02, 0.52])
    R = expso3(np.array([0.05, -0.08, 0.1]))
    q_direct = np.linalg.norm(p + pp @ R.T - b, axis=1)
    np.testing.assert_allclose(kinematics.leg_lengths(WITH_ERRORS, p, R), q_direct, rtol=0, atol=1e-15)
    # the offsets change the leg lengths by about their size (so the test above can fail)
    assert np.max(np.abs(kinematics.leg_lengths(PAPER, p, R) - q_direct)) > 1e-3
    # forward kinematics of these lengths gives the pose back
    fk = kinematics.forward_kinematics(WITH_ERRORS, q_direct, tol=1e-14)
    np.testing.assert_allclose(fk.p, p, atol=1e-12)
    np.testing.assert_allclose(fk.R, R, atol=1e-12)
    # member lengths, masses and inertias are those of the nominal home leg length
    ip, ip0 = geometry.inertial_properties(WITH_ERRORS), geometry.inertial_properties(PAPER)
    assert ip.l0 == ip0.l0 and ip.m_lower == ip0.m_lower and ip.i_upper == ip0.i_upper


def test_inverse_dynamics_with_offsets_against_kane_reference():
    # the independent Kane rebuild (tests/_reference_dynamics.py) with its joint centres moved by the offsets;
    # measured agreement ~1e-14 relative (as for the nominal robot in test_dynamics.py)
    rob = RefRobot.from_params(WITH_ERRORS)
    rng = np.random.default_rng(31)
    n = 8
    p = np.array([0.0, 0.0, 0.5]) + rng.uniform(-0.03, 0.03, (n, 3))
    R = expso3(rng.uniform(-0.1, 0.1, (n, 3)))
    v, w = 0.3 * rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    a, dw = 3.0 * rng.normal(size=(n, 3)), 10.0 * rng.normal(size=(n, 3))
    f = dynamics.inverse_dynamics(WITH_ERRORS, p, R, v, w, a, dw)
    f_ref = np.array([kane_inverse_dynamics(rob, p[k], R[k], v[k], w[k], a[k], dw[k]) for k in range(n)])
    scale = np.max(np.abs(f_ref))
    assert np.max(np.abs(f - f_ref)) / scale < 1e-11
    # and the offsets matter at this level (the check can fail)
    f0 = dynamics.inverse_dynamics(PAPER, p, R, v, w, a, dw)
    assert np.max(np.abs(f0 - f_ref)) / scale > 1e-4


TRAJ = Circle(duration=0.4, settle=0.3)


def test_encoder_offset_gives_a_steady_true_error_of_plus_dq():
    # Plant = the paper's robot with encoder offsets dq, controller model = the paper's robot (it does not know
    # dq).  The PID integral drives q_d - (q + dq) to zero, so the true error e = q_d - q tends to +dq_i on leg i;
    # the robot starts homed (measured lengths = q_d(0)), so e(0) = dq too.
    dq = np.array([2e-5, -1e-5, 0.0, 5e-6, 0.0, -3e-5])
    res = _simulate(TRAJ, PAPER.replace(dq=dq), controller_model=PAPER)
    np.testing.assert_allclose(res.error[0], dq, atol=1e-13)
    # at the end of the settling time: the tracking error of the perfect model is ~1e-9 m (docs/validation.md)
    np.testing.assert_allclose(res.error[-1], dq, atol=2e-9)
    # a controller that knows the offsets (its model has the same dq) compensates them: the nominal run
    known = _simulate(TRAJ, PAPER.replace(dq=dq), controller_model=PAPER.replace(dq=dq))
    nominal = _simulate(TRAJ, PAPER, controller_model=PAPER)
    np.testing.assert_allclose(known.error, nominal.error, atol=1e-12)


def test_joint_geometric_errors_leave_joint_error_but_move_the_platform():
    # The controller tracks leg lengths: with base/platform joint errors the joints still settle on q_d (the
    # integral), but the platform is at the pose of the true geometry for q_d, not the desired one.  At the end
    # of the settling time the true pose is the forward kinematics of q_d(t_end) with the erroneous geometry.
    small = PAPER.replace(base_offsets=DB / 50, platform_offsets=DP / 50)  # 0.1 mm
    res = _simulate(TRAJ, small, controller_model=PAPER)
    assert np.max(np.abs(res.error[-1])) < 1e-8
    fk = kinematics.forward_kinematics(small, res.q_desired[-1], tol=1e-14)
    np.testing.assert_allclose(res.position[-1], fk.p, atol=1e-8)
    # the platform is off by about the joint errors (~1e-4 m), far above the tolerance used above
    desired = kinematics.forward_kinematics(PAPER, res.q_desired[-1], tol=1e-14)
    assert np.linalg.norm(res.position[-1] - desired.p) > 2e-5


# ------------------------------------------------------------------------------------------ uncertain joint errors
def test_joint_error_names_map_into_the_offset_arrays():
    from stewart_uq.params import JOINT_ERRORS
    from stewart_uq.uncertainty import UncertainParameter, UncertaintyModel

    assert len(JOINT_ERRORS) == 42  # 2 x 6 joints x 3 axes + 6 encoders
    names = ("b2_z", "p5_x", "dq4", "rp")
    model = UncertaintyModel(tuple(UncertainParameter(n, std=1e-4) if n != "rp" else
                                   UncertainParameter(n, dispersion=1e-3) for n in names))
    values = np.array([[1e-4, -2e-4, 3e-5, 0.241], [5e-5, 6e-5, -7e-5, 0.239]])
    batch = model.to_parameters(values)
    np.testing.assert_array_equal(batch.base_offsets[:, 1, 2], values[:, 0])
    np.testing.assert_array_equal(batch.platform_offsets[:, 4, 0], values[:, 1])
    np.testing.assert_array_equal(batch.dq[:, 3], values[:, 2])
    np.testing.assert_array_equal(batch.rp, values[:, 3])
    # every other entry keeps the base robot's (zero) error
    assert np.count_nonzero(batch.base_offsets) == 2 and np.count_nonzero(batch.dq) == 2
    np.testing.assert_array_equal(batch.joint_error("b2_z"), values[:, 0])
    # the nominal value of a joint error is the base robot's offset
    base = PAPER.replace(dq=np.full(6, 1e-5))
    assert model.with_base(base).means[2] == 1e-5


def test_relative_dispersion_and_lognormal_are_refused_for_joint_errors():
    from stewart_uq.uncertainty import UncertainParameter

    with pytest.raises(ValueError, match=r"UncertainParameter\(b1_x\).dispersion = 0.01: a relative dispersion"):
        UncertainParameter("b1_x", dispersion=0.01)
    with pytest.raises(ValueError, match="lognormal"):
        UncertainParameter("dq3", std=1e-5, distribution="lognormal")
    with pytest.raises(ValueError, match="Did you mean 'b6_x'"):
        UncertainParameter("b7_x", std=1e-4)


def test_shorthand_keys_of_a_study_file(tmp_path):
    from stewart_uq.study import SpecError, load_study

    path = tmp_path / "s.toml"
    path.write_text('[uncertainty.parameters]\n"b*_xyz" = { std = 1e-4 }\n"p135_z" = { low = -1e-4, high = 1e-4, '
                    'distribution = "uniform" }\n"dq*" = { std = 1e-5 }\nb1_z = { std = 5e-5 }\n')
    um = load_study(path).uncertain
    assert um.k == 18 + 3 + 6
    assert um.names[:4] == ("b1_x", "b1_y", "b1_z", "b2_x") and um.names[18:21] == ("p1_z", "p3_z", "p5_z")
    assert um["b1_z"].std == 5e-5 and um["b2_z"].std == 1e-4  # the plain name overrides the shorthand
    path.write_text('[uncertainty.parameters]\n"b*" = { std = 1e-4 }\n"b12_z" = { std = 1e-4 }\n')
    with pytest.raises(SpecError, match=r"\[uncertainty.parameters\] .*: b1_z is named by both 'b\*' and 'b12_z'"):
        load_study(path)
    path.write_text('[uncertainty.parameters]\n"b*_xyz" = { dispersion = 0.01 }\n')
    with pytest.raises(SpecError, match=r"\[uncertainty.parameters.b1_x\] .*dispersion = 0.01: a relative"):
        load_study(path)


def test_a_per_joint_design_draws_the_same_bits_whatever_the_chunking():
    from stewart_uq.uncertainty import UncertaintyModel, sample

    um = UncertaintyModel.from_dict({"parameters": {"b*": {"std": 1e-4}, "p*": {"std": 1e-4}, "dq*": {"std": 1e-5}}})
    s = sample(um, 24, seed=5)
    whole = s.params
    parts = RobotParameters.stack([whole[0:10], whole[10:24]])
    np.testing.assert_array_equal(parts.base_offsets, whole.base_offsets)
    np.testing.assert_array_equal(_packing.pack(parts), _packing.pack(whole))


def test_monte_carlo_with_joint_errors_is_the_same_whatever_the_chunking():
    # chunked studies split the design by slicing the batch: the per-joint errors must follow (same bits)
    from stewart_uq.montecarlo import MonteCarloConfig, monte_carlo
    from stewart_uq.study import TrajectorySpec
    from stewart_uq.uncertainty import UncertaintyModel

    um = UncertaintyModel.from_dict({"parameters": {"b*": {"std": 1e-4}, "p2_z": {"std": 1e-4}, "dq*": {"std": 1e-5}}})
    kw = {"trajectory": TrajectorySpec(kind="circle", settle=0.05), "speeds": (1.0,), "n_samples": 12,
          "uncertainty": um, "n_paths": 0}
    a = monte_carlo(MonteCarloConfig(**kw, chunk_size=5)).dataset
    b = monte_carlo(MonteCarloConfig(**kw, chunk_size=12)).dataset
    for name in ("rmse", "peak_error", "peak_position_error"):
        np.testing.assert_array_equal(a[name].values, b[name].values)
    assert float(a["peak_position_error"].min()) > 1e-6  # the joint errors are in the runs
