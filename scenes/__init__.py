"""The simulated world of the thesis' scenes: catalog, kinematic tree and FK, capsules and exact distances, pair
lists, moving obstacles (bodies and their motion state), the Newton model and dynamics, rendering. No
environment, shield or policy lives here (those are `shields/`, `baselines/` and `benchmark/`)."""

from scenes.catalog import scene_names as names
from scenes.collision import CATEGORIES
from scenes.scene import FIDELITIES, Distances, Scene, make

__all__ = ["CATEGORIES", "FIDELITIES", "Distances", "Scene", "make", "names"]
