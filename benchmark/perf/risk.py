"""`shieldbench perf risk`: the risk shield's cost (thesis Table 5.4): computation time over trajectory time, per
world, of one decision of a random task agent behind the risk shield (the obstacles' observation and, for B2b,
their forecast one step ahead, the mapping's next state, the network, the backup policy's action, eq. 5.2) plus
the environment's own step, per scene, variant and world count; the learned-backup shield at N = 20 (Table 4.10)
and the kinematic mapping alone are measured in the same run as peers.

real_time_ratio = seconds per decision / (dt x worlds); the thesis' Table 5.4 gives 8.6-18.6 % for one world on
one CPU core (an i9-9900K), its Table 4.10 235-474 % for the background rollouts at N = 20.
"""

from __future__ import annotations

import dataclasses
import itertools

import torch

from benchmark.envs import make_env
from benchmark.perf.timing import seconds_per_call

# what is measured: a risk variant, or a peer ("learned_backup": N = 20; "kinematic": the mapping only)
PEERS = ("kinematic", "learned_backup")


@dataclasses.dataclass
class Row:
    scene: str
    method: str  # a risk variant (A, B1, B2a, B2b) or a peer
    worlds: int
    seconds_per_decision: float
    real_time_ratio: float  # per world


def _env(scene: str, method: str, worlds: int, device: str):
    if method == "kinematic":
        return make_env(scene, shield="kinematic", num_worlds=worlds, device=device, episode_seconds=1e4)
    if method == "learned_backup":
        return make_env(scene, shield="learned_backup", num_worlds=worlds, device=device, episode_seconds=1e4,
                        shield_options={"horizon": 20})
    return make_env(scene, shield="risk", num_worlds=worlds, device=device, episode_seconds=1e4,
                    shield_options={"variant": method, "threshold": 0.5})


def run(scene: str, methods=("A", "B1", "B2a", "B2b", *PEERS), worlds=(1,), device: str = "cpu",
        min_seconds: float = 1.0) -> list[Row]:
    rows = []
    for method, w in itertools.product(methods, worlds):
        env = _env(scene, method, w, device)
        env.keep_finished = False
        tdev = "cuda" if env.device.is_cuda else "cpu"
        gen = torch.Generator(device=tdev).manual_seed(0)
        actions = [torch.rand((w, env.num_actions), generator=gen, device=tdev) * 2 - 1 for _ in range(4)]
        calls = itertools.count()
        t = seconds_per_call(lambda: env.step(actions[next(calls) % 4]), min_seconds)
        rows.append(Row(scene, method, w, t, t / (env.dt * w)))
    return rows
