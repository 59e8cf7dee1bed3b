"""Write ``motion.csv``: a figure-eight with a small roll, as a motion planner would export it.

The columns are named as another tool names them (``time_s, px_m, ...``, angles in degrees); ``study.toml``
maps them with ``[trajectory.columns]``.  The path starts and ends at rest at the home pose (a quintic time law).

    python examples/your_robot/make_motion.py   # rewrites examples/your_robot/motion.csv
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

T = 1.2  # motion time [s]
Z0 = 0.30  # home height of the robot of study.toml [m]
t = np.linspace(0.0, T, 241)  # 5 ms samples
tau = t / T
s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5  # quintic time law: rest at both ends
theta = 2 * np.pi * s
x = 0.02 * np.sin(theta)  # [m]
y = 0.01 * np.sin(2 * theta)  # [m]
z = Z0 + 0.005 * (1 - np.cos(theta))  # [m]
roll = 3.0 * np.sin(theta)  # [deg]
pitch = np.zeros_like(t)
yaw = 2.0 * np.sin(theta)  # [deg]
rows = np.column_stack([t, x, y, z, roll, pitch, yaw])
out = Path(__file__).with_name("motion.csv")
np.savetxt(out, rows, delimiter=",", fmt="%.9g", header="time_s,px_m,py_m,pz_m,rx_deg,ry_deg,rz_deg", comments="")
print(f"wrote {out}")
