"""A scene's collision geometry, its pair lists, and batched minimum distances per category.

Categories (the thesis' safety conditions, section 4.4): self (robot link vs robot link, also between robots
driven as one unit), static (robot link vs table, monitor, walls, floor) and moving (robot link vs the human's
links, the ball, the space station, the asteroid). For P poses (W worlds x S samples, flattened), one kernel
walks the kinematic tree, places every capsule and takes the minimum signed distance per category over the
pair lists, with the pair that attains it.

Which pairs are checked ("only pairs that can collide", Table 4.1) is decided once per scene by
`candidate_pairs` and `select_pairs`: links less than three movable joints apart and pairs that touch in the
home pose (e.g. ARMAR-6's shoulder capsules) are
left out, and so are pairs whose distance no joint changes (or changes by less than `NEAR` and never reaches
zero) and pairs that never come within `NEAR` of each other over many random poses.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import warp as wp

from robots.model import MIN_JOINTS_APART
from scenes import distance
from scenes.catalog import Box, Floor, box_rotation
from scenes.kinematics import JointType, KinematicTree, TreeArrays, link_transform, tree_arrays

# No gradients are needed: skipping the adjoint code halves what Warp compiles (minutes for CUDA).
wp.set_module_options({"enable_backward": False})

SELF, STATIC, MOVING = 0, 1, 2
CATEGORIES = ("self", "static", "moving")
FAR = 1.0e3  # distance reported for a category without pairs


@dataclasses.dataclass
class CapsuleTable:
    """All capsules fixed to the scene's links (NumPy)."""

    link: np.ndarray  # (C,) link index in the tree
    p0: np.ndarray  # (C, 3) link frame
    p1: np.ndarray  # (C, 3)
    radius: np.ndarray  # (C,)
    owner: np.ndarray  # (C,) articulation index
    moving: np.ndarray  # (C,) bool: belongs to a moving obstacle (the human), not to a robot
    names: list[str]  # "<articulation>/<link>"


@dataclasses.dataclass
class PairLists:
    """Pairs by primitive types; each row holds two indices."""

    capsule_capsule: np.ndarray  # (n, 2) capsule indices; category SELF or MOVING (human)
    capsule_capsule_category: np.ndarray  # (n,)
    capsule_box: np.ndarray  # (n, 2) capsule, box
    capsule_floor: np.ndarray  # (n, 2) capsule, floor
    capsule_moving: np.ndarray  # (n, 2) capsule, rigid moving obstacle (given per pose)

    def without_moving(self) -> "PairLists":
        keep = self.capsule_capsule_category != MOVING
        return PairLists(self.capsule_capsule[keep], self.capsule_capsule_category[keep], self.capsule_box,
                         self.capsule_floor, self.capsule_moving[:0])

    def pair_capsules(self, k: int) -> list[int]:
        """The scene capsules of pair number k as `min_distances_kernel` numbers the pairs (capsule-capsule, then
        capsule-box, capsule-floor, capsule-moving): both capsules of a capsule-capsule pair, the one capsule of
        the others; [] for k = -1 (a category without pairs)."""
        if k < 0:
            return []
        for rows, both in ((self.capsule_capsule, True), (self.capsule_box, False), (self.capsule_floor, False),
                           (self.capsule_moving, False)):
            if k < len(rows):
                return [int(x) for x in rows[k]] if both else [int(rows[k][0])]
            k -= len(rows)
        raise IndexError("pair number beyond the scene's pair lists")

    def counts(self) -> dict:
        cc = self.capsule_capsule_category
        return {"self": int(np.sum(cc == SELF)), "static": len(self.capsule_box) + len(self.capsule_floor),
                "moving": int(np.sum(cc == MOVING)) + len(self.capsule_moving)}


@wp.struct
class GeometryArrays:
    capsule_link: wp.array(dtype=wp.int32)
    capsule_p0: wp.array(dtype=wp.vec3)
    capsule_p1: wp.array(dtype=wp.vec3)
    capsule_radius: wp.array(dtype=wp.float32)
    box_center: wp.array(dtype=wp.vec3)
    box_rotation: wp.array(dtype=wp.mat33)
    box_half: wp.array(dtype=wp.vec3)
    floor_height: wp.array(dtype=wp.float32)
    cc: wp.array(dtype=wp.vec2i)
    cc_category: wp.array(dtype=wp.int32)
    cb: wp.array(dtype=wp.vec2i)
    cf: wp.array(dtype=wp.vec2i)
    cm: wp.array(dtype=wp.vec2i)


