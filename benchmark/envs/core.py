"""`BatchedEnv`: W worlds of one scene and task, stepped together on the scene's device, with automatic per-world
resets: the reaching tasks of section 4.5.3 and velocity maximisation (section 3.5.1).

One decision step, in named phases (as Isaac Lab's `DirectRLEnv`):

    _shield(action)       the shield's decision: executed action, adjusted mask, next accelerations (W, J)
    _simulate(decision)   constant-jerk interpolation to the simulator's sub-steps, tracking (dynamic fidelity) or
                          setpoints as the actual state (kinematic), the moving obstacles' step, the judged poses
    _get_dones(sim)       distances on the judged actual poses, torques, limits -> terminated, truncated, metrics
    _get_rewards(...)     the task's named reward terms (benchmark.envs.tasks)
    _place_targets(...)   new targets where one was reached
    _reset_idx(worlds)    worlds whose episode ended start a new one
    _get_observations()   the next observation

Observations (W, obs_size): the controlled joints' setpoints normalised to [-1, 1] (position within its range,
continuous joints as angle / pi; velocity / v_max; acceleration / a_max), then per active target its position
and its offset from the nearest allowed tip, then the moving obstacles' observation where the scene has them
(and, with EnvConfig.backup_observation "relative", each robot capsule's vector to them: benchmark.envs.relative),
then the task's own part s_Ta where it has one (basketball: the hoop, section 5.4).

Actions (W, num_actions): the J joint actions a_Ki, then the task's own components a_Ta (section 5.4;
`tasks.task_actions`, 0 for reach, velocity and backup, 1 for basketball). The shield sees and filters the J joint
actions only; a_Ta goes to the task unchanged ("not influenced by the estimated risk").

Targets: "single" (one target, any arm), "alternating" (one target, arms in a fixed order), "simultaneous" (one
per arm); each is placed where a random collision-free pose would put a tip. Episodes end on a collision of the
actual robot (self, static or moving) or after `episode_seconds`. In the human scene a human agent
(benchmark.agents.human) moves the human; `human_action` (W, 8), if set, replaces its scripted action.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import warp as wp

from benchmark import registry
from benchmark.agents.human import HumanReachAgent
from benchmark.envs import kernels, tasks
from benchmark.envs.config import EnvConfig
from benchmark.envs.device_books import DeviceBooks
from benchmark.envs.episodes import Episode, Episodes
from benchmark.envs.forecast import make_forecast
from benchmark.envs.relative import BLOCK as RELATIVE_BLOCK, RelativeObservation
from benchmark.envs.state import EnvState
from scenes.arrays import as_warp
from scenes.catalog import in_box
from scenes.scene import POSE_MARGIN_MOVING, SAFETY_DISTANCE, Scene, make as make_scene
from shields.base import ShieldResult
from shields.kinematic import KinematicShield  # the mapping every environment applies (contribution A)

# No gradients are needed: skipping the adjoint code halves what Warp compiles (minutes for CUDA).
wp.set_module_options({"enable_backward": False})

START_ATTEMPTS = 50  # fresh start poses drawn for a world whose start the shield refuses, before giving up
COLLISION_TASKS = ("reach", "backup", "basketball")  # tasks whose episodes end on a collision (velocity: never)


class BatchedEnv:
    """W worlds of one scene and task, stepped together. Use `make_env`."""

    def __init__(self, config: EnvConfig, scene: Scene | None = None, shield=None):
        self.config = config
        if scene is None:
            scene = make_scene(config.scene, num_worlds=config.num_worlds, device=config.device,
                               fidelity=config.fidelity, seed=config.seed, dt=config.dt)
        elif (scene.name, scene.num_worlds, scene.fidelity, scene.dt) != (config.scene, config.num_worlds,
                                                                          config.fidelity, config.dt):
            raise ValueError(f"scene {scene.name} ({scene.num_worlds} worlds, {scene.fidelity}, dt {scene.dt}) does "
                             f"not match the config ({config.scene}, {config.num_worlds} worlds, {config.fidelity}, "
                             f"dt {config.dt})")
        if shield is None:
            shield = registry.make_shield(config.shield, scene, dt=config.dt, config=config.shield_config)
        self.scene, self.shield = scene, shield
        self.task, self.targets_mode = config.task, config.targets
        self.penalty = config.penalty if config.penalty is not None else getattr(shield, "penalty", None)
        self.dt = float(config.dt)
        self.device = scene.device
        self.num_worlds = scene.num_worlds
        self.num_joints = scene.num_joints  # J: the controlled joints, what the shield filters
        self.num_task_actions = tasks.task_actions(self.task)  # a_Ta (section 5.4), after the J joint actions
        self.num_actions = self.num_joints + self.num_task_actions
        self.max_episode_steps = int(round(config.episode_seconds / config.dt))
        self.rng = np.random.default_rng(config.seed)
        self.seed = config.seed
        self.kinematic = KinematicShield(scene.limits, self.dt, device=self.device, dtype=np.float32)
        self.measure_torque = (scene.fidelity == "dynamic") if config.measure_torque is None \
            else bool(config.measure_torque)
        self._limit_arrays(scene, config.torque_limit_scale)
        self.tips = scene.tips
        self.num_arms = len(self.tips)
        self.num_targets = 0 if self.task != "reach" else \
            (self.num_arms if self.targets_mode == "simultaneous" else 1)
        self._shaping = tasks.shaping_terms(config)  # the reach shaping terms turned on, after the task's own
        self.reward_terms = tasks.term_names(self.task, self.penalty, self._shaping)
        # the task's own state and phases (basketball: the hoop and the balls, benchmark.envs.basketball)
        self.task_state = None
        if self.task == "basketball":
            from benchmark.envs.basketball import BasketballTask

            if config.bookkeeping == "device":
                raise ValueError("bookkeeping: the basketball task keeps its books on the host (bookkeeping='host')")
            self.task_state = BasketballTask(scene, self.dt, config.judge_samples, seed=int(self.rng.integers(2**31)))
        # the backup task's vectors to the moving obstacles (EnvConfig.backup_observation "relative")
        self.relative = RelativeObservation(scene) if config.backup_observation == "relative" else None
        self._relative_column = 3 * self.num_joints + 6 * self.num_targets + \
            (0 if scene.moving is None else scene.moving.observation_size)  # where that block starts
        self.observation_size = self._relative_column + \
            (0 if self.relative is None else self.relative.size) + \
            (0 if self.task_state is None else self.task_state.observation_size)
        self.state = EnvState.allocate(self.num_worlds, self.num_joints, self.num_targets, self.num_arms,
                                       len(self.reward_terms), self.device)
        # what moves the human of the human scene, and an optional external action for it (PettingZoo's human)
        self.human = None if scene.human is None else \
            HumanReachAgent(scene.moving, self.dt, seed=scene.seed, policy=config.human_policy)
        self.human_action = None
        self._decisions = 0  # decision steps so far (a stochastic forecast's random streams are numbered by it)
        self._no_targets = wp.zeros((self.num_worlds, 0), dtype=wp.vec3, device=self.device)
        self._no_moving_obs = wp.zeros((self.num_worlds, 0), dtype=wp.float32, device=self.device)
        self._no_distance = wp.zeros(0, dtype=wp.float32, device=self.device)  # reach shaping without braking_penalty
        self._finished: list[Episodes] = []
        self.keep_finished = True  # `finished` keeps every episode; long training runs turn this off
        self._obs = wp.zeros((self.num_worlds, self.observation_size), dtype=wp.float32, device=self.device)
        # training: the bookkeeping of every step on the device (benchmark.envs.device_books)
        self.books = DeviceBooks(self, seed=int(self.rng.integers(2**31))) if config.bookkeeping == "device" \
            else None
        self._no_episodes = self._episodes(np.zeros(0, np.int64), None, np.zeros(0, np.int32))
        self.reset()

    def _limit_arrays(self, scene: Scene, torque_limit_scale: float):
        """The joints' normalisation (observations, penalties), the kinematic-violation thresholds and the judge's
        torque limits."""
        lim = scene.limits
        finite = np.isfinite(lim.position_min)
        f32 = lambda x: wp.array(np.asarray(x, np.float32), device=self.device)  # noqa: E731
        self._p_mid, self._p_scale, self._v_scale, self._a_scale = (
            f32(x) for x in kernels.observation_scales(lim))
        self._p_lo = f32(np.where(finite, lim.position_min, -1e30) - 1e-4)
        self._p_hi = f32(np.where(finite, lim.position_max, 1e30) + 1e-4)
        self._v_max = f32(np.maximum(lim.velocity_max, -lim.velocity_min) * (1 + 1e-4))
        # the judge's torque limits (EnvConfig.torque_limit_scale x tau_max)
        self._tau_max = f32(lim.torque_max * torque_limit_scale if lim.torque_max is not None
                            else np.full(self.num_joints, np.inf))

    # The setpoints and the targets' goal poses, as agents read them.
    @property
    def q(self) -> wp.array:
        return self.state.q

    @property
    def qd(self) -> wp.array:
        return self.state.qd

    @property
    def qdd(self) -> wp.array:
        return self.state.qdd

    @property
    def steps(self) -> wp.array:
        return self.state.steps

    @property
    def goal_q(self) -> np.ndarray:
        if self.books is not None:
            raise ValueError("goal_q: the targets' goal poses are kept by the host bookkeeping only (this environment "
                             "keeps its books on the device, bookkeeping='device')")
        return self.state.goal_q

    @property
    def target(self) -> wp.array:
        return self.state.target

    # ------------------------------------------------------------------------------------------------------
    def reset(self) -> wp.array:
        """Reset every world; returns the observation (W, obs_size) as a Warp array."""
        self._reset_idx(np.arange(self.num_worlds))
        if self.books is not None:
            self.books.next_arm.assign(self.state.next_arm.astype(np.int32))
        return self._get_observations()

    def step(self, action):
        """One decision step of every world. Returns (obs, reward, terminated, truncated, info) as Warp arrays
        (W, ...) and info with `episodes`, the `Episodes` finished in this step (their worlds are reset,
        and obs is already the new episode's first observation), `adjusted`, `qdd_next`, and what the judge
        checked: `judged_q` (W, n, J), `distances` (scenes.Distances at those poses: per category the minimum and
        its pair) and `judged_moving` (the rigid moving obstacles' capsules at those times, or None); and
        `shield_info`, the shield's own extras (e.g. the risk shield's `risk`)."""
        start = time.perf_counter()
        decision = self._shield(action)
        sim = self._simulate(decision)
        terminated, truncated, distances = self._get_dones(sim, decision)
        reward, reached, reached_by = self._get_rewards(sim, terminated, truncated, distances, decision)
        if self.books is not None:  # training: nothing read back to the host
            self.books.step(reward, terminated, truncated, reached, reached_by,
                            self._tips_now if self.task == "reach" else None)
            return self._get_observations(), reward, terminated, truncated, {
                "episodes": self._no_episodes, "adjusted": decision.adjusted, "qdd_next": decision.qdd_next,
                "judged_q": sim["judged_q"], "judged_moving": sim["moving"], "distances": distances,
                "shield_info": decision.info}
        # bookkeeping on the host: new targets, finished episodes, resets
        reward_np, term, trunc = reward.numpy().copy(), terminated.numpy().copy(), truncated.numpy().copy()
        self.state.reward_sum += reward_np
        self._place_targets(reached, reached_by, term)
        done = (term == 1) | (trunc == 1)
        steps = self.state.steps.numpy() if done.any() else None  # only episodes that end need their length
        self.state.compute_seconds += (time.perf_counter() - start) / self.num_worlds
        episodes = self._episodes(np.nonzero(done)[0], steps, term)
        if len(episodes) and self.keep_finished:
            self._finished.append(episodes)
        ended = np.nonzero(done)[0]
        going_on = self._going_on(ended, term)
        self._continue_idx(going_on)
        self._reset_idx(np.setdiff1d(ended, going_on) if going_on.size else ended)
        obs = self._get_observations()
        return obs, reward, terminated, truncated, {"episodes": episodes, "adjusted": decision.adjusted,
                                                    "qdd_next": decision.qdd_next, "judged_q": sim["judged_q"],
                                                    "judged_moving": sim["moving"], "distances": distances,
                "shield_info": decision.info}

    # ------------------------------------------------------------------------------------------------------
    def _shield(self, action) -> ShieldResult:
        action = _as_actions(action, self.num_worlds, self.num_actions, self.device)
        action = self._split_task_action(action)  # the J joint actions (W, J) go on to the shield
        self._policy_action = action  # what the reach task's action penalty rates (not the shield's choice)
        s = self.state
        if getattr(self.shield, "needs_forecast", False):  # learned backup, risk: the obstacles' future, as data
            steps, samples, deterministic = self.shield.forecast_request()
            self.shield.forecast = make_forecast(self, steps, samples, deterministic, decision=self._decisions)
        self._decisions += 1
        return self.shield.filter((s.q, s.qd, s.qdd), action)

    def _split_task_action(self, action: wp.array) -> wp.array:
        """Keep the task's components a_Ta (columns J ..) in `self.task_action` (W, num_task_actions) and return the
        joint actions (W, J), the only part any shield sees (section 5.4). Without task actions: `action` itself."""
        if not self.num_task_actions:
            return action
        joints = wp.empty((self.num_worlds, self.num_joints), dtype=wp.float32, device=self.device)
        self.task_action = wp.empty((self.num_worlds, self.num_task_actions), dtype=wp.float32, device=self.device)
        wp.launch(kernels.split_action_kernel, dim=action.shape, inputs=[action, self.num_joints],
                  outputs=[joints, self.task_action], device=self.device)
        return joints

    def _simulate(self, decision: ShieldResult) -> dict:
        """Execute the decision: the setpoints along the step, the actual robot's motion along them, the next
        setpoints, the moving obstacles' (or the human agent's) step. Returns what the judge checks: the actual
        poses at the judge's n samples t = dt k / n, k = 1..n (setpoints under kinematic fidelity), the
        human's poses at the same times, and the torques."""
        scene, s, W = self.scene, self.state, self.num_worlds
        n = self.config.judge_samples
        if scene.fidelity == "dynamic":
            sub = scene.SUBSTEPS  # the tracker's sub-steps; n divides it (EnvConfig)
            qs, qds, qdds = self.kinematic.interpolate(s.q, s.qd, s.qdd, decision.qdd_next, sub)
            tracked = scene.track(qs, qds, qdds)
            # the torque the drives asked for: a clamped torque can never exceed the limit it was clamped to
            actual_q, torque, applied = tracked.q, tracked.requested, tracked.torque
            self._track_deviation(actual_q, qs)
            judged = actual_q
            if n < sub:
                judged = wp.empty((W, n, self.num_joints), dtype=wp.float32, device=self.device)
                wp.launch(kernels.pick_substeps_kernel, dim=judged.shape, inputs=[actual_q, sub // n],
                          outputs=[judged], device=self.device)
            elif n > sub:  # dense judge: linear between the simulated sub-steps
                judged = wp.empty((W, n, self.num_joints), dtype=wp.float32, device=self.device)
                wp.launch(kernels.densify_kernel, dim=judged.shape, inputs=[s.actual_q, actual_q, n // sub],
                          outputs=[judged], device=self.device)
            wp.launch(kernels.last_substep_kernel, dim=s.actual_q.shape, inputs=[actual_q], outputs=[s.actual_q],
                      device=self.device)
        else:
            qs, qds, qdds = self.kinematic.interpolate(s.q, s.qd, s.qdd, decision.qdd_next, n)
            judged = qs
            torque = scene.inverse_dynamics.torques(qs, qds, qdds) if self.measure_torque else None
            applied = torque  # no drives: nothing saturates
        if not self.measure_torque:
            torque = applied = wp.zeros((W, 0, self.num_joints), dtype=wp.float32, device=self.device)
        s.q, s.qd, s.qdd = self.kinematic.step(s.q, s.qd, s.qdd, decision.qdd_next)
        human_q = None
        moving = self._judged_obstacles(n)  # before they move: where they are during this step
        if scene.moving is not None:
            if scene.moving.autonomous:
                scene.moving.step(self.dt)
            else:
                human_q = self.human.step(self.dt, action=self.human_action, samples=n)
        return {"judged_q": judged, "human_q": human_q, "moving": moving, "torque": torque, "applied": applied,
                "samples": n}

    def _track_deviation(self, actual_q: wp.array, set_q: wp.array):
        """Dynamic fidelity: the episode's largest capsule displacement of the actual robot from its setpoints, at
        every simulated sub-step (what the safety distance must cover for the setpoint guarantee to hold for the
        actual robot: actual distance >= setpoint distance - both capsules' displacements)."""
        a0, a1 = (wp.clone(x) for x in self.scene.capsule_positions(actual_q, include_moving=False))
        s0, s1 = self.scene.capsule_positions(set_q, include_moving=False)
        wp.launch(kernels.deviation_kernel, dim=a0.shape, inputs=[a0, a1, s0, s1],
                  outputs=[self.state.tracking_deviation], device=self.device)

    def _judged_obstacles(self, samples: int) -> tuple | None:
        """The rigid moving obstacles at the judge's sample times of the step about to be simulated, from their
        clock at its start: the ball in the air during the step (evaluated after the step, a ball thrown at its
        end would be extrapolated backwards instead), as a forecast of the step sees them."""
        if self.scene.moving is None or not self.scene.moving.num_rigid:
            return None
        times = self.dt * (np.arange(1, samples + 1) / samples)
        return self.scene.moving.rigid_capsules_at(times)

    def _get_dones(self, sim: dict, decision: ShieldResult):
        """Judge the step at its samples (collisions, closest distance per category, torques, limits), update the
        episode counters; terminated on a collision (reach task), truncated at the episode's end."""
        s, W = self.state, self.num_worlds
        moving = sim["moving"]
        distances = self.scene.distances(sim["judged_q"], human_q=sim["human_q"], moving=moving)
        dist = distances.distance
        terminated = wp.empty(W, dtype=wp.int32, device=self.device)
        truncated = wp.empty(W, dtype=wp.int32, device=self.device)
        wp.launch(kernels.step_stats_kernel, dim=W,
                  inputs=[dist, int(self.task in COLLISION_TASKS), decision.adjusted, sim["torque"], sim["applied"],
                          self._tau_max, s.q, s.qd, self._p_lo, self._p_hi, self._v_max, self.max_episode_steps],
                  outputs=[s.steps, s.closest, s.adjusted_count, s.collided, s.torque_bad, s.saturated, s.kin_bad,
                           terminated, truncated], device=self.device)
        return terminated, truncated, distances

    def _get_rewards(self, sim: dict, terminated: wp.array, truncated: wp.array, distances, decision: ShieldResult):
        """The task's reward (W,) and its named terms (summed per episode in state.term_sums)."""
        s, W = self.state, self.num_worlds
        reward = wp.zeros(W, dtype=wp.float32, device=self.device)
        reached = wp.zeros((W, max(self.num_targets, 1)), dtype=wp.int32, device=self.device)
        reached_by = wp.zeros_like(reached)
        penalty = tasks.PENALTY_CODES[self.penalty]
        if self.task == "reach":
            end = wp.empty((W, 1, self.num_joints), dtype=wp.float32, device=self.device)
            wp.launch(kernels.pick_substeps_kernel, dim=end.shape, inputs=[sim["judged_q"], sim["samples"]],
                      outputs=[end], device=self.device)
            if self.config.reward_on == "setpoints":  # the new setpoints (equal to the actual pose, kinematic)
                end = s.q.reshape((W, 1, self.num_joints))
            tips = self.scene.tip_positions(end).reshape((W, self.num_arms))
            self._tips_now = tips
            wp.launch(tasks.reach_progress_kernel, dim=W,
                      inputs=[tips, s.target, s.target_arm, s.d_prev, s.d_init, tasks.REACH_RADIUS],
                      outputs=[reward, reached, reached_by, s.nearest, s.term_sums], device=self.device)
            if self.penalty is not None:
                wp.launch(tasks.reach_penalty_kernel, dim=W,
                          inputs=[s.q, s.qd, self._p_mid, self._p_scale, self._v_scale, terminated, penalty],
                          outputs=[reward, s.term_sums], device=self.device)
            self._reach_shaping(reached, decision, reward)
        elif self.task == "basketball":  # the balls fly, the hoop moves, a new ball leaves the tube
            self.task_state.step(s.q, s.qd, s.steps, self.task_action, terminated, reward, s.term_sums)
        elif self.task == "backup":
            wp.launch(tasks.backup_reward_kernel, dim=W,
                      inputs=[decision.action, distances.distance, terminated, truncated,
                              int(self.scene.moving is not None)],
                      outputs=[reward, s.term_sums], device=self.device)
        else:
            wp.launch(tasks.velocity_reward_kernel, dim=W,
                      inputs=[s.q, s.qd, self._p_mid, self._p_scale, self._v_scale, penalty],
                      outputs=[reward, s.term_sums], device=self.device)
        return reward, reached, reached_by

    def _reach_shaping(self, reached: wp.array, decision: ShieldResult, reward: wp.array):
        """The reach shaping terms that the config turns on (benchmark.envs.tasks.reach_shaping_kernel)."""
        if not self._shaping:
            return
        c = self.config
        min_distance = decision.info["min_distance"] if c.braking_penalty else self._no_distance
        wp.launch(tasks.reach_shaping_kernel, dim=self.num_worlds,
                  inputs=[reached, self._policy_action, min_distance, float(c.reach_bonus), float(c.action_penalty),
                          float(c.braking_penalty), len(self.reward_terms) - len(self._shaping)],
                  outputs=[reward, self.state.term_sums], device=self.device)

    def _get_observations(self) -> wp.array:
        s, scene = self.state, self.scene
        moving = scene.moving.observation() if scene.moving is not None else self._no_moving_obs
        wp.launch(kernels.observe_kernel, dim=self.num_worlds,
                  inputs=[s.q, s.qd, s.qdd, self._p_mid, self._p_scale, self._v_scale, self._a_scale,
                          s.target if self.num_targets else self._no_targets, s.nearest, moving],
                  outputs=[self._obs], device=self.device)
        if self.relative is not None:  # after the moving obstacles' own part
            self.relative.write(s.q, scene.moving.rigid_capsules_now(1), self._obs, self._relative_column)
        if self.task_state is not None:  # s_Ta after the robot's and the moving obstacles' parts
            self.task_state.observe(self._obs, self.observation_size - self.task_state.observation_size)
        return self._obs

    @property
    def observation_layout(self) -> dict:
        """What each observation column means, for checking that a trained policy fits this environment: the
        scene, the controlled joints' names, and the blocks in column order as (name, size)."""
        J = self.num_joints
        blocks = [("q", J), ("qd", J), ("qdd", J)]
        for k in range(self.num_targets):
            blocks += [(f"target{k}", 3), (f"target{k}_offset", 3)]
        if self.scene.moving is not None:
            blocks.append(("moving", self.scene.moving.observation_size))
        if self.relative is not None:
            blocks.append((RELATIVE_BLOCK, self.relative.size))
        if self.task_state is not None:
            from benchmark.envs.basketball import OBSERVATION_BLOCKS

            blocks += list(OBSERVATION_BLOCKS)
        return {"scene": self.scene.name, "joints": list(self.scene.limits.names), "task": self.task,
                "targets": self.targets_mode if self.num_targets else None, "blocks": blocks}

    def observe(self) -> wp.array:
        """The current observation (W, obs_size)."""
        return self._get_observations()

    # ------------------------------------------------------------------------------------------------------
    def _reset_idx(self, worlds: np.ndarray):
        """Start a new episode in the given worlds: the moving obstacles and the human reset first, then a random
        pose at rest that every check of the run accepts (the sampling margins to self, static and moving
        obstacles, and the shield's own start check, e.g. the torque to stand still), the actual robots there,
        fresh targets and counters."""
        worlds = np.asarray(worlds, np.int64)
        if worlds.size == 0:
            return
        scene, s = self.scene, self.state
        if scene.moving is not None:
            scene.moving.reset(worlds)
        if self.human is not None:
            self.human.reset(worlds)
        min_moving = None if scene.moving is None else SAFETY_DISTANCE + POSE_MARGIN_MOVING
        pending = worlds
        for _ in range(START_ATTEMPTS):
            mask = np.zeros(self.num_worlds, bool)
            mask[pending] = True
            start = scene.sample_poses(worlds=pending, seed=int(self.rng.integers(2**31)), min_moving=min_moving)
            reset = wp.array(mask.astype(np.int32), device=self.device)
            wp.launch(kernels.reset_worlds_kernel, dim=self.num_worlds, inputs=[reset, start, 0],
                      outputs=[s.q, s.qd, s.qdd, s.steps, s.adjusted_count, s.torque_bad, s.saturated, s.kin_bad,
                               s.closest, s.collided, s.term_sums, s.actual_q, s.tracking_deviation],
                      device=self.device)
            pending = pending[~self.shield.accepts_start(s.q, pending)]
            if pending.size == 0:
                break
        else:
            raise RuntimeError(f"{scene.name}: the {self.shield.name} shield refused {START_ATTEMPTS} random start "
                               f"poses of world {int(pending[0])}")
        if self.task == "backup":
            self._random_motion(worlds)
        if self.task_state is not None:
            mask = np.zeros(self.num_worlds, np.int32)
            mask[worlds] = 1
            self.task_state.reset(wp.array(mask, device=self.device))
        self.shield.reset(s.q, s.qd, s.qdd, worlds=worlds)  # checks once more, and raises naming a refused world
        scene.reset_robots(s.q, worlds=worlds)
        s.reached_count[worlds] = 0
        s.reward_sum[worlds] = 0.0
        s.compute_seconds[worlds] = 0.0
        if self.num_targets:
            s.next_arm[worlds] = 0
            tips_now = scene.tip_positions(s.q).numpy()[:, 0]  # at rest: setpoints and actual robot agree
            for k in range(self.num_targets):
                self._new_targets(worlds, k, tips_now)

    def _going_on(self, ended: np.ndarray, term: np.ndarray) -> np.ndarray:
        """Of the worlds whose episode just ended, those whose next episode goes on from where it ended
        (EnvConfig.backup_continue: a share of the backup task's episodes without a collision)."""
        share = self.config.backup_continue
        if not share or ended.size == 0:
            return ended[:0]
        draw = self.rng.random(ended.size)  # drawn only when the option is on: other runs keep their streams
        return ended[(term[ended] == 0) & (draw < share)]

    def _continue_idx(self, worlds: np.ndarray):
        """A new episode in the given worlds from the state the last one ended in: the robot keeps its joint
        positions, velocities and accelerations, the obstacles and the human keep moving; the episode's counters
        and sums start afresh (kinematic fidelity: the actual robot is the setpoints)."""
        if worlds.size == 0:
            return
        s = self.state
        mask = np.zeros(self.num_worlds, np.int32)
        mask[worlds] = 1
        wp.launch(kernels.reset_worlds_kernel, dim=self.num_worlds,
                  inputs=[wp.array(mask, device=self.device), s.q, 1],
                  outputs=[s.q, s.qd, s.qdd, s.steps, s.adjusted_count, s.torque_bad, s.saturated, s.kin_bad,
                           s.closest, s.collided, s.term_sums, s.actual_q, s.tracking_deviation],
                  device=self.device)
        self.shield.reset(s.q, s.qd, s.qdd, worlds=worlds)
        self.scene.reset_robots(s.q, worlds=worlds)
        s.reward_sum[worlds] = 0.0
        s.compute_seconds[worlds] = 0.0

    def _random_motion(self, worlds: np.ndarray):
        """The backup task's starts (section 4.6.1): in the given worlds, a random velocity and acceleration per
        joint (uniform within its limits) at the start pose, drawn again until the mapping's safe range of the next
        acceleration is non-empty for every joint (the state can brake without leaving a limit)."""
        s, lim = self.state, self.scene.limits
        q, qd, qdd = s.q.numpy().copy(), s.qd.numpy().copy(), s.qdd.numpy().copy()
        pending = np.asarray(worlds, np.int64)
        for _ in range(START_ATTEMPTS * 20):
            n = pending.size
            qd[pending] = self.rng.uniform(lim.velocity_min, lim.velocity_max, (n, self.num_joints))
            qdd[pending] = self.rng.uniform(lim.acceleration_min, lim.acceleration_max, (n, self.num_joints))
            ok = np.asarray(self.kinematic.is_feasible(q[pending], qd[pending], qdd[pending]))
            pending = pending[~ok]
            if pending.size == 0:
                break
        else:
            raise RuntimeError(f"{self.scene.name}: no feasible random velocity and acceleration for world "
                               f"{int(pending[0])} after {START_ATTEMPTS * 20} draws")
        s.qd.assign(qd)
        s.qdd.assign(qdd)

    def reset_worlds_from(self, reset: wp.array, start: wp.array):
        """Device bookkeeping: the worlds with reset[w] != 0 (a device mask) start a new episode at rest in pose
        start[w], a pose the shield's start checks accepted (benchmark.envs.device_books)."""
        s = self.state
        wp.launch(kernels.reset_worlds_kernel, dim=self.num_worlds, inputs=[reset, start, 0],
                  outputs=[s.q, s.qd, s.qdd, s.steps, s.adjusted_count, s.torque_bad, s.saturated, s.kin_bad,
                           s.closest, s.collided, s.term_sums, s.actual_q, s.tracking_deviation], device=self.device)
        self.scene.reset_robots(s.q, worlds=reset)

    def _place_targets(self, reached: wp.array, reached_by: wp.array, terminated: np.ndarray):
        """Count the targets reached in this step (not in a terminating one) and place new ones there."""
        if not self.num_targets:
            return
        hit, by = reached.numpy(), reached_by.numpy()
        tips_now = None
        for k in range(self.num_targets):
            worlds = np.nonzero((hit[:, k] == 1) & (terminated == 0))[0]
            if worlds.size:
                np.add.at(self.state.reached_count, (worlds, by[worlds, k]), 1)
                if tips_now is None:
                    tips_now = self._tips_now.numpy()
                self._new_targets(worlds, k, tips_now)

    TARGET_BOX_ROUNDS = 400  # draws of a pose per world before a target box is given up as unreachable

    def _target_poses(self, worlds: np.ndarray, chosen: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Random collision-free poses for `worlds` (W, J) and their tips (W, T, 3); where the scene has a target
        box, a world's pose is drawn again until the tip of its `chosen` arm lies in the box (the reference code's
        rejection sampling, results/diagnostics/armar6_target_region.txt)."""
        scene = self.scene
        pose = scene.sample_poses(worlds=worlds, seed=int(self.rng.integers(2**31))).numpy()
        tips = self._tips_of(pose)
        box = scene.spec.target_box
        if box is None:
            return pose, tips
        todo, arms = worlds, chosen
        for _ in range(self.TARGET_BOX_ROUNDS):
            inside = in_box(tips[todo, arms], box)
            todo, arms = todo[~inside], arms[~inside]
            if not todo.size:
                return pose, tips
            pose[todo] = scene.sample_poses(worlds=todo, seed=int(self.rng.integers(2**31))).numpy()[todo]
            tips[todo] = self._tips_of(pose[todo])  # only the rows drawn again
        raise RuntimeError(f"scene {scene.name!r}: no collision-free pose puts a tip in its target_box {box} after "
                           f"{self.TARGET_BOX_ROUNDS} draws (worlds {todo[:5].tolist()})")

    def _tips_of(self, poses: np.ndarray) -> np.ndarray:
        """The tips (N, T, 3) of poses (N, J) given on the host."""
        return self.scene.tip_positions(wp.array(poses, dtype=wp.float32, device=self.device)).numpy()[:, 0]

    def _new_targets(self, worlds: np.ndarray, k: int, tips_now: np.ndarray):
        """Target k of the given worlds: the tip of a random collision-free pose. `tips_now` (W, T, 3): where the
        tips are now (those the reward measures); the distances of eq. 4.10 and the nearest allowed tip (which the
        observation's target offset is taken from) start from them, so the next observation is already current."""
        s = self.state
        target, arm = s.target.numpy(), s.target_arm.numpy()
        if self.targets_mode == "simultaneous":
            chosen = np.full(worlds.size, k)
            arm[worlds, k] = k
        elif self.targets_mode == "alternating":
            chosen = s.next_arm[worlds] % self.num_arms
            arm[worlds, k] = chosen
            s.next_arm[worlds] += 1
        else:
            chosen = self.rng.integers(self.num_arms, size=worlds.size)
            arm[worlds, k] = -1
        pose, tips = self._target_poses(worlds, chosen)
        target[worlds, k] = tips[worlds, chosen]
        s.goal_q[worlds, k] = pose[worlds]
        s.target.assign(target)
        s.target_arm.assign(arm)
        # distances to the new targets from the current tips, and the nearest allowed tip
        allowed = np.ones((worlds.size, self.num_arms), bool)
        if self.targets_mode != "single":
            allowed = np.arange(self.num_arms)[None] == arm[worlds, k][:, None]
        d = np.linalg.norm(tips_now[worlds] - target[worlds, k][:, None], axis=-1)
        d = np.where(allowed, d, np.inf)
        best = d.argmin(axis=1)
        for buf in (s.d_prev, s.d_init):
            arr = buf.numpy()
            arr[worlds, k] = d[np.arange(worlds.size), best]
            buf.assign(arr)
        nearest = s.nearest.numpy()
        nearest[worlds, k] = tips_now[worlds, best]
        s.nearest.assign(nearest)

    # ------------------------------------------------------------------------------------------------------
    def _episodes(self, worlds: np.ndarray, steps: np.ndarray | None, terminated: np.ndarray) -> Episodes:
        """The metrics of the episodes that end in `worlds` (one read of each per-world counter). An episode is
        terminated by its first collision, so a terminated one collided at its last step."""
        s = self.state
        counters = (s.closest, s.adjusted_count, s.collided, s.torque_bad, s.saturated, s.kin_bad, s.term_sums,
                    s.tracking_deviation)
        # no host transfer in the (usual) steps where no episode ends
        closest, adjusted, collided, torque_bad, saturated, kin_bad, term_sums, deviation = (
            x.numpy()[worlds] if worlds.size else np.zeros((0,) + tuple(x.shape[1:])) for x in counters)
        n = steps[worlds].astype(np.float64) if worlds.size else np.zeros(0)
        seconds = n * self.dt
        reached = s.reached_count[worlds]
        baskets = np.full(worlds.size, np.nan)
        if self.task == "basketball":  # the hoop is the target: baskets count as the (one) arm's targets
            baskets = self.task_state.baskets.numpy()[worlds].astype(np.float64) if worlds.size else baskets
            reached = baskets[:, None]
        return Episodes(
            world=worlds, seconds=seconds, reward=s.reward_sum[worlds].copy(),
            targets_per_second_per_arm=reached / seconds[:, None], baskets_per_second=baskets / seconds,
            closest_distance=closest.min(axis=1).astype(np.float64),
            closest_per_category=closest.astype(np.float64), adjustment_rate=adjusted / np.maximum(n, 1),
            collided=collided.astype(bool), torque_violation=torque_bad.astype(bool),
            torque_saturation_rate=saturated / np.maximum(n, 1) if self.scene.fidelity == "dynamic"
            and self.measure_torque else np.full(worlds.size, np.nan),
            time_until_collision=np.where(terminated[worlds] == 1, seconds, np.nan),
            kinematic_violation_rate=kin_bad / np.maximum(n, 1),
            tracking_deviation=deviation.astype(np.float64) if self.scene.fidelity == "dynamic"
            else np.full(worlds.size, np.nan),
            real_time_ratio=s.compute_seconds[worlds] / seconds,
            reward_terms={name: term_sums[:, i].astype(np.float64) for i, name in enumerate(self.reward_terms)})

    def snapshot(self) -> dict:
        """The environment's whole state as host arrays (every per-world buffer, the random generator), so that a
        `restore` continues exactly where this one stands: a training run resumed from a checkpoint takes the same
        next steps as one that was never interrupted. Static scenes under kinematic fidelity only (the moving
        obstacles' and the simulator's internal state are not captured): elsewhere a ValueError."""
        if self.scene.moving is not None or self.scene.fidelity != "kinematic":
            raise ValueError(f"{self.scene.name} ({self.scene.fidelity} fidelity): only static scenes under kinematic "
                             "fidelity can be snapshot (moving obstacles and the simulator keep state of their own)")
        if self.task_state is not None:
            raise ValueError(f"the {self.task} task keeps state of its own (the hoop, the balls): no snapshot")
        arrays = {}
        for field in dataclasses.fields(self.state):
            value = getattr(self.state, field.name)
            arrays[field.name] = value.numpy().copy() if isinstance(value, wp.array) else np.array(value, copy=True)
        return {"state": arrays, "rng": self.rng.bit_generator.state, "config_hash": self._snapshot_hash(),
                "num_worlds": self.num_worlds, "books": None if self.books is None else self.books.snapshot()}

    def restore(self, snapshot: dict) -> wp.array:
        """Put the state of `snapshot` (from `snapshot()` of an environment of the same config) back; returns the
        observation."""
        if snapshot.get("config_hash") != self._snapshot_hash() or snapshot.get("num_worlds") != self.num_worlds:
            raise ValueError("snapshot: taken from an environment of another configuration (config hash "
                             f"{snapshot.get('config_hash')}, this one {self._snapshot_hash()})")
        self.snapshot()  # the same check of what can be restored
        for name, value in snapshot["state"].items():
            current = getattr(self.state, name)
            if isinstance(current, wp.array):
                current.assign(value)
            else:
                current[...] = value
        self.rng.bit_generator.state = snapshot["rng"]
        if self.books is not None:
            if snapshot.get("books") is not None:
                self.books.restore(snapshot["books"])
            else:  # a run of host bookkeeping resumed with device bookkeeping: fresh books, the arms' turn kept
                self.books.next_arm.assign(self.state.next_arm.astype(np.int32))
        self.scene.reset_robots(self.state.q)
        return self._get_observations()

    def _snapshot_hash(self) -> str:
        """The config hash a snapshot fits (EnvConfig.resume_identity, the seed left out as in every hash)."""
        return self.config.replace(bookkeeping="host").hash()

    @property
    def finished(self) -> list[Episode]:
        """Every episode finished since the environment was made, in order."""
        if self.books is not None:  # an empty list here would look like "no episode has ended yet"
            raise ValueError("finished: the device bookkeeping keeps no episode records, only their sums "
                             "(env.books.pop_means()); evaluate with bookkeeping='host'")
        return [e for batch in self._finished for e in batch]


def _as_actions(action, worlds: int, joints: int, device) -> wp.array:
    arr, _ = as_warp(action, "action", np.float32, device, joints, 2)
    if arr.shape[0] != worlds:
        raise ValueError(f"action: expected {worlds} rows (one per world), got {arr.shape[0]}")
    return arr


def make_env(config: EnvConfig | str, **fields) -> BatchedEnv:
    """A batched environment from an `EnvConfig`, or from a scene name and `EnvConfig` fields by keyword
    (`make_env("two_iiwas", shield="braking", num_worlds=64)`); `shield_options` (a dict) replaces fields of
    the shield's default config."""
    options = fields.pop("shield_options", None)
    if isinstance(config, str):
        config = EnvConfig(scene=config, **fields)
    elif fields:
        config = config.replace(**fields)
    if options:
        config = config.replace(shield_config=registry.shield_config(config.shield, **options))
    return BatchedEnv(config)
