"""The backup task (issue "contribution C, part 1"; thesis section 4.6.1): eq. 4.11's terms against a hand
computation, random feasible starts in motion, episodes of 20 steps that a collision ends, and clear errors for
what the task cannot do."""

from __future__ import annotations

import numpy as np
import pytest

from benchmark.envs import EnvConfig, make_env


def _backup(scene="space", worlds=32, **fields):
    return make_env(scene, task="backup", shield="kinematic", num_worlds=worlds, episode_seconds=2.0, seed=2, **fields)


@pytest.mark.parametrize("scene", ["space", "ball", "human"])
def test_reward_is_eq_4_11_at_the_step_end(scene):
    env = _backup(scene)
    rng = np.random.default_rng(0)
    for _ in range(25):  # through the end of the first episodes (20 steps) and a few collisions
        action = rng.uniform(-1, 1, (env.num_worlds, env.num_actions)).astype(np.float32)
        _, reward, term, trunc, info = env.step(action)
        d = info["distances"].distance.numpy()[:, -1, :]  # the judge's last sample: the pose at t + 1
        expected = 0.4 * (1 - np.mean(action.astype(np.float64) ** 2, axis=1))
        for c, (d_one, weight) in enumerate(((0.05, 1.0), (0.1, 1.0), (0.6, 3.0))):
            expected += weight * np.clip(d[:, c] / d_one, 0, 1) ** 2
        expected += np.where(term.numpy() == 1, -15.0, np.where(trunc.numpy() == 1, 15.0, 0.0))
        np.testing.assert_allclose(reward.numpy(), expected, rtol=1e-5, atol=1e-5)
        # a collision ends the episode
        assert np.all(term.numpy()[d.min(axis=1) < 0] == 1)
    assert env.reward_terms == ("action", "self", "static", "moving", "bonus")
    ended = env.finished
    assert any(e.seconds == pytest.approx(2.0) for e in ended)  # 20 steps of 0.1 s
    assert all(e.reward_terms["bonus"] in (-15.0, 15.0) for e in ended)


def test_an_action_that_is_not_a_number_brakes_and_is_rewarded_as_a_corner():
    """A NaN action component (a diverged policy's) brakes its joint (the mapping's fail-safe) and earns eq. 4.11's
    action term of a corner, |a| = 1: the reward stays a number, which PPO needs, and is never better for it."""
    import warp as wp

    nan, corner = (_backup("ball", worlds=4) for _ in range(2))  # twins: same seed, same starts and throws
    a_nan = np.zeros((4, nan.num_actions), np.float32)
    a_corner = a_nan.copy()
    a_nan[1, 2], a_corner[1, 2] = np.nan, 1.0
    _, reward, term, trunc, info = nan.step(wp.array(a_nan))
    corner.step(wp.array(a_corner))
    d = info["distances"].distance.numpy()[:, -1, :]
    expected = 0.4 * (1 - np.mean(a_corner.astype(np.float64) ** 2, axis=1))  # the NaN counted as |a| = 1
    for c, (d_one, weight) in enumerate(((0.05, 1.0), (0.1, 1.0), (0.6, 3.0))):
        expected += weight * np.clip(d[:, c] / d_one, 0, 1) ** 2
    expected += np.where(term.numpy() == 1, -15.0, np.where(trunc.numpy() == 1, 15.0, 0.0))
    np.testing.assert_allclose(reward.numpy(), expected, rtol=1e-5, atol=1e-5)
    # the NaN joint brakes: another acceleration than the corner's, the state stays finite
    assert np.all(np.isfinite(nan.state.q.numpy()))
    assert nan.state.qdd.numpy()[1, 2] != corner.state.qdd.numpy()[1, 2]


