"""Training bookkeeping on the device (`EnvConfig.bookkeeping = "device"`): what the host does after each step in
an evaluation (new targets, finished episodes' records, resets from freshly sampled poses) done in one kernel, so
that a training step reads nothing back to the host.

- Start poses and targets come from a *pose bank*: `BANK_FACTOR` x W random collision-free poses (the sampling
  margins of `Scene.sample_poses`) that every start check of the shield accepts (`accepts_start`: limits, safety
  distance, torques to stand still), with their tips. The bank is drawn afresh every `BANK_REFRESH_STEPS` steps
  from (seed, generation), so a resumed run redraws exactly the bank it stood on. Only static scenes: a start
  there is checked without the world's moving obstacles, so one checked pose is a valid start in any world.
- Per world, in one launch: the step's reward summed, targets reached (not in a terminating step) counted and
  replaced by bank targets (the nearest allowed tip and the distances of eq. 4.10 from where the tips are now,
  as the host path does), and where the episode ended: its metrics added to device sums, a start pose drawn.
- The finished episodes are summarised, not kept: `pop_means()` reads the sums (one host read, when logged).
  An evaluation keeps the host path (`bookkeeping = "host"`): every episode's record, fresh samples every time.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from scenes.catalog import in_box

wp.set_module_options({"enable_backward": False})

BANK_FACTOR = 2  # bank poses per world: ~14 k targets and starts are drawn per iteration of 24 steps at 4096 worlds
BANK_MIN = 1024
BANK_REFRESH_STEPS = 24  # one PPO iteration of rsl-rl's default rollout length
TARGET_MODES = {"single": 0, "alternating": 1, "simultaneous": 2}
# the episode sums' columns, then one per reward term
SUM_FIELDS = ("episodes", "targets_per_second", "collision", "adjustment_rate", "reward")


@wp.func
def _place_target(w: int, k: int, b: int, chosen: int, mode: int, bank_tips: wp.array2d(dtype=wp.vec3),
                  tips_now: wp.array2d(dtype=wp.vec3), target: wp.array2d(dtype=wp.vec3),
                  target_arm: wp.array2d(dtype=wp.int32), d_prev: wp.array2d(dtype=wp.float32),
                  d_init: wp.array2d(dtype=wp.float32), nearest: wp.array2d(dtype=wp.vec3)):
    """Target k of world w: the tip `chosen` of bank pose b; the nearest allowed tip now and its distance."""
    arm = chosen
    if mode == 0:
        arm = -1
    target_arm[w, k] = arm
    goal = bank_tips[b, chosen]
    target[w, k] = goal
    best = float(1.0e9)
    at = tips_now[w, 0]
    for t in range(tips_now.shape[1]):
        if arm < 0 or arm == t:
            d = wp.length(tips_now[w, t] - goal)
            if d < best:
                best = d
                at = tips_now[w, t]
    d_prev[w, k] = best
    d_init[w, k] = best
    nearest[w, k] = at


@wp.func
def _new_target(w: int, k: int, mode: int, rng: wp.uint32, next_arm: wp.array(dtype=wp.int32),
                bank_tips: wp.array2d(dtype=wp.vec3), target_index: wp.array2d(dtype=wp.int32),
                target_count: wp.array(dtype=wp.int32), tips_now: wp.array2d(dtype=wp.vec3),
                target: wp.array2d(dtype=wp.vec3), target_arm: wp.array2d(dtype=wp.int32),
                d_prev: wp.array2d(dtype=wp.float32), d_init: wp.array2d(dtype=wp.float32),
                nearest: wp.array2d(dtype=wp.vec3)) -> wp.uint32:
    """Target k of world w from a random bank pose whose tip of the chosen arm may be a target (`target_index`,
    `target_count`: per arm, the bank poses inside the scene's target box, or all of them): the arm of the target
    mode (simultaneous: arm k; alternating: the next in turn; single: a random one). Returns the random state,
    advanced."""
    n_arms = tips_now.shape[1]
    chosen = k
    state = rng
    if mode == 1:
        chosen = next_arm[w] % n_arms
        next_arm[w] = next_arm[w] + 1
    elif mode == 0:
        chosen = int(wp.randu(state) % wp.uint32(n_arms))
    b = target_index[chosen, int(wp.randu(state) % wp.uint32(target_count[chosen]))]
    _place_target(w, k, b, chosen, mode, bank_tips, tips_now, target, target_arm, d_prev, d_init, nearest)
    return state


@wp.kernel
def books_kernel(seed: int, mode: int, num_targets: int, dt: float, reward: wp.array(dtype=wp.float32),
                 terminated: wp.array(dtype=wp.int32), truncated: wp.array(dtype=wp.int32),
                 reached: wp.array2d(dtype=wp.int32), reached_by: wp.array2d(dtype=wp.int32),
                 tips_now: wp.array2d(dtype=wp.vec3), steps: wp.array(dtype=wp.int32),
                 adjusted_count: wp.array(dtype=wp.int32), collided: wp.array2d(dtype=wp.int32),
                 term_sums: wp.array2d(dtype=wp.float32), bank_q: wp.array2d(dtype=wp.float32),
                 bank_tips: wp.array2d(dtype=wp.vec3), target_index: wp.array2d(dtype=wp.int32),
                 target_count: wp.array(dtype=wp.int32), reward_sum: wp.array(dtype=wp.float32),
                 reached_count: wp.array2d(dtype=wp.int32),
                 next_arm: wp.array(dtype=wp.int32), target: wp.array2d(dtype=wp.vec3),
                 target_arm: wp.array2d(dtype=wp.int32), d_prev: wp.array2d(dtype=wp.float32),
                 d_init: wp.array2d(dtype=wp.float32), nearest: wp.array2d(dtype=wp.vec3),
                 reset: wp.array(dtype=wp.int32), start: wp.array2d(dtype=wp.float32),
                 sums: wp.array(dtype=wp.float64)):
    w = wp.tid()
    rng = wp.rand_init(seed, w)
    n_bank = bank_q.shape[0]
    n_arms = tips_now.shape[1]
    reward_sum[w] = reward_sum[w] + reward[w]
    # targets reached in this step (in a terminating step they do not count, as on the host)
    if terminated[w] == 0:
        for k in range(num_targets):
            if reached[w, k] != 0:
                reached_count[w, reached_by[w, k]] = reached_count[w, reached_by[w, k]] + 1
                rng = _new_target(w, k, mode, rng, next_arm, bank_tips, target_index, target_count, tips_now, target,
                                  target_arm, d_prev, d_init, nearest)
    reset[w] = 0
    if terminated[w] == 0 and truncated[w] == 0:
        return
    # the episode's metrics into the sums
    seconds = float(steps[w]) * dt
    tps = float(0.0)
    for a in range(n_arms):
        tps += float(reached_count[w, a]) / wp.max(seconds, 1.0e-9)
        reached_count[w, a] = 0
    hit = float(0.0)
    for c in range(collided.shape[1]):
        if collided[w, c] != 0:
            hit = 1.0
    wp.atomic_add(sums, 0, wp.float64(1.0))
    wp.atomic_add(sums, 1, wp.float64(tps))
    wp.atomic_add(sums, 2, wp.float64(hit))
    wp.atomic_add(sums, 3, wp.float64(float(adjusted_count[w]) / float(wp.max(steps[w], 1))))
    wp.atomic_add(sums, 4, wp.float64(reward_sum[w]))
    for t in range(term_sums.shape[1]):
        wp.atomic_add(sums, 5 + t, wp.float64(term_sums[w, t]))
    reward_sum[w] = 0.0
    # a new episode: a start pose from the bank (at rest there, setpoints and actual robot agree) and new targets
    s = int(wp.randu(rng) % wp.uint32(n_bank))
    reset[w] = 1
    for j in range(bank_q.shape[1]):
        start[w, j] = bank_q[s, j]
    for t in range(n_arms):
        tips_now[w, t] = bank_tips[s, t]
    next_arm[w] = 0
    for k in range(num_targets):
        rng = _new_target(w, k, mode, rng, next_arm, bank_tips, target_index, target_count, tips_now, target,
                          target_arm, d_prev, d_init, nearest)


class DeviceBooks:
    """The device bookkeeping of one `BatchedEnv` (see the module's docstring)."""

    def __init__(self, env, seed: int):
        scene = env.scene
        if scene.moving is not None:
            raise ValueError(f"bookkeeping 'device': {scene.name} has moving obstacles; a start pose is checked "
                             "against them where they are in its own world, so this scene keeps the host "
                             "bookkeeping (bookkeeping='host')")
        if env.task == "backup":
            raise ValueError("bookkeeping 'device': the backup task starts in motion (random velocities and "
                             "accelerations), which the pose bank does not draw; use bookkeeping='host'")
        self.env = env
        self.seed = int(seed)
        self.size = max(BANK_MIN, BANK_FACTOR * env.num_worlds)
        self.generation = 0
        self.steps_since_refresh = 0
        self.calls = 0  # kernel launches so far: each one's random stream is seeded by it
        W, dev = env.num_worlds, env.device
        self.mode = TARGET_MODES[env.targets_mode]
        self.reward_sum = wp.zeros(W, dtype=wp.float32, device=dev)
        self.reached_count = wp.zeros((W, env.num_arms), dtype=wp.int32, device=dev)
        self.next_arm = wp.zeros(W, dtype=wp.int32, device=dev)
        self.reset_mask = wp.zeros(W, dtype=wp.int32, device=dev)
        self.start = wp.zeros((W, env.num_actions), dtype=wp.float32, device=dev)
        self.sums = wp.zeros(len(SUM_FIELDS) + len(env.reward_terms), dtype=wp.float64, device=dev)
        self.episodes_ended = 0
        self._draw_bank()

    def _draw_bank(self):
        """Bank generation `self.generation`: `size` checked start poses and their tips."""
        env, scene = self.env, self.env.scene
        seed = int(np.random.default_rng([self.seed, self.generation]).integers(2**31))
        poses = scene.sample_poses(count=self.size, seed=seed)
        ok = np.asarray(env.shield.accepts_start(poses))
        if not ok.any():
            raise RuntimeError(f"{scene.name}: the {env.shield.name} shield accepts none of {self.size} random "
                               "start poses")
        kept = poses.numpy()[ok]
        self.bank_q = wp.array(kept, dtype=wp.float32, device=env.device)
        tips = scene.tip_positions(self.bank_q)  # (N, 1, arms)
        self.bank_tips = wp.clone(tips.reshape((kept.shape[0], env.num_arms)))
        # per arm, the bank poses whose tip may be a target: all, or those inside the scene's target box
        n = kept.shape[0]
        box = scene.spec.target_box  # without one, the tips stay on the device: every bank pose may be a target
        inside = np.ones((env.num_arms, n), bool) if box is None else \
            in_box(self.bank_tips.numpy().reshape(n, env.num_arms, 3), box).T  # (arms, N)
        if not inside.any(axis=1).all():
            raise RuntimeError(f"{scene.name}: no pose of the bank of {n} puts the tip of arm "
                               f"{int(np.argmin(inside.any(axis=1)))} in the target box {box}")
        index = np.zeros((env.num_arms, n), np.int32)
        for arm in range(env.num_arms):
            rows = np.nonzero(inside[arm])[0]
            index[arm, :rows.size] = rows
        self.target_index = wp.array(index, dtype=wp.int32, device=env.device)
        self.target_count = wp.array(inside.sum(axis=1).astype(np.int32), dtype=wp.int32, device=env.device)

    def step(self, reward, terminated, truncated, reached, reached_by, tips_now):
        """After a step's rewards: the books of every world, then the resets of those whose episode ended."""
        env, s = self.env, self.env.state
        if self.steps_since_refresh >= BANK_REFRESH_STEPS:
            self.generation += 1
            self.steps_since_refresh = 0
            self._draw_bank()
        self.steps_since_refresh += 1
        seed = int(np.random.default_rng([self.seed, 1 + self.generation, self.calls]).integers(2**31))
        self.calls += 1
        W = env.num_worlds
        tips_now = wp.clone(tips_now) if tips_now is not None else \
            wp.zeros((W, env.num_arms), dtype=wp.vec3, device=env.device)
        wp.launch(books_kernel, dim=W,
                  inputs=[seed, self.mode, env.num_targets, env.dt, reward, terminated, truncated, reached, reached_by, tips_now,
                          s.steps, s.adjusted_count, s.collided, s.term_sums, self.bank_q, self.bank_tips,
                          self.target_index, self.target_count],
                  outputs=[self.reward_sum, self.reached_count, self.next_arm, s.target, s.target_arm, s.d_prev,
                           s.d_init, s.nearest, self.reset_mask, self.start, self.sums], device=env.device)
        env.reset_worlds_from(self.reset_mask, self.start)

    def pop_means(self) -> dict:
        """Means over the episodes that ended since the last call (one host read), keyed like rsl-rl's episode
        logs; empty if none ended."""
        sums = self.sums.numpy().copy()  # on the CPU .numpy() is a view of the array zeroed next
        self.sums.zero_()
        n = sums[0]
        if n == 0:
            return {}
        self.episodes_ended += int(n)
        names = list(SUM_FIELDS[1:]) + [f"reward/{t}" for t in self.env.reward_terms]
        return {name: float(v / n) for name, v in zip(names, sums[1:])}

    # resume: the books' state beside the environment's snapshot
    def snapshot(self) -> dict:
        return {"generation": self.generation, "steps_since_refresh": self.steps_since_refresh, "calls": self.calls,
                "episodes_ended": self.episodes_ended,
                **{name: getattr(self, name).numpy().copy()
                   for name in ("reward_sum", "reached_count", "next_arm", "sums")}}

    def restore(self, snap: dict):
        for name in ("reward_sum", "reached_count", "next_arm", "sums"):
            getattr(self, name).assign(snap[name])
        self.steps_since_refresh, self.calls = int(snap["steps_since_refresh"]), int(snap["calls"])
        self.episodes_ended = int(snap["episodes_ended"])
        if int(snap["generation"]) != self.generation:
            self.generation = int(snap["generation"])
            self._draw_bank()
