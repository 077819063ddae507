"""Float64 NumPy reference of the kinematic action mapping (thesis chapter 3, Appendix A).

This module *defines* the method; the Warp kernels in `kernels.py` compute the same quantities fast and are
tested against it. Everything is elementwise over arrays of joints (any shape), with limits broadcast.

The method
----------
Between two decision steps (time step T) the jerk is constant, so a step is fixed by the next acceleration a1:

    v1 = v + (a + a1) T / 2,    p1 = p + v T + (a / 3 + a1 / 6) T^2.

A state (p, v, a) is *safe* if the joint's **braking trajectory** from it respects every limit in continuous
time and comes to rest. The braking trajectory is a fixed feedback law `brake_acceleration(v, a)`: decelerate
with the full jerk, hold the acceleration limit, and land on v = a = 0 exactly at a decision step (the
"velocity-limit formula with the limit at zero" of section 4.5.1, in the discrete, oscillation-free form of
Fig. 3.4b). The feasible range of the next acceleration is

    [lo, hi] = extremes of { a1 : the step to a1 respects the limits and the state after it is safe }.

Why this guarantees the limits forever: the braking step itself always qualifies (a feedback law continues its
own trajectory), so the range is never empty; and because the upper and lower trajectories (the steps to hi and
lo followed by their braking trajectories) both respect all limits and all limits are linear in the
acceleration profile, every blend of them does too (Appendix A). Position, velocity and acceleration limits
are checked in continuous time inside every step, not only at the decision steps.

The upper bound is found here by bisection on the next acceleration (a simpler correct alternative to the closed forms of section 3.4); the kernels use
a faster root finder on the same function. Two shaping rules make the extreme trajectories stop exactly on a
decision step instead of oscillating: the braking trajectory lands exactly at rest (so the upper trajectory
comes to rest exactly at p_max), and the upper bound is further capped so that v_max is reached with a = 0
exactly at a decision step (Fig. 3.4b). Shaping only narrows the range inside the safe set, so it never costs
safety.

The lower bound is the upper bound of the mirrored joint (p, v, a -> -p, -v, -a, limits swapped and negated).
"""

from __future__ import annotations

import dataclasses

import numpy as np

# Tolerances of the float64 method (normalised units: 1 = half the range of a limit).
REST_TOLERANCE = 1e-12  # |v| and |a| below this (x half range) count as standing still
VALID_TOLERANCE = 1e-9  # violations below this are rounding; the guarantee tested is 1e-6
BISECTION_STEPS = 64


@dataclasses.dataclass(frozen=True)
class Limits1D:
    """Limits of each joint as float64 arrays broadcastable against the state (one entry per joint)."""

    p_min: np.ndarray
    p_max: np.ndarray
    v_min: np.ndarray
    v_max: np.ndarray
    a_min: np.ndarray
    a_max: np.ndarray
    j_min: np.ndarray
    j_max: np.ndarray

    @classmethod
    def from_joint_limits(cls, limits) -> "Limits1D":
        return cls(*(np.asarray(getattr(limits, name), dtype=np.float64) for name in (
            "position_min", "position_max", "velocity_min", "velocity_max", "acceleration_min",
            "acceleration_max", "jerk_min", "jerk_max")))

    def mirrored(self) -> "Limits1D":
        """Limits of the joint seen with p, v, a, j negated."""
        return Limits1D(-self.p_max, -self.p_min, -self.v_max, -self.v_min, -self.a_max, -self.a_min,
                        -self.j_max, -self.j_min)

    def broadcast(self, shape) -> "Limits1D":
        return Limits1D(*(np.broadcast_to(getattr(self, f.name), shape).astype(np.float64)
                          for f in dataclasses.fields(self)))

    def brake_steps(self, dt: float) -> np.ndarray:
        """An upper bound on the number of steps any braking trajectory from inside the limits needs."""
        v_span = np.maximum(self.v_max, -self.v_min)
        a_low = np.minimum(self.a_max, -self.a_min)
        a_span = self.a_max - self.a_min
        j_low = np.minimum(self.j_max, -self.j_min)
        return np.ceil(2.0 * (v_span / a_low + 2.0 * a_span / j_low) / dt) + 8


