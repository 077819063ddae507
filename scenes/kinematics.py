"""Forward kinematics of a scene's articulations for many poses at once, straight into capsule endpoints.

The shields evaluate distances for W worlds x S sample poses (a braking rollout samples ~30 poses per world),
far more poses than the Newton model has worlds, so the scene keeps its own compact kinematic tree, read from
the same URDFs Newton imports, and one Warp kernel walks it per pose. `tests/test_scenes.py` checks it against
Newton's `eval_fk`.

Conventions: links are numbered in topological order (a parent before its children) across all articulations
of the scene; a link's transform is parent * origin * motion(q), with origin the URDF joint origin (for a root
link: the articulation's base placement) and motion a rotation about (revolute, continuous) or a translation
along (prismatic) the joint axis. Joint positions come as one row per pose with a column per movable joint.

`JointType` holds the project's one set of joint-type codes: the tree's, the FK kernels' (`link_transform`) and the
inverse dynamics' (`scenes/dynamics/`, which converts Newton's codes when it reads the Newton model).
"""

from __future__ import annotations

import dataclasses
import enum

import numpy as np
import warp as wp
from scipy.spatial.transform import Rotation

from robots import urdf
from robots.model import RobotSpec

# No gradients are needed: skipping the adjoint code halves what Warp compiles (minutes for CUDA).
wp.set_module_options({"enable_backward": False})


class JointType(enum.IntEnum):
    """Joint types of a kinematic tree (URDF "continuous" joints are REVOLUTE joints without position limits)."""

    FIXED = 0
    REVOLUTE = 1
    PRISMATIC = 2


# The same codes for Warp kernels (a kernel compares an int32 array entry with these).
JOINT_FIXED = wp.constant(int(JointType.FIXED))
JOINT_REVOLUTE = wp.constant(int(JointType.REVOLUTE))
JOINT_PRISMATIC = wp.constant(int(JointType.PRISMATIC))

_URDF_JOINT_TYPES = {"fixed": JointType.FIXED, "revolute": JointType.REVOLUTE, "continuous": JointType.REVOLUTE,
                     "prismatic": JointType.PRISMATIC}


@dataclasses.dataclass(frozen=True)
class Placement:
    """Where an articulation stands: position (m) and yaw about z (rad) of its base frame in the world."""

    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw: float = 0.0

    def matrix(self) -> np.ndarray:
        tf = np.eye(4)
        tf[:3, :3] = Rotation.from_euler("z", self.yaw).as_matrix()
        tf[:3, 3] = self.position
        return tf


@dataclasses.dataclass
class KinematicTree:
    """All links of a scene's articulations (NumPy, float64), in topological order."""

    link_names: list[str]  # "<articulation>/<link>"
    parent: np.ndarray  # (L,) int, -1 for a root
    origin: np.ndarray  # (L, 4, 4) in the parent's frame (world for a root)
    joint_type: np.ndarray  # (L,) int, JointType codes
    axis: np.ndarray  # (L, 3) unit axis in the joint frame
    q_column: np.ndarray  # (L,) int, column of the joint position, -1 for fixed
    num_q: int

    def index(self, name: str) -> int:
        try:
            return self.link_names.index(name)
        except ValueError:
            raise ValueError(f"no link {name!r} in the scene; links: {', '.join(self.link_names)}") from None


