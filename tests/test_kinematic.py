"""The kinematic shield (thesis chapter 3): kernels against the float64 reference, and the guarantee."""

import numpy as np
import pytest
import warp as wp

import robots
from robots.spec import JointLimits
from shields.kinematic import KinematicShield
from shields.kinematic import reference as ref
from benchmark.perf.kinematic_cases import feasible_states, normalised_excess, random_limits, random_states

DTS = (0.005, 0.05, 0.1)


def _span(limits):
    return limits.acceleration_max - limits.acceleration_min


# ---------------------------------------------------------------------------------------------------------------
# Kernels against the reference
# ---------------------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("dt", DTS)
def test_float64_kernel_matches_reference(dt):
    rng = np.random.default_rng(1000 + int(dt * 1000))
    limits = random_limits(rng, 40, dt)
    p, v, a = random_states(rng, limits, 12)  # uniform in the box: safe and unsafe states alike
    shield = KinematicShield(limits, dt, dtype=np.float64)
    lo, hi = shield.bounds(p, v, a)
    r_lo, r_hi, r_safe = ref.acceleration_bounds(p, v, a, ref.Limits1D.from_joint_limits(shield.limits), dt)
    span = _span(shield.limits)
    assert 0.2 < r_safe.mean() < 1.0  # both kinds of state are exercised
    np.testing.assert_array_less(np.abs(lo - r_lo) / span, 1e-9)
    np.testing.assert_array_less(np.abs(hi - r_hi) / span, 1e-9)
    status = shield.info["last_status"]
    np.testing.assert_array_equal(status == 1, ~r_safe)
    assert np.all(lo <= hi)


@pytest.mark.parametrize("dt", DTS)
def test_float32_kernel_close_to_reference(dt):
    """Measured: within 1e-5 of the acceleration range (2026-12, CPU); asserted with margin."""
    rng = np.random.default_rng(2000 + int(dt * 1000))
    limits = random_limits(rng, 40, dt)
    p, v, a = feasible_states(rng, limits, 12, dt)
    p, v, a = (x.astype(np.float32).astype(np.float64) for x in (p, v, a))  # the same inputs for both
    shield = KinematicShield(limits, dt, dtype=np.float32)
    lo, hi = shield.bounds(p, v, a)
    r_lo, r_hi, r_safe = ref.acceleration_bounds(p, v, a, ref.Limits1D.from_joint_limits(shield.limits), dt)
    span = _span(shield.limits)
    ok = r_safe & (shield.info["last_status"] == 0)
    assert ok.mean() > 0.95
    assert np.max(np.abs(lo - r_lo)[ok] / span[np.nonzero(ok)[1]]) < 1e-4
    assert np.max(np.abs(hi - r_hi)[ok] / span[np.nonzero(ok)[1]]) < 1e-4


# ---------------------------------------------------------------------------------------------------------------
# The guarantee: any action sequence from any feasible state keeps every limit, in continuous time
# ---------------------------------------------------------------------------------------------------------------

def _policy_actions(rng, kind: np.ndarray, step: int, held: np.ndarray) -> np.ndarray:
    """Per world: 0 uniform random, 1 bang-bang with random switching, 2 alternating +-1, 3 hold +1 / -1 for
    long stretches (rides the upper or lower trajectory into the limits), 4 random with 5 % NaN-free spikes
    beyond [-1, 1] (clipped by the shield)."""
    shape = held.shape
    uniform = rng.uniform(-1.0, 1.0, shape)
    flip = rng.uniform(size=shape) < 0.2
    held[:] = np.where(flip, -held, held)
    switch_rarely = np.where(rng.uniform(size=shape) < 0.03, -held, held)
    alternating = np.full(shape, 1.0 if step % 2 == 0 else -1.0)
    spikes = uniform * np.where(rng.uniform(size=shape) < 0.05, 7.0, 1.0)
    k = kind[:, None]
    return np.select([k == 0, k == 1, k == 2, k == 3], [uniform, held, alternating, switch_rarely], spikes)


