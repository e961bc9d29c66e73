"""One library function per command of the ``wmrsim`` command line.

- :func:`wmrsim.commands.run.run_scenario`: simulate a scenario, write its run folder;
- :func:`wmrsim.commands.inverse.inverse_scenario`: the wrench (and wheel torques) a
  reference needs;
- :func:`wmrsim.commands.compare.compare_runs`: overlay runs, their largest differences.

Each returns what the command line prints; the command line only parses
arguments, calls one of these, prints and sets the exit code. Errors:
:class:`~wmrsim.errors.ConfigError` for bad input, :class:`~wmrsim.errors.OutputError`
when the outputs cannot be written.
"""
