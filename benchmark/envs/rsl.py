"""rsl-rl's `VecEnv` over a batched shieldbench environment, and a small PPO configuration for it."""

from __future__ import annotations

import torch
import warp as wp
from rsl_rl.env import VecEnv
from tensordict import TensorDict


class RslVecEnv(VecEnv):
    """Observations as the group "policy"; torch tensors share memory with the environment's Warp arrays."""

    def __init__(self, env):
        self.env = env
        self.num_envs = env.num_worlds
        self.num_actions = env.num_actions
        self.max_episode_length = env.max_episode_steps
        self.device = "cuda" if env.device.is_cuda else "cpu"
        self.cfg = {"scene": env.scene.name, "task": env.task, "targets": env.targets_mode,
                    "shield": getattr(env.shield, "name", type(env.shield).__name__), "dt": env.dt}
        self.episode_length_buf = wp.to_torch(env.steps)
        self._obs = wp.to_torch(env.reset())
        self.reward_sum = 0.0  # sum of mean step rewards since the last `pop_mean_reward`
        self.reward_steps = 0

    def get_observations(self) -> TensorDict:
        return TensorDict({"policy": self._obs.clone()}, batch_size=[self.num_envs], device=self.device)

    def step(self, actions: torch.Tensor):
        obs, reward, terminated, truncated, info = self.env.step(actions.detach().to(torch.float32).contiguous())
        self._obs = wp.to_torch(obs)
        term, trunc = wp.to_torch(terminated).bool(), wp.to_torch(truncated).bool()
        dones = (term | trunc).to(torch.long)
        extras = {"time_outs": trunc.to(torch.long)}
        episodes = info["episodes"]
        if len(episodes):
            extras["log"] = {
                "/episode/targets_per_second": float(episodes.targets_per_second.mean()),
                "/episode/collision": float(episodes.any_collision.mean()),
                "/episode/adjustment_rate": float(episodes.adjustment_rate.mean()),
                "/episode/reward": float(episodes.reward.mean()),
            } | {f"/episode/reward/{name}": float(v.mean()) for name, v in episodes.reward_terms.items()}
        rewards = wp.to_torch(reward).clone()
        self.reward_sum += float(rewards.mean())
        self.reward_steps += 1
        return self.get_observations(), rewards, dones, extras

    def pop_mean_reward(self) -> float:
        """Mean reward per world and step since the last call (a learning curve's point)."""
        mean = self.reward_sum / max(self.reward_steps, 1)
        self.reward_sum, self.reward_steps = 0.0, 0
        return mean


def ppo_config(num_steps_per_env: int = 24, hidden=(128, 128), learning_rate: float = 1e-3) -> dict:
    """A plain PPO configuration for rsl-rl's OnPolicyRunner (5.x layout)."""
    return {
        "num_steps_per_env": num_steps_per_env,
        "save_interval": 10_000,
        "obs_groups": {"actor": ["policy"], "critic": ["policy"]},
        "algorithm": {"class_name": "PPO", "learning_rate": learning_rate, "num_learning_epochs": 5,
                      "num_mini_batches": 4, "gamma": 0.99, "lam": 0.95, "entropy_coef": 0.005,
                      "desired_kl": 0.01, "schedule": "adaptive"},
        "actor": {"class_name": "MLPModel", "hidden_dims": list(hidden), "activation": "elu",
                  "obs_normalization": True,
                  "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": 0.8}},
        "critic": {"class_name": "MLPModel", "hidden_dims": list(hidden), "activation": "elu",
                   "obs_normalization": True},
    }
