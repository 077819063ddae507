"""A scene's target box (scenes.toml `target_box`; the reference code's Cartesian range of targets): every target,
on the host path and from the device bookkeeping's pose bank, is the tip of a collision-free pose inside it; and the
ARMAR-6 variant of the reference code (`armar6_front`) has its joint limits."""

import dataclasses

import numpy as np
import pytest
import warp as wp

import scenes
from benchmark.envs import make_env


def _inside(points: np.ndarray, box) -> np.ndarray:
    lo, hi = np.array(box, np.float64).T
    return ((points >= lo) & (points <= hi)).all(axis=-1)


def test_armar6_front_is_the_reference_variant_with_its_box():
    scene = scenes.make("armar6_front", num_worlds=1, fidelity="kinematic", seed=0)
    plain = scenes.make("armar6", num_worlds=1, fidelity="kinematic", seed=0)
    box = scene.spec.target_box
    assert box == ((-0.1, 0.8), (-0.9, 0.9), (-0.64, 0.51)) and plain.spec.target_box is None
    lim, free = scene.limits, plain.limits
    limited = [i for i in range(17) if np.isfinite(lim.position_min[i]) != np.isfinite(free.position_min[i])]
    assert len(limited) == 6  # t23, t45, t67 of both arms: continuous there, +-pi/2 here
    np.testing.assert_allclose(lim.position_min[limited], -np.pi / 2, atol=1e-9)
    np.testing.assert_allclose(lim.position_max[limited], np.pi / 2, atol=1e-9)
    same = [i for i in range(17) if i not in limited]
    np.testing.assert_array_equal(lim.velocity_max[same], free.velocity_max[same])
    # most random poses put no tip in the box: the box is a real restriction
    tips = scene.tip_positions(scene.sample_poses(count=500, seed=1)).numpy()[:, 0]
    assert 0.02 < _inside(tips, box).mean() < 0.5


@pytest.mark.parametrize("targets", ["single", "alternating", "simultaneous"])
def test_every_host_target_lies_in_the_box(targets):
    env = make_env("armar6_front", targets=targets, shield="kinematic", num_worlds=6, seed=3)
    box = env.scene.spec.target_box
    assert _inside(env.state.target.numpy(), box).all()
    tips_now = env.scene.tip_positions(env.state.q).numpy()[:, 0]  # where the tips are now
    for k in range(env.num_targets):
        env._new_targets(np.arange(6), k, tips_now)
    target = env.state.target.numpy()
    assert _inside(target, box).all()
    # each target is the tip of its goal pose (for the arm it belongs to, or one of them)
    goal_q = wp.array(env.state.goal_q.reshape(-1, env.num_joints), dtype=wp.float32)
    goal_tips = env.scene.tip_positions(goal_q).numpy()[:, 0]
    goal_tips = goal_tips.reshape(6, env.num_targets, env.num_arms, 3)
    gap = np.linalg.norm(goal_tips - target[:, :, None], axis=-1).min(axis=-1)
    np.testing.assert_allclose(gap, 0.0, atol=1e-5)


def test_the_device_bookkeeping_draws_targets_from_bank_poses_inside_the_box():
    env = make_env("armar6_front", targets="simultaneous", shield="kinematic", num_worlds=4, seed=2,
                   bookkeeping="device", episode_seconds=0.2)
    box, books = env.scene.spec.target_box, env.books
    tips, index, count = books.bank_tips.numpy(), books.target_index.numpy(), books.target_count.numpy()
    for arm in range(env.num_arms):
        rows = index[arm, :count[arm]]
        assert count[arm] > 0 and _inside(tips[rows, arm], box).all()
        outside = np.setdiff1d(np.arange(tips.shape[0]), rows)
        assert not _inside(tips[outside, arm], box).any()  # every bank pose inside is a candidate
    for _ in range(5):  # episodes of 2 steps: the books reset worlds with targets from the bank
        env.step(np.zeros((4, env.num_actions), np.float32))
        assert _inside(env.state.target.numpy(), box).all()


def test_a_box_no_pose_reaches_is_a_clear_error():
    env = make_env("armar6_front", targets="simultaneous", shield="kinematic", num_worlds=2, seed=0)
    env.scene.spec = dataclasses.replace(env.scene.spec, target_box=((5.0, 6.0), (5.0, 6.0), (5.0, 6.0)))
    env.TARGET_BOX_ROUNDS = 3
    with pytest.raises(RuntimeError, match="no collision-free pose puts a tip in its target_box"):
        env._new_targets(np.arange(2), 0, np.zeros((2, env.num_arms, 3)))


def test_a_malformed_target_box_is_refused():
    from scenes.catalog import parse_target_box

    assert parse_target_box("s", None) is None
    assert parse_target_box("s", [[0, 1], [0, 1], [0, 1]]) == ((0.0, 1.0), (0.0, 1.0), (0.0, 1.0))
    for bad in ([[0, 1], [0, 1]], [[1, 0], [0, 1], [0, 1]], [[0, float("nan")], [0, 1], [0, 1]], "box",
                [[0], [1], [2]]):
        with pytest.raises(ValueError, match="target_box"):
            parse_target_box("s", bad)


def test_in_box_includes_its_bounds_and_no_point_that_is_not_a_number():
    from scenes.catalog import in_box

    box = ((0.0, 1.0), (-1.0, 1.0), (0.0, 2.0))
    points = np.array([[0.0, -1.0, 2.0], [0.5, 0.0, 1.0], [1.0001, 0.0, 1.0], [np.nan, 0.0, 1.0], [0.5, 0.0, -0.1]])
    assert in_box(points, box).tolist() == [True, True, False, False, False]
    assert in_box(points.reshape(5, 1, 3), None).shape == (5, 1) and in_box(points, None).all()
