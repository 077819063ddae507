"""`shieldbench perf learned-backup`: the learned-backup shield's cost (Table 4.10): computation time over
trajectory time, per world, of one decision of a random task agent behind the shield (the forecast of the moving
obstacles, the candidate step and N backup steps, the distances of every checked pose, the choice) plus the
environment's own step, per scene, horizon N and world count.

real_time_ratio = seconds per decision / (dt x worlds): under 1 is faster than real time for every world at once;
the thesis' Table 4.10 gives 235 / 239 / 474 % for one world on one CPU core (space / ball / human, N = 20).
"""

from __future__ import annotations

import dataclasses
import itertools

import torch

from benchmark.envs import make_env
from benchmark.perf.timing import seconds_per_call


@dataclasses.dataclass
class Row:
    scene: str
    horizon: int
    worlds: int
    seconds_per_decision: float
    real_time_ratio: float  # per world


def run(scene: str, horizons=(20,), worlds=(1,), device: str = "cpu", min_seconds: float = 1.0,
        policy: str | None = None) -> list[Row]:
    rows = []
    for n, w in itertools.product(horizons, worlds):
        options = {"horizon": n} | ({"policy": policy} if policy else {})
        env = make_env(scene, shield="learned_backup", num_worlds=w, device=device, episode_seconds=1e4,
                       shield_options=options)
        env.keep_finished = False
        tdev = "cuda" if env.device.is_cuda else "cpu"
        gen = torch.Generator(device=tdev).manual_seed(0)
        actions = [torch.rand((w, env.num_actions), generator=gen, device=tdev) * 2 - 1 for _ in range(4)]
        calls = itertools.count()
        seconds = seconds_per_call(lambda: env.step(actions[next(calls) % 4]), min_seconds)
        rows.append(Row(scene, n, w, seconds, seconds / (env.dt * w)))
    return rows
