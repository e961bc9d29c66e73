"""URDF import (``wmrsim.urdf.load``): the public home of :mod:`wmrsim.io.urdf`."""

from wmrsim.io.urdf import FoundWheel, UrdfImport, load, read_urdf, scenario_yaml

__all__ = ["FoundWheel", "UrdfImport", "load", "read_urdf", "scenario_yaml"]
