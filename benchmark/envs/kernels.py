"""The environment's own Warp kernels: observation, per-world reset, episode statistics (the judge of
collisions, torques and kinematic violations), and picking the judged sub-steps."""

from __future__ import annotations

import numpy as np
import warp as wp

# No gradients are needed: skipping the adjoint code halves what Warp compiles (minutes for CUDA).
wp.set_module_options({"enable_backward": False})


def observation_scales(limits) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """How `observe_kernel` normalises the joints: (position mid, 1 / half range (continuous joints: 1 / pi),
    1 / v_max, 1 / a_max), each (J,)."""
    finite = np.isfinite(limits.position_min)
    lo, hi = np.where(finite, limits.position_min, 0), np.where(finite, limits.position_max, 0)
    mid = np.where(finite, 0.5 * (lo + hi), 0.0)
    half = np.where(finite, 0.5 * (np.where(finite, limits.position_max, 1) - lo), np.pi)
    return (mid, 1.0 / half, 1.0 / np.maximum(limits.velocity_max, -limits.velocity_min),
            1.0 / np.maximum(limits.acceleration_max, -limits.acceleration_min))


@wp.kernel
def observe_kernel(q: wp.array2d(dtype=wp.float32), qd: wp.array2d(dtype=wp.float32),
                   qdd: wp.array2d(dtype=wp.float32), p_mid: wp.array(dtype=wp.float32),
                   p_scale: wp.array(dtype=wp.float32), v_scale: wp.array(dtype=wp.float32),
                   a_scale: wp.array(dtype=wp.float32), targets: wp.array2d(dtype=wp.vec3),
                   nearest: wp.array2d(dtype=wp.vec3), moving: wp.array2d(dtype=wp.float32),
                   out: wp.array2d(dtype=wp.float32)):
    w = wp.tid()
    n = q.shape[1]
    for j in range(n):
        out[w, j] = (q[w, j] - p_mid[j]) * p_scale[j]
        out[w, n + j] = qd[w, j] * v_scale[j]
        out[w, 2 * n + j] = qdd[w, j] * a_scale[j]
    o = 3 * n
    for k in range(targets.shape[1]):
        for i in range(3):
            out[w, o + 6 * k + i] = targets[w, k][i]
            out[w, o + 6 * k + 3 + i] = targets[w, k][i] - nearest[w, k][i]
    o = o + 6 * targets.shape[1]
    for i in range(moving.shape[1]):
        out[w, o + i] = moving[w, i]


@wp.kernel
def pick_substeps_kernel(q: wp.array3d(dtype=wp.float32), every: int, out: wp.array3d(dtype=wp.float32)):
    w, s, j = wp.tid()
    out[w, s, j] = q[w, (s + 1) * every - 1, j]


@wp.kernel
def densify_kernel(start: wp.array2d(dtype=wp.float32), q: wp.array3d(dtype=wp.float32), per: int,
                   out: wp.array3d(dtype=wp.float32)):
    """Sample i of out (W, n * per, J), at t = dt (i + 1) / (n per): the positions q (W, n, J) at the sub-steps'
    ends interpolated linearly, from `start` (W, J) at t = 0 (the previous step's last sub-step)."""
    w, i, j = wp.tid()
    k = i // per
    f = float(i % per + 1) / float(per)
    a = start[w, j]
    if k >= 1:
        a = q[w, k - 1, j]
    b = q[w, k, j]
    if i % per == per - 1:
        out[w, i, j] = b  # the simulated pose itself, bit for bit
    else:
        out[w, i, j] = a + f * (b - a)


@wp.kernel
def last_substep_kernel(q: wp.array3d(dtype=wp.float32), out: wp.array2d(dtype=wp.float32)):
    w, j = wp.tid()
    out[w, j] = q[w, q.shape[1] - 1, j]


@wp.kernel
def deviation_kernel(p0: wp.array3d(dtype=wp.vec3), p1: wp.array3d(dtype=wp.vec3), s0: wp.array3d(dtype=wp.vec3),
                     s1: wp.array3d(dtype=wp.vec3), deviation: wp.array(dtype=wp.float32)):
    """Per world the largest displacement of a capsule of the actual robot (p0, p1: endpoints, (W, S, C)) from the
    same capsule placed by the setpoints (s0, s1). A rigid motion displaces the points of a segment by an affine
    function along it, so the endpoints' displacements bound every point's: the actual distance of a pair is at
    least its setpoint distance minus both capsules' deviations (distances are 1-Lipschitz in the endpoints)."""
    w, s, c = wp.tid()
    d = wp.max(wp.length(p0[w, s, c] - s0[w, s, c]), wp.length(p1[w, s, c] - s1[w, s, c]))
    if wp.isnan(d):
        d = 1.0e3  # fail closed: an actual pose that is not a number is arbitrarily far from its setpoint
    wp.atomic_max(deviation, w, d)


