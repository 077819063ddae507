"""Policies: callables from an observation (W, obs_size) to actions (W, J) in [-1, 1].

- `RandomPolicy`: uniform actions (the random agent of the thesis' evaluations).
- `ScriptedReach`: a joint-space reaching controller without any training: every target is placed by a random
  collision-free pose (an inverse-kinematics solution by construction), and each arm is driven towards the pose
  of its target by a PD law on the joint accelerations, mapped into the action range through the kinematic
  shield's bounds.
Trained policies (rsl-rl checkpoints) are torch modules with the same call signature.
"""

from __future__ import annotations

import numpy as np

from scenes.kinematics import FIXED

KP, KD = 16.0, 8.0  # 1/s^2, 1/s: desired acceleration = KP (goal - q) - KD qd, critically damped


class RandomPolicy:
    def __init__(self, num_actions: int, seed: int = 0):
        self.num_actions = num_actions
        self.rng = np.random.default_rng(seed)

    def __call__(self, obs):
        return self.rng.uniform(-1.0, 1.0, (obs.shape[0], self.num_actions)).astype(np.float32)


def arm_joints(scene) -> list[np.ndarray]:
    """The controlled joint columns on the chain from the base to each tip."""
    tree, out = scene.tree, []
    for _, link, _ in scene.tips:
        cols, node = [], link
        while node >= 0:
            col = tree.q_column[node]
            if tree.joint_type[node] != FIXED and 0 <= col < scene.num_joints:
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


POLICIES = ("random", "scripted_reach")


def make_policy(name: str, env, seed: int = 0):
    if name == "random":
        return RandomPolicy(env.num_actions, seed)
    if name == "scripted_reach":
        return ScriptedReach(env)
    raise ValueError(f"unknown policy {name!r}; valid policies: {', '.join(POLICIES)}")


