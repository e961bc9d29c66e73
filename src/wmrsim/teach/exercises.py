"""The notebooks' exercises and :func:`check_answer`, which says right or wrong with a hint.

Each exercise's answer is computed here by wmrsim itself (a closed form or the
model's functions), never typed in, so a notebook's exercise stays right when
the library changes. A student calls ``check_answer("2.1", my_value)``; the
result prints as a sentence and is truthy when right. Notebooks run in a
small-parameter mode when ``WMRSIM_NOTEBOOK_QUICK=1`` (:func:`quick`): the test
suite runs them that way, each in a few seconds.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from typing import Any

from wmrsim.errors import ConfigError

#: The environment variable of the small-parameter mode.
QUICK_VARIABLE = "WMRSIM_NOTEBOOK_QUICK"


def quick() -> bool:
    """True in the notebooks' small-parameter mode (``WMRSIM_NOTEBOOK_QUICK=1``): fewer
    robots, fewer samples, shorter runs, the same lessons."""
    return os.environ.get(QUICK_VARIABLE, "").strip().lower() in ("1", "true", "yes", "on")


@dataclass(frozen=True)
class Exercise:
    """One exercise: its question, how wmrsim computes its answer, and a hint.

    ``kind`` is ``"number"`` (right within ``rtol`` relative or ``atol`` absolute,
    in ``unit``), ``"word"`` (one of ``choices``, case and spaces ignored) or
    ``"yes/no"``.
    """

    key: str
    question: str
    answer: Callable[[], Any]
    hint: str
    why: str
    kind: str = "number"
    unit: str = ""
    rtol: float = 0.02
    atol: float = 1e-6
    choices: tuple[str, ...] = ()


@dataclass(frozen=True)
class Verdict:
    """What :func:`check_answer` says: truthy when right; prints as its message."""

    right: bool
    message: str

    def __bool__(self) -> bool:
        return self.right

    def __repr__(self) -> str:
        return self.message

    def _repr_html_(self) -> str:
        import html

        colour = "#1a7f37" if self.right else "#9a6700"
        return f"<p style='color:{colour};font-weight:bold'>{html.escape(self.message)}</p>"


def _robot(**values: Any) -> Any:
    from wmrsim.physics.robot import Robot

    return Robot(**values)


def _inertial_x_dot() -> float:
    from wmrsim.physics.kinematics import body_to_inertial

    return float(body_to_inertial(math.radians(30.0), (1.0, 0.5, 0.0))[0])


def _det_d() -> float:
    import numpy as np

    from wmrsim.physics.dynamics import mass_matrix

    return float(np.linalg.det(mass_matrix(_robot(mass=10.0, inertia=0.1, com=(0.1, 0.05)))))


def _yaw_kick() -> float:
    from wmrsim.physics.dynamics import forward_dynamics

    return float(forward_dynamics(_robot(mass=10.0, inertia=0.1, com=(0.0, 0.05)),
                                  (0.0, 0.0, 0.0), (1.0, 0.0, 0.0))[2])


def _euler_limit() -> float:
    import numpy as np

    from wmrsim.physics.dynamics import inverse_mass_matrix

    robot = _robot(mass=10.0, inertia=0.1, viscous=0.5)
    rate = float(np.max(np.linalg.eigvals(inverse_mass_matrix(robot) @ robot.damping_matrix).real))
    return 2.0 / rate


def _circle_yaw_rate() -> float:
    from wmrsim.physics.dynamics import steady_state

    return float(steady_state(_robot(mass=10.0, inertia=0.1, viscous=0.5), (1.0, 0.5, 0.1))[2])


def _figure_eight_peak_moment() -> float:
    import numpy as np

    from wmrsim.control.inverse import required_wrench
    from wmrsim.control.references import FigureEight, Reference

    reference = Reference(FigureEight(size=2.0, rate=0.5))
    times = np.linspace(0.0, 2.0 * math.pi / 0.5, 2001)
    return float(np.abs(required_wrench(_robot(), reference, times).tau[:, 2]).max())


def _differential_moment() -> float:
    from wmrsim.physics.wheels import differential

    return float(differential(half_track=0.2, wheel_radius=0.1).wrench([0.3, 0.5])[2])


def _differential_rank() -> int:
    from wmrsim.physics.wheels import differential

    return differential().rank


def _lateral_force() -> float:
    from wmrsim.physics.differential import lateral_force

    robot = _robot(mass=10.0, inertia=0.1)
    return float(lateral_force(robot, (1.0, 0.0, 0.5), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)))


def _heavy_circle_yaw_rate() -> float:
    from wmrsim.physics.dynamics import steady_state

    return float(steady_state(_robot(mass=15.0, inertia=0.1, viscous=0.5), (1.0, 0.5, 0.1))[2])


def _mismatch_leaves_error() -> bool:
    """True when computed torque with a 20 % light model still tracks the figure-eight to
    within 1 mm over its second period: it does not."""
    import numpy as np

    from wmrsim.control.controllers import computed_torque
    from wmrsim.control.references import FigureEight, Reference
    from wmrsim.control.tracking import tracking_error
    from wmrsim.sim.simulate import simulate

    robot = _robot(mass=10.0, inertia=0.1, viscous=0.5)
    reference = Reference(FigureEight(size=2.0, rate=0.5))
    eta0, eta_dot0, _ = reference.sample([0.0])
    period = 2.0 * math.pi / 0.5
    run = simulate(robot, eta0[0], eta_dot0[0], computed_torque(
        _robot(mass=8.0, inertia=0.08, viscous=0.5), reference), duration=2.0 * period,
        dt=0.02, method="rk4")
    errors = tracking_error(reference, run.t, run.eta)[run.t >= period]
    return bool(np.abs(errors[:, :2]).max() <= 1e-3)


def _least_sensitive() -> str:
    """The parameter whose 10 % change moves the circle run's steady yaw rate least."""
    from wmrsim.physics.dynamics import steady_state

    def rate(mass: float = 10.0, viscous: float = 0.5, moment: float = 0.1) -> float:
        return float(steady_state(_robot(mass=mass, inertia=0.1, viscous=viscous),
                                  (1.0, 0.5, moment))[2])

    base = rate()
    changes = {"robot.mass": rate(mass=11.0), "friction.viscous": rate(viscous=0.55),
               "input.wrench[2]": rate(moment=0.11)}
    return min(changes, key=lambda name: abs(changes[name] - base))


