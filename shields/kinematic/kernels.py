"""Warp kernels of the kinematic action mapping, generic in the scalar type (float32 or float64).

The method is defined in `reference.py` (read its docstring first); these functions compute the same
quantities, faster:

- The upper bound (the largest next acceleration after which the braking trajectory stays inside the limits) is
  found by ITP root finding instead of bisection: superlinear where the violation is smooth or piecewise affine,
  never worse than bisection where it is flat.
- The search is skipped where the answer is already decided: if the cap (jerk/acceleration limit, further capped
  by the velocity shaping of Fig. 3.4b) is safe, the result is the cap.
- A braking trajectory is only simulated until the rest of it is provably a clean stop clear of the limits.
  Every shortcut keeps the sign of the violation, which is all that decides the bounds.

Per joint, `Joint` holds the limits and the constants derived from them and the time step (reciprocals, so the
hot loops multiply instead of divide). `kernels_for(wp.float32)` / `kernels_for(wp.float64)` build (and cache)
one set of functions and kernels per scalar type.
"""

import enum
import functools

import numpy as np
import warp as wp

# No gradients are needed: skipping the adjoint code halves what Warp compiles (minutes for CUDA).
wp.set_module_options({"enable_backward": False})



class Status(enum.IntEnum):
    """Status per joint, written by the bounds kernels (the shield counts them into its info)."""

    OK = 0
    UNSAFE_STATE = 1  # the state itself had no safe braking trajectory: the range collapsed to braking
    NAN_ACTION = 2  # the action was NaN and was replaced by the braking step


# the codes as plain ints for the kernels
STATUS_OK, STATUS_UNSAFE_STATE, STATUS_NAN_ACTION = (int(s) for s in Status)

# Tolerances in normalised units (1 = half the range of a limit), per precision.
TOLERANCES = {
    # rest: |v|, |a| below this count as standing still; valid: violations below this are rounding;
    # root: the root finder stops when the bracket is narrower than this (x the acceleration range).
    "float64": dict(rest=1e-12, valid=1e-9, root=1e-13, iterations=60),
    "float32": dict(rest=1e-5, valid=2e-5, root=1e-6, iterations=30),
}


