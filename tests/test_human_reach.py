"""The trained human (section 4.6): its reaching task, its training environment, the committed policy, and the
human agent of the human scene that runs it."""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

from benchmark.agents.human import HUMAN_POLICIES, TRAINED_POLICY, HumanReachAgent
from benchmark.agents.human_task import OBSERVATION_SIZE, REACH_BONUS, HumanReachTask
from benchmark.envs.human_reach import HumanReachEnv


def _set(arr: wp.array, values):
    wp.copy(arr, wp.array(np.asarray(values, dtype=arr.numpy().dtype), dtype=arr.dtype, device=arr.device))


def test_tips_and_reward_on_a_hand_computed_case():
    task = HumanReachTask(1, 0.1)
    q = np.zeros((1, 8), np.float32)
    q[0, 3] = np.pi / 2  # left elbow flexed 90 deg: forearm horizontal, forward
    q_wp = wp.array(q)
    # shoulder 1.42 m above the floor, 0.21 m to the left; upper arm 0.30 m down; forearm and hand 0.35 m forward
    left, right = task.tips(q_wp).numpy()[0]
    assert left == pytest.approx([0.35, 0.21, 1.12], abs=1e-5)
    assert right == pytest.approx([0.0, -0.21, 0.77], abs=1e-5)
    _set(task.arm, [0])
    _set(task.target, [[0.35, 0.21, 1.12 + 0.3]])  # 0.3 m above the left tip
    _set(task.d_prev, [0.4])
    _set(task.d_init, [0.5])
    task.need.zero_()
    r = task.progress(q_wp).numpy()[0]  # eq. 4.10: (d_prev - d) / d_init
    assert r == pytest.approx((0.4 - 0.3) / 0.5, abs=1e-5)
    assert task.need.numpy()[0] == 0 and task.counters()["reached"] == 0
    _set(task.target, [[0.35, 0.21, 1.12 + 0.05]])  # within the reach radius (6.5 cm)
    r = task.progress(q_wp).numpy()[0]
    assert r == pytest.approx((0.3 - 0.05) / 0.5 + REACH_BONUS, abs=1e-5)
    assert task.need.numpy()[0] == 1
    assert task.counters() == {"reached": 1, "reach_time_s": pytest.approx(0.2, abs=1e-6), "timed_out": 0}
    obs = task.observe(q_wp, q_wp, q_wp).numpy()[0]
    assert obs.shape == (OBSERVATION_SIZE,)
    assert obs[24:27] == pytest.approx([0.35, 0.21, 1.17 - 1.42], abs=1e-5)  # from the shoulders' midpoint
    assert obs[27:30] == pytest.approx([0.0, 0.0, 0.05], abs=1e-5)  # offset from the left tip
    assert list(obs[33:]) == [1.0, 0.0]


def test_targets_are_reachable_by_their_arm():
    task = HumanReachTask(200, 0.1, seed=4)
    task.new_targets(wp.zeros((200, 8), dtype=wp.float32))
    goal = task.goal_q.numpy()
    lim = task.limits
    assert np.all(goal >= lim.position_min) and np.all(goal <= lim.position_max)
    tips = task.tips(task.goal_q).numpy()
    arm = task.arm.numpy()
    assert set(arm) == {0, 1}
    target = task.target.numpy()
    np.testing.assert_allclose(tips[np.arange(200), arm], target, atol=1e-5)  # the arm's tip at its goal pose
    assert np.all(target[:, 0] > 0.0)  # in front of the human
    assert np.all(task.d_init.numpy() > 0.1)  # none starts reached


def test_the_kinematic_mapping_keeps_the_human_within_its_limits():
    env = HumanReachEnv(64, seed=2, episode_seconds=3.0)
    env.reset()
    lim = env.limits
    rng = np.random.default_rng(0)
    for _ in range(60):  # bang-bang actions, the hardest on the limits; two episodes
        env.step(np.sign(rng.uniform(-1, 1, (64, 8))).astype(np.float32))
        q, qd, qdd = env.q.numpy(), env.qd.numpy(), env.qdd.numpy()
        assert np.all(q >= lim.position_min - 1e-4) and np.all(q <= lim.position_max + 1e-4)
        assert np.all(np.abs(qd) <= lim.velocity_max + 1e-4)
        assert np.all(np.abs(qdd) <= lim.acceleration_max + 1e-3)
    assert env.episodes.numpy().min() == 3  # the reset and two time-outs


def test_the_committed_policy_reaches_targets_better_than_random():
    from benchmark.training.human import evaluate

    trained = evaluate(str(TRAINED_POLICY), worlds=32, seconds=8.0)
    random_ = evaluate("random", worlds=32, seconds=8.0)
    assert trained["targets_per_second"] > 0.5 > 10 * random_["targets_per_second"]
    assert trained["max_limit_excess"] <= 1e-4


def test_the_trained_human_moves_the_human_of_the_scene():
    import scenes

    assert HUMAN_POLICIES == ("trained", "scripted")
    scene = scenes.make("human", num_worlds=8, fidelity="kinematic", seed=1)
    body = scene.moving
    body.reset()
    agent = HumanReachAgent(body, 0.1, seed=1)  # the default: the committed trained policy
    assert agent.policy == "trained"
    agent.reset()
    lim = body.limits
    for _ in range(40):
        agent.step(0.1)
        q = body.q.numpy()
        assert np.all(q >= lim.position_min - 1e-4) and np.all(q <= lim.position_max + 1e-4)
    assert agent.task.counters()["reached"] >= 8  # about 1 target/s in each world
    assert HumanReachAgent(body, 0.1, policy="scripted").policy == "scripted"
    with pytest.raises(ValueError, match="unknown human policy"):
        HumanReachAgent(body, 0.1, policy="dancing")
    with pytest.raises(ValueError, match="trained for decisions every 0.1 s"):
        HumanReachAgent(body, 0.05)


def test_the_pettingzoo_human_observes_what_the_trained_human_sees():
    from benchmark.envs.parallel import make_parallel_env

    env = make_parallel_env("human", episode_seconds=1.0)
    obs, _ = env.reset(seed=0)
    assert obs["human"].shape == (env._env.observation_size + OBSERVATION_SIZE,)
    q0 = env._env.scene.moving.q.numpy().copy()
    env.step({"iiwa_0": np.zeros(7, np.float32)})  # no action for the human: the trained human moves it
    assert np.abs(env._env.scene.moving.q.numpy() - q0).max() > 1e-4


def test_training_writes_a_policy_the_agent_loads(tmp_path):
    import scenes
    from benchmark.training.human import HumanTrainConfig, train

    cfg = HumanTrainConfig(num_worlds=16, iterations=2, steps_per_iteration=8, hidden=(16,))
    record = train(cfg, tmp_path / "run")
    assert record["iteration"] == 1 and record["env_steps"] == 2 * 16 * 8
    scene = scenes.make("human", num_worlds=2, fidelity="kinematic")
    scene.moving.reset()
    agent = HumanReachAgent(scene.moving, 0.1, policy_path=tmp_path / "run" / "policy.pt")
    agent.reset()
    agent.step(0.1)
    with pytest.raises(ValueError, match="already holds a training run"):
        train(cfg, tmp_path / "run")
