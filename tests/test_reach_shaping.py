"""The reach task's reward shaping beyond eq. 4.10 (benchmark.envs.tasks.reach_shaping_kernel): a bonus per
reached target, a penalty for actions near +-1, a penalty for a braking rollout near a collision."""

import numpy as np
import pytest
import warp as wp

from benchmark.envs import EnvConfig, make_env, tasks
from benchmark.envs.config import REACH_SHAPING


def _reference(reached, action, min_distance, bonus, action_weight, braking_weight):
    """float64 NumPy reference: the terms (W, 3) in column order (zero where a weight is 0) and their sum."""
    bonus_term = bonus * reached.sum(axis=1).astype(np.float64)
    largest = np.minimum(np.abs(np.nan_to_num(action.astype(np.float64), nan=1.0)), 1.0).max(axis=1)
    x = np.clip((largest - 0.95) / 0.05, 0.0, 1.0)
    action_term = -action_weight * x ** 2
    d = min_distance.astype(np.float64)
    y = np.where(np.isnan(d), 1.0, np.clip((0.05 - np.nan_to_num(d)) / 0.05, 0.0, 1.0))
    braking_term = -braking_weight * y ** 2
    terms = np.stack([bonus_term, action_term, braking_term], axis=1)
    return terms, terms.sum(axis=1)


@pytest.mark.parametrize("weights", [(5.0, 0.4, 0.5), (2.0, 0.0, 1.0), (0.0, 0.7, 0.0)])
def test_shaping_kernel_matches_a_float64_reference_on_fresh_random_inputs(weights):
    rng = np.random.default_rng()  # fresh inputs on every run
    W, K, J = 257, 2, 17
    reached = (rng.random((W, K)) < 0.3).astype(np.int32)
    action = rng.uniform(-1.3, 1.3, (W, J)).astype(np.float32)  # beyond +-1 counts as 1 (the mapping clips)
    action[: W // 3] *= 0.9  # some worlds with no action near the bounds
    action[5:W // 3:23, 3] = np.nan  # fail closed: an action that is not a number is penalised in full
    min_distance = rng.uniform(-0.02, 0.12, W).astype(np.float32)
    min_distance[::17] = np.nan  # fail closed: a distance that is not a number is penalised in full
    base = rng.normal(size=W).astype(np.float32)  # the reward so far (eq. 4.10): the terms are added to it
    on = [w != 0 for w in weights]
    first = 1
    reward = wp.array(base, dtype=wp.float32)
    sums = wp.array(np.ones((W, first + sum(on)), np.float32), dtype=wp.float32)
    wp.launch(tasks.reach_shaping_kernel, dim=W,
              inputs=[wp.array(reached, dtype=wp.int32), wp.array(action, dtype=wp.float32),
                      wp.array(min_distance, dtype=wp.float32), *[float(w) for w in weights], first],
              outputs=[reward, sums])
    terms, total = _reference(reached, action, min_distance, *weights)
    np.testing.assert_allclose(reward.numpy(), base + total, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(sums.numpy()[:, first:], 1.0 + terms[:, on], rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(sums.numpy()[:, 0], 1.0)  # the task's own column is left alone


def test_shaped_env_names_its_terms_and_its_reward_is_their_sum():
    env = make_env("one_iiwa", shield="braking", num_worlds=8, seed=3, episode_seconds=1.0, reach_bonus=5.0,
                   action_penalty=0.4, braking_penalty=0.5)
    assert env.reward_terms == ("progress", "reach_bonus", "action_penalty", "braking_penalty")
    rng = np.random.default_rng(0)
    env.reset()
    total = np.zeros(8)
    for _ in range(6):  # within the episode (10 steps): term_sums hold this episode's terms
        action = rng.uniform(-1, 1, (8, 7)).astype(np.float32)
        action[:, 0] = 1.0  # a saturated joint in every world: the action penalty's full weight
        _, reward, *_ = env.step(action)
        total += reward.numpy()
    sums = env.state.term_sums.numpy()
    np.testing.assert_allclose(sums.sum(axis=1), total, rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(sums[:, 2], -0.4 * 6, rtol=1e-5)
    assert (sums[:, 3] <= 0).all() and (sums[:, 1] >= 0).all()
    plain = make_env("one_iiwa", shield="braking", num_worlds=2)
    assert plain.reward_terms == ("progress",)  # off by default: eq. 4.10 alone, as every evaluation


def test_shaping_config_is_checked_and_keeps_old_hashes():
    base = EnvConfig(scene="one_iiwa", shield="braking")
    for name in REACH_SHAPING:
        assert name not in base.identity()  # rows stored before the fields existed keep their hashes
        assert base.replace(**{name: 1.0}).hash() != base.hash()
        for bad in (-1.0, float("nan"), True, "5"):
            with pytest.raises(ValueError, match=name):
                base.replace(**{name: bad})
    with pytest.raises(ValueError, match="reach_bonus.*velocity"):
        base.replace(task="velocity", reach_bonus=5.0)
    with pytest.raises(ValueError, match=r"braking_penalty.*\(braking, learned_backup\), got shield 'kinematic'"):
        base.replace(shield="kinematic", braking_penalty=0.5)
    assert base.replace(shield="learned_backup", scene="space", braking_penalty=0.5).braking_penalty == 0.5
    with pytest.raises(ValueError, match="reach shaping"):
        tasks.term_names("velocity", None, ("reach_bonus",))


def test_training_options_set_the_shaping():
    from benchmark.training.__main__ import build_parser, train_config

    args = build_parser().parse_args(["--scene", "armar6", "--out", "x", "--reach-bonus", "5", "--action-penalty",
                                      "0.4", "--braking-penalty", "0.5"])
    env = train_config(args).env
    assert (env.reach_bonus, env.action_penalty, env.braking_penalty) == (5.0, 0.4, 0.5)
