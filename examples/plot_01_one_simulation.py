"""
One robot, one trajectory
=========================

The nominal robot of the paper's Table 1 at rest, then one closed-loop simulation: the nominal computed-torque
controller drives a robot whose platform is 2 % heavier than the controller believes, along the circle at a
peak speed of 0.6 m/s.  Units are SI; the joint errors are in micrometres.
"""

import numpy as np

import stewart_uq as su

robot = su.RobotParameters.paper()
p, R = su.home_pose(robot)
z = np.zeros(3)
print("home leg length [m]:", round(float(su.home_leg_length(robot)), 5))
print("static actuator forces at home [N]:", np.round(su.inverse_dynamics(robot, p, R, z, z, z, z), 4))

# %%
# The closed loop.  ``simulate`` returns a :class:`~stewart_uq.simulation.SimulationResult`; its ``plot``
# returns a matplotlib figure (never shown, the backend is left alone).

heavy = robot.replace(mp=1.02 * robot.platform_cylinder_mass())
res = su.simulate(su.Circle(vmax=0.6), heavy)
print(f"RMSE = {1e6 * res.rmse():.4f} um, status {res.status_names}")
fig = res.plot()
