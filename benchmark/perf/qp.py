"""`shieldbench perf qp`: decisions per second of the QP safety layer (baselines/qp.py), the batched interior point
on the scene's device and, as the peer in the same run, the per-world daqp path (`solver="daqp"`: the same rows,
one qpsolvers/daqp call per world on the host, as the layer solved them before it was batched).

States: a random agent's episode behind the layer (so that dampers are active), recorded once per world count;
each solver filters the same recorded states in turn (`repeats` rounds: on a shared CPU the load drifts), each
measurement at least `min_seconds`. decisions/s = worlds / seconds per `filter` call (closest points, Jacobian
rows, the QPs and the choice, everything the layer does per decision).
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import warp as wp

from benchmark.perf.timing import seconds_per_call

SOLVERS = ("batched", "daqp")


@dataclasses.dataclass
class Row:
    scene: str
    worlds: int
    solver: str
    decisions_per_s: float  # the median over the repeats
    seconds_per_call: float
    seconds_min: float
    seconds_max: float
    active_rows: float  # mean constraint rows within the influence distance per world in the recorded states
    infeasible_share: float  # of the recorded decisions


def run(scene: str, worlds=(1, 64, 1024), device: str = "cpu", min_seconds: float = 0.5, repeats: int = 3,
        solvers=SOLVERS, states: int = 8, seed: int = 0) -> list[Row]:
    from baselines.qp import QPSafetyLayer
    from benchmark.agents import make_policy
    from benchmark.envs import make_env

    rows = []
    for w in worlds:
        env = make_env(scene, shield="qp", num_worlds=w, device=device, seed=seed, episode_seconds=1e4)
        env.keep_finished = False
        policy = make_policy("random", env, seed=seed)
        obs = env.reset()
        recorded = []
        for _ in range(10 + states):  # a few steps in, so that the arms are moving
            action = wp.array(np.asarray(policy(obs), np.float32), dtype=wp.float32, device=env.device)
            recorded.append(((wp.clone(env.state.q), wp.clone(env.state.qd), wp.clone(env.state.qdd)), action))
            obs, *_ = env.step(action)
        recorded = recorded[-states:]
        layers = {s: QPSafetyLayer(env.scene, dt=env.dt, solver=s) for s in solvers}
        active = float(np.mean([_active_rows(layers[solvers[0]], st, a) for st, a in recorded]))
        seconds = {s: [] for s in solvers}
        for _ in range(max(1, repeats)):
            for s, layer in layers.items():
                calls = itertools.count()
                seconds[s].append(seconds_per_call(
                    lambda layer=layer, calls=calls: layer.filter(*recorded[next(calls) % len(recorded)]),
                    min_seconds))
        for s, layer in layers.items():
            t = float(np.median(seconds[s]))
            rows.append(Row(scene, w, s, w / t, t, min(seconds[s]), max(seconds[s]), active,
                            _infeasible(layer, recorded)))
    return rows


def _active_rows(layer, state, action) -> float:
    q, qd, qdd = state
    desired, lo, hi = layer.kinematic.next_acceleration_and_bounds(action, q, qd, qdd)
    mask = layer.problem(q, qd, qdd, desired, lo, hi)[-1]
    return float(mask.sum(dim=1).double().mean())


def _infeasible(layer, recorded) -> float:
    total = sum(int(layer.filter(st, a).info["infeasible"].numpy().sum()) for st, a in recorded)
    return total / (len(recorded) * recorded[0][1].shape[0])
