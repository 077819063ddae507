"""What shieldbench knows about one robot: `RobotSpec` and its collision `Capsule`s.

Pure data. `robots.load(name)` builds a `RobotSpec` from the files in `robots/<name>/`; scenes turn it into
Newton bodies and pair lists.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from robots.spec import JointLimits

Vec3 = tuple[float, float, float]


# Capsules of links of one robot fewer than this many movable joints apart along the chain are built to touch (a
# wrist's capsules overlap at some joint angles although the real links cannot collide): such pairs are never
# checked (scenes/collision.py), so a capsule fit must keep them apart by itself (robots/armar6/fit_capsules.py).
MIN_JOINTS_APART = 3


@dataclasses.dataclass(frozen=True)
class Capsule:
    """A capsule fixed to `link`: all points within `radius` of the segment p0-p1 (link frame, metres)."""

    link: str
    p0: Vec3
    p1: Vec3
    radius: float

    def __post_init__(self):
        object.__setattr__(self, "p0", tuple(float(x) for x in self.p0))
        object.__setattr__(self, "p1", tuple(float(x) for x in self.p1))
        if len(self.p0) != 3 or len(self.p1) != 3:
            raise ValueError(f"capsule on {self.link!r}: p0 and p1 must have 3 coordinates")
        if not self.radius > 0.0:
            raise ValueError(f"capsule on {self.link!r}: radius must be positive, got {self.radius}")

    @property
    def length(self) -> float:
        """Length of the segment (without the two caps)."""
        return float(np.linalg.norm(np.subtract(self.p1, self.p0)))

    @property
    def volume(self) -> float:
        return float(np.pi * self.radius**2 * (self.length + 4.0 / 3.0 * self.radius))

    def segment_distance(self, points) -> np.ndarray:
        """Distance of each point (N, 3), given in the link frame, to the segment p0-p1."""
        pts = np.atleast_2d(np.asarray(points, dtype=np.float64))
        p0, p1 = np.asarray(self.p0), np.asarray(self.p1)
        d = p1 - p0
        dd = float(d @ d)
        t = np.zeros(len(pts)) if dd == 0.0 else np.clip((pts - p0) @ d / dd, 0.0, 1.0)
        return np.linalg.norm(pts - (p0 + t[:, None] * d), axis=1)

    def signed_distance(self, points) -> np.ndarray:
        """Signed distance of each point to the capsule surface (negative inside)."""
        return self.segment_distance(points) - self.radius


@dataclasses.dataclass(frozen=True, eq=False)
class RobotSpec:
    """One robot: its URDF, its controlled joints and limits, its tip points and its collision capsules.

    - `description_path`: the URDF file to give to `newton.ModelBuilder.add_urdf` (fixed base, default options).
    - `base_link`: the URDF's root link; its frame is the robot's base frame, which a scene places. For every
      robot here it lies on the surface the robot stands on (table or floor), z up.
    - `joint_names`: the controlled joints, in the order of `limits` and of Newton's DOFs after `add_urdf`.
    - `tip_links`, `tip_offsets`: one tip point per arm (the point that reaches for targets), in its link frame.
    - `capsules`: the collision geometry, one or two capsules per link that can collide.
    - `licence`: the licence of the description files.
    """

    name: str
    description_path: Path
    base_link: str
    joint_names: tuple[str, ...]
    limits: JointLimits
    tip_links: tuple[str, ...]
    tip_offsets: tuple[Vec3, ...]
    capsules: tuple[Capsule, ...]
    licence: str

    def __post_init__(self):
        if tuple(self.limits.names) != tuple(self.joint_names):
            raise ValueError(f"{self.name}: joint_names {list(self.joint_names)} differ from the limits' "
                             f"{list(self.limits.names)}")
        if len(self.tip_links) != len(self.tip_offsets):
            raise ValueError(f"{self.name}: {len(self.tip_links)} tip links but {len(self.tip_offsets)} offsets")

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    @property
    def collision_links(self) -> tuple[str, ...]:
        """Links that carry capsules, in the order of `capsules`."""
        return tuple(dict.fromkeys(c.link for c in self.capsules))

    def capsules_of(self, link: str) -> tuple[Capsule, ...]:
        return tuple(c for c in self.capsules if c.link == link)

    def __repr__(self) -> str:
        return (f"RobotSpec({self.name!r}: {self.num_joints} joints, {len(self.tip_links)} tips, "
                f"{len(self.capsules)} capsules on {len(self.collision_links)} links)")
