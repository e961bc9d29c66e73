"""Simulation: inputs, integrators, the stepping layer, compiled kernels and the models.

Each model (:mod:`wmrsim.sim.models`) is one object with one way to run it;
:func:`wmrsim.simulate` and friends (:mod:`wmrsim.sim.simulate`) are the entry
points, and a run's result is a :class:`~wmrsim.sim.trajectory.Trajectory`.
"""
