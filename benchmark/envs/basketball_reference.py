"""Float64 NumPy reference of the basketball task's device kernels (benchmark/envs/basketball.py, thesis section 5.5):
the ballistic flight, the hoop's motion, the downward crossing of the hoop's plane, the reward terms of one step and
the tube's exit point and velocity. Written from the task's definition, not from the kernels, for the tests."""

from __future__ import annotations

import numpy as np

from benchmark.envs.basketball import BasketballSpec
from scenes.kinematics import link_transforms_reference


def ball_at(p0, v0, age, gravity: float) -> np.ndarray:
    """Positions (..., 3) of balls released at p0 with velocity v0 (..., 3), `age` (...) s later."""
    p0, v0, age = np.asarray(p0, float), np.asarray(v0, float), np.asarray(age, float)[..., None]
    out = p0 + v0 * age
    out[..., 2] -= 0.5 * gravity * age[..., 0] ** 2
    return out


def hoop_at(centre, radius, height, angle) -> np.ndarray:
    """The hoop's centre (..., 3) on its circle around `centre` (x, y) at `angle`."""
    radius, height, angle = (np.asarray(x, float) for x in (radius, height, angle))
    return np.stack([centre[0] + radius * np.cos(angle), centre[1] + radius * np.sin(angle),
                     np.broadcast_to(height, angle.shape)], axis=-1)


def crossing_age(p0, v0, height, gravity: float) -> np.ndarray:
    """The age at which a ball falls through z = height (the later root of z(a) = height), NaN if it never does."""
    p0, v0 = np.asarray(p0, float), np.asarray(v0, float)
    disc = v0[..., 2] ** 2 + 2 * gravity * (p0[..., 2] - height)
    with np.errstate(invalid="ignore"):
        return np.where(disc >= 0, (v0[..., 2] + np.sqrt(np.maximum(disc, 0))) / gravity, np.nan)


def flight_step(spec: BasketballSpec, centre, dt: float, samples: int, p0, v0, age, active, closest, radius,
                height, omega, angle) -> dict:
    """One decision step of the balls of W worlds (arrays (W, M, ...) and the hoops (W,)), as `flight_kernel`
    defines it. Returns the per-world reward terms (basket, aim), baskets, and the balls' and hoop's next state."""
    g = spec.gravity
    W, M = np.shape(active)
    s = dt * np.arange(samples + 1) / samples
    pos = ball_at(p0[:, :, None], v0[:, :, None], age[:, :, None] + s, g)  # (W, M, S, 3)
    hoop = hoop_at(centre, radius[:, None, None], height[:, None, None],
                   angle[:, None, None] + omega[:, None, None] * s)  # (W, 1, S, 3)
    best = np.minimum(closest, np.linalg.norm(pos - hoop, axis=-1).min(axis=-1))
    cross = crossing_age(p0, v0, height[:, None], g)
    inside = (cross > age) & (cross <= age + dt)
    at = np.where(inside, cross, age)
    ball = ball_at(p0, v0, at, g)
    ring = hoop_at(centre, radius[:, None], height[:, None], angle[:, None] + omega[:, None] * (at - age))
    offset = np.linalg.norm((ball - ring)[..., :2], axis=-1)
    best = np.where(inside, np.minimum(best, offset), best)
    hit = inside & (offset < spec.ring_radius) & (active != 0)
    a1 = age + dt
    z1 = ball_at(p0, v0, a1, g)[..., 2]
    vz1 = v0[..., 2] - g * a1
    ended = (active != 0) & (hit | (a1 >= spec.max_flight) | ((z1 < spec.landing_height) & (vz1 < 0)))
    aim = np.where(ended, spec.aim_weight * np.maximum(0.0, 1.0 - best / spec.aim_distance), 0.0).sum(axis=1)
    still = (active != 0) & ~ended
    next_angle = angle + omega * dt
    next_angle = np.where(next_angle > np.pi, next_angle - 2 * np.pi,
                          np.where(next_angle < -np.pi, next_angle + 2 * np.pi, next_angle))
    return {"basket": spec.basket_reward * hit.sum(axis=1), "aim": aim, "scored": hit.sum(axis=1),
            "hit": hit, "ended": ended, "active": still.astype(np.int32), "age": np.where(still, a1, age),
            "closest": np.where(still, best, closest), "angle": next_angle}


def tube(scene, spec: BasketballSpec, q, qd, step: float = 1e-6) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(exit point, axis, exit point velocity) of the tube for setpoints q, qd (N, J), float64 (the velocity by a
    central difference of the float64 forward kinematics along qd)."""
    q, qd = np.asarray(q, float), np.asarray(qd, float)
    link = scene.tree.index(f"{scene.agents[0].name}/{spec.tube_link}")
    pad = lambda x: np.concatenate([x, np.zeros((x.shape[0], scene.tree.num_q - x.shape[1]))], axis=1)  # noqa: E731

    def exit_point(x):
        tf = link_transforms_reference(scene.tree, pad(x))[:, link]
        return tf[:, :3, :3] @ np.asarray(spec.tube_exit) + tf[:, :3, 3], tf[:, :3, :3] @ np.asarray(spec.tube_axis)

    p, axis = exit_point(q)
    velocity = (exit_point(q + step * qd)[0] - exit_point(q - step * qd)[0]) / (2 * step)
    return p, axis, velocity
