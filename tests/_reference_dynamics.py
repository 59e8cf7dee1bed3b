"""Independent reference mechanics of the 6-UPS robot (test helper).

Nothing here uses :mod:`stewart_uq`'s kinematics or dynamics: the robot is
rebuilt from the *raw* fields of a ``RobotParameters`` (Table 1 of the
paper plus the docs/conventions.md defaults) and from the modelling description of
docs/conventions.md only (paper eq. 1 for the attachment points; solid cylinders, or hollow tubes
as the outer minus the inner cylinder, or massless members, or the given mass
properties (``legs``); member lengths fixed by the robot's own home leg length;
no spin of the legs about their axes, or (``leg_spin = "universal"``) the
members' orientation of a universal joint RX(t1) RY(t2) about the base x axis
then the member's, built from its joint angles; viscous joint friction).  The package's analytic Newton-Euler
assembly (``_kernels.py``) is validated against it.

Contents
--------
* :class:`RefRobot` -- attachment points, masses, centres of mass, inertias.
* body kinematics of the 13 moving bodies (platform + 2 members x 6 legs)
  as explicit functions of the pose, differentiated by complex step (exact
  first derivatives) and an 8th-order central difference (accelerations);
* :func:`kane_generalized_force` -- ``J f`` by the principle of virtual power
  (Kane's equations) with body-by-body inertia forces;
* :func:`energy` -- kinetic and potential energy and dissipation from the
  explicit body-velocity formulas (for the power balance);
* :func:`potential_gradient` -- ``dV/dx`` by complex step (virtual-work statics);
* :class:`SinesMotion` -- smooth pose trajectories with analytic twists;
* :func:`pinocchio_generalized_force` -- the same ``J f`` from Pinocchio's RNEA
  on an equivalent open tree (optional engine).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# ----------------------------------------------------------------------------- small helpers
#: 8th-order central first-derivative weights at offsets -4..4 (Fornberg).
FD8 = np.array([1 / 280, -4 / 105, 1 / 5, -4 / 5, 0.0, 4 / 5, -1 / 5, 4 / 105, -1 / 280])
FD8_OFFSETS = np.arange(-4, 5)
CS_STEP = 1e-30  # complex step (first derivatives exact to rounding)


def skew(x):
    """[x]x for x (..., 3) (complex allowed)."""
    x = np.asarray(x)
    z = np.zeros_like(x[..., 0])
    return np.stack(
        [
            np.stack([z, -x[..., 2], x[..., 1]], axis=-1),
            np.stack([x[..., 2], z, -x[..., 0]], axis=-1),
            np.stack([-x[..., 1], x[..., 0], z], axis=-1),
        ],
        axis=-2,
    )


def vee(S):
    """Axial vector of the skew part of S (..., 3, 3)."""
    A = 0.5 * (S - np.swapaxes(S, -1, -2))
    return np.stack([A[..., 2, 1], A[..., 0, 2], A[..., 1, 0]], axis=-1)


def expso3(phi):
    """exp([phi]x) by Rodrigues, analytic in phi (complex step safe: no abs, series near 0)."""
    phi = np.asarray(phi)
    th2 = np.sum(phi * phi, axis=-1)
    small = np.abs(th2) < 1e-2
    th = np.sqrt(np.where(small, 1.0, th2))
    # Taylor series to theta^8 (error < 1e-12 relative for |theta| < 0.1)
    a_ser = 1 - th2 / 6 + th2**2 / 120 - th2**3 / 5040 + th2**4 / 362880
    b_ser = 0.5 - th2 / 24 + th2**2 / 720 - th2**3 / 40320 + th2**4 / 3628800
    a = np.where(small, a_ser, np.sin(th) / th)
    b = np.where(small, b_ser, (1 - np.cos(th)) / np.where(small, 1.0, th2))
    K = skew(phi)
    eye = np.broadcast_to(np.eye(3), K.shape)
    return eye + a[..., None, None] * K + b[..., None, None] * (K @ K)



def random_states(rng, n, z0=0.5, dp=0.04, dphi=0.15):
    """Random states: pose within dp / dphi of home; v ~ 0.3 m/s, w ~ 1 rad/s, a ~ 3 m/s^2, dw ~ 10 rad/s^2."""
    p = np.array([0.0, 0.0, z0]) + rng.uniform(-dp, dp, (n, 3))
    R = expso3(rng.uniform(-dphi, dphi, (n, 3)) / math.sqrt(3))
    return (p, R, 0.3 * rng.normal(size=(n, 3)), rng.normal(size=(n, 3)),
            3.0 * rng.normal(size=(n, 3)), 10.0 * rng.normal(size=(n, 3)))


def rel_err(x, ref):
    """Largest absolute difference relative to the largest absolute reference value."""
    return float(np.max(np.abs(np.asarray(x) - ref)) / np.max(np.abs(ref)))

def rot_x(t):
    c, s = np.cos(t), np.sin(t)
    o, z = np.ones_like(t), np.zeros_like(t)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2)


def rot_y(t):
    c, s = np.cos(t), np.sin(t)
    o, z = np.ones_like(t), np.zeros_like(t)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)


def rot_z(t):
    c, s = np.cos(t), np.sin(t)
    o, z = np.ones_like(t), np.zeros_like(t)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)


def fd8(fun, t0, h):
    """d/dt fun at t0 by the 8th-order central difference with step h (fun returns an array)."""
    return sum(c * np.asarray(fun(t0 + k * h)) for c, k in zip(FD8, FD8_OFFSETS, strict=True) if c != 0.0) / h


# ----------------------------------------------------------------------------- the robot
@dataclass(frozen=True)
class RefRobot:
    """One robot rebuilt from the raw parameter fields (SI units)."""

    b: np.ndarray  # (6, 3) base points in {B}
    pp: np.ndarray  # (6, 3) platform points in {P}
    z0: float
    mp: float
    Ip: np.ndarray  # (3,) principal platform inertia in {P}
    m1: float
    c1: float
    I1n: float  # transverse inertia of the lower member about its centre of mass
    I1a: float  # axial inertia (never enters: no spin)
    m2: float
    c2: float
    I2n: float
    I2a: float
    cu: float
    cp: float
    cs: float
    g: float
    #: first axis of the universal joints (fixed in the base) with leg_spin = "universal"; None: no spin
    spin_axis: np.ndarray | None = None

    @property
    def gvec(self) -> np.ndarray:
        return np.array([0.0, 0.0, -self.g])

    @classmethod
    def from_params(cls, prm) -> RefRobot:  # prm: a single stewart_uq.RobotParameters
        def angles(phi):
            # paper eq. (1): psi_i = i pi/3 - phi/2 (i odd), psi_i = psi_{i-1} + phi (i even)
            out = []
            for i in range(1, 7):
                out.append(i * math.pi / 3 - phi / 2 if i % 2 == 1 else out[-1] + phi)
            return np.array(out)

        def circle(r, phi):
            a = angles(phi)
            return np.stack([r * np.cos(a), r * np.sin(a), np.zeros(6)], axis=1)

        rp, rb, hp = float(prm.rp), float(prm.rb), float(prm.hp)
        b = circle(rb, float(prm.phi_b))
        pp = circle(rp, float(prm.phi_p))
        z0 = float(prm.z0)
        # home leg length: the distance B_1 -> P_1 at p = [0, 0, z0], R = I (all six are equal)
        l0 = float(np.linalg.norm(np.array([0.0, 0.0, z0]) + pp[0] - b[0]))
        # per-joint errors move the joint centres only; the members keep the nominal home length l0
        if getattr(prm, "base_offsets", None) is not None:
            b = b + np.asarray(prm.base_offsets, dtype=float)
        if getattr(prm, "platform_offsets", None) is not None:
            pp = pp + np.asarray(prm.platform_offsets, dtype=float)
        m_cyl = float(prm.rho_p) * math.pi * rp**2 * hp
        mp = m_cyl if prm.mp is None else float(prm.mp)
        # solid cylinder (axis z): Ixx = Iyy = m (3 r^2 + h^2) / 12, Izz = m r^2 / 2
        Ip = np.array([mp * (3 * rp**2 + hp**2) / 12, mp * (3 * rp**2 + hp**2) / 12, mp * rp**2 / 2])
        s, rho = float(prm.s), float(prm.rho_l)

        def solid(radius, length):
            m = rho * math.pi * radius**2 * length
            return m, m * (3 * radius**2 + length**2) / 12, m * radius**2 / 2

        legs = getattr(prm, "legs", "solid")

        def member(radius, length):
            # (mass, centre of mass from the joint, transverse and axial inertia about the centre of mass)
            if legs == "massless":
                return 0.0, length / 2, 0.0, 0.0
            m, In, Ia = solid(radius, length)
            if legs == "hollow":
                # a tube is the outer solid cylinder minus the inner one (same axis, same centre of mass):
                # masses and inertias subtract
                mi, Ini, Iai = solid(radius - float(prm.leg_wall), length)
                m, In, Ia = m - mi, In - Ini, Ia - Iai
            return m, length / 2, In, Ia

        # members = "nominal": given member lengths instead of the own home leg length's
        given = getattr(prm, "len_lower", None) is not None
        L1 = float(prm.len_lower) if given else s * l0
        L2 = float(prm.len_upper) if given else (1 - s) * l0
        if legs == "given":
            def fld(name):
                v = getattr(prm, name)
                return 0.0 if v is None else float(v)

            m1, c1, I1n, I1a = fld("m_lower"), fld("c_lower"), fld("i_lower"), fld("ia_lower")
            m2, c2, I2n, I2a = fld("m_upper"), fld("c_upper"), fld("i_upper"), fld("ia_upper")
        else:
            m1, c1, I1n, I1a = member(float(prm.r_leg_d), L1)
            m2, c2, I2n, I2a = member(float(prm.r_leg_u), L2)
        # docs/conventions.md: the first axis of every universal joint is the base x axis
        axis = np.array([1.0, 0.0, 0.0]) if getattr(prm, "leg_spin", "none") == "universal" else None
        return cls(b, pp, z0, mp, Ip, m1, c1, I1n, I1a, m2, c2, I2n, I2a,
                   float(prm.cu), float(prm.cp), float(prm.cs), float(prm.g), axis)

    def replace_friction(self, cu=0.0, cp=0.0, cs=0.0) -> RefRobot:
        d = dict(self.__dict__)
        d.update(cu=cu, cp=cp, cs=cs)
        return RefRobot(**d)


# ----------------------------------------------------------------------------- body kinematics
def legs(rob: RefRobot, p, R):
    """Leg vectors from the pose (complex allowed): P_i = R p_i, l_i, s_i."""
    P = np.einsum("...ij,kj->...ki", R, rob.pp)  # (..., 6, 3)
    L = np.asarray(p)[..., None, :] + P - rob.b
    l = np.sqrt(np.sum(L * L, axis=-1))  # no abs: complex-step safe
    s = L / l[..., None]
    return P, L, l, s


def body_configuration(rob: RefRobot, p, R):
    """Centres of mass of the 13 bodies (13, 3), platform R and leg axes s (6, 3).

    Body order: 0 platform, 1..6 lower members (centre of mass c1 from B_i),
    7..12 upper members (centre of mass c2 from P_i, i.e. at l_i - c2 from B_i).
    """
    P, _, l, s = legs(rob, p, R)
    x_low = rob.b + rob.c1 * s
    x_up = np.asarray(p)[None, :] + P - rob.c2 * s
    com = np.concatenate([np.asarray(p)[None, :], x_low, x_up], axis=0)
    return com, R, s, l


def quadratic_path(p, R, v, w, a, dw):
    """Pose path through (p, R) with twist (v, w) and acceleration (a, dw) at t = 0.

    p(t) = p + v t + a t^2/2, R(t) = exp([w t + dw t^2/2]x) R: the angular
    velocity of R(t) in {B} is w and its derivative dw at t = 0.
    """
    p, R, v, w, a, dw = (np.asarray(x, dtype=float) for x in (p, R, v, w, a, dw))

    def path(t):
        return p + v * t + 0.5 * a * t * t, expso3(w * t + 0.5 * dw * t * t) @ R

    return path


def joint_frame(axis):
    """Rotation C whose first column is the U joint's first axis and whose third is e_z made normal to it."""
    u = np.asarray(axis, dtype=float)
    e3 = np.array([0.0, 0.0, 1.0]) - u[2] * u
    e3 = e3 / np.linalg.norm(e3)
    return np.stack([u, np.cross(e3, u), e3], axis=1)


