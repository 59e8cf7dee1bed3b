"""stewart-uq: dynamics, control and uncertainty analysis of 6-UPS Stewart-Gough robots.

The public API is re-exported here; the submodules hold the details:
:mod:`~stewart_uq.params`, :mod:`~stewart_uq.geometry`, :mod:`~stewart_uq.kinematics`,
:mod:`~stewart_uq.dynamics`, :mod:`~stewart_uq.trajectory`, :mod:`~stewart_uq.simulate`,
:mod:`~stewart_uq.uncertainty`, :mod:`~stewart_uq.sobol`, :mod:`~stewart_uq.testing`.
"""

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
from .params import Gains, ParameterError, RobotParameters
from .simulate import DEFAULT_DT, SimulationResult, Status, simulate
from .sobol import SobolConvergence, SobolDesign, SobolResult, analyze, index_convergence, sobol, sobol_design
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

__version__ = "0.1.0"

__all__ = [
    "DEFAULT_DT",
    "Circle",
    "CsvTrajectory",
    "ForwardKinematicsResult",
    "Gains",
    "JointSpaceDynamics",
    "LegMotion",
    "ParameterError",
    "RobotParameters",
    "Rotation",
    "Samples",
    "SimulationResult",
    "SobolConvergence",
    "SobolDesign",
    "SobolResult",
    "Status",
    "Trajectory",
    "UncertainParameter",
    "UncertaintyModel",
    "WorkspaceError",
    "__version__",
    "analyze",
    "base_points",
    "bias",
    "check_workspace",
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
    "mass_matrix",
    "model_terms",
    "platform_points",
    "sample",
    "sample_unit",
    "set_threads",
    "simulate",
    "sobol",
    "sobol_design",
]
