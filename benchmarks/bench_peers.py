"""Peers: stewart-uq's batched closed loop against MuJoCo, Pinocchio and SciPy on the same robot.

The paper's robot (``stewart_uq.RobotParameters.paper()``) is built in MuJoCo
as a closed-chain model:

* the platform: a free body with its mass and principal inertia, its frame at
  its centre of mass, at the home pose ``[0, 0, z0]``, ``R = I``;
* per leg a lower member hinged to the base at ``b_i`` by two revolute joints
  (a universal joint: the first axis fixed in the base, the second turned by
  the first), an upper member sliding along it (a slide joint, driven by a
  motor: the actuator force ``f_i``), and an equality ``connect`` constraint
  tying the upper member's tip to the platform's attachment point ``p_i``
  (the spherical joint, which closes the chain);
* the masses, centres of mass and transverse inertias of
  ``stewart_uq.inertial_properties``; the members' axial inertia is made
  negligible (1e-9 kg m^2) because stewart-uq's legs do not spin about their
  axis (docs/conventions.md, "Bodies"), ``--axial`` gives them the cylinders'
  ``m r^2 / 2`` instead;
* viscous friction: hinge damping ``cu`` on both universal-joint hinges, slide
  damping ``cp``; the spherical joint's ``cs`` has no counterpart (a
  ``connect`` equality is a constraint, not a joint, and carries no damping),
  so the checks compare with stewart-uq's robot with ``cs = 0`` (and report
  the gap to ``cs = 0.2``);
* gravity ``-z``, RK4, timestep 1 ms, contacts disabled, dense constraint
  Jacobian (about 10 % faster here than the default for this 24-dof model;
  the Newton solver converges in one iteration on the equality constraints).

Checks (printed): the static actuator forces at home (the forces whose
platform acceleration is zero, solved from MuJoCo's forward dynamics)
against ``stewart_uq.inverse_dynamics`` at rest (70.419 N per leg), and a short
open-loop rollout under the commanded forces of stewart-uq's nominal closed
loop (held over each 1 ms step) against the same open-loop forces integrated
by RK4 on ``stewart_uq.forward_dynamics``; and the same open-loop integration
under the forces of the nominal closed loop with the 1 kHz controller against
that closed loop (the same held forces, so the same motion: that loop's plant
gets the same kind of input as MuJoCo's rollout, forces held over each step).

Timed, in the same run:

* ``stewart_uq.simulate(Circle(vmax=1.0), plants, controller_model=robot,
  record_pose=False)`` on the 1950 plants of ``sample(UncertaintyModel.paper(),
  1950, seed=1)`` (all threads), and on one plant;
* the same with a 1 kHz digital controller (``control_period=1e-3``, the
  step: the controller runs at the first stage of every step and its forces
  are held over the step, as MuJoCo's rollout holds its controls), on the
  1950 plants and on one plant;
* ``mujoco.rollout.rollout`` of 1950 rollouts of the same duration with all
  cores (one ``MjData`` per thread) and with one thread; and with all cores
  under the 1 kHz loop's nominal forces, the MuJoCo side of that loop's
  ratio.  MuJoCo's rollout has no feedback controller: it replays open-loop controls, here the commanded
  forces of stewart-uq's nominal closed loop.  The rollouts therefore follow
  nearly the same motion as the closed loop, and what is timed is MuJoCo's
  integration of the plant (RK4, four forward-dynamics evaluations with the
  constraint solve per step); the controller stewart-uq also evaluates at every
  stage (forward kinematics, its model's dynamics) is extra work on its side;
* a Pinocchio closed chain: the same tree (free-flyer platform, RX-RY-PZ legs)
  with six 3-D loop-closure constraints, forward dynamics by
  ``pin.constraintDynamics`` (Baumgarte-stabilised), RK4 at 1 ms in a Python
  loop under the same open-loop forces, for a few rollouts;
* SciPy's ``solve_ivp`` (``simulate(..., method="scipy")``, DOP853, the full
  closed loop) for 2 samples.

Throughput = simulated seconds / wall second.  Beside each one-plant timing, a fixed pure-Python loop
(``probe.py``) times the core itself: on a shared virtual machine whose CPU runs at half speed for
seconds at a time, the one-plant figure is to be read at the probe it was measured with.  Install the peers with the
optional extra: ``pip install -e ".[peers]"`` (``mujoco>=3``, ``pin>=3.0``).

    PYTHONPATH=src python benchmarks/bench_peers.py [--quick] [--n 1950] [--axial]
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import time

import numpy as np

from probe import machine_probe  # this folder's probe.py

TARGET_BATCH_RATIO = 40.0  # issue 17: batch >= 40x MuJoCo's multi-threaded rollout
TARGET_ONE = 250.0  # simulated s per wall s for one plant
HOLD = 1e-3  # s: control_period of the digital controller, one RK4 step (forces held over each step)
AXIAL_TINY = 1e-9  # kg m^2: "no spin about the leg axis"


def cpu_model() -> str:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        for line in out.splitlines():
            if line.startswith("Model name:"):
                return line.split(":", 1)[1].strip()
    except (OSError, subprocess.CalledProcessError):
        pass
    return platform.processor() or "unknown"


# ----------------------------------------------------------------------------- the robot
def robot_data(robot, cs_zero: bool = True):
    import stewart_uq as su

    ip = su.inertial_properties(robot)
    b = np.asarray(su.base_points(robot), float)
    p = np.asarray(su.platform_points(robot), float)
    return dict(
        b=b, p=p, z0=float(robot.z0), g=float(robot.g), mp=float(ip.mp), Ip=np.asarray(ip.platform_inertia, float),
        m1=float(ip.m_lower), c1=float(ip.c_lower), I1=float(ip.i_lower),
        m2=float(ip.m_upper), c2=float(ip.c_upper), I2=float(ip.i_upper),
        I1a=float(ip.m_lower) * float(robot.r_leg_d) ** 2 / 2, I2a=float(ip.m_upper) * float(robot.r_leg_u) ** 2 / 2,
        l0=float(ip.l0), cu=float(robot.cu), cp=float(robot.cp), cs=float(robot.cs),
    )


def _rx(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _quat(R):
    """(w, x, y, z) of a rotation matrix (R close to a rotation with w > 0 here)."""
    w = 0.5 * np.sqrt(max(1e-300, 1 + R[0, 0] + R[1, 1] + R[2, 2]))
    return np.array([w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w)])


def home_leg_angles(rd):
    """U-joint angles (t1, t2) with s_i = Rx(t1) Ry(t2) e_z at home, shape (6, 2)."""
    L = np.array([0.0, 0.0, rd["z0"]]) + rd["p"] - rd["b"]
    s = L / np.linalg.norm(L, axis=1, keepdims=True)
    return np.stack([np.arctan(-s[:, 1] / s[:, 2]), np.arcsin(s[:, 0])], axis=1)


def mujoco_xml(rd, axial: bool = False) -> str:
    f = "{:.17g}".format
    ang = home_leg_angles(rd)
    i1a = rd["I1a"] if axial else AXIAL_TINY
    i2a = rd["I2a"] if axial else AXIAL_TINY
    legs, eqs, acts = [], [], []
    for i in range(6):
        R0 = _rx(ang[i, 0]) @ _ry(ang[i, 1])
        q = _quat(R0)
        ax1 = R0.T @ np.array([1.0, 0.0, 0.0])  # base x axis, in the lower member's home frame
        legs.append(f"""
    <body name="lower{i}" pos="{' '.join(map(f, rd['b'][i]))}" quat="{' '.join(map(f, q))}">
      <joint name="u1_{i}" type="hinge" axis="{' '.join(map(f, ax1))}" damping="{f(rd['cu'])}"/>
      <joint name="u2_{i}" type="hinge" axis="0 1 0" damping="{f(rd['cu'])}"/>
      <inertial pos="0 0 {f(rd['c1'])}" mass="{f(rd['m1'])}" diaginertia="{f(rd['I1'])} {f(rd['I1'])} {f(i1a)}"/>
      <body name="upper{i}" pos="0 0 {f(rd['l0'])}">
        <joint name="p_{i}" type="slide" axis="0 0 1" damping="{f(rd['cp'])}"/>
        <inertial pos="0 0 {f(-rd['c2'])}" mass="{f(rd['m2'])}" diaginertia="{f(rd['I2'])} {f(rd['I2'])} {f(i2a)}"/>
      </body>
    </body>""")
        eqs.append(f'    <connect body1="upper{i}" body2="platform" anchor="0 0 0" '
                   f'solref="0.002 1" solimp="0.9999 0.9999 0.001 0.5 2"/>')
        acts.append(f'    <motor joint="p_{i}" gear="1" ctrllimited="false"/>')
    ip = rd["Ip"]
    return f"""<mujoco model="stewart-uq paper robot">
  <option timestep="0.001" integrator="RK4" jacobian="dense" gravity="0 0 {f(-rd['g'])}">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <body name="platform" pos="0 0 {f(rd['z0'])}">
      <freejoint name="platform"/>
      <inertial pos="0 0 0" mass="{f(rd['mp'])}" diaginertia="{f(ip[0])} {f(ip[1])} {f(ip[2])}"/>
    </body>{''.join(legs)}
  </worldbody>
  <equality>
{chr(10).join(eqs)}
  </equality>
  <actuator>
{chr(10).join(acts)}
  </actuator>
