"""Comparing runs: the largest differences between trajectories, on a common time grid."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wmrsim.errors import ConfigError
from wmrsim.kinematics import wrap_angle
from wmrsim.trajectory import CSV_COLUMNS, Trajectory


def load_run(source: str | Path) -> Trajectory:
    """A trajectory from a run folder (its ``trajectory.csv``) or a ``.csv`` / ``.npz`` file."""
    path = Path(source)
    if path.is_dir():
        path = path / "trajectory.csv"
    if not path.is_file():
        raise ConfigError("run", str(source), "a run folder with trajectory.csv, or a .csv or "
                          ".npz trajectory file")
    trajectory = Trajectory.load(path)
    name = trajectory.name if trajectory.name not in ("", "trajectory") else Path(source).name
    return Trajectory(trajectory.t, trajectory.eta, trajectory.zeta, trajectory.zeta_dot,
                      trajectory.tau, robot=trajectory.robot, method=trajectory.method,
                      name=name)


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
        :data:`~wmrsim.trajectory.CSV_COLUMNS` (SI units; heading differences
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
