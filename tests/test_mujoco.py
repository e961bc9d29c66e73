"""An independent engine: MuJoCo integrating the same body (exported by to_mjcf) agrees.

MuJoCo comes with the ``dev`` extra (``pip install -e '.[dev]'``, which ``make
test`` runs); it is imported inside the tests that need it, so the export's own
checks run without it.
"""

from __future__ import annotations

import numpy as np
import pytest

from wmrsim import ConfigError, Robot, body_to_inertial, simulate
from wmrsim.io.export import to_mjcf

NEEDS_MUJOCO = "MuJoCo is in the dev extra: pip install -e '.[dev]'"
ROBOT = Robot(mass=12.0, inertia=0.35, com=(0.08, -0.05), viscous=(0.4, 0.4, 0.15))


@pytest.mark.parametrize("wrench", [[1.0, 0.4, 0.3], [0.0, 0.0, 0.0], [-2.0, 1.0, -0.5]])
def test_rk4_trajectories_match_mujoco_rk4_with_an_offset_centre_of_mass(wrench):
    mujoco = pytest.importorskip("mujoco", reason=NEEDS_MUJOCO)
    eta0, zeta0 = np.array([0.5, -1.0, 0.7]), np.array([0.4, -0.3, 1.1])
    model = mujoco.MjModel.from_xml_string(to_mjcf(ROBOT, 0.001))
    data = mujoco.MjData(model)
    data.qpos[:] = eta0
    data.qvel[:] = body_to_inertial(eta0[2], zeta0)
    data.ctrl[:] = wrench
    run = simulate(ROBOT, eta0, zeta0, wrench, duration=5.0, dt=0.001, method="rk4",
                   output_dt=0.5)
    for row in range(1, len(run)):
        for _ in range(500):
            mujoco.mj_step(model, data)
        np.testing.assert_allclose(data.qpos, run.eta[row], atol=1e-11)
        np.testing.assert_allclose(data.qvel, run.eta_dot[row], atol=1e-11)
    assert np.abs(run.eta[-1] - eta0).max() > 0.5  # the body did move


def test_the_exported_model_holds_the_robot():
    mujoco = pytest.importorskip("mujoco", reason=NEEDS_MUJOCO)
    model = mujoco.MjModel.from_xml_string(to_mjcf(ROBOT, 0.01))
    np.testing.assert_allclose(model.body_mass[1], 12.0)
    np.testing.assert_allclose(model.body_ipos[1], [0.08, -0.05, 0.0])
    np.testing.assert_allclose(model.dof_damping, [0.4, 0.4, 0.15])
    assert model.nu == 3 and model.nq == 3


def test_anisotropic_friction_cannot_be_exported():
    with pytest.raises(ConfigError, match="b_u = b_v"):
        to_mjcf(Robot(viscous=(0.1, 0.2, 0.3)), 0.01)
