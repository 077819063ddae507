"""The QP safety layer (Pham et al. 2018; thesis section 2.2.2.2, eqs. 2.20, 2.21), batched over worlds.

Per world and decision: the smallest change of the desired next acceleration a1_des (the kinematic mapping of the
action, chapter 3) subject to
- the kinematic bounds lo <= a1 <= hi (so the kinematic limits still hold), and
- a velocity damper on every checked self and static pair closer than `influence_distance` d_i: the distance may
  shrink at most at xi (d - d_s) / (d_i - d_s), linearised through the link Jacobians at the pair's closest points
  (eq. 2.21):
      n^T (J_a - J_b) qd_next >= -xi (d - d_s) / (d_i - d_s),  qd_next = qd + (qdd + a1) dt / 2,
- with `moving` (thesis section 5.5, Table 5.3: "the QP-based method of Pham et al."), the same damper between each
  robot's end effector and every moving obstacle, both approximated by spheres (a sphere around each capsule of the
  robot's last link, around each rigid obstacle capsule and around each capsule of the human, centred at the
  capsule's centre with radius half its length plus its radius, so it covers the capsule), with the obstacle's
  velocity v_o in the distance's rate:
      n^T (J_e qd_next - v_o) >= -xi (d - d_s) / (d_i - d_s).
  The obstacles' current state is the scene's (`scene.moving`: the rigid capsules now, their velocity by a central
  difference of +-5 ms of their own motion; the human's joint state q, qd, its capsules' velocity by a central
  difference of its forward kinematics along qd), as the braking shield reads it.

    min ||a1 - a1_des||^2  s.t.  G a1 <= h,  lo <= a1 <= hi                                    (eq. 2.20)

Everything runs for all worlds at once on the scene's device: one Warp launch places every link and capsule, one
computes every pair's closest points, distance and Jacobian row n^T (J_a - J_b) (a walk up the kinematic chain per
pair; no loop over worlds), and one launch solves the QPs of all worlds, a thread per world.

The solver (`solver="batched"`, the default) is a compact primal-dual interior-point method (Mehrotra's predictor-
corrector) in float64, written here rather than taken from a library: the batched torch QP libraries on PyPI
(qpth: interior point with an m x m KKT factor per world and no infeasibility report; cvxpylayers: a conic solver
per problem on the host) do not fit a projection with a few dozen constraints per world, and proxsuite batches
on CPU threads only. With the identity Hessian every Newton step is one J x J Cholesky factor per world
(I + G^T D G + box terms, positive definite by construction), reused for the corrector; the rows are the pairs
within the influence distance, gathered to the batch's largest count, normalised to unit length; where the box
projection of the target keeps every row, that is the answer. At most `MAX_ITERATIONS` steps (8-20 taken); a
world stops when its residuals and complementarity are below `CONVERGENCE_TOLERANCE` (relative) or when its duals
certify infeasibility (Farkas). `solve_projection(..., method="torch")` is the same method in batched torch
operations (the tests hold the two equal; on this CPU it took 1.7-4.8x the kernel). Then every world's answer is
clipped into [lo, hi] and checked against its own constraints: where some linearised damper is violated by more
than `FEASIBILITY_TOLERANCE` (in m/s of the distance's rate) the world is infeasible: it is counted (`infeasible`
in info, `infeasible_total`) and brakes instead, never hidden. Against daqp (tests/test_qp.py) the minimisers agree
to 1e-7 on random QPs and to 3e-4 rad/s^2 on the layer's own (degenerate: targets on the box's faces) problems,
and the infeasible worlds are the same. The per-world host solvers of qpsolvers stay available (`solver="daqp"` or
`"osqp"`, the same constraints): daqp is the oracle of the tests and the peer of `shieldbench perf qp`.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import torch
import warp as wp

from scenes import distance
from scenes.arrays import as_warp, share_torch_stream
from scenes.collision import GeometryArrays, place_capsules_kernel
from scenes.kinematics import JOINT_PRISMATIC, JOINT_REVOLUTE, TreeArrays
from shields.base import ShieldConfig, ShieldResult, accept_every_start
from shields.kinematic import KinematicShield

# No gradients are needed: skipping the adjoint code halves what Warp compiles (minutes for CUDA).
wp.set_module_options({"enable_backward": False})

SOLVERS = ("batched", "daqp", "osqp")  # the batched interior point on the device, or a qpsolvers backend per world
MAX_ITERATIONS = 40  # interior-point steps at most (converged problems take 8-20)
FEASIBILITY_TOLERANCE = 1e-5  # m/s: the largest violation of a linearised damper an answer may have
CONVERGENCE_TOLERANCE = 1e-9  # relative residuals and complementarity at which a world stops iterating
VELOCITY_STEP = 0.005  # s: the central difference of the moving obstacles' motion that gives their velocity


# ----------------------------------------------------------------------------------------------------------------
# Kernels: poses, obstacle spheres, constraint rows
# ----------------------------------------------------------------------------------------------------------------

@wp.kernel
def _pack_kernel(q: wp.array2d(dtype=wp.float32), human_q: wp.array2d(dtype=wp.float32),
                 human_qd: wp.array2d(dtype=wp.float32), step: float, out: wp.array2d(dtype=wp.float32)):
    """Pose rows w * S + s of the whole tree (S = 3 with a human: its joints at t = 0, -step, +step along qd)."""
    w, s = wp.tid()
    samples = out.shape[0] // q.shape[0]
    row = w * samples + s
    for j in range(q.shape[1]):
        out[row, j] = q[w, j]
    offset = 0.0
    if s == 1:
        offset = -step
    elif s == 2:
        offset = step
    for j in range(human_q.shape[1]):
        out[row, q.shape[1] + j] = human_q[w, j] + offset * human_qd[w, j]


@wp.func
def _sphere(a: wp.vec3, b: wp.vec3, r: float):
    """The sphere around a capsule: its centre and radius (half the length plus the capsule's radius)."""
    return 0.5 * (a + b), 0.5 * wp.length(b - a) + r


@wp.kernel
def _rigid_spheres_kernel(m0: wp.array3d(dtype=wp.vec3), m1: wp.array3d(dtype=wp.vec3),
                          mr: wp.array3d(dtype=wp.float32), step: float, centre: wp.array2d(dtype=wp.vec3),
                          radius: wp.array2d(dtype=wp.float32), velocity: wp.array2d(dtype=wp.vec3)):
    """Rigid moving capsules at t = 0, -step, +step (samples 0, 1, 2): spheres now and their velocity."""
    w, m = wp.tid()
    c, r = _sphere(m0[w, 0, m], m1[w, 0, m], mr[w, 0, m])
    c_before, r_before = _sphere(m0[w, 1, m], m1[w, 1, m], mr[w, 1, m])
    c_after, r_after = _sphere(m0[w, 2, m], m1[w, 2, m], mr[w, 2, m])
    centre[w, m] = c
    radius[w, m] = r
    velocity[w, m] = (c_after - c_before) / (2.0 * step)


@wp.kernel
def _human_spheres_kernel(p0: wp.array2d(dtype=wp.vec3), p1: wp.array2d(dtype=wp.vec3),
                          capsule_radius: wp.array(dtype=wp.float32), capsules: wp.array(dtype=wp.int32),
                          offset: int, step: float, centre: wp.array2d(dtype=wp.vec3),
                          radius: wp.array2d(dtype=wp.float32), velocity: wp.array2d(dtype=wp.vec3)):
    """The human's capsules (pose rows w * 3 + {0, 1, 2}: now, -step, +step along its qd) as spheres."""
    w, k = wp.tid()
    c = capsules[k]
    r = capsule_radius[c]
    now, rad = _sphere(p0[w * 3, c], p1[w * 3, c], r)
    before, r_b = _sphere(p0[w * 3 + 1, c], p1[w * 3 + 1, c], r)
    after, r_a = _sphere(p0[w * 3 + 2, c], p1[w * 3 + 2, c], r)
    centre[w, offset + k] = now
    radius[w, offset + k] = rad
    velocity[w, offset + k] = (after - before) / (2.0 * step)


@wp.func
def _add_point_rate(tree: TreeArrays, links: wp.array2d(dtype=wp.transform), pose: int, link: int, point: wp.vec3,
                    normal: wp.vec3, sign: float, num_joints: int, w: int, row: int,
                    grad: wp.array3d(dtype=wp.float32)):
    """grad[w, row, :] += sign * n^T d(point)/dq for a point fixed to `link`: a walk up its kinematic chain."""
    node = link
    while node >= 0:
        col = tree.q_column[node]
        kind = tree.joint_type[node]
        if col >= 0 and col < num_joints:
            tf = links[pose, node]
            axis = wp.transform_vector(tf, tree.axis[node])
            if kind == JOINT_REVOLUTE:
                grad[w, row, col] = grad[w, row, col] + sign * wp.dot(normal, wp.cross(
                    axis, point - wp.transform_get_translation(tf)))
            elif kind == JOINT_PRISMATIC:
                grad[w, row, col] = grad[w, row, col] + sign * wp.dot(normal, axis)
        node = tree.parent[node]


@wp.kernel
def _rows_kernel(tree: TreeArrays, geo: GeometryArrays, links: wp.array2d(dtype=wp.transform),
                 p0: wp.array2d(dtype=wp.vec3), p1: wp.array2d(dtype=wp.vec3), samples: int, num_joints: int,
                 ee_capsule: wp.array(dtype=wp.int32), obstacle_centre: wp.array2d(dtype=wp.vec3),
                 obstacle_radius: wp.array2d(dtype=wp.float32), obstacle_velocity: wp.array2d(dtype=wp.vec3),
                 out_d: wp.array2d(dtype=wp.float32), grad: wp.array3d(dtype=wp.float32),
                 out_rate: wp.array2d(dtype=wp.float32)):
    """Per world and constraint row: the signed distance d, the row n^T (J_a - J_b) (grad, zeroed beforehand) and
    the obstacle's own rate n^T v_o (0 for self and static pairs). Rows: self capsule pairs, capsule-box,
    capsule-floor, then end-effector sphere x moving-obstacle sphere."""
    w, k = wp.tid()
    pose = w * samples
    n_cc = geo.cc.shape[0]
    n_cb = geo.cb.shape[0]
    n_cf = geo.cf.shape[0]
    rate = float(0.0)
    d = float(0.0)
    if k < n_cc:
        i = geo.cc[k][0]
        j = geo.cc[k][1]
        dd, a, b = distance.segment_segment_closest_points(p0[pose, i], p1[pose, i], p0[pose, j], p1[pose, j])
        d = dd - geo.capsule_radius[i] - geo.capsule_radius[j]
        normal = wp.normalize(a - b)
        _add_point_rate(tree, links, pose, geo.capsule_link[i], a, normal, 1.0, num_joints, w, k, grad)
        _add_point_rate(tree, links, pose, geo.capsule_link[j], b, normal, -1.0, num_joints, w, k, grad)
    elif k < n_cc + n_cb + n_cf:
        i = int(0)
        dd = float(0.0)
        a = wp.vec3(0.0)
        b = wp.vec3(0.0)
        if k < n_cc + n_cb:
            m = k - n_cc
            i = geo.cb[m][0]
            bx = geo.cb[m][1]
            dd, a, b = distance.segment_box_closest_points(p0[pose, i], p1[pose, i], geo.box_center[bx],
                                                           geo.box_rotation[bx], geo.box_half[bx])
        else:
            m = k - n_cc - n_cb
            i = geo.cf[m][0]
            dd, a, b = distance.segment_halfspace_closest_points(p0[pose, i], p1[pose, i], wp.vec3(0.0, 0.0, 1.0),
                                                                 geo.floor_height[geo.cf[m][1]])
        d = dd - geo.capsule_radius[i]
        normal = wp.normalize(a - b)
        _add_point_rate(tree, links, pose, geo.capsule_link[i], a, normal, 1.0, num_joints, w, k, grad)
    else:
        m = k - n_cc - n_cb - n_cf
        n_obs = obstacle_centre.shape[1]
        e = ee_capsule[m // n_obs]
        o = m % n_obs
        centre, r = _sphere(p0[pose, e], p1[pose, e], geo.capsule_radius[e])
        delta = centre - obstacle_centre[w, o]
        d = wp.length(delta) - r - obstacle_radius[w, o]
        normal = wp.normalize(delta)
        _add_point_rate(tree, links, pose, geo.capsule_link[e], centre, normal, 1.0, num_joints, w, k, grad)
        rate = wp.dot(normal, obstacle_velocity[w, o])
    out_d[w, k] = d
    out_rate[w, k] = rate


@wp.kernel
def _count_close_kernel(d: wp.array2d(dtype=wp.float32), influence: float, count: wp.array(dtype=wp.int32)):
    """Rows within the influence distance per world (a distance that is not a number counts: fail closed)."""
    w = wp.tid()
    n = int(0)
    for r in range(d.shape[1]):
        if d[w, r] < influence or wp.isnan(d[w, r]):
            n += 1
    count[w] = n


@wp.kernel
def _assemble_kernel(d: wp.array2d(dtype=wp.float32), grad: wp.array3d(dtype=wp.float32),
                     rate: wp.array2d(dtype=wp.float32), qd: wp.array2d(dtype=wp.float32),
                     qdd: wp.array2d(dtype=wp.float32), damping: float, safety: float, influence: float, dt: float,
                     G: wp.array3d(dtype=wp.float64), h: wp.array2d(dtype=wp.float64),
                     mask: wp.array2d(dtype=wp.int32)):
    """Per world, its rows within the influence distance as G a1 <= h (eq. 2.21 with qd_next = qd + (qdd + a1) dt
    / 2): G = -dt/2 n^T J, h = xi (d - d_s) / (d_i - d_s) + n^T J (qd + dt/2 qdd) - n^T v_o; then unused rows."""
    w = wp.tid()
    K = G.shape[1]
    J = G.shape[2]
    n = int(0)
    half = wp.float64(0.5 * dt)
    for r in range(d.shape[1]):
        dist = d[w, r]
        if (dist < influence or wp.isnan(dist)) and n < K:
            rhs = wp.float64(damping) * (wp.float64(dist) - wp.float64(safety)) / wp.float64(influence - safety) \
                - wp.float64(rate[w, r])
            for j in range(J):
                g = wp.float64(grad[w, r, j])
                G[w, n, j] = -half * g
                rhs += g * (wp.float64(qd[w, j]) + half * wp.float64(qdd[w, j]))
            h[w, n] = rhs
            mask[w, n] = 1
            n += 1
    for k in range(n, K):
        for j in range(J):
            G[w, k, j] = wp.float64(0.0)
        h[w, k] = wp.float64(0.0)
        mask[w, k] = 0


# ----------------------------------------------------------------------------------------------------------------
# The batched solver
# ----------------------------------------------------------------------------------------------------------------

F0 = wp.constant(wp.float64(0.0))
F1 = wp.constant(wp.float64(1.0))
BIG = wp.constant(wp.float64(1.0e14))
INF = wp.constant(wp.float64(1.0e300))


@wp.func
def _a_times(Gn: wp.array3d(dtype=wp.float64), w: int, i: int, K: int, J: int, v: wp.array2d(dtype=wp.float64)):
    """Row i of A v, A = [G_n; I; -I]."""
    if i < K:
        acc = F0
        for j in range(J):
            acc += Gn[w, i, j] * v[w, j]
        return acc
    if i < K + J:
        return v[w, i - K]
    return -v[w, i - K - J]


@wp.func
def _at_times(Gn: wp.array3d(dtype=wp.float64), w: int, j: int, K: int, J: int, y: wp.array2d(dtype=wp.float64),
              used: int):
    """Entry j of A^T y (rows from `used` on are masked: y is zero there)."""
    acc = y[w, K + j] - y[w, K + J + j]
    for k in range(used):
        acc += Gn[w, k, j] * y[w, k]
    return acc


@wp.func
def _newton(Gn: wp.array3d(dtype=wp.float64), w: int, K: int, J: int, used: int, L: wp.array3d(dtype=wp.float64),
            D: wp.array2d(dtype=wp.float64), m: wp.array2d(dtype=wp.float64), s: wp.array2d(dtype=wp.float64),
            z: wp.array2d(dtype=wp.float64), rd: wp.array2d(dtype=wp.float64), rp: wp.array2d(dtype=wp.float64),
            rc: wp.array2d(dtype=wp.float64), tmp: wp.array2d(dtype=wp.float64), dx: wp.array2d(dtype=wp.float64),
            ds: wp.array2d(dtype=wp.float64), dz: wp.array2d(dtype=wp.float64)):
    """The Newton step for complementarity residual rc: (I + A^T D A) dx = -rd - A^T (D rp - rc / s), then dz and
    ds (masked rows stay at zero)."""
    M = K + 2 * J
    for i in range(M):
        tmp[w, i] = (D[w, i] * rp[w, i] - rc[w, i] / s[w, i]) * m[w, i]
    for j in range(J):
        dx[w, j] = -rd[w, j] - _at_times(Gn, w, j, K, J, tmp, used)
    for j in range(J):  # forward substitution L y = rhs
        acc = dx[w, j]
        for k in range(j):
            acc -= L[w, j, k] * dx[w, k]
        dx[w, j] = acc / L[w, j, j]
    for jj in range(J):  # backward substitution L^T dx = y
        j = J - 1 - jj
        acc = dx[w, j]
        for k in range(j + 1, J):
            acc -= L[w, k, j] * dx[w, k]
        dx[w, j] = acc / L[w, j, j]
    for i in range(M):
        if m[w, i] > F0:
            dz[w, i] = D[w, i] * (_a_times(Gn, w, i, K, J, dx) + rp[w, i]) - rc[w, i] / s[w, i]
            ds[w, i] = -(rc[w, i] + s[w, i] * dz[w, i]) / z[w, i]
        else:
            dz[w, i] = F0
            ds[w, i] = F0


@wp.func
def _step_length(w: int, M: int, m: wp.array2d(dtype=wp.float64), s: wp.array2d(dtype=wp.float64),
                 z: wp.array2d(dtype=wp.float64), ds: wp.array2d(dtype=wp.float64), dz: wp.array2d(dtype=wp.float64)):
    alpha = F1
    for i in range(M):
        if m[w, i] > F0:
            if ds[w, i] < F0:
                alpha = wp.min(alpha, -s[w, i] / ds[w, i])
            if dz[w, i] < F0:
                alpha = wp.min(alpha, -z[w, i] / dz[w, i])
    return alpha


@wp.kernel
def _ipm_kernel(c: wp.array2d(dtype=wp.float64), G: wp.array3d(dtype=wp.float64), h: wp.array2d(dtype=wp.float64),
                mask: wp.array2d(dtype=wp.int32), lo: wp.array2d(dtype=wp.float64), hi: wp.array2d(dtype=wp.float64),
                tolerance: wp.float64, conv: wp.float64, max_iterations: int,
                Gn: wp.array3d(dtype=wp.float64), b: wp.array2d(dtype=wp.float64), m: wp.array2d(dtype=wp.float64),
                s: wp.array2d(dtype=wp.float64), z: wp.array2d(dtype=wp.float64), ds: wp.array2d(dtype=wp.float64),
                dz: wp.array2d(dtype=wp.float64), rp: wp.array2d(dtype=wp.float64), rc: wp.array2d(dtype=wp.float64),
                D: wp.array2d(dtype=wp.float64), tmp: wp.array2d(dtype=wp.float64), rd: wp.array2d(dtype=wp.float64),
                dx: wp.array2d(dtype=wp.float64), L: wp.array3d(dtype=wp.float64),
                x: wp.array2d(dtype=wp.float64), flags: wp.array2d(dtype=wp.int32),
                violation: wp.array(dtype=wp.float64)):
    """One world per thread: the interior point of `solve_projection` (same steps, in compiled loops). flags[w]:
    feasible, converged, iterations."""
    w = wp.tid()
    K = G.shape[1]
    J = G.shape[2]
    M = K + 2 * J
    used = int(0)  # the rows in use: the masked ones come last (as the layer gathers them)
    for k in range(K):
        if mask[w, k] != 0:
            used = k + 1
    bad = int(0)
    hopeless = int(0)
    scale_c = F1
    for j in range(J):
        if not (wp.isfinite(c[w, j]) and wp.isfinite(lo[w, j]) and wp.isfinite(hi[w, j])):
            bad = 1
        scale_c = wp.max(scale_c, F1 + wp.abs(c[w, j]))
    rows = F0
    for k in range(K):
        norm = F0
        finite = wp.isfinite(h[w, k])
        for j in range(J):
            norm += G[w, k, j] * G[w, k, j]
            if not wp.isfinite(G[w, k, j]):
                finite = False
        norm = wp.sqrt(norm)
        live = F0
        if mask[w, k] != 0:
            if not finite:
                bad = 1
            elif norm < wp.float64(1.0e-12):
                if h[w, k] < -tolerance:
                    hopeless = 1
            else:
                live = F1
        m[w, k] = live
        b[w, k] = F0
        for j in range(J):
            Gn[w, k, j] = F0
        if live > F0:
            b[w, k] = h[w, k] / norm
            for j in range(J):
                Gn[w, k, j] = G[w, k, j] / norm
        rows += live
    scale_b = F1
    for j in range(J):
        low = lo[w, j]
        u = wp.max(hi[w, j], low)
        width = wp.max(wp.float64(1.0e-9) * (F1 + wp.max(wp.abs(low), wp.abs(u))), wp.float64(1.0e-12))
        b[w, K + j] = wp.max(u, low + width)
        b[w, K + J + j] = -low
        m[w, K + j] = F1
        m[w, K + J + j] = F1
        rows += wp.float64(2.0)
        x[w, j] = wp.min(wp.max(c[w, j], low), u)  # the box projection of the target
    for i in range(M):
        if m[w, i] > F0:
            scale_b = wp.max(scale_b, F1 + wp.abs(b[w, i]))
    free = int(1)
    for k in range(K):
        if m[w, k] > F0 and _a_times(Gn, w, k, K, J, x) > b[w, k]:
            free = 0
    converged = int(0)
    iterations = int(0)
    if bad == 0 and hopeless == 0 and free == 0:
        for j in range(J):  # start: the target clipped into the (widened) box
            x[w, j] = wp.min(wp.max(c[w, j], lo[w, j]), b[w, K + j])
        for i in range(M):
            if m[w, i] > F0:
                s[w, i] = wp.max(b[w, i] - _a_times(Gn, w, i, K, J, x), F0) + F1
                z[w, i] = F1
            else:
                s[w, i] = F1
                z[w, i] = F0
        for it in range(max_iterations):
            iterations = it + 1
            worst_d = F0
            for j in range(J):
                rd[w, j] = x[w, j] - c[w, j] + _at_times(Gn, w, j, K, J, z, used)
                worst_d = wp.max(worst_d, wp.abs(rd[w, j]))
            worst_p = F0
            gap = F0
            z_max = F0
            for i in range(M):
                rp[w, i] = F0
                if m[w, i] > F0:
                    rp[w, i] = _a_times(Gn, w, i, K, J, x) + s[w, i] - b[w, i]
                worst_p = wp.max(worst_p, wp.abs(rp[w, i]))
                gap += s[w, i] * z[w, i] * m[w, i]
                z_max = wp.max(z_max, z[w, i] * m[w, i])
            mu = gap / rows
            if worst_d <= conv * scale_c and worst_p <= conv * scale_b and \
                    mu <= wp.float64(1.0e-3) * conv * scale_c * scale_b:
                converged = 1
                break
            if z_max > wp.float64(1.0e6) * scale_c:  # a certificate of infeasibility (Farkas), see solve_projection
                for i in range(M):
                    tmp[w, i] = z[w, i] * m[w, i] / z_max
                dual = F0
                for j in range(J):
                    dual = wp.max(dual, wp.abs(_at_times(Gn, w, j, K, J, tmp, used)))
                by = F0
                for i in range(M):
                    by += b[w, i] * tmp[w, i]
                if dual <= wp.float64(1.0e-6) * scale_c and by < wp.float64(-1.0e-6) * scale_b:
                    hopeless = 1
                    break
            for i in range(M):
                D[w, i] = wp.min(z[w, i] / s[w, i], BIG) * m[w, i]
            # H = I + G_n^T D G_n + diag(D_upper + D_lower), factored in place (Cholesky, lower triangle)
            for j in range(J):
                for l in range(j + 1):
                    L[w, j, l] = F0
                L[w, j, j] = F1 + D[w, K + j] + D[w, K + J + j]
            for k in range(K):  # the live rows' outer products (masked rows skipped)
                dk = D[w, k]
                if dk > F0:
                    for j in range(J):
                        gj = dk * Gn[w, k, j]
                        for l in range(j + 1):
                            L[w, j, l] = L[w, j, l] + gj * Gn[w, k, l]
            ok = int(1)
            for j in range(J):
                for l in range(j + 1):
                    acc = L[w, j, l]
                    for k in range(l):
                        acc -= L[w, j, k] * L[w, l, k]
                    if j == l:
                        if not (acc > F0):
                            ok = 0
                            acc = F1
                        L[w, j, j] = wp.sqrt(acc)
                    else:
                        L[w, j, l] = acc / L[w, l, l]
            if ok == 0:
                break
            for i in range(M):  # the affine (predictor) direction
                rc[w, i] = s[w, i] * z[w, i] * m[w, i]
            _newton(Gn, w, K, J, used, L, D, m, s, z, rd, rp, rc, tmp, dx, ds, dz)
            alpha = _step_length(w, M, m, s, z, ds, dz)
            gap_aff = F0
            for i in range(M):
                gap_aff += (s[w, i] + alpha * ds[w, i]) * (z[w, i] + alpha * dz[w, i]) * m[w, i]
            ratio = wp.min(wp.max(gap_aff / rows / wp.max(mu, wp.float64(1.0e-300)), F0), F1)
            sigma_mu = ratio * ratio * ratio * mu
            for i in range(M):  # the corrector
                rc[w, i] = (s[w, i] * z[w, i] + ds[w, i] * dz[w, i] - sigma_mu) * m[w, i]
            _newton(Gn, w, K, J, used, L, D, m, s, z, rd, rp, rc, tmp, dx, ds, dz)
            alpha = wp.float64(0.99) * _step_length(w, M, m, s, z, ds, dz)
            for j in range(J):
                x[w, j] = x[w, j] + alpha * dx[w, j]
            for i in range(M):
                if m[w, i] > F0:
                    s[w, i] = s[w, i] + alpha * ds[w, i]
                    z[w, i] = z[w, i] + alpha * dz[w, i]
    else:
        converged = free * (1 - bad) * (1 - hopeless)
    # the answer clipped into [lo, hi], checked against every masked row of the original problem
    finite_x = int(1)
    for j in range(J):
        v = x[w, j]
        if not wp.isfinite(v):
            v = c[w, j]
            finite_x = 0
        x[w, j] = wp.min(wp.max(v, lo[w, j]), wp.max(hi[w, j], lo[w, j]))
    worst = -INF
    for k in range(K):
        if mask[w, k] != 0:
            acc = -h[w, k]
            for j in range(J):
                acc += G[w, k, j] * x[w, j]
            if not wp.isfinite(acc):
                acc = INF
            worst = wp.max(worst, acc)
    violation[w] = worst
    feasible = int(0)
    if worst <= tolerance and bad == 0 and hopeless == 0 and finite_x == 1:
        feasible = 1
    flags[w, 0] = feasible
    flags[w, 1] = converged
    flags[w, 2] = iterations


def _solve_projection_warp(target, G, h, lo, hi, mask, tolerance: float, max_iterations: int) -> Solution:
    """`solve_projection` as one Warp kernel, a thread per world (torch tensors in and out, shared memory)."""
    f64 = torch.float64
    W, K, J = G.shape
    dev = G.device
    wp.init()
    device = wp.device_from_torch(dev)
    if mask is None:
        mask = torch.ones((W, K), dtype=torch.bool, device=dev)
    args = [t.to(f64).contiguous() for t in (target, G, h)] + [mask.to(torch.int32).contiguous()] + \
        [t.to(f64).contiguous() for t in (lo, hi)]
    M = K + 2 * J
    scratch = [torch.empty((W, K, J), dtype=f64, device=dev)] + \
        [torch.empty((W, M), dtype=f64, device=dev) for _ in range(10)] + \
        [torch.empty((W, J), dtype=f64, device=dev) for _ in range(2)] + [torch.empty((W, J, J), dtype=f64, device=dev)]
    x = torch.empty((W, J), dtype=f64, device=dev)
    flags = torch.empty((W, 3), dtype=torch.int32, device=dev)
    violation = torch.empty(W, dtype=f64, device=dev)
    wp.launch(_ipm_kernel, dim=W,
              inputs=[*(wp.from_torch(t) for t in args), wp.float64(tolerance), wp.float64(CONVERGENCE_TOLERANCE),
                      int(max_iterations), *(wp.from_torch(t) for t in scratch)],
              outputs=[wp.from_torch(x), wp.from_torch(flags), wp.from_torch(violation)], device=device)
    return Solution(x, flags[:, 0] == 1, flags[:, 1] == 1, violation, int(flags[:, 2].max().item()) if W else 0)

@dataclasses.dataclass
class Solution:
    """The batched solver's answer per world: x (W, J) clipped into [lo, hi], `feasible` (every constraint within
    the tolerance), `converged` (the interior point met its tolerances), `violation` (the largest G x - h), and the
    iterations taken by the slowest world."""

    x: torch.Tensor
    feasible: torch.Tensor
    converged: torch.Tensor
    violation: torch.Tensor
    iterations: int


def solve_projection(target, G, h, lo, hi, mask=None, tolerance: float = FEASIBILITY_TOLERANCE,
                     max_iterations: int = MAX_ITERATIONS, method: str = "warp") -> Solution:
    """min ||x - target||^2 s.t. G x <= h (rows where mask), lo <= x <= hi, for a batch of worlds at once.

    target, lo, hi: (W, J); G: (W, K, J); h, mask: (W, K) (torch tensors on one device; computed in float64).
    A primal-dual interior point with Mehrotra's predictor-corrector (see the module's docstring). hi < lo is
    taken as hi = lo. A world is `feasible` where its answer, clipped into [lo, hi], violates no masked row by more
    than `tolerance` (in the rows' own units). On a CPU it runs on one torch thread (as Warp's CPU kernels do):
    these small batched matrices gain nothing from more, and on a shared CPU spinning threads cost up to 15x."""
    if method == "warp":
        return _solve_projection_warp(target, G, h, lo, hi, mask, tolerance, max_iterations)
    if method != "torch":
        raise ValueError(f"method: unknown {method!r}; valid: warp, torch")
    if G.device.type != "cpu":
        return _solve_projection(target, G, h, lo, hi, mask, tolerance, max_iterations)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return _solve_projection(target, G, h, lo, hi, mask, tolerance, max_iterations)
    finally:
        torch.set_num_threads(threads)


def _solve_projection(target, G, h, lo, hi, mask, tolerance: float, max_iterations: int) -> Solution:
    f64 = torch.float64
    c, G, h = target.to(f64), G.to(f64), h.to(f64)
    lo = lo.to(f64)
    hi = torch.maximum(hi.to(f64), lo)
    W, K, J = G.shape
    dev = G.device
    if K == 0:  # the box alone: its projection is the clip
        x = torch.minimum(torch.maximum(torch.nan_to_num(c), lo), hi)
        ok = torch.isfinite(c).all(dim=1) & torch.isfinite(lo).all(dim=1) & torch.isfinite(hi).all(dim=1)
        return Solution(x, ok, ok.clone(), torch.full((W,), -math.inf, dtype=f64, device=dev), 0)
    mask = torch.ones((W, K), dtype=torch.bool, device=dev) if mask is None else mask.to(torch.bool)
    norm = torch.linalg.vector_norm(G, dim=2)
    degenerate = mask & (norm < 1e-12)  # 0 <= h: always true or never
    hopeless = (degenerate & (h < -tolerance)).any(dim=1)
    live = mask & ~degenerate & torch.isfinite(h) & torch.isfinite(G).all(dim=2)
    bad_input = (mask & ~degenerate & ~live).any(dim=1) | ~torch.isfinite(c).all(dim=1) \
        | ~torch.isfinite(lo).all(dim=1) | ~torch.isfinite(hi).all(dim=1)
    c, lo, hi = torch.nan_to_num(c), torch.nan_to_num(lo), torch.nan_to_num(hi)
    # a box of (almost) no width has no interior: widened by a hair for the iterations, clipped back at the end
    width = torch.clamp(1e-9 * (1.0 + torch.maximum(lo.abs(), hi.abs())), min=1e-12)
    u = torch.maximum(hi, lo + width)
    # all inequalities as A x <= b, A = [G_n; I; -I]: the live rows normalised to unit length, then x <= u and
    # -x <= -lo (the box blocks applied elementwise, never as matrices)
    scale = torch.where(live, norm, torch.ones_like(norm))
    eye = torch.eye(J, dtype=f64, device=dev)
    Gn = torch.where(live[..., None], G / scale[..., None], torch.zeros_like(G))
    Gt = Gn.transpose(1, 2)
    b = torch.cat([torch.where(live, h / scale, torch.zeros_like(h)), u, -lo], dim=1)
    m = torch.cat([live, torch.ones((W, 2 * J), dtype=torch.bool, device=dev)], dim=1).to(f64)

    def times_a(v):
        return torch.cat([(Gn @ v[..., None])[..., 0], v, -v], dim=1)

    def times_at(y):
        return (Gt @ y[:, :K, None])[..., 0] + y[:, K:K + J] - y[:, K + J:]
    rows = m.sum(dim=1)
    scale_c = 1.0 + c.abs().amax(dim=1)
    scale_b = 1.0 + b.abs().amax(dim=1)
    active = ~(hopeless | bad_input)
    # where the box projection of the target keeps every row, it is the answer (no damper is active): exact
    clipped = torch.minimum(torch.maximum(c, lo), hi)
    free = ((Gn @ clipped[..., None])[..., 0] <= b[:, :K]).all(dim=1) & active
    active &= ~free
    converged = torch.zeros(W, dtype=torch.bool, device=dev)
    x = torch.minimum(torch.maximum(c, lo), u)
    s = (torch.clamp(b - times_a(x), min=0.0) + 1.0) * m + (1.0 - m)  # masked rows: s = 1, z = 0
    z = m.clone()
    iterations = 0
    for iterations in range(1, max_iterations + 1):
        rd = x - c + times_at(z)
        rp = (times_a(x) + s - b) * m
        mu = (s * z * m).sum(dim=1) / rows
        done = (rd.abs().amax(dim=1) <= CONVERGENCE_TOLERANCE * scale_c) \
            & (rp.abs().amax(dim=1) <= CONVERGENCE_TOLERANCE * scale_b) \
            & (mu <= 1e-3 * CONVERGENCE_TOLERANCE * scale_c * scale_b)
        converged |= done & active
        active &= ~done
        # a certificate of infeasibility (Farkas): duals growing without bound along y >= 0 with A^T y = 0 and
        # b^T y < 0; such a world stops (it is reported infeasible below)
        z_max = z.amax(dim=1)
        big = z_max > 1e6 * scale_c
        if bool((big & active).any()):
            y = z * torch.where(big, 1.0 / z_max, torch.zeros_like(z_max))[:, None]
            dual = times_at(y).abs().amax(dim=1)
            certified = big & (dual <= 1e-6 * scale_c) & ((b * y).sum(dim=1) < -1e-6 * scale_b)
            hopeless |= certified & active
            active &= ~certified
        if not bool(active.any()):
            break
        D = torch.clamp(z / s, max=1e14) * m
        H = eye + Gt @ (D[:, :K, None] * Gn) + torch.diag_embed(D[:, K:K + J] + D[:, K + J:])
        L, info = torch.linalg.cholesky_ex(H)
        active &= info == 0
        L = torch.where((info == 0)[:, None, None], L, eye.expand_as(L))
        zsafe = torch.where(m > 0, z, torch.ones_like(z))

        def newton(rc):
            """The Newton step for complementarity residual rc (the normal equations (I + A^T D A) dx = ...)."""
            rhs = -rd - times_at(D * rp - rc / s * m)
            dx = torch.cholesky_solve(rhs[..., None], L)[..., 0]
            dz = (D * (times_a(dx) + rp) - rc / s) * m
            ds = -(rc + s * dz) / zsafe * m
            return dx, ds, dz

        def step_length(ds, dz):
            ratio = torch.cat([torch.where(ds < 0, -s / torch.where(ds < 0, ds, -torch.ones_like(ds)),
                                           torch.full_like(s, math.inf)),
                               torch.where(dz < 0, -z / torch.where(dz < 0, dz, -torch.ones_like(dz)),
                                           torch.full_like(z, math.inf))], dim=1)
            return torch.clamp(ratio.amin(dim=1), max=1.0)

        _, ds, dz = newton(s * z * m)  # the affine (predictor) direction
        alpha = step_length(ds, dz)[:, None]
        mu_aff = ((s + alpha * ds) * (z + alpha * dz) * m).sum(dim=1) / rows
        sigma = (torch.clamp(mu_aff / torch.clamp(mu, min=1e-300), 0.0, 1.0) ** 3)[:, None]
        dx, ds, dz = newton((s * z + ds * dz - sigma * mu[:, None]) * m)  # the corrector
        a = (0.99 * step_length(ds, dz) * active.to(f64))[:, None]
        x, s, z = x + a * dx, s + a * ds, z + a * dz
    x = torch.where(free[:, None], clipped, torch.minimum(torch.maximum(torch.nan_to_num(x), lo), hi))
    converged |= free
    raw = (G @ x[..., None])[..., 0] - torch.nan_to_num(h, nan=-math.inf)
    violation = torch.where(mask, raw, torch.full_like(raw, -math.inf)).amax(dim=1)
    feasible = (violation <= tolerance) & ~hopeless & ~bad_input & torch.isfinite(x).all(dim=1)
    return Solution(x, feasible, converged, violation, iterations)


# ----------------------------------------------------------------------------------------------------------------
# The layer
# ----------------------------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class QPConfig(ShieldConfig):
    """The QP safety layer's options (velocity-damper constraints, Pham et al. 2018)."""

    safety_distance: float = 0.01  # m, d_s: the constraint keeps every pair at least this far apart
    influence_distance: float = 0.2  # m, d_i: pairs closer than this are constrained
    damping: float = 1.0  # xi: the velocity damper's gain
    solver: str = "batched"  # SOLVERS: the batched interior point on the device, or a qpsolvers backend per world
    moving: bool = True  # also constrain the end effectors against the moving obstacles (where the scene has any)

    def __post_init__(self):
        # 1 and 1.0 are one setting (a config's hash is taken over its fields' JSON: "1" and "1.0" would differ)
        for name in ("safety_distance", "influence_distance", "damping"):
            value = getattr(self, name)
            if isinstance(value, int) and not isinstance(value, bool):
                object.__setattr__(self, name, float(value))

    def validate(self) -> None:
        for name in ("safety_distance", "influence_distance", "damping"):
            value = getattr(self, name)
            if isinstance(value, bool) or not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ValueError(f"{name}: invalid value {value!r}")
        if not 0 <= self.safety_distance < self.influence_distance:
            raise ValueError(f"safety_distance, influence_distance: need 0 <= safety_distance < influence_distance, "
                             f"got {self.safety_distance!r} and {self.influence_distance!r}")
        if not self.damping > 0:
            raise ValueError(f"damping: must be positive, got {self.damping!r}")
        if self.solver not in SOLVERS:
            raise ValueError(f"solver: unknown solver {self.solver!r}; valid: {', '.join(SOLVERS)}")
        if not isinstance(self.moving, bool):
            raise ValueError(f"moving: must be true or false, got {self.moving!r}")


class QPSafetyLayer:
    """Minimal action change under velocity-damper distance constraints (self, static and, with `moving`, end
    effectors vs moving obstacles). Options come as a `QPConfig` and/or as its fields by keyword (keywords override
    the config)."""

    name = "qp"
    penalty = None

    def __init__(self, scene, dt: float = 0.1, config: QPConfig | None = None, **options):
        try:
            config = dataclasses.replace(config or QPConfig(), **options)
        except TypeError as err:
            raise ValueError(f"QP safety layer: {err}") from None
        config.validate()
        if config.solver != "batched":
            import qpsolvers

            if config.solver not in qpsolvers.available_solvers:
                raise ValueError(f"solver: QP solver {config.solver!r} is not installed; available: "
                                 f"{qpsolvers.available_solvers}")
        self.config = config
        self.scene, self.dt, self.solver = scene, float(dt), config.solver
        self.d_s, self.d_i, self.xi = float(config.safety_distance), float(config.influence_distance), \
            float(config.damping)
        self.device = scene.device
        self.kinematic = KinematicShield(scene.limits, dt, device=scene.device, dtype=np.float32)
        self._geo = scene.device_geometry(include_moving=False)
        pairs = scene.pairs.without_moving()
        self.num_pair_rows = len(pairs.capsule_capsule) + len(pairs.capsule_box) + len(pairs.capsule_floor)
        # the moving obstacles as spheres: each robot's last link (its tips' links) vs each obstacle
        self.moving = bool(config.moving and scene.moving is not None)
        caps = scene.capsules
        tip_links = sorted({link for _, link, _ in scene.tips})
        self.ee_capsules = [int(c) for c in np.nonzero(np.isin(caps.link, tip_links) & ~caps.moving)[0]]
        self.human_capsules = [int(c) for c in np.nonzero(caps.moving)[0]] if self.moving else []
        self.num_rigid = scene.moving.num_rigid if self.moving else 0
        self.num_obstacles = self.num_rigid + len(self.human_capsules)
        self.num_moving_rows = len(self.ee_capsules) * self.num_obstacles if self.moving else 0
        self.num_rows = self.num_pair_rows + self.num_moving_rows
        self._samples = 3 if self.moving and scene.human is not None else 1
        self._ee = wp.array(np.array(self.ee_capsules or [0], np.int32), dtype=wp.int32, device=self.device)
        self._human = wp.array(np.array(self.human_capsules or [0], np.int32), dtype=wp.int32, device=self.device)
        share_torch_stream(self.device)  # on a GPU: torch works on Warp's stream (no host synchronisation)
        self._infeasible_total = torch.zeros((), dtype=torch.int64, device=self._torch_device)
        self.last_solution: Solution | None = None

    @property
    def _torch_device(self) -> str:
        return f"cuda:{self.device.ordinal}" if self.device.is_cuda else "cpu"

    @property
    def infeasible_total(self) -> int:
        """Decisions (world x step) whose QP was infeasible (those worlds braked), since the layer was built."""
        return int(self._infeasible_total.item())

    def reset(self, q, qd=None, qdd=None, worlds=None):
        pass

    def accepts_start(self, q, worlds=None) -> np.ndarray:
        return accept_every_start(q, worlds)

    # ------------------------------------------------------------------------------------------------------
    def constraint_rows(self, q):
        """For robot poses q (W, J): per world and row the signed distance d (W, R), the Jacobian row
        n^T (J_a - J_b) (W, R, J) and the obstacle's own rate n^T v_o (W, R) (0 for self and static pairs), as Warp
        arrays. Rows: the scene's self pairs, capsule-box, capsule-floor, then (with `moving`) end-effector spheres
        x moving-obstacle spheres."""
        scene, dev = self.scene, self.device
        W, J = q.shape
        S = self._samples
        tree = scene.tree
        human_q = human_qd = wp.zeros((W, 0), dtype=wp.float32, device=dev)
        if scene.human is not None:  # the human's pose is part of the tree (it stands where it is now)
            human_q, human_qd = scene.moving.q, scene.moving.qd
            if not (self.moving and S == 3):
                human_qd = wp.zeros_like(human_q)
        packed = wp.empty((W * S, tree.num_q), dtype=wp.float32, device=dev)
        wp.launch(_pack_kernel, dim=(W, S), inputs=[q, human_q, human_qd, VELOCITY_STEP], outputs=[packed],
                  device=dev)
        links = wp.empty((W * S, len(tree.link_names)), dtype=wp.transform, device=dev)
        C = len(scene.capsules.link)
        p0, p1 = wp.empty((W * S, C), dtype=wp.vec3, device=dev), wp.empty((W * S, C), dtype=wp.vec3, device=dev)
        wp.launch(place_capsules_kernel, dim=W * S,
                  inputs=[scene.device_tree, self._geo, packed, S, wp.empty(0, dtype=wp.int32, device=dev)],
                  outputs=[links, p0, p1], device=dev)
        O = max(self.num_obstacles, 1)
        centre = wp.zeros((W, O), dtype=wp.vec3, device=dev)
        radius = wp.zeros((W, O), dtype=wp.float32, device=dev)
        velocity = wp.zeros((W, O), dtype=wp.vec3, device=dev)
        if self.moving and self.num_rigid:
            m0, m1, mr = scene.moving.rigid_capsules_at(np.array([0.0, -VELOCITY_STEP, VELOCITY_STEP]))
            wp.launch(_rigid_spheres_kernel, dim=(W, self.num_rigid), inputs=[m0, m1, mr, VELOCITY_STEP],
                      outputs=[centre, radius, velocity], device=dev)
        if self.human_capsules:
            wp.launch(_human_spheres_kernel, dim=(W, len(self.human_capsules)),
                      inputs=[p0, p1, self._geo.capsule_radius, self._human, self.num_rigid, VELOCITY_STEP],
                      outputs=[centre, radius, velocity], device=dev)
        R = max(self.num_rows, 1)
        d = wp.full((W, R), 1.0e3, dtype=wp.float32, device=dev)
        grad = wp.zeros((W, R, J), dtype=wp.float32, device=dev)
        rate = wp.zeros((W, R), dtype=wp.float32, device=dev)
        if self.num_rows:
            wp.launch(_rows_kernel, dim=(W, self.num_rows),
                      inputs=[scene.device_tree, self._geo, links, p0, p1, S, J, self._ee, centre, radius,
                              velocity], outputs=[d, grad, rate], device=dev)
        return d, grad, rate

    def problem(self, q, qd, qdd, desired, lo, hi):
        """The QPs of all worlds as torch tensors (float64), the arguments of `solve_projection`: target (W, J),
        G (W, K, J), h (W, K), lo, hi (W, J), mask (W, K), with K the largest number of rows within the influence
        distance of any world (each world's such rows first, in row order; gathered by a Warp kernel)."""
        d, grad, rate = self.constraint_rows(q)
        W, R, J = grad.shape
        dev = self.device
        count = wp.zeros(W, dtype=wp.int32, device=dev)
        if self.num_rows:
            wp.launch(_count_close_kernel, dim=W, inputs=[d, self.d_i], outputs=[count], device=dev)
        K = int(wp.to_torch(count).max().item()) if self.num_rows else 0
        G = torch.empty((W, K, J), dtype=torch.float64, device=self._torch_device)
        h = torch.empty((W, K), dtype=torch.float64, device=self._torch_device)
        mask = torch.empty((W, K), dtype=torch.int32, device=self._torch_device)
        if K:
            wp.launch(_assemble_kernel, dim=W,
                      inputs=[d, grad, rate, qd, qdd, self.xi, self.d_s, self.d_i, self.dt],
                      outputs=[wp.from_torch(G), wp.from_torch(h), wp.from_torch(mask)], device=dev)
        target, lo_t, hi_t = (wp.to_torch(x).to(torch.float64) for x in (desired, lo, hi))
        return target, G, h, lo_t, hi_t, mask.to(torch.bool)

    def _solve_host(self, target, G, h, lo, hi, mask):
        """The per-world qpsolvers path (daqp, osqp): one small dense QP per world on the host."""
        import qpsolvers

        t, Gn, hn, lon, hin, mn = (x.cpu().numpy() for x in (target, G, h, lo, hi, mask))
        W, J = t.shape
        x = np.zeros((W, J))
        ok = np.zeros(W, bool)
        for w in range(W):
            rows = mn[w]
            lo_w, hi_w = lon[w], np.maximum(hin[w], lon[w])
            if not rows.any():
                x[w], ok[w] = np.clip(t[w], lo_w, hi_w), True
                continue
            try:
                sol = qpsolvers.solve_qp(np.eye(J), -t[w], Gn[w, rows], hn[w, rows], lb=lo_w, ub=hi_w,
                                         solver=self.solver)
            except Exception:  # noqa: BLE001 - a solver failure is reported as infeasible
                sol = None
            if sol is not None and np.all(np.isfinite(sol)):
                x[w], ok[w] = np.clip(sol, lo_w, hi_w), True
        xt = torch.as_tensor(x, device=target.device)
        raw = (G @ xt[..., None])[..., 0] - h
        violation = torch.where(mask, raw, torch.full_like(raw, -math.inf)).amax(dim=1) if G.shape[1] else \
            torch.full((W,), -math.inf, dtype=torch.float64, device=target.device)
        feasible = torch.as_tensor(ok, device=target.device) & (violation <= FEASIBILITY_TOLERANCE)
        return Solution(xt, feasible, torch.as_tensor(ok, device=target.device), violation, 0)

    def filter(self, state, action) -> ShieldResult:
        """The executed next accelerations: each world's QP answer, or its braking step where the QP is infeasible.

        info: `infeasible` (W,) int32 (1 where the world braked because its QP was infeasible)."""
        if self.device.is_cuda:
            return self._filter(state, action)
        threads = torch.get_num_threads()  # small tensors: more threads only spin on a shared CPU
        torch.set_num_threads(1)
        try:
            return self._filter(state, action)
        finally:
            torch.set_num_threads(threads)

    def _filter(self, state, action) -> ShieldResult:
        dev = self.device
        q, qd, qdd = (as_warp(x, name, np.float32, dev, self.scene.num_joints)[0]
                      for x, name in zip(state, ("q", "qd", "qdd")))
        action = as_warp(action, "action", np.float32, dev, self.scene.num_joints)[0]
        desired, lo, hi = self.kinematic.next_acceleration_and_bounds(action, q, qd, qdd)
        brake = self.kinematic.braking_acceleration(q, qd, qdd)
        problem = self.problem(q, qd, qdd, desired, lo, hi)
        solution = solve_projection(*problem) if self.solver == "batched" else self._solve_host(*problem)
        self.last_solution = solution
        lo32, hi32, des32, brake32 = (wp.to_torch(x) for x in (lo, hi, desired, brake))
        hi32 = torch.maximum(hi32, lo32)
        x32 = torch.where(solution.feasible[:, None], solution.x.to(torch.float32), brake32)
        out = torch.minimum(torch.maximum(x32, lo32), hi32).contiguous()
        infeasible = (~solution.feasible).to(torch.int32)
        self._infeasible_total += infeasible.sum()
        scale = 1e-5 * float(self.scene.limits.acceleration_max.max())
        adjusted = ((out - des32).abs().amax(dim=1) > scale).to(torch.int32).contiguous()
        return ShieldResult(action, wp.from_torch(adjusted, dtype=wp.int32), wp.from_torch(out, dtype=wp.float32),
                            {"infeasible": wp.from_torch(infeasible.contiguous(), dtype=wp.int32)})