def member_orientation(rob: RefRobot, s):
    """Orientation (6, 3, 3) of the members of a universal joint: C Rx(t1) Ry(t2), the member axis C^T s = Rx Ry e_z.

    The joint angles come from the leg direction (leg_joint_angles; complex allowed, for complex steps).
    """
    C = joint_frame(rob.spin_axis)
    t1, t2 = leg_joint_angles(np.einsum("ji,...kj->...ki", C, s))
    return np.einsum("ij,...kjl->...kil", C, rot_x(t1) @ rot_y(t2))


def body_velocities(rob: RefRobot, path, t):
    """Centre-of-mass velocities (13, 3), angular velocities (13, 3) and leg rates (6,) at time t.

    First derivatives by complex step of the explicit configuration; the
    platform's angular velocity is vee(dR/dt R^T), each member's s x ds/dt
    (no spin about the leg axis, docs/conventions.md), or with a universal
    joint (``rob.spin_axis``) vee(dRm/dt Rm^T) of its orientation Rm.
    """
    pc, Rc = path(t + 1j * CS_STEP)
    com, Rz, s, l = body_configuration(rob, pc, Rc)
    vcom = com.imag / CS_STEP
    Rdot = Rz.imag / CS_STEP
    sdot = s.imag / CS_STEP
    if rob.spin_axis is not None:
        Rm = member_orientation(rob, s)
        w_leg = vee((Rm.imag / CS_STEP) @ np.swapaxes(Rm.real, -1, -2))
    R, s = Rz.real, s.real
    w_p = vee(Rdot @ R.T)
    if rob.spin_axis is None:
        w_leg = np.cross(s, sdot)
    omega = np.concatenate([w_p[None, :], w_leg, w_leg], axis=0)
    return vcom, omega, l.imag / CS_STEP


