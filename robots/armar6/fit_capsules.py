"""Fit ARMAR-6's collision capsules to the `armar` package's collision meshes; write `capsules.toml`.

Run `python -m robots.armar6.fit_capsules` (a few minutes) after a change of the package or of this fit;
`robots.load("armar6")` only reads the result.

Per link: the vertices of its collision meshes, in the link frame, and their convex hull (a capsule is convex,
so enclosing the hull's vertices encloses the whole mesh). One capsule: search the axis direction and position
(Nelder-Mead, started from each principal axis) for the smallest volume; for each axis the radius is searched
too, and the end caps follow exactly: the shortest segment whose capsule contains every vertex. Two capsules:
the hull cut by a plane across a principal axis, each piece (with the points where hull edges cross the plane)
fitted alone; kept when the pair needs less than TWO_CAPSULE_SHARE of one capsule's volume. Finally the
endpoints are rounded to 0.1 mm and the radius set to the next 0.1 mm step above the largest vertex distance
from the rounded segment, so every vertex stays inside.

Mirror symmetry: the right arm (r1) is the left arm (r0) reflected through the torso's plane x = 0, with its
joints at mirrored positions (`mirror_map`, derived from the URDF's joints). Each left link is fitted to its own
hull together with its right counterpart's, mirrored into its frame; the right link gets the mirror image of
that fit. So the capsules of the two arms are exact mirror images, and each encloses both meshes (the package
gives both arms the same link meshes, which are only nearly symmetric, and mirror-image hands).

Clearance: pairs of links that the distance checks leave out (scenes/collision.py) must not overlap anywhere in
their joints' range unless they touch in the home pose; a fit that would is drawn in (`fit_link`, see the note
above CLEARANCE), and the script stops if any such pair comes closer than CLEARANCE.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from collections import defaultdict
from pathlib import Path

import numpy as np
import trimesh
from scipy.optimize import minimize
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

from robots import catalog, urdf
from robots.model import MIN_JOINTS_APART, Capsule

OUTPUT = Path(__file__).resolve().parent / "capsules.toml"
# Two capsules replace one only if their volumes add up to less than this share of the single capsule's.
TWO_CAPSULE_SHARE = 0.75
# Where the hull is cut for two capsules: these fractions along each principal axis.
CUT_FRACTIONS = (0.25, 0.33, 0.42, 0.5, 0.58, 0.67, 0.75)
GRID = 1e-4  # metres: rounding of endpoints and radii in the data file


def link_vertices(urdf_path: Path) -> dict[str, np.ndarray]:
    """Every vertex of each link's collision meshes, in the link frame."""
    points = defaultdict(list)
    for mesh in urdf.read_collision_meshes(urdf_path):
        vertices = np.asarray(trimesh.load(mesh.filename, force="mesh").vertices, dtype=np.float64)
        vertices = vertices * np.asarray(mesh.scale)
        points[mesh.link].append(vertices @ mesh.origin[:3, :3].T + mesh.origin[:3, 3])
    return {link: np.concatenate(parts) for link, parts in points.items()}


def hull_points(points: np.ndarray) -> np.ndarray:
    return points[ConvexHull(points).vertices]


def link_points(urdf_path: Path) -> dict[str, np.ndarray]:
    """Convex-hull vertices of each link's collision meshes, in the link frame."""
    return {link: hull_points(pts) for link, pts in link_vertices(urdf_path).items()}


# ----------------------------------------------------------------------------------------------------------------
# The mirror map between the arms
# ----------------------------------------------------------------------------------------------------------------

LEFT, RIGHT = "_r0", "_r1"  # arm r0 carries the left hand, r1 the right one (robot.toml)


def image_name(name: str) -> str:
    """The right-arm counterpart of a left-arm link or joint name."""
    return name[: -len(LEFT)] + RIGHT if name.endswith(LEFT) else name


@dataclasses.dataclass(frozen=True)
class Mirror:
    """The reflection that takes the left arm (r0) onto the right one (r1).

    `plane` is the reflection (4x4) in the frame of the arms' common parent link (the torso: the plane x = 0
    between the two clavicle joints). `links[l]` (4x4) takes a point in left link l's frame to the mirrored point
    in the frame of its right counterpart, and `joints[j] = (sign, offset)`: reflected through `plane`, the left
    arm at joint positions q is the right arm at q_right = sign * q + offset."""

    parent: str
    plane: np.ndarray
    links: dict[str, np.ndarray]
    joints: dict[str, tuple[float, float]]


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = Rotation.from_rotvec(axis * angle).as_matrix()
    return m


