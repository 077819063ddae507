"""Random limit sets and states for the kinematic shield's tests."""

import numpy as np

from robots.spec import JointLimits
from shields.kinematic import reference as ref


def random_limits(rng: np.random.Generator, n: int, dt: float) -> JointLimits:
    """n joints: revolute (rad), prismatic (m, smaller figures) and continuous, with asymmetric ranges and jerk
    limits from 'one step crosses the whole acceleration range' down to 1/20 of that."""
    types = rng.choice(["revolute", "prismatic", "continuous"], size=n, p=[0.5, 0.25, 0.25])
    scale = np.where(types == "prismatic", 0.15, 1.0)
    half = rng.uniform(0.05, 3.0, n) * scale
    centre = rng.uniform(-0.5, 0.5, n) * scale
    finite = types != "continuous"
    p_min = np.where(finite, centre - half, -np.inf)
    p_max = np.where(finite, centre + half, np.inf)
    v_max = rng.uniform(0.05, 3.0, n) * scale
    v_min = -v_max * rng.uniform(0.5, 1.5, n)
    a_max = rng.uniform(0.5, 30.0, n) * scale
    a_min = -a_max * rng.uniform(0.5, 1.5, n)
    span = (a_max - a_min) / dt
    j_max = span * rng.uniform(0.05, 1.5, n)  # above 1: capped by for_time_step
    j_min = -span * rng.uniform(0.05, 1.5, n)
    limits = JointLimits.from_arrays(position=(p_min, p_max), velocity=(v_min, v_max),
                                     acceleration=(a_min, a_max), jerk=(j_min, j_max), types=list(types))
    return limits.for_time_step(dt)


def random_states(rng, limits: JointLimits, worlds: int):
    """States drawn uniformly inside the box of limits (many are unsafe), continuous joints near 0."""
    lim = ref.Limits1D.from_joint_limits(limits)
    shape = (worlds, limits.num_joints)
    p_lo = np.where(np.isfinite(lim.p_min), lim.p_min, -3.0)
    p_hi = np.where(np.isfinite(lim.p_max), lim.p_max, 3.0)
    p = rng.uniform(p_lo, p_hi, shape)
    v = rng.uniform(lim.v_min, lim.v_max, shape)
    a = rng.uniform(lim.a_min, lim.a_max, shape)
    return p, v, a


def feasible_states(rng, limits: JointLimits, worlds: int, dt: float):
    """Random safe states: uniform draws that pass the reference's feasibility test, topped up with states at
    rest (a joint without any safe draw starts at rest, which is always safe)."""
    lim = ref.Limits1D.from_joint_limits(limits)
    p, v, a = random_states(rng, limits, worlds)
    ok = ref.is_feasible(p, v, a, lim, dt)
    finite = np.isfinite(lim.p_min)
    rest_p = np.where(finite, 0.5 * (np.where(finite, lim.p_min, 0.0) + np.where(finite, lim.p_max, 0.0)), 0.0)
    p = np.where(ok, p, rest_p)
    v = np.where(ok, v, 0.0)
    a = np.where(ok, a, 0.0)
    return p, v, a


def normalised_excess(p, v, a, a1, limits: JointLimits, dt: float):
    """Per step, the largest normalised |p|, |v|, |a|, |j| minus 1, in continuous time inside the step."""
    lim = ref.Limits1D.from_joint_limits(limits)
    p_lo, p_hi, v_lo, v_hi = ref.step_extremes(p, v, a, a1, dt)

    def excess(lo, hi, lim_lo, lim_hi):
        mid, half = 0.5 * (lim_lo + lim_hi), 0.5 * (lim_hi - lim_lo)
        return np.maximum((hi - mid) / half, (mid - lo) / half) - 1.0

    finite = np.isfinite(lim.p_min)
    with np.errstate(invalid="ignore"):
        ep = np.where(finite, excess(p_lo, p_hi, np.where(finite, lim.p_min, -1.0),
                                     np.where(finite, lim.p_max, 1.0)), -1.0)
    ev = excess(v_lo, v_hi, lim.v_min, lim.v_max)
    ea = excess(np.minimum(a, a1), np.maximum(a, a1), lim.a_min, lim.a_max)
    jerk = (a1 - a) / dt
    ej = excess(jerk, jerk, lim.j_min, lim.j_max)
    return dict(position=ep, velocity=ev, acceleration=ea, jerk=ej)
