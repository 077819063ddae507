"""Float64 NumPy reference for `scenes.distance`, vectorised over arrays of pairs, written independently.

The Warp functions use closed forms (candidate sets, a bracketed root of a piecewise-linear derivative). Here
every distance that involves a segment is instead a 1-D minimisation of a convex function of the segment
parameter, done numerically: dense sampling brackets the minimiser, golden-section search refines it to
~1e-13 of the segment. Convexity is what makes this exact: the distance (or SDF) of a convex set, evaluated
along a line, is convex, so the best sample's neighbours bracket the minimum and golden section cannot be
misled. The point-level formulas (point-segment by clipped projection, the box SDF, the plane) are the
definitions.

Signs follow `scenes.distance`: segment-box returns min over the segment of the box SDF (negative inside).
"""

import numpy as np

from scenes.distance import ShapeKind
from scenes.primitives import Primitives, check_pairs

SAMPLES = 65  # the bracket after sampling is 2 / 64 of the segment wide
GOLDEN_STEPS = 70  # and shrinks by 0.618 per step: to below 1e-15 of the segment
_INV_PHI = (np.sqrt(5.0) - 1.0) / 2.0


def minimise_convex(fun, n: int):
    """(min value, argmin) over t in [0, 1] of n convex functions at once: `fun(t)` maps t (n,) to values (n,)."""
    grid = np.linspace(0.0, 1.0, SAMPLES)
    samples = np.stack([fun(np.full(n, t)) for t in grid], axis=1)  # (n, SAMPLES)
    k = np.argmin(samples, axis=1)
    lo = grid[np.maximum(k - 1, 0)]
    hi = grid[np.minimum(k + 1, SAMPLES - 1)]
    c = hi - _INV_PHI * (hi - lo)
    d = lo + _INV_PHI * (hi - lo)
    fc, fd = fun(c), fun(d)
    for _ in range(GOLDEN_STEPS):
        left = fc < fd  # the minimum is in [lo, d]
        hi = np.where(left, d, hi)
        lo = np.where(left, lo, c)
        new = np.where(left, hi - _INV_PHI * (hi - lo), lo + _INV_PHI * (hi - lo))
        f_new = fun(new)
        c, fc, d, fd = (np.where(left, new, d), np.where(left, f_new, fd),
                        np.where(left, c, new), np.where(left, fc, f_new))
    candidates = np.stack([samples[np.arange(n), k], fc, fd], axis=1)
    where = np.stack([grid[k], c, d], axis=1)
    best = np.argmin(candidates, axis=1)
    return candidates[np.arange(n), best], where[np.arange(n), best]


# ---------------------------------------------------------------------------------------------------------------
# Points and segments
# ---------------------------------------------------------------------------------------------------------------

def point_segment_distance(x, p0, p1):
    """Distance of points x (N, 3) to segments p0-p1 (N, 3): the clipped orthogonal projection."""
    x, p0, p1 = (np.asarray(v, np.float64) for v in (x, p0, p1))
    d = p1 - p0
    dd = np.einsum("ij,ij->i", d, d)
    t = np.clip(np.einsum("ij,ij->i", x - p0, d) / np.where(dd > 0.0, dd, 1.0), 0.0, 1.0)
    return np.linalg.norm(x - (p0 + t[:, None] * d), axis=1)


def segment_segment_distance(p0, p1, q0, q1):
    """Distance between segments: min over s of the distance of P(s) to segment Q (convex in s)."""
    p0, p1, q0, q1 = (np.asarray(v, np.float64) for v in (p0, p1, q0, q1))
    value, _ = minimise_convex(lambda s: point_segment_distance(p0 + s[:, None] * (p1 - p0), q0, q1), len(p0))
    return value


def capsule_capsule_distance(p0, p1, radius_p, q0, q1, radius_q):
    return segment_segment_distance(p0, p1, q0, q1) - radius_p - radius_q


def sphere_capsule_distance(centre, radius_s, p0, p1, radius_c):
    return point_segment_distance(centre, p0, p1) - radius_s - radius_c


def sphere_sphere_distance(centre_a, radius_a, centre_b, radius_b):
    return np.linalg.norm(np.asarray(centre_a, np.float64) - centre_b, axis=1) - radius_a - radius_b


