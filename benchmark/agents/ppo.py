"""`PPOPolicy`: a trained policy file (benchmark.training.policy_file) as an agent, `--policy ppo:PATH`."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import torch
import warp as wp

PREFIX = "ppo:"


def policy_path(name: str) -> Path | None:
    """The file of a policy name "ppo:PATH", None for the built-in policies."""
    return Path(name[len(PREFIX):]) if name.startswith(PREFIX) else None


def file_digest(path: Path) -> str:
    """SHA-1 of a policy file: what identifies a trained agent in a result's configuration hash."""
    return hashlib.sha1(Path(path).read_bytes()).hexdigest()


class PPOPolicy:
    """The policy's deterministic action for observations (W, obs_size), clipped to [-1, 1], on the
    environment's device (torch shares memory with the Warp arrays)."""

    def __init__(self, path, env):
        from benchmark.training import policy_file
        from scenes.arrays import share_torch_stream

        share_torch_stream(env.device)  # the policy reads the observations Warp writes: one stream, in order
        self.path = Path(path)
        self.device = "cpu" if not env.device.is_cuda else f"cuda:{env.device.ordinal}"
        self.module, self.meta = policy_file.load(self.path, self.device)
        policy_file.check_layout(self.meta, env.observation_layout, f"policy file {self.path}")
        self.num_actions = env.num_actions

    def __call__(self, obs):
        if isinstance(obs, wp.array):
            x = wp.to_torch(obs)
        else:
            x = torch.as_tensor(np.asarray(obs, np.float32), device=self.device)
        with torch.inference_mode():
            action = self.module(x).clamp(-1.0, 1.0).contiguous()
        return wp.from_torch(action)
