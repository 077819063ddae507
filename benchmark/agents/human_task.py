"""The human's reaching task (section 4.6): random target points for one hand, the hands' forward kinematics, the
observation of the trained human and its reward, batched over W worlds as Warp kernels.

One module for what the training environment (`benchmark.envs.human_reach`) and the agent that moves the human of
the human scene (`benchmark.agents.human`) must agree on, so that the trained policy sees in the scene exactly
what it saw in training.

- Frame: the human's base frame (robots/human/human.urdf: on the floor between the feet, x forward, z up); where a
  scene stands the human does not matter.
- Target: per world a goal pose of both arms drawn uniformly from the forward-reaching part of their range of
  motion (REACH_LOW..REACH_HIGH per arm joint: the hands move over the table, towards the robot), and one arm drawn
  at random; the target point is that arm's finger tip at the goal pose, so every target is reachable. The
  scripted controller drives the joints to the goal pose; the trained human sees only the point.
- Observation (OBSERVATION_BLOCKS): joint positions normalised to [-1, 1] within their limits, velocities / v_max,
  accelerations / a_max (the thesis' state: the human's joint p, v, a), the target relative to the midpoint of the
  shoulders, the target's offset from each finger tip, and which arm is to reach it (one-hot).
- Reward (eq. 4.10 of the reach task, for the one target): (d_prev - d) / d_init with d the distance of the
  target to the tip of its arm, plus REACH_BONUS on reaching it (within the reach task's REACH_RADIUS);
  a new target then, or after TARGET_TIMEOUT.
"""

from __future__ import annotations

import copy

import numpy as np
import warp as wp

import robots
from scenes.kinematics import Placement, TreeArrays, build_tree, link_transform, link_transforms_reference, \
    tree_arrays

# No gradients are needed: skipping the adjoint code halves what Warp compiles (minutes for CUDA).
wp.set_module_options({"enable_backward": False})

# Forward-reaching goal poses per arm joint (rad): flexion, adduction, rotation, elbow (human.urdf conventions).
REACH_LOW = (0.2, -0.6, -0.6, 0.0)
REACH_HIGH = (1.9, 0.3, 0.8, 1.6)
TARGET_TIMEOUT = 4.0  # s: a target not reached by then is replaced
REACH_BONUS = 1.0  # reward for reaching a target (the progress terms of one target sum to about 1)
ARMS = 2
OBSERVATION_BLOCKS = (("q", 8), ("qd", 8), ("qdd", 8), ("target", 3), ("target_offset_left", 3),
                      ("target_offset_right", 3), ("arm", 2))
OBSERVATION_SIZE = sum(n for _, n in OBSERVATION_BLOCKS)
LAYOUT_TASK = "human_reach"


@wp.func
def tip_position(tree: TreeArrays, q: wp.array2d(dtype=wp.float32), row: int, link: int, offset: wp.vec3):
    """A point fixed in `link` (its `offset`) in the base frame, for the joint positions q[row]: the product of the
    link transforms from the tip up to the root (scenes.kinematics.link_transform, the scene's forward kinematics)."""
    tf = wp.transform_identity()
    i = link
    while i >= 0:
        tf = wp.transform_multiply(link_transform(tree, i, q, row, wp.transform_identity()), tf)
        i = tree.parent[i]
    return wp.transform_point(tf, offset)


@wp.kernel
def _tips_kernel(tree: TreeArrays, tip_link: wp.array(dtype=wp.int32), tip_offset: wp.array(dtype=wp.vec3),
                 q: wp.array2d(dtype=wp.float32), out: wp.array2d(dtype=wp.vec3)):
    w, h = wp.tid()
    out[w, h] = tip_position(tree, q, w, tip_link[h], tip_offset[h])


@wp.kernel
def targets_kernel(seed: int, counter: wp.array(dtype=wp.int32), need: wp.array(dtype=wp.int32),
                   low: wp.array(dtype=wp.float32), high: wp.array(dtype=wp.float32), tree: TreeArrays,
                   tip_link: wp.array(dtype=wp.int32), tip_offset: wp.array(dtype=wp.vec3),
                   q: wp.array2d(dtype=wp.float32), goal_q: wp.array2d(dtype=wp.float32),
                   target: wp.array(dtype=wp.vec3), arm: wp.array(dtype=wp.int32), d_prev: wp.array(dtype=wp.float32),
                   d_init: wp.array(dtype=wp.float32), age: wp.array(dtype=wp.float32)):
    """A new goal pose, arm and target point where need[w] != 0 (then cleared); the distance to it from now."""
    w = wp.tid()
    if need[w] == 0:
        return
    state = wp.rand_init(seed, w * 15485863 + counter[w])
    counter[w] = counter[w] + 1
    for j in range(goal_q.shape[1]):  # the goal pose first: the scripted controller's targets as they always were
        goal_q[w, j] = low[j] + wp.randf(state) * (high[j] - low[j])
    a = int(0)
    if wp.randf(state) >= 0.5:
        a = 1
    arm[w] = a
    t = tip_position(tree, goal_q, w, tip_link[a], tip_offset[a])
    target[w] = t
    d = wp.length(t - tip_position(tree, q, w, tip_link[a], tip_offset[a]))
    d_prev[w] = d
    d_init[w] = d
    age[w] = 0.0
    need[w] = 0


