"""Checks fail closed: every unchecked or non-finite quantity counts as unsafe or is refused with a clear error;
resets produce states that every check of the run accepts; the judge sees what the drives asked for."""

import types

import numpy as np
import pytest
import torch
import warp as wp

import scenes
from benchmark.agents import RandomPolicy
from benchmark.envs import make_env
from scenes.arrays import torch_device_matches
from shields.braking import BrakingShield


def test_a_nan_pose_is_a_collision_not_far_away():
    scene = scenes.make("one_iiwa", num_worlds=2, fidelity="kinematic")
    q = np.zeros((2, 7), np.float32)
    q[1, 3] = np.nan
    d = scene.distances(q).numpy()
    assert d["self"][0, 0] > 0 and d["static"][0, 0] > 0
    assert d["self"][1, 0] < 0 and d["static"][1, 0] < 0


def test_the_braking_shield_refuses_non_finite_or_moving_starts():
    scene = scenes.make("one_iiwa", num_worlds=2, fidelity="kinematic")
    shield = BrakingShield(scene)
    q = scene.sample_poses().numpy()
    qd = np.zeros((2, 7), np.float32)
    qd[1, 2] = np.nan
    with pytest.raises(ValueError, match="reset: world 1 does not start at rest"):
        shield.reset(q, qd)
    bad = q.copy()
    bad[0, 0] = np.nan
    with pytest.raises(ValueError, match="reset: world 0 cannot start: its pose is not finite"):
        shield.reset(bad)
    assert shield.accepts_start(bad).tolist() == [False, True]


def test_a_nan_action_is_never_executed_by_the_braking_shield():
    scene = scenes.make("one_iiwa", num_worlds=2, fidelity="kinematic")
    shield = BrakingShield(scene)
    q = scene.sample_poses()
    qd, qdd = wp.zeros_like(q), wp.zeros_like(q)
    action = np.zeros((2, 7), np.float32)
    action[0, 4] = np.nan
    decision = shield.filter((q, qd, qdd), wp.array(action))
    assert np.isfinite(decision.qdd_next.numpy()).all()


def test_the_torque_check_cannot_be_switched_off_by_zero_samples():
    scene = scenes.make("one_iiwa", fidelity="kinematic")
    with pytest.raises(ValueError, match="torque_checks_per_step: invalid value 0"):
        BrakingShield(scene, torque_check=True, torque_checks_per_step=0)
    with pytest.raises(ValueError, match="torque_check: expected True or False"):
        BrakingShield(scene, torque_check="yes")


def test_torque_limits_no_pose_can_stand_within_are_refused():
    """ARMAR-6's torso needs about 0.59 of its limit to hold the upper body in every pose."""
    scene = scenes.make("armar6", fidelity="kinematic")
    with pytest.raises(ValueError, match=r"cannot stand still within it .*joint armar6/torso_joint needs at least"
                                         r" 0\.5"):
        BrakingShield(scene, torque_check=True, torque_scale=0.5)
    BrakingShield(scene, torque_check=True, torque_scale=0.7)  # feasible: no error


def test_more_pose_rows_than_worlds_in_a_moving_scene_is_an_error():
    for name in ("human", "space"):
        scene = scenes.make(name, num_worlds=2, fidelity="kinematic")
        scene.moving.reset()
        q = np.zeros((5, scene.num_joints), np.float32)
        with pytest.raises(ValueError, match="5 rows of poses, but the"):
            scene.distances(q)
        scene.distances(q, include_moving=False)  # without the obstacles any number of rows is fine


def test_a_tensor_on_another_gpu_is_not_on_this_one():
    cuda0 = types.SimpleNamespace(is_cuda=True, ordinal=0)
    cpu = types.SimpleNamespace(is_cuda=False, ordinal=-1)
    assert torch_device_matches(torch.device("cuda:0"), cuda0)
    assert not torch_device_matches(torch.device("cuda:1"), cuda0)
    assert not torch_device_matches(torch.device("cpu"), cuda0)
    assert torch_device_matches(torch.device("cpu"), cpu) and not torch_device_matches(torch.device("cuda:0"), cpu)


@pytest.mark.parametrize("name", ["space", "ball", "human"])
def test_resets_with_moving_obstacles_pass_every_check(name):
    """Short episodes, many resets: every start keeps the sampling margins to the moving obstacles where they
    are at the reset, and the braking shield's start check (moving obstacles included) accepts it."""
    env = make_env(name, shield="braking", num_worlds=16, seed=5, episode_seconds=0.2)
    env.reset()
    policy = RandomPolicy(env.num_actions, 5)
    for _ in range(6):  # three rounds of resets of every world
        obs, _, _, _, info = env.step(policy(env.observe()))
        assert env.shield.accepts_start(env.q).all()
        d = env.scene.distances(env.q).numpy()
        fresh = env.steps.numpy() == 0
        assert np.all(d["moving"][fresh, 0] >= 0.01 + 0.09 - 1e-5)


def test_the_judge_counts_the_torque_the_drives_ask_for():
    """Unshielded bang-bang actions on ARMAR-6 under dynamic fidelity saturate the drives: the torque-violation
    metric (what the drives asked for, not what they could apply) sees it, and the saturation rate says how
    often; every episode that saturated is one that violated."""
    env = make_env("armar6", shield="none", num_worlds=2, seed=1, fidelity="dynamic", episode_seconds=1.0)
    env.reset()
    rng = np.random.default_rng(0)
    episodes = []
    for _ in range(10):
        _, _, _, _, info = env.step(np.sign(rng.uniform(-1, 1, (2, env.num_actions))).astype(np.float32))
        episodes += list(info["episodes"])
    assert any(e.torque_violation for e in episodes)
    assert all(e.torque_violation == (e.torque_saturation_rate > 0) for e in episodes)
    calm = make_env("one_iiwa", shield="kinematic", num_worlds=2, seed=1, fidelity="dynamic", episode_seconds=0.3)
    calm.reset()
    for _ in range(3):
        _, _, _, _, info = calm.step(np.zeros((2, 7), np.float32))
    assert all(not e.torque_violation and e.torque_saturation_rate == 0.0 for e in info["episodes"])


def test_dynamic_fidelity_follows_the_environments_dt():
    env = make_env("one_iiwa", shield="kinematic", num_worlds=2, seed=3, fidelity="dynamic", dt=0.05,
                   episode_seconds=1.0)
    assert env.scene.tracker.dt == 0.05 and env.scene.tracker.substep_dt == pytest.approx(0.05 / 24)
    env.reset()
    rng = np.random.default_rng(3)
    for _ in range(10):
        env.step(rng.uniform(-0.3, 0.3, (2, 7)).astype(np.float32))
    actual = env.scene.tracker.state.joint_q.numpy().reshape(2, 7)
    np.testing.assert_allclose(actual, env.q.numpy(), atol=2e-3)  # the actual robot follows its setpoints
    with pytest.raises(ValueError, match="does not match the config"):
        from benchmark.envs import BatchedEnv, EnvConfig

        BatchedEnv(EnvConfig(scene="one_iiwa", fidelity="dynamic", dt=0.1), scene=env.scene)
