"""The QP safety layer (Pham et al. 2018; thesis section 2.2.2.2, eqs. 2.20, 2.21), batched over worlds.

Per world and decision: the smallest change of the desired next acceleration (the kinematic mapping of the
action) subject to
- the kinematic bounds lo <= a1 <= hi (so the kinematic limits still hold), and
- a velocity damper on every checked pair closer than `influence_distance`: the distance may shrink at most at
  xi (d - d_s) / (d_i - d_s), linearised through the link Jacobians at the pair's closest points:
      n^T (J_a - J_b) qd_next >= -xi (d - d_s) / (d_i - d_s),  qd_next = qd + (qdd + a1) dt / 2.

    min ||a1 - a1_desired||^2  s.t.  G a1 <= h,  lo <= a1 <= hi

Closest points come from a Warp kernel over all pairs of all worlds; the Jacobians and the QPs (qpsolvers with
daqp, or osqp) are solved on the host, one small dense QP per world. A problem the solver declares infeasible
is counted (`infeasible` in info, `infeasible_total`) and that world brakes instead: never hidden.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import warp as wp

from scenes import distance
from scenes.collision import GeometryArrays
from scenes.kinematics import JointType, link_transforms_reference
from shields.base import ShieldConfig, ShieldResult, accept_every_start
from shields.kinematic import KinematicShield

# No gradients are needed: skipping the adjoint code halves what Warp compiles (minutes for CUDA).
wp.set_module_options({"enable_backward": False})


@wp.kernel
def _closest_points_kernel(geo: GeometryArrays, p0: wp.array2d(dtype=wp.vec3), p1: wp.array2d(dtype=wp.vec3),
                           out_d: wp.array2d(dtype=wp.float32), out_a: wp.array2d(dtype=wp.vec3),
                           out_b: wp.array2d(dtype=wp.vec3)):
    """Per world and checked pair (capsule-capsule, then capsule-box, capsule-floor): the signed distance and
    the closest points on the cores (capsule axes, box surface, floor plane)."""
    w, k = wp.tid()
    n_cc = geo.cc.shape[0]
    n_cb = geo.cb.shape[0]
    if k < n_cc:
        i = geo.cc[k][0]
        j = geo.cc[k][1]
        d, a, b = distance.segment_segment_closest_points(p0[w, i], p1[w, i], p0[w, j], p1[w, j])
        out_d[w, k] = d - geo.capsule_radius[i] - geo.capsule_radius[j]
    elif k < n_cc + n_cb:
        m = k - n_cc
        i = geo.cb[m][0]
        bx = geo.cb[m][1]
        d, a, b = distance.segment_box_closest_points(p0[w, i], p1[w, i], geo.box_center[bx], geo.box_rotation[bx],
                                                      geo.box_half[bx])
        out_d[w, k] = d - geo.capsule_radius[i]
    else:
        m = k - n_cc - n_cb
        i = geo.cf[m][0]
        d, a, b = distance.segment_halfspace_closest_points(p0[w, i], p1[w, i], wp.vec3(0.0, 0.0, 1.0),
                                                            geo.floor_height[geo.cf[m][1]])
        out_d[w, k] = d - geo.capsule_radius[i]
    out_a[w, k] = a
    out_b[w, k] = b


@dataclasses.dataclass(frozen=True)
class QPConfig(ShieldConfig):
    """The QP safety layer's options (velocity-damper constraints, Pham et al. 2018)."""

    safety_distance: float = 0.01  # m, d_s: the constraint keeps every pair at least this far apart
    influence_distance: float = 0.2  # m, d_i: pairs closer than this are constrained
    damping: float = 1.0  # xi: the velocity damper's gain
    solver: str = "daqp"  # a qpsolvers backend

    def validate(self) -> None:
        for name in ("safety_distance", "influence_distance", "damping"):
            value = getattr(self, name)
            if isinstance(value, bool) or not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ValueError(f"{name}: invalid value {value!r}")
        if not 0 <= self.safety_distance < self.influence_distance:
            raise ValueError("need 0 <= safety_distance < influence_distance")
        if not self.damping > 0:
            raise ValueError(f"damping: must be positive, got {self.damping!r}")


