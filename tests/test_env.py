"""Environments: batched reach and velocity tasks, the PettingZoo view, rsl-rl PPO."""

import contextlib
import io

import numpy as np
import pytest
import torch

from benchmark.agents import RandomPolicy, make_policy
from benchmark.envs import make_env


def _run(env, policy, steps):
    obs = env.reset()
    for _ in range(steps):
        obs, reward, term, trunc, info = env.step(policy(obs))
        assert np.isfinite(reward.numpy()).all()
    return env.finished


@pytest.mark.parametrize("name, targets", [("one_iiwa", "single"), ("two_iiwas", "alternating"),
                                           ("three_iiwas", "simultaneous"), ("armar6", "simultaneous")])
def test_reach_env_shapes_and_episodes(name, targets):
    env = make_env(name, targets=targets, shield="kinematic", num_worlds=4, seed=1, episode_seconds=1.0)
    obs = env.reset()
    k = env.num_arms if targets == "simultaneous" else 1
    assert obs.shape == (4, 3 * env.num_actions + 6 * k) == (4, env.observation_size)
    episodes = _run(env, make_policy("random", env), 12)
    assert len(episodes) >= 4  # every world finished at least once (time-out after 10 steps)
    e = episodes[0]
    assert len(e.targets_per_second_per_arm) == env.num_arms
    assert set(e.collision) == {"self", "static", "moving"}
    assert 0.0 <= e.adjustment_rate <= 1.0 and e.real_time_ratio > 0.0


def test_finished_episodes_come_as_arrays_with_per_episode_views():
    """info["episodes"] holds one row per world that finished in the step; its Episode views agree with it."""
    env = make_env("one_iiwa", shield="braking", num_worlds=5, seed=3, episode_seconds=0.5)
    env.reset()
    rng = np.random.default_rng(0)
    for step in range(1, 6):
        _, _, term, trunc, info = env.step(rng.uniform(-1, 1, (5, 7)).astype(np.float32))
        ended = np.nonzero(term.numpy() | trunc.numpy())[0]
        batch = info["episodes"]
        np.testing.assert_array_equal(batch.world, ended)
    assert len(batch) == 5 and np.all(batch.seconds == 0.5)  # every world times out at its 5th step
    assert not batch.any_collision.any() and np.isnan(batch.time_until_collision).all()
    views = list(batch)
    assert [e.world for e in views] == list(range(5))
    np.testing.assert_allclose([e.targets_per_second for e in views], batch.targets_per_second)
    np.testing.assert_allclose([e.adjustment_rate for e in views], batch.adjustment_rate)
    assert views[-1] == batch[-1] and env.finished[-5:] == views


def test_a_collision_ends_the_episode_and_dates_it():
    """Without collision checks a random agent collides; such an episode ends at the step of its first
    collision, so its time until collision is its length; episodes that time out have none."""
    env = make_env("one_iiwa", shield="kinematic", num_worlds=8, seed=4, episode_seconds=3.0)
    env.reset()
    rng = np.random.default_rng(1)
    for _ in range(60):
        env.step(rng.uniform(-1, 1, (8, 7)).astype(np.float32))
    collided = [any(e.collision.values()) for e in env.finished]
    assert any(collided)
    for e, hit in zip(env.finished, collided):
        if hit:
            assert e.time_until_collision == e.seconds
        else:
            assert e.time_until_collision is None and e.seconds == 3.0


def test_targets_sit_where_a_collision_free_pose_puts_a_tip():
    env = make_env("two_iiwas", targets="simultaneous", num_worlds=3, seed=2)
    tips = env.scene.tip_positions(env.goal_q[:, 0]).numpy()[:, 0]
    np.testing.assert_allclose(tips[:, 0], env.target.numpy()[:, 0], atol=1e-5)
    d = env.scene.distances(env.goal_q[:, 0]).numpy()
    assert np.all(d["self"] >= 0.05 - 1e-6) and np.all(d["static"] >= 0.10 - 1e-6)


def test_scripted_reach_reaches_targets_and_reward_follows_progress():
    env = make_env("one_iiwa", shield="braking", num_worlds=8, seed=3, episode_seconds=8.0)
    episodes = _run(env, make_policy("scripted_reach", env), 81)
    tps = np.mean([e.targets_per_second for e in episodes])
    print(f"\nscripted_reach with the braking shield: {tps:.2f} targets per second")
    assert tps > 0.1
    assert not any(any(e.collision.values()) for e in episodes)
    assert np.mean([e.reward for e in episodes]) > 0.5  # eq. 4.10 sums to about 1 per reached target


