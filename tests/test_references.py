"""Desired trajectories: exact derivatives against finite differences, and bad input."""

from __future__ import annotations

import numpy as np
import pytest

from wmrsim import ConfigError
from wmrsim.control.references import (
    Circle,
    FigureEight,
    HeadingProfile,
    Line,
    Quintic,
    Reference,
    Waypoints,
    waypoints,
)

REFERENCES = {
    "line": Reference(Line(start=(1, 2), heading=0.4, speed=0.8), "hold", hold=0.2),
    "trapezoid": Reference(Line(heading=-0.3, speed=1.0, distance=5.0, acceleration=0.5)),
    "triangle": Reference(Line(speed=3.0, distance=2.0, acceleration=0.5), "hold"),
    "circle": Reference(Circle(centre=(1, -1), radius=2.0, rate=0.4, phase=0.3)),
    "circle-cw": Reference(Circle(radius=1.5, rate=-0.6)),
    "eight": Reference(FigureEight(size=3.0, rate=0.35)),
    "quintic": Reference(Quintic(start=(0, 0), end=(4, 1), duration_s=8.0,
                                 start_velocity=(0.5, 0.2), end_velocity=(0.1, -0.3),
                                 end_acceleration=(0.05, 0.0)),
                         HeadingProfile(0.0, 1.2, 8.0)),
    "spline-speed": waypoints([[0, 0], [2, 1], [4, 0], [5, -2]], speed=0.7),
    "spline-times": waypoints([[0, 0], [1, 1], [3, 1]], times=[0, 3, 7], heading="hold",
                              hold=-0.5),
}
# sample times inside each motion, away from the switches of the trapezoid
TIMES = {name: np.linspace(0.37, 6.9, 41) for name in REFERENCES}
TIMES["trapezoid"] = np.concatenate([np.linspace(0.1, 1.9, 10), np.linspace(2.1, 4.9, 10),
                                     np.linspace(5.1, 6.9, 10)])
TIMES["triangle"] = np.concatenate([np.linspace(0.1, 1.9, 10), np.linspace(2.1, 3.9, 10)])


