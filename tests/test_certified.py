"""The braking shield's certified check (section 4.5; shields/certified.py): the interval bound is sound against
a dense float64 reference, the Warp kernels agree with the float64 bound, and the certified shield rejects a
step that the sampled shield lets through although the setpoints come closer than the safety distance."""

import numpy as np
import pytest
import warp as wp

import scenes
from benchmark.agents import BangBangPolicy, RandomPolicy, make_policy
from shields import certified
from shields.braking import BrakingShield, Reason

DENSE_PER_STEP = 1000  # float64 reference samples per decision step


def _rollouts(name, policy, worlds=3, decisions=(4, 9), seed=0):
    """(scene, shield, coef, intervals per rollout) of the candidate rollouts met at the given decisions of a
    sampled braking shield driven by `policy` ("random" or "bang_bang")."""
    scene = scenes.make(name, num_worlds=worlds, fidelity="kinematic", seed=seed)
    shield = BrakingShield(scene, certified=False)
    q = scene.sample_poses()
    qd, qdd = wp.zeros_like(q), wp.zeros_like(q)
    agent = (BangBangPolicy if policy == "bang_bang" else RandomPolicy)(scene.num_joints, seed)
    out = []
    for step in range(max(decisions) + 1):
        action = wp.array(agent(np.zeros((worlds, 1))))
        if step in decisions:
            cand = shield.kinematic.next_acceleration_and_bounds(action, q, qd, qdd)[0]
            roll = shield.check(q, qd, qdd, cand)
            rest = np.round(roll.braking_time.numpy() / shield.dt).astype(int)
            out.append((shield.coefficients(q, qd, qdd, cand), np.minimum(rest + 1, shield.steps)))
        decision = shield.filter((q, qd, qdd), action)
        q, qd, qdd = shield.kinematic.step(q, qd, qdd, decision.qdd_next)
    return scene, shield, out


def _items(steps_used, checks, level):
    """Every interval of every rollout at subdivision `level`: (rollout, step, num), den."""
    per = checks * 2 ** level
    counts = steps_used * per
    r = np.repeat(np.arange(len(steps_used)), counts)
    s = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    return r, s // per, s % per, per


def _dense_minimum(scene, coef64, r, k, num, den, dt, per_interval):
    """Float64 minimum over the checked self/static pairs on `per_interval` points of each interval (ends
    included), per item."""
    u = np.linspace(0.0, 1.0, per_interval)
    t = dt * ((num[:, None] + u[None, :]) / den)  # (items, n)
    rr, kk = np.repeat(r, per_interval), np.repeat(k, per_interval)
    q = certified.positions_reference(coef64, rr, kk, t.reshape(-1))
    d = certified.pair_distances_reference(scene, q)[0].min(axis=1)
    return d.reshape(len(r), per_interval).min(axis=1)


@pytest.mark.parametrize("name", ("one_iiwa", "two_iiwas", "three_iiwas", "armar6"))
@pytest.mark.parametrize("policy", ("random", "bang_bang"))
def test_bound_is_sound_against_dense_float64_reference(name, policy):
    scene, shield, rollouts = _rollouts(name, policy)
    checks, dt = shield.checks_per_step, shield.dt
    slack = []
    for coef, steps_used in rollouts:
        coef64 = coef.numpy().astype(np.float64)
        for level in (0, 3):
            r, k, num, den = _items(steps_used, checks, level)
            bound, _, mid, _, _ = certified.interval_bounds(scene, coef, r, k, num, den, dt)
            bound64, mid64 = certified.interval_bounds_reference(scene, coef64, r, k, num, den, dt)
            per_interval = int(np.ceil(DENSE_PER_STEP / den)) + 1
            dense = _dense_minimum(scene, coef64, r, k, num, den, dt, per_interval)
            # the Warp kernels agree with the float64 bound within float32 tolerance (far below the margins)
            assert np.abs(bound - bound64).max() < 5e-6
            assert np.abs(mid - mid64).max() < 5e-6
            # neither bound is ever above the true (dense) minimum of its interval
            assert (bound <= dense).all(), (level, np.min(dense - bound))
            assert (bound64 <= dense).all(), (level, np.min(dense - bound64))
            slack.append(np.min(dense - bound))
    print(f"\n{name}/{policy}: smallest dense minimum - bound {min(slack) * 100:.4f} cm")


