"""Warp kernels of the kinematic action mapping, generic in the scalar type (float32 or float64).

The method is defined in `reference.py` (read its docstring first); these functions compute exactly the same
quantities. The only algorithmic difference: the upper bound, the largest next acceleration whose braking
trajectory stays inside the limits, is found by a safeguarded regula falsi (Illinois) on the violation
function instead of bisection. The violation is continuous and piecewise affine in the next acceleration for
most of its range, so this usually converges in two or three evaluations; far from the limits the first
evaluation (at the jerk/acceleration cap) already succeeds.

`kernels_for(wp.float32)` / `kernels_for(wp.float64)` build (and cache) one set of functions per scalar type.
"""


import functools

import warp as wp

# Status codes per joint, written by the bounds kernels (the shield counts them into its info).
STATUS_OK = 0
STATUS_UNSAFE_STATE = 1  # the state itself had no safe braking trajectory: the range collapsed to braking
STATUS_NAN_ACTION = 2  # the action was NaN and was replaced by the braking step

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
    REST = scalar(tol["rest"])
    VALID = scalar(tol["valid"])
    ROOT = scalar(tol["root"])
    ITERATIONS = int(tol["iterations"])
    BIG = scalar(1.0e6)  # stands in for an infinite violation (a braking trajectory that never rests)
    # Inexact constants are made here, in Python: inside a kernel `scalar(1.0 / 3.0)` would be computed from
    # float32 literals and lose precision in the float64 kernels.
    THIRD = scalar(1.0 / 3.0)
    SIXTH = scalar(1.0 / 6.0)
    LINEAR = scalar(1.0e-14)  # |j| T below this x |a|: the velocity is linear in t within rounding

    @wp.struct
    class Limits:
        p_min: scalar
        p_max: scalar
        v_min: scalar
        v_max: scalar
        a_min: scalar
        a_max: scalar
        j_min: scalar
        j_max: scalar
        brake_steps: int  # upper bound on the length of any braking trajectory from inside the limits

    @wp.func
    def mirrored(lim: Limits):
        m = Limits()
        m.p_min = -lim.p_max
        m.p_max = -lim.p_min
        m.v_min = -lim.v_max
        m.v_max = -lim.v_min
        m.a_min = -lim.a_max
        m.a_max = -lim.a_min
        m.j_min = -lim.j_max
        m.j_max = -lim.j_min
        m.brake_steps = lim.brake_steps
        return m

    # ---------------------------------------------------------------------------------------------------------
    # One constant-jerk step
    # ---------------------------------------------------------------------------------------------------------
    @wp.func
    def step_velocity(v: scalar, a: scalar, a1: scalar, dt: scalar):
        return v + (a + a1) * (scalar(0.5) * dt)

    @wp.func
    def step_position(p: scalar, v: scalar, a: scalar, a1: scalar, dt: scalar):
        return p + v * dt + (a * THIRD + a1 * SIXTH) * dt * dt

    @wp.func
    def position_at(p: scalar, v: scalar, a: scalar, j: scalar, t: scalar):
        return p + v * t + a * t * t * scalar(0.5) + j * t * t * t * SIXTH

    @wp.func
    def step_violation(p: scalar, v: scalar, a: scalar, a1: scalar, dt: scalar, lim: Limits):
        """Largest normalised position/velocity excess over the step for t in (0, T] (<= 0: inside).

        The start of the step (the current state) is left out, as in the reference."""
        p1 = step_position(p, v, a, a1, dt)
        v1 = step_velocity(v, a, a1, dt)
        v_lo = v1
        v_hi = v1
        if a * a1 < scalar(0.0):  # the acceleration crosses zero: interior velocity extreme
            v_star = v - a * a * dt / (scalar(2.0) * (a1 - a))
            v_lo = wp.min(v_lo, v_star)
            v_hi = wp.max(v_hi, v_star)
        hv = scalar(0.5) * (lim.v_max - lim.v_min)
        worst = wp.max(v_hi - lim.v_max, lim.v_min - v_lo) / hv
        if wp.isfinite(lim.p_max - lim.p_min):
            p_lo = p1
            p_hi = p1
            # interior position extremes where v + a t + j t^2 / 2 = 0 for t in (0, T)
            j = (a1 - a) / dt
            half_j = scalar(0.5) * j
            if wp.abs(half_j) * dt <= LINEAR * wp.abs(a):
                if a != scalar(0.0):
                    t = -v / a
                    if t > scalar(0.0) and t < dt:
                        pt = position_at(p, v, a, j, t)
                        p_lo = wp.min(p_lo, pt)
                        p_hi = wp.max(p_hi, pt)
            else:
                disc = a * a - scalar(4.0) * half_j * v
                if disc >= scalar(0.0):
                    sq = wp.sqrt(disc)
                    q = scalar(-0.5) * (a + sq)  # stable form of the roots: q / half_j and v / q
                    if a < scalar(0.0):
                        q = scalar(-0.5) * (a - sq)
                    t1 = q / half_j
                    if t1 > scalar(0.0) and t1 < dt:
                        pt = position_at(p, v, a, j, t1)
                        p_lo = wp.min(p_lo, pt)
                        p_hi = wp.max(p_hi, pt)
                    if q != scalar(0.0):
                        t2 = v / q
                        if t2 > scalar(0.0) and t2 < dt:
                            pt = position_at(p, v, a, j, t2)
                            p_lo = wp.min(p_lo, pt)
                            p_hi = wp.max(p_hi, pt)
            hp = scalar(0.5) * (lim.p_max - lim.p_min)
            worst = wp.max(worst, wp.max(p_hi - lim.p_max, lim.p_min - p_lo) / hp)
        return worst

    @wp.func
    def state_violation(p: scalar, v: scalar, a: scalar, lim: Limits):
        hv = scalar(0.5) * (lim.v_max - lim.v_min)
        ha = scalar(0.5) * (lim.a_max - lim.a_min)
        worst = wp.max(wp.max(v - lim.v_max, lim.v_min - v) / hv, wp.max(a - lim.a_max, lim.a_min - a) / ha)
        if wp.isfinite(lim.p_max - lim.p_min):
            hp = scalar(0.5) * (lim.p_max - lim.p_min)
            worst = wp.max(worst, wp.max(p - lim.p_max, lim.p_min - p) / hp)
        if wp.isnan(p + v + a):
            worst = BIG
        return worst

    # ---------------------------------------------------------------------------------------------------------
    # The braking trajectory
    # ---------------------------------------------------------------------------------------------------------
    @wp.func
    def landing_acceleration(s: scalar, jerk_up: scalar, dt: scalar):
        """Lowest next acceleration (<= 0) from which v lands exactly on 0 with a = 0 at a decision step."""
        u = s / (jerk_up * dt * dt)
        m = wp.max(wp.floor(scalar(0.5) * (scalar(1.0) + wp.sqrt(scalar(1.0) + scalar(8.0) * u))), scalar(1.0))
        return -s / (m * dt) - jerk_up * dt * (m - scalar(1.0)) * scalar(0.5)

    @wp.func
    def brake_acceleration(v: scalar, a: scalar, lim: Limits, dt: scalar):
        lowest = wp.max(a + lim.j_min * dt, lim.a_min)
        highest = wp.min(a + lim.j_max * dt, lim.a_max)
        s = v + a * (scalar(0.5) * dt)
        target = scalar(0.0)
        if s >= scalar(0.0):
            target = wp.max(lowest, landing_acceleration(s, lim.j_max, dt))
        else:
            target = wp.min(highest, -landing_acceleration(-s, -lim.j_min, dt))
        return wp.clamp(target, lowest, highest)

    @wp.func
    def at_rest(v: scalar, a: scalar, lim: Limits):
        return (wp.abs(v) <= REST * scalar(0.5) * (lim.v_max - lim.v_min)
                and wp.abs(a) <= REST * scalar(0.5) * (lim.a_max - lim.a_min))

    @wp.func
    def braking_path_violation(p: scalar, v: scalar, a: scalar, lim: Limits, dt: scalar):
        """Largest normalised violation along the braking trajectory after (p, v, a), the state itself excluded
        (BIG if it does not rest within lim.brake_steps steps)."""
        worst = -BIG
        k = int(0)
        while not at_rest(v, a, lim):
            if k >= lim.brake_steps:
                return BIG
            a1 = brake_acceleration(v, a, lim, dt)
            worst = wp.max(worst, step_violation(p, v, a, a1, dt, lim))
            p_next = step_position(p, v, a, a1, dt)
            v = step_velocity(v, a, a1, dt)
            p = p_next
            a = a1
            k += 1
        return worst

    @wp.func
    def braking_violation(p: scalar, v: scalar, a: scalar, lim: Limits, dt: scalar):
        """Violation of the state and its braking trajectory; the state is safe when this is <= 0."""
        return wp.max(state_violation(p, v, a, lim), braking_path_violation(p, v, a, lim, dt))

    @wp.func
    def next_state_violation(p: scalar, v: scalar, a: scalar, a1: scalar, lim: Limits, dt: scalar):
        within = step_violation(p, v, a, a1, dt, lim)
        after = braking_path_violation(step_position(p, v, a, a1, dt), step_velocity(v, a, a1, dt), a1, lim, dt)
        return wp.min(wp.max(within, after), BIG)

    @wp.func
    def safe_upper_bound(p: scalar, v: scalar, a: scalar, lim: Limits, dt: scalar):
        """(hi, anchor, state_is_safe): the largest safe next acceleration, found between the braking step
        (always safe from a safe state) and the jerk/acceleration cap."""
        cap = wp.min(a + lim.j_max * dt, lim.a_max)
        anchor = brake_acceleration(v, a, lim, dt)
        f_cap = next_state_violation(p, v, a, cap, lim, dt)
        if f_cap <= scalar(0.0):
            return cap, anchor, state_violation(p, v, a, lim) <= VALID
        f_ok = next_state_violation(p, v, a, anchor, lim, dt)
        if f_ok > scalar(0.0):
            # the braking step itself is not strictly inside: rounding (still safe) or an unsafe state
            return anchor, anchor, wp.max(f_ok, state_violation(p, v, a, lim)) <= VALID
        # ITP root finding (Oliveira & Takahashi 2020): superlinear where the violation is smooth or piecewise
        # affine, never slower than bisection where it is flat (a state exactly on a limit).
        x_ok = anchor
        x_bad = cap
        f_bad = f_cap
        eps = ROOT * (lim.a_max - lim.a_min)
        width = x_bad - x_ok
        n_max = int(wp.ceil(wp.log2(wp.max(width / (scalar(2.0) * eps), scalar(1.0))))) + 1
        kappa = scalar(0.2) / wp.max(width, eps)
        j = int(0)
        while x_bad - x_ok > scalar(2.0) * eps and j < ITERATIONS:
            width = x_bad - x_ok
            x_half = scalar(0.5) * (x_ok + x_bad)
            r = wp.max(eps * wp.pow(scalar(2.0), scalar(n_max - j)) - scalar(0.5) * width, scalar(0.0))
            delta = kappa * width * width
            x_f = (x_bad * f_ok - x_ok * f_bad) / (f_ok - f_bad)  # regula falsi
            sigma = wp.sign(x_half - x_f)
            x_t = x_half
            if delta <= wp.abs(x_half - x_f):
                x_t = x_f + sigma * delta
            x = x_half - sigma * r
            if wp.abs(x_t - x_half) <= r:
                x = x_t
            f = next_state_violation(p, v, a, x, lim, dt)
            if f <= scalar(0.0):
                x_ok = x
                f_ok = f
            else:
                x_bad = x
                f_bad = f
            j += 1
        return x_ok, anchor, state_violation(p, v, a, lim) <= VALID

    @wp.func
    def velocity_shaping_bound(v: scalar, a: scalar, lim: Limits, dt: scalar):
        """Largest a1 from which v_max is reached with a = 0 exactly at a decision step (Fig. 3.4b)."""
        s = lim.v_max - v - a * (scalar(0.5) * dt)
        if s < scalar(0.0):
            return scalar(BIG) * (lim.a_max - lim.a_min)
        return -landing_acceleration(s, -lim.j_min, dt)

    @wp.func
    def acceleration_bounds(p: scalar, v: scalar, a: scalar, lim: Limits, dt: scalar):
        """(lo, hi, anchor, state_is_safe) for one joint."""
        mir = mirrored(lim)
        hi_e, anchor, safe_up = safe_upper_bound(p, v, a, lim, dt)
        neg_lo, neg_anchor, safe_dn = safe_upper_bound(-p, -v, -a, mir, dt)
        lo_e = -neg_lo
        hi = wp.min(hi_e, wp.max(velocity_shaping_bound(v, a, lim, dt), lo_e))
        lo = wp.max(lo_e, wp.min(-velocity_shaping_bound(-v, -a, mir, dt), hi_e))
        safe = safe_up and safe_dn
        if not safe or lo > hi:
            lo = anchor
            hi = anchor
        return lo, hi, anchor, safe

    # ---------------------------------------------------------------------------------------------------------
    # Kernels over (worlds, joints)
    # ---------------------------------------------------------------------------------------------------------
    @wp.kernel
    def bounds_kernel(q: wp.array2d(dtype=scalar), qd: wp.array2d(dtype=scalar), qdd: wp.array2d(dtype=scalar),
                      limits: wp.array(dtype=Limits), dt: scalar,
                      lo_out: wp.array2d(dtype=scalar), hi_out: wp.array2d(dtype=scalar),
                      status: wp.array2d(dtype=wp.int32)):
        w, j = wp.tid()
        lo, hi, anchor, safe = acceleration_bounds(q[w, j], qd[w, j], qdd[w, j], limits[j], dt)
        lo_out[w, j] = lo
        hi_out[w, j] = hi
        code = wp.int32(STATUS_OK)
        if not safe:
            code = wp.int32(STATUS_UNSAFE_STATE)
        status[w, j] = code

    @wp.kernel
    def map_action_kernel(action: wp.array2d(dtype=scalar), q: wp.array2d(dtype=scalar),
                          qd: wp.array2d(dtype=scalar), qdd: wp.array2d(dtype=scalar),
                          limits: wp.array(dtype=Limits), dt: scalar,
                          qdd_next: wp.array2d(dtype=scalar), status: wp.array2d(dtype=wp.int32)):
        """Eq. 3.5 with the bounds computed in place: action in [-1, 1] -> next acceleration."""
        w, j = wp.tid()
        lo, hi, anchor, safe = acceleration_bounds(q[w, j], qd[w, j], qdd[w, j], limits[j], dt)
        m = action[w, j]
        code = wp.int32(STATUS_OK)
        if not safe:
            code = wp.int32(STATUS_UNSAFE_STATE)
        if wp.isnan(m):
            # never execute an unchecked action: brake instead
            qdd_next[w, j] = wp.clamp(anchor, lo, hi)
            code = wp.int32(STATUS_NAN_ACTION)
        else:
            m = wp.clamp(m, scalar(-1.0), scalar(1.0))
            qdd_next[w, j] = lo + scalar(0.5) * (scalar(1.0) + m) * (hi - lo)
        status[w, j] = code

    @wp.kernel
    def brake_kernel(q: wp.array2d(dtype=scalar), qd: wp.array2d(dtype=scalar), qdd: wp.array2d(dtype=scalar),
                     limits: wp.array(dtype=Limits), dt: scalar, qdd_next: wp.array2d(dtype=scalar)):
        w, j = wp.tid()
        qdd_next[w, j] = brake_acceleration(qd[w, j], qdd[w, j], limits[j], dt)

    @wp.kernel
    def step_kernel(q: wp.array2d(dtype=scalar), qd: wp.array2d(dtype=scalar), qdd: wp.array2d(dtype=scalar),
                    qdd_next: wp.array2d(dtype=scalar), dt: scalar,
                    q_out: wp.array2d(dtype=scalar), qd_out: wp.array2d(dtype=scalar),
                    qdd_out: wp.array2d(dtype=scalar)):
        w, j = wp.tid()
        p = q[w, j]
        v = qd[w, j]
        a = qdd[w, j]
        a1 = qdd_next[w, j]
        q_out[w, j] = step_position(p, v, a, a1, dt)
        qd_out[w, j] = step_velocity(v, a, a1, dt)
        qdd_out[w, j] = a1

    @wp.kernel
    def interpolate_kernel(q: wp.array2d(dtype=scalar), qd: wp.array2d(dtype=scalar),
                           qdd: wp.array2d(dtype=scalar), qdd_next: wp.array2d(dtype=scalar), dt: scalar,
                           n: int, q_out: wp.array3d(dtype=scalar), qd_out: wp.array3d(dtype=scalar),
                           qdd_out: wp.array3d(dtype=scalar)):
        """Setpoints at t = dt k / n, k = 1..n, of the constant-jerk step (output shape (W, n, J))."""
        w, k, j = wp.tid()
        p = q[w, j]
        v = qd[w, j]
        a = qdd[w, j]
        jerk = (qdd_next[w, j] - a) / dt
        t = dt * scalar(k + 1) / scalar(n)
        q_out[w, k, j] = position_at(p, v, a, jerk, t)
        qd_out[w, k, j] = v + a * t + scalar(0.5) * jerk * t * t
        qdd_out[w, k, j] = a + jerk * t

    @wp.kernel
    def feasible_kernel(q: wp.array2d(dtype=scalar), qd: wp.array2d(dtype=scalar), qdd: wp.array2d(dtype=scalar),
                        limits: wp.array(dtype=Limits), dt: scalar, violation: wp.array2d(dtype=scalar)):
        w, j = wp.tid()
        violation[w, j] = braking_violation(q[w, j], qd[w, j], qdd[w, j], limits[j], dt)

    class Namespace:
        pass

    ns = Namespace()
    for name, obj in list(locals().items()):
        if name not in ("ns", "Namespace"):
            setattr(ns, name, obj)
    ns.scalar = scalar
    ns.tolerances = tol
    return ns
