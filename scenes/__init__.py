"""Newton scenes of the thesis (robots, static and moving obstacles, pair lists, distances) and environments."""

from scenes.catalog import scene_names as names
from scenes.collision import CATEGORIES
from scenes.scene import Distances, Scene, make


def make_env(*args, **kwargs):
    """See scenes.env.make_env (imported on use: environments need the shields)."""
    from scenes.env import make_env as _make_env

    return _make_env(*args, **kwargs)


__all__ = ["CATEGORIES", "Distances", "Scene", "make", "make_env", "names"]