# ---------------------------------------------------------------------------------------------------------------
# Boxes
# ---------------------------------------------------------------------------------------------------------------

def quat_to_matrix(quat):
    """Rotation matrices (N, 3, 3) of unit quaternions (N, 4) stored (x, y, z, w)."""
    q = np.asarray(quat, np.float64)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    x, y, z, w = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], axis=1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], axis=1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], axis=1),
    ], axis=1)


def box_sdf(x_local, half_extents):
    """Signed distance of points (N, 3) in the box frame to boxes |x_i| <= h_i (negative inside)."""
    q = np.abs(x_local) - half_extents
    return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)


def _to_box_frame(x, centre, rotation):
    return np.einsum("nji,nj->ni", rotation, np.asarray(x, np.float64) - centre)  # R^T (x - c)


def point_box_distance(x, centre, quat, half_extents):
    return box_sdf(_to_box_frame(x, centre, quat_to_matrix(quat)), half_extents)


def segment_box_distance(p0, p1, centre, quat, half_extents):
    """min over the segment of the box SDF: the distance if separated, <= 0 if the segment meets the box."""
    p0, p1 = np.asarray(p0, np.float64), np.asarray(p1, np.float64)
    rotation = quat_to_matrix(quat)
    value, _ = minimise_convex(
        lambda t: box_sdf(_to_box_frame(p0 + t[:, None] * (p1 - p0), centre, rotation), half_extents), len(p0))
    return value


def capsule_box_distance(p0, p1, radius, centre, quat, half_extents):
    return segment_box_distance(p0, p1, centre, quat, half_extents) - radius


def sphere_box_distance(centre_s, radius, centre, quat, half_extents):
    return point_box_distance(centre_s, centre, quat, half_extents) - radius


# ---------------------------------------------------------------------------------------------------------------
# Half-spaces (free space n.x >= offset)
# ---------------------------------------------------------------------------------------------------------------

def point_halfspace_distance(x, normal, offset):
    n = np.asarray(normal, np.float64)
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    return np.einsum("ij,ij->i", n, np.asarray(x, np.float64)) - offset


def segment_halfspace_distance(p0, p1, normal, offset):
    """Linear along the segment: the lower end point."""
    return np.minimum(point_halfspace_distance(p0, normal, offset), point_halfspace_distance(p1, normal, offset))


# ---------------------------------------------------------------------------------------------------------------
# Batches of pairs, as `scenes.primitives.pair_distances`
# ---------------------------------------------------------------------------------------------------------------

def pair_distances(a: Primitives, b: Primitives) -> np.ndarray:
    """Signed distances (N,) of the pairs a[i], b[i] (the same layout and kinds as the Warp kernel)."""
    check_pairs(a, b)
    flip = a.kind >= ShapeKind.BOX
    first = Primitives(*(np.where(flip.reshape((-1,) + (1,) * (np.ndim(x) - 1)), y, x)
                         for x, y in zip(_fields(a), _fields(b))))
    second = Primitives(*(np.where(flip.reshape((-1,) + (1,) * (np.ndim(x) - 1)), x, y)
                          for x, y in zip(_fields(a), _fields(b))))
    out = np.full(len(a), np.nan)
    core = second.kind < ShapeKind.BOX
    if core.any():
        out[core] = segment_segment_distance(first.p0[core], first.p1[core], second.p0[core], second.p1[core])
    box = second.kind == ShapeKind.BOX
    if box.any():
        out[box] = segment_box_distance(first.p0[box], first.p1[box], second.p0[box], second.quat[box],
                                        second.half_extents[box])
    plane = second.kind == ShapeKind.HALFSPACE
    if plane.any():
        normal = second.p1[plane]
        offset = np.einsum("ij,ij->i", normal, second.p0[plane]) / np.linalg.norm(normal, axis=1)
        out[plane] = segment_halfspace_distance(first.p0[plane], first.p1[plane], normal, offset)
    return out - a.radius - b.radius


def _fields(p: Primitives):
    return (p.kind, p.p0, p.p1, p.quat, p.half_extents, p.radius)