EXERCISES: dict[str, Exercise] = {exercise.key: exercise for exercise in (
    Exercise("1.1", "A robot heading psi = 30 deg moves with zeta = (1, 0.5, 0). What is its "
             "inertial velocity x_dot?", _inertial_x_dot,
             "x_dot is the first row of J(psi) zeta: u cos(psi) - v sin(psi).",
             "the sideways velocity v pulls x_dot below u cos(psi)", unit="m/s"),
    Exercise("1.2", "With the body velocity constant at zeta = (1, 0, 0.5), the path is a "
             "circle. What is its radius?", lambda: 1.0 / 0.5,
             "The robot turns at r while it moves at u: the radius is the speed over the "
             "turn rate.", "R = |(u, v)| / |r|", unit="m"),
    Exercise("1.3", "How long does that robot take to go once round the circle?",
             lambda: 2.0 * math.pi / 0.5,
             "The heading grows by r every second; once round is 2 pi rad.",
             "T = 2 pi / r", unit="s"),
    Exercise("2.1", "What is det D for m = 10 kg, I_cz = 0.1 kg m^2 and the centre of mass at "
             "(0.1, 0.05) m?", _det_d,
             "Expand the determinant: the offset terms cancel, as the derivation shows: "
             "det D = m^2 I_cz.", "the offset moves mass into the couplings but never "
             "changes det D = m^2 I_cz", unit="kg^3 m^2"),
    Exercise("2.2", "A 10 kg robot (I_cz = 0.1 kg m^2) with its centre of mass 5 cm to the left "
             "of B (x_bc = 0, y_bc = 0.05 m) is pushed straight ahead at B, F_x = 1 N, from "
             "rest. What is its yaw acceleration r_dot at the start?", _yaw_kick,
             "Solve D zeta_dot = tau at zeta = 0 (n vanishes at rest); the coupling -m y_bc "
             "links F_x to r_dot. Mind the sign: which way does it turn?",
             "a push through B that misses C turns the robot", unit="rad/s^2"),
    Exercise("2.3", "What is zeta^T n(zeta), the power of the Coriolis and centripetal terms, "
             "for any body velocity zeta?", lambda: 0.0,
             "Write zeta^T n(zeta) out with the lecture's n; every term appears twice with "
             "opposite signs.", "n(zeta) does no work: it only turns the velocity",
             unit="W", atol=1e-9),
    Exercise("3.1", "For m = 10 kg, I_cz = 0.1 kg m^2, C at B and b = 0.5 on every component, "
             "what is "
             "the largest dt for which explicit Euler's friction is stable?", _euler_limit,
             "The friction decays at the eigenvalues of D^-1 B; explicit Euler is stable "
             "for dt < 2 / lambda_max.", "the yaw, b / I_cz = 5 1/s, is the fastest: "
             "dt < 0.4 s", unit="s"),
    Exercise("3.2", "What order of convergence do you measure for rk4?", lambda: 4.0,
             "Halve dt and take log2 of the ratio of the errors.",
             "rk4's error shrinks 16 times when dt halves", unit="", rtol=0.1),
    Exercise("3.3", "The lecture's circle run (F = (1, 0.5) N, M_z = 0.1 N m, b = 0.5): what "
             "steady yaw rate r does it reach?", _circle_yaw_rate,
             "At steady state zeta_dot = 0, so tau = n(zeta) + B zeta; the third row has "
             "no n term when the centre of mass is at B.", "r = M_z / b_r",
             unit="rad/s"),
    Exercise("4.1", "The lecture robot (10 kg, 0.1 kg m^2) follows a figure-eight of size "
             "a = 2 m at w = 0.5 rad/s with a tangent heading. What is the largest |M_z| it "
             "needs?", _figure_eight_peak_moment,
             "Use required_wrench(wmrsim.Robot(), reference, times): the default robot, "
             "without the notebook's friction, over one period 2 pi / w; take the largest "
             "|M_z|.", "with C at B and no friction M_z = I_cz psi_ddot: the peak comes where "
             "the turn rate changes fastest, on the lobes, not at the crossing (an "
             "inflection, where psi_dot = 0)", unit="N m"),
    Exercise("4.2", "With the exact model and kp = kd = 4, the error obeys e'' + 4 e' + 4 e = 0. "
             "Where are its poles (one number: they coincide)?", lambda: -2.0,
             "Solve s^2 + 4 s + 4 = 0.", "a double pole at s = -2: critically damped, "
             "the error decays as (1 + 2 t) e^(-2 t)", unit="1/s"),
    Exercise("4.3", "With a 20 % mass error in the controller's model, does the tracking error "
             "still go to zero on the figure-eight (yes or no)?", _mismatch_leaves_error,
             "Look at the error plot: the wrong D_eta leaves a part of the feedforward "
             "uncancelled, and the reference keeps accelerating.",
             "the error stays bounded but does not vanish", kind="yes/no"),
    Exercise("5.1", "A differential drive with half-track 0.2 m and wheels of radius 0.1 m "
             "gets wheel torques 0.3 N m on the left wheel and 0.5 N m on the right. What "
             "yaw moment M_z does the body feel?", _differential_moment,
             "tau = H^T tau_w; wheel 1 is the left one, and the yaw column of H is "
             "(-b / r_w, +b / r_w).", "M_z = b (tau_R - tau_L) / r_w: the right wheel "
             "pushing harder turns the robot left", unit="N m"),
    Exercise("5.2", "What is the rank of H for a differential drive?", _differential_rank,
             "How many independent body velocities can two wheels on one axle produce?",
             "two wheels on one axle cannot push sideways: v is not theirs",
             unit="", rtol=0.0, atol=0.0),
    Exercise("5.3", "A 10 kg differential drive (C at B, the axle's midpoint) drives a circle "
             "at u = 1 m/s, r = 0.5 rad/s. What lateral force must the ground supply?",
             _lateral_force, "No sideways slip means v = 0 and v_dot = 0: the second row "
             "of D zeta_dot + n(zeta) = tau gives F_y = m u r.",
             "the centripetal force of the circle, m u r", unit="N"),
    Exercise("6.1", "In the circle run, what steady yaw rate does a 15 kg robot reach "
             "(I_cz = 0.1 kg m^2, b = 0.5)?", _heavy_circle_yaw_rate,
             "Does the mass appear in the third row of tau = n(zeta) + B zeta?",
             "r = M_z / b_r, reached with the time constant I_cz / b_r, for every mass: "
             "the mass only sets how fast u and v settle (m / b)", unit="rad/s"),
    Exercise("6.2", "Which of the study's parameters has the smallest total Sobol index for "
             "final.r: robot.mass, friction.viscous or input.wrench[2]?",
             _least_sensitive, "r = M_z / b_r at steady state.",
             "with C at B the yaw row reads I_cz r_dot = M_z - b_r r: the mass is not in "
             "it", kind="word",
             choices=("robot.mass", "friction.viscous", "input.wrench[2]")),
)}


