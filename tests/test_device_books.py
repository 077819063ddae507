"""Device bookkeeping (issue "training": the training loop stays on the device): a step reads nothing back to the
host, the episode sums equal what the step outputs add up to, starts and targets come from the checked pose bank
(with the distances of eq. 4.10 from where the tips are), resume is exact, and moving scenes are refused."""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

from benchmark.envs import EnvConfig, make_env
from benchmark.envs.device_books import BANK_REFRESH_STEPS
from benchmark.training import TrainConfig, train


def _env(scene="one_iiwa", worlds=16, **fields):
    fields.setdefault("shield", "kinematic")
    return make_env(scene, num_worlds=worlds, bookkeeping="device", seed=3, **fields)


def _actions(env, rng):
    return rng.uniform(-1, 1, (env.num_worlds, env.num_actions)).astype(np.float32)


def test_a_step_reads_nothing_back_to_the_host(monkeypatch):
    env = _env("two_iiwas", targets="alternating", episode_seconds=0.5)
    rng = np.random.default_rng(0)
    actions = [wp.array(_actions(env, rng), device=env.device) for _ in range(BANK_REFRESH_STEPS - 2)]
    env.step(actions[0])  # the first step draws no bank (the bank of generation 0 came with the environment)
    reads = []
    original = wp.array.numpy
    monkeypatch.setattr(wp.array, "numpy", lambda self: reads.append(self.shape) or original(self))
    for a in actions[1:]:  # episodes end (5 steps each) and targets are replaced in these steps
        env.step(a)
    monkeypatch.setattr(wp.array, "numpy", original)
    assert reads == []
    env.books.pop_means()
    assert env.books.episodes_ended >= 16 * 4  # episodes of 5 steps in 22 steps


def test_episode_sums_equal_the_step_outputs_summed():
    env = _env(episode_seconds=0.6, targets="single")
    rng = np.random.default_rng(1)
    W = env.num_worlds
    reward, adjusted, steps = np.zeros(W), np.zeros(W), np.zeros(W)
    ended = {"reward": [], "adjustment_rate": [], "seconds": []}
    for _ in range(40):
        _, r, term, trunc, info = env.step(_actions(env, rng))
        reward += r.numpy()
        adjusted += info["adjusted"].numpy()
        steps += 1
        done = (term.numpy() == 1) | (trunc.numpy() == 1)
        ended["reward"] += list(reward[done])
        ended["adjustment_rate"] += list(adjusted[done] / steps[done])
        ended["seconds"] += list(steps[done] * env.dt)
        ended.setdefault("collision", []).extend(term.numpy()[done] == 1)  # the reach task ends on a collision
        reward[done], adjusted[done], steps[done] = 0, 0, 0
    means = env.books.pop_means()
    assert env.books.episodes_ended == len(ended["reward"]) > 0
    assert means["reward"] == pytest.approx(np.mean(ended["reward"]), rel=1e-4, abs=1e-6)
    assert means["adjustment_rate"] == pytest.approx(np.mean(ended["adjustment_rate"]), abs=1e-9)
    assert means["reward/progress"] == pytest.approx(means["reward"], rel=1e-4, abs=1e-6)
    assert 0 < means["collision"] == pytest.approx(np.mean(ended["collision"]))  # the kinematic shield: collisions
    assert env.books.pop_means() == {}  # read once


def test_starts_and_targets_come_from_the_checked_bank():
    env = _env("two_iiwas", targets="simultaneous", episode_seconds=0.3, shield="braking")
    books, rng = env.books, np.random.default_rng(2)
    bank_q, bank_tips = books.bank_q.numpy(), books.bank_tips.numpy()
    assert env.shield.accepts_start(books.bank_q).all()
    for _ in range(3):  # the episodes end after 3 steps: every world starts afresh from the bank
        env.step(_actions(env, rng))
    q, qd, qdd = env.q.numpy(), env.qd.numpy(), env.qdd.numpy()
    assert np.all(qd == 0) and np.all(qdd == 0)
    assert all(np.any(np.all(bank_q == row, axis=1)) for row in q)
    # simultaneous targets: target k is tip k of some bank pose, and eq. 4.10's distances start from tip k now
    target, arm = env.target.numpy(), env.state.target_arm.numpy()
    tips_now = env.scene.tip_positions(env.q).numpy()[:, 0]
    for w in range(env.num_worlds):
        for k in range(2):
            assert arm[w, k] == k
            assert np.min(np.linalg.norm(bank_tips[:, k] - target[w, k], axis=1)) < 1e-6
            d = np.linalg.norm(tips_now[w, k] - target[w, k])
            assert env.state.d_prev.numpy()[w, k] == pytest.approx(d, abs=1e-5)
            np.testing.assert_allclose(env.state.nearest.numpy()[w, k], tips_now[w, k], atol=1e-5)


