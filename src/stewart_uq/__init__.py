"""stewart-uq: dynamics, control and uncertainty analysis of 6-UPS Stewart-Gough robots.

The public API is re-exported here; the submodules hold the details, from the numerics up:
:mod:`~stewart_uq.params`, :mod:`~stewart_uq.uncertainty`, :mod:`~stewart_uq.geometry`,
:mod:`~stewart_uq.kinematics`, :mod:`~stewart_uq.dynamics`, :mod:`~stewart_uq.trajectory`,
:mod:`~stewart_uq.simulation`, :mod:`~stewart_uq.outputs`, :mod:`~stewart_uq.sobol_indices`, the study specification
:mod:`~stewart_uq.study`, the studies :mod:`~stewart_uq.montecarlo` and :mod:`~stewart_uq.sensitivity`,
:mod:`~stewart_uq.workflow` (a study run into a folder), :mod:`~stewart_uq.reproduction` and
:mod:`~stewart_uq.report`; the paper's numbers are in :mod:`~stewart_uq.paper`.
"""

__version__ = "0.1.0"

from ._threads import get_threads, set_threads
from .dynamics import (
    JointSpaceDynamics,
    bias,
    forward_dynamics,
    inverse_dynamics,
    joint_space_dynamics,
    mass_matrix,
    model_terms,
)
from .geometry import base_points, home_leg_length, inertial_properties, platform_points
from .kinematics import (
    ForwardKinematicsResult,
    LegMotion,
    forward_kinematics,
    home_pose,
    jacobian,
    leg_accelerations,
    leg_lengths,
    leg_motion,
    leg_rates,
)
from .montecarlo import (
    ConvergenceResult,
    MonteCarloConfig,
    MonteCarloResult,
    convergence_study,
    monte_carlo,
)
from .params import Gains, ParameterError, RobotParameters
from .reproduction import ReproduceResult, reproduce
from .sensitivity import SensitivityConfig, SensitivityResult, robot_sensitivity
from .simulation import DEFAULT_DT, SimulationResult, Status, simulate
from .sobol_indices import (
    SobolConvergence,
    SobolDesign,
    SobolResult,
    analyze,
    index_convergence,
    sobol,
    sobol_design,
)
from .study import (
    ControllerSpec,
    SimulationOptions,
    SpecError,
    Study,
    TrajectorySpec,
    load_study,
)
from .trajectory import (
    Circle,
    CsvTrajectory,
    Rotation,
    Trajectory,
    WorkspaceError,
    check_workspace,
    joint_reference,
)
from .uncertainty import Samples, UncertainParameter, UncertaintyModel, sample, sample_unit
from .workflow import run_all

__all__ = [
    "DEFAULT_DT",
    "Circle",
    "ControllerSpec",
    "ConvergenceResult",
    "CsvTrajectory",
    "ForwardKinematicsResult",
    "Gains",
    "JointSpaceDynamics",
    "LegMotion",
    "MonteCarloConfig",
    "MonteCarloResult",
    "ParameterError",
    "ReproduceResult",
    "RobotParameters",
    "Rotation",
    "Samples",
    "SensitivityConfig",
    "SensitivityResult",
    "SimulationOptions",
    "SimulationResult",
    "SobolConvergence",
    "SobolDesign",
    "SobolResult",
    "SpecError",
    "Status",
    "Study",
    "Trajectory",
    "TrajectorySpec",
    "UncertainParameter",
    "UncertaintyModel",
    "WorkspaceError",
    "__version__",
    "analyze",
    "base_points",
    "bias",
    "check_workspace",
    "convergence_study",
    "forward_dynamics",
    "forward_kinematics",
    "get_threads",
    "home_leg_length",
    "home_pose",
    "index_convergence",
    "inertial_properties",
    "inverse_dynamics",
    "jacobian",
    "joint_reference",
    "joint_space_dynamics",
    "leg_accelerations",
    "leg_lengths",
    "leg_motion",
    "leg_rates",
    "load_study",
    "mass_matrix",
    "model_terms",
    "monte_carlo",
    "platform_points",
    "reproduce",
    "robot_sensitivity",
    "run_all",
    "sample",
    "sample_unit",
    "set_threads",
    "simulate",
    "sobol",
    "sobol_design",
]