@functools.lru_cache(maxsize=None)
def kernels_for(scalar):
    """All functions and kernels for one scalar type, as a namespace object."""
    tol = TOLERANCES["float64" if scalar == wp.float64 else "float32"]
    VALID = scalar(tol["valid"])
    ROOT = scalar(tol["root"])
    ITERATIONS = int(tol["iterations"])
    BIG = scalar(1.0e6)  # stands in for an infinite violation (a braking trajectory that never rests)
    # Inexact constants are made here, in Python: inside a kernel `scalar(1.0 / 3.0)` would be computed from
    # float32 literals and lose precision in the float64 kernels.
    THIRD = scalar(1.0 / 3.0)
    SIXTH = scalar(1.0 / 6.0)
    LINEAR = scalar(1.0e-14)  # |j| T below this x |a|: the velocity is linear in t within rounding
    ZERO = scalar(0.0)
    HALF = scalar(0.5)
    ONE = scalar(1.0)
    TWO = scalar(2.0)

    @wp.struct
    class Joint:
        """One joint's limits and the constants the kernels derive from them and the time step."""

        p_min: scalar
        p_max: scalar
        v_min: scalar
        v_max: scalar
        a_min: scalar
        a_max: scalar
        j_min: scalar
        j_max: scalar
        dt: scalar
        has_position: wp.int32  # 0 for continuous joints
        inv_hp: scalar  # 1 / half position range (0 without position limits)
        inv_hv: scalar  # 1 / half velocity range
        rest_v: scalar  # |v| below this counts as standing still
        rest_a: scalar  # |a| below this counts as standing still
        inv_up: scalar  # 1 / (j_max dt^2): landing from above rises with j_max
        inv_down: scalar  # 1 / (-j_min dt^2)
        inv_dt: scalar
        inv_ha: scalar  # 1 / half acceleration range
        steps_up: scalar  # 1 / (j_max dt): steps per unit of acceleration rising at full jerk
        steps_down: scalar  # 1 / (-j_min dt)
        steps_a_max: scalar  # 1 / (a_max dt): steps per unit of velocity at full acceleration
        steps_a_min: scalar  # 1 / (-a_min dt)
        eps: scalar  # root-finding tolerance on the acceleration
        brake_steps: wp.int32  # upper bound on the length of any braking trajectory from inside the limits

    @wp.func
    def mirrored(q: Joint):
        """The joint seen with p, v, a, j negated."""
        m = Joint()
        m.p_min = -q.p_max
        m.p_max = -q.p_min
        m.v_min = -q.v_max
        m.v_max = -q.v_min
        m.a_min = -q.a_max
        m.a_max = -q.a_min
        m.j_min = -q.j_max
        m.j_max = -q.j_min
        m.dt = q.dt
        m.has_position = q.has_position
        m.inv_hp = q.inv_hp
        m.inv_hv = q.inv_hv
        m.rest_v = q.rest_v
        m.rest_a = q.rest_a
        m.inv_up = q.inv_down
        m.inv_down = q.inv_up
        m.inv_dt = q.inv_dt
        m.inv_ha = q.inv_ha
        m.steps_up = q.steps_down
        m.steps_down = q.steps_up
        m.steps_a_max = q.steps_a_min
        m.steps_a_min = q.steps_a_max
        m.eps = q.eps
        m.brake_steps = q.brake_steps
        return m

    # ---------------------------------------------------------------------------------------------------------
    # One constant-jerk step
    # ---------------------------------------------------------------------------------------------------------
    @wp.func
    def step_velocity(v: scalar, a: scalar, a1: scalar, dt: scalar):
        return v + (a + a1) * (HALF * dt)

    @wp.func
    def step_position(p: scalar, v: scalar, a: scalar, a1: scalar, dt: scalar):
        return p + v * dt + (a * THIRD + a1 * SIXTH) * dt * dt

    @wp.func
    def position_at(p: scalar, v: scalar, a: scalar, j: scalar, t: scalar):
        return p + v * t + a * t * t * HALF + j * t * t * t * SIXTH

    @wp.func
    def step_violation(p: scalar, v: scalar, a: scalar, a1: scalar, q: Joint):
        """Largest normalised position/velocity excess over the step for t in (0, T] (<= 0: inside).

        The start of the step (the current state) is left out, as in the reference."""
        dt = q.dt
        p1 = step_position(p, v, a, a1, dt)
        v1 = step_velocity(v, a, a1, dt)
        v_lo = v1
        v_hi = v1
        crossing = v * v1 <= ZERO  # the velocity may cross zero: interior position extremes
        if a * a1 < ZERO:  # the acceleration crosses zero: interior velocity extreme
            v_star = v - a * a * dt / (TWO * (a1 - a))
            v_lo = wp.min(v_lo, v_star)
            v_hi = wp.max(v_hi, v_star)
            crossing = crossing or v * v_star <= ZERO
        worst = wp.max(v_hi - q.v_max, q.v_min - v_lo) * q.inv_hv
        if q.has_position != 0:
            p_lo = p1
            p_hi = p1
            if crossing:  # otherwise the position is monotone over the step: its extremes are the endpoints
                j = (a1 - a) / dt
                half_j = HALF * j
                if wp.abs(half_j) * dt <= LINEAR * wp.abs(a):
                    if a != ZERO:
                        t = -v / a
                        if t > ZERO and t < dt:
                            pt = position_at(p, v, a, j, t)
                            p_lo = wp.min(p_lo, pt)
                            p_hi = wp.max(p_hi, pt)
                else:
                    disc = a * a - scalar(4.0) * half_j * v
                    if disc >= ZERO:
                        sq = wp.sqrt(disc)
                        r = scalar(-0.5) * (a + sq)  # stable form of the roots: r / half_j and v / r
                        if a < ZERO:
                            r = scalar(-0.5) * (a - sq)
                        t1 = r / half_j
                        if t1 > ZERO and t1 < dt:
                            pt = position_at(p, v, a, j, t1)
                            p_lo = wp.min(p_lo, pt)
                            p_hi = wp.max(p_hi, pt)
                        if r != ZERO:
                            t2 = v / r
                            if t2 > ZERO and t2 < dt:
                                pt = position_at(p, v, a, j, t2)
                                p_lo = wp.min(p_lo, pt)
                                p_hi = wp.max(p_hi, pt)
            worst = wp.max(worst, wp.max(p_hi - q.p_max, q.p_min - p_lo) * q.inv_hp)
        return worst

    @wp.func
    def state_violation(p: scalar, v: scalar, a: scalar, q: Joint):
        worst = wp.max(wp.max(v - q.v_max, q.v_min - v) * q.inv_hv, wp.max(a - q.a_max, q.a_min - a) * q.inv_ha)
        if q.has_position != 0:
            worst = wp.max(worst, wp.max(p - q.p_max, q.p_min - p) * q.inv_hp)
        if wp.isnan(p + v + a):
            worst = BIG
        return worst

    # ---------------------------------------------------------------------------------------------------------
    # The braking trajectory
    # ---------------------------------------------------------------------------------------------------------
    @wp.func
    def landing_acceleration(s: scalar, jerk_up: scalar, inv_jerk_dt2: scalar, q: Joint):
        """Lowest next acceleration (<= 0) from which v lands exactly on 0 with a = 0 at a decision step
        (`reference.landing_acceleration`); s = v + a T / 2 >= 0."""
        u = s * inv_jerk_dt2
        if u < ONE:  # a single rising step lands (m = 1)
            return -s * q.inv_dt
        m = wp.floor(HALF * (ONE + wp.sqrt(ONE + scalar(8.0) * u)))
        return -s / (m * q.dt) - jerk_up * q.dt * (m - ONE) * HALF

    @wp.func
    def brake_acceleration(v: scalar, a: scalar, q: Joint):
        dt = q.dt
        lowest = wp.max(a + q.j_min * dt, q.a_min)
        highest = wp.min(a + q.j_max * dt, q.a_max)
        s = v + a * (HALF * dt)
        target = ZERO
        if s >= ZERO:
            target = wp.max(lowest, landing_acceleration(s, q.j_max, q.inv_up, q))
        else:
            target = wp.min(highest, -landing_acceleration(-s, -q.j_min, q.inv_down, q))
        return wp.clamp(target, lowest, highest)

    @wp.func
    def clean_stop_travel(v: scalar, a: scalar, a_stop: scalar, steps_in: scalar, steps_stop: scalar,
                          steps_out: scalar, dt: scalar):
        """Upper bound on the distance left to travel by a braking trajectory that moves with v >= 0, a <= 0 and
        can still land: at most one descent to a_stop, one hold there and one exact landing, at velocity <= v.
        steps_in = 1 / (jerk to a_stop x dt), steps_stop = 1 / (|a_stop| dt), steps_out = 1 / (landing jerk dt)."""
        steps = (wp.ceil((a - a_stop) * steps_in) + wp.ceil(v * steps_stop) + wp.ceil(-a_stop * steps_out) + TWO)
        return v * dt * steps

    @wp.func
    def braking_path_violation(p: scalar, v: scalar, a: scalar, q: Joint):
        """Largest normalised violation along the braking trajectory after (p, v, a), the state itself excluded
        (BIG if it does not rest within q.brake_steps steps).

        Once the rest of the trajectory is a clean stop (moving towards rest, decelerating, able to land) whose
        remaining travel provably keeps clear of the position limit, the loop stops early and returns the
        violation so far, raised to that (negative) bound: the sign, which is all the root finder's brackets
        use, is the same as that of the full evaluation."""
        dt = q.dt
        worst = -BIG
        k = int(0)
        while wp.abs(v) > q.rest_v or wp.abs(a) > q.rest_a:
            if k >= q.brake_steps:
                return BIG
            lowest = wp.max(a + q.j_min * dt, q.a_min)
            highest = wp.min(a + q.j_max * dt, q.a_max)
            s = v + a * (HALF * dt)
            a1 = ZERO
            if s >= ZERO:
                land = landing_acceleration(s, q.j_max, q.inv_up, q)
                a1 = wp.clamp(wp.max(lowest, land), lowest, highest)
                if land <= highest and v >= ZERO and a <= ZERO:
                    if q.has_position == 0:
                        return worst
                    reach = p + clean_stop_travel(v, a, q.a_min, q.steps_down, q.steps_a_min, q.steps_up, dt)
                    if reach <= q.p_max:
                        return wp.max(worst, (reach - q.p_max) * q.inv_hp)
            else:
                land = -landing_acceleration(-s, -q.j_min, q.inv_down, q)
                a1 = wp.clamp(wp.min(highest, land), lowest, highest)
                if land >= lowest and v <= ZERO and a >= ZERO:
                    if q.has_position == 0:
                        return worst
                    reach = p - clean_stop_travel(-v, -a, -q.a_max, q.steps_up, q.steps_a_max, q.steps_down, dt)
                    if reach >= q.p_min:
                        return wp.max(worst, (q.p_min - reach) * q.inv_hp)
            worst = wp.max(worst, step_violation(p, v, a, a1, q))
            p_next = step_position(p, v, a, a1, dt)
            v = step_velocity(v, a, a1, dt)
            p = p_next
            a = a1
            k += 1
        return worst

    @wp.func
    def braking_violation(p: scalar, v: scalar, a: scalar, q: Joint):
        """Violation of the state and its braking trajectory; the state is safe when this is <= 0."""
        return wp.max(state_violation(p, v, a, q), braking_path_violation(p, v, a, q))

    @wp.func
    def next_state_violation(p: scalar, v: scalar, a: scalar, a1: scalar, q: Joint):
        within = step_violation(p, v, a, a1, q)
        after = braking_path_violation(step_position(p, v, a, a1, q.dt), step_velocity(v, a, a1, q.dt), a1, q)
        return wp.min(wp.max(within, after), BIG)

    # ---------------------------------------------------------------------------------------------------------
    # The range of safe next accelerations
    # ---------------------------------------------------------------------------------------------------------
    @wp.func
    def safe_upper_bound(p: scalar, v: scalar, a: scalar, q: Joint, target: scalar, state_ok: bool):
        """The largest safe next acceleration, or a lower bound on it where that is all the result needs.

        Returns (x, exact, safe). The search runs between the braking step (the anchor, always safe from a safe
        state) and t = min(jerk/acceleration cap, target). If t itself is safe the answer is only known to be
        >= t (exact = False; exact when t is the cap), which suffices because the caller caps it at `target`;
        otherwise x is the supremum of safe accelerations in [anchor, t]. `safe` is False if the state itself
        is not safe (x is then the braking step); `state_ok` says whether the state is inside its limits."""
        cap = wp.min(a + q.j_max * q.dt, q.a_max)
        t = wp.min(cap, target)
        f_t = next_state_violation(p, v, a, t, q)
        if f_t <= ZERO:
            return t, t >= cap, state_ok
        anchor = brake_acceleration(v, a, q)
        f_ok = next_state_violation(p, v, a, anchor, q)
        if f_ok > ZERO:
            # the braking step itself is not strictly inside: rounding (still safe) or an unsafe state
            return anchor, True, state_ok and f_ok <= VALID
        if anchor >= t:  # safe accelerations reach beyond t
            return t, False, state_ok
        # ITP root finding (Oliveira & Takahashi 2020)
        x_ok = anchor
        x_bad = t
        f_bad = f_t
        eps = q.eps
        width = x_bad - x_ok
        n_max = int(wp.ceil(wp.log2(wp.max(width / (TWO * eps), ONE)))) + 1
        kappa = scalar(0.2) / wp.max(width, eps)
        j = int(0)
        while x_bad - x_ok > TWO * eps and j < ITERATIONS:
            width = x_bad - x_ok
            x_half = HALF * (x_ok + x_bad)
            r = wp.max(eps * wp.pow(TWO, scalar(n_max - j)) - HALF * width, ZERO)
            delta = kappa * width * width
            x_f = (x_bad * f_ok - x_ok * f_bad) / (f_ok - f_bad)  # regula falsi
            sigma = wp.sign(x_half - x_f)
            x_t = x_half
            if delta <= wp.abs(x_half - x_f):
                x_t = x_f + sigma * delta
            x = x_half - sigma * r
            if wp.abs(x_t - x_half) <= r:
                x = x_t
            f = next_state_violation(p, v, a, x, q)
            if f <= ZERO:
                x_ok = x
                f_ok = f
            else:
                x_bad = x
                f_bad = f
            j += 1
        return x_ok, True, state_ok

    @wp.func
    def velocity_shaping_bound(v: scalar, a: scalar, q: Joint):
        """Largest a1 from which v_max is reached with a = 0 exactly at a decision step (Fig. 3.4b)."""
        s = q.v_max - v - a * (HALF * q.dt)
        if s < ZERO:
            return BIG * (q.a_max - q.a_min)
        # the bound is at least sqrt(2 J s) - J dt / 2 (J = -j_min): when that clears the acceleration cap it
        # cannot bind, and the landing formula (a square root and a division) is not needed
        jerk = -q.j_min
        clear = wp.max(a + q.j_max * q.dt, q.a_max) + HALF * jerk * q.dt
        if clear * clear <= TWO * jerk * s:
            return BIG * (q.a_max - q.a_min)
        return -landing_acceleration(s, -q.j_min, q.inv_down, q)

    @wp.func
    def acceleration_bounds(p: scalar, v: scalar, a: scalar, q: Joint):
        """(lo, hi, safe) for one joint, as `reference.acceleration_bounds`:
        hi = clamp(shape_hi, lo_exact, hi_exact), lo = clamp(shape_lo, lo_exact, hi_exact); an unsafe state
        collapses the range to the braking step."""
        mir = mirrored(q)
        state_ok = state_violation(p, v, a, q) <= VALID
        shape_hi = velocity_shaping_bound(v, a, q)
        shape_lo = -velocity_shaping_bound(-v, -a, mir)
        hi, exact_hi, safe_up = safe_upper_bound(p, v, a, q, shape_hi, state_ok)
        neg_lo, exact_lo, safe_dn = safe_upper_bound(-p, -v, -a, mir, -shape_lo, state_ok)
        lo = -neg_lo
        if not exact_hi and not exact_lo and lo > hi:
            # the two shaping targets cross (a rare corner): compute both exact extremes, then clamp
            no_target = BIG * (q.a_max - q.a_min)
            hi, exact_hi, safe_up = safe_upper_bound(p, v, a, q, no_target, state_ok)
            neg_lo, exact_lo, safe_dn = safe_upper_bound(-p, -v, -a, mir, no_target, state_ok)
            lo_e = -neg_lo
            hi = wp.min(hi, wp.max(shape_hi, lo_e))
            lo = wp.max(lo_e, wp.min(shape_lo, hi))
        else:
            # an inexact side is its target, and the exact extreme lies beyond it: clamping against the other
            # side is all that is left of clamp(shape, lo_exact, hi_exact)
            hi_s = hi
            if not exact_hi:
                hi_s = wp.max(hi, lo)
            if not exact_lo:
                lo = wp.min(lo, hi)
            hi = hi_s
        safe = safe_up and safe_dn
        if not safe or lo > hi:
            anchor = brake_acceleration(v, a, q)
            lo = anchor
            hi = anchor
        return lo, hi, safe

    @wp.func
    def map_action(m: scalar, p: scalar, v: scalar, a: scalar, q: Joint):
        """Eq. 3.5 for one joint: action m in [-1, 1] (clipped; NaN brakes) -> (next acceleration, lo, hi, status
        code), the bounds computed in place. The body of `map_action_kernel`, also used by the learned-backup
        shield's fused rollout (`shields.learned_backup`)."""
        lo, hi, safe = acceleration_bounds(p, v, a, q)
        code = wp.int32(STATUS_OK)
        if not safe:
            code = wp.int32(STATUS_UNSAFE_STATE)
        a1 = ZERO
        if wp.isnan(m):
            # never execute an unchecked action: brake instead
            a1 = wp.clamp(brake_acceleration(v, a, q), lo, hi)
            code = wp.int32(STATUS_NAN_ACTION)
        else:
            a1 = lo + HALF * (ONE + wp.clamp(m, -ONE, ONE)) * (hi - lo)
        return a1, lo, hi, code

    @wp.func
    def substep(p: scalar, v: scalar, a: scalar, a1: scalar, dt: scalar, k: int, n: int):
        """(p, v, a) at t = dt (k + 1) / n of the constant-jerk step from (p, v, a) to the acceleration a1 (the body
        of `interpolate_kernel`, also used by the learned-backup shield's fused rollout)."""
        jerk = (a1 - a) / dt
        t = dt * scalar(k + 1) / scalar(n)
        return position_at(p, v, a, jerk, t), v + a * t + HALF * jerk * t * t, a + jerk * t

    # ---------------------------------------------------------------------------------------------------------
    # Kernels over (worlds, joints). The three that search or simulate braking trajectories are launched over
    # (joints, worlds): neighbouring GPU threads then share one joint's limits and behave more alike (fewer
    # divergent branches): 4 % more joint-bounds/s on an H100, the same on a CPU. Arrays stay (W, J).
    # (results/perf/2026-12-13-h100-kinematic-launch-order.log from benchmark/perf/experiments/kinematic_warps.py.
    # Warps whose threads all take the same path, emulated there by sorting the states, would give +53 %: the
    # room left for compacting the slow searches.)
    # ---------------------------------------------------------------------------------------------------------
    @wp.kernel
    def bounds_kernel(qpos: wp.array2d(dtype=scalar), qvel: wp.array2d(dtype=scalar),
                      qacc: wp.array2d(dtype=scalar), joints: wp.array(dtype=Joint),
                      lo_out: wp.array2d(dtype=scalar), hi_out: wp.array2d(dtype=scalar),
                      status: wp.array2d(dtype=wp.int32)):
        j, w = wp.tid()
        lo, hi, safe = acceleration_bounds(qpos[w, j], qvel[w, j], qacc[w, j], joints[j])
        lo_out[w, j] = lo
        hi_out[w, j] = hi
        code = wp.int32(STATUS_OK)
        if not safe:
            code = wp.int32(STATUS_UNSAFE_STATE)
        status[w, j] = code

    @wp.kernel
    def map_action_kernel(action: wp.array2d(dtype=scalar), qpos: wp.array2d(dtype=scalar),
                          qvel: wp.array2d(dtype=scalar), qacc: wp.array2d(dtype=scalar),
                          joints: wp.array(dtype=Joint),
                          qacc_next: wp.array2d(dtype=scalar), status: wp.array2d(dtype=wp.int32),
                          lo_out: wp.array2d(dtype=scalar), hi_out: wp.array2d(dtype=scalar)):
        """Eq. 3.5 with the bounds computed in place: action in [-1, 1] -> next acceleration (and the bounds)."""
        j, w = wp.tid()
        a1, lo, hi, code = map_action(action[w, j], qpos[w, j], qvel[w, j], qacc[w, j], joints[j])
        lo_out[w, j] = lo
        hi_out[w, j] = hi
        qacc_next[w, j] = a1
        status[w, j] = code

    @wp.kernel
    def brake_kernel(qpos: wp.array2d(dtype=scalar), qvel: wp.array2d(dtype=scalar),
                     qacc: wp.array2d(dtype=scalar), joints: wp.array(dtype=Joint),
                     qacc_next: wp.array2d(dtype=scalar)):
        w, j = wp.tid()
        qacc_next[w, j] = brake_acceleration(qvel[w, j], qacc[w, j], joints[j])

    @wp.kernel
    def step_kernel(qpos: wp.array2d(dtype=scalar), qvel: wp.array2d(dtype=scalar),
                    qacc: wp.array2d(dtype=scalar), qacc_next: wp.array2d(dtype=scalar), dt: scalar,
                    qpos_out: wp.array2d(dtype=scalar), qvel_out: wp.array2d(dtype=scalar),
                    qacc_out: wp.array2d(dtype=scalar)):
        w, j = wp.tid()
        p = qpos[w, j]
        v = qvel[w, j]
        a = qacc[w, j]
        a1 = qacc_next[w, j]
        qpos_out[w, j] = step_position(p, v, a, a1, dt)
        qvel_out[w, j] = step_velocity(v, a, a1, dt)
        qacc_out[w, j] = a1

    @wp.kernel
    def interpolate_kernel(qpos: wp.array2d(dtype=scalar), qvel: wp.array2d(dtype=scalar),
                           qacc: wp.array2d(dtype=scalar), qacc_next: wp.array2d(dtype=scalar), dt: scalar,
                           n: int, qpos_out: wp.array3d(dtype=scalar), qvel_out: wp.array3d(dtype=scalar),
                           qacc_out: wp.array3d(dtype=scalar)):
        """Setpoints at t = dt k / n, k = 1..n, of the constant-jerk step (output shape (W, n, J))."""
        w, k, j = wp.tid()
        pk, vk, ak = substep(qpos[w, j], qvel[w, j], qacc[w, j], qacc_next[w, j], dt, k, n)
        qpos_out[w, k, j] = pk
        qvel_out[w, k, j] = vk
        qacc_out[w, k, j] = ak

    @wp.kernel
    def violation_kernel(qpos: wp.array2d(dtype=scalar), qvel: wp.array2d(dtype=scalar),
                         qacc: wp.array2d(dtype=scalar), joints: wp.array(dtype=Joint),
                         violation: wp.array2d(dtype=scalar)):
        j, w = wp.tid()
        violation[w, j] = braking_violation(qpos[w, j], qvel[w, j], qacc[w, j], joints[j])

    def joints_array(limits, dt: float, device) -> wp.array:
        """The per-joint `Joint` records of a JointLimits for time step dt, on `device`."""
        from shields.kinematic.reference import Limits1D

        lim = Limits1D.from_joint_limits(limits)
        rows = np.zeros(limits.num_joints, dtype=Joint.numpy_dtype())
        for name in ("p_min", "p_max", "v_min", "v_max", "a_min", "a_max", "j_min", "j_max"):
            rows[name] = getattr(lim, name)
        finite = np.isfinite(lim.p_min) & np.isfinite(lim.p_max)
        half_p = np.where(finite, 0.5 * (np.where(finite, lim.p_max, 0.0) - np.where(finite, lim.p_min, 0.0)), 1.0)
        half_v = 0.5 * (lim.v_max - lim.v_min)
        half_a = 0.5 * (lim.a_max - lim.a_min)
        rows["dt"] = dt
        rows["has_position"] = finite.astype(np.int32)
        rows["inv_hp"] = np.where(finite, 1.0 / half_p, 0.0)
        rows["inv_hv"] = 1.0 / half_v
        rows["rest_v"] = tol["rest"] * half_v
        rows["rest_a"] = tol["rest"] * half_a
        rows["inv_up"] = 1.0 / (lim.j_max * dt * dt)
        rows["inv_down"] = 1.0 / (-lim.j_min * dt * dt)
        rows["inv_dt"] = 1.0 / dt
        rows["inv_ha"] = 1.0 / half_a
        rows["steps_up"] = 1.0 / (lim.j_max * dt)
        rows["steps_down"] = 1.0 / (-lim.j_min * dt)
        rows["steps_a_max"] = 1.0 / (lim.a_max * dt)
        rows["steps_a_min"] = 1.0 / (-lim.a_min * dt)
        rows["eps"] = tol["root"] * (lim.a_max - lim.a_min)
        rows["brake_steps"] = np.minimum(lim.brake_steps(dt), 1_000_000).astype(np.int32)
        return wp.array(rows, dtype=Joint, device=device)

    class Namespace:
        pass

    ns = Namespace()
    for name, obj in list(locals().items()):
        if name not in ("ns", "Namespace"):
            setattr(ns, name, obj)
    ns.scalar = scalar
    ns.tolerances = tol
    return ns
