"""Old import paths of the flat layout (wmrsim 0.1), kept for one release with a warning.

In 0.2 the modules moved into the layer subpackages (``physics``, ``sim``,
``control``, ``io``, ``viz``). ``import wmrsim`` places a stand-in module at
each old path (``wmrsim.dynamics``, ``wmrsim.config``, ...) whose attributes
come from the new modules, each access warning with a
:class:`DeprecationWarning` that names the new path. They go in 0.3; see
CHANGELOG.md.
"""

from __future__ import annotations

import importlib
import sys
import types
import warnings
from typing import Any

#: Each old module, and the new modules its names now live in (searched in order).
MOVED: dict[str, tuple[str, ...]] = {
    "robot": ("wmrsim.physics.robot",),
    "equations": ("wmrsim.physics.equations",),
    "kinematics": ("wmrsim.physics.kinematics",),
    "dynamics": ("wmrsim.physics.dynamics",),
    "wheels": ("wmrsim.physics.wheels", "wmrsim.sim.drives"),
    "differential": ("wmrsim.physics.differential", "wmrsim.sim.simulate"),
    "skid_steer": ("wmrsim.physics.skid_steer", "wmrsim.sim.drives"),
    "inputs": ("wmrsim.sim.inputs",),
    "integrators": ("wmrsim.sim.integrators",),
    "kernels": ("wmrsim.sim.kernels",),
    "trajectory": ("wmrsim.sim.trajectory", "wmrsim.io.formats"),
    "simulate": ("wmrsim.sim.simulate", "wmrsim.sim.stepping", "wmrsim.sim.models"),
    "batch": ("wmrsim.sim.batch",),
    "summary": ("wmrsim.sim.summary",),
    "references": ("wmrsim.control.references",),
    "tracking": ("wmrsim.io.scenario_blocks", "wmrsim.control.tracking"),
    "config": ("wmrsim.io.scenario",),
    "schema_types": ("wmrsim.io.scenario_types",),
    "scenarios": ("wmrsim.io.builtin",),
    "export": ("wmrsim.io.export",),
    "plots": ("wmrsim.viz.plots", "wmrsim.viz.drawing"),
    "animation": ("wmrsim.viz.animation",),
    "report": ("wmrsim.viz.report",),
    "compare": ("wmrsim.sim.summary", "wmrsim.io.formats"),
}


def _tracking_errors(trajectory: Any, reference: Any) -> Any:
    """0.1's ``tracking_errors(trajectory, reference)``: ``tracking_error`` along a run."""
    from wmrsim.control.tracking import tracking_error

    return tracking_error(reference, trajectory.t, trajectory.eta)


#: Names that were renamed as well as moved: (old module, old name) -> "module:new name".
RENAMED: dict[tuple[str, str], str] = {
    ("differential", "check_layout"): "wmrsim.physics.differential:check_differential_layout",
    ("skid_steer", "check_layout"): "wmrsim.physics.skid_steer:check_skid_steer_layout",
    ("skid_steer", "skid_steer_input"): "wmrsim.sim.drives:SkidSteerDrive",
    ("config", "RunSpec"): "wmrsim.io.scenario:Run",
    ("tracking", "tracking_errors"): "wmrsim._compat:_tracking_errors",
}


class MovedModule(types.ModuleType):
    """Stand-in for an old module path: forwards attributes to the new modules, with a warning."""

    def __init__(self, old: str) -> None:
        super().__init__(f"wmrsim.{old}", f"Moved: see {', '.join(MOVED[old])}.")
        self.__dict__["_old"] = old

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__"):
            raise AttributeError(name)
        old = self.__dict__["_old"]
        target = RENAMED.get((old, name))
        if target is not None:
            module, _, new = target.partition(":")
            value = getattr(importlib.import_module(module), new)
            where = f"{module}.{new}" if not module.endswith("_compat") else \
                "wmrsim.control.tracking.tracking_error(reference, run.t, run.eta)"
        else:
            for module in MOVED[old]:
                found = importlib.import_module(module)
                if hasattr(found, name):
                    value = getattr(found, name)
                    home = getattr(value, "__module__", None)
                    where = f"{home if str(home).startswith('wmrsim.') else module}.{name}"
                    break
            else:
                raise AttributeError(f"module 'wmrsim.{old}' has no attribute {name!r} "
                                     f"(it moved to {', '.join(MOVED[old])})")
        warnings.warn(f"wmrsim.{old}.{name} moved to {where}; import it from there "
                      "(the old path goes in wmrsim 0.3)", DeprecationWarning, stacklevel=2)
        return value


def install() -> None:
    """Place the stand-ins at the old paths (module objects only: nothing is imported)."""
    for old in MOVED:
        sys.modules.setdefault(f"wmrsim.{old}", MovedModule(old))
