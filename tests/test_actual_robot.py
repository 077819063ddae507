"""The braking guarantee for the actual robot under dynamic fidelity (issue "braking guarantee"): the tracking
deviation the environment measures, the dense judge of actual positions, and the torque check at the drives'
sub-steps."""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

import scenes
from benchmark.agents import make_policy
from benchmark.envs import EnvConfig, kernels, make_env
from scenes.scene import SAFETY_DISTANCE
from shields.braking import BrakingConfig


def test_densify_matches_linear_interpolation():
    rng = np.random.default_rng()
    w, n, j, per = 3, 4, 5, 6
    start = rng.normal(size=(w, j)).astype(np.float32)
    q = rng.normal(size=(w, n, j)).astype(np.float32)
    out = wp.empty((w, n * per, j), dtype=wp.float32)
    wp.launch(kernels.densify_kernel, dim=out.shape, inputs=[wp.array(start), wp.array(q), per], outputs=[out])
    knots = np.concatenate([start[:, None].astype(np.float64), q.astype(np.float64)], axis=1)  # t = 0, 1, .., n
    t = np.arange(1, n * per + 1) / per  # in sub-steps
    expected = np.stack([[np.interp(t, np.arange(n + 1), knots[a, :, b]) for b in range(j)] for a in range(w)])
    np.testing.assert_allclose(out.numpy(), expected.transpose(0, 2, 1), atol=1e-5)
    # the last dense sample of each sub-step is the simulated pose itself
    np.testing.assert_array_equal(out.numpy()[:, per - 1::per], q)


def test_deviation_is_the_largest_endpoint_displacement():
    rng = np.random.default_rng()
    w, s, c = 4, 3, 7
    pts = [rng.normal(size=(w, s, c, 3)).astype(np.float32) for _ in range(4)]
    dev = wp.zeros(w, dtype=wp.float32)
    wp.launch(kernels.deviation_kernel, dim=(w, s, c), inputs=[wp.array(p, dtype=wp.vec3) for p in pts],
              outputs=[dev])
    p0, p1, s0, s1 = (p.astype(np.float64) for p in pts)
    expected = np.maximum(np.linalg.norm(p0 - s0, axis=-1), np.linalg.norm(p1 - s1, axis=-1)).max(axis=(1, 2))
    np.testing.assert_allclose(dev.numpy(), expected, rtol=1e-6)


def test_dense_judge_under_dynamic_fidelity_is_a_multiple_of_the_substeps():
    sub = scenes.Scene.SUBSTEPS
    for n in (sub, sub // 2, 10 * sub):
        EnvConfig(scene="one_iiwa", fidelity="dynamic", judge_samples=n)
    with pytest.raises(ValueError, match="judge_samples: .* must divide it or be a multiple of it"):
        EnvConfig(scene="one_iiwa", fidelity="dynamic", judge_samples=36)


def _bang_bang_episode(torque_check: bool, judge_samples: int = 24):
    env = make_env("armar6", shield="braking", num_worlds=8, fidelity="dynamic", judge_samples=judge_samples,
                   shield_options={"torque_check": torque_check})
    policy = make_policy("bang_bang", env, seed=1)
    obs = env.reset()
    while len(env.finished) < env.num_worlds:
        obs, *_ = env.step(policy(obs))
    return env.finished


def test_torque_check_keeps_the_actual_robot_on_its_setpoints():
    """ARMAR-6 under bang-bang actions: without the torque check the drives saturate and the actual capsules leave
    their setpoints by millimetres (more than the 1 cm safety distance can cover for two capsules of a pair at
    this rate of growth); with it (checked at the drives' sub-steps) nothing saturates and the deviation stays
    below a tenth of the safety distance's half, so the certified setpoint distance covers the actual robot."""
    free = _bang_bang_episode(torque_check=False)
    checked = _bang_bang_episode(torque_check=True, judge_samples=48)
    assert max(e.torque_saturation_rate for e in free) > 0
    assert max(e.tracking_deviation for e in free) > 1e-3
    assert max(e.torque_saturation_rate for e in checked) == 0
    assert max(e.tracking_deviation for e in checked) < 0.05 * SAFETY_DISTANCE
    assert not any(any(e.collision.values()) for e in checked)
    assert min(e.closest_distance for e in checked) > SAFETY_DISTANCE - 2 * max(e.tracking_deviation for e in checked)


def test_kinematic_fidelity_has_no_tracking_deviation():
    env = make_env("one_iiwa", shield="braking", num_worlds=2, episode_seconds=0.3)
    obs = env.reset()
    for _ in range(3):
        obs, *_ = env.step(np.zeros((2, env.num_actions), np.float32))
    assert len(env.finished) == 2 and all(e.tracking_deviation is None for e in env.finished)


def test_torque_check_samples_the_drives_substeps_by_default():
    assert BrakingConfig().torque_checks_per_step == scenes.Scene.SUBSTEPS
    assert BrakingConfig().certified
