"""Command-line interface: parse, build typed configs, call the library, write files."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from . import __version__


def _cmd_info(args: argparse.Namespace) -> int:
    from .dynamics import inverse_dynamics
    from .geometry import attachment_angles, inertial_properties
    from .kinematics import home_pose, jacobian
    from .params import Gains, RobotParameters

    p = RobotParameters.paper()
    ip = inertial_properties(p)
    pos, R = home_pose(p)
    z = np.zeros(3)
    f = inverse_dynamics(p, pos, R, z, z, z, z)
    J = jacobian(p, pos, R)
    g = Gains.paper()
    lines = [
        f"stewart-uq {__version__}: nominal robot (paper Table 1, MODEL.md defaults)",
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
        f"  friction: cu = {p.cu:g} N m s/rad, cp = {p.cp:g} N s/m, cs = {p.cs:g} N m s/rad",
        f"  static actuator forces at home [N] = {np.array2string(f, precision=4)}",
        f"  Jacobian condition number at home = {np.linalg.cond(J):.4g}",
        f"  gains: kP = {g.kp:g}, kD = {g.kd:g}, kI = {g.ki:g} (wr = 80 rad/s, xi = 1)",
    ]
    print("\n".join(lines))
    return 0


def _cmd_compile(args: argparse.Namespace) -> int:
    from .warmup import warm_up

    r = warm_up(single=True)
    state = "compiled (cache was empty" + (", helper process" if r.helper else "") + ")" if r.cold else "loaded"
    print(f"stewart-uq compile: kernels {state} in {r.wall_time:.1f} s")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``stewart-uq``."""
    parser = argparse.ArgumentParser(
        prog="stewart-uq",
        description="Dynamics, control and uncertainty analysis of 6-UPS Stewart-Gough robots.",
    )
    parser.add_argument("--version", action="version", version=f"stewart-uq {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    p_info = sub.add_parser("info", help="print the nominal robot")
    p_info.set_defaults(func=_cmd_info)
    p_comp = sub.add_parser("compile",
                            help="compile the kernels into numba's cache (studies and one-robot simulations)")
    p_comp.set_defaults(func=_cmd_compile)
    from . import _cli_study

    _cli_study.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``stewart-uq`` console script."""
    from .runner import CheckpointError

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except (ValueError, FileNotFoundError, CheckpointError) as exc:
        print(f"stewart-uq {args.command}: error: {exc}", file=sys.stderr)
        return 2


def _out_dir(path: str | Path) -> Path:
    out = Path(path)
    out.mkdir(parents=True, exist_ok=True)
    return out


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
