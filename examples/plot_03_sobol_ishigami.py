"""
Sobol indices of a function with known answers
==============================================

The estimator behind the robot's sensitivity study, on the Ishigami function, whose first-order and total
indices are known exactly: the estimates with their bootstrap intervals, and their convergence with the base
sample size.  No robot simulation here, so this example runs in a second.
"""

import numpy as np
import scipy.stats

import stewart_uq as su
from stewart_uq.testing import ishigami, ishigami_indices

r = su.sobol(ishigami, [scipy.stats.uniform(-np.pi, 2 * np.pi)] * 3, n=2048, seed=2,
             scheme="first-and-total", bootstrap=200)
first, total = ishigami_indices()
print("S_i  estimated:", np.round(r.first, 3), " exact:", np.round(first, 3))
print("S_Ti estimated:", np.round(r.total, 3), " exact:", np.round(total, 3))
fig = r.plot(title="Ishigami function: Sobol' indices, n = 2048")

# %%
# Convergence on nested prefixes of one design.

d = su.sobol_design(3, 2048, seed=3, scheme="first-and-total")
y = ishigami(d.physical([scipy.stats.uniform(-np.pi, 2 * np.pi)] * 3))
conv = su.index_convergence(d, y, names=("x1", "x2", "x3"), bootstrap=100, seed=4)
fig_conv = conv.plot(title="Ishigami function: convergence of the Sobol' indices")
