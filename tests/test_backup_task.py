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
