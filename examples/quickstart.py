"""Quick tour of the stewart-uq API (runs headless in a few seconds once the kernels are compiled).

    python examples/quickstart.py [OUTDIR]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import scipy.stats

import stewart_uq as su
from stewart_uq.montecarlo import MonteCarloConfig, monte_carlo
from stewart_uq.testing import ishigami, ishigami_indices


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    robot = su.RobotParameters.paper()

    # 1. the model: static forces at home, and the forward/inverse dynamics round trip
    p, R = su.home_pose(robot)
    z = np.zeros(3)
    print("static forces at home [N]:", np.round(su.inverse_dynamics(robot, p, R, z, z, z, z), 4))

    # 2. one closed-loop simulation: the controller's model is the nominal robot, the plant has 2 % more
    #    platform mass
    traj = su.Circle(vmax=0.6)
    heavy = robot.replace(mp=1.02 * robot.platform_cylinder_mass())
    res = su.simulate(traj, heavy, controller_model=robot)
    print(f"circle at 0.6 m/s, +2 % mp: RMSE = {res.rmse():.3e} m, status {res.status_names}")
    res.plot().savefig(out / "quickstart_simulation.png")

    # 3. a small Monte Carlo sweep (Table 2 uncertainties, Latin hypercube)
    mc = monte_carlo(MonteCarloConfig(speeds=(0.5, 1.0), n_samples=16, seed=1))
    print(mc.summary())
    mc.plot_rmse().savefig(out / "quickstart_rmse.png")

    # 4. the Sobol estimator on the Ishigami function, against its exact indices
    r = su.sobol(ishigami, [scipy.stats.uniform(-np.pi, 2 * np.pi)] * 3, n=4096, seed=2,
                 scheme="first-and-total")
    _, total = ishigami_indices()
    print("Ishigami S_T estimated:", np.round(r.total, 3), " exact:", np.round(total, 3))


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("out/quickstart"))