@wp.func
def pose_needed(pose: int, samples: int, valid: wp.array(dtype=wp.int32)):
    """Poses are numbered row * samples + sample; valid[row] samples of a row are evaluated (all if valid is
    empty), the rest skipped (a braking rollout that is at rest needs no more checks)."""
    if valid.shape[0] == 0:
        return True
    return pose % samples < valid[pose / samples]


@wp.kernel
def place_capsules_kernel(tree: TreeArrays, geo: GeometryArrays, q: wp.array2d(dtype=wp.float32),
                          samples: int, valid: wp.array(dtype=wp.int32),
                          links: wp.array2d(dtype=wp.transform), p0: wp.array2d(dtype=wp.vec3),
                          p1: wp.array2d(dtype=wp.vec3)):
    """Forward kinematics of one pose per thread, then every capsule's endpoints in the world frame."""
    pose = wp.tid()
    if not pose_needed(pose, samples, valid):
        return
    for link in range(tree.num_links):
        parent = tree.parent[link]
        parent_tf = wp.transform_identity()
        if parent >= 0:
            parent_tf = links[pose, parent]
        links[pose, link] = link_transform(tree, link, q, pose, parent_tf)
    for c in range(geo.capsule_link.shape[0]):
        tf = links[pose, geo.capsule_link[c]]
        p0[pose, c] = wp.transform_point(tf, geo.capsule_p0[c])
        p1[pose, c] = wp.transform_point(tf, geo.capsule_p1[c])


@wp.func
def fail_closed(d: float):
    """A distance that is not a number (a NaN pose or obstacle) counts as a deep collision, never as far away."""
    if wp.isnan(d):
        return -float(FAR)
    return d


BOUND_MARGIN = wp.constant(1.0e-5)  # m: far above the float32 rounding of a bound over coordinates of a few metres


@wp.func
def capsule_pair_lower_bound(a0: wp.vec3, a1: wp.vec3, ra: float, b0: wp.vec3, b1: wp.vec3, rb: float):
    """A cheap lower bound on two capsules' distance: their segments' bounding spheres (branch and bound)."""
    return wp.length(0.5 * (a0 + a1 - b0 - b1)) - 0.5 * (wp.length(a1 - a0) + wp.length(b1 - b0)) - ra - rb


@wp.func
def capsule_box_lower_bound(a0: wp.vec3, a1: wp.vec3, ra: float, center: wp.vec3, half: wp.vec3):
    """A cheap lower bound on a capsule's distance to a box: both bounding spheres (branch and bound)."""
    return wp.length(0.5 * (a0 + a1) - center) - 0.5 * wp.length(a1 - a0) - wp.length(half) - ra


