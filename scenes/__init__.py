"""Newton scenes of the thesis (robots, static and moving obstacles, pair lists, distances) and environments."""

from scenes.catalog import scene_names as names
from scenes.collision import CATEGORIES
from scenes.scene import Distances, Scene, make

__all__ = ["CATEGORIES", "Distances", "Scene", "make", "names"]
