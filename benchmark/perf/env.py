"""`shieldbench perf env`: environment steps per second, without and with policy inference (Isaac Lab style).

"step": world-steps per second with actions drawn in advance; "+inference": with an MLP policy (2 x 128, torch)
computing the actions from the observations on the same device. Episodes reset automatically inside the timed
loop, as in training.
"""

from __future__ import annotations

import dataclasses
import itertools

import torch
import warp as wp

from benchmark.envs import make_env
from benchmark.perf.timing import seconds_per_call


@dataclasses.dataclass
class Row:
    worlds: int
    steps_per_s: float
    steps_per_s_with_inference: float


def _policy(obs_size: int, actions: int, device) -> torch.nn.Module:
    torch.manual_seed(0)
    return torch.nn.Sequential(torch.nn.Linear(obs_size, 128), torch.nn.ELU(), torch.nn.Linear(128, 128),
                               torch.nn.ELU(), torch.nn.Linear(128, actions), torch.nn.Tanh()).to(device)


def run(scene: str, shield: str, worlds=(1, 64, 4096), device: str = "cpu", min_seconds: float = 1.0,
        task: str = "reach", fidelity: str = "kinematic"):
    rows = []
    for w in worlds:
        env = make_env(scene, task=task, shield=shield, num_worlds=w, device=device, fidelity=fidelity)
        tdev = "cuda" if env.device.is_cuda else "cpu"
        obs = env.reset()
        policy = _policy(env.observation_size, env.num_actions, tdev)
        actions = [torch.rand((w, env.num_actions), device=tdev) * 2 - 1 for _ in range(4)]

        calls = itertools.count()
        plain = w / seconds_per_call(lambda: env.step(actions[next(calls) % 4]), min_seconds)
        state = {"obs": obs}

        def with_policy():
            with torch.no_grad():
                a = policy(wp.to_torch(state["obs"]))
            state["obs"] = env.step(a)[0]

        rows.append(Row(w, plain, w / seconds_per_call(with_policy, min_seconds)))
    return rows