def _joint_images(parent_map: np.ndarray, joint: urdf.UrdfJoint, image: urdf.UrdfJoint):
    """The ways the mirror can pass `joint` (left) onto `image` (right), given the map of the parent links:
    [(map of the child links, (sign, offset) or None for a fixed joint)].

    The child frames are F0 = P0 O0 J(q) and F1 = P1 O1 J(q'). With B = O1^-1 A_parent O0, the reflected F0 is
    P1 O1 B J(q), so the child map A = J(q')^-1 B J(q) must not depend on q: B's linear part L must take the
    axis a0 to sigma * a1 (sigma = +-1) and B's translation must lie along a1. L being a reflection, L R(a0, q) =
    R(a1, -sigma q) L: a revolute joint mirrors as q' = -sigma q + offset, with A = R(a1, -offset) B; a prismatic
    one as q' = sigma q, A = B. A revolute joint's range must map onto its image's (which fixes the offset); a
    continuous one may take any offset, of which the quarter turns are tried (the links' frames are quarter turns
    of each other, so only these can meet the next joint's conditions)."""
    b = np.linalg.inv(image.origin) @ parent_map @ joint.origin
    if joint.type == "fixed":
        return [(b, None)]
    a0, a1 = (np.asarray(j.axis, float) / np.linalg.norm(j.axis) for j in (joint, image))
    sigma = float(np.sign(b[:3, :3] @ a0 @ a1))
    t = b[:3, 3]
    if not np.allclose(b[:3, :3] @ a0, sigma * a1, atol=1e-6) or np.linalg.norm(t - (t @ a1) * a1) > 1e-6:
        return []
    if joint.type == "prismatic":
        return [(b, (sigma, 0.0))] if sigma > 0 else []
    sign = -sigma
    if joint.type == "continuous":
        offsets = [0.0, 0.5 * math.pi, math.pi, -0.5 * math.pi]
    else:  # q in [lo, hi] must give q' in [lo', hi']
        offset = image.lower - joint.lower if sign > 0 else image.lower + joint.upper
        if not math.isclose(sign * (joint.upper if sign > 0 else joint.lower) + offset, image.upper,
                            abs_tol=1e-9):
            return []
        offsets = [offset]
    return [(_rotation(a1, -offset) @ b, (sign, offset)) for offset in offsets]


def _outside(points: np.ndarray, hull: np.ndarray) -> float:
    """How far the farthest of the points lies outside the convex hull of `hull` (m; <= 0: all inside)."""
    equations = ConvexHull(hull).equations
    return float(np.max(points @ equations[:, :3].T + equations[:, 3]))


def mirror_map(urdf_path: Path, points: dict[str, np.ndarray]) -> Mirror:
    """The mirror between the arms, from the URDF's joints: the plane halfway between the two clavicle joints,
    carried down the chain by `_joint_images`. Two maps pass every joint of ARMAR-6's arms (they differ by a half
    turn of the forearm with the wrist joints reversed); the meshes decide: the one under which each left link's
    mirrored hull best matches its right counterpart's (`points`: hull vertices per link)."""
    joints = urdf.read_joints(urdf_path)
    by_child = {j.child: j for j in joints}
    root, = (j for j in joints if j.child.endswith(LEFT) and not j.parent.endswith(LEFT))
    image_root = by_child[image_name(root.child)]
    if image_root.parent != root.parent:
        raise ValueError(f"{root.child} and {image_root.child} hang from different links")
    p0, p1 = root.origin[:3, 3], image_root.origin[:3, 3]
    normal = (p1 - p0) / np.linalg.norm(p1 - p0)
    plane = np.eye(4)
    plane[:3, :3] -= 2.0 * np.outer(normal, normal)
    plane[:3, 3] = normal * (normal @ (p0 + p1))
    candidates = [({root.child: np.linalg.inv(image_root.origin) @ plane @ root.origin}, {})]
    for joint in joints:  # file order: parents first
        if joint is root or not joint.child.endswith(LEFT):
            continue
        image = by_child[image_name(joint.child)]
        candidates = [({**links, joint.child: child}, {**moves, joint.name: move} if move else moves)
                      for links, moves in candidates for child, move in _joint_images(links[joint.parent], joint,
                                                                                      image)]
    if not candidates:
        raise ValueError("the arms' joints are not mirror images of each other")
    for links, _ in candidates:  # the URDF writes quarter turns to 8 digits: snap the maps to exact ones
        for m in links.values():
            m[:3, :3] = np.where(np.abs(m[:3, :3]) < 1e-6, 0.0, np.round(m[:3, :3], 6))
            m[:3, 3] = np.round(m[:3, 3], 6) + 0.0

    def mismatch(links):
        total = 0.0
        for link, m in links.items():
            if link in points:
                mirrored = points[link] @ m[:3, :3].T + m[:3, 3]
                other = points[image_name(link)]
                total += max(_outside(mirrored, other), _outside(other, mirrored))
        return total

    links, moves = min(candidates, key=lambda c: mismatch(c[0]))
    return Mirror(parent=root.parent, plane=plane, links=links, joints=moves)