@pytest.mark.parametrize("dtype, tolerance", [(np.float64, 1e-6), (np.float32, 1e-4)])
@pytest.mark.parametrize("dt", DTS)
def test_limits_hold_forever(dt, dtype, tolerance):
    """>= 1e5 joint-steps per case: 40 random joints x 30 worlds x 90 steps."""
    rng = np.random.default_rng(3000 + int(dt * 1000) + (0 if dtype == np.float64 else 7))
    limits = random_limits(rng, 40, dt)
    worlds, steps = 30, 90
    shield = KinematicShield(limits, dt, dtype=dtype)
    p, v, a = feasible_states(rng, limits, worlds, dt)
    # a few worlds start exactly on the boundary: at rest on p_max / p_min
    lim = ref.Limits1D.from_joint_limits(shield.limits)
    finite = np.isfinite(lim.p_max)
    p[0] = np.where(finite, lim.p_max, 0.0)
    p[1] = np.where(finite, lim.p_min, 0.0)
    v[:2] = 0.0
    a[:2] = 0.0
    p, v, a = (x.astype(dtype) for x in (p, v, a))
    kind = np.arange(worlds) % 5
    held = np.where(rng.uniform(size=p.shape) < 0.5, 1.0, -1.0)
    worst = {name: -np.inf for name in ("position", "velocity", "acceleration", "jerk")}
    for k in range(steps):
        action = _policy_actions(rng, kind, k, held).astype(dtype)
        a1 = shield.next_acceleration(action, p, v, a)
        excess = normalised_excess(*(x.astype(np.float64) for x in (p, v, a, a1)), shield.limits, dt)
        for name, e in excess.items():
            worst[name] = max(worst[name], float(np.max(e)))
        p, v, a = shield.step(p, v, a, a1)
        if k % 30 == 29:  # every reached state is itself safe: a non-empty range now and forever
            assert shield.is_feasible(p, v, a).all()
    assert shield.info["unsafe_states"] == 0 and shield.info["nan_actions"] == 0
    print(f"dt {dt} {np.dtype(dtype).name}: worst normalised excess", {k: f"{e:.2e}" for k, e in worst.items()})
    for name, e in worst.items():
        assert e <= tolerance, f"{name} exceeded its limit by {e:.3g} (normalised)"
    # the test drives joints to their limits: the worst case is near 0, not far inside
    assert worst["position"] > -0.05 and worst["velocity"] > -0.05


def test_upper_trajectory_rests_at_p_max_without_oscillating():
    dt = 0.1
    limits = robots.joint_limits("iiwa7")
    shield = KinematicShield(limits, dt, dtype=np.float64)
    lim = ref.Limits1D.from_joint_limits(shield.limits)
    p, v, a = lim.p_min.copy(), np.zeros(7), np.zeros(7)
    for _ in range(60):
        p, v, a = shield.step(p, v, a, shield.next_acceleration(np.ones(7), p, v, a))
    np.testing.assert_allclose(p, lim.p_max, rtol=0, atol=1e-9)
    np.testing.assert_allclose(v, 0.0, atol=1e-9)
    np.testing.assert_allclose(a, 0.0, atol=1e-9)
    # and it cruises at v_max on the way, with a = 0 exactly at decision steps (Fig. 3.4b)
    p, v, a = lim.p_min.copy(), np.zeros(7), np.zeros(7)
    cruising = np.zeros(7, bool)
    for _ in range(15):
        p, v, a = shield.step(p, v, a, shield.next_acceleration(np.ones(7), p, v, a))
        cruising |= (np.abs(v - lim.v_max) < 1e-9) & (np.abs(a) < 1e-9)
    assert cruising.all()


# ---------------------------------------------------------------------------------------------------------------
# Bad input, fallbacks and array kinds
# ---------------------------------------------------------------------------------------------------------------

def _iiwa_shield(**kw):
    return KinematicShield(robots.joint_limits("iiwa7"), 0.1, **kw)


def test_nan_actions_brake_and_are_counted():
    shield = _iiwa_shield(dtype=np.float64)
    q = np.zeros((2, 7))
    qd = np.full((2, 7), 0.5)
    action = np.zeros((2, 7))
    action[1, 3] = np.nan
    out = shield.next_acceleration(action, q, qd, q)
    brake = shield.braking_acceleration(q, qd, q)
    assert np.isfinite(out).all()
    assert out[1, 3] == brake[1, 3] and out[1, 3] < 0  # decelerating
    assert shield.info["nan_actions"] == 1
    strict = _iiwa_shield(dtype=np.float64, strict=True)
    with pytest.raises(ValueError, match=r"NaN action in world 1, joint 'iiwa_joint_4'"):
        strict.next_acceleration(action, q, qd, q)


def test_actions_outside_range_are_clipped():
    shield = _iiwa_shield(dtype=np.float64)
    z = np.zeros((1, 7))
    np.testing.assert_array_equal(shield.next_acceleration(np.full((1, 7), 5.0), z, z, z),
                                  shield.next_acceleration(np.ones((1, 7)), z, z, z))


