"""Numbers that describe runs: peak and RMS, one run's summary, and the differences between runs.

- :func:`peak_and_rms`: the largest magnitude and the root mean square of each
  column of a signal — the one definition behind every peak/RMS wmrsim reports
  (required wrenches, tracking errors, wheel torques).
- :func:`run_summary`: final state, the steady state a constant wrench tends
  to, and the energy balance.
- :func:`compare`: the largest difference of each channel of several runs
  from the first, on a common time grid.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from wmrsim.errors import ConfigError, Text
from wmrsim.physics.dynamics import steady_state
from wmrsim.physics.kinematics import wrap_angle
from wmrsim.sim.stepping import DIVERGENCE_LIMIT
from wmrsim.sim.trajectory import CSV_COLUMNS, Trajectory


def peak_and_rms(values: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """``max |x|`` and ``sqrt(mean x^2)`` of each column of ``values`` (N, k), in its units."""
    values = np.asarray(values, dtype=float)
    return np.abs(values).max(axis=0), np.sqrt(np.mean(values**2, axis=0))


def run_summary(trajectory: Trajectory, wrench: ArrayLike | None = None, *,
                steady: tuple[np.ndarray | None, str] | None = None) -> dict[str, Any]:
    """A JSON-ready summary of a run.

    Keys: ``final`` (t, eta, zeta), ``steady_state`` and ``energy``.
    ``steady_state`` is what the run tends to: ``steady`` as a model's
    :meth:`~wmrsim.sim.models.Model.steady_state` gives it (the balance of a
    constant input, wheel drives included), or for a constant body ``wrench``
    (N, N, N m) the balance ``tau = n(zeta) + B zeta``; then ``zeta``, its
    ``distance`` from the final velocity and the path ``radius``
    ``|(u, v)| / |r|`` when r != 0 — or ``{"none": reason}`` (the input varies,
    no balance), or None when neither was given. ``energy``: kinetic energy at
    both ends, the work of the input — the wheels' for a wheel drive — and of
    friction at B (viscous and Coulomb), a drive's tyre dissipation and motor energies, and the
    residual ``T_end - T_0 - W_in - W_friction - W_tyres``, all in J;
    ``integrated`` says whether the works were integrated with the run or are
    trapezoids of the stored rows.
    """
    final = {
        "t": float(trajectory.t[-1]),
        "eta": trajectory.eta[-1].tolist(),
        "zeta": trajectory.zeta[-1].tolist(),
    }
    if steady is None and wrench is not None:
        zeta_ss = steady_state(trajectory.robot, wrench, guess=trajectory.zeta[-1])
        steady = (zeta_ss, "") if zeta_ss is not None else (
            None, "none: no friction on every component, so no balance in general")
    balance: dict[str, Any] | None = None
    if steady is not None:
        zeta_ss, reason = steady
        if zeta_ss is None:
            balance = {"none": reason}
        else:
            speed = float(np.hypot(zeta_ss[0], zeta_ss[1]))
            balance = {
                "zeta": np.asarray(zeta_ss, dtype=float).tolist(),
                "distance": float(np.max(np.abs(trajectory.zeta[-1] - zeta_ss))),
                "radius": speed / abs(zeta_ss[2]) if abs(zeta_ss[2]) > 1e-12 else None,
            }
    energy = trajectory.kinetic_energy
    works = {name: float(values[-1]) for name, values in trajectory.works().items()}
    summary = {
        "kinetic_start": float(energy[0]),
        "kinetic_end": float(energy[-1]),
        "work_in": works["W_input"],
        "work_friction": works["W_viscous"],
    }
    for name, key in ENERGY_KEYS.items():
        if name in works:
            summary[key] = works[name]
    summary["residual"] = float(trajectory.energy_residual[-1])
    if "W_electrical" in works and "energy_magnetic" in trajectory.extra:
        magnetic = trajectory.extra["energy_magnetic"]
        summary["magnetic_end"] = float(magnetic[-1])
        summary["electrical_residual"] = float(  # W_el + W_cu + W_gear - dE_mag - W_in
            works["W_electrical"] + works["W_copper"] + works["W_gearbox"]
            - (magnetic[-1] - magnetic[0]) - works["W_input"])
    summary["integrated"] = bool(trajectory.work)
    return {"final": final, "steady_state": balance, "energy": summary}


#: Summary keys of the drive's own work channels (J; losses negative).
ENERGY_KEYS = {"W_tyres": "work_tyres", "W_electrical": "electrical_in",
               "W_copper": "copper_loss", "W_gearbox": "gearbox_loss"}


@dataclass(frozen=True)
class Comparison:
    """Largest absolute difference of each CSV channel of each run from the first.

    Attributes
    ----------
    names : tuple of str
        Run labels, the reference first.
    t : ndarray
        The common times (s): the reference's stored times within every run's span.
    max_difference : ndarray (runs - 1, 12)
        ``max |run_k - run_0|`` over ``t`` for the channels ``x .. Mz`` of
        :data:`~wmrsim.sim.trajectory.CSV_COLUMNS` (SI units; heading differences
        wrapped to [-pi, pi)).
    """

    names: tuple[str, ...]
    t: np.ndarray
    max_difference: np.ndarray

    @property
    def channels(self) -> tuple[str, ...]:
        return CSV_COLUMNS[1:]


def resample(trajectory: Trajectory, t: np.ndarray) -> np.ndarray:
    """The trajectory's CSV channels (without time) linearly interpolated at ``t`` (N, 12)."""
    table = trajectory.table()[:, 1:13].copy()
    table[:, 2] = np.unwrap(table[:, 2])
    return np.column_stack([np.interp(t, trajectory.t, table[:, j]) for j in range(12)])


def compare(runs: Sequence[Trajectory]) -> Comparison:
    """Compare runs with the first: differences on its times inside every run's span."""
    if len(runs) < 2:
        raise ConfigError("runs", len(runs), "at least two runs to compare")
    for run in runs:
        finite = np.all(np.isfinite(run.eta), axis=1) & np.all(np.isfinite(run.zeta), axis=1)
        if not finite.all():
            at = float(run.t[int(np.argmin(finite))])
            raise ConfigError("runs", Text(f"{run.name} with a state that is not a number at "
                                           f"t = {at:g} s"),
                              "runs whose poses and velocities are finite numbers")
        state = np.hstack([run.eta, run.zeta, run.tau])
        within = np.all(np.abs(state) <= DIVERGENCE_LIMIT, axis=1)
        if not within.all():  # no run wmrsim writes goes there; differences would overflow
            at = float(run.t[int(np.argmin(within))])
            raise ConfigError("runs", Text(f"{run.name} with a state or input beyond "
                                           f"{DIVERGENCE_LIMIT:g} at t = {at:g} s"),
                              f"runs within {DIVERGENCE_LIMIT:g} in SI units (a simulation "
                              "stops as diverged there)")
    start = max(run.t[0] for run in runs)
    end = min(run.t[-1] for run in runs)
    t = runs[0].t[(runs[0].t >= start - 1e-12) & (runs[0].t <= end + 1e-12)]
    if t.size == 0:
        raise ConfigError("runs", [r.name for r in runs], "runs whose times overlap")
    base = resample(runs[0], t)
    differences = []
    for run in runs[1:]:
        delta = resample(run, t) - base
        delta[:, 2] = wrap_angle(delta[:, 2])
        differences.append(np.abs(delta).max(axis=0))
    return Comparison(tuple(run.name for run in runs), t, np.array(differences))
