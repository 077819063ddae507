"""`HumanReachEnv`: the human alone, for training the human of the human scene (section 4.6) with PPO.

W worlds of the human's 8 arm joints, moved through the human's own kinematic mapping (`shields.kinematic`, the
limits of robots/human/limits.toml, like ARMAR-6's joints in section 4.5), reaching random target points
(`benchmark.agents.human_task`: targets, observation, reward). All on the device, Warp kernels, no loop over worlds.

- step: action (W, 8) in [-1, 1] -> next acceleration setpoints -> constant-jerk step of 0.1 s -> reward (progress
  towards the target, eq. 4.10, + a bonus on reaching) -> new targets where reached or timed out -> observation.
- episodes: `episode_seconds` long (a time-out, never a termination: the human cannot fail); a new one starts at
  rest (arms hanging, as the human scene resets the human) or, with probability `random_start`, at rest in a random
  forward-reaching pose, with a fresh target.
- `HumanVecEnv`: rsl-rl's VecEnv over it (observations as the group "policy").
"""

from __future__ import annotations

import numpy as np
import torch
import warp as wp

from benchmark.agents.human_task import OBSERVATION_SIZE, HumanReachTask
from shields.kinematic import KinematicShield

# No gradients are needed: skipping the adjoint code halves what Warp compiles (minutes for CUDA).
wp.set_module_options({"enable_backward": False})

EPISODE_SECONDS = 6.0
RANDOM_START = 0.5  # share of episodes that start in a random forward-reaching pose (the others at rest)


@wp.kernel
def _end_episodes_kernel(seed: int, max_steps: int, random_start: float, low: wp.array(dtype=wp.float32),
                         high: wp.array(dtype=wp.float32), steps: wp.array(dtype=wp.int32),
                         episodes: wp.array(dtype=wp.int32), truncated: wp.array(dtype=wp.int32),
                         q: wp.array2d(dtype=wp.float32), qd: wp.array2d(dtype=wp.float32),
                         qdd: wp.array2d(dtype=wp.float32), need: wp.array(dtype=wp.int32)):
    """Count the step; where the episode is over, a new one: a start pose at rest and a request for a new target."""
    w = wp.tid()
    steps[w] = steps[w] + 1
    if steps[w] < max_steps:
        truncated[w] = 0
        return
    truncated[w] = 1
    steps[w] = 0
    state = wp.rand_init(seed + 1000003, w * 15485863 + episodes[w])
    episodes[w] = episodes[w] + 1
    start = wp.randf(state) < random_start
    for j in range(q.shape[1]):
        x = float(0.0)
        if start:
            x = low[j] + wp.randf(state) * (high[j] - low[j])
        q[w, j] = x
        qd[w, j] = 0.0
        qdd[w, j] = 0.0
    need[w] = 1


