"""Exact signed distances between shieldbench's collision primitives, as Warp functions (float32).

Every shape is a *core* grown by a radius: a sphere is a point core, a capsule a segment core, a box or a
half-space has radius 0. The distance of two shapes is therefore the distance of their cores minus both radii;
the `*_closest_points` functions return the cores' closest points (what a QP safety layer needs for its
Jacobians: for rigid bodies the rate of change of the distance is the same at a core point as at the surface).

Sign: positive is the Euclidean gap between the surfaces; negative means penetration:
- between points and segments (spheres, capsules) the core distance is never negative, so a negative shape
  distance is exactly minus the overlap of the radii;
- a point or segment that enters a box gets the most negative box SDF along it, min_t max_i(|x_i(t)| - h_i) in
  the box frame: the exact box SDF (minus the depth of the deepest core point), a valid penetration measure;
- against a half-space (free space n.x >= offset, n a unit normal) the value is exact either way.

Every function is a `@wp.func` on `wp.vec3` and a box rotation given as `wp.mat33` or `wp.quat` (overloaded),
built to be called inside other kernels on CPU or CUDA: fixed loop counts, `wp.where` instead of branches
except one rarely taken one (the penetration measure, only near contact). `pair_distances_kernel` evaluates a
flat batch of pairs of any supported kinds (`ShapeKind`). The NumPy side, `Primitives` and `pair_distances`
over this kernel (tests, examples), is in `scenes/primitives.py`; the float64 reference, written
independently, in `scenes/distance_reference.py`.
"""

import enum
from typing import Any

import warp as wp

# No gradients are needed: skipping the adjoint code halves what Warp compiles (minutes for CUDA).
wp.set_module_options({"enable_backward": False})


class ShapeKind(enum.IntEnum):
    """Kind codes of `Primitives` and `pair_distances_kernel`. Point and segment cores come first (< BOX)."""

    SPHERE = 0
    CAPSULE = 1
    BOX = 2
    HALFSPACE = 3


# Guards against dividing by (near) zero, in the units of each division's denominator. Where a guard trips the
# quotient is replaced by a harmless candidate value; exactness never depends on the guarded quotient.
TINY_LENGTH = wp.constant(1.0e-20)  # a direction component (m) this small counts as zero
TINY_SQUARED = wp.constant(1.0e-30)  # a squared length (m^2) this small: the segment is a point
# Lines closer to parallel than this (sin^2 of their angle) are treated as parallel: the line-line candidate is
# skipped and the end-point candidates of segment_segment_closest_points are exact. Above it the line-line pair
# is computed even where float32 makes it noisy: clamped, it is still a real pair of points, and nearly
# parallel segments crossing in their interiors need it (measured max error there: 1.4e-7 m with 1e-6, 9e-8 m
# with 1e-10).
PARALLEL_SIN2 = wp.constant(1.0e-10)
# Core gap (m) below which segment-box also evaluates the penetration measure. The gap found by the exterior
# search is exact up to rounding (~1e-7 m), so a segment that enters the box always lands below this.
PENETRATION_CHECK_BELOW = wp.constant(1.0e-4)
# The kind codes inside kernels.
BOX_W = wp.constant(int(ShapeKind.BOX))
HALFSPACE_W = wp.constant(int(ShapeKind.HALFSPACE))


# ---------------------------------------------------------------------------------------------------------------
# Points and segments
# ---------------------------------------------------------------------------------------------------------------

@wp.func
def _segment_parameter(x: wp.vec3, p0: wp.vec3, d: wp.vec3, dd: float):
    """Parameter in [0, 1] of the point of segment p0 + t d (dd = |d|^2) closest to x; 0 for a point segment."""
    return wp.clamp(wp.dot(x - p0, d) / wp.max(dd, TINY_SQUARED), 0.0, 1.0)


@wp.func
def point_segment_closest_point(x: wp.vec3, p0: wp.vec3, p1: wp.vec3):
    """The point of segment p0-p1 closest to x (p0 if the segment has length 0)."""
    d = p1 - p0
    return p0 + _segment_parameter(x, p0, d, wp.dot(d, d)) * d


@wp.func
def point_segment_distance(x: wp.vec3, p0: wp.vec3, p1: wp.vec3):
    """Distance of point x to segment p0-p1."""
    return wp.length(x - point_segment_closest_point(x, p0, p1))


@wp.func
def _closer(d2: float, a: wp.vec3, b: wp.vec3, best_d2: float, best_a: wp.vec3, best_b: wp.vec3):
    """The better of two candidate point pairs (squared distance, point on P, point on Q)."""
    take = d2 < best_d2
    return wp.where(take, d2, best_d2), wp.where(take, a, best_a), wp.where(take, b, best_b)