</mujoco>
"""


def mujoco_static_forces(model):
    """Rigid statics at home from MuJoCo's own terms: actuator forces f and loop-closure forces lam with
    ``qfrc_bias = B f + Jc^T lam`` (gravity only, at rest; ``Jc`` the connect constraints' Jacobian, 18 x nv).

    (One forward evaluation with the platform's acceleration solved to zero would be off by ~3e-5
    relative: MuJoCo's constraints are soft, impedance at most 0.9999, so they yield at first.)"""
    import mujoco

    d = mujoco.MjData(model)
    mujoco.mj_forward(model, d)
    nv = model.nv
    Jc = np.zeros((3 * model.neq, nv))
    jp1, jp2 = np.zeros((3, nv)), np.zeros((3, nv))
    for k in range(model.neq):
        b1, b2 = model.eq_obj1id[k], model.eq_obj2id[k]
        x1 = d.xpos[b1] + d.xmat[b1].reshape(3, 3) @ model.eq_data[k, :3]  # anchor on body1
        mujoco.mj_jac(model, d, jp1, None, x1, b1)
        mujoco.mj_jac(model, d, jp2, None, x1, b2)
        Jc[3 * k : 3 * k + 3] = jp1 - jp2
    B = np.zeros((nv, model.nu))
    for a in range(model.nu):
        B[model.jnt_dofadr[model.actuator_trnid[a, 0]], a] = model.actuator_gear[a, 0]
    sol, *_ = np.linalg.lstsq(np.hstack([B, Jc.T]), d.qfrc_bias, rcond=None)
    resid = np.abs(np.hstack([B, Jc.T]) @ sol - d.qfrc_bias).max()
    return sol[: model.nu], resid


# ----------------------------------------------------------------------------- open-loop references
def _qmul(a, b):
    return np.array([a[0] * b[0] - a[1:] @ b[1:], *(a[0] * b[1:] + b[0] * a[1:] + np.cross(a[1:], b[1:]))])


def su_open_loop(robot, forces, nstep, dt=1e-3):
    """RK4 on stewart_uq.forward_dynamics, forces held over each step: platform positions (nstep + 1, 3)."""
    import stewart_uq as su
    from stewart_uq.rotations import quat_to_matrix

    def deriv(x, f):
        p, q, v, w = x[:3], x[3:7], x[7:10], x[10:]
        a, dw = su.forward_dynamics(robot, p, quat_to_matrix(q), v, w, f)
        return np.concatenate([v, 0.5 * _qmul(np.array([0.0, *w]), q), a, dw])

    x = np.array([0, 0, float(robot.z0), 1, 0, 0, 0, 0, 0, 0, 0, 0, 0], float)
    out = [x[:3].copy()]
    for k in range(nstep):
        f = forces[k]
        k1 = deriv(x, f)
        k2 = deriv(x + 0.5 * dt * k1, f)
        k3 = deriv(x + 0.5 * dt * k2, f)
        k4 = deriv(x + dt * k3, f)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        x[3:7] /= np.linalg.norm(x[3:7])
        out.append(x[:3].copy())
    return np.array(out)


def mujoco_rollout(model, datas, state0, controls, nstep, state_out=None):
    from mujoco import rollout

    return rollout.rollout(model, datas, state0, controls, nstep=nstep, state=state_out)[0]


# ----------------------------------------------------------------------------- Pinocchio closed chain
class PinChain:
    """Free-flyer platform + six RX-RY-PZ legs, six 3-D loop closures, constraintDynamics."""

    def __init__(self, rd, axial: bool = False):
        import pinocchio as pin

        self.pin = pin
        m = pin.Model()
        m.gravity = pin.Motion(np.array([0.0, 0.0, -rd["g"]]), np.zeros(3))
        fid = m.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "platform")
        m.appendBodyToJoint(fid, pin.Inertia(rd["mp"], np.zeros(3), np.diag(rd["Ip"])), pin.SE3.Identity())
        self.legs = []
        for i in range(6):
            jx = m.addJoint(0, pin.JointModelRX(), pin.SE3(np.eye(3), rd["b"][i]), f"u1_{i}")
            jy = m.addJoint(jx, pin.JointModelRY(), pin.SE3.Identity(), f"u2_{i}")
            I1 = np.diag([rd["I1"], rd["I1"], rd["I1a"] if axial else AXIAL_TINY])
            m.appendBodyToJoint(jy, pin.Inertia(rd["m1"], np.array([0.0, 0.0, rd["c1"]]), I1), pin.SE3.Identity())
            jz = m.addJoint(jy, pin.JointModelPZ(), pin.SE3.Identity(), f"p_{i}")
            I2 = np.diag([rd["I2"], rd["I2"], rd["I2a"] if axial else AXIAL_TINY])
            m.appendBodyToJoint(jz, pin.Inertia(rd["m2"], np.array([0.0, 0.0, -rd["c2"]]), I2), pin.SE3.Identity())
            self.legs.append((jx, jy, jz))
        self.model = m
        self.data = m.createData()
        cms = []
        for i, (_, _, jz) in enumerate(self.legs):
            c = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, m, jz, pin.SE3.Identity(), fid,
                                         pin.SE3(np.eye(3), rd["p"][i]), pin.ReferenceFrame.LOCAL)
            # Baumgarte drift correction, error dynamics (s + 100)^2
            c.setBaumgarteCorrectorParameters(pin.BaumgarteCorrectorParameters(1e4, 200.0))
            cms.append(c)
        self.cms = pin.StdVec_RigidConstraintModel()
        self.cds = pin.StdVec_RigidConstraintData()
        for c in cms:
            self.cms.append(c)
            self.cds.append(c.createData())
        self.prox = pin.ProximalSettings(1e-12, 1e-12, 1)
        pin.initConstraintDynamics(m, self.data, self.cms, self.cds)
        ang = home_leg_angles(rd)
        q0 = np.zeros(m.nq)
        q0[:3] = [0.0, 0.0, rd["z0"]]
        q0[6] = 1.0  # (x, y, z, w) quaternion
        for i, (jx, jy, jz) in enumerate(self.legs):
            q0[m.joints[jx].idx_q] = ang[i, 0]
            q0[m.joints[jy].idx_q] = ang[i, 1]
            q0[m.joints[jz].idx_q] = rd["l0"]
        self.q0 = q0
        self.damp = np.zeros(m.nv)
        self.act = []
        for jx, jy, jz in self.legs:
            self.damp[m.joints[jx].idx_v] = rd["cu"]
            self.damp[m.joints[jy].idx_v] = rd["cu"]
            self.damp[m.joints[jz].idx_v] = rd["cp"]
            self.act.append(m.joints[jz].idx_v)
        self.act = np.array(self.act)

    def accel(self, q, v, f):
        tau = -self.damp * v
        tau[self.act] += f
        return self.pin.constraintDynamics(self.model, self.data, q, v, tau, self.cms, self.cds, self.prox)

    def rollout(self, forces, nstep, dt=1e-3):
        """RK4 under forces held over each step; platform positions (nstep + 1, 3)."""
        pin, m = self.pin, self.model
        q, v = self.q0.copy(), np.zeros(m.nv)
        out = [q[:3].copy()]
        for k in range(nstep):
            f = forces[k]
            a1 = self.accel(q, v, f).copy()
            v2 = v + 0.5 * dt * a1
            q2 = pin.integrate(m, q, 0.5 * dt * v)
            a2 = self.accel(q2, v2, f).copy()
            v3 = v + 0.5 * dt * a2
            q3 = pin.integrate(m, q, 0.5 * dt * v2)
            a3 = self.accel(q3, v3, f).copy()
            v4 = v + dt * a3
            q4 = pin.integrate(m, q, dt * v3)
            a4 = self.accel(q4, v4, f).copy()
            q = pin.integrate(m, q, dt / 6 * (v + 2 * v2 + 2 * v3 + v4))
            v = v + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
            out.append(q[:3].copy())
        return np.array(out)


