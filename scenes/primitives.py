"""Batches of collision primitives as NumPy arrays, and their pair distances through the Warp kernel.

`Primitives` builds N spheres, capsules, boxes or half-spaces (kind codes `scenes.distance.ShapeKind`) in the
flat layout that `scenes.distance.pair_distances_kernel` reads; `pair_distances` evaluates pairs a[i], b[i]
with one launch of that kernel (float32) and returns NumPy arrays. For tests and examples, not a hot path:
scenes call the `@wp.func`s of `scenes.distance` from their own fused kernels. The float64 reference
`scenes/distance_reference.py` consumes the same `Primitives`.
"""

import dataclasses

import numpy as np
import warp as wp

from scenes.distance import ShapeKind, pair_distances_kernel

__all__ = ["Primitives", "ShapeKind", "check_pairs", "pair_distances"]


@dataclasses.dataclass(frozen=True)
class Primitives:
    """N primitives as flat NumPy arrays, the layout `pair_distances_kernel` reads (one row per primitive).

    kind      SPHERE       CAPSULE    BOX                        HALFSPACE      (`ShapeKind`)
    p0        centre       end 0      centre                     a point on the plane
    p1        centre       end 1      (unused)                   unit normal, into free space
    quat      (unused)     (unused)   rotation box -> world,     (unused)
                                      (x, y, z, w)
    half_ext. (unused)     (unused)   half extents > 0           (unused)
    radius    radius       radius     0 (> 0: a rounded box)     0
    """

    kind: np.ndarray  # (N,) int32
    p0: np.ndarray  # (N, 3)
    p1: np.ndarray  # (N, 3)
    quat: np.ndarray  # (N, 4)
    half_extents: np.ndarray  # (N, 3)
    radius: np.ndarray  # (N,)

    def __post_init__(self):
        n = len(self.kind)
        for field, width in (("p0", 3), ("p1", 3), ("quat", 4), ("half_extents", 3), ("radius", None)):
            shape = np.shape(getattr(self, field))
            if shape != ((n,) if width is None else (n, width)):
                raise ValueError(f"Primitives.{field}: shape {shape} does not match {n} primitives")
        codes = [int(k) for k in ShapeKind]
        if not np.isin(self.kind, codes).all():
            raise ValueError(f"Primitives.kind: unknown codes {set(np.unique(self.kind).tolist()) - set(codes)}")
        if np.any(self.radius < 0.0):
            raise ValueError("Primitives.radius: must be >= 0")
        if np.any(self.half_extents[self.kind == ShapeKind.BOX] <= 0.0):
            raise ValueError("Primitives.half_extents: must be > 0 for boxes")

    def __len__(self):
        return len(self.kind)

    @staticmethod
    def _make(kind, n, p0=None, p1=None, quat=None, half_extents=None, radius=None):
        zeros3 = np.zeros((n, 3))
        identity = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
        as3 = (lambda x: zeros3 if x is None else np.broadcast_to(np.asarray(x, np.float64), (n, 3)).copy())
        return Primitives(
            kind=np.full(n, kind, np.int32), p0=as3(p0), p1=as3(p1),
            quat=identity if quat is None else np.broadcast_to(np.asarray(quat, np.float64), (n, 4)).copy(),
            half_extents=as3(half_extents),
            radius=np.zeros(n) if radius is None else np.broadcast_to(np.asarray(radius, np.float64), (n,)).copy(),
        )

    @staticmethod
    def spheres(centres, radii) -> "Primitives":
        centres = np.atleast_2d(centres)
        return Primitives._make(ShapeKind.SPHERE, len(centres), p0=centres, p1=centres, radius=radii)

    @staticmethod
    def capsules(p0, p1, radii) -> "Primitives":
        p0 = np.atleast_2d(p0)
        return Primitives._make(ShapeKind.CAPSULE, len(p0), p0=p0, p1=p1, radius=radii)

    @staticmethod
    def boxes(centres, quats, half_extents) -> "Primitives":
        centres = np.atleast_2d(centres)
        return Primitives._make(ShapeKind.BOX, len(centres), p0=centres, quat=quats, half_extents=half_extents)

    @staticmethod
    def halfspaces(normals, offsets) -> "Primitives":
        """Free space n.x >= offset; normals are normalised here."""
        normals = np.atleast_2d(np.asarray(normals, np.float64))
        normals = normals / np.linalg.norm(normals, axis=1, keepdims=True)
        points = normals * np.broadcast_to(np.asarray(offsets, np.float64), (len(normals),))[:, None]
        return Primitives._make(ShapeKind.HALFSPACE, len(normals), p0=points, p1=normals)

    @staticmethod
    def concatenate(parts) -> "Primitives":
        return Primitives(*(np.concatenate([getattr(p, f.name) for p in parts])
                            for f in dataclasses.fields(Primitives)))


def check_pairs(a: Primitives, b: Primitives):
    """Raise ValueError unless a[i], b[i] is a supported pair for every i."""
    if len(a) != len(b):
        raise ValueError(f"pairs: {len(a)} first and {len(b)} second primitives")
    bad = (a.kind >= ShapeKind.BOX) & (b.kind >= ShapeKind.BOX)
    if bad.any():
        i = int(np.argmax(bad))
        first, second = ShapeKind(int(a.kind[i])).name.lower(), ShapeKind(int(b.kind[i])).name.lower()
        raise ValueError(f"pairs: {first}-{second} (pair {i}) is not supported; one side must be a sphere or a "
                         "capsule")


def pair_distances(a: Primitives, b: Primitives, device=None):
    """Signed distances (N,) and core closest points (N, 3), (N, 3) of the pairs a[i], b[i], in float32.

    One launch of `pair_distances_kernel`; inputs go to the device and back (a convenience, not a hot path).
    """
    check_pairs(a, b)
    n = len(a)

    def both(field, dtype):
        return wp.array(np.stack([getattr(a, field), getattr(b, field)], axis=1).astype(np.float32)
                        if dtype is not wp.int32 else np.stack([a.kind, b.kind], axis=1).astype(np.int32),
                        dtype=dtype, device=device)

    distance = wp.empty(n, dtype=float, device=device)
    point_a = wp.empty(n, dtype=wp.vec3, device=device)
    point_b = wp.empty(n, dtype=wp.vec3, device=device)
    wp.launch(
        pair_distances_kernel, dim=n, device=device,
        inputs=[both("kind", wp.int32), both("p0", wp.vec3), both("p1", wp.vec3), both("quat", wp.quat),
                both("half_extents", wp.vec3), both("radius", float)],
        outputs=[distance, point_a, point_b],
    )
    return distance.numpy(), point_a.numpy(), point_b.numpy()
