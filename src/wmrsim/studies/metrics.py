"""What a sweep measures of each run: named metrics, their units, and one way to compute them.

Every metric is taken over the run's stored rows (the scenario's
``simulation.output_dt``; every step when it sets none), from the initial
row to the last, in SI units:

==========================  =======================  ==============================================
metric                      unit                     value
==========================  =======================  ==============================================
``final.<s>``               m, m, rad, m/s, m/s,     the state ``s`` (``x, y, psi, u, v, r``) at the
                            rad/s                    end time
``min.<s>``, ``max.<s>``    as ``s``                 its smallest and largest value
``max.speed``               m/s                      the largest ``sqrt(u^2 + v^2)``
``energy.input``            J                        the input's work ``W_input`` to the end (a
                                                     wheel drive's: the wheels')
``energy.friction``         J (<= 0)                 the friction's work at B ``W_viscous``
                                                     (viscous and Coulomb)
``energy.tyres``            J (<= 0)                 the tyres' work (tyre models)
``energy.electrical``       J                        the energy the motors drew (DC motors)
``max.wrench.<c>``          N, N, N m                the largest body wrench component ``c``
                                                     (``Fx, Fy, Mz``; at B, body axes)
``tracking.rms_position``   m                        RMS of ``|(e_x, e_y)|`` from the reference
``tracking.max_position``   m                        its largest value
``tracking.max_heading``    rad                      the largest ``|e_psi|`` (wrapped)
``peak.wheel_torque``       N m                      the largest ``|tau_w_i|`` of any wheel
``peak.lateral_force``      N                        the largest lateral wheel force ``|F_lat|``
                                                     (no-slip constraint, or tyres, any wheel)
==========================  =======================  ==============================================

A run that blows up has no metric (NaN) and the status ``diverged``; one the
scenario refuses, the status ``refused``. Energies are the trajectory's
works (:meth:`~wmrsim.sim.trajectory.Trajectory.works`): integrated with the
run where it integrates them, else trapezoids of the stored powers.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from wmrsim.errors import ConfigError

#: The body states a metric can name, in the order of the state vector.
STATES = ("x", "y", "psi", "u", "v", "r")
_STATE_UNITS = ("m", "m", "rad", "m/s", "m/s", "rad/s")
_WRENCH = ("Fx", "Fy", "Mz")
#: ``energy.<name>`` and the work channel it reads.
ENERGIES = {"input": "W_input", "friction": "W_viscous", "tyres": "W_tyres",
            "electrical": "W_electrical"}
_ENERGY_UNITS = {"input": "J", "friction": "J (<= 0)", "tyres": "J (<= 0)", "electrical": "J"}

#: Every metric a sweep may ask for, with its unit.
METRICS: dict[str, str] = {
    **{f"final.{s}": unit for s, unit in zip(STATES, _STATE_UNITS, strict=True)},
    **{f"min.{s}": unit for s, unit in zip(STATES, _STATE_UNITS, strict=True)},
    **{f"max.{s}": unit for s, unit in zip(STATES, _STATE_UNITS, strict=True)},
    "max.speed": "m/s",
    **{f"energy.{name}": unit for name, unit in _ENERGY_UNITS.items()},
    **{f"max.wrench.{c}": unit for c, unit in zip(_WRENCH, ("N", "N", "N m"), strict=True)},
    "tracking.rms_position": "m", "tracking.max_position": "m", "tracking.max_heading": "rad",
    "peak.wheel_torque": "N m", "peak.lateral_force": "N",
}
#: What a sweep measures when its file names no metrics.
DEFAULT_METRICS = ("final.x", "final.y", "final.psi", "final.u", "final.v", "final.r")
#: The metrics read from the final state and the running extremes of the states alone.
STATE_METRICS = frozenset(name for name in METRICS if name.split(".")[0] in ("final", "min",
                                                                             "max")
                          and name.split(".", 1)[1] in STATES)


def check_metrics(names: Any, available: Sequence[str] | None = None) -> tuple[str, ...]:
    """The metric names, validated: known (:data:`METRICS`), no repeats, and, given the
    ``available`` ones of the base scenario, each measurable there; else an error naming it."""
    if names is None:
        return DEFAULT_METRICS
    if isinstance(names, str) or not isinstance(names, Sequence) or not names:
        raise ConfigError("metrics", names, "a non-empty list of metric names, e.g. [final.u, "
                          "max.r, energy.input] (docs/sweeps.md lists them)")
    seen: list[str] = []
    for index, name in enumerate(names):
        where = f"metrics[{index}]"
        if not isinstance(name, str) or name not in METRICS:
            raise ConfigError(where, name, "one of " + ", ".join(METRICS))
        if name in seen:
            raise ConfigError(where, name, "each metric once")
        if available is not None and name not in available:
            raise ConfigError(where, name, f"a metric this scenario has ({_why_not(name)}): "
                              + ", ".join(available))
        seen.append(name)
    return tuple(seen)


def _why_not(name: str) -> str:
    if name.startswith("tracking."):
        return "tracking metrics need a reference: block"
    if name.startswith("peak."):
        return ("wheel metrics need a wheels: block; a lateral force, wheels that carry one "
                "(a differential drive, or tyres)")
    return "this energy flows only in models that have it: tyres, DC motors"


def available_metrics(columns: Sequence[str], works: Sequence[str], tracking: bool
                      ) -> tuple[str, ...]:
    """The metrics a run with these trajectory ``columns`` (its ``extra`` signals), work
    channels and (``tracking``) a reference can give."""
    out = []
    for name in METRICS:
        group, _, what = name.partition(".")
        if group == "energy":
            ok = ENERGIES[what] in works or what in ("input", "friction")
        elif group == "tracking":
            ok = tracking
        elif group == "peak":
            ok = any(wheel_signal(what, column) for column in columns)
        else:
            ok = True
        if ok:
            out.append(name)
    return tuple(out)


def wheel_signal(peak: str, column: str) -> bool:
    """Whether a trajectory column feeds ``peak.<peak>``: a wheel torque ``tau_w_i`` for
    ``wheel_torque``; the no-slip ``F_lat`` or a tyre's ``F_lat_i`` for ``lateral_force``."""
    if peak == "wheel_torque":
        return column.startswith("tau_w_")
    return column == "F_lat" or column.startswith("F_lat_")


