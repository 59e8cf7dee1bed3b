"""The rotation math of stewart_uq.rotations: against SciPy, and against the compiled kernels' lanes form.

References
----------
* ``scipy.spatial.transform.Rotation`` (an independent implementation of quaternions and fixed-axis angles).
* The compiled kernels carry the quaternion-to-matrix formula in the lanes form of ``stewart_uq._lanes``
  (``_kernels.quat_to_rot``); the module docstring of ``stewart_uq.rotations`` says the two agree bit for bit,
  which is what the last test checks (so that neither form can change alone).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation as SciRotation

from stewart_uq import _kernels as K
from stewart_uq._lanes import LANES
from stewart_uq.rotations import (
    euler_xyz_from_matrix,
    euler_xyz_kinematics,
    matrix_to_quat,
    quat_to_matrix,
    relative_angle,
)

RNG_SEED = 20261221


def _quaternions(n: int) -> np.ndarray:
    """Random quaternions of random norms in [0.5, 2] (scalar first)."""
    rng = np.random.default_rng(RNG_SEED)
    return rng.normal(size=(n, 4)) * rng.uniform(0.5, 2.0, size=(n, 1))


def _matrices(n: int) -> np.ndarray:
    """Rotation matrices: random ones, the half turns about the axes (ties of the branch rule) and slightly
    non-orthogonal ones (as forward kinematics returns them)."""
    rng = np.random.default_rng(RNG_SEED + 1)
    R = SciRotation.random(n, random_state=rng).as_matrix()
    half_turns = np.array([np.eye(3), np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0]),
                           np.diag([-1.0, -1.0, 1.0])])
    noisy = R[: n // 4] + 1e-9 * rng.normal(size=(n // 4, 3, 3))
    return np.concatenate([R, half_turns, noisy])


def _branch(R: np.ndarray) -> np.ndarray:
    """Which of Shepperd's four branches a matrix takes (0: trace, 1-3: the diagonal entry)."""
    tr = R[:, 0, 0] + R[:, 1, 1] + R[:, 2, 2]
    d = np.stack([R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]], axis=1)
    return np.where(tr > 0.0, 0, 1 + np.argmax(d, axis=1))


def test_quat_to_matrix_matches_scipy():
    # Independent reference: SciPy's quaternion-to-matrix map (it normalises too); agreement to rounding (the two
    # normalise and combine in different orders: up to ~6 ulp of 1 seen, 1e-14 allowed).
    q = _quaternions(2000)
    ref = SciRotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix()  # SciPy is scalar last
    np.testing.assert_allclose(quat_to_matrix(q), ref, rtol=0, atol=1e-14)


def test_matrix_to_quat_inverts_quat_to_matrix_with_a_positive_scalar():
    # q and -q are the same rotation: matrix_to_quat returns the one with w >= 0, equal to the normalised input.
    q = _quaternions(2000)
    unit = q / np.linalg.norm(q, axis=1, keepdims=True)
    unit = np.where(unit[:, :1] < 0.0, -unit, unit)
    back = matrix_to_quat(quat_to_matrix(q))
    np.testing.assert_allclose(back, unit, rtol=0, atol=1e-14)
    R = _matrices(400)
    assert set(_branch(R)) == {0, 1, 2, 3}  # every branch of Shepperd's method is exercised
    got = matrix_to_quat(R[:400])
    ref = SciRotation.from_matrix(R[:400]).as_quat()[:, [3, 0, 1, 2]]
    ref = np.where(ref[:, :1] < 0.0, -ref, ref)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-14)


def test_matrix_to_quat_of_one_matrix_equals_the_batch():
    # one matrix takes its own branch on plain numbers (math.sqrt): the bits of the vectorised form, which
    # evaluates every branch (np.sqrt); every branch, shapes (3, 3) and (1, 3, 3), and a NaN matrix
    R = _matrices(400)
    batch = matrix_to_quat(R)
    branches = _branch(R)
    for b in range(4):
        for i in np.flatnonzero(branches == b)[:5]:
            np.testing.assert_array_equal(matrix_to_quat(R[i]), batch[i])
            np.testing.assert_array_equal(matrix_to_quat(R[i:i + 1]), batch[i:i + 1])
    bad = np.full((3, 3), np.nan)
    np.testing.assert_array_equal(matrix_to_quat(bad), matrix_to_quat(np.stack([bad, bad]))[0])
    assert matrix_to_quat(R[0]).shape == (4,) and matrix_to_quat(R[:1]).shape == (1, 4)


def test_euler_xyz_matches_scipy_and_inverts():
    # Fixed-axis XYZ angles: R = Rz(g) Ry(b) Rx(a) is SciPy's from_euler("xyz"); the inverse returns the angles
    # (b within (-pi/2, pi/2)).
    rng = np.random.default_rng(RNG_SEED + 2)
    ang = rng.uniform(-1.4, 1.4, size=(500, 3))
    R, _, _ = euler_xyz_kinematics(ang)
    np.testing.assert_allclose(R, SciRotation.from_euler("xyz", ang).as_matrix(), rtol=0, atol=1e-15)
    np.testing.assert_allclose(euler_xyz_from_matrix(R), ang, rtol=0, atol=1e-13)


def test_relative_angle_matches_scipy():
    # The angle of conj(q_ref) q is the magnitude of SciPy's relative rotation, whatever the signs of q_ref, q.
    q_ref = _quaternions(300)
    q_ref /= np.linalg.norm(q_ref, axis=1, keepdims=True)
    q = _quaternions(600)[300:]
    sign = np.where(np.arange(300) % 2 == 0, 1.0, -1.0)[:, None]
    got = relative_angle(q_ref * sign, q)
    ref = (SciRotation.from_quat(q_ref[:, [1, 2, 3, 0]]).inv() * SciRotation.from_quat(q[:, [1, 2, 3, 0]])).magnitude()
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-13)


@pytest.mark.parametrize("block", [False, True], ids=["one sample", "SIMD block"])
def test_kernel_quat_to_rot_is_bit_identical(block):
    # _kernels.quat_to_rot is quat_to_matrix in the lanes form: the same operations, so the same bits, for one
    # sample (1-D buffer) and for a block of LANES samples (2-D buffer, slots x lanes).
    q = _quaternions(8 * LANES)
    got = np.empty((q.shape[0], 3, 3))
    if block:
        for b in range(0, q.shape[0], LANES):
            wk = np.zeros((13, LANES))
            wk[0:4] = q[b:b + LANES].T
            K.quat_to_rot(wk, 0, 4)
            got[b:b + LANES] = wk[4:13].T.reshape(LANES, 3, 3)
    else:
        wk = np.zeros(13)
        for i in range(q.shape[0]):
            wk[0:4] = q[i]
            K.quat_to_rot(wk, 0, 4)
            got[i] = wk[4:13].reshape(3, 3)
    np.testing.assert_array_equal(got, quat_to_matrix(q))