# --------------------------------------------------------------------------------------------------------------
# One constant-jerk step
# --------------------------------------------------------------------------------------------------------------

def step(p, v, a, a1, dt):
    """State after one step of constant jerk from acceleration a to a1."""
    v1 = v + (a + a1) * (0.5 * dt)
    p1 = p + v * dt + (a * (1.0 / 3.0) + a1 * (1.0 / 6.0)) * dt * dt
    return p1, v1, a1


def step_extremes(p, v, a, a1, dt):
    """Min and max of position and velocity over the step for t in (0, T] (continuous time).

    The start of the step is left out on purpose: it is the current state, which no choice of a1 changes, and
    leaving it out keeps the violation a strictly increasing function of a1 (the root finders rely on that).
    """
    p1, v1, _ = step(p, v, a, a1, dt)
    j = (a1 - a) / dt
    # Velocity has an interior extreme where the acceleration crosses zero.
    crosses = a * a1 < 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        v_star = np.where(crosses, v - a * a * dt / (2.0 * (a1 - a)), v1)
    v_lo = np.minimum(v1, v_star)
    v_hi = np.maximum(v1, v_star)
    # Position has interior extremes where the velocity crosses zero: v + a t + j t^2 / 2 = 0, t in (0, T).
    p_lo = p1
    p_hi = p1
    for t in _velocity_roots(v, a, j, dt):
        inside = (t > 0.0) & (t < dt)
        with np.errstate(invalid="ignore"):
            pt = p + v * t + a * t * t / 2.0 + j * t * t * t / 6.0
        p_lo = np.where(inside, np.minimum(p_lo, pt), p_lo)
        p_hi = np.where(inside, np.maximum(p_hi, pt), p_hi)
    return p_lo, p_hi, v_lo, v_hi


def _velocity_roots(v, a, j, dt):
    """Both roots in t of v + a t + j t^2 / 2 = 0 (nan where none), numerically stable."""
    v, a, j = np.broadcast_arrays(np.asarray(v, float), np.asarray(a, float), np.asarray(j, float))
    half_j = 0.5 * j
    disc = a * a - 4.0 * half_j * v
    linear = np.abs(half_j) * dt <= 1e-14 * np.abs(a)  # the quadratic term is below rounding
    with np.errstate(divide="ignore", invalid="ignore"):
        sq = np.sqrt(np.where(disc >= 0.0, disc, np.nan))
        q = np.where(a < 0.0, -0.5 * (a - sq), -0.5 * (a + sq))
        r1 = np.where(linear, -v / a, q / half_j)
        r2 = np.where(linear, np.nan, v / q)
    return r1, r2


# --------------------------------------------------------------------------------------------------------------
# Violations (normalised: 1 = half the range of a limit; <= 0 means inside)
# --------------------------------------------------------------------------------------------------------------

def _normalised_violation(p_lo, p_hi, v_lo, v_hi, lim: Limits1D):
    """Largest normalised excess of position and velocity over their limits.

    Position is ignored for continuous joints. Accelerations need no check here: every next acceleration the
    method considers is clipped into [a_min, a_max] by construction.
    """
    hp = 0.5 * (lim.p_max - lim.p_min)
    hv = 0.5 * (lim.v_max - lim.v_min)
    finite = np.isfinite(hp)
    with np.errstate(invalid="ignore"):
        pv = np.where(finite, np.maximum(p_hi - lim.p_max, lim.p_min - p_lo) / np.where(finite, hp, 1.0), -np.inf)
    vv = np.maximum(v_hi - lim.v_max, lim.v_min - v_lo) / hv
    return np.maximum(pv, vv)