def test_unsafe_state_collapses_to_braking_not_nan():
    shield = _iiwa_shield(dtype=np.float64)
    lim = ref.Limits1D.from_joint_limits(shield.limits)
    # racing at v_max towards p_max from just below it: no way to stop in time
    q = (lim.p_max - 0.01)[None]
    qd = lim.v_max[None].copy()
    z = np.zeros((1, 7))
    lo, hi = shield.bounds(q, qd, z)
    brake = shield.braking_acceleration(q, qd, z)
    assert np.isfinite(lo).all() and np.isfinite(hi).all()
    np.testing.assert_array_equal(lo, brake)
    np.testing.assert_array_equal(hi, brake)
    assert shield.info["unsafe_states"] == 7
    assert not shield.is_feasible(q, qd, z)[0]
    with pytest.raises(ValueError, match=r"world 0, joint 'iiwa_joint_1' is not safe"):
        shield.check_state(q, qd, z, what="initial state")


def test_is_feasible():
    shield = _iiwa_shield(dtype=np.float64)
    lim = ref.Limits1D.from_joint_limits(shield.limits)
    z = np.zeros((3, 7))
    q = np.stack([np.zeros(7), lim.p_max, np.zeros(7)])
    qd = np.stack([np.zeros(7), np.zeros(7), 1.01 * lim.v_max])
    np.testing.assert_array_equal(shield.is_feasible(q, qd, z), [True, True, False])


def test_array_kinds_and_shapes():
    import torch

    shield = _iiwa_shield(dtype=np.float32)
    rng = np.random.default_rng(5)
    p, v, a = feasible_states(rng, shield.limits, 8, 0.1)
    p, v, a = (x.astype(np.float32) for x in (p, v, a))
    lo_np, hi_np = shield.bounds(p, v, a)
    lo_t, hi_t = shield.bounds(torch.from_numpy(p), torch.from_numpy(v), torch.from_numpy(a))
    assert isinstance(lo_t, torch.Tensor)
    np.testing.assert_array_equal(lo_t.numpy(), lo_np)
    lo_w, _ = shield.bounds(wp.array(p), wp.array(v), wp.array(a))
    assert isinstance(lo_w, wp.array)
    np.testing.assert_array_equal(lo_w.numpy(), lo_np)
    lo_1, _ = shield.bounds(p[3], v[3], a[3])
    assert lo_1.shape == (7,)
    np.testing.assert_array_equal(lo_1, lo_np[3])
    with pytest.raises(ValueError, match=r"q: expected shape \(W, 7\)"):
        shield.bounds(np.zeros((2, 6)), np.zeros((2, 6)), np.zeros((2, 6)))
    with pytest.raises(ValueError, match="qd: shape"):
        shield.bounds(np.zeros((2, 7)), np.zeros((3, 7)), np.zeros((2, 7)))


def test_step_and_interpolate_agree():
    shield = _iiwa_shield(dtype=np.float64)
    rng = np.random.default_rng(6)
    p, v, a = feasible_states(rng, shield.limits, 4, 0.1)
    a1 = shield.next_acceleration(rng.uniform(-1, 1, p.shape), p, v, a)
    q1, qd1, qdd1 = shield.step(p, v, a, a1)
    qs, qds, qdds = shield.interpolate(p, v, a, a1, 24)
    assert qs.shape == (4, 24, 7)
    np.testing.assert_allclose(qs[:, -1], q1, atol=1e-12)
    np.testing.assert_allclose(qds[:, -1], qd1, atol=1e-12)
    np.testing.assert_allclose(qdds[:, -1], qdd1, atol=1e-12)
    # constant jerk: the acceleration is linear in time
    np.testing.assert_allclose(qdds[:, 11], a + (a1 - a) * 12 / 24, atol=1e-12)
    # the constant-jerk closed forms (section 3.3)
    np.testing.assert_allclose(qd1, v + (a + a1) * 0.05)
    np.testing.assert_allclose(q1, p + v * 0.1 + (a / 3 + a1 / 6) * 0.01)


def test_bad_construction():
    limits = robots.joint_limits("iiwa7")
    with pytest.raises(ValueError, match="dt must be a positive"):
        KinematicShield(limits, 0.0)
    with pytest.raises(ValueError, match="dtype must be float32 or float64"):
        KinematicShield(limits, 0.1, dtype=np.int32)
    with pytest.raises(ValueError, match="limits must be a JointLimits"):
        KinematicShield({"velocity": 1}, 0.1)
    with pytest.raises(ValueError, match="n must be a positive integer"):
        KinematicShield(limits, 0.1).interpolate(*(np.zeros(7),) * 4, 0)


def test_continuous_joint_has_no_position_bound():
    limits = JointLimits.from_arrays(velocity=[1.0], acceleration=[10.0], jerk=[1000.0])
    shield = KinematicShield(limits, 0.1, dtype=np.float64)
    q = np.array([[1e3]])  # far from anything: a continuous joint may wind up
    v = np.array([[1.0]])
    lo, hi = shield.bounds(q, v, np.zeros((1, 1)))
    assert hi[0, 0] == pytest.approx(0.0) and lo[0, 0] == pytest.approx(-10.0)  # only the velocity limit binds
