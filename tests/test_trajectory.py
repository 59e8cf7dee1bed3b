"""Tests of stewart_uq.trajectory.

References: docs/conventions.md sections "Frames, units and signs" (frames, dR/dt = [w]x R, XYZ
angles R = Rz(g) Ry(b) Rx(a)) and "Trajectories" (time law, circle, rotation,
Vmax = Rc 15 pi / (4T), wmax = 2.41577 / T, A = 0.11831 rad, home legs
0.53247 m).  Derivatives are checked against central finite differences
(FD) of the library's own pose output, and rotations against scipy.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation as SciRotation

from stewart_uq import ParameterError, RobotParameters
from stewart_uq.joint_space import WorkspaceError, check_workspace, joint_reference
from stewart_uq.rotations import euler_xyz_from_matrix, euler_xyz_kinematics
from stewart_uq.trajectory import (
    Circle,
    CsvTrajectory,
    Rotation,
    TrajectoryWarning,
    quintic_time_law,
)
from stewart_uq.trajectory_csv import CsvFormatError, to_csv

H = 1e-6  # FD step [s]


def vee(S: np.ndarray) -> np.ndarray:
    """Vector of the skew part of S (..., 3, 3)."""
    A = 0.5 * (S - np.swapaxes(S, -1, -2))
    return np.stack([A[..., 2, 1], A[..., 0, 2], A[..., 1, 0]], axis=-1)


def fd(f, t: np.ndarray, h: float = H) -> np.ndarray:
    return (f(t + h) - f(t - h)) / (2.0 * h)


def smooth_times(traj, n: int = 301) -> np.ndarray:
    """Times in (0, t_end) away from the jerk jumps at 0 and T (where FD loses an order)."""
    t = np.linspace(2e-3, traj.t_end - 2e-3, n)
    return t[np.abs(t - traj.duration) > 2e-3]


# ---------------------------------------------------------------------------- time law
def test_time_law_boundary_values():
    # docs/conventions.md time law: theta(0) = 0, theta(T) = 2 pi, at rest (rate and acceleration 0) at 0 and T.
    T = 1.7
    th, thd, thdd = quintic_time_law(np.array([0.0, T]), T)
    np.testing.assert_allclose(th, [0.0, 2 * math.pi], atol=1e-15)
    np.testing.assert_allclose(thd, 0.0, atol=1e-15)
    np.testing.assert_allclose(thdd, 0.0, atol=1e-15)
    # midpoint: theta = pi, peak rate 15 pi / (4T), zero acceleration
    th, thd, thdd = quintic_time_law(T / 2, T)
    assert th == pytest.approx(math.pi) and thd == pytest.approx(15 * math.pi / (4 * T))
    assert thdd == pytest.approx(0.0, abs=1e-12)


def test_time_law_held_outside_and_derivatives():
    # held at the end values outside [0, T] (docs/conventions.md "held at its end value after T"); rates are the
    # analytic derivatives (checked by central FD inside the motion).
    T = 0.8
    th, thd, thdd = quintic_time_law(np.array([-1.0, -1e-9, T + 1e-9, 5.0]), T)
    np.testing.assert_allclose(th, [0, 0, 2 * math.pi, 2 * math.pi], atol=1e-12)
    np.testing.assert_allclose(thd, 0.0, atol=1e-7)
    np.testing.assert_allclose(thdd, 0.0, atol=1e-6)
    t = np.linspace(0.01, T - 0.01, 50)
    np.testing.assert_allclose(
        fd(lambda x: quintic_time_law(x, T)[0], t), quintic_time_law(t, T)[1], rtol=1e-7, atol=1e-7
    )
    np.testing.assert_allclose(
        fd(lambda x: quintic_time_law(x, T)[1], t), quintic_time_law(t, T)[2], rtol=1e-6, atol=1e-5
    )


def test_time_law_rejects_bad_duration():
    # parameter validation: T must be finite and > 0, the message names T, its value and the range
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match=r"T = .* allowed range \(0, inf\) s"):
            quintic_time_law(0.1, bad)


# ---------------------------------------------------------------------------- XYZ angles
def random_angles(rng, shape):
    ang = rng.uniform(-1.2, 1.2, (*shape, 3))
    return ang, rng.normal(size=(*shape, 3)), rng.normal(size=(*shape, 3))


def test_euler_matrix_matches_scipy_fixed_axis_xyz():
    # docs/conventions.md: R = Rz(g) Ry(b) Rx(a), i.e. scipy's extrinsic "xyz" sequence; vectorised over (4, 5).
    rng = np.random.default_rng(1)
    ang, _, _ = random_angles(rng, (4, 5))
    R, w, dw = euler_xyz_kinematics(ang)
    ref = SciRotation.from_euler("xyz", ang.reshape(-1, 3)).as_matrix().reshape(4, 5, 3, 3)
    np.testing.assert_allclose(R, ref, atol=1e-14)
    assert w.shape == dw.shape == (4, 5, 3)
    np.testing.assert_allclose(w, 0.0)
    np.testing.assert_allclose(euler_xyz_from_matrix(R), ang, atol=1e-12)  # inverse map


def test_euler_w_and_dw_against_finite_differences():
    # w = vee(dR/dt R^T) with central FD of R along a path angles(t) = a0 + r t + c t^2 / 2 (docs/conventions.md
    # dR/dt = [w]x R), and dw against central FD of w.
    rng = np.random.default_rng(2)
    a0, r, c = random_angles(rng, (20,))

    def path(t):
        return a0 + r * t + 0.5 * c * t**2, r + c * t, c

    def R_of(t):
        return euler_xyz_kinematics(path(t)[0])[0]

    def w_of(t):
        return euler_xyz_kinematics(*path(t))[1]

    t0 = 0.3
    R, w, dw = euler_xyz_kinematics(*path(t0))
    w_fd = vee(fd(R_of, t0) @ np.swapaxes(R, -1, -2))
    np.testing.assert_allclose(w, w_fd, atol=1e-8)
    np.testing.assert_allclose(dw, fd(w_of, t0), atol=1e-7)


# ---------------------------------------------------------------------------- circle
def test_circle_twist_and_acceleration_against_finite_differences():
    # v = FD of p, a = FD of v; R = I so w = dw = 0 (docs/conventions.md circle).
    c = Circle(duration=0.9)
    t = smooth_times(c)
    s = c.evaluate(t)
    np.testing.assert_allclose(s.v, fd(lambda x: c.evaluate(x).p, t), atol=1e-8)
    np.testing.assert_allclose(s.a, fd(lambda x: c.evaluate(x).v, t), atol=1e-6)
    np.testing.assert_array_equal(s.R, np.broadcast_to(np.eye(3), s.R.shape))
    np.testing.assert_array_equal(s.w, 0.0)
    np.testing.assert_array_equal(s.dw, 0.0)


def test_circle_geometry_and_rest_at_home():
    # docs/conventions.md: p_d = p0 + Rc [cos th - 1, sin th cos beta, sin th sin beta]: on a circle of radius Rc
    # through p0, in the plane tilted by beta about x; starts and ends at home p0 = [0,0,z0] at rest.
    c = Circle(duration=1.0)
    assert c.center == (0.0, 0.0, 0.5) and c.tilt == pytest.approx(math.pi / 4)
    t = c.time_grid(1e-3)
    s = c.evaluate(t)
    centre = np.array([-0.05, 0.0, 0.5])
    np.testing.assert_allclose(np.linalg.norm(s.p - centre, axis=1), 0.05, atol=1e-15)
    normal = np.array([0.0, -math.sin(math.pi / 4), math.cos(math.pi / 4)])
    np.testing.assert_allclose((s.p - centre) @ normal, 0.0, atol=1e-15)
    ends = c.evaluate(np.array([0.0, 1.0, 1.1, c.t_end]))
    np.testing.assert_allclose(ends.p, np.tile([0.0, 0.0, 0.5], (4, 1)), atol=1e-15)
    np.testing.assert_allclose(ends.v, 0.0, atol=1e-15)
    np.testing.assert_allclose(ends.a, 0.0, atol=1e-13)
    assert c.t_end == pytest.approx(1.2) and t[0] == 0.0 and t[-1] == pytest.approx(1.2) and t.size == 1201


def test_circle_peak_speed_matches_model():
    # docs/conventions.md: Vmax = Rc 15 pi / (4T) = 0.589 m/s at T = 1 s, checked against max |v| on a fine grid.
    c = Circle(duration=1.0)
    assert c.vmax == pytest.approx(0.05 * 15 * math.pi / 4, rel=1e-15) and round(c.vmax, 3) == 0.589
    t = np.linspace(0.0, 1.0, 100_001)
    assert np.max(np.linalg.norm(c.evaluate(t).v, axis=1)) == pytest.approx(c.vmax, rel=1e-9)
    # vmax in, duration out (inverse relation), and the degree constructor at the edge
    c2 = Circle(vmax=0.3, radius=0.04)
    assert c2.duration == pytest.approx(0.04 * 15 * math.pi / (4 * 0.3)) and c2.peak_speed == 0.3
    assert Circle.from_degrees(tilt_deg=30.0, duration=1.0).tilt == pytest.approx(math.pi / 6)
    assert c.replace(radius=0.1).vmax == pytest.approx(2 * c.vmax)  # keeps the duration
    assert c.replace(vmax=0.2).duration == pytest.approx(c.duration * c.vmax / 0.2)


# ---------------------------------------------------------------------------- rotation
def test_rotation_twist_and_acceleration_against_finite_differences():
    # w = vee(dR/dt R^T) from central FD of R; dw = FD of w; p fixed at home, v = a = 0 (docs/conventions.md rotation).
    r = Rotation(duration=0.7)
    t = smooth_times(r)
    s = r.evaluate(t)
    w_fd = vee(fd(lambda x: r.evaluate(x).R, t) @ np.swapaxes(s.R, -1, -2))
    np.testing.assert_allclose(s.w, w_fd, atol=1e-8)
    np.testing.assert_allclose(s.dw, fd(lambda x: r.evaluate(x).w, t), atol=2e-6)
    np.testing.assert_array_equal(s.p, np.broadcast_to([0.0, 0.0, 0.5], s.p.shape))
    np.testing.assert_array_equal(s.v, 0.0)
    np.testing.assert_array_equal(s.a, 0.0)


def test_rotation_angles_and_rest():
    # docs/conventions.md: XYZ angles all equal A sin theta(t); R = I at 0 and T and after; at rest there.
    r = Rotation(duration=1.0)
    t = np.linspace(0.0, 1.0, 41)
    ang = euler_xyz_from_matrix(r.evaluate(t).R)
    th = quintic_time_law(t, 1.0)[0]
    np.testing.assert_allclose(ang, np.repeat((0.11831 * np.sin(th))[:, None], 3, axis=1), atol=1e-14)
    ends = r.evaluate(np.array([0.0, 1.0, r.t_end]))
    np.testing.assert_allclose(ends.R, np.broadcast_to(np.eye(3), (3, 3, 3)), atol=1e-14)
    np.testing.assert_allclose(ends.w, 0.0, atol=1e-15)
    np.testing.assert_allclose(ends.dw, 0.0, atol=1e-12)


def test_rotation_peak_rate_constant_matches_model():
    # docs/conventions.md: wmax = 2.41577 / T, the peak norm of w in {B}.  Computed here independently as the max of
    # |w| over a fine grid of evaluate(); the library computes the same constant by 1-D maximisation.
    # With A = 0.11831 exactly the constant is 2.415822: it equals docs/conventions.md to 5 significant digits
    # (2.4158); the 6th printed digit corresponds to the unrounded A (about 0.1183076).
    T = 2.0
    r = Rotation(duration=T)
    t = np.linspace(0.0, T, 200_001)
    grid_peak = float(np.max(np.linalg.norm(r.evaluate(t).w, axis=1)))
    assert grid_peak * T == pytest.approx(r.peak_rate_constant, rel=1e-9)
    assert r.wmax == pytest.approx(r.peak_rate_constant / T, rel=1e-15)
    assert f"{grid_peak * T:.5g}" == f"{2.41577:.5g}"
    assert grid_peak * T == pytest.approx(2.41577, rel=3e-5)
    # wmax in, duration out
    r2 = Rotation(wmax=3.0)
    assert r2.duration == pytest.approx(r.peak_rate_constant / 3.0) and r2.peak_speed == 3.0
    assert Rotation.from_degrees(amplitude_deg=5.0, duration=1.0).amplitude == pytest.approx(math.radians(5))


# ---------------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    ("cls", "kwargs", "pattern"),
    [
        (Circle, {"vmax": -1.0}, r"Circle\.vmax = -1\.0 is outside the allowed range \(0, inf\) m/s"),
        (Circle, {"duration": 0.0}, r"Circle\.duration = 0\.0 .*\(0, inf\) s"),
        (Circle, {"duration": math.nan}, r"Circle\.duration = nan"),
        (Circle, {"duration": 1.0, "radius": -0.05}, r"Circle\.radius = -0\.05 .*\(0, inf\) m"),
        (Circle, {"duration": 1.0, "radius": math.inf}, r"Circle\.radius = inf"),
        (Circle, {"duration": 1.0, "tilt": 4.0}, r"Circle\.tilt = 4\.0 .*\[-3\.14159, 3\.14159\] rad"),
        (Circle, {"duration": 1.0, "z0": 0.0}, r"Circle\.z0 = 0\.0"),
        (Circle, {"duration": 1.0, "settle": -0.1}, r"Circle\.settle = -0\.1 .*\[0, inf\) s"),
        (Circle, {"duration": 1.0, "center": [0, 0]}, r"Circle\.center"),
        (Circle, {"duration": "fast"}, r"Circle\.duration = 'fast' is not a number"),
        (Circle, {}, r"exactly one of vmax .* got neither"),
        (Circle, {"vmax": 1.0, "duration": 1.0}, r"exactly one of vmax .* implies vmax"),
        (Rotation, {"wmax": 0.0}, r"Rotation\.wmax = 0\.0 .*\(0, inf\) rad/s"),
        (Rotation, {"duration": -2.0}, r"Rotation\.duration = -2\.0"),
        (Rotation, {"duration": 1.0, "amplitude": 2.0}, r"Rotation\.amplitude = 2\.0 .*\(0, 1\.5708\) rad"),
        (Rotation, {"duration": 1.0, "settle": math.inf}, r"Rotation\.settle = inf"),
        (Rotation, {}, r"exactly one of wmax"),
    ],
)
def test_parameter_validation(cls, kwargs, pattern):
    # non-positive / non-finite / missing values raise ParameterError (a ValueError) naming field, value
    # and allowed range (style of params.py)
    with pytest.raises(ParameterError, match=pattern):
        cls(**kwargs)


def test_consistent_vmax_and_duration_accepted():
    # both given and consistent (e.g. dataclasses.replace of a built circle) is accepted
    c = Circle(duration=1.3)
    assert Circle(vmax=c.vmax, duration=1.3) == c


def test_evaluate_rejects_bad_times():
    # times must be a finite 1-D array
    with pytest.raises(ValueError, match="finite"):
        Circle(duration=1.0).evaluate(np.array([0.0, math.nan]))
    with pytest.raises(ValueError, match="1-D"):
        Circle(duration=1.0).evaluate(np.zeros((2, 2)))


# ---------------------------------------------------------------------------- CSV
def compare_samples(ref, got, scale_twist: float, scale_acc: float) -> None:
    np.testing.assert_allclose(got.p, ref.p, atol=1e-9)
    np.testing.assert_allclose(got.R, ref.R, atol=1e-9)
    np.testing.assert_allclose(got.v, ref.v, atol=1e-5 * scale_twist)
    np.testing.assert_allclose(got.w, ref.w, atol=1e-5 * scale_twist)
    np.testing.assert_allclose(got.a, ref.a, atol=1e-3 * scale_acc)
    np.testing.assert_allclose(got.dw, ref.dw, atol=1e-3 * scale_acc)


def test_csv_round_trip_circle(tmp_path: Path):
    # a Circle written at 1 ms (to_csv default grid) and read back reproduces, at off-grid times, the pose
    # to 1e-9 m, the twist to 1e-5 of the peak speed and the acceleration to 1e-3 of the peak acceleration
    # (the quintic spline error is largest near T, where the time law's jerk jumps).
    c = Circle(duration=1.0)
    path = to_csv(tmp_path / "circle.csv", c)
    assert path.read_text().splitlines()[0] == "t,x,y,z,roll,pitch,yaw"
    back = CsvTrajectory.from_csv(path)
    assert back.name == "circle" and back.duration == pytest.approx(c.t_end) and back.settle == 0.2
    t = np.linspace(0.0, c.t_end, 3001) + 1.7e-4
    ref = c.evaluate(t)
    compare_samples(ref, back.evaluate(t), c.vmax, np.max(np.linalg.norm(ref.a, axis=1)))
    assert back.peak_speed == pytest.approx(c.vmax, rel=1e-6)


def test_csv_round_trip_rotation_degrees(tmp_path: Path):
    # same round trip for the rotation, with the angles written in degrees (roll_deg, ...): w and dw come
    # from the spline's angle derivatives through euler_xyz_kinematics
    r = Rotation(duration=1.0)
    path = to_csv(tmp_path / "rot.csv", r, angles="deg")
    assert path.read_text().splitlines()[0] == "t,x,y,z,roll_deg,pitch_deg,yaw_deg"
    back = CsvTrajectory.from_csv(path)
    t = np.linspace(0.0, r.t_end, 3001) + 1.7e-4
    ref = r.evaluate(t)
    compare_samples(ref, back.evaluate(t), r.wmax, np.max(np.linalg.norm(ref.dw, axis=1)))
    assert back.peak_angular_speed == pytest.approx(r.wmax, rel=1e-5)
    # plain names in degrees on request
    plain = tmp_path / "plain.csv"
    plain.write_text(path.read_text().replace("_deg", ""))
    np.testing.assert_allclose(CsvTrajectory.from_csv(plain, angles="deg").evaluate(t).R, ref.R, atol=1e-9)


def write_csv(path: Path, header: str, rows: np.ndarray | list) -> Path:
    lines = [header] + [",".join(str(x) for x in row) for row in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


def rest_rows(n: int = 8) -> np.ndarray:
    """Rows t,x,y,z,roll,pitch,yaw of a short smooth move, at rest at both ends."""
    t = np.linspace(0.0, 1.0, n)
    s = 10 * t**3 - 15 * t**4 + 6 * t**5
    zero = np.zeros(n)
    return np.column_stack([t, 0.01 * s, zero, 0.5 + zero, zero, zero, 0.02 * s])


@pytest.mark.parametrize(
    ("header", "pattern"),
    [
        ("t,x,y,z,rol,pitch,yaw", r"missing column 'roll' \(found 'rol': misspelt\?\).*did you mean 'roll'"),
        ("t,x,y,z,Roll,pitch,yaw", r"missing column 'roll'.*'Roll'"),
        ("time,x,y,z,roll,pitch,yaw", r"missing column 't'.*unknown column 'time'"),
        ("t,x,y,z,roll,pitch", r"missing column 'yaw'"),
        ("t,x,y,z,roll_deg,pitch,yaw", r"mixed angle columns"),
        ("t,x,y,x,roll,pitch,yaw", r"duplicated column\(s\) 'x'"),
    ],
)
def test_csv_column_errors(tmp_path: Path, header: str, pattern: str):
    # misspelt / missing / unknown / mixed / duplicated columns are CsvFormatErrors suggesting the right name
    rows = rest_rows()[:, : len(header.split(","))]
    with pytest.raises(CsvFormatError, match=pattern):
        CsvTrajectory.from_csv(write_csv(tmp_path / "bad.csv", header, rows))


def test_csv_data_errors(tmp_path: Path):
    # fewer than 6 rows, non-increasing time, NaN, non-numeric, first time not 0, contradictory units
    header = "t,x,y,z,roll,pitch,yaw"
    good = rest_rows()
    cases = []
    cases.append((good[:5], r"at least 6 data rows, got 5"))
    bad = good.copy()
    bad[4, 0] = bad[3, 0]
    cases.append((bad, r"strictly increasing; sample 4"))
    bad = good.copy().astype(object)
    bad[2, 3] = "nan"
    cases.append((bad, r"line 4, column 'z': value 'nan' is not finite"))
    bad = good.copy().astype(object)
    bad[2, 1] = "1,2"
    cases.append((bad, r"line 4: expected 7 values, got 8"))
    bad = good.copy().astype(object)
    bad[1, 2] = "abc"
    cases.append((bad, r"line 3, column 'y': 'abc' is not a number"))
    bad = good.copy()
    bad[:, 0] += 0.5
    cases.append((bad, r"first time must be 0 s, got 0\.5 s; subtract it"))
    for i, (rows, pattern) in enumerate(cases):
        with pytest.raises(CsvFormatError, match=pattern):
            CsvTrajectory.from_csv(write_csv(tmp_path / f"bad{i}.csv", header, rows))
    deg = write_csv(tmp_path / "deg.csv", "t,x,y,z,roll_deg,pitch_deg,yaw_deg", good)
    with pytest.raises(CsvFormatError, match="contradicts"):
        CsvTrajectory.from_csv(deg, angles="rad")
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    with pytest.raises(CsvFormatError, match="empty file"):
        CsvTrajectory.from_csv(empty)


def test_csv_spline_check_catches_noisy_data(tmp_path: Path):
    # derivative check (documented in CsvTrajectory): 1 micrometre of noise on 1 ms samples makes the
    # quintic spline's acceleration ring (~10 m/s^2); it is refused by default, a warning on request.
    c = Circle(duration=1.0)
    t = c.time_grid(1e-3)
    p = c.evaluate(t).p + 1e-6 * np.random.default_rng(3).standard_normal((t.size, 3))
    ang = np.zeros_like(p)
    with pytest.raises(CsvFormatError, match="position acceleration off by"):
        CsvTrajectory(t, p, ang)
    with pytest.warns(TrajectoryWarning) as record:
        CsvTrajectory(t, p, ang, on_check_failure="warn")
    assert any("disagrees with finite differences" in str(r.message) for r in record)
    # a kink (velocity jump) is caught too
    pk = c.evaluate(t).p.copy()
    pk[600:, 0] += 0.01 * (t[600:] - t[600])
    with pytest.raises(CsvFormatError, match="acceleration"):
        CsvTrajectory(t, pk, ang)


def test_csv_not_at_rest_warns_and_holds_pose(tmp_path: Path):
    # data not at rest at the end: a TrajectoryWarning; after the last sample the pose is held, twist 0
    t = np.linspace(0.0, 1.0, 21)
    p = np.column_stack([0.1 * t, 0 * t, 0.5 + 0 * t])
    with pytest.warns(TrajectoryWarning) as record:
        traj = CsvTrajectory(t, p, np.zeros_like(p))
    messages = " ".join(str(r.message) for r in record)
    assert "not at rest at the start" in messages and "not at rest at the end" in messages
    s = traj.evaluate(np.array([0.5, 1.0, 1.1]))
    np.testing.assert_allclose(s.v[:2], [[0.1, 0, 0]] * 2, atol=1e-12)
    np.testing.assert_allclose(s.p[2], [0.1, 0.0, 0.5], atol=1e-12)
    np.testing.assert_array_equal(s.v[2], 0.0)
    # bc="rest" forces zero velocity and acceleration at both ends
    rows = rest_rows(12)
    tr = CsvTrajectory(rows[:, 0], rows[:, 1:4], rows[:, 4:], bc="rest")
    ends = tr.evaluate(np.array([0.0, 1.0]))
    np.testing.assert_allclose(ends.v, 0.0, atol=1e-12)
    np.testing.assert_allclose(ends.a, 0.0, atol=1e-10)


def test_csv_unwraps_angles():
    # a yaw crossing +-pi in the data is unwrapped: R unchanged and the spline stays smooth
    t = np.linspace(0.0, 1.0, 41)
    yaw = np.pi - 0.2 + 0.4 * (10 * t**3 - 15 * t**4 + 6 * t**5)
    wrapped = np.angle(np.exp(1j * yaw))
    ang = np.column_stack([0 * t, 0 * t, wrapped])
    traj = CsvTrajectory(t, np.column_stack([0 * t, 0 * t, 0.5 + 0 * t]), ang)
    np.testing.assert_allclose(traj.angles[:, 2], yaw, atol=1e-12)
    w = traj.evaluate(t).w
    assert np.max(np.abs(w[:, 2])) < 1.0  # the smooth yaw rate peaks at 0.75 rad/s


# ---------------------------------------------------------------------------- leg space (needs kinematics)
def kinematics():
    """The lead's stewart_uq.kinematics, or skip until it provides the three functions."""
    kin = pytest.importorskip("stewart_uq.kinematics")
    missing = [n for n in ("leg_lengths", "jacobian", "leg_accelerations") if not hasattr(kin, n)]
    if missing:
        pytest.skip(f"stewart_uq.kinematics lacks {', '.join(missing)}")
    return kin