@pytest.mark.parametrize("name", sorted(REFERENCES))
def test_derivatives_match_central_differences(name):
    reference, t, h = REFERENCES[name], TIMES[name], 1e-5
    eta, eta_dot, eta_ddot = reference.sample(t)
    plus, minus = reference.sample(t + h), reference.sample(t - h)
    np.testing.assert_allclose(eta_dot, (plus[0] - minus[0]) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(eta_ddot, (plus[1] - minus[1]) / (2 * h), atol=1e-7)
    assert eta.shape == (t.size, 3)


def test_closed_forms_of_the_simple_paths():
    eta, eta_dot, _ = REFERENCES["circle"].sample([0.0])
    np.testing.assert_allclose(eta[0, :2], [1 + 2 * np.cos(0.3), -1 + 2 * np.sin(0.3)])
    np.testing.assert_allclose(np.hypot(*eta_dot[0, :2]), 0.8)  # R |w|
    np.testing.assert_allclose(eta_dot[0, 2], 0.4)  # tangent heading turns with the circle
    line = Line(speed=3.0, distance=2.0, acceleration=0.5)
    np.testing.assert_allclose(line.duration, 2 * np.sqrt(2.0 / 0.5))  # triangle profile
    end, _, _ = REFERENCES["triangle"].sample([line.duration + 1.0])
    np.testing.assert_allclose(end[0, :2], [2.0, 0.0])
    quintic = REFERENCES["quintic"]
    eta0, eta_dot0, _ = quintic(0.0)
    eta1, eta_dot1, eta_ddot1 = quintic(8.0)
    np.testing.assert_allclose(eta0[:2], [0, 0], atol=1e-12)
    np.testing.assert_allclose(eta_dot0[:2], [0.5, 0.2], atol=1e-12)
    np.testing.assert_allclose(eta1, [4, 1, 1.2], atol=1e-12)
    np.testing.assert_allclose(eta_dot1[:2], [0.1, -0.3], atol=1e-12)
    np.testing.assert_allclose(eta_ddot1[:2], [0.05, 0.0], atol=1e-12)


def test_splines_pass_through_their_waypoints_at_their_times():
    spline = REFERENCES["spline-times"]
    eta, eta_dot, _ = spline.sample([0.0, 3.0, 7.0])
    np.testing.assert_allclose(eta[:, :2], [[0, 0], [1, 1], [3, 1]], atol=1e-12)
    np.testing.assert_allclose(eta_dot[[0, 2], :2], 0.0, atol=1e-12)  # clamped: at rest
    np.testing.assert_allclose(eta[:, 2], -0.5)
    path = REFERENCES["spline-speed"].path
    chords = np.linalg.norm(np.diff(path.points, axis=0), axis=1)
    np.testing.assert_allclose(np.diff(path.times), chords / 0.7)


def test_tangent_heading_follows_the_velocity_across_the_seam():
    eta, eta_dot, _ = REFERENCES["circle"].sample(np.linspace(0, 30, 3001))
    sideways = np.cos(eta[:, 2]) * eta_dot[:, 1] - np.sin(eta[:, 2]) * eta_dot[:, 0]
    np.testing.assert_allclose(sideways, 0.0, atol=1e-12)  # no velocity along body y
    assert np.all(np.abs(np.diff(eta[:, 2])) < 0.1)  # unwrapped: no 2 pi jumps


@pytest.mark.parametrize(
    ("build", "match"),
    [
        (lambda: waypoints([[0, 0], [1, 1]], times=[0, 0]), "times"),
        (lambda: waypoints([[0, 0], [1, 1], [2, 0]], times=[0, 2, 1]), "times"),
        (lambda: waypoints([[0, 0]], speed=1.0), "points"),
        (lambda: waypoints([[0, 0], [0, 0]], speed=1.0), "points"),
        (lambda: waypoints([[0, 0], [1, 1]]), "either times or a speed"),
        (lambda: waypoints([[0, 0], [1, 1]], times=[0, 1, 2]), "one a point"),
        (lambda: Line(speed=-1.0), "speed"),
        (lambda: Line(distance=2.0), "both distance and acceleration"),
        (lambda: Circle(radius=0.0), "radius"),
        (lambda: Circle(rate=0.0), "rate"),
        (lambda: FigureEight(rate=-0.2), "rate"),
        (lambda: Quintic((0, 0), (1, 1), duration_s=0.0), "duration"),
        (lambda: Reference(Circle(), heading="sideways"), "heading"),
        (lambda: Waypoints(np.zeros((3, 2)), speed=1.0), "points"),
    ],
)
def test_bad_references_are_clear_errors(build, match):
    with pytest.raises(ConfigError, match=match):
        build()


def test_a_tangent_heading_keeps_the_way_the_path_last_moved_once_it_stops():
    """A line that stops at 0.5 rad: the heading stays 0.5 rad at the stop and after it
    (the deceleration, which points backwards, and a path at rest say nothing)."""
    line = Reference(Line(heading=0.5, speed=1.0, distance=2.0, acceleration=1.0), "tangent")
    end = line.duration
    eta, eta_dot, _ = line.sample([0.0, 0.5 * end, end - 1e-3, end, end + 1.0, 10 * end])
    np.testing.assert_allclose(eta[:, 2], 0.5, atol=1e-12)
    np.testing.assert_allclose(eta_dot[3:], 0.0, atol=1e-12)
    np.testing.assert_allclose(line(end + 5.0)[0][2], 0.5, atol=1e-12)
    assert line.check(end + 1.0) == ()


def test_a_path_that_reverses_is_reported_where_its_tangent_heading_turns_at_once():
    there_and_back = waypoints([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]], speed=0.5)
    notes = there_and_back.check(there_and_back.duration)
    assert len(notes) == 1 and "turns by 3.14 rad" in notes[0] and "reverses" in notes[0]
    middle = there_and_back.path.times[1]
    assert f"{middle:.4g}"[:3] in notes[0]
    held = waypoints([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]], speed=0.5, heading="hold")
    assert held.check(held.duration) == ()