def test_starts_move_within_what_the_mapping_can_brake():
    env = _backup("ball", worlds=64)
    q, qd, qdd = env.q.numpy(), env.qd.numpy(), env.qdd.numpy()
    lim = env.scene.limits
    assert np.all(np.any(qd != 0, axis=1)) and np.all(np.any(qdd != 0, axis=1))
    assert np.all(qd <= lim.velocity_max + 1e-6) and np.all(qd >= lim.velocity_min - 1e-6)
    assert np.all(env.kinematic.is_feasible(q, qd, qdd))
    # the start poses keep the sampling margins to every obstacle, moving ones included
    d = env.scene.distances(env.q, include_moving=True).distance.numpy()[:, 0]
    assert d.min() > 0.01
    # the velocities differ from world to world (drawn, not a constant)
    assert np.unique(np.round(qd[:, 0], 5)).size > 32


def test_what_the_backup_task_cannot_do_is_a_clear_error():
    with pytest.raises(ValueError, match="kinematic or none shield"):
        EnvConfig(scene="space", task="backup", shield="braking")
    with pytest.raises(ValueError, match="kinematic or none shield"):
        EnvConfig(scene="space", task="backup", shield="kinematic", fidelity="dynamic")
    with pytest.raises(ValueError, match="starts in motion"):
        make_env("one_iiwa", task="backup", shield="kinematic", num_worlds=2, bookkeeping="device")
    with pytest.raises(ValueError, match="no penalty baselines"):
        make_env("space", task="backup", shield="kinematic", num_worlds=2, penalty="soft")


def test_episodes_go_on_from_where_they_ended_when_asked():
    """EnvConfig.backup_continue = 1: after 20 steps without a collision the next episode starts in the state the
    last one ended in (the robot in motion), counters cleared; after a collision, and with the default 0 always,
    a fresh random start."""
    env = _backup("human", worlds=32, backup_continue=1.0)
    fresh = _backup("human", worlds=32)
    rng = np.random.default_rng(3)
    restarts_after_collision = 0
    for _ in range(20):  # the first episodes end at step 20 (2 s), some earlier in a collision
        action = rng.uniform(-1, 1, (32, env.num_actions)).astype(np.float32)
        _, _, term, trunc, info = env.step(action)
        _, _, fresh_term, fresh_trunc, fresh_info = fresh.step(action)
        # worlds that collided start afresh, away from where they ended
        collided = term.numpy() == 1
        moved = np.abs(env.state.q.numpy() - info["judged_q"].numpy()[:, -1]).max(axis=1)
        assert np.all(moved[collided] > 1e-3)
        restarts_after_collision += int(collided.sum())
    assert restarts_after_collision > 0  # a random agent collides in some worlds within 2 s
    term, trunc = term.numpy(), trunc.numpy()
    went_on = (trunc == 1) & (term == 0)
    assert went_on.sum() >= 8  # most episodes of 2 s end without a collision
    steps = env.state.steps.numpy()
    assert np.all(steps[term == 1] == 0) and np.all(steps[went_on] == 0)  # every new episode counts from 0
    # the continuing worlds did not jump to a random start: they are where the step's judge saw them last ...
    judged = info["judged_q"].numpy()[:, -1]
    q, qd, qdd = env.state.q.numpy(), env.state.qd.numpy(), env.state.qdd.numpy()
    np.testing.assert_allclose(q[went_on], judged[went_on], atol=1e-5)
    # ... still in motion, within what the mapping can brake, with cleared sums
    assert np.all(np.any(qd[went_on] != 0, axis=1))
    assert np.all(env.kinematic.is_feasible(q, qd, qdd))
    assert np.all(env.state.reward_sum[went_on] == 0) and np.all(env.state.term_sums.numpy()[went_on] == 0)
    # the default keeps the thesis' starts: every episode that ended starts elsewhere
    ended = (fresh_trunc.numpy() == 1) | (fresh_term.numpy() == 1)
    fresh_judged = fresh_info["judged_q"].numpy()[:, -1]
    assert ended.sum() >= 8
    assert np.all(np.abs(fresh.state.q.numpy()[ended] - fresh_judged[ended]).max(axis=1) > 1e-3)
    with pytest.raises(ValueError, match="backup_continue: only the backup task"):
        EnvConfig(scene="human", task="reach", backup_continue=0.5)
    with pytest.raises(ValueError, match="share in"):
        EnvConfig(scene="human", task="backup", backup_continue=1.5)
