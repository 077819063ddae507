"""The few things shieldbench reads from a URDF itself: joints with their limits, and collision geometry.

Newton imports the URDF for simulation; this module only reads what `RobotSpec` and its checks need, with the
same conventions as Newton's importer: `rpy` is roll-pitch-yaw about fixed x, y, z (R = Rz Ry Rx), and a
`<capsule radius height>` (a Newton extension of URDF) lies along the z axis of its `<origin>`, `height` being
the length of the segment between the two cap centres.
"""

from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from robots.model import Capsule

MOVABLE_TYPES = ("revolute", "continuous", "prismatic")


@dataclasses.dataclass(frozen=True)
class UrdfJoint:
    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray  # 4x4, child joint frame in the parent link frame
    axis: tuple[float, float, float]
    lower: float | None
    upper: float | None
    effort: float | None
    velocity: float | None


@dataclasses.dataclass(frozen=True)
class UrdfMesh:
    """A collision mesh of a link: file, per-axis scale and its pose in the link frame."""

    link: str
    filename: str
    scale: tuple[float, float, float]
    origin: np.ndarray  # 4x4


def _floats(text: str | None, default: str, what: str) -> list[float]:
    try:
        values = [float(x) for x in (text or default).split()]
    except ValueError as err:
        raise ValueError(f"{what}: cannot read {text!r} as numbers separated by spaces") from err
    if len(values) != 3:
        raise ValueError(f"{what}: expected 3 numbers, got {text!r}")
    return values


def origin_matrix(element: ET.Element | None, what: str = "origin") -> np.ndarray:
    """The 4x4 transform of an element's `<origin xyz rpy>` (identity if absent)."""
    tf = np.eye(4)
    origin = None if element is None else element.find("origin")
    if origin is None:
        return tf
    tf[:3, :3] = Rotation.from_euler("xyz", _floats(origin.get("rpy"), "0 0 0", f"{what} rpy")).as_matrix()
    tf[:3, 3] = _floats(origin.get("xyz"), "0 0 0", f"{what} xyz")
    return tf


def _root(path: str | Path) -> ET.Element:
    return ET.parse(path).getroot()


def read_links(path: str | Path) -> tuple[str, ...]:
    return tuple(link.get("name") for link in _root(path).findall("link"))


def read_joints(path: str | Path) -> tuple[UrdfJoint, ...]:
    """All joints in file order."""
    joints = []
    for joint in _root(path).findall("joint"):
        name = joint.get("name")
        limit = joint.find("limit")
        axis = joint.find("axis")

        def attr(key, limit=limit):
            value = None if limit is None else limit.get(key)
            return None if value is None else float(value)

        joints.append(UrdfJoint(
            name=name, type=joint.get("type"), parent=joint.find("parent").get("link"),
            child=joint.find("child").get("link"), origin=origin_matrix(joint, f"joint {name!r}"),
            axis=tuple(_floats(None if axis is None else axis.get("xyz"), "1 0 0", f"joint {name!r} axis")),
            lower=attr("lower"), upper=attr("upper"), effort=attr("effort"), velocity=attr("velocity")))
    return tuple(joints)


def read_collision_capsules(path: str | Path) -> tuple[Capsule, ...]:
    """The `<collision>` capsules and spheres (a sphere is a capsule of zero length), in file order."""
    capsules = []
    for link in _root(path).findall("link"):
        name = link.get("name")
        for collision in link.findall("collision"):
            tf = origin_matrix(collision, f"collision of {name!r}")
            for shape in collision.findall("geometry/*"):
                if shape.tag == "capsule":
                    half = 0.5 * float(shape.get("height"))
                elif shape.tag == "sphere":
                    half = 0.0
                else:
                    continue
                centre, axis = tf[:3, 3], tf[:3, 2]
                capsules.append(Capsule(link=name, p0=tuple(centre - half * axis), p1=tuple(centre + half * axis),
                                        radius=float(shape.get("radius"))))
    return tuple(capsules)


def read_collision_meshes(path: str | Path) -> tuple[UrdfMesh, ...]:
    """The `<collision>` meshes; relative file names are resolved against the URDF's folder."""
    folder = Path(path).resolve().parent
    meshes = []
    for link in _root(path).findall("link"):
        name = link.get("name")
        for collision in link.findall("collision"):
            mesh = collision.find("geometry/mesh")
            if mesh is None:
                continue
            filename = mesh.get("filename")
            if "://" not in filename and not Path(filename).is_absolute():
                filename = str(folder / filename)
            meshes.append(UrdfMesh(link=name, filename=filename,
                                   scale=tuple(_floats(mesh.get("scale"), "1 1 1", f"mesh scale of {name!r}")),
                                   origin=origin_matrix(collision, f"collision of {name!r}")))
    return tuple(meshes)


def movable_joints(path: str | Path) -> tuple[UrdfJoint, ...]:
    return tuple(j for j in read_joints(path) if j.type in MOVABLE_TYPES)


def joint_position_range(joint: UrdfJoint) -> tuple[float, float]:
    """(lower, upper) of a joint; (-inf, inf) for a continuous one."""
    if joint.type == "continuous":
        return -math.inf, math.inf
    return joint.lower, joint.upper