@wp.kernel
def progress_kernel(tree: TreeArrays, tip_link: wp.array(dtype=wp.int32), tip_offset: wp.array(dtype=wp.vec3),
                    q: wp.array2d(dtype=wp.float32), target: wp.array(dtype=wp.vec3), arm: wp.array(dtype=wp.int32),
                    d_prev: wp.array(dtype=wp.float32), d_init: wp.array(dtype=wp.float32),
                    age: wp.array(dtype=wp.float32), dt: float, radius: float, bonus: float, timeout: float,
                    reward: wp.array(dtype=wp.float32), need: wp.array(dtype=wp.int32),
                    reached_count: wp.array(dtype=wp.int32), reach_time_sum: wp.array(dtype=wp.float32),
                    timeout_count: wp.array(dtype=wp.int32)):
    """After a step to joint positions q: the reward (eq. 4.10 for the one target, + bonus on reaching), and
    need[w] = 1 where the target was reached (counted, with the time it took) or timed out."""
    w = wp.tid()
    a = arm[w]
    d = wp.length(target[w] - tip_position(tree, q, w, tip_link[a], tip_offset[a]))
    r = (d_prev[w] - d) / wp.max(d_init[w], 1.0e-6)
    d_prev[w] = d
    age[w] = age[w] + dt
    if d < radius:
        r = r + bonus
        reached_count[w] = reached_count[w] + 1
        reach_time_sum[w] = reach_time_sum[w] + age[w]
        need[w] = 1
    elif age[w] > timeout:
        timeout_count[w] = timeout_count[w] + 1
        need[w] = 1
    reward[w] = r


@wp.kernel
def observation_kernel(tree: TreeArrays, tip_link: wp.array(dtype=wp.int32), tip_offset: wp.array(dtype=wp.vec3),
                       q: wp.array2d(dtype=wp.float32), qd: wp.array2d(dtype=wp.float32),
                       qdd: wp.array2d(dtype=wp.float32), p_mid: wp.array(dtype=wp.float32),
                       p_scale: wp.array(dtype=wp.float32), v_scale: wp.array(dtype=wp.float32),
                       a_scale: wp.array(dtype=wp.float32), shoulders: wp.vec3, target: wp.array(dtype=wp.vec3),
                       arm: wp.array(dtype=wp.int32), out: wp.array2d(dtype=wp.float32)):
    """OBSERVATION_BLOCKS, one row per world."""
    w = wp.tid()
    n = q.shape[1]
    for j in range(n):
        out[w, j] = (q[w, j] - p_mid[j]) * p_scale[j]
        out[w, n + j] = qd[w, j] * v_scale[j]
        out[w, 2 * n + j] = qdd[w, j] * a_scale[j]
    c = 3 * n
    t = target[w]
    rel = t - shoulders
    for k in range(3):
        out[w, c + k] = rel[k]
    for h in range(2):
        off = t - tip_position(tree, q, w, tip_link[h], tip_offset[h])
        for k in range(3):
            out[w, c + 3 + 3 * h + k] = off[k]
    out[w, c + 9] = 0.0
    out[w, c + 10] = 0.0
    out[w, c + 9 + arm[w]] = 1.0


