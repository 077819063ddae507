"""`shieldbench perf kinematic`: joint-bounds per second of the kinematic shield, klimits as the peer.

The states are those an RL agent meets: snapshots of iiwa7 trajectories driven by uniform random actions through
the shield itself (so a realistic share of them sits at velocity and position limits, where the bounds cost
most). The same states go to klimits (the thesis' own Cython implementation, one thread, one 7-joint call per
state), measured in the same run.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import warp as wp

import robots
from benchmark.perf.timing import seconds_per_call
from shields.kinematic import KinematicShield


@dataclasses.dataclass
class Row:
    worlds: int
    joint_bounds_per_s: float
    seconds_per_call: float
    ratio_to_klimits: float | None


def trajectory_states(limits, dt: float, count: int, seed: int = 0):
    """`count` states (p, v, a), each of shape (count, J), sampled along random-action trajectories."""
    rng = np.random.default_rng(seed)
    shield = KinematicShield(limits, dt, dtype=np.float64)
    worlds = min(count, 512)
    q = qd = qdd = np.zeros((worlds, limits.num_joints))
    snaps = []
    steps_between = max(1, int(round(0.2 / dt)))
    k = 0
    while sum(s[0].shape[0] for s in snaps) < count:
        qdd_next = shield.next_acceleration(rng.uniform(-1, 1, q.shape), q, qd, qdd)
        q, qd, qdd = shield.step(q, qd, qdd, qdd_next)
        k += 1
        if k % steps_between == 0 and k * dt >= 0.5:
            snaps.append((q.copy(), qd.copy(), qdd.copy()))
    return tuple(np.concatenate([s[i] for s in snaps])[:count] for i in range(3))


def klimits_rate(limits, states, dt: float, calls: int = 3000) -> float | None:
    """klimits joint-bounds per second on one thread, or None if klimits is not installed."""
    try:
        import klimits
    except ImportError:
        return None
    pairs = lambda lo, hi: np.stack([lo, hi], axis=1).tolist()  # noqa: E731
    peer = klimits.PosVelJerkLimitation(
        time_step=dt, pos_limits=pairs(limits.position_min, limits.position_max),
        vel_limits=pairs(limits.velocity_min, limits.velocity_max),
        acc_limits=pairs(limits.acceleration_min, limits.acceleration_max),
        jerk_limits=pairs(limits.jerk_min, limits.jerk_max), acceleration_after_max_vel_limit_factor=0.0001,
        normalize_acc_range=False, num_threads=1)
    p, v, a = states
    n = min(calls, p.shape[0])
    start = time.perf_counter()
    for i in range(n):
        peer.calculate_valid_acceleration_range(p[i], v[i], a[i], time_step_counter=i)
    return n * limits.num_joints / (time.perf_counter() - start)


def run(worlds=(1, 64, 4096, 65536), device: str = "cpu", dt: float = 0.1, dtype=np.float32,
        min_seconds: float = 0.5, peer: bool = True):
    """Measure; returns (rows, klimits joint-bounds/s or None)."""
    limits = robots.joint_limits("iiwa7").for_time_step(dt)
    base = trajectory_states(limits, dt, min(max(worlds), 16384))
    peer_rate = klimits_rate(limits, base, dt) if peer else None
    shield = KinematicShield(limits, dt, device=device, dtype=dtype)
    rows = []
    for w in worlds:
        reps = -(-w // base[0].shape[0])
        p, v, a = (wp.array(np.tile(x, (reps, 1))[:w].astype(dtype), device=device) for x in base)
        seconds = seconds_per_call(lambda: shield.bounds(p, v, a), min_seconds)
        rate = w * limits.num_joints / seconds
        rows.append(Row(w, rate, seconds, None if peer_rate is None else rate / peer_rate))
    return rows, peer_rate
