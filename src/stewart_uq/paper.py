"""The paper's numbers, stated once.

The paper this package reproduces studies a 6-UPS Stewart-Gough robot under a joint-space PID computed-torque
controller: its Table 1 gives the robot and the controller's poles, its Table 2 the dispersion levels of the nine
uncertain parameters, its section 5 the study sizes (ns = 195 Monte Carlo samples per speed, the circle swept
from Vmax = 0.2 to 1.0 m/s) whose results are its Figs. 4-9.  Everything else in the package is general: these
constants are only the *defaults* of :class:`~stewart_uq.params.RobotParameters`,
:class:`~stewart_uq.params.Gains`, :meth:`~stewart_uq.uncertainty.UncertaintyModel.paper` and the study
specification (:mod:`stewart_uq.study`).  See ``docs/paper.md`` for what the paper is and which of its results
the reproduction compares with.

This module imports nothing of the package, so that every layer may use it.  (The rotation speeds matched to the
circle's are computed by :func:`stewart_uq.trajectory.matched_rotation_speed`.)
"""

from __future__ import annotations

import math

__all__ = [
    "BOOTSTRAP",
    "CIRCLE_SPEEDS",
    "CONVERGENCE_N_MAX",
    "CONVERGENCE_TOL",
    "FORCE_CLAIM_PCT",
    "FORCE_CLAIM_TIME",
    "NS",
    "N_PATHS",
    "ROBOT",
    "SEED",
    "SIMULATE_CIRCLE_SPEED",
    "TABLE2",
    "WR",
    "XI",
]

#: Table 1: the robot [SI units, angles in rad], with the project's home height z0 and gravity g, which the
#: paper does not print.  ``mp`` is absent: the platform mass is that of its cylinder, rho_p pi rp^2 hp.
ROBOT: dict[str, float] = {
    "rp": 0.24,                    # platform joint circle radius [m]
    "phi_p": math.radians(110.0),  # platform joint spacing angle [rad]
    "rb": 0.29,                    # base joint circle radius [m]
    "phi_b": math.radians(32.0),   # base joint spacing angle [rad]
    "s": 0.5,                      # lower member share of the home leg length [-]
    "r_leg_u": 0.03,               # upper member radius [m]
    "r_leg_d": 0.03,               # lower member radius [m]
    "rho_p": 2697.0,               # platform density (aluminium) [kg/m^3]
    "rho_l": 7874.0,               # leg density (steel) [kg/m^3]
    "hp": 0.01,                    # platform thickness [m]
    "cu": 0.1,                     # universal joint friction [N m s/rad]
    "cp": 0.1,                     # prismatic joint friction [N s/m]
    "cs": 0.2,                     # spherical joint friction [N m s/rad]
    "z0": 0.5,                     # home height (project default) [m]
    "g": 9.81,                     # gravity (project default) [m/s^2]
}  # fmt: skip

#: Table 1: the controller's poles, natural frequency [rad/s] and damping ratio [-].
WR = 80.0
XI = 1.0

#: Table 2: dispersion levels delta of eq. (8) [-], in the paper's order (all normal laws).
TABLE2: tuple[tuple[str, float], ...] = (
    ("rp", 0.001), ("phi_p", 0.001), ("rb", 0.001), ("phi_b", 0.001), ("s", 0.001),
    ("mp", 0.02), ("cu", 0.1), ("cp", 0.1), ("cs", 0.1),
)  # fmt: skip

#: Section 5: Monte Carlo samples per speed (and base samples of the Sobol design).
NS = 195
#: Section 5.1: the circle's peak speeds Vmax [m/s].
CIRCLE_SPEEDS: tuple[float, ...] = (0.2, 0.4, 0.6, 0.8, 1.0)
#: Size of the convergence design and its relative tolerance (the project's check of the paper's ns).
CONVERGENCE_N_MAX = 1000
CONVERGENCE_TOL = 0.01
#: Bootstrap resamples of the Sobol intervals, paths drawn in Fig. 4 and the seed of every design.
BOOTSTRAP = 1000
N_PATHS = 20
SEED = 1
#: Section 5.1, Fig. 6: the leg-force claim, "a percentage variation of 31 %" of leg 1 at t = 0.47 s.
FORCE_CLAIM_TIME = 0.47
FORCE_CLAIM_PCT = 31.0
#: Peak speed of the circle in a single ``stewart-uq simulate`` [m/s] (the middle of the sweep).
SIMULATE_CIRCLE_SPEED = 0.6
