"""`shieldbench perf env`: environment steps per second, without and with policy inference (Isaac Lab style).

"step": world-steps per second with actions drawn in advance; "+inference": with an MLP policy (2 x 128, torch)
computing the actions from the observations on the same device. Episodes reset automatically inside the timed
loop, as in training.
"""

from __future__ import annotations

import dataclasses
import time

import torch
import warp as wp

import scenes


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
        env = scenes.make_env(scene, task=task, shield=shield, num_worlds=w, device=device, fidelity=fidelity)
        tdev = "cuda" if env.device.is_cuda else "cpu"
        obs = env.reset()
        policy = _policy(env.observation_size, env.num_actions, tdev)
        actions = [torch.rand((w, env.num_actions), device=tdev) * 2 - 1 for _ in range(4)]

        def timed(step) -> float:
            step(0)
            wp.synchronize()
            n, start = 0, time.perf_counter()
            while True:
                step(n)
                n += 1
                wp.synchronize()
                elapsed = time.perf_counter() - start
                if elapsed >= min_seconds and n >= 3:
                    return w * n / elapsed

        plain = timed(lambda n: env.step(actions[n % 4]))
        state = {"obs": obs}

        def with_policy(n):
            with torch.no_grad():
                a = policy(wp.to_torch(state["obs"]))
            state["obs"] = env.step(a)[0]

        rows.append(Row(w, plain, timed(with_policy)))
    return rows
