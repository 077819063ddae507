"""Velocity maximisation (thesis section 3.5.1, Table 3.1) with a scripted policy.

Each joint of the iiwa follows the upper trajectory (action +1) until it rests at p_max, then the lower one
(action -1) until it rests at p_min, and so on: the behaviour a trained agent converges to with the proposed
mapping. 1000 trajectories of 5 s from random feasible starts, at 240 Hz and 20 Hz. Figures: the mean of
|v| / v_max over joints and decision steps, the largest normalised |v| and |p| (in continuous time inside each
step) and the share of trajectories that violate a position or velocity limit, beside the thesis' values. The
optimal baseline is the time-optimal rest-to-rest oscillation between the limits (ruckig, if installed).
"""

from __future__ import annotations

import dataclasses

import numpy as np

import robots
from shields.kinematic import KinematicShield
from shields.kinematic import reference as ref

# Table 3.1 of the thesis: (optimal baseline, proposed mapping) mean velocity per decision frequency.
THESIS = {240: (0.92, 0.91), 20: (0.92, 0.88)}


@dataclasses.dataclass
class Result:
    frequency: int
    trajectories: int
    mean_velocity: float
    max_velocity: float
    max_position: float
    violation_rate: float
    optimal: float | None


def random_feasible_states(shield: KinematicShield, n: int, rng) -> tuple:
    lim = ref.Limits1D.from_joint_limits(shield.limits)
    shape = (n, shield.num_joints)
    p, v, a = (np.zeros(shape) for _ in range(3))
    todo = np.ones(shape, bool)
    while todo.any():
        cand = (rng.uniform(lim.p_min, lim.p_max, shape), rng.uniform(lim.v_min, lim.v_max, shape),
                rng.uniform(lim.a_min, lim.a_max, shape))
        ok = todo & ref.is_feasible(*cand, lim, shield.dt)
        for x, c in zip((p, v, a), cand):
            x[ok] = c[ok]
        todo &= ~ok
    return p, v, a


def optimal_mean_velocity(limits) -> float | None:
    """Mean |v| / v_max of the time-optimal rest-to-rest motion from p_min to p_max (ruckig), over joints."""
    try:
        import ruckig
    except ImportError:
        return None
    n = limits.num_joints
    otg, inp = ruckig.Ruckig(n), ruckig.InputParameter(n)
    inp.current_position, inp.target_position = list(limits.position_min), list(limits.position_max)
    inp.current_velocity = inp.current_acceleration = inp.target_velocity = inp.target_acceleration = [0.0] * n
    inp.max_velocity, inp.min_velocity = list(limits.velocity_max), list(limits.velocity_min)
    inp.max_acceleration, inp.min_acceleration = list(limits.acceleration_max), list(limits.acceleration_min)
    inp.max_jerk = list(limits.jerk_max)
    inp.synchronization = ruckig.Synchronization.No
    trajectory = ruckig.Trajectory(n)
    otg.calculate(inp, trajectory)
    durations = np.asarray(trajectory.independent_min_durations)
    distance = limits.position_max - limits.position_min
    return float(np.mean(distance / durations / limits.velocity_max))


class _Figures:
    """Table 3.1's figures accumulated step by step (float64): mean |v| / v_max after each step, the largest
    normalised |v| and |p| inside each step (continuous time), and which trajectories left a limit."""

    def __init__(self, lim: ref.Limits1D, shape: tuple, dt: float):
        self.lim, self.dt, self.steps = lim, dt, 0
        self.speed_sum, self.max_v, self.max_p = np.zeros(shape), np.zeros(shape), np.zeros(shape)
        self.half_p, self.mid_p = 0.5 * (lim.p_max - lim.p_min), 0.5 * (lim.p_max + lim.p_min)
        self.half_v, self.mid_v = 0.5 * (lim.v_max - lim.v_min), 0.5 * (lim.v_max + lim.v_min)

    def add_step(self, p, v, a, a1):
        p_lo, p_hi, v_lo, v_hi = ref.step_extremes(p, v, a, a1, self.dt)
        self.max_p = np.maximum(self.max_p, np.maximum(p_hi - self.mid_p, self.mid_p - p_lo) / self.half_p)
        self.max_v = np.maximum(self.max_v, np.maximum(v_hi - self.mid_v, self.mid_v - v_lo) / self.half_v)
        _, v1, _ = ref.step(p, v, a, a1, self.dt)
        self.speed_sum += np.abs(v1) / self.lim.v_max
        self.steps += 1

    def result(self, frequency: int, optimal: float | None) -> Result:
        violated = ((self.max_p > 1.0 + 1e-6) | (self.max_v > 1.0 + 1e-6)).any(axis=1)
        return Result(frequency, len(self.max_p), float(np.mean(self.speed_sum / self.steps)),
                      float(self.max_v.max()), float(self.max_p.max()), float(violated.mean()), optimal)


