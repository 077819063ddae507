"""The backup task's "relative" observation (`benchmark.envs.relative`, EnvConfig.backup_observation): the kernel
equals the float64 reference on fresh random capsules, the environment's block is the vectors of its own poses and
ball (the thesis' columns unchanged), and a backup policy trained with it runs in the learned-backup shield's
rollout with the forecast's obstacles at each step's start (checked against stepping it by hand)."""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

from benchmark.agents import make_policy
from benchmark.agents.backup import BackupPolicy
from benchmark.backup_study import observed_as
from benchmark.envs import EnvConfig, make_env
from benchmark.envs.forecast import make_forecast
from benchmark.envs.relative import BLOCK, relative_kernel, relative_reference, robot_capsules
from benchmark.training import TrainConfig, train


def _random_capsules(rng, W, C, M):
    p0 = rng.uniform(-1, 1, (W, C, 3))
    p1 = p0 + rng.uniform(-0.3, 0.3, (W, C, 3))
    m0 = rng.uniform(-1, 1, (W, M, 3))
    m1 = m0 + rng.uniform(-0.5, 0.5, (W, M, 3))
    m1[:, 0] = m0[:, 0]  # a ball: a capsule of length 0
    return p0, p1, rng.uniform(0.02, 0.1, C), m0, m1, rng.uniform(0.05, 0.2, (W, M))


@pytest.mark.parametrize("seed", [0, 1])
def test_kernel_equals_the_reference_on_random_capsules(seed):
    rng = np.random.default_rng(seed)
    W, C, M = 200, 6, 3
    p0, p1, radius, m0, m1, mr = _random_capsules(rng, W, C, M)
    robot = np.array([0, 2, 3, 5], np.int32)  # some capsules are not the robot's (the human's)
    f32 = lambda x, dt=wp.float32: wp.array(np.asarray(x, np.float32), dtype=dt)  # noqa: E731
    out = wp.zeros((W, 2 + 3 * len(robot)), dtype=wp.float32)
    wp.launch(relative_kernel, dim=(W, len(robot)),
              inputs=[f32(p0, wp.vec3), f32(p1, wp.vec3), f32(radius), wp.array(robot, dtype=wp.int32),
                      f32(m0[:, None], wp.vec3), f32(m1[:, None], wp.vec3), f32(mr[:, None]), 0, 2], outputs=[out])
    got = out.numpy()
    assert np.all(got[:, :2] == 0)  # nothing written before the offset
    ref = relative_reference(p0.astype(np.float32), p1.astype(np.float32), radius.astype(np.float32), robot,
                             m0.astype(np.float32), m1.astype(np.float32), mr.astype(np.float32))
    np.testing.assert_allclose(got[:, 2:], ref, rtol=0, atol=2e-6)
    # the case exercises the choice of the nearest obstacle: against each obstacle alone the vectors differ, and the
    # kernel's are those of different obstacles for different capsules
    alone = [relative_reference(p0, p1, radius, robot, m0[:, m:m + 1], m1[:, m:m + 1], mr[:, m:m + 1])
             for m in range(M)]
    chosen = np.stack([np.all(np.isclose(got[:, 2:].reshape(W, -1, 3), a.reshape(W, -1, 3), atol=1e-5), axis=2)
                       for a in alone])  # (M, W, R): which obstacle's vector each entry is
    assert chosen.any(axis=0).all() and all(chosen[m].any() for m in range(M))


@pytest.fixture(scope="module")
def relative_backup(tmp_path_factory):
    """A ball backup trained with the relative observation, briefly (its quality does not matter here)."""
    cfg = TrainConfig(env=EnvConfig(scene="ball", task="backup", shield="kinematic", num_worlds=16, seed=1,
                                    episode_seconds=2.0, judge_samples=3, backup_observation="relative"),
                      steps_per_iteration=8, iterations=1)
    return train(cfg, tmp_path_factory.mktemp("relative") / "run").policy


def test_the_environment_adds_the_vectors_of_its_own_poses_and_ball():
    fields = dict(task="backup", shield="kinematic", num_worlds=16, seed=3, episode_seconds=2.0, judge_samples=3)
    env = make_env("ball", backup_observation="relative", **fields)
    thesis = make_env("ball", **fields)
    R = len(robot_capsules(env.scene))
    assert env.observation_layout["blocks"][-1] == (BLOCK, 3 * R) and R == 8
    assert env.observation_size == thesis.observation_size + 3 * R
    rng = np.random.default_rng(0)
    for _ in range(4):
        obs = env.observe().numpy()
        np.testing.assert_array_equal(obs[:, :thesis.observation_size], thesis.observe().numpy())
        p0, p1 = (x.numpy()[:, 0] for x in env.scene.capsule_positions(env.state.q, include_moving=False))
        m0, m1, mr = (x.numpy()[:, 0] for x in env.scene.moving.rigid_capsules_now(1))
        ref = relative_reference(p0, p1, env.scene.capsules.radius, robot_capsules(env.scene), m0, m1, mr)
        np.testing.assert_allclose(obs[:, thesis.observation_size:], ref, rtol=0, atol=2e-6)
        action = rng.uniform(-1, 1, (16, env.num_actions)).astype(np.float32)
        env.step(wp.array(action))
        thesis.step(wp.array(action))


