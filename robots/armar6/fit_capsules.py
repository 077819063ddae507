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
"""

from __future__ import annotations

import argparse
import math
from collections import defaultdict
from pathlib import Path

import numpy as np
import trimesh
from scipy.optimize import minimize
from scipy.spatial import ConvexHull

from robots import catalog, urdf
from robots.model import Capsule

OUTPUT = Path(__file__).resolve().parent / "capsules.toml"
# Two capsules replace one only if their volumes add up to less than this share of the single capsule's.
TWO_CAPSULE_SHARE = 0.75
# Where the hull is cut for two capsules: these fractions along each principal axis.
CUT_FRACTIONS = (0.25, 0.33, 0.42, 0.5, 0.58, 0.67, 0.75)
GRID = 1e-4  # metres: rounding of endpoints and radii in the data file


def link_points(urdf_path: Path) -> dict[str, np.ndarray]:
    """Convex-hull vertices of each link's collision meshes, in the link frame."""
    points = defaultdict(list)
    for mesh in urdf.read_collision_meshes(urdf_path):
        vertices = np.asarray(trimesh.load(mesh.filename, force="mesh").vertices, dtype=np.float64)
        vertices = vertices * np.asarray(mesh.scale)
        points[mesh.link].append(vertices @ mesh.origin[:3, :3].T + mesh.origin[:3, 3])
    hulls = {}
    for link, parts in points.items():
        pts = np.concatenate(parts)
        hulls[link] = pts[ConvexHull(pts).vertices]
    return hulls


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


def fit_two(points: np.ndarray):
    """Best pair of capsules, each enclosing one side of a plane cut of the hull, or None."""
    hull = ConvexHull(points)
    edges = np.unique(np.sort(np.vstack([hull.simplices[:, [0, 1]], hull.simplices[:, [1, 2]],
                                         hull.simplices[:, [0, 2]]]), axis=1), axis=0)
    centre = points.mean(axis=0)
    _, _, axes = np.linalg.svd(points - centre)
    best, best_volume = None, math.inf
    for normal in axes:
        proj = points @ normal
        for fraction in CUT_FRACTIONS:
            offset = proj.min() + fraction * (proj.max() - proj.min())
            pieces = _cut(points, edges, normal, offset)
            if min(len(p) for p in pieces) < 4:
                continue
            fits = [fit_one(p) for p in pieces]
            volume = sum(_volume(r, np.linalg.norm(p1 - p0)) for p0, p1, r in fits)
            if volume < best_volume:
                best, best_volume = (fits, pieces), volume
    return best


def rounded_capsule(link: str, points: np.ndarray, p0, p1) -> Capsule:
    """Endpoints on the 0.1 mm grid, radius the next grid step above the farthest point: always enclosing."""
    p0, p1 = np.round(np.asarray(p0) / GRID) * GRID, np.round(np.asarray(p1) / GRID) * GRID
    capsule = Capsule(link=link, p0=tuple(p0), p1=tuple(p1), radius=1.0)
    radius = (math.floor(capsule.segment_distance(points).max() / GRID) + 1) * GRID
    return Capsule(link=link, p0=tuple(round(x, 4) for x in p0), p1=tuple(round(x, 4) for x in p1),
                   radius=round(radius, 4))


def fit_link(link: str, points: np.ndarray) -> tuple[list[Capsule], float]:
    """One or two capsules for the link, and the best pair's volume as a share of the single capsule's."""
    p0, p1, _ = fit_one(points)
    one = [rounded_capsule(link, points, p0, p1)]
    two = fit_two(points)
    if two is None:
        return one, math.inf
    fits, pieces = two
    pair = [rounded_capsule(link, piece, q0, q1) for (q0, q1, _), piece in zip(fits, pieces)]
    share = sum(c.volume for c in pair) / one[0].volume
    return (pair if share < TWO_CAPSULE_SHARE else one), share


def write_toml(capsules: list[Capsule], path: Path, source: str, notes: dict[str, str]) -> None:
    lines = [
        "# ARMAR-6 collision capsules, fitted to the collision meshes of " + source + ".",
        "# Generated by `python -m robots.armar6.fit_capsules`; do not edit by hand, rerun it.",
        "# Endpoints p0, p1 in the link frame (m); every collision-mesh vertex of the link lies inside one of",
        f"# its capsules: two where the best pair needs less than {TWO_CAPSULE_SHARE} of one capsule's volume.",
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


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", type=Path, default=OUTPUT)
    args = parser.parse_args(argv)
    path = catalog.description_path("armar6")
    hulls = link_points(path)
    capsules, notes, fitted = [], {}, {}
    for link in urdf.read_links(path):  # file order: the data file reads like the URDF
        if link not in hulls:
            continue
        points = hulls[link]
        key = points.round(9).tobytes()  # both arms share their meshes: fit each shape once
        if key not in fitted:
            fitted[key] = fit_link(link, points)
        fit, share = fitted[key]
        link_capsules = [Capsule(link=link, p0=c.p0, p1=c.p1, radius=c.radius) for c in fit]
        ratio = sum(c.volume for c in link_capsules) / ConvexHull(points).volume
        notes[link] = (f"{len(link_capsules)} capsule(s), volume / hull volume {ratio:.2f} "
                       f"(best pair: {share:.2f} of one capsule's volume)")
        print(f"{link:16s} {notes[link]}", flush=True)
        capsules += link_capsules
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