def body_inertias(rob: RefRobot, R, s):
    """Inertia tensors (13, 3, 3) about the centres of mass, in {B}."""
    Ip = R @ np.diag(rob.Ip) @ R.T
    E = np.eye(3)
    ss = np.einsum("ki,kj->kij", s, s)
    I1 = rob.I1n * (E - ss) + rob.I1a * ss
    I2 = rob.I2n * (E - ss) + rob.I2a * ss
    return np.concatenate([Ip[None], I1, I2], axis=0)


def body_masses(rob: RefRobot):
    return np.concatenate([[rob.mp], np.full(6, rob.m1), np.full(6, rob.m2)])


def partial_velocities(rob: RefRobot, p, R):
    """Partial velocities w.r.t. the twist nu = [v; w]: V (6, 13, 3), Omega (6, 13, 3), J (6, 6).

    Row k is the body motion produced by the unit twist e_k (velocities are
    linear in the twist); J[k, i] = d ldot_i / d nu_k, i.e. ldot = J^T nu.
    """
    V = np.empty((6, 13, 3))
    Om = np.empty((6, 13, 3))
    J = np.empty((6, 6))
    z = np.zeros(3)
    for k in range(6):
        e = np.zeros(6)
        e[k] = 1.0
        path = quadratic_path(p, R, e[:3], e[3:], z, z)
        V[k], Om[k], J[k] = body_velocities(rob, path, 0.0)
    return V, Om, J