class HumanReachTask:
    """Targets, observation and reward of the human's reaching task for W worlds, on joint states (W, 8) that
    someone else integrates (the training environment, or the human agent of the scene)."""

    def __init__(self, num_worlds: int, dt: float, seed: int = 0, device="cpu"):
        from benchmark.envs.tasks import REACH_RADIUS  # here: benchmark.envs imports this module's users

        self.radius = float(REACH_RADIUS)
        spec = robots.load("human")
        if spec.num_joints != ARMS * len(REACH_LOW) or len(spec.tip_links) != ARMS:
            raise ValueError(f"the human's reaching task drives {ARMS} arms x {len(REACH_LOW)} joints with a tip each, "
                             f"the human has {spec.num_joints} joints and {len(spec.tip_links)} tips")
        self.spec, self.limits = spec, spec.limits
        self.num_worlds, self.num_joints = int(num_worlds), spec.num_joints
        self.dt, self.seed = float(dt), int(seed)
        self.device = wp.get_device(device)
        tree = build_tree([("human", spec, Placement())], [0])
        self.tree = tree_arrays(tree, self.device)
        tips = [tree.index(f"human/{link}") for link in spec.tip_links]
        f32 = lambda x: wp.array(np.asarray(x, np.float32), device=self.device)  # noqa: E731
        self.tip_link = wp.array(np.asarray(tips, np.int32), device=self.device)
        self.tip_offset = wp.array(np.asarray(spec.tip_offsets, np.float32), dtype=wp.vec3, device=self.device)
        # the shoulders' midpoint (the origin of the target's observation): the links the first joint of each arm moves
        links = link_transforms_reference(tree, np.zeros((1, tree.num_q)))[0]
        first = [i for i in range(len(tree.link_names)) if tree.q_column[i] in (0, len(REACH_LOW))]
        self.shoulders = wp.vec3(*np.mean([links[i][:3, 3] for i in first], axis=0).astype(np.float32))
        lim = self.limits
        self._p_mid = f32(0.5 * (lim.position_min + lim.position_max))
        self._p_scale = f32(2.0 / (lim.position_max - lim.position_min))
        self._v_scale = f32(1.0 / np.maximum(lim.velocity_max, -lim.velocity_min))
        self._a_scale = f32(1.0 / np.maximum(lim.acceleration_max, -lim.acceleration_min))
        self.low = f32(np.tile(REACH_LOW, ARMS))
        self.high = f32(np.tile(REACH_HIGH, ARMS))
        W = self.num_worlds
        self.goal_q = wp.zeros((W, self.num_joints), dtype=wp.float32, device=self.device)
        self.target = wp.zeros(W, dtype=wp.vec3, device=self.device)
        self.arm = wp.zeros(W, dtype=wp.int32, device=self.device)
        self.d_prev, self.d_init, self.age, self.reward, self.reach_time_sum = \
            (wp.zeros(W, dtype=wp.float32, device=self.device) for _ in range(5))
        self.need, self.counter, self.reached_count, self.timeout_count = \
            (wp.zeros(W, dtype=wp.int32, device=self.device) for _ in range(4))
        self.need.fill_(1)
        self._obs = wp.zeros((W, OBSERVATION_SIZE), dtype=wp.float32, device=self.device)

    @property
    def observation_layout(self) -> dict:
        """What the observation columns mean (checked against a policy file's, as `policy_file.check_layout`)."""
        return {"scene": "human", "task": LAYOUT_TASK, "targets": "one point, random arm",
                "joints": list(self.limits.names), "blocks": [list(b) for b in OBSERVATION_BLOCKS]}

    def clone(self):
        """An independent copy (every per-world array copied): a forecast steps it ahead (benchmark.envs.forecast)."""
        twin = copy.copy(self)
        for name, value in vars(self).items():
            if isinstance(value, wp.array):
                setattr(twin, name, wp.clone(value))
        return twin

    def request(self, worlds=None):
        """Mark worlds (default all; indices or a boolean mask) for a new target at the next `new_targets`."""
        mask = np.zeros(self.num_worlds, np.int32)
        mask[slice(None) if worlds is None else np.asarray(worlds)] = 1
        wp.copy(self.need, wp.array(np.maximum(mask, self.need.numpy()), dtype=wp.int32, device=self.device))

    def new_targets(self, q: wp.array):
        """New targets where requested (by `request`, `progress` or the caller's own kernel), measured from q."""
        wp.launch(targets_kernel, dim=self.num_worlds,
                  inputs=[self.seed, self.counter, self.need, self.low, self.high, self.tree, self.tip_link,
                          self.tip_offset, q],
                  outputs=[self.goal_q, self.target, self.arm, self.d_prev, self.d_init, self.age], device=self.device)

    def progress(self, q: wp.array, dt: float | None = None) -> wp.array:
        """The reward (W,) of the step that led to joint positions q; requests new targets where reached or timed out
        (call `new_targets` next)."""
        wp.launch(progress_kernel, dim=self.num_worlds,
                  inputs=[self.tree, self.tip_link, self.tip_offset, q, self.target, self.arm, self.d_prev,
                          self.d_init, self.age, float(self.dt if dt is None else dt), self.radius,
                          float(REACH_BONUS), float(TARGET_TIMEOUT)],
                  outputs=[self.reward, self.need, self.reached_count, self.reach_time_sum, self.timeout_count],
                  device=self.device)
        return self.reward

    def observe(self, q: wp.array, qd: wp.array, qdd: wp.array) -> wp.array:
        """The observation (W, OBSERVATION_SIZE) for joint state q, qd, qdd; one buffer, rewritten by each call."""
        wp.launch(observation_kernel, dim=self.num_worlds,
                  inputs=[self.tree, self.tip_link, self.tip_offset, q, qd, qdd, self._p_mid, self._p_scale,
                          self._v_scale, self._a_scale, self.shoulders, self.target, self.arm],
                  outputs=[self._obs], device=self.device)
        return self._obs

    def tips(self, q: wp.array) -> wp.array:
        """The finger tips (W, 2) vec3 (left, right) in the base frame for joint positions q (W, 8)."""
        out = wp.empty((q.shape[0], ARMS), dtype=wp.vec3, device=self.device)
        wp.launch(_tips_kernel, dim=out.shape, inputs=[self.tree, self.tip_link, self.tip_offset, q], outputs=[out],
                  device=self.device)
        return out

    def counters(self) -> dict:
        """Targets reached, their summed time to reach (s), and timed-out targets, over all worlds (host read)."""
        return {"reached": int(self.reached_count.numpy().sum()),
                "reach_time_s": float(self.reach_time_sum.numpy().astype(np.float64).sum()),
                "timed_out": int(self.timeout_count.numpy().sum())}
