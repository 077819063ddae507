"""`ScriptedReach`: a joint-space reaching controller without any training.

Every target is placed by a random collision-free pose (an inverse-kinematics solution by construction), and
each arm is driven towards the pose of its target by a PD law on the joint accelerations, mapped into the action
range through the kinematic mapping's bounds (eq. 3.5).
"""

from __future__ import annotations

import numpy as np

from scenes.kinematics import JointType

KP, KD = 16.0, 8.0  # 1/s^2, 1/s: desired acceleration = KP (goal - q) - KD qd, critically damped


def arm_joints(scene) -> list[np.ndarray]:
    """The controlled joint columns on the chain from the base to each tip."""
    tree, out = scene.tree, []
    for _, link, _ in scene.tips:
        cols, node = [], link
        while node >= 0:
            col = tree.q_column[node]
            if tree.joint_type[node] != JointType.FIXED and 0 <= col < scene.num_joints:
                cols.append(int(col))
            node = tree.parent[node]
        out.append(np.array(sorted(cols)))
    return out


class ScriptedReach:
    """Reach for the environment's active targets (reads the goal poses the targets were placed by)."""

    def __init__(self, env):
        self.env = env
        self.arms = arm_joints(env.scene)

    def goal(self) -> np.ndarray:
        env = self.env
        goal = env.goal_q[:, 0].copy()
        if env.targets_mode == "simultaneous":
            for k in reversed(range(env.num_targets)):  # shared joints (a torso) follow the first arm
                goal[:, self.arms[k]] = env.goal_q[:, k][:, self.arms[k]]
        return goal

    def __call__(self, obs):
        env = self.env
        lo, hi = (x.numpy() for x in env.kinematic.bounds(env.q, env.qd, env.qdd))
        q, qd = env.q.numpy(), env.qd.numpy()
        desired = KP * (self.goal() - q) - KD * qd
        width = np.maximum(hi - lo, 1e-6)
        return np.clip(2.0 * (desired - lo) / width - 1.0, -1.0, 1.0).astype(np.float32)