def _find_counterexample(seed=2, worlds=64, decisions=40):
    """Seeded search: armar6, bang-bang agent, sampled braking shield. Returns the first (state, candidate,
    rollout) where the sampled check passes but the dense float64 minimum is below the safety distance."""
    scene = scenes.make("armar6", num_worlds=worlds, fidelity="kinematic", seed=seed)
    shield = BrakingShield(scene, certified=False)
    q = scene.sample_poses()
    qd, qdd = wp.zeros_like(q), wp.zeros_like(q)
    agent = BangBangPolicy(scene.num_joints, seed)
    for _ in range(decisions):
        action = wp.array(agent(np.zeros((worlds, 1))))
        cand = shield.kinematic.next_acceleration_and_bounds(action, q, qd, qdd)[0]
        roll = shield.check(q, qd, qdd, cand)
        safe = roll.safe.numpy().astype(bool)
        steps_used = np.minimum(np.round(roll.braking_time.numpy() / shield.dt).astype(int) + 1, shield.steps)
        coef = shield.coefficients(q, qd, qdd, cand)
        cert = certified.certify(scene, coef, steps_used * shield.checks_per_step, safe, shield.checks_per_step,
                                 shield.dt, shield.safety_distance, shield.certify_depth)
        for r in np.nonzero(safe & ~cert.ok)[0]:
            rr, k, num, den = _items(steps_used[r:r + 1], 1, 0)
            dense = _dense_minimum(scene, coef.numpy().astype(np.float64)[r:r + 1], rr, k, num, den, shield.dt,
                                   DENSE_PER_STEP + 1)
            if dense.min() < shield.safety_distance:
                state = tuple(x.numpy()[r:r + 1] for x in (q, qd, qdd))
                return state, cand.numpy()[r:r + 1], dense.min(), roll.min_distance.numpy()[r]
        decision = shield.filter((q, qd, qdd), action)
        q, qd, qdd = shield.kinematic.step(q, qd, qdd, decision.qdd_next)
    return None


def test_counterexample_sampled_passes_certified_rejects():
    found = _find_counterexample()
    assert found is not None, "no sampled-safe step below the safety distance found in the seeded search"
    (q, qd, qdd), cand, dense_min, sampled_min = found
    print(f"\narmar6 bang-bang: samples >= {sampled_min * 100:.3f} cm, dense minimum {dense_min * 100:.3f} cm")
    scene = scenes.make("armar6", num_worlds=1, fidelity="kinematic")
    args = [wp.array(x) for x in (q, qd, qdd, cand)]
    sampled = BrakingShield(scene, certified=False).check(*args)
    assert sampled.safe.numpy()[0] == 1 and sampled.min_distance.numpy()[0] >= 0.01
    strict = BrakingShield(scene, certified=True).check(*args)
    assert strict.safe.numpy()[0] == 0
    assert Reason(int(strict.reason.numpy()[0])) in (Reason.UNCERTIFIED, Reason.SELF, Reason.STATIC)


def test_certified_env_episode_and_config():
    from benchmark.envs import make_env

    env = make_env("armar6", shield="braking", num_worlds=2, fidelity="kinematic",
                   shield_options={"certified": True})
    obs = env.reset()
    policy = make_policy("bang_bang", env, seed=0)
    for _ in range(5):
        obs, _, _, _, info = env.step(wp.array(policy(obs.numpy())))
        assert set(np.unique(info["adjusted"].numpy())) <= {0, 1}
    assert env.shield.certified
    with pytest.raises(ValueError, match="certify_depth"):
        BrakingShield(scenes.make("one_iiwa", fidelity="kinematic"), certify_depth=-1)
    with pytest.raises(ValueError, match="certified"):
        BrakingShield(scenes.make("one_iiwa", fidelity="kinematic"), certified=1)