def test_shields_change_what_happens():
    kin = _run(make_env("one_iiwa", shield="kinematic", num_worlds=16, seed=4, episode_seconds=3.0),
               RandomPolicy(7), 31)
    brk = _run(make_env("one_iiwa", shield="braking", num_worlds=16, seed=4, episode_seconds=3.0),
               RandomPolicy(7), 31)
    none = _run(make_env("one_iiwa", shield="none", num_worlds=16, seed=4, episode_seconds=3.0),
                RandomPolicy(7), 31)
    collided = lambda eps: np.mean([any(e.collision.values()) for e in eps])  # noqa: E731
    assert collided(brk) == 0.0 and collided(kin) > 0.3
    assert max(e.kinematic_violation_rate for e in kin + brk) == 0.0
    assert np.mean([e.kinematic_violation_rate for e in none]) > 0.1
    assert np.mean([e.adjustment_rate for e in brk]) > 0.0


def test_velocity_task_and_penalties():
    env = make_env("one_iiwa", task="velocity", shield="none", penalty="hard", num_worlds=8, seed=5,
                          episode_seconds=2.0)
    obs = env.reset()
    assert obs.shape == (8, 21)
    rewards = []
    for _ in range(20):
        obs, reward, term, trunc, info = env.step(np.ones((8, 7), np.float32))  # accelerate without limits
        rewards.append(reward.numpy().copy())
    assert np.min(rewards[-1]) == 0.0  # limits violated: hard penalty zeroes the reward
    kin = make_env("one_iiwa", task="velocity", shield="kinematic", num_worlds=8, seed=5)
    kin.reset()
    for _ in range(20):
        _, reward, _, _, _ = kin.step(np.ones((8, 7), np.float32))
    assert np.all(reward.numpy() >= 0.0)


def test_unknown_names_list_the_valid_ones():
    with pytest.raises(ValueError, match="unknown shield 'magic'; valid shields: none, kinematic, qp, braking, learned_backup, risk, penalty_soft, penalty_hard"):
        make_env("one_iiwa", shield="magic")
    with pytest.raises(ValueError, match="unknown task 'dance'"):
        make_env("one_iiwa", task="dance")
    with pytest.raises(ValueError, match="unknown targets 'all'"):
        make_env("one_iiwa", targets="all")
    env = make_env("one_iiwa")
    with pytest.raises(ValueError, match="unknown policy 'genius'"):
        make_policy("genius", env)
    with pytest.raises(ValueError, match=r"action: expected shape"):
        env.step(np.zeros((1, 6), np.float32))


def test_same_seed_same_episodes():
    runs = []
    for _ in range(2):
        env = make_env("two_iiwas", shield="braking", num_worlds=4, seed=6, episode_seconds=2.0)
        rng = np.random.default_rng(0)
        env.reset()
        for _ in range(25):
            env.step(rng.uniform(-1, 1, (4, 14)).astype(np.float32))
        runs.append([(e.reward, e.closest_distance, e.adjustment_rate) for e in env.finished])
    assert runs[0] == runs[1]


def test_dynamic_fidelity_env_measures_torques():
    env = make_env("one_iiwa", shield="braking", num_worlds=2, seed=7, fidelity="dynamic",
                          episode_seconds=1.0)
    episodes = _run(env, make_policy("random", env), 11)
    assert episodes and all(isinstance(e.torque_violation, bool) for e in episodes)
    assert not any(any(e.collision.values()) for e in episodes)


def test_pettingzoo_parallel_api():
    from pettingzoo.test import parallel_api_test

    from benchmark.envs.parallel import make_parallel_env

    for scene, options in (("two_iiwas", {}), ("human", {}), ("three_iiwas", {"single_agent": True})):
        env = make_parallel_env(scene, episode_seconds=1.0, **options)
        parallel_api_test(env, num_cycles=25)
    assert make_parallel_env("human").possible_agents == ["iiwa_0", "human"]
    assert make_parallel_env("three_iiwas", single_agent=True).possible_agents == ["robots"]


def test_rsl_rl_ppo_learns_velocity_maximisation():
    from rsl_rl.runners import OnPolicyRunner

    from benchmark.envs.rsl import RslVecEnv
    from benchmark.training import TrainConfig

    torch.manual_seed(0)
    env = make_env("one_iiwa", task="velocity", shield="kinematic", num_worlds=64, seed=0,
                          episode_seconds=5.0)
    venv = RslVecEnv(env)
    with contextlib.redirect_stdout(io.StringIO()):
        runner = OnPolicyRunner(venv, TrainConfig(env=env.config).ppo(), log_dir=None, device="cpu")
    curve = []
    for _ in range(15):
        with contextlib.redirect_stdout(io.StringIO()):
            runner.learn(1)
        curve.append(venv.pop_mean_reward())
    print(f"\nPPO on velocity maximisation, mean step reward per iteration: {np.round(curve, 3)}")
    assert np.mean(curve[-3:]) > np.mean(curve[:3]) + 0.05
