"""ARMAR-6's fitted capsules (robots/armar6/fit_capsules.py): mirror-symmetric between the arms, enclosing every
collision-mesh vertex, and no overlap of a pair that the distance checks leave out (scenes/collision.py) in any
accepted pose, unless the pair already touches in the home pose."""

from __future__ import annotations

import functools

import numpy as np
import pytest

import robots
import scenes
from robots.armar6 import fit_capsules as fit
from scenes import collision
from scenes.distance_reference import capsule_capsule_distance, segment_segment_distance
from scenes.kinematics import link_transforms_reference

POSES = 2000
SEED = 20240611


@functools.cache
def spec():
    return robots.load("armar6")


@functools.cache
def mirror():
    path = spec().description_path
    return fit.mirror_map(path, fit.link_points(path))


@functools.cache
def scene():
    return scenes.make("armar6", num_worlds=1, fidelity="kinematic")


def _ends(capsules):
    return sorted((tuple(np.round(sorted([c.p0, c.p1]), 6).ravel()), round(c.radius, 6)) for c in capsules)


def test_left_and_right_capsules_are_mirror_images_in_their_link_frames():
    s, m = spec(), mirror()
    assert len(m.links) == 10  # arm_cla .. arm_t8, hand_fixed: every left-arm link with a mesh
    for left, tf in m.links.items():
        right = fit.image_name(left)
        mirrored = [fit.mirrored_capsule(c, tf, right) for c in s.capsules_of(left)]
        image = s.capsules_of(right)
        assert len(mirrored) == len(image), left
        for (ends_m, r_m), (ends_i, r_i) in zip(_ends(mirrored), _ends(image)):
            assert np.allclose(ends_m, ends_i, atol=1e-4) and abs(r_m - r_i) <= 1e-4, (left, right)


def test_the_mirror_map_reflects_the_whole_arm_through_the_torso_plane():
    """Independent of the fit: reflected through the plane between the clavicles, the left arm's capsules at q are
    the right arm's at the mirrored joint positions (so the link maps are the URDF's, not a guess)."""
    s, m, sc = spec(), mirror(), scene()
    tree, names = sc.tree, list(sc.limits.names)
    assert m.parent == "torso" and np.allclose(m.plane[:3, :3], np.diag([-1.0, 1.0, 1.0]))
    rng = np.random.default_rng(SEED)
    low, high = sc.position_range()
    q = rng.uniform(low, high, (50, sc.num_joints))
    q_image = q.copy()
    for joint, (sign, offset) in m.joints.items():
        q_image[:, names.index(f"armar6/{fit.image_name(joint)}")] = sign * q[:, names.index(f"armar6/{joint}")] \
            + offset
    tf, tf_image = link_transforms_reference(tree, q), link_transforms_reference(tree, q_image)
    torso = tree.index("armar6/torso")
    for left in m.links:
        right = fit.image_name(left)
        for capsule, image in zip(sorted(s.capsules_of(left), key=lambda c: c.volume),
                                  sorted(s.capsules_of(right), key=lambda c: c.volume)):
            for side_tf, link, c in ((tf, left, capsule), (tf_image, right, image)):
                local = np.linalg.inv(side_tf[:, torso]) @ side_tf[:, tree.index(f"armar6/{link}")]
                ends = np.stack([local[:, :3, :3] @ np.asarray(p) + local[:, :3, 3] for p in (c.p0, c.p1)], 1)
                if link == left:
                    mirrored = ends @ m.plane[:3, :3].T + m.plane[:3, 3]
                else:
                    same = np.abs(mirrored - ends).max(axis=(1, 2))
                    swapped = np.abs(mirrored[:, ::-1] - ends).max(axis=(1, 2))
                    assert np.minimum(same, swapped).max() < 1e-4, (left, right)


def test_every_collision_mesh_vertex_lies_inside_its_links_capsules():
    s = spec()
    vertices = fit.link_vertices(s.description_path)
    assert len(vertices) == 25
    for link, v in vertices.items():
        inside = np.min([c.signed_distance(v) for c in s.capsules_of(link)], axis=0)
        assert inside.max() <= 1e-6, (link, inside.max())