def trapezoid_end(t: np.ndarray, power: np.ndarray) -> np.ndarray:
    """``integral power dt`` over the rows (N, rows) at times ``t`` (rows,): the trapezoid
    of :meth:`~wmrsim.sim.trajectory.Trajectory.cumulative_work` without jumps, summed in
    the same order (J)."""
    steps = 0.5 * (power[:, 1:] + power[:, :-1]) * np.diff(t)
    return np.cumsum(steps, axis=1)[:, -1] if steps.shape[1] else np.zeros(len(power))


def metric_columns(names: Sequence[str], t: np.ndarray, states: np.ndarray,
                   tau: np.ndarray | None = None, works: Mapping[str, np.ndarray] | None = None,
                   extra: Mapping[str, np.ndarray] | None = None,
                   errors: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """The metrics ``names`` of N runs stored on common rows.

    Parameters
    ----------
    t : ndarray (rows,)
        Stored times, s.
    states : ndarray (N, rows, 6)
        ``[x, y, psi, u, v, r]`` at the rows.
    tau : ndarray (N, rows, 3), optional
        Body wrench at the rows (N, N, N m), for ``max.wrench.*``.
    works : dict of str to ndarray (N,)
        Each work channel's value at the end (J), for ``energy.*``.
    extra : dict of str to ndarray (N, rows)
        Wheel signals (``tau_w_i``, ``F_lat``, ``F_lat_i``), for ``peak.*``.
    errors : ndarray (N, rows, 3), optional
        Pose errors from the reference (m, m, rad), for ``tracking.*``.
    """
    out: dict[str, np.ndarray] = {}
    for name in names:
        group, _, what = name.partition(".")
        if group in ("final", "min", "max") and what in STATES:
            column = states[:, :, STATES.index(what)]
            out[name] = (column[:, -1] if group == "final" else
                         column.min(axis=1) if group == "min" else column.max(axis=1))
        elif name == "max.speed":
            out[name] = np.hypot(states[:, :, 3], states[:, :, 4]).max(axis=1)
        elif group == "max":  # max.wrench.<c>
            out[name] = tau[:, :, _WRENCH.index(what.split(".")[1])].max(axis=1)
        elif group == "energy":
            out[name] = works[ENERGIES[what]]
        elif group == "tracking":
            position = np.hypot(errors[:, :, 0], errors[:, :, 1])
            out[name] = (np.sqrt(np.mean(position**2, axis=1)) if what == "rms_position" else
                         position.max(axis=1) if what == "max_position" else
                         np.abs(errors[:, :, 2]).max(axis=1))
        else:  # peak.<wheel_torque | lateral_force>
            wheels = [np.abs(v) for k, v in extra.items() if wheel_signal(what, k)]
            out[name] = np.max(np.stack(wheels), axis=(0, 2))
    return out


def trajectory_metrics(names: Sequence[str], trajectory: Any, reference: Any = None
                       ) -> dict[str, float]:
    """The metrics of one :class:`~wmrsim.sim.trajectory.Trajectory` (a tracking run's
    errors from its ``reference``)."""
    from wmrsim.control.tracking import tracking_error

    states = np.concatenate([trajectory.eta, trajectory.zeta], axis=1)[None]
    works = {key: np.array([values[-1]]) for key, values in trajectory.works().items()} \
        if any(n.startswith("energy.") for n in names) else None
    errors = None
    if reference is not None and any(n.startswith("tracking.") for n in names):
        errors = tracking_error(reference, trajectory.t, trajectory.eta)[None]
    extra = {key: values[None] for key, values in trajectory.extra.items()}
    columns = metric_columns(names, trajectory.t, states, trajectory.tau[None], works, extra,
                             errors)
    return {name: float(values[0]) for name, values in columns.items()}
