"""Pictures of runs: static figures, animations and the interactive HTML report.

Everything here takes a :class:`~wmrsim.sim.trajectory.Trajectory` (or a run
folder), never a model.
"""