def kane_generalized_force(rob: RefRobot, p, R, v, w, a, dw, h=1e-3):
    """``J f`` by the principle of virtual power (Kane), and the reference Jacobian.

    J f = sum_b V_b^T m_b (a_b - g) + Omega_b^T (I_b alpha_b + omega_b x I_b omega_b) + dD/dnu,

    with D = 1/2 sum_i [cu |w_i|^2 + cp ldot_i^2 + cs |w_i - w|^2] the Rayleigh
    dissipation function.  Body accelerations come from an 8th-order central
    difference (step h [s]) of the complex-step body velocities along the
    quadratic path through the state.

    Returns
    -------
    Q : (6,) generalised force (= J f), J : (6, 6) reference Jacobian.
    """
    path = quadratic_path(p, R, v, w, a, dw)
    _, omega, ldot = body_velocities(rob, path, 0.0)
    acc = fd8(lambda t: body_velocities(rob, path, t)[0], 0.0, h)
    alpha = fd8(lambda t: body_velocities(rob, path, t)[1], 0.0, h)
    _, R0, s, _ = body_configuration(rob, *path(0.0))
    Ib = body_inertias(rob, R0, s)
    m = body_masses(rob)
    V, Om, J = partial_velocities(rob, p, R)
    lin = m[:, None] * (acc - rob.gvec)
    Iw = np.einsum("bij,bj->bi", Ib, omega)
    rot = np.einsum("bij,bj->bi", Ib, alpha) + np.cross(omega, Iw)
    Q = np.einsum("kbi,bi->k", V, lin) + np.einsum("kbi,bi->k", Om, rot)
    # friction: dD/dnu (U joint on the lower member, P joint along the leg, S joint between
    # the upper member and the platform)
    w_leg = omega[1:7]
    w_rel = w_leg - omega[0]
    Om_leg = Om[:, 1:7]
    Om_rel = Om_leg - Om[:, :1]
    Q = Q + rob.cu * np.einsum("kbi,bi->k", Om_leg, w_leg)
    Q = Q + rob.cp * J @ ldot
    Q = Q + rob.cs * np.einsum("kbi,bi->k", Om_rel, w_rel)
    return Q, J