def _number(value: Any) -> float | None:
    if isinstance(value, bool):
        return None
    try:
        number = float(value)
    except (TypeError, ValueError, OverflowError):
        return None
    return number if math.isfinite(number) else None


def _normalised(word: Any) -> str:
    return "".join(str(word).split()).lower()


@cache
def _expected(key: str) -> Any:
    """The answer to exercise ``key``, computed once per process."""
    return EXERCISES[key].answer()


def check_answer(key: str, answer: Any) -> Verdict:
    """Say whether ``answer`` to exercise ``key`` (e.g. ``"2.1"``) is right, with a hint when
    it is not; the verdict prints as a sentence and is truthy when right.

    Examples
    --------
    >>> from wmrsim.teach.exercises import check_answer
    >>> check_answer("1.2", 2.0)
    Right: 2 m (R = |(u, v)| / |r|).
    >>> bool(check_answer("1.2", 3.0))
    False
    """
    exercise = EXERCISES.get(key) if isinstance(key, str) else None
    if exercise is None:
        raise ConfigError("key", key, f"an exercise's number, one of {', '.join(EXERCISES)}")
    if answer is None or answer is Ellipsis:
        return Verdict(False, f"Not answered yet: replace None with your answer. Hint: "
                              f"{exercise.hint}")
    expected = _expected(key)
    if exercise.kind == "yes/no":
        given = {"yes": True, "true": True, "no": False, "false": False}.get(
            _normalised(answer)) if not isinstance(answer, bool) else answer
        if given is None:
            return Verdict(False, "Answer yes or no (or True or False).")
        right = given == expected
        shown = "yes" if expected else "no"
        return Verdict(right, f"Right: {shown} ({exercise.why})." if right
                       else f"Not quite. Hint: {exercise.hint}")
    if exercise.kind == "word":
        given = _normalised(answer)
        if given not in {_normalised(choice) for choice in exercise.choices}:
            return Verdict(False, f"Answer one of {', '.join(exercise.choices)}.")
        right = given == _normalised(expected)
        return Verdict(right, f"Right: {expected} ({exercise.why})." if right
                       else f"Not quite. Hint: {exercise.hint}")
    number = _number(answer)
    if number is None:
        return Verdict(False, f"Give a finite number in {exercise.unit or 'plain numbers'} "
                              f"(got {str(answer)[:40]!r}). Hint: {exercise.hint}")
    right = math.isclose(number, expected, rel_tol=exercise.rtol, abs_tol=exercise.atol)
    unit = f" {exercise.unit}" if exercise.unit else ""
    if right:
        return Verdict(True, f"Right: {expected:.4g}{unit} ({exercise.why}).")
    return Verdict(False, f"Not quite: {number:.4g}{unit} is not it. Hint: {exercise.hint}")
