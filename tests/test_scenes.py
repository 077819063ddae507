"""Scenes: they build, their FK matches Newton's, their distances match coal, their obstacles behave."""

import coal
import newton
import numpy as np
import pytest
import warp as wp
from scipy.spatial.transform import Rotation

import scenes
from scenes import catalog, collision
from scenes.kinematics import link_transforms_reference

STATIC_SCENES = ("one_iiwa", "two_iiwas", "three_iiwas", "armar6")
ALL_SCENES = STATIC_SCENES + ("space", "ball", "human")


@pytest.fixture(scope="module")
def built():
    return {}


def _scene(built, name, worlds=4, seed=0):
    key = (name, worlds, seed)
    if key not in built:
        built[key] = scenes.make(name, num_worlds=worlds, fidelity="kinematic", seed=seed)
    return built[key]


@pytest.mark.parametrize("name", ALL_SCENES)
@pytest.mark.parametrize("worlds", [1, 4])
def test_every_scene_builds(built, name, worlds):
    s = _scene(built, name, worlds)
    assert s.model.world_count == worlds
    assert s.model.joint_dof_count == worlds * s.num_joints
    counts = s.pair_counts()
    assert counts["self"] + counts["static"] + counts["moving"] > 0
    if name in ("space", "ball", "human"):
        assert counts["moving"] > 0
    print(f"\n{name}: pairs {counts}, thesis {s.spec.thesis}")


def test_pair_counts_follow_the_scene():
    s = scenes.make("armar6", fidelity="kinematic")
    assert s.pair_counts()["obstacle_link"] == 2  # the two hands vs the floor, as in Table 4.1
    one = scenes.make("one_iiwa", fidelity="kinematic").pair_counts()
    two = scenes.make("two_iiwas", fidelity="kinematic").pair_counts()
    three = scenes.make("three_iiwas", fidelity="kinematic").pair_counts()
    assert one["link_link"] < two["link_link"] < three["link_link"]  # robots add pairs between them
    assert one["obstacle_link"] > two["obstacle_link"] / 2  # the monitor and the walls add obstacle pairs


@pytest.mark.parametrize("name", ["two_iiwas", "armar6"])
def test_fk_matches_newton(built, name):
    s = _scene(built, name, worlds=3)
    rng = np.random.default_rng(1)
    low, high = s.position_range()
    q = rng.uniform(low, high, (3, s.num_joints))
    state = s.model.state()
    newton.eval_fk(s.model, wp.array(q.reshape(-1).astype(np.float32), device=s.device),
                   wp.zeros(s.model.joint_dof_count, dtype=wp.float32, device=s.device), state)
    body = state.body_q.numpy().reshape(3, -1, 7)
    ours = link_transforms_reference(s.tree, q)
    labels = s.model.body_label[: body.shape[1]]
    # Newton numbers the bodies of a world robot by robot; match each robot's block to our links by name
    offset = 0
    for agent in s.agents:
        count = sum(1 for n in s.tree.link_names if n.startswith(agent.name + "/"))
        for b in range(offset, offset + count):
            link = s.tree.index(f"{agent.name}/{labels[b].split('/', 1)[1]}")
            np.testing.assert_allclose(body[:, b, :3], ours[:, link, :3, 3], atol=2e-5)
            rot = Rotation.from_quat(body[:, b, 3:]).as_matrix()
            np.testing.assert_allclose(rot, ours[:, link, :3, :3], atol=2e-5)
        offset += count
    assert offset == body.shape[1]


def _coal_capsule(p0, p1, radius):
    axis = p1 - p0
    length = float(np.linalg.norm(axis))
    tf = coal.Transform3s()
    if length > 1e-12:
        z = axis / length
        rot = Rotation.align_vectors([z], [[0.0, 0.0, 1.0]])[0].as_matrix()
        tf.setRotation(rot)
    tf.setTranslation(0.5 * (p0 + p1))
    return coal.Capsule(float(radius), length), tf


