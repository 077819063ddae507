"""One world of a finalised fixed-base Newton model as compact arrays, and its check against the scene's tree.

The dynamics read the finalised Newton model, not the URDFs: its inertias (after Newton's inertia validation),
armature and joint damping are what SolverMuJoCo simulates. `world_template` extracts world 0 and converts Newton's
joint-type codes (`newton.JointType`) into the project's (`scenes.kinematics.JointType`), so the inverse dynamics'
kernel and the FK kernels share one set of codes. The scene's `KinematicTree` is read from the same URDFs;
`check_same_chain` makes sure the two describe the same chain (same controlled DOFs in the same column order,
same joint types, same joint axes and anchors at random poses), and `Scene` runs it when it builds its inverse
dynamics or its tracker.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
from scipy.spatial.transform import Rotation

from scenes.kinematics import JointType, KinematicTree, link_transforms_reference

# Poses of the chain check: the zero pose and this many random poses (positions within the limits, clipped to
# +-pi), from this seed.
CHAIN_CHECK_POSES = 4
CHAIN_CHECK_SEED = 0
# World-frame joint axes (unit vectors) and joint anchors (m) of the two chains agree within these. Both chains
# are float32 data (Newton's) or float64 data (the tree's) composed in float64 here: over 20 random poses the
# scenes' robots agree within 3e-7 (ARMAR-6; the iiwa within 3e-8).
AXIS_TOLERANCE = 1e-5
ANCHOR_TOLERANCE = 1e-5


def newton_joint_types() -> dict[int, JointType]:
    """Newton's codes of the supported joint types (`newton.JointType`) -> the project's `JointType`."""
    import newton

    return {int(newton.JointType.PRISMATIC): JointType.PRISMATIC, int(newton.JointType.REVOLUTE): JointType.REVOLUTE,
            int(newton.JointType.FIXED): JointType.FIXED}


def _newton_type_name(code: int) -> str:
    import newton

    try:
        return f"{newton.JointType(code).name} ({code})"
    except ValueError:
        return str(code)


# One world of the model, as compact arrays (joints in topological order, bodies numbered within the world).
@dataclasses.dataclass(frozen=True)
class WorldTemplate:
    """The joints and bodies of one world of a fixed-base Newton model, numbered within the world."""

    joint_type: np.ndarray  # (NJ,) int32, scenes.kinematics.JointType (converted from Newton's codes)
    joint_parent: np.ndarray  # (NJ,) int32, body index within the world, -1 for the world frame
    joint_child: np.ndarray  # (NJ,) int32
    joint_X_p: np.ndarray  # (NJ, 7) joint frame in the parent body frame
    joint_X_c: np.ndarray  # (NJ, 7) joint frame in the child body frame
    joint_axis: np.ndarray  # (NJ, 3) in the joint frame (zeros for fixed joints)
    joint_dof: np.ndarray  # (NJ,) int32, DOF within the world, -1 for fixed joints
    joint_armature: np.ndarray  # (NJ,)
    joint_damping: np.ndarray  # (NJ,) viscous joint friction, N m s/rad (Model.joint_damping, URDF <dynamics>)
    body_mass: np.ndarray  # (NB,)
    body_com: np.ndarray  # (NB, 3) in the body frame
    body_inertia: np.ndarray  # (NB, 3, 3) about the centre of mass, body frame
    gravity: np.ndarray  # (3,)
    dof_names: tuple[str, ...]  # Newton joint labels of the DOFs, in DOF order
    dof_offset: int  # first DOF of world 0 in the model's DOF arrays
    num_worlds: int
    effort_limit: np.ndarray  # (J,)
    position_lower: np.ndarray  # (J,)
    position_upper: np.ndarray  # (J,)

    @property
    def num_dofs(self) -> int:
        return len(self.dof_names)

    @property
    def num_bodies(self) -> int:
        return len(self.body_mass)


def world_template(model) -> WorldTemplate:
    """Extract world 0 (or the only, global, world) of `model`; raise ValueError if it is not supported."""
    jw = model.joint_world.numpy()
    if model.world_count > 1:
        if np.any((jw == -1) & (np.diff(model.joint_qd_start.numpy()) > 0)):
            raise ValueError("model: joints with DOFs outside the worlds (world -1) are not supported")
        joints = np.flatnonzero(jw == 0)
    else:
        joints = np.arange(model.joint_count)
    if joints.size == 0:
        raise ValueError("model: world 0 has no joints")
    codes = newton_joint_types()
    newton_type = model.joint_type.numpy()[joints]
    labels = list(model.joint_label)
    for j, t in zip(joints, newton_type):
        if int(t) not in codes:
            raise ValueError(f"joint {labels[j]!r}: type {_newton_type_name(int(t))} is not supported (only "
                             "revolute, prismatic and fixed joints; the robot must be fixed-base)")
    jtype = np.array([int(codes[int(t)]) for t in newton_type], dtype=np.int32)
    if model.joint_coord_count != model.joint_dof_count:
        raise ValueError("model: joint coordinates and DOFs differ (only 1-DOF joints are supported)")
    qd_start = model.joint_qd_start.numpy()
    parent_g = model.joint_parent.numpy()[joints]
    child_g = model.joint_child.numpy()[joints]
    body_offset = int(child_g.min())
    num_bodies = int(child_g.max()) - body_offset + 1
    if sorted(child_g.tolist()) != list(range(body_offset, body_offset + num_bodies)):
        raise ValueError("model: the bodies of world 0 are not numbered contiguously, one joint each")
    parent = np.where(parent_g < 0, -1, parent_g - body_offset).astype(np.int32)
    if np.any((parent_g >= 0) & ((parent < 0) | (parent >= num_bodies))):
        raise ValueError("model: a joint of world 0 has a parent body in another world")
    child = (child_g - body_offset).astype(np.int32)

    # Topological order: a joint after the joint of its parent body (stable for the usual URDF order).
    joint_of_body = {int(c): i for i, c in enumerate(child)}
    depth = np.zeros(len(joints), dtype=np.int64)
    for i in range(len(joints)):
        d, b = 0, int(parent[i])
        while b >= 0:
            d += 1
            if d > len(joints):
                raise ValueError("model: the joints of world 0 do not form a tree")
            b = int(parent[joint_of_body[b]])
        depth[i] = d
    order = np.argsort(depth, kind="stable")

    dofs = qd_start[joints]
    has_dof = np.diff(qd_start)[joints] > 0
    dof_offset = int(dofs[has_dof].min()) if has_dof.any() else 0
    local_dof = np.where(has_dof, dofs - dof_offset, -1).astype(np.int32)
    num_dofs = int(has_dof.sum())
    if sorted(local_dof[has_dof].tolist()) != list(range(num_dofs)):
        raise ValueError("model: the DOFs of world 0 are not contiguous")
    if model.joint_dof_count != num_dofs * model.world_count:
        raise ValueError(f"model: {model.joint_dof_count} DOFs is not {model.world_count} worlds x {num_dofs}")
    dof_joint = np.empty(num_dofs, dtype=np.int64)
    dof_joint[local_dof[has_dof]] = joints[has_dof]
    dof_index = dof_offset + np.arange(num_dofs)

    axis = model.joint_axis.numpy()
    axis_local = np.zeros((len(joints), 3))
    axis_local[has_dof] = axis[dofs[has_dof]]
    armature_local = np.zeros(len(joints))
    armature_local[has_dof] = model.joint_armature.numpy()[dofs[has_dof]]
    damping_local = np.zeros(len(joints))
    damping_local[has_dof] = model.joint_damping.numpy()[dofs[has_dof]]
    bodies = np.arange(body_offset, body_offset + num_bodies)
    return WorldTemplate(
        joint_type=jtype[order],
        joint_parent=parent[order],
        joint_child=child[order],
        joint_X_p=model.joint_X_p.numpy()[joints][order],
        joint_X_c=model.joint_X_c.numpy()[joints][order],
        joint_axis=axis_local[order],
        joint_dof=local_dof[order],
        joint_armature=armature_local[order],
        joint_damping=damping_local[order],
        body_mass=model.body_mass.numpy()[bodies],
        body_com=model.body_com.numpy()[bodies],
        body_inertia=model.body_inertia.numpy()[bodies],
        gravity=np.asarray(model.gravity.numpy()).reshape(-1, 3)[0].astype(np.float64),
        dof_names=tuple(labels[j] for j in dof_joint),
        dof_offset=dof_offset,
        num_worlds=model.world_count,
        effort_limit=model.joint_effort_limit.numpy()[dof_index].astype(np.float64),
        position_lower=model.joint_limit_lower.numpy()[dof_index].astype(np.float64),
        position_upper=model.joint_limit_upper.numpy()[dof_index].astype(np.float64),
    )


# ------------------------------------------------------------------------------------------------------------
# One chain: the template against the scene's kinematic tree.
def _matrix(x: np.ndarray) -> np.ndarray:
    """Newton transform rows (..., 7) = (px, py, pz, qx, qy, qz, qw) -> (..., 4, 4)."""
    x = np.asarray(x, dtype=np.float64)
    out = np.zeros((*x.shape[:-1], 4, 4))
    out[..., :3, :3] = Rotation.from_quat(x[..., 3:].reshape(-1, 4)).as_matrix().reshape(*x.shape[:-1], 3, 3)
    out[..., :3, 3] = x[..., :3]
    out[..., 3, 3] = 1.0
    return out


def joint_frames(template: WorldTemplate, q: np.ndarray) -> np.ndarray:
    """(N, NJ, 4, 4) world frames of the template's joints (on the parent side: parent body x joint_X_p) for
    positions q (N, J), in float64, composed as the inverse dynamics' outward pass composes them: child body =
    parent body x joint_X_p x motion(q) x joint_X_c^-1."""
    t = template
    q = np.atleast_2d(np.asarray(q, dtype=np.float64))
    n = q.shape[0]
    x_p, x_c_inv = _matrix(t.joint_X_p), np.linalg.inv(_matrix(t.joint_X_c))
    body = np.empty((n, t.num_bodies, 4, 4))
    frames = np.empty((n, len(t.joint_type), 4, 4))
    for i in range(len(t.joint_type)):
        parent = int(t.joint_parent[i])
        x_wj = x_p[i] if parent < 0 else body[:, parent] @ x_p[i]
        motion = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
        if t.joint_type[i] == JointType.REVOLUTE:
            motion[:, :3, :3] = Rotation.from_rotvec(q[:, t.joint_dof[i], None] * t.joint_axis[i]).as_matrix()
        elif t.joint_type[i] == JointType.PRISMATIC:
            motion[:, :3, 3] = q[:, t.joint_dof[i], None] * t.joint_axis[i]
        frames[:, i] = x_wj
        body[:, int(t.joint_child[i])] = x_wj @ motion @ x_c_inv[i]
    return frames


def check_same_chain(template: WorldTemplate, tree: KinematicTree, joint_names: Sequence[str], *,
                     poses: int = CHAIN_CHECK_POSES, seed: int = CHAIN_CHECK_SEED) -> None:
    """Raise ValueError, naming the first mismatching joint, unless the Newton world template and the kinematic
    tree describe the same chain for the controlled joints `joint_names` (the scene's columns 0 .. J-1, agent by
    agent; any further columns of the tree, such as the human's, are not in the Newton model).

    Column c must be DOF c of the template and the joint of exactly one tree link, with the same joint name (the
    part after the first "/": Newton labels "<robot>/<joint>", the scene "<agent>/<joint>"), the same
    `JointType`, and, at the zero pose and `poses` random poses, the same world-frame axis and anchor (the joint
    frame's origin, on the axis), from `joint_frames` and the tree's `link_transforms_reference`."""
    t, names = template, list(joint_names)
    num = len(names)
    if t.num_dofs != num:
        raise ValueError(f"dynamics/tree mismatch: the Newton model has {t.num_dofs} DOFs, the scene {num} "
                         f"controlled joints")
    if tree.num_q < num:
        raise ValueError(f"dynamics/tree mismatch: the kinematic tree has {tree.num_q} columns, the scene {num} "
                         f"controlled joints")
    joint_of_dof = np.full(num, -1)
    joint_of_dof[t.joint_dof[t.joint_dof >= 0]] = np.flatnonzero(t.joint_dof >= 0)
    link_of_column = []
    for c, name in enumerate(names):
        links = np.flatnonzero(tree.q_column == c)
        if len(links) != 1:
            raise ValueError(f"dynamics/tree mismatch at joint {name!r} (column {c}): {len(links)} links of the "
                             f"kinematic tree move with it, not one")
        link, joint = int(links[0]), int(joint_of_dof[c])
        label = t.dof_names[c]
        if label.split("/", 1)[-1] != name.split("/", 1)[-1]:
            raise ValueError(f"dynamics/tree mismatch at joint {name!r} (column {c}): the Newton model's DOF {c} "
                             f"is {label!r}")
        if JointType(int(t.joint_type[joint])) != JointType(int(tree.joint_type[link])):
            raise ValueError(f"dynamics/tree mismatch at joint {name!r} (column {c}): "
                             f"{JointType(int(t.joint_type[joint])).name} in the Newton model, "
                             f"{JointType(int(tree.joint_type[link])).name} in the kinematic tree "
                             f"(link {tree.link_names[link]!r})")
        link_of_column.append(link)

    lo, hi = np.clip(t.position_lower, -np.pi, np.pi), np.clip(t.position_upper, -np.pi, np.pi)
    rng = np.random.default_rng(seed)
    q = np.vstack([np.clip(np.zeros(num), lo, hi), rng.uniform(lo, hi, (poses, num))])
    frames = joint_frames(t, q)
    q_tree = np.zeros((len(q), tree.num_q))
    q_tree[:, :num] = q
    links = link_transforms_reference(tree, q_tree)
    for c, name in enumerate(names):
        link, joint = link_of_column[c], int(joint_of_dof[c])
        parent = links[:, int(tree.parent[link])] if tree.parent[link] >= 0 else np.eye(4)
        tree_frame = parent @ tree.origin[link]
        axis_newton = frames[:, joint, :3, :3] @ t.joint_axis[joint]
        axis_tree = tree_frame[:, :3, :3] @ tree.axis[link]
        axis_error = np.abs(axis_newton - axis_tree).max()
        if not axis_error <= AXIS_TOLERANCE:
            raise ValueError(f"dynamics/tree mismatch at joint {name!r} (column {c}): world-frame axes differ by "
                             f"{axis_error:.3g} (Newton {axis_newton[0].round(6)}, tree {axis_tree[0].round(6)} at "
                             f"the zero pose)")
        anchor_error = np.abs(frames[:, joint, :3, 3] - tree_frame[:, :3, 3]).max()
        if not anchor_error <= ANCHOR_TOLERANCE:
            raise ValueError(f"dynamics/tree mismatch at joint {name!r} (column {c}): joint anchors differ by "
                             f"{anchor_error:.3g} m")
