"""The braking shield's certified check (section 4.5, issue "a guarantee that holds in continuous time").

The sampled check of `shields/braking.py` looks at `checks_per_step` poses per decision step; between them a
pair's distance can fall further than the safety distance allows. Here every interval [a, b] of the rollout
(cut at the sample times, first interval [0, t_1]) gets a conservative lower bound on every checked pair's
distance for all t in [a, b]:

1. Joints. On one constant-jerk step joint j's velocity is a quadratic in t, so max |v_j| over [a, b] is exact
   (endpoints and the vertex). With m = (a + b) / 2, h = (b - a) / 2: int_m^t |v_j| <= Delta_j := h max|v_j|,
   so |q_j(t) - q_j(m)| <= Delta_j.
2. Points. A point p fixed to link L moves with speed <= sum_k |v_k| dist(p, axis_k) over the movable joints k
   on L's chain (prismatic: |v_k|). dist(p, axis_k) only changes with the joints i distal to k, each moving p
   relative to k's frame by at most Delta_i R_i, so R_k := r_k(m) + sum_{i distal to k} Delta_i R_i bounds it
   over [a, b] (r_k(m): the distance at the midpoint pose; evaluated from the distal joint to the proximal one;
   prismatic R_k = 1), and |p(t) - p(m)| <= D(p) := sum_k Delta_k R_k.
3. Capsules. A segment's points are convex combinations of its endpoints: every point moves at most
   D(c) = max(D(p0), D(p1)); the radius does not change. Segment-segment, segment-box (min of the box SDF
   over the segment) and segment-floor distances are 1-Lipschitz in each segment's points, so
   d(t) >= d(m) - D(c1) - D(c2) (capsule vs static obstacle: d(m) - D(c)).
4. Rounding. The kernels run in float32: Delta_j is rounded up (velocity magnitudes + REL_Q x the terms'
   magnitudes, x (1 + REL), + ABS_Q rad), D(c) is scaled by (1 + REL), and DISTANCE_MARGIN (m) is subtracted
   from every bound for the float32 FK and distance errors (checked against the float64 reference in
   tests/test_certified.py).

An interval is certified when the minimum bound over the checked pairs is >= the safety distance; otherwise it
is split into halves (new midpoint poses), level by level, up to `depth` levels; an interval still uncertified
at the last level makes the rollout unsafe (`Reason.UNCERTIFIED`). A midpoint pose that itself violates the
safety distance makes it unsafe with that pair's category. Moving obstacles are not part of the bound (their
pairs stay sampled by the braking shield).

`interval_bounds` (Warp) and `interval_bounds_reference` (NumPy float64) evaluate the bound of given intervals;
`certify_device` runs the adaptive subdivision for a batch of rollouts on the device (host loop over levels
only, one host read per level); `certify` is its NumPy-in, NumPy-out form.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import warp as wp

from scenes import collision, distance
from scenes.kinematics import (
    JOINT_PRISMATIC,
    JOINT_REVOLUTE,
    JointType,
    TreeArrays,
    link_transforms_reference,
)

wp.set_module_options({"enable_backward": False})

REL = 1.0e-4  # relative round-up of Delta_j and D(c)
REL_Q = 1.0e-5  # velocity rounding: |v + a t + j t^2 / 2| is known to ~1e-7 x (|v| + |a| t + |j| t^2)
ABS_Q = 1.0e-5  # rad (or m): float32 error of the midpoint position (a few ulp of |q| <= ~2 pi) and of h
DISTANCE_MARGIN = 5.0e-5  # m: float32 FK and distance errors (measured ~1e-6 m against float64)
FAR = collision.FAR
UNCERTIFIED = -1  # certify's "why" for a depth-limited interval (the braking shield maps it to its Reason code)


# ---------------------------------------------------------------------------------------------------------------
# Warp kernels
# ---------------------------------------------------------------------------------------------------------------

@wp.func
def _speed_at(v: float, a: float, jerk: float, t: float):
    return wp.abs(v + a * t + 0.5 * jerk * t * t)


@wp.kernel
def midpoint_kernel(coef: wp.array3d(dtype=wp.vec4), item_rollout: wp.array(dtype=wp.int32),
                    item_step: wp.array(dtype=wp.int32), item_num: wp.array(dtype=wp.int32), den: int, dt: float,
                    q_mid: wp.array2d(dtype=wp.float32), delta: wp.array2d(dtype=wp.float32)):
    """Item n, joint j: the interval [dt num / den, dt (num + 1) / den] of step item_step[n] of rollout
    item_rollout[n]; coef[r, k, j] = (p, v, a, jerk) at the start of step k. Writes the midpoint position and the
    rounded-up Delta_j (columns beyond the robot joints, e.g. the resting human's, stay zero)."""
    n, j = wp.tid()
    c = coef[item_rollout[n], item_step[n], j]
    p = c[0]
    v = c[1]
    a = c[2]
    jerk = c[3]
    num = item_num[n]
    ta = dt * (float(num) / float(den))
    tb = dt * (float(num + 1) / float(den))
    m = 0.5 * (ta + tb)
    h = 0.5 * (tb - ta) + 1.0e-6 * dt
    vmax = wp.max(_speed_at(v, a, jerk, ta), _speed_at(v, a, jerk, tb))
    if jerk != 0.0:
        vmax = wp.max(vmax, _speed_at(v, a, jerk, wp.clamp(-a / jerk, ta, tb)))
    scale = wp.abs(v) + wp.abs(a) * tb + wp.abs(jerk) * tb * tb
    q_mid[n, j] = p + v * m + a * m * m * 0.5 + jerk * m * m * m * (1.0 / 6.0)
    d = h * (vmax + float(REL_Q) * scale) * (1.0 + float(REL)) + float(ABS_Q)
    if wp.isnan(d):
        d = float(FAR)  # fail closed
    delta[n, j] = d


@wp.func
def _point_displacement(tree: TreeArrays, links: wp.array2d(dtype=wp.transform), n: int, link: int, x: wp.vec3,
                        delta: wp.array2d(dtype=wp.float32)):
    """D(x) = sum_k Delta_k R_k over the movable joints on link's chain, distal to proximal (module docstring)."""
    s = float(0.0)
    node = link
    while node >= 0:
        kind = tree.joint_type[node]
        col = tree.q_column[node]
        if col >= 0:
            if kind == JOINT_REVOLUTE:
                tf = links[n, node]
                axis = wp.quat_rotate(wp.transform_get_rotation(tf), tree.axis[node])
                rel = x - wp.transform_get_translation(tf)
                off = rel - wp.dot(rel, axis) * axis
                s = s + delta[n, col] * (wp.length(off) + s)
            elif kind == JOINT_PRISMATIC:
                s = s + delta[n, col]
        node = tree.parent[node]
    return s


@wp.kernel
def bound_kernel(tree: TreeArrays, geo: collision.GeometryArrays, links: wp.array2d(dtype=wp.transform),
                 p0: wp.array2d(dtype=wp.vec3), p1: wp.array2d(dtype=wp.vec3), delta: wp.array2d(dtype=wp.float32),
                 disp: wp.array2d(dtype=wp.float32), out_bound: wp.array(dtype=wp.float32),
                 out_bound_category: wp.array(dtype=wp.int32), out_mid: wp.array(dtype=wp.float32),
                 out_mid_category: wp.array(dtype=wp.int32)):
    """Per item: each capsule's D, then min over the checked self/static pairs of d(m) - D_i (- D_j) - margin,
    and the midpoint's own minimum distance (with the categories attaining them)."""
    n = wp.tid()
    for c in range(geo.capsule_link.shape[0]):
        link = geo.capsule_link[c]
        d0 = _point_displacement(tree, links, n, link, p0[n, c], delta)
        d1 = _point_displacement(tree, links, n, link, p1[n, c], delta)
        disp[n, c] = wp.max(d0, d1) * (1.0 + float(REL))
    best = float(FAR)
    best_cat = int(-1)
    mid = float(FAR)
    mid_cat = int(-1)
    for k in range(geo.cc.shape[0]):
        if geo.cc_category[k] != collision.SELF:
            continue
        i = geo.cc[k][0]
        j = geo.cc[k][1]
        a0 = p0[n, i]
        a1 = p1[n, i]
        c0 = p0[n, j]
        c1 = p1[n, j]
        # branch and bound (as collision.min_distances_kernel): a pair whose bounding-sphere lower bound can lower
        # neither the midpoint minimum nor the bound is skipped; the results are those of the full loop
        lower = collision.capsule_pair_lower_bound(a0, a1, geo.capsule_radius[i], c0, c1, geo.capsule_radius[j])
        if lower >= mid + collision.BOUND_MARGIN and \
                lower - disp[n, i] - disp[n, j] - float(DISTANCE_MARGIN) >= best + collision.BOUND_MARGIN:
            continue
        d = collision.fail_closed(distance.segment_segment_distance(a0, a1, c0, c1)
                                  - geo.capsule_radius[i] - geo.capsule_radius[j])
        b = collision.fail_closed(d - disp[n, i] - disp[n, j] - float(DISTANCE_MARGIN))
        if d < mid:
            mid = d
            mid_cat = collision.SELF
        if b < best:
            best = b
            best_cat = collision.SELF
    for k in range(geo.cb.shape[0]):
        i = geo.cb[k][0]
        bx = geo.cb[k][1]
        a0 = p0[n, i]
        a1 = p1[n, i]
        lower = collision.capsule_box_lower_bound(a0, a1, geo.capsule_radius[i], geo.box_center[bx],
                                                  geo.box_half[bx])
        if lower >= mid + collision.BOUND_MARGIN and \
                lower - disp[n, i] - float(DISTANCE_MARGIN) >= best + collision.BOUND_MARGIN:
            continue
        d = collision.fail_closed(distance.segment_box_distance(a0, a1, geo.box_center[bx], geo.box_rotation[bx],
                                                                geo.box_half[bx]) - geo.capsule_radius[i])
        b = collision.fail_closed(d - disp[n, i] - float(DISTANCE_MARGIN))
        if d < mid:
            mid = d
            mid_cat = collision.STATIC
        if b < best:
            best = b
            best_cat = collision.STATIC
    for k in range(geo.cf.shape[0]):
        i = geo.cf[k][0]
        d = collision.fail_closed(wp.min(p0[n, i][2], p1[n, i][2]) - geo.floor_height[geo.cf[k][1]]
                                  - geo.capsule_radius[i])
        b = collision.fail_closed(d - disp[n, i] - float(DISTANCE_MARGIN))
        if d < mid:
            mid = d
            mid_cat = collision.STATIC
        if b < best:
            best = b
            best_cat = collision.STATIC
    out_bound[n] = best
    out_bound_category[n] = best_cat
    out_mid[n] = mid
    out_mid_category[n] = mid_cat


def _bounds(scene, coef: wp.array, rollout: wp.array, step: wp.array, num: wp.array, den: int, dt: float):
    """`interval_bounds` on device arrays: (bound, bound category, midpoint distance, midpoint category, Delta)."""
    device = scene.device
    n = rollout.shape[0]
    num_q = scene.tree.num_q
    q_mid = wp.zeros((n, num_q), dtype=wp.float32, device=device)
    delta = wp.zeros((n, num_q), dtype=wp.float32, device=device)
    wp.launch(midpoint_kernel, dim=(n, coef.shape[2]), inputs=[coef, rollout, step, num, int(den), float(dt)],
              outputs=[q_mid, delta], device=device)
    geo = scene.device_geometry(include_moving=False)
    tree = scene.device_tree
    caps = len(scene.capsules.link)
    links = wp.empty((n, len(scene.tree.link_names)), dtype=wp.transform, device=device)
    p0 = wp.empty((n, caps), dtype=wp.vec3, device=device)
    p1 = wp.empty((n, caps), dtype=wp.vec3, device=device)
    no_skip = wp.empty(0, dtype=wp.int32, device=device)
    wp.launch(collision.place_capsules_kernel, dim=n, inputs=[tree, geo, q_mid, 1, no_skip],
              outputs=[links, p0, p1], device=device)
    disp = wp.empty((n, caps), dtype=wp.float32, device=device)
    bound, bound_cat, mid, mid_cat = (wp.empty(n, dtype=t, device=device)
                                      for t in (wp.float32, wp.int32, wp.float32, wp.int32))
    wp.launch(bound_kernel, dim=n, inputs=[tree, geo, links, p0, p1, delta, disp],
              outputs=[bound, bound_cat, mid, mid_cat], device=device)
    return bound, bound_cat, mid, mid_cat, delta


def interval_bounds(scene, coef: wp.array, rollout, step, num, den: int, dt: float):
    """Warp: per item (rollout, step, num) the bound over [dt num / den, dt (num + 1) / den] of that step.
    coef: (R, steps, J) vec4 (p, v, a, jerk). Returns NumPy (bound, bound category, midpoint distance, midpoint
    category, Delta (items, num_q))."""
    n = len(rollout)
    if n == 0:
        z = np.zeros(0)
        return z, z.astype(np.int32), z, z.astype(np.int32), np.zeros((0, scene.tree.num_q))
    ints = [wp.array(np.asarray(x, np.int32), dtype=wp.int32, device=scene.device) for x in (rollout, step, num)]
    return tuple(x.numpy() for x in _bounds(scene, coef, *ints, den, dt))


@wp.kernel
def _counts_kernel(todo: wp.array(dtype=wp.int32), intervals: wp.array(dtype=wp.int32),
                   counts: wp.array(dtype=wp.int32)):
    r = wp.tid()
    counts[r] = 0
    if todo[r] != 0:
        counts[r] = intervals[r]


@wp.kernel
def _first_items_kernel(todo: wp.array(dtype=wp.int32), intervals: wp.array(dtype=wp.int32),
                        end: wp.array(dtype=wp.int32), checks: int, item_rollout: wp.array(dtype=wp.int32),
                        item_step: wp.array(dtype=wp.int32), item_num: wp.array(dtype=wp.int32)):
    """Level 0: rollout r's intervals s = 0 .. intervals[r] - 1 at end[r] - count + s (end: inclusive scan of the
    counts), so items are ordered by rollout, then interval, as a host loop would list them."""
    r, s = wp.tid()
    count = int(0)
    if todo[r] != 0:
        count = intervals[r]
    if s < count:
        n = end[r] - count + s
        item_rollout[n] = r
        item_step[n] = s // checks
        item_num[n] = s % checks


@wp.kernel
def _judge_items_kernel(item_rollout: wp.array(dtype=wp.int32), bound: wp.array(dtype=wp.float32),
                        mid: wp.array(dtype=wp.float32), safety: float, status: wp.array(dtype=wp.int32),
                        first_violation: wp.array(dtype=wp.int32), rollout_bound: wp.array(dtype=wp.float32)):
    """Per item: 1 certified (its bound is folded into the rollout's minimum), 2 its midpoint pose violates the
    safety distance (the rollout's first such item is kept: it names the reason), 0 still open."""
    n = wp.tid()
    r = item_rollout[n]
    if mid[n] < safety:
        status[n] = 2
        wp.atomic_min(first_violation, r, n)
    elif bound[n] >= safety:
        status[n] = 1
        wp.atomic_min(rollout_bound, r, bound[n])
    else:
        status[n] = 0


@wp.kernel
def _violations_kernel(item_rollout: wp.array(dtype=wp.int32), status: wp.array(dtype=wp.int32),
                       mid_category: wp.array(dtype=wp.int32), first_violation: wp.array(dtype=wp.int32),
                       ok: wp.array(dtype=wp.int32), why: wp.array(dtype=wp.int32)):
    n = wp.tid()
    r = item_rollout[n]
    if status[n] == 2:
        ok[r] = 0  # every violating item writes the same value
        if first_violation[r] == n:
            why[r] = 1 + wp.max(mid_category[n], 0)


@wp.kernel
def _open_items_kernel(item_rollout: wp.array(dtype=wp.int32), status: wp.array(dtype=wp.int32),
                       ok: wp.array(dtype=wp.int32), keep: wp.array(dtype=wp.int32)):
    """An item is split further when it is open and its rollout has no violation (ok after this level's)."""
    n = wp.tid()
    keep[n] = int(status[n] == 0 and ok[item_rollout[n]] != 0)


@wp.kernel
def _uncertified_kernel(item_rollout: wp.array(dtype=wp.int32), keep: wp.array(dtype=wp.int32),
                        ok: wp.array(dtype=wp.int32), why: wp.array(dtype=wp.int32)):
    """Deepest level: a rollout with an item still open is not certified (same values from every such item)."""
    n = wp.tid()
    if keep[n] != 0:
        r = item_rollout[n]
        ok[r] = 0
        why[r] = UNCERTIFIED


@wp.kernel
def _split_items_kernel(keep: wp.array(dtype=wp.int32), end: wp.array(dtype=wp.int32),
                        item_rollout: wp.array(dtype=wp.int32), item_step: wp.array(dtype=wp.int32),
                        item_num: wp.array(dtype=wp.int32), new_rollout: wp.array(dtype=wp.int32),
                        new_step: wp.array(dtype=wp.int32), new_num: wp.array(dtype=wp.int32)):
    """A kept item becomes its two halves, in place of order (end: inclusive scan of keep)."""
    n = wp.tid()
    if keep[n] != 0:
        k = 2 * (end[n] - 1)
        for half in range(2):
            new_rollout[k + half] = item_rollout[n]
            new_step[k + half] = item_step[n]
            new_num[k + half] = 2 * item_num[n] + half


@wp.kernel
def _finish_kernel(ok: wp.array(dtype=wp.int32), rollout_bound: wp.array(dtype=wp.float32)):
    r = wp.tid()
    if ok[r] == 0:
        rollout_bound[r] = wp.nan
    elif rollout_bound[r] == wp.inf:
        rollout_bound[r] = float(FAR)


def _last(end: wp.array) -> int:
    """The last element of an inclusive scan: how many items there are (the level's one host read)."""
    return int(end[end.shape[0] - 1:].numpy()[0]) if end.shape[0] else 0


@dataclasses.dataclass
class Certificate:
    """Per rollout: ok (every interval certified), why (0 ok; 1 + category of a midpoint that violates the safety
    distance, i.e. the braking shield's SELF / STATIC codes; UNCERTIFIED when the depth limit was reached), bound
    (min certified lower bound over its intervals, m; NaN where not certified), and counts of evaluated intervals
    per level. Arrays are Warp arrays on the scene's device from `certify_device`, NumPy from `certify`."""

    ok: np.ndarray | wp.array
    why: np.ndarray | wp.array
    bound: np.ndarray | wp.array
    items_per_level: list


def certify_device(scene, coef: wp.array, intervals: wp.array, todo: wp.array, checks: int, dt: float,
                   safety: float, depth: int) -> Certificate:
    """Adaptive certification of the rollouts with todo[r] != 0 (int32, R) with intervals[r] (int32) sample
    intervals each (interval s: step s // checks, [dt (s % checks) / checks, dt (s % checks + 1) / checks] of it).
    Everything stays on the device: per level one batch of kernels over the compacted list of open (rollout,
    interval) items (prefix scans keep their order) and one host read, the number of items of the next level."""
    device = scene.device
    rollouts = todo.shape[0]
    ok = wp.clone(todo)
    why = wp.zeros(rollouts, dtype=wp.int32, device=device)
    bound = wp.full(rollouts, wp.inf, dtype=wp.float32, device=device)
    first_violation = wp.empty(rollouts, dtype=wp.int32, device=device)
    counts = wp.empty(rollouts, dtype=wp.int32, device=device)
    wp.launch(_counts_kernel, dim=rollouts, inputs=[todo, intervals], outputs=[counts], device=device)
    end = wp.empty_like(counts)
    wp.utils.array_scan(counts, end, inclusive=True)
    n = _last(end)
    most = coef.shape[1] * checks  # intervals[r] <= steps x checks (the rollout's horizon)
    items = [wp.empty(n, dtype=wp.int32, device=device) for _ in range(3)]
    if n:
        wp.launch(_first_items_kernel, dim=(rollouts, most), inputs=[todo, intervals, end, int(checks)],
                  outputs=items, device=device)
    per_level = []
    for level in range(depth + 1):
        if n == 0:
            break
        per_level.append(n)
        b, _, mid, mid_cat, _ = _bounds(scene, coef, *items, checks * 2 ** level, dt)
        status = wp.empty(n, dtype=wp.int32, device=device)
        first_violation.fill_(2 ** 31 - 1)
        wp.launch(_judge_items_kernel, dim=n, inputs=[items[0], b, mid, float(safety)],
                  outputs=[status, first_violation, bound], device=device)
        wp.launch(_violations_kernel, dim=n, inputs=[items[0], status, mid_cat, first_violation],
                  outputs=[ok, why], device=device)
        keep = wp.empty(n, dtype=wp.int32, device=device)
        wp.launch(_open_items_kernel, dim=n, inputs=[items[0], status, ok], outputs=[keep], device=device)
        if level == depth:
            wp.launch(_uncertified_kernel, dim=n, inputs=[items[0], keep], outputs=[ok, why], device=device)
            break
        end = wp.empty_like(keep)
        wp.utils.array_scan(keep, end, inclusive=True)
        children = 2 * _last(end)
        new = [wp.empty(children, dtype=wp.int32, device=device) for _ in range(3)]
        if children:
            wp.launch(_split_items_kernel, dim=n, inputs=[keep, end, *items], outputs=new, device=device)
        items, n = new, children
    wp.launch(_finish_kernel, dim=rollouts, inputs=[ok], outputs=[bound], device=device)
    return Certificate(ok, why, bound, per_level)


def certify(scene, coef: wp.array, intervals: np.ndarray, todo: np.ndarray, checks: int, dt: float,
            safety: float, depth: int) -> Certificate:
    """`certify_device` with NumPy in and out: todo (bool, R), intervals (R,); ok as bool."""
    device = scene.device
    intervals = np.asarray(intervals)
    if intervals.size and (intervals.min() < 0 or intervals.max() > coef.shape[1] * checks):
        raise ValueError(f"intervals must lie in [0, steps x checks = {coef.shape[1] * checks}], got "
                         f"{intervals.min()}..{intervals.max()}")
    as_int = lambda x: wp.array(np.asarray(x).astype(np.int32), dtype=wp.int32, device=device)  # noqa: E731
    cert = certify_device(scene, coef, as_int(intervals), as_int(np.asarray(todo, bool)), checks, dt, safety, depth)
    return Certificate(cert.ok.numpy().astype(bool), cert.why.numpy(), cert.bound.numpy().astype(np.float64),
                       cert.items_per_level)


# ---------------------------------------------------------------------------------------------------------------
# Float64 NumPy reference (tests)
# ---------------------------------------------------------------------------------------------------------------

def positions_reference(coef: np.ndarray, rollout, step, t) -> np.ndarray:
    """Joint positions (N, J), float64, at local times t (N,) of step `step` of rollout `rollout`."""
    c = np.asarray(coef, np.float64)[rollout, step]  # (N, J, 4)
    t = np.asarray(t, np.float64)[:, None]
    return c[..., 0] + c[..., 1] * t + c[..., 2] * t * t / 2 + c[..., 3] * t ** 3 / 6


def _segment_segment64(p0, p1, q0, q1):
    """Exact float64 segment-segment distance: the convex quadratic's minimum over the unit square is at its
    interior stationary point (if inside) or on an edge (a point-segment distance, clipped projection)."""
    from scenes.distance_reference import point_segment_distance as psd

    best = np.minimum.reduce([psd(p0, q0, q1), psd(p1, q0, q1), psd(q0, p0, p1), psd(q1, p0, p1)])
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a, e = np.einsum("ij,ij->i", d1, d1), np.einsum("ij,ij->i", d2, d2)
    b, c, f = np.einsum("ij,ij->i", d1, d2), np.einsum("ij,ij->i", d1, r), np.einsum("ij,ij->i", d2, r)
    det = a * e - b * b
    safe = det > 1e-14 * np.maximum(a * e, 1e-30)
    det = np.where(safe, det, 1.0)
    s, t = (b * f - c * e) / det, (a * f - b * c) / det
    inside = safe & (s > 0) & (s < 1) & (t > 0) & (t < 1)
    inner = np.linalg.norm(p0 + s[:, None] * d1 - q0 - t[:, None] * d2, axis=1)
    return np.where(inside, np.minimum(best, inner), best)


def _segment_box64(p0, p1, centre, rotation, half, samples: int = 17, steps: int = 60):
    """min over the segment of the box SDF (convex along the segment): bracket by samples, golden section."""
    from scenes.distance_reference import box_sdf

    def f(u):
        x = p0 + u[:, None] * (p1 - p0)
        return box_sdf(np.einsum("ji,nj->ni", rotation, x - centre), half)

    n = len(p0)
    grid = np.linspace(0, 1, samples)
    vals = np.stack([f(np.full(n, g)) for g in grid], axis=1)
    kk = np.argmin(vals, axis=1)
    lo, hi = grid[np.maximum(kk - 1, 0)], grid[np.minimum(kk + 1, samples - 1)]
    g = (np.sqrt(5) - 1) / 2
    best = vals.min(axis=1)
    for _ in range(steps):
        c, d = hi - g * (hi - lo), lo + g * (hi - lo)
        fc, fd = f(c), f(d)
        best = np.minimum(best, np.minimum(fc, fd))
        left = fc < fd
        hi, lo = np.where(left, d, hi), np.where(left, lo, c)
    return best


def pair_distances_reference(scene, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Float64 signed distances (N, pairs) of the checked self and static pairs for robot poses q (N, J); also
    returns the capsule endpoints (N, C, 3) x 2 and the link transforms (N, L, 4, 4)."""
    tree, caps, pairs = scene.tree, scene.capsules, scene.pairs.without_moving()
    qq = np.zeros((len(q), tree.num_q))
    qq[:, : q.shape[1]] = q
    tf = link_transforms_reference(tree, qq)
    tcap = tf[:, caps.link]
    rot, pos = tcap[..., :3, :3], tcap[..., :3, 3]
    e0 = np.einsum("ncij,cj->nci", rot, caps.p0) + pos
    e1 = np.einsum("ncij,cj->nci", rot, caps.p1) + pos
    cols = []
    for (i, j), cat in zip(pairs.capsule_capsule, pairs.capsule_capsule_category):
        if cat != collision.SELF:
            continue
        cols.append(_segment_segment64(e0[:, i], e1[:, i], e0[:, j], e1[:, j]) - caps.radius[i] - caps.radius[j])
    from scenes.catalog import box_rotation

    for i, bx in pairs.capsule_box:
        box = scene.boxes[bx]
        cols.append(_segment_box64(e0[:, i], e1[:, i], np.asarray(box.center, float), box_rotation(box),
                                   np.asarray(box.half_extents, float)) - caps.radius[i])
    for i, fl in pairs.capsule_floor:
        cols.append(np.minimum(e0[:, i, 2], e1[:, i, 2]) - scene.floors[fl].height - caps.radius[i])
    d = np.stack(cols, axis=1) if cols else np.full((len(q), 0), FAR)
    return d, (e0, e1), tf


def interval_bounds_reference(scene, coef: np.ndarray, rollout, step, num, den: int, dt: float):
    """Float64 NumPy version of `interval_bounds` (the same bound and margins): (bound, midpoint distance)."""
    tree, caps, pairs = scene.tree, scene.capsules, scene.pairs.without_moving()
    c = np.asarray(coef, np.float64)[rollout, step]  # (N, J, 4)
    p, v, a, jerk = (c[..., i] for i in range(4))
    ta = dt * (np.asarray(num, float) / den)[:, None]
    tb = dt * ((np.asarray(num, float) + 1) / den)[:, None]
    m, h = (ta + tb) / 2, (tb - ta) / 2 + 1e-6 * dt

    def speed(t):
        return np.abs(v + a * t + 0.5 * jerk * t * t)

    vertex = np.clip(-a / np.where(jerk != 0, jerk, 1.0), ta, tb)
    vmax = np.maximum.reduce([speed(ta), speed(tb), np.where(jerk != 0, speed(vertex), 0.0)])
    scale = np.abs(v) + np.abs(a) * tb + np.abs(jerk) * tb * tb
    delta_j = h * (vmax + REL_Q * scale) * (1 + REL) + ABS_Q
    q_mid = p + v * m + a * m * m / 2 + jerk * m ** 3 / 6
    d, (e0, e1), tf = pair_distances_reference(scene, q_mid)
    delta = np.zeros((len(q_mid), tree.num_q))
    delta[:, : q_mid.shape[1]] = delta_j
    disp = np.zeros((len(q_mid), len(caps.link)))
    for ci, link in enumerate(caps.link):
        for x in (e0[:, ci], e1[:, ci]):
            s = np.zeros(len(q_mid))
            node = link
            while node >= 0:
                col = tree.q_column[node]
                if col >= 0 and tree.joint_type[node] == JointType.REVOLUTE:
                    axis = tf[:, node, :3, :3] @ tree.axis[node]
                    rel = x - tf[:, node, :3, 3]
                    off = rel - np.einsum("ni,ni->n", rel, axis)[:, None] * axis
                    s = s + delta[:, col] * (np.linalg.norm(off, axis=1) + s)
                elif col >= 0 and tree.joint_type[node] == JointType.PRISMATIC:
                    s = s + delta[:, col]
                node = tree.parent[node]
            disp[:, ci] = np.maximum(disp[:, ci], s)
    disp *= 1 + REL
    cols = []
    for i, j in pairs.capsule_capsule[pairs.capsule_capsule_category == collision.SELF]:
        cols.append(disp[:, i] + disp[:, j])
    for i in np.concatenate([pairs.capsule_box[:, 0], pairs.capsule_floor[:, 0]]).astype(int):
        cols.append(disp[:, i])
    moved = np.stack(cols, axis=1) if cols else np.zeros_like(d)
    return (d - moved - DISTANCE_MARGIN).min(axis=1, initial=FAR), d.min(axis=1, initial=FAR)