def _coal_distance(shape_a, tf_a, shape_b, tf_b):
    result = coal.DistanceResult()
    return coal.distance(shape_a, tf_a, shape_b, tf_b, coal.DistanceRequest(), result)


@pytest.mark.parametrize("name", ["one_iiwa", "three_iiwas", "armar6", "space"])
def test_distances_match_coal(built, name):
    """Every pair of the scene's lists on random poses: the kernel's per-category minimum equals coal's."""
    s = _scene(built, name, worlds=4)
    rng = np.random.default_rng(2)
    low, high = s.position_range()
    q = rng.uniform(low, high, (4, 5, s.num_joints)).astype(np.float32)
    d = s.distances(q).numpy()
    p0, p1 = (x.numpy().astype(np.float64) for x in s.capsule_positions(q))
    radius = s.capsules.radius
    moving = s.moving.rigid_capsules_now(5) if s.moving is not None and s.moving.num_rigid else None
    checked = 0
    for w in range(4):
        for k in range(5):
            best = {c: np.inf for c in collision.CATEGORIES}
            for (i, j), cat in zip(s.pairs.capsule_capsule, s.pairs.capsule_capsule_category):
                a = _coal_capsule(p0[w, k, i], p1[w, k, i], radius[i])
                b = _coal_capsule(p0[w, k, j], p1[w, k, j], radius[j])
                best[collision.CATEGORIES[cat]] = min(best[collision.CATEGORIES[cat]], _coal_distance(*a, *b))
            for i, bx in s.pairs.capsule_box:
                box = s.boxes[bx]
                tf = coal.Transform3s()
                tf.setRotation(catalog.box_rotation(box))
                tf.setTranslation(np.array(box.center))
                a = _coal_capsule(p0[w, k, i], p1[w, k, i], radius[i])
                best["static"] = min(best["static"], _coal_distance(*a, coal.Box(*(2 * np.array(box.half_extents))),
                                                                    tf))
            for i, f in s.pairs.capsule_floor:
                a = _coal_capsule(p0[w, k, i], p1[w, k, i], radius[i])
                plane = coal.Halfspace(np.array([0.0, 0.0, 1.0]), s.floors[f].height)  # solid: z <= height
                best["static"] = min(best["static"], _coal_distance(*a, plane, coal.Transform3s()))
            if moving is not None:
                m0, m1, mr = (x.numpy() for x in moving)
                for i, m in s.pairs.capsule_moving:
                    a = _coal_capsule(p0[w, k, i], p1[w, k, i], radius[i])
                    b = _coal_capsule(m0[w, k, m].astype(float), m1[w, k, m].astype(float), mr[w, k, m])
                    best["moving"] = min(best["moving"], _coal_distance(*a, *b))
            for cat in collision.CATEGORIES:
                if np.isfinite(best[cat]):
                    ours = d[cat][w, k]
                    if best[cat] > 0 or ours > 0:  # separated: exact; penetrating: same sign
                        assert ours == pytest.approx(best[cat], abs=1e-5), (name, cat, w, k)
                    checked += 1
    assert checked > 0


def test_distance_sees_a_collision(built):
    """A pose with the arm bent down through the table gives a negative static distance."""
    s = _scene(built, "one_iiwa", worlds=1)
    q = np.zeros((1, 7), np.float32)
    q[0, 1] = 1.6  # shoulder forward, nearly horizontal
    q[0, 3] = 1.9  # elbow folded down
    assert s.distances(q).numpy()["static"][0, 0] < 0.0


