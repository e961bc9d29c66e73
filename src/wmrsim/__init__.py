"""wmrsim: dynamics of wheeled mobile robots.

The body-frame model ``D zeta_dot + n(zeta) = tau`` of a planar rigid body with
an offset centre of mass, its kinematics ``eta_dot = J(psi) zeta`` and its
inertial-frame form ``D_eta eta_ddot + n_eta = tau_eta``; forward and inverse
dynamics, integrators, wheel layouts, controllers, scenario files, plots and
animation.

The names below are the public API. They load on first use (so the command
line starts fast); the code lives in the layer subpackages ``physics``,
``sim``, ``control``, ``io`` and ``viz`` (README, "Layout").

Quick start
-----------
>>> import wmrsim
>>> robot = wmrsim.Robot(mass=10.0, inertia=0.1, viscous=0.5)
>>> run = wmrsim.simulate(robot, wrench=[1.0, 0.5, 0.0], duration=100.0, dt=0.1)
>>> run.zeta[-1].round(3).tolist()   # u -> 2 m/s, v -> 1 m/s after five time constants
[1.987, 0.993, 0.0]
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from wmrsim import _compat

#: Each public name and the module that defines it.
_PUBLIC: dict[str, str] = {
    **dict.fromkeys(("ConfigError", "OutputError", "SimulationError", "WmrsimWarning"),
                    "wmrsim.errors"),
    "Robot": "wmrsim.physics.robot",
    **dict.fromkeys(("body_wrench", "coriolis_vector", "forward_dynamics", "friction_wrench",
                     "inertial_bias", "inertial_forward_dynamics", "inertial_inverse_dynamics",
                     "inertial_mass_matrix", "inertial_wrench", "inverse_dynamics",
                     "kinetic_energy", "mass_matrix", "power", "steady_state"),
                    "wmrsim.physics.dynamics"),
    **dict.fromkeys(("body_to_inertial", "body_velocity_from_path", "inertial_to_body",
                     "rotation", "rotation_rate"), "wmrsim.physics.kinematics"),
    **dict.fromkeys(("Wheel", "WheelLayout", "differential", "mecanum_4", "omni_3", "preset",
                     "skid_steer_4"), "wmrsim.physics.wheels"),
    "SkidFriction": "wmrsim.physics.skid_steer",
    **dict.fromkeys(("DCMotor", "drive_inertia", "with_drive_train"),
                    "wmrsim.physics.drivetrain"),
    **dict.fromkeys(("MotorDrive", "SpeedLoop", "body_speed_setpoints"), "wmrsim.sim.motors"),
    **dict.fromkeys(("ConstantWrench", "PiecewiseWrench", "Schedule", "SineWrench",
                     "TableWrench", "Wrench"), "wmrsim.sim.inputs"),
    "METHODS": "wmrsim.sim.integrators",
    **dict.fromkeys(("SkidSteerDrive", "WheelDrive"), "wmrsim.sim.drives"),
    **dict.fromkeys(("DifferentialDrive", "HolonomicDrive", "RigidBody", "SimulationOptions",
                     "SkidSteer", "SlidingDifferential"), "wmrsim.sim.models"),
    **dict.fromkeys(("PosePath", "simulate", "simulate_differential", "simulate_kinematics"),
                    "wmrsim.sim.simulate"),
    "Trajectory": "wmrsim.sim.trajectory",
    **dict.fromkeys(("Animation", "animate"), "wmrsim.viz.animation"),
    **dict.fromkeys(("CustomBody", "CustomModel"), "wmrsim.sim.custom"),
    **dict.fromkeys(("BatchResult", "RobotBatch", "simulate_batch"), "wmrsim.sim.batch"),
    **dict.fromkeys(("Circle", "FigureEight", "HeadingProfile", "Line", "Quintic", "Reference",
                     "Waypoints"), "wmrsim.control.references"),
    **dict.fromkeys(("body_pd", "computed_torque", "required_wrench", "saturate",
                     "tracking_error"), "wmrsim.control"),
    **dict.fromkeys(("Linearization", "linearize", "linearize_along"),
                    "wmrsim.control.linearize"),
    **dict.fromkeys(("Kanayama", "PointOffset"), "wmrsim.control.nonholonomic"),
    "simulate_scenario": "wmrsim.io.scenario",
    "sweep": "wmrsim.studies.run",
    "load_sweep": "wmrsim.studies.spec",
}

__all__ = sorted([*_PUBLIC, "__version__"])

_compat.install()


def __getattr__(name: str) -> Any:
    if name in _PUBLIC:
        value = getattr(importlib.import_module(_PUBLIC[name]), name)
        globals()[name] = value  # later lookups skip this function
        return value
    if name == "__version__":
        from wmrsim._version import version

        globals()[name] = version()
        return globals()[name]
    if name in _compat.MOVED:  # an old module path, e.g. wmrsim.dynamics
        return importlib.import_module(f"wmrsim.{name}")
    raise AttributeError(f"module 'wmrsim' has no attribute {name!r}")


def __dir__() -> list[str]:
    return __all__


if TYPE_CHECKING:  # the same names for type checkers and editors
    from wmrsim.control import body_pd, computed_torque, required_wrench, saturate, tracking_error
    from wmrsim.control.linearize import Linearization, linearize, linearize_along
    from wmrsim.control.nonholonomic import Kanayama, PointOffset
    from wmrsim.control.references import (
        Circle,
        FigureEight,
        HeadingProfile,
        Line,
        Quintic,
        Reference,
        Waypoints,
    )
    from wmrsim.errors import ConfigError, OutputError, SimulationError, WmrsimWarning
    from wmrsim.io.scenario import simulate_scenario
    from wmrsim.physics.drivetrain import DCMotor, drive_inertia, with_drive_train
    from wmrsim.physics.dynamics import (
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
    from wmrsim.physics.kinematics import (
        body_to_inertial,
        body_velocity_from_path,
        inertial_to_body,
        rotation,
        rotation_rate,
    )
    from wmrsim.physics.robot import Robot
    from wmrsim.physics.skid_steer import SkidFriction
    from wmrsim.physics.wheels import (
        Wheel,
        WheelLayout,
        differential,
        mecanum_4,
        omni_3,
        preset,
        skid_steer_4,
    )
    from wmrsim.sim.batch import BatchResult, RobotBatch, simulate_batch
    from wmrsim.sim.custom import CustomBody, CustomModel
    from wmrsim.sim.drives import SkidSteerDrive, WheelDrive
    from wmrsim.sim.inputs import (
        ConstantWrench,
        PiecewiseWrench,
        Schedule,
        SineWrench,
        TableWrench,
        Wrench,
    )
    from wmrsim.sim.integrators import METHODS
    from wmrsim.sim.models import (
        DifferentialDrive,
        HolonomicDrive,
        RigidBody,
        SimulationOptions,
        SkidSteer,
        SlidingDifferential,
    )
    from wmrsim.sim.motors import MotorDrive, SpeedLoop, body_speed_setpoints
    from wmrsim.sim.simulate import PosePath, simulate, simulate_differential, simulate_kinematics
    from wmrsim.sim.trajectory import Trajectory
    from wmrsim.studies.run import sweep
    from wmrsim.studies.spec import load_sweep
    from wmrsim.viz.animation import Animation, animate
