"""The backup task's "relative" observation (ours, not the thesis'; `EnvConfig.backup_observation`): beside the
thesis' state (section 4.6.1: the robot's joints and the obstacles' own part, for the ball its position and
velocity), for each of the robot's capsules the vector from the closest point of its axis to the closest point of
the nearest rigid moving obstacle's axis (world frame, m; "nearest": the least surface distance, radii
subtracted).

Why: the thesis' observation leaves the network to learn the robot's forward kinematics before it can tell
whether a ball already on its way will hit a link; the committed ball backup gets through the first throw of an
episode in 73 % of the starts, some constant corner action of the mapping in 90 %
(results/diagnostics/ball_dodge.txt). These vectors give it where each link is relative to the obstacle directly.
Measured: it does not help there. A ball backup trained with them (results/policies/ball-backup-relative-continue-s0)
learns the same curve and evaluates alike (results/thesis/table_4_7.md: 52 % collision-free episodes, 54 % without
them) and gets through the first throw in 71 %.

Computed from the poses' capsule endpoints (`scenes.Scene.capsule_positions`) and the rigid moving capsules
(`rigid_capsules_at` or a forecast's `capsules`), so the environment and the learned-backup shield's background
rollout (`benchmark.agents.backup.BackupPolicy`) build it alike. `relative_reference` is the float64 NumPy
reference (numerical minimisation, `scenes.distance_reference.minimise_convex`).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from scenes.distance import segment_segment_closest_points
from scenes.distance_reference import minimise_convex

wp.set_module_options({"enable_backward": False})

OBSERVATIONS = ("thesis", "relative")  # EnvConfig.backup_observation
BLOCK = "moving_relative"  # the observation block's name in a policy's layout


def robot_capsules(scene) -> np.ndarray:
    """Indices of the robots' capsules (the human's are moving obstacles, not the robot's)."""
    return np.flatnonzero(~np.asarray(scene.capsules.moving, bool)).astype(np.int32)


def check_scene(name: str) -> None:
    """A clear error unless scene `name` has rigid moving obstacles to point at (ball, space; the human's capsules
    move with its joints)."""
    from scenes.catalog import scene_spec
    from scenes.obstacles import NUM_RIGID

    if not NUM_RIGID.get(scene_spec(name).moving, 0):
        raise ValueError(f"backup_observation 'relative': the vectors to the rigid moving obstacles need a scene "
                         f"with them (ball, space), scene {name!r} has none")


@wp.kernel
def relative_kernel(p0: wp.array2d(dtype=wp.vec3), p1: wp.array2d(dtype=wp.vec3), radius: wp.array(dtype=wp.float32),
                    robot: wp.array(dtype=wp.int32), m0: wp.array3d(dtype=wp.vec3), m1: wp.array3d(dtype=wp.vec3),
                    mr: wp.array3d(dtype=wp.float32), sample: int, offset: int, out: wp.array2d(dtype=wp.float32)):
    """p0, p1 (W, C): every capsule's endpoints; m0, m1, mr (W, S, M): the rigid moving capsules at S times, of
    which `sample` is taken; columns offset + 3 k .. offset + 3 k + 2 of out get robot capsule k's vector."""
    w, k = wp.tid()
    c = robot[k]
    best = float(1.0e30)
    vec = wp.vec3(0.0, 0.0, 0.0)
    for m in range(m0.shape[2]):
        d, a, b = segment_segment_closest_points(p0[w, c], p1[w, c], m0[w, sample, m], m1[w, sample, m])
        surface = d - radius[c] - mr[w, sample, m]
        if surface < best:
            best = surface
            vec = b - a
    for i in range(3):
        out[w, offset + 3 * k + i] = vec[i]


class RelativeObservation:
    """Writes the block for poses q (W, J) of `scene` and the moving capsules (m0, m1, mr), each (W, S, M), at
    their time `sample`, into out (W, size) from column `offset`."""

    def __init__(self, scene):
        check_scene(scene.name)
        self.scene = scene
        self.robot = wp.array(robot_capsules(scene), dtype=wp.int32, device=scene.device)
        self.radius = wp.array(np.asarray(scene.capsules.radius, np.float32), dtype=wp.float32, device=scene.device)
        self.size = 3 * self.robot.shape[0]

    def write(self, q, capsules, out: wp.array, offset: int, sample: int = 0) -> None:
        W = q.shape[0]
        m0, m1, mr = capsules
        if m0.ndim != 3 or m0.shape[0] != W or not 0 <= sample < m0.shape[1]:
            raise ValueError(f"relative observation: moving capsules of shape {tuple(m0.shape)} (worlds, times, "
                             f"capsules) for {W} worlds at time index {sample}")
        p0, p1 = self.scene.capsule_positions(q, include_moving=False)  # (W, 1, C); the human stands aside
        C = p0.shape[2]
        wp.launch(relative_kernel, dim=(W, self.robot.shape[0]),
                  inputs=[p0.reshape((W, C)), p1.reshape((W, C)), self.radius, self.robot, m0, m1, mr, int(sample),
                          int(offset)],
                  outputs=[out], device=self.scene.device)


def relative_reference(p0, p1, radius, robot, m0, m1, mr) -> np.ndarray:
    """Float64 reference: p0, p1 (W, C, 3), radius (C,), robot (R,), m0, m1 (W, M, 3), mr (W, M) -> (W, 3 R)."""
    p0, p1, m0, m1 = (np.asarray(x, np.float64) for x in (p0, p1, m0, m1))
    W, R, M = p0.shape[0], len(robot), m0.shape[1]
    out = np.zeros((W, R, 3))
    best = np.full((W, R), np.inf)
    for m in range(M):
        for k, c in enumerate(robot):
            a0, a1, b0, b1 = p0[:, c], p1[:, c], m0[:, m], m1[:, m]

            def gap(s):  # distance of the robot axis' point P(s) to the obstacle's segment (convex in s)
                x = a0 + s[:, None] * (a1 - a0)
                return _point_segment(x, b0, b1)[0]

            dist, s = minimise_convex(gap, W)
            a = a0 + s[:, None] * (a1 - a0)
            b = _point_segment(a, b0, b1)[1]
            surface = dist - radius[c] - mr[:, m]
            take = surface < best[:, k]
            best[:, k] = np.where(take, surface, best[:, k])
            out[:, k] = np.where(take[:, None], b - a, out[:, k])
    return out.reshape(W, 3 * R)


def _point_segment(x, b0, b1):
    d = b1 - b0
    dd = np.einsum("ij,ij->i", d, d)
    t = np.clip(np.einsum("ij,ij->i", x - b0, d) / np.where(dd > 0.0, dd, 1.0), 0.0, 1.0)
    point = b0 + t[:, None] * d
    return np.linalg.norm(x - point, axis=1), point