def kane_inverse_dynamics(rob: RefRobot, p, R, v, w, a, dw):
    """Actuator forces f from :func:`kane_generalized_force` (solve J f = Q)."""
    Q, J = kane_generalized_force(rob, p, R, v, w, a, dw)
    return np.linalg.solve(J, Q)


# ----------------------------------------------------------------------------- energy (explicit formulas)
def energy(rob: RefRobot, p, R, v, w):
    """Kinetic energy T, potential energy V and dissipated power D, vectorised over leading axes.

    Explicit body velocities (the brief's formulas, all in {B}):
      platform  T = 1/2 mp |v|^2 + 1/2 w . (R diag(I) R^T) w
      leg i     dL/dt = v + w x P_i, ldot = s . dL/dt, w_leg = s x dL/dt / l,
                lower member v_c = c1 (w_leg x s), upper v_c = ldot s + (l - c2)(w_leg x s),
                T = 1/2 m |v_c|^2 + 1/2 I_transverse |w_leg|^2
      V = g * (mp z_p + sum_i m1 z_c1 + m2 z_c2)
      D = sum_i cu |w_leg|^2 + cp ldot^2 + cs |w_leg - w|^2.
    With a universal joint (``rob.spin_axis``) the members also spin: sigma = Omega . s = dt1/dt (u . s) for the
    joint angle t1 of leg_joint_angles in the joint frame, dt1/dt = (s'_y ds'_z - s'_z ds'_y) / (s'_y^2 + s'_z^2)
    (the derivative of t1 = atan(-s'_y / s'_z), s' = C^T s, ds/dt = w_leg x s); T gains 1/2 (I1a + I2a) sigma^2 and
    w_leg becomes w_leg + sigma s in D.
    """
    p, R, v, w = (np.asarray(x, dtype=float) for x in (p, R, v, w))
    P, _, l, s = legs(rob, p, R)
    Ldot = v[..., None, :] + np.cross(w[..., None, :], P)
    ldot = np.sum(s * Ldot, axis=-1)
    w_leg = np.cross(s, Ldot) / l[..., None]
    ws = np.cross(w_leg, s)
    v1 = rob.c1 * ws
    v2 = ldot[..., None] * s + (l - rob.c2)[..., None] * ws
    Ipw = np.einsum("...ij,j,...kj,...k->...i", R, rob.Ip, R, w)
    T = 0.5 * rob.mp * np.sum(v * v, -1) + 0.5 * np.sum(w * Ipw, -1)
    wl2 = np.sum(w_leg * w_leg, -1)
    T = T + np.sum(0.5 * rob.m1 * np.sum(v1 * v1, -1) + 0.5 * rob.m2 * np.sum(v2 * v2, -1)
                   + 0.5 * (rob.I1n + rob.I2n) * wl2, -1)
    if rob.spin_axis is not None:
        C = joint_frame(rob.spin_axis)
        sp = np.einsum("ji,...kj->...ki", C, s)
        dsp = np.einsum("ji,...kj->...ki", C, np.cross(w_leg, s))
        dt1 = (sp[..., 1] * dsp[..., 2] - sp[..., 2] * dsp[..., 1]) / (sp[..., 1] ** 2 + sp[..., 2] ** 2)
        sigma = dt1 * np.sum(s * rob.spin_axis, -1)
        T = T + np.sum(0.5 * (rob.I1a + rob.I2a) * sigma**2, -1)
        w_leg = w_leg + sigma[..., None] * s
        wl2 = np.sum(w_leg * w_leg, -1)
    z1 = rob.b[:, 2] + rob.c1 * s[..., 2]
    z2 = p[..., None, 2] + P[..., 2] - rob.c2 * s[..., 2]
    V = rob.g * (rob.mp * p[..., 2] + np.sum(rob.m1 * z1 + rob.m2 * z2, -1))
    wr = w_leg - w[..., None, :]
    D = np.sum(rob.cu * wl2 + rob.cp * ldot**2 + rob.cs * np.sum(wr * wr, -1), -1)
    return T, V, D, ldot


