"""Export a robot to other tools' formats.

:func:`to_mjcf` writes the planar body as a MuJoCo model, which the tests and
the benchmark use to cross-check wmrsim against MuJoCo on the same physics.
"""

from __future__ import annotations

from wmrsim.errors import ConfigError
from wmrsim.physics.robot import Robot
from wmrsim.validation import positive_number

MUJOCO_INTEGRATORS = ("RK4", "Euler", "implicit", "implicitfast")


def to_mjcf(robot: Robot, dt: float, integrator: str = "RK4") -> str:
    """The robot as an MJCF (MuJoCo XML) model of the same planar rigid body.

    Joints slide-x, slide-y and hinge-z (in that order: ``qpos = eta``,
    ``qvel = eta_dot``) carry the body frame at B; the inertial element puts
    the mass at the centre of mass ``(x_bc, y_bc)`` with yaw inertia
    ``I_cz``; three motors on a site at B apply ``F_x`` and ``F_y`` along the
    body axes and ``M_z`` about z (``ctrl = tau``); joint damping is the
    viscous friction. No gravity and no contacts: the plane carries the body.

    Parameters
    ----------
    robot : Robot
        Its surge and sway friction must be equal: joint damping acts in
        inertial axes, which equals ``-B zeta`` only when ``b_u = b_v``.
    dt : float
        MuJoCo time step, s.
    integrator : str
        One of ``RK4``, ``Euler``, ``implicit``, ``implicitfast``.
    """
    dt = positive_number("dt", dt, "s")
    if integrator not in MUJOCO_INTEGRATORS:
        raise ConfigError("integrator", integrator, f"one of {', '.join(MUJOCO_INTEGRATORS)}")
    if robot.has_coulomb:
        raise ConfigError("coulomb", list(robot.coulomb), "no Coulomb friction: the MuJoCo "
                          "model holds joint damping (viscous friction) only")
    b_u, b_v, b_r = robot.viscous
    if b_u != b_v:
        raise ConfigError("viscous", list(robot.viscous),
                          "b_u = b_v: MuJoCo's joint damping acts in inertial axes")
    x_bc, y_bc = robot.com
    return f"""<mujoco model="wmrsim-robot">
  <option timestep="{dt!r}" integrator="{integrator}" gravity="0 0 0">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <body name="robot">
      <joint name="x" type="slide" axis="1 0 0" damping="{b_u!r}"/>
      <joint name="y" type="slide" axis="0 1 0" damping="{b_v!r}"/>
      <joint name="psi" type="hinge" axis="0 0 1" damping="{b_r!r}"/>
      <inertial pos="{x_bc!r} {y_bc!r} 0" mass="{robot.mass!r}"
                diaginertia="{robot.inertia!r} {robot.inertia!r} {robot.inertia!r}"/>
      <site name="B" pos="0 0 0"/>
      <geom type="box" size="{robot.footprint[0] / 2!r} {robot.footprint[1] / 2!r} 0.05"
            mass="0" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="Fx" site="B" gear="1 0 0 0 0 0"/>
    <motor name="Fy" site="B" gear="0 1 0 0 0 0"/>
    <motor name="Mz" site="B" gear="0 0 0 0 0 1"/>
  </actuator>
</mujoco>
"""