@pytest.mark.parametrize("name", STATIC_SCENES)
def test_sampled_poses_are_collision_free_with_margins(built, name):
    s = _scene(built, name, worlds=4)
    q = s.sample_poses()
    d = s.distances(q).numpy()
    assert np.all(d["self"] >= 0.05 - 1e-6) and np.all(d["static"] >= 0.10 - 1e-6)
    low, high = s.position_range()
    qn = q.numpy()
    assert np.all(qn >= low - 1e-6) and np.all(qn <= high + 1e-6)
    assert len({tuple(np.round(r, 4)) for r in qn}) == 4  # different poses per world


def test_sampling_some_worlds_leaves_the_others_alone(built):
    """Rows outside `worlds` are zero and cost nothing; the chosen rows get the poses a full draw gives them."""
    s = _scene(built, "two_iiwas", worlds=6)
    full = s.sample_poses(seed=11).numpy()
    some = s.sample_poses(worlds=[1, 4], seed=11).numpy()
    np.testing.assert_array_equal(some[[1, 4]], full[[1, 4]])
    assert not some[[0, 2, 3, 5]].any() and some[[1, 4]].any(axis=1).all()


def test_moving_obstacles_are_seeded(built):
    for name in ("space", "ball", "human"):
        a = scenes.make(name, num_worlds=3, fidelity="kinematic", seed=5)
        b = scenes.make(name, num_worlds=3, fidelity="kinematic", seed=5)
        c = scenes.make(name, num_worlds=3, fidelity="kinematic", seed=6)
        for s in (a, b, c):
            s.moving.reset()
            mover = _mover(s)
            for _ in range(12):
                mover(0.1)
        oa, ob, oc = (s.moving.observation().numpy() for s in (a, b, c))
        np.testing.assert_array_equal(oa, ob)
        assert not np.allclose(oa, oc)
        assert not np.allclose(oa[0], oa[1])  # worlds differ from each other


def test_space_orbits_are_periodic_and_known_ahead(built):
    s = _scene(built, "space", worlds=2)
    s.moving.reset()
    p_now, _, _ = (x.numpy() for x in s.moving.rigid_capsules_at([0.0, 5.0, 1.0]))
    np.testing.assert_allclose(p_now[:, 0], p_now[:, 1], atol=1e-5)  # period 5 s
    for _ in range(10):
        s.moving.step(0.1)
    p_later, _, _ = (x.numpy() for x in s.moving.rigid_capsules_at([0.0]))
    np.testing.assert_allclose(p_later[:, 0], p_now[:, 2], atol=1e-5)  # the prediction was right
    centre = np.array([-0.1, 0.0, 0.8])
    r = np.linalg.norm(p_now[:, 0, 1] - centre, axis=-1)  # the asteroid stays on its ellipse (semi-axes .75, .8)
    assert np.all((r > 0.74) & (r < 0.81))


def test_ball_would_hit_the_aimed_point(built):
    s = _scene(built, "ball", worlds=8)
    s.moving.reset()
    start, velocity, aim, flight = (x.numpy().copy() for x in (s.moving.start, s.moving.velocity, s.moving.aim,
                                                        s.moving.flight))
    t = flight[:, None]
    hit = start + velocity * t - np.array([0.0, 0.0, 0.5 * 9.81]) * t**2
    np.testing.assert_allclose(hit, aim, atol=1e-4)
    np.testing.assert_allclose(np.linalg.norm(velocity, axis=1), 6.0, rtol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(start - np.array([0.0, 0.0, 0.5]), axis=1), 2.5, rtol=1e-5)
    # a new ball once it has missed
    for _ in range(int(np.max(flight) / 0.1) + 5):
        s.moving.step(0.1)
    assert not np.allclose(s.moving.start.numpy(), start)


def _mover(scene):
    """What advances the scene's moving obstacles by dt: themselves, or (the human) the human agent."""
    if scene.moving.autonomous:
        return scene.moving.step
    from benchmark.agents import HumanReachAgent

    agent = HumanReachAgent(scene.moving, 0.1, seed=scene.seed)
    agent.reset()
    return agent.step