def state_violation(p, v, a, lim: Limits1D):
    """Normalised excess of the state itself over its position, velocity and acceleration limits."""
    ha = 0.5 * (lim.a_max - lim.a_min)
    av = np.maximum(a - lim.a_max, lim.a_min - a) / ha
    return np.maximum(_normalised_violation(p, p, v, v, lim), av)


# --------------------------------------------------------------------------------------------------------------
# The braking trajectory
# --------------------------------------------------------------------------------------------------------------

def landing_acceleration(s, jerk_up, dt):
    """Lowest next acceleration c <= 0 from which v lands exactly on 0 with a = 0 at a decision step.

    `s` >= 0 is the velocity the next decision step would have if c were 0 (s = v + a T / 2). After c the
    acceleration rises back to 0 as fast as `jerk_up` allows (the last rising step may be shorter), shedding
    exactly the remaining velocity. With m rising steps: c = -s / (m T) - jerk_up T (m - 1) / 2, where m is the
    integer with m (m - 1) / 2 <= s / (jerk_up T^2) < m (m + 1) / 2. The expression is continuous in s.
    """
    u = s / (jerk_up * dt * dt)
    m = np.maximum(np.floor(0.5 * (1.0 + np.sqrt(1.0 + 8.0 * u))), 1.0)
    return -s / (m * dt) - jerk_up * dt * (m - 1.0) * 0.5


def brake_acceleration(v, a, lim: Limits1D, dt):
    """Next acceleration of the braking trajectory (a feedback law in v and a only)."""
    lowest = np.maximum(a + lim.j_min * dt, lim.a_min)
    highest = np.minimum(a + lim.j_max * dt, lim.a_max)
    s = v + a * (0.5 * dt)
    up = s >= 0.0  # moving up once the acceleration is neutralised: land from above
    s_abs = np.abs(s)
    land_up = landing_acceleration(s_abs, lim.j_max, dt)
    land_down = -landing_acceleration(s_abs, -lim.j_min, dt)
    target = np.where(up, np.maximum(lowest, land_up), np.minimum(highest, land_down))
    return np.clip(target, lowest, highest)


def at_rest(v, a, lim: Limits1D):
    hv = 0.5 * (lim.v_max - lim.v_min)
    ha = 0.5 * (lim.a_max - lim.a_min)
    return (np.abs(v) <= REST_TOLERANCE * hv) & (np.abs(a) <= REST_TOLERANCE * ha)


def braking_path_violation(p, v, a, lim: Limits1D, dt):
    """Largest violation along the braking trajectory after (p, v, a) (the state itself excluded); inf if it
    does not come to rest within `lim.brake_steps(dt)` steps."""
    p, v, a = (np.array(x, dtype=np.float64) for x in np.broadcast_arrays(p, v, a))
    lim = lim.broadcast(p.shape)
    worst = np.full(p.shape, -np.inf)
    n_cap = lim.brake_steps(dt)
    moving = ~at_rest(v, a, lim)
    k = 0
    while moving.any():
        a1 = brake_acceleration(v, a, lim, dt)
        p_lo, p_hi, v_lo, v_hi = step_extremes(p, v, a, a1, dt)
        worst = np.where(moving, np.maximum(worst, _normalised_violation(p_lo, p_hi, v_lo, v_hi, lim)), worst)
        p1, v1, _ = step(p, v, a, a1, dt)
        p, v, a = np.where(moving, p1, p), np.where(moving, v1, v), np.where(moving, a1, a)
        k += 1
        moving &= ~at_rest(v, a, lim)
        timed_out = moving & (k >= n_cap)
        worst = np.where(timed_out, np.inf, worst)
        moving &= ~timed_out
    return worst


def braking_violation(p, v, a, lim: Limits1D, dt):
    """Violation of the state itself and of its braking trajectory; the state is safe when this is <= 0."""
    return np.maximum(state_violation(p, v, a, lim), braking_path_violation(p, v, a, lim, dt))