@wp.func
def segment_segment_closest_points(p0: wp.vec3, p1: wp.vec3, q0: wp.vec3, q1: wp.vec3):
    """(distance, point on p0-p1, point on q0-q1) of the closest points of two segments.

    |P(s) - Q(t)|^2 is a convex quadratic on the unit square, so its minimum is either the lines' closest pair
    (if that lies inside the square) or on an edge of the square, i.e. an end point against the other segment.
    Five candidates cover both cases: the line-line pair, clamped, and the four end points. Parallel, nearly
    parallel and zero-length segments need no special path: there the line-line pair is ill-conditioned or
    undefined (s is set to 0), and an end-point candidate is exact.
    """
    u = p1 - p0
    v = q1 - q0
    w = p0 - q0
    uu = wp.dot(u, u)
    vv = wp.dot(v, v)
    uv = wp.dot(u, v)
    uw = wp.dot(u, w)
    vw = wp.dot(v, w)
    inv_uu = 1.0 / wp.max(uu, TINY_SQUARED)
    inv_vv = 1.0 / wp.max(vv, TINY_SQUARED)
    det = uu * vv - uv * uv  # = |u x v|^2
    well_posed = det > PARALLEL_SIN2 * uu * vv
    s = wp.where(well_posed, wp.clamp((uv * vw - vv * uw) / wp.where(well_posed, det, 1.0), 0.0, 1.0), 0.0)
    t = wp.clamp((vw + s * uv) * inv_vv, 0.0, 1.0)  # best t for this s
    best_a = p0 + s * u
    best_b = q0 + t * v
    best_d2 = wp.length_sq(best_a - best_b)
    # p0 and p1 against segment Q
    for k in range(2):
        a = p0 + float(k) * u
        b = q0 + wp.clamp((vw + float(k) * uv) * inv_vv, 0.0, 1.0) * v
        best_d2, best_a, best_b = _closer(wp.length_sq(a - b), a, b, best_d2, best_a, best_b)
    # q0 and q1 against segment P
    for k in range(2):
        b = q0 + float(k) * v
        a = p0 + wp.clamp((float(k) * uv - uw) * inv_uu, 0.0, 1.0) * u
        best_d2, best_a, best_b = _closer(wp.length_sq(a - b), a, b, best_d2, best_a, best_b)
    return wp.sqrt(best_d2), best_a, best_b


@wp.func
def segment_segment_distance(p0: wp.vec3, p1: wp.vec3, q0: wp.vec3, q1: wp.vec3):
    """Distance between segments p0-p1 and q0-q1 (either may have length 0)."""
    d, a, b = segment_segment_closest_points(p0, p1, q0, q1)
    return d


@wp.func
def capsule_capsule_distance(p0: wp.vec3, p1: wp.vec3, radius_p: float, q0: wp.vec3, q1: wp.vec3, radius_q: float):
    """Signed distance of capsules (p0-p1, radius_p) and (q0-q1, radius_q)."""
    return segment_segment_distance(p0, p1, q0, q1) - radius_p - radius_q


@wp.func
def sphere_capsule_distance(centre: wp.vec3, radius_s: float, p0: wp.vec3, p1: wp.vec3, radius_c: float):
    """Signed distance of a sphere and a capsule."""
    return point_segment_distance(centre, p0, p1) - radius_s - radius_c


@wp.func
def sphere_sphere_distance(centre_a: wp.vec3, radius_a: float, centre_b: wp.vec3, radius_b: float):
    """Signed distance of two spheres."""
    return wp.length(centre_a - centre_b) - radius_a - radius_b


# ---------------------------------------------------------------------------------------------------------------
# Boxes (centre, rotation box frame -> world as wp.mat33 or wp.quat, half extents h > 0)
# ---------------------------------------------------------------------------------------------------------------

@wp.func
def _rotation_matrix(rot: wp.mat33):
    return rot


@wp.func
def _rotation_matrix(rot: wp.quat):  # noqa: F811  (a Warp overload, not a redefinition)
    return wp.quat_to_matrix(rot)


@wp.func
def _clamp_to_box(x: wp.vec3, h: wp.vec3):
    return wp.vec3(wp.clamp(x[0], -h[0], h[0]), wp.clamp(x[1], -h[1], h[1]), wp.clamp(x[2], -h[2], h[2]))