def test_bad_settings_are_clear_errors(relative_backup):
    with pytest.raises(ValueError, match="unknown backup_observation"):
        EnvConfig(scene="ball", task="backup", backup_observation="links")
    with pytest.raises(ValueError, match="only the backup task"):
        EnvConfig(scene="ball", task="reach", backup_observation="relative")
    with pytest.raises(ValueError, match="scene 'human' has none"):
        EnvConfig(scene="human", task="backup", backup_observation="relative")
    thesis = make_env("ball", task="backup", shield="kinematic", num_worlds=2, episode_seconds=2.0)
    with pytest.raises(ValueError, match="observation blocks"):
        make_policy(f"ppo:{relative_backup}", thesis)
    with pytest.raises(ValueError, match="inference='torch'"):
        BackupPolicy(relative_backup, thesis.scene, inference="warp")
    with pytest.raises(ValueError, match="rollout='loop'"):
        make_env("ball", shield="learned_backup", num_worlds=2,
                 shield_options={"policy": str(relative_backup), "rollout": "fused"})
    assert observed_as(f"ppo:{relative_backup}") == {"backup_observation": "relative"}
    assert observed_as("random") == {}


def test_the_policy_observes_as_its_environment(relative_backup):
    env = make_env("ball", task="backup", shield="kinematic", num_worlds=8, seed=5, episode_seconds=2.0,
                   backup_observation="relative")
    policy = BackupPolicy(relative_backup, env.scene)
    rng = np.random.default_rng(1)
    for _ in range(3):
        s = env.state
        np.testing.assert_array_equal(policy.observe(s.q, s.qd, s.qdd, env.scene.moving.observation()).numpy(),
                                      env.observe().numpy())
        env.step(wp.array(rng.uniform(-1, 1, (8, env.num_actions)).astype(np.float32)))


def test_rollout_equals_the_relative_policy_stepped_by_hand(relative_backup):
    """The shield's rollout asks the policy with the forecast's ball at each backup step's start (check i n - 1);
    by hand, world by world, with that check's capsules: the same poses. (A wrong check index moves the ball by up
    to a step's flight, which changes the actions.)"""
    env = make_env("ball", shield="learned_backup", num_worlds=8, seed=4, episode_seconds=30.0,
                   shield_options={"policy": str(relative_backup), "horizon": 4})
    shield, rng = env.shield, np.random.default_rng(0)
    for _ in range(3):
        env.step(rng.uniform(-1, 1, (env.num_worlds, env.num_actions)).astype(np.float32))
    cfg = shield.config
    shield.forecast = make_forecast(env, cfg.horizon + 1, cfg.samples, True)
    s = env.state
    action = wp.array(rng.uniform(-1, 1, (env.num_worlds, env.num_actions)).astype(np.float32), device=env.device)
    poses = shield.rollout((s.q, s.qd, s.qdd), action)["poses"].numpy()
    policy = BackupPolicy(relative_backup, env.scene)
    kin, f, n = shield.kinematic, shield.forecast, cfg.samples
    obs, caps = f.observations.numpy(), [x.numpy() for x in f.capsules]
    moved = 0.0
    for w in (0, 3, 7):
        one = lambda x, dt=wp.float32: wp.array(x[w:w + 1], dtype=dt, device=env.device)  # noqa: E731
        cur = tuple(one(x.numpy()) for x in (s.q, s.qd, s.qdd))
        qdd_next = kin.next_acceleration(one(action.numpy()), *cur)
        for i in range(cfg.horizon + 1):
            if i:
                mine = tuple(one(x, dt) for x, dt in zip(caps, (wp.vec3, wp.vec3, wp.float32)))
                a = policy(*cur, one(obs[i]), capsules=mine, sample=i * n - 1)
                other = policy(*cur, one(obs[i]), capsules=mine, sample=i * n).numpy()
                moved = max(moved, np.abs(other - a.numpy()).max())
                qdd_next = kin.next_acceleration(a, *cur)
            qs = kin.interpolate(*cur, qdd_next, n)[0].numpy()[0]
            np.testing.assert_allclose(poses[w, i * n:(i + 1) * n], qs, rtol=0, atol=1e-6)
            cur = kin.step(*cur, qdd_next)
    assert moved > 1e-4  # the ball's place matters to the policy: the check above could tell the index
