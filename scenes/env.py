"""Batched learning environments on a scene: the reaching tasks of section 4.5.3 and velocity maximisation (3.5.1).

`make_env(scene, task, targets, shield, num_worlds, ...)` builds a `BatchedEnv`: all worlds step together, on
the scene's device, with automatic per-world resets. One decision step:

    action (W, J) in [-1, 1] --shield.filter--> next accelerations (W, J), adjusted (W,)
      --constant-jerk interpolation--> setpoints at the simulator's sub-steps --scene.track--> actual state
      --> distances on actual positions, tips, reward, terminations, episode metrics, next observation

Observations (W, obs_size): the controlled joints' setpoints normalised to [-1, 1] (position within its range,
continuous joints as angle / pi; velocity / v_max; acceleration / a_max), then per active target its position
and its offset from the nearest allowed tip, then the moving obstacles' observation where the scene has them.

Reward (eq. 4.10): per active target (d_t - d_{t+1}) / d_init, with d the distance of the target to the closest
tip allowed to reach it; a target counts as reached within REACH_RADIUS and is replaced at once. Targets:
"single" (one target, any arm), "alternating" (one target, arms in a fixed order), "simultaneous" (one per arm);
each is placed where a random collision-free pose would put a tip. Episodes end on a collision of the actual
robot (self, static or moving) or after `episode_seconds`.

Velocity maximisation (task="velocity"): reward eq. 3.15, the mean |v| / v_max of the joints after the step;
with `penalty` "soft" (reduced beyond 50 % of a position or velocity limit) or "hard" (zero on a violation) for
the penalty baselines of Table 3.1. Collisions are not considered in this task.

scenes imports no shield module at import time; `make_env` looks shields up by name (shields.registry), the one
place where a scene reaches the shields, because the shield is chosen by name when the environment is built.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import warp as wp

from scenes.scene import Scene, make as make_scene
from shields.kinematic import KinematicShield  # the mapping every environment applies (kinematic A)

# No gradients are needed: skipping the adjoint code halves what Warp compiles (minutes for CUDA).
wp.set_module_options({"enable_backward": False})

TASKS = ("reach", "velocity")
TARGET_MODES = ("single", "alternating", "simultaneous")
PENALTIES = (None, "soft", "hard")
REACH_RADIUS = 0.065  # m (FACTS: a target counts as reached within 0.065 m of its tip)
COLLISION_CHECKS = 2  # actual poses checked per decision step (mid-step and end)


@dataclasses.dataclass
class Episode:
    """Metrics of one finished episode (one world)."""

    world: int
    seconds: float
    reward: float
    targets_per_second: float
    targets_per_second_per_arm: list
    closest_distance: float  # m, actual positions
    adjustment_rate: float
    collision: dict  # category -> bool
    torque_violation: bool
    time_until_collision: float | None  # s
    kinematic_violation_rate: float
    real_time_ratio: float  # computation time / trajectory time, per world


COLLISION_CATEGORIES = ("self", "static", "moving")


@dataclasses.dataclass
class Episodes:
    """The episodes finished in one step, as arrays with one row per episode (a sequence of `Episode`s).

    The environment fills these arrays with a few vectorised operations, whatever the number of worlds; one
    `Episode` object is built only where a caller asks for it (indexing or iterating), so that a step of
    65536 worlds does not build thousands of Python objects."""

    world: np.ndarray  # (n,) int
    seconds: np.ndarray
    reward: np.ndarray
    targets_per_second_per_arm: np.ndarray  # (n, arms)
    closest_distance: np.ndarray
    adjustment_rate: np.ndarray
    collided: np.ndarray  # (n, 3) bool, COLLISION_CATEGORIES
    torque_violation: np.ndarray  # bool
    time_until_collision: np.ndarray  # s, NaN where none
    kinematic_violation_rate: np.ndarray
    real_time_ratio: np.ndarray

    @property
    def targets_per_second(self) -> np.ndarray:
        return self.targets_per_second_per_arm.sum(axis=1)

    @property
    def any_collision(self) -> np.ndarray:
        return self.collided.any(axis=1)

    def __len__(self) -> int:
        return int(self.world.shape[0])

    def __getitem__(self, i: int) -> Episode:
        if not -len(self) <= i < len(self):
            raise IndexError(f"episode {i} of {len(self)}")
        t = self.time_until_collision[i]
        return Episode(
            world=int(self.world[i]), seconds=float(self.seconds[i]), reward=float(self.reward[i]),
            targets_per_second=float(self.targets_per_second_per_arm[i].sum()),
            targets_per_second_per_arm=self.targets_per_second_per_arm[i].tolist(),
            closest_distance=float(self.closest_distance[i]), adjustment_rate=float(self.adjustment_rate[i]),
            collision={c: bool(v) for c, v in zip(COLLISION_CATEGORIES, self.collided[i])},
            torque_violation=bool(self.torque_violation[i]),
            time_until_collision=None if np.isnan(t) else float(t),
            kinematic_violation_rate=float(self.kinematic_violation_rate[i]),
            real_time_ratio=float(self.real_time_ratio[i]))

    def __iter__(self):
        return (self[i] for i in range(len(self)))


@wp.kernel
def _observe_kernel(q: wp.array2d(dtype=wp.float32), qd: wp.array2d(dtype=wp.float32),
                    qdd: wp.array2d(dtype=wp.float32), p_mid: wp.array(dtype=wp.float32),
                    p_scale: wp.array(dtype=wp.float32), v_scale: wp.array(dtype=wp.float32),
                    a_scale: wp.array(dtype=wp.float32), targets: wp.array2d(dtype=wp.vec3),
                    nearest: wp.array2d(dtype=wp.vec3), moving: wp.array2d(dtype=wp.float32),
                    out: wp.array2d(dtype=wp.float32)):
    w = wp.tid()
    n = q.shape[1]
    for j in range(n):
        out[w, j] = (q[w, j] - p_mid[j]) * p_scale[j]
        out[w, n + j] = qd[w, j] * v_scale[j]
        out[w, 2 * n + j] = qdd[w, j] * a_scale[j]
    o = 3 * n
    for k in range(targets.shape[1]):
        for i in range(3):
            out[w, o + 6 * k + i] = targets[w, k][i]
            out[w, o + 6 * k + 3 + i] = targets[w, k][i] - nearest[w, k][i]
    o = o + 6 * targets.shape[1]
    for i in range(moving.shape[1]):
        out[w, o + i] = moving[w, i]


@wp.kernel
def _reach_kernel(tips: wp.array2d(dtype=wp.vec3), targets: wp.array2d(dtype=wp.vec3),
                  target_arm: wp.array2d(dtype=wp.int32), d_prev: wp.array2d(dtype=wp.float32),
                  d_init: wp.array2d(dtype=wp.float32), radius: float,
                  reward: wp.array(dtype=wp.float32), reached: wp.array2d(dtype=wp.int32),
                  reached_by: wp.array2d(dtype=wp.int32), nearest: wp.array2d(dtype=wp.vec3)):
    """Eq. 4.10 per active target; which tip reached it."""
    w = wp.tid()
    total = float(0.0)
    for k in range(targets.shape[1]):
        best = float(1.0e9)
        arm = int(-1)
        for t in range(tips.shape[1]):
            if target_arm[w, k] < 0 or target_arm[w, k] == t:
                d = wp.length(tips[w, t] - targets[w, k])
                if d < best:
                    best = d
                    arm = t
        nearest[w, k] = tips[w, arm]
        total += (d_prev[w, k] - best) / wp.max(d_init[w, k], 1.0e-6)
        d_prev[w, k] = best
        hit = int(0)
        if best < radius:
            hit = 1
        reached[w, k] = hit
        reached_by[w, k] = arm
    reward[w] = total


@wp.kernel
def _velocity_reward_kernel(q: wp.array2d(dtype=wp.float32), qd: wp.array2d(dtype=wp.float32),
                            p_mid: wp.array(dtype=wp.float32), p_scale: wp.array(dtype=wp.float32),
                            v_scale: wp.array(dtype=wp.float32), penalty: int, reward: wp.array(dtype=wp.float32)):
    """Eq. 3.15, optionally with the soft or hard penalty of Table 3.1."""
    w = wp.tid()
    n = q.shape[1]
    speed = float(0.0)
    soft = float(0.0)
    violated = int(0)
    for j in range(n):
        v = wp.abs(qd[w, j] * v_scale[j])
        p = wp.abs((q[w, j] - p_mid[j]) * p_scale[j])
        speed += v
        soft += wp.max(v - 0.5, 0.0) / 0.5 + wp.max(p - 0.5, 0.0) / 0.5
        if v > 1.0 or p > 1.0:
            violated = 1
    r = speed / float(n)
    if penalty == 1:
        r = r - soft / float(n)
    elif penalty == 2 and violated == 1:
        r = 0.0
    reward[w] = r


COLLISION_PENALTY = 1.0  # soft penalty per collision (reach task)


@wp.kernel
def _reach_penalty_kernel(q: wp.array2d(dtype=wp.float32), qd: wp.array2d(dtype=wp.float32),
                          p_mid: wp.array(dtype=wp.float32), p_scale: wp.array(dtype=wp.float32),
                          v_scale: wp.array(dtype=wp.float32), terminated: wp.array(dtype=wp.int32), penalty: int,
                          reward: wp.array(dtype=wp.float32)):
    """The penalty baselines on the reach task: soft (limits beyond 50 %, collisions) or hard (-1)."""
    w = wp.tid()
    n = q.shape[1]
    soft = float(0.0)
    violated = terminated[w]
    for j in range(n):
        v = wp.abs(qd[w, j] * v_scale[j])
        p = wp.abs((q[w, j] - p_mid[j]) * p_scale[j])
        soft += wp.max(v - 0.5, 0.0) / 0.5 + wp.max(p - 0.5, 0.0) / 0.5
        if v > 1.0 or p > 1.0:
            violated = 1
    if penalty == 1:
        reward[w] = reward[w] - soft / float(n) - COLLISION_PENALTY * float(terminated[w])
    elif penalty == 2 and violated == 1:
        reward[w] = -1.0


@wp.kernel
def _pick_substeps_kernel(q: wp.array3d(dtype=wp.float32), every: int, out: wp.array3d(dtype=wp.float32)):
    w, s, j = wp.tid()
    out[w, s, j] = q[w, (s + 1) * every - 1, j]


@wp.kernel
def _reset_worlds_kernel(reset: wp.array(dtype=wp.int32), start: wp.array2d(dtype=wp.float32),
                         q: wp.array2d(dtype=wp.float32), qd: wp.array2d(dtype=wp.float32),
                         qdd: wp.array2d(dtype=wp.float32), steps: wp.array(dtype=wp.int32),
                         adjusted: wp.array(dtype=wp.int32), torque_bad: wp.array(dtype=wp.int32),
                         kin_bad: wp.array(dtype=wp.int32), closest: wp.array(dtype=wp.float32),
                         collided: wp.array2d(dtype=wp.int32)):
    """Worlds with reset[w] != 0 start a new episode at rest in pose start[w], with cleared counters."""
    w = wp.tid()
    if reset[w] == 0:
        return
    for j in range(q.shape[1]):
        q[w, j] = start[w, j]
        qd[w, j] = 0.0
        qdd[w, j] = 0.0
    steps[w] = 0
    adjusted[w] = 0
    torque_bad[w] = 0
    kin_bad[w] = 0
    closest[w] = 1.0e3
    for c in range(collided.shape[1]):
        collided[w, c] = 0


@wp.kernel
def _step_stats_kernel(dist: wp.array3d(dtype=wp.float32), check_collisions: int,
                       adjusted: wp.array(dtype=wp.int32), torque: wp.array3d(dtype=wp.float32),
                       tau_max: wp.array(dtype=wp.float32), q: wp.array2d(dtype=wp.float32),
                       qd: wp.array2d(dtype=wp.float32), p_lo: wp.array(dtype=wp.float32),
                       p_hi: wp.array(dtype=wp.float32), v_max: wp.array(dtype=wp.float32),
                       max_steps: int, steps: wp.array(dtype=wp.int32), closest: wp.array(dtype=wp.float32),
                       adjusted_count: wp.array(dtype=wp.int32), collided: wp.array2d(dtype=wp.int32),
                       torque_bad: wp.array(dtype=wp.int32), kin_bad: wp.array(dtype=wp.int32),
                       terminated: wp.array(dtype=wp.int32), truncated: wp.array(dtype=wp.int32)):
    w = wp.tid()
    steps[w] = steps[w] + 1
    hit = int(0)
    for s in range(dist.shape[1]):
        for c in range(3):
            d = dist[w, s, c]
            closest[w] = wp.min(closest[w], d)
            if d < 0.0 and check_collisions != 0:
                collided[w, c] = 1
                hit = 1
    adjusted_count[w] = adjusted_count[w] + adjusted[w]
    for s in range(torque.shape[1]):
        for j in range(torque.shape[2]):
            if wp.abs(torque[w, s, j]) > tau_max[j]:
                torque_bad[w] = 1
    bad = int(0)
    for j in range(q.shape[1]):
        if q[w, j] > p_hi[j] or q[w, j] < p_lo[j] or wp.abs(qd[w, j]) > v_max[j]:
            bad = 1
    kin_bad[w] = kin_bad[w] + bad
    terminated[w] = hit
    trunc = int(0)
    if hit == 0 and steps[w] >= max_steps:
        trunc = 1
    truncated[w] = trunc


class BatchedEnv:
    """W worlds of one scene and task, stepped together. Use `make_env`."""

    def __init__(self, scene: Scene, shield, task: str = "reach", targets: str = "single",
                 episode_seconds: float = 8.0, dt: float = 0.1, seed: int = 0, penalty: str | None = None,
                 measure_torque: bool | None = None):
        if task not in TASKS:
            raise ValueError(f"unknown task {task!r}; valid tasks: {', '.join(TASKS)}")
        if targets not in TARGET_MODES:
            raise ValueError(f"unknown targets {targets!r}; valid: {', '.join(TARGET_MODES)}")
        if penalty not in PENALTIES:
            raise ValueError(f"unknown penalty {penalty!r}; valid: soft, hard or none")
        if not (episode_seconds > 0 and dt > 0):
            raise ValueError("episode_seconds and dt must be positive")
        self.scene, self.shield, self.task, self.targets_mode = scene, shield, task, targets
        self.penalty = penalty if penalty is not None else getattr(shield, "penalty", None)
        self.dt = float(dt)
        self.device = scene.device
        self.num_worlds = scene.num_worlds
        self.num_actions = scene.num_joints
        self.max_episode_steps = int(round(episode_seconds / dt))
        self.rng = np.random.default_rng(seed)
        self.seed = seed
        self.kinematic = KinematicShield(scene.limits, dt, device=self.device, dtype=np.float32)
        self.measure_torque = (scene.fidelity == "dynamic") if measure_torque is None else bool(measure_torque)
        W, J = self.num_worlds, self.num_actions
        lim = scene.limits
        finite = np.isfinite(lim.position_min)
        mid = np.where(finite, 0.5 * (np.where(finite, lim.position_min, 0) + np.where(finite, lim.position_max, 0)),
                       0.0)
        half = np.where(finite, 0.5 * (np.where(finite, lim.position_max, 1) - np.where(finite, lim.position_min, 0)),
                        np.pi)
        f32 = lambda x: wp.array(np.asarray(x, np.float32), device=self.device)  # noqa: E731
        self._p_mid, self._p_scale = f32(mid), f32(1.0 / half)
        self._v_scale = f32(1.0 / np.maximum(lim.velocity_max, -lim.velocity_min))
        self._a_scale = f32(1.0 / np.maximum(lim.acceleration_max, -lim.acceleration_min))
        self._p_lo = f32(np.where(finite, lim.position_min, -1e30) - 1e-4)
        self._p_hi = f32(np.where(finite, lim.position_max, 1e30) + 1e-4)
        self._v_max = f32(np.maximum(lim.velocity_max, -lim.velocity_min) * (1 + 1e-4))
        tau = lim.torque_max if lim.torque_max is not None else np.full(J, np.inf)
        self._tau_max = f32(tau)
        self.tips = scene.tips
        self.num_arms = len(self.tips)
        self.num_targets = 0 if task == "velocity" else (self.num_arms if targets == "simultaneous" else 1)
        K = max(self.num_targets, 1)
        self.observation_size = 3 * J + 6 * self.num_targets + (0 if scene.moving is None
                                                                 else scene.moving.observation_size)
        zeros = lambda shape, dtype=wp.float32: wp.zeros(shape, dtype=dtype, device=self.device)  # noqa: E731
        self.q, self.qd, self.qdd = zeros((W, J)), zeros((W, J)), zeros((W, J))
        self.target = zeros((W, K), wp.vec3)
        self.target_arm = zeros((W, K), wp.int32)
        self.goal_q = np.zeros((W, K, J), np.float32)  # the pose that put each target (an IK solution)
        self.d_prev, self.d_init = zeros((W, K)), zeros((W, K))
        self.nearest = zeros((W, K), wp.vec3)
        self._next_arm = np.zeros(W, np.int64)
        self.steps = zeros(W, wp.int32)
        self.closest = zeros(W)
        self.adjusted_count = zeros(W, wp.int32)
        self.collided = zeros((W, 3), wp.int32)
        self.torque_bad = zeros(W, wp.int32)
        self.kin_bad = zeros(W, wp.int32)
        self.reached_count = np.zeros((W, self.num_arms), np.int64)
        self.reward_sum = np.zeros(W)
        self.compute_seconds = np.zeros(W)
        self._finished: list[Episodes] = []
        self._obs = zeros((W, self.observation_size))
        self.reset()

    # ------------------------------------------------------------------------------------------------------
    def reset(self):
        """Reset every world; returns the observation (W, obs_size) as a Warp array."""
        self._reset_worlds(np.ones(self.num_worlds, bool))
        return self.observe()

    def _reset_worlds(self, mask: np.ndarray):
        worlds = np.nonzero(mask)[0]
        if worlds.size == 0:
            return
        scene = self.scene
        start = scene.sample_poses(worlds=worlds, seed=int(self.rng.integers(2**31)))
        reset = wp.array(mask.astype(np.int32), device=self.device)
        wp.launch(_reset_worlds_kernel, dim=self.num_worlds, inputs=[reset, start],
                  outputs=[self.q, self.qd, self.qdd, self.steps, self.adjusted_count, self.torque_bad,
                           self.kin_bad, self.closest, self.collided], device=self.device)
        self.shield.reset(self.q, self.qd, self.qdd, worlds=worlds)
        scene.reset_robots(self.q, worlds=worlds)
        if scene.moving is not None:
            scene.moving.reset(worlds)
        self.reached_count[worlds] = 0
        self.reward_sum[worlds] = 0.0
        self.compute_seconds[worlds] = 0.0
        if self.num_targets:
            self._next_arm[worlds] = 0
            for k in range(self.num_targets):
                self._new_targets(worlds, k)

    def _new_targets(self, worlds: np.ndarray, k: int):
        """Target k of the given worlds: the tip of a random collision-free pose."""
        scene = self.scene
        pose = scene.sample_poses(worlds=worlds, seed=int(self.rng.integers(2**31)))
        tips = scene.tip_positions(pose).numpy()[:, 0]  # (W, T, 3)
        target, arm = self.target.numpy(), self.target_arm.numpy()
        if self.targets_mode == "simultaneous":
            chosen = np.full(worlds.size, k)
            arm[worlds, k] = k
        elif self.targets_mode == "alternating":
            chosen = self._next_arm[worlds] % self.num_arms
            arm[worlds, k] = chosen
            self._next_arm[worlds] += 1
        else:
            chosen = self.rng.integers(self.num_arms, size=worlds.size)
            arm[worlds, k] = -1
        target[worlds, k] = tips[worlds, chosen]
        self.goal_q[worlds, k] = pose.numpy()[worlds]
        self.target.assign(target)
        self.target_arm.assign(arm)
        # distances to the new targets from the current tips
        now = scene.tip_positions(self.q).numpy()[:, 0]
        allowed = np.ones((worlds.size, self.num_arms), bool)
        if self.targets_mode != "single":
            allowed = np.arange(self.num_arms)[None] == arm[worlds, k][:, None]
        d = np.linalg.norm(now[worlds] - target[worlds, k][:, None], axis=-1)
        d = np.where(allowed, d, np.inf).min(axis=1)
        for buf in (self.d_prev, self.d_init):
            arr = buf.numpy()
            arr[worlds, k] = d
            buf.assign(arr)

    # ------------------------------------------------------------------------------------------------------
    def observe(self) -> wp.array:
        scene = self.scene
        moving = scene.moving.observation() if scene.moving is not None else \
            wp.zeros((self.num_worlds, 0), dtype=wp.float32, device=self.device)
        wp.launch(_observe_kernel, dim=self.num_worlds,
                  inputs=[self.q, self.qd, self.qdd, self._p_mid, self._p_scale, self._v_scale, self._a_scale,
                          self.target if self.num_targets else wp.zeros((self.num_worlds, 0), dtype=wp.vec3,
                                                                        device=self.device),
                          self.nearest, moving], outputs=[self._obs], device=self.device)
        return self._obs

    def step(self, action):
        """One decision step of every world. Returns (obs, reward, terminated, truncated, info) as Warp arrays
        (W, ...) and info with `episodes`, the `Episodes` finished in this step (their worlds are reset,
        and obs is already the new episode's first observation)."""
        start = time.perf_counter()
        scene, W = self.scene, self.num_worlds
        action = _as_actions(action, W, self.num_actions, self.device)
        _, adjusted, info = self.shield.filter((self.q, self.qd, self.qdd), action)
        qdd_next = info["qdd_next"]
        n = scene.SUBSTEPS
        qs, qds, qdds = self.kinematic.interpolate(self.q, self.qd, self.qdd, qdd_next, n)
        if scene.fidelity == "dynamic":
            actual_q, _, torque = scene.track(qs, qds, qdds)
        else:
            actual_q = qs
            torque = scene.inverse_dynamics.torques(qs, qds, qdds) if self.measure_torque else \
                wp.zeros((W, 0, self.num_actions), dtype=wp.float32, device=self.device)
        if not self.measure_torque:
            torque = wp.zeros((W, 0, self.num_actions), dtype=wp.float32, device=self.device)
        self.q, self.qd, self.qdd = self.kinematic.step(self.q, self.qd, self.qdd, qdd_next)
        if scene.moving is not None:
            scene.moving.step(self.dt)
        checks = wp.empty((W, COLLISION_CHECKS, self.num_actions), dtype=wp.float32, device=self.device)
        wp.launch(_pick_substeps_kernel, dim=checks.shape, inputs=[actual_q, n // COLLISION_CHECKS], outputs=[checks],
                  device=self.device)
        moving = None
        if scene.moving is not None and scene.moving.num_rigid:
            moving = scene.moving.rigid_capsules_at([-self.dt / 2.0, 0.0])
        dist = scene.distances(checks, moving=moving).distance
        reward = wp.zeros(W, dtype=wp.float32, device=self.device)
        reached = wp.zeros((W, max(self.num_targets, 1)), dtype=wp.int32, device=self.device)
        reached_by = wp.zeros_like(reached)
        if self.task == "reach":
            end = wp.empty((W, 1, self.num_actions), dtype=wp.float32, device=self.device)
            wp.launch(_pick_substeps_kernel, dim=end.shape, inputs=[actual_q, n], outputs=[end], device=self.device)
            tips = scene.tip_positions(end).reshape((W, self.num_arms))
            wp.launch(_reach_kernel, dim=W, inputs=[tips, self.target, self.target_arm, self.d_prev, self.d_init,
                                                    REACH_RADIUS],
                      outputs=[reward, reached, reached_by, self.nearest], device=self.device)
        else:
            wp.launch(_velocity_reward_kernel, dim=W,
                      inputs=[self.q, self.qd, self._p_mid, self._p_scale, self._v_scale,
                              PENALTIES.index(self.penalty)], outputs=[reward], device=self.device)
        terminated = wp.empty(W, dtype=wp.int32, device=self.device)
        truncated = wp.empty(W, dtype=wp.int32, device=self.device)
        wp.launch(_step_stats_kernel, dim=W,
                  inputs=[dist, int(self.task == "reach"), adjusted, torque, self._tau_max, self.q, self.qd,
                          self._p_lo, self._p_hi, self._v_max, self.max_episode_steps],
                  outputs=[self.steps, self.closest, self.adjusted_count, self.collided, self.torque_bad,
                           self.kin_bad, terminated, truncated], device=self.device)
        if self.task == "reach" and self.penalty is not None:
            wp.launch(_reach_penalty_kernel, dim=W,
                      inputs=[self.q, self.qd, self._p_mid, self._p_scale, self._v_scale, terminated,
                              PENALTIES.index(self.penalty)], outputs=[reward], device=self.device)
        # bookkeeping on the host: new targets, finished episodes, resets
        reward_np, term, trunc = reward.numpy().copy(), terminated.numpy().copy(), truncated.numpy().copy()
        self.reward_sum += reward_np
        if self.num_targets:
            hit, by = reached.numpy(), reached_by.numpy()
            for k in range(self.num_targets):
                worlds = np.nonzero((hit[:, k] == 1) & (term == 0))[0]
                if worlds.size:
                    np.add.at(self.reached_count, (worlds, by[worlds, k]), 1)
                    self._new_targets(worlds, k)
        done = (term == 1) | (trunc == 1)
        steps = self.steps.numpy() if done.any() else None  # only episodes that end need their length
        self.compute_seconds += (time.perf_counter() - start) / W
        episodes = self._episodes(np.nonzero(done)[0], steps, term)
        if len(episodes):
            self._finished.append(episodes)
        self._reset_worlds(done)
        obs = self.observe()
        return obs, reward, terminated, truncated, {"episodes": episodes, "adjusted": adjusted,
                                                    "qdd_next": qdd_next}

    def _episodes(self, worlds: np.ndarray, steps: np.ndarray | None, terminated: np.ndarray) -> Episodes:
        """The metrics of the episodes that end in `worlds` (one read of each per-world counter). An episode is
        terminated by its first collision, so a terminated one collided at its last step."""
        counters = (self.closest, self.adjusted_count, self.collided, self.torque_bad, self.kin_bad)
        # no host transfer in the (usual) steps where no episode ends
        closest, adjusted, collided, torque_bad, kin_bad = (
            x.numpy()[worlds] if worlds.size else np.zeros((0,) + tuple(x.shape[1:])) for x in counters)
        n = steps[worlds].astype(np.float64) if worlds.size else np.zeros(0)
        seconds = n * self.dt
        return Episodes(
            world=worlds, seconds=seconds, reward=self.reward_sum[worlds].copy(),
            targets_per_second_per_arm=self.reached_count[worlds] / seconds[:, None],
            closest_distance=closest.astype(np.float64), adjustment_rate=adjusted / np.maximum(n, 1),
            collided=collided.astype(bool), torque_violation=torque_bad.astype(bool),
            time_until_collision=np.where(terminated[worlds] == 1, seconds, np.nan),
            kinematic_violation_rate=kin_bad / np.maximum(n, 1),
            real_time_ratio=self.compute_seconds[worlds] / seconds)

    @property
    def finished(self) -> list[Episode]:
        """Every episode finished since the environment was made, in order."""
        return [e for batch in self._finished for e in batch]


def _as_actions(action, worlds: int, joints: int, device) -> wp.array:
    from scenes.arrays import as_warp

    arr, _ = as_warp(action, "action", np.float32, device, joints, 2)
    if arr.shape[0] != worlds:
        raise ValueError(f"action: expected {worlds} rows (one per world), got {arr.shape[0]}")
    return arr


def make_env(scene, task: str = "reach", targets: str = "single", shield: str = "kinematic", num_worlds: int = 1,
             device: str = "cpu", seed: int = 0, episode_seconds: float = 8.0, dt: float = 0.1,
             fidelity: str = "kinematic", penalty: str | None = None, shield_options: dict | None = None,
             measure_torque: bool | None = None) -> BatchedEnv:
    """A batched environment: `scene` is a scene name (or a Scene), `shield` a name of shields.registry."""
    from shields.registry import make_shield

    if isinstance(scene, str):
        scene = make_scene(scene, num_worlds=num_worlds, device=device, fidelity=fidelity, seed=seed)
    return BatchedEnv(scene, make_shield(shield, scene, dt=dt, **(shield_options or {})), task=task,
                      targets=targets, episode_seconds=episode_seconds, dt=dt, seed=seed, penalty=penalty,
                      measure_torque=measure_torque)
