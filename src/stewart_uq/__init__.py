"""stewart-uq: dynamics, control and uncertainty analysis of 6-UPS Stewart-Gough robots.

The public API is re-exported here; the submodules hold the details, from the numerics up:
:mod:`~stewart_uq.params`, :mod:`~stewart_uq.rotations`, :mod:`~stewart_uq.uncertainty`, :mod:`~stewart_uq.geometry`,
:mod:`~stewart_uq.kinematics`, :mod:`~stewart_uq.dynamics`, :mod:`~stewart_uq.trajectory` (and its files
:mod:`~stewart_uq.trajectory_csv`, in leg space :mod:`~stewart_uq.joint_space`),
:mod:`~stewart_uq.simulation`, :mod:`~stewart_uq.outputs`, :mod:`~stewart_uq.sobol_indices`, the study specification
:mod:`~stewart_uq.study`, the studies :mod:`~stewart_uq.montecarlo` and :mod:`~stewart_uq.sensitivity`,
:mod:`~stewart_uq.workflow` (a study run into a folder), :mod:`~stewart_uq.reproduction` and
:mod:`~stewart_uq.report`; the paper's numbers are in :mod:`~stewart_uq.paper`.
"""

__version__ = "0.1.0"

import importlib
from typing import TYPE_CHECKING, Any

#: Public names and the module that defines each.  They are imported on first use (PEP 562), so that
#: ``import stewart_uq`` (and the command line's start and its Ctrl-C handling) costs nothing until a name is
#: used; :func:`dir` and ``from stewart_uq import *`` see them all.
_EXPORTS: dict[str, str] = {
    "get_threads": "_threads",
    "set_threads": "_threads",
    "JointSpaceDynamics": "dynamics",
    "bias": "dynamics",
    "forward_dynamics": "dynamics",
    "inverse_dynamics": "dynamics",
    "joint_space_dynamics": "dynamics",
    "mass_matrix": "dynamics",
    "model_terms": "dynamics",
    "base_points": "geometry",
    "home_leg_length": "geometry",
    "inertial_properties": "geometry",
    "platform_points": "geometry",
    "ForwardKinematicsResult": "kinematics",
    "LegMotion": "kinematics",
    "forward_kinematics": "kinematics",
    "home_pose": "kinematics",
    "jacobian": "kinematics",
    "leg_accelerations": "kinematics",
    "leg_lengths": "kinematics",
    "leg_motion": "kinematics",
    "leg_rates": "kinematics",
    "ConvergenceResult": "montecarlo",
    "MonteCarloConfig": "montecarlo",
    "MonteCarloResult": "montecarlo",
    "convergence_study": "montecarlo",
    "monte_carlo": "montecarlo",
    "ModelFormResult": "modelform",
    "model_form": "modelform",
    "Gains": "params",
    "ParameterError": "params",
    "RobotParameters": "params",
    "ReproduceResult": "reproduction",
    "reproduce": "reproduction",
    "SensitivityConfig": "sensitivity",
    "SensitivityResult": "sensitivity",
    "robot_sensitivity": "sensitivity",
    "DEFAULT_DT": "simulation",
    "SimulationResult": "simulation",
    "Status": "simulation",
    "simulate": "simulation",
    "SobolConvergence": "sobol_indices",
    "SobolDesign": "sobol_indices",
    "SobolResult": "sobol_indices",
    "analyze": "sobol_indices",
    "index_convergence": "sobol_indices",
    "sobol": "sobol_indices",
    "sobol_design": "sobol_indices",
    "ControllerSpec": "study",
    "SimulationOptions": "simulation",
    "SimulationSpec": "study",
    "SpecError": "study",
    "Study": "study",
    "TrajectorySpec": "study",
    "load_study": "study",
    "Circle": "trajectory",
    "CsvTrajectory": "trajectory",
    "Rotation": "trajectory",
    "Trajectory": "trajectory",
    "WorkspaceError": "joint_space",
    "check_workspace": "joint_space",
    "joint_reference": "joint_space",
    "Samples": "uncertainty",
    "UncertainParameter": "uncertainty",
    "UncertaintyModel": "uncertainty",
    "sample": "uncertainty",
    "sample_unit": "uncertainty",
    "run_all": "workflow",
}


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'stewart_uq' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))


if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs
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
    from .joint_space import WorkspaceError, check_workspace, joint_reference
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
    from .modelform import ModelFormResult, model_form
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
    from .simulation import DEFAULT_DT, SimulationOptions, SimulationResult, Status, simulate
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
        SimulationSpec,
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
    "ModelFormResult",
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
    "SimulationSpec",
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
    "model_form",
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
