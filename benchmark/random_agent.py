"""Random-agent episodes through a shield (thesis Tables 4.2, 4.4, 4.5): collisions, closest distance, adjustment
rate, torque violations.

All worlds run their episodes in lockstep (8 s = 80 decisions by default) from random collision-free poses at
rest; a world that collides stops counting until the next round. Collisions are judged on the setpoints at
`FINE_SAMPLES` points per decision step (much finer than the shield's own checks), so a collision between the
shield's samples would be seen; torques are the inverse dynamics of those setpoints.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import warp as wp

import scenes
from benchmark.envs.config import EnvConfig
from scenes.scene import POSE_MARGIN_MOVING, SAFETY_DISTANCE
from shields.braking import BrakingShield
from shields.kinematic import KinematicShield

FINE_SAMPLES = EnvConfig.judge_samples  # the environments' judge: 24 per 0.1 s step, the thesis' 240 Hz


@dataclasses.dataclass
class Stats:
    scene: str
    shield: str
    episodes: int
    collision_rate: dict  # share of episodes with a collision, per category
    any_collision_rate: float
    closest_distance: float  # m, over all episodes (fine setpoints)
    mean_closest_distance: float  # m, mean over episodes of each episode's closest distance
    adjustment_rate: float
    torque_violation_rate: float | None
    seconds_per_decision: float  # wall time per decision step of all worlds together


def run(scene_name: str, shield: str = "braking", episodes: int = 16, worlds: int = 16, seconds: float = 8.0,
        dt: float = 0.1, seed: int = 0, torque_scale: float | None = None, torque_check: bool = False,
        device: str = "cpu", progress=None, policy: str = "random", judge_samples: int = FINE_SAMPLES,
        **shield_options) -> Stats:
    """`shield`: "braking" or "kinematic" (the kinematic mapping alone, no collision avoidance).
    `torque_scale`: judge torque violations against torque_scale x tau_max (None: no torque figures).
    `policy`: "random" (uniform actions) or "bang_bang" (benchmark.agents.BangBangPolicy, an adversary);
    `judge_samples`: setpoint poses judged per decision step (default the environments' 24)."""
    if shield not in ("braking", "kinematic"):
        raise ValueError(f"shield must be 'braking' or 'kinematic', got {shield!r}")
    if policy not in ("random", "bang_bang"):
        raise ValueError(f"policy must be 'random' or 'bang_bang', got {policy!r}")
    if not (isinstance(judge_samples, int) and judge_samples >= 1):
        raise ValueError(f"judge_samples must be a positive integer, got {judge_samples!r}")
    rounds = -(-episodes // worlds)
    scene = scenes.make(scene_name, num_worlds=worlds, device=device, fidelity="kinematic", seed=seed)
    kin = KinematicShield(scene.limits, dt, device=device, dtype=np.float32)
    braking = BrakingShield(scene, dt=dt, torque_check=torque_check,
                            torque_scale=1.0 if torque_scale is None else torque_scale, **shield_options) \
        if shield == "braking" else None
    dynamics = None
    if torque_scale is not None:
        from scenes.dynamics import InverseDynamics

        dynamics = InverseDynamics(scene.model, device=device)
        tau_max = scene.limits.torque_max * torque_scale
    human = None
    if scene.moving is not None and not scene.moving.autonomous:
        from benchmark.agents import HumanReachAgent

        human = HumanReachAgent(scene.moving, dt, seed=scene.seed)
    rng = np.random.default_rng(seed)
    adversary = None
    if policy == "bang_bang":
        from benchmark.agents import BangBangPolicy

        adversary = BangBangPolicy(scene.num_joints, seed)
    steps = int(round(seconds / dt))
    collided = np.zeros((rounds * worlds, 3), bool)
    closest = np.full(rounds * worlds, np.inf)
    torque_bad = np.zeros(rounds * worlds, bool)
    adjusted_count = np.zeros(rounds * worlds)
    decisions = np.zeros(rounds * worlds)
    wall = 0.0
    for r in range(rounds):
        rows = slice(r * worlds, (r + 1) * worlds)
        if scene.moving is not None:
            scene.moving.reset()
        if human is not None:
            human.reset()
        q = _start_poses(scene, braking, seed * 7919 + r)
        qd, qdd = wp.zeros_like(q), wp.zeros_like(q)
        if braking is not None:
            braking.reset(q, qd, qdd)
        alive = np.ones(worlds, bool)
        for k in range(steps):
            drawn = rng.uniform(-1.0, 1.0, (worlds, scene.num_joints)).astype(np.float32) if adversary is None \
                else adversary(np.zeros((worlds, 1)))
            action = wp.array(drawn, device=device)
            start = time.perf_counter()
            if braking is None:
                qdd_next = kin.next_acceleration(action, q, qd, qdd)
                adjusted = np.zeros(worlds)
            else:
                decision = braking.filter((q, qd, qdd), action)
                qdd_next = decision.qdd_next
                adjusted = decision.adjusted.numpy()
            wp.synchronize()
            wall += time.perf_counter() - start
            fine_q, fine_qd, fine_qdd = kin.interpolate(q, qd, qdd, qdd_next, judge_samples)
            if human is not None:
                human.step(dt)
            elif scene.moving is not None:
                scene.moving.step(dt)
            d = scene.distances(fine_q).distance.numpy()  # moving obstacles where they are after the step
            hit = (d < 0.0).any(axis=1) & alive[:, None]
            collided[rows] |= hit
            closest[rows] = np.where(alive, np.minimum(closest[rows], d.min(axis=(1, 2))), closest[rows])
            if dynamics is not None:
                tau = dynamics.torques(fine_q, fine_qd, fine_qdd).numpy()
                torque_bad[rows] |= alive & (np.abs(tau) > tau_max).any(axis=(1, 2))
            adjusted_count[rows] += adjusted * alive
            decisions[rows] += alive
            alive &= ~hit.any(axis=1)
            q, qd, qdd = kin.step(q, qd, qdd, qdd_next)
            if progress is not None:
                progress(r * steps + k + 1, rounds * steps)
    n = episodes
    any_hit = collided[:n].any(axis=1)
    return Stats(scene_name, shield, n, {c: float(collided[:n, i].mean()) for i, c in enumerate(scenes.CATEGORIES)},
                 float(any_hit.mean()), float(closest[:n].min()), float(closest[:n].mean()),
                 float(adjusted_count[:n].sum() / decisions[:n].sum()),
                 None if dynamics is None else float(torque_bad[:n].mean()), wall / (rounds * steps))


def _start_poses(scene, braking, seed: int, attempts: int = 50) -> wp.array:
    """Collision-free start poses (margins to the moving obstacles too) that the braking shield, if any, accepts
    (e.g. the torque to stand still within a reduced torque limit); refused worlds draw again."""
    min_moving = None if scene.moving is None else SAFETY_DISTANCE + POSE_MARGIN_MOVING
    q = scene.sample_poses(seed=seed, min_moving=min_moving).numpy()
    pending = np.arange(scene.num_worlds)
    for attempt in range(attempts):
        if braking is not None:
            pending = pending[~braking.accepts_start(q, pending)]
        else:
            pending = pending[:0]
        if pending.size == 0:
            return wp.array(q, device=scene.device)
        fresh = scene.sample_poses(worlds=pending, seed=seed + 104729 * (attempt + 1), min_moving=min_moving).numpy()
        q[pending] = fresh[pending]
    raise RuntimeError(f"{scene.name}: the braking shield refused {attempts} start poses of world {int(pending[0])}")