# ----------------------------------------------------------------------------- main
def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="195 rollouts, fewer repeats")
    ap.add_argument("--n", type=int, default=None, help="batch size (default 1950, 195 with --quick)")
    ap.add_argument("--reps", type=int, default=None, help="repeats of each batch timing (best is kept)")
    ap.add_argument("--axial", action="store_true", help="give the leg members their axial inertia m r^2 / 2")
    ap.add_argument("--pin-rollouts", type=int, default=2)
    ap.add_argument("--scipy-samples", type=int, default=2)
    ap.add_argument("--no-scipy", action="store_true")
    args = ap.parse_args()
    n = args.n or (195 if args.quick else 1950)
    reps = args.reps or (2 if args.quick else 3)

    import mujoco

    import stewart_uq as su
    from stewart_uq.trajectory import Circle

    ncpu = os.cpu_count() or 1
    # the whole benchmark is on the 1 ms step (sim_T = nstep * 1e-3); HOLD is one step
    assert su.SimulationOptions().dt == HOLD == 1e-3
    print(f"date (UTC): {time.strftime('%Y-%m-%d %H:%M', time.gmtime())}; CPU: {cpu_model()}, {ncpu} CPUs; "
          f"mujoco {mujoco.__version__}; stewart-uq threads {su.get_threads()}")
    print(f"load average at start: {os.getloadavg()}")

    robot = su.RobotParameters.paper()
    robot_cs0 = robot.replace(cs=0.0)
    traj = Circle(vmax=1.0)
    rd = robot_data(robot)
    model = mujoco.MjModel.from_xml_string(mujoco_xml(rd, axial=args.axial))
    print(f"MuJoCo model: nq={model.nq} nv={model.nv} nu={model.nu} neq={model.neq}; "
          f"cs (spherical joint friction) not represented")

    # ---- check 1: static forces at home
    z = np.zeros(3)
    f_su = su.inverse_dynamics(robot, np.array([0, 0, robot.z0]), np.eye(3), z, z, z, z)
    f_mj, resid = mujoco_static_forces(model)
    print(f"static forces at home: stewart-uq {np.round(f_su, 5)} N; MuJoCo {np.round(f_mj, 5)} N "
          f"(max diff {np.abs(f_mj - f_su).max():.2e} N; residual of the statics {resid:.1e} N)")

    # ---- nominal closed loop: the commanded forces (open-loop controls for the peers)
    nom = su.simulate(traj, robot, controller_model=robot, record_pose=True)
    forces = np.ascontiguousarray(nom.forces)  # (n_t, 6) at the 1 ms output grid
    nstep = forces.shape[0] - 1
    sim_T = nstep * 1e-3
    print(f"Circle(vmax=1.0): T = {traj.duration:.4f} s + {traj.settle} s settle = {sim_T:.3f} s, {nstep} steps")

    # ---- check 2: short open-loop rollout, same forces
    nchk = min(200, nstep)
    x_su0 = su_open_loop(robot_cs0, forces, nchk)
    x_su = su_open_loop(robot, forces, nchk)
    data1 = mujoco.MjData(model)
    st0 = np.empty(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(model, data1, st0, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    st = mujoco_rollout(model, [data1], st0[None], forces[None, :nchk], nchk)
    x_mj = np.vstack([st0[1:4], st[0, :, 1:4]])  # state = (time, qpos, ...): the platform position
    x_cl = nom.position[: nchk + 1]
    um = 1e6
    print(f"open-loop check over {nchk} ms (platform position, max over time of |difference|):")
    print(f"  MuJoCo vs stewart-uq cs=0   : {um * np.abs(x_mj - x_su0).max():9.2f} um")
    print(f"  MuJoCo vs stewart-uq cs=0.2 : {um * np.abs(x_mj - x_su).max():9.2f} um")
    print(f"  stewart-uq open loop vs its closed loop (drift of replaying held forces): "
          f"{um * np.abs(x_su - x_cl).max():9.2f} um; motion in this window {um * np.abs(x_cl - x_cl[0]).max():.0f} um")
    nom_h = su.simulate(traj, robot, controller_model=robot, record_pose=True, control_period=HOLD)
    x_h = su_open_loop(robot, np.ascontiguousarray(nom_h.forces), nchk)
    print(f"  the {1e3 * HOLD:g} ms digital controller's closed loop vs stewart-uq's open loop under its forces: "
          f"{um * np.abs(x_h - nom_h.position[: nchk + 1]).max():.3g} um (the forces are held over each step)")
    # without universal-joint friction: MuJoCo's hinge damping acts on both hinge rates, which include
    # the spin about the leg axis a real universal joint imposes; stewart-uq's -cu w_i has no spin part
    r00 = robot.replace(cs=0.0, cu=0.0)
    m00 = mujoco.MjModel.from_xml_string(mujoco_xml(robot_data(r00), axial=args.axial))
    st00 = mujoco_rollout(m00, [mujoco.MjData(m00)], st0[None], forces[None, :nchk], nchk)
    x_mj00 = np.vstack([st0[1:4], st00[0, :, 1:4]])
    x_su00 = su_open_loop(r00, forces, nchk)
    print(f"  MuJoCo vs stewart-uq, cs=cu=0: {um * np.abs(x_mj00 - x_su00).max():9.4f} um")
    pc = None
    try:
        pc = PinChain(rd, axial=args.axial)
        x_pin = pc.rollout(forces, nchk)
        print(f"  Pinocchio vs stewart-uq cs=0: {um * np.abs(x_pin - x_su0).max():9.2f} um; "
              f"Pinocchio vs MuJoCo: {um * np.abs(x_pin - x_mj).max():.4f} um")
    except Exception as e:  # pragma: no cover - optional peer
        print(f"  Pinocchio: not available ({type(e).__name__}: {e})")

    # ---- timings
    plants = su.sample(su.UncertaintyModel.paper(), n, seed=1).params
    one = plants.sample(0)  # built once: taking a plant out of the 1950 (about 0.2 ms) is not simulate's time
    for cp in (None, HOLD):  # load / compile
        su.simulate(traj, plants[:8], controller_model=robot, record_pose=False, control_period=cp)
        su.simulate(traj, one, controller_model=robot, record_pose=False, control_period=cp)
    nthr = ncpu
    datas = [mujoco.MjData(model) for _ in range(nthr)]
    state_out = np.empty((n, nstep, st0.size))
    ctrl = np.broadcast_to(forces[None, :nstep], (n, nstep, 6))
    ctrl = np.ascontiguousarray(ctrl)
    # the 1 kHz loop's nominal forces: what MuJoCo replays against that loop (its constraint solve depends on the
    # states it visits, so each loop is compared with MuJoCo under its own forces)
    ctrl_h = np.ascontiguousarray(np.broadcast_to(np.asarray(nom_h.forces)[None, :nstep], (n, nstep, 6)))
    mujoco_rollout(model, datas, np.tile(st0, (n, 1))[:8], ctrl[:8], nstep, state_out[:8])  # warm up the pool
    init = np.tile(st0, (n, 1))

    cpu = {"su": [], "suh": [], "mj": [], "mjh": []}  # CPU seconds (all threads of this process) per simulated second
    rmse = {}

    def t_su(key, cp):
        t0, c0 = time.perf_counter(), time.process_time()
        r = su.simulate(traj, plants, controller_model=robot, record_pose=False, control_period=cp)
        w, c = time.perf_counter() - t0, time.process_time() - c0
        assert np.all(np.asarray(r.status) == 0)
        cpu[key].append(c / r.stats["simulated_seconds"])
        rmse[key] = np.asarray(r.rmse())  # eq. (14) per plant [m]: the same in every repeat
        return r.stats["simulated_seconds"] / w

    def t_su1(cp):
        t0 = time.perf_counter()
        r = su.simulate(traj, one, controller_model=robot, record_pose=False, control_period=cp)
        return r.stats["simulated_seconds"] / (time.perf_counter() - t0)

    def t_mj(ds, key="mj"):
        t0, c0 = time.perf_counter(), time.process_time()
        out = mujoco_rollout(model, ds, init, ctrl if key == "mj" else ctrl_h, nstep, state_out)
        w, c = time.perf_counter() - t0, time.process_time() - c0
        assert np.all(np.isfinite(out[:, -1]))
        if len(ds) > 1:
            cpu[key].append(c / (n * sim_T))
        return n * sim_T / w

    rates = {"su": [], "mj": [], "suh": [], "mjh": [], "su1": [], "suh1": [], "mj1": []}
    loads = []
    probes = []  # machine_probe() before and after each one-plant timing [ms]
    for _ in range(reps):  # interleaved, so that a change of load hits both sides
        rates["su"].append(t_su("su", None))
        rates["mj"].append(t_mj(datas))
        rates["suh"].append(t_su("suh", HOLD))
        rates["mjh"].append(t_mj(datas, "mjh"))
        before = machine_probe()
        one_c, one_h = [], []
        for _ in range(5):  # alternating, so that a phase of the machine hits both
            one_c.append(t_su1(None))
            one_h.append(t_su1(HOLD))
        rates["su1"].append(max(one_c))
        rates["suh1"].append(max(one_h))
        probes.append((before, machine_probe()))
        loads.append(os.getloadavg()[0])
    rates["mj1"].append(t_mj(datas[:1]))
    print(f"load average after the batch timings: {os.getloadavg()}")
    mjT = mujoco_rollout(model, datas[:1], init[:1], ctrl[:1], nstep)
    print(f"MuJoCo final platform position (nominal controls) vs stewart-uq's closed loop: "
          f"{um * np.abs(mjT[0, -1, 1:4] - nom.position[-1]).max():.1f} um")

    pin_rate = None
    if pc is not None:
        t0 = time.perf_counter()
        for _ in range(args.pin_rollouts):
            pc.rollout(forces, nstep)
        pin_rate = args.pin_rollouts * sim_T / (time.perf_counter() - t0)
        t0 = time.perf_counter()
        for _ in range(2000):
            pc.accel(pc.q0, np.zeros(pc.model.nv), f_su)
        pin_eval_us = (time.perf_counter() - t0) / 2000 * 1e6
    scipy_rate = None
    if not args.no_scipy:
        k = args.scipy_samples
        t0 = time.perf_counter()
        r = su.simulate(traj, plants[:k], controller_model=robot, method="scipy", record_pose=False)
        scipy_rate = k * (r.time[-1] - r.time[0]) / (time.perf_counter() - t0)
    print(f"load average at the end: {os.getloadavg()}")

    best = {k: max(v) for k, v in rates.items()}
    ref = best["mj"]
    print()
    print(f"throughput, simulated s per wall s (best of {reps}; all runs: "
          + "; ".join(f"{k} " + ", ".join(f"{x:.0f}" for x in v) for k, v in rates.items()) + ")")
    print(f"{'what':<66} | {'sim s/wall s':>12} | {'vs MuJoCo x' + str(nthr):>12}")
    print("-" * 98)
    hz = f"{1e-3 / HOLD:g} kHz"
    refh = best["mjh"]  # the 1 kHz rows are against MuJoCo under the 1 kHz loop's forces
    rows = [
        (f"stewart-uq simulate, {n} plants, closed loop, {su.get_threads()} threads", best["su"], ref),
        ("stewart-uq simulate, 1 plant, closed loop", best["su1"], ref),
        (f"  the same, {n} plants, {hz} controller (forces held per step) [*]", best["suh"], refh),
        (f"  the same, 1 plant, {hz} controller [*]", best["suh1"], refh),
        (f"MuJoCo rollout, {n} rollouts, open loop, {nthr} threads", best["mj"], ref),
        (f"  the same under the {hz} loop's forces [*]", best["mjh"], refh),
        (f"MuJoCo rollout, {n} rollouts, open loop, 1 thread", best["mj1"], ref),
    ]
    if pin_rate is not None:
        rows.append((f"Pinocchio constraintDynamics + Python RK4, {args.pin_rollouts} rollouts, open loop",
                     pin_rate, ref))
    if scipy_rate is not None:
        rows.append((f"SciPy solve_ivp DOP853 (simulate method='scipy'), {args.scipy_samples} samples", scipy_rate,
                     ref))
    for name, rate, r0 in rows:
        print(f"{name:<66} | {rate:12.3g} | {rate / r0:12.3g}")
    print(f"[*] against MuJoCo under the {hz} loop's forces; the other rows against MuJoCo under the continuous loop's")
    print()
    for key, mkey, what in (("su", "mj", "controller at every RK4 stage"),
                            ("suh", "mjh", f"{hz} controller, against MuJoCo under its forces")):
        paired = [a / b for a, b in zip(rates[key], rates[mkey], strict=True)]
        print(f"{what}: paired ratios (each stewart-uq batch against the MuJoCo batch right after it): "
              + ", ".join(f"{x:.1f}x" for x in paired))
        cpu_su, cpu_mj = min(cpu[key]), min(cpu[mkey])
        print(f"  CPU time per simulated second (all threads, least of the repeats; insensitive to other jobs): "
              f"stewart-uq {1e3 * cpu_su:.3f} ms, MuJoCo {1e3 * cpu_mj:.2f} ms: ratio {cpu_mj / cpu_su:.1f}x")
        ratio = best[key] / best[mkey]
        # issue 17's target is for the default loop (the controller at every stage); the 1 kHz loop is a cheaper one
        verdict = (f"target >= {TARGET_BATCH_RATIO:g}x: {'met' if ratio >= TARGET_BATCH_RATIO else 'NOT MET'}"
                   if key == "su" else "a cheaper workload than the target's, which is for the controller at every stage")
        print(f"  batch ratio stewart-uq / MuJoCo ({nthr} threads): {ratio:.1f}x ({verdict})")
    e_c, e_h = rmse["su"], rmse["suh"]
    print(f"what the {hz} controller costs in tracking: RMSE of the joint error over the {n} plants, median "
          f"{1e6 * np.median(e_h):.3f} um (controller at every stage {1e6 * np.median(e_c):.3f} um), "
          f"largest {1e6 * e_h.max():.3f} um ({1e6 * e_c.max():.3f} um)")
    print("1-min load average after each repeat: " + ", ".join(f"{x:.2f}" for x in loads))
    print(f"one plant, controller at every stage: {best['su1']:.0f} sim s / wall s (target >= {TARGET_ONE:g}: "
          f"{'met' if best['su1'] >= TARGET_ONE else 'NOT MET'}); {hz} controller: {best['suh1']:.0f}")
    print("machine probe (a fixed pure-Python loop, least of 3) before and after each repeat's one-plant timings: "
          + ", ".join(f"{a:.1f}/{b:.1f} ms" for a, b in probes)
          + "; one plant in the same repeats: " + ", ".join(f"{x:.0f}" for x in rates["su1"])
          + f"; with the {hz} controller: " + ", ".join(f"{x:.0f}" for x in rates["suh1"]))
    if pin_rate is not None:
        print(f"Pinocchio: one constraintDynamics call (Python call included) {pin_eval_us:.1f} us")
    per_stage = 1e9 / best["su"] / 4 / 1000 * su.get_threads()  # ns of one thread per sample-stage
    print(f"stewart-uq: {per_stage:.0f} ns of one core per sample and RK4 stage (closed loop: plant + controller)")
    per_step = 1e9 / best["suh"] / 1000 * su.get_threads()
    print(f"stewart-uq, {hz} controller: {per_step:.0f} ns of one core per sample and 1 ms step (four plant stages, "
          f"one controller evaluation)")
    mj_stage = 1e9 / best["mj1"] / 4 / 1000
    print(f"MuJoCo: {mj_stage:.0f} ns of one core per rollout and RK4 stage (plant only)")


if __name__ == "__main__":
    main()