@wp.kernel
def min_distances_kernel(geo: GeometryArrays, p0: wp.array2d(dtype=wp.vec3), p1: wp.array2d(dtype=wp.vec3),
                         moving_p0: wp.array2d(dtype=wp.vec3), moving_p1: wp.array2d(dtype=wp.vec3),
                         moving_radius: wp.array2d(dtype=wp.float32), samples: int,
                         valid: wp.array(dtype=wp.int32),
                         out_distance: wp.array2d(dtype=wp.float32), out_pair: wp.array2d(dtype=wp.int32)):
    """Per pose and category: the minimum signed distance and the pair (index into that category's lists,
    numbered capsule-capsule, then capsule-box, capsule-floor, capsule-moving) that attains it. Skipped poses
    (see pose_needed) report FAR."""
    pose = wp.tid()
    if not pose_needed(pose, samples, valid):
        for c in range(3):
            out_distance[pose, c] = float(FAR)
            out_pair[pose, c] = -1
        return
    best_self = float(FAR)
    best_static = float(FAR)
    best_moving = float(FAR)
    arg_self = int(-1)
    arg_static = int(-1)
    arg_moving = int(-1)
    # Branch and bound: a pair whose cheap lower bound (bounding spheres of the segments and boxes) is not below
    # the category's best so far cannot change the minimum or its (first) pair, so its exact distance is skipped;
    # the results are those of the exhaustive loop, bit for bit (a NaN bound compares false: computed exactly;
    # BOUND_MARGIN covers the float32 rounding of the bound itself).
    n_cc = geo.cc.shape[0]
    for k in range(n_cc):
        i = geo.cc[k][0]
        j = geo.cc[k][1]
        a0 = p0[pose, i]
        a1 = p1[pose, i]
        b0 = p0[pose, j]
        b1 = p1[pose, j]
        self_pair = geo.cc_category[k] == SELF
        best = best_moving
        if self_pair:
            best = best_self
        lower = capsule_pair_lower_bound(a0, a1, geo.capsule_radius[i], b0, b1, geo.capsule_radius[j])
        if not (lower >= best + BOUND_MARGIN):
            d = distance.segment_segment_distance(a0, a1, b0, b1) - geo.capsule_radius[i] - geo.capsule_radius[j]
            d = fail_closed(d)
            if self_pair:
                if d < best_self:
                    best_self = d
                    arg_self = k
            elif d < best_moving:
                best_moving = d
                arg_moving = k
    n_cb = geo.cb.shape[0]
    for k in range(n_cb):
        i = geo.cb[k][0]
        b = geo.cb[k][1]
        a0 = p0[pose, i]
        a1 = p1[pose, i]
        lower = capsule_box_lower_bound(a0, a1, geo.capsule_radius[i], geo.box_center[b], geo.box_half[b])
        if not (lower >= best_static + BOUND_MARGIN):
            d = fail_closed(distance.segment_box_distance(a0, a1, geo.box_center[b], geo.box_rotation[b],
                                                          geo.box_half[b]) - geo.capsule_radius[i])
            if d < best_static:
                best_static = d
                arg_static = n_cc + k
    for k in range(geo.cf.shape[0]):
        i = geo.cf[k][0]
        d = fail_closed(wp.min(p0[pose, i][2], p1[pose, i][2]) - geo.floor_height[geo.cf[k][1]]
                        - geo.capsule_radius[i])
        if d < best_static:
            best_static = d
            arg_static = n_cc + n_cb + k
    n_before_cm = n_cc + n_cb + geo.cf.shape[0]  # the numbering of the docstring: the rigid moving pairs come last
    for k in range(geo.cm.shape[0]):
        i = geo.cm[k][0]
        m = geo.cm[k][1]
        d = fail_closed(distance.segment_segment_distance(p0[pose, i], p1[pose, i], moving_p0[pose, m],
                                                          moving_p1[pose, m])
                        - geo.capsule_radius[i] - moving_radius[pose, m])
        if d < best_moving:
            best_moving = d
            arg_moving = n_before_cm + k
    out_distance[pose, SELF] = best_self
    out_distance[pose, STATIC] = best_static
    out_distance[pose, MOVING] = best_moving
    out_pair[pose, SELF] = arg_self
    out_pair[pose, STATIC] = arg_static
    out_pair[pose, MOVING] = arg_moving


def geometry_arrays(capsules: CapsuleTable, boxes: list[Box], floors: list[Floor], pairs: PairLists,
                    device) -> GeometryArrays:
    def pairs_array(a):
        a = np.asarray(a, dtype=np.int32).reshape(-1, 2)
        return wp.array(a, dtype=wp.vec2i, device=device)

    geo = GeometryArrays()
    geo.capsule_link = wp.array(capsules.link.astype(np.int32), dtype=wp.int32, device=device)
    geo.capsule_p0 = wp.array(capsules.p0.astype(np.float32), dtype=wp.vec3, device=device)
    geo.capsule_p1 = wp.array(capsules.p1.astype(np.float32), dtype=wp.vec3, device=device)
    geo.capsule_radius = wp.array(capsules.radius.astype(np.float32), dtype=wp.float32, device=device)
    geo.box_center = wp.array(np.array([b.center for b in boxes], np.float32).reshape(-1, 3), dtype=wp.vec3,
                              device=device)
    geo.box_rotation = wp.array(np.array([box_rotation(b) for b in boxes], np.float32).reshape(-1, 3, 3),
                                dtype=wp.mat33, device=device)
    geo.box_half = wp.array(np.array([b.half_extents for b in boxes], np.float32).reshape(-1, 3), dtype=wp.vec3,
                            device=device)
    geo.floor_height = wp.array(np.array([f.height for f in floors], np.float32), dtype=wp.float32, device=device)
    geo.cc = pairs_array(pairs.capsule_capsule)
    geo.cc_category = wp.array(pairs.capsule_capsule_category.astype(np.int32), dtype=wp.int32, device=device)
    geo.cb = pairs_array(pairs.capsule_box)
    geo.cf = pairs_array(pairs.capsule_floor)
    geo.cm = pairs_array(pairs.capsule_moving)
    return geo