def potential(rob: RefRobot, p, R):
    """Gravity potential of the 13 bodies (complex allowed): g * sum_b m_b z_b."""
    com, _, _, _ = body_configuration(rob, p, R)
    return rob.g * np.sum(body_masses(rob) * com[:, 2])


def potential_gradient(rob: RefRobot, p, R):
    """dV/dx (6,) w.r.t. translation of p and a base-frame rotation exp([dphi]x) R, by complex step."""
    p = np.asarray(p, dtype=float)
    R = np.asarray(R, dtype=float)
    grad = np.empty(6)
    for k in range(6):
        e = np.zeros(6)
        e[k] = CS_STEP
        grad[k] = potential(rob, p + 1j * e[:3], expso3(1j * e[3:]) @ R).imag / CS_STEP
    return grad


def reference_jacobian(rob: RefRobot, p, R):
    """J (6, 6) with J[k, i] = d l_i / d x_k (complex step; x = translation, base-frame rotation)."""
    p = np.asarray(p, dtype=float)
    R = np.asarray(R, dtype=float)
    J = np.empty((6, 6))
    for k in range(6):
        e = np.zeros(6)
        e[k] = CS_STEP
        J[k] = legs(rob, p + 1j * e[:3], expso3(1j * e[3:]) @ R)[2].imag / CS_STEP
    return J


# ----------------------------------------------------------------------------- smooth motions
class SinesMotion:
    """p(t) = p0 + sum of sines, R(t) = Rz(g(t)) Ry(b(t)) Rx(a(t)) with angles sums of sines.

    Twist and acceleration are analytic: w = g' e_z + b' Rz e_y + a' Rz Ry e_x
    (angular velocity in {B} of the fixed-axis XYZ sequence) and its derivative.
    """

    def __init__(self, rng, p0, amp_p=0.03, amp_r=0.1, freqs=(1.0, 2.5, 4.0), nterms=3):
        self.p0 = np.asarray(p0, dtype=float)
        self.Ap = rng.uniform(-1, 1, (nterms, 3)) * amp_p / nterms
        self.Ar = rng.uniform(-1, 1, (nterms, 3)) * amp_r / nterms
        self.om = 2 * np.pi * rng.uniform(freqs[0], freqs[-1], (nterms, 6))
        self.ph = rng.uniform(0, 2 * np.pi, (nterms, 6))

    def _sines(self, t, A, om, ph):
        t = np.asarray(t, dtype=float)[..., None, None]
        x = om * t + ph
        return (np.sum(A * np.sin(x), -2), np.sum(A * om * np.cos(x), -2), np.sum(-A * om**2 * np.sin(x), -2))

    def __call__(self, t):
        dp, v, a = self._sines(t, self.Ap, self.om[:, :3], self.ph[:, :3])
        ang, dang, ddang = self._sines(t, self.Ar, self.om[:, 3:], self.ph[:, 3:])
        al, be, ga = ang[..., 0], ang[..., 1], ang[..., 2]
        Rz, Ry, Rx = rot_z(ga), rot_y(be), rot_x(al)
        ez = np.array([0.0, 0.0, 1.0])
        u2 = Rz[..., :, 1]  # Rz e_y
        Rzy = Rz @ Ry
        u3 = Rzy[..., :, 0]  # Rz Ry e_x
        w12 = dang[..., 2, None] * ez + dang[..., 1, None] * u2
        w = w12 + dang[..., 0, None] * u3
        dw = (ddang[..., 2, None] * ez + ddang[..., 1, None] * u2
              + dang[..., 1, None] * np.cross(dang[..., 2, None] * ez, u2)
              + ddang[..., 0, None] * u3 + dang[..., 0, None] * np.cross(w12, u3))
        return self.p0 + dp, Rzy @ Rx, v, w, a, dw


# ----------------------------------------------------------------------------- Pinocchio (optional)
def leg_joint_angles(s):
    """U-joint angles with s = Rx(t1) Ry(t2) e_z: t2 = asin(s_x), t1 = atan(-s_y / s_z) (s_z > 0)."""
    return np.arctan(-s[..., 1] / s[..., 2]), np.arcsin(s[..., 0])


