"""The physics: the robot body, its equations of motion, kinematics and wheel layouts.

Pure functions and validated value objects in SI units; nothing here knows of
time stepping, files, plots or the command line.
"""
