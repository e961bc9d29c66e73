"""The result of a run: a :class:`Trajectory` of stored steps, in SI units.

Its files (CSV and ``.npz``) are written and read by :mod:`wmrsim.io.formats`;
:meth:`Trajectory.to_csv`, :meth:`~Trajectory.save` and :meth:`~Trajectory.load`
are conveniences that call it.
"""

from __future__ import annotations

import re
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from wmrsim.errors import ConfigError
from wmrsim.physics.dynamics import friction_wrench, inertial_wrench, kinetic_energy, power
from wmrsim.physics.kinematics import body_to_inertial
from wmrsim.physics.robot import Robot
from wmrsim.validation import floats

#: Names of a trajectory's standard columns (the header of ``trajectory.csv``), SI units.
CSV_COLUMNS = ("t", "x", "y", "psi", "u", "v", "r", "u_dot", "v_dot", "r_dot", "Fx", "Fy", "Mz")
#: The works that change the kinetic energy: ``dT = dW_input + dW_viscous + dW_tyres``.
MECHANICAL_WORKS = ("W_input", "W_viscous", "W_tyres")
#: Units of the CSV columns, in the same order.
CSV_UNITS = (
    "s", "m", "m", "rad", "m/s", "m/s", "rad/s", "m/s^2", "m/s^2", "rad/s^2", "N", "N", "N m"
)
#: Units of the other columns a run may carry, by name or by the name before a wheel's
#: number (``tau_w_2``: ``tau_w``) or a sensor's suffix (``u_measured``, ``x_odom``).
EXTRA_UNITS = {"phidot": "rad/s", "phidot_d": "rad/s", "e_phidot": "rad", "angle": "rad",
               "tau_w": "N m", "F_lat": "N", "F_long": "N", "voltage": "V", "current": "A",
               "duty": "1", "setpoint": "rad/s", "power": "W", "energy": "J",
               "energy_magnetic": "J", "drift": "m/s", "slip": "1", "ax": "m/s^2",
               "ay": "m/s^2"}
_SENSOR_SUFFIX = re.compile(r"_(measured|odom|imu)$")


def column_unit(name: str) -> str:
    """The SI unit of a trajectory column (``tau_w_2`` -> ``N m``, ``power_copper`` -> ``W``,
    ``u_measured`` -> ``m/s``); "" for a name wmrsim does not write."""
    units = dict(zip(CSV_COLUMNS, CSV_UNITS, strict=True)) | EXTRA_UNITS
    stem = _SENSOR_SUFFIX.sub("", name)
    for key in (stem, re.sub(r"_\d+$", "", stem), stem.split("_")[0]):
        if key in units:
            return units[key]
    return ""


