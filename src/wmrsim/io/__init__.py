"""Input and output: file formats, scenario files and exports to other tools.

:mod:`wmrsim.io.formats` writes and reads every file wmrsim makes (tables,
trajectories, run records), each reader beside its writer;
:mod:`wmrsim.io.scenario` validates scenario files and builds runs from them.
"""
