"""Control: references to follow, inverse dynamics along them, and tracking controllers.

- :mod:`wmrsim.control.references`: desired trajectories with exact derivatives;
- :mod:`wmrsim.control.inverse`: the wrench a reference needs, and its wheel torques;
- :mod:`wmrsim.control.controllers`: computed-torque and body-frame PD control;
- :mod:`wmrsim.control.tracking`: the tracking error and its summary.

The names below are importable from ``wmrsim.control`` directly, as they were
when it was one module.
"""

from wmrsim.control.controllers import (
    Controller,
    body_pd,
    computed_torque,
    gain_matrix,
    saturate,
)
from wmrsim.control.inverse import (
    REQUIRED_COLUMNS,
    FeedforwardWrench,
    RequiredWrench,
    WheelTorques,
    allocate_to_wheels,
    required_wrench,
    required_wrench_from_samples,
)
from wmrsim.control.tracking import error_summary, pose_error, tracking_error

__all__ = [
    "REQUIRED_COLUMNS",
    "Controller",
    "FeedforwardWrench",
    "RequiredWrench",
    "WheelTorques",
    "allocate_to_wheels",
    "body_pd",
    "computed_torque",
    "error_summary",
    "gain_matrix",
    "pose_error",
    "required_wrench",
    "required_wrench_from_samples",
    "saturate",
    "tracking_error",
]
