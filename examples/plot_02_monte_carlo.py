"""
A small Monte Carlo sweep
=========================

The uncertainties of the paper's Table 2 (0.1 % on the geometry, 2 % on the platform mass, 10 % on the joint
friction), 16 Latin hypercube samples at two peak speeds of the circle: the envelope of the tracking RMSE
against the speed (the paper's Fig. 5, here with a small batch) and the leg forces along the fastest run
(Fig. 6), with the zoomed spread across the samples.
"""

from stewart_uq.montecarlo import MonteCarloConfig, monte_carlo

mc = monte_carlo(MonteCarloConfig(speeds=(0.5, 1.0), n_samples=16, seed=1, n_paths=8))
print(mc.summary())
fig_rmse = mc.plot_rmse()

# %%
# The commanded forces of the six legs at the fastest speed: full scale on top, the spread across the 16
# samples (deviation from the mean) below.

fig_forces = mc.plot_forces()

# %%
# The platform paths: the deviations are micrometres on a path of centimetres, so the 3-D view magnifies
# them; the right panel shows them to scale.

fig_paths = mc.plot_paths()