def test_alternating_targets_take_the_arms_in_turn():
    env = _env("two_iiwas", targets="alternating", episode_seconds=2.0)
    env.books.reached_count.zero_()
    tips = env.scene.tip_positions(env.q).numpy()[:, 0]
    # put every world's target on the tip of its allowed arm: the next step reaches it
    arm = env.state.target_arm.numpy()[:, 0].copy()  # on the CPU .numpy() is a view
    env.state.target.assign(tips[np.arange(env.num_worlds), arm][:, None])
    env.step(np.zeros((env.num_worlds, env.num_actions), np.float32))
    new_arm = env.state.target_arm.numpy()[:, 0]
    np.testing.assert_array_equal(new_arm, (arm + 1) % 2)
    assert env.books.reached_count.numpy().sum() == env.num_worlds


def test_resume_continues_exactly():
    a = _env(targets="single", episode_seconds=0.5)
    rng = np.random.default_rng(4)
    acts = [_actions(a, rng) for _ in range(2 * BANK_REFRESH_STEPS + 5)]
    for x in acts[:BANK_REFRESH_STEPS + 3]:
        a.step(x)
    snap = a.snapshot()
    b = _env(targets="single", episode_seconds=0.5)
    b.restore(snap)
    for x in acts[BANK_REFRESH_STEPS + 3:]:
        oa, ob = a.step(x)[0].numpy(), b.step(x)[0].numpy()
        np.testing.assert_array_equal(oa, ob)
    assert a.books.pop_means() == b.books.pop_means()


def test_moving_scenes_and_goal_poses_are_refused():
    with pytest.raises(ValueError, match="moving obstacles"):
        make_env("ball", num_worlds=2, bookkeeping="device")
    with pytest.raises(ValueError, match="host bookkeeping only"):
        _env(worlds=2).goal_q
    with pytest.raises(ValueError, match="keeps no episode records"):
        _env(worlds=2).finished
    with pytest.raises(ValueError, match="unknown bookkeeping"):
        EnvConfig(scene="one_iiwa", bookkeeping="gpu")


def test_training_with_device_books_logs_episode_means(tmp_path):
    cfg = TrainConfig(env=EnvConfig(scene="one_iiwa", shield="kinematic", num_worlds=16, seed=5, episode_seconds=0.5,
                                    bookkeeping="device"), steps_per_iteration=8, iterations=2, save_every=1)
    result = train(cfg, tmp_path / "run")
    assert result.last["episodes_ended"] == 16 * 3  # 16 steps of episodes of 5 steps
    assert {"targets_per_second", "collision", "adjustment_rate", "reward", "reward/progress"} <= set(result.last)


def test_a_run_of_host_bookkeeping_resumes_with_device_bookkeeping(tmp_path):
    def cfg(bookkeeping, iterations):
        return TrainConfig(env=EnvConfig(scene="one_iiwa", shield="kinematic", num_worlds=16, seed=5,
                                         episode_seconds=0.5, bookkeeping=bookkeeping),
                           steps_per_iteration=8, iterations=iterations, save_every=1)

    train(cfg("host", 1), tmp_path / "run")
    result = train(cfg("device", 2), tmp_path / "run", resume=True)  # only where the bookkeeping runs changed
    assert result.iterations == 2 and "targets_per_second" in result.last
    with pytest.raises(ValueError, match="another env"):
        train(TrainConfig(env=EnvConfig(scene="one_iiwa", shield="kinematic", num_worlds=16, seed=5,
                                        episode_seconds=0.6), steps_per_iteration=8, iterations=3),
              tmp_path / "run", resume=True)
