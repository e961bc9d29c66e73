"""Shared robots and strategies.

Tests use centre-of-mass offsets on both axes on purpose: a helper that
silently assumes y_bc = 0 must fail here.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from wmrsim import (
    ConfigError,
    ConstantWrench,
    PiecewiseWrench,
    Robot,
    SineWrench,
    TableWrench,
    simulate,
)
from wmrsim.cli import app
from wmrsim.io.scenario import build_run, parse_scenario

# No per-example deadline: a shared 2-core CI machine must not turn a slow first call
# (imports, caches) into a failure; the examples themselves are what is checked.
settings.register_profile("wmrsim", deadline=None)
settings.load_profile("wmrsim")

#: A robot with every term of the model switched on.
OFFSET_ROBOT = Robot(mass=12.0, inertia=0.35, com=(0.08, -0.05), viscous=(0.4, 0.9, 0.15))
#: The lecture's robot without friction.
LECTURE_ROBOT = Robot(mass=10.0, inertia=0.1)


@pytest.fixture
def offset_robot() -> Robot:
    return OFFSET_ROBOT


def reference_loop(robot: Robot, eta0, zeta0, tau, dt: float, steps: int, b: float = 0.0):
    """The lecture's MATLAB script, transcribed line by line (deliberately naive)."""
    m, iz = robot.mass, robot.inertia
    xbc, ybc = robot.com
    eta = np.zeros((3, steps + 1))
    zeta = np.zeros((3, steps + 1))
    eta[:, 0], zeta[:, 0] = eta0, zeta0
    for i in range(steps):
        u, v, r = zeta[:, i]
        d = np.array([[m, 0, -ybc * m], [0, m, xbc * m],
                      [-ybc * m, xbc * m, iz + m * (xbc**2 + ybc**2)]])
        n_v = np.array([-m * r * (v + xbc * r), m * r * (u - ybc * r), m * r * (xbc * u + ybc * v)])
        psi = eta[2, i]
        j_eta = np.array([[np.cos(psi), -np.sin(psi), 0], [np.sin(psi), np.cos(psi), 0], [0, 0, 1]])
        zeta_dot = np.linalg.inv(d) @ (np.asarray(tau) - n_v - b * zeta[:, i])
        zeta[:, i + 1] = zeta[:, i] + dt * zeta_dot
        eta[:, i + 1] = eta[:, i] + dt * (j_eta @ (zeta[:, i] + dt * zeta_dot))
    return eta.T, zeta.T


finite = st.floats(min_value=-3.0, max_value=3.0, allow_nan=False, allow_infinity=False)
vectors = st.tuples(finite, finite, finite).map(np.array)
robots = st.builds(
    Robot,
    mass=st.floats(min_value=0.1, max_value=100.0),
    inertia=st.floats(min_value=1e-3, max_value=10.0),
    com=st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)),
    viscous=st.tuples(st.floats(0.0, 5.0), st.floats(0.0, 5.0), st.floats(0.0, 5.0)),
)


#: Bad scenario mappings, the key path their error must name, and words of the fix.
BAD_SCENARIOS = [
        ({"robot": {"mass": -1.0}}, "robot.mass", "positive"),
        ({"robot": {"mass": 0}}, "robot.mass", "positive"),
        ({"robot": {"mass": float("nan")}}, "robot.mass", "finite number"),
        ({"robot": {"mass": float("inf")}}, "robot.mass", "finite number"),
        ({"robot": {"mass": "heavy"}}, "robot.mass", "expected a number"),
        ({"robot": {"mass": True}}, "robot.mass", "not a boolean"),
        ({"robot": {"inertia": 0.0}}, "robot.inertia", "kg m^2"),
        ({"robot": {"inertia": -0.1}}, "robot.inertia", "positive"),
        ({"robot": {"com": [0.1]}}, "robot.com", "2 finite numbers (x_bc, y_bc) in m, not 1"),
        ({"robot": {"footprint": [0.6, 0.0]}}, "robot.footprint", "positive"),
        ({"robot": {"colour": "red"}}, "robot.colour", "no such key"),
        ({"robots": {}}, "robots", "no such key"),
        ({"friction": {"viscous": -0.5}}, "friction.viscous", ">= 0"),
        ({"friction": {"viscous": [1, 2]}}, "friction.viscous", "3"),
        ({"initial": {"pose": [0, 0]}}, "initial.pose",
         "3 finite numbers [x m, y m, psi rad], not 2"),
        ({"initial": {"pose": [0, 0, "45 grad"]}}, "initial.pose[2]", "45 deg"),
        ({"initial": {"velocity": [0, 0, 0, 0]}}, "initial.velocity", "3 finite numbers"),
        ({"input": {"wrench": [1, 2]}}, "input.wrench",
         "3 finite numbers (F_x N, F_y N, M_z N m), not 2"),
        ({"input": {"wrench": [1, "x", 0]}}, "input.wrench[1]", "expected a number"),
        ({"input": {"wrench": {"type": "ramp"}}}, "input.wrench", "piecewise, sine or table"),
        ({"input": {"wrench": {"type": "piecewise", "times": [0, 0],
                               "values": [[1, 0, 0], [0, 0, 0]]}}},
         "input.wrench.times", "strictly increasing"),
        ({"input": {"wrench": {"type": "piecewise", "times": [0, 1], "values": [[1, 0, 0]]}}},
         "input.wrench.values", "2 rows"),
        ({"input": {"wrench": {"type": "table", "file": "missing.csv"}}},
         "input.wrench.file", "missing.csv"),
        ({"simulation": {"dt": 0.0}}, "simulation.dt", "positive"),
        ({"simulation": {"dt": -0.1}}, "simulation.dt", "positive"),
        ({"simulation": {"output_dt": 0.15}}, "simulation.output_dt", "multiple of dt"),
        ({"simulation": {"duration": 0.05}}, "simulation.duration", "at least dt"),
        ({"simulation": {"method": "rk5"}}, "simulation.method", "one of"),
        ({"simulation": {"frame": "world"}}, "simulation.frame", "'body' or 'inertial'"),
        ({"simulation": {"method": "rk4", "implicit_damping": True}},
         "simulation.implicit_damping", "semi-implicit-euler"),
        ({"name": "../escape"}, "name", "folder name"),
]