# ----------------------------------------------------------------------------------------------------------------
# Building the capsule table and choosing the pairs
# ----------------------------------------------------------------------------------------------------------------

NEAR = 0.05  # a pair that never comes closer than this over the sampled poses is taken as unable to collide
# A pair whose distance varies less than this over the sampled poses does not depend on the joints.
CONSTANT_DISTANCE = 1e-3
PAIR_SAMPLES = 20000
PAIR_SEED = 1234


def capsule_table(tree: KinematicTree, articulations, moving_owners: set[int]) -> CapsuleTable:
    """The capsules of every articulation `(label, spec, placement)`; owners in `moving_owners` are obstacles."""
    link, p0, p1, radius, owner, names = [], [], [], [], [], []
    for k, (label, spec, _) in enumerate(articulations):
        for c in spec.capsules:
            name = f"{label}/{c.link}"
            link.append(tree.index(name))
            p0.append(c.p0)
            p1.append(c.p1)
            radius.append(c.radius)
            owner.append(k)
            names.append(name)
    owner = np.asarray(owner)
    return CapsuleTable(np.asarray(link), np.asarray(p0, float).reshape(-1, 3), np.asarray(p1, float).reshape(-1, 3),
                        np.asarray(radius, float), owner, np.isin(owner, list(moving_owners)), names)


@wp.kernel
def pair_distance_matrix_kernel(geo: GeometryArrays, p0: wp.array2d(dtype=wp.vec3), p1: wp.array2d(dtype=wp.vec3),
                                out_cc: wp.array2d(dtype=wp.float32), out_cb: wp.array2d(dtype=wp.float32),
                                out_cf: wp.array2d(dtype=wp.float32)):
    """Every candidate pair's signed distance for every pose (used once per scene to choose the pairs)."""
    pose = wp.tid()
    for k in range(geo.cc.shape[0]):
        i = geo.cc[k][0]
        j = geo.cc[k][1]
        out_cc[pose, k] = distance.segment_segment_distance(p0[pose, i], p1[pose, i], p0[pose, j], p1[pose, j]) \
            - geo.capsule_radius[i] - geo.capsule_radius[j]
    for k in range(geo.cb.shape[0]):
        i = geo.cb[k][0]
        b = geo.cb[k][1]
        out_cb[pose, k] = distance.segment_box_distance(p0[pose, i], p1[pose, i], geo.box_center[b],
                                                        geo.box_rotation[b], geo.box_half[b]) - geo.capsule_radius[i]
    for k in range(geo.cf.shape[0]):
        i = geo.cf[k][0]
        out_cf[pose, k] = wp.min(p0[pose, i][2], p1[pose, i][2]) - geo.floor_height[geo.cf[k][1]] \
            - geo.capsule_radius[i]




def joints_apart(tree: KinematicTree, a: int, b: int) -> float:
    """Movable joints on the tree path between links a and b (inf if they belong to different articulations)."""
    def ancestors(x):
        chain = [x]
        while tree.parent[chain[-1]] >= 0:
            chain.append(int(tree.parent[chain[-1]]))
        return chain

    pa, pb = ancestors(a), ancestors(b)
    common = set(pa) & set(pb)
    if not common:
        return float("inf")
    # links strictly below the lowest common ancestor carry the joints on the path
    path = [x for x in pa if x not in common] + [x for x in pb if x not in common]
    return float(sum(tree.joint_type[x] != JointType.FIXED for x in path))


