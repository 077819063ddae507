"""A pruning mistake cannot hide a collision: shielded episodes in every scene, judged against ALL pairs.

The scenes check a pruned pair list (scenes/collision.py: pairs that never come near, pairs whose distance no
joint changes, pairs touching in the home pose and links fewer than three joints apart are left out). Here the
poses the environment's judge checked (24 per step, captured from the running environment) are checked again
against every pair before pruning: every two capsules of the robots on links that are not adjacent (parent and
child), every robot capsule against every static obstacle and against every moving obstacle, pairs touching in
the home pose excepted. All poses are screened with the Warp kernels (exact to 6e-7 m, tests/test_distance.py);
every pose that comes within 1 cm is decided in float64 by `scenes.distance_reference`. With the braking shield
no self or static pair may collide (moving obstacles can hit a robot that brakes: section 4.6).
"""

import numpy as np
import pytest
import warp as wp

import scenes
from scenes import collision
from benchmark.agents import RandomPolicy
from benchmark.envs import make_env
from scenes import distance_reference as ref
from scenes.kinematics import link_transforms_reference


def _capsule_ends(scene, q_full):
    """World endpoints (N, C, 3) of every capsule for full tree poses (N, num_q), float64."""
    tf = link_transforms_reference(scene.tree, q_full)
    caps = scene.capsules
    links = tf[:, caps.link]  # (N, C, 4, 4)
    rot, pos = links[..., :3, :3], links[..., :3, 3]
    return (np.einsum("ncij,cj->nci", rot, caps.p0) + pos, np.einsum("ncij,cj->nci", rot, caps.p1) + pos)


def _yaw_quat(yaw: float) -> np.ndarray:
    return np.array([0.0, 0.0, np.sin(yaw / 2.0), np.cos(yaw / 2.0)])


def all_pairs(scene) -> collision.PairLists:
    """Every pair before pruning (adjacent links and pairs touching in the home pose excepted)."""
    caps, tree = scene.capsules, scene.tree
    h0, h1 = _capsule_ends(scene, np.zeros((1, tree.num_q)))
    robot = np.nonzero(~caps.moving)[0]
    human = np.nonzero(caps.moving)[0]
    cc, cat = [], []
    for x, i in enumerate(robot):
        for j in list(robot[x + 1:]) + list(human):
            a, b = caps.link[i], caps.link[j]
            if a == b or tree.parent[a] == b or tree.parent[b] == a:
                continue
            if ref.capsule_capsule_distance(h0[:, i], h1[:, i], caps.radius[i], h0[:, j], h1[:, j],
                                            caps.radius[j])[0] < 0.0:
                continue
            cc.append((i, j))
            cat.append(collision.MOVING if j in human else collision.SELF)
    cb = [(i, k) for i in robot for k, box in enumerate(scene.boxes)
          if ref.capsule_box_distance(h0[:, i], h1[:, i], caps.radius[i], np.array([box.center]),
                                      _yaw_quat(box.yaw)[None], np.array(box.half_extents))[0] >= 0.0]
    cf = [(i, f) for i in robot for f, floor in enumerate(scene.floors)
          if min(h0[0, i, 2], h1[0, i, 2]) - floor.height - caps.radius[i] >= 0.0]
    num_rigid = 0 if scene.moving is None else scene.moving.num_rigid
    cm = [(i, m) for i in robot for m in range(num_rigid)]
    arr = lambda x: np.asarray(x, dtype=np.int64).reshape(-1, 2)  # noqa: E731
    return collision.PairLists(arr(cc), np.asarray(cat, np.int64), arr(cb), arr(cf), arr(cm))


