"""`shieldbench perf distance`: forward kinematics and pair distances of a scene, batched over worlds x samples.

Poses are uniform within the joint limits (each world checks S sample poses, as a braking rollout does); the
self and static pairs are checked (moving obstacles are left out, their pairs cost the same per pair). Three
figures per world count: FK evaluations (poses placed) per second, capsule pair evaluations per second (pairs
x poses through the minimum-distance kernel), and world-checks per second (worlds whose S poses are fully
checked, FK and all pairs, per second).
"""

from __future__ import annotations

import dataclasses
import numpy as np
import warp as wp

import scenes
from benchmark.perf.timing import seconds_per_call
from scenes import collision


@dataclasses.dataclass
class Row:
    worlds: int
    samples: int
    pairs: int
    fk_per_s: float
    pair_evaluations_per_s: float
    world_checks_per_s: float


def run(scene_name: str, worlds=(1, 64, 4096), samples: int = 30, device: str = "cpu", min_seconds: float = 0.5,
        seed: int = 0):
    scene = scenes.make(scene_name, num_worlds=1, device=device, fidelity="kinematic", seed=seed)
    if scene.tree.num_q != scene.num_joints:
        raise ValueError(f"perf distance: {scene_name} has a human; time a scene without one")
    rng = np.random.default_rng(seed)
    low, high = scene.position_range()
    counts = scene.pairs.counts()
    num_pairs = counts["self"] + counts["static"]  # moving obstacles are left out of this benchmark
    rows = []
    for w in worlds:
        q = wp.array(rng.uniform(low, high, (w, samples, scene.num_joints)).astype(np.float32), device=device)
        n = w * samples
        packed = q.reshape((n, scene.num_joints))  # no human in the static scenes: the tree's joints are the robots'
        links = wp.empty((n, len(scene.tree.link_names)), dtype=wp.transform, device=device)
        p0, p1 = (wp.empty((n, len(scene.capsules.link)), dtype=wp.vec3, device=device) for _ in range(2))
        m0 = wp.zeros((n, 1), dtype=wp.vec3, device=device)
        mr = wp.zeros((n, 1), dtype=wp.float32, device=device)
        dist = wp.empty((n, 3), dtype=wp.float32, device=device)
        pair = wp.empty((n, 3), dtype=wp.int32, device=device)
        geo = scene.device_geometry(include_moving=False)

        every = wp.empty(0, dtype=wp.int32, device=device)

        def fk():
            wp.launch(collision.place_capsules_kernel, dim=n, inputs=[scene.device_tree, scene.device_geometry(), packed, samples,
                                                                      every], outputs=[links, p0, p1], device=device)

        def pairs():
            wp.launch(collision.min_distances_kernel, dim=n, inputs=[geo, p0, p1, m0, m0, mr, samples, every],
                      outputs=[dist, pair], device=device)

        t_fk = seconds_per_call(fk, min_seconds)
        t_pairs = seconds_per_call(pairs, min_seconds)
        t_all = seconds_per_call(lambda: scene.distances(q, include_moving=False), min_seconds)
        rows.append(Row(w, samples, num_pairs, n / t_fk, n * num_pairs / t_pairs, w / t_all))
    return rows, scene.pair_counts()