def run(frequency: int, trajectories: int = 1000, seconds: float = 5.0, seed: int = 0,
        progress=None) -> Result:
    dt = 1.0 / frequency
    shield = KinematicShield(robots.joint_limits("iiwa7"), dt, dtype=np.float64)
    lim = ref.Limits1D.from_joint_limits(shield.limits)
    rng = np.random.default_rng(seed)
    p, v, a = random_feasible_states(shield, trajectories, rng)
    direction = np.where(rng.uniform(size=p.shape) < 0.5, 1.0, -1.0)
    steps = int(round(seconds * frequency))
    tol = 1e-9
    figures = _Figures(lim, p.shape, dt)
    for k in range(steps):
        at_rest = (np.abs(v) <= tol * lim.v_max) & (np.abs(a) <= tol * lim.a_max)
        direction = np.where(at_rest & (direction > 0) & (p >= lim.p_max - tol * figures.half_p), -1.0, direction)
        direction = np.where(at_rest & (direction < 0) & (p <= lim.p_min + tol * figures.half_p), 1.0, direction)
        a1 = shield.next_acceleration(direction, p, v, a)
        figures.add_step(p, v, a, a1)
        p, v, a = shield.step(p, v, a, a1)
        if progress is not None:
            progress(k + 1, steps)
    return figures.result(frequency, optimal_mean_velocity(shield.limits))


# Table 3.1's trained rows (mapping, soft and hard penalties): mean velocity, max velocity, max position
# (normalised), violation rate (%).
THESIS_TRAINED = {240: {"kinematic": (0.91, 1.00, 1.00, 0.0), "penalty_soft": (0.51, 0.90, 1.25, 8.0),
                        "penalty_hard": (0.71, 1.56, 1.43, 52.7)},
                  20: {"kinematic": (0.88, 1.00, 1.00, 0.0), "penalty_soft": (0.44, 1.14, 0.93, 1.2),
                       "penalty_hard": (0.58, 1.69, 1.14, 41.5)}}


def run_policy(policy: str, frequency: int, shield: str, trajectories: int = 1000, seconds: float = 5.0,
               seed: int = 0, device: str = "cpu", progress=None) -> Result:
    """Table 3.1 for a trained agent (`policy`: "ppo:PATH", or "random"): `trajectories` worlds of the one_iiwa
    velocity task behind `shield` ("kinematic": the proposed mapping; "penalty_soft" / "penalty_hard": actions
    mapped onto [a_min, a_max], the penalty baselines), each one episode of `seconds` from the environment's start
    (at rest, a random collision-free pose). The same figures as `run`: mean |v| / v_max over joints and steps,
    largest normalised |v| and |p| in continuous time, share of trajectories violating a position or velocity
    limit (float64, from the executed setpoints)."""
    from benchmark.agents import make_policy
    from benchmark.envs import EnvConfig, make_env

    if isinstance(frequency, bool) or not (isinstance(frequency, int) and frequency >= 1):
        raise ValueError(f"frequency must be a positive integer (Hz), got {frequency!r}")
    dt = 1.0 / frequency
    env = make_env(EnvConfig(scene="one_iiwa", task="velocity", shield=shield, num_worlds=trajectories,
                             device=device, seed=seed, dt=dt, episode_seconds=seconds, judge_samples=1))
    lim = ref.Limits1D.from_joint_limits(env.scene.limits)
    agent = make_policy(policy, env, seed=seed)
    obs = env.observe()
    steps = int(round(seconds * frequency))
    figures = _Figures(lim, (trajectories, env.num_actions), dt)
    for k in range(steps):
        # the float64 figures need the executed setpoints on the host: an evaluation, not a training hot path
        p, v, a = (x.numpy().astype(np.float64) for x in (env.q, env.qd, env.qdd))
        obs, _, _, _, info = env.step(agent(obs))
        figures.add_step(p, v, a, info["qdd_next"].numpy().astype(np.float64))
        if progress is not None:
            progress(k + 1, steps)
    return figures.result(frequency, None)