def test_joint_reference_home_and_derivatives():
    # docs/conventions.md: every leg is 0.53247 m long at home with RobotParameters.paper(); qdot and qddot of
    # joint_reference agree with central FD of q and qdot (IK, qdot = J^T [v; w], leg accelerations).
    kinematics()
    params = RobotParameters.paper()
    for traj in (Circle(duration=1.0), Rotation(duration=1.0)):
        home = joint_reference(traj, params, np.array([0.0, traj.t_end]))
        np.testing.assert_allclose(home.q, 0.53247, atol=5e-6)
        np.testing.assert_allclose(home.qdot, 0.0, atol=1e-12)
        t = smooth_times(traj, 101)
        ref = joint_reference(traj, params, t)
        assert ref.q.shape == ref.qdot.shape == ref.qddot.shape == (t.size, 6)
        np.testing.assert_allclose(
            ref.qdot, fd(lambda x, tr=traj: joint_reference(tr, params, x).q, t), atol=1e-8
        )
        np.testing.assert_allclose(
            ref.qddot, fd(lambda x, tr=traj: joint_reference(tr, params, x).qdot, t), atol=2e-6
        )


def test_rotation_amplitude_gives_circle_peak_leg_speed():
    # docs/conventions.md: A = 0.11831 rad makes the rotation's peak leg speed (max over legs and time of |qdot_i|,
    # nominal geometry) equal to the circle's at the same T (to the rounding of A, 1e-4 relative).
    kinematics()
    params = RobotParameters.paper()
    t = np.linspace(0.0, 1.0, 20_001)
    vc = np.max(np.abs(joint_reference(Circle(duration=1.0), params, t).qdot))
    vr = np.max(np.abs(joint_reference(Rotation(duration=1.0), params, t).qdot))
    assert vr == pytest.approx(vc, rel=1e-4)


