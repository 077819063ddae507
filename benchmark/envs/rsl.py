"""rsl-rl's `VecEnv` over a batched shieldbench environment."""

from __future__ import annotations

import torch
import warp as wp
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from scenes.arrays import share_torch_stream


class RslVecEnv(VecEnv):
    """Observations as the group "policy"; torch tensors share memory with the environment's Warp arrays.

    Actions are clipped to [-1, 1] (the action space of the kinematic mapping, chapter 3; PPO's Gaussian samples
    are unbounded). The mean reward is summed on the device and read by `pop_mean_reward`. `episode_stats` holds
    episode means as rsl-rl logs them (`/episode/...`): with the environment's device bookkeeping
    (`EnvConfig.bookkeeping = "device"`, nothing read back to the host in a step) the means of all episodes that
    ended since the last `refresh_episode_stats()`; with the host bookkeeping (which reads where episodes end)
    those of the last step that ended any."""

    def __init__(self, env):
        share_torch_stream(env.device)  # torch reads the observations Warp writes: one stream, in order
        self.env = env
        self.num_envs = env.num_worlds
        self.num_actions = env.num_actions
        self.max_episode_length = env.max_episode_steps
        self.device = "cuda" if env.device.is_cuda else "cpu"
        if env.device.is_cuda:
            self.device = f"cuda:{env.device.ordinal}"
        self.cfg = {"scene": env.scene.name, "task": env.task, "targets": env.targets_mode,
                    "shield": getattr(env.shield, "name", type(env.shield).__name__), "dt": env.dt}
        self.episode_length_buf = wp.to_torch(env.steps)
        self._obs = wp.to_torch(env.reset())
        self._reward_sum = torch.zeros((), dtype=torch.float64, device=self.device)
        self._reward_steps = 0
        self.episode_stats: dict = {}
        self.episodes_ended = 0

    def get_observations(self) -> TensorDict:
        return TensorDict({"policy": self._obs.clone()}, batch_size=[self.num_envs], device=self.device)

    def restored(self, obs: wp.array):
        """After `env.restore(...)`: the observation to continue from."""
        self._obs = wp.to_torch(obs)

    def step(self, actions: torch.Tensor):
        actions = actions.detach().to(torch.float32).clamp(-1.0, 1.0).contiguous()
        obs, reward, terminated, truncated, info = self.env.step(actions)
        self._obs = wp.to_torch(obs)
        term, trunc = wp.to_torch(terminated).bool(), wp.to_torch(truncated).bool()
        dones = (term | trunc).to(torch.long)
        extras = {"time_outs": trunc.to(torch.long)}
        episodes = info["episodes"]
        if self.env.books is None and len(episodes):
            self.episodes_ended += len(episodes)
            self.episode_stats = {
                "/episode/targets_per_second": float(episodes.targets_per_second.mean()),
                "/episode/collision": float(episodes.any_collision.mean()),
                "/episode/adjustment_rate": float(episodes.adjustment_rate.mean()),
                "/episode/reward": float(episodes.reward.mean()),
            } | {f"/episode/reward/{name}": float(v.mean()) for name, v in episodes.reward_terms.items()}
            extras["log"] = dict(self.episode_stats)
        rewards = wp.to_torch(reward).clone()
        self._reward_sum += rewards.mean()
        self._reward_steps += 1
        return self.get_observations(), rewards, dones, extras

    def refresh_episode_stats(self) -> dict:
        """Device bookkeeping: read the episode means summed since the last call (one host read; kept if no
        episode ended). Host bookkeeping: `episode_stats` is current already."""
        books = self.env.books
        if books is not None:
            means = books.pop_means()
            if means:
                self.episode_stats = {f"/episode/{k}": v for k, v in means.items()}
            self.episodes_ended = books.episodes_ended
        return self.episode_stats

    def pop_mean_reward(self) -> float:
        """Mean reward per world and step since the last call (a learning curve's point; one host read)."""
        mean = float(self._reward_sum) / max(self._reward_steps, 1)
        self._reward_sum.zero_()
        self._reward_steps = 0
        return mean
