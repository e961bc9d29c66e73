"""Desired trajectories ``eta_d(t)`` with exact first and second derivatives.

A :class:`Reference` gives, at any times ``t`` (s), the pose
``eta_d = [x, y, psi]`` (m, m, rad), its velocity ``eta_dot_d`` and its
acceleration ``eta_ddot_d``, from closed forms (no finite differences). A
reference is a planar *path* (``x(t), y(t)`` with derivatives up to the third)
combined with a *heading* rule:

- ``"hold"``: ``psi`` stays at a given value;
- ``"tangent"``: ``psi = atan2(y_dot, x_dot)``, the heading of a robot that
  cannot slide sideways; its rate and acceleration follow from the path's
  derivatives up to the third (jerk);
- a :class:`HeadingProfile`: ``psi(t)`` given by its own quintic.

Paths: :class:`Line` (constant or trapezoidal speed), :class:`Circle`,
:class:`FigureEight` (lemniscate of Gerono), :class:`Quintic` (point to point
with end velocities and accelerations) and :class:`Waypoints` (a cubic
spline through points, times given or derived from a speed).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from wmrsim.errors import ConfigError, Text, quote
from wmrsim.physics.kinematics import inertial_to_body
from wmrsim.validation import (
    finite_number,
    finite_vector,
    floats,
    plain,
    positive_number,
    strictly_increasing_times,
)

#: Heading rules by name; a :class:`HeadingProfile` is the third kind.
HEADINGS = ("hold", "tangent")
#: A path slower than this (m/s) is at rest: its tangent heading is the way it last moved.
REST_SPEED = 1e-9
#: Earlier times (geometrically spaced) searched for the way a resting path last moved.
REST_SEARCH = 64
#: Most times :meth:`Reference.check` samples a reference at.
CHECK_SAMPLES = 2001
#: A desired pose, velocity or acceleration component beyond this (SI units) is refused: the
#: state of a robot tracking it would pass wmrsim.sim.stepping.DIVERGENCE_LIMIT.
REFERENCE_LIMIT = 1e10


def numerical_reason(error: BaseException) -> str:
    """What went wrong in a calculation, in words (an OverflowError's own text is an errno)."""
    return "a number overflows" if isinstance(error, OverflowError) else str(error)[:160]


def _times(t: ArrayLike) -> np.ndarray:
    """Times (s) as a 1-D array: one number or a list of them."""
    times = np.atleast_1d(floats("t", t, "a time or a list of times, s"))
    if times.ndim != 1:
        raise ConfigError("t", Text(f"an array of shape {times.shape}"),
                          "one time or a 1-D list of times, s")
    return times


class Path:
    """A planar path of B: ``derivatives(t)`` returns position, velocity, acceleration, jerk.

    Each is an array of shape ``(N, 2)`` (m, m/s, m/s^2, m/s^3).
    """

    duration: float = np.inf

    def derivatives(self, t: np.ndarray) -> tuple[np.ndarray, ...]:
        raise NotImplementedError


@dataclass(frozen=True)
class Line(Path):
    """Straight line from ``start`` along ``heading`` (rad).

    With only ``speed`` the motion is at constant speed (m/s) forever; with
    ``distance`` (m) and ``acceleration`` (m/s^2) too, it is a trapezoidal
    profile that accelerates, cruises at ``speed`` and stops after
    ``distance`` (a triangle when the distance is too short to reach the speed).
    """

    start: tuple[float, float] = (0.0, 0.0)
    heading: float = 0.0
    speed: float = 1.0
    distance: float | None = None
    acceleration: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", tuple(finite_vector("start", self.start, 2, "m")))
        heading = finite_number("heading", self.heading, "an angle in rad")
        object.__setattr__(self, "heading", heading)
        object.__setattr__(self, "speed", positive_number("speed", self.speed, "m/s"))
        if (self.distance is None) != (self.acceleration is None):
            raise ConfigError("distance", self.distance,
                              "both distance and acceleration, or neither (constant speed)")
        if self.distance is not None:
            object.__setattr__(self, "distance", positive_number("distance", self.distance, "m"))
            object.__setattr__(self, "acceleration",
                               positive_number("acceleration", self.acceleration, "m/s^2"))

    @property
    def _profile(self) -> tuple[float, float, float]:
        """Peak speed, ramp time and cruise time of the trapezoid."""
        a, d = self.acceleration, self.distance
        peak = min(self.speed, float(np.sqrt(a * d)))
        ramp = peak / a
        cruise = (d - peak * ramp) / peak
        return peak, ramp, cruise

    @property
    def duration(self) -> float:  # type: ignore[override]
        if self.distance is None:
            return np.inf
        _, ramp, cruise = self._profile
        return 2 * ramp + cruise

    def _arc(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Distance along the line, speed and acceleration at ``t``."""
        if self.distance is None:
            return self.speed * t, np.full_like(t, self.speed), np.zeros_like(t)
        a = self.acceleration
        peak, ramp, cruise = self._profile
        end = 2 * ramp + cruise
        tc = np.clip(t, 0.0, end)
        up, flat = tc < ramp, (tc >= ramp) & (tc <= ramp + cruise)
        left = end - tc
        s = np.where(up, 0.5 * a * tc**2,
                     np.where(flat, 0.5 * a * ramp**2 + peak * (tc - ramp),
                              self.distance - 0.5 * a * left**2))
        speed = np.where(up, a * tc, np.where(flat, peak, a * left))
        accel = np.where(up, a, np.where(flat, 0.0, -a))
        outside = (t < 0) | (t > end)
        return s, np.where(outside, 0.0, speed), np.where(outside, 0.0, accel)

    def derivatives(self, t: np.ndarray) -> tuple[np.ndarray, ...]:
        s, speed, accel = self._arc(t)
        direction = np.array([np.cos(self.heading), np.sin(self.heading)])
        zero = np.zeros((t.size, 2))
        return (np.asarray(self.start) + s[:, None] * direction, speed[:, None] * direction,
                accel[:, None] * direction, zero)


@dataclass(frozen=True)
class Circle(Path):
    """Circle of ``radius`` (m) about ``centre`` at ``rate`` rad/s (> 0: counter-clockwise).

    The position angle starts at ``phase`` (rad): ``p = centre + R [cos th, sin th]``,
    ``th = phase + rate t``.
    """

    centre: tuple[float, float] = (0.0, 0.0)
    radius: float = 1.0
    rate: float = 0.5
    phase: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "centre", tuple(finite_vector("centre", self.centre, 2, "m")))
        object.__setattr__(self, "radius", positive_number("radius", self.radius, "m"))
        rate = finite_number("rate", self.rate, "a non-zero angular rate in rad/s")
        if rate == 0:
            raise ConfigError("rate", rate, "a non-zero angular rate in rad/s")
        object.__setattr__(self, "rate", rate)
        object.__setattr__(self, "phase", finite_number("phase", self.phase, "an angle in rad"))

    def derivatives(self, t: np.ndarray) -> tuple[np.ndarray, ...]:
        theta = self.phase + self.rate * t
        unit = np.column_stack([np.cos(theta), np.sin(theta)])
        normal = np.column_stack([-np.sin(theta), np.cos(theta)])
        r, w = self.radius, self.rate
        return (np.asarray(self.centre) + r * unit, r * w * normal, -r * w**2 * unit,
                -r * w**3 * normal)


@dataclass(frozen=True)
class FigureEight(Path):
    """Lemniscate of Gerono: ``x = c_x + a sin(w t)``, ``y = c_y + (a/2) sin(2 w t)``.

    ``size`` is ``a`` (m), ``rate`` is ``w`` (rad/s); one loop of the eight
    takes ``2 pi / w`` s. The speed never vanishes, so a tangent heading is
    defined everywhere.
    """

    centre: tuple[float, float] = (0.0, 0.0)
    size: float = 2.0
    rate: float = 0.3

    def __post_init__(self) -> None:
        object.__setattr__(self, "centre", tuple(finite_vector("centre", self.centre, 2, "m")))
        object.__setattr__(self, "size", positive_number("size", self.size, "m"))
        object.__setattr__(self, "rate", positive_number("rate", self.rate, "rad/s"))

    def derivatives(self, t: np.ndarray) -> tuple[np.ndarray, ...]:
        a, w = self.size, self.rate
        s1, c1 = np.sin(w * t), np.cos(w * t)
        s2, c2 = np.sin(2 * w * t), np.cos(2 * w * t)
        return (
            np.asarray(self.centre) + np.column_stack([a * s1, 0.5 * a * s2]),
            np.column_stack([a * w * c1, a * w * c2]),
            np.column_stack([-a * w**2 * s1, -2 * a * w**2 * s2]),
            np.column_stack([-a * w**3 * c1, -4 * a * w**3 * c2]),
        )


def _quintic_coefficients(p0, v0, a0, p1, v1, a1, duration):
    """Coefficients (low to high, per column) of the quintic matching both ends."""
    p0, v0, a0, p1, v1, a1 = (np.asarray(x, dtype=float) for x in (p0, v0, a0, p1, v1, a1))
    T = duration
    c0, c1, c2 = p0, v0, 0.5 * a0
    m = np.array([[T**3, T**4, T**5], [3 * T**2, 4 * T**3, 5 * T**4],
                  [6 * T, 12 * T**2, 20 * T**3]])
    rhs = np.stack([p1 - (c0 + c1 * T + c2 * T**2), v1 - (c1 + 2 * c2 * T), a1 - 2 * c2])
    c3, c4, c5 = np.linalg.solve(m, rhs)
    return np.stack([c0, c1, c2, c3, c4, c5])


def _polynomial(coefficients: np.ndarray, t: np.ndarray, order: int) -> np.ndarray:
    """``order``-th derivative of the polynomial (coefficients low to high) at ``t``."""
    c = coefficients
    for _ in range(order):
        c = c[1:] * np.arange(1, c.shape[0])[:, None]
    powers = t[:, None] ** np.arange(c.shape[0])[None, :]
    return powers @ c


@dataclass(frozen=True)
class Quintic(Path):
    """Point to point in ``duration_s`` s: quintic in x and y matching positions,
    velocities and accelerations at both ends (m, m/s, m/s^2). Outside
    ``[0, duration_s]`` the nearer end position is held at rest."""

    start: tuple[float, float]
    end: tuple[float, float]
    duration_s: float
    start_velocity: tuple[float, float] = (0.0, 0.0)
    end_velocity: tuple[float, float] = (0.0, 0.0)
    start_acceleration: tuple[float, float] = (0.0, 0.0)
    end_acceleration: tuple[float, float] = (0.0, 0.0)
    coefficients: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        T = positive_number("duration", self.duration_s, "s")
        ends = [finite_vector(name, getattr(self, name), 2, unit) for name, unit in (
            ("start", "m"), ("start_velocity", "m/s"), ("start_acceleration", "m/s^2"),
            ("end", "m"), ("end_velocity", "m/s"), ("end_acceleration", "m/s^2"))]
        object.__setattr__(self, "coefficients", _quintic_coefficients(*ends, T))

    @property
    def duration(self) -> float:  # type: ignore[override]
        return self.duration_s

    def derivatives(self, t: np.ndarray) -> tuple[np.ndarray, ...]:
        inside = np.clip(t, 0.0, self.duration_s)
        outside = ((t < 0) | (t > self.duration_s))[:, None]
        values = [_polynomial(self.coefficients, inside, order) for order in range(4)]
        return (values[0], *[np.where(outside, 0.0, v) for v in values[1:]])


@dataclass(frozen=True)
class Waypoints(Path):
    """A cubic spline through ``points`` (K x 2, m) that starts and ends at rest.

    Give either ``times`` (K strictly increasing, s) or a cruising ``speed``
    (m/s), from which the times follow the chord lengths. Uses
    :class:`scipy.interpolate.CubicSpline` with clamped (zero-velocity) ends.
    """

    points: np.ndarray
    times: np.ndarray | None = None
    speed: float | None = None

    def __post_init__(self) -> None:
        points = floats("points", self.points, "K >= 2 waypoints [x, y] in m")
        if points.ndim != 2 or points.shape[1:] != (2,) or points.shape[0] < 2 \
                or not np.all(np.isfinite(points)):
            raise ConfigError("points", plain(points), "K >= 2 finite waypoints [x, y] in m")
        if (self.times is None) == (self.speed is None):
            raise ConfigError("times", plain(self.times), "either times or a speed, not both "
                              "or neither")
        if self.times is None:
            speed = positive_number("speed", self.speed, "m/s")
            chords = np.linalg.norm(np.diff(points, axis=0), axis=1)
            if np.any(chords == 0):
                raise ConfigError("points", points.tolist(), "consecutive waypoints that differ")
            times = np.concatenate([[0.0], np.cumsum(chords / speed)])
        else:
            times = strictly_increasing_times("times", self.times, minimum=2)
            if times.size != points.shape[0]:
                raise ConfigError("times", times.tolist(), f"{points.shape[0]} times, one a point")
        from scipy.interpolate import CubicSpline

        object.__setattr__(self, "points", points)
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "_spline", CubicSpline(times, points, bc_type="clamped"))

    @property
    def duration(self) -> float:  # type: ignore[override]
        return float(self.times[-1] - self.times[0])

    def derivatives(self, t: np.ndarray) -> tuple[np.ndarray, ...]:
        inside = np.clip(t, self.times[0], self.times[-1])
        outside = ((t < self.times[0]) | (t > self.times[-1]))[:, None]
        spline = self._spline  # type: ignore[attr-defined]
        values = [spline(inside, nu) for nu in range(4)]
        return (values[0], *[np.where(outside, 0.0, v) for v in values[1:]])


@dataclass(frozen=True)
class HeadingProfile:
    """Heading as its own quintic from ``start`` to ``end`` (rad) over ``duration`` s,
    with zero rate and acceleration at both ends; held afterwards."""

    start: float
    end: float
    duration: float

    def __post_init__(self) -> None:
        T = positive_number("duration", self.duration, "s")
        a = finite_number("start", self.start, "an angle in rad")
        b = finite_number("end", self.end, "an angle in rad")
        object.__setattr__(self, "_c", _quintic_coefficients([a], [0], [0], [b], [0], [0], T))

    def derivatives(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        inside = np.clip(t, 0.0, self.duration)
        still = ((t < 0) | (t > self.duration))
        c = self._c  # type: ignore[attr-defined]
        psi = _polynomial(c, inside, 0)[:, 0]
        rate = np.where(still, 0.0, _polynomial(c, inside, 1)[:, 0])
        accel = np.where(still, 0.0, _polynomial(c, inside, 2)[:, 0])
        return psi, rate, accel


def tangent_heading(
    velocity: np.ndarray, acceleration: np.ndarray, jerk: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Heading of the velocity, ``psi = atan2(y_dot, x_dot)``, with its rate and acceleration.

    ``psi_dot = (x_dot y_ddot - y_dot x_ddot) / |v|^2`` and
    ``psi_ddot = ((x_dot j_y - y_dot j_x) |v|^2 - 2 (x_dot y_ddot - y_dot x_ddot)(v . a))
    / |v|^4`` with the jerk ``j``.
    Where the speed vanishes the heading follows the acceleration and its
    rate and acceleration are set to zero (the tangent is not defined there).
    """
    vx, vy = velocity[:, 0], velocity[:, 1]
    ax, ay = acceleration[:, 0], acceleration[:, 1]
    jx, jy = jerk[:, 0], jerk[:, 1]
    speed2 = vx * vx + vy * vy
    moving = speed2 > 1e-18
    safe = np.where(moving, speed2, 1.0)
    cross = vx * ay - vy * ax
    psi = np.where(moving, np.arctan2(vy, vx), np.arctan2(ay, ax))
    rate = np.where(moving, cross / safe, 0.0)
    accel = np.where(moving, ((vx * jy - vy * jx) * safe - 2 * cross * (vx * ax + vy * ay))
                     / safe**2, 0.0)
    return psi, rate, accel


#: What a path's (4) and a heading profile's (3) ``derivatives(t)`` return, with units.
DERIVATIVE_UNITS = {4: "position, velocity, acceleration, jerk in m, m/s, m/s^2, m/s^3",
                    3: "heading, rate, acceleration in rad, rad/s, rad/s^2"}


@dataclass(frozen=True)
class Reference:
    """A desired trajectory: a :class:`Path` and a heading rule.

    Parameters
    ----------
    path : Path
    heading : "hold", "tangent" or HeadingProfile
    hold : float
        The heading (rad) for ``heading="hold"``.
    """

    path: Path
    heading: str | HeadingProfile = "tangent"
    hold: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.path, Path):
            raise ConfigError("path", type(self.path).__name__, "a wmrsim.control.references path")
        if not isinstance(self.heading, HeadingProfile) and self.heading not in HEADINGS:
            raise ConfigError("heading", self.heading, "'hold', 'tangent' or a HeadingProfile")
        object.__setattr__(self, "hold", finite_number("hold", self.hold, "an angle in rad"))
        if self.heading != "hold" and self.hold != 0.0:
            raise ConfigError("hold", self.hold, "no hold angle: it applies only to "
                              "heading='hold'")

    @property
    def duration(self) -> float:
        """Length of the path's motion, s (``inf`` for an endless path)."""
        return self.path.duration

    def _derivatives(self, source: Any, t: np.ndarray, count: int, shape: tuple[int, ...]
                     ) -> list[np.ndarray]:
        """``source.derivatives(t)`` (the path's or the heading profile's, perhaps a user's
        class) checked: ``count`` float arrays of ``shape``; else an error naming the class."""
        what = type(source).__name__
        units = DERIVATIVE_UNITS[count]
        expected = (f"a derivatives(t) that returns {count} arrays of shape "
                    f"({', '.join('N' if n < 0 else str(n) for n in shape)}) for N times "
                    f"({units})")
        if type(source).__module__ == __name__:  # wmrsim's own: its errors are its numbers'
            return list(source.derivatives(t))
        try:
            raw = source.derivatives(t)
        except ConfigError:
            raise
        except Exception as error:  # noqa: BLE001 - the user's code, named with its error
            said = f": {quote(str(error))}" if str(error) else ""
            raise ConfigError("reference", Text(f"a {what} whose derivatives(t) raised "
                                                f"{type(error).__name__}{said}"),
                              expected) from error
        want = tuple(t.size if n < 0 else n for n in shape)
        try:
            arrays = [np.asarray(item, dtype=float) for item in raw]
        except (TypeError, ValueError):
            arrays = []
        if len(arrays) != count or any(array.shape != want for array in arrays):
            got = [np.shape(item) for item in raw] if isinstance(raw, tuple | list) else \
                type(raw).__name__
            raise ConfigError("reference", Text(f"a {what} whose derivatives(t) returned "
                                                f"{got} for {t.size} times"), expected)
        return arrays

    def sample(self, t: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``eta_d, eta_dot_d, eta_ddot_d`` at times ``t``, each shape ``(N, 3)``."""
        t = _times(t)
        position, velocity, acceleration, jerk = self._derivatives(self.path, t, 4, (-1, 2))
        if isinstance(self.heading, HeadingProfile):
            psi, rate, accel = self._derivatives(self.heading, t, 3, (-1,))
        elif self.heading == "tangent":
            psi, rate, accel = tangent_heading(velocity, acceleration, jerk)
            resting = np.flatnonzero(np.hypot(velocity[:, 0], velocity[:, 1]) <= REST_SPEED)
            for i in resting:
                psi[i] = self._resting_heading(float(t[i]), float(psi[i]))
            psi = np.unwrap(psi) if psi.size > 1 else psi
        else:
            psi, rate, accel = np.full(t.size, self.hold), np.zeros(t.size), np.zeros(t.size)
        return (np.column_stack([position, psi]), np.column_stack([velocity, rate]),
                np.column_stack([acceleration, accel]))

    def _resting_heading(self, t: float, ahead: float) -> float:
        """A tangent heading where the path is at rest: the way it last moved (a robot that
        stops keeps its heading), or before it first moves the way it will (the limit of
        the direction of travel; ``ahead``, the acceleration's, if it never moves)."""
        end = min(t, self.path.duration)
        if end > 0.0:
            earlier = end - np.geomspace(1e-9 * max(1.0, end), end, REST_SEARCH)
            _, velocity, _, _ = self._derivatives(self.path, earlier, 4, (-1, 2))
            moving = np.flatnonzero(np.hypot(velocity[:, 0], velocity[:, 1]) > REST_SPEED)
            if moving.size:
                vx, vy = velocity[moving[0]]
                return float(np.arctan2(vy, vx))
        span = self.path.duration if np.isfinite(self.path.duration) else 1.0
        later = max(t, 0.0) + np.geomspace(1e-9 * max(1.0, span), span, REST_SEARCH)
        _, velocity, _, _ = self._derivatives(self.path, later, 4, (-1, 2))
        moving = np.flatnonzero(np.hypot(velocity[:, 0], velocity[:, 1]) > REST_SPEED)
        if moving.size == 0:
            return ahead
        vx, vy = velocity[moving[0]]
        return float(np.arctan2(vy, vx))

    def checked_sample(self, t: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`sample`, refusing values that are not finite or beyond :data:`REFERENCE_LIMIT`.

        A path its parameters push past what floating point can describe (a
        rate of 1e300 rad/s, a waypoint at 1e300 m) is a
        :class:`~wmrsim.errors.ConfigError` naming ``reference``, the
        quantity, its value and the time, instead of an overflow deep in
        NumPy or a run that blows up at its first step.
        """
        t = _times(t)
        try:
            with np.errstate(all="ignore"):
                samples = self.sample(t)
        except ConfigError:
            raise
        except (ValueError, ArithmeticError) as error:
            raise ConfigError("reference", Text(f"a path its numbers cannot describe "
                                                f"({numerical_reason(error)})"),
                              "smaller values (SI units)") from None
        for name, values in zip(("pose", "velocity", "acceleration"), samples, strict=True):
            bad = ~(np.abs(values) <= REFERENCE_LIMIT)
            if bad.any():
                row, column = np.argwhere(bad)[0]
                raise ConfigError("reference", Text(
                    f"a desired {name} [{column}] of {values[row, column]:.3g} at t = "
                    f"{t[row]:.6g} s"), f"a reference whose pose, velocity and acceleration stay "
                    f"finite and within {REFERENCE_LIMIT:g} (SI units): smaller speeds, rates or "
                    "distances")
        return samples

    def check(self, duration: float) -> tuple[str, ...]:
        """:meth:`checked_sample` at :data:`CHECK_SAMPLES` times over ``[0, duration]`` (s).

        Returns notes on what a run should know: where a tangent heading turns
        by more than a quarter turn between two samples (a path that stops and
        reverses: the robot would have to turn on the spot at once).
        """
        t = np.linspace(0.0, duration, CHECK_SAMPLES)
        eta, _, _ = self.checked_sample(t)
        if self.heading != "tangent":
            return ()
        jumps = np.flatnonzero(np.abs(np.diff(eta[:, 2])) > 0.5 * np.pi)
        if jumps.size == 0:
            return ()
        i = int(jumps[0])
        return (f"the reference's tangent heading turns by {eta[i + 1, 2] - eta[i, 2]:.3g} rad "
                f"between t = {t[i]:.4g} and {t[i + 1]:.4g} s, where the path stops and "
                f"reverses ({jumps.size} such place{'s' if jumps.size > 1 else ''}): a "
                "tracking robot must turn on the spot there (a path that does not reverse, or "
                "heading: hold, avoids it)",)

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """The pose (m, m, rad) and body velocity ``J^T eta_dot_d`` at t = 0: a run's start."""
        eta, eta_dot, _ = self(0.0)
        return eta, inertial_to_body(eta[2], eta_dot)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The sample at one time, each of shape ``(3,)``."""
        eta, eta_dot, eta_ddot = self.sample([t])
        return eta[0], eta_dot[0], eta_ddot[0]


def waypoints(points: Sequence[Sequence[float]], *, times: ArrayLike | None = None,
              speed: float | None = None, heading: str | HeadingProfile = "tangent",
              hold: float = 0.0) -> Reference:
    """Shorthand: a :class:`Reference` along a spline through ``points``."""
    return Reference(Waypoints(points, times, speed), heading, hold)
