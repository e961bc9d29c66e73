"""wmrsim: dynamics of wheeled mobile robots.

The body-frame model ``D zeta_dot + n(zeta) = tau`` of a planar rigid body with
an offset centre of mass, its kinematics ``eta_dot = J(psi) zeta`` and its
inertial-frame form ``D_eta eta_ddot + n_eta = tau_eta``; forward and inverse
dynamics, integrators, scenario files, plots and animation.

Quick start
-----------
>>> import wmrsim
>>> robot = wmrsim.Robot(mass=10.0, inertia=0.1, viscous=0.5)
>>> run = wmrsim.simulate(robot, wrench=[1.0, 0.5, 0.0], duration=100.0, dt=0.1)
>>> run.zeta[-1].round(3).tolist()   # u -> 2 m/s, v -> 1 m/s after five time constants
[1.987, 0.993, 0.0]
"""

from importlib.metadata import PackageNotFoundError, version

from wmrsim.batch import BatchResult, RobotBatch, simulate_batch
from wmrsim.config import simulate_scenario
from wmrsim.dynamics import (
    body_wrench,
    coriolis_vector,
    forward_dynamics,
    friction_wrench,
    inertial_bias,
    inertial_forward_dynamics,
    inertial_inverse_dynamics,
    inertial_mass_matrix,
    inertial_wrench,
    inverse_dynamics,
    kinetic_energy,
    mass_matrix,
    power,
    steady_state,
)
from wmrsim.errors import ConfigError, SimulationError, WmrsimWarning
from wmrsim.inputs import (
    ConstantWrench,
    PiecewiseWrench,
    SineWrench,
    TableWrench,
    Wrench,
)
from wmrsim.integrators import METHODS
from wmrsim.kinematics import (
    body_to_inertial,
    body_velocity_from_path,
    inertial_to_body,
    rotation,
    rotation_rate,
)
from wmrsim.robot import Robot
from wmrsim.simulate import simulate, simulate_kinematics
from wmrsim.trajectory import Trajectory

try:
    __version__ = version("wmrsim")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0"

__all__ = [
    "METHODS",
    "BatchResult",
    "RobotBatch",
    "ConfigError",
    "ConstantWrench",
    "PiecewiseWrench",
    "Robot",
    "SimulationError",
    "SineWrench",
    "TableWrench",
    "Trajectory",
    "WmrsimWarning",
    "Wrench",
    "__version__",
    "body_to_inertial",
    "body_velocity_from_path",
    "body_wrench",
    "coriolis_vector",
    "forward_dynamics",
    "friction_wrench",
    "inertial_bias",
    "inertial_forward_dynamics",
    "inertial_inverse_dynamics",
    "inertial_mass_matrix",
    "inertial_to_body",
    "inertial_wrench",
    "inverse_dynamics",
    "kinetic_energy",
    "mass_matrix",
    "power",
    "rotation",
    "rotation_rate",
    "simulate",
    "simulate_batch",
    "simulate_kinematics",
    "simulate_scenario",
    "steady_state",
]