def next_state_violation(p, v, a, a1, lim: Limits1D, dt):
    """Violation of taking the step to a1 (inside the step) and of braking from the state after it."""
    p_lo, p_hi, v_lo, v_hi = step_extremes(p, v, a, a1, dt)
    within = _normalised_violation(p_lo, p_hi, v_lo, v_hi, lim)
    p1, v1, _ = step(p, v, a, a1, dt)
    return np.maximum(within, braking_path_violation(p1, v1, a1, lim, dt))


# --------------------------------------------------------------------------------------------------------------
# The range of safe next accelerations
# --------------------------------------------------------------------------------------------------------------

def safe_upper_bound(p, v, a, lim: Limits1D, dt):
    """Largest safe a1 between the braking step (the anchor) and the jerk/acceleration cap, by bisection.

    Returns (hi, anchor, state_is_safe).
    """
    p, v, a = (np.array(x, dtype=np.float64) for x in np.broadcast_arrays(p, v, a))
    lim = lim.broadcast(p.shape)
    anchor = brake_acceleration(v, a, lim, dt)
    safe = np.maximum(state_violation(p, v, a, lim), next_state_violation(p, v, a, anchor, lim, dt)) \
        <= VALID_TOLERANCE
    cap = np.minimum(a + lim.j_max * dt, lim.a_max)
    cap_ok = next_state_violation(p, v, a, cap, lim, dt) <= 0.0
    lo_b, hi_b = anchor.copy(), cap.copy()
    for _ in range(BISECTION_STEPS):
        mid = 0.5 * (lo_b + hi_b)
        ok = next_state_violation(p, v, a, mid, lim, dt) <= 0.0
        lo_b = np.where(ok, mid, lo_b)
        hi_b = np.where(ok, hi_b, mid)
    hi = np.where(cap_ok, cap, lo_b)
    return hi, anchor, safe


def velocity_shaping_bound(v, a, lim: Limits1D, dt):
    """Largest a1 from which v_max is reached with a = 0 exactly at a decision step (Fig. 3.4b), or +inf.

    Mirror of the landing: distance to the limit s = v_max - v - a T / 2, descending with the full |j_min|.
    """
    s = lim.v_max - v - a * (0.5 * dt)
    return np.where(s >= 0.0, -landing_acceleration(np.maximum(s, 0.0), -lim.j_min, dt), np.inf)


def acceleration_bounds(p, v, a, lim: Limits1D, dt):
    """The feasible range [lo, hi] of the next acceleration.

    Returns (lo, hi, safe): where the state itself was not safe (beyond rounding), the range collapses to the
    braking step, the best continuation left, and `safe` is False.
    """
    p, v, a = (np.array(x, dtype=np.float64) for x in np.broadcast_arrays(p, v, a))
    lim = lim.broadcast(p.shape)
    mir = lim.mirrored()
    hi_e, anchor, safe_up = safe_upper_bound(p, v, a, lim, dt)
    neg_lo, _, safe_dn = safe_upper_bound(-p, -v, -a, mir, dt)
    lo_e = -neg_lo
    hi_s = np.minimum(hi_e, np.maximum(velocity_shaping_bound(v, a, lim, dt), lo_e))
    lo_s = np.maximum(lo_e, np.minimum(-velocity_shaping_bound(-v, -a, mir, dt), hi_e))
    safe = safe_up & safe_dn
    collapse = ~safe | (lo_s > hi_s)
    return np.where(collapse, anchor, lo_s), np.where(collapse, anchor, hi_s), safe


def is_feasible(p, v, a, lim: Limits1D, dt, tolerance=VALID_TOLERANCE):
    """Whether the state is safe: inside all limits with a braking trajectory that respects them."""
    return braking_violation(p, v, a, lim, dt) <= tolerance


def map_action(action, lo, hi):
    """Eq. 3.5: action in [-1, 1] -> next acceleration in [lo, hi] (actions outside are clipped)."""
    m = np.clip(action, -1.0, 1.0)
    return lo + 0.5 * (1.0 + m) * (hi - lo)