def test_check_workspace():
    # the paper's trajectories at T = 1 s stay inside the default range (0.6, 1.4) x 0.53247 m and away
    # from singularities; a narrow range or a tiny max_condition raises WorkspaceError naming t and leg.
    kinematics()
    params = RobotParameters.paper()
    c = Circle(duration=1.0)
    summary = check_workspace(c, params)
    np.testing.assert_allclose(summary.leg_range, np.tile([0.6 * 0.53247, 1.4 * 0.53247], (6, 1)), rtol=1e-5)
    assert np.all(summary.q_min > 0.4) and np.all(summary.q_max < 0.7) and summary.max_condition < 1e3
    check_workspace(Rotation(duration=1.0), params)
    with pytest.raises(WorkspaceError, match=r"leg \d is .* m long at t = .* s, outside") as info:
        check_workspace(c, params, leg_range=(0.53, 0.535))
    err = info.value
    assert err.kind == "leg_length" and 1 <= err.leg <= 6 and 0.0 < err.time < 1.0
    assert not 0.53 <= err.value <= 0.535
    with pytest.raises(WorkspaceError, match=r"near-singular pose at t = 0 s") as info:
        check_workspace(c, params, max_condition=1.0)
    assert info.value.kind == "singular" and info.value.leg is None and info.value.time == 0.0
    with pytest.raises(ValueError, match="leg_range"):
        check_workspace(c, params, leg_range=(0.6, 0.5))