def build_pinocchio_model(rob: RefRobot, axial_inertia: bool = False):
    """An open tree equivalent to the robot with the S joints cut.

    Root: a free-flyer platform; six chains B_i -> RX -> RY (lower member) ->
    PZ (upper member).  The leg members get their transverse inertia and, unless
    ``axial_inertia``, zero inertia about the leg axis (the package's legs
    do not spin; a real U joint makes them spin, which only the axial inertia
    would feel).
    """
    import pinocchio as pin

    model = pin.Model()
    model.gravity = pin.Motion(np.array([0.0, 0.0, -rob.g]), np.zeros(3))
    fid = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "platform")
    model.appendBodyToJoint(fid, pin.Inertia(rob.mp, np.zeros(3), np.diag(rob.Ip)), pin.SE3.Identity())
    for i in range(6):
        jx = model.addJoint(0, pin.JointModelRX(), pin.SE3(np.eye(3), rob.b[i]), f"u1_{i}")
        jy = model.addJoint(jx, pin.JointModelRY(), pin.SE3.Identity(), f"u2_{i}")
        I1 = np.diag([rob.I1n, rob.I1n, rob.I1a if axial_inertia else 0.0])
        model.appendBodyToJoint(jy, pin.Inertia(rob.m1, np.array([0.0, 0.0, rob.c1]), I1), pin.SE3.Identity())
        jz = model.addJoint(jy, pin.JointModelPZ(), pin.SE3.Identity(), f"p_{i}")
        I2 = np.diag([rob.I2n, rob.I2n, rob.I2a if axial_inertia else 0.0])
        # the prismatic coordinate is the leg length: the joint frame sits at P_i
        model.appendBodyToJoint(jz, pin.Inertia(rob.m2, np.array([0.0, 0.0, -rob.c2]), I2), pin.SE3.Identity())
    return model


def _tree_coordinates(rob: RefRobot, path, t):
    """Free-flyer pose and leg joint coordinates (t1, t2, l) along a path (complex allowed)."""
    p, R = path(t)
    _, _, l, s = legs(rob, p, R)
    t1, t2 = leg_joint_angles(s)
    return p, R, np.stack([t1, t2, l], axis=-1)  # (6, 3)


def pinocchio_generalized_force(model, rob: RefRobot, p, R, v, w, a, dw, h=1e-3):
    """``J f`` from Pinocchio's RNEA on the tree, projected on the closed-chain twist.

    With the tree coordinates Q(x) and Qdot = Phi nu (nu = [v; w] in {B}), the
    principle of virtual power gives J f = Phi^T tau_tree(Q, Qdot, Qddot),
    tau_tree = RNEA (gravity included; no friction).
    """
    import pinocchio as pin

    data = model.createData()
    path = quadratic_path(p, R, v, w, a, dw)

    def rates(tt):
        qc = _tree_coordinates(rob, path, tt + 1j * CS_STEP)[2]
        return qc.imag / CS_STEP

    qd = rates(0.0)
    qdd = fd8(rates, 0.0, h)
    p0, R0, q0 = _tree_coordinates(rob, path, 0.0)
    R0 = np.asarray(R0)
    quat = pin.Quaternion(R0)
    q = np.concatenate([p0, quat.coeffs(), q0.reshape(-1)])
    # free-flyer velocity is the local twist [R^T v; R^T w]; its derivative the spatial
    # acceleration [R^T a - w_l x v_l; R^T dw]
    vl, wl = R0.T @ np.asarray(v, float), R0.T @ np.asarray(w, float)
    al = R0.T @ np.asarray(a, float) - np.cross(wl, vl)
    dwl = R0.T @ np.asarray(dw, float)
    vq = np.concatenate([vl, wl, qd.reshape(-1)])
    aq = np.concatenate([al, dwl, qdd.reshape(-1)])
    tau = pin.rnea(model, data, q, vq, aq)
    # Phi: d Qdot / d nu (free-flyer rows R^T, leg rows by complex step)
    Phi = np.zeros((model.nv, 6))
    Phi[:3, :3] = R0.T
    Phi[3:6, 3:] = R0.T
    z = np.zeros(3)
    for k in range(6):
        e = np.zeros(6)
        e[k] = 1.0
        pk = quadratic_path(p, R, e[:3], e[3:], z, z)
        qc = _tree_coordinates(rob, pk, 1j * CS_STEP)[2]
        Phi[6:, k] = (qc.imag / CS_STEP).reshape(-1)
    return Phi.T @ tau
