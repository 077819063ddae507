"""Thesis contribution A: the kinematic action mapping (chapter 3). See `reference.py` for the method."""

from shields.kinematic.only import KinematicOnly
from shields.kinematic.shield import KinematicShield

__all__ = ["KinematicOnly", "KinematicShield"]