@wp.kernel
def reset_worlds_kernel(reset: wp.array(dtype=wp.int32), start: wp.array2d(dtype=wp.float32), keep_motion: int,
                        q: wp.array2d(dtype=wp.float32), qd: wp.array2d(dtype=wp.float32),
                        qdd: wp.array2d(dtype=wp.float32), steps: wp.array(dtype=wp.int32),
                        adjusted: wp.array(dtype=wp.int32), torque_bad: wp.array(dtype=wp.int32),
                        saturated: wp.array(dtype=wp.int32), kin_bad: wp.array(dtype=wp.int32),
                        closest: wp.array2d(dtype=wp.float32),
                        collided: wp.array2d(dtype=wp.int32), term_sums: wp.array2d(dtype=wp.float32),
                        actual_q: wp.array2d(dtype=wp.float32), tracking_deviation: wp.array(dtype=wp.float32)):
    """Worlds with reset[w] != 0 start a new episode with cleared counters: at rest in pose start[w], or, with
    keep_motion != 0, from where they are (joint positions, velocities and accelerations kept, the actual robot on
    the setpoints: EnvConfig.backup_continue under kinematic fidelity; start unused)."""
    w = wp.tid()
    if reset[w] == 0:
        return
    tracking_deviation[w] = 0.0
    for j in range(q.shape[1]):
        if keep_motion == 0:
            q[w, j] = start[w, j]
            qd[w, j] = 0.0
            qdd[w, j] = 0.0
        actual_q[w, j] = q[w, j]
    steps[w] = 0
    adjusted[w] = 0
    torque_bad[w] = 0
    saturated[w] = 0
    kin_bad[w] = 0
    for c in range(collided.shape[1]):
        collided[w, c] = 0
        closest[w, c] = 1.0e3
    for t in range(term_sums.shape[1]):
        term_sums[w, t] = 0.0


@wp.kernel
def step_stats_kernel(dist: wp.array3d(dtype=wp.float32), check_collisions: int,
                      adjusted: wp.array(dtype=wp.int32), torque: wp.array3d(dtype=wp.float32),
                      applied: wp.array3d(dtype=wp.float32), tau_max: wp.array(dtype=wp.float32),
                      q: wp.array2d(dtype=wp.float32),
                      qd: wp.array2d(dtype=wp.float32), p_lo: wp.array(dtype=wp.float32),
                      p_hi: wp.array(dtype=wp.float32), v_max: wp.array(dtype=wp.float32),
                      max_steps: int, steps: wp.array(dtype=wp.int32), closest: wp.array2d(dtype=wp.float32),
                      adjusted_count: wp.array(dtype=wp.int32), collided: wp.array2d(dtype=wp.int32),
                      torque_bad: wp.array(dtype=wp.int32), saturated: wp.array(dtype=wp.int32),
                      kin_bad: wp.array(dtype=wp.int32),
                      terminated: wp.array(dtype=wp.int32), truncated: wp.array(dtype=wp.int32)):
    w = wp.tid()
    steps[w] = steps[w] + 1
    hit = int(0)
    for s in range(dist.shape[1]):
        for c in range(3):
            d = dist[w, s, c]
            # fail closed: a distance that is not a number counts as a collision
            if wp.isnan(d):
                d = -1.0e3
            closest[w, c] = wp.min(closest[w, c], d)
            if d < 0.0 and check_collisions != 0:
                collided[w, c] = 1
                hit = 1
    adjusted_count[w] = adjusted_count[w] + adjusted[w]
    # torque: what the drives asked for (dynamic fidelity) or the setpoints' inverse dynamics (kinematic); a
    # torque that is not a number counts as a violation; a drive saturated where it applied less than it asked
    sat = int(0)
    for s in range(torque.shape[1]):
        for j in range(torque.shape[2]):
            t = torque[w, s, j]
            if wp.abs(t) > tau_max[j] or wp.isnan(t):
                torque_bad[w] = 1
            if wp.abs(t - applied[w, s, j]) > 1.0e-6 * tau_max[j] or wp.isnan(t):
                sat = 1
    saturated[w] = saturated[w] + sat
    bad = int(0)
    for j in range(q.shape[1]):
        if q[w, j] > p_hi[j] or q[w, j] < p_lo[j] or wp.abs(qd[w, j]) > v_max[j]:
            bad = 1
    kin_bad[w] = kin_bad[w] + bad
    terminated[w] = hit
    trunc = int(0)
    if hit == 0 and steps[w] >= max_steps:
        trunc = 1
    truncated[w] = trunc


@wp.kernel
def split_action_kernel(action: wp.array2d(dtype=wp.float32), joints: int, joint_action: wp.array2d(dtype=wp.float32),
                        task_action: wp.array2d(dtype=wp.float32)):
    """The policy's action (W, J + A): columns 0 .. J - 1 the joint actions a_Ki (what the shield filters), the rest
    the task's components a_Ta (section 5.4)."""
    w, i = wp.tid()
    if i < joints:
        joint_action[w, i] = action[w, i]
    else:
        task_action[w, i - joints] = action[w, i]
