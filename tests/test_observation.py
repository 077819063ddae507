"""The observation is current after every reset and every new target (issue "training"): the target offset is
taken from where the tips are, not from where they were a step earlier."""

import numpy as np
import pytest

from benchmark.agents import make_policy
from benchmark.envs import make_env


def _offsets_are_current(env):
    obs = env.observe().numpy()
    J = env.num_actions
    tips = env.scene.tip_positions(env.q).numpy()[:, 0]  # (W, T, 3)
    arms = env.state.target_arm.numpy()
    for k in range(env.num_targets):
        target = obs[:, 3 * J + 6 * k: 3 * J + 6 * k + 3]
        np.testing.assert_allclose(target, env.target.numpy()[:, k], atol=1e-6)
        d = np.linalg.norm(tips - target[:, None], axis=-1)
        allowed = (arms[:, k][:, None] < 0) | (arms[:, k][:, None] == np.arange(tips.shape[1])[None])
        nearest = tips[np.arange(env.num_worlds), np.where(allowed, d, np.inf).argmin(axis=1)]
        np.testing.assert_allclose(obs[:, 3 * J + 6 * k + 3: 3 * J + 6 * k + 6], target - nearest, atol=1e-5)


@pytest.mark.parametrize("scene, targets", [("one_iiwa", "single"), ("two_iiwas", "alternating"),
                                            ("two_iiwas", "simultaneous")])
def test_target_offset_is_current_after_reset_and_new_targets(scene, targets):
    env = make_env(scene, shield="kinematic", num_worlds=16, targets=targets, episode_seconds=2.0, seed=3)
    _offsets_are_current(env)
    policy = make_policy("scripted_reach", env)
    obs = env.observe()
    placed = resets = 0
    for _ in range(40):
        before = env.target.numpy().copy()
        obs, _, _, _, info = env.step(policy(obs))
        placed += int(np.any(env.target.numpy() != before, axis=-1).sum())
        resets += len(info["episodes"])
        _offsets_are_current(env)
    assert placed > len(info["episodes"]) and resets >= 16  # new targets while episodes run, and resets


def test_observation_layout_names_every_column():
    env = make_env("two_iiwas", shield="kinematic", num_worlds=1, targets="simultaneous")
    layout = env.observation_layout
    assert sum(size for _, size in layout["blocks"]) == env.observation_size
    assert layout["scene"] == "two_iiwas" and len(layout["joints"]) == env.num_actions
    assert [name for name, _ in layout["blocks"]][3:] == ["target0", "target0_offset", "target1", "target1_offset"]
