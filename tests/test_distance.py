"""scenes.distance via scenes.primitives: Warp float32 against the float64 reference and coal; edge cases."""

import coal
import numpy as np
import pytest
import warp as wp

from scenes import distance as dist
from scenes import distance_reference as ref
from scenes import primitives as prim
from scenes.distance import ShapeKind
from scenes.primitives import Primitives

DEVICE = "cpu"
TOL = 1e-5  # m: the accuracy the braking shield needs
N_RANDOM = 4000  # pairs per kind of pair against the reference
N_COAL = 1000  # pairs per kind of pair against coal


# ---------------------------------------------------------------------------------------------------------------
# Random scenes: sizes as in the brief, placements that cover separated, near-contact and penetrating pairs
# ---------------------------------------------------------------------------------------------------------------

def _unit(rng, n):
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _directions(rng, n):
    """Random directions, a fifth of them along a world axis (zero components are a degenerate case)."""
    d = _unit(rng, n)
    axis = rng.random(n) < 0.2
    d[axis] = np.eye(3)[rng.integers(0, 3, axis.sum())] * rng.choice([-1.0, 1.0], (axis.sum(), 1))
    return d


def _capsules(rng, centres):
    n = len(centres)
    length = rng.uniform(0.0, 0.6, n)
    length[rng.random(n) < 0.1] = 0.0  # capsules that are spheres
    half = 0.5 * length[:, None] * _directions(rng, n)
    return Primitives.capsules(centres - half, centres + half, rng.uniform(0.02, 0.2, n))


def _spheres(rng, centres):
    return Primitives.spheres(centres, rng.uniform(0.02, 0.5, len(centres)))  # up to an asteroid