class QPSafetyLayer:
    """Minimal action change under velocity-damper distance constraints (static and self pairs).

    Options come as a `QPConfig` and/or as its fields by keyword (keywords override the config)."""

    name = "qp"
    penalty = None

    def __init__(self, scene, dt: float = 0.1, config: QPConfig | None = None, **options):
        import qpsolvers

        try:
            config = dataclasses.replace(config or QPConfig(), **options)
        except TypeError as err:
            raise ValueError(f"QP safety layer: {err}") from None
        config.validate()
        if config.solver not in qpsolvers.available_solvers:
            raise ValueError(f"QP solver {config.solver!r} is not installed; available: "
                             f"{qpsolvers.available_solvers}")
        self.config = config
        self.scene, self.dt, self.solver = scene, float(dt), config.solver
        self.d_s, self.d_i, self.xi = float(config.safety_distance), float(config.influence_distance), \
            float(config.damping)
        self.kinematic = KinematicShield(scene.limits, dt, device=scene.device, dtype=np.float32)
        pairs = scene.pairs
        self._links = [(i, j) for i, j in pairs.capsule_capsule[pairs.capsule_capsule_category == 0]]
        self._obstacle_links = [int(i) for i in pairs.capsule_box[:, 0]] + [int(i) for i in pairs.capsule_floor[:, 0]]
        self._geo = scene.device_geometry(include_moving=False)
        self.infeasible_total = 0

    def reset(self, q, qd=None, qdd=None, worlds=None):
        pass

    def accepts_start(self, q, worlds=None) -> np.ndarray:
        return accept_every_start(q, worlds)

    def _point_jacobians(self, tf: np.ndarray, links: np.ndarray, points: np.ndarray) -> np.ndarray:
        """(W, P, 3, J): d point / d q for points fixed to `links` (P,), world positions points (W, P, 3)."""
        tree, scene = self.scene.tree, self.scene
        W, P = points.shape[:2]
        jac = np.zeros((W, P, 3, scene.num_joints))
        for p, link in enumerate(links):
            node = int(link)
            while node >= 0:
                col = tree.q_column[node]
                if 0 <= col < scene.num_joints:
                    axis = tf[:, node, :3, :3] @ tree.axis[node]
                    if tree.joint_type[node] == JointType.REVOLUTE:
                        jac[:, p, :, col] = np.cross(axis, points[:, p] - tf[:, node, :3, 3])
                    elif tree.joint_type[node] == JointType.PRISMATIC:
                        jac[:, p, :, col] = axis
                node = int(tree.parent[node])
        return jac

    def filter(self, state, action) -> ShieldResult:
        import qpsolvers

        q, qd, qdd = state
        scene = self.scene
        desired, lo, hi = self.kinematic.next_acceleration_and_bounds(action, q, qd, qdd)
        lo, hi = lo.numpy().astype(np.float64), hi.numpy().astype(np.float64)
        brake = self.kinematic.braking_acceleration(q, qd, qdd).numpy()
        W, J = q.shape
        qn, qdn, qddn, des = (x.numpy().astype(np.float64) for x in (q, qd, qdd, desired))
        # closest points of every checked pair at the current setpoints
        p0, p1 = scene.capsule_positions(q, include_moving=False)
        n_pairs = len(self._links) + len(self._obstacle_links)
        dist = wp.empty((W, max(n_pairs, 1)), dtype=wp.float32, device=scene.device)
        pa, pb = (wp.empty((W, max(n_pairs, 1)), dtype=wp.vec3, device=scene.device) for _ in range(2))
        if n_pairs:
            wp.launch(_closest_points_kernel, dim=(W, n_pairs), inputs=[self._geo, p0.reshape((W, -1)),
                                                                        p1.reshape((W, -1))],
                      outputs=[dist, pa, pb], device=scene.device)
        d, a_pts, b_pts = dist.numpy()[:, :n_pairs], pa.numpy()[:, :n_pairs], pb.numpy()[:, :n_pairs]
        full_q = np.zeros((W, scene.tree.num_q))
        full_q[:, :J] = qn
        tf = link_transforms_reference(scene.tree, full_q)
        link = scene.capsules.link
        a_links = np.array([link[i] for i, _ in self._links] + [link[i] for i in self._obstacle_links], int)
        b_links = np.array([link[j] for _, j in self._links], int)
        ja = self._point_jacobians(tf, a_links, a_pts)
        jb = self._point_jacobians(tf, b_links, b_pts[:, : len(self._links)])
        jrel = ja.copy()
        jrel[:, : len(self._links)] -= jb
        normal = a_pts - b_pts
        normal /= np.maximum(np.linalg.norm(normal, axis=-1, keepdims=True), 1e-9)
        out = np.empty((W, J), np.float32)
        infeasible = np.zeros(W, np.int32)
        for w in range(W):
            close = np.nonzero(d[w] < self.d_i)[0]
            g_rows = np.einsum("pk,pkj->pj", normal[w, close], jrel[w, close])  # d(distance)/dq
            bound = self.xi * (d[w, close] - self.d_s) / (self.d_i - self.d_s)
            G = -0.5 * self.dt * g_rows
            h = bound + g_rows @ (qdn[w] + 0.5 * self.dt * qddn[w])
            lo_w, hi_w = lo[w], np.maximum(hi[w], lo[w])
            x = None
            if close.size == 0:
                x = np.clip(des[w], lo_w, hi_w)
            else:
                try:
                    x = qpsolvers.solve_qp(np.eye(J), -des[w], G, h, lb=lo_w, ub=hi_w, solver=self.solver)
                except Exception:  # noqa: BLE001 - a solver failure is reported as infeasible
                    x = None
            if x is None or not np.all(np.isfinite(x)):
                infeasible[w] = 1
                x = brake[w]
            out[w] = np.clip(x, lo_w, hi_w)
        self.infeasible_total += int(infeasible.sum())
        qdd_next = wp.array(out, dtype=wp.float32, device=scene.device)
        adjusted = (np.abs(out - des).max(axis=1) > 1e-5 * (scene.limits.acceleration_max.max())).astype(np.int32)
        return ShieldResult(action, wp.array(adjusted, dtype=wp.int32, device=scene.device), qdd_next,
                            {"infeasible": infeasible})