class HumanReachEnv:
    """W worlds of the human's arms reaching random targets (see the module's docstring)."""

    def __init__(self, num_worlds: int, device="cpu", seed: int = 0, dt: float = 0.1,
                 episode_seconds: float = EPISODE_SECONDS, random_start: float = RANDOM_START):
        if isinstance(num_worlds, bool) or not (isinstance(num_worlds, int) and num_worlds >= 1):
            raise ValueError(f"num_worlds must be a positive integer, got {num_worlds!r}")
        if not (0.0 <= random_start <= 1.0):
            raise ValueError(f"random_start must be a probability in [0, 1], got {random_start!r}")
        self.device = wp.get_device(device)
        self.num_worlds, self.seed, self.dt = int(num_worlds), int(seed), float(dt)
        self.task = HumanReachTask(self.num_worlds, self.dt, self.seed, self.device)
        self.limits = self.task.limits
        self.num_actions = self.task.num_joints
        self.observation_size = OBSERVATION_SIZE
        self.observation_layout = self.task.observation_layout
        self.max_episode_steps = int(round(episode_seconds / self.dt))
        if self.max_episode_steps < 1:
            raise ValueError(f"episode_seconds must be at least one step ({self.dt} s), got {episode_seconds!r}")
        self.episode_seconds = float(episode_seconds)
        self.random_start = float(random_start)
        self.kinematic = KinematicShield(self.limits, self.dt, device=self.device, dtype=np.float32)
        shape = (self.num_worlds, self.num_actions)
        self.q, self.qd, self.qdd = (wp.zeros(shape, dtype=wp.float32, device=self.device) for _ in range(3))
        self.steps, self.episodes, self.truncated, self.terminated = \
            (wp.zeros(self.num_worlds, dtype=wp.int32, device=self.device) for _ in range(4))
        self.env_steps = 0

    def reset(self) -> wp.array:
        """Every world at the start of a new episode (as at the end of one); returns the observation (W, 35)."""
        self.steps.fill_(self.max_episode_steps - 1)
        wp.launch(_end_episodes_kernel, dim=self.num_worlds,
                  inputs=[self.seed, self.max_episode_steps, self.random_start, self.task.low, self.task.high],
                  outputs=[self.steps, self.episodes, self.truncated, self.q, self.qd, self.qdd, self.task.need],
                  device=self.device)
        self.truncated.zero_()
        self.task.new_targets(self.q)
        return self.observe()

    def observe(self) -> wp.array:
        return self.task.observe(self.q, self.qd, self.qdd)

    def step(self, action):
        """One decision step for action (W, 8) in [-1, 1] (Warp array, torch tensor or NumPy array). Returns
        (observation, reward, terminated, truncated): the observation after the new episodes began where one
        ended (truncated), the reward of the step (W,) and int32 flags (W,); terminated is always 0."""
        if isinstance(action, torch.Tensor):
            action = wp.from_torch(action.detach().to(torch.float32).contiguous())
        elif not isinstance(action, wp.array):
            action = wp.array(np.ascontiguousarray(action, np.float32), dtype=wp.float32, device=self.device)
        qdd_next = self.kinematic.next_acceleration(action, self.q, self.qd, self.qdd)
        self.q, self.qd, self.qdd = self.kinematic.step(self.q, self.qd, self.qdd, qdd_next)
        reward = self.task.progress(self.q)
        wp.launch(_end_episodes_kernel, dim=self.num_worlds,
                  inputs=[self.seed, self.max_episode_steps, self.random_start, self.task.low, self.task.high],
                  outputs=[self.steps, self.episodes, self.truncated, self.q, self.qd, self.qdd, self.task.need],
                  device=self.device)
        self.task.new_targets(self.q)
        self.env_steps += self.num_worlds
        return self.observe(), reward, self.terminated, self.truncated


class HumanVecEnv:
    """rsl-rl's VecEnv over a `HumanReachEnv` (duck-typed: rsl-rl reads these attributes and methods only).
    Torch tensors share memory with the environment's Warp arrays; actions are clipped to [-1, 1]."""

    def __init__(self, env: HumanReachEnv):
        from scenes.arrays import share_torch_stream

        share_torch_stream(env.device)
        self.env = env
        self.num_envs = env.num_worlds
        self.num_actions = env.num_actions
        self.max_episode_length = env.max_episode_steps
        self.device = f"cuda:{env.device.ordinal}" if env.device.is_cuda else "cpu"
        self.cfg = {"task": "human_reach", "dt": env.dt, "episode_seconds": env.episode_seconds}
        self.episode_length_buf = wp.to_torch(env.steps)
        self._obs = wp.to_torch(env.reset()).clone()
        self._reward_sum = torch.zeros((), dtype=torch.float64, device=self.device)
        self._reward_steps = 0

    def get_observations(self):
        from tensordict import TensorDict

        return TensorDict({"policy": self._obs}, batch_size=[self.num_envs], device=self.device)

    def step(self, actions: torch.Tensor):
        actions = actions.detach().to(torch.float32).clamp(-1.0, 1.0).contiguous()
        obs, reward, _, truncated = self.env.step(wp.from_torch(actions))
        self._obs = wp.to_torch(obs).clone()  # the observation buffer is rewritten by the next step
        rewards = wp.to_torch(reward).clone()
        trunc = wp.to_torch(truncated).to(torch.long)
        self._reward_sum += rewards.mean()
        self._reward_steps += 1
        return self.get_observations(), rewards, trunc.clone(), {"time_outs": trunc.clone()}

    def pop_mean_reward(self) -> float:
        """Mean reward per world and step since the last call (one host read)."""
        mean = float(self._reward_sum) / max(self._reward_steps, 1)
        self._reward_sum.zero_()
        self._reward_steps = 0
        return mean