def _boxes(rng, n):
    quat = rng.normal(size=(n, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    quat[rng.random(n) < 0.2] = (0.0, 0.0, 0.0, 1.0)  # axis-aligned: segments along world axes are degenerate
    return Primitives.boxes(rng.uniform(-1.0, 1.0, (n, 3)), quat, rng.uniform(0.01, 0.8, (n, 3)))


def _halfspaces(rng, n):
    normal = _unit(rng, n)
    normal[rng.random(n) < 0.3] = (0.0, 0.0, 1.0)  # floors
    return Primitives.halfspaces(normal, rng.uniform(-1.0, 1.0, n))


def _float32(p: Primitives) -> Primitives:
    """The inputs rounded as the kernel sees them, so that the reference answers the same question."""
    def rounded(x):
        return x if x.dtype == np.int32 else x.astype(np.float32).astype(np.float64)
    return Primitives(*(rounded(getattr(p, f)) for f in ("kind", "p0", "p1", "quat", "half_extents", "radius")))


def _shift(p: Primitives, delta) -> Primitives:
    return Primitives(p.kind, p.p0 + delta, p.p1 + delta, p.quat, p.half_extents, p.radius)


def _to_near_contact(rng, a, b, fraction=0.3):
    """Move a fraction of the separated pairs to gaps in [-0.01, 0.01] m: translating A by -delta along the unit
    vector between the core closest points lowers the distance by exactly delta (convex cores)."""
    d, pa, pb = prim.pair_distances(a, b, DEVICE)
    gap = np.linalg.norm(pa - pb, axis=1)
    pick = (rng.random(len(d)) < fraction) & (d > 0.02) & (gap > 1e-3)
    target = rng.uniform(-0.01, 0.01, len(d))
    delta = np.where(pick, d - target, 0.0)[:, None] * (pa - pb) / np.maximum(gap, 1e-9)[:, None]
    return _shift(a, -delta)


def random_pairs(rng, kind_a, kind_b, n):
    """n pairs (A, B): B placed at random, A's centre at 0-2.5 m plus B's extent from B's."""
    if kind_b == "box":
        b = _boxes(rng, n)
        reach = np.linalg.norm(b.half_extents, axis=1)
    elif kind_b == "halfspace":
        b = _halfspaces(rng, n)
        reach = np.zeros(n)
    else:
        b = (_capsules if kind_b == "capsule" else _spheres)(rng, rng.uniform(-1.0, 1.0, (n, 3)))
        reach = np.linalg.norm(b.p1 - b.p0, axis=1) / 2 + b.radius
    if kind_b == "halfspace":  # above or slightly below the plane, anywhere along it
        centres = rng.uniform(-2.0, 2.0, (n, 3))
        centres -= b.p1 * np.einsum("ij,ij->i", centres - b.p0, b.p1)[:, None]  # onto the plane
        centres += b.p1 * rng.uniform(-0.3, 2.0, (n, 1))
    else:
        middle = (b.p0 + b.p1) / 2
        centres = middle + _unit(rng, n) * ((reach + rng.uniform(0.0, 2.5, n)) * rng.uniform(0.3, 1.0, n))[:, None]
    a = (_capsules if kind_a == "capsule" else _spheres)(rng, centres)
    a, b = _float32(a), _float32(b)
    return _float32(_to_near_contact(rng, a, b)), b


PAIR_KINDS = [
    ("capsule", "capsule"), ("sphere", "capsule"), ("sphere", "sphere"), ("capsule", "box"), ("sphere", "box"),
    ("capsule", "halfspace"), ("sphere", "halfspace"),
]


def _coverage(d):
    return dict(separated=np.mean(d > TOL), penetrating=np.mean(d < -TOL), near=np.mean(np.abs(d) < 0.01))


# ---------------------------------------------------------------------------------------------------------------
# Warp float32 against the float64 reference
# ---------------------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("kinds", PAIR_KINDS, ids=lambda k: "-".join(k))
def test_random_pairs_match_reference(kinds):
    """Measured (CPU): max |diff| 6e-7 m (sphere-box), 5e-7 m (capsule-box), < 4e-7 m elsewhere; 4000 pairs each."""
    rng = np.random.default_rng(sum(map(ord, "".join(kinds))))
    a, b = random_pairs(rng, *kinds, N_RANDOM)
    d_warp, _, _ = prim.pair_distances(a, b, DEVICE)
    d_ref = ref.pair_distances(a, b)
    cover = _coverage(d_ref)
    assert cover["separated"] > 0.4 and cover["penetrating"] > 0.03 and cover["near"] > 0.05, cover
    assert np.mean(d_ref > 1.0) > 0.05  # and far ones
    err = np.abs(d_warp - d_ref)
    assert err.max() <= TOL, f"max error {err.max():.3g} m at {np.argmax(err)}"
    np.testing.assert_array_equal(d_warp[d_ref > TOL] > 0.0, True)  # same sign: separated ...
    np.testing.assert_array_equal(d_warp[d_ref < -TOL] < 0.0, True)  # ... and penetrating


def test_flipped_pairs_give_the_same_answer():
    """Box or half-space first: the kernel swaps the sides, and the closest points with them."""
    rng = np.random.default_rng(7)
    a, b = random_pairs(rng, "capsule", "box", 500)
    c, h = random_pairs(rng, "sphere", "halfspace", 500)
    first, second = Primitives.concatenate([a, c]), Primitives.concatenate([b, h])
    d, pa, pb = prim.pair_distances(first, second, DEVICE)
    d_flipped, pa_flipped, pb_flipped = prim.pair_distances(second, first, DEVICE)
    np.testing.assert_array_equal(d_flipped, d)
    np.testing.assert_array_equal(pa_flipped, pb)
    np.testing.assert_array_equal(pb_flipped, pa)


def _rotate(axis, angle, v):
    """Rodrigues' rotation of vectors v (N, 3) about a unit axis (N, 3)."""
    cos, sin = np.cos(angle)[:, None], np.sin(angle)[:, None]
    return v * cos + np.cross(axis, v) * sin + axis * np.einsum("ij,ij->i", axis, v)[:, None] * (1 - cos)


def test_nearly_parallel_segments_match_reference():
    """Angles 1e-7 to 1e-1 rad, where the line-line closest point is ill-conditioned in float32, and the lines
    cross (seen along their common normal) inside both segments, so the minimum is interior: the end points
    alone would be up to 1e-3 m off. Measured: max error 1.3e-7 m."""
    rng = np.random.default_rng(11)
    n = 3000
    u = _unit(rng, n)
    w = _unit(rng, n)  # the common normal, perpendicular to u
    w -= u * np.einsum("ij,ij->i", w, u)[:, None]
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    length_p, length_q = rng.uniform(0.05, 0.6, n), rng.uniform(0.05, 0.6, n)
    p0 = rng.uniform(-1.0, 1.0, (n, 3))
    p1 = p0 + length_p[:, None] * u
    angle = 10.0 ** rng.uniform(-7, -1, n)
    v = _rotate(w, angle, u) * rng.choice([-1.0, 1.0], (n, 1))
    crossing = p0 + (rng.uniform(0.0, 1.0, n) * length_p)[:, None] * u + rng.uniform(0.0, 0.5, (n, 1)) * w
    q0 = crossing - (rng.uniform(0.0, 1.0, n) * length_q)[:, None] * v
    q1 = q0 + length_q[:, None] * v
    a = _float32(Primitives.capsules(p0, p1, 0.02))
    b = _float32(Primitives.capsules(q0, q1, 0.02))
    d_warp, _, _ = prim.pair_distances(a, b, DEVICE)
    d_ref = ref.pair_distances(a, b)
    assert np.mean(d_ref > 0.0) > 0.8
    assert np.abs(d_warp - d_ref).max() <= TOL


def test_segments_nearly_parallel_to_box_faces_match_reference():
    rng = np.random.default_rng(12)
    n = 3000
    b = _float32(_boxes(rng, n))
    rotation = ref.quat_to_matrix(b.quat)
    axis = rng.integers(0, 3, n)
    along = rotation[np.arange(n), :, (axis + 1) % 3]  # a box axis parallel to the face of `axis`
    tilt = rotation[np.arange(n), :, axis]
    slope = 10.0 ** rng.uniform(-7, -1, n) * rng.choice([-1.0, 1.0], n)
    slope[rng.random(n) < 0.3] = 0.0  # exactly parallel (in axis-aligned boxes: zero components)
    d = along + tilt * slope[:, None]
    height = b.half_extents[np.arange(n), axis] + rng.uniform(-0.05, 0.2, n)
    start = b.p0 + tilt * height[:, None] + (rotation @ rng.uniform(-0.3, 0.3, (n, 3, 1)))[..., 0]
    a = _float32(Primitives.capsules(start, start + rng.uniform(0.0, 0.6, (n, 1)) * d, 0.02))
    d_warp, _, _ = prim.pair_distances(a, b, DEVICE)
    d_ref = ref.pair_distances(a, b)
    cover = _coverage(d_ref)
    assert cover["separated"] > 0.3 and cover["penetrating"] > 0.1, cover
    assert np.abs(d_warp - d_ref).max() <= TOL


def test_segments_with_ends_on_box_faces_edges_and_corners_match_reference():
    """End points on a lattice of the box's planes (+-2h, +-h, +-h/2, 0), or a hair off them: segments in
    faces, along edges, through corners, nearly parallel to faces at tiny gaps. Found a 1.2e-4 m error in an earlier
    version (rounding flipped the sign of the slope at a breakpoint). Measured now: 3.5e-7 m."""
    rng = np.random.default_rng(13)
    n = 30000
    h = np.round(rng.uniform(0.01, 0.8, (n, 3)), 2)
    levels = np.array([-2.0, -1.0, -0.5, 0.0, 0.5, 1.0, 2.0])

    def ends():
        p = levels[rng.integers(0, len(levels), (n, 3))] * h
        u = rng.random((n, 3))
        p[u < 0.3] *= 1.0 + rng.uniform(-3e-3, 3e-3, (u < 0.3).sum())  # a hair off the plane
        p[u > 0.8] = rng.uniform(-1.5, 1.5, (u > 0.8).sum())
        return p

    p0, p1 = ends(), ends()
    point = rng.random(n) < 0.05
    p1[point] = p0[point]
    boxes = _float32(_boxes(rng, n))
    rotated = rng.random(n) < 0.5
    quat = np.where(rotated[:, None], boxes.quat, [0.0, 0.0, 0.0, 1.0])
    rotation = ref.quat_to_matrix(quat)
    b = _float32(Primitives.boxes(boxes.p0, quat, h))
    a = _float32(Primitives.capsules(np.einsum("nij,nj->ni", rotation, p0) + b.p0,
                                     np.einsum("nij,nj->ni", rotation, p1) + b.p0, 0.0))
    d_warp, _, _ = prim.pair_distances(a, b, DEVICE)
    d_ref = ref.pair_distances(a, b)
    assert np.mean(d_ref < -TOL) > 0.2 and np.mean(np.abs(d_ref) < 1e-6) > 0.05
    assert np.abs(d_warp - d_ref).max() <= TOL
    np.testing.assert_array_equal(d_warp[d_ref < -TOL] < 0.0, True)


# ---------------------------------------------------------------------------------------------------------------
# Against coal
# ---------------------------------------------------------------------------------------------------------------

def _frame_with_z(direction):
    """A rotation matrix whose third column is the unit direction (any frame for a zero direction)."""
    length = np.linalg.norm(direction)
    z = direction / length if length > 0.0 else np.array([0.0, 0.0, 1.0])
    x = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def _coal_shape(p: Primitives, i):
    if p.kind[i] == ShapeKind.BOX:
        rotation = ref.quat_to_matrix(p.quat[i : i + 1])[0]
        return coal.Box(*(2.0 * p.half_extents[i])), coal.Transform3s(rotation, p.p0[i])
    centre = (p.p0[i] + p.p1[i]) / 2
    if p.kind[i] == ShapeKind.SPHERE:
        return coal.Sphere(p.radius[i]), coal.Transform3s(np.eye(3), centre)
    axis = p.p1[i] - p.p0[i]
    # coal.Capsule(radius, lz) takes the full length lz of the segment, along its local z axis
    return coal.Capsule(p.radius[i], np.linalg.norm(axis)), coal.Transform3s(_frame_with_z(axis), centre)


def coal_distances(a: Primitives, b: Primitives):
    out = np.empty(len(a))
    request = coal.DistanceRequest()
    request.gjk_tolerance = 1e-10
    for i in range(len(a)):
        result = coal.DistanceResult()
        out[i] = coal.distance(*_coal_shape(a, i), *_coal_shape(b, i), request, result)
    return out


COAL_KINDS = [("capsule", "capsule"), ("capsule", "box"), ("sphere", "capsule"), ("sphere", "box")]


@pytest.mark.parametrize("kinds", COAL_KINDS, ids=lambda k: "-".join(k))
def test_random_pairs_match_coal(kinds):
    """Measured (CPU): separated max |warp - coal| 5.4e-7 m (capsule-box); the reference agrees with coal to 3e-15.

    Penetrating: coal reports minus the penetration depth (the smallest separating translation). Ours is
    never deeper (a core point at depth D must move at least D + radius to clear), so ours >= coal's value.
    """
    rng = np.random.default_rng(100 + sum(map(ord, "".join(kinds))))
    a, b = random_pairs(rng, *kinds, N_COAL)
    d_coal = coal_distances(a, b)
    d_warp, _, _ = prim.pair_distances(a, b, DEVICE)
    separated, penetrating = d_coal > TOL, d_coal < -TOL
    assert separated.mean() > 0.4 and penetrating.mean() > 0.03
    assert np.abs(d_warp - d_coal)[separated].max() <= TOL
    assert np.abs(ref.pair_distances(a, b) - d_coal)[separated].max() <= 1e-9
    np.testing.assert_array_equal(d_warp[separated] > 0.0, True)
    np.testing.assert_array_equal(d_warp[penetrating] < 0.0, True)
    assert np.all(d_warp[penetrating] >= d_coal[penetrating] - TOL)


# ---------------------------------------------------------------------------------------------------------------
# Edge cases with hand-computed answers
# ---------------------------------------------------------------------------------------------------------------

def _box_pose():
    """A box off the origin, rotated about a skew axis: edge cases are written in its frame, then mapped."""
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    angle = 0.7
    quat = np.append(axis * np.sin(angle / 2), np.cos(angle / 2))
    centre = np.array([0.2, -0.1, 0.3])
    return centre, quat, ref.quat_to_matrix(quat[None])[0]


H = np.array([0.3, 0.2, 0.1])  # half extents of the edge-case box
CORNER = H
OUT = np.array([1.0, 2.0, 3.0]) / np.sqrt(14.0)  # points out of the corner's normal cone
DIAGONAL = np.ones(3) / np.sqrt(3.0)

CAPSULE_CASES = [  # (name, p0, p1, q0, q1, segment distance)
    ("parallel, overlapping", (0, 0, 0), (1, 0, 0), (0.3, 0.4, 0), (1.5, 0.4, 0), 0.4),
    ("parallel, disjoint", (0, 0, 0), (1, 0, 0), (1.3, 0.4, 0), (2, 0.4, 0), 0.5),
    ("anti-parallel", (0, 0, 0), (1, 0, 0), (1.5, 0.4, 0), (0.3, 0.4, 0), 0.4),
    ("collinear, disjoint", (0, 0, 0), (1, 0, 0), (1.2, 0, 0), (2, 0, 0), 0.2),
    ("collinear, overlapping", (0, 0, 0), (1, 0, 0), (0.5, 0, 0), (2, 0, 0), 0.0),
    ("identical", (0.1, 0.2, 0.3), (0.5, 0.1, 0.0), (0.1, 0.2, 0.3), (0.5, 0.1, 0.0), 0.0),
    ("1e-3 rad from parallel", (0, 0, 0), (0.6, 0, 0), (0.1, 0.3, 0), (0.5, 0.2996, 0), 0.2996),
    ("1e-5 rad from parallel", (0, 0, 0), (0.6, 0, 0), (0.5, 0.3, 0), (0.1, 0.299996, 0), 0.299996),
    ("skew, crossing", (-1, 0, 0), (1, 0, 0), (0, -1, 0.5), (0, 1, 0.5), 0.5),
    ("skew, end to interior", (-1, 0, 0), (1, 0, 0), (0.3, 0.2, 0.5), (0.3, 1, 0.5), np.hypot(0.2, 0.5)),
    ("two points", (0, 0, 0), (0, 0, 0), (0.3, 0.4, 0), (0.3, 0.4, 0), 0.5),
    ("point and segment, interior", (0.5, 0.2, 0), (0.5, 0.2, 0), (0, 0, 0), (1, 0, 0), 0.2),
    ("point and segment, beyond the end", (1.3, 0.4, 0), (1.3, 0.4, 0), (0, 0, 0), (1, 0, 0), 0.5),
    ("segment and point", (0, 0, 0), (1, 0, 0), (-0.3, 0, 0.4), (-0.3, 0, 0.4), 0.5),
]

BOX_CASES = [  # (name, p0, p1 in the box frame, min over the segment of the box SDF)
    ("parallel to a face", (-0.2, 0, 0.2), (0.2, 0.05, 0.2), 0.1),
    ("touching a face", (-0.2, 0, 0.1), (0.2, 0.05, 0.1), 0.0),
    ("parallel to an edge", (0.33, -0.1, 0.14), (0.33, 0.1, 0.14), 0.05),
    ("touching an edge", (0.3, -0.5, 0.1), (0.3, 0.5, 0.1), 0.0),
    ("crossing past an edge", (0.5, 0.0, 0.3), (0.5, 0.6, 0.3), np.sqrt(0.08)),
    ("pointing at a corner", tuple(CORNER + 0.06 * DIAGONAL), tuple(CORNER + 0.5 * OUT), 0.06),
    ("touching a corner", tuple(CORNER), tuple(CORNER + 0.5 * OUT), 0.0),
    ("along an axis, above", (-1, 0, 0.5), (1, 0, 0.5), 0.4),
    ("through the centre", (-1, 0, 0), (1, 0, 0), -0.1),
    ("through, off the centre", (-1, 0.15, 0.05), (1, 0.15, 0.05), -0.05),
    ("through, diagonally", (-0.6, -0.4, -0.2), (0.6, 0.4, 0.2), -0.1),
    ("entirely inside", (-0.05, 0, 0), (0.05, 0, 0), -0.1),
    ("entirely inside, near a face", (0.25, 0, 0), (0.25, 0.15, 0), -0.05),
    ("from inside to outside", (0, 0, 0), (0, 0, 1), -0.1),
    ("a point inside", (0.1, 0.05, 0.02), (0.1, 0.05, 0.02), -0.08),
    ("a point outside a corner", (0.5, 0.4, 0.3), (0.5, 0.4, 0.3), np.sqrt(0.12)),
]


def _capsule_edge_pairs(radius):
    rows = [(np.array(p0, float), np.array(p1, float), np.array(q0, float), np.array(q1, float))
            for _, p0, p1, q0, q1, _ in CAPSULE_CASES]
    a = Primitives.capsules([r[0] for r in rows], [r[1] for r in rows], radius)
    b = Primitives.capsules([r[2] for r in rows], [r[3] for r in rows], radius)
    return a, b, np.array([c[-1] for c in CAPSULE_CASES]) - 2 * radius


def _box_edge_pairs(radius):
    centre, quat, rotation = _box_pose()
    p0 = np.array([c[1] for c in BOX_CASES], float) @ rotation.T + centre
    p1 = np.array([c[2] for c in BOX_CASES], float) @ rotation.T + centre
    a = Primitives.capsules(p0, p1, radius)
    b = Primitives.boxes(np.tile(centre, (len(p0), 1)), quat, H)
    return a, b, np.array([c[-1] for c in BOX_CASES]) - radius


@pytest.mark.parametrize("radius", [0.0, 0.05])
def test_capsule_edge_cases(radius):
    a, b, expected = _capsule_edge_pairs(radius)
    d, _, _ = prim.pair_distances(a, b, DEVICE)
    for (name, *_), got, want in zip(CAPSULE_CASES, d, expected):
        assert abs(got - want) <= 1e-6, f"{name}: {got} != {want}"
    np.testing.assert_allclose(ref.pair_distances(a, b), expected, atol=1e-10)


@pytest.mark.parametrize("radius", [0.0, 0.05])
def test_box_edge_cases(radius):
    a, b, expected = _box_edge_pairs(radius)
    d, _, _ = prim.pair_distances(a, b, DEVICE)
    for (name, *_), got, want in zip(BOX_CASES, d, expected):
        assert abs(got - want) <= 2e-6, f"{name}: {got} != {want}"
    np.testing.assert_allclose(ref.pair_distances(a, b), expected, atol=1e-9)
    inside = expected + radius < -1e-3
    assert np.all(d[inside] < -radius)  # penetration is negative, also without radius


def test_halfspace_edge_cases():
    floor = Primitives.halfspaces([(0, 0, 1)] * 3, 0.1)
    capsules = Primitives.capsules([(0, 0, 0.5), (0, 0, 0.0), (3, 1, 0.1)], [(1, 0, 0.3), (0, 0, 1), (4, 2, 0.1)],
                                   0.05)
    slope = Primitives.halfspaces([(1, 1, 0)] * 2, [0.0, 0.5])
    points = Primitives.spheres([(1, 0, 0), (0, 0, 7)], 0.0)
    d, _, _ = prim.pair_distances(Primitives.concatenate([capsules, points]),
                                  Primitives.concatenate([floor, slope]), DEVICE)
    np.testing.assert_allclose(d, [0.15, -0.15, -0.05, np.sqrt(0.5), -0.5], atol=1e-6)


# ---------------------------------------------------------------------------------------------------------------
# Closest points, the public @wp.funcs inside another kernel, input checks
# ---------------------------------------------------------------------------------------------------------------

def test_closest_points_lie_on_the_cores_and_give_the_distance():
    rng = np.random.default_rng(21)
    pairs = [random_pairs(rng, *kinds, 1000) for kinds in PAIR_KINDS]
    a, b = Primitives.concatenate([p[0] for p in pairs]), Primitives.concatenate([p[1] for p in pairs])
    d, pa, pb = prim.pair_distances(a, b, DEVICE)
    core = d + a.radius + b.radius
    assert np.abs(ref.point_segment_distance(pa, a.p0, a.p1)).max() <= TOL  # on A's segment
    segment, box, plane = b.kind < ShapeKind.BOX, b.kind == ShapeKind.BOX, b.kind == ShapeKind.HALFSPACE
    assert np.abs(ref.point_segment_distance(pb[segment], b.p0[segment], b.p1[segment])).max() <= TOL
    assert np.abs(ref.point_box_distance(pb[box], b.p0[box], b.quat[box], b.half_extents[box])).max() <= TOL
    assert np.abs(np.einsum("ij,ij->i", pb[plane] - b.p0[plane], b.p1[plane])).max() <= TOL
    outside = core > 0.0  # the points realise the distance
    assert np.abs(np.linalg.norm(pa - pb, axis=1)[outside] - core[outside]).max() <= TOL
    deep = box & (core < -1e-3)  # penetrating a box: pa is the segment's deepest point, pb the surface point
    assert deep.sum() > 50  # nearest to it
    depth = ref.point_box_distance(pa[deep], b.p0[deep], b.quat[deep], b.half_extents[deep])
    assert np.abs(depth - core[deep]).max() <= TOL
    assert np.abs(np.linalg.norm(pa - pb, axis=1)[deep] + core[deep]).max() <= TOL


@wp.kernel
def _public_functions_kernel(
    p0: wp.array(dtype=wp.vec3), p1: wp.array(dtype=wp.vec3), radius_p: wp.array(dtype=float),
    q0: wp.array(dtype=wp.vec3), q1: wp.array(dtype=wp.vec3), radius_q: wp.array(dtype=float),
    box_pos: wp.array(dtype=wp.vec3), box_quat: wp.array(dtype=wp.quat), box_matrix: wp.array(dtype=wp.mat33),
    half_extents: wp.array(dtype=wp.vec3), normal: wp.array(dtype=wp.vec3), offset: wp.array(dtype=float),
    out: wp.array2d(dtype=float),
):
    i = wp.tid()
    c = box_pos[i]
    rot = box_matrix[i]
    h = half_extents[i]
    out[i, 0] = dist.segment_segment_distance(p0[i], p1[i], q0[i], q1[i])
    out[i, 1] = dist.capsule_capsule_distance(p0[i], p1[i], radius_p[i], q0[i], q1[i], radius_q[i])
    out[i, 2] = dist.point_segment_distance(p0[i], q0[i], q1[i])
    out[i, 3] = dist.sphere_capsule_distance(p0[i], radius_p[i], q0[i], q1[i], radius_q[i])
    out[i, 4] = dist.sphere_sphere_distance(p0[i], radius_p[i], q0[i], radius_q[i])
    out[i, 5] = dist.segment_box_distance(p0[i], p1[i], c, box_quat[i], h)
    out[i, 6] = dist.segment_box_distance(p0[i], p1[i], c, rot, h)
    out[i, 7] = dist.capsule_box_distance(p0[i], p1[i], radius_p[i], c, rot, h)
    out[i, 8] = dist.point_box_distance(p0[i], c, box_quat[i], h)
    out[i, 9] = dist.sphere_box_distance(p0[i], radius_p[i], c, rot, h)
    out[i, 10] = dist.segment_halfspace_distance(p0[i], p1[i], normal[i], offset[i])
    out[i, 11] = dist.capsule_halfspace_distance(p0[i], p1[i], radius_p[i], normal[i], offset[i])
    out[i, 12] = dist.point_halfspace_distance(p0[i], normal[i], offset[i])
    out[i, 13] = dist.sphere_halfspace_distance(p0[i], radius_p[i], normal[i], offset[i])
    d, a, b = dist.segment_segment_closest_points(p0[i], p1[i], q0[i], q1[i])
    out[i, 14] = d - wp.length(a - b)
    e, a2, b2 = dist.segment_box_closest_points(p0[i], p1[i], c, rot, h)
    out[i, 15] = e - dist.segment_box_distance(p0[i], p1[i], c, box_quat[i], h)


def test_public_functions_in_a_user_kernel():
    """Every public @wp.func called from another module's kernel, box rotations as wp.quat and as wp.mat33."""
    rng = np.random.default_rng(31)
    n = 2000
    p, q = random_pairs(rng, "capsule", "capsule", n)
    boxes = _float32(_boxes(rng, n))
    planes = _float32(_halfspaces(rng, n))
    offset = np.einsum("ij,ij->i", planes.p0, planes.p1)
    matrix = ref.quat_to_matrix(boxes.quat)  # built in float64, not from the quaternion in the kernel

    def arr(x, dtype):
        return wp.array(np.asarray(x, np.float32), dtype=dtype, device=DEVICE)

    out = wp.zeros((n, 16), dtype=float, device=DEVICE)
    wp.launch(_public_functions_kernel, dim=n, device=DEVICE, inputs=[
        arr(p.p0, wp.vec3), arr(p.p1, wp.vec3), arr(p.radius, float),
        arr(q.p0, wp.vec3), arr(q.p1, wp.vec3), arr(q.radius, float),
        arr(boxes.p0, wp.vec3), arr(boxes.quat, wp.quat), arr(matrix, wp.mat33), arr(boxes.half_extents, wp.vec3),
        arr(planes.p1, wp.vec3), arr(offset, float), out])
    got = out.numpy()
    seg_seg = ref.segment_segment_distance(p.p0, p.p1, q.p0, q.p1)
    seg_box = ref.segment_box_distance(p.p0, p.p1, boxes.p0, boxes.quat, boxes.half_extents)
    point_box = ref.point_box_distance(p.p0, boxes.p0, boxes.quat, boxes.half_extents)
    seg_plane = ref.segment_halfspace_distance(p.p0, p.p1, planes.p1, offset)
    point_plane = ref.point_halfspace_distance(p.p0, planes.p1, offset)
    point_seg = ref.point_segment_distance(p.p0, q.p0, q.p1)
    expected = np.stack([
        seg_seg, seg_seg - p.radius - q.radius, point_seg, point_seg - p.radius - q.radius,
        np.linalg.norm(p.p0 - q.p0, axis=1) - p.radius - q.radius,
        seg_box, seg_box, seg_box - p.radius, point_box, point_box - p.radius,
        seg_plane, seg_plane - p.radius, point_plane, point_plane - p.radius,
        np.zeros(n), np.zeros(n)], axis=1)
    assert np.mean(seg_box < 0.0) > 0.02 and np.mean(seg_box > 0.0) > 0.5  # both regimes of the box functions
    err = np.abs(got - expected).max(axis=0)
    assert np.all(err <= TOL), dict(enumerate(err))


def test_bad_pairs_are_refused():
    box = Primitives.boxes([(0, 0, 0)], [(0, 0, 0, 1)], [(1, 1, 1)])
    floor = Primitives.halfspaces([(0, 0, 1)], 0.0)
    sphere = Primitives.spheres([(0, 0, 2)], 0.1)
    with pytest.raises(ValueError, match="box-box"):
        prim.pair_distances(box, box, DEVICE)
    with pytest.raises(ValueError, match="halfspace-box"):
        ref.pair_distances(floor, box)
    with pytest.raises(ValueError, match="first and"):
        prim.pair_distances(Primitives.concatenate([sphere, sphere]), box, DEVICE)
    with pytest.raises(ValueError, match="radius"):
        Primitives.spheres([(0, 0, 0)], -0.1)
    with pytest.raises(ValueError, match="half_extents"):
        Primitives.boxes([(0, 0, 0)], [(0, 0, 0, 1)], [(1, 0, 1)])


def test_reference_minimiser_on_kinked_and_flat_functions():
    """The reference's 1-D minimiser: a kink at an irrational point, a flat bottom, minima at both ends."""
    root = np.sqrt(2.0) - 1.0
    funs = [lambda t: np.abs(t - root) + 2.0, lambda t: np.maximum(np.abs(t - 0.5) - 0.2, 0.0) ** 2 - 1.0,
            lambda t: 3.0 * t, lambda t: (t - 1.3) ** 2]
    want = [(2.0, root), (-1.0, None), (0.0, 0.0), (0.09, 1.0)]
    for fun, (value, where) in zip(funs, want):
        got, t = ref.minimise_convex(fun, 1)
        assert abs(got[0] - value) <= 1e-12
        if where is not None:
            assert abs(t[0] - where) <= 1e-9