@dataclass(frozen=True, eq=False, repr=False)
class Trajectory:
    """Stored steps of a simulation, all in SI units.

    Attributes
    ----------
    t : ndarray (N,)
        Times, s.
    eta : ndarray (N, 3)
        Pose ``[x, y, psi]`` of B in the inertial frame (m, m, rad).
    zeta : ndarray (N, 3)
        Body velocity ``[u, v, r]`` (m/s, m/s, rad/s).
    zeta_dot : ndarray (N, 3)
        Body acceleration from the model at each stored state (m/s^2, m/s^2, rad/s^2).
    tau : ndarray (N, 3)
        Applied wrench ``[F_x, F_y, M_z]`` at B in body axes (N, N, N m).
    robot : Robot
        The simulated robot (for energies and drawing).
    method, frame : str
        Integration method and the frame of the integrated equations.
    status : str
        ``"success"`` or ``"failed"`` (a partial trajectory kept by a
        :class:`~wmrsim.errors.SimulationError`).
    message : str
        What happened, in words.
    warnings : tuple of str
        Warnings raised during the run.
    extra : dict of str to ndarray (N,)
        Further signals of the run, e.g. wheel speeds or the lateral ground
        force of a no-slip model; written as extra CSV columns after the
        standard ones.
    work : dict of str to ndarray (N,)
        Works integrated with the run (J, from 0 at the start): ``W_input``
        (the wrench's or the wheels' work), ``W_viscous``, and a drive's own
        (``W_tyres``, ``W_electrical``, ``W_copper``, ``W_gearbox``); see
        :meth:`works`. Empty for runs that do not integrate them (the compiled
        kernels, files read back).
    jumps : tuple of float
        Times (s) at which the run's input jumps (a piecewise schedule's
        switches, on stored rows): the trapezoids of :meth:`works` take the
        power's left limit there instead of the value after the jump.
    """

    t: np.ndarray
    eta: np.ndarray
    zeta: np.ndarray
    zeta_dot: np.ndarray
    tau: np.ndarray
    robot: Robot = field(default_factory=Robot)
    method: str = ""
    frame: str = "body"
    status: str = "success"
    message: str = ""
    warnings: tuple[str, ...] = ()
    name: str = ""
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    work: dict[str, np.ndarray] = field(default_factory=dict)
    jumps: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        n = np.shape(self.t)[0] if np.ndim(self.t) == 1 else -1
        for key in ("eta", "zeta", "zeta_dot", "tau"):
            if np.shape(getattr(self, key)) != (n, 3):
                raise ConfigError(key, f"shape {np.shape(getattr(self, key))}", f"shape ({n}, 3)")
        for name in ("extra", "work"):
            columns = {}
            for key, values in dict(getattr(self, name)).items():
                column = np.array(floats(f"{name}[{key!r}]", values, "numbers"))
                if column.shape != (n,) or key in CSV_COLUMNS or "," in key:
                    raise ConfigError(f"{name}[{key!r}]", f"shape {column.shape}",
                                      f"shape ({n},) and a name not among the standard columns")
                column.setflags(write=False)
                columns[key] = column
            object.__setattr__(self, name, columns)
        for key in ("t", "eta", "zeta", "zeta_dot", "tau"):
            array = getattr(self, key)
            if not (isinstance(array, np.ndarray) and array.dtype == float
                    and not array.flags.writeable):
                array = np.array(floats(key, array, "numbers"))  # a private, read-only copy
                array.setflags(write=False)
            object.__setattr__(self, key, array)

    def head(self, rows: int, **changes: Any) -> Trajectory:
        """The first ``rows`` stored steps (extras included), with metadata ``changes``
        (e.g. ``status="failed"``): what a run stopped early keeps."""
        return replace(self, t=self.t[:rows], eta=self.eta[:rows], zeta=self.zeta[:rows],
                       zeta_dot=self.zeta_dot[:rows], tau=self.tau[:rows],
                       extra={key: values[:rows] for key, values in self.extra.items()},
                       work={key: values[:rows] for key, values in self.work.items()},
                       **changes)

    def __len__(self) -> int:
        return self.t.shape[0]

    @property
    def success(self) -> bool:
        """True when the run reached its end time."""
        return self.status == "success"

    @property
    def eta_dot(self) -> np.ndarray:
        """Inertial velocity ``J(psi) zeta`` (m/s, m/s, rad/s)."""
        return body_to_inertial(self.eta[:, 2], self.zeta)

    @property
    def tau_eta(self) -> np.ndarray:
        """Applied wrench in inertial axes ``J(psi) tau`` (N, N, N m)."""
        return inertial_wrench(self.eta[:, 2], self.tau)

    @property
    def kinetic_energy(self) -> np.ndarray:
        """Kinetic energy ``1/2 zeta^T D zeta`` (J)."""
        return kinetic_energy(self.robot, self.zeta)

    @property
    def input_power(self) -> np.ndarray:
        """Power of the applied wrench ``tau . zeta`` (W)."""
        return power(self.tau, self.zeta)

    @property
    def friction_power(self) -> np.ndarray:
        """Power of the friction wrench ``-zeta^T B zeta`` (W, <= 0)."""
        return power(friction_wrench(self.robot, self.zeta), self.zeta)

    def cumulative_work(self, power_samples: np.ndarray) -> np.ndarray:
        """Trapezoidal running integral of a power signal over :attr:`t` (J).

        A stored row at one of :attr:`jumps` holds the power after the jump; the
        interval that ends there takes the left limit instead, extrapolated
        linearly from the two rows before (else the jump would cost the trapezoid
        half a row spacing times its size).
        """
        power = np.asarray(power_samples, dtype=float)
        right = power[1:].copy()
        if self.jumps and len(self.t) > 2:
            jumps = np.asarray(self.jumps, dtype=float)
            rows = np.searchsorted(self.t, jumps)
            keep = (rows >= 2) & (rows < len(self.t))
            rows, jumps = rows[keep], jumps[keep]
            rows = rows[self.t[rows] == jumps]  # a jump between stored rows stays a trapezoid
            before, two_before = power[rows - 1], power[rows - 2]
            dt_before = np.diff(self.t)[rows - 2]
            slope = (before - two_before) / np.where(dt_before > 0, dt_before, 1.0)
            right[rows - 1] = before + slope * (self.t[rows] - self.t[rows - 1])
        steps = 0.5 * (right + power[:-1]) * np.diff(self.t)
        return np.concatenate([[0.0], np.cumsum(steps)])

    def works(self) -> dict[str, np.ndarray]:
        """Cumulative works (J) at the stored rows: :attr:`work` when the run integrated
        them, else trapezoids of the stored powers (``W_input`` of ``tau . zeta``,
        ``W_viscous`` of the friction at B, viscous and Coulomb), which carry the output
        spacing's quadrature error. Runs with tyre friction (per-wheel ``F_lat_i``
        columns) split the contact wrench's work: ``W_input`` of the wheels'
        ``sum tau_w_i phidot_i``, ``W_tyres`` of the rest (<= 0); runs with
        motors (``power_*`` columns) add ``W_electrical``, ``W_copper`` and
        ``W_gearbox`` (losses negative)."""
        if self.work:
            return dict(self.work)
        works = {"W_input": self.cumulative_work(self.input_power),
                 "W_viscous": self.cumulative_work(self.friction_power)}
        if "F_lat_1" in self.extra:  # tyres with friction: the wheels' work and the tyres' apart
            wheels = [key[len("tau_w_"):] for key in self.extra if key.startswith("tau_w_")]
            traction = sum(self.extra[f"tau_w_{i}"] * self.extra[f"phidot_{i}"] for i in wheels)
            works["W_input"] = self.cumulative_work(traction)
            works["W_tyres"] = self.cumulative_work(self.input_power - traction)
        if "power_electrical" in self.extra:  # motors: supplied, lost in windings and gearbox
            works["W_electrical"] = self.cumulative_work(self.extra["power_electrical"])
            works["W_copper"] = -self.cumulative_work(self.extra["power_copper"])
            works["W_gearbox"] = -self.cumulative_work(self.extra["power_gearbox"])
        return works

    @property
    def energy_residual(self) -> np.ndarray:
        """``T(t) - T(0) - W_input(t) - W_viscous(t) - W_tyres(t)`` (J): zero for exact
        dynamics (see :meth:`works` for how the works are integrated)."""
        works = self.works()
        mechanical = sum(works.get(key, 0.0) for key in MECHANICAL_WORKS)
        return self.kinetic_energy - self.kinetic_energy[0] - mechanical

    @property
    def columns(self) -> tuple[str, ...]:
        """Names of the :meth:`table` columns: :data:`CSV_COLUMNS`, then the extras."""
        return (*CSV_COLUMNS, *self.extra)

    def table(self) -> np.ndarray:
        """The CSV table: :attr:`columns`, one row per stored step."""
        return np.column_stack([self.t, self.eta, self.zeta, self.zeta_dot, self.tau,
                                *self.extra.values()])

    def to_dataframe(self) -> Any:
        """Return a :class:`pandas.DataFrame` with the :data:`CSV_COLUMNS` columns.

        Needs pandas (``pip install wmrsim[pandas]``).
        """
        try:
            import pandas as pd
        except ImportError:  # pragma: no cover - depends on the environment
            raise ImportError(
                "Trajectory.to_dataframe needs pandas: pip install 'wmrsim[pandas]'"
            ) from None
        return pd.DataFrame(self.table(), columns=list(self.columns))

    def to_csv(self, path: str | Path) -> Path:
        """Write the CSV table with the header ``t,x,y,psi,...`` and any extras (SI units).

        Same as :func:`wmrsim.io.formats.write_trajectory`.
        """
        from wmrsim.io.formats import write_trajectory  # convenience: the format lives in io

        return write_trajectory(self, path)

    def to_mcap(self, path: str | Path) -> Path:
        """Write the run as an MCAP file of ROS 2 messages (``/odom``, ``/tf``, ``/wrench``,
        ``/joint_states`` for wheel-driven runs), which Foxglove opens and ``ros2 bag``
        plays. Same as :func:`wmrsim.io.ros.write_mcap`."""
        from wmrsim.io.ros import write_mcap  # convenience: the format lives in io

        return write_mcap(path, self)

    def __repr__(self) -> str:
        return (f"<Trajectory {self.name!r}: {len(self)} rows, t = "
                f"{self.t[0] if len(self) else 0.0:.4g} ... "
                f"{self.t[-1] if len(self) else 0.0:.4g} s, {self.method or '?'}, "
                f"{self.status}>")

    def _repr_html_(self) -> str:
        """How a notebook shows the run: its summary table and a small path plot."""
        from wmrsim.viz.notebook import trajectory_html  # convenience: the picture lives in viz

        return trajectory_html(self)

    def metadata(self) -> dict[str, Any]:
        """JSON-ready description of the run (robot, method, status, warnings)."""
        return {
            "name": self.name,
            "robot": asdict(self.robot),
            "method": self.method,
            "frame": self.frame,
            "status": self.status,
            "message": self.message,
            "warnings": list(self.warnings),
        }

    def save(self, path: str | Path) -> Path:
        """Save losslessly to a NumPy ``.npz`` file (arrays plus JSON metadata).

        Same as :func:`wmrsim.io.formats.write_trajectory` with a ``.npz`` path.
        """
        from wmrsim.io.formats import write_trajectory  # convenience: the format lives in io

        if not isinstance(path, str | Path) or Path(path).suffix != ".npz":
            raise ConfigError("path", path, "a file name ending in .npz")
        return write_trajectory(self, path)

    @classmethod
    def load(cls, path: str | Path) -> Trajectory:
        """Load a trajectory written by :meth:`save` (``.npz``) or :meth:`to_csv` (``.csv``).

        Same as :func:`wmrsim.io.formats.read_trajectory`. A CSV file carries no
        metadata: the robot is the lecture's default.
        """
        from wmrsim.io.formats import read_trajectory  # convenience: the format lives in io

        return read_trajectory(path)
