"""`shieldbench perf learned-backup`: the learned-backup shield's cost (Table 4.10): computation time over
trajectory time, per world, of one decision of a random task agent behind the shield (the forecast of the moving
obstacles, the candidate step and N backup steps, the distances of every checked pose, the choice) plus the
environment's own step, per scene, horizon N and world count.

real_time_ratio = seconds per decision / (dt x worlds): under 1 is faster than real time for every world at once;
the thesis' Table 4.10 gives 235 / 239 / 474 % for one world on one CPU core (space / ball / human, N = 20).

`inference`: the backup policy's network as its TorchScript module ("torch") or in Warp kernels ("warp";
`benchmark.agents.backup`), one row each. With several, each is measured `repeats` times in turn (A, B, A, B, ...:
on a shared CPU the load drifts), each measurement at least `min_seconds`; a row gives the median and the range.
`rollout`: the shield's N + 1 steps as a Python loop of batched launches ("loop") or in one launch ("fused",
`shields.learned_backup`), one row each; with several inferences and rollouts every combination is a row, all
measured in turn.
`run_inference`: the backup policy's inference alone (`BackupPolicy(...)`), torch and warp in turn.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import torch

from benchmark.agents.backup import check_inference
from benchmark.envs import make_env
from benchmark.perf.timing import seconds_per_call
from shields.learned_backup import ROLLOUTS


@dataclasses.dataclass
class Row:
    scene: str
    horizon: int
    worlds: int
    seconds_per_decision: float  # the median over the repeats
    real_time_ratio: float  # per world
    inference: str = "torch"
    repeats: int = 1
    seconds_min: float = 0.0  # the fastest and slowest repeat
    seconds_max: float = 0.0
    samples: list = dataclasses.field(default_factory=list)  # every repeat's seconds per decision, in order
    rollout: str = "fused"


def check_rollout(rollout: str) -> str:
    if rollout not in ROLLOUTS:
        raise ValueError(f"unknown rollout {rollout!r}; valid: {', '.join(ROLLOUTS)}")
    return rollout


def run(scene: str, horizons=(20,), worlds=(1,), device: str = "cpu", min_seconds: float = 1.0,
        policy: str | None = None, inference=("torch",), repeats: int = 1, rollout=("fused",)) -> list[Row]:
    for name in inference:
        check_inference(name)
    for name in rollout:
        check_rollout(name)
    rows = []
    for n, w in itertools.product(horizons, worlds):
        steps = {}
        for name in itertools.product(inference, rollout):
            options = {"horizon": n, "inference": name[0], "rollout": name[1]} | ({"policy": policy} if policy else {})
            env = make_env(scene, shield="learned_backup", num_worlds=w, device=device, episode_seconds=1e4,
                           shield_options=options)
            env.keep_finished = False
            tdev = "cuda" if env.device.is_cuda else "cpu"
            gen = torch.Generator(device=tdev).manual_seed(0)
            actions = [torch.rand((w, env.num_actions), generator=gen, device=tdev) * 2 - 1 for _ in range(4)]
            calls = itertools.count()
            steps[name] = (env, lambda env=env, actions=actions, calls=calls: env.step(actions[next(calls) % 4]))
        seconds = {name: [] for name in steps}
        for _ in range(max(1, repeats)):
            for name, (_, step) in steps.items():
                seconds[name].append(seconds_per_call(step, min_seconds))
        for name, (env, _) in steps.items():
            t = float(np.median(seconds[name]))
            rows.append(Row(scene, n, w, t, t / (env.dt * w), name[0], len(seconds[name]), min(seconds[name]),
                            max(seconds[name]), seconds[name], name[1]))
    return rows


@dataclasses.dataclass
class InferenceRow:
    scene: str
    worlds: int
    inference: str
    seconds_per_call: float  # the median over the repeats
    repeats: int
    seconds_min: float
    seconds_max: float
    samples: list  # every repeat's seconds per call, in order


def run_inference(scene: str, worlds=(1, 64, 1024), device: str = "cpu", min_seconds: float = 0.5,
                  inference=("torch", "warp"), repeats: int = 5, seed: int = 0) -> list[InferenceRow]:
    """The backup policy's inference alone (`BackupPolicy(q, qd, qdd, obstacles)`: observation, network, clamp),
    on random states within the limits, each inference measured `repeats` times in turn."""
    import warp as wp

    import scenes
    from benchmark.agents.backup import BackupPolicy, default_policy

    rows = []
    for w in worlds:
        sc = scenes.make(scene, num_worlds=w, device=device, fidelity="kinematic")
        lim, rng = sc.limits, np.random.default_rng(seed)
        lo = np.where(np.isfinite(lim.position_min), lim.position_min, -np.pi)
        hi = np.where(np.isfinite(lim.position_max), lim.position_max, np.pi)
        x = [rng.uniform(lo, hi, (w, len(lo))), rng.uniform(lim.velocity_min, lim.velocity_max, (w, len(lo))),
             rng.uniform(lim.acceleration_min, lim.acceleration_max, (w, len(lo))),
             rng.uniform(-1, 1, (w, sc.moving.observation_size))]
        args = [wp.array(a.astype(np.float32), device=sc.device) for a in x]
        calls = {name: (lambda p=BackupPolicy(default_policy(scene), sc, inference=check_inference(name)): p(*args))
                 for name in inference}
        seconds = {name: [] for name in inference}
        for _ in range(max(1, repeats)):
            for name, call in calls.items():
                seconds[name].append(seconds_per_call(call, min_seconds))
        for name, s in seconds.items():
            rows.append(InferenceRow(scene, w, name, float(np.median(s)), len(s), min(s), max(s), s))
    return rows


@dataclasses.dataclass
class RolloutRow:
    scene: str
    horizon: int
    worlds: int
    inference: str
    rollout: str
    seconds_per_call: float  # the median over the repeats
    repeats: int
    seconds_min: float
    seconds_max: float
    samples: list  # every repeat's seconds per call, in order


def run_rollout(scene: str, horizons=(20,), worlds=(1, 64), device: str = "cpu", min_seconds: float = 0.5,
                inference=("warp",), rollout=ROLLOUTS, repeats: int = 5, seed: int = 0) -> list[RolloutRow]:
    """The shield's background rollout alone (`LearnedBackupShield.rollout`: the N + 1 steps, the distances of
    every checked pose, the verdict), from one forecast and one state of random motion, each (inference,
    rollout) measured `repeats` times in turn."""
    import warp as wp

    from benchmark.envs.forecast import make_forecast

    for name in inference:
        check_inference(name)
    for name in rollout:
        check_rollout(name)
    rows = []
    for n, w in itertools.product(horizons, worlds):
        calls = {}
        for name in itertools.product(inference, rollout):
            env = make_env(scene, shield="learned_backup", num_worlds=w, device=device, seed=seed,
                           episode_seconds=1e4, shield_options={"horizon": n, "inference": name[0],
                                                                "rollout": name[1]})
            rng = np.random.default_rng(seed)
            for _ in range(3):  # into motion
                env.step(rng.uniform(-1, 1, (w, env.num_actions)).astype(np.float32))
            forecast = make_forecast(env, n + 1, env.shield.config.samples, True)
            state = (env.state.q, env.state.qd, env.state.qdd)
            action = wp.array(rng.uniform(-1, 1, (w, env.num_actions)).astype(np.float32), device=env.device)

            def call(shield=env.shield, forecast=forecast, state=state, action=action):
                shield.forecast = forecast
                return shield.rollout(state, action)

            calls[name] = call
        seconds = {name: [] for name in calls}
        for _ in range(max(1, repeats)):
            for name, call in calls.items():
                seconds[name].append(seconds_per_call(call, min_seconds))
        for name, s in seconds.items():
            rows.append(RolloutRow(scene, n, w, name[0], name[1], float(np.median(s)), len(s), min(s), max(s), s))
    return rows
