"""Numbers that tell whether a run is right: final state, steady state, energy balance."""

from __future__ import annotations

from typing import Any

import numpy as np

from wmrsim.dynamics import steady_state
from wmrsim.inputs import ConstantWrench, Wrench
from wmrsim.trajectory import Trajectory


def run_summary(trajectory: Trajectory, wrench: Wrench | None = None) -> dict[str, Any]:
    """A JSON-ready summary of a run.

    Keys: ``final`` (t, eta, zeta), ``steady_state`` (the balance
    ``tau = n(zeta) + B zeta`` for a constant wrench with friction on every
    component, else None, with the path radius ``|(u, v)| / |r|`` when r != 0)
    and ``energy`` (kinetic energy at both ends, work of the input and of
    friction, and the residual ``T_end - T_0 - W_in - W_friction``, all in J).
    """
    final = {
        "t": float(trajectory.t[-1]),
        "eta": trajectory.eta[-1].tolist(),
        "zeta": trajectory.zeta[-1].tolist(),
    }
    balance = None
    if isinstance(wrench, ConstantWrench):
        zeta_ss = steady_state(trajectory.robot, wrench.value, guess=trajectory.zeta[-1])
        if zeta_ss is not None:
            speed = float(np.hypot(zeta_ss[0], zeta_ss[1]))
            balance = {
                "zeta": zeta_ss.tolist(),
                "distance": float(np.max(np.abs(trajectory.zeta[-1] - zeta_ss))),
                "radius": speed / abs(zeta_ss[2]) if abs(zeta_ss[2]) > 1e-12 else None,
            }
    energy = trajectory.kinetic_energy
    work_in = trajectory.cumulative_work(trajectory.input_power)[-1]
    work_friction = trajectory.cumulative_work(trajectory.friction_power)[-1]
    return {
        "final": final,
        "steady_state": balance,
        "energy": {
            "kinetic_start": float(energy[0]),
            "kinetic_end": float(energy[-1]),
            "work_in": float(work_in),
            "work_friction": float(work_friction),
            "residual": float(energy[-1] - energy[0] - work_in - work_friction),
        },
    }