@wp.func
def _box_sdf_local(x: wp.vec3, h: wp.vec3):
    """Signed distance of x to the box |x_i| <= h_i: Euclidean outside, minus the depth inside."""
    q = wp.vec3(wp.abs(x[0]) - h[0], wp.abs(x[1]) - h[1], wp.abs(x[2]) - h[2])
    outside = wp.length(wp.vec3(wp.max(q[0], 0.0), wp.max(q[1], 0.0), wp.max(q[2], 0.0)))
    return outside + wp.min(wp.max(wp.max(q[0], q[1]), q[2]), 0.0)


@wp.func
def _nearest_surface_point_local(x: wp.vec3, h: wp.vec3):
    """The point of the box surface nearest to x (x on or inside the box): x pushed out through the face of
    the largest |x_i| - h_i."""
    q = wp.vec3(wp.abs(x[0]) - h[0], wp.abs(x[1]) - h[1], wp.abs(x[2]) - h[2])
    k = wp.where(q[0] >= q[1], wp.where(q[0] >= q[2], 0, 2), wp.where(q[1] >= q[2], 1, 2))
    c = x
    c[k] = wp.where(x[k] >= 0.0, h[k], -h[k])
    return c


@wp.func
def _exterior_slope(x: wp.vec3, d: wp.vec3, h: wp.vec3):
    """Half the derivative in t of the squared distance to the box of the line x + t d, at x."""
    return wp.dot(d, x - _clamp_to_box(x, h))


@wp.func
def _box_sdf_max(a: wp.vec3, d: wp.vec3, h: wp.vec3, t: float):
    """max_i(|x_i| - h_i) at x = a + t d: the box SDF where x is inside, a lower bound outside."""
    x = a + t * d
    return wp.max(wp.max(wp.abs(x[0]) - h[0], wp.abs(x[1]) - h[1]), wp.abs(x[2]) - h[2])


@wp.func
def _deepest_point_local(a: wp.vec3, d: wp.vec3, h: wp.vec3):
    """(min over t in [0, 1] of max_i(|x_i(t)| - h_i), its t) for x(t) = a + t d.

    The function is the upper envelope of six lines, +-x_i(t) - h_i. Per axis, call "rising" the line with
    slope +|d_i| and "falling" the one with -|d_i|. The minimum is at t = 0, t = 1, or where a strictly falling
    line meets a strictly rising one, or on a flat stretch (a line of an axis with d_i = 0 on top); such a
    stretch ends at t = 0 or 1, or where a strictly falling line meets it on the left and a strictly rising one
    on the right, so whichever class the flat line is in, one of its ends is a rising-falling crossing. Hence
    the 3 x 3 crossings, clamped to [0, 1], contain a minimiser: the ends need no candidates of their own, as
    where the envelope still falls at t = 1 the falling line's own V vertex lies at t >= 1 (likewise at 0).
    t = 0 is the start value, the answer for a segment of length 0.
    """
    s = wp.vec3(0.0)  # s_i x_i(t) is axis i's rising line (+ h_i)
    for i in range(3):
        s[i] = wp.where(d[i] >= 0.0, 1.0, -1.0)
    best = _box_sdf_max(a, d, h, 0.0)
    best_t = float(0.0)
    for i in range(3):  # rising line of axis i
        for j in range(3):  # falling line of axis j
            den = wp.abs(d[i]) + wp.abs(d[j])
            meets = den > TINY_LENGTH
            num = h[i] - h[j] - s[i] * a[i] - s[j] * a[j]
            t = wp.where(meets, wp.clamp(num / wp.where(meets, den, 1.0), 0.0, 1.0), 0.0)
            value = _box_sdf_max(a, d, h, t)
            best_t = wp.where(value < best, t, best_t)
            best = wp.min(value, best)
    return best, best_t