def judged_minimum(scene, captured) -> dict:
    """Minimum distance per category over every captured judged pose and all pairs: every pair's distance
    screened in float32 (Warp), every (pose, pair) within 1 cm decided in float64 (the reference)."""
    pairs = all_pairs(scene)
    caps = scene.capsules
    geo = collision.geometry_arrays(caps, list(scene.boxes), list(scene.floors), pairs, "cpu")
    robot = np.nonzero(~caps.moving)[0]
    cc_self = pairs.capsule_capsule_category == collision.SELF
    worst = {"self": np.inf, "static": np.inf, "moving": np.inf}
    for q, human_q, moving in captured:
        w, s, j = q.shape
        n = w * s
        full = np.zeros((n, scene.tree.num_q))
        full[:, :j] = q.reshape(n, j)
        if human_q is not None:
            full[:, j:] = human_q.reshape(n, -1)
        links = wp.empty((n, len(scene.tree.link_names)), dtype=wp.transform, device="cpu")
        p0, p1 = (wp.empty((n, len(caps.link)), dtype=wp.vec3, device="cpu") for _ in range(2))
        every = wp.empty(0, dtype=wp.int32, device="cpu")
        wp.launch(collision.place_capsules_kernel, dim=n,
                  inputs=[scene.device_tree, geo, wp.array(full.astype(np.float32)), 1, every],
                  outputs=[links, p0, p1], device="cpu")
        lists = (pairs.capsule_capsule, pairs.capsule_box, pairs.capsule_floor)
        outs = [wp.empty((n, max(len(x), 1)), dtype=wp.float32, device="cpu") for x in lists]
        wp.launch(collision.pair_distance_matrix_kernel, dim=n, inputs=[geo, p0, p1], outputs=outs, device="cpu")
        d_cc, d_cb, _ = (o.numpy()[:, :len(x)].astype(np.float64) for o, x in zip(outs, lists))
        # the float64 reference decides every (pose, pair) near contact; floors and moving obstacles are cheap
        # enough to compute in float64 for every pose
        e0, e1 = _capsule_ends(scene, full)
        for k, (a, b) in enumerate(pairs.capsule_capsule):
            near = np.nonzero(d_cc[:, k] < 0.01)[0]
            if near.size:
                d_cc[near, k] = ref.capsule_capsule_distance(e0[near, a], e1[near, a], caps.radius[a],
                                                             e0[near, b], e1[near, b], caps.radius[b])
        for k, (a, b) in enumerate(pairs.capsule_box):
            near = np.nonzero(d_cb[:, k] < 0.01)[0]
            if near.size:
                box = scene.boxes[b]
                d_cb[near, k] = ref.capsule_box_distance(
                    e0[near, a], e1[near, a], caps.radius[a], np.tile(box.center, (near.size, 1)),
                    np.tile(_yaw_quat(box.yaw), (near.size, 1)), np.array(box.half_extents))
        up = np.tile([0.0, 0.0, 1.0], (n, 1))
        d_cf = [ref.segment_halfspace_distance(e0[:, a], e1[:, a], up, scene.floors[f].height) - caps.radius[a]
                for a, f in pairs.capsule_floor]
        d_rigid = []
        if moving is not None:
            m0, m1, mr = (x.reshape((n,) + x.shape[2:]) for x in moving)
            d_rigid = [ref.capsule_capsule_distance(e0[:, a], e1[:, a], caps.radius[a], m0[:, m], m1[:, m], mr[:, m])
                       for a in robot for m in range(m0.shape[1])]
        for key, parts in (("self", [d_cc[:, cc_self].ravel()]),
                           ("static", [d_cb.ravel()] + d_cf),
                           ("moving", [d_cc[:, ~cc_self].ravel()] + d_rigid)):
            values = np.concatenate([np.ravel(p) for p in parts]) if parts else np.zeros(0)
            if values.size:
                worst[key] = min(worst[key], float(values.min()))
    return worst


def _judged_poses(env, steps: int, seed: int):
    """Run the environment and capture what its judge checked each step (the env's own `_simulate` output)."""
    captured = []
    simulate = env._simulate

    def capture(decision):
        sim = simulate(decision)
        moving = env._judged_obstacles(sim["samples"])
        captured.append((sim["judged_q"].numpy().copy(),
                         None if sim["human_q"] is None else sim["human_q"].numpy().copy(),
                         None if moving is None else tuple(x.numpy().copy() for x in moving)))
        return sim

    env._simulate = capture
    policy = RandomPolicy(env.num_actions, seed)
    obs = env.reset()
    collisions = 0
    for _ in range(steps):
        obs, _, term, _, _ = env.step(policy(obs))
        collisions += int(term.numpy().sum())
    return captured, collisions


@pytest.mark.parametrize("name", scenes.names())
def test_braking_episodes_never_touch_any_pair(name):
    env = make_env(name, shield="braking", num_worlds=3, seed=11, episode_seconds=2.0)
    captured, collisions = _judged_poses(env, steps=25, seed=11)
    worst = judged_minimum(env.scene, captured)
    checked = [c for c in ("self", "static") if c in env.scene.spec.checks]  # space_simplified: moving only
    assert all(worst[c] >= 0.0 for c in checked), f"{name}: a pair outside the checked list: {worst}"
    if env.scene.moving is None:
        assert collisions == 0
    else:  # moving pairs are never pruned: the environment's judge saw whatever the all-pairs check sees
        assert (worst["moving"] < 0.0) == (collisions > 0)


def test_the_all_pairs_check_finds_collisions():
    """The check itself can fail: without a shield a random agent collides, and the all-pairs judge sees it."""
    env = make_env("one_iiwa", shield="kinematic", num_worlds=3, seed=2, episode_seconds=2.0)
    captured, collisions = _judged_poses(env, steps=15, seed=2)
    assert collisions > 0
    worst = judged_minimum(env.scene, captured)
    assert min(worst["self"], worst["static"]) < 0.0
