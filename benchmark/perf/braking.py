"""`shieldbench perf braking`: shielded decisions per second, real-time ratio, and the PyBullet peer.

Ours: `BrakingShield.filter` (candidate mapping, candidate + braking rollout for every world, distances of all
samples, decision) on states an agent meets: random collision-free starts driven by random actions through the
shield. The peer does the same check the thesis' way: a PyBullet DIRECT client with the robots' meshes
(pybullet_data's KUKA iiwa), the table as a box, and `getClosestPoints` per checked pair at every sample of the
same rollouts, one world after another on one CPU core.
"""

from __future__ import annotations

import dataclasses
import itertools
import time

import numpy as np
import warp as wp

import scenes
from benchmark.perf.timing import seconds_per_call
from shields.braking import BrakingShield


@dataclasses.dataclass
class Row:
    worlds: int
    decisions_per_s: float  # shielded decisions (worlds x calls) per second
    seconds_per_call: float
    real_time_ratio: float  # computation per decision over the 0.1 s of trajectory it produces (per world)


def _states(scene, shield, rng, warmup_steps: int = 10):
    """Setpoints after a few random shielded steps from collision-free starts (so rollouts are non-trivial)."""
    q = scene.sample_poses()
    qd, qdd = wp.zeros_like(q), wp.zeros_like(q)
    shield.reset(q, qd, qdd)
    for _ in range(warmup_steps):
        action = wp.array(rng.uniform(-1, 1, q.shape).astype(np.float32), device=scene.device)
        decision = shield.filter((q, qd, qdd), action)
        q, qd, qdd = shield.kinematic.step(q, qd, qdd, decision.qdd_next)
    return q, qd, qdd


def run(scene_name: str, worlds=(1, 64, 4096), device: str = "cpu", min_seconds: float = 1.0, seed: int = 0,
        **shield_options):
    rng = np.random.default_rng(seed)
    rows = []
    for w in worlds:
        scene = scenes.make(scene_name, num_worlds=w, device=device, fidelity="kinematic", seed=seed)
        shield = BrakingShield(scene, **shield_options)
        q, qd, qdd = _states(scene, shield, rng)
        actions = [wp.array(rng.uniform(-1, 1, q.shape).astype(np.float32), device=device) for _ in range(4)]
        calls = itertools.count()
        per_call = seconds_per_call(lambda: shield.filter((q, qd, qdd), actions[next(calls) % 4]), min_seconds)
        rows.append(Row(w, w / per_call, per_call, per_call / w / shield.dt))
    return rows


def pybullet_peer(scene_name: str, decisions: int = 20, seed: int = 0, **shield_options) -> dict | None:
    """Seconds per decision of the thesis-style check in PyBullet, on the same rollouts as ours; None if
    pybullet is not installed or the scene has no iiwa model there."""
    try:
        import pybullet as pb
        import pybullet_data
    except ImportError:
        return None
    scene = scenes.make(scene_name, num_worlds=decisions, device="cpu", fidelity="kinematic", seed=seed)
    if any(a.robot.name != "iiwa7" for a in scene.agents) or scene.floors:
        return None
    shield = BrakingShield(scene, **shield_options)
    rng = np.random.default_rng(seed)
    q, qd, qdd = _states(scene, shield, rng)
    action = wp.array(rng.uniform(-1, 1, q.shape).astype(np.float32))
    shield.filter((q, qd, qdd), action)
    roll = shield.last
    samples = roll.q.numpy()  # (decisions, S, J)
    steps_used = np.minimum(np.round(roll.braking_time.numpy() / shield.dt).astype(int) + 1, shield.steps)

    client = pb.connect(pb.DIRECT)
    try:
        pb.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=client)
        bodies = []
        for agent in scene.agents:
            x, y, z = agent.placement.position
            orn = pb.getQuaternionFromEuler([0.0, 0.0, agent.placement.yaw])
            bodies.append(pb.loadURDF("kuka_iiwa/model.urdf", [x, y, z], orn, useFixedBase=True,
                                      physicsClientId=client))
        obstacles = []
        for box in scene.boxes:
            shape = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=box.half_extents, physicsClientId=client)
            obstacles.append(pb.createMultiBody(0.0, shape, basePosition=box.center,
                                                baseOrientation=pb.getQuaternionFromEuler([0, 0, box.yaw]),
                                                physicsClientId=client))
        # our pair lists, in PyBullet's body/link numbering (iiwa_link_k is link k - 1, the base is -1)
        owner, names = scene.capsules.owner, scene.capsules.names
        link = [int(n.rsplit("_", 1)[1]) - 1 for n in names]
        link_pairs = [(bodies[owner[i]], link[i], bodies[owner[j]], link[j]) for i, j in scene.pairs.capsule_capsule]
        box_pairs = [(bodies[owner[i]], link[i], obstacles[b], -1) for i, b in scene.pairs.capsule_box]
        pairs = link_pairs + box_pairs
        per_robot = [a.joints for a in scene.agents]
        start = time.perf_counter()
        for d in range(decisions):
            for s in range(steps_used[d] * shield.checks_per_step):
                for body, cols in zip(bodies, per_robot):
                    for k, value in enumerate(samples[d, s, cols]):
                        pb.resetJointState(body, k, float(value), physicsClientId=client)
                for a, la, b, lb in pairs:
                    pb.getClosestPoints(a, b, shield.safety_distance, la, lb, physicsClientId=client)
        elapsed = time.perf_counter() - start
    finally:
        pb.disconnect(client)
    return {"seconds_per_decision": elapsed / decisions, "pairs": len(pairs),
            "mean_samples": float(np.mean(steps_used * shield.checks_per_step))}