@wp.func
def _segment_box_local(a: wp.vec3, d: wp.vec3, h: wp.vec3):
    """(signed distance, t on the segment, nearest box point) for segment a + t d, t in [0, 1], box frame.

    Outside: the squared distance f(t) of a + t d to the box is convex, continuously differentiable and
    piecewise quadratic, with breakpoints where a coordinate crosses +-h_i, so f' is continuous, non-decreasing
    and linear between breakpoints. Its sign at t = 0, t = 1 and the (at most 6) breakpoints brackets the
    minimiser between two neighbouring candidates, where f' is linear: one interpolation finds the exact root.
    No sorting, fixed work. If the gap found is (near) zero the segment may enter the box, and the penetration
    measure decides.

    Rounding: at the breakpoint of face i the sign of f' decides the bracket, and f' is often tiny there (a
    segment nearly parallel to a face, leaving the box's slab in i). a + t d in float32 misses the face by
    ~1e-7 m, which can flip the sign through axis i's own term, which is exactly 0 at the face. So x_i is set
    on the face. And as every candidate is a point of the segment, the distance is taken at the root and at
    both ends of the bracket: remaining rounding in the bracket can then only cost a better candidate, never
    report a gap below the true one. (Either measure alone removed a 1.2e-4 m error that a stress test found.)
    """
    t_lo = float(0.0)
    g_lo = _exterior_slope(a, d, h)
    t_hi = float(1.0)
    g_hi = _exterior_slope(a + d, d, h)
    for i in range(3):
        moves = wp.abs(d[i]) > TINY_LENGTH
        inv_d = 1.0 / wp.where(moves, d[i], 1.0)
        for k in range(2):
            face = float(2 * k - 1) * h[i]
            t_face = (face - a[i]) * inv_d
            t = wp.where(moves, wp.clamp(t_face, 0.0, 1.0), 0.0)
            x = a + t * d
            x[i] = wp.where(moves and t == t_face, face, x[i])  # unless clamped to an end
            g = _exterior_slope(x, d, h)
            lower = g <= 0.0 and t > t_lo  # f' <= 0: the minimiser is at or right of t
            upper = g > 0.0 and t < t_hi  # f' > 0: the minimiser is left of t
            t_lo = wp.where(lower, t, t_lo)
            g_lo = wp.where(lower, g, g_lo)
            t_hi = wp.where(upper, t, t_hi)
            g_hi = wp.where(upper, g, g_hi)
    rise = g_hi - g_lo
    t_root = t_lo + (t_hi - t_lo) * wp.clamp(-g_lo / wp.where(rise > 0.0, rise, 1.0), 0.0, 1.0)
    t_best = wp.where(g_lo >= 0.0, t_lo, wp.where(g_hi <= 0.0, t_hi, t_root))
    x = a + t_best * d
    c = _clamp_to_box(x, h)
    dist = wp.length(x - c)
    for k in range(2):  # the ends of the bracket
        t_end = wp.where(k == 0, t_lo, t_hi)
        x_end = a + t_end * d
        c_end = _clamp_to_box(x_end, h)
        d_end = wp.length(x_end - c_end)
        closer = d_end < dist
        dist = wp.where(closer, d_end, dist)
        t_best = wp.where(closer, t_end, t_best)
        c = wp.where(closer, c_end, c)
    # Rarely taken (only near contact), so cheap on a GPU too.
    if dist < PENETRATION_CHECK_BELOW:
        depth, t_deep = _deepest_point_local(a, d, h)
        if depth < 0.0:
            dist = depth
            t_best = t_deep
            c = _nearest_surface_point_local(a + t_deep * d, h)
    return dist, t_best, c


@wp.func
def segment_box_closest_points(p0: wp.vec3, p1: wp.vec3, box_pos: wp.vec3, box_rot: Any, half_extents: wp.vec3):
    """(signed distance, point on the segment, point on the box surface) for segment p0-p1 and a box.

    Separated: the exact distance and closest points. Penetrating: min_t box SDF (< 0), the segment's deepest
    point and the box surface point nearest to it. `box_rot` is a wp.mat33 or a wp.quat (box frame -> world).
    """
    rot = _rotation_matrix(box_rot)
    rot_t = wp.transpose(rot)
    dist, t, c = _segment_box_local(rot_t @ (p0 - box_pos), rot_t @ (p1 - p0), half_extents)
    return dist, p0 + t * (p1 - p0), box_pos + rot @ c


@wp.func
def segment_box_distance(p0: wp.vec3, p1: wp.vec3, box_pos: wp.vec3, box_rot: Any, half_extents: wp.vec3):
    """Signed distance of segment p0-p1 to a box (see segment_box_closest_points)."""
    dist, a, b = segment_box_closest_points(p0, p1, box_pos, box_rot, half_extents)
    return dist


@wp.func
def point_box_distance(x: wp.vec3, box_pos: wp.vec3, box_rot: Any, half_extents: wp.vec3):
    """Signed distance of point x to a box (the box SDF)."""
    return _box_sdf_local(wp.transpose(_rotation_matrix(box_rot)) @ (x - box_pos), half_extents)


@wp.func
def capsule_box_distance(
    p0: wp.vec3, p1: wp.vec3, radius: float, box_pos: wp.vec3, box_rot: Any, half_extents: wp.vec3
):
    """Signed distance of capsule (p0-p1, radius) to a box."""
    return segment_box_distance(p0, p1, box_pos, box_rot, half_extents) - radius


