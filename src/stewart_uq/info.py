"""A text summary of a study's nominal robot and controller (``stewart-uq info``)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .study import Study

__all__ = ["robot_summary"]


def robot_summary(study: Study | None = None) -> str:
    """Geometry, masses, inertias, friction, static forces and gains of the study's robot.

    Parameters
    ----------
    study : Study, optional
        Default: the paper's study.

    Returns
    -------
    str
        Lines with units; the static actuator forces hold the platform at home against gravity [N].
    """
    from . import __version__, paper
    from .dynamics import inverse_dynamics
    from .geometry import attachment_angles, inertial_properties
    from .kinematics import home_pose, jacobian
    from .study import Study

    study = Study() if study is None else study
    p = study.robot
    ip = inertial_properties(p)
    pos, R = home_pose(p)
    z = np.zeros(3)
    f = inverse_dynamics(p, pos, R, z, z, z, z)
    J = jacobian(p, pos, R)
    g = study.controller.gains
    c = study.controller
    which = f"from {study.source}" if study.source else "the paper's Table 1 with the project's defaults"
    gains = (f"kP = {g.kp:g} 1/s^2, kD = {g.kd:g} 1/s, kI = {g.ki:g} 1/s^3"
             + (f" (wr = {paper.WR if c.wr is None else c.wr:g} rad/s, xi = {paper.XI if c.xi is None else c.xi:g})"
                if c.kp is None else ""))
    lines = [
        f"stewart-uq {__version__}: nominal robot ({which})",
        f"  rp = {p.rp:.4g} m, phi_p = {np.degrees(p.phi_p):.4g} deg, rb = {p.rb:.4g} m, "
        f"phi_b = {np.degrees(p.phi_b):.4g} deg, s = {p.s:.4g}",
        f"  base angles psi [deg]     = {np.array2string(np.degrees(attachment_angles(p.phi_b)), precision=2)}",
        f"  platform angles Psi [deg] = {np.array2string(np.degrees(attachment_angles(p.phi_p)), precision=2)}",
        f"  home pose p0 = [0, 0, {p.z0:.4g}] m, home leg length l0 = {ip.l0:.6f} m",
        f"  platform: mp = {float(ip.mp):.4f} kg, I (Ixx, Iyy, Izz) = "
        f"{np.array2string(ip.platform_inertia, precision=5)} kg m^2",
        f"  lower member: {float(ip.m_lower):.4f} kg, length {float(ip.len_lower):.5f} m, "
        f"I_transverse = {float(ip.i_lower):.5f} kg m^2",
        f"  upper member: {float(ip.m_upper):.4f} kg, length {float(ip.len_upper):.5f} m, "
        f"I_transverse = {float(ip.i_upper):.5f} kg m^2",
        *([f"  legs spin with their universal joints (leg_spin = 'universal', first axis base x): axial inertia "
           f"{float(ip.ia_lower):.5g} + {float(ip.ia_upper):.5g} kg m^2 per leg"] if p.leg_spin == "universal" else []),
        f"  friction: cu = {p.cu:g} N m s/rad, cp = {p.cp:g} N s/m, cs = {p.cs:g} N m s/rad",
        f"  static actuator forces at home [N] = {np.array2string(f, precision=4)}",
        f"  Jacobian condition number at home = {np.linalg.cond(J):.4g}",
        f"  gains: {gains}",
    ]
    return "\n".join(lines)