def _left_out(sc):
    """Capsule pairs of the robot on different, non-adjacent links that the scene does not check."""
    tree, caps = sc.tree, sc.capsules
    checked = {tuple(sorted(map(int, p))) for p, c in zip(sc.pairs.capsule_capsule, sc.pairs.capsule_capsule_category)
               if c == collision.SELF}
    robot = np.nonzero(~caps.moving)[0]
    pairs = []
    for k, i in enumerate(robot):
        for j in robot[k + 1:]:
            a, b = caps.link[i], caps.link[j]
            if a != b and tree.parent[a] != b and tree.parent[b] != a and (int(i), int(j)) not in checked:
                pairs.append((int(i), int(j)))
    return np.asarray(pairs)


def _pair_distances(sc, q, pairs):
    tf = link_transforms_reference(sc.tree, q)[:, sc.capsules.link]
    p0 = np.einsum("nkij,kj->nki", tf[..., :3, :3], sc.capsules.p0) + tf[..., :3, 3]
    p1 = np.einsum("nkij,kj->nki", tf[..., :3, :3], sc.capsules.p1) + tf[..., :3, 3]
    i, j = pairs[:, 0], pairs[:, 1]
    n = len(q)
    d = capsule_capsule_distance(p0[:, i].reshape(-1, 3), p1[:, i].reshape(-1, 3), np.tile(sc.capsules.radius[i], n),
                                 p0[:, j].reshape(-1, 3), p1[:, j].reshape(-1, 3), np.tile(sc.capsules.radius[j], n))
    return d.reshape(n, len(pairs))


def test_no_left_out_pair_overlaps_in_accepted_poses_unless_it_touches_at_home():
    sc = scene()
    pairs = _left_out(sc)
    tree = sc.tree
    joints_apart = [collision.joints_apart(tree, sc.capsules.link[i], sc.capsules.link[j]) for i, j in pairs]
    # the wrist pairs (forearm - hand, two joints apart) are among them on both sides
    names = {(sc.capsules.names[i], sc.capsules.names[j]) for i, j in pairs}
    for side in ("r0", "r1"):
        assert (f"armar6/arm_t67_{side}", f"armar6/hand_fixed_{side}") in names
    assert min(joints_apart) == 0 and any(k < collision.MIN_JOINTS_APART for k in joints_apart)
    low, high = sc.position_range()
    home = _pair_distances(sc, np.clip(0.0, low, high)[None], pairs)[0]
    q = sc.sample_poses(count=POSES, seed=SEED).numpy().astype(np.float64)
    worst = _pair_distances(sc, q, pairs).min(axis=0)
    overlapping = [(sc.capsules.names[i], sc.capsules.names[j], round(float(w), 4))
                   for (i, j), h, w in zip(pairs, home, worst) if h >= 0.0 and w < 0.0]
    assert not overlapping


def test_no_left_out_pair_overlaps_anywhere_in_its_joints_range_unless_it_touches_at_home():
    """The fit's own check, over the whole range of the (at most two) joints between such links."""
    s = spec()
    kinematics = fit.Kinematics(s.description_path)
    pairs = fit.left_out_pairs(kinematics, list(s.capsules))
    assert len(pairs) > 40
    assert not [(a.link, b.link, worst) for a, b, home, worst in pairs if home >= 0.0 and worst < 0.0]
    wrist = [worst for a, b, _, worst in pairs if {a.link, b.link} in ({"arm_t67_r0", "hand_fixed_r0"},
                                                                       {"arm_t67_r1", "hand_fixed_r1"})]
    assert len(wrist) == 4 and min(wrist) >= fit.CLEARANCE - 1e-6
    # ...and mirror-symmetric: the two wrists' worst distances agree
    assert sorted(wrist[:2]) == pytest.approx(sorted(wrist[2:]), abs=1e-6)


def test_the_fits_segment_distance_matches_the_reference():
    rng = np.random.default_rng(SEED)
    p0, p1, q0, q1 = (rng.normal(size=(3000, 3)) for _ in range(4))
    q1[:500] = q0[:500] + (p1[:500] - p0[:500]) * rng.uniform(-2.0, 2.0, (500, 1))  # parallel
    p1[500:700] = p0[500:700]  # a point
    assert np.allclose(fit.segment_distances(p0, p1, q0, q1), segment_segment_distance(p0, p1, q0, q1), atol=1e-9)