def candidate_pairs(tree: KinematicTree, capsules: CapsuleTable, boxes, floors, static_links, num_moving: int):
    """All pairs that could matter before sampling: capsules on links at least MIN_JOINTS_APART movable joints
    apart (or of different robots); robot capsules vs every static obstacle (or only `static_links`) and vs
    every moving obstacle."""
    robot = np.nonzero(~capsules.moving)[0]
    human = np.nonzero(capsules.moving)[0]
    cc, cat = [], []
    for x, i in enumerate(robot):
        for j in robot[x + 1:]:
            a, b = capsules.link[i], capsules.link[j]
            # links a joint or two apart along a chain are built to touch (the capsules of a wrist overlap at
            # some joint angles even though the real links cannot collide): not checked, as adjacent links
            if a != b and joints_apart(tree, a, b) >= MIN_JOINTS_APART:
                cc.append((i, j))
                cat.append(SELF)
    for i in robot:
        for j in human:
            cc.append((i, j))
            cat.append(MOVING)
    static_robot = [i for i in robot if static_links is None
                    or capsules.names[i].split("/", 1)[1] in static_links]
    cb = [(i, b) for i in static_robot for b in range(len(boxes))]
    cf = [(i, f) for i in static_robot for f in range(len(floors))]
    cm = [(i, m) for i in robot for m in range(num_moving)]
    arr = lambda x: np.asarray(x, dtype=np.int64).reshape(-1, 2)  # noqa: E731
    return PairLists(arr(cc), np.asarray(cat, dtype=np.int64), arr(cb), arr(cf), arr(cm))


def select_pairs(tree: KinematicTree, capsules: CapsuleTable, boxes, floors, candidates: PairLists,
                 home_q: np.ndarray, sample_q: np.ndarray) -> tuple[PairLists, dict]:
    """Keep the candidate self and static pairs that can collide: not touching in the home pose, and within
    NEAR in at least one sampled pose. Returns the kept pairs and a report of what was dropped and why."""
    geo = geometry_arrays(capsules, boxes, floors, candidates, "cpu")
    ta = tree_arrays(tree, "cpu")
    q = np.vstack([home_q[None], sample_q]).astype(np.float32)
    n = q.shape[0]
    links = wp.empty((n, tree.parent.shape[0]), dtype=wp.transform, device="cpu")
    p0 = wp.empty((n, len(capsules.link)), dtype=wp.vec3, device="cpu")
    p1 = wp.empty_like(p0)
    no_skip = wp.empty(0, dtype=wp.int32, device="cpu")
    wp.launch(place_capsules_kernel, dim=n, inputs=[ta, geo, wp.array(q, device="cpu"), 1, no_skip],
              outputs=[links, p0, p1], device="cpu")
    outs = [wp.empty((n, max(len(x), 1)), dtype=wp.float32, device="cpu")
            for x in (candidates.capsule_capsule, candidates.capsule_box, candidates.capsule_floor)]
    wp.launch(pair_distance_matrix_kernel, dim=n, inputs=[geo, p0, p1], outputs=outs, device="cpu")
    report = {}

    def keep(d: np.ndarray, count: int, label: str, always: np.ndarray) -> np.ndarray:
        d = d[:, :count]
        touching_home = d[0] < 0.0
        samples = d[1:]
        low = samples.min(axis=0) if count else np.zeros(0)
        spread = samples.max(axis=0) - low if count else np.zeros(0)
        never_near = low > NEAR
        # a distance that no joint changes (a link turning about its own axis over the table), or that stays
        # within NEAR of a positive minimum (links two joints apart along a chain): these cannot collide
        fixed = (spread < CONSTANT_DISTANCE) | ((low > 0.0) & (spread < NEAR))
        ok = always | (~touching_home & ~never_near & ~fixed)
        rest = ~always
        report[label] = {"candidates": count, "touching_in_home_pose": int(np.sum(touching_home & rest)),
                         "fixed": int(np.sum(fixed & ~touching_home & rest)),
                         "never_near": int(np.sum(never_near & ~fixed & ~touching_home & rest)),
                         "kept": int(ok.sum())}
        return ok

    cc_moving = candidates.capsule_capsule_category == MOVING
    ok_cc = keep(outs[0].numpy(), len(candidates.capsule_capsule), "link-link", cc_moving)
    ok_cb = keep(outs[1].numpy(), len(candidates.capsule_box), "link-box", np.zeros(len(candidates.capsule_box), bool))
    ok_cf = keep(outs[2].numpy(), len(candidates.capsule_floor), "link-floor",
                 np.zeros(len(candidates.capsule_floor), bool))
    kept = PairLists(candidates.capsule_capsule[ok_cc], candidates.capsule_capsule_category[ok_cc],
                     candidates.capsule_box[ok_cb], candidates.capsule_floor[ok_cf], candidates.capsule_moving)
    return kept, report
