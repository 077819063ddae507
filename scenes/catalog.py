"""The scene definitions of `scenes.toml` as plain data (`SceneSpec`)."""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path

import numpy as np

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from scenes.kinematics import Placement

SCENES_FILE = Path(__file__).resolve().parent / "scenes.toml"
MOVING_KINDS = ("space", "ball", "human")
CHECKS = ("self", "static", "moving")  # the pair categories a scene checks (shields and judge alike)


@dataclasses.dataclass(frozen=True)
class Box:
    name: str
    center: tuple[float, float, float]
    half_extents: tuple[float, float, float]
    yaw: float = 0.0


@dataclasses.dataclass(frozen=True)
class Floor:
    """The half-space below z = height."""

    name: str
    height: float


@dataclasses.dataclass(frozen=True)
class RobotPlacement:
    robot: str  # a robots.ROBOT_NAMES entry
    agent: str  # the agent's name, e.g. "iiwa_0"
    placement: Placement


@dataclasses.dataclass(frozen=True)
class SceneSpec:
    name: str
    description: str
    robots: tuple[RobotPlacement, ...]
    static: tuple[Box | Floor, ...]
    static_links: tuple[str, ...] | None  # links checked against static obstacles (None: every link)
    moving: str | None  # None, "space", "ball" or "human"
    human: Placement | None
    thesis: dict
    # the categories whose pairs are checked: all by default; Table 5.3's simplified space scene checks only
    # "moving" (scenes.toml `checks`)
    checks: tuple[str, ...] = CHECKS
    # where reach targets may lie: ((x_min, x_max), (y_min, y_max), (z_min, z_max)) in the scene's frame, m (a
    # target is the tip of a random collision-free pose, drawn again until it lies inside); None: anywhere
    target_box: tuple[tuple[float, float], ...] | None = None
    # ball scenes: the band of heights about the throw sphere's centre that throws start from, (low, high) in m
    # (scenes.toml `throw_heights`); None: anywhere on the sphere above the table top
    throw_heights: tuple[float, float] | None = None


def _obstacle(name: str, table: dict) -> Box | Floor:
    kind = table.get("type")
    if kind == "box":
        return Box(name, tuple(table["center"]), tuple(table["half_extents"]), float(table.get("yaw", 0.0)))
    if kind == "floor":
        return Floor(name, float(table["height"]))
    raise ValueError(f"{SCENES_FILE}: obstacle {name!r} has unknown type {kind!r} (box or floor)")


@functools.lru_cache(maxsize=None)
def _read() -> dict:
    with SCENES_FILE.open("rb") as f:
        return tomllib.load(f)


def scene_names() -> tuple[str, ...]:
    return tuple(_read()["scene"])


def scene_spec(name: str) -> SceneSpec:
    data = _read()
    scenes = data["scene"]
    if name not in scenes:
        raise ValueError(f"unknown scene {name!r}; valid scenes: {', '.join(scenes)}")
    s = scenes[name]
    obstacles = data["obstacle"]
    for o in s.get("static", []):
        if o not in obstacles:
            raise ValueError(f"{SCENES_FILE}: scene {name!r} names an unknown obstacle {o!r}")
    moving = s.get("moving")
    if moving is not None and moving not in MOVING_KINDS:
        raise ValueError(f"{SCENES_FILE}: scene {name!r}: moving must be one of {MOVING_KINDS}, got {moving!r}")
    robots = tuple(RobotPlacement(r["robot"], r["agent"], Placement(tuple(r["position"]), float(r.get("yaw", 0.0))))
                   for r in s["robots"])
    human = s.get("human")
    checks = tuple(s.get("checks", CHECKS))
    if not checks or any(c not in CHECKS for c in checks) or len(set(checks)) != len(checks):
        raise ValueError(f"{SCENES_FILE}: scene {name!r}: checks must be distinct names of {CHECKS}, got {checks!r}")
    return SceneSpec(
        name=name, description=s["description"], robots=robots,
        static=tuple(_obstacle(o, obstacles[o]) for o in s.get("static", [])),
        static_links=tuple(s["static_links"]) if "static_links" in s else None, moving=moving,
        human=None if human is None else Placement(tuple(human["position"]), float(human.get("yaw", 0.0))),
        thesis=dict(s.get("thesis", {})), checks=checks,
        target_box=parse_target_box(name, s.get("target_box")),
        throw_heights=parse_throw_heights(name, s.get("throw_heights"), moving))


def parse_throw_heights(scene: str, value, moving: str | None) -> tuple[float, float] | None:
    """A ball scene's scenes.toml `throw_heights` as (low, high), checked (ValueError naming the scene)."""
    if value is None:
        return None
    if moving != "ball":
        raise ValueError(f"{SCENES_FILE}: scene {scene!r}: throw_heights is for ball scenes, its moving is {moving!r}")
    try:
        low, high = (float(x) for x in value)
    except (TypeError, ValueError):
        low = high = float("nan")
    if not (np.isfinite(low) and np.isfinite(high) and -2.5 < low < high < 2.5):
        raise ValueError(f"{SCENES_FILE}: scene {scene!r}: throw_heights must be [low, high] with -2.5 < low < high "
                         f"< 2.5 (m about the throw sphere's centre, radius 2.5 m), got {value!r}")
    return low, high


def in_box(points: np.ndarray, box) -> np.ndarray:
    """Which of `points` (..., 3) lie in `box` ((x_min, x_max), (y_min, y_max), (z_min, z_max)), bounds included;
    all of them where box is None (a scene without a target box). A point that is not a number lies in no box."""
    points = np.asarray(points, np.float64)
    if box is None:
        return np.ones(points.shape[:-1], bool)
    lo, hi = np.array(box, np.float64).T
    return ((points >= lo) & (points <= hi)).all(axis=-1)


def parse_target_box(scene: str, value) -> tuple[tuple[float, float], ...] | None:
    """A scene's scenes.toml `target_box` as three (min, max) pairs, checked (ValueError naming the scene)."""
    if value is None:
        return None
    try:
        box = tuple((float(lo), float(hi)) for lo, hi in value)
    except (TypeError, ValueError):
        box = ()
    if len(box) != 3 or not all(np.isfinite(lo) and np.isfinite(hi) and lo < hi for lo, hi in box):
        raise ValueError(f"{SCENES_FILE}: scene {scene!r}: target_box must be [[x_min, x_max], [y_min, y_max], "
                         f"[z_min, z_max]] with finite min < max, got {value!r}")
    return box


def box_rotation(box: Box) -> np.ndarray:
    c, s = np.cos(box.yaw), np.sin(box.yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