def assert_config_error(data: dict, path: str, words: str) -> None:
    """Building ``data`` fails with a message that starts with the key path and names the fix."""
    with pytest.raises(ConfigError) as caught:
        build_run(parse_scenario(data))
    message = str(caught.value)
    assert message.startswith((f"{path}: got ", f"{path}: missing; ")), message
    assert words in message, message


def build(data: dict, base=None):
    """The Run of a scenario mapping (relative files from ``base``)."""
    return build_run(parse_scenario(data), base)


_runner = CliRunner()


def invoke(*args):
    """Run the command line in this process; exceptions propagate (no hidden tracebacks)."""
    return _runner.invoke(app, [str(arg) for arg in args], catch_exceptions=False)


def run_file(data: dict, tmp_path):
    """Write ``data`` as a scenario file, run it with the CLI, return the output folder."""
    import yaml

    path = tmp_path / f"{data['name']}.yaml"
    path.write_text(yaml.safe_dump(data))
    out = tmp_path / "out"
    result = invoke("run", str(path), "--out", str(out), "--no-animation", "--quiet")
    assert result.exit_code == 0, result.output
    return out


#: One built-in input of each kind, for the compiled kernels and batches.
INPUTS = {
    "constant": ConstantWrench([1.0, -0.4, 0.3]),
    "piecewise": PiecewiseWrench(times=[0.5, 1.3, 2.2], values=[[1, 0, 0.2], [0, 0.5, -0.3],
                                                                [0.7, -0.2, 0.1]]),
    "sine": SineWrench(offset=[1.0, 0.4, 0.3], amplitude=[0.5, -0.3, 0.2],
                       omega=[1.3, 0.7, 2.1], phase=[0.0, 0.5, 1.0]),
    "table": TableWrench(times=[0.0, 0.7, 1.9, 3.0], values=[[0, 0, 0], [2, 1, 0.4],
                                                            [-1, 0.5, 0.2], [0.5, 0, -0.1]]),
}


def assert_same(fast, reference, tolerance: float = 1e-12) -> None:
    """Two trajectories agree to ``tolerance`` relative to each column's largest value."""
    for key in ("t", "eta", "zeta", "zeta_dot", "tau"):
        a, b = getattr(fast, key), getattr(reference, key)
        assert a.shape == b.shape, key
        scale = np.abs(b).max(axis=0) + 1e-300
        assert np.all(np.abs(a - b) <= tolerance * scale), (key, np.abs(a - b).max())


def assert_same_with_signals(fast, reference, tolerance: float = 1e-12) -> None:
    """:func:`assert_same`, and the same extra columns (wheel signals) and, where ``fast``
    kept them, the same integrated works agreeing to ``tolerance`` relative to each
    column's largest value."""
    assert_same(fast, reference, tolerance)
    assert sorted(fast.extra) == sorted(reference.extra)
    for key, values in reference.extra.items():
        scale = np.abs(values).max() + 1e-300
        assert np.abs(fast.extra[key] - values).max() <= tolerance * scale, key
    if fast.work:  # works the kernels integrated (with tyres or motors): the same integrals
        assert sorted(fast.work) == sorted(reference.work)
        for key, values in reference.work.items():
            scale = np.abs(values).max() + 1e-300
            assert np.abs(fast.work[key] - values).max() <= tolerance * scale, key


def both(*args, **kwargs):
    """The same run on the compiled kernels and on the reference path."""
    return (simulate(*args, engine="compiled", **kwargs),
            simulate(*args, engine="python", **kwargs))


#: A differential drive with its centre of mass off both axes, each wheel's torque swinging
#: at its own rate (it speeds up, slows down and turns both ways): a log that identifies it.
DIFFERENTIAL = {
    "name": "diff", "robot": {"mass": 8.0, "inertia": 0.15, "com": [0.06, -0.03]},
    "friction": {"viscous": [0.4, 0.5, 0.08]},
    "wheels": {"layout": "differential", "half_track": 0.15, "wheel_radius": 0.05,
               "wheel_inertia": 2e-4},
    "input": {"wheel_torques": {"type": "sine", "offset": [0.2, 0.2], "amplitude": [0.5, 0.35],
                                "omega": [1.1, 1.7], "phase": [0.0, 1.0]}},
    "simulation": {"duration": 6.0, "dt": 2.5e-3, "method": "rk4", "output_dt": 5e-3}}


def run_folder(data: dict, folder, name: str = "run"):
    """Write ``data`` as ``folder/NAME.yaml``, run it (no pictures) into ``folder/NAME``."""
    import yaml

    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    out = folder / name
    result = invoke("run", str(path), "--out", str(out), "--no-animation", "--no-figures",
                    "--quiet")
    assert result.exit_code == 0, result.output
    return out
