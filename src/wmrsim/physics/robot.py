"""The physical description of a planar wheeled robot.

A :class:`Robot` is immutable and validated on construction; everything
derived from it (the mass matrix D, the damping matrix B) is computed by the
physics modules from these fields and never stored twice.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from wmrsim.errors import ConfigError
from wmrsim.validation import (
    finite_vector,
    nonnegative_number,
    nonnegative_numbers,
    positive_number,
)

#: The lecture's robot: 10 kg, 0.1 kg m^2, centre of mass at B, 0.6 m x 0.4 m.
LECTURE_MASS = 10.0
LECTURE_INERTIA = 0.1
LECTURE_FOOTPRINT = (0.6, 0.4)
#: Acceleration of gravity, m/s^2: the wheels' normal loads and grip limits ``mu m g``.
GRAVITY = 9.81
#: Units of the mass, inertia and viscous coefficients, in every message that judges them.
MASS_UNIT, INERTIA_UNIT = "kg", "kg m^2"
VISCOUS_UNIT = "N s/m; N m s/rad for b_r"
COULOMB_UNIT = "N; N m for c_r"
#: The default smoothing of the Coulomb friction's sign, ``eps`` in ``tanh(zeta / eps)``
#: (m/s for u and v, rad/s for r): within 1 cm/s the friction force is a steep ramp.
COULOMB_SMOOTHING = 0.01


@dataclass(frozen=True)
class Robot:
    """A rigid planar robot body with an offset centre of mass.

    Parameters
    ----------
    mass : float
        Mass ``m`` in kg, > 0.
    inertia : float
        Yaw inertia ``I_cz`` about the centre of mass C, in kg m^2, > 0.
    com : (float, float)
        Centre-of-mass offset ``(x_bc, y_bc)`` of C from the reference point
        B, in body axes, in m.
    footprint : (float, float)
        Length and width of the body rectangle centred on B, in m. Used for
        drawing only.
    viscous : float or (float, float, float)
        Viscous friction ``b`` (N s/m, N s/m, N m s/rad): the body feels
        ``tau_friction = -diag(b_u, b_v, b_r) zeta``. A scalar applies to all
        three components, as in the lecture.
    drive_inertia : 3 x 3 nested tuple or None
        The spinning drive train's share of the mass matrix, ``H^T diag(J) H``
        (kg, kg m, kg m^2; symmetric, positive semi-definite), added to ``D``
        (SPEC, "Drive train"). The wheel models set it from their layout's
        wheel and rotor inertias (:func:`wmrsim.physics.drivetrain.drive_inertia`);
        None (the default, and what an all-zero matrix becomes) for a body
        alone. It changes only the mass matrix: ``n(zeta)`` stays the body's.
    coulomb : float or (float, float, float)
        Coulomb (dry) friction levels ``c = (c_u, c_v, c_r)`` (N, N, N m): the body
        feels ``-c * tanh(zeta / eps)`` beside the viscous term, a smooth sign
        (SPEC, "Body-frame equation of motion"). A scalar applies to all three.
    smoothing : float
        ``eps`` of that smooth sign (m/s for u and v, rad/s for r), > 0: below
        ``eps`` the friction ramps through zero instead of jumping, which keeps
        the equations smooth; its slope there, ``c / eps``, acts like a
        viscous coefficient in the step-size limits.

    Examples
    --------
    >>> Robot(mass=10.0, inertia=0.1, com=(0.05, -0.02), viscous=0.5).x_bc
    0.05
    """

    mass: float = LECTURE_MASS
    inertia: float = LECTURE_INERTIA
    com: tuple[float, float] = (0.0, 0.0)
    footprint: tuple[float, float] = LECTURE_FOOTPRINT
    viscous: tuple[float, float, float] | float = field(default=(0.0, 0.0, 0.0))
    drive_inertia: tuple[tuple[float, float, float], ...] | None = None
    coulomb: tuple[float, float, float] | float = field(default=(0.0, 0.0, 0.0))
    smoothing: float = COULOMB_SMOOTHING

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "mass", positive_number("mass", self.mass, MASS_UNIT))
        set_(self, "inertia", positive_number("inertia", self.inertia, INERTIA_UNIT))
        set_(self, "com", tuple(finite_vector("com", self.com, 2, "(x_bc, y_bc) in m").tolist()))
        footprint = finite_vector("footprint", self.footprint, 2, "(length, width) in m")
        if np.any(footprint <= 0):
            raise ConfigError("footprint", footprint.tolist(), "two positive lengths in m")
        set_(self, "footprint", tuple(footprint.tolist()))
        set_(self, "viscous", _viscous_triple(self.viscous))
        set_(self, "coulomb", _coulomb_triple(self.coulomb))
        set_(self, "smoothing", positive_number("smoothing", self.smoothing,
                                                "m/s (rad/s for r)"))
        check_mass_matrix(self.mass, self.inertia, *self.com)
        set_(self, "drive_inertia", _drive_inertia(self.drive_inertia))

    @property
    def x_bc(self) -> float:
        """Body-x offset of the centre of mass from B, m."""
        return self.com[0]

    @property
    def y_bc(self) -> float:
        """Body-y offset of the centre of mass from B, m."""
        return self.com[1]

    @property
    def damping_matrix(self) -> np.ndarray:
        """Viscous friction matrix ``B = diag(b_u, b_v, b_r)``."""
        return np.diag(self.viscous)

    @property
    def has_friction(self) -> bool:
        """True when any viscous or Coulomb coefficient is non-zero."""
        return any(b != 0.0 for b in self.viscous) or self.has_coulomb

    @property
    def has_coulomb(self) -> bool:
        """True when any Coulomb friction level is non-zero."""
        return any(c != 0.0 for c in self.coulomb)

    @property
    def coulomb_slope(self) -> np.ndarray:
        """``diag(c / eps)``: the Coulomb friction's steepest slope (at rest), which limits
        explicit steps as a viscous coefficient does (N s/m; N m s/rad for r)."""
        return np.diag(np.asarray(self.coulomb) / self.smoothing)


def check_mass_matrix(m: float, i_cz: float, x_bc: float, y_bc: float) -> None:
    """Refuse values whose ``D`` or ``D^-1`` is not finite in floating point.

    Finite inputs can still overflow: a centre of mass at 1e200 m, a mass of
    1e-320 kg. Such a robot is refused here, naming the value, rather than
    failing deep inside a solver.
    """
    from wmrsim.physics.equations import inverse_mass_matrix_rows, mass_matrix_rows

    with np.errstate(all="ignore"):
        d = np.array(mass_matrix_rows(m, i_cz, x_bc, y_bc), dtype=float)
        d_inv = np.array(inverse_mass_matrix_rows(m, i_cz, x_bc, y_bc), dtype=float)
    if np.all(np.isfinite(d)) and np.all(np.isfinite(d_inv)):
        return
    if not np.isfinite(1.0 / m) or not np.isfinite(m * m):
        raise ConfigError("mass", m, f"a mass of at least 1e-300 {MASS_UNIT} (its inverse "
                          "is not finite in floating point)")
    if not np.isfinite(1.0 / i_cz):
        raise ConfigError("inertia", i_cz, f"an inertia of at least 1e-300 {INERTIA_UNIT}")
    raise ConfigError("com", [x_bc, y_bc], "a centre of mass whose mass matrix is finite: "
                      "m (x_bc^2 + y_bc^2) and (x_bc^2 + y_bc^2) / I_cz must not overflow "
                      "(give the offset in m, a robot's size)")


def _drive_inertia(value: object) -> tuple[tuple[float, float, float], ...] | None:
    """A 3 x 3 symmetric positive semi-definite matrix as nested tuples, or None for none."""
    if value is None:
        return None
    from wmrsim.validation import floats

    expected = ("a symmetric positive semi-definite 3 x 3 matrix H^T diag(J) H (kg, kg m, "
                "kg m^2), or None")
    matrix = floats("drive_inertia", value, expected)
    if matrix.shape != (3, 3) or not np.all(np.abs(matrix) <= 1e12):
        raise ConfigError("drive_inertia", value, f"{expected}, entries within 1e12")
    scale = float(np.abs(matrix).max())
    if scale == 0.0:
        return None
    if np.abs(matrix - matrix.T).max() > 1e-12 * scale \
            or np.linalg.eigvalsh(0.5 * (matrix + matrix.T)).min() < -1e-12 * scale:
        raise ConfigError("drive_inertia", matrix.tolist(), expected)
    matrix = 0.5 * (matrix + matrix.T)
    return tuple(tuple(row) for row in matrix.tolist())


def _viscous_triple(value: float | Sequence[float]) -> tuple[float, float, float]:
    """Normalise a scalar or 3-vector viscous coefficient to ``(b_u, b_v, b_r)``."""
    return _friction_triple("viscous", value, "[b_u, b_v, b_r]", VISCOUS_UNIT)


def _coulomb_triple(value: float | Sequence[float]) -> tuple[float, float, float]:
    """Normalise a scalar or 3-vector Coulomb level to ``(c_u, c_v, c_r)``."""
    return _friction_triple("coulomb", value, "[c_u, c_v, c_r]", COULOMB_UNIT)


#: Largest friction coefficient or level (N s/m, N m s/rad; N, N m): beyond it the decay
#: rates b / m leave what floating point can hold for any body the mass checks accept.
MAX_FRICTION = 1e12


def _friction_triple(name: str, value: float | Sequence[float], what: str,
                     unit: str) -> tuple[float, float, float]:
    if np.ndim(value) == 0:
        triple = (nonnegative_number(name, value, unit),) * 3
    else:
        triple = tuple(nonnegative_numbers(name, finite_vector(name, value, 3, what),
                                           unit).tolist())
    for k, b in enumerate(triple):
        if b > MAX_FRICTION:
            path = name if np.ndim(value) == 0 else f"{name}[{k}]"
            raise ConfigError(path, b, f"a number from 0 to {MAX_FRICTION:g} ({unit})")
    return triple