def build_tree(articulations: list[tuple[str, RobotSpec, Placement]], q_offsets: list[int]) -> KinematicTree:
    """The tree of several robots; robot k's controlled joints occupy columns q_offsets[k] + (0 .. J_k - 1)
    in the order of its `joint_names`."""
    names, parent, origin, jtype, axis, qcol = [], [], [], [], [], []
    for (label, spec, placement), q0 in zip(articulations, q_offsets):
        joints = urdf.read_joints(spec.description_path)
        by_child = {j.child: j for j in joints}
        children: dict[str, list] = {}
        for j in joints:
            children.setdefault(j.parent, []).append(j)
        column = {n: q0 + i for i, n in enumerate(spec.joint_names)}
        first = len(names)
        local_index = {}

        def add(link: str, joint, parent_index: int):
            local_index[link] = len(names)
            names.append(f"{label}/{link}")
            parent.append(parent_index)
            if joint is None:
                origin.append(placement.matrix())
                jtype.append(int(JointType.FIXED))
                axis.append(np.array([0.0, 0.0, 1.0]))
                qcol.append(-1)
            else:
                code = _URDF_JOINT_TYPES.get(joint.type)
                if code is None:
                    raise ValueError(f"{spec.name}: joint {joint.name!r} of type {joint.type!r} is not supported")
                ax = np.asarray(joint.axis, float)
                origin.append(joint.origin)
                jtype.append(int(code))
                axis.append(ax / np.linalg.norm(ax))
                if code == JointType.FIXED:
                    qcol.append(-1)
                elif joint.name in column:
                    qcol.append(column[joint.name])
                else:
                    raise ValueError(f"{spec.name}: movable joint {joint.name!r} is not a controlled joint")
            for j in children.get(link, []):
                add(j.child, j, local_index[link])

        if spec.base_link in by_child:
            raise ValueError(f"{spec.name}: base link {spec.base_link!r} has a parent joint")
        add(spec.base_link, None, -1)
        if len(names) - first != len(urdf.read_links(spec.description_path)):
            raise ValueError(f"{spec.name}: not every link hangs below {spec.base_link!r}")
    num_q = max((q0 + s.num_joints for (_, s, _), q0 in zip(articulations, q_offsets)), default=0)
    return KinematicTree(names, np.asarray(parent), np.asarray(origin), np.asarray(jtype), np.asarray(axis),
                         np.asarray(qcol), num_q)


def link_transforms_reference(tree: KinematicTree, q: np.ndarray) -> np.ndarray:
    """(N, L, 4, 4) link transforms for joint positions q of shape (N, num_q), float64."""
    q = np.atleast_2d(np.asarray(q, float))
    n = q.shape[0]
    out = np.empty((n, len(tree.link_names), 4, 4))
    for i in range(len(tree.link_names)):
        motion = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
        if tree.joint_type[i] == JointType.REVOLUTE:
            motion[:, :3, :3] = Rotation.from_rotvec(q[:, tree.q_column[i], None] * tree.axis[i]).as_matrix()
        elif tree.joint_type[i] == JointType.PRISMATIC:
            motion[:, :3, 3] = q[:, tree.q_column[i], None] * tree.axis[i]
        local = tree.origin[i] @ motion
        out[:, i] = local if tree.parent[i] < 0 else out[:, tree.parent[i]] @ local
    return out


def _to_transform(m: np.ndarray) -> np.ndarray:
    """4x4 -> Warp transform row (px, py, pz, qx, qy, qz, qw)."""
    return np.concatenate([m[:3, 3], Rotation.from_matrix(m[:3, :3]).as_quat()])


@wp.struct
class TreeArrays:
    parent: wp.array(dtype=wp.int32)
    origin: wp.array(dtype=wp.transform)
    joint_type: wp.array(dtype=wp.int32)
    axis: wp.array(dtype=wp.vec3)
    q_column: wp.array(dtype=wp.int32)
    num_links: wp.int32


def tree_arrays(tree: KinematicTree, device) -> TreeArrays:
    arrays = TreeArrays()
    arrays.parent = wp.array(tree.parent.astype(np.int32), dtype=wp.int32, device=device)
    arrays.origin = wp.array(np.stack([_to_transform(m) for m in tree.origin]).astype(np.float32),
                             dtype=wp.transform, device=device)
    arrays.joint_type = wp.array(tree.joint_type.astype(np.int32), dtype=wp.int32, device=device)
    arrays.axis = wp.array(tree.axis.astype(np.float32), dtype=wp.vec3, device=device)
    arrays.q_column = wp.array(tree.q_column.astype(np.int32), dtype=wp.int32, device=device)
    arrays.num_links = len(tree.link_names)
    return arrays


@wp.func
def link_transform(tree: TreeArrays, link: int, q: wp.array2d(dtype=wp.float32), pose: int,
                   parent_tf: wp.transform):
    """parent * origin * motion(q) for one link of one pose."""
    local = tree.origin[link]
    kind = tree.joint_type[link]
    if kind == JOINT_REVOLUTE:
        angle = q[pose, tree.q_column[link]]
        local = wp.transform_multiply(local, wp.transform(wp.vec3(0.0), wp.quat_from_axis_angle(tree.axis[link],
                                                                                                 angle)))
    elif kind == JOINT_PRISMATIC:
        local = wp.transform_multiply(local, wp.transform(tree.axis[link] * q[pose, tree.q_column[link]],
                                                          wp.quat_identity()))
    return wp.transform_multiply(parent_tf, local)