@wp.func
def sphere_box_distance(centre: wp.vec3, radius: float, box_pos: wp.vec3, box_rot: Any, half_extents: wp.vec3):
    """Signed distance of a sphere to a box."""
    return point_box_distance(centre, box_pos, box_rot, half_extents) - radius


# ---------------------------------------------------------------------------------------------------------------
# Half-spaces: the solid is n.x <= offset, free space n.x >= offset (n a unit normal; a floor: n = z, z_floor)
# ---------------------------------------------------------------------------------------------------------------

@wp.func
def point_halfspace_distance(x: wp.vec3, normal: wp.vec3, offset: float):
    """Signed distance of point x to the half-space's boundary plane (negative in the solid)."""
    return wp.dot(normal, x) - offset


@wp.func
def segment_halfspace_closest_points(p0: wp.vec3, p1: wp.vec3, normal: wp.vec3, offset: float):
    """(signed distance, lower end point, its projection onto the plane): the distance is linear along the
    segment, so its minimum is at an end point."""
    d0 = point_halfspace_distance(p0, normal, offset)
    d1 = point_halfspace_distance(p1, normal, offset)
    lower = wp.where(d1 < d0, p1, p0)
    dist = wp.min(d0, d1)
    return dist, lower, lower - dist * normal


@wp.func
def segment_halfspace_distance(p0: wp.vec3, p1: wp.vec3, normal: wp.vec3, offset: float):
    """Signed distance of segment p0-p1 to a half-space."""
    return wp.min(point_halfspace_distance(p0, normal, offset), point_halfspace_distance(p1, normal, offset))


@wp.func
def capsule_halfspace_distance(p0: wp.vec3, p1: wp.vec3, radius: float, normal: wp.vec3, offset: float):
    """Signed distance of capsule (p0-p1, radius) to a half-space."""
    return segment_halfspace_distance(p0, p1, normal, offset) - radius


@wp.func
def sphere_halfspace_distance(centre: wp.vec3, radius: float, normal: wp.vec3, offset: float):
    """Signed distance of a sphere to a half-space."""
    return point_halfspace_distance(centre, normal, offset) - radius


# ---------------------------------------------------------------------------------------------------------------
# A batch of pairs of any supported kinds (tests, examples; scenes write their own fused kernels)
# ---------------------------------------------------------------------------------------------------------------

@wp.func
def _core_closest_points(
    kind_a: int, a0: wp.vec3, a1: wp.vec3,
    kind_b: int, b0: wp.vec3, b1: wp.vec3, rot_b: wp.quat, half_b: wp.vec3,
):
    """Core distance and points for a point/segment core A (sphere: a1 = a0) against any core B."""
    dist = float(wp.nan)
    pa = wp.vec3(wp.nan)
    pb = wp.vec3(wp.nan)
    if kind_a < BOX_W:
        if kind_b < BOX_W:
            dist, pa, pb = segment_segment_closest_points(a0, a1, b0, b1)
        elif kind_b == BOX_W:
            dist, pa, pb = segment_box_closest_points(a0, a1, b0, rot_b, half_b)
        elif kind_b == HALFSPACE_W:
            dist, pa, pb = segment_halfspace_closest_points(a0, a1, b1, wp.dot(b1, b0))
    return dist, pa, pb


@wp.kernel
def pair_distances_kernel(
    kind: wp.array2d(dtype=wp.int32),
    p0: wp.array2d(dtype=wp.vec3),
    p1: wp.array2d(dtype=wp.vec3),
    rot: wp.array2d(dtype=wp.quat),
    half_extents: wp.array2d(dtype=wp.vec3),
    radius: wp.array2d(dtype=float),
    distance: wp.array(dtype=float),
    point_a: wp.array(dtype=wp.vec3),
    point_b: wp.array(dtype=wp.vec3),
):
    """Signed distance and core closest points of pair i = (shape [i, 0], shape [i, 1]), in the layout of
    `scenes.primitives.Primitives` (kind codes: `ShapeKind`).

    Unsupported pairs (box-box, box-half-space, half-space-half-space) give NaN;
    `scenes.primitives.pair_distances` refuses them.
    """
    i = wp.tid()
    flip = kind[i, 0] >= BOX_W  # put the point/segment core first
    a = wp.where(flip, 1, 0)
    b = 1 - a
    dist, pa, pb = _core_closest_points(
        kind[i, a], p0[i, a], p1[i, a], kind[i, b], p0[i, b], p1[i, b], rot[i, b], half_extents[i, b]
    )
    distance[i] = dist - radius[i, 0] - radius[i, 1]
    point_a[i] = wp.where(flip, pb, pa)
    point_b[i] = wp.where(flip, pa, pb)
