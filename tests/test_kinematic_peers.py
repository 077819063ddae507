"""The kinematic shield against its peers: klimits (the thesis' own implementation) and ruckig (time-optimal)."""

import numpy as np
import pytest

import robots
from shields.kinematic import KinematicShield
from shields.kinematic import reference as ref
from benchmark.perf.kinematic_cases import random_states

klimits = pytest.importorskip("klimits")
ruckig = pytest.importorskip("ruckig")


def _klimits_for(limits, dt):
    pairs = lambda lo, hi: np.stack([lo, hi], axis=1).tolist()  # noqa: E731
    return klimits.PosVelJerkLimitation(
        time_step=dt, pos_limits=pairs(limits.position_min, limits.position_max),
        vel_limits=pairs(limits.velocity_min, limits.velocity_max),
        acc_limits=pairs(limits.acceleration_min, limits.acceleration_max),
        jerk_limits=pairs(limits.jerk_min, limits.jerk_max),
        acceleration_after_max_vel_limit_factor=0.0001, normalize_acc_range=False, num_threads=1)


@pytest.mark.parametrize("dt", [0.05, 0.1])
def test_range_at_least_as_wide_as_klimits_in_most_states(dt):
    rng = np.random.default_rng(11)
    shield = KinematicShield(robots.joint_limits("iiwa7"), dt, dtype=np.float64)
    limits = shield.limits
    p, v, a = random_states(rng, limits, 1500)
    lo, hi = shield.bounds(p, v, a)
    ours_ok = shield.info["last_status"] == 0
    peer = _klimits_for(limits, dt)
    k_lo, k_hi = np.empty_like(p), np.empty_like(p)
    for w in range(p.shape[0]):
        rng_k, _ = peer.calculate_valid_acceleration_range(p[w], v[w], a[w], time_step_counter=0)
        k_lo[w], k_hi[w] = np.asarray(rng_k).T
    both = ours_ok & (k_hi >= k_lo)
    span = limits.acceleration_max - limits.acceleration_min
    ours, theirs = (hi - lo) / span, (k_hi - k_lo) / span
    # "as wide" within 1e-4 of the acceleration range: near v_max klimits' range is larger by ~1e-5 (it lets v_max
    # be approached with a small residual acceleration; ours lands on v_max with a = 0 exactly at a step)
    at_least = np.mean(ours[both] >= theirs[both] - 1e-4)
    strictly = np.mean(ours[both] >= theirs[both] - 1e-9)
    wider = np.mean(ours[both] > theirs[both] + 1e-4)
    narrower_1pct = np.mean(ours[both] < theirs[both] - 0.01)
    print(f"\ndt {dt}: {both.sum()} states; ours at least as wide (1e-4 of the range) in {at_least:.1%} "
          f"(1e-9: {strictly:.1%}), wider in {wider:.1%}, narrower by more than 1 % of the range in "
          f"{narrower_1pct:.1%}; mean width ratio {np.mean(ours[both] / np.maximum(theirs[both], 1e-12)):.4f}")
    assert both.mean() > 0.8
    assert at_least > 0.85  # measured 94 % at dt 0.1 (the rest: fast states close to a position limit)
    # and ours never allows a step that leaves the limits: endpoints and interior points lead to safe states
    lim = ref.Limits1D.from_joint_limits(limits)
    for frac in (0.0, 0.37, 1.0):
        a1 = lo + frac * (hi - lo)
        assert np.all(ref.next_state_violation(p, v, a, a1, lim, dt)[ours_ok] <= 1e-9)