def mirrored_capsule(capsule: Capsule, m: np.ndarray, link: str) -> Capsule:
    """The capsule's mirror image on `link`, through the link map m (a signed permutation: stays on the grid)."""
    p0, p1 = (np.asarray(p) @ m[:3, :3].T + m[:3, 3] for p in (capsule.p0, capsule.p1))
    return Capsule(link=link, p0=tuple(round(float(x), 4) + 0.0 for x in p0),
                   p1=tuple(round(float(x), 4) + 0.0 for x in p1), radius=capsule.radius)


# ----------------------------------------------------------------------------------------------------------------
# Fitting
# ----------------------------------------------------------------------------------------------------------------

def _perpendicular_basis(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    helper = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(d, helper)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(d, e1)


def _volume(r: float, length: float) -> float:
    return math.pi * r * r * (length + 4.0 / 3.0 * r)


def _segments(t: np.ndarray, rho: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each radius (>= max rho): the shortest axis segment [lo, hi] whose capsule contains all points."""
    s = np.sqrt(np.maximum(radii[:, None] ** 2 - rho[None, :] ** 2, 0.0))
    lo, hi = np.min(t + s, axis=1), np.max(t - s, axis=1)
    sphere = hi < lo  # a sphere suffices: any centre in [hi, lo] works
    mid = 0.5 * (lo + hi)
    return np.where(sphere, mid, lo), np.where(sphere, mid, hi)


def _volumes(radii: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    return np.pi * radii**2 * (lengths + 4.0 / 3.0 * radii)


class _AxisFit:
    """Best capsule around a given axis line (direction d through point a), over the radius."""

    def __init__(self, points: np.ndarray, d: np.ndarray, a: np.ndarray):
        rel = points - a
        self.t = rel @ d
        self.rho = np.linalg.norm(rel - self.t[:, None] * d, axis=1)
        self.d, self.a = d, a
        r_min = float(self.rho.max())
        step = 0.5 * float(self.t.max() - self.t.min()) / 32 + 1e-9
        # The volume need not be convex in r: a coarse grid first, then a fine one around its best point.
        radii = r_min + step * np.arange(33)
        for _ in range(2):
            lo, hi = _segments(self.t, self.rho, radii)
            volumes = _volumes(radii, hi - lo)
            k = int(np.argmin(volumes))
            self.r, self.volume = float(radii[k]), float(volumes[k])
            radii = np.maximum(self.r + step * np.linspace(-1.0, 1.0, 21), r_min)
            step /= 10.0

    def endpoints(self) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = _segments(self.t, self.rho, np.array([self.r]))
        return self.a + lo[0] * self.d, self.a + hi[0] * self.d


def fit_one(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Smallest-volume capsule (p0, p1, radius) containing all points."""
    centre = points.mean(axis=0)
    _, _, axes = np.linalg.svd(points - centre)
    best = None
    for start in axes:
        e1, e2 = _perpendicular_basis(start)

        def axis_fit(x, start=start, e1=e1, e2=e2):
            d = start + x[0] * e1 + x[1] * e2
            d /= np.linalg.norm(d)
            f1, f2 = _perpendicular_basis(d)
            return _AxisFit(points, d, centre + x[2] * f1 + x[3] * f2)

        result = minimize(lambda x: axis_fit(x).volume, np.zeros(4), method="Nelder-Mead",
                          options={"xatol": 1e-5, "fatol": 1e-10, "maxiter": 600,
                                   "initial_simplex": np.vstack([np.zeros(4), 0.2 * np.eye(2, 4),
                                                                 0.01 * np.eye(4)[2:]])})
        fit = axis_fit(result.x)
        if best is None or fit.volume < best.volume:
            best = fit
    p0, p1 = best.endpoints()
    return p0, p1, best.r


def _cut(points: np.ndarray, edges: np.ndarray, normal: np.ndarray, offset: float):
    """The two sides of the hull cut by the plane normal.x = offset, each with the cut's crossing points."""
    side = points @ normal - offset
    a, b = points[edges[:, 0]], points[edges[:, 1]]
    sa, sb = side[edges[:, 0]], side[edges[:, 1]]
    crossing = sa * sb < 0
    w = sa[crossing] / (sa[crossing] - sb[crossing])
    cut = a[crossing] + w[:, None] * (b[crossing] - a[crossing])
    return np.vstack([points[side <= 0], cut]), np.vstack([points[side >= 0], cut])


def _two_capsule_candidates(points: np.ndarray):
    """Pairs of capsules, each enclosing one side of a plane cut of the hull: (fits, pieces) per cut."""
    hull = ConvexHull(points)
    edges = np.unique(np.sort(np.vstack([hull.simplices[:, [0, 1]], hull.simplices[:, [1, 2]],
                                         hull.simplices[:, [0, 2]]]), axis=1), axis=0)
    centre = points.mean(axis=0)
    _, _, axes = np.linalg.svd(points - centre)
    for normal in axes:
        proj = points @ normal
        for fraction in CUT_FRACTIONS:
            offset = proj.min() + fraction * (proj.max() - proj.min())
            pieces = _cut(points, edges, normal, offset)
            if min(len(p) for p in pieces) >= 4:
                yield [fit_one(p) for p in pieces], pieces


def _fits_volume(fits) -> float:
    return sum(_volume(r, np.linalg.norm(p1 - p0)) for p0, p1, r in fits)


def fit_two(points: np.ndarray):
    """Best pair of capsules, each enclosing one side of a plane cut of the hull, or None."""
    return min(_two_capsule_candidates(points), key=lambda c: _fits_volume(c[0]), default=None)


def rounded_capsule(link: str, points: np.ndarray, p0, p1) -> Capsule:
    """Endpoints on the 0.1 mm grid, radius the next grid step above the farthest point: always enclosing."""
    p0, p1 = np.round(np.asarray(p0) / GRID) * GRID, np.round(np.asarray(p1) / GRID) * GRID
    capsule = Capsule(link=link, p0=tuple(p0), p1=tuple(p1), radius=1.0)
    radius = (math.floor(capsule.segment_distance(points).max() / GRID) + 1) * GRID
    return Capsule(link=link, p0=tuple(round(x, 4) for x in p0), p1=tuple(round(x, 4) for x in p1),
                   radius=round(radius, 4))


def fit_link(link: str, points: np.ndarray, neighbours=()) -> tuple[list[Capsule], float, str]:
    """One or two capsules for the link, the best pair's volume as a share of the single capsule's, and a note
    on the clearance kept. `neighbours`: capsules of links already fitted that the checks leave out against this
    one (`Neighbour`); those that the plain fit keeps apart in the home pose must stay CLEARANCE apart over the
    joints' range. If the plain fit (the smallest volume) does not, every candidate (one capsule, each cut's pair)
    has its capsules' radii grown as little as needed (`_keep_clear`), and the smallest-volume result is taken."""
    one_fit = fit_one(points)
    one = [rounded_capsule(link, points, one_fit[0], one_fit[1])]
    two = fit_two(points)
    pair = None if two is None else [rounded_capsule(link, piece, q0, q1) for (q0, q1, _), piece in zip(*two)]
    share = math.inf if pair is None else sum(c.volume for c in pair) / one[0].volume
    plain = pair if share < TWO_CAPSULE_SHARE else one
    active = [n for n in neighbours if all(n.home_distance(c) >= 0.0 for c in plain)]
    if all(n.worst(c) >= CLEARANCE for n in active for c in plain):
        return plain, share, ""

    def kept_clear(fits, pieces):
        grown = [_keep_clear(link, piece, fit, active) for fit, piece in zip(fits, pieces)]
        return None if any(g is None for g in grown) else grown

    one_clear = kept_clear([one_fit], [points])
    pairs = [g for g in (kept_clear(fits, pieces) for fits, pieces in _two_capsule_candidates(points)) if g]
    pair_clear = min(pairs, key=lambda g: sum(c.volume for c, _ in g), default=None)
    if one_clear is None and pair_clear is None:
        names = sorted({n.capsule.link for n in active})
        raise RuntimeError(f"{link}: no fit that encloses its mesh keeps clear of {names} over the joints' range; "
                           "such a pair must be checked (scenes/collision.py), not left out")

    def volume(grown):
        return math.inf if grown is None else sum(c.volume for c, _ in grown)

    share = volume(pair_clear) / volume(one_clear)
    chosen = pair_clear if share < TWO_CAPSULE_SHARE else one_clear
    failing = sorted({n.capsule.link for n in active if any(n.worst(c) < CLEARANCE for c in plain)})
    plain_worst = min(n.worst(c) for n in active for c in plain)
    grown = " and ".join(f"{growth * 1000:.1f} mm" for _, growth in chosen)
    note = (f"; kept {CLEARANCE * 1000:.0f} mm clear of {', '.join(failing)} over the joints' range (radii grown by "
            f"{grown}, drawing the ends in; the plain fit " + (f"overlapped by up to {-plain_worst * 100:.2f} cm)"
                                                              if plain_worst < 0 else
                                                              f"came within {plain_worst * 100:.2f} cm)"))
    return [c for c, _ in chosen], share, note


# ----------------------------------------------------------------------------------------------------------------
# Keeping the pairs that the distance checks leave out apart
# ----------------------------------------------------------------------------------------------------------------
# scenes/collision.py checks no pair of links fewer than MIN_JOINTS_APART movable joints apart: such neighbours
# are taken as unable to collide, and where their capsules overlap in a reachable pose, that overlap is a
# collision no check sees. The ones that touch in the home pose are built into each other (the shoulder's, the
# forearm with the wrist link t8): their meshes overlap too. The others must keep apart over their joints' range.
# One did not: the forearm arm_t67 and the hand (two wrist joints apart), whose plain capsules overlapped by up
# to 0.69 cm at the ends of the wrist's range (in 15 % of accepted poses), although their meshes stay about 5 cm
# apart over the whole range: each capsule's end cap bulges beyond its link's flat end face. So enclosure and
# clearance do not conflict, and the pair stays left out (not checked): the hand's fit keeps CLEARANCE from the
# forearm (`fit_link`), every vertex still inside. Were there a conflict, fit_link stops: such a pair must then
# be checked, in scenes/collision.py.
CLEARANCE = 1e-3  # metres kept between the capsules of such a pair, at the worst point of the joints' range
RANGE_STEPS = 65  # grid points per joint over its range, before the worst point is refined
GROWTH_STEP = 1e-3  # a radius grown for clearance is searched in these steps first, then in GRID steps
MAX_GROWTH = 0.03


def segment_distances(p0, p1, q0, q1) -> np.ndarray:
    """Distances between segments p0-p1 and q0-q1 (each (N, 3)), as scenes/distance_reference.py's
    segment_segment_distance but in closed form (fast enough to search the joints' range): the closest points of
    the two lines, clamped to the segments, or an endpoint's distance to the other segment, whichever is smaller.
    Exact: the true closest pair is either interior to both (the lines' closest points) or has an endpoint."""
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a, e = np.einsum("ij,ij->i", d1, d1), np.einsum("ij,ij->i", d2, d2)
    b, c, f = np.einsum("ij,ij->i", d1, d2), np.einsum("ij,ij->i", d1, r), np.einsum("ij,ij->i", d2, r)
    denom = a * e - b * b
    s = np.where(denom > 1e-12 * np.maximum(a * e, 1e-30), np.clip((b * f - c * e) / np.where(denom > 0, denom, 1),
                                                                   0.0, 1.0), 0.0)
    t = np.clip((b * s + f) / np.maximum(e, 1e-30), 0.0, 1.0)
    s = np.clip((b * t - c) / np.maximum(a, 1e-30), 0.0, 1.0)
    best = np.linalg.norm(p0 + s[:, None] * d1 - q0 - t[:, None] * d2, axis=1)

    def point_segment(x, s0, s1):
        d = s1 - s0
        dd = np.einsum("ij,ij->i", d, d)
        u = np.clip(np.einsum("ij,ij->i", x - s0, d) / np.maximum(dd, 1e-30), 0.0, 1.0)
        return np.linalg.norm(x - s0 - u[:, None] * d, axis=1)

    ends = [point_segment(p0, q0, q1), point_segment(p1, q0, q1), point_segment(q0, p0, p1),
            point_segment(q1, p0, p1)]
    return np.minimum(best, np.min(ends, axis=0))


class Kinematics:
    """The URDF's tree, as the scenes see it: which link pairs the checks leave out, and where one link lies
    in another's frame at given positions of the joints between them."""

    def __init__(self, urdf_path: Path):
        self.joints = {j.child: j for j in urdf.read_joints(urdf_path)}

    def _up(self, link: str) -> list[str]:
        chain = [link]
        while chain[-1] in self.joints:
            chain.append(self.joints[chain[-1]].parent)
        return chain

    def path(self, a: str, b: str) -> tuple[list[urdf.UrdfJoint], list[urdf.UrdfJoint]]:
        """The joints from the lowest common ancestor down to a, and down to b (each top first)."""
        up_a, up_b = self._up(a), self._up(b)
        top = next(x for x in up_a if x in up_b)
        return ([self.joints[x] for x in reversed(up_a[:up_a.index(top)])],
                [self.joints[x] for x in reversed(up_b[:up_b.index(top)])])

    def movable(self, a: str, b: str) -> list[urdf.UrdfJoint]:
        down_a, down_b = self.path(a, b)
        return [j for j in down_a + down_b if j.type in urdf.MOVABLE_TYPES]

    def left_out(self, a: str, b: str) -> bool:
        """A pair of links that scenes/collision.py does not check, other than a parent and its child."""
        adjacent = self.joints.get(a) and self.joints[a].parent == b or self.joints.get(b) and \
            self.joints[b].parent == a
        return a != b and not adjacent and len(self.movable(a, b)) < MIN_JOINTS_APART

    @staticmethod
    def _chain(joints: list[urdf.UrdfJoint], q: dict[str, np.ndarray], n: int) -> np.ndarray:
        out = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
        for j in joints:
            motion = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
            axis = np.asarray(j.axis, float) / np.linalg.norm(j.axis)
            if j.type in ("revolute", "continuous"):
                motion[:, :3, :3] = Rotation.from_rotvec(q[j.name][:, None] * axis).as_matrix()
            elif j.type == "prismatic":
                motion[:, :3, 3] = q[j.name][:, None] * axis
            out = out @ j.origin @ motion
        return out

    def relative(self, a: str, b: str, q: dict[str, np.ndarray], n: int) -> np.ndarray:
        """(n, 4, 4): link b's frame in link a's frame at the joint positions q (name -> (n,) array)."""
        down_a, down_b = self.path(a, b)
        return np.linalg.inv(self._chain(down_a, q, n)) @ self._chain(down_b, q, n)


def joint_range(joint: urdf.UrdfJoint) -> tuple[float, float]:
    """The range sampled for a joint (a continuous one: one turn), as scenes/scene.py samples it."""
    return (-math.pi, math.pi) if joint.type == "continuous" else (joint.lower, joint.upper)


class Neighbour:
    """A capsule on another link, seen from `link`'s frame over the range of the joints between the two."""

    def __init__(self, kinematics: Kinematics, link: str, capsule: Capsule):
        self.capsule = capsule
        self.joints = kinematics.movable(link, capsule.link)
        self.low, self.high = (np.array([joint_range(j)[k] for j in self.joints]) for k in (0, 1))
        self._relative = lambda q: kinematics.relative(link, capsule.link,
                                                       {j.name: q[:, k] for k, j in enumerate(self.joints)}, len(q))
        axes = np.meshgrid(*[np.linspace(lo, hi, RANGE_STEPS) for lo, hi in zip(self.low, self.high)],
                           indexing="ij")
        self.grid = np.stack([x.ravel() for x in axes], axis=1) if self.joints else np.zeros((1, 0))
        self._grid_ends = self._ends(self.grid)
        self.home = np.clip(0.0, self.low, self.high)[None]  # the home pose, as scenes/scene.py takes it
    
    def _ends(self, q: np.ndarray):
        tf = self._relative(q)
        return [tf[:, :3, :3] @ np.asarray(p) + tf[:, :3, 3] for p in (self.capsule.p0, self.capsule.p1)]

    def distances(self, c, q=None) -> np.ndarray:
        """Signed distances between capsule c ((p0, p1, radius) or a Capsule on `link`) and this one."""
        p0, p1, r = (c.p0, c.p1, c.radius) if isinstance(c, Capsule) else c
        q0, q1 = self._grid_ends if q is None else self._ends(q)
        n = len(q0)
        return segment_distances(np.tile(p0, (n, 1)), np.tile(p1, (n, 1)), q0, q1) - r - self.capsule.radius

    def home_distance(self, c) -> float:
        return float(self.distances(c, self.home)[0])

    def worst(self, c) -> float:
        """The smallest distance over the joints' range: the grid's, refined from its worst point."""
        d = self.distances(c)
        k = int(np.argmin(d))
        if not self.joints:
            return float(d[k])
        result = minimize(lambda x: self.distances(c, np.clip(x, self.low, self.high)[None])[0], self.grid[k],
                          method="Nelder-Mead", bounds=list(zip(self.low, self.high)),
                          options={"xatol": 1e-6, "fatol": 1e-9})
        return min(float(d[k]), float(result.fun))


def _keep_clear(link: str, points: np.ndarray, fit, neighbours) -> tuple[Capsule, float] | None:
    """The fitted capsule (p0, p1, r) around `points`, rounded, with the smallest radius growth (None beyond
    MAX_GROWTH) at which it stays CLEARANCE from every neighbour over the joints' range, and that growth. The
    axis stays, and the end caps follow the radius exactly (`_segments`): a larger radius draws the ends in,
    and every point stays inside."""
    p0, p1, r = (np.asarray(x, float) for x in fit)
    d = (p1 - p0) / max(np.linalg.norm(p1 - p0), 1e-12)
    rel = points - p0
    t = rel @ d
    rho = np.linalg.norm(rel - t[:, None] * d, axis=1)

    def capsule(growth):
        lo, hi = _segments(t, rho, np.array([float(r) + growth]))
        return rounded_capsule(link, points, p0 + lo[0] * d, p0 + hi[0] * d)

    def clear(growth):
        c = capsule(growth)
        return all(n.worst(c) >= CLEARANCE for n in neighbours)

    if clear(0.0):
        return capsule(0.0), 0.0
    coarse = next((g for g in np.arange(1, round(MAX_GROWTH / GROWTH_STEP) + 1) * GROWTH_STEP if clear(g)), None)
    if coarse is None:
        return None
    growth = next(g for g in coarse - GROWTH_STEP + np.arange(1, round(GROWTH_STEP / GRID) + 1) * GRID
                  if clear(g))
    return capsule(growth), float(growth)


def write_toml(capsules: list[Capsule], path: Path, source: str, notes: dict[str, str]) -> None:
    lines = [
        "# ARMAR-6 collision capsules, fitted to the collision meshes of " + source + ".",
        "# Generated by `python -m robots.armar6.fit_capsules`; do not edit by hand, rerun it.",
        "# Endpoints p0, p1 in the link frame (m); every collision-mesh vertex of the link lies inside one of",
        f"# its capsules: two where the best pair needs less than {TWO_CAPSULE_SHARE} of one capsule's volume.",
        "# Mirror-symmetric: each right-arm (r1) link's capsules are the mirror images of its left (r0)",
        "# counterpart's, which enclose both links' meshes. Pairs of links that the distance checks leave out",
        (f"# stay at least {CLEARANCE * 1000:.0f} mm apart over their joints' range, unless they touch in the "
         "home pose."),
    ]
    last_link = None
    for c in capsules:
        if c.link != last_link:
            lines += ["", f"# {c.link}: {notes[c.link]}"]
            last_link = c.link
        fmt = ", ".join
        lines += ["[[capsule]]", f'link = "{c.link}"', f"p0 = [{fmt(f'{x:.4f}' for x in c.p0)}]",
                  f"p1 = [{fmt(f'{x:.4f}' for x in c.p1)}]", f"radius = {c.radius:.4f}"]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def fit_robot(path: Path) -> tuple[list[Capsule], dict[str, str], dict[str, np.ndarray]]:
    """All capsules in URDF link order, a note per link, and the hull vertices per link."""
    hulls = link_points(path)
    mirror = mirror_map(path, hulls)
    kinematics = Kinematics(path)
    fitted, notes = {}, {}
    for link in urdf.read_links(path):  # file order: the data file reads like the URDF; left arm before right
        if link not in hulls:
            continue
        neighbours = [Neighbour(kinematics, link, c) for fit in fitted.values() for c in fit
                      if kinematics.left_out(link, c.link)]
        if link in mirror.links:  # left arm: both arms' points, the right ones mirrored onto the left link
            m = np.linalg.inv(mirror.links[link])
            right = hulls[image_name(link)] @ m[:3, :3].T + m[:3, 3]
            fit, share, clearance = fit_link(link, hull_points(np.vstack([hulls[link], right])), neighbours)
            how = f"fitted with {image_name(link)} mirrored onto it, "
        elif link.endswith(RIGHT):  # right arm: the mirror image of the left arm's fit
            left = link[: -len(RIGHT)] + LEFT
            fit = [mirrored_capsule(c, mirror.links[left], link) for c in fitted[left]]
            share, clearance, how = None, "", f"the mirror image of {left}'s, "
        else:
            fit, share, clearance = fit_link(link, hulls[link], neighbours)
            how = ""
        fitted[link] = fit
        ratio = sum(c.volume for c in fit) / ConvexHull(hulls[link]).volume
        notes[link] = f"{len(fit)} capsule(s), {how}volume / hull volume {ratio:.2f}" + (
            "" if share is None else f" (best pair: {share:.2f} of one capsule's volume)") + clearance
        print(f"{link:16s} {notes[link]}", flush=True)
    capsules = [c for fit in fitted.values() for c in fit]
    for link, points in hulls.items():  # the guarantee: every vertex inside
        inside = np.min([c.signed_distance(points) for c in capsules if c.link == link], axis=0)
        assert inside.max() <= 0.0, (link, inside.max())
    return capsules, notes, hulls


def left_out_pairs(kinematics: Kinematics, capsules: list[Capsule]) -> list[tuple[Capsule, Capsule, float, float]]:
    """Every capsule pair of links that the checks leave out (adjacent links excepted): (a, b, distance in the
    home pose, smallest distance over the joints' range)."""
    out = []
    for k, a in enumerate(capsules):
        for b in capsules[k + 1:]:
            if kinematics.left_out(a.link, b.link):
                n = Neighbour(kinematics, a.link, b)
                out.append((a, b, n.home_distance(a), n.worst(a)))
    return out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", type=Path, default=OUTPUT)
    args = parser.parse_args(argv)
    path = catalog.description_path("armar6")
    capsules, notes, hulls = fit_robot(path)
    print("pairs left out by the checks (adjacent links excepted): home pose, worst over the joints' range (cm)")
    overlapping = []
    for a, b, home, worst in left_out_pairs(Kinematics(path), capsules):
        print(f"  {a.link:14s} {b.link:14s} {home * 100:7.2f} {worst * 100:7.2f}")
        if home >= 0.0 and worst < CLEARANCE - 1e-9:
            overlapping.append(f"{a.link} - {b.link}")
    if overlapping:  # fit_link keeps clear the pairs with links fitted before; the mirrored ones must be too
        raise RuntimeError(f"capsules of pairs the checks leave out come within {CLEARANCE} m: "
                           + ", ".join(overlapping))
    write_toml(capsules, args.output, "armar 1.1.0 (armar6.urdf)", notes)
    print(f"wrote {len(capsules)} capsules on {len(notes)} links to {args.output}")
    for tip_link in ("hand_fixed_r0", "hand_fixed_r1"):
        tip = hand_tip(tip_link, hulls, capsules, path)
        print(f"{tip_link} tip for robot.toml (far end of the hand along its capsule axis): {tip}")


def hand_tip(link: str, hulls: dict[str, np.ndarray], capsules: list[Capsule], urdf_path: Path) -> list[float]:
    """On the axis of the hand's capsule that reaches farthest from the wrist, level with the farthest vertex."""
    joint = next(j for j in urdf.read_joints(urdf_path) if j.child == link)
    wrist = -joint.origin[:3, :3].T @ joint.origin[:3, 3]  # the parent link's origin, in the hand's frame

    def reach(c):
        return max(np.linalg.norm(np.asarray(c.p0) - wrist), np.linalg.norm(np.asarray(c.p1) - wrist))

    capsule = max((c for c in capsules if c.link == link), key=reach)
    p0, p1 = np.asarray(capsule.p0), np.asarray(capsule.p1)
    if np.linalg.norm(p0 - wrist) > np.linalg.norm(p1 - wrist):
        p0, p1 = p1, p0
    d = (p1 - p0) / np.linalg.norm(p1 - p0)
    return [round(float(x), 4) for x in p0 + float(((hulls[link] - p0) @ d).max()) * d]


if __name__ == "__main__":
    main()
