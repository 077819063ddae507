"""`EnvState`: every per-world buffer of a batched environment in one object (as Newton keeps a `State`).

Device buffers (Warp arrays, W rows) hold what the kernels read and write each step; a few host buffers
(NumPy) hold the bookkeeping that is done on the host (target placement, finished-episode sums)."""

from __future__ import annotations

import dataclasses

import numpy as np
import warp as wp


@dataclasses.dataclass
class EnvState:
    # the controlled joints' setpoints (W, J)
    q: wp.array
    qd: wp.array
    qdd: wp.array
    # the reach task's targets (W, K): position, allowed arm (-1: any), distances of eq. 4.10, the nearest tip
    target: wp.array
    target_arm: wp.array
    d_prev: wp.array
    d_init: wp.array
    nearest: wp.array
    # per-episode counters (W,) and (W, 3): steps, closest distance per category, adjustments, collisions per
    # category,
    # torque and kinematic violations, and the sums of the reward terms (W, T)
    steps: wp.array
    closest: wp.array
    adjusted_count: wp.array
    collided: wp.array
    torque_bad: wp.array
    saturated: wp.array  # (W,) decision steps in which a drive saturated (dynamic fidelity)
    kin_bad: wp.array
    term_sums: wp.array
    # dynamic fidelity: the actual joint positions at the end of the last step (W, J), and per episode the largest
    # displacement of any capsule of the actual robot from where its setpoints put it (W,), m, at the sub-steps
    actual_q: wp.array
    tracking_deviation: wp.array
    # host bookkeeping
    goal_q: np.ndarray  # (W, K, J) the pose that put each target (an IK solution, for scripted agents)
    next_arm: np.ndarray  # (W,) the next arm of alternating targets
    reached_count: np.ndarray  # (W, arms) targets reached per arm this episode
    reward_sum: np.ndarray  # (W,) float64
    compute_seconds: np.ndarray  # (W,) computation time of this episode, per world

    @classmethod
    def allocate(cls, worlds: int, joints: int, targets: int, arms: int, terms: int, device) -> EnvState:
        def zeros(shape, dtype=wp.float32):
            return wp.zeros(shape, dtype=dtype, device=device)

        k = max(targets, 1)
        return cls(q=zeros((worlds, joints)), qd=zeros((worlds, joints)), qdd=zeros((worlds, joints)),
                   target=zeros((worlds, k), wp.vec3), target_arm=zeros((worlds, k), wp.int32),
                   d_prev=zeros((worlds, k)), d_init=zeros((worlds, k)), nearest=zeros((worlds, k), wp.vec3),
                   steps=zeros(worlds, wp.int32), closest=zeros((worlds, 3)), adjusted_count=zeros(worlds, wp.int32),
                   collided=zeros((worlds, 3), wp.int32), torque_bad=zeros(worlds, wp.int32), saturated=zeros(worlds, wp.int32),
                   kin_bad=zeros(worlds, wp.int32), term_sums=zeros((worlds, terms)),
                   actual_q=zeros((worlds, joints)), tracking_deviation=zeros(worlds),
                   goal_q=np.zeros((worlds, k, joints), np.float32), next_arm=np.zeros(worlds, np.int64),
                   reached_count=np.zeros((worlds, arms), np.int64), reward_sum=np.zeros(worlds),
                   compute_seconds=np.zeros(worlds))