def test_klimits_trajectories_versus_ours():
    """Random actions through both mappings; ours stays within 1e-12 (normalised), klimits is reported."""
    dt = 0.1
    rng = np.random.default_rng(12)
    shield = KinematicShield(robots.joint_limits("iiwa7"), dt, dtype=np.float64)
    limits = shield.limits
    lim = ref.Limits1D.from_joint_limits(limits)
    peer = _klimits_for(limits, dt)
    worst = {"ours": -np.inf, "klimits": -np.inf}
    for name in worst:
        p, v, a = np.zeros(7), np.zeros(7), np.zeros(7)
        for k in range(1500):
            action = rng.choice([-1.0, 1.0], 7) if k % 50 < 25 else rng.uniform(-1, 1, 7)
            if name == "ours":
                a1 = shield.next_acceleration(action, p, v, a)
            else:
                rng_k, _ = peer.calculate_valid_acceleration_range(p, v, a, time_step_counter=k)
                lo, hi = np.asarray(rng_k).T
                a1 = ref.map_action(action, lo, hi)
            p_lo, p_hi, v_lo, v_hi = ref.step_extremes(p, v, a, a1, dt)
            excess = max(np.max((p_hi - lim.p_max) / lim.p_max), np.max((lim.p_min - p_lo) / lim.p_max),
                         np.max((v_hi - lim.v_max) / lim.v_max), np.max((lim.v_min - v_lo) / lim.v_max))
            worst[name] = max(worst[name], excess)
            p, v, a = ref.step(p, v, a, a1, dt)
    print(f"\nworst normalised limit excess over 1500 steps x 7 joints: ours {worst['ours']:.2e}, "
          f"klimits {worst['klimits']:.2e}")
    assert worst["ours"] <= 1e-12


def _ruckig_durations(p0, limits):
    n = len(p0)
    otg, inp = ruckig.Ruckig(n), ruckig.InputParameter(n)
    inp.current_position, inp.current_velocity, inp.current_acceleration = list(p0), [0.0] * n, [0.0] * n
    inp.target_position, inp.target_velocity, inp.target_acceleration = \
        list(limits.position_max), [0.0] * n, [0.0] * n
    inp.max_velocity, inp.min_velocity = list(limits.velocity_max), list(limits.velocity_min)
    inp.max_acceleration, inp.min_acceleration = list(limits.acceleration_max), list(limits.acceleration_min)
    inp.max_jerk = list(limits.jerk_max)
    inp.synchronization = ruckig.Synchronization.No  # each joint's own time-optimal duration
    trajectory = ruckig.Trajectory(n)
    assert otg.calculate(inp, trajectory) in (ruckig.Result.Working, ruckig.Result.Finished)
    return np.asarray(trajectory.independent_min_durations)


@pytest.mark.parametrize("dt", [0.005, 0.05, 0.1])
@pytest.mark.parametrize("start", [0.0, 0.8, 0.95])
def test_upper_trajectory_is_close_to_time_optimal(dt, start):
    """From rest, action = 1 reaches p_max and stops there within 2 steps of ruckig's time-optimal duration."""
    shield = KinematicShield(robots.joint_limits("iiwa7"), dt, dtype=np.float64)
    lim = ref.Limits1D.from_joint_limits(shield.limits)
    p0 = lim.p_min + start * (lim.p_max - lim.p_min)
    p, v, a = p0.copy(), np.zeros(7), np.zeros(7)
    arrived = np.full(7, -1)
    for k in range(1, int(5.0 / dt)):
        p, v, a = shield.step(p, v, a, shield.next_acceleration(np.ones(7), p, v, a))
        at_target = (np.abs(p - lim.p_max) < 1e-9) & (np.abs(v) < 1e-9) & (np.abs(a) < 1e-9)
        arrived = np.where(at_target & (arrived < 0), k, arrived)
        assert np.all(p <= lim.p_max + 1e-12)
        if (arrived > 0).all():
            break
    optimal = _ruckig_durations(p0, shield.limits)
    extra = arrived - optimal / dt
    print(f"\ndt {dt}, start {start}: steps beyond ruckig's optimum per joint {np.round(extra, 2)}")
    assert (arrived > 0).all()
    assert np.all(extra > -1e-9) and np.all(extra <= 2.0)