def test_human_moves_within_its_limits(built):
    s = _scene(built, "human", worlds=4)
    s.moving.reset()
    assert not s.moving.autonomous  # the scene holds the body; an agent moves it
    lim = s.human.robot.limits
    step = _mover(s)
    qs = []
    for _ in range(40):
        step(0.1)
        qs.append(s.moving.q.numpy())
        assert np.all(np.abs(s.moving.qd.numpy()) <= lim.velocity_max + 1e-4)
    qs = np.array(qs)
    assert np.all(qs >= lim.position_min - 1e-4) and np.all(qs <= lim.position_max + 1e-4)
    assert np.ptp(qs, axis=0).max() > 0.5  # it really moves


def test_bad_names_and_world_counts():
    with pytest.raises(ValueError, match="unknown scene 'kitchen'; valid scenes: one_iiwa"):
        scenes.make("kitchen")
    with pytest.raises(ValueError, match="num_worlds must be a positive integer"):
        scenes.make("one_iiwa", num_worlds=0)
    with pytest.raises(ValueError, match="fidelity must be one of"):
        scenes.make("one_iiwa", fidelity="fast")
    s = scenes.make("one_iiwa", fidelity="kinematic")
    with pytest.raises(ValueError, match=r"q: expected shape \(W, S, 7\)"):
        s.distances(np.zeros((2, 6), np.float32))


@pytest.mark.parametrize("name", ["ball", "human", "one_iiwa"])
def test_the_reported_pair_attains_the_reported_distance(built, name):
    """Every category's pair number decodes (PairLists.pair_capsules, the kernel's numbering: capsule-capsule,
    capsule-box, capsule-floor, capsule-moving) to capsules whose own distance, from the float64 reference, is the
    reported minimum; the rigid moving pairs are numbered after all the others."""
    from scenes import distance_reference as ref

    s = _scene(built, name, worlds=8, seed=2)
    if s.moving is not None:
        s.moving.reset()
    rng = np.random.default_rng(11)
    low, high = s.position_range()
    q = rng.uniform(low, high, (8, 6, s.num_joints)).astype(np.float32)
    moving = None if s.moving is None or not s.moving.num_rigid else s.moving.rigid_capsules_at(np.linspace(0, 0.5, 6))
    d = s.distances(q, moving=moving).numpy()
    p0, p1 = (x.numpy() for x in s.capsule_positions(q))
    pairs, n_cc = s.pairs, len(s.pairs.capsule_capsule)
    n_before_moving = n_cc + len(pairs.capsule_box) + len(pairs.capsule_floor)
    def capsule_gap(a0, a1, ra, b0, b1, rb):  # one pair through the vectorised reference
        return ref.capsule_capsule_distance(*(np.asarray(x, np.float64)[None] for x in (a0, a1, ra, b0, b1, rb)))[0]

    checked = 0
    for w in range(8):
        for i in range(6):
            for c, name_c in enumerate(collision.CATEGORIES):
                k = int(d[f"{name_c}_pair"][w, i])
                if k < 0:
                    continue
                caps = pairs.pair_capsules(k)
                assert caps, (name_c, k)
                if name_c == "moving" and k >= n_before_moving:  # a ball: rigid, its capsule given per pose
                    m0, m1, mr = (x.numpy()[w, i, 0] for x in moving)
                    a = caps[0]
                    got = capsule_gap(p0[w, i, a], p1[w, i, a], s.capsules.radius[a], m0, m1, mr)
                    np.testing.assert_allclose(got, d["moving"][w, i], atol=2e-5)
                    checked += 1
                elif k < n_cc:
                    a, b = caps
                    got = capsule_gap(p0[w, i, a], p1[w, i, a], s.capsules.radius[a], p0[w, i, b], p1[w, i, b],
                                      s.capsules.radius[b])
                    np.testing.assert_allclose(got, d[name_c][w, i], atol=2e-5)
                    checked += 1
    assert checked >= 8 * 6
